//! The regression catalog: case files `{"description", "job", "expect"}` in a directory, run
//! in parallel, each judged against its expectation.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Instant;

use hexbench_analysis::{ConfirmConfig, DetectConfig, Verdict, VerdictKind};
use serde::Serialize;

pub use crate::catalog::{CaseText, list_cases};
use crate::expect::Expectation;
use crate::jobfile::parse_and_validate;
use crate::pipeline::{self, Baseline, InProcess};

/// The outcome of one case.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// File stem of the case.
    pub name: String,
    /// The case's one-line reason to exist.
    pub description: String,
    /// What it expected (`None` when the file could not be read).
    pub expected: Option<Expectation>,
    /// What was found (`None` when the case could not run).
    pub found: Option<Verdict>,
    /// Whether it passed.
    pub pass: bool,
    /// Why it failed (with more than one seed, each prefixed `seed N:`).
    pub reasons: Vec<String>,
    /// The expectation's `known_failing` fields: still wrong (`known:`) or now right.
    pub notes: Vec<String>,
    /// The seeds it ran on.
    pub seeds: Vec<u64>,
    /// The seeds it failed on.
    pub failed_seeds: Vec<u64>,
    /// Wall time, in s.
    pub time_s: f64,
    /// Stopped by a cancellation: not a result.
    #[serde(skip)]
    pub cancelled: bool,
}

/// Catalog-level figures.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Rates {
    /// Cases expecting a loose part that got one, over those cases.
    pub detection_rate: f64,
    /// Cases expecting a pass that got a loose part, over those cases.
    pub false_alarm_rate: f64,
    /// Median relative error of matched finding frequencies, in percent.
    pub median_frequency_error_pct: f64,
}

/// How cases are run: the detector configuration and an optional cancellation flag.
#[derive(Debug, Clone, Copy)]
pub struct RunOptions<'a> {
    /// The detector configuration (the default one, except in tests of a broken detector).
    pub detect: &'a DetectConfig,
    /// The confirmation settings (the default ones, except in tests of a broken
    /// confirmation).
    pub confirm: &'a ConfirmConfig,
    /// When set, running cases stop within one control cycle and come back `cancelled`.
    pub cancel: Option<&'a AtomicBool>,
    /// Each case runs on at least this many seeds ([`case_seeds`]; 1: its own).
    pub seeds: usize,
}

/// Runs one case file.
pub fn run_case(path: &Path) -> CaseResult {
    let name = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    match std::fs::read_to_string(path) {
        Ok(text) => run_case_text(
            &CaseText { name, text },
            RunOptions { detect: &DetectConfig::default(), confirm: &ConfirmConfig::default(), cancel: None, seeds: 1 },
        ),
        Err(e) => CaseResult {
            name,
            description: String::new(),
            expected: None,
            found: None,
            pass: false,
            reasons: vec![format!("{}: {e}", path.display())],
            notes: Vec::new(),
            seeds: Vec::new(),
            failed_seeds: Vec::new(),
            time_s: 0.0,
            cancelled: false,
        },
    }
}

/// The `k`-th seed derived from a case's seed (`k = 0`: the seed itself): SplitMix64 of
/// `seed + k * 0x9E3779B97F4A7C15`, so each case's derived seeds are fixed and differ.
pub fn derived_seed(seed: u64, k: u64) -> u64 {
    const GOLDEN: u64 = 0x9E37_79B9_7F4A_7C15;
    if k == 0 {
        return seed;
    }
    let mut z = seed.wrapping_add(k.wrapping_mul(GOLDEN)).wrapping_add(GOLDEN);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The seeds a case runs on: its `seeds` (or its job's seed), then seeds derived from the
/// job's seed ([`derived_seed`]) until there are at least `at_least`.
pub fn case_seeds(listed: Option<&[u64]>, job_seed: u64, at_least: usize) -> Vec<u64> {
    let mut seeds: Vec<u64> = listed.map_or_else(|| vec![job_seed], <[u64]>::to_vec);
    let mut k = 1;
    while seeds.len() < at_least {
        let s = derived_seed(job_seed, k);
        if !seeds.contains(&s) {
            seeds.push(s);
        }
        k += 1;
    }
    seeds
}

/// Runs one case from its text, on each of its seeds ([`case_seeds`] with `opts.seeds`):
/// it passes only when every seed does. `found` is the first seed's verdict.
pub fn run_case_text(case: &CaseText, opts: RunOptions<'_>) -> CaseResult {
    let t0 = Instant::now();
    let name = case.name.clone();
    let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
    let fail = |description: String, expected, reason: String| CaseResult {
        name: name.clone(),
        description,
        expected,
        found: None,
        pass: false,
        reasons: vec![reason],
        notes: Vec::new(),
        seeds: Vec::new(),
        failed_seeds: Vec::new(),
        time_s: t0.elapsed().as_secs_f64(),
        cancelled: cancelled(),
    };
    let text = &case.text;
    let description = serde_json::from_str::<serde_json::Value>(text)
        .ok()
        .and_then(|v| v.get("description").and_then(|d| d.as_str()).map(str::to_owned))
        .unwrap_or_default();
    let (doc, job) = match parse_and_validate(text) {
        Ok(x) => x,
        Err(e) => return fail(description, None, format!("invalid case: {e}")),
    };
    let expected: Expectation = match doc.expect.clone().map(serde_path_to_error::deserialize::<_, Expectation>) {
        Some(Ok(e)) => match e.invalid_field(&description) {
            None => e,
            Some((field, why)) => return fail(description, None, format!("expect.{field}: {why}")),
        },
        Some(Err(e)) => return fail(description, None, format!("expect.{}: {}", e.path(), e.inner())),
        None => return fail(description, None, "a case file needs an `expect` object".into()),
    };
    if pipeline::is_positioning(&job) && expected.positioning.is_none() {
        return fail(description, Some(expected), "a positioning case needs `expect.positioning`".into());
    }
    let seeds = case_seeds(doc.seeds.as_deref(), doc.job.seed, opts.seeds);
    let (mut first, mut reasons, mut notes, mut failed_seeds) = (None, Vec::new(), Vec::new(), Vec::new());
    for &seed in &seeds {
        let job = if seed == job.spec().seed {
            job.clone()
        } else {
            match (hexbench_sim::JobSpec { seed, ..doc.job.clone() }).validate() {
                Ok(j) => j,
                Err(e) => return fail(description, Some(expected), format!("seed {seed}: {e}")),
            }
        };
        let baseline = match doc.baseline_job(seed) {
            Ok(b) => b,
            Err(e) => {
                return fail(
                    description,
                    Some(expected),
                    if seeds.len() > 1 { format!("seed {seed}: invalid case: {e}") } else { format!("invalid case: {e}") },
                );
            }
        };
        let (found, why, note) = match run_seed(&job, baseline.as_ref(), &expected, opts, &cancelled) {
            Ok(x) => x,
            Err(e) => return fail(description, Some(expected), if seeds.len() > 1 { format!("seed {seed}: {e}") } else { e }),
        };
        let tag = |s: String| if seeds.len() > 1 { format!("seed {seed}: {s}") } else { s };
        match expected.known_failing_seeds.get(&seed.to_string()) {
            // A seed the detector is known to fail: its reasons are notes.
            Some(known) if why.is_empty() => notes.push(format!("now passes: seed {seed} (drop it from known_failing_seeds: {known})")),
            Some(known) => notes.extend(why.into_iter().map(|w| format!("known: seed {seed}: {w} ({known})"))),
            None => {
                if !why.is_empty() {
                    failed_seeds.push(seed);
                }
                reasons.extend(why.into_iter().map(tag));
            }
        }
        notes.extend(note.into_iter().map(tag));
        first.get_or_insert(found);
    }
    CaseResult {
        name,
        description,
        pass: reasons.is_empty(),
        reasons,
        notes,
        seeds,
        failed_seeds,
        expected: Some(expected),
        found: first,
        time_s: t0.elapsed().as_secs_f64(),
        cancelled: false,
    }
}

/// One seed of a case: the verdict, why it fails the expectation, and the known-failing notes.
///
/// `baseline`: the case's own baseline job (its rigid twin with a nuisance), simulated before
/// the run; `None`: the rigid twin, simulated beside it.
fn run_seed(
    job: &hexbench_sim::ValidJob,
    baseline: Option<&hexbench_sim::ValidJob>,
    expected: &Expectation,
    opts: RunOptions<'_>,
    cancelled: &dyn Fn() -> bool,
) -> Result<(Verdict, Vec<String>, Vec<String>), String> {
    let err = |e: pipeline::PipelineError| format!("{:#}", anyhow::Error::from(e));
    let baseline = match baseline {
        None => Baseline::RigidTwin,
        Some(b) => {
            let out = b.run(&mut |_| !cancelled()).map_err(|e| format!("baseline: {e}"))?;
            if !out.completed {
                return Err("cancelled".into());
            }
            Baseline::Recordings(vec![crate::bridge::recording_of(&out)])
        }
    };
    let o = pipeline::run_phased(&InProcess, job, baseline, opts.detect, opts.confirm, &mut |_| !cancelled(), &mut |_| ()).map_err(err)?;
    match (o.analysis, o.positioning, &expected.positioning) {
        (Some(analysis), _, _) => {
            let verdict = analysis.verdict;
            let mut reasons = expected.check(&verdict).err().unwrap_or_default();
            let mut notes = expected.notes(&verdict);
            // A case naming `onset_s` under `known_failing` knows of a false onset: a note.
            let onsets = spurious_onsets(job, &verdict);
            if expected.findings.iter().any(|f| f.known_failing.contains_key("onset_s")) {
                notes.extend(onsets.into_iter().map(|w| format!("known: {w}")));
            } else {
                reasons.extend(onsets);
            }
            Ok((verdict, reasons, notes))
        }
        (None, Some(p), Some(want)) => {
            let reasons = if p.within_tolerance == want.within_tolerance {
                Vec::new()
            } else {
                vec![format!(
                    "within_tolerance = {}, expected {} (steady linear {:.3e} m, angular {:.2} arcsec)",
                    p.within_tolerance, want.within_tolerance, p.steady_linear_error_m, p.steady_angular_error_arcsec
                )]
            };
            Ok((
                Verdict {
                    verdict: VerdictKind::Pass,
                    confidence: 1.0,
                    findings: Vec::new(),
                    unconfirmed: Vec::new(),
                    warnings: Vec::new(),
                },
                reasons,
                Vec::new(),
            ))
        }
        _ => Err("cancelled".into()),
    }
}

/// Issue 3: an onset is a statement that a part was rigid before it. When no part of the job
/// works loose mid-run (none has `onset_s`), every reported onset is false, whether or not the
/// case's `expect` mentions onsets.
fn spurious_onsets(job: &hexbench_sim::ValidJob, verdict: &Verdict) -> Vec<String> {
    if job.spec().payload.loose_parts.iter().any(|p| p.onset_s.is_some()) {
        return Vec::new();
    }
    verdict
        .findings
        .iter()
        .filter_map(|f| f.onset_s.map(|t| format!("onset {t:.1} s reported at {:.3} Hz, but no part works loose mid-run", f.frequency_hz)))
        .collect()
}

/// Runs cases on up to `threads` threads, keeping the order of `paths`.
pub fn run_cases(paths: &[PathBuf], threads: usize) -> Vec<CaseResult> {
    parallel(paths.len(), threads, None, &|i| run_case(&paths[i]), &|_, _| {})
}

/// Runs cases from their texts on up to `threads` threads, keeping their order; `done(i, r)`
/// is called as each case finishes (from the worker thread). With `opts.cancel` set, no new
/// case starts and the running ones stop; the cases not run are left out of the result.
pub fn run_case_texts(
    cases: &[CaseText],
    threads: usize,
    opts: RunOptions<'_>,
    done: &(dyn Fn(usize, &CaseResult) + Sync),
) -> Vec<CaseResult> {
    parallel(cases.len(), threads, opts.cancel, &|i| run_case_text(&cases[i], opts), done)
}

/// Runs `run(i)` for `i` in `0..n` on up to `threads` threads, keeping the order; `done(i, r)`
/// is called as each finishes (from the worker thread). With `cancel` set, no new item starts;
/// the items not run are left out. The runner of `regress` and of `study`.
pub(crate) fn parallel<T: Send>(
    n: usize,
    threads: usize,
    cancel: Option<&AtomicBool>,
    run: &(dyn Fn(usize) -> T + Sync),
    done: &(dyn Fn(usize, &T) + Sync),
) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let out: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..threads.max(1).min(n.max(1)) {
            s.spawn(|| {
                loop {
                    if cancel.is_some_and(|c| c.load(Ordering::Relaxed)) {
                        break;
                    }
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    if i >= n {
                        break;
                    }
                    let r = run(i);
                    done(i, &r);
                    if let Ok(mut o) = out.lock() {
                        o[i] = Some(r);
                    }
                }
            });
        }
    });
    out.into_inner().unwrap_or_default().into_iter().flatten().collect()
}

/// Relative frequency error (a fraction: 0.01 = 1 %) of each expected finding against the
/// nearest reported one; expected findings with nothing reported are left out.
pub fn frequency_errors(expected: &Expectation, found: &Verdict) -> Vec<f64> {
    expected
        .findings
        .iter()
        .map(|ef| found.findings.iter().map(|f| (f.frequency_hz - ef.frequency_hz).abs() / ef.frequency_hz).fold(f64::INFINITY, f64::min))
        .filter(|e| e.is_finite())
        .collect()
}

/// Detection rate, false-alarm rate and median frequency error of a set of results.
pub fn rates(results: &[CaseResult]) -> Rates {
    let (mut loose, mut detected, mut passes, mut alarms) = (0usize, 0usize, 0usize, 0usize);
    let mut errors = Vec::new();
    for r in results {
        let (Some(e), Some(v)) = (&r.expected, &r.found) else { continue };
        match e.verdict {
            VerdictKind::LoosePart => {
                loose += 1;
                detected += usize::from(v.verdict == VerdictKind::LoosePart);
            }
            VerdictKind::Pass => {
                passes += 1;
                alarms += usize::from(v.verdict == VerdictKind::LoosePart);
            }
        }
        errors.extend(frequency_errors(e, v).into_iter().map(|x| x * 100.0));
    }
    errors.sort_by(f64::total_cmp);
    let ratio = |a: usize, b: usize| if b == 0 { f64::NAN } else { a as f64 / b as f64 };
    Rates {
        detection_rate: ratio(detected, loose),
        false_alarm_rate: ratio(alarms, passes),
        median_frequency_error_pct: errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN),
    }
}

fn found_text(v: &Option<Verdict>) -> String {
    match v {
        None => "-".into(),
        Some(v) if v.findings.is_empty() => "pass".into(),
        Some(v) => v.findings.iter().map(|f| format!("{:.2} Hz", f.frequency_hz)).collect::<Vec<_>>().join(", "),
    }
}

fn expected_text(e: &Option<Expectation>) -> String {
    match e {
        None => "-".into(),
        Some(e) if e.findings.is_empty() => "pass".into(),
        Some(e) => e.findings.iter().map(|f| format!("{:.2} Hz", f.frequency_hz)).collect::<Vec<_>>().join(", "),
    }
}

/// The results as a plain-text table, then the rates.
pub fn table(results: &[CaseResult]) -> String {
    let w = name_width(results.iter().map(|r| r.name.as_str()));
    let mut s = table_header(w);
    for r in results {
        s.push_str(&table_line(r, w));
    }
    s.push_str(&table_rates(results));
    s
}

/// The width of the table's case column for these case names.
pub fn name_width<'a>(names: impl IntoIterator<Item = &'a str>) -> usize {
    names.into_iter().map(str::len).max().unwrap_or(4).max(4)
}

/// The table's header line, with a case column `w` wide.
pub fn table_header(w: usize) -> String {
    format!("{:<w$}  {:<22}  {:<28}  {:<4}  {:>5}  {:>7}\n", "case", "expected", "found", "", "seeds", "time")
}

/// One case's line of the table (and a line per reason it failed).
pub fn table_line(r: &CaseResult, w: usize) -> String {
    let seeds = format!("{}/{}", r.seeds.len() - r.failed_seeds.len().min(r.seeds.len()), r.seeds.len());
    let mut s = format!(
        "{:<w$}  {:<22}  {:<28}  {:<4}  {:>5}  {:>6.2}s\n",
        r.name,
        expected_text(&r.expected),
        found_text(&r.found),
        if r.pass { "pass" } else { "FAIL" },
        seeds,
        r.time_s
    );
    for why in &r.reasons {
        s.push_str(&format!("{:<w$}    - {why}\n", ""));
    }
    for note in &r.notes {
        s.push_str(&format!("{:<w$}    ~ {note}\n", ""));
    }
    s
}

/// The table's closing lines: passed and failed, and the rates.
pub fn table_rates(results: &[CaseResult]) -> String {
    let rt = rates(results);
    let failed = results.iter().filter(|r| !r.pass).count();
    // A rate over no cases (e.g. a directory without rigid controls) is "n/a", not NaN.
    let pct = |x: f64, digits: usize| if x.is_nan() { "n/a".to_string() } else { format!("{x:.digits$} %") };
    format!(
        "\n{} passed, {} failed\ndetection rate {}, false-alarm rate {}, median frequency error {}\n",
        results.len() - failed,
        failed,
        pct(rt.detection_rate * 100.0, 1),
        pct(rt.false_alarm_rate * 100.0, 1),
        pct(rt.median_frequency_error_pct, 2)
    )
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The results as JUnit XML.
pub fn junit(results: &[CaseResult]) -> String {
    let failed = results.iter().filter(|r| !r.pass).count();
    let total: f64 = results.iter().map(|r| r.time_s).sum();
    let mut s = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuite name=\"hexbench-regress\" tests=\"{}\" failures=\"{failed}\" time=\"{total:.3}\">\n",
        results.len()
    );
    for r in results {
        s.push_str(&format!("  <testcase classname=\"faults\" name=\"{}\" time=\"{:.3}\"", xml_escape(&r.name), r.time_s));
        if r.pass {
            s.push_str("/>\n");
        } else {
            s.push_str(&format!(">\n    <failure message=\"{}\"/>\n  </testcase>\n", xml_escape(&r.reasons.join("; "))));
        }
    }
    s.push_str("</testsuite>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::Catalog;

    #[test]
    fn a_rate_over_no_cases_prints_as_not_available() {
        let t = table(&[]);
        assert!(t.contains("detection rate n/a, false-alarm rate n/a, median frequency error n/a"), "{t}");
    }

    /// Detectors broken the way a change could break them, with the subset case each must fail
    /// and a part of the reason it must fail with (issue 24: the failure is the one meant).
    fn broken_detectors() -> Vec<(&'static str, DetectConfig, &'static str, &'static str)> {
        let d = DetectConfig::default;
        vec![
            // The 20 g mass threshold entered in grams: every real part is dropped.
            (
                "min_part_mass_kg = 20 (grams for kg)",
                DetectConfig { min_part_mass_kg: 20.0, ..d() },
                "seed001-config1",
                "verdict Pass, expected LoosePart",
            ),
            // The search stops after the first finding: the weaker of two parts (7 Hz; the scan
            // takes the 13 Hz part first) is lost. (Until the onset model fitted its nuisance and
            // dispersion, the 13 Hz finding also got a false onset from the 7 Hz part left in its
            // residual, and failed too.)
            ("max_findings = 1", DetectConfig { max_findings: 1, ..d() }, "two-parts-7-13", "no finding matches 7 Hz"),
            // The acceptance threshold raised 100x (8 -> 800): the weakest findings (a 100 g part
            // at snr ~500) are lost.
            ("min_snr x 100", DetectConfig { min_snr: d().min_snr * 100.0, ..d() }, "mass-0100g", "verdict Pass, expected LoosePart"),
            // The acceptance threshold doubled (8 -> 16): the case that guards the threshold (a
            // 30 g part at snr 10-13 across seeds) is lost.
            ("min_snr x 2", DetectConfig { min_snr: d().min_snr * 2.0, ..d() }, "threshold-30g", "verdict Pass, expected LoosePart"),
            // The pressure channels ignored (pose and legs only): a small part is lost.
            (
                "pressure channels dropped (use_pressure = false)",
                DetectConfig { use_pressure: false, ..d() },
                "threshold-30g",
                "no finding matches 11 Hz",
            ),
            // Resonances the linear model does not fit dropped as mismatch: the rattling part is lost.
            (
                "non-linear misfits dropped",
                DetectConfig { report_nonlinear_misfits: false, ..d() },
                "rattle-gap-1.5mm",
                "no finding matches 11 Hz",
            ),
            // No loss-of-control guard: the lateral sweep's collapse swamps the comparison.
            (
                "control-loss guard off",
                DetectConfig { control_loss: hexbench_analysis::ControlLossConfig { ratio: 0.0, ..d().control_loss }, ..d() },
                "sweep-x-damped-servo",
                "",
            ),
            // No tail rule: a mis-scaled 6 Hz part's tails at 10x noise become two more findings.
            ("tail rule off", DetectConfig { tail_zeta_ratio: 0.0, ..d() }, "noise10x-config3-tails", "unexpected finding"),
            // The tail rule as strict as the scan's threshold: a broad part beside a narrow one is
            // taken for its tails.
            ("tail rule at min_snr", DetectConfig { tail_min_snr: d().min_snr, ..d() }, "two-parts-6-7-damped", "no finding matches 7 Hz"),
        ]
    }

    /// The breakages that make the detector see what is not there.
    fn over_sensitive(what: &str) -> bool {
        // None yet (session 11, measured on one seed): `min_snr` 8 -> 1 with no mass threshold
        // leaves rigid-none passing, and `repeatability_floor_rel = 0` leaves
        // nuisance-rigid-payload-plus2pct passing; the tail, shadow and driven-DOF rules hold.
        let _ = what;
        false
    }

    /// A reason that is a false alarm (a finding where the case expects none).
    fn false_alarm(reason: &str) -> bool {
        reason.contains("verdict LoosePart, expected Pass") || reason.contains("unexpected finding")
    }

    /// Catalog cases by name; a name the catalog lacks is read from `tests/faults-pending`
    /// (`two-parts-6-7-damped`: at the edge on other seeds, but on its own seed the one case
    /// a too-strict tail rule fails).
    fn cases(names: &[&str]) -> Vec<CaseText> {
        let catalog = Catalog::embedded().unwrap();
        let pending = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/faults-pending");
        names
            .iter()
            .map(|n| match catalog.get(n) {
                Some(c) => Catalog::text_of(c),
                None => CaseText {
                    name: (*n).to_owned(),
                    text: std::fs::read_to_string(pending.join(format!("{n}.json"))).unwrap_or_else(|e| panic!("no case {n}: {e}")),
                },
            })
            .collect()
    }

    fn run(cases: &[CaseText], detect: &DetectConfig) -> Vec<CaseResult> {
        run_case_texts(cases, 2, RunOptions { detect, confirm: &ConfirmConfig::default(), cancel: None, seeds: 1 }, &|_, _| {})
    }

    /// The cases with `confirm: off` in their jobs: a detector's rules, each on its own (a
    /// confirmation measurement is a second layer, and would hide a broken rule's extra
    /// finding).
    fn unconfirmed(cases: Vec<CaseText>) -> Vec<CaseText> {
        cases
            .into_iter()
            .map(|c| {
                let mut v: serde_json::Value = serde_json::from_str(&c.text).unwrap();
                v["job"]["confirm"] = serde_json::json!("off");
                CaseText { name: c.name, text: v.to_string() }
            })
            .collect()
    }

    /// Issue 8 acceptance: a deliberately broken detector fails the catalog. A few cases go
    /// through the same runner as `hexbench regress` and the service: with the default
    /// detector they pass; each broken one fails the case it is meant to fail.
    #[test]
    fn issue8_broken_detector_fails_the_catalog() {
        let names = [
            "seed001-config1",
            "two-parts-7-13",
            "mass-0100g",
            "threshold-30g",
            "rattle-gap-1.5mm",
            "sweep-x-damped-servo",
            "rigid-sweep-x-damped-servo",
            "noise10x-config3-tails",
            "two-parts-6-7-damped",
        ];
        let good = run(&cases(&names), &DetectConfig::default());
        assert!(good.iter().all(|r| r.pass), "{}", table(&good));
        for (what, detect, must_fail, why) in broken_detectors() {
            assert!(names.contains(&must_fail), "{must_fail} is not in the subset");
            let bad = run(&unconfirmed(cases(&[must_fail])), &detect);
            assert!(bad.iter().all(|r| !r.pass), "{what} should fail {must_fail}:\n{}", table(&bad));
            let reasons = bad[0].reasons.join("; ");
            assert!(reasons.contains(why), "{what} should fail {must_fail} with {why:?}, not: {reasons}");
            if over_sensitive(what) {
                assert!(bad[0].reasons.iter().all(|w| false_alarm(w)), "{what}: {must_fail} fails for other than false alarms: {reasons}");
            }
        }
        // A confirmation that never confirms (its threshold 1e9) loses the weak part it
        // measures; one that measures nothing (a cap of 0) keeps the broad extra finding a
        // broken tail rule lets through, which the default confirmation measures and removes.
        let never = ConfirmConfig { min_snr: 1e9, ..ConfirmConfig::default() };
        let o = RunOptions { detect: &DetectConfig::default(), confirm: &never, cancel: None, seeds: 1 };
        let bad = run_case_texts(&cases(&["threshold-30g"]), 2, o, &|_, _| {});
        assert!(!bad[0].pass && bad[0].reasons.join("; ").contains("verdict Pass, expected LoosePart"), "{}", table(&bad));
        let no_tails = DetectConfig { tail_zeta_ratio: 0.0, ..DetectConfig::default() };
        let tails = cases(&["noise10x-config3-tails"]);
        let layered = run(&tails, &no_tails);
        assert!(layered[0].pass, "the default confirmation removes the tail rule's extra finding:\n{}", table(&layered));
        let none = ConfirmConfig { max_confirmations: 0, ..ConfirmConfig::default() };
        let o = RunOptions { detect: &no_tails, confirm: &none, cancel: None, seeds: 1 };
        let bad = run_case_texts(&tails, 2, o, &|_, _| {});
        assert!(!bad[0].pass && bad[0].reasons.join("; ").contains("unexpected finding"), "{}", table(&bad));
    }

    /// The manual full-catalog check (`cargo test -p hexbench-server --release full_catalog
    /// -- --ignored --nocapture`): the whole catalog with each broken detector (the table of
    /// issue 8 in the README).
    #[test]
    #[ignore = "the whole catalog, once per broken detector: minutes"]
    fn broken_detector_full_catalog() {
        let catalog = Catalog::embedded().unwrap();
        let cases: Vec<CaseText> = catalog.cases.iter().map(Catalog::text_of).collect();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        let readme = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md")).unwrap();
        let quoted = readme_broken_table(&readme);
        let mut measured = Vec::new();
        let mut wrong = Vec::new();
        for (what, detect, must_fail, _) in broken_detectors() {
            let results = run_case_texts(
                &cases,
                threads,
                RunOptions { detect: &detect, confirm: &ConfirmConfig::default(), cancel: None, seeds: 1 },
                &|_, _| {},
            );
            let failed: Vec<&str> = results.iter().filter(|r| !r.pass).map(|r| r.name.as_str()).collect();
            println!("== broken detector: {what}: {} of {} cases fail: {failed:?}\n{}", failed.len(), results.len(), table(&results));
            // A breakage whose guard is a pending case (tests/faults-pending) may pass the
            // whole catalog: the subset test runs that case; here its row says so.
            if catalog.get(must_fail).is_some() {
                assert!(failed.contains(&must_fail), "{what}");
            }
            // The rigid and nuisance controls (cases expecting a pass) that fail, and for
            // an over-sensitive breakage each of them for a false alarm.
            let controls: Vec<&CaseResult> =
                results.iter().filter(|r| !r.pass && r.expected.as_ref().is_some_and(|e| e.verdict == VerdictKind::Pass)).collect();
            if over_sensitive(what) {
                assert!(!controls.is_empty(), "{what}: no rigid control fails");
                for r in &controls {
                    assert!(
                        r.reasons.iter().any(|w| false_alarm(w)),
                        "{what}: {} fails, but not for a false alarm: {:?}",
                        r.name,
                        r.reasons
                    );
                }
            }
            measured.push(format!("| {what} | {} | {} |", failed.len(), controls.len()));
            if quoted.get(what) != Some(&Some((failed.len(), controls.len()))) {
                wrong.push(format!("{what}: README says {:?}, measured ({}, {})", quoted.get(what), failed.len(), controls.len()));
            }
        }
        assert_eq!(quoted.len(), broken_detectors().len(), "README's table lists other breakages than the test:\n{}", measured.join("\n"));
        assert!(
            wrong.is_empty(),
            "README's broken-detector table is not what the catalog gives ({} cases):\n{}\nmeasured:\n{}",
            cases.len(),
            wrong.join("\n"),
            measured.join("\n")
        );
    }

    /// README's whole-catalog broken-detector table: breakage -> (cases failed, rigid and
    /// nuisance controls among them). Its rows follow the line `<!-- broken-detector table -->`.
    /// A row whose counts do not read as numbers (`not measured`) reads as `None`.
    fn readme_broken_table(readme: &str) -> std::collections::BTreeMap<String, Option<(usize, usize)>> {
        let start = readme.find("<!-- broken-detector table -->").expect("README has the broken-detector table marker");
        readme[start..]
            .lines()
            .skip(1)
            .skip_while(|l| !l.starts_with('|'))
            .take_while(|l| l.starts_with('|'))
            .skip(2)
            .map(|l| {
                let cells: Vec<&str> = l.trim_matches('|').split('|').map(|c| c.trim().trim_matches('`')).collect();
                let n = |i: usize| cells.get(i).and_then(|c| c.parse::<usize>().ok());
                (cells[0].to_owned(), n(1).zip(n(2)))
            })
            .collect()
    }

    #[test]
    fn readme_broken_table_reads_its_rows() {
        let t = readme_broken_table(
            "x\n<!-- broken-detector table -->\n\n| breakage | failed | controls |\n|---|---|---|\n| `a = 1` | 35 | 0 |\n| b | 2 | 1 |\n| c | not measured | not measured |\n\n| other | 1 | 1 |",
        );
        assert_eq!(t.len(), 3);
        assert_eq!(t["a = 1"], Some((35, 0)));
        assert_eq!(t["b"], Some((2, 1)));
        assert_eq!(t["c"], None);
        // The README's own table lists every breakage of the test.
        let readme = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../README.md")).unwrap();
        let quoted = readme_broken_table(&readme);
        let names: std::collections::BTreeSet<&str> = broken_detectors().iter().map(|b| b.0).collect();
        assert_eq!(quoted.keys().map(String::as_str).collect::<std::collections::BTreeSet<_>>(), names);
    }

    /// Issue 24: every catalog case checks every output its physics determines, or says why
    /// not: each finding gives or leaves `unchecked` (with a reason) each of
    /// [`crate::expect::OUTPUTS`]; the verdict's named warnings are given; each loose part of
    /// the job has its expected finding; and every expectation is valid (tolerances within
    /// their bounds or explained).
    #[test]
    fn catalog_checks_every_output() {
        use crate::expect::OUTPUTS;
        let catalog = Catalog::embedded().unwrap();
        assert!(catalog.cases.len() >= 40);
        let mut gaps = Vec::new();
        for c in &catalog.cases {
            let e: Expectation = serde_json::from_value(c.expect.clone()).unwrap_or_else(|err| panic!("{}: {err}", c.name));
            if let Some((field, why)) = e.invalid_field(&c.why) {
                gaps.push(format!("{}: expect.{field}: {why}", c.name));
            }
            if e.positioning.is_some() {
                continue;
            }
            if e.warnings.is_none() {
                gaps.push(format!("{}: expect.warnings not given", c.name));
            }
            let loose = c.job["payload"]["loose_parts"]
                .as_array()
                .map_or(0, |p| p.iter().filter(|q| !q["rigid"].as_bool().unwrap_or(false)).count());
            let want = if e.verdict == VerdictKind::LoosePart { loose } else { 0 };
            if e.findings.len() != want {
                gaps.push(format!("{}: {} expected findings for {want} loose parts", c.name, e.findings.len()));
            }
            for (i, f) in e.findings.iter().enumerate() {
                let doc = serde_json::to_value(f).unwrap();
                let skipped = |k: &str| {
                    f.unchecked.contains_key(k)
                        || (["region", "offset_m", "azimuth_deg"].contains(&k) && f.unchecked.contains_key("location"))
                };
                for k in OUTPUTS {
                    if doc.get(k).is_none() && !skipped(k) {
                        gaps.push(format!("{}: findings[{i}].{k} neither checked nor unchecked with a reason", c.name));
                    }
                }
            }
        }
        assert!(gaps.is_empty(), "{}", gaps.join("\n"));
    }

    /// `--seeds N`: the case's own seed first, then fixed derived seeds, all different.
    #[test]
    fn seeds_are_derived_deterministically() {
        assert_eq!(case_seeds(None, 1013, 1), vec![1013]);
        let three = case_seeds(None, 1013, 3);
        assert_eq!(three.len(), 3);
        assert_eq!(three[0], 1013);
        assert_eq!(three, case_seeds(None, 1013, 3));
        assert_ne!(three[1], three[2]);
        assert_ne!(case_seeds(None, 1014, 2)[1], three[1]);
        assert_eq!(case_seeds(Some(&[5, 6]), 1013, 1), vec![5, 6]);
        assert_eq!(case_seeds(Some(&[5, 6]), 1013, 3), vec![5, 6, derived_seed(1013, 1)]);
        // SplitMix64's first output for state 0 (its reference value): the derivation is SplitMix64.
        assert_eq!(derived_seed(0u64.wrapping_sub(0x9E37_79B9_7F4A_7C15), 1), 0xE220_A839_7B1D_CDAF);
    }

    /// A case passes only on all its seeds; each failing seed is named.
    #[test]
    fn a_case_fails_when_one_seed_fails() {
        let mut case = cases(&["seed001-config1"]).remove(0);
        let mut doc: serde_json::Value = serde_json::from_str(&case.text).unwrap();
        let own = doc["job"]["seed"].as_u64().unwrap();
        // Seed 0 of config 2 and config 1's own seed: config 1's expectation fails nowhere,
        // so make one seed fail by expecting a mass only one run can meet.
        doc["seeds"] = serde_json::json!([own, own + 1]);
        case.text = doc.to_string();
        let good = run(&[case.clone()], &DetectConfig::default());
        assert!(good[0].pass, "{}", table(&good));
        assert_eq!(good[0].seeds, vec![own, own + 1]);
        let m = good[0].found.as_ref().unwrap().findings[0].mass_kg.unwrap();
        doc["expect"]["findings"][0]["mass_kg"] = serde_json::json!(m);
        doc["expect"]["findings"][0]["mass_tolerance_rel"] = serde_json::json!(1e-9);
        case.text = doc.to_string();
        let bad = run(&[case], &DetectConfig::default());
        assert!(!bad[0].pass);
        assert_eq!(bad[0].failed_seeds, vec![own + 1]);
        assert!(bad[0].reasons.iter().all(|r| r.starts_with(&format!("seed {}: ", own + 1))), "{:?}", bad[0].reasons);
        assert!(table(&bad).contains("FAIL    1/2"), "{}", table(&bad));
        // The failing seed marked known: the case passes, and its failure is a note.
        doc["expect"]["known_failing_seeds"] = serde_json::json!({ (own + 1).to_string(): "a test" });
        let known = run(&[CaseText { name: "known".into(), text: doc.to_string() }], &DetectConfig::default());
        assert!(known[0].pass, "{}", table(&known));
        assert!(known[0].notes.iter().any(|n| n.starts_with(&format!("known: seed {}: ", own + 1))), "{:?}", known[0].notes);
        assert!(table(&known).contains("~ known: seed"), "{}", table(&known));
    }

    /// Issue 3: an onset reported on a part loose from the start is a false statement.
    #[test]
    fn issue3_an_onset_without_a_part_working_loose_fails() {
        use hexbench_analysis::Finding;
        let finding = |onset_s| Finding { onset_s, ..crate::expect::tests::finding() };
        let verdict = |onset_s| Verdict {
            verdict: VerdictKind::LoosePart,
            confidence: 1.0,
            findings: vec![finding(onset_s)],
            unconfirmed: vec![],
            warnings: vec![],
        };
        let c = cases(&["seed001-config1", "onset-45s"]);
        let (_, from_start) = parse_and_validate(&c[0].text).unwrap();
        let (_, mid_run) = parse_and_validate(&c[1].text).unwrap();
        assert_eq!(spurious_onsets(&from_start, &verdict(Some(30.0))).len(), 1);
        assert!(spurious_onsets(&from_start, &verdict(None)).is_empty());
        assert!(spurious_onsets(&mid_run, &verdict(Some(45.0))).is_empty());
    }

    /// An expectation out of range fails its case before anything runs, naming the field.
    #[test]
    fn an_invalid_expectation_names_its_field() {
        let mut case = cases(&["seed001-config1"]).remove(0);
        let mut doc: serde_json::Value = serde_json::from_str(&case.text).unwrap();
        doc["expect"]["findings"][0]["mass_kg"] = serde_json::json!(-0.5);
        case.text = doc.to_string();
        let r = run(&[case], &DetectConfig::default());
        assert!(!r[0].pass && r[0].found.is_none(), "{:?}", r[0]);
        assert_eq!(r[0].reasons, vec!["expect.findings[0].mass_kg: must be positive, got -0.5".to_string()]);
    }

    #[test]
    fn a_cancelled_run_starts_no_case() {
        let cases = cases(&["seed001-config0", "seed001-config1"]);
        let stop = AtomicBool::new(true);
        let r = run_case_texts(
            &cases,
            2,
            RunOptions { detect: &DetectConfig::default(), confirm: &ConfirmConfig::default(), cancel: Some(&stop), seeds: 1 },
            &|_, _| {},
        );
        assert!(r.is_empty());
    }
}
