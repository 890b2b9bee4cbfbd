//! The harmonic ratio of a finding: harmonics 2 and 3 over the fundamental of a
//! sweep-synchronous tracking filter, run minus baseline ([`harmonic_ratio`]).

use crate::error::Result;
use crate::hilbert::Instantaneous;
use crate::tracking::track_with_phasor;
use rustfft::num_complex::Complex64;

/// Harmonic (2 + 3) over fundamental tracking amplitude, run minus baseline, while the sweep is
/// within `max(2 zeta, 0.05) fn` of `fn`. `run` and `base` are sampled `up` times as fast as
/// `inst` (at `fs_hz`; sample `up m` of theirs is sample `m` of `inst`, see [`super::stages::Stages`]), fast
/// enough for harmonic 3: the reference's phase is interpolated linearly between the samples of
/// `inst` (a sweep's phase is smooth: the error is `phi'' dt^2 / 8`, 3e-5 rad at 0.42 Hz/s
/// and 111 Hz).
pub(super) fn harmonic_ratio(run: &[f64], base: &[f64], inst: &Instantaneous, fs_hz: f64, up: usize, fn_hz: f64, zeta: f64) -> Result<f64> {
    let tol = (2.0 * zeta).max(0.05) * fn_hz;
    let near2: Vec<usize> = (0..inst.freq_hz.len()).filter(|&i| (inst.freq_hz[i] - fn_hz).abs() <= tol).collect();
    let (Some(&a2), Some(&b2)) = (near2.first(), near2.last()) else {
        return Ok(0.0);
    };
    let n = run.len().min(base.len());
    // Samples of `run` inside the tolerance: those of `inst`'s samples in it, and the `up - 1`
    // samples after each.
    let near: Vec<usize> = near2.iter().flat_map(|&i| up * i..up * i + up).filter(|&j| j < n).collect();
    let (a, b) = (up * a2, (up * b2 + up - 1).min(n.saturating_sub(1)));
    let fs = fs_hz * up as f64;
    let l = ((fs * 5.0 / fn_hz).round() as usize).max(1);
    let (s, e) = (a.saturating_sub(2 * l), (b + 2 * l + 1).min(n));
    if s >= e {
        return Ok(0.0);
    }
    // exp(-i k phase) as powers of the reference's phasor.
    let p1: std::borrow::Cow<[Complex64]> = if up == 1 {
        std::borrow::Cow::Borrowed(&inst.phasor[s..e])
    } else {
        let last = inst.phase_rad.len() - 1;
        (s..e)
            .map(|j| {
                let (m, r) = ((j / up).min(last), (j % up) as f64 / up as f64);
                let phase =
                    if m < last { inst.phase_rad[m] + r * (inst.phase_rad[m + 1] - inst.phase_rad[m]) } else { inst.phase_rad[last] };
                Complex64::from_polar(1.0, -phase)
            })
            .collect()
    };
    let p1 = p1.as_ref();
    let p2: Vec<Complex64> = p1.iter().map(|z| z * z).collect();
    let p3: Vec<Complex64> = p1.iter().zip(&p2).map(|(a, b)| a * b).collect();
    let phasors = [p1, p2.as_slice(), p3.as_slice()];
    let ratio = |x: &[f64]| -> Result<f64> {
        let seg = &x[s..e];
        let a1 = track_with_phasor(seg, phasors[0], l)?;
        let a2 = track_with_phasor(seg, phasors[1], l)?;
        let a3 = track_with_phasor(seg, phasors[2], l)?;
        let (mut h, mut f) = (0.0, 0.0);
        for &i in &near {
            let k = i - s;
            h += a2[k].norm() + a3[k].norm();
            f += a1[k].norm();
        }
        Ok(if f > 0.0 { h / f } else { 0.0 })
    };
    Ok(ratio(run)? - ratio(base)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A 2-40 Hz linear sweep's phase at `fs` Hz, `secs` long.
    fn sweep_phase(fs: f64, secs: f64) -> Vec<f64> {
        (0..(fs * secs) as usize).map(|i| i as f64 / fs).map(|t| 2.0 * PI * (2.0 * t + 0.5 * (38.0 / secs) * t * t)).collect()
    }

    /// The instantaneous quantities of an ideal sweep of phase `phase` at `fs`.
    fn ideal(phase: &[f64], fs: f64) -> Instantaneous {
        let n = phase.len();
        let freq_hz = (0..n)
            .map(|i| {
                let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
                (phase[b] - phase[a]) / (b - a) as f64 * fs / (2.0 * PI)
            })
            .collect();
        Instantaneous {
            envelope: vec![1.0; n],
            phase_rad: phase.to_vec(),
            freq_hz,
            phasor: phase.iter().map(|p| Complex64::from_polar(1.0, -p)).collect(),
        }
    }

    #[test]
    fn harmonic_ratio_from_the_slower_reference() {
        // Response cos(phi) + 0.1 cos(2 phi + 1) + 0.05 cos(3 phi) at 333 Hz against a pure
        // cosine: the ratio is 0.15 around any frequency of the sweep, whether the reference's
        // phase comes at the same rate or at a third of it (interpolated).
        let (fs, secs) = (1000.0 / 3.0, 90.0);
        let phase = sweep_phase(fs, secs);
        let run: Vec<f64> = phase.iter().map(|p| p.cos() + 0.1 * (2.0 * p + 1.0).cos() + 0.05 * (3.0 * p).cos()).collect();
        let base: Vec<f64> = phase.iter().map(|p| p.cos()).collect();
        let same = harmonic_ratio(&run, &base, &ideal(&phase, fs), fs, 1, 11.0, 0.02).unwrap();
        let slow: Vec<f64> = phase.iter().step_by(3).copied().collect();
        let third = harmonic_ratio(&run, &base, &ideal(&slow, fs / 3.0), fs / 3.0, 3, 11.0, 0.02).unwrap();
        assert!((same - 0.15).abs() < 2e-3, "{same}");
        assert!((third - same).abs() < 1e-4, "{third} vs {same}");
        // No sample of the sweep near the frequency: 0.
        assert_eq!(harmonic_ratio(&run, &base, &ideal(&slow, fs / 3.0), fs / 3.0, 3, 70.0, 0.02).unwrap(), 0.0);
    }

    /// The ratio is the run's less the baseline's, each taken only where the sweep is within
    /// `max(2 zeta, 5 %)` of the frequency: a run whose harmonics appear only between 9.5 and
    /// 12.5 Hz, over a baseline with a 2nd harmonic of 0.02 everywhere, gives at 11 Hz
    /// `|0.1 e^i + 0.02| + 0.05 - 0.02 = 0.1421` and at 30 Hz nothing.
    #[test]
    fn harmonic_ratio_is_local_and_relative_to_the_baseline() {
        let (fs, secs) = (1000.0 / 3.0, 90.0);
        let phase = sweep_phase(fs, secs);
        let inst = ideal(&phase, fs);
        let run: Vec<f64> = phase
            .iter()
            .zip(&inst.freq_hz)
            .map(|(p, f)| {
                let h = if (f - 11.0).abs() < 1.5 { 0.1 * (2.0 * p + 1.0).cos() + 0.05 * (3.0 * p).cos() } else { 0.0 };
                p.cos() + 0.02 * (2.0 * p).cos() + h
            })
            .collect();
        let base: Vec<f64> = phase.iter().map(|p| p.cos() + 0.02 * (2.0 * p).cos()).collect();
        let expected = (0.1 * Complex64::from_polar(1.0, 1.0) + 0.02).norm() + 0.05 - 0.02;
        let at11 = harmonic_ratio(&run, &base, &inst, fs, 1, 11.0, 0.02).unwrap();
        assert!((at11 - expected).abs() < 3e-3, "{at11} vs {expected}");
        let at30 = harmonic_ratio(&run, &base, &inst, fs, 1, 30.0, 0.02).unwrap();
        assert!(at30.abs() < 2e-3, "{at30}");
    }
}
