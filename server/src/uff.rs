//! UFF (universal file format) dataset 58 writer: function records for modal-analysis tools,
//! and the node, direction and units each spectrum channel takes (shared with the API's JSON
//! spectra, so both say the same).
//!
//! Per stored spectrum channel, as separate sets: the run's complex FRF (function type 4,
//! complex double), the baseline's complex FRF (type 4), and the run's coherence (type 6,
//! real double, when it was stored); abscissa in Hz, uneven spacing (x, value pairs). Record
//! 1 (ID line 1) says which set it is: `hexbench run 5 run z/cmd_z FRF`,
//! `... baseline z/cmd_z FRF`, `... run z/cmd_z coherence`.
//!
//! Nodes and directions (docs/SERVICE.md): node 1 is the platform (the pose's origin),
//! directions 1..6 = +X +Y +Z +RX +RY +RZ for the pose DOFs x, y, z, roll, pitch, yaw and for
//! the wrench's forces and moments; legs are nodes 11..16 and pressures nodes 21..26, each
//! with direction 0 (scalar: along the leg's own axis). The reference is the driven DOF's
//! command at node 1 in its direction (for wrench channels, the driven pose DOF itself: their
//! FRF is a dynamic stiffness).

use hexbench_core::layout::{self, DOF_NAMES, DOF_UNITS, LEG_NAMES, WRENCH_UNITS};

use crate::store::SpectrumPoint;

/// UFF specific data types (records 8-11, field 1).
const FREQUENCY: i32 = 18;
const DISPLACEMENT: i32 = 8;
const REACTION_FORCE: i32 = 9;
const UNKNOWN: i32 = 0;

/// One side of an FRF (response or reference): where it is and what it is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Axis {
    /// Channel name (`z`, `leg_3`, `wrench_x`, `cmd_z`).
    pub name: String,
    /// SI unit (`m`, `rad`, `N`, `N m`).
    pub unit: &'static str,
    /// UFF node.
    pub node: i64,
    /// UFF direction: 0 scalar, 1..6 = +X +Y +Z +RX +RY +RZ.
    pub dir: i32,
    /// UFF specific data type (8 displacement, 9 reaction force).
    pub data_type: i32,
    /// Exponents of length and force in the unit (m: 1, 0; rad: 0, 0; N: 0, 1; N m: 1, 1).
    pub exponents: (i32, i32),
}

fn exponents(unit: &str) -> (i32, i32) {
    match unit {
        "m" => (1, 0),
        "N" => (0, 1),
        "N m" => (1, 1),
        "Pa" => (-2, 1),
        _ => (0, 0),
    }
}

/// Where and what a channel is, by its name: a pose DOF (node 1, its direction), a wrench DOF
/// (node 1, a reaction force or moment), a leg (node 11..16) or a pressure (21..26), or a
/// command (node 1, its DOF's direction). `None` for a name none of these.
pub fn axis_of(name: &str) -> Option<Axis> {
    let axis = |node: i64, dir: i32, unit: &'static str, data_type: i32| Axis {
        name: name.to_owned(),
        unit,
        node,
        dir,
        data_type,
        exponents: exponents(unit),
    };
    if let Some(d) = DOF_NAMES.iter().position(|n| *n == name) {
        return Some(axis(1, d as i32 + 1, DOF_UNITS[d], DISPLACEMENT));
    }
    if let Some(d) = layout::command_dof(name) {
        return Some(axis(1, d as i32 + 1, DOF_UNITS[d], DISPLACEMENT));
    }
    if let Some(d) = layout::wrench_dof(name) {
        return Some(axis(1, d as i32 + 1, WRENCH_UNITS[d], REACTION_FORCE));
    }
    if let Some(i) = LEG_NAMES.iter().position(|n| *n == name) {
        return Some(axis(11 + i as i64, 0, "m", DISPLACEMENT));
    }
    let pressure = name.strip_prefix("pressure_").and_then(|k| k.parse::<i64>().ok()).filter(|k| (1..=6).contains(k));
    pressure.map(|k| axis(20 + k, 0, "Pa", 15))
}

/// The response and reference of a spectrum channel's FRF: the channel against the reference
/// command, or for a wrench channel against the driven pose DOF (`reference` is the command,
/// e.g. `cmd_z`).
pub fn frf_axes(channel: &str, reference: &str) -> Option<(Axis, Axis)> {
    let response = axis_of(channel)?;
    let reference =
        if response.data_type == REACTION_FORCE { axis_of(reference.strip_prefix(layout::COMMAND_PREFIX)?)? } else { axis_of(reference)? };
    Some((response, reference))
}

/// Fortran-style `Ew.d`: `d` mantissa decimals, a signed two-digit exponent, right-aligned.
fn fe(v: f64, w: usize, d: usize) -> String {
    let v = if v.is_finite() { v } else { 0.0 };
    let s = format!("{v:.d$e}");
    let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
    let e: i32 = e.parse().unwrap_or(0);
    let sign = if e < 0 { '-' } else { '+' };
    format!("{:>w$}", format!("{m}E{sign}{:02}", e.abs()))
}

fn text(s: &str, n: usize) -> String {
    let s: String = s.chars().filter(|c| c.is_ascii() && !c.is_ascii_control()).take(n).collect();
    format!("{s:<n$}")
}

/// What one set holds.
enum Values<'a> {
    /// A complex FRF: magnitudes and phases (rad).
    Complex(&'a [(f64, f64, f64)]),
    /// Real values (coherence, or a magnitude stored without its phase).
    Real(&'a [(f64, f64)]),
}

/// One record's header fields.
struct Set<'a> {
    run_id: i64,
    fid: usize,
    which: &'a str,
    what: &'a str,
    func_type: i32,
    response: &'a Axis,
    reference: &'a Axis,
    /// Ordinate numerator: (data type, exponents, label, unit).
    numerator: (i32, (i32, i32), &'a str, &'a str),
    /// Ordinate denominator.
    denominator: (i32, (i32, i32), &'a str, &'a str),
    note: &'a str,
}

fn axis_line(out: &mut String, data_type: i32, (len, force): (i32, i32), label: &str, unit: &str) {
    out.push_str(&format!("{data_type:>10}{len:>5}{force:>5}{:>5} {} {}\n", 0, text(label, 20), text(unit, 20)));
}

fn write_set(out: &mut String, s: &Set<'_>, values: Values<'_>) {
    let (r, q) = (s.response, s.reference);
    out.push_str("    -1\n    58\n");
    // Records 1-5: ID lines. 1 says which set this is; 2 the FRF's channels and unit.
    out.push_str(&text(&format!("hexbench run {} {} {}/{} {}", s.run_id, s.which, r.name, q.name, s.what), 80));
    out.push('\n');
    out.push_str(&text(&format!("set={} response={} [{}] reference={} [{}]", s.which, r.name, r.unit, q.name, q.unit), 80));
    out.push('\n');
    out.push_str(&text("NONE", 80));
    out.push('\n');
    out.push_str(&text(&format!("hexbench {}", crate::SOFTWARE_VERSION), 80));
    out.push('\n');
    out.push_str(&text(s.note, 80));
    out.push('\n');
    // Record 6: function type, id, version, load case, response and reference entity/node/direction.
    out.push_str(&format!(
        "{:>5}{:>10}{:>5}{:>10} {}{:>10}{:>4} {}{:>10}{:>4}\n",
        s.func_type,
        s.fid,
        0,
        0,
        text(&r.name, 10),
        r.node,
        r.dir,
        text(&q.name, 10),
        q.node,
        q.dir
    ));
    // Record 7: ordinate data type (4 real double, 6 complex double), points, uneven spacing.
    let (ord, n) = match &values {
        Values::Complex(v) => (6, v.len()),
        Values::Real(v) => (4, v.len()),
    };
    out.push_str(&format!("{:>10}{:>10}{:>10}{}{}{}\n", ord, n, 0, fe(0.0, 13, 5), fe(0.0, 13, 5), fe(0.0, 13, 5)));
    // Records 8-11: abscissa, ordinate numerator, ordinate denominator, z axis.
    axis_line(out, FREQUENCY, (0, 0), "Frequency", "Hz");
    let (t, e, l, u) = s.numerator;
    axis_line(out, t, e, l, u);
    let (t, e, l, u) = s.denominator;
    axis_line(out, t, e, l, u);
    axis_line(out, UNKNOWN, (0, 0), "NONE", "NONE");
    // Record 12: complex uneven: one (x, re, im) per line, E13.5 2E20.12; real uneven: two
    // (x, y) pairs per line, 2(E13.5, E20.12).
    match values {
        Values::Complex(v) => {
            for (f, mag, phase) in v {
                out.push_str(&fe(*f, 13, 5));
                out.push_str(&fe(mag * phase.cos(), 20, 12));
                out.push_str(&fe(mag * phase.sin(), 20, 12));
                out.push('\n');
            }
        }
        Values::Real(v) => {
            for pair in v.chunks(2) {
                for (f, y) in pair {
                    out.push_str(&fe(*f, 13, 5));
                    out.push_str(&fe(*y, 20, 12));
                }
                out.push('\n');
            }
        }
    }
    out.push_str("    -1\n");
}

/// Writes every channel's spectra of a run as UFF58 records (see the module docs); `reference`
/// is the command the FRFs are referred to. Channels whose name has no node are left out.
pub fn write_uff58(run_id: i64, reference: &str, spectra: &[(String, Vec<SpectrumPoint>)]) -> String {
    let mut out = String::new();
    let mut fid = 0;
    for (channel, points) in spectra {
        let Some((r, q)) = frf_axes(channel, reference) else { continue };
        let frf_unit = format!("{}/{}", r.unit, q.unit);
        let numerator = (r.data_type, r.exponents, r.name.as_str(), r.unit);
        let denominator = (q.data_type, q.exponents, q.name.as_str(), q.unit);
        // (f, magnitude, phase) with every phase stored, else (f, magnitude).
        type Frf = (Vec<(f64, f64, f64)>, Vec<(f64, f64)>);
        let frf = |which: &'static str| -> Frf {
            let get = |p: &SpectrumPoint| match which {
                "run" => (p.run_magnitude, p.run_phase_rad),
                _ => (p.baseline_magnitude, p.baseline_phase_rad),
            };
            if points.iter().all(|p| get(p).1.is_some()) {
                (points.iter().map(|p| (p.freq_hz, get(p).0, get(p).1.unwrap_or(0.0))).collect(), Vec::new())
            } else {
                (Vec::new(), points.iter().map(|p| (p.freq_hz, get(p).0)).collect())
            }
        };
        for which in ["run", "baseline"] {
            fid += 1;
            let (complex, real) = frf(which);
            let note = if real.is_empty() {
                format!("H1 FRF {frf_unit} (single-block estimate on the analysis grid)")
            } else {
                format!("|FRF| {frf_unit}: magnitude only (stored before phases)")
            };
            let set =
                Set { run_id, fid, which, what: "FRF", func_type: 4, response: &r, reference: &q, numerator, denominator, note: &note };
            let values = if real.is_empty() { Values::Complex(&complex) } else { Values::Real(&real) };
            write_set(&mut out, &set, values);
        }
        let coherence: Option<Vec<(f64, f64)>> = points.iter().map(|p| p.coherence.map(|c| (p.freq_hz, c))).collect();
        if let Some(c) = coherence.filter(|c| !c.is_empty()) {
            fid += 1;
            let set = Set {
                run_id,
                fid,
                which: "run",
                what: "coherence",
                func_type: 6,
                response: &r,
                reference: &q,
                numerator: (UNKNOWN, (0, 0), "coherence", "none"),
                denominator: (UNKNOWN, (0, 0), "NONE", "NONE"),
                note: "magnitude-squared coherence, Welch segment-averaged",
            };
            write_set(&mut out, &set, Values::Real(&c));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fortran_exponents() {
        assert_eq!(fe(12.345, 13, 5), "  1.23450E+01");
        assert_eq!(fe(-0.00012, 13, 5), " -1.20000E-04");
        assert_eq!(fe(0.0, 13, 5), "  0.00000E+00");
    }

    #[test]
    fn channels_take_their_node_direction_and_units() {
        let (r, q) = frf_axes("pitch", "cmd_z").unwrap();
        assert_eq!((r.node, r.dir, r.unit, r.data_type, r.exponents), (1, 5, "rad", DISPLACEMENT, (0, 0)));
        assert_eq!((q.name.as_str(), q.node, q.dir, q.unit, q.exponents), ("cmd_z", 1, 3, "m", (1, 0)));
        let (r, q) = frf_axes("wrench_z", "cmd_z").unwrap();
        assert_eq!((r.dir, r.unit, r.data_type, r.exponents), (3, "N", REACTION_FORCE, (0, 1)));
        assert_eq!((q.name.as_str(), q.dir, q.data_type), ("z", 3, DISPLACEMENT));
        let (r, _) = frf_axes("wrench_yaw", "cmd_roll").unwrap();
        assert_eq!((r.dir, r.unit, r.exponents), (6, "N m", (1, 1)));
        let (r, q) = frf_axes("leg_4", "cmd_roll").unwrap();
        assert_eq!((r.node, r.dir, r.unit), (14, 0, "m"));
        assert_eq!((q.dir, q.unit), (4, "rad"));
        assert_eq!(axis_of("pressure_6").map(|a| (a.node, a.unit)), Some((26, "Pa")));
        assert!(axis_of("current_q_1").is_none());
    }

    #[test]
    fn a_complex_set_has_one_point_per_line() {
        let p = |f: f64| SpectrumPoint {
            freq_hz: f,
            run_magnitude: 2.0,
            baseline_magnitude: 1.0,
            ratio_magnitude: 2.0,
            run_phase_rad: Some(std::f64::consts::FRAC_PI_2),
            baseline_phase_rad: Some(0.0),
            coherence: Some(0.9),
            baseline_band_lower: None,
            baseline_band_upper: None,
        };
        let text = write_uff58(3, "cmd_z", &[("z".into(), vec![p(1.0), p(2.0), p(3.0)])]);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.iter().filter(|l| **l == "    58").count(), 3, "run, baseline and coherence");
        assert!(lines[2].starts_with("hexbench run 3 run z/cmd_z FRF"));
        assert_eq!(&lines[7][..5], "    4");
        assert!(lines[8].starts_with("         6         3         0"), "{}", lines[8]);
        assert_eq!(lines[13], "  1.00000E+00  1.224646799147E-16  2.000000000000E+00");
        assert!(text.contains("hexbench run 3 baseline z/cmd_z FRF"));
        assert!(text.contains("hexbench run 3 run z/cmd_z coherence"));
    }
}
