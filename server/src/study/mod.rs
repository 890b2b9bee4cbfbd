//! `hexbench study`: a randomized detection study. Cases are drawn from the documented
//! distributions of a [`StudySpec`], run in parallel through the same pipeline as `hexbench
//! run` and `regress`, and judged against the truth they were drawn with; the results are the
//! false-alarm and detection rates with their Wilson intervals, the accuracy of what was
//! found, each per stratum, and the POD curves of MIL-HDBK-1823A.
//!
//! Each draw's parameters and its simulation seed come from a ChaCha8 stream keyed by
//! `(study seed, draw index)`, so a study is the same for a seed whatever `--jobs` is.

pub mod plot;
pub mod spec;
pub mod stats;

use std::collections::BTreeMap;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use hexbench_analysis::{DetectConfig, Finding, Region, VerdictKind};
use hexbench_sim::excitation::{Amplitude, Dofs, Excitation, SweepLaw, SweepSpec};
use hexbench_sim::payload::{DofFrequencies, LoosePart, Payload};
use hexbench_sim::{BenchSpec, JobSpec, NoiseSpec, ValidJob};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

use crate::pipeline::{self, Baseline, InProcess};
pub use spec::StudySpec;
use spec::{BenchDist, Range};
use stats::{Pod, Proportion, pod, quantile};

/// Frequency of the DOFs a part is not loose in, in Hz: far above every swept band (the
/// catalog's convention).
const STIFF_HZ: f64 = 60.0;

/// Which baseline a draw is compared with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BaselineKind {
    /// The job's rigid twin.
    RigidTwin,
    /// A rigid recording stored from a drifted bench.
    StoredDrifted,
}

impl BaselineKind {
    fn label(self) -> &'static str {
        match self {
            BaselineKind::RigidTwin => "rigid twin",
            BaselineKind::StoredDrifted => "stored (drifted)",
        }
    }
}

/// The drift of a stored baseline's bench from the run's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Drift {
    /// Relative change of the muscle damping (pneumatic).
    pub muscle_damping_rel: f64,
    /// Relative change of the supply pressure (pneumatic).
    pub supply_pressure_rel: f64,
    /// Change of the air temperature, in K (pneumatic).
    pub air_temperature_k: f64,
    /// Relative change of the valve conductance (pneumatic).
    pub valve_conductance_rel: f64,
    /// Relative change of the payload mass.
    pub payload_mass_rel: f64,
    /// Muscle damping gained, in N s/m (pneumatic; after the relative change).
    pub muscle_damping_added_n_s_per_m: f64,
}

/// One drawn loose part: what the detector should find.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartTruth {
    /// Mass, in kg.
    pub mass_kg: f64,
    /// Natural frequency of its loose DOFs, in Hz.
    pub freq_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// The loose translations (`x`, `y`, `z`, or all three).
    pub loose_axes: Vec<Cow<'static, str>>,
    /// Where it sits, in m.
    pub position_m: [f64; 3],
    /// When it works loose, in s (`None`: from the start).
    pub onset_s: Option<f64>,
    /// Its clearance, in m (`None`: a linear mount).
    pub gap_m: Option<f64>,
    /// When the sweep passes its frequency, in s.
    pub crossing_s: f64,
    /// The sweep's frequency when it works loose, in Hz (`None`: loose from the start; absent
    /// from draws stored before it was recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub onset_sweep_hz: Option<f64>,
    /// Its frequency band (index into `freq_bands_hz`).
    pub band: Option<usize>,
}

/// Two-sided 95 % quantile of the normal distribution (the detector's location intervals are
/// `value +- Z95 std_err`).
pub const Z95: f64 = 1.959_963_984_540_054;

impl PartTruth {
    /// Distance of the part from the platform's axis, in m.
    pub fn offset_m(&self) -> f64 {
        self.position_m[0].hypot(self.position_m[1])
    }

    /// Azimuth of the offset, in degrees (0 = +x).
    pub fn azimuth_deg(&self) -> f64 {
        self.position_m[1].atan2(self.position_m[0]).to_degrees()
    }

    /// Whether its onset can be seen: it works loose at least `lead_s` before the sweep
    /// reaches its frequency, and the sweep is then at `min_freq_ratio` of its frequency or
    /// more (`None` for a part loose from the start). Below that the part, rigid or loose,
    /// moves with the platform: its apparent mass over a rigid part's, `r^2 / (1 - r^2)` at
    /// `r = f / fn`, is 0.56 of its mass at `r = 0.6`, 0.19 at `r = 0.4` and 0.04 at
    /// `r = 0.2`, so the record before the onset and the record after it look the same and no
    /// detector can tell the one from the other.
    pub fn onset_observable(&self, lead_s: f64, min_freq_ratio: f64) -> Option<bool> {
        self.onset_s.map(|t| {
            let ratio = self.onset_sweep_hz.map_or(1.0, |f| f / self.freq_hz);
            self.crossing_s - t >= lead_s && ratio >= min_freq_ratio
        })
    }
}

/// One draw: the job, its baseline, and the truth.
#[derive(Debug, Clone)]
pub struct Draw {
    /// Index in the study.
    pub index: usize,
    /// `pneumatic` or `electric`.
    pub bench: &'static str,
    /// The swept DOF.
    pub sweep_dof: &'static str,
    /// `linear` or `logarithmic`.
    pub law: &'static str,
    /// `displacement` or `acceleration`.
    pub amplitude: &'static str,
    /// Noise factor.
    pub noise_scale: f64,
    /// Baseline kind.
    pub baseline: BaselineKind,
    /// The stored baseline's drift.
    pub drift: Option<Drift>,
    /// The parts (empty: a rigid specimen).
    pub parts: Vec<PartTruth>,
    /// The validated job.
    pub job: ValidJob,
    /// The validated stored-baseline job (with a stored baseline).
    pub baseline_job: Option<ValidJob>,
    /// Earlier draws of this index the job validation refused, with the reason.
    pub refused: Vec<String>,
}

fn uniform(rng: &mut ChaCha8Rng, r: Range) -> f64 {
    if r.max > r.min { rng.random_range(r.min..=r.max) } else { r.min }
}

fn log_uniform(rng: &mut ChaCha8Rng, r: Range) -> f64 {
    if r.max > r.min { rng.random_range(r.min.ln()..=r.max.ln()).exp() } else { r.min }
}

fn chance(rng: &mut ChaCha8Rng, p: f64) -> bool {
    rng.random::<f64>() < p
}

/// Picks an index in proportion to `weights` (at least one positive).
fn pick(rng: &mut ChaCha8Rng, weights: &[f64]) -> usize {
    let total: f64 = weights.iter().sum();
    let mut u = rng.random::<f64>() * total;
    for (i, w) in weights.iter().enumerate() {
        if u < *w {
            return i;
        }
        u -= w;
    }
    weights.iter().rposition(|w| *w > 0.0).unwrap_or(0)
}

/// The motion a unit sweep along `dof` gives a point at `p`, per translation: the DOF's unit
/// vector for a translation, `w x p` (lever arms, in m) for a rotation.
fn coupling(dof: usize, p: [f64; 3]) -> [f64; 3] {
    match dof {
        0..=2 => {
            let mut c = [0.0; 3];
            c[dof] = 1.0;
            c
        }
        _ => {
            let mut w = [0.0; 3];
            w[dof - 3] = 1.0;
            [w[1] * p[2] - w[2] * p[1], w[2] * p[0] - w[0] * p[2], w[0] * p[1] - w[1] * p[0]]
        }
    }
}

const AXES: [&str; 3] = ["x", "y", "z"];

/// Time at which the sweep passes `freq_hz`, in s.
fn crossing_s(law: SweepLaw, f0: f64, f1: f64, duration_s: f64, freq_hz: f64) -> f64 {
    match law {
        SweepLaw::Linear => duration_s * (freq_hz - f0) / (f1 - f0),
        SweepLaw::Logarithmic => duration_s * (freq_hz / f0).ln() / (f1 / f0).ln(),
    }
}

/// The sweep's frequency at `t_s`, in Hz (the inverse of [`crossing_s`]).
fn sweep_hz_at(law: SweepLaw, f0: f64, f1: f64, duration_s: f64, t_s: f64) -> f64 {
    match law {
        SweepLaw::Linear => f0 + (f1 - f0) * t_s / duration_s,
        SweepLaw::Logarithmic => f0 * (f1 / f0).powf(t_s / duration_s),
    }
}

/// Draws one loose part for a sweep along `dof`.
fn draw_part(
    rng: &mut ChaCha8Rng,
    d: &BenchDist,
    dof: usize,
    freq_hz: f64,
    cross: &dyn Fn(f64) -> f64,
    sweep_hz_at: &dyn Fn(f64) -> f64,
    fade_s: f64,
) -> (LoosePart, PartTruth) {
    let mass_kg = log_uniform(rng, d.part_mass_kg);
    let damping_ratio = log_uniform(rng, d.part_damping_ratio);
    let all = chance(rng, d.all_axes_fraction);
    let mut centre = chance(rng, d.centre_fraction);
    let height = uniform(rng, d.part_height_m);
    // Place the part; a rotational sweep must move it (otherwise it is placed again, and an
    // offset place is used after a few tries).
    let mut position = [0.0, 0.0, height];
    for attempt in 0..20 {
        if centre && attempt < 5 {
            position = [0.0, 0.0, height];
        } else {
            centre = false;
            let r = uniform(rng, d.part_offset_m);
            let az = rng.random_range(0.0..std::f64::consts::TAU);
            position = [r * az.cos(), r * az.sin(), height];
        }
        let c = coupling(dof, position);
        let best = c.iter().map(|x| x.abs()).fold(0.0, f64::max);
        if dof < 3 || best >= d.min_lever_m {
            break;
        }
    }
    let c = coupling(dof, position);
    let loose_axes: Vec<&'static str> = if all {
        AXES.to_vec()
    } else {
        let i = (0..3).max_by(|&a, &b| c[a].abs().total_cmp(&c[b].abs())).unwrap_or(2);
        vec![AXES[i]]
    };
    let f = |axis: &str| if loose_axes.contains(&axis) { freq_hz } else { STIFF_HZ };
    let crossing = cross(freq_hz);
    let onset_s = chance(rng, d.onset_fraction).then(|| {
        let hi = (crossing - 2.0).max(fade_s + 1.0);
        rng.random_range(fade_s..=hi)
    });
    let gap_m = chance(rng, d.gap_fraction).then(|| uniform(rng, d.gap_m));
    let part = LoosePart {
        name: None,
        mass_kg,
        inertia_kg_m2: None,
        position_m: position,
        freq_hz: DofFrequencies { x: f("x"), y: f("y"), z: f("z"), roll: STIFF_HZ, pitch: STIFF_HZ, yaw: STIFF_HZ },
        damping_ratio,
        onset_s,
        gap_m,
        rigid: false,
    };
    let truth = PartTruth {
        mass_kg,
        freq_hz,
        damping_ratio,
        loose_axes: loose_axes.into_iter().map(Cow::Borrowed).collect(),
        position_m: position,
        onset_s,
        gap_m,
        crossing_s: crossing,
        onset_sweep_hz: onset_s.map(sweep_hz_at),
        band: None,
    };
    (part, truth)
}

/// One attempt at drawing case `index` from `rng`: the job spec, the baseline spec, the truth.
fn draw_once(spec: &StudySpec, rng: &mut ChaCha8Rng) -> (JobSpec, Option<(JobSpec, Drift)>, DrawMeta, Vec<PartTruth>) {
    let bench_i = pick(rng, &[spec.benches.pneumatic.weight, spec.benches.electric.weight]);
    let (bench, d) = if bench_i == 0 { ("pneumatic", &spec.benches.pneumatic) } else { ("electric", &spec.benches.electric) };
    let s = &d.sweep;
    let dof = pick(rng, &s.dofs.to_array());
    let log = chance(rng, s.log_fraction);
    let accel = chance(rng, s.acceleration_fraction);
    let duration_s = uniform(rng, s.duration_s);
    let (law, f0) = if log { (SweepLaw::Logarithmic, s.log_start_hz) } else { (SweepLaw::Linear, s.start_hz) };
    let rotational = dof >= 3;
    let amplitude = match (accel, rotational) {
        (false, false) => Amplitude { displacement: Some(uniform(rng, s.displacement_m)), ..Amplitude::default() },
        (false, true) => Amplitude { displacement: Some(uniform(rng, s.displacement_rad)), ..Amplitude::default() },
        (true, false) => Amplitude {
            acceleration: Some(uniform(rng, s.acceleration_m_s2)),
            max_displacement: Some(s.displacement_m.max),
            ..Amplitude::default()
        },
        (true, true) => Amplitude {
            acceleration: Some(uniform(rng, s.acceleration_rad_s2)),
            max_displacement: Some(s.displacement_rad.max),
            ..Amplitude::default()
        },
    };
    let mut w = [0.0; 6];
    w[dof] = 1.0;
    let excitation = Excitation::Sweep(SweepSpec {
        dofs: Dofs { x: w[0], y: w[1], z: w[2], roll: w[3], pitch: w[4], yaw: w[5] },
        law,
        start_hz: f0,
        end_hz: s.end_hz,
        duration_s: Some(duration_s),
        rate_hz_per_s: None,
        rate_oct_per_min: None,
        amplitude,
        fade_in_s: s.fade_s,
        fade_out_s: s.fade_s,
        pivot_m: [0.0; 3],
    });
    let mass_kg = uniform(rng, d.payload_mass_kg);
    let cog_r = uniform(rng, d.cog_radius_m);
    let cog_az = rng.random_range(0.0..std::f64::consts::TAU);
    let cog_m = [cog_r * cog_az.cos(), cog_r * cog_az.sin(), uniform(rng, d.cog_height_m)];
    let base_inertia = [0.15, 0.15, 0.3];
    // One scale for the body, and a flatter or taller shape about z (its moment between half
    // and all of the reference's): the principal moments keep the triangle inequality.
    let scale = uniform(rng, d.inertia_scale) * mass_kg / 20.0;
    let z_shape = rng.random_range(0.5..=1.0);
    let inertia_kg_m2 = [base_inertia[0] * scale, base_inertia[1] * scale, base_inertia[2] * scale * z_shape];
    let rigid = chance(rng, spec.rigid_fraction);
    let n_parts = if rigid {
        0
    } else if chance(rng, spec.two_parts_fraction) {
        2
    } else {
        1
    };
    let cross = |f: f64| crossing_s(law, f0, s.end_hz, duration_s, f);
    let sweep_hz_at = |t: f64| sweep_hz_at(law, f0, s.end_hz, duration_s, t);
    let mut parts = Vec::new();
    let mut truths: Vec<PartTruth> = Vec::new();
    for _ in 0..n_parts {
        let mut freq = uniform(rng, d.part_freq_hz);
        for _ in 0..50 {
            if truths.iter().all(|t| (freq / t.freq_hz - 1.0).abs() >= spec.two_parts_min_separation_rel) {
                break;
            }
            freq = uniform(rng, d.part_freq_hz);
        }
        let (p, mut t) = draw_part(rng, d, dof, freq, &cross, &sweep_hz_at, s.fade_s);
        t.band = spec.band_of(freq);
        parts.push(p);
        truths.push(t);
    }
    let noise = if chance(rng, spec.noise.one_x_fraction) { 1.0 } else { uniform(rng, spec.noise.scale) };
    let seed = rng.random::<u64>();
    let bench_spec: BenchSpec = if bench_i == 0 {
        spec.pneumatic_bench_spec().unwrap_or_else(|_| unreachable_bench())
    } else {
        serde_json::from_value(serde_json::json!({"model": bench})).unwrap_or_else(|_| unreachable_bench())
    };
    let job = JobSpec {
        version: hexbench_sim::job::JOB_SPEC_VERSION,
        bench: bench_spec.clone(),
        payload: Payload { mass_kg, cog_m, inertia_kg_m2: Some(inertia_kg_m2), loose_parts: parts },
        excitation,
        sample_rate_hz: 1000.0,
        noise: NoiseSpec { scale: noise },
        seed,
        confirm: spec.confirm,
    };
    let stored = chance(rng, spec.baseline.stored_fraction);
    let b = &spec.baseline;
    let baseline = stored.then(|| {
        let pneumatic = bench_i == 0;
        let drift = Drift {
            muscle_damping_rel: if pneumatic { uniform(rng, b.muscle_damping_rel) } else { 0.0 },
            supply_pressure_rel: if pneumatic { uniform(rng, b.supply_pressure_rel) } else { 0.0 },
            air_temperature_k: if pneumatic { uniform(rng, b.air_temperature_k) } else { 0.0 },
            valve_conductance_rel: if pneumatic { uniform(rng, b.valve_conductance_rel) } else { 0.0 },
            payload_mass_rel: uniform(rng, b.payload_mass_rel),
            // Drawn last: the other drifts of a draw stay what they were before this one.
            muscle_damping_added_n_s_per_m: if pneumatic { uniform(rng, b.muscle_damping_added_n_s_per_m) } else { 0.0 },
        };
        let mut base = job.rigid_twin(pipeline::twin_seed(seed));
        base.payload.mass_kg *= 1.0 + drift.payload_mass_rel;
        if let BenchSpec::Pneumatic { params, .. } = &mut base.bench {
            params.muscle_damping_n_s_per_m =
                params.muscle_damping_n_s_per_m * (1.0 + drift.muscle_damping_rel) + drift.muscle_damping_added_n_s_per_m;
            params.valve.supply_pressure_pa *= 1.0 + drift.supply_pressure_rel;
            params.valve.temperature_k += drift.air_temperature_k;
            params.valve.sonic_conductance_m3_s_pa *= 1.0 + drift.valve_conductance_rel;
        }
        (base, drift)
    });
    let meta = DrawMeta {
        bench,
        sweep_dof: hexbench_core::layout::DOF_NAMES[dof],
        law: if log { "logarithmic" } else { "linear" },
        amplitude: if accel { "acceleration" } else { "displacement" },
        noise_scale: noise,
        baseline: if stored { BaselineKind::StoredDrifted } else { BaselineKind::RigidTwin },
    };
    (job, baseline, meta, truths)
}

fn unreachable_bench() -> BenchSpec {
    BenchSpec::Pneumatic { preset: None, params: Default::default() }
}

#[derive(Debug, Clone, Copy)]
struct DrawMeta {
    bench: &'static str,
    sweep_dof: &'static str,
    law: &'static str,
    amplitude: &'static str,
    noise_scale: f64,
    baseline: BaselineKind,
}

/// Draws case `index` of the study with seed `seed`: redrawn while the job validation (the
/// workspace and excitation check) refuses it, at most `spec.max_redraws` times.
///
/// # Errors
/// The reasons of every refused attempt, when all were refused.
pub fn draw(spec: &StudySpec, seed: u64, index: usize) -> Result<Draw, Vec<String>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index as u64);
    let mut refused = Vec::new();
    for _ in 0..=spec.max_redraws {
        let (job, baseline, meta, parts) = draw_once(spec, &mut rng);
        let valid = job.validate().and_then(|j| match &baseline {
            None => Ok((j, None)),
            Some((b, _)) => b.validate().map(|b| (j, Some(b))),
        });
        match valid {
            Ok((job, baseline_job)) => {
                return Ok(Draw {
                    index,
                    bench: meta.bench,
                    sweep_dof: meta.sweep_dof,
                    law: meta.law,
                    amplitude: meta.amplitude,
                    noise_scale: meta.noise_scale,
                    baseline: meta.baseline,
                    drift: baseline.map(|b| b.1),
                    parts,
                    job,
                    baseline_job,
                    refused,
                });
            }
            Err(e) => refused.push(format!("{} {} {} {}: {e}", meta.bench, meta.sweep_dof, meta.law, meta.amplitude)),
        }
    }
    Err(refused)
}

/// What became of one drawn part.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PartResult {
    /// The truth.
    #[serde(flatten)]
    pub truth: PartTruth,
    /// Found: a finding within the match tolerance of its frequency.
    pub found: bool,
    /// Relative frequency error of the matching finding.
    pub freq_err_rel: Option<f64>,
    /// How the reported location scores against the truth, for a found part
    /// ([`score_location`]).
    pub location: Option<LocationScore>,
    /// Why the detector gave no place (a location scored `unknown`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub location_reason: Option<String>,
    /// Mass estimate within 20 %, for a found linear part (no clearance).
    pub mass_within_20pct: Option<bool>,
    /// Onset within the tolerance, for a found part whose onset is observable.
    pub onset_right: Option<bool>,
    /// The matching finding's onset, in s (`None`: reported loose from the start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub found_onset_s: Option<f64>,
    /// The matching finding's mass estimate, in kg.
    pub found_mass_kg: Option<f64>,
}

/// What became of one draw.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DrawResult {
    /// Index in the study.
    pub index: usize,
    /// Bench.
    pub bench: Cow<'static, str>,
    /// Swept DOF.
    pub sweep_dof: Cow<'static, str>,
    /// Sweep law.
    pub law: Cow<'static, str>,
    /// Amplitude kind.
    pub amplitude: Cow<'static, str>,
    /// Noise factor.
    pub noise_scale: f64,
    /// Baseline kind.
    pub baseline: BaselineKind,
    /// The stored baseline's drift.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift: Option<Drift>,
    /// Payload mass, in kg.
    pub payload_mass_kg: f64,
    /// Simulation seed.
    pub seed: u64,
    /// Attempts refused by the job validation before this one.
    pub redraws: usize,
    /// The verdict (`None` when the draw failed to run).
    pub verdict: Option<VerdictKind>,
    /// The parts and what became of them.
    pub parts: Vec<PartResult>,
    /// Findings that match no part.
    pub extra_findings: usize,
    /// Frequencies of the findings, in Hz.
    pub findings_hz: Vec<f64>,
    /// Confirmation measurements the draw's job made (measured ones).
    #[serde(default)]
    pub confirmations: usize,
    /// Frequencies of the findings its confirmation did not find again (not counted), in Hz.
    #[serde(default)]
    pub unconfirmed_hz: Vec<f64>,
    /// Of its parts, those only an unconfirmed finding matched (lost by confirmation).
    #[serde(default)]
    pub unconfirmed_parts: usize,
    /// Why the draw could not run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// Wall time, in s.
    pub time_s: f64,
}

fn angle_diff_deg(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(360.0);
    d.min(360.0 - d)
}

/// How a reported location scores against the truth.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LocationScore {
    /// The true place lies inside the reported 95 % intervals.
    Right,
    /// A place was reported, and the truth lies outside its 95 % intervals.
    Wrong,
    /// The detector said it cannot place the part (`region: "unknown"`, with its reason): not
    /// a wrong place, and counted apart.
    Unknown,
}

/// Scores the location `loc` a finding reports for the part `t` against the reported 95 %
/// intervals (issue 22, point 2), not against a fixed radius:
/// - `unknown` when the detector reports `region: "unknown"`;
/// - the true offset `|(x, y)|` must lie in `[max(0, offset - Z95 se), offset + Z95 se]` (so
///   a `centre` report, whose interval includes zero, is right for a part at the centre and for
///   one within its interval's upper end);
/// - an `offset` report (its interval excludes zero) must also have the true azimuth within
///   `azimuth +- Z95 azimuth_se` (at least +-1 deg of rounding; a report without a standard
///   error keeps the 45 deg);
/// - a report without an offset (no bench model) is judged by its azimuth alone.
pub fn score_location(loc: &hexbench_analysis::Location, t: &PartTruth) -> LocationScore {
    if loc.region == Region::Unknown {
        return LocationScore::Unknown;
    }
    let d = t.offset_m();
    let offset_ok = loc.offset_m.is_none_or(|o| {
        let half = Z95 * loc.offset_std_err_m.unwrap_or(0.0);
        (o - half).max(0.0) <= d && d <= o + half
    });
    let azimuth_ok = loc.region == Region::Centre || {
        let half = loc.azimuth_std_err_deg.map_or(45.0, |se| (Z95 * se).max(1.0));
        angle_diff_deg(loc.azimuth_deg, t.azimuth_deg()) <= half
    };
    if offset_ok && azimuth_ok { LocationScore::Right } else { LocationScore::Wrong }
}

/// Matches parts to findings: each part the nearest unused finding within its tolerance.
fn judge(spec: &StudySpec, parts: &[PartTruth], findings: &[Finding]) -> (Vec<PartResult>, usize) {
    let mut used = vec![false; findings.len()];
    let mut out = Vec::new();
    for t in parts {
        let tol = if t.gap_m.is_some() { spec.rattle_match_tolerance_rel } else { spec.match_tolerance_rel };
        let best = findings
            .iter()
            .enumerate()
            .filter(|(i, _)| !used[*i])
            .map(|(i, f)| (i, (f.frequency_hz - t.freq_hz).abs() / t.freq_hz))
            .filter(|(_, e)| *e <= tol)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let mut r = PartResult {
            truth: t.clone(),
            found: false,
            freq_err_rel: None,
            location: None,
            location_reason: None,
            mass_within_20pct: None,
            onset_right: None,
            found_onset_s: None,
            found_mass_kg: None,
        };
        if let Some((i, err)) = best {
            used[i] = true;
            let f = &findings[i];
            r.found = true;
            r.freq_err_rel = Some(err);
            r.location = Some(score_location(&f.location, t));
            r.location_reason = f.location.reason.clone();
            r.found_mass_kg = f.mass_kg;
            r.found_onset_s = f.onset_s;
            if t.gap_m.is_none() {
                r.mass_within_20pct = Some(f.mass_kg.is_some_and(|m| (m - t.mass_kg).abs() <= 0.2 * t.mass_kg));
            }
            if let (Some(true), Some(onset)) =
                (t.onset_observable(spec.onset_observable_lead_s, spec.onset_observable_freq_ratio), t.onset_s)
            {
                r.onset_right = Some(f.onset_s.is_some_and(|o| (o - onset).abs() <= spec.onset_tolerance_s));
            }
        }
        out.push(r);
    }
    let extra = used.iter().filter(|u| !**u).count();
    (out, extra)
}

/// Runs one draw through the pipeline and judges it.
pub fn run_draw(spec: &StudySpec, d: &Draw, detect: &DetectConfig, cancel: Option<&AtomicBool>) -> DrawResult {
    let t0 = Instant::now();
    let go = || !cancel.is_some_and(|c| c.load(std::sync::atomic::Ordering::Relaxed));
    let mut result = DrawResult {
        index: d.index,
        bench: d.bench.into(),
        sweep_dof: d.sweep_dof.into(),
        law: d.law.into(),
        amplitude: d.amplitude.into(),
        noise_scale: d.noise_scale,
        baseline: d.baseline,
        drift: d.drift,
        payload_mass_kg: d.job.spec().payload.mass_kg,
        seed: d.job.spec().seed,
        redraws: d.refused.len(),
        verdict: None,
        parts: Vec::new(),
        extra_findings: 0,
        findings_hz: Vec::new(),
        confirmations: 0,
        unconfirmed_hz: Vec::new(),
        unconfirmed_parts: 0,
        error: None,
        time_s: 0.0,
    };
    let baseline = match &d.baseline_job {
        None => Ok(Baseline::RigidTwin),
        Some(b) => b.run(&mut |_| go()).map(|out| Baseline::Recordings(vec![crate::bridge::recording_of(&out)])),
    };
    let outcome = baseline
        .map_err(pipeline::PipelineError::from)
        .and_then(|baseline| pipeline::run(&InProcess, &d.job, baseline, detect, &mut |_| go()));
    match outcome {
        Err(e) => result.error = Some(format!("{:#}", anyhow::Error::from(e))),
        Ok(o) => match o.analysis {
            None => result.error = Some(o.failure.unwrap_or_else(|| "cancelled".into())),
            Some(a) => {
                let (parts, extra) = judge(spec, &d.parts, &a.verdict.findings);
                let (lost, _) = judge(spec, &d.parts, &a.verdict.unconfirmed);
                result.confirmations = o.confirmations.iter().filter(|c| c.confirmation.measured).count();
                result.unconfirmed_hz = a.verdict.unconfirmed.iter().map(|f| f.frequency_hz).collect();
                result.unconfirmed_parts = lost.iter().zip(&parts).filter(|(l, p)| l.found && !p.found).count();
                result.verdict = Some(a.verdict.verdict);
                result.parts = parts;
                result.extra_findings = extra;
                result.findings_hz = a.verdict.findings.iter().map(|f| f.frequency_hz).collect();
            }
        },
    }
    if result.verdict.is_none() {
        // A draw that did not run still has its parts, none found.
        result.parts = d
            .parts
            .iter()
            .map(|t| PartResult {
                truth: t.clone(),
                found: false,
                freq_err_rel: None,
                location: None,
                location_reason: None,
                mass_within_20pct: None,
                onset_right: None,
                found_onset_s: None,
                found_mass_kg: None,
            })
            .collect();
    }
    result.time_s = t0.elapsed().as_secs_f64();
    result
}

/// Rates over a set of draws and parts.
#[derive(Debug, Clone, Serialize)]
pub struct Rates {
    /// Draws that ran.
    pub draws: usize,
    /// Of them rigid specimens.
    pub rigid_runs: usize,
    /// Rigid specimens with a `loose_part` verdict.
    pub false_alarms: usize,
    /// False-alarm rate with its Wilson interval.
    pub fpr: Proportion,
    /// Loose parts drawn.
    pub loose_parts: usize,
    /// Of them found.
    pub found: usize,
    /// Detection rate with its Wilson interval.
    pub tpr: Proportion,
    /// Findings that match no part, per draw.
    pub extra_findings_per_run: Option<f64>,
    /// Median relative frequency error of the found linear parts.
    pub median_freq_err_rel: Option<f64>,
    /// 95th percentile of the same.
    pub p95_freq_err_rel: Option<f64>,
    /// Found parts whose true place lies inside the reported 95 % intervals.
    pub location_right: Proportion,
    /// Found parts placed, with the truth outside the reported intervals.
    pub location_wrong: Proportion,
    /// Found parts the detector could not place (`region: "unknown"`).
    pub location_unknown: Proportion,
    /// Of the found parts the detector placed, those placed right.
    pub location_right_of_placed: Proportion,
    /// Found linear parts with the mass within 20 %.
    pub mass_within_20pct: Proportion,
    /// Found parts with an observable onset, reported within the tolerance.
    pub onset_right: Proportion,
    /// Found parts loose from the start with an onset reported (a false onset).
    pub false_onset: Proportion,
    /// Confirmation measurements per draw.
    pub confirmations_per_run: Option<f64>,
    /// Findings a confirmation did not find again that match no part (false findings the
    /// confirmation removed).
    pub unconfirmed_extra: usize,
    /// Parts only an unconfirmed finding matched (parts the confirmation lost).
    pub unconfirmed_parts: usize,
}

fn rates(draws: &[&DrawResult], part_ok: &dyn Fn(&PartResult) -> bool) -> Rates {
    let ran: Vec<&&DrawResult> = draws.iter().filter(|d| d.verdict.is_some()).collect();
    let rigid: Vec<&&&DrawResult> = ran.iter().filter(|d| d.parts.is_empty()).collect();
    let alarms = rigid.iter().filter(|d| d.verdict == Some(VerdictKind::LoosePart)).count();
    let parts: Vec<&PartResult> = draws.iter().flat_map(|d| d.parts.iter()).filter(|p| part_ok(p)).collect();
    let found: Vec<&&PartResult> = parts.iter().filter(|p| p.found).collect();
    let errs: Vec<f64> = found.iter().filter(|p| p.truth.gap_m.is_none()).filter_map(|p| p.freq_err_rel).collect();
    let count = |f: &dyn Fn(&PartResult) -> Option<bool>| {
        let v: Vec<bool> = found.iter().filter_map(|p| f(p)).collect();
        Proportion::new(v.iter().filter(|b| **b).count(), v.len())
    };
    let extra: usize = ran.iter().map(|d| d.extra_findings).sum();
    Rates {
        draws: ran.len(),
        rigid_runs: rigid.len(),
        false_alarms: alarms,
        fpr: Proportion::new(alarms, rigid.len()),
        loose_parts: parts.len(),
        found: found.len(),
        tpr: Proportion::new(found.len(), parts.len()),
        extra_findings_per_run: (!ran.is_empty()).then(|| extra as f64 / ran.len() as f64),
        median_freq_err_rel: quantile(&errs, 0.5),
        p95_freq_err_rel: quantile(&errs, 0.95),
        location_right: count(&|p| p.location.map(|l| l == LocationScore::Right)),
        location_wrong: count(&|p| p.location.map(|l| l == LocationScore::Wrong)),
        location_unknown: count(&|p| p.location.map(|l| l == LocationScore::Unknown)),
        location_right_of_placed: count(&|p| p.location.filter(|l| *l != LocationScore::Unknown).map(|l| l == LocationScore::Right)),
        mass_within_20pct: count(&|p| p.mass_within_20pct),
        onset_right: count(&|p| p.onset_right),
        false_onset: count(&|p| p.truth.onset_s.is_none().then_some(p.found_onset_s.is_some())),
        confirmations_per_run: (!ran.is_empty()).then(|| ran.iter().map(|d| d.confirmations).sum::<usize>() as f64 / ran.len() as f64),
        unconfirmed_extra: ran.iter().map(|d| d.unconfirmed_hz.len() - d.unconfirmed_parts.min(d.unconfirmed_hz.len())).sum(),
        unconfirmed_parts: ran.iter().map(|d| d.unconfirmed_parts).sum(),
    }
}

/// Noise stratum label.
pub fn noise_label(scale: f64) -> &'static str {
    if scale <= 1.0 {
        "1x"
    } else if scale <= 3.0 {
        "1-3x"
    } else {
        "3-5x"
    }
}

/// The whole study's results.
#[derive(Debug, Clone, Serialize)]
pub struct StudyReport {
    /// Study seed.
    pub seed: u64,
    /// Draws asked for.
    pub draws_requested: usize,
    /// Draws that ran (`draws` of the issue).
    pub draws: usize,
    /// Rigid specimens that ran.
    pub rigid_runs: usize,
    /// Of them with a false alarm.
    pub false_alarms: usize,
    /// False-alarm rate.
    pub fpr: Option<f64>,
    /// Its upper 95 % Wilson bound.
    pub fpr_upper95: Option<f64>,
    /// Loose parts drawn.
    pub loose_parts: usize,
    /// Of them found.
    pub found: usize,
    /// Detection rate.
    pub tpr: Option<f64>,
    /// Detection rate of the parts at or above their group's a90/95 (groups bench x band
    /// where it is estimable).
    pub tpr_above_a90_95: Proportion,
    /// a90/95 per group (`"pneumatic 7-12 Hz"`, `"pneumatic 7-12 Hz 1x noise"`, ...), in kg
    /// (`null`: not estimable, the reason in `pod`).
    pub a90_95_kg: BTreeMap<String, Option<f64>>,
    /// Extra findings per run.
    pub extra_findings_per_run: Option<f64>,
    /// Median relative frequency error of the found linear parts.
    pub median_freq_err_rel: Option<f64>,
    /// Its 95th percentile.
    pub p95_freq_err_rel: Option<f64>,
    /// Found parts whose true place lies inside the reported 95 % intervals.
    pub location_right: Proportion,
    /// Found parts placed wrong (the truth outside the reported intervals).
    pub location_wrong: Proportion,
    /// Found parts the detector could not place (`unknown`, with its reason).
    pub location_unknown: Proportion,
    /// Found linear parts with the mass within 20 %.
    pub mass_within_20pct: Proportion,
    /// The same at 1x noise.
    pub mass_within_20pct_1x_noise: Proportion,
    /// Observable onsets reported right.
    pub onset_right: Proportion,
    /// Found parts loose from the start with an onset reported.
    pub false_onset: Proportion,
    /// All rates with their intervals.
    pub overall: Rates,
    /// Rates per stratum: `sweep_dof`, `freq_band`, `noise`, `baseline`, `bench`.
    pub strata: BTreeMap<String, BTreeMap<String, Rates>>,
    /// The POD fits per group.
    pub pod: BTreeMap<String, Pod>,
    /// The POD fits per sweep axis (issue 22): the pneumatic bench's parts of every band swept
    /// on that DOF (`pneumatic z sweeps`, ...).
    pub pod_by_sweep_dof: BTreeMap<String, Pod>,
    /// Attempts the job validation refused (and were drawn again), with the first reasons.
    pub refused_attempts: usize,
    /// A few of the reasons.
    pub refused_examples: Vec<String>,
    /// Draws refused `max_redraws + 1` times: not run.
    pub infeasible_draws: usize,
    /// Draws that failed to run (simulation or analysis error).
    pub failed_draws: usize,
    /// Their errors.
    pub failures: Vec<String>,
    /// Wall time of the whole study, in s.
    pub wall_time_s: f64,
    /// Every draw.
    pub runs: Vec<DrawResult>,
}

fn stratum(map: &mut BTreeMap<String, BTreeMap<String, Rates>>, dim: &str, groups: BTreeMap<String, Rates>) {
    map.insert(dim.to_string(), groups);
}

/// The report of a finished study.
pub fn report(
    spec: &StudySpec,
    seed: u64,
    requested: usize,
    results: Vec<DrawResult>,
    refused: Vec<String>,
    infeasible: usize,
    wall_time_s: f64,
) -> StudyReport {
    let all: Vec<&DrawResult> = results.iter().collect();
    let any = |_: &PartResult| true;
    let overall = rates(&all, &any);
    let mut strata = BTreeMap::new();
    let by = |key: &dyn Fn(&DrawResult) -> String| {
        let mut keys: Vec<String> = all.iter().map(|d| key(d)).collect();
        keys.sort();
        keys.dedup();
        keys.into_iter()
            .map(|k| {
                let sel: Vec<&DrawResult> = all.iter().copied().filter(|d| key(d) == k).collect();
                let r = rates(&sel, &any);
                (k, r)
            })
            .collect::<BTreeMap<_, _>>()
    };
    stratum(&mut strata, "sweep_dof", by(&|d| d.sweep_dof.to_string()));
    stratum(&mut strata, "noise", by(&|d| noise_label(d.noise_scale).to_string()));
    stratum(&mut strata, "baseline", by(&|d| d.baseline.label().to_string()));
    stratum(&mut strata, "bench", by(&|d| d.bench.to_string()));
    stratum(&mut strata, "sweep_law", by(&|d| d.law.to_string()));
    stratum(&mut strata, "amplitude", by(&|d| d.amplitude.to_string()));
    // Frequency band: part rates over the parts in the band, run rates over the draws with a
    // part in it; the rigid draws form their own group.
    let mut bands = BTreeMap::new();
    for b in 0..spec.freq_bands_hz.len() - 1 {
        let sel: Vec<&DrawResult> = all.iter().copied().filter(|d| d.parts.iter().any(|p| p.truth.band == Some(b))).collect();
        if !sel.is_empty() {
            bands.insert(spec.band_label(Some(b)), rates(&sel, &|p: &PartResult| p.truth.band == Some(b)));
        }
    }
    let rigid: Vec<&DrawResult> = all.iter().copied().filter(|d| d.parts.is_empty()).collect();
    if !rigid.is_empty() {
        bands.insert("rigid (no part)".into(), rates(&rigid, &any));
    }
    stratum(&mut strata, "freq_band", bands);
    // POD per bench and band, and at 1x noise.
    let mut pods = BTreeMap::new();
    let mut keyed: Vec<(String, bool, String, usize)> = Vec::new();
    for bench in ["pneumatic", "electric"] {
        for b in 0..spec.freq_bands_hz.len() - 1 {
            for one_x in [false, true] {
                let pts: Vec<(f64, bool)> = all
                    .iter()
                    .filter(|d| d.bench == bench && d.verdict.is_some() && (!one_x || d.noise_scale <= 1.0))
                    .flat_map(|d| d.parts.iter())
                    .filter(|p| p.truth.band == Some(b))
                    .map(|p| (p.truth.mass_kg, p.found))
                    .collect();
                if pts.is_empty() {
                    continue;
                }
                let key = format!("{bench} {}{}", spec.band_label(Some(b)), if one_x { " 1x noise" } else { "" });
                pods.insert(key.clone(), pod(&pts));
                keyed.push((key, one_x, bench.to_string(), b));
            }
        }
    }
    let a90_95_kg = pods.iter().map(|(k, p)| (k.clone(), p.a90_95_kg)).collect();
    let mut pod_by_sweep_dof = BTreeMap::new();
    for dof in hexbench_core::layout::DOF_NAMES {
        let pts: Vec<(f64, bool)> = all
            .iter()
            .filter(|d| d.bench == "pneumatic" && d.verdict.is_some() && d.sweep_dof == dof)
            .flat_map(|d| d.parts.iter())
            .map(|p| (p.truth.mass_kg, p.found))
            .collect();
        if !pts.is_empty() {
            pod_by_sweep_dof.insert(format!("pneumatic {dof} sweeps"), pod(&pts));
        }
    }
    // Parts at or above their (bench, band) group's a90/95.
    let mut above = (0usize, 0usize);
    for (key, one_x, bench, b) in &keyed {
        if *one_x {
            continue;
        }
        let Some(a) = pods.get(key).and_then(|p| p.a90_95_kg) else { continue };
        for d in all.iter().filter(|d| d.bench == bench.as_str() && d.verdict.is_some()) {
            for p in d.parts.iter().filter(|p| p.truth.band == Some(*b) && p.truth.mass_kg >= a) {
                above.1 += 1;
                above.0 += usize::from(p.found);
            }
        }
    }
    let one_x: Vec<&DrawResult> = all.iter().copied().filter(|d| d.noise_scale <= 1.0).collect();
    let failures: Vec<String> = results.iter().filter_map(|d| d.error.as_ref().map(|e| format!("draw {}: {e}", d.index))).collect();
    StudyReport {
        seed,
        draws_requested: requested,
        draws: overall.draws,
        rigid_runs: overall.rigid_runs,
        false_alarms: overall.false_alarms,
        fpr: overall.fpr.rate,
        fpr_upper95: overall.fpr.upper95,
        loose_parts: overall.loose_parts,
        found: overall.found,
        tpr: overall.tpr.rate,
        tpr_above_a90_95: Proportion::new(above.0, above.1),
        a90_95_kg,
        extra_findings_per_run: overall.extra_findings_per_run,
        median_freq_err_rel: overall.median_freq_err_rel,
        p95_freq_err_rel: overall.p95_freq_err_rel,
        location_right: overall.location_right,
        location_wrong: overall.location_wrong,
        location_unknown: overall.location_unknown,
        mass_within_20pct: overall.mass_within_20pct,
        mass_within_20pct_1x_noise: rates(&one_x, &any).mass_within_20pct,
        onset_right: overall.onset_right,
        false_onset: overall.false_onset,
        overall,
        strata,
        pod: pods,
        pod_by_sweep_dof,
        refused_attempts: refused.len(),
        refused_examples: refused.into_iter().take(10).collect(),
        infeasible_draws: infeasible,
        failed_draws: failures.len(),
        failures,
        wall_time_s,
        runs: results,
    }
}

/// Runs a whole study: `n` draws on up to `threads` threads; `done(result)` is called as each
/// draw finishes (from its worker thread).
pub fn run_study(
    spec: &StudySpec,
    seed: u64,
    n: usize,
    threads: usize,
    detect: &DetectConfig,
    done: &(dyn Fn(&DrawResult) + Sync),
) -> StudyReport {
    let t0 = Instant::now();
    enum Item {
        Ran(Box<DrawResult>, Vec<String>),
        Infeasible(Vec<String>),
    }
    let items = crate::regress::parallel(
        n,
        threads,
        None,
        &|i| match draw(spec, seed, i) {
            Ok(d) => {
                let r = run_draw(spec, &d, detect, None);
                Item::Ran(Box::new(r), d.refused)
            }
            Err(refused) => Item::Infeasible(refused),
        },
        &|_, item| {
            if let Item::Ran(r, _) = item {
                done(r);
            }
        },
    );
    let mut results = Vec::new();
    let mut refused = Vec::new();
    let mut infeasible = 0;
    for item in items {
        match item {
            Item::Ran(r, why) => {
                results.push(*r);
                refused.extend(why);
            }
            Item::Infeasible(why) => {
                infeasible += 1;
                refused.extend(why);
            }
        }
    }
    report(spec, seed, n, results, refused, infeasible, t0.elapsed().as_secs_f64())
}

fn pct(p: Option<f64>) -> String {
    p.map_or("n/a".into(), |x| format!("{:.1} %", x * 100.0))
}

fn prop(p: &Proportion) -> String {
    match (p.rate, p.lower95, p.upper95) {
        (Some(r), Some(lo), Some(hi)) => format!("{:.1} % [{:.1}, {:.1}] ({}/{})", r * 100.0, lo * 100.0, hi * 100.0, p.k, p.n),
        _ => "n/a (0)".into(),
    }
}

/// One line of the strata table.
fn rates_line(label: &str, r: &Rates) -> String {
    format!(
        "| {label} | {} | {} | {} | {} | {} / {} | {} | {} | {} | {} |\n",
        r.draws,
        prop(&r.fpr),
        prop(&r.tpr),
        r.extra_findings_per_run.map_or("n/a".into(), |x| format!("{x:.3}")),
        r.median_freq_err_rel.map_or("n/a".into(), |x| format!("{:.2} %", x * 100.0)),
        r.p95_freq_err_rel.map_or("n/a".into(), |x| format!("{:.2} %", x * 100.0)),
        prop(&r.location_right),
        prop(&r.location_unknown),
        prop(&r.mass_within_20pct),
        prop(&r.onset_right),
    )
}

/// The report as Markdown tables (what `hexbench study` prints).
pub fn table(r: &StudyReport) -> String {
    let mut s = String::new();
    s.push_str(&format!(
        "study: seed {}, {} draws ({} ran, {} infeasible after redraws, {} refused attempts redrawn, {} failed), {:.0} s\n\n",
        r.seed, r.draws_requested, r.draws, r.infeasible_draws, r.refused_attempts, r.failed_draws, r.wall_time_s
    ));
    s.push_str(&format!("false-alarm rate {} (upper 95 % {})\n", prop(&r.overall.fpr), pct(r.fpr_upper95)));
    s.push_str(&format!("detection rate {}\n", prop(&r.overall.tpr)));
    s.push_str(&format!("detection rate at or above a90/95 {}\n", prop(&r.tpr_above_a90_95)));
    s.push_str(&format!(
        "extra findings per run {}\nfrequency error median {}, 95th percentile {}\n",
        r.extra_findings_per_run.map_or("n/a".into(), |x| format!("{x:.3}")),
        r.median_freq_err_rel.map_or("n/a".into(), |x| format!("{:.2} %", x * 100.0)),
        r.p95_freq_err_rel.map_or("n/a".into(), |x| format!("{:.2} %", x * 100.0)),
    ));
    s.push_str(&format!(
        "location (found parts, against the reported 95 % intervals) right {}, wrong {}, unknown {}; right of those placed {}\nmass within 20 % {} (1x noise {})\nonset right {}; onset reported on a part loose from the start {}\n\n",
        prop(&r.location_right),
        prop(&r.location_wrong),
        prop(&r.location_unknown),
        prop(&r.overall.location_right_of_placed),
        prop(&r.mass_within_20pct),
        prop(&r.mass_within_20pct_1x_noise),
        prop(&r.onset_right),
        prop(&r.false_onset)
    ));
    s.insert_str(
        s.len() - 1,
        &format!(
            "confirmation measurements per run {}; findings not confirmed: {} matching no part (removed), {} a part's (lost)\n",
            r.overall.confirmations_per_run.map_or("n/a".into(), |x| format!("{x:.3}")),
            r.overall.unconfirmed_extra,
            r.overall.unconfirmed_parts
        ),
    );
    s.push_str("| stratum | draws | false alarms [95 %] | detected [95 %] | extra/run | freq err median / p95 | location right | location unknown | mass within 20 % | onset right |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|\n");
    s.push_str(&rates_line("all", &r.overall));
    for (dim, groups) in &r.strata {
        for (k, v) in groups {
            s.push_str(&rates_line(&format!("{dim}: {k}"), v));
        }
    }
    s.push_str("\n| POD group | parts | found | a90 | a90/95 | found at or above a90/95 |\n|---|---|---|---|---|---|\n");
    for (k, p) in r.pod.iter().chain(&r.pod_by_sweep_dof) {
        let kg = |x: Option<f64>| x.map_or("-".into(), |m| if m >= 10.0 { format!("{m:.0} kg") } else { format!("{:.0} g", m * 1000.0) });
        s.push_str(&format!(
            "| {k} | {} | {} | {} | {} | {} |\n",
            p.parts,
            p.hits,
            kg(p.a90_kg),
            if p.estimable { kg(p.a90_95_kg) } else { p.reason.clone().unwrap_or_default() },
            p.tpr_above_a90_95.as_ref().map_or("-".into(), prop),
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The draws of a seed do not depend on the order they are drawn in, and every draw
    /// validates; different seeds give different draws.
    #[test]
    fn draws_are_deterministic_and_valid() {
        let spec = StudySpec::default();
        let a: Vec<Draw> = (0..40).map(|i| draw(&spec, 5, i).unwrap()).collect();
        let b: Vec<Draw> = (0..40).rev().map(|i| draw(&spec, 5, i).unwrap()).collect();
        for (x, y) in a.iter().zip(b.iter().rev()) {
            assert_eq!(x.job.spec(), y.job.spec());
            assert_eq!(x.parts, y.parts);
        }
        let c = draw(&spec, 6, 0).unwrap();
        assert_ne!(c.job.spec(), a[0].job.spec());
        let rigid = a.iter().filter(|d| d.parts.is_empty()).count();
        assert!((8..=32).contains(&rigid), "{rigid} rigid of 40");
        for d in &a {
            for p in &d.parts {
                assert!(p.freq_hz >= 3.0 && p.freq_hz <= 17.0, "{p:?}");
                assert!(p.band.is_some());
            }
        }
    }

    #[test]
    fn a_rotational_sweep_moves_the_part() {
        // Roll about x moves a point at +y in z and a point at height in y.
        assert_eq!(coupling(3, [0.0, 0.1, 0.0]), [0.0, 0.0, 0.1]);
        assert_eq!(coupling(3, [0.0, 0.0, 0.05]), [0.0, -0.05, 0.0]);
        assert_eq!(coupling(5, [0.1, 0.0, 0.0]), [0.0, 0.1, 0.0]);
        assert_eq!(coupling(0, [0.3, 0.2, 0.1]), [1.0, 0.0, 0.0]);
        let spec = StudySpec::default();
        for i in 0..200 {
            let d = draw(&spec, 11, i).unwrap();
            let dof = hexbench_core::layout::DOF_NAMES.iter().position(|n| *n == d.sweep_dof).unwrap();
            for p in &d.parts {
                let c = coupling(dof, p.position_m);
                let best = p.loose_axes.iter().map(|a| c[AXES.iter().position(|x| x == a).unwrap()].abs()).fold(0.0, f64::max);
                assert!(dof < 3 && best == 1.0 || best >= spec.benches.pneumatic.min_lever_m - 1e-12, "draw {i}: {p:?} {}", d.sweep_dof);
            }
        }
    }

    #[test]
    fn crossing_times() {
        assert!((crossing_s(SweepLaw::Linear, 0.0, 18.0, 90.0, 9.0) - 45.0).abs() < 1e-12);
        assert!((crossing_s(SweepLaw::Logarithmic, 2.0, 8.0, 60.0, 4.0) - 30.0).abs() < 1e-12);
        assert!((sweep_hz_at(SweepLaw::Linear, 0.0, 18.0, 90.0, 45.0) - 9.0).abs() < 1e-12);
        assert!((sweep_hz_at(SweepLaw::Logarithmic, 2.0, 8.0, 60.0, 30.0) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn an_onset_is_observable_with_lead_and_with_the_sweep_near_the_part() {
        let mut t = truth(10.0, [0.0; 3]);
        assert_eq!(t.onset_observable(5.0, 0.6), None);
        // Loose at 40 s, sweep at 8 Hz (0.8 fn), crossing at 50 s: observable.
        (t.onset_s, t.onset_sweep_hz) = (Some(40.0), Some(8.0));
        assert_eq!(t.onset_observable(5.0, 0.6), Some(true));
        // 3 s before the crossing: too late to see it rigid at the part's frequency.
        t.onset_s = Some(47.0);
        assert_eq!(t.onset_observable(5.0, 0.6), Some(false));
        // Early, with the sweep at 2 Hz (0.2 fn): rigid and loose look the same.
        (t.onset_s, t.onset_sweep_hz) = (Some(10.0), Some(2.0));
        assert_eq!(t.onset_observable(5.0, 0.6), Some(false));
        assert_eq!(t.onset_observable(5.0, 0.0), Some(true));
        // A draw stored before the sweep frequency was recorded: the lead alone decides.
        t.onset_sweep_hz = None;
        assert_eq!(t.onset_observable(5.0, 0.6), Some(true));
    }

    fn truth(freq_hz: f64, position_m: [f64; 3]) -> PartTruth {
        PartTruth {
            mass_kg: 0.5,
            freq_hz,
            damping_ratio: 0.02,
            loose_axes: vec!["z".into()],
            position_m,
            onset_s: None,
            gap_m: None,
            crossing_s: 50.0,
            onset_sweep_hz: None,
            band: Some(1),
        }
    }

    #[test]
    fn judging_matches_nearest_and_counts_extras() {
        let spec = StudySpec::default();
        let base = crate::expect::tests::finding();
        let f = |hz: f64, region, az, mass| Finding {
            frequency_hz: hz,
            mass_kg: Some(mass),
            location: hexbench_analysis::Location {
                region,
                azimuth_deg: az,
                azimuth_std_err_deg: Some(10.0),
                offset_m: Some(0.1),
                offset_std_err_m: Some(0.01),
                reason: None,
            },
            ..base.clone()
        };
        let parts = [truth(11.0, [0.1, 0.0, 0.05]), truth(6.0, [0.0, 0.0, 0.05])];
        let findings = [f(11.1, Region::Offset, 15.0, 0.55), f(4.0, Region::Centre, 0.0, 0.5), f(10.8, Region::Offset, 0.0, 0.5)];
        let (r, extra) = judge(&spec, &parts, &findings);
        assert!(r[0].found && (r[0].freq_err_rel.unwrap() - 0.1 / 11.0).abs() < 1e-12);
        assert_eq!((r[0].location, r[0].mass_within_20pct), (Some(LocationScore::Right), Some(true)));
        assert!(!r[1].found);
        assert_eq!(extra, 2);
        let far = [f(11.0, Region::Offset, 90.0, 1.0)];
        let (r, _) = judge(&spec, &parts[..1], &far);
        assert_eq!((r[0].location, r[0].mass_within_20pct), (Some(LocationScore::Wrong), Some(false)));
        // An unknown place is unknown, with the detector's reason, not wrong.
        let unknown =
            [Finding { location: hexbench_analysis::Location::unknown("horizontal".into()), ..f(11.0, Region::Offset, 0.0, 0.5) }];
        let (r, _) = judge(&spec, &parts[..1], &unknown);
        assert_eq!((r[0].location, r[0].location_reason.as_deref()), (Some(LocationScore::Unknown), Some("horizontal")));
    }

    fn located(region: Region, offset_m: f64, se_m: f64, az_deg: f64, az_se_deg: f64) -> hexbench_analysis::Location {
        hexbench_analysis::Location {
            region,
            azimuth_deg: az_deg,
            azimuth_std_err_deg: Some(az_se_deg),
            offset_m: Some(offset_m),
            offset_std_err_m: Some(se_m),
            reason: None,
        }
    }

    #[test]
    fn location_is_scored_against_the_reported_intervals() {
        let at = |x: f64, y: f64| truth(11.0, [x, y, 0.05]);
        // Offset 0.10 +- 1.96 x 0.01 m: a part at 0.085 m is inside, one at 0.075 m outside.
        let loc = located(Region::Offset, 0.10, 0.01, 0.0, 5.0);
        assert_eq!(score_location(&loc, &at(0.085, 0.0)), LocationScore::Right);
        assert_eq!(score_location(&loc, &at(0.075, 0.0)), LocationScore::Wrong);
        // Azimuth 0 +- 1.96 x 5 deg: 9 deg off is right, 11 deg off is wrong.
        let r = 0.1;
        assert_eq!(score_location(&loc, &at(r * 9f64.to_radians().cos(), r * 9f64.to_radians().sin())), LocationScore::Right);
        assert_eq!(score_location(&loc, &at(r * 11f64.to_radians().cos(), r * 11f64.to_radians().sin())), LocationScore::Wrong);
        // A centre report (its interval [0, 0.004 + 0.0196] includes zero): right for a centre
        // part and one 2 cm off in any direction, wrong for one 3 cm off; no azimuth is judged.
        let centre = located(Region::Centre, 0.004, 0.01, 120.0, 180.0);
        assert_eq!(score_location(&centre, &at(0.0, 0.0)), LocationScore::Right);
        assert_eq!(score_location(&centre, &at(-0.02, 0.0)), LocationScore::Right);
        assert_eq!(score_location(&centre, &at(0.0, 0.03)), LocationScore::Wrong);
        // No fixed radius: an offset report of 1.5 cm +- 0.4 cm is right for a part 1.5 cm off,
        // wrong for a part at the centre.
        let near = located(Region::Offset, 0.015, 0.002, 90.0, 8.0);
        assert_eq!(score_location(&near, &at(0.0, 0.015)), LocationScore::Right);
        assert_eq!(score_location(&near, &at(0.0, 0.0)), LocationScore::Wrong);
        assert_eq!(score_location(&hexbench_analysis::Location::unknown("weak".into()), &at(0.0, 0.0)), LocationScore::Unknown);
    }
}
