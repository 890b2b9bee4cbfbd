//! Issue 19 point 1: the OpenAPI document states every range the server enforces on a job.
//!
//! The test walks the job spec's schema in the served document (`/api/openapi.json`) along
//! complete jobs (every field written out, bench parameters included), and for each numeric
//! field puts values on both sides of each declared bound through the submit path's parsing
//! and validation (`job_from_value` + `JobSpec::validate`, whose errors the handler turns into
//! 400/422 naming the field):
//! - a value just outside a declared bound is refused, naming that field;
//! - a value at (or, for an exclusive bound, just inside) a declared bound is not refused
//!   for that field (it may still leave the bench's limits, which name `excitation`);
//! - a field with no declared lower (upper) bound takes -1e6 and -1 (1e6) without a refusal
//!   naming it: otherwise the server enforces a range the document does not state.
//!
//! A bound that depends on another field (below the Nyquist frequency, fades within the
//! duration) cannot be a JSON Schema bound; the fields whose description states such a rule
//! are listed in `CROSS_FIELD` with the rule, and only their undeclared-range probe is skipped.

use serde_json::{Value, json};

use crate::jobfile::{JobFileError, job_from_value};
use hexbench_sim::SimError;

/// Fields whose range depends on another field, with the words of their description that
/// state it (checked: the description must contain them).
const CROSS_FIELD: [(&str, &str); 10] = [
    ("excitation.start_hz", "Nyquist"),
    ("excitation.end_hz", "Nyquist"),
    ("excitation.freq_hz", "Nyquist"),
    ("excitation.fade_in_s", "fit in the duration"),
    ("excitation.fade_out_s", "fit in the duration"),
    ("excitation.duration_s", "1.2 million samples"),
    ("payload.loose_parts.0.freq_hz.", "sample_rate_hz / 8"),
    ("payload.loose_parts.0.onset_s", "within the run"),
    ("payload.inertia_kg_m2.", "triangle inequality"),
    ("loose_parts.0.inertia_kg_m2.", "triangle inequality"),
];

/// A complete job: `spec` parsed, validated and written back (every default filled in).
fn complete(spec: Value) -> Value {
    let job = job_from_value(spec, "").unwrap().validate().unwrap();
    serde_json::to_value(job.spec()).unwrap()
}

/// Short jobs (2-4 s) covering each schema branch: the pneumatic and electric benches, a
/// sweep, a dwell and a move, a loose part with every optional field.
fn jobs() -> Vec<Value> {
    let part = json!({"name": "B", "mass_kg": 0.5, "position_m": [0.05, 0.0, 0.07], "inertia_kg_m2": [0.001, 0.001, 0.001],
        "freq_hz": {"x": 60.0, "y": 60.0, "z": 11.0, "roll": 60.0, "pitch": 60.0, "yaw": 60.0},
        "damping_ratio": 0.02, "onset_s": 1.0, "gap_m": 0.001});
    let payload = json!({"mass_kg": 20.0, "cog_m": [0.0, 0.0, 0.03], "inertia_kg_m2": [0.15, 0.15, 0.3], "loose_parts": [part]});
    let sweep = json!({"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 1.0, "end_hz": 10.0, "duration_s": 4.0,
        "amplitude": {"displacement": 0.001}, "fade_in_s": 0.5, "fade_out_s": 0.5, "pivot_m": [0.0, 0.0, 0.0]});
    let dwell = json!({"type": "dwell", "dofs": {"z": 1.0, "pitch": 0.5}, "freq_hz": 5.0, "duration_s": 2.0,
        "amplitude": {"acceleration": 0.5, "max_displacement": 0.001}, "fade_in_s": 0.5, "fade_out_s": 0.5});
    let moves = json!({"type": "move", "target": {"z": 0.001}, "move_s": 1.0, "hold_s": 1.0});
    let base = |bench: Value, excitation: &Value| {
        complete(json!({"bench": bench, "payload": payload, "excitation": excitation, "sample_rate_hz": 1000.0,
            "noise": {"scale": 1.0}, "seed": 7}))
    };
    let electric_sweep = json!({"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 8.0, "end_hz": 10.0,
        "duration_s": 2.0, "amplitude": {"displacement": 3.5e-6}, "fade_in_s": 0.5, "fade_out_s": 0.5});
    vec![
        base(json!({"model": "pneumatic"}), &sweep),
        base(json!({"model": "pneumatic"}), &dwell),
        base(json!({"model": "pneumatic"}), &moves),
        base(json!({"model": "electric"}), &electric_sweep),
    ]
}

/// The schema at `s`, `$ref`s followed.
fn deref<'a>(doc: &'a Value, s: &'a Value) -> &'a Value {
    match s.get("$ref").and_then(Value::as_str) {
        Some(r) => deref(doc, doc.pointer(r.trim_start_matches('#')).unwrap_or_else(|| panic!("dangling {r}"))),
        None => s,
    }
}

/// The branch of a `oneOf` with a discriminator that `v` takes; `s` itself otherwise. A
/// `["array", "null"]` schema is its array form.
fn branch<'a>(doc: &'a Value, s: &'a Value, v: &Value) -> &'a Value {
    let s = deref(doc, s);
    if let (Some(one_of), Some(prop)) = (s.get("oneOf").and_then(Value::as_array), s.pointer("/discriminator/propertyName")) {
        let tag = v.get(prop.as_str().unwrap_or_default()).cloned().unwrap_or(Value::Null);
        return one_of
            .iter()
            .map(|b| deref(doc, b))
            .find(|b| {
                b.pointer(&format!("/properties/{}/enum", prop.as_str().unwrap_or_default()))
                    .and_then(Value::as_array)
                    .is_some_and(|e| e.contains(&tag))
            })
            .unwrap_or_else(|| panic!("no oneOf branch for {tag}"));
    }
    s
}

/// A numeric field of a job: its path (`a.b.0.c`), its schema and its value.
struct Leaf {
    path: Vec<String>,
    schema: Value,
}

fn leaves(doc: &Value, s: &Value, v: &Value, path: &mut Vec<String>, out: &mut Vec<Leaf>) {
    let s = branch(doc, s, v);
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let sub = s.pointer(&format!("/properties/{k}")).unwrap_or_else(|| panic!("{}.{k}: not in the document", path.join(".")));
                path.push(k.clone());
                leaves(doc, sub, x, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            let items = s.get("items").unwrap_or_else(|| panic!("{}: an array without items", path.join(".")));
            for (i, x) in a.iter().enumerate() {
                // An element with a schema of its own (`prefixItems`) is checked against it.
                let item = s.pointer(&format!("/prefixItems/{i}")).unwrap_or(items);
                path.push(i.to_string());
                leaves(doc, item, x, path, out);
                path.pop();
            }
        }
        Value::Number(_) => out.push(Leaf { path: path.clone(), schema: s.clone() }),
        _ => {}
    }
}

/// Sets the field at `path` of `job` to `x`.
fn with(job: &Value, path: &[String], x: Value) -> Value {
    let mut j = job.clone();
    let ptr = format!("/{}", path.join("/"));
    *j.pointer_mut(&ptr).unwrap() = x;
    j
}

/// The field the submit path refuses `job` for (`None`: accepted), with the message.
fn refusal(job: Value) -> Option<(String, String)> {
    let e = match job_from_value(job, "") {
        Err(e) => e,
        Ok(spec) => match spec.validate() {
            Ok(_) => return None,
            Err(e) => JobFileError::Invalid(e),
        },
    };
    let field = match &e {
        JobFileError::Field { field, .. } => field.clone(),
        JobFileError::Invalid(SimError::Invalid { field, .. }) => field.clone(),
        JobFileError::Invalid(SimError::LimitViolation { .. }) => "excitation".into(),
        _ => "(job)".into(),
    };
    // `a.b[0].c` and `a.b.0.c` alike.
    Some((field.replace('[', ".").replace(']', ""), e.to_string()))
}

/// Whether a refusal of `field` names `path`: the field itself, a part of it, or the array
/// holding it (`payload.cog_m` for `payload.cog_m.0`: the server checks arrays whole).
fn names(field: &str, path: &str) -> bool {
    let parent_array = path.rsplit_once('.').is_some_and(|(head, i)| head == field && i.parse::<usize>().is_ok());
    field == path || field.starts_with(&format!("{path}.")) || parent_array
}

/// Not walked: `version` is an enum of one value.
const NOT_WALKED: [&str; 1] = ["version"];

fn num(x: f64, integer: bool) -> Value {
    if integer { json!(x as i64) } else { json!(x) }
}

#[test]
fn every_enforced_job_range_is_in_the_openapi_document() {
    let doc = super::openapi::document();
    let root = json!({"$ref": "#/components/schemas/JobSpec"});
    let (mut problems, mut probed) = (Vec::new(), 0usize);
    for (k, (field, words)) in CROSS_FIELD.iter().enumerate() {
        assert!(!field.is_empty() && !words.is_empty(), "CROSS_FIELD[{k}]");
    }
    for job in jobs() {
        assert_eq!(refusal(job.clone()), None, "the base job is valid");
        let mut out = Vec::new();
        leaves(&doc, &root, &job, &mut Vec::new(), &mut out);
        for leaf in out {
            let path = leaf.path.join(".");
            if NOT_WALKED.iter().any(|p| path.starts_with(p)) {
                continue;
            }
            let s = &leaf.schema;
            let integer = s["type"] == "integer" || s["type"].as_array().is_some_and(|t| t.contains(&json!("integer")));
            let bound = |k: &str| s.get(k).and_then(Value::as_f64);
            let step = |b: f64| if integer { 1.0 } else { (b.abs() * 1e-6).max(1e-9) };
            let cross = CROSS_FIELD.iter().find(|(f, _)| path.contains(f.trim_end_matches('.')) && (f.ends_with('.') || path.ends_with(f)));
            if let Some((f, words)) = cross {
                // An array's items carry no description: the array's schema (`Inertia`) does.
                let inertia =
                    doc.pointer("/components/schemas/Inertia/description").and_then(Value::as_str).filter(|_| f.contains("inertia_kg_m2"));
                let d = s["description"].as_str().filter(|d| !d.is_empty()).or(inertia).unwrap_or_default();
                if !d.contains(words) {
                    problems.push(format!(
                        "{path}: its range depends on another field ({f}), but its description does not say {words:?}: {d:?}"
                    ));
                }
            }
            // A bench parameter whose range also follows a rule with other parameters says so
            // (the rule probed from the bench, `openapi::CROSS_RULE`).
            let bench_rule = s["description"].as_str().is_some_and(|d| d.contains(super::openapi::CROSS_RULE));
            let cross = if bench_rule { Some(&("bench.params.", super::openapi::CROSS_RULE)) } else { cross };
            let cross_rule = cross.is_some();
            let mut probe = |x: f64, must_refuse: bool, what: &str| {
                if integer && x.abs() > 9.0e18 {
                    return; // beyond what a JSON integer of the spec holds
                }
                probed += 1;
                let r = refusal(with(&job, &leaf.path, num(x, integer)));
                match (must_refuse, r) {
                    (true, Some((f, _))) if names(&f, &path) => {}
                    (true, got) => problems.push(format!("{path} = {x} ({what}) is not refused naming {path}: {got:?}")),
                    // A bound that depends on another field may refuse a value inside the
                    // declared range (10 kHz is below `maximum` but above the Nyquist frequency).
                    (false, Some((f, m))) if names(&f, &path) && !cross_rule => {
                        problems.push(format!("{path} = {x} ({what}) is refused: {m}"));
                    }
                    (false, _) => {}
                }
            };
            match (bound("minimum"), bound("exclusiveMinimum")) {
                (Some(lo), _) => {
                    probe(lo - step(lo), true, "below the declared minimum");
                    probe(lo, false, "the declared minimum");
                }
                (None, Some(lo)) => {
                    probe(lo, true, "at the declared exclusive minimum");
                    probe(lo + step(lo), false, "just above the declared exclusive minimum");
                }
                (None, None) if cross.is_none() => {
                    probe(-1.0, false, "no minimum declared");
                    probe(-1e6, false, "no minimum declared");
                }
                _ => {}
            }
            match (bound("maximum"), bound("exclusiveMaximum")) {
                (Some(hi), _) => {
                    probe(hi + step(hi), true, "above the declared maximum");
                    probe(hi, false, "the declared maximum");
                }
                (None, Some(hi)) => {
                    probe(hi, true, "at the declared exclusive maximum");
                    probe(hi - step(hi), false, "just below the declared exclusive maximum");
                }
                (None, None) if cross.is_none() => probe(1e6, false, "no maximum declared"),
                _ => {}
            }
        }
    }
    assert!(probed > 100, "only {probed} probes");
    problems.sort();
    problems.dedup();
    assert!(problems.is_empty(), "{} of {probed} probes disagree with the document:\n{}", problems.len(), problems.join("\n"));
}
