//! Characterisation of each accepted fit: the plausibility rules (a last [`Rejection`]), then
//! its DOFs, legs, location, strength, mass, harmonic ratio and warnings ([`Characterised`]).

use super::band::band_edge_warning;
use super::comparison::Comparison;
use super::config::DetectConfig;
use super::deviation::{Deviation, Deviations, TINY};
use super::harmonics::harmonic_ratio;
use super::locate::{Component, LocateLimits, ResonantWrench, locate};
use super::report::{Finding, FindingKind, Location, Region, RejectedCandidate, Rejection};
use super::scan::ScanSet;
use super::verdict::logistic;
use crate::channels::{DOF_PITCH, DOF_ROLL, DOF_Z, LEG_CHANNELS, POSE_CHANNELS, WRENCH_CHANNELS, is_translation, wrench_channel};
use crate::error::Result;
use crate::hilbert::Instantaneous;
use crate::onset::PartSignature;
use crate::peaks::half_power_band;
use crate::resonance::{FitChannel, ResonanceFit, fit_at, shape_coefficient};
use crate::wrench::{BenchModel, PlatformReaction};
use rustfft::num_complex::Complex64;
use std::f64::consts::PI;
use std::ops::Range;

/// A finding with what the onset stage needs of it.
pub(super) struct Characterised {
    /// The finding (its `onset_s` is the onset stage's).
    pub finding: Finding,
    /// The part's model on the driven wrench, for the change-point onset (none without a
    /// bench model, and for a vanished resonance).
    pub signature: Option<PartSignature>,
    /// The linear resonance model does not fit it (see `max_residual_ratio`): no onset.
    pub misfit: bool,
}

/// The characterised findings and the fits rejected as implausible.
pub(super) struct Characterisation {
    pub found: Vec<Characterised>,
    pub rejected: Vec<RejectedCandidate>,
}

/// Characterises each of the accepted `fits` (in order).
pub(super) fn characterise(
    fits: &[ResonanceFit],
    devs: &Deviations,
    set: &ScanSet,
    cmp: &Comparison<'_>,
    driven_pose: &str,
    model: Option<&dyn BenchModel>,
    cfg: &DetectConfig,
) -> Result<Characterisation> {
    let ctx = Context::new(devs, set, cmp, driven_pose, model, cfg);
    let mut out = Characterisation { found: Vec::new(), rejected: Vec::new() };
    for fit in fits {
        match ctx.characterise(fit)? {
            Ok(c) => out.found.push(c),
            Err(reason) => out.rejected.push(RejectedCandidate::new(fit, reason)),
        }
    }
    Ok(out)
}

/// What every finding's characterisation reads.
struct Context<'c, 'b> {
    devs: &'c Deviations,
    set: &'c ScanSet,
    cmp: &'c Comparison<'b>,
    /// Index in `devs` of the driven DOF's wrench channel.
    driven_wrench: Option<usize>,
    /// The driven wrench's coefficient is the part's mass: a translational sweep with a bench
    /// model (a rotational one gives an apparent inertia, kg m^2, not reported as a mass).
    driven_mass: Option<usize>,
    /// Index in `devs` of the driven pose channel.
    driven_pose_index: Option<usize>,
    /// What the bench model says of the platform (none without a model).
    platform: Option<Platform>,
    cfg: &'c DetectConfig,
}

/// What location needs of the bench's platform.
#[derive(Clone, Copy)]
struct Platform {
    /// Radius of its top, in m.
    radius_m: f64,
    /// Its own reaction, when the bench model knows it.
    reaction: Option<PlatformReaction>,
}

impl<'c, 'b> Context<'c, 'b> {
    fn new(
        devs: &'c Deviations,
        set: &'c ScanSet,
        cmp: &'c Comparison<'b>,
        driven_pose: &str,
        model: Option<&dyn BenchModel>,
        cfg: &'c DetectConfig,
    ) -> Self {
        let driven_wrench = devs.index(&wrench_channel(driven_pose));
        let driven_mass = driven_wrench.filter(|_| is_translation(driven_pose));
        let platform = model.map(|m| Platform { radius_m: m.platform_radius_m(), reaction: m.platform_reaction() });
        let driven_pose_index = devs.index(driven_pose);
        Self { devs, set, cmp, driven_wrench, driven_mass, driven_pose_index, platform, cfg }
    }

    /// One fit: every channel refitted at its `(fn, zeta)`, the plausibility rules, then the
    /// finding. The outer error is a failed computation, the inner one a rejection.
    fn characterise(&self, fit: &ResonanceFit) -> Result<std::result::Result<Characterised, Rejection>> {
        let (devs, cfg, freq) = (self.devs, self.cfg, &self.devs.freq);
        // Direction from the physical sign of the driven channel's coefficient. Both the
        // apparent mass (c = m) and the driven pose deviation (c = w^2 m / Z_servo) have a
        // positive real coefficient for a new resonance.
        let vanished = self.set.driven.map_or(1.0, |d| fit.channels[d].c0.re) < 0.0;
        let (fn_hz, zeta, window) = (fit.frequency_hz, fit.damping_ratio, fit.window.clone());
        // All channels at the final (fn, zeta).
        let all: Vec<FitChannel> = devs.list.iter().map(|d| FitChannel { y: d.y(vanished), weight: &d.weight }).collect();
        let Some(full) = fit_at(freq, &all, fn_hz, zeta, window.clone())? else {
            return Ok(Err(Rejection::Degenerate));
        };
        if let Some(reason) = broad_trend(zeta, cfg).or_else(|| below_min_mass(&full, self.driven_mass, cfg)) {
            return Ok(Err(reason));
        }
        let strongest = strongest_channel(devs, &full);
        let sd = &devs.list[strongest];
        let misfit = fit.residual_ratio > cfg.max_residual_ratio;
        let (half_power_damping_ratio, half_power_warning) = half_power_check(sd, &full.channels[strongest], freq, fit, vanished, cfg);
        let mut warnings = Vec::new();
        warnings.extend(band_edge_warning(fn_hz, zeta, [freq[0], freq[freq.len() - 1]], &cfg.fit));
        if misfit {
            warnings.push(misfit_warning(fit.residual_ratio));
        }
        warnings.extend(half_power_warning);
        warnings.extend(sweep_rate_warning(&self.cmp.band.inst, self.cmp.sample_rate_hz(), fn_hz, zeta));
        let harmonic_ratio = harmonic_ratio(
            self.cmp.run.harmonic_series(),
            self.cmp.baselines[0].prepared.harmonic_series(),
            &self.cmp.band.inst,
            self.cmp.sample_rate_hz(),
            self.cmp.stages.fir,
            fn_hz,
            zeta,
        )?;
        let (mass_kg, mass_std_err_kg) = self.mass(fn_hz, zeta, window.clone(), vanished)?;
        let finding = Finding {
            frequency_hz: fn_hz,
            strength_db: 20.0 * strength(sd, freq, fn_hz, zeta, vanished).max(TINY).log10(),
            damping_ratio: zeta,
            half_power_damping_ratio,
            mass_kg,
            mass_std_err_kg,
            dofs: self.significant_dofs(&full),
            legs: self.significant_legs(&full),
            location: self.location(fn_hz, zeta, window)?,
            onset_s: None,
            harmonic_ratio,
            nonlinear: harmonic_ratio > cfg.nonlinear_threshold || misfit,
            kind: if vanished { FindingKind::Vanished } else { FindingKind::New },
            confidence: logistic(fit.snr, cfg.min_snr),
            snr: fit.snr,
            strongest_channel: sd.name.clone(),
            warnings,
            confirmation: None,
        };
        let signature = self.driven_wrench.filter(|_| !vanished).map(|dw| PartSignature { fn_hz, zeta, c0: full.channels[dw].c0 });
        Ok(Ok(Characterised { finding, signature, misfit }))
    }

    /// Whether channel `i`'s coefficient is significant (`coefficient_sigma`).
    fn significant(&self, full: &ResonanceFit, i: usize) -> bool {
        full.channels[i].significance() > self.cfg.coefficient_sigma
    }

    /// Pose DOFs whose pose or wrench channel has a significant coefficient.
    fn significant_dofs(&self, full: &ResonanceFit) -> Vec<String> {
        let sig = |name: &str| self.devs.index(name).is_some_and(|i| self.significant(full, i));
        POSE_CHANNELS.iter().zip(WRENCH_CHANNELS).filter(|(p, w)| sig(p) || sig(w)).map(|(p, _)| p.to_string()).collect()
    }

    /// 1-based legs whose channel has a significant coefficient.
    fn significant_legs(&self, full: &ResonanceFit) -> Vec<u8> {
        LEG_CHANNELS
            .iter()
            .enumerate()
            .filter(|(_, l)| self.devs.index(l).is_some_and(|i| self.significant(full, i)))
            .map(|(k, _)| k as u8 + 1)
            .collect()
    }

    /// The part's place. With a bench model: from the moments of its resonant wrench
    /// ([`locate`]), the six wrench DOFs' raw apparent-mass differences fitted at `(fn, zeta)`,
    /// with their standard errors from the noise model. Without one, from the pose's z, roll and
    /// pitch ([`Context::pose_direction`]: a direction only, no offset).
    fn location(&self, fn_hz: f64, zeta: f64, window: Range<usize>) -> Result<Location> {
        let Some(platform) = self.platform else {
            return self.pose_direction(fn_hz, zeta, window);
        };
        let idx: Option<Vec<usize>> = WRENCH_CHANNELS.iter().map(|n| self.devs.index(n)).collect();
        let Some(idx) = idx else {
            return Ok(Location::unknown("the wrench of every DOF is needed to place the part".into()));
        };
        let list = &self.devs.list;
        let corrected = platform.reaction.and_then(|r| self.part_wrench(&idx, &r));
        let ch: Vec<FitChannel> = match &corrected {
            Some(c) => c.iter().map(|(y, w)| FitChannel { y, weight: w }).collect(),
            None => idx.iter().map(|&i| FitChannel { y: &list[i].raw, weight: &list[i].weight }).collect(),
        };
        let Some(lf) = fit_at(&self.devs.freq, &ch, fn_hz, zeta, window)? else {
            return Ok(Location::unknown("the wrench cannot be fitted at the part's frequency".into()));
        };
        let comp = |k: usize| Component { c: lf.channels[k].c0, std_err: lf.channels[k].c0_std_err };
        let rw = ResonantWrench { force: [comp(0), comp(1), comp(2)], moment: [comp(3), comp(4), comp(5)] };
        Ok(locate(
            &rw,
            &LocateLimits {
                platform_radius_m: platform.radius_m,
                min_force_sigma: self.cfg.coefficient_sigma,
                std_err_floor_m: self.cfg.location_floor_m,
            },
        ))
    }

    /// The part's own wrench as apparent-mass differences per DOF, with fit weights: the
    /// actuators' `Delta A_act` (wrench channels `idx`) less the platform's own reaction to its
    /// changed motion, `Z(w) Delta(q / q_d)` (`q` the pose channels, `q_d` the driven one; see
    /// [`PlatformReaction`]). The noise of the pose ratios adds `|Z|^2 var(q) / |q_d|^2` to each
    /// channel's variance. `None` without every pose channel.
    fn part_wrench(&self, idx: &[usize], reaction: &PlatformReaction) -> Option<Vec<(Vec<Complex64>, Vec<f64>)>> {
        let list = &self.devs.list;
        let d = self.driven_pose_index?;
        let pose: Option<Vec<usize>> = POSE_CHANNELS.iter().map(|n| self.devs.index(n)).collect();
        let pose = pose?;
        let n = self.devs.freq.len();
        let mut out: Vec<(Vec<Complex64>, Vec<f64>)> =
            idx.iter().map(|&i| (list[i].raw.clone(), list[i].weight.iter().map(|w| 1.0 / w.max(TINY)).collect())).collect();
        for j in 0..n {
            let z = reaction.apparent_mass(self.devs.freq[j]);
            let (rd, bd) = (list[d].h_run[j], list[d].h_base[j]);
            if rd.norm() <= TINY || bd.norm() <= TINY {
                continue;
            }
            for (c, &p) in pose.iter().enumerate() {
                if p == d {
                    continue;
                }
                let dg = list[p].h_run[j] / rd - list[p].h_base[j] / bd;
                // The pose channel's noise in its own deviation's unit (an inverse-FRF difference
                // for a coupled channel: back to an FRF difference by |H_base|^2).
                let sigma = list[p].curves.noise_sigma[j] * if list[p].coupled { list[p].h_base[j].norm_sqr() } else { 1.0 };
                let var_g = (sigma / bd.norm()).powi(2);
                for (k, (y, var)) in out.iter_mut().enumerate() {
                    y[j] -= z[(k, c)] * dg;
                    var[j] += z[(k, c)].norm_sqr() * var_g;
                }
            }
        }
        for (_, var) in out.iter_mut() {
            for v in var.iter_mut() {
                *v = 1.0 / v.max(TINY);
            }
        }
        Some(out)
    }

    /// Without a bench model: the direction from the raw pose deviations of z, roll and pitch
    /// (`x ~ -pitch / z`, `y ~ roll / z`, not in m), offset when roll or pitch is significant.
    fn pose_direction(&self, fn_hz: f64, zeta: f64, window: Range<usize>) -> Result<Location> {
        let [z, r, p] = [DOF_Z, DOF_ROLL, DOF_PITCH].map(|k| self.devs.index(POSE_CHANNELS[k]));
        let raw_fit = match (z, r, p) {
            (Some(z), Some(r), Some(p)) => {
                let list = &self.devs.list;
                let ch: Vec<FitChannel> = [z, r, p].iter().map(|&i| FitChannel { y: &list[i].raw, weight: &list[i].weight }).collect();
                fit_at(&self.devs.freq, &ch, fn_hz, zeta, window)?
            }
            _ => None,
        };
        let Some(lf) = raw_fit else {
            return Ok(Location::unknown("no pose z, roll and pitch to place the part".into()));
        };
        let (cz, cr, cp) = (lf.channels[0], lf.channels[1], lf.channels[2]);
        let x = -(cp.c0 / cz.c0).re;
        let y = (cr.c0 / cz.c0).re;
        let offset = cr.significance().max(cp.significance()) > self.cfg.coefficient_sigma;
        Ok(Location {
            region: if offset { Region::Offset } else { Region::Centre },
            azimuth_deg: if offset { y.atan2(x).to_degrees() } else { 0.0 },
            azimuth_std_err_deg: None,
            offset_m: None,
            offset_std_err_m: None,
            reason: None,
        })
    }

    /// The reported mass and its standard error: the coefficient of the part's own shape alone
    /// (`b0 + m D`; see [`shape_coefficient`]) in the driven wrench. The full model's `c0`
    /// trades against its slope term and scatters several times more (at 10x sensor noise,
    /// 0.10-0.67 kg for 0.5 kg at 6 Hz, against 0.41-0.51 kg). Its standard error is complex
    /// (`E |m - m^|^2`); the real part carries half of it.
    fn mass(&self, fn_hz: f64, zeta: f64, window: Range<usize>, vanished: bool) -> Result<(Option<f64>, Option<f64>)> {
        let mass = match self.driven_mass {
            Some(i) => {
                let d = &self.devs.list[i];
                shape_coefficient(&self.devs.freq, &FitChannel { y: d.y(vanished), weight: &d.weight }, fn_hz, zeta, window)?
            }
            None => None,
        };
        Ok(match mass {
            Some((c, se)) => (Some(c.re.abs()), Some(se / std::f64::consts::SQRT_2)),
            None => (None, None),
        })
    }
}

/// Plausibility rule: a best fit at the edge of the damping search (0.95 `zeta_max`) is a
/// broad trend, not a resonance.
pub(super) fn broad_trend(zeta: f64, cfg: &DetectConfig) -> Option<Rejection> {
    (zeta >= cfg.fit.zeta_max * 0.95).then_some(Rejection::BroadTrend { zeta_max: cfg.fit.zeta_max })
}

/// Plausibility rule: an apparent mass below the bench's resolution (`min_part_mass_kg`) is not
/// a part. It reads the full model's coefficient in the driven wrench `driven_mass` (it also
/// absorbs a slope the part's shape lacks); without one (no bench model, a rotational sweep)
/// every fit passes.
pub(super) fn below_min_mass(full: &ResonanceFit, driven_mass: Option<usize>, cfg: &DetectConfig) -> Option<Rejection> {
    let mass_kg = full.channels[driven_mass?].c0.re.abs();
    (mass_kg < cfg.min_part_mass_kg).then_some(Rejection::BelowMinMass { mass_kg, min_part_mass_kg: cfg.min_part_mass_kg })
}

/// The channel with the most significant coefficient among those the baseline moves and the
/// wrench DOFs (the last of equals; 0 if none).
fn strongest_channel(devs: &Deviations, full: &ResonanceFit) -> usize {
    let list = &devs.list;
    (0..list.len())
        .filter(|&i| list[i].coupled || list[i].wrench)
        .max_by(|&a, &b| full.channels[a].significance().total_cmp(&full.channels[b].significance()))
        .unwrap_or(0)
}

/// The largest `|H_run| / |H_base|` (inverse for a vanished resonance) of channel `sd` over
/// the half-power band `fn (1 +- zeta)`, or at the grid point nearest `fn` when the band holds
/// none.
fn strength(sd: &Deviation, freq: &[f64], fn_hz: f64, zeta: f64, vanished: bool) -> f64 {
    let band_pts: Vec<usize> = (0..freq.len()).filter(|&j| (freq[j] - fn_hz).abs() <= zeta * fn_hz).collect();
    let nearest = (0..freq.len()).min_by(|&a, &b| (freq[a] - fn_hz).abs().total_cmp(&(freq[b] - fn_hz).abs())).unwrap_or(0);
    let pts = if band_pts.is_empty() { vec![nearest] } else { band_pts };
    pts.iter()
        .map(|&j| {
            let r = sd.h_run[j].norm() / sd.h_base[j].norm().max(TINY);
            if vanished { 1.0 / r.max(TINY) } else { r }
        })
        .fold(0.0f64, f64::max)
}

/// The half-power damping of the deviation peak `|y - b0|` of the strongest channel `sd` (its
/// coefficients `cf`) in the fit window, when resolvable, and a warning when it differs from
/// the fitted damping by more than 30 %.
fn half_power_check(
    sd: &Deviation,
    cf: &crate::resonance::ChannelFit,
    freq: &[f64],
    fit: &ResonanceFit,
    vanished: bool,
    cfg: &DetectConfig,
) -> (Option<f64>, Option<String>) {
    let (fn_hz, zeta, window) = (fit.frequency_hz, fit.damping_ratio, fit.window.clone());
    let ys = sd.y(vanished);
    let mag = resonance_magnitude(&ys[window.clone()], &freq[window.clone()], fn_hz, cf);
    let wf: Vec<f64> = freq[window].to_vec();
    let local_peak = (0..mag.len())
        .filter(|&k| (wf[k] - fn_hz).abs() <= 0.5 * zeta * fn_hz + 2.0 * cfg.grid_step_rel * fn_hz)
        .max_by(|&a, &b| mag[a].total_cmp(&mag[b]));
    let hp = local_peak
        .and_then(|k| half_power_band(&wf, &mag, k))
        .filter(|h| (h.f2_hz - h.f1_hz) >= 3.0 * cfg.grid_step_rel * fn_hz)
        .map(|h| h.damping_ratio);
    let warning = hp
        .filter(|h| (h - zeta).abs() > 0.3 * zeta)
        .map(|h| format!("half-power damping {h:.4} differs from fitted {zeta:.4} (noisy or distorted peak)"));
    (hp, warning)
}

/// The resonance's own magnitude in a fit window: `|y - b0|` with the coefficient's variation
/// across the window, `|c0 + c1 t| / |c0|` (`t = (f - fn) / fn`), divided out. The bench's
/// response changes through the part's band (on a compliant platform, its coupled modes), so
/// the coefficient's slope would skew the peak and its half-power band would not be the
/// resonance's. Where `|c0 + c1 t|` falls below a tenth of `|c0|` the point is left as it is.
fn resonance_magnitude(ys: &[Complex64], freq: &[f64], fn_hz: f64, cf: &crate::resonance::ChannelFit) -> Vec<f64> {
    let c0 = cf.c0.norm();
    ys.iter()
        .zip(freq)
        .map(|(y, f)| {
            let c = (cf.c0 + cf.c1 * ((f - fn_hz) / fn_hz)).norm();
            let m = (y - cf.b0).norm();
            if c > 0.1 * c0 { m * c0 / c } else { m }
        })
        .collect()
}

/// The warning of a fit the linear resonance model does not fit.
fn misfit_warning(residual_ratio: f64) -> String {
    format!(
        "the linear resonance model does not fit (residual {residual_ratio:.1} x the noise): a non-linear part (clearance, rattle) or a changed bench; frequency and damping are those of the best linear fit, and no onset is estimated"
    )
}

/// The warning of a sweep that passes the resonance `(fn, zeta)` faster than its build-up
/// time (from the reference's instantaneous frequency `inst` at `fs` Hz, within 5 % of `fn`).
fn sweep_rate_warning(inst: &Instantaneous, fs: f64, fn_hz: f64, zeta: f64) -> Option<String> {
    let near = |i: &usize| (inst.freq_hz[*i] - fn_hz).abs() <= 0.05 * fn_hz;
    let a = (0..inst.freq_hz.len()).find(near)?;
    let b = (0..inst.freq_hz.len()).rev().find(near)?;
    if b <= a {
        return None;
    }
    let rate = ((inst.freq_hz[b] - inst.freq_hz[a]) / ((b - a) as f64 / fs)).abs();
    let cross = 2.0 * zeta * fn_hz / rate.max(1e-12);
    let build = 1.0 / (2.0 * zeta * PI * fn_hz);
    (cross < build).then(|| {
        format!(
            "sweep too fast at {fn_hz:.2} Hz: crosses the half-power band in {cross:.2} s, build-up time {build:.2} s; the tracked peak is under-measured"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::resonance::ChannelFit;
    use rustfft::num_complex::Complex64;

    /// A fit whose channel `k` has the coefficient `c0[k]`.
    fn full(c0: &[f64]) -> ResonanceFit {
        let ch = |c: f64| ChannelFit {
            c0: Complex64::new(c, 0.0),
            c1: Complex64::new(0.0, 0.0),
            b0: Complex64::new(0.0, 0.0),
            c0_std_err: 0.01,
            explained: 0.0,
        };
        ResonanceFit {
            frequency_hz: 11.0,
            damping_ratio: 0.02,
            window: 0..10,
            channels: c0.iter().map(|&c| ch(c)).collect(),
            glrt: 100.0,
            dof: 4.0,
            snr: 20.0,
            residual: 0.0,
            residual_ratio: 1.0,
        }
    }

    #[test]
    fn the_coefficient_slope_is_divided_out_of_the_half_power_band() {
        // y = b0 + (c0 + c1 t) D(f) at 11 Hz, zeta 0.02, with a steep slope c1 = 20 c0 (the
        // coefficient changes by +-80 % across the half-power band): the plain |y - b0| is
        // skewed, its half-power damping more than 30 % off (the warning's threshold); divided
        // by |c0 + c1 t| / |c0| it is |c0 D|, whose half-power damping is zeta.
        let (fn_hz, zeta) = (11.0, 0.02);
        let cf = ChannelFit {
            c0: Complex64::new(0.5, 0.1),
            c1: Complex64::new(10.0, 2.0),
            b0: Complex64::new(0.3, -0.2),
            c0_std_err: 0.01,
            explained: 0.0,
        };
        let freq: Vec<f64> = (0..400).map(|k| 10.0 + k as f64 * 0.005).collect();
        let ys: Vec<Complex64> = freq
            .iter()
            .map(|&f| cf.b0 + (cf.c0 + cf.c1 * ((f - fn_hz) / fn_hz)) * crate::resonance::resonance_shape(f, fn_hz, zeta))
            .collect();
        let band = |mag: &[f64]| {
            let k = (0..mag.len()).max_by(|&a, &b| mag[a].total_cmp(&mag[b])).unwrap();
            crate::peaks::half_power_band(&freq, mag, k).unwrap().damping_ratio
        };
        let plain: Vec<f64> = ys.iter().map(|y| (y - cf.b0).norm()).collect();
        let fixed = resonance_magnitude(&ys, &freq, fn_hz, &cf);
        let (z_plain, z_fixed) = (band(&plain), band(&fixed));
        assert!((z_plain - zeta).abs() > 0.3 * zeta, "plain {z_plain}");
        assert!((z_fixed - zeta).abs() < 0.02 * zeta, "fixed {z_fixed}");
        // Pointwise, except where |c0 + c1 t| < |c0| / 10 (left as it is).
        for (m, f) in fixed.iter().zip(&freq) {
            if (cf.c0 + cf.c1 * ((f - fn_hz) / fn_hz)).norm() > 0.1 * cf.c0.norm() {
                assert!((m - cf.c0.norm() * crate::resonance::resonance_shape(*f, fn_hz, zeta).norm()).abs() < 1e-9, "{f} Hz");
            }
        }
    }

    /// The strength by hand: the largest `|H_run| / |H_base|` over the half-power band, its
    /// inverse for a vanished resonance, and the grid point nearest `fn` when the band holds
    /// no point (11.0 Hz for 11.2 Hz, not the grid's first point).
    #[test]
    fn strength_by_hand() {
        let freq = [10.0, 10.5, 11.0, 11.5, 12.0];
        let n = freq.len();
        let curves = crate::ChannelCurves {
            name: "z".into(),
            coupled: false,
            run_magnitude: vec![0.0; n],
            baseline_magnitude: vec![0.0; n],
            ratio_magnitude: vec![0.0; n],
            band_lower: None,
            band_upper: None,
            noise_sigma: vec![0.0; n],
        };
        let sd = Deviation {
            name: "z".into(),
            coupled: false,
            wrench: false,
            y_new: vec![Complex64::new(0.0, 0.0); n],
            y_van: vec![Complex64::new(0.0, 0.0); n],
            raw: vec![Complex64::new(0.0, 0.0); n],
            weight: vec![1.0; n],
            h_run: [2.0, 3.0, 5.0, 7.0, 11.0].iter().map(|&r| Complex64::new(0.0, r)).collect(),
            h_base: vec![Complex64::new(1.0, 0.0); n],
            curves,
        };
        // Half-power band 11.2 Hz +- 5 %: 11.0 and 11.5 Hz.
        assert_eq!(strength(&sd, &freq, 11.2, 0.05, false), 7.0);
        assert_eq!(strength(&sd, &freq, 11.2, 0.05, true), 1.0 / 5.0);
        // +- 0.1 %: no grid point; the nearest is 11.0 Hz.
        assert_eq!(strength(&sd, &freq, 11.2, 0.001, false), 5.0);
    }

    #[test]
    fn a_fit_at_the_edge_of_the_damping_search_is_a_broad_trend() {
        let cfg = DetectConfig::default();
        assert_eq!(broad_trend(0.19, &cfg), Some(Rejection::BroadTrend { zeta_max: 0.2 }));
        assert_eq!(broad_trend(0.1, &cfg), None);
    }

    #[test]
    fn an_apparent_mass_below_the_resolution_is_not_a_part() {
        let cfg = DetectConfig::default();
        // Channel 1 is the driven wrench: -0.01 kg (magnitude below 20 g).
        assert_eq!(
            below_min_mass(&full(&[3.0, -0.01]), Some(1), &cfg),
            Some(Rejection::BelowMinMass { mass_kg: 0.01, min_part_mass_kg: 0.02 })
        );
        assert_eq!(below_min_mass(&full(&[3.0, 0.5]), Some(1), &cfg), None);
        // No driven mass (pose only, or a rotational sweep): nothing to judge.
        assert_eq!(below_min_mass(&full(&[0.001]), None, &cfg), None);
    }

    /// The build-up check by hand: a part at 5 Hz with 1 % damping builds up in
    /// `1 / (2 pi 5 0.01) = 3.18 s` and has a half-power band `2 zeta fn = 0.1 Hz` wide. A
    /// linear sweep at 0.025 Hz/s crosses it in 4 s (no warning), at 0.05 Hz/s in 2 s (warned).
    #[test]
    fn sweep_rate_warning_by_hand() {
        let fs = 100.0;
        let ramp = |rate: f64| {
            let freq_hz: Vec<f64> = (0..(400.0 * fs) as usize).map(|i| 1.0 + rate * i as f64 / fs).collect();
            let n = freq_hz.len();
            Instantaneous { envelope: vec![1.0; n], phase_rad: vec![0.0; n], freq_hz, phasor: vec![Complex64::new(1.0, 0.0); n] }
        };
        assert_eq!(sweep_rate_warning(&ramp(0.025), fs, 5.0, 0.01), None);
        let w = sweep_rate_warning(&ramp(0.05), fs, 5.0, 0.01).unwrap();
        assert!(w.starts_with("sweep too fast at 5.00 Hz: crosses the half-power band in 2.00 s, build-up time 3.18 s"), "{w}");
        // A sweep that never comes within 5 % of the part: no warning.
        assert_eq!(sweep_rate_warning(&ramp(0.001), fs, 8.0, 0.01), None);
    }
}
