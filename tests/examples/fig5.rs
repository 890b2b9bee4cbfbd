//! Seed 001's Fig. 5 on any pneumatic bench: runs configs 0-3 (and config 0's twin, other
//! noise), prints the z signature of each part against config 0 (the numbers tests/seed001
//! asserts on the default bench, the `seed001-fig5` preset) and optionally draws the figure:
//! the FFT magnitude of the measured z of each configuration against config 0's, 0-18 Hz, four
//! panels, as the paper's Fig. 5. The SVG is written by this program.
//!
//! ```sh
//! cargo run --release -p hexbench-tests --example fig5 -- --svg docs/fig5.svg
//! cargo run --release -p hexbench-tests --example fig5 -- --bench '{"model": "pneumatic", "preset": "damped-servo"}' --svg docs/fig5-damped-servo.svg
//! cargo run --release -p hexbench-tests --example fig5 -- \
//!     --bench '{"model": "pneumatic", "params": {"control": {"position_damping": 0.7}}}'
//! ```
//! `--bench` is a bench spec as a job takes it (default: `{"model": "pneumatic", "preset":
//! "seed001-fig5"}`); `--table` prints one Markdown row per config instead of the prose;
//! `--no-twin` skips config 0's twin (one run less; no figure).

use std::fmt::Write as _;

#[path = "../seed001/fig5.rs"]
mod fig5;

const W: f64 = 960.0;
const H: f64 = 720.0;
const F_MAX_HZ: f64 = 18.0;

fn usage() -> ! {
    eprintln!("usage: fig5 [--bench JSON] [--svg PATH] [--table] [--no-twin]");
    std::process::exit(2);
}

fn main() {
    let mut bench = serde_json::json!({"model": "pneumatic", "preset": "seed001-fig5"});
    let mut svg: Option<String> = None;
    let mut table = false;
    let mut twin = true;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--bench" => {
                let text = args.next().unwrap_or_else(|| usage());
                bench = serde_json::from_str(&text).unwrap_or_else(|e| {
                    eprintln!("--bench: {e}");
                    std::process::exit(2)
                });
                if let Err(e) = serde_json::from_value::<hexbench_sim::BenchSpec>(bench.clone()) {
                    eprintln!("--bench: {e}");
                    std::process::exit(2);
                }
            }
            "--svg" => svg = Some(args.next().unwrap_or_else(|| usage())),
            "--table" => table = true,
            "--no-twin" => twin = false,
            _ => usage(),
        }
    }
    if svg.is_some() && !twin {
        eprintln!("--svg draws the twin: leave out --no-twin");
        std::process::exit(2);
    }
    let runs = fig5::Fig5::run_with(&bench, twin);
    println!("bench: {bench}");
    for c in 1..4 {
        let s = runs.signature(c);
        if table {
            println!(
                "| {c} | {:+.1} | {:+.1} @ {:.2} | {:+.1} @ {:.2} | {:.2} | {:.1} |",
                s.at_f_b * 100.0,
                s.peak * 100.0,
                s.peak_hz,
                s.dip * 100.0,
                s.dip_hz,
                s.ripple * 100.0,
                s.peak_over_ripple()
            );
        } else {
            println!(
                "config {c} (f_B {} Hz): |R(f_B)| - 1 = {:+.1} %; largest within +-10 %: {:+.1} % at {:.2} Hz; smallest: {:+.1} % at {:.2} Hz; \
                 ripple {:.2} %; peak/ripple {:.1}; highest |R| over 2.5-16.5 Hz at {:.2} Hz",
                fig5::F_B_HZ[c],
                s.at_f_b * 100.0,
                s.peak * 100.0,
                s.peak_hz,
                s.dip * 100.0,
                s.dip_hz,
                s.ripple * 100.0,
                s.peak_over_ripple(),
                s.global_peak_hz
            );
        }
    }
    for f_b in [6.0, 11.0].into_iter().filter(|_| twin) {
        let t = runs.twin(f_b);
        println!(
            "config 0 twin (seed {}) near {f_b} Hz: largest {:+.2} % at {:.2} Hz, ripple {:.2} %",
            fig5::TWIN_SEED,
            t.peak * 100.0,
            t.peak_hz,
            t.ripple * 100.0
        );
    }
    if let Some(path) = svg {
        std::fs::write(&path, draw(&runs, &bench)).unwrap_or_else(|e| {
            eprintln!("{path}: {e}");
            std::process::exit(1)
        });
        println!("wrote {path}");
    }
}

/// `|FFT z|` in um per bin (`2 |Z| / N`), its magnitude averaged over 7 bins (not the complex
/// bins: a chirp's spectrum turns its phase quadratically with frequency, and a complex average
/// would cancel it), on 0..18 Hz.
fn magnitude(s: &fig5::ZSpectrum) -> Vec<(f64, f64)> {
    let n = 2.0 * s.z.len() as f64;
    let mag: Vec<f64> = s.z.iter().map(|z| 2.0 * z.norm() / n * 1e6).collect();
    (0..mag.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(3), (i + 4).min(mag.len()));
            (i as f64 * s.df_hz, mag[a..b].iter().sum::<f64>() / (b - a) as f64)
        })
        .take_while(|(f, _)| *f <= F_MAX_HZ)
        .collect()
}

fn draw(runs: &fig5::Fig5, bench: &serde_json::Value) -> String {
    let curves: Vec<Vec<(f64, f64)>> = runs.runs.iter().map(magnitude).collect();
    let y_max = curves.iter().flatten().filter(|(f, _)| *f >= 1.0).map(|p| p.1).fold(0.0, f64::max) * 1.08;
    let y_max = (y_max * 10.0).ceil() / 10.0;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
    let title =
        format!("Seed 001 Fig. 5: FFT of measured z, each configuration against config 0 (bench {})", bench.to_string().replace('"', "'"));
    let _ = writeln!(s, r#"<text x="{}" y="22" text-anchor="middle" font-size="14">{}</text>"#, W / 2.0, xml(&title));
    let (pw, ph) = (W / 2.0 - 80.0, H / 2.0 - 90.0);
    let panels = [
        (0usize, 4usize, "config 0 (rigid) and its twin (other noise)"),
        (1, 0, "config 1: B at the centre, 11 Hz"),
        (2, 0, "config 2: B at the corner, 11 Hz"),
        (3, 0, "config 3: B at the centre, 6 Hz"),
    ];
    for (i, (c, other, label)) in panels.into_iter().enumerate() {
        let x0 = 60.0 + (i % 2) as f64 * (W / 2.0);
        let y0 = 60.0 + (i / 2) as f64 * (H / 2.0 - 20.0);
        let px = |f: f64| x0 + f / F_MAX_HZ * pw;
        let py = |m: f64| y0 + ph - (m / y_max).min(1.0) * ph;
        let _ = writeln!(s, r##"<rect x="{x0}" y="{y0}" width="{pw}" height="{ph}" fill="none" stroke="#444"/>"##);
        let _ = writeln!(s, r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#, x0 + pw / 2.0, y0 - 6.0, xml(label));
        for k in 0..=6 {
            let f = k as f64 * 3.0;
            let _ = writeln!(s, r##"<line x1="{0}" y1="{1}" x2="{0}" y2="{2}" stroke="#ddd"/>"##, px(f), y0, y0 + ph);
            let _ = writeln!(s, r#"<text x="{}" y="{}" text-anchor="middle">{f}</text>"#, px(f), y0 + ph + 14.0);
        }
        for k in 0..=4 {
            let m = y_max * k as f64 / 4.0;
            let _ = writeln!(s, r##"<line x1="{x0}" y1="{0}" x2="{1}" y2="{0}" stroke="#eee"/>"##, py(m), x0 + pw);
            let _ = writeln!(s, r#"<text x="{}" y="{}" text-anchor="end">{m:.2}</text>"#, x0 - 4.0, py(m) + 4.0);
        }
        let _ = writeln!(s, r#"<text x="{}" y="{}" text-anchor="middle">frequency [Hz]</text>"#, x0 + pw / 2.0, y0 + ph + 30.0);
        let _ = writeln!(
            s,
            r#"<text transform="translate({},{}) rotate(-90)" text-anchor="middle">|FFT z| [um per bin]</text>"#,
            x0 - 42.0,
            y0 + ph / 2.0
        );
        let path = |pts: &[(f64, f64)]| {
            let mut d = String::new();
            for (j, (f, m)) in pts.iter().enumerate() {
                let _ = write!(d, "{}{:.1},{:.1} ", if j == 0 { "M" } else { "L" }, px(*f), py(*m));
            }
            d
        };
        let (ref_c, ref_label, top_label) =
            if c == 0 { (other, "twin".to_owned(), "config 0".to_owned()) } else { (0, "config 0".to_owned(), format!("config {c}")) };
        let _ = writeln!(s, r##"<path d="{}" fill="none" stroke="#999" stroke-width="1.2"/>"##, path(&curves[ref_c]));
        let _ = writeln!(s, r##"<path d="{}" fill="none" stroke="#c0392b" stroke-width="1.2"/>"##, path(&curves[c]));
        let (lx, ly) = (x0 + pw - 140.0, y0 + ph - 56.0);
        let _ = writeln!(
            s,
            r##"<line x1="{lx}" y1="{ly}" x2="{}" y2="{ly}" stroke="#c0392b" stroke-width="2"/><text x="{}" y="{}">{top_label}</text>"##,
            lx + 20.0,
            lx + 26.0,
            ly + 4.0
        );
        let _ = writeln!(
            s,
            r##"<line x1="{lx}" y1="{0}" x2="{1}" y2="{0}" stroke="#999" stroke-width="2"/><text x="{2}" y="{3}">{ref_label}</text>"##,
            ly + 16.0,
            lx + 20.0,
            lx + 26.0,
            ly + 20.0
        );
        if c > 0 {
            let sig = runs.signature(c);
            let note = format!(
                "peak {:+.1} % at {:.2} Hz (f_B {} Hz), {:.1}x the ripple",
                sig.peak * 100.0,
                sig.peak_hz,
                fig5::F_B_HZ[c],
                sig.peak_over_ripple()
            );
            let _ = writeln!(s, r#"<text x="{}" y="{}" font-size="11">{}</text>"#, x0 + 8.0, y0 + ph - 8.0, xml(&note));
        }
    }
    s.push_str("</svg>\n");
    s
}

fn xml(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}
