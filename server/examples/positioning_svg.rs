//! Plots seed 000's positioning case without friction, with the seed's friction and with friction
//! scaled to 25 % of the drive's rated force: the linear and angular pose errors over time
//! (from the bench's own encoders), on log axes, against the +-0.01 mm / +-30 arcsec tolerance.
//! The run is the simulator's, the judgement analysis's (from the run's recording, as a real
//! rig's). Writes an SVG to stdout (the README's PNG is this SVG rendered by headless Chromium):
//!
//! ```sh
//! cargo run --release -p hexbench-server --example positioning_svg > docs/positioning.svg
//! chromium --headless --no-sandbox --disable-gpu --window-size=960,640 \
//!     --screenshot=docs/positioning.png docs/positioning.svg
//! ```

use std::fmt::Write;

use hexbench_analysis::{ARCSEC_RAD, PositioningTolerance, final_command_pose, positioning_report};
use hexbench_server::bridge::recording_of;
use hexbench_sim::{BenchSpec, JobSpec};

const CASE: &str = include_str!("../../tests/faults/seed000-positioning.json");
const W: f64 = 960.0;
const H: f64 = 640.0;

struct Curve {
    label: String,
    colour: &'static str,
    time_s: Vec<f64>,
    linear_um: Vec<f64>,
    angular_arcsec: Vec<f64>,
}

fn curve(friction_scale: f64, label: &str, colour: &'static str) -> Curve {
    let v: serde_json::Value = serde_json::from_str(CASE).expect("the case file is JSON");
    let mut spec: JobSpec = serde_json::from_value(v["job"].clone()).expect("the case is a job spec");
    match &mut spec.bench {
        BenchSpec::Electric { params } => params.friction_scale = friction_scale,
        BenchSpec::Pneumatic { .. } => panic!("the positioning case runs on the electric bench"),
    }
    let job = spec.validate().expect("the case is valid");
    let out = job.run(&mut |_| true).expect("the case runs");
    let hex = job.bench().hexapod();
    let rec = recording_of(&out);
    let target = final_command_pose(&rec, &hex.neutral_pose()).expect("commands");
    let r = positioning_report(&rec, hex, &target, &PositioningTolerance::default()).expect("report");
    let n = r.time_s.len();
    let linear_um = (0..n).map(|k| (0..3).map(|d| r.pose_errors[d][k].abs()).fold(0.0, f64::max) * 1e6).collect();
    let angular_arcsec = (0..n).map(|k| (3..6).map(|d| r.pose_errors[d][k].abs()).fold(0.0, f64::max) / ARCSEC_RAD).collect();
    eprintln!(
        "{label}: settling {:?} s, steady {:.3e} m, {:.3} arcsec",
        r.settling_time_s,
        r.steady_linear_error_m,
        r.steady_angular_error_rad / ARCSEC_RAD
    );
    Curve { label: label.to_owned(), colour, time_s: r.time_s, linear_um, angular_arcsec }
}

/// One log-y panel: `(x0, y0)` top-left, `w x h`, decades `lo..hi` (log10), a tolerance line.
#[allow(clippy::too_many_arguments)]
fn panel(svg: &mut String, curves: &[Curve], values: fn(&Curve) -> &[f64], y0: f64, h: f64, lo: i32, hi: i32, tol: f64, unit: &str) {
    let (x0, w) = (90.0, W - 120.0);
    let t_max = curves.iter().filter_map(|c| c.time_s.last().copied()).fold(0.0, f64::max);
    let px = |t: f64| x0 + w * t / t_max;
    let py = |v: f64| {
        let l = v.max(10f64.powi(lo)).log10().min(f64::from(hi));
        y0 + h * (f64::from(hi) - l) / f64::from(hi - lo)
    };
    let _ = writeln!(svg, r##"<rect x="{x0}" y="{y0}" width="{w}" height="{h}" fill="none" stroke="#888"/>"##);
    for d in lo..=hi {
        let y = py(10f64.powi(d));
        let _ = writeln!(svg, r##"<line x1="{x0}" x2="{}" y1="{y:.1}" y2="{y:.1}" stroke="#ddd"/>"##, x0 + w);
        let _ = writeln!(svg, r##"<text x="{}" y="{:.1}" text-anchor="end" font-size="13">1e{d}</text>"##, x0 - 6.0, y + 4.0);
    }
    for s in 0..=(t_max.floor() as i32 * 2) {
        let t = f64::from(s) * 0.5;
        let x = px(t);
        let _ = writeln!(svg, r##"<text x="{x:.1}" y="{}" text-anchor="middle" font-size="13">{t:.1}</text>"##, y0 + h + 16.0);
    }
    let yt = py(tol);
    let _ = writeln!(svg, r##"<line x1="{x0}" x2="{}" y1="{yt:.1}" y2="{yt:.1}" stroke="#c00" stroke-dasharray="6 4"/>"##, x0 + w);
    let _ = writeln!(
        svg,
        r##"<text x="{}" y="{:.1}" text-anchor="end" font-size="13" fill="#c00">tolerance {tol} {unit}</text>"##,
        x0 + w - 4.0,
        yt - 5.0
    );
    let _ = writeln!(
        svg,
        r##"<text x="20" y="{:.1}" font-size="14" transform="rotate(-90 20 {:.1})" text-anchor="middle">{unit}</text>"##,
        y0 + h / 2.0,
        y0 + h / 2.0
    );
    // The first curve (friction-free) wide underneath, so that it shows where others coincide.
    for (i, c) in curves.iter().enumerate() {
        let width = if i == 0 { 5.0 } else { 1.5 };
        let v = values(c);
        let mut d = String::new();
        // Every 4th sample is plenty at this width.
        for (k, (t, y)) in c.time_s.iter().zip(v).enumerate().step_by(4) {
            let _ = write!(d, "{}{:.1},{:.1}", if k == 0 { "M" } else { " L" }, px(*t), py(*y));
        }
        let _ = writeln!(svg, r##"<path d="{d}" fill="none" stroke="{}" stroke-width="{width}"/>"##, c.colour);
    }
}

fn main() {
    let curves = [
        curve(0.0, "friction-free", "#1f77b4"),
        curve(1.0, "seed 000's friction (break-away 30 N)", "#2ca02c"),
        curve(1831.7, "friction at 25 % of the rated force", "#ff7f0e"),
    ];
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r##"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" font-family="sans-serif"><rect width="100%" height="100%" fill="white"/>"##
    );
    let _ = writeln!(
        svg,
        r##"<text x="{}" y="24" text-anchor="middle" font-size="16">Seed 000 positioning: largest pose error from the encoders (electric bench)</text>"##,
        W / 2.0
    );
    panel(&mut svg, &curves, |c| &c.linear_um, 40.0, 230.0, -3, 3, 10.0, "um (x, y, z)");
    panel(&mut svg, &curves, |c| &c.angular_arcsec, 310.0, 230.0, -3, 3, 30.0, "arcsec (roll, pitch, yaw)");
    let _ = writeln!(svg, r##"<text x="{}" y="{}" text-anchor="middle" font-size="13">time, s</text>"##, W / 2.0, 580.0);
    for (i, c) in curves.iter().enumerate() {
        let x = 100.0 + 280.0 * i as f64;
        let _ = writeln!(svg, r##"<line x1="{x}" x2="{}" y1="608" y2="608" stroke="{}" stroke-width="3"/>"##, x + 24.0, c.colour);
        let _ = writeln!(svg, r##"<text x="{}" y="612" font-size="13">{}</text>"##, x + 30.0, c.label);
    }
    svg.push_str("</svg>\n");
    print!("{svg}");
}
