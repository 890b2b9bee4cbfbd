//! Decimation: boxcar (block averages) at the full rate, then a Kaiser-window FIR.
//!
//! Averaging blocks of `M` samples and keeping one output per block has the frequency response
//! `H(f) = sin(pi f M / fs) / (M sin(pi f / fs))` (a periodic sinc, with a delay of `(M-1)/2`
//! input samples), i.e. a gentle low-pass (-0.9 dB at the output Nyquist for large M) with poor
//! alias rejection. It is applied identically to every channel, so it cancels in FRFs and
//! run/baseline ratios; the factor is chosen so that the decimated Nyquist is at least
//! `headroom` (default 3.5) times the highest swept frequency, keeping harmonics 2 and 3.
//!
//! The FRFs need far less: only the swept band. A second stage ([`antialias_taps`],
//! [`decimate_fir`]) low-passes the block averages with a linear-phase FIR whose stop band
//! starts where content would alias into the band, and keeps every `factor`-th sample. It
//! too is the same for every channel, so it cancels in FRFs.

use crate::error::{AnalysisError, Result, check_rate};
use std::f64::consts::PI;

/// Block-averages `x` by `factor` (>= 1); a trailing partial block is dropped.
pub fn decimate_boxcar(x: &[f64], factor: usize) -> Result<Vec<f64>> {
    if factor == 0 {
        return Err(AnalysisError::InvalidParameter { name: "factor", reason: "decimation factor must be >= 1".into() });
    }
    if factor == 1 {
        return Ok(x.to_vec());
    }
    let s = 1.0 / factor as f64;
    // Fixed-size blocks for the common factors (same left-to-right sums as the generic path:
    // `sum` starts from -0.0, and `-0.0 + a == a` bit for bit).
    Ok(match factor {
        2 => boxcar_fixed::<2>(x, s),
        3 => boxcar_fixed::<3>(x, s),
        4 => boxcar_fixed::<4>(x, s),
        5 => boxcar_fixed::<5>(x, s),
        6 => boxcar_fixed::<6>(x, s),
        7 => boxcar_fixed::<7>(x, s),
        8 => boxcar_fixed::<8>(x, s),
        9 => boxcar_fixed::<9>(x, s),
        10 => boxcar_fixed::<10>(x, s),
        11 => boxcar_fixed::<11>(x, s),
        12 => boxcar_fixed::<12>(x, s),
        _ => x.chunks_exact(factor).map(|c| c.iter().sum::<f64>() * s).collect(),
    })
}

/// The smallest and the largest sample of each block of `factor` (>= 1) samples of `x` (the
/// same blocks as [`decimate_boxcar`]: a trailing partial block is dropped): a min/max
/// envelope, which keeps the peaks a block mean smooths away.
pub fn decimate_minmax(x: &[f64], factor: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    if factor == 0 {
        return Err(AnalysisError::InvalidParameter { name: "factor", reason: "decimation factor must be >= 1".into() });
    }
    Ok(x.chunks_exact(factor).map(|c| c.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)))).unzip())
}

/// Block means of `M` samples, summed left to right, times `s` (= `1 / M`).
fn boxcar_fixed<const M: usize>(x: &[f64], s: f64) -> Vec<f64> {
    x.as_chunks::<M>()
        .0
        .iter()
        .map(|c| {
            let mut acc = c[0];
            for v in &c[1..] {
                acc += v;
            }
            acc * s
        })
        .collect()
}

/// Largest factor `M >= 1` with `fs / (2 M) >= headroom * max_freq_hz`.
pub fn choose_decimation_factor(sample_rate_hz: f64, max_freq_hz: f64, headroom: f64) -> Result<usize> {
    check_rate(sample_rate_hz)?;
    if !(max_freq_hz.is_finite() && max_freq_hz > 0.0 && headroom.is_finite() && headroom > 0.0) {
        return Err(AnalysisError::InvalidParameter {
            name: "max_freq_hz",
            reason: format!("need a positive frequency and headroom, got {max_freq_hz}, {headroom}"),
        });
    }
    Ok(((sample_rate_hz / (2.0 * headroom * max_freq_hz)).floor() as usize).max(1))
}

/// Magnitude response of boxcar decimation by `factor` at `freq_hz` for input rate `sample_rate_hz`.
pub fn boxcar_response(freq_hz: f64, sample_rate_hz: f64, factor: usize) -> f64 {
    let x = PI * freq_hz / sample_rate_hz;
    if x.sin().abs() < 1e-15 {
        return 1.0;
    }
    ((factor as f64 * x).sin() / (factor as f64 * x.sin())).abs()
}

/// Copies `from[0], from[F], from[2 F], ...` into `out` while both last; returns how many.
fn every_nth<const F: usize>(from: &[f64], out: &mut [f64]) -> usize {
    let (chunks, rest) = from.as_chunks::<F>();
    let k = chunks.len().min(out.len());
    for (o, c) in out[..k].iter_mut().zip(chunks) {
        *o = c[0];
    }
    match rest.first() {
        Some(&v) if k == chunks.len() && k < out.len() => {
            out[k] = v;
            k + 1
        }
        _ => k,
    }
}

/// Outputs per block of [`decimate_fir`]: eight vectors of four, eight independent chains of
/// additions (a multiply-add's latency of 4 cycles at 2 per cycle).
const BLOCK: usize = 32;

/// The taps of [`decimate_fir`] over blocks of [`BLOCK`] outputs, each output summing its
/// taps in order (with a fused multiply-add when `FMA`); `y` gets whole blocks (the caller
/// truncates).
#[inline(always)]
fn fir_blocks<const FMA: bool>(tap_phase: &[(&[f64], usize, f64)], outputs: usize, y: &mut Vec<f64>) {
    for m in (0..outputs).step_by(BLOCK) {
        let mut acc = [[0.0f64; 4]; BLOCK / 4];
        for &(phase, offset, h) in tap_phase {
            let v: &[f64; BLOCK] = phase[m + offset..m + offset + BLOCK].try_into().expect("a block of samples");
            let (v, _) = v.as_chunks::<4>();
            for (a, v) in acc.iter_mut().zip(v) {
                for l in 0..4 {
                    a[l] = if FMA { h.mul_add(v[l], a[l]) } else { a[l] + h * v[l] };
                }
            }
        }
        y.extend(acc.as_flattened());
    }
}

/// Stop-band attenuation of the second decimation stage in dB ([`antialias_taps`]).
pub const ANTIALIAS_STOPBAND_DB: f64 = 60.0;

/// Zeroth-order modified Bessel function of the first kind, `I0(x) = sum_k ((x/2)^k / k!)^2`
/// (the series converges for every `x`; terms are summed until they no longer change the sum).
fn bessel_i0(x: f64) -> f64 {
    let (mut sum, mut term, mut k) = (1.0, 1.0, 1.0);
    loop {
        term *= (0.5 * x / k) * (0.5 * x / k);
        if term <= sum * 1e-17 {
            return sum;
        }
        sum += term;
        k += 1.0;
    }
}

/// Linear-phase low-pass taps (odd length, symmetric, unit DC gain) for decimating by `factor`
/// a signal sampled at `sample_rate_hz` whose content of interest ends at `pass_hz`.
///
/// After decimation, content at `f` aliases to `fs / factor - f`: the stop band starts at
/// `stop = fs / factor - pass_hz`, where it would fold onto the pass band, and the cut-off is
/// the middle of the transition, the output Nyquist. Windowed-sinc design with Kaiser's
/// formulas (J. F. Kaiser, "Nonrecursive digital filter design using the I0-sinh window
/// function", 1974; Oppenheim & Schafer, *Discrete-Time Signal Processing*, the Kaiser window
/// method): for an attenuation of `A` dB, `beta = 0.1102 (A - 8.7)` (A > 50) or
/// `0.5842 (A - 21)^0.4 + 0.07886 (A - 21)` (21 <= A <= 50), and
/// `N = (A - 8) / (2.285 dw) + 1` taps for the transition width `dw` in rad per sample.
/// The pass band then ripples and the stop band stays below `10^(-A/20)` (about).
/// `factor` 1 gives the identity (`[1.0]`).
pub fn antialias_taps(sample_rate_hz: f64, factor: usize, pass_hz: f64, stopband_db: f64) -> Result<Vec<f64>> {
    check_rate(sample_rate_hz)?;
    if factor == 0 {
        return Err(AnalysisError::InvalidParameter { name: "factor", reason: "decimation factor must be >= 1".into() });
    }
    if factor == 1 {
        return Ok(vec![1.0]);
    }
    let stop_hz = sample_rate_hz / factor as f64 - pass_hz;
    if !(pass_hz > 0.0 && stop_hz > pass_hz) {
        return Err(AnalysisError::InvalidParameter {
            name: "pass_hz",
            reason: format!(
                "a pass band to {pass_hz} Hz leaves no transition band for decimating {sample_rate_hz} Hz by {factor} (the pass band must end below the output Nyquist)"
            ),
        });
    }
    if !(stopband_db.is_finite() && stopband_db >= 21.0) {
        return Err(AnalysisError::InvalidParameter { name: "stopband_db", reason: format!("need at least 21 dB, got {stopband_db}") });
    }
    let dw = 2.0 * PI * (stop_hz - pass_hz) / sample_rate_hz;
    let len = ((stopband_db - 8.0) / (2.285 * dw)).ceil() as usize + 1;
    let len = len | 1;
    let a = stopband_db;
    let beta = if a > 50.0 { 0.1102 * (a - 8.7) } else { 0.5842 * (a - 21.0).powf(0.4) + 0.07886 * (a - 21.0) };
    let m = (len / 2) as f64;
    // Cut-off in cycles per sample: the output Nyquist, 1 / (2 factor).
    let fc = 0.5 / factor as f64;
    let i0_beta = bessel_i0(beta);
    let mut taps: Vec<f64> = (0..len)
        .map(|k| {
            let t = k as f64 - m;
            let sinc = if t == 0.0 { 2.0 * fc } else { (2.0 * PI * fc * t).sin() / (PI * t) };
            let r = t / m;
            sinc * bessel_i0(beta * (1.0 - r * r).max(0.0).sqrt()) / i0_beta
        })
        .collect();
    let dc: f64 = taps.iter().sum();
    taps.iter_mut().for_each(|h| *h /= dc);
    Ok(taps)
}

/// Filters `x` with the odd-length, centred (zero-delay) FIR `taps` and keeps the samples
/// `0, factor, 2 factor, ...` (`ceil(len / factor)` of them): output `m` is the filter centred
/// on input `factor m`. Beyond its ends the signal is continued by its first and last sample,
/// so a constant stays that constant (no edge transient from zero padding).
pub fn decimate_fir(x: &[f64], factor: usize, taps: &[f64]) -> Result<Vec<f64>> {
    if factor == 0 {
        return Err(AnalysisError::InvalidParameter { name: "factor", reason: "decimation factor must be >= 1".into() });
    }
    if taps.len().is_multiple_of(2) {
        return Err(AnalysisError::InvalidParameter { name: "taps", reason: format!("need an odd number of taps, got {}", taps.len()) });
    }
    let n = x.len();
    if n == 0 {
        return Ok(Vec::new());
    }
    let half = taps.len() / 2;
    let outputs = n.div_ceil(factor);
    // The signal continued by its end samples (`ext`, a block's worth past the end for the
    // last block of outputs), split into its `factor` phases: `ext[factor m + k]` (the input
    // under tap `k` of output `m`) is `phases[k % factor][m + k / factor]`, so each tap of a
    // block of consecutive outputs reads consecutive samples of one phase.
    // Phase `p` holds `ext[p], ext[p + factor], ...`, `ext[i] = x[clamp(i - half)]`.
    let phase_len = outputs + 2 * half / factor + BLOCK;
    let phases: Vec<Vec<f64>> = (0..factor)
        .map(|p| {
            let mut phase = vec![x[0]; phase_len];
            // From `j0` on, `p + factor j - half` is inside `x`: every `factor`-th sample from `r`.
            let j0 = half.saturating_sub(p).div_ceil(factor);
            let r = p + factor * j0 - half;
            let from = &x[r.min(n)..];
            let out = &mut phase[j0..];
            let copied = match factor {
                2 => every_nth::<2>(from, out),
                3 => every_nth::<3>(from, out),
                4 => every_nth::<4>(from, out),
                _ => {
                    let mut k = 0;
                    for (o, v) in out.iter_mut().zip(from.iter().step_by(factor)) {
                        *o = *v;
                        k += 1;
                    }
                    k
                }
            };
            phase[j0 + copied..].fill(x[n - 1]);
            phase
        })
        .collect();
    let tap_phase: Vec<(&[f64], usize, f64)> =
        taps.iter().enumerate().map(|(k, &h)| (phases[k % factor].as_slice(), k / factor, h)).collect();
    let mut y = Vec::with_capacity(outputs + BLOCK);
    if crate::simd::fused() {
        crate::simd::simd(
            #[inline(always)]
            || fir_blocks::<true>(&tap_phase, outputs, &mut y),
        );
    } else {
        crate::simd::simd(
            #[inline(always)]
            || fir_blocks::<false>(&tap_phase, outputs, &mut y),
        );
    }
    y.truncate(outputs);
    Ok(y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn minmax_blocks_are_the_boxcar_blocks() {
        let x = [0.0, 3.0, -1.0, 2.0, 5.0, 4.0, -2.0];
        assert_eq!(decimate_minmax(&x, 3).unwrap(), (vec![-1.0, 2.0], vec![3.0, 5.0]));
        assert_eq!(decimate_boxcar(&x, 3).unwrap().len(), 2);
        assert_eq!(decimate_minmax(&x, 1).unwrap(), (x.to_vec(), x.to_vec()));
        assert!(decimate_minmax(&x, 0).is_err());
        assert_eq!(decimate_minmax(&[], 4).unwrap(), (vec![], vec![]));
    }

    proptest! {
        /// The FIR stage is linear, keeps a constant (offset) exactly up to rounding, and gives
        /// `ceil(n / factor)` samples, whatever the signal and the factor.
        #[test]
        fn fir_decimation_is_linear_and_keeps_offsets(
            x in proptest::collection::vec(-10.0f64..10.0, 1..400),
            y in proptest::collection::vec(-10.0f64..10.0, 400),
            a in -3.0f64..3.0,
            offset in -1e3f64..1e3,
            factor in 2usize..6,
        ) {
            let h = antialias_taps(1000.0, factor, 0.2 * 1000.0 / factor as f64, 60.0).unwrap();
            let y = &y[..x.len()];
            let dx = decimate_fir(&x, factor, &h).unwrap();
            let dy = decimate_fir(y, factor, &h).unwrap();
            prop_assert_eq!(dx.len(), x.len().div_ceil(factor));
            let mix: Vec<f64> = x.iter().zip(y).map(|(u, v)| a * u + v + offset).collect();
            let dm = decimate_fir(&mix, factor, &h).unwrap();
            for k in 0..dm.len() {
                let want = a * dx[k] + dy[k] + offset;
                prop_assert!((dm[k] - want).abs() < 1e-9 * (1.0 + offset.abs()), "{k}: {} vs {want}", dm[k]);
            }
        }
    }

    #[test]
    fn averages_and_response() {
        assert_eq!(decimate_boxcar(&[1.0, 3.0, 5.0, 7.0, 9.0], 2).unwrap(), vec![2.0, 6.0]);
        assert!(decimate_boxcar(&[1.0], 0).is_err());
        let x: Vec<f64> = (0..101).map(|i| (i as f64 * 0.37).sin()).collect();
        for m in 1..16 {
            let generic: Vec<f64> = x.chunks_exact(m).map(|c| c.iter().sum::<f64>() / m as f64).collect();
            let fast = decimate_boxcar(&x, m).unwrap();
            assert_eq!(fast.len(), generic.len());
            for (a, b) in fast.iter().zip(&generic) {
                assert!((a - b).abs() <= 1e-15, "{m}");
            }
            // The fixed-size paths sum as the generic one does, bit for bit.
            let s = 1.0 / m as f64;
            let same: Vec<f64> = x.chunks_exact(m).map(|c| c.iter().sum::<f64>() * s).collect();
            assert_eq!(fast, same, "{m}");
        }
        assert_eq!(choose_decimation_factor(1000.0, 40.0, 3.5).unwrap(), 3);
        assert_eq!(choose_decimation_factor(100.0, 40.0, 3.5).unwrap(), 1);
        assert!(choose_decimation_factor(0.0, 40.0, 3.5).is_err());
        // Measured response of a sine matches the sinc formula.
        let (fs, f, m) = (1000.0, 40.0, 3);
        let x: Vec<f64> = (0..30000).map(|i| (2.0 * PI * f * i as f64 / fs).sin()).collect();
        let y = decimate_boxcar(&x, m).unwrap();
        let peak = (2.0 * y.iter().map(|v| v * v).sum::<f64>() / y.len() as f64).sqrt();
        assert!((peak - boxcar_response(f, fs, m)).abs() < 1e-3);
    }

    /// Amplitude of the tone at `f_hz` in `y` sampled at `fs_hz` (a single-bin DFT; the
    /// record holds a whole number of its periods).
    fn tone_amplitude(y: &[f64], f_hz: f64, fs_hz: f64) -> f64 {
        let (mut c, mut s) = (0.0, 0.0);
        for (i, v) in y.iter().enumerate() {
            let ph = 2.0 * PI * f_hz * i as f64 / fs_hz;
            c += v * ph.cos();
            s += v * ph.sin();
        }
        2.0 * c.hypot(s) / y.len() as f64
    }

    #[test]
    fn bessel_i0_known_values() {
        assert_eq!(bessel_i0(0.0), 1.0);
        // I0(1) = 1.2660658777520082, I0(5) = 27.239871823604442 (Abramowitz & Stegun table 9.8).
        assert!((bessel_i0(1.0) - 1.266_065_877_752_008_2).abs() < 1e-15);
        assert!((bessel_i0(5.0) - 27.239_871_823_604_442).abs() < 1e-12);
    }

    #[test]
    fn antialias_taps_meet_the_design() {
        // 333.3 Hz by 3 with a pass band to 40 Hz: stop band from 71.1 Hz, transition
        // 31.1 Hz = 0.586 rad/sample, N = 52 / (2.285 * 0.586) + 1 = 39.8 -> 40 -> odd 41.
        let fs = 1000.0 / 3.0;
        let h = antialias_taps(fs, 3, 40.0, 60.0).unwrap();
        assert_eq!(h.len(), 41);
        assert!((h.iter().sum::<f64>() - 1.0).abs() < 1e-14);
        for k in 0..h.len() {
            assert_eq!(h[k], h[h.len() - 1 - k], "symmetric");
        }
        // A tone in the pass band keeps its amplitude; one at or past the stop edge is gone,
        // including the tone that would alias onto the pass band's top (71.1 -> 40 Hz).
        let n = 30000;
        let tone = |f: f64| -> Vec<f64> { (0..n).map(|i| (2.0 * PI * f * i as f64 / fs).cos()).collect() };
        let fs_out = fs / 3.0;
        for f in [1.0, 10.0, 25.0, 40.0] {
            let y = decimate_fir(&tone(f), 3, &h).unwrap();
            assert_eq!(y.len(), 10000);
            let a = tone_amplitude(&y[100..9900], f, fs_out);
            assert!((a - 1.0).abs() < 2e-3, "{f} Hz: {a}");
        }
        for f in [fs_out - 40.0, 80.0, 100.0, 150.0] {
            let y = decimate_fir(&tone(f), 3, &h).unwrap();
            let alias = (f - fs_out).abs().min((f - 2.0 * fs_out).abs());
            let a = tone_amplitude(&y[100..9900], alias, fs_out);
            assert!(a < 1.5e-3, "{f} Hz (alias {alias} Hz): {a}");
        }
        assert_eq!(antialias_taps(fs, 1, 40.0, 60.0).unwrap(), vec![1.0]);
        assert!(antialias_taps(fs, 5, 40.0, 60.0).is_err(), "66.7 Hz out: the stop edge (26.7 Hz) is below the pass band");
        assert!(antialias_taps(fs, 0, 40.0, 60.0).is_err());
        assert!(antialias_taps(fs, 3, 40.0, 10.0).is_err());
        assert!(antialias_taps(-1.0, 3, 40.0, 60.0).is_err());
    }

    #[test]
    fn fir_decimation_centres_and_continues_the_ends() {
        let h = antialias_taps(1000.0 / 3.0, 3, 40.0, 60.0).unwrap();
        // A constant stays that constant, ends included.
        let y = decimate_fir(&[2.5; 100], 3, &h).unwrap();
        assert_eq!(y.len(), 34);
        assert!(y.iter().all(|v| (v - 2.5).abs() < 1e-14), "{y:?}");
        // Hand-checkable case: taps [0.25, 0.5, 0.25], factor 2, ends continued.
        let x = [4.0, 8.0, 0.0, 4.0, 12.0];
        let y = decimate_fir(&x, 2, &[0.25, 0.5, 0.25]).unwrap();
        assert_eq!(y, vec![0.25 * 4.0 + 0.5 * 4.0 + 0.25 * 8.0, 0.25 * 8.0 + 0.25 * 4.0, 0.25 * 4.0 + 0.5 * 12.0 + 0.25 * 12.0]);
        // Every output is the plain sum over the taps, in order, of the continued signal.
        let x: Vec<f64> = (0..500).map(|i| (i as f64 * 0.37).sin() + 1.0).collect();
        let y = decimate_fir(&x, 3, &h).unwrap();
        assert_eq!(y.len(), 167);
        for (m, v) in y.iter().enumerate() {
            let at = |k: usize| x[(3 * m + k).saturating_sub(20).min(499)];
            let plain = (0..h.len()).fold(0.0, |acc, k| if crate::simd::fused() { h[k].mul_add(at(k), acc) } else { acc + h[k] * at(k) });
            assert_eq!(*v, plain, "{m}");
        }
        // The generic path (factor 5) and the fixed ones (2, 4) alike.
        for factor in [2, 4, 5] {
            let h = antialias_taps(1000.0, factor, 40.0, 60.0).unwrap();
            let half = h.len() / 2;
            let y = decimate_fir(&x, factor, &h).unwrap();
            assert_eq!(y.len(), x.len().div_ceil(factor));
            for (m, v) in y.iter().enumerate() {
                let at = |k: usize| x[(factor * m + k).saturating_sub(half).min(499)];
                let plain =
                    (0..h.len()).fold(0.0, |acc, k| if crate::simd::fused() { h[k].mul_add(at(k), acc) } else { acc + h[k] * at(k) });
                assert_eq!(*v, plain, "factor {factor}, output {m}");
            }
        }
        assert!(decimate_fir(&x, 3, &[0.5, 0.5]).is_err());
        assert!(decimate_fir(&x, 0, &h).is_err());
        assert!(decimate_fir(&[], 3, &h).unwrap().is_empty());
        // Shorter than the filter: every output by the clamped path.
        assert_eq!(decimate_fir(&[1.0; 5], 3, &h).unwrap().len(), 2);
    }
}
