//! The binary layout of a stored channel: lossless, compact, documented (see `docs/SERVICE.md`).
//!
//! Every channel is one blob:
//!
//! | bytes | content |
//! |-------|---------|
//! | 4     | magic `HXC1` |
//! | 1     | encoding: `0` raw, `1` quantised, `2` float, `3` FK residual |
//! | 4     | sample count `n`, u32 little-endian |
//! | 8     | (encoding 1 only) quantisation step, f64 little-endian |
//! | rest  | payload |
//!
//! - `0` raw: `n` f64 little-endian.
//! - `1` quantised: every sample is exactly `k * step` for an integer `k` (what a sensor with
//!   that resolution reads). The second differences of `k` are zigzag-mapped and written as
//!   LEB128 varints, and that stream is zstd-compressed (level 1).
//! - `2` float: each sample's IEEE-754 bits XOR the previous sample's bits, split into 8 byte
//!   planes (all least significant bytes first, ..., all sign/exponent bytes last), and the
//!   planes are zstd-compressed.
//!
//! - `3` FK residual (the measured pose `x, y, z, roll, pitch, yaw`): the bench computes the
//!   pose by forward kinematics of the measured leg lengths, starting from the previous pose.
//!   The codec does the same (the run's stored bench parameters give the hexapod; Newton
//!   tolerance 1e-10 m, at most 30 iterations; the first sample starts from the neutral pose)
//!   and stores only each sample's bits XOR the predicted bits, as 8 byte planes,
//!   zstd-compressed. A prediction that misses costs bytes, never exactness.
//!
//! The encoder checks the quantised form bit for bit and falls back to `2` (and `0` if that
//! does not shrink), so decoding always gives back the very same bits.

use thiserror::Error;

const MAGIC: &[u8; 4] = b"HXC1";
const ZSTD_LEVEL: i32 = 1;

/// A blob that is not a valid channel.
#[derive(Debug, Error)]
#[error("corrupt channel blob: {0}")]
pub struct CodecError(pub String);

fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

fn header(enc: u8, n: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(64);
    out.extend_from_slice(MAGIC);
    out.push(enc);
    out.extend_from_slice(&(n as u32).to_le_bytes());
    out
}

fn encode_raw(samples: &[f64]) -> Vec<u8> {
    let mut out = header(0, samples.len());
    for s in samples {
        out.extend_from_slice(&s.to_le_bytes());
    }
    out
}

fn quantised(samples: &[f64], step: f64) -> Option<Vec<i64>> {
    if !(step.is_finite() && step > 0.0) {
        return None;
    }
    let mut ks = Vec::with_capacity(samples.len());
    for &x in samples {
        let k = (x / step).round();
        if !k.is_finite() || k.abs() > 2f64.powi(52) || (k * step).to_bits() != x.to_bits() {
            return None;
        }
        ks.push(k as i64);
    }
    Some(ks)
}

fn encode_quantised(ks: &[i64], step: f64) -> Option<Vec<u8>> {
    let mut stream = Vec::with_capacity(ks.len() * 2);
    let (mut p1, mut p2) = (0i64, 0i64);
    for &k in ks {
        let d = k.wrapping_sub(2i64.wrapping_mul(p1)).wrapping_add(p2);
        p2 = p1;
        p1 = k;
        let mut v = zigzag(d);
        loop {
            let b = (v & 0x7f) as u8;
            v >>= 7;
            if v == 0 {
                stream.push(b);
                break;
            }
            stream.push(b | 0x80);
        }
    }
    let z = zstd::bulk::compress(&stream, ZSTD_LEVEL).ok()?;
    let mut out = header(1, ks.len());
    out.extend_from_slice(&step.to_le_bytes());
    out.extend_from_slice(&z);
    Some(out)
}

fn encode_float(samples: &[f64]) -> Option<Vec<u8>> {
    let n = samples.len();
    let mut planes = vec![0u8; n * 8];
    let mut prev = 0u64;
    for (i, s) in samples.iter().enumerate() {
        let bits = s.to_bits();
        let x = bits ^ prev;
        prev = bits;
        for b in 0..8 {
            planes[b * n + i] = (x >> (8 * b)) as u8;
        }
    }
    let z = zstd::bulk::compress(&planes, ZSTD_LEVEL).ok()?;
    let mut out = header(2, n);
    out.extend_from_slice(&z);
    Some(out)
}

fn planes_zstd(enc: u8, words: impl ExactSizeIterator<Item = u64>) -> Option<Vec<u8>> {
    let n = words.len();
    let mut planes = vec![0u8; n * 8];
    for (i, x) in words.enumerate() {
        for b in 0..8 {
            planes[b * n + i] = (x >> (8 * b)) as u8;
        }
    }
    let z = zstd::bulk::compress(&planes, ZSTD_LEVEL).ok()?;
    let mut out = header(enc, n);
    out.extend_from_slice(&z);
    Some(out)
}

fn unplanes(blob: &[u8], n: usize) -> Result<Vec<u64>, CodecError> {
    let planes = zstd::bulk::decompress(blob.get(9..).unwrap_or_default(), n * 8).map_err(|e| CodecError(e.to_string()))?;
    if planes.len() != n * 8 {
        return Err(CodecError("plane length mismatch".into()));
    }
    Ok((0..n)
        .map(|i| {
            let mut x = 0u64;
            for b in 0..8 {
                x |= u64::from(planes[b * n + i]) << (8 * b);
            }
            x
        })
        .collect())
}

/// The forward kinematics of encoding `3`, sample by sample: the pose the bench's FK gives
/// for sample `i`'s legs from `guess` (the previous sample's pose). It keeps the inverse
/// kinematics of the last prediction, so that when `guess` is that prediction, bit for bit
/// (a zero residual, the usual case), the Newton solve starts without computing it again;
/// the poses are the very same as [`hexbench_sim::Hexapod::forward`]'s.
struct Predictor<'a> {
    hex: &'a hexbench_sim::Hexapod,
    /// The last prediction and its inverse kinematics.
    last: Option<(hexbench_sim::Pose, hexbench_sim::LegState)>,
}

impl<'a> Predictor<'a> {
    const OPTS: hexbench_sim::FkOptions = hexbench_sim::FkOptions { tolerance_m: 1e-10, max_iterations: 30, singular_rcond: 1e-9 };

    fn new(hex: &'a hexbench_sim::Hexapod) -> Self {
        Self { hex, last: None }
    }

    fn predict(&mut self, legs: &[&[f64]; 6], i: usize, guess: &hexbench_sim::Pose) -> hexbench_sim::Pose {
        let l = nalgebra::Vector6::from_fn(|k, _| legs[k][i]);
        let mut state = match self.last.take() {
            Some((p, state)) if p.iter().zip(guess.iter()).all(|(a, b)| a.to_bits() == b.to_bits()) => state,
            _ => self.hex.legs(guess),
        };
        match self.hex.forward_warm(&l, guess, &mut state, &Self::OPTS) {
            Ok((p, _)) => {
                self.last = Some((p, state));
                p
            }
            Err(_) => *guess,
        }
    }
}

/// Encodes the six pose channels as FK residuals (encoding `3`); `None` when the lengths differ.
#[allow(clippy::needless_range_loop)] // six parallel channels, indexed by sample
pub fn encode_pose(hex: &hexbench_sim::Hexapod, legs: &[&[f64]; 6], pose: &[&[f64]; 6]) -> Option<[Vec<u8>; 6]> {
    let n = pose[0].len();
    if legs.iter().chain(pose).any(|c| c.len() != n) {
        return None;
    }
    let mut res: [Vec<u64>; 6] = Default::default();
    let mut guess = hex.neutral_pose();
    let mut fk = Predictor::new(hex);
    for i in 0..n {
        let p = fk.predict(legs, i, &guess);
        for k in 0..6 {
            res[k].push(pose[k][i].to_bits() ^ p[k].to_bits());
            guess[k] = pose[k][i];
        }
    }
    let mut out: [Vec<u8>; 6] = Default::default();
    for k in 0..6 {
        out[k] = planes_zstd(3, res[k].iter().copied())?;
    }
    Some(out)
}

/// Whether a blob is an FK residual (needs [`decode_pose`]).
pub fn is_pose_residual(blob: &[u8]) -> bool {
    blob.get(..4) == Some(MAGIC.as_slice()) && blob.get(4) == Some(&3)
}

/// Decodes six FK-residual blobs given the decoded leg channels.
///
/// # Errors
/// When a blob is corrupt or the lengths differ.
#[allow(clippy::needless_range_loop)] // six parallel channels, indexed by sample
pub fn decode_pose(hex: &hexbench_sim::Hexapod, legs: &[&[f64]; 6], blobs: &[&[u8]; 6]) -> Result<[Vec<f64>; 6], CodecError> {
    let mut res: [Vec<u64>; 6] = Default::default();
    for k in 0..6 {
        if !is_pose_residual(blobs[k]) {
            return Err(CodecError("not an FK residual".into()));
        }
        let n = read_u32(blobs[k], 5)? as usize;
        res[k] = unplanes(blobs[k], n)?;
    }
    let n = res[0].len();
    if res.iter().any(|r| r.len() != n) || legs.iter().any(|l| l.len() != n) {
        return Err(CodecError("pose and leg lengths differ".into()));
    }
    let mut out: [Vec<f64>; 6] = Default::default();
    let mut guess = hex.neutral_pose();
    let mut fk = Predictor::new(hex);
    for i in 0..n {
        let p = fk.predict(legs, i, &guess);
        for k in 0..6 {
            let v = f64::from_bits(p[k].to_bits() ^ res[k][i]);
            out[k].push(v);
            guess[k] = v;
        }
    }
    Ok(out)
}

/// Encodes a channel. `step` is the sensor's resolution when it has one (tried first).
pub fn encode(samples: &[f64], step: Option<f64>) -> Vec<u8> {
    let mut best = encode_raw(samples);
    if let Some(step) = step
        && let Some(ks) = quantised(samples, step)
        && let Some(q) = encode_quantised(&ks, step)
        && q.len() < best.len()
    {
        best = q;
    }
    if best[4] == 0
        && let Some(f) = encode_float(samples)
        && f.len() < best.len()
    {
        best = f;
    }
    best
}

fn read_u32(b: &[u8], at: usize) -> Result<u32, CodecError> {
    b.get(at..at + 4).map(|s| u32::from_le_bytes([s[0], s[1], s[2], s[3]])).ok_or_else(|| CodecError("truncated header".into()))
}

fn read_f64(b: &[u8], at: usize) -> Result<f64, CodecError> {
    let s = b.get(at..at + 8).ok_or_else(|| CodecError("truncated header".into()))?;
    let mut a = [0u8; 8];
    a.copy_from_slice(s);
    Ok(f64::from_le_bytes(a))
}

/// Decodes a blob written by [`encode`].
///
/// # Errors
/// When the blob is not a valid channel.
pub fn decode(blob: &[u8]) -> Result<Vec<f64>, CodecError> {
    if blob.get(..4) != Some(MAGIC.as_slice()) {
        return Err(CodecError("bad magic".into()));
    }
    let enc = *blob.get(4).ok_or_else(|| CodecError("truncated header".into()))?;
    let n = read_u32(blob, 5)? as usize;
    match enc {
        0 => {
            let body = &blob[9..];
            if body.len() != n * 8 {
                return Err(CodecError("raw length mismatch".into()));
            }
            Ok(body.chunks_exact(8).map(|c| f64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]])).collect())
        }
        1 => {
            let step = read_f64(blob, 9)?;
            let stream = zstd::bulk::decompress(&blob[17..], n * 10 + 16).map_err(|e| CodecError(e.to_string()))?;
            let mut out = Vec::with_capacity(n);
            let (mut p1, mut p2) = (0i64, 0i64);
            let mut it = stream.iter();
            for _ in 0..n {
                let (mut v, mut shift) = (0u64, 0u32);
                loop {
                    let b = *it.next().ok_or_else(|| CodecError("truncated varint stream".into()))?;
                    if shift > 63 {
                        return Err(CodecError("varint overflow".into()));
                    }
                    v |= u64::from(b & 0x7f) << shift;
                    shift += 7;
                    if b & 0x80 == 0 {
                        break;
                    }
                }
                let k = unzigzag(v).wrapping_add(2i64.wrapping_mul(p1)).wrapping_sub(p2);
                p2 = p1;
                p1 = k;
                out.push(k as f64 * step);
            }
            Ok(out)
        }
        2 => {
            let planes = zstd::bulk::decompress(&blob[9..], n * 8).map_err(|e| CodecError(e.to_string()))?;
            if planes.len() != n * 8 {
                return Err(CodecError("float length mismatch".into()));
            }
            let mut prev = 0u64;
            Ok((0..n)
                .map(|i| {
                    let mut x = 0u64;
                    for b in 0..8 {
                        x |= u64::from(planes[b * n + i]) << (8 * b);
                    }
                    prev ^= x;
                    f64::from_bits(prev)
                })
                .collect())
        }
        3 => Err(CodecError("an FK residual decodes with its run's legs (decode_pose)".into())),
        e => Err(CodecError(format!("unknown encoding {e}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn same_bits(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }

    #[test]
    fn quantised_channels_round_trip_bit_for_bit() {
        let step = 1e-6;
        let x: Vec<f64> = (0..5000).map(|i| ((0.6 + 0.001 * (i as f64 * 0.07).sin()) / step).round() * step).collect();
        let blob = encode(&x, Some(step));
        assert_eq!(blob[4], 1);
        assert!(blob.len() < x.len() * 2, "{}", blob.len());
        assert!(same_bits(&decode(&blob).unwrap(), &x));
    }

    #[test]
    fn floats_round_trip_bit_for_bit_with_special_values() {
        let mut x: Vec<f64> = (0..3000).map(|i| (i as f64 * 0.013).cos() * 1e-3).collect();
        x.extend([0.0, -0.0, f64::MIN_POSITIVE, f64::MAX, 1e-310]);
        let blob = encode(&x, Some(1e-6));
        assert!(same_bits(&decode(&blob).unwrap(), &x));
        let zeros = vec![0.0; 90001];
        assert!(encode(&zeros, None).len() < 200);
        assert!(same_bits(&decode(&encode(&[], None)).unwrap(), &[]));
    }

    #[test]
    fn corrupt_blobs_are_errors_not_panics() {
        // Each encoding (raw, quantised, float): every truncation is an error, not a panic
        // and not a shorter series; an unknown encoding byte is an error.
        let ramp: Vec<f64> = (0..64).map(|i| f64::from(i) * 1e-6).collect();
        let smooth: Vec<f64> = (0..64).map(|i| (f64::from(i) * 0.1).sin()).collect();
        let blobs = [encode(&[1.0, 2.0, 3.0], None), encode(&ramp, Some(1e-6)), encode(&smooth, None)];
        let mut encodings: Vec<u8> = blobs.iter().map(|b| b[4]).collect();
        encodings.dedup();
        assert!(encodings.len() >= 2, "the blobs cover more than one encoding: {encodings:?}");
        for blob in &blobs {
            assert!(decode(blob).is_ok());
            for cut in 0..blob.len() {
                let r = decode(&blob[..cut]);
                assert!(r.is_err(), "encoding {}: {cut} of {} bytes decoded as {:?}", blob[4], blob.len(), r.map(|v| v.len()));
            }
            let mut bad = blob.clone();
            bad[4] = 0xEE;
            assert!(decode(&bad).is_err());
        }
        assert_eq!(decode(b"nope").unwrap_err().0, "bad magic");
    }

    /// The pose codec (FK residuals against the leg lengths) gives back the pose bit for bit,
    /// on a short simulated run; a residual blob that is not one is an error.
    /// A short simulated dwell (2.5 s at 5 Hz in z on the pneumatic bench) and its run.
    fn dwell() -> (hexbench_sim::ValidJob, hexbench_sim::RunOutput) {
        let text = r#"{"bench": {"model": "pneumatic"}, "payload": {"mass_kg": 20},
            "excitation": {"type": "dwell", "dofs": {"z": 1}, "freq_hz": 5, "duration_s": 2.5, "amplitude": {"displacement": 0.0005}}}"#;
        let (_, job) = crate::jobfile::parse_and_validate(text).unwrap();
        let out = job.run(&mut |_| true).unwrap();
        (job, out)
    }

    /// The six channels `names` of a run.
    fn six<'a>(out: &'a hexbench_sim::RunOutput, names: &[&str; 6]) -> [&'a [f64]; 6] {
        std::array::from_fn(|k| out.channels.iter().find(|c| c.name == names[k]).unwrap().samples.as_slice())
    }

    #[test]
    fn pose_codec_round_trip_is_bit_exact() {
        let (job, out) = dwell();
        let legs = six(&out, &hexbench_core::layout::LEG_NAMES);
        let pose = six(&out, &hexbench_core::layout::DOF_NAMES);
        assert!(pose[0].len() > 400);
        let blobs = encode_pose(job.bench().hexapod(), &legs, &pose).unwrap();
        let refs: [&[u8]; 6] = std::array::from_fn(|k| blobs[k].as_slice());
        let back = decode_pose(job.bench().hexapod(), &legs, &refs).unwrap();
        for k in 0..6 {
            assert_eq!(back[k].len(), pose[k].len());
            assert!(back[k].iter().zip(pose[k]).all(|(a, b)| a.to_bits() == b.to_bits()), "DOF {k}");
        }
        let plain = encode(pose[0], None);
        let mut wrong = refs;
        wrong[2] = plain.as_slice();
        assert_eq!(decode_pose(job.bench().hexapod(), &legs, &wrong).unwrap_err().0, "not an FK residual");
        let short: [&[f64]; 6] = std::array::from_fn(|k| &legs[k][..10]);
        assert_eq!(decode_pose(job.bench().hexapod(), &short, &refs).unwrap_err().0, "pose and leg lengths differ");
    }

    /// The predictor's warm start gives the very poses of a cold `Hexapod::forward` from the
    /// same guess, so blobs stored before it decode the same: on a simulated run, with guesses
    /// that are its last prediction (the warm path) and guesses moved off it by a micrometre
    /// (the cold path).
    #[test]
    fn the_predictor_gives_the_poses_of_a_cold_forward() {
        let (job, out) = dwell();
        let legs = six(&out, &hexbench_core::layout::LEG_NAMES);
        let hex = job.bench().hexapod();
        let mut fk = Predictor::new(hex);
        let mut guess = hex.neutral_pose();
        for i in 0..legs[0].len() {
            if i % 7 == 3 {
                guess[2] += 1e-6;
            }
            let p = fk.predict(&legs, i, &guess);
            let l = nalgebra::Vector6::from_fn(|k, _| legs[k][i]);
            let cold = hex.forward(&l, &guess, &Predictor::OPTS).map_or(guess, |(p, _)| p);
            assert!(p.iter().zip(cold.iter()).all(|(a, b)| a.to_bits() == b.to_bits()), "sample {i}");
            guess = p;
        }
    }
}

#[cfg(test)]
mod size_probe {
    #[test]
    #[ignore = "prints per-channel sizes of a seed 001 config 1 run"]
    fn probe() {
        let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../tests/faults/seed001-config1.json")).unwrap();
        let (_, job) = crate::jobfile::parse_and_validate(&text).unwrap();
        let out = job.run(&mut |_| true).unwrap();
        let mut total = 0;
        for s in out.channels.iter().chain(&out.commands) {
            let step = crate::bridge::sensor_resolution(job.bench())(&s.name);
            let b = super::encode(&s.samples, step);
            total += b.len();
            eprintln!("{:>12} enc {} {:>9} bytes", s.name, b[4], b.len());
        }
        eprintln!("total {total}");
        let ch = |n: &str| out.channels.iter().find(|c| c.name == n).unwrap().samples.as_slice();
        let legs: [&[f64]; 6] = std::array::from_fn(|k| ch(hexbench_core::layout::LEG_NAMES[k]));
        let pose: [&[f64]; 6] = std::array::from_fn(|k| ch(hexbench_core::layout::DOF_NAMES[k]));
        let t = std::time::Instant::now();
        let blobs = super::encode_pose(job.bench().hexapod(), &legs, &pose).unwrap();
        eprintln!("pose encode {:?}: {:?}", t.elapsed(), blobs.iter().map(Vec::len).collect::<Vec<_>>());
        let t = std::time::Instant::now();
        let refs: [&[u8]; 6] = std::array::from_fn(|k| blobs[k].as_slice());
        let back = super::decode_pose(job.bench().hexapod(), &legs, &refs).unwrap();
        eprintln!("pose decode {:?}", t.elapsed());
        for k in 0..6 {
            assert!(back[k].iter().zip(pose[k]).all(|(a, b)| a.to_bits() == b.to_bits()));
        }
    }
}
