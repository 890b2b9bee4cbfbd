//! Seed 001's Fig. 5, measured: the FFT of the measured z of configs 1-3 against config 0's,
//! and the peak the paper calls "the Stewart platform oscillates more due to resonance at
//! eigenfrequencies of mass B". Shared by `tests/seed001` (which asserts it on the
//! default bench, the `seed001-fig5` preset) and `examples/fig5.rs` (which prints it for any bench and draws the
//! picture). A plain rustfft spectrum, no analysis crate: this pins the simulator.

#![allow(dead_code)] // each user takes the part it needs

use std::path::PathBuf;

use hexbench_sim::JobSpec;
use rustfft::FftPlanner;
use rustfft::num_complex::Complex64;

/// The loose part's frequency of each seed-001 configuration (config 0 has none).
pub const F_B_HZ: [f64; 4] = [0.0, 11.0, 11.0, 6.0];

/// Seed of config 0's twin: the same rigid payload, other sensor noise.
pub const TWIN_SEED: u64 = 200;

/// A catalog case's job.
pub fn case(name: &str) -> JobSpec {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("faults").join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    serde_json::from_value(v["job"].clone()).unwrap()
}

/// Seed-001 config `config`'s job on the bench `bench` (a bench spec as JSON, e.g.
/// `{"model": "pneumatic", "preset": "seed001-fig5"}`), with its own seed or `seed`.
pub fn job(config: usize, bench: &serde_json::Value, seed: Option<u64>) -> JobSpec {
    let mut v = serde_json::to_value(case(&format!("seed001-config{config}"))).unwrap();
    v["bench"] = bench.clone();
    if let Some(s) = seed {
        v["seed"] = s.into();
    }
    serde_json::from_value(v).unwrap()
}

/// The one-sided FFT of `x` less its mean (bins 0..n/2).
pub fn spectrum(x: &[f64]) -> Vec<Complex64> {
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let mut buf: Vec<Complex64> = x.iter().map(|v| Complex64::new(v - mean, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(buf.len()).process(&mut buf);
    buf.truncate(x.len() / 2);
    buf
}

/// A run's z spectrum and its bin width.
pub struct ZSpectrum {
    /// Bin width, Hz.
    pub df_hz: f64,
    /// FFT of the measured z, in m (unnormalised).
    pub z: Vec<Complex64>,
}

/// Runs a job and takes its measured z spectrum.
pub fn z_spectrum(job: &JobSpec) -> ZSpectrum {
    let out = job.validate().unwrap().run(&mut |_| true).unwrap();
    let z = &out.channel("z").unwrap().samples;
    ZSpectrum { df_hz: out.sample_rate_hz / z.len() as f64, z: spectrum(z) }
}

/// Runs several jobs, two at a time.
pub fn z_spectra(jobs: &[JobSpec]) -> Vec<ZSpectrum> {
    let mut out = Vec::with_capacity(jobs.len());
    for pair in jobs.chunks(2) {
        std::thread::scope(|s| {
            let handles: Vec<_> = pair.iter().map(|j| s.spawn(move || z_spectrum(j))).collect();
            out.extend(handles.into_iter().map(|h| h.join().unwrap()));
        });
    }
    out
}

/// Moving average over 7 bins (0.08 Hz, well inside the part's half-power band), shrinking at
/// the ends.
pub fn smooth(x: &[Complex64]) -> Vec<Complex64> {
    (0..x.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(3), (i + 4).min(x.len()));
            x[a..b].iter().sum::<Complex64>() / (b - a) as f64
        })
        .collect()
}

/// The band the ratio is read in, Hz: above the slow start of the sweep, below its fade-out.
pub const BAND_HZ: (f64, f64) = (2.5, 16.5);

/// `|R(f)|`, `R = Z_run / Z_base` averaged over 7 bins, on [`BAND_HZ`].
pub fn ratio(run: &ZSpectrum, base: &ZSpectrum) -> (Vec<f64>, Vec<f64>) {
    let (f, r): (Vec<f64>, Vec<Complex64>) = (1..run.z.len())
        .map(|k| (k as f64 * run.df_hz, run.z[k] / base.z[k]))
        .filter(|(fk, _)| (BAND_HZ.0..BAND_HZ.1).contains(fk))
        .unzip();
    (f, smooth(&r).iter().map(|r| r.norm()).collect())
}

/// The z signature of a part at `f_b_hz` in `|R|`.
#[derive(Debug, Clone, Copy)]
pub struct Signature {
    /// Largest `|R| - 1` within +-10 % of f_B, and where.
    pub peak: f64,
    pub peak_hz: f64,
    /// Smallest `|R| - 1` within +-10 % of f_B, and where.
    pub dip: f64,
    pub dip_hz: f64,
    /// `|R| - 1` at the bin nearest f_B.
    pub at_f_b: f64,
    /// The ripple: 95th percentile of `||R| - 1|` outside the signature band 0.6..1.4 f_B
    /// (the part's own far field plus the noise).
    pub ripple: f64,
    /// Largest `|R| - 1` anywhere in [`BAND_HZ`], and where.
    pub global_peak: f64,
    pub global_peak_hz: f64,
}

impl Signature {
    /// Peak over ripple.
    pub fn peak_over_ripple(&self) -> f64 {
        self.peak / self.ripple
    }
}

/// Reads the signature of a part at `f_b_hz` from `|R|`.
pub fn signature(f: &[f64], mag: &[f64], f_b_hz: f64) -> Signature {
    let near = |lo: f64, hi: f64| f.iter().zip(mag).filter(move |(fi, _)| **fi >= lo && **fi <= hi).map(|(fi, m)| (*fi, m - 1.0));
    let max = |it: &mut dyn Iterator<Item = (f64, f64)>| it.fold((f64::NAN, f64::NEG_INFINITY), |a, b| if b.1 > a.1 { b } else { a });
    let (peak_hz, peak) = max(&mut near(0.9 * f_b_hz, 1.1 * f_b_hz));
    let (dip_hz, dip) = near(0.9 * f_b_hz, 1.1 * f_b_hz).fold((f64::NAN, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
    let (global_peak_hz, global_peak) = max(&mut near(f64::NEG_INFINITY, f64::INFINITY));
    let at_f_b = f.iter().zip(mag).min_by(|a, b| (a.0 - f_b_hz).abs().total_cmp(&(b.0 - f_b_hz).abs())).map_or(f64::NAN, |(_, m)| m - 1.0);
    // The ripple is read on the ratio smoothed over the outside bins only, as tests/seed001's
    // default-bench check does.
    let (lo, hi) = (0.6 * f_b_hz, (1.4 * f_b_hz).min(BAND_HZ.1));
    let mut ripple: Vec<f64> = f.iter().zip(mag).filter(|(fi, _)| **fi <= lo || **fi >= hi).map(|(_, m)| (m - 1.0).abs()).collect();
    ripple.sort_by(f64::total_cmp);
    let ripple = ripple[ripple.len() * 95 / 100];
    Signature { peak, peak_hz, dip, dip_hz, at_f_b, ripple, global_peak, global_peak_hz }
}

/// The five runs of the figure: configs 0-3 and config 0's twin, on one bench.
pub struct Fig5 {
    /// z spectra of configs 0, 1, 2, 3 and the twin.
    pub runs: Vec<ZSpectrum>,
}

impl Fig5 {
    /// Runs configs 0-3 and config 0's twin on `bench`.
    pub fn run(bench: &serde_json::Value) -> Fig5 {
        Self::run_with(bench, true)
    }

    /// Runs configs 0-3 on `bench`, and config 0's twin if `twin`.
    pub fn run_with(bench: &serde_json::Value, twin: bool) -> Fig5 {
        let mut jobs: Vec<JobSpec> = (0..4).map(|c| job(c, bench, None)).collect();
        if twin {
            jobs.push(job(0, bench, Some(TWIN_SEED)));
        }
        Fig5 { runs: z_spectra(&jobs) }
    }

    /// `|R|` of config `c` (1-3) against config 0; `c = 4` is the twin.
    pub fn ratio(&self, c: usize) -> (Vec<f64>, Vec<f64>) {
        ratio(&self.runs[c], &self.runs[0])
    }

    /// The signature of config `c` (1-3) at its part's frequency.
    pub fn signature(&self, c: usize) -> Signature {
        let (f, m) = self.ratio(c);
        signature(&f, &m, F_B_HZ[c])
    }

    /// Config 0's twin read at `f_b_hz` (what noise alone shows there).
    pub fn twin(&self, f_b_hz: f64) -> Signature {
        let (f, m) = self.ratio(4);
        signature(&f, &m, f_b_hz)
    }
}
