//! A run's printable test report: one self-contained HTML page laid out for A4 (or PDF), with
//! the specimen, the bench and every parameter, the excitation, the software version, the
//! verdict with each finding, the spectra overlays as SVG, and who ran it and when.
//!
//! Pure: it takes the stored rows and returns the page; `GET /api/runs/{id}/report` serves it.

use std::fmt::Write as _;

use crate::store::{Bench, FindingRow, JobRow, RunRow, Specimen, SpectrumPoint};

/// One channel's FRF for a plot: what `GET /api/runs/{id}/spectra` gives.
#[derive(Debug, Clone)]
pub struct PlotSpectrum {
    /// Channel name (`z`, `leg_1`, `wrench_z`).
    pub channel: String,
    /// The FRF's reference (`cmd_z`, or `z` for a wrench channel).
    pub reference: String,
    /// The FRF's unit (`m/m`, `N/m`).
    pub frf_unit: String,
    /// Points on the analysis grid.
    pub points: Vec<SpectrumPoint>,
}

/// What a report is made of.
#[derive(Debug)]
pub struct ReportInput<'a> {
    /// The run.
    pub run: &'a RunRow,
    /// Its job (absent only if the job row was deleted).
    pub job: Option<&'a JobRow>,
    /// The specimen it was recorded on.
    pub specimen: Option<&'a Specimen>,
    /// The bench it ran on.
    pub bench: Option<&'a Bench>,
    /// Its stored findings, with their library matches.
    pub findings: &'a [FindingRow],
    /// The spectra every channel has.
    pub spectra: &'a [PlotSpectrum],
    /// When the report is made, ms since the epoch.
    pub generated_at_ms: i64,
}

/// At most this many spectra panels: the driven DOFs, each finding's strongest channel and
/// the driven DOF's wrench.
const MAX_PANELS: usize = 4;

/// HTML-escapes text for element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A time in ms since the epoch as an HTTP date (`Sun, 20 Dec 2026 06:36:00 GMT`).
fn date(ms: i64) -> String {
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_millis(u64::try_from(ms).unwrap_or(0));
    httpdate::fmt_http_date(t)
}

/// A JSON value as short text (strings unquoted).
fn text(v: &serde_json::Value) -> String {
    match v {
        serde_json::Value::String(s) => s.clone(),
        serde_json::Value::Null => "—".to_owned(),
        v => v.to_string(),
    }
}

/// Every leaf of a JSON object as (`a.b.c`, value), in document order.
fn flatten(prefix: &str, v: &serde_json::Value, out: &mut Vec<(String, String)>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, v) in m {
                let p = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
                flatten(&p, v, out);
            }
        }
        v => out.push((prefix.to_owned(), text(v))),
    }
}

/// The channels to plot: the driven DOFs, each finding's strongest channel, and the driven
/// DOFs' wrench channels, in that order, without repeats, those the run has.
fn panels<'a>(input: &'a ReportInput<'_>) -> Vec<&'a PlotSpectrum> {
    let driven: Vec<String> = input
        .run
        .spec
        .pointer("/excitation/dofs")
        .and_then(serde_json::Value::as_object)
        .map(|d| {
            let mut v: Vec<(String, f64)> = d.iter().filter_map(|(k, w)| Some((k.clone(), w.as_f64()?.abs()))).collect();
            v.sort_by(|a, b| b.1.total_cmp(&a.1));
            v.into_iter().filter(|(_, w)| *w > 0.0).map(|(k, _)| k).collect()
        })
        .unwrap_or_default();
    let strongest = input
        .run
        .summary
        .pointer("/verdict/findings")
        .and_then(serde_json::Value::as_array)
        .into_iter()
        .flatten()
        .filter_map(|f| f.get("strongest_channel").and_then(serde_json::Value::as_str).map(str::to_owned));
    let mut wanted: Vec<String> = driven.iter().take(2).cloned().collect();
    wanted.extend(strongest);
    wanted.extend(driven.iter().take(1).map(|d| format!("wrench_{d}")));
    let mut out: Vec<&PlotSpectrum> = Vec::new();
    for w in wanted {
        if out.len() >= MAX_PANELS {
            break;
        }
        if out.iter().any(|p| p.channel == w) {
            continue;
        }
        if let Some(p) = input.spectra.iter().find(|p| p.channel == w) {
            out.push(p);
        }
    }
    out
}

/// Tick positions for a linear axis from `lo` to `hi`: steps of 1, 2 or 5 times a power of 10,
/// about `n` of them.
fn linear_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || !lo.is_finite() || !hi.is_finite() {
        return vec![lo];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let p = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].into_iter().map(|m| m * p).find(|s| *s >= raw).unwrap_or(10.0 * p);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|i| i as f64 * step).collect()
}

/// Tick positions for a log axis: the decades, or with less than two decades 1, 2, 5 in each.
fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let (a, b) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let mults: &[f64] = if (hi / lo).log10() <= 2.0 { &[1.0, 2.0, 5.0] } else { &[1.0] };
    let mut out = Vec::new();
    for e in a..=b {
        for m in mults {
            let v = m * 10f64.powi(e);
            if v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9) {
                out.push(v);
            }
        }
    }
    out
}

/// A tick label: short, without trailing zeros.
fn tick_label(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".to_owned()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}

/// One trace of a plot.
struct Trace<'a> {
    label: &'a str,
    colour: &'a str,
    dashed: bool,
    ys: Vec<f64>,
}

/// A shaded band of a plot: its lower and upper edge over the plot's `xs`.
struct Band<'a> {
    label: &'a str,
    colour: &'a str,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

/// One panel as SVG: `traces` over `xs` (linear frequency axis), behind them the shaded
/// `band` if any, y on a log or linear axis fitted to the data, vertical markers at `markers`
/// (frequency, label), a legend.
fn plot_svg(
    title: &str,
    ylabel: &str,
    xs: &[f64],
    traces: &[Trace<'_>],
    band: Option<&Band<'_>>,
    markers: &[(f64, String)],
    ylog: bool,
) -> String {
    let (w, h) = (680.0, 230.0);
    let (ml, mr, mt, mb) = (64.0, 12.0, 24.0, 38.0);
    let (pw, ph) = (w - ml - mr, h - mt - mb);
    let usable = |y: f64| y.is_finite() && (!ylog || y > 0.0);
    let (mut ylo, mut yhi) = (f64::INFINITY, f64::NEG_INFINITY);
    let band_ys = band.into_iter().flat_map(|b| b.lower.iter().chain(&b.upper));
    for &y in traces.iter().flat_map(|t| t.ys.iter()).chain(band_ys).filter(|y| usable(**y)) {
        ylo = ylo.min(y);
        yhi = yhi.max(y);
    }
    let (xlo, xhi) = (xs.first().copied().unwrap_or(0.0), xs.last().copied().unwrap_or(1.0));
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" class=\"plot\" width=\"{w:.0}\" height=\"{h:.0}\" viewBox=\"0 0 {w:.0} {h:.0}\" font-family=\"sans-serif\" font-size=\"11\" role=\"img\" aria-label=\"{}\">\n<title>{}</title>\n",
        esc(title),
        esc(title)
    );
    let _ = writeln!(s, "<text x=\"{ml:.1}\" y=\"15\" font-size=\"12\" font-weight=\"bold\">{}</text>", esc(title));
    if yhi < ylo || yhi.is_nan() || xhi <= xlo || xhi.is_nan() {
        let _ = writeln!(s, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">no data</text>\n</svg>", w / 2.0, h / 2.0);
        return s;
    }
    if ylog {
        let pad = if yhi > ylo { (yhi / ylo).powf(0.05) } else { 2.0 };
        ylo /= pad;
        yhi *= pad;
    } else {
        let pad = if yhi > ylo { 0.05 * (yhi - ylo) } else { ylo.abs().max(1.0) * 0.1 };
        ylo -= pad;
        yhi += pad;
    }
    let fy = |y: f64| if ylog { (y.log10() - ylo.log10()) / (yhi.log10() - ylo.log10()) } else { (y - ylo) / (yhi - ylo) };
    let px = |x: f64| ml + (x - xlo) / (xhi - xlo) * pw;
    let py = |y: f64| mt + (1.0 - fy(y)) * ph;
    let _ = writeln!(s, "<rect x=\"{ml:.1}\" y=\"{mt:.1}\" width=\"{pw:.1}\" height=\"{ph:.1}\" fill=\"none\" stroke=\"#555\"/>");
    for x in linear_ticks(xlo, xhi, 8) {
        let xp = px(x);
        let _ = writeln!(
            s,
            "<line x1=\"{xp:.1}\" y1=\"{mt:.1}\" x2=\"{xp:.1}\" y2=\"{:.1}\" stroke=\"#e3e3e3\"/><text x=\"{xp:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>",
            mt + ph,
            mt + ph + 13.0,
            tick_label(x)
        );
    }
    // A log axis spanning less than a decade gets round linear steps (a decade's ticks would
    // leave one label or none).
    let yt = if ylog && yhi / ylo >= 10.0 {
        log_ticks(ylo, yhi)
    } else {
        linear_ticks(ylo, yhi, 5).into_iter().filter(|y| usable(*y)).collect()
    };
    for y in yt {
        let yp = py(y);
        let _ = writeln!(
            s,
            "<line x1=\"{ml:.1}\" y1=\"{yp:.1}\" x2=\"{:.1}\" y2=\"{yp:.1}\" stroke=\"#e3e3e3\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>",
            ml + pw,
            ml - 4.0,
            yp + 4.0,
            tick_label(y)
        );
    }
    let _ = writeln!(s, "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">frequency (Hz)</text>", ml + pw / 2.0, h - 6.0);
    let _ = writeln!(
        s,
        "<text x=\"12\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 12 {:.1})\">{}</text>",
        mt + ph / 2.0,
        mt + ph / 2.0,
        esc(ylabel)
    );
    for (f, label) in markers {
        if *f < xlo || *f > xhi {
            continue;
        }
        let xp = px(*f);
        let _ = writeln!(
            s,
            "<line class=\"finding-marker\" x1=\"{xp:.1}\" y1=\"{mt:.1}\" x2=\"{xp:.1}\" y2=\"{:.1}\" stroke=\"#c0392b\" stroke-dasharray=\"3 2\"/><text x=\"{:.1}\" y=\"{:.1}\" fill=\"#c0392b\">{}</text>",
            mt + ph,
            xp + 3.0,
            mt + 11.0,
            esc(label)
        );
    }
    if let Some(b) = band {
        // One closed polygon per stretch where both edges are drawable: along the top, back
        // along the bottom.
        let ok: Vec<bool> = b.lower.iter().zip(&b.upper).map(|(l, u)| usable(*l) && usable(*u)).collect();
        let mut i = 0;
        while i < xs.len() {
            if !ok.get(i).copied().unwrap_or(false) {
                i += 1;
                continue;
            }
            let j = (i..xs.len()).find(|k| !ok.get(*k).copied().unwrap_or(false)).unwrap_or(xs.len());
            let mut d = String::new();
            for k in i..j {
                let _ = write!(d, "{}{:.1},{:.1} ", if k == i { "M" } else { "L" }, px(xs[k]), py(b.upper[k]));
            }
            for k in (i..j).rev() {
                let _ = write!(d, "L{:.1},{:.1} ", px(xs[k]), py(b.lower[k]));
            }
            let _ = writeln!(s, "<path class=\"baseline-band\" d=\"{}Z\" fill=\"{}\" fill-opacity=\"0.3\" stroke=\"none\"/>", d, b.colour);
            i = j;
        }
    }
    for t in traces {
        let mut d = String::new();
        let mut pen_down = false;
        for (x, y) in xs.iter().zip(&t.ys) {
            if usable(*y) {
                let _ = write!(d, "{}{:.1},{:.1} ", if pen_down { "L" } else { "M" }, px(*x), py(*y));
                pen_down = true;
            } else {
                pen_down = false;
            }
        }
        let dash = if t.dashed { " stroke-dasharray=\"5 3\"" } else { "" };
        let _ = writeln!(s, "<path d=\"{}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.3\"{dash}/>", d.trim_end(), t.colour);
    }
    // Legend, top right above the frame (the traces never cross it).
    let mut lx = ml + pw;
    if let Some(b) = band {
        lx -= 7.0 * b.label.chars().count() as f64 + 26.0;
        let _ = writeln!(
            s,
            "<rect x=\"{lx:.1}\" y=\"6\" width=\"18\" height=\"10\" fill=\"{}\" fill-opacity=\"0.3\"/><text x=\"{:.1}\" y=\"15\">{}</text>",
            b.colour,
            lx + 22.0,
            esc(b.label)
        );
    }
    for t in traces.iter().rev() {
        let tw = 7.0 * t.label.chars().count() as f64 + 26.0;
        lx -= tw;
        let dash = if t.dashed { " stroke-dasharray=\"5 3\"" } else { "" };
        let _ = writeln!(
            s,
            "<line x1=\"{lx:.1}\" y1=\"11\" x2=\"{:.1}\" y2=\"11\" stroke=\"{}\" stroke-width=\"2\"{dash}/><text x=\"{:.1}\" y=\"15\">{}</text>",
            lx + 18.0,
            t.colour,
            lx + 22.0,
            esc(t.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The spectra section: per panel channel, magnitude (run and baseline) on a log axis and the
/// ratio below it, each with the findings' markers.
fn spectra_section(input: &ReportInput<'_>, out: &mut String) {
    let markers: Vec<(f64, String)> =
        input.findings.iter().enumerate().map(|(i, f)| (f.frequency_hz, format!("{} · {:.2} Hz", i + 1, f.frequency_hz))).collect();
    let shown = panels(input);
    out.push_str("<section class=\"spectra\"><h2>Spectra</h2>\n");
    if shown.is_empty() {
        out.push_str("<p>This run has no spectra (no frequency analysis was stored).</p></section>\n");
        return;
    }
    out.push_str(
        "<p class=\"note\">FRF of each channel against its reference, run (solid) and baseline (dashed; against several baselines their mean, with the band of their magnitudes, mean |H| &#177; k&#963;, shaded), and their ratio; dashed red lines mark the findings.</p>\n",
    );
    for p in shown {
        let xs: Vec<f64> = p.points.iter().map(|q| q.freq_hz).collect();
        let unit = if p.frf_unit == "/" { String::new() } else { p.frf_unit.clone() };
        let title = format!("{} over {}", p.channel, p.reference);
        let mag = [
            Trace { label: "run", colour: "#1f5fa8", dashed: false, ys: p.points.iter().map(|q| q.run_magnitude).collect() },
            Trace { label: "baseline", colour: "#7f8a96", dashed: true, ys: p.points.iter().map(|q| q.baseline_magnitude).collect() },
        ];
        let ratio =
            [Trace { label: "run / baseline", colour: "#2a7d3f", dashed: false, ys: p.points.iter().map(|q| q.ratio_magnitude).collect() }];
        // Against several baselines: their band (mean |H| -+ k sigma).
        let band = p.points.iter().any(|q| q.baseline_band_upper.is_some()).then(|| Band {
            label: "baselines' band",
            colour: "#7f8a96",
            lower: p.points.iter().map(|q| q.baseline_band_lower.unwrap_or(f64::NAN)).collect(),
            upper: p.points.iter().map(|q| q.baseline_band_upper.unwrap_or(f64::NAN)).collect(),
        });
        let _ = writeln!(
            out,
            "<figure class=\"panel\" data-channel=\"{}\">{}{}<figcaption>{} : |H| in {}; ratio |H run / H baseline|</figcaption></figure>",
            esc(&p.channel),
            plot_svg(
                &format!("{title}, magnitude"),
                &format!("|H| ({})", if unit.is_empty() { "no unit" } else { &unit }),
                &xs,
                &mag,
                band.as_ref(),
                &markers,
                true
            ),
            plot_svg(&format!("{title}, ratio"), "|H run / H baseline|", &xs, &ratio, None, &markers, false),
            esc(&p.channel),
            esc(if unit.is_empty() { "no unit" } else { &unit }),
        );
    }
    out.push_str("</section>\n");
}

fn row(out: &mut String, k: &str, v: &str) {
    let _ = writeln!(out, "<tr><th>{}</th><td>{}</td></tr>", esc(k), esc(v));
}

/// A finding's kind in words: new, shifted, vanished, or the known fault it matches.
fn kind_text(f: &FindingRow) -> String {
    match &f.signature {
        Some(m) if !f.novel => format!("known fault: {} ({:.2})", m.name, m.confidence),
        _ => f.kind.clone(),
    }
}

/// The summary verdict's finding `i` (its uncertainties and warnings, which the findings
/// table does not store).
fn summary_finding(run: &RunRow, i: usize) -> Option<&serde_json::Value> {
    run.summary.pointer("/verdict/findings").and_then(serde_json::Value::as_array).and_then(|a| a.get(i))
}

fn findings_section(input: &ReportInput<'_>, out: &mut String) {
    let run = input.run;
    out.push_str("<section class=\"verdict\"><h2>Verdict</h2>\n<table class=\"kv\">\n");
    let verdict = run.verdict.clone().unwrap_or_else(|| "none (no analysis stored)".to_owned());
    row(out, "Verdict", &verdict);
    row(out, "Confidence", &run.confidence.map_or("—".to_owned(), |c| format!("{c:.2}")));
    let warnings: Vec<String> = run
        .summary
        .pointer("/verdict/warnings")
        .and_then(serde_json::Value::as_array)
        .map(|a| a.iter().map(text).collect())
        .unwrap_or_default();
    row(out, "Warnings", &if warnings.is_empty() { "none".to_owned() } else { warnings.join("; ") });
    out.push_str("</table>\n");
    if input.findings.is_empty() {
        out.push_str("<p class=\"findings-none\">No finding: no resonance beyond the baseline's.</p></section>\n");
        return;
    }
    out.push_str(
        "<div class=\"table-wrap\"><table class=\"findings\"><thead><tr><th>#</th><th>Frequency (Hz)</th><th>Damping ratio</th><th>Strength (dB)</th><th>Mass (kg)</th><th>Location</th><th>Onset (s)</th><th>DOFs / legs</th><th>Kind</th><th>Confirmation</th></tr></thead><tbody>\n",
    );
    for (i, f) in input.findings.iter().enumerate() {
        let sf = summary_finding(run, i);
        let num = |k: &str| sf.and_then(|v| v.pointer(k)).and_then(serde_json::Value::as_f64);
        let mass = match (f.mass_kg, f.mass_std_err_kg) {
            (Some(m), Some(e)) => format!("{m:.3} ± {e:.3}"),
            (Some(m), None) => format!("{m:.3}"),
            _ => "—".to_owned(),
        };
        let location = match (f.region.as_str(), f.offset_m) {
            ("unknown", _) => {
                let why = sf.and_then(|v| v.pointer("/location/reason")).map(text).unwrap_or_default();
                if why.is_empty() { "unknown".to_owned() } else { format!("unknown: {why}") }
            }
            (region, Some(off)) => {
                let oe = num("/location/offset_std_err_m").map_or(String::new(), |e| format!(" ± {:.0}", e * 1e3));
                let ae = num("/location/azimuth_std_err_deg").map_or(String::new(), |e| format!(" ± {e:.1}"));
                format!("{region}, {:.0}{oe} mm at {:.1}{ae}°", off * 1e3, f.azimuth_deg)
            }
            (region, None) => region.to_owned(),
        };
        let legs: Vec<String> = f.legs.iter().map(u8::to_string).collect();
        let confirmation = match &f.signature {
            Some(m) if !f.novel => format!("matches library signature {} ({:.2})", m.name, m.confidence),
            _ => "not confirmed: no confirmation sweep, no library match".to_owned(),
        };
        let _ = writeln!(
            out,
            "<tr class=\"finding\"><td>{}</td><td>{:.3}</td><td>{:.4}</td><td>{:.1}</td><td>{}</td><td>{}</td><td>{}</td><td>{} / {}</td><td>{}</td><td>{}</td></tr>",
            i + 1,
            f.frequency_hz,
            f.damping_ratio,
            f.strength_db,
            esc(&mass),
            esc(&location),
            f.onset_s.map_or("—".to_owned(), |t| format!("{t:.1}")),
            esc(&f.dofs.join(", ")),
            esc(&legs.join(", ")),
            esc(&kind_text(f)),
            esc(&confirmation),
        );
    }
    out.push_str("</tbody></table></div></section>\n");
}

fn excitation_rows(run: &RunRow, out: &mut String) {
    let Some(e) = run.spec.get("excitation") else {
        row(out, "Excitation", "—");
        return;
    };
    let mut leaves = Vec::new();
    flatten("", e, &mut leaves);
    for (k, v) in leaves {
        row(out, &format!("excitation.{k}"), &v);
    }
}

const STYLE: &str = r#"
@page { size: A4; margin: 14mm 12mm; }
body { font-family: sans-serif; font-size: 10pt; color: #111; margin: 0 auto; max-width: 190mm; }
h1 { font-size: 16pt; margin: 0 0 2mm; }
h2 { font-size: 12pt; margin: 5mm 0 2mm; border-bottom: 1px solid #999; }
table { border-collapse: collapse; width: 100%; }
th, td { text-align: left; vertical-align: top; padding: 1px 4px; border-bottom: 1px solid #ddd; overflow-wrap: anywhere; }
.table-wrap { overflow-x: auto; }
@media screen { body { padding: 0 8px; } }
table.kv th { width: 32%; font-weight: normal; color: #444; }
table.findings { font-size: 8.5pt; }
table.params { font-size: 7.5pt; columns: 2; }
.note { color: #444; font-size: 9pt; }
figure.panel { margin: 2mm 0 4mm; break-inside: avoid; page-break-inside: avoid; }
figure.panel svg { width: 100%; height: auto; display: block; }
figcaption { font-size: 8.5pt; color: #444; }
section.params { break-before: page; page-break-before: always; }
.verdict-loose_part { color: #b03a2e; }
.verdict-pass { color: #1e7b34; }
footer { margin-top: 6mm; font-size: 8pt; color: #555; }
"#;

/// The report page.
pub fn html(input: &ReportInput<'_>) -> String {
    let run = input.run;
    let job = input.job;
    let name = job.and_then(|j| j.name.clone());
    let mut out = String::with_capacity(64 * 1024);
    let _ = write!(
        out,
        "<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"><link rel=\"icon\" href=\"data:,\"><title>hexbench test report: run {}{}</title><style>{STYLE}</style></head><body>\n",
        run.id,
        name.as_deref().map_or(String::new(), |n| format!(" ({})", esc(n)))
    );
    let verdict = run.verdict.as_deref().unwrap_or("none");
    let _ = writeln!(
        out,
        "<header><h1>hexbench test report: run {}</h1><p>Verdict: <strong class=\"verdict-{}\" id=\"verdict\">{}</strong>, {} finding{}</p></header>",
        run.id,
        esc(verdict),
        esc(verdict),
        input.findings.len(),
        if input.findings.len() == 1 { "" } else { "s" }
    );
    out.push_str("<section class=\"test\"><h2>Test</h2><table class=\"kv\">\n");
    row(&mut out, "Run", &run.id.to_string());
    row(
        &mut out,
        "Job",
        &job.map_or(run.job_id.to_string(), |j| format!("{} ({})", j.id, text(&serde_json::to_value(j.kind).unwrap_or_default()))),
    );
    if let Some(n) = &name {
        row(&mut out, "Job name", n);
    }
    row(&mut out, "Operator", job.and_then(|j| j.operator.as_deref()).unwrap_or("not recorded"));
    if let Some(notes) = job.and_then(|j| j.notes.as_deref()) {
        row(&mut out, "Notes", notes);
    }
    row(&mut out, "Submitted", &job.map_or("—".to_owned(), |j| date(j.created_at_ms)));
    row(&mut out, "Started", &job.and_then(|j| j.started_at_ms).map_or("—".to_owned(), date));
    row(&mut out, "Finished", &job.and_then(|j| j.finished_at_ms).map_or("—".to_owned(), date));
    row(&mut out, "Recorded", &date(run.created_at_ms));
    row(&mut out, "Software version", &run.software_version);
    row(&mut out, "Noise seed", &run.seed);
    row(
        &mut out,
        "Samples",
        &format!("{} per channel at {} Hz{}", run.samples, run.sample_rate_hz, if run.completed { "" } else { " (incomplete)" }),
    );
    out.push_str("</table></section>\n");

    out.push_str("<section class=\"specimen\"><h2>Specimen and bench</h2><table class=\"kv\">\n");
    match input.specimen {
        Some(sp) => {
            row(&mut out, "Specimen", &format!("{} (id {})", sp.name, sp.id));
            if !sp.description.is_empty() {
                row(&mut out, "Description", &sp.description);
            }
            row(&mut out, "Specimen mass", &format!("{} kg", sp.mass_kg));
        }
        None => row(&mut out, "Specimen", "none (the job's own payload)"),
    }
    if let Some(m) = run.spec.pointer("/payload/mass_kg").and_then(serde_json::Value::as_f64) {
        row(&mut out, "Payload mass", &format!("{m} kg"));
    }
    match input.bench {
        Some(b) => row(&mut out, "Bench", &format!("{} (id {}, {} {}, driver {})", b.name, b.id, b.kind, b.model, b.driver)),
        None => row(&mut out, "Bench", &run.spec.pointer("/bench/model").map_or("—".to_owned(), text)),
    }
    if let Some(p) = run.spec.pointer("/bench/preset") {
        row(&mut out, "Bench preset", &text(p));
    }
    let baseline = match run.baseline.get("kind").and_then(serde_json::Value::as_str) {
        Some(kind) => {
            let runs: Vec<String> =
                run.baseline.get("run_ids").and_then(serde_json::Value::as_array).map(|a| a.iter().map(text).collect()).unwrap_or_default();
            if runs.is_empty() { kind.to_owned() } else { format!("{kind}: runs {}", runs.join(", ")) }
        }
        None => text(&run.baseline),
    };
    row(&mut out, "Baseline", &baseline);
    excitation_rows(run, &mut out);
    out.push_str("</table></section>\n");

    findings_section(input, &mut out);
    spectra_section(input, &mut out);

    out.push_str("<section class=\"params\"><h2>Bench parameters</h2><table class=\"params kv\">\n");
    let mut leaves = Vec::new();
    flatten("", &run.bench_params, &mut leaves);
    for (k, v) in &leaves {
        row(&mut out, k, v);
    }
    let _ = writeln!(
        out,
        "</table></section>\n<footer>Generated by hexbench {} on {} from run {}; every parameter above is as stored with the run.</footer>\n</body></html>",
        esc(crate::SOFTWARE_VERSION),
        date(input.generated_at_ms),
        run.id
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_covers_markup_and_quotes() {
        assert_eq!(esc("<a href=\"x\">&'</a>"), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;&lt;/a&gt;");
    }

    #[test]
    fn linear_ticks_are_round_steps_inside_the_range() {
        assert_eq!(linear_ticks(1.7, 16.7, 8), vec![2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0]);
        assert_eq!(linear_ticks(0.0, 1.0, 5), vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        assert_eq!(linear_ticks(3.0, 3.0, 5), vec![3.0]);
    }

    #[test]
    fn log_ticks_are_decades_or_1_2_5() {
        let close = |a: Vec<f64>, b: &[f64]| a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x / y - 1.0).abs() < 1e-12);
        assert!(close(log_ticks(1e-3, 1e3), &[1e-3, 1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3]), "{:?}", log_ticks(1e-3, 1e3));
        assert!(close(log_ticks(0.9, 11.0), &[1.0, 2.0, 5.0, 10.0]), "{:?}", log_ticks(0.9, 11.0));
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(2.0), "2");
        assert_eq!(tick_label(0.25), "0.25");
        assert_eq!(tick_label(1e6), "1e6");
        assert_eq!(tick_label(0.0), "0");
    }

    #[test]
    fn a_plot_without_data_says_so_and_a_plot_with_data_draws_paths() {
        let none = plot_svg("t", "y", &[], &[], None, &[], true);
        assert!(none.contains("no data"));
        let xs = [1.0, 2.0, 3.0];
        let t = [Trace { label: "run", colour: "#000", dashed: false, ys: vec![1.0, 0.0, 4.0] }];
        let s = plot_svg("t<", "y", &xs, &t, None, &[(2.0, "1".into()), (9.0, "off".into())], true);
        assert!(s.contains("t&lt;"));
        // The zero is not drawable on a log axis: the path lifts its pen there.
        let path = s.lines().find(|l| l.starts_with("<path")).unwrap();
        assert_eq!(path.matches('M').count(), 2, "{path}");
        assert_eq!(s.matches("finding-marker").count(), 1, "the marker outside the axis is left out");
        assert!(!s.contains("baseline-band"));
    }

    /// A band is one closed polygon per stretch where both edges are drawable (along the top,
    /// back along the bottom), with its legend entry; the axis takes its edges in.
    #[test]
    fn a_band_is_shaded_behind_the_traces() {
        let xs = [1.0, 2.0, 3.0, 4.0, 5.0];
        let t = [Trace { label: "run", colour: "#000", dashed: false, ys: vec![1.0; 5] }];
        let b = Band { label: "baselines' band", colour: "#888", lower: vec![0.5, 0.5, f64::NAN, 0.5, 0.5], upper: vec![100.0; 5] };
        let s = plot_svg("t", "y", &xs, &t, Some(&b), &[], true);
        let bands: Vec<&str> = s.lines().filter(|l| l.contains("class=\"baseline-band\"")).collect();
        assert_eq!(bands.len(), 2, "two stretches around the missing point: {s}");
        assert!(bands.iter().all(|l| l.matches('M').count() == 1 && l.matches('L').count() == 3 && l.contains("Z\"")), "{bands:?}");
        assert!(s.contains("baselines&#39; band") || s.contains("baselines' band"), "legend: {s}");
        // The band comes before the traces (drawn behind them), and 100 is on the axis.
        assert!(s.find("baseline-band").unwrap() < s.find("stroke-width=\"1.3\"").unwrap());
        assert!(s.contains(">100<"), "{s}");
    }

    #[test]
    fn flatten_names_every_leaf() {
        let mut v = Vec::new();
        flatten("", &serde_json::json!({"a": {"b": 1, "c": "x"}, "d": [1, 2]}), &mut v);
        assert_eq!(v, vec![("a.b".into(), "1".into()), ("a.c".into(), "x".into()), ("d".into(), "[1,2]".into())]);
    }
}
