//! The dashboard in a real browser (issue 5): headless Chromium driven over WebDriver
//! (chromedriver) against the real `hexbench serve`.
//!
//! Needs `/usr/bin/chromium` and `/usr/bin/chromedriver` (Debian packages `chromium` and
//! `chromium-driver`; `scripts/test.sh` installs them) and the binary: `cargo build --bin hexbench`.
//! Screenshots and the measured render time go to `<target>/browser/`.

#[path = "../common/mod.rs"]
mod common;
mod docs;
mod webdriver;
use common::{bin, wait_listening};

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Instant;

use serde_json::{Value, json};
use webdriver::{ChromeDriver, Session};

fn target_dir() -> PathBuf {
    // <target>/debug/deps/browser-HASH
    let exe = std::env::current_exe().unwrap();
    exe.ancestors().nth(3).unwrap().to_path_buf()
}

/// The real server on an ephemeral port with a fresh database; killed on drop.
struct Server {
    child: Child,
    base: String,
    _dir: tempfile::TempDir,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_server() -> Server {
    let dir = tempfile::tempdir().unwrap();
    let mut cmd = Command::new(bin());
    cmd.arg("serve").arg("--addr").arg("127.0.0.1:0").arg("--db").arg(dir.path().join("hexbench.db"));
    cmd.env_remove("HEXBENCH_TOKEN").env_remove("HEXBENCH_CONFIG").env_remove("HEXBENCH_ADDR");
    let mut child = cmd.stdout(Stdio::piped()).stderr(Stdio::null()).spawn().unwrap();
    let Some(base) = wait_listening(&mut child) else { panic!("server exited before listening: {:?}", child.wait()) };
    Server { child, base, _dir: dir }
}

fn config1() -> Value {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/seed001-config1.json");
    serde_json::from_str::<Value>(&std::fs::read_to_string(p).unwrap()).unwrap()["job"].clone()
}

/// Types `value` into the form field named `name` (clearing it first).
fn set(s: &Session, name: &str, value: impl std::fmt::Display) {
    let el = s.find(&format!("#new-job [name=\"{name}\"]"));
    s.clear(&el);
    s.send_keys(&el, &value.to_string());
}

fn select(s: &Session, name: &str, value: &str) {
    let el = s.find(&format!("#new-job [name=\"{name}\"] option[value=\"{value}\"]"));
    s.click(&el);
}

/// Fills in the new-job form with seed 001's config 1, field by field, from the case file.
fn fill_config1(s: &Session, job: &Value) {
    let p = &job["payload"];
    set(s, "job.payload.mass_kg", &p["mass_kg"]);
    for i in 0..3 {
        set(s, &format!("job.payload.cog_m[{i}]"), &p["cog_m"][i]);
        set(s, &format!("job.payload.inertia_kg_m2[{i}]"), &p["inertia_kg_m2"][i]);
    }
    for (k, part) in p["loose_parts"].as_array().unwrap().iter().enumerate() {
        s.click(&s.find("#add-part"));
        let base = format!("job.payload.loose_parts[{k}]");
        set(s, &format!("{base}.name"), part["name"].as_str().unwrap());
        set(s, &format!("{base}.mass_kg"), &part["mass_kg"]);
        for i in 0..3 {
            set(s, &format!("{base}.position_m[{i}]"), &part["position_m"][i]);
        }
        for d in ["x", "y", "z", "roll", "pitch", "yaw"] {
            set(s, &format!("{base}.freq_hz.{d}"), &part["freq_hz"][d]);
        }
        set(s, &format!("{base}.damping_ratio"), &part["damping_ratio"]);
        assert!(!part["rigid"].as_bool().unwrap());
    }
    let e = &job["excitation"];
    for d in ["x", "y", "z", "roll", "pitch", "yaw"] {
        set(s, &format!("job.excitation.dofs.{d}"), e["dofs"][d].as_f64().unwrap_or(0.0));
    }
    select(s, "job.excitation.law", e["law"].as_str().unwrap());
    for k in ["start_hz", "end_hz", "duration_s", "fade_in_s", "fade_out_s"] {
        set(s, &format!("job.excitation.{k}"), &e[k]);
    }
    select(s, "amplitude_kind", "displacement");
    set(s, "job.excitation.amplitude.value", &e["amplitude"]["displacement"]);
    set(s, "job.sample_rate_hz", &job["sample_rate_hz"]);
    set(s, "job.noise.scale", &job["noise"]["scale"]);
    select(s, "baseline.kind", "rigid_twin");
    set(s, "job.seed", &job["seed"]);
    set(s, "name", JOB_NAME);
    set(s, "operator", JOB_OPERATOR);
    let notes = s.find("#new-job [name=\"notes\"]");
    s.clear(&notes);
    s.send_keys(&notes, JOB_NOTES);
}

/// Who runs the browser's job, and its notes (issue 20 point 7: kept, shown, searchable, printed).
const JOB_OPERATOR: &str = "B. Rowser";
const JOB_NOTES: &str = "bracket re-torqued before the sweep";

/// The name the browser gives its job (issue 20: jobs of one spec told apart in the list).
const JOB_NAME: &str = "seed 001 config 1 (browser)";

#[test]
fn dashboard_runs_config1_end_to_end_in_chromium() {
    let out = target_dir().join("browser");
    std::fs::create_dir_all(&out).unwrap();
    let server = start_server();
    let driver = ChromeDriver::start();
    let s = driver.session(1280, 800);
    let job = config1();

    // 1-2. The real server; the new-job form, filled in for config 1.
    s.goto(&format!("{}/#/new", server.base));
    s.wait("the new-job form", 20, || s.try_find("#new-job [name=\"job.seed\"]"));
    fill_config1(&s, &job);
    // A marker that a reload would wipe: the list must update live.
    s.exec("window.__noReload = 'still here'; return null", json!([]));
    // 3. Submit; the list reaches `succeeded` without a reload.
    s.click(&s.find("#submit-job"));
    s.wait("the job list", 20, || s.try_find("#jobs-table tr[data-job]"));
    let saw_running = std::cell::Cell::new(false);
    let t = Instant::now();
    s.wait("the job to reach succeeded in the list", 300, || {
        let st = s.exec("const r = document.querySelector('#jobs-table tr[data-job]'); return r ? r.dataset.state : null", json!([]));
        if st == "running" {
            saw_running.set(true);
        }
        (st == "succeeded").then_some(())
    });
    eprintln!("job succeeded in the list after {:.1} s (saw running: {})", t.elapsed().as_secs_f64(), saw_running.get());
    assert_eq!(s.exec("return window.__noReload || null", json!([])), "still here", "the page was reloaded");
    let verdict = s.text(&s.find("#jobs-table tr[data-job] .verdict"));
    assert_eq!(verdict, "loose_part");
    assert!(s.text(&s.find("#jobs-table tr[data-job] .job-name")).contains(JOB_NAME), "the job's name is in the list");
    s.screenshot(&out.join("jobs.png"));

    // 4. Open the run.
    s.click(&s.find("#jobs-table tr[data-job] a[href^=\"#/runs/\"]"));
    s.wait("the run page to render", 60, || {
        let p = s.exec("return window.hexbenchPerf && window.hexbenchPerf.done ? window.hexbenchPerf : null", json!([]));
        (!p.is_null()).then_some(p)
    });
    let perf = s.exec("return window.hexbenchPerf", json!([]));
    assert!(perf["error"].is_null(), "{perf}");
    let render_ms = perf["renderMs"].as_f64().unwrap();
    let nav = s.exec(
        "const e = performance.getEntriesByName('run-render')[0]; \
         const n = performance.getEntriesByType('resource').filter(r => r.name.includes('/api/runs/')); \
         return {measure_ms: e ? e.duration : null, requests: n.map(r => [r.name.replace(location.origin, ''), Math.round(r.duration), r.transferSize])}",
        json!([]),
    );
    eprintln!("run page rendered in {render_ms:.0} ms (90 s, 18 measured channels); marks: {perf}; requests: {}", nav["requests"]);
    std::fs::write(
        out.join("timing.json"),
        serde_json::to_string_pretty(&json!({"run_render_ms": render_ms, "marks": perf, "detail": nav})).unwrap(),
    )
    .unwrap();

    // 5a. The findings table shows a finding within 2 % of 11 Hz.
    let freqs: Vec<f64> = s.find_all("#findings td.freq").iter().map(|e| s.text(e).parse::<f64>().unwrap()).collect();
    assert!(freqs.iter().any(|f| (f - 11.0).abs() <= 0.02 * 11.0), "findings: {freqs:?}");
    // ... with the part's mass and its standard error ("0.499 ± 0.005").
    let masses: Vec<String> = s.find_all("#findings td.mass").iter().map(|e| s.text(e)).collect();
    let mass_ok = |m: &String| {
        let mut it = m.split(" ± ").map(|v| v.trim().parse::<f64>().ok());
        matches!((it.next().flatten(), it.next().flatten()), (Some(v), Some(se)) if (v - 0.5).abs() < 0.05 && se > 0.0 && se < 0.05)
    };
    assert!(masses.iter().any(mass_ok), "masses: {masses:?}");
    // 5b. The spectrum canvas has drawn non-background pixels.
    let drawn = s.exec(
        "const c = document.querySelector('#spectra .chart canvas'); const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; \
         let n = 0; for (let i = 0; i < d.length; i += 4) { if (d[i + 3] > 0 && !(d[i] > 245 && d[i + 1] > 245 && d[i + 2] > 245)) n++; } return n",
        json!([]),
    );
    assert!(drawn.as_u64().unwrap() > 500, "spectrum pixels drawn: {drawn}");
    let heat = s.exec(
        "const c = document.querySelector('#spectrogram'); const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; \
         const cols = new Set(); for (let i = 0; i < d.length; i += 4 * 97) cols.add(d[i] + ',' + d[i + 1] + ',' + d[i + 2]); return cols.size",
        json!([]),
    );
    assert!(heat.as_u64().unwrap() > 20, "spectrogram colours: {heat}");
    // The default colour scale shows the part: where the sweep's ridge crosses the finding's
    // frequency it departs from its trend, and nowhere far from it.
    let ridge = s.exec("return document.getElementById('spectrogram').hexbenchRidge", json!([]));
    let f0 = freqs[0];
    let (mut near, mut far) = (0.0f64, Vec::new());
    for r in ridge.as_array().expect("the default scale is the ridge scale") {
        let (f, d) = (r["freq_hz"].as_f64().unwrap(), r["dev_db"].as_f64().unwrap());
        if (f - f0).abs() <= 0.6 {
            near = near.max(d.abs());
        } else if (2.0..16.0).contains(&f) && (f - f0).abs() > 3.0 {
            far.push(d.abs());
        }
    }
    far.sort_by(f64::total_cmp);
    let far95 = far[far.len() * 95 / 100];
    eprintln!("spectrogram ridge: largest |deviation| {near:.2} dB at the finding, p95 {far95:.3} dB away from it");
    // The part's peak and anti-resonance (the default bench) or its dip (a stiff servo).
    // Measured: 0.96 dB at the finding, p95 0.060 dB away from it (the stiff servo's dip: 1.2 dB).
    assert!(
        near > 0.5 && near > 8.0 * far95 && far95 < 0.3,
        "the part's signature on the ridge: {near:.2} dB; elsewhere p95 {far95:.3} dB"
    );
    check_run_page(&s, &server.base, &out);
    s.screenshot(&out.join("run.png"));
    check_notes_search_and_report(&s, &server.base, &out);
    check_library_and_compare(&s, &server.base, &out);
    check_baseline_band(&s, &server.base, &out);
    check_confirmation(&s, &server.base);

    // 5c. An invalid field shows the API's message next to it.
    s.goto(&format!("{}/#/new", server.base));
    s.wait("the new-job form", 20, || s.try_find("#new-job [name=\"job.seed\"]"));
    fill_config1(&s, &job);
    set(&s, "job.payload.mass_kg", -3);
    s.click(&s.find("#submit-job"));
    let shown = s.wait("the field's error", 20, || {
        let t = s.text(&s.find("[data-error-for=\"job.payload.mass_kg\"]"));
        (!t.is_empty()).then_some(t)
    });
    let mut bad = job.clone();
    bad["payload"]["mass_kg"] = json!(-3.0);
    let api: Value = reqwest::blocking::Client::new()
        .post(format!("{}/api/jobs", server.base))
        .json(&json!({ "job": bad }))
        .send()
        .unwrap()
        .json()
        .unwrap();
    assert_eq!(api["field"], "job.payload.mass_kg", "{api}");
    assert_eq!(shown, api["message"].as_str().unwrap(), "the message next to the field is the API's");
    let invalid = s.exec("return document.querySelector('[name=\"job.payload.mass_kg\"]').getAttribute('aria-invalid')", json!([]));
    assert_eq!(invalid, "true");

    check_regression_pages(&s, &server.base, &out);
    check_study_pages(&s, &server.base, &out);

    // No console errors. Allowed network entries: the deliberate invalid submissions (422) only
    // (a job's and a study's).
    let logs = s.browser_log();
    let bad_logs: Vec<&Value> = logs
        .iter()
        .filter(|l| l["level"] == "SEVERE")
        .filter(|l| {
            let msg = l["message"].as_str().unwrap_or("");
            let expected = l["source"] == "network" && (msg.contains("/api/jobs ") || msg.contains("/api/studies ")) && msg.contains("422");
            !expected
        })
        .collect();
    assert!(bad_logs.is_empty(), "console errors: {bad_logs:#?}");

    // Phone width: every page still lays out (no horizontal overflow of the page itself; wide
    // tables scroll inside their own box).
    s.set_window(390, 844);
    let run_id = reqwest::blocking::get(format!("{}/api/jobs?limit=500", server.base)).unwrap().json::<Value>().unwrap()["items"]
        .as_array()
        .unwrap()
        .iter()
        .find_map(|j| j["run_id"].as_i64())
        .unwrap();
    let regression_id = get(&server.base, "/api/regressions").1["items"][0]["id"].as_i64().unwrap();
    let study_id = get(&server.base, "/api/studies").1["items"][0]["id"].as_i64().unwrap();
    for (path, ready) in [
        ("/#/jobs".to_owned(), "#jobs-table tr[data-job]"),
        ("/#/new".to_owned(), "#new-job"),
        (format!("/#/runs/{run_id}"), "#findings"),
        ("/#/specimens".to_owned(), "main h1"),
        ("/#/regressions".to_owned(), "main h1"),
        (format!("/#/regressions/{regression_id}"), "main h1"),
        ("/#/studies".to_owned(), "#studies tr[data-study]"),
        (format!("/#/studies/{study_id}"), "#study-table"),
        ("/#/signatures".to_owned(), "main h1"),
        (format!("/#/compare?a={run_id}&b={run_id}"), "main h1"),
        (format!("/api/runs/{run_id}/report"), "table.findings"),
    ] {
        s.goto(&format!("{}{path}", server.base));
        s.wait(&format!("{path} at phone width"), 60, || s.try_find(ready));
        std::thread::sleep(std::time::Duration::from_millis(400));
        let overflow = s.exec("return document.documentElement.scrollWidth - document.documentElement.clientWidth", json!([]));
        assert!(overflow.as_i64().unwrap() <= 0, "{path} scrolls sideways at phone width by {overflow} px");
    }
    s.goto(&format!("{}/#/jobs", server.base));
    s.wait("the job list", 20, || s.try_find("#jobs-table tr[data-job]"));
    s.screenshot(&out.join("jobs-phone.png"));

    // The server goes down: the page says so.
    drop(server);
    s.wait("the server-down banner", 20, || (s.exec("return !document.getElementById('down').hidden", json!([])) == true).then_some(()));
    eprintln!("screenshots in {}", out.display());
}

/// Issue 20 points 7 and 8: the run page shows the job's operator and notes and edits them; the
/// job list finds the job by its notes; the printable report prints to an A4 PDF whose text
/// (read by `pdftotext`) holds the test's facts, the finding and the figures.
fn check_notes_search_and_report(s: &Session, base: &str, out: &Path) {
    let run_id = s.exec("return window.hexbenchPerf.runId", json!([])).as_i64().unwrap();
    let (_, findings) = get(base, &format!("/api/runs/{run_id}/findings"));
    let finding_hz = findings[0]["frequency_hz"].as_f64().unwrap();
    s.wait("the job's labels on the run page", 20, || (s.text(&s.find("#run-operator")) == JOB_OPERATOR).then_some(()));
    assert!(s.text(&s.find("#run-notes")).contains(JOB_NOTES));
    s.click(&s.find("#edit-notes"));
    let area = s.find("#notes-input");
    s.clear(&area);
    s.send_keys(&area, "bracket re-torqued; loose again at 11 Hz");
    s.click(&s.find("#save-notes"));
    s.wait("the saved notes", 20, || s.try_find("#run-notes-text").filter(|e| s.text(e).contains("loose again")).map(|_| ()));
    let href = s.exec("return document.getElementById('report-link').getAttribute('href')", json!([]));
    assert_eq!(href, format!("/api/runs/{run_id}/report"));

    // The job list's search finds the job by its edited notes, and nothing for other text.
    s.goto(&format!("{base}/#/jobs"));
    let search = s.wait("the job search", 20, || s.try_find("#jobs-search"));
    s.send_keys(&search, "LOOSE AGAIN");
    // Read in one script: the list re-renders on every job event, and an element found in one
    // WebDriver call can be stale by the next.
    s.wait("the search result", 20, || {
        let v = s.exec(
            "const r = document.querySelectorAll('#jobs-table tr[data-job]'); return r.length === 1 ? r[0].textContent : null",
            json!([]),
        );
        v.as_str().filter(|t| t.contains(JOB_NAME)).map(|_| ())
    });
    s.clear(&search);
    s.send_keys(&search, "no such words");
    s.wait("no match", 20, || {
        let v = s.exec("const b = document.getElementById('jobs-body'); return b ? b.textContent : null", json!([]));
        v.as_str().filter(|t| t.contains("No job matches")).map(|_| ())
    });

    // The report, printed to PDF by Chromium, read back by pdftotext.
    s.goto(&format!("{base}/api/runs/{run_id}/report"));
    s.wait("the report", 20, || s.try_find("table.findings"));
    assert!(s.find_all("figure.panel svg").len() >= 4, "the report's figures");
    let overflow = s.exec("return document.documentElement.scrollWidth - document.documentElement.clientWidth", json!([]));
    assert!(overflow.as_i64().unwrap() <= 0, "the report scrolls sideways by {overflow} px");
    s.screenshot(&out.join("report.png"));
    let pdf = out.join("report.pdf");
    s.print_pdf(&pdf);
    let run = |cmd: &str, args: &[&str]| -> String {
        let o = std::process::Command::new(cmd)
            .args(args)
            .output()
            .unwrap_or_else(|e| panic!("{cmd} (poppler-utils; scripts/test.sh installs it): {e}"));
        assert!(o.status.success(), "{cmd} {args:?}: {}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let info = run("pdfinfo", &[pdf.to_str().unwrap()]);
    let pages: u32 = info.lines().find_map(|l| l.strip_prefix("Pages:")).unwrap().trim().parse().unwrap();
    assert!((2..=8).contains(&pages), "report pages: {pages}\n{info}");
    assert!(info.contains("595") && info.contains("841"), "A4 pages: {info}");
    let text = run("pdftotext", &["-layout", pdf.to_str().unwrap(), "-"]);
    std::fs::write(out.join("report.txt"), &text).unwrap();
    for want in [
        format!("hexbench test report: run {run_id}"),
        JOB_OPERATOR.to_owned(),
        "loose again at 11 Hz".to_owned(),
        JOB_NAME.to_owned(),
        "loose_part".to_owned(),
        format!("{finding_hz:.3}"),
        "z over cmd_z, magnitude".to_owned(),
        "frequency (Hz)".to_owned(),
        "Bench parameters".to_owned(),
    ] {
        assert!(text.contains(&want), "the printed report lacks {want:?}; text in {}", out.join("report.txt").display());
    }
    eprintln!("report: {pages} A4 pages, {} characters of text", text.len());
    s.goto(&format!("{base}/#/runs/{run_id}"));
    s.wait("the run page again", 60, || {
        let p = s.exec("return window.hexbenchPerf && window.hexbenchPerf.done ? window.hexbenchPerf : null", json!([]));
        (!p.is_null()).then_some(())
    });
}

/// The run page as a vibration engineer reads it (issue 20): units, phase and coherence linked to
/// the magnitude, a legend, fitted axes, bands, clean ticks, the pose about its mean, the top
/// view's legend, one kind per finding, no sideways scroll at 1400 px.
fn check_run_page(s: &Session, base: &str, out: &Path) {
    let run_id = s.exec("return window.hexbenchPerf.runId", json!([])).as_i64().unwrap();
    let (_, api) = get(base, &format!("/api/runs/{run_id}/spectra"));
    let api = api.as_array().unwrap().clone();
    // Every channel: magnitude with the API's FRF unit on its axis, then phase and coherence.
    let panels = s.exec(
        "return [...document.querySelectorAll('#spectra .chart.spectrum')].map(b => ({channel: b.dataset.channel, unit: b.dataset.unit, \
           title: b.querySelector('h3').textContent, mag: !!b.querySelector('.panel.mag .uplot'), phase: !!b.querySelector('.panel.phase .uplot'), \
           coherence: !!b.querySelector('.panel.coherence .uplot'), \
           legend: [...b.querySelectorAll('.panel.mag .u-legend .u-series th')].map(t => t.textContent.trim())}))",
        json!([]),
    );
    let panels = panels.as_array().unwrap();
    assert_eq!(panels.len(), api.len(), "one spectrum box per channel");
    for c in &api {
        let name = c["channel"].as_str().unwrap();
        let p = panels.iter().find(|p| p["channel"] == name).unwrap_or_else(|| panic!("no box for {name}"));
        assert_eq!(p["unit"], c["frf_unit"], "{name}: the box's unit is the API's");
        assert!(
            !c["frf_unit"].as_str().unwrap().is_empty() && p["title"].as_str().unwrap().contains(c["frf_unit"].as_str().unwrap()),
            "{p}"
        );
        assert!(p["mag"] == true && p["phase"] == true && p["coherence"] == true, "{name}: magnitude, phase and coherence panels: {p}");
        let legend: Vec<&str> = p["legend"].as_array().unwrap().iter().filter_map(Value::as_str).collect();
        for want in ["run", "baseline", "ratio run / baseline"] {
            assert!(legend.contains(&want), "{name}: legend {legend:?} lacks {want}");
        }
    }
    let wz = s.exec(
        "const cs = window.hexbenchCharts.spectra; const u = cs.find(u => u.root.closest('.spectrum').dataset.channel === 'wrench_z'); \
         return {label: u.axes[1].label, ymin: u.scales.y.min, ymax: u.scales.y.max, \
           dmin: Math.min(...u.data[1].filter(v => v > 0), ...u.data[2].filter(v => v > 0)), dmax: Math.max(...u.data[1], ...u.data[2])}",
        json!([]),
    );
    assert_eq!(wz["label"], "|H| (N/m)", "{wz}");
    // The axis fits the data (no whole decades of empty plot): padded by 6 % of the data's
    // decades on each side (`fitRange`), under a third of a decade here (3.8 decades: x 1.69).
    let (ymin, ymax, dmin, dmax) =
        (wz["ymin"].as_f64().unwrap(), wz["ymax"].as_f64().unwrap(), wz["dmin"].as_f64().unwrap(), wz["dmax"].as_f64().unwrap());
    assert!(ymin <= dmin && ymax >= dmax && dmin / ymin < 2.0 && ymax / dmax < 2.0, "wrench_z axis {ymin}..{ymax} for data {dmin}..{dmax}");
    // Zooming one panel zooms every spectrum panel (magnitude, phase, coherence); the cursor reads out every trace.
    // (uPlot applies a scale change in a microtask: read it back after a moment.)
    let zoom = s.exec(
        "const cs = window.hexbenchCharts.spectra; cs[1].setScale('x', {min: 9, max: 13}); await new Promise(r => setTimeout(r, 200)); \
         return cs.map(u => [u.scales.x.min, u.scales.x.max])",
        json!([]),
    );
    assert!(zoom.as_array().unwrap().len() >= 3 * api.len());
    for (i, r) in zoom.as_array().unwrap().iter().enumerate() {
        assert!(
            (r[0].as_f64().unwrap() - 9.0).abs() < 1e-9 && (r[1].as_f64().unwrap() - 13.0).abs() < 1e-9,
            "chart {i} not zoomed with the others: {r}"
        );
    }
    // The mouse over the magnitude moves the phase's and the coherence's cursors too.
    let readout = s.exec(
        "const u = window.hexbenchCharts.spectra[0]; const r = u.over.getBoundingClientRect(); \
         u.over.dispatchEvent(new MouseEvent('mousemove', {clientX: r.left + r.width / 2, clientY: r.top + 20, bubbles: true})); \
         await new Promise(r => setTimeout(r, 200)); \
         return [...u.root.closest('.spectrum').querySelectorAll('.u-legend .u-series .u-value')].map(v => v.textContent)",
        json!([]),
    );
    let vals: Vec<&str> = readout.as_array().unwrap().iter().filter_map(Value::as_str).collect();
    assert!(vals.len() == 9 && vals.iter().all(|v| *v != "—" && !v.is_empty()), "cursor readout of frequency and every trace: {vals:?}");
    assert!(vals[0].ends_with(" Hz") && vals[1].ends_with(" m/m") && vals[5].ends_with(" °"), "{vals:?}");
    assert_eq!((vals[0], vals[4], vals[7]), (vals[0], vals[0], vals[0]), "the panels read out one frequency");
    s.click(&s.find("#sp-reset"));
    // Every chart's tick labels are distinct (no "3e+5" twice).
    let dup = s.exec(
        "const all = [...window.hexbenchCharts.spectra, ...window.hexbenchCharts.signals.values()]; const bad = []; \
         for (const u of all) for (const a of u.axes) { const v = (a._values || []).filter(x => x !== ''); if (new Set(v).size !== v.length) bad.push([u.root.closest('.chart').id, v]); } \
         return bad",
        json!([]),
    );
    assert_eq!(dup, json!([]), "duplicate tick labels");
    // Time signals: pressures in kPa, the pose z about its mean (the 1 mm motion fills its axis).
    let sig = s.exec(
        "const m = window.hexbenchCharts.signals; const p = m.get('Pressures'), z = m.get('Pose z'); \
         return {p_label: p.axes[1].label, z_title: document.querySelector('#sig-Pose-z h3').textContent, z_span: z.scales.y.max - z.scales.y.min, \
           z_label: z.axes[1].label, groups: [...m.keys()]}",
        json!([]),
    );
    assert_eq!(sig["p_label"], "kPa", "{sig}");
    assert_eq!(sig["z_label"], "mm", "{sig}");
    assert!(sig["z_title"].as_str().unwrap().contains("relative to 400"), "{sig}");
    let span = sig["z_span"].as_f64().unwrap();
    assert!(span > 1.5 && span < 4.0, "the z axis spans {span} mm for a 1 mm sweep");
    for g in ["Pose x", "Pose y", "Pose z", "Pose roll", "Pose pitch", "Pose yaw", "Leg lengths", "Pressures", "Commands: translation"] {
        assert!(sig["groups"].as_array().unwrap().iter().any(|v| v == g), "no {g} chart: {sig}");
    }
    // The envelope is a filled band: down a column through the 1 mm command at 32 s, every pixel
    // between its max and its min is painted (two lines would leave a gap).
    let holes = s.exec(
        "const u = window.hexbenchCharts.signals.get('Commands: translation'); const i = u.valToIdx(32); const si = 1 + u.series.slice(1).findIndex(x => x.label === 'cmd_z'); \
         const x = Math.round(u.valToPos(u.data[0][i], 'x', true)); const y0 = Math.round(u.valToPos(u.data[si][i], 'y', true)) + 3, y1 = Math.round(u.valToPos(u.data[si + 1][i], 'y', true)) - 3; \
         const d = u.ctx.getImageData(x, y0, 1, y1 - y0).data; let white = 0; for (let k = 0; k < d.length; k += 4) if (d[k] > 245 && d[k + 1] > 245 && d[k + 2] > 245) white++; \
         return {white, px: y1 - y0}",
        json!([]),
    );
    assert!(holes["px"].as_i64().unwrap() > 20 && holes["white"] == 0, "the band has holes: {holes}");
    // Top view: every finding's label inside the picture; the markers explained.
    let top = s.exec(
        "const svg = document.querySelector('#topview svg'); const vb = svg.viewBox.baseVal; \
         return {inside: [...svg.querySelectorAll('.finding-label')].map(t => { const b = t.getBBox(); return b.x >= vb.x && b.y >= vb.y && b.x + b.width <= vb.x + vb.width && b.y + b.height <= vb.y + vb.height; }), \
           legend: [...document.querySelectorAll('#topview-legend li')].map(l => l.textContent)}",
        json!([]),
    );
    assert!(!top["inside"].as_array().unwrap().is_empty() && top["inside"].as_array().unwrap().iter().all(|v| v == true), "{top}");
    let legend = top["legend"].to_string();
    assert!(legend.contains("leg nearest a finding") && legend.contains("other leg") && legend.contains("location of a finding"), "{top}");
    // One kind per finding; no "Known fault" column beside it.
    let kinds: Vec<String> = s.find_all("#findings td.kind").iter().map(|e| s.text(e)).collect();
    assert!(
        !kinds.is_empty() && kinds.iter().all(|k| ["new", "shifted", "vanished"].contains(&k.as_str()) || k.starts_with("known fault: ")),
        "{kinds:?}"
    );
    let heads = s.exec("return [...document.querySelectorAll('#findings th')].map(t => t.textContent)", json!([]));
    assert!(!heads.to_string().contains("Known fault"), "{heads}");
    // At 1400 px: neither the page nor the findings table scrolls sideways.
    s.set_window(1400, 900);
    std::thread::sleep(std::time::Duration::from_millis(500));
    let wide = s.exec(
        "const w = document.querySelector('#findings').parentElement; return [document.documentElement.scrollWidth - document.documentElement.clientWidth, w.scrollWidth - w.clientWidth]",
        json!([]),
    );
    assert_eq!(wide, json!([0, 0]), "sideways scroll at 1400 px (page, findings table)");
    s.screenshot(&out.join("run-1400.png"));
    s.set_window(1280, 800);
}

/// The fault library and the compare page (issue 20): a finding confirmed from the run page is
/// listed with its band; a run compared with itself pairs every finding and finds no difference.
fn check_library_and_compare(s: &Session, base: &str, out: &Path) {
    const FAULT: &str = "loose part 11 Hz (browser)";
    let run_id = s.exec("return window.hexbenchPerf.runId", json!([])).as_i64().unwrap();
    s.exec(&format!("window.prompt = () => '{FAULT}'; return null"), json!([]));
    s.click(&s.find("#findings button.confirm"));
    let kind = s.wait("the finding confirmed", 20, || {
        let t = s.text(&s.find("#findings td.kind"));
        t.contains(FAULT).then_some(t)
    });
    assert!(kind.starts_with("known fault: "), "{kind}");
    s.goto(&format!("{base}/#/signatures"));
    s.wait("the fault library", 20, || s.try_find("#signatures tbody tr"));
    let row = s.text(&s.find("#signatures tbody tr"));
    assert!(row.contains(FAULT) && row.contains(&format!("run #{run_id}")) && row.contains("10.67–11.33"), "{row}");
    assert_eq!(s.find_all("#signatures tbody tr button").len(), 2, "edit and delete");
    s.screenshot(&out.join("signatures.png"));
    // A run against itself: every finding in both, no difference.
    s.goto(&format!("{base}/#/compare?a={run_id}&b={run_id}"));
    s.wait("the comparison", 60, || s.try_find("#compare-verdict"));
    let pairs: Vec<String> = s.find_all("#compare-findings tbody tr").iter().map(|e| s.text(e)).collect();
    assert!(!pairs.is_empty() && pairs.iter().all(|p| p.starts_with("in both")), "{pairs:?}");
    let verdict = s.text(&s.find("#compare-verdict"));
    assert!(verdict.starts_with("pass") && verdict.contains("no finding"), "{verdict}");
    let (_, api) = get(base, &format!("/api/runs/{run_id}/spectra"));
    let charts = s.exec("return window.hexbenchCharts.compare.map(u => [u.series.length, u.axes[1].label])", json!([]));
    assert_eq!(charts.as_array().unwrap().len(), api.as_array().unwrap().len(), "{charts}");
    assert!(charts.as_array().unwrap().iter().all(|c| c[0] == 3 && c[1].as_str().unwrap().starts_with("|H| (")), "{charts}");
    s.screenshot(&out.join("compare.png"));
}

/// Issue 20 point 1: a run judged against a specimen's several baselines shows their band on
/// every magnitude plot (one legend entry, a readout of its two edges); a run against one
/// baseline has none.
fn check_baseline_band(s: &Session, base: &str, out: &Path) {
    let client = reqwest::blocking::Client::new();
    let post = |path: &str, body: Value| -> Value {
        let r = client.post(format!("{base}{path}")).json(&body).send().unwrap();
        assert!(r.status().is_success(), "{path}: {}", r.status());
        r.json().unwrap()
    };
    let wait_run = |id: i64| -> i64 {
        let t = Instant::now();
        loop {
            let (_, j) = get(base, &format!("/api/jobs/{id}"));
            if j["state"] == "succeeded" {
                return j["run_id"].as_i64().unwrap();
            }
            assert!(!["failed", "cancelled"].contains(&j["state"].as_str().unwrap_or("")) && t.elapsed().as_secs() < 300, "{j}");
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
    };
    let sp = post("/api/specimens", json!({"name": "band specimen", "mass_kg": 20.5, "cog_m": [0, 0, 0.03]}));
    let mut rigid = config1();
    rigid["payload"]["loose_parts"] = json!([]);
    let bases: Vec<i64> = [21u64, 22]
        .iter()
        .map(|seed| {
            rigid["seed"] = json!(seed);
            wait_run(post("/api/jobs", json!({"job": rigid, "specimen_id": sp["id"]}))["id"].as_i64().unwrap())
        })
        .collect();
    for b in &bases {
        post(&format!("/api/specimens/{}/baselines", sp["id"]), json!({"run_id": b}));
    }
    let run = wait_run(
        post("/api/jobs", json!({"job": config1(), "specimen_id": sp["id"], "baseline": {"kind": "specimen_baseline"}}))["id"]
            .as_i64()
            .unwrap(),
    );
    s.goto(&format!("{base}/#/runs/{run}"));
    s.wait("the spectra", 60, || s.try_find("#spectra .spectrum .panel.mag"));
    let (_, spectra) = get(base, &format!("/api/runs/{run}/spectra"));
    let n = spectra.as_array().unwrap().len();
    let banded = s.wait("the band on every magnitude plot", 30, || {
        let k = s.find_all(".spectrum .panel.mag.banded").len();
        (k == n).then_some(k)
    });
    assert!(banded >= 6, "{banded}");
    let legend = s.text(&s.find(".spectrum .panel.mag.banded .u-legend"));
    assert!(legend.contains("baselines' band (mean |H| ± k σ)") && !legend.contains("band low"), "{legend}");
    // The band's series hold the API's edges.
    let top = s.exec("return window.hexbenchCharts.spectra[0].series[3].label", json!([]));
    assert_eq!(top, "baselines' band (mean |H| ± k σ)");
    s.screenshot(&out.join("run-baseline-band.png"));
    // Against one baseline: no band.
    s.goto(&format!("{base}/#/runs/{}", bases[0]));
    s.wait("a rigid run's spectra", 60, || s.try_find("#spectra .spectrum .panel.mag"));
    std::thread::sleep(std::time::Duration::from_millis(300));
    assert_eq!(s.find_all(".spectrum .panel.mag.banded").len(), 0);
    // The specimen page: the drift of each run against the baselines, charted and in the
    // history table, as the API gives it.
    s.goto(&format!("{base}/#/specimens/{}", sp["id"]));
    s.wait("the drift chart", 60, || s.try_find("#drift-chart canvas"));
    let title = s.text(&s.find("#drift-chart h3"));
    assert!(title.contains("Drift against the baselines (z") && title.contains(&format!("#{}", bases[0])), "{title}");
    let (_, drift) = get(base, &format!("/api/specimens/{}/drift", sp["id"]));
    let cells: Vec<String> = s.find_all("#history td.drift").iter().map(|e| s.text(e)).collect();
    assert_eq!(cells.len(), 3, "{cells:?}");
    let loose = drift["runs"].as_array().unwrap().iter().find(|r| r["run_id"] == run).unwrap().clone();
    let want = format!("{:.2} / {:.2}", loose["median_abs_db"].as_f64().unwrap(), loose["p95_abs_db"].as_f64().unwrap());
    assert!(cells.contains(&want), "{want} not in {cells:?}");
    s.screenshot(&out.join("specimen-drift.png"));
}

/// A finding measured again by its job's confirmation sweep (issue 18 item 4): the run page's
/// findings table says so, with the confirmation's frequency and sweep, as the run's summary has
/// them.
fn check_confirmation(s: &Session, base: &str) {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("faults/threshold-30g.json")).unwrap();
    let job = serde_json::from_str::<Value>(&text).unwrap()["job"].clone();
    let r = reqwest::blocking::Client::new().post(format!("{base}/api/jobs")).json(&json!({ "job": job })).send().unwrap();
    assert_eq!(r.status(), 201);
    let id = r.json::<Value>().unwrap()["id"].as_i64().unwrap();
    let t = Instant::now();
    let run = loop {
        let (_, j) = get(base, &format!("/api/jobs/{id}"));
        if j["state"] == "succeeded" {
            break j["run_id"].as_i64().unwrap();
        }
        assert!(t.elapsed().as_secs() < 120, "{j}");
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    let (_, summary) = get(base, &format!("/api/runs/{run}"));
    let c = &summary["summary"]["verdict"]["findings"][0]["confirmation"];
    assert_eq!(c["confirmed"], true, "{summary}");
    s.goto(&format!("{base}/#/runs/{run}"));
    s.wait("the findings table", 60, || s.try_find("#findings td.confirmation"));
    let cell = s.text(&s.find("#findings td.confirmation"));
    let want = format!(
        "confirmed at {:.2} Hz (sweep {:.1}–{:.1} Hz",
        c["frequency_hz"].as_f64().unwrap(),
        c["sweep_hz"][0].as_f64().unwrap(),
        c["sweep_hz"][1].as_f64().unwrap()
    );
    assert!(cell.starts_with(&want), "{cell:?}, expected {want:?}");
    assert!(s.try_find("#unconfirmed").is_none(), "nothing unconfirmed");
}

/// A regression while it runs (issue 20): state and progress, cases filling in without a reload,
/// the job's row linking to it.
fn check_regression_pages(s: &Session, base: &str, out: &Path) {
    // The list is open when the regression is submitted: its row appears without a reload.
    s.goto(&format!("{base}/#/regressions"));
    s.wait("the regression page", 20, || s.try_find("#regressions-box"));
    s.exec("window.__noReload = 'regressions'; return null", json!([]));
    let cases = ["rigid-none", "seed001-config2", "freq-09hz", "rigid-light", "seed001-config0", "onset-20s"];
    let r = reqwest::blocking::Client::new().post(format!("{base}/api/regressions")).json(&json!({"cases": cases})).send().unwrap();
    assert_eq!(r.status(), 201);
    let reg: Value = r.json().unwrap();
    let (id, job_id) = (reg["id"].as_i64().unwrap(), reg["job_id"].as_i64().unwrap());
    s.wait("the new regression in the list, live", 30, || s.try_find(&format!("#regressions tr[data-regression=\"{id}\"]")));
    assert_eq!(s.exec("return window.__noReload || null", json!([])), "regressions", "the list was reloaded");
    s.goto(&format!("{base}/#/regressions/{id}"));
    s.wait("the regression's state", 20, || s.try_find("#regression-state progress"));
    s.exec("window.__noReload = 'regression'; return null", json!([]));
    let first = s.text(&s.find("#regression-state"));
    eprintln!("the regression page on opening: {first}");
    assert!(first.contains("of 6 cases done"), "{first}");
    assert!(["queued", "running", "succeeded"].iter().any(|st| first.contains(st)), "no state shown: {first}");
    let t = Instant::now();
    // The case jobs running are named while the regression runs (each case is a job of its own).
    let mut running_seen = None;
    s.wait("every case in the table, live", 400, || {
        if running_seen.is_none() {
            let v = s.exec("const p = document.querySelector('#regression-running'); return p ? p.textContent : null", json!([]));
            running_seen = v.as_str().map(str::to_owned);
        }
        (s.find_all("#cases tbody tr").len() == 6 && s.text(&s.find("#regression-state")).contains("succeeded")).then_some(())
    });
    let running_seen = running_seen.expect("the page never named a running case job");
    assert!(running_seen.starts_with("Running now: ") && cases.iter().any(|c| running_seen.contains(c)), "{running_seen}");
    eprintln!("regression of 6 cases finished on the page after {:.1} s", t.elapsed().as_secs_f64());
    assert_eq!(s.exec("return window.__noReload || null", json!([])), "regression", "the page was reloaded");
    let done = s.text(&s.find("#regression-state"));
    assert!(done.contains("6 of 6 cases done"), "{done}");
    s.screenshot(&out.join("regression.png"));
    // The job list links the regression job to its regression.
    s.goto(&format!("{base}/#/jobs"));
    let href = s.wait("the regression job's link", 20, || {
        let v = s.exec(&format!("const a = document.querySelector('#jobs-table tr[data-job=\"{job_id}\"] a.regression-link'); return a ? a.getAttribute('href') : null"), json!([]));
        v.as_str().map(str::to_owned)
    });
    assert_eq!(href, format!("#/regressions/{id}"));
}

/// A study started from its page (issues 18, 20 and 21): the form submits it, the list shows it
/// live, and its page fills in its rates and the report as its draw jobs finish.
fn check_study_pages(s: &Session, base: &str, out: &Path) {
    s.goto(&format!("{base}/#/studies"));
    let draws = s.wait("the study form", 20, || s.try_find("#f-draws"));
    // Bad input is refused with the reason next to its field.
    s.clear(&draws);
    s.send_keys(&draws, "0");
    s.click(&s.find("#new-study button[type=submit]"));
    s.wait("the refusal next to the draws", 20, || s.try_find("[data-error-for=draws]").filter(|e| s.text(e).contains("1..=")).map(|_| ()));
    s.clear(&draws);
    s.send_keys(&draws, "4");
    let seed = s.find("#f-seed");
    s.clear(&seed);
    s.send_keys(&seed, "2");
    s.click(&s.find("#new-study button[type=submit]"));
    let href = s.wait("the started study's link", 20, || {
        let v = s.exec("const a = document.querySelector('#study-status a'); return a ? a.getAttribute('href') : null", json!([]));
        v.as_str().map(str::to_owned)
    });
    let id: i64 = href.trim_start_matches("#/studies/").parse().unwrap();
    s.wait("the new study in the list, live", 30, || s.try_find(&format!("#studies tr[data-study=\"{id}\"]")));
    s.goto(&format!("{base}/{href}"));
    s.wait("the study's draws, live", 300, || {
        let head = s.text(&s.try_find("#study-state")?);
        (head.contains("4 of 4 draws done") && head.contains("succeeded")).then_some(())
    });
    let table = s.text(&s.find("#study-table"));
    assert!(table.starts_with("study: seed 2, 4 draws"), "{table}");
    let rates = s.text(&s.find("#study-rates"));
    assert!(rates.contains("False-alarm rate") && rates.contains("Detection rate"), "{rates}");
    let (_, st) = get(base, &format!("/api/studies/{id}"));
    assert_eq!(st["draws_done"], 4);
    s.screenshot(&out.join("study.png"));
    // The job list links the study's job to its study.
    let job_id = st["job_id"].as_i64().unwrap();
    s.goto(&format!("{base}/#/jobs"));
    let link = s.wait("the study job's link", 20, || {
        let v = s.exec(&format!("const a = document.querySelector('#jobs-table tr[data-job=\"{job_id}\"] a.study-link'); return a ? a.getAttribute('href') : null"), json!([]));
        v.as_str().map(str::to_owned)
    });
    assert_eq!(link, href);
}

/// Config 1 with a short sweep (for the endpoint checks, not the verdict).
fn short_job(duration_s: f64) -> Value {
    let mut j = config1();
    j["excitation"]["start_hz"] = json!(4.0);
    j["excitation"]["duration_s"] = json!(duration_s);
    j["excitation"]["fade_in_s"] = json!(0.5);
    j["excitation"]["fade_out_s"] = json!(0.5);
    j
}

fn get(base: &str, p: &str) -> (u16, Value) {
    let r = reqwest::blocking::get(format!("{base}{p}")).unwrap();
    let status = r.status().as_u16();
    (status, r.json().unwrap_or(Value::Null))
}

#[test]
fn dashboard_endpoints_answer_and_validate() {
    let server = start_server();
    let base = server.base.clone();
    // The global event stream: open it first, then submit; it reports the job to the end.
    let events = reqwest::blocking::Client::builder().timeout(std::time::Duration::from_secs(120)).build().unwrap();
    let stream = events.get(format!("{base}/api/events")).send().unwrap();
    assert!(stream.headers()["content-type"].to_str().unwrap().starts_with("text/event-stream"));
    // Long enough (a 90 s sweep: several tenths of a second of simulation) that the scheduler's
    // progress events (at most one per 100 ms) are certain to appear, however fast the machine.
    let r = reqwest::blocking::Client::new().post(format!("{base}/api/jobs")).json(&json!({"job": short_job(90.0)})).send().unwrap();
    assert_eq!(r.status(), 201);
    let id = r.json::<Value>().unwrap()["id"].as_i64().unwrap();
    let mut seen = Vec::new();
    let mut name = String::new();
    let mut run_id = None;
    for line in BufReader::new(stream).lines() {
        let line = line.unwrap();
        if let Some(n) = line.strip_prefix("event: ") {
            name = n.to_owned();
        } else if let Some(d) = line.strip_prefix("data: ") {
            let e: Value = serde_json::from_str(d).unwrap();
            seen.push((name.clone(), e["state"].as_str().unwrap_or("").to_owned()));
            if e["job_id"] == id && name == "state" && e["state"] == "succeeded" {
                run_id = e["run_id"].as_i64();
                break;
            }
        }
    }
    assert_eq!(seen[0].0, "resync", "{seen:?}");
    assert!(seen.iter().any(|(n, s)| n == "state" && s == "running"), "{seen:?}");
    assert!(seen.iter().any(|(n, _)| n == "progress"), "{seen:?}");
    let run = run_id.expect("the succeeded event names the run");

    // Static files: the dashboard at /, its files under /web/, nothing else.
    let index = reqwest::blocking::get(format!("{base}/")).unwrap();
    assert!(index.headers()["content-type"].to_str().unwrap().starts_with("text/html"));
    assert!(index.text().unwrap().contains("/web/js/app.js"));
    let uplot = reqwest::blocking::get(format!("{base}/web/vendor/uplot/uPlot.esm.js")).unwrap();
    assert_eq!(uplot.status(), 200);
    for p in ["/web/", "/web/nope.js", "/web/..%2FCargo.toml", "/web/%2e%2e/%2e%2e/Cargo.toml", "/nope"] {
        let (status, body) = get(&base, p);
        assert_eq!((status, body["error"].as_str()), (404, Some("not_found")), "{p}");
    }

    // The envelope: the overview keeps every extreme; a short window is the recorded samples.
    let (_, full) = get(&base, &format!("/api/runs/{run}/signals?channels=z"));
    let z: Vec<f64> = full["channels"][0]["samples"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let (status, env) = get(&base, &format!("/api/runs/{run}/envelope?channels=z&points=100"));
    assert_eq!(status, 200, "{env}");
    let c = &env["channels"][0];
    let max = c["max"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).fold(f64::MIN, f64::max);
    let true_max = z.iter().copied().fold(f64::MIN, f64::max);
    assert!((max - true_max).abs() <= 1e-6 * true_max.abs().max(1e-3), "{max} vs {true_max}");
    assert!(c["max"].as_array().unwrap().len() <= 100 && env["bucket"].as_u64().unwrap() > 1);
    let (_, win) = get(&base, &format!("/api/runs/{run}/envelope?channels=z&t0=2&t1=2.05"));
    assert_eq!(win["bucket"], 1, "{win}");
    let mins = win["channels"][0]["min"].as_array().unwrap();
    assert_eq!(mins.len(), 51);
    for (k, v) in mins.iter().enumerate() {
        assert!((v.as_f64().unwrap() - z[2000 + k]).abs() <= 1e-6 * z[2000 + k].abs().max(1e-6), "sample {k}");
    }
    for (q, field) in [("points=5", "points"), ("t0=3&t1=1", "t1"), ("t0=abc", "t0"), ("bogus=1", "bogus")] {
        let (status, body) = get(&base, &format!("/api/runs/{run}/envelope?{q}"));
        assert_eq!((status, body["field"].as_str()), (400, Some(field)), "{q}: {body}");
    }
    // A channel the run lacks is a resource that is not there.
    let (status, body) = get(&base, &format!("/api/runs/{run}/envelope?channels=nope"));
    assert_eq!((status, body["message"].as_str()), (404, Some("no such channel")), "{body}");

    // The spectrogram of z follows the sweep: 4 to 18 Hz over 90 s.
    let (status, sg) = get(&base, &format!("/api/runs/{run}/spectrogram?channel=z&frame_s=1&max_hz=25"));
    assert_eq!(status, 200, "{sg}");
    let freqs: Vec<f64> = sg["freq_hz"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!(*freqs.last().unwrap() <= 25.0 && *freqs.last().unwrap() > 24.0);
    let times = sg["times_s"].as_array().unwrap();
    let mid = times.len() / 2;
    let t = times[mid].as_f64().unwrap();
    let row: Vec<f64> = sg["magnitude"][mid].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let peak = freqs[(1..row.len()).max_by(|a, b| row[*a].total_cmp(&row[*b])).unwrap()];
    let commanded = 4.0 + (18.0 - 4.0) * t / 90.0;
    assert!((peak - commanded).abs() <= 2.0, "peak {peak} Hz at {t} s, commanded {commanded} Hz");
    for (q, field) in [("", "channel"), ("channel=z&frame_s=0.01", "frame_s"), ("channel=z&max_hz=-1", "max_hz")] {
        let (status, body) = get(&base, &format!("/api/runs/{run}/spectrogram?{q}"));
        assert_eq!((status, body["field"].as_str()), (400, Some(field)), "{q}: {body}");
    }
    assert_eq!(get(&base, &format!("/api/runs/{run}/spectrogram?channel=nope")).0, 404);
    let (status, _) = get(&base, "/api/runs/999/spectrogram?channel=z");
    assert_eq!(status, 404);
}
