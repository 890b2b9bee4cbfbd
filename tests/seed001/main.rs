//! Seed 001 reproduced (issue 2's acceptance): the FFT of the *measured* z of configs 1-3,
//! divided by config 0's, shows the loose part's signature, and the part's frequency
//! estimated from it is within 2 % of 11, 11 and 6 Hz. A plain rustfft spectrum, no
//! analysis crate: this pins the simulator.
//!
//! On the default bench (the `seed001-fig5` preset) it is the paper's Fig. 5 peak, asserted
//! below with its sign and place (issue 23; the numbers and the picture: `examples/fig5.rs`,
//! README "Seed 001's Fig. 5"). On the stiff `damped-servo` preset (the default before issue
//! 23) it is a dip at the part's frequency with a small peak below it, also asserted.

use std::sync::OnceLock;

use hexbench_sim::{JobSpec, RunOutput};
use rustfft::num_complex::Complex64;

mod fig5;
use fig5::{case, smooth, spectrum};

/// The bench of the dip checks: the stiff, damped servo.
fn servo() -> serde_json::Value {
    serde_json::json!({"model": "pneumatic", "preset": "damped-servo"})
}

/// A catalog case's job on the `damped-servo` preset.
fn servo_case(name: &str) -> JobSpec {
    let mut v = serde_json::to_value(case(name)).unwrap();
    v["bench"] = servo();
    serde_json::from_value(v).unwrap()
}

fn run(name: &str) -> RunOutput {
    servo_case(name).validate().unwrap().run(&mut |_| true).unwrap()
}

struct Spectra {
    df: f64,
    z: Vec<Complex64>,
    pitch: Vec<Complex64>,
    cmd: Vec<Complex64>,
}

fn spectra(name: &str) -> Spectra {
    let out = run(name);
    let get = |n: &str| &out.channel(n).unwrap().samples;
    let z = get("z");
    Spectra { df: out.sample_rate_hz / z.len() as f64, z: spectrum(z), pitch: spectrum(get("pitch")), cmd: spectrum(get("cmd_z")) }
}

fn baseline() -> &'static Spectra {
    static B: OnceLock<Spectra> = OnceLock::new();
    B.get_or_init(|| spectra("seed001-config0"))
}

/// `D(f) = w^2 / (wn^2 - w^2 + 2 i zeta wn w)`: the resonance shape of a base-excited part.
fn shape(f: f64, fn_hz: f64, zeta: f64) -> Complex64 {
    let (w, wn) = (f, fn_hz);
    Complex64::new(w * w, 0.0) / Complex64::new(wn * wn - w * w, 2.0 * zeta * wn * w)
}

/// Estimates the part's frequency from the complex ratio `R = Z_run / Z_base`: under
/// position control with a rigid-model feed-forward, `1/R - 1 = c D(f)` with a complex `c`
/// (the part's extra apparent mass over the loop's dynamic stiffness). Grid search over
/// (fn, zeta) with the closed-form least-squares `c`; returns (fn, zeta, |c|).
fn fit_pair(f: &[f64], r: &[Complex64], lo: f64, hi: f64) -> (f64, f64, f64) {
    let y: Vec<Complex64> = r.iter().map(|r| r.inv() - 1.0).collect();
    let mut best = (f64::INFINITY, 0.0, 0.0, 0.0);
    let mut fn_hz = lo;
    while fn_hz < hi {
        for k in 0..40 {
            let zeta = 0.004 * 1.12f64.powi(k);
            let d: Vec<Complex64> = f.iter().map(|&fi| shape(fi, fn_hz, zeta)).collect();
            let num: Complex64 = d.iter().zip(&y).map(|(d, y)| d.conj() * y).sum();
            let den: f64 = d.iter().map(|d| d.norm_sqr()).sum();
            let c = num / den;
            let res: f64 = d.iter().zip(&y).map(|(d, y)| (y - c * d).norm_sqr()).sum();
            if res < best.0 {
                best = (res, fn_hz, zeta, c.norm());
            }
        }
        fn_hz *= 1.0005;
    }
    (best.1, best.2, best.3)
}

/// Checks one configuration; returns (estimated fn, signature over ripple).
fn check(name: &str, expect_hz: f64) -> (f64, f64) {
    let base = baseline();
    let run = spectra(name);
    let (lo, hi) = (expect_hz * 0.6, (expect_hz * 1.4).min(16.5));
    let mut f = Vec::new();
    let mut r = Vec::new();
    let mut outside = Vec::new();
    for k in 1..run.z.len() {
        let fk = k as f64 * run.df;
        if !(2.5..16.5).contains(&fk) {
            continue;
        }
        let rk = run.z[k] / base.z[k];
        if fk > lo && fk < hi {
            f.push(fk);
            r.push(rk);
        } else {
            outside.push(rk);
        }
    }
    let ripple: Vec<f64> = smooth(&outside).iter().map(|r| (r.norm() - 1.0).abs()).collect();
    let mut ripple = ripple;
    let (fn_hz, zeta, c) = fit_pair(&f, &r, lo, hi);
    // Peak, dip and ripple are read on the ratio averaged over 7 bins (0.08 Hz, well inside the
    // part's half-power band), which keeps per-bin noise from posing as ripple.
    let mag: Vec<f64> = smooth(&r).iter().map(|r| r.norm()).collect();
    // The signature: a peak just below the fitted frequency and a dip just above.
    let extreme = |lo: f64, hi: f64, pick_max: bool| {
        f.iter().zip(&mag).filter(|(fi, _)| **fi >= lo && **fi <= hi).fold(
            (0.0, if pick_max { 0.0 } else { f64::INFINITY }),
            |a, (fi, m)| {
                if (pick_max && *m > a.1) || (!pick_max && *m < a.1) { (*fi, *m) } else { a }
            },
        )
    };
    let (f_max, max) = extreme(0.85 * fn_hz, fn_hz, true);
    let (f_min, min) = extreme(fn_hz, 1.15 * fn_hz, false);
    ripple.sort_by(f64::total_cmp);
    let ripple_p95 = ripple[ripple.len() * 95 / 100];
    let signature = (max - 1.0).max(1.0 - min);
    println!(
        "{name}: |R| peak {:+.2} % at {:.2} Hz, dip {:+.2} % at {:.2} Hz; fitted fn = {fn_hz:.3} Hz (zeta {zeta:.3}, |c| {c:.4}); \
         ripple (95th percentile of ||R|-1| outside the signature band) {:.3} %, signature/ripple = {:.1}",
        (max - 1.0) * 100.0,
        f_max,
        (min - 1.0) * 100.0,
        f_min,
        ripple_p95 * 100.0,
        signature / ripple_p95
    );
    assert!(f_max < f_min, "{name}: the peak must lie below the dip");
    assert!(max > 1.0 && min < 1.0, "{name}: a peak above and a dip below 1");
    assert!((fn_hz - expect_hz).abs() < 0.02 * expect_hz, "{name}: fitted {fn_hz} Hz, expected {expect_hz} Hz within 2 %");
    assert!(signature > 5.0 * ripple_p95, "{name}: the signature must stand above the ripple and noise");
    (fn_hz, signature / ripple_p95)
}

#[test]
fn damped_servo_config1_centre_11_hz() {
    check("seed001-config1", 11.0);
}

#[test]
fn damped_servo_config2_corner_11_hz_also_in_pitch() {
    check("seed001-config2", 11.0);
    // The part at +x moves in z: its reaction is a pitch moment. The pitch response per unit
    // z command changes against config 0 most at the part's frequency.
    let base = baseline();
    let run = spectra("seed001-config2");
    let mut diffs: Vec<(f64, Complex64)> = Vec::new();
    for k in 1..run.z.len() {
        let fk = k as f64 * run.df;
        if (2.5..16.5).contains(&fk) {
            diffs.push((fk, (run.pitch[k] - base.pitch[k]) / run.cmd[k]));
        }
    }
    let smoothed = smooth(&diffs.iter().map(|d| d.1).collect::<Vec<_>>());
    let diffs: Vec<(f64, f64)> = diffs.iter().zip(&smoothed).map(|(d, s)| (d.0, s.norm())).collect();
    let (f_peak, peak) = diffs.iter().copied().fold((0.0, 0.0), |a, d| if d.1 > a.1 { d } else { a });
    let mut mags: Vec<f64> = diffs.iter().map(|d| d.1).collect();
    mags.sort_by(f64::total_cmp);
    let median = mags[mags.len() / 2];
    println!("config 2 pitch: largest change {peak:.3e} rad/m at {f_peak:.2} Hz, {:.0}x the median change", peak / median);
    assert!((f_peak - 11.0).abs() < 0.3, "pitch signature at {f_peak} Hz");
    assert!(peak > 4.0 * median, "the pitch signature must stand above the change elsewhere");
}

#[test]
fn damped_servo_config3_centre_6_hz() {
    check("seed001-config3", 6.0);
}

/// Issue 2: halving the integration step moves the config-1 peak by less than 0.1 %.
#[test]
fn halving_the_step_moves_the_config1_peak_by_less_than_a_tenth_of_a_percent() {
    let with_substeps = |name: &str, substeps: usize| {
        let mut v = serde_json::to_value(servo_case(name)).unwrap();
        v["bench"]["params"] = serde_json::json!({"substeps": substeps});
        let job: JobSpec = serde_json::from_value(v).unwrap();
        let out = job.validate().unwrap().run(&mut |_| true).unwrap();
        spectrum(&out.channel("z").unwrap().samples)
    };
    let fitted = |substeps: usize| {
        let base = with_substeps("seed001-config0", substeps);
        let run = with_substeps("seed001-config1", substeps);
        let df = 1000.0 / 90_001.0;
        let (f, r): (Vec<f64>, Vec<Complex64>) =
            (1..run.len()).map(|k| (k as f64 * df, run[k] / base[k])).filter(|(fk, _)| (6.6..15.4).contains(fk)).unzip();
        fit_pair(&f, &r, 6.6, 15.4).0
    };
    let (f1, f2) = (fitted(1), fitted(2));
    let shift = (f2 - f1).abs() / f1;
    println!("config 1 fitted fn: {f1:.4} Hz with 1 step per cycle, {f2:.4} Hz with 2: shift {:.4} %", shift * 100.0);
    assert!(shift < 1e-3, "the step moves the peak by {:.3} %", shift * 100.0);
}

// ---------------------------------------------------------------------------------------
// Issue 23: seed 001's Fig. 5 as the paper describes it, on the default bench (the compliant
// `seed001-fig5` preset): "the Stewart platform oscillates more due to resonance at eigenfrequencies of mass
// B (6, 11 Hz)". The part is a tuned absorber on a platform whose closed-loop z mode lies well
// below f_B: an anti-resonance just below f_B and the upper coupled mode, the paper's peak, a
// few per cent above it.

/// How far the paper's peak must stand above the ripple of `|R|` (the part's own far field
/// outside 0.6..1.4 f_B plus the noise). Measured on the default bench: 4.6 (config 1), 4.6
/// (config 2), 3.2 (config 3).
const PEAK_OVER_RIPPLE: f64 = 3.0;

fn fig5_runs() -> &'static fig5::Fig5 {
    static F: OnceLock<fig5::Fig5> = OnceLock::new();
    F.get_or_init(|| fig5::Fig5::run(&serde_json::json!({"model": "pneumatic"})))
}

/// The paper's peak of config `c`: a rise of `|R|` above 1 within 10 % of f_B, above f_B
/// (the upper coupled mode), with the anti-resonance below it, standing above the ripple and
/// the highest point of `|R|` over the whole band. Returns the signature.
fn paper_peak(c: usize) -> fig5::Signature {
    let f_b = fig5::F_B_HZ[c];
    let s = fig5_runs().signature(c);
    println!(
        "default bench config {c}: peak {:+.2} % at {:.2} Hz, dip {:+.2} % at {:.2} Hz, |R(f_B)| - 1 {:+.2} %, ripple {:.2} %, \
         peak/ripple {:.1}; highest |R| in {:?} Hz: {:+.2} % at {:.2} Hz",
        s.peak * 100.0,
        s.peak_hz,
        s.dip * 100.0,
        s.dip_hz,
        s.at_f_b * 100.0,
        s.ripple * 100.0,
        s.peak_over_ripple(),
        fig5::BAND_HZ,
        s.global_peak * 100.0,
        s.global_peak_hz
    );
    assert!(s.peak > 0.0, "config {c}: the platform must oscillate MORE near f_B, got {:+.2} %", s.peak * 100.0);
    assert!((s.peak_hz - f_b).abs() <= 0.1 * f_b, "config {c}: peak at {} Hz, not within 10 % of {f_b} Hz", s.peak_hz);
    assert!(s.peak_hz > f_b, "config {c}: the peak is the upper coupled mode, above f_B; got {} Hz", s.peak_hz);
    assert!(s.dip < 0.0 && s.dip_hz < s.peak_hz, "config {c}: the anti-resonance must sit below the peak");
    assert!(s.peak > PEAK_OVER_RIPPLE * s.ripple, "config {c}: peak/ripple {:.1} < {PEAK_OVER_RIPPLE}", s.peak_over_ripple());
    assert_eq!(s.global_peak_hz, s.peak_hz, "config {c}: the part's peak must be the highest point of |R| over the band");
    s
}

#[test]
fn default_bench_config1_peak_above_11_hz() {
    paper_peak(1);
}

#[test]
fn default_bench_config2_peak_above_11_hz_weaker_than_config1() {
    let (one, two) = (paper_peak(1), paper_peak(2));
    assert!(
        two.peak < one.peak,
        "config 2's peak ({:+.2} %) must be weaker than config 1's ({:+.2} %)",
        two.peak * 100.0,
        one.peak * 100.0
    );
}

#[test]
fn default_bench_config3_peak_near_6_hz() {
    let s = paper_peak(3);
    assert!((s.peak_hz - 6.0).abs() < 0.6, "config 3's peak at {} Hz", s.peak_hz);
}

#[test]
fn default_bench_config0_shows_no_peak() {
    // Config 0 against itself with other noise: what remains at 6 and 11 Hz is noise, far
    // below the weakest part's peak.
    let weakest = (1..4).map(|c| fig5_runs().signature(c).peak).fold(f64::INFINITY, f64::min);
    for f_b in [6.0, 11.0] {
        let t = fig5_runs().twin(f_b);
        println!(
            "default bench config 0 twin at {f_b} Hz: largest {:+.2} % at {:.2} Hz, ripple {:.2} %",
            t.peak * 100.0,
            t.peak_hz,
            t.ripple * 100.0
        );
        assert!(t.peak < 0.02, "config 0 shows {:+.2} % near {f_b} Hz", t.peak * 100.0);
        assert!(t.peak < weakest / PEAK_OVER_RIPPLE, "config 0's largest rise near {f_b} Hz must be far below every part's peak");
    }
}
