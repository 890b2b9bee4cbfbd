//! The POD curves of a study as an SVG picture (hand-written SVG text): one panel per bench,
//! mass on a log axis; per frequency band the fitted POD curve (solid), its one-sided 95 %
//! lower Wald bound (dashed), a90/95 (a marker on the 0.9 line) and the hit/miss points
//! (hits at the top, misses at the bottom, each band in its own row).

use super::StudyReport;
use super::stats::Z_ONE_SIDED_95;

const COLOURS: [&str; 6] = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b"];

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The picture of `r`'s POD groups (all noise levels), one panel per bench with points.
pub fn svg(r: &StudyReport) -> String {
    let benches: Vec<&str> = ["pneumatic", "electric"]
        .into_iter()
        .filter(|b| r.pod.iter().any(|(k, p)| k.starts_with(b) && !k.ends_with("1x noise") && !p.points.is_empty()))
        .collect();
    let (pw, ph) = (520.0, 360.0);
    let (ml, mr, mt, mb) = (60.0, 20.0, 40.0, 50.0);
    let width = ml + benches.len().max(1) as f64 * (pw + mr) + 10.0;
    let height = mt + ph + mb + 20.0;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.0} {height:.0}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    for (bi, bench) in benches.iter().enumerate() {
        let x0 = ml + bi as f64 * (pw + mr);
        let groups: Vec<(&String, &super::stats::Pod)> =
            r.pod.iter().filter(|(k, _)| k.starts_with(bench) && !k.ends_with("1x noise")).collect();
        let masses: Vec<f64> = groups.iter().flat_map(|(_, p)| p.points.iter().map(|q| q.0)).collect();
        let lo = masses.iter().copied().fold(f64::INFINITY, f64::min).log10().floor();
        let hi = masses.iter().copied().fold(f64::NEG_INFINITY, f64::max).log10().ceil();
        let (lo, hi) = if hi > lo { (lo, hi) } else { (lo - 1.0, lo + 1.0) };
        let xs = |m: f64| x0 + (m.log10() - lo) / (hi - lo) * pw;
        let ys = |p: f64| mt + (1.0 - p) * ph;
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"14\">POD, {bench} bench (hit/miss, MIL-HDBK-1823A, Wald 95 % bound)</text>\n",
            x0 + pw / 2.0,
            mt - 18.0
        ));
        s.push_str(&format!("<rect x=\"{x0:.1}\" y=\"{mt:.1}\" width=\"{pw:.1}\" height=\"{ph:.1}\" fill=\"none\" stroke=\"#444\"/>\n"));
        // Grid: decades and POD 0.1 steps.
        let mut d = lo;
        while d <= hi + 1e-9 {
            let x = xs(10f64.powf(d));
            let label = if d >= 0.0 { format!("{} kg", 10f64.powf(d)) } else { format!("{} g", 10f64.powf(d + 3.0)) };
            s.push_str(&format!("<line x1=\"{x:.1}\" y1=\"{mt:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#ddd\"/>\n", mt + ph));
            s.push_str(&format!("<text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{label}</text>\n", mt + ph + 16.0));
            d += 1.0;
        }
        for i in 0..=10 {
            let p = f64::from(i) / 10.0;
            let y = ys(p);
            let stroke = if i == 9 { "#999" } else { "#eee" };
            s.push_str(&format!("<line x1=\"{x0:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{stroke}\"/>\n", x0 + pw));
            if bi == 0 && i % 2 == 0 {
                s.push_str(&format!("<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{p:.1}</text>\n", x0 - 6.0, y + 4.0));
            }
        }
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">part mass (log)</text>\n",
            x0 + pw / 2.0,
            mt + ph + 36.0
        ));
        if bi == 0 {
            s.push_str(&format!(
                "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 {:.1} {:.1})\">probability of detection</text>\n",
                x0 - 40.0,
                mt + ph / 2.0,
                x0 - 40.0,
                mt + ph / 2.0
            ));
        }
        for (gi, (key, p)) in groups.iter().enumerate() {
            let c = COLOURS[gi % COLOURS.len()];
            // Hit/miss points, each band in its own row near the top (hits) or bottom (misses).
            for &(m, hit) in &p.points {
                let y = if hit { ys(1.0) + 4.0 + 5.0 * gi as f64 } else { ys(0.0) - 4.0 - 5.0 * gi as f64 };
                let fill = if hit { c } else { "none" };
                s.push_str(&format!(
                    "<circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"2.2\" fill=\"{fill}\" stroke=\"{c}\" stroke-width=\"0.8\"/>\n",
                    xs(m)
                ));
            }
            if let Some(fit) = &p.fit {
                let steps = 200;
                let mut curve = String::new();
                let mut lower = String::new();
                for k in 0..=steps {
                    let lm = lo + (hi - lo) * f64::from(k) / f64::from(steps);
                    let x = lm * std::f64::consts::LN_10;
                    let xp = xs(10f64.powf(lm));
                    curve.push_str(&format!("{}{xp:.1},{:.1}", if k == 0 { "M" } else { " L" }, ys(fit.prob(x))));
                    lower.push_str(&format!("{}{xp:.1},{:.1}", if k == 0 { "M" } else { " L" }, ys(fit.prob_lower(x, Z_ONE_SIDED_95))));
                }
                s.push_str(&format!("<path d=\"{curve}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1.8\"/>\n"));
                s.push_str(&format!("<path d=\"{lower}\" fill=\"none\" stroke=\"{c}\" stroke-width=\"1.2\" stroke-dasharray=\"5 3\"/>\n"));
            }
            if let Some(a) = p.a90_95_kg
                && a.log10() >= lo
                && a.log10() <= hi
            {
                s.push_str(&format!("<path d=\"M{:.1},{:.1} l-5,-9 h10 z\" fill=\"{c}\"/>\n", xs(a), ys(0.9)));
            }
            let band = key.trim_start_matches(bench).trim();
            let a9095 = match p.a90_95_kg {
                Some(a) if a >= 10.0 => format!("a90/95 {a:.0} kg"),
                Some(a) => format!("a90/95 {:.0} g", a * 1000.0),
                None => "a90/95 not estimable".into(),
            };
            let ly = mt + ph * 0.35 + 16.0 * gi as f64;
            s.push_str(&format!(
                "<line x1=\"{:.1}\" y1=\"{ly:.1}\" x2=\"{:.1}\" y2=\"{ly:.1}\" stroke=\"{c}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"{:.1}\">{} ({}/{} found), {}</text>\n",
                x0 + pw * 0.52,
                x0 + pw * 0.52 + 18.0,
                x0 + pw * 0.52 + 22.0,
                ly + 4.0,
                esc(band),
                p.hits,
                p.parts,
                esc(&a9095)
            ));
        }
    }
    s.push_str(&format!(
        "<text x=\"{ml:.1}\" y=\"{:.1}\" fill=\"#555\">solid: fitted POD; dashed: 95 % lower bound; triangle: a90/95; dots: hits (top, filled), misses (bottom); seed {}, {} draws</text>\n",
        height - 8.0,
        r.seed,
        r.draws
    ));
    s.push_str("</svg>\n");
    s
}
