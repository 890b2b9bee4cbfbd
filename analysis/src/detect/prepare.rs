//! Preparation of one recording: its decimated series and wrench ([`prepare`]), then their
//! spectra ([`spectra`]).

use super::checks::Reference;
use super::stages::{Stages, decimate_checked};
use crate::channels::{LEG_CHANNELS, POSE_CHANNELS};
use crate::error::{AnalysisError, Result};
use crate::finite::check_finite;
use crate::recording::{Channel, Recording, bit_identical};
use crate::spectrum::{SpectrumAnalyzer, fast_len_at_most};
use crate::wrench::{BenchModel, remove_axial_inertia, wrench_series};
use rustfft::num_complex::Complex64;
use std::cell::Cell;

/// Decimated series of one recording: what [`spectra`] transforms, plus the reference and
/// driven-DOF series the time-domain steps (band, onset, harmonics) use.
pub(super) struct Prepared {
    /// Decimated reference command (empty when `shares_reference`: the run's is used).
    pub ref_dec: Vec<f64>,
    /// The reference command is bit-identical to the run's (the usual case for a baseline):
    /// its decimated series and spectrum are the run's, not computed twice.
    pub shares_reference: bool,
    /// (name, decimated series) for pose and legs present. The series (and the wrench's) are
    /// taken by [`spectra`] as the transforms' input buffers, hence the cells.
    pub chans: Vec<(String, Cell<Vec<f64>>)>,
    /// Index of the driven pose DOF in `chans`.
    pub driven: usize,
    /// Decimated sample rate in Hz.
    pub sample_rate_hz: f64,
    /// The driven pose DOF after both stages.
    pub driven_time: Vec<f64>,
    /// The driven pose DOF after the first (boxcar) stage only, at `Stages::fir` times
    /// `sample_rate_hz`: it keeps harmonics 2 and 3 for the harmonic ratio (empty when there
    /// is no second stage: `driven_time` is that series).
    pub harmonic_time: Vec<f64>,
    /// Wrench series in DOF order, and the actuators' axial inertia to remove from their
    /// spectra (Jacobian at the mean pose, masses), if any.
    pub wrench: Option<PreparedWrench>,
}

impl Prepared {
    /// The driven pose DOF at the rate that keeps its harmonics 2 and 3.
    pub(super) fn harmonic_series(&self) -> &[f64] {
        if self.harmonic_time.is_empty() { &self.driven_time } else { &self.harmonic_time }
    }

    /// Length of the spectra: the record's first [`fast_len_at_most`] samples (a fast FFT
    /// length; the few samples cut are the end of the sweep's fade-out).
    pub(super) fn fft_len(&self) -> usize {
        fast_len_at_most(self.driven_time.len())
    }
}

/// Wrench series and the axial inertia to remove from their spectra.
pub(super) type PreparedWrench = (WrenchSeries, Option<AxialInertia>);

/// Wrench spectra in DOF order and the driven DOF's wrench as a time series.
type WrenchSpectra = (Vec<Vec<Complex64>>, Option<Vec<f64>>);

/// Wrench series in DOF order (taken by [`spectra`]).
pub(super) type WrenchSeries = [Cell<Vec<f64>>; 6];

/// The Jacobian `J0` at the mean pose and the per-leg axial masses (kg) of
/// [`remove_axial_inertia`].
pub(super) type AxialInertia = (nalgebra::Matrix6<f64>, [f64; 6]);

/// Spectra of one [`Prepared`] recording, bins `0..bins` only (the analysed band ends below).
pub(super) struct Spectra {
    pub ref_spec: Vec<Complex64>,
    /// (name, spectrum) for pose and legs present.
    pub chans: Vec<(String, Vec<Complex64>)>,
    pub driven_spec: Vec<Complex64>,
    pub wrench: Option<Vec<Vec<Complex64>>>,
    /// The driven wrench DOF as a time series (after [`remove_axial_inertia`]), for the
    /// change-point onset.
    pub driven_wrench_time: Option<Vec<f64>>,
}

/// Decimates the channels of `rec` that analysis needs (checking them) and computes its
/// wrench series. `run_reference`: the run's reference command, for a baseline.
pub(super) fn prepare(
    rec: &Recording,
    stages: &Stages,
    reference: &Reference,
    model: Option<&dyn BenchModel>,
    run_reference: Option<&[f64]>,
) -> Result<Prepared> {
    let cmd = rec.command(&reference.command).ok_or_else(|| AnalysisError::MissingChannel { channel: reference.command.clone() })?;
    let shares_reference = run_reference.is_some_and(|samples| bit_identical(samples, &cmd.samples));
    let ref_dec = if shares_reference { Vec::new() } else { stages.second(stages.first(&cmd.samples)?)? };
    let Motion { channels, driven, harmonic_time } = decimate_motion(rec, stages, &reference.driven_pose)?;
    let driven_time = channels[driven].samples.clone();
    let n_chans = channels.len();
    let (wrench, channels) = match model {
        Some(m) => {
            let (w, channels) = wrench_of(rec, stages, channels, m)?;
            (Some(w), channels)
        }
        None => (None, channels),
    };
    let chans = channels.into_iter().take(n_chans).map(|c| (c.name, Cell::new(c.samples))).collect();
    let sample_rate_hz = rec.sample_rate_hz / stages.factor() as f64;
    Ok(Prepared { ref_dec, shares_reference, chans, driven, sample_rate_hz, driven_time, harmonic_time, wrench })
}

/// The decimated pose and leg channels of a recording.
struct Motion {
    /// Pose then leg channels present, in [`POSE_CHANNELS`] and [`LEG_CHANNELS`] order.
    channels: Vec<Channel>,
    /// Index of the driven pose DOF in `channels`.
    driven: usize,
    /// See [`Prepared::harmonic_time`].
    harmonic_time: Vec<f64>,
}

/// Both stages on every pose and leg channel of `rec`; the driven one's first stage is kept
/// for the harmonic ratio.
fn decimate_motion(rec: &Recording, stages: &Stages, driven_pose: &str) -> Result<Motion> {
    let mut channels = Vec::new();
    let mut driven = None;
    let mut harmonic_time = Vec::new();
    for name in POSE_CHANNELS.iter().chain(&LEG_CHANNELS) {
        if let Some(c) = rec.channel(name) {
            let d = if *name == driven_pose {
                driven = Some(channels.len());
                let first = decimate_checked(c, stages.boxcar)?;
                if stages.fir > 1 {
                    harmonic_time = first.clone();
                }
                stages.second(first)?
            } else {
                stages.apply(c)?
            };
            channels.push(Channel::new(*name, c.unit.clone(), d));
        }
    }
    let driven = driven.ok_or_else(|| AnalysisError::MissingChannel { channel: driven_pose.into() })?;
    Ok(Motion { channels, driven, harmonic_time })
}

/// The wrench of `rec` from its decimated motion `channels` and its decimated actuator
/// channels (appended to `channels`, which are given back), with the axial inertia to remove.
fn wrench_of(rec: &Recording, stages: &Stages, mut channels: Vec<Channel>, m: &dyn BenchModel) -> Result<(PreparedWrench, Vec<Channel>)> {
    for a in m.actuator_channels() {
        let c = rec.channel(&a).ok_or_else(|| AnalysisError::MissingChannel { channel: a.clone() })?;
        channels.push(Channel::new(a, c.unit.clone(), stages.apply(c)?));
    }
    let sub = Recording { sample_rate_hz: rec.sample_rate_hz / stages.factor() as f64, channels, commands: vec![] };
    let w = wrench_series(&sub, m)?;
    w.iter().try_for_each(|s| check_finite(s))?;
    let removal = axial_inertia(&sub, m);
    Ok(((w.map(Cell::new), removal), sub.channels))
}

/// The actuators' axial inertia of `m` with its Jacobian at the mean pose of `sub` (none when
/// every axial mass is zero).
fn axial_inertia(sub: &Recording, m: &dyn BenchModel) -> Option<AxialInertia> {
    let inertia = m.axial_inertia_kg();
    if inertia.iter().any(|v| *v != 0.0) {
        let mean = |name: &str| sub.channel(name).map(|c| c.samples.iter().sum::<f64>() / c.samples.len().max(1) as f64);
        let q0: [f64; 6] = std::array::from_fn(|k| mean(POSE_CHANNELS[k]).unwrap_or(0.0));
        Some((m.jacobian(&q0), inertia))
    } else {
        None
    }
}

/// Spectra of `p` up to bin `bins` (exclusive), with the actuators' axial inertia removed
/// from the wrench spectra. `run`: the run's spectra, for a baseline sharing its reference.
/// Uses up the channel and wrench series of `p` (left empty).
pub(super) fn spectra(an: &mut SpectrumAnalyzer, p: &Prepared, run: Option<&Spectra>, bins: usize) -> Result<Spectra> {
    let len = p.fft_len();
    let ref_spec = match run {
        Some(r) if p.shares_reference => r.ref_spec.clone(),
        _ => an.rfft_prefix(&p.ref_dec, len, bins)?,
    };
    let chans: Vec<(String, Vec<Complex64>)> =
        p.chans.iter().map(|(name, x)| Ok((name.clone(), an.rfft_prefix_consuming(&mut x.take(), len, bins)?))).collect::<Result<_>>()?;
    let driven_spec = chans[p.driven].1.clone();
    let (wrench, driven_wrench_time) = match &p.wrench {
        Some(w) => {
            let (spectra, time) = wrench_spectra(an, p, w, &chans, len, bins)?;
            (Some(spectra), time)
        }
        None => (None, None),
    };
    Ok(Spectra { ref_spec, chans, driven_spec, wrench, driven_wrench_time })
}

/// The wrench spectra of `p` (its series `w` used up), the axial inertia `removal` removed,
/// and the driven DOF's wrench as a time series for the change-point onset: the series itself
/// without an inertia to remove, else its spectrum back in time (band-limited to the bins
/// kept: the onset reads the fundamental of the sweep only).
fn wrench_spectra(
    an: &mut SpectrumAnalyzer,
    p: &Prepared,
    (w, removal): &PreparedWrench,
    chans: &[(String, Vec<Complex64>)],
    len: usize,
    bins: usize,
) -> Result<WrenchSpectra> {
    let driven_dof = POSE_CHANNELS.iter().position(|n| *n == p.chans[p.driven].0);
    let mut driven_time = None;
    if let (None, Some(d)) = (removal, driven_dof) {
        // The wrench series itself (its FFT consumes a copy).
        let series = w[d].take();
        driven_time = Some(series.clone());
        w[d].set(series);
    }
    let mut ws = w.iter().map(|s| an.rfft_prefix_consuming(&mut s.take(), len, bins)).collect::<Result<Vec<_>>>()?;
    if let Some((j0, inertia)) = removal {
        let legs: Vec<&[Complex64]> = LEG_CHANNELS
            .iter()
            .map(|n| {
                chans.iter().find(|(c, _)| c == n).map(|(_, s)| s.as_slice()).ok_or(AnalysisError::MissingChannel { channel: (*n).into() })
            })
            .collect::<Result<_>>()?;
        let legs: [&[Complex64]; 6] = std::array::from_fn(|i| legs[i]);
        remove_axial_inertia(&mut ws, &legs, j0, inertia, p.sample_rate_hz, len);
        if let Some(d) = driven_dof {
            let mut full = ws[d].clone();
            full.resize(len / 2 + 1, Complex64::new(0.0, 0.0));
            let mut series = an.irfft(&full, len)?;
            // The samples past the spectra's length (the end of the fade-out) are zeros.
            series.resize(p.driven_time.len(), 0.0);
            driven_time = Some(series);
        }
    }
    Ok((ws, driven_time))
}
