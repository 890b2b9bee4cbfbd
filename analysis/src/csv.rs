//! CSV text encoding of a [`Recording`] (pure: `&str` in, `String` out, no files).
//!
//! Layout: header `time_s,leg_1[m],...,cmd_z[m],...` (`name[unit]`), then one row per sample.
//! Numbers are written with Rust's shortest round-trip formatting (`{:e}`), so
//! [`write_csv`] followed by [`read_csv`] is bit-exact. Columns whose name starts with `cmd_`
//! are commands; the sample rate is derived from the (uniform) time column.

use crate::channels::{TIME_COLUMN, is_command};
use crate::error::{CsvError, Result};
use crate::recording::{Channel, Recording};
use std::fmt::Write as _;

/// Writes a recording as CSV text. Measured channels first, then commands. A recording whose
/// channels hold no samples at all (a run stopped before its first sample) gives the header
/// alone.
pub fn write_csv(rec: &Recording) -> Result<String> {
    write_csv_from(rec, 0.0)
}

/// [`write_csv`] with the first row at `t0_s` (row `i` at `t0_s + i / sample_rate_hz`), e.g.
/// block averages stamped at their blocks' centres; `t0_s == 0` is [`write_csv`] exactly.
pub fn write_csv_from(rec: &Recording, t0_s: f64) -> Result<String> {
    let mut chunks = csv_chunks(rec, t0_s, usize::MAX)?;
    let mut out = String::with_capacity((chunks.cols.len() + 1) * rec.len() * 24);
    while chunks.write_next(&mut out) {}
    Ok(out)
}

/// [`write_csv_from`] in pieces, for writing a long recording out without holding all of its
/// text: the first item is the header, then up to `rows_per_chunk` rows each. Concatenated,
/// the pieces are [`write_csv_from`]'s text exactly.
///
/// # Errors
/// The recording's channels differ in length (as [`Recording::validate`]).
pub fn csv_chunks(rec: &Recording, t0_s: f64, rows_per_chunk: usize) -> Result<CsvChunks<'_>> {
    if rec.channels.iter().chain(&rec.commands).any(|c| !c.samples.is_empty()) {
        rec.validate()?;
    }
    let cols: Vec<&Channel> = rec.channels.iter().chain(&rec.commands).collect();
    Ok(CsvChunks { rows: rec.len(), sample_rate_hz: rec.sample_rate_hz, cols, t0_s, step: rows_per_chunk.max(1), next: None })
}

/// The pieces of a recording's CSV text ([`csv_chunks`]).
#[derive(Debug)]
pub struct CsvChunks<'a> {
    rows: usize,
    sample_rate_hz: f64,
    cols: Vec<&'a Channel>,
    t0_s: f64,
    step: usize,
    /// The next row to write; `None` before the header.
    next: Option<usize>,
}

impl CsvChunks<'_> {
    /// Appends the next piece to `out`; false when there is none left.
    fn write_next(&mut self, out: &mut String) -> bool {
        let Some(start) = self.next else {
            out.push_str(TIME_COLUMN);
            for c in &self.cols {
                let _ = write!(out, ",{}[{}]", c.name, c.unit);
            }
            out.push('\n');
            self.next = Some(0);
            return true;
        };
        if start >= self.rows {
            return false;
        }
        let end = start.saturating_add(self.step).min(self.rows);
        for i in start..end {
            let t = i as f64 / self.sample_rate_hz;
            let _ = write!(out, "{:e}", if self.t0_s == 0.0 { t } else { self.t0_s + t });
            for c in &self.cols {
                let _ = write!(out, ",{:e}", c.samples[i]);
            }
            out.push('\n');
        }
        self.next = Some(end);
        true
    }
}

impl Iterator for CsvChunks<'_> {
    type Item = String;

    fn next(&mut self) -> Option<String> {
        let rows = match self.next {
            None => 0,
            Some(start) => self.step.min(self.rows.saturating_sub(start)),
        };
        let mut out = String::with_capacity((self.cols.len() + 1) * (rows + 1) * 24);
        self.write_next(&mut out).then_some(out)
    }
}

fn err(line: usize, reason: impl Into<String>) -> CsvError {
    CsvError { line, reason: reason.into() }
}

/// Reads CSV text written by [`write_csv`] (or any file with the same layout).
///
/// Errors carry the 1-based line and reason: bad header, wrong column count, unparsable or
/// non-finite numbers, fewer than two rows, non-uniform time step (relative tolerance 1e-6).
pub fn read_csv(text: &str) -> Result<Recording> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (hl, header) = lines.next().ok_or_else(|| err(1, "empty input"))?;
    let mut names = header.split(',').map(str::trim);
    if names.next() != Some(TIME_COLUMN) {
        return Err(err(hl + 1, format!("first column must be `{TIME_COLUMN}`")).into());
    }
    let mut cols = Vec::new();
    for h in names {
        let (name, unit) = match h.find('[') {
            Some(p) if h.ends_with(']') => (&h[..p], &h[p + 1..h.len() - 1]),
            Some(_) => return Err(err(hl + 1, format!("bad column header `{h}`")).into()),
            None => (h, ""),
        };
        if name.is_empty() {
            return Err(err(hl + 1, "empty column name").into());
        }
        cols.push(Channel::new(name, unit, Vec::new()));
    }
    if cols.is_empty() {
        return Err(err(hl + 1, "no data columns").into());
    }
    let mut times = Vec::new();
    let mut row_lines = Vec::new();
    for (ln, line) in lines {
        let mut fields = line.split(',');
        let parse = |f: Option<&str>, what: &str| -> std::result::Result<f64, CsvError> {
            let f = f.ok_or_else(|| err(ln + 1, format!("missing column `{what}`")))?;
            let v: f64 = f.trim().parse().map_err(|_| err(ln + 1, format!("cannot parse `{f}` in column `{what}`")))?;
            if v.is_finite() { Ok(v) } else { Err(err(ln + 1, format!("non-finite value in column `{what}`"))) }
        };
        times.push(parse(fields.next(), TIME_COLUMN)?);
        for c in cols.iter_mut() {
            let v = parse(fields.next(), &c.name)?;
            c.samples.push(v);
        }
        if fields.next().is_some() {
            return Err(err(ln + 1, "too many columns").into());
        }
        row_lines.push(ln + 1);
    }
    if times.len() < 2 {
        return Err(err(hl + 2, "need at least two data rows to derive the sample rate").into());
    }
    let n = times.len();
    let span = times[n - 1] - times[0];
    if span <= 0.0 {
        return Err(err(row_lines[n - 1], "time does not increase").into());
    }
    let estimate = (n - 1) as f64 / span;
    // Prefer a rounded rate that reproduces every time stamp bit-exactly (as written by write_csv).
    let exact = [12, 9, 6, 15]
        .iter()
        .map(|&digits| round_sig(estimate, digits))
        .find(|&fs| times.iter().enumerate().all(|(i, &t)| t == i as f64 / fs));
    let fs = exact.unwrap_or(estimate);
    let dt = times[1] - times[0];
    for i in 1..n {
        let step = times[i] - times[i - 1];
        if (step - dt).abs() > 1e-6 * dt {
            return Err(err(row_lines[i], format!("non-uniform time step at t = {} s", times[i])).into());
        }
    }
    let (commands, channels): (Vec<_>, Vec<_>) = cols.into_iter().partition(|c| is_command(&c.name));
    let rec = Recording { sample_rate_hz: fs, channels, commands };
    rec.validate()?;
    Ok(rec)
}

fn round_sig(x: f64, digits: i32) -> f64 {
    if x == 0.0 {
        return 0.0;
    }
    let mag = x.abs().log10().floor() as i32;
    let scale = 10f64.powi(digits - 1 - mag);
    (x * scale).round() / scale
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::AnalysisError;

    #[test]
    fn chunks_concatenate_to_the_whole_text() {
        let r = rec();
        for step in [1, 7, 50, 1000] {
            let pieces: Vec<String> = csv_chunks(&r, 0.0, step).unwrap().collect();
            assert_eq!(pieces.len(), 1 + r.len().div_ceil(step), "header + ceil(50 / {step}) pieces");
            assert_eq!(pieces.concat(), write_csv(&r).unwrap());
        }
        let empty = Recording { sample_rate_hz: 1000.0, channels: vec![Channel::new("z", "m", vec![])], commands: vec![] };
        assert_eq!(csv_chunks(&empty, 0.0, 10).unwrap().collect::<Vec<_>>(), vec!["time_s,z[m]\n".to_owned()]);
    }

    fn rec() -> Recording {
        let n = 50;
        Recording {
            sample_rate_hz: 1000.0,
            channels: vec![
                Channel::new("leg_1", "m", (0..n).map(|i| 0.42 + 1e-3 * (i as f64 * 0.37).sin()).collect()),
                Channel::new("z", "m", (0..n).map(|i| 0.4 + 1e-17 * i as f64).collect()),
            ],
            commands: vec![Channel::new("cmd_z", "m", (0..n).map(|i| (i as f64 * 0.1).cos() / 3.0).collect())],
        }
    }

    #[test]
    fn a_recording_without_samples_is_the_header_alone() {
        let mut r = rec();
        for c in r.channels.iter_mut().chain(r.commands.iter_mut()) {
            c.samples.clear();
        }
        assert_eq!(write_csv(&r).unwrap(), "time_s,leg_1[m],z[m],cmd_z[m]\n");
        r.channels[0].samples.push(0.4);
        assert!(write_csv(&r).is_err(), "channels of different lengths are still refused");
    }

    #[test]
    fn round_trip_is_bit_exact() {
        let r = rec();
        let text = write_csv(&r).unwrap();
        assert!(text.starts_with("time_s,leg_1[m],z[m],cmd_z[m]\n"));
        let back = read_csv(&text).unwrap();
        assert_eq!(back, r);
        let mut odd = r;
        odd.sample_rate_hz = 333.333_333_333_333_3;
        assert_eq!(read_csv(&write_csv(&odd).unwrap()).unwrap(), odd);
    }

    #[test]
    fn errors_carry_line_numbers() {
        let text = "time_s,z[m]\n0,1\n0.001,x\n";
        match read_csv(text) {
            Err(AnalysisError::Csv(CsvError { line, .. })) => assert_eq!(line, 3),
            other => panic!("unexpected {other:?}"),
        }
        let text = "time_s,z[m]\n0,1\n0.001,2\n0.005,3\n";
        match read_csv(text) {
            Err(AnalysisError::Csv(CsvError { line, reason })) => {
                assert_eq!(line, 4, "{reason}")
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(read_csv("").is_err());
        assert!(read_csv("t,z\n").is_err());
        assert!(read_csv("time_s,z[m]\n0,1,2\n").is_err());
    }
}
