//! The OpenAPI document served at `/api/openapi.json`: utoipa's derive from the handlers'
//! annotations ([`super::meta::ApiDoc`]), completed here with what the annotations do not say
//! on their own, so that the document is the contract a client generator, a validator and a
//! fuzzer (schemathesis) read:
//!
//! - unique `operationId`s (`{tag}_{handler}`), and a description on every response;
//! - the error responses every operation can give (400 for a bad query or body, 401 for a
//!   write without the token, 404 for a missing resource, 413/415 for a body too large or
//!   not `application/json`), each with the [`super::ErrorBody`] schema;
//! - the media types: `text/event-stream` for the SSE endpoints, `text/csv` and `text/plain`
//!   for the exports, the OpenMetrics text of `/metrics`;
//! - the ranges the server enforces on query parameters and request bodies;
//! - the job spec, fully typed ([`job_spec_schemas`]).
//!
//! Why here and not in `sim`: the job spec's types live in the pure `sim` library, which has no
//! HTTP or OpenAPI dependency and should not get one. Their schema is written here, in the
//! one crate that serves HTTP, from the same constants `sim` validates with (`MAX_SAMPLES`,
//! `MAX_LOOSE_PARTS`, the payload limits), and the bench parameters' schema is generated from
//! the benches' own defaults (every field, its type and default); a test checks that every
//! field the spec serialises is in the schema and that the catalog's jobs satisfy it.

use serde_json::{Map, Value, json};
use utoipa::OpenApi;

use hexbench_sim::electric::ElectricParams;
use hexbench_sim::pneumatic::PneumaticParams;

const ERROR_REF: &str = "#/components/schemas/ErrorBody";

/// The complete document.
pub fn document() -> Value {
    let mut doc = serde_json::to_value(super::meta::ApiDoc::openapi()).unwrap_or(Value::Null);
    let schemas = doc.pointer_mut("/components/schemas").and_then(Value::as_object_mut).map(std::mem::take).unwrap_or_default();
    let mut schemas = schemas;
    schemas.extend(job_spec_schemas());
    patch_schemas(&mut schemas);
    if let Some(c) = doc.pointer_mut("/components").and_then(Value::as_object_mut) {
        c.insert("schemas".into(), Value::Object(schemas));
    }
    add_metrics(&mut doc);
    drop_unbounded(&mut doc);
    if let Some(paths) = doc.get_mut("paths").and_then(Value::as_object_mut) {
        for (path, item) in paths.iter_mut() {
            let Some(item) = item.as_object_mut() else { continue };
            for (method, op) in item.iter_mut() {
                if let Some(op) = op.as_object_mut() {
                    complete_operation(path, method, op);
                }
            }
        }
    }
    doc
}

/// `minimum: -1e300` / `maximum: 1e300` stand for "any finite number" where the schemas are
/// written; the server takes every finite value there, so the bound is left out.
fn drop_unbounded(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for k in ["minimum", "maximum"] {
                if m.get(k).and_then(Value::as_f64).is_some_and(|b| b.abs() >= 1e300) {
                    m.remove(k);
                }
            }
            m.values_mut().for_each(drop_unbounded);
        }
        Value::Array(a) => a.iter_mut().for_each(drop_unbounded),
        _ => {}
    }
}

fn error_response(description: &str) -> Value {
    json!({"description": description, "content": {"application/json": {"schema": {"$ref": ERROR_REF}}}})
}

fn status_description(status: &str) -> &'static str {
    match status {
        "200" => "OK",
        "201" => "Created",
        "202" => "Accepted: the job stops within one control cycle",
        "204" => "Done: no content",
        "400" => "Bad request: malformed JSON, a field or query parameter of the wrong shape, or an unknown one (`field` names it)",
        "401" => "Unauthorised: the server has a token and this write lacks `Authorization: Bearer <token>`",
        "404" => "No such resource",
        "409" => "Conflict: the resource is in a state that does not allow this",
        "413" => "The body is over the size limit",
        "415" => "The body is not `application/json`",
        "422" => {
            "Well-formed but refused: a value outside what the server accepts, or a reference to a missing resource (`field` names it)"
        }
        "429" => "The job queue is full: retry after the `Retry-After` seconds",
        "503" => {
            "Not now: the server is shutting down (`shutting_down`), its disk is full (`storage_full`) or too many large reads run at once (`busy`); retry after the `Retry-After` seconds"
        }
        _ => "Response",
    }
}

/// Ranges of query parameters, by parameter name (the server's checks in `http/`).
fn param_schema(path: &str, name: &str) -> Option<Value> {
    Some(match (path, name) {
        (_, "limit") => json!({"type": "integer", "minimum": 1, "maximum": 500, "default": 50}),
        (_, "offset") => json!({"type": "integer", "minimum": 0, "maximum": i64::MAX, "default": 0}),
        (_, "integrity") => json!({"type": "integer", "enum": [0, 1], "default": 0}),
        (_, "state") => json!({"type": "string", "enum": ["queued", "running", "succeeded", "failed", "cancelled", "interrupted"]}),
        (_, "verdict") => json!({"type": "string", "enum": ["pass", "loose_part"]}),
        (_, "specimen_id") => json!({"type": "integer", "format": "int64"}),
        (_, "rematch") => json!({"type": "boolean", "default": false}),
        (_, "q") => json!({"type": "string", "minLength": 1, "maxLength": 100,
            "description": "text the job's name, notes or operator contains (case-insensitive for ASCII)"}),
        (_, "points") => json!({"type": "integer", "minimum": 10, "maximum": 20000, "default": 1000}),
        (_, "decimate") => json!({"type": "integer", "minimum": 1, "maximum": 10000, "default": 1}),
        (_, "method") => json!({"type": "string", "enum": ["mean", "minmax"], "default": "mean"}),
        (_, "t0" | "t1") => json!({"type": "number", "description": "in s; any finite number"}),
        (_, "channel" | "channels") => json!({"type": "string", "pattern": "[^,\\s]",
            "description": "channel names (comma-separated for `channels`), e.g. z or leg_1; a name the run lacks is a 404"}),
        (_, "frame_s") => json!({"type": "number", "minimum": 0.25, "maximum": 20, "default": 2}),
        (_, "max_hz") => json!({"type": "number", "exclusiveMinimum": 0, "default": 30}),
        (p, "format") if p.ends_with("/export") => json!({"type": "string", "enum": ["json", "csv", "uff58"], "default": "json"}),
        (_, "format") => json!({"type": "string", "enum": ["json", "csv"], "default": "json"}),
        _ => return None,
    })
}

fn complete_operation(path: &str, method: &str, op: &mut Map<String, Value>) {
    // operationId: `{tag}_{handler}`, unique across the document.
    let tag = op.get("tags").and_then(|t| t.get(0)).and_then(Value::as_str).unwrap_or("api").to_owned();
    if let Some(id) = op.get("operationId").and_then(Value::as_str).map(str::to_owned)
        && !id.starts_with(&format!("{tag}_"))
    {
        op.insert("operationId".into(), json!(format!("{tag}_{id}")));
    }
    if op.get("summary").is_none() {
        let d = op.get("description").and_then(Value::as_str).unwrap_or("").to_owned();
        let first = d.split(['.', '\n']).next().unwrap_or("").trim().to_owned();
        op.insert("summary".into(), json!(if first.is_empty() { format!("{} {path}", method.to_uppercase()) } else { first }));
    }
    let mut has_query = false;
    let mut has_path = false;
    if let Some(params) = op.get_mut("parameters").and_then(Value::as_array_mut) {
        for p in params.iter_mut() {
            let name = p.get("name").and_then(Value::as_str).unwrap_or("").to_owned();
            match p.get("in").and_then(Value::as_str) {
                Some("query") => {
                    has_query = true;
                    if let Some(s) = param_schema(path, &name) {
                        p["schema"] = s;
                    }
                }
                Some("path") => {
                    has_path = true;
                    if p.pointer("/schema/type") == Some(&json!("integer")) {
                        p["schema"] = json!({"type": "integer", "format": "int64", "minimum": 1});
                    }
                }
                _ => {}
            }
        }
    }
    let has_body = op.contains_key("requestBody");
    if has_body && let Some(rb) = op.get_mut("requestBody").and_then(Value::as_object_mut) {
        rb.insert("required".into(), json!(true));
    }
    let write = method != "get";
    let Some(responses) = op.get_mut("responses").and_then(Value::as_object_mut) else { return };
    // Query parameters are checked (unknown ones too): 400 wherever there are any. Every
    // operation answers 400 for a malformed request the router refuses (a path that is not
    // UTF-8).
    let mut add = |status: &str| {
        responses.entry(status.to_owned()).or_insert_with(|| error_response(status_description(status)));
    };
    add("400");
    if has_query || has_body {
        add("400");
    }
    if has_body {
        add("413");
        add("415");
    }
    if write {
        add("401");
    }
    if has_path {
        add("404");
    }
    for (status, r) in responses.iter_mut() {
        let Some(r) = r.as_object_mut() else { continue };
        let d = r.get("description").and_then(Value::as_str).unwrap_or("");
        if d.is_empty() {
            r.insert("description".into(), json!(status_description(status)));
        }
    }
    // Media types of what is not JSON.
    let sse = path.ends_with("/events");
    if sse && let Some(ok) = responses.get_mut("200") {
        ok["content"] = json!({"text/event-stream": {"schema": {"type": "object",
            "description": "One server-sent event: `event` is `state`, `progress` or `resync`; `data` a JobEvent as JSON (see the JobEvent schema; `{}` for resync).",
            "properties": {"event": {"type": "string", "enum": ["state", "progress", "resync"]}, "data": {"type": "string"},
                "id": {"type": "string"}, "retry": {"type": "integer"}}}}});
    }
    if path.ends_with("/export")
        && let Some(ok) = responses.get_mut("200")
    {
        ok["content"] = json!({
            "application/json": {"schema": {"type": "object", "description": "`format=json`: {run, findings, spectra}"}},
            "text/csv": {"schema": {"type": "string", "description": "`format=csv`: the recording, one row per sample"}},
            "text/plain": {"schema": {"type": "string", "description": "`format=uff58`: universal file format dataset 58 (ASCII)"}}
        });
    }
    if path.ends_with("/signals")
        && let Some(ok) = responses.get_mut("200")
        && let Some(c) = ok.get_mut("content").and_then(Value::as_object_mut)
    {
        c.insert("text/csv".into(), json!({"schema": {"type": "string", "description": "`format=csv`: one row per (decimated) sample"}}));
    }
}

fn add_metrics(doc: &mut Value) {
    let Some(paths) = doc.get_mut("paths").and_then(Value::as_object_mut) else { return };
    paths.insert(
        "/metrics".into(),
        json!({"get": {
            "tags": ["meta"],
            "operationId": "meta_metrics",
            "summary": "Prometheus metrics",
            "description": "The service's metrics in the OpenMetrics text format (prometheus-client): HTTP requests by method, route and status, request and job durations (histograms), jobs by kind and outcome, queue depth, bench slots busy, run-store size.",
            "responses": {
                "200": {"description": "OpenMetrics text exposition", "content": {crate::metrics::CONTENT_TYPE.split(';').next().unwrap_or("text/plain"): {"schema": {"type": "string"}}}},
                "400": error_response(status_description("400"))
            }
        }}),
    );
}

/// A job's optional text label of at most `max` characters, not blank.
fn text_label(max: usize) -> Value {
    json!({"type": ["string", "null"], "minLength": 1, "maxLength": max, "pattern": "\\S"})
}

/// Ranges the request bodies' checks enforce (the handlers in `http/`), by schema and property.
fn patch_schemas(schemas: &mut Map<String, Value>) {
    let name = json!({"type": "string", "minLength": 1, "maxLength": 200, "pattern": "\\S"});
    let description = json!({"type": "string", "maxLength": 10000, "default": ""});
    let priority = json!({"type": ["integer", "null"], "minimum": -100, "maximum": 100, "default": 0,
        "description": "Higher first; FIFO within a priority (default 0)."});
    let patches: Vec<(&str, &str, Value)> = vec![
        ("CreateJob", "job", json!({"$ref": "#/components/schemas/JobSpec"})),
        ("CreateJob", "priority", priority.clone()),
        (
            "CreateJob",
            "name",
            json!({"type": ["string", "null"], "minLength": 1, "maxLength": super::jobs::JOB_NAME_MAX_CHARS, "pattern": "\\S"}),
        ),
        ("CreateJob", "notes", text_label(super::jobs::JOB_NOTES_MAX_CHARS)),
        ("CreateJob", "operator", text_label(super::jobs::JOB_OPERATOR_MAX_CHARS)),
        ("PatchJob", "name", text_label(super::jobs::JOB_NAME_MAX_CHARS)),
        ("PatchJob", "notes", text_label(super::jobs::JOB_NOTES_MAX_CHARS)),
        ("PatchJob", "operator", text_label(super::jobs::JOB_OPERATOR_MAX_CHARS)),
        ("CreateRegression", "priority", priority.clone()),
        ("CreateStudy", "priority", priority),
        (
            "CreateStudy",
            "draws",
            json!({"type": "integer", "minimum": 1, "maximum": super::studies::MAX_DRAWS,
                "description": "Draws (each a job of its own: at most the queue's capacity, else 422)."}),
        ),
        (
            "CreateStudy",
            "seed",
            json!({"type": ["integer", "null"], "minimum": 0, "maximum": super::studies::MAX_SEED, "default": 1,
                "description": "The seed (default 1): the same spec and seed draw the same cases as `hexbench study`."}),
        ),
        ("CreateSpecimen", "name", name.clone()),
        ("CreateSpecimen", "description", description.clone()),
        ("CreateSpecimen", "mass_kg", json!({"type": "number", "exclusiveMinimum": 0, "maximum": 10000, "description": "Mass in kg."})),
        ("CreateSpecimen", "cog_m", vec3(-10.0, 10.0, "Centre of gravity, in m (default: origin).")),
        ("CreateSpecimen", "inertia_kg_m2", vec3(0.0, 1e300, "Principal inertia, in kg m^2 (default: zero).")),
        ("CreateSignature", "name", name.clone()),
        ("CreateSignature", "description", description.clone()),
        ("EditSignature", "name", name.clone()),
        ("EditSignature", "description", description),
        (
            "CreateRegression",
            "cases",
            json!({"description": "`\"all\"` (every case of the catalog), or case names of the catalog (each once), run in this order.",
            "oneOf": [{"type": "string", "enum": ["all"]}, {"type": "array", "items": {"type": "string"}, "minItems": 1, "uniqueItems": true}]}),
        ),
        (
            "CreateSignature",
            "freq_band_hz",
            json!({"type": ["array", "null"], "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 2, "maxItems": 2}),
        ),
        (
            "CreateSignature",
            "damping_range",
            json!({"type": ["array", "null"], "items": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}, "minItems": 2, "maxItems": 2}),
        ),
        (
            "EditSignature",
            "freq_band_hz",
            json!({"type": "array", "items": {"type": "number", "exclusiveMinimum": 0}, "minItems": 2, "maxItems": 2}),
        ),
        (
            "EditSignature",
            "damping_range",
            json!({"type": "array", "items": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 1}, "minItems": 2, "maxItems": 2}),
        ),
        ("CreateBench", "name", json!({"type": "string", "minLength": 1, "maxLength": 100, "pattern": "\\S"})),
    ];
    for (schema, prop, v) in patches {
        if let Some(p) = schemas.get_mut(schema).and_then(|s| s.get_mut("properties")).and_then(Value::as_object_mut) {
            let doc = p.get(prop).and_then(|o| o.get("description")).cloned();
            let mut v = v;
            if let (Some(d), Some(o)) = (doc, v.as_object_mut()) {
                o.entry("description").or_insert(d);
            }
            p.insert(prop.into(), v);
        }
    }
    // A baseline choice refuses fields its kind does not have (`deny_unknown_fields`).
    if let Some(alts) = schemas.get_mut("BaselineChoice").and_then(|s| s.get_mut("oneOf")).and_then(Value::as_array_mut) {
        for alt in alts.iter_mut().filter_map(Value::as_object_mut) {
            alt.insert("additionalProperties".into(), Value::Bool(false));
        }
    }
}

fn vec3(min: f64, max: f64, description: &str) -> Value {
    json!({"type": "array", "items": {"type": "number", "minimum": min, "maximum": max}, "minItems": 3, "maxItems": 3, "description": description})
}

fn num(min: Option<f64>, max: Option<f64>, description: &str) -> Value {
    let mut s = json!({"type": "number", "description": description});
    if let Some(m) = min {
        s["minimum"] = json!(m);
    }
    if let Some(m) = max {
        s["maximum"] = json!(m);
    }
    s
}

/// The words a parameter's description uses when the bench also refuses some of its values by
/// a rule with other parameters (which a JSON Schema bound cannot state); the range test
/// (`openapi_ranges.rs`) reads them.
pub const CROSS_RULE: &str = "the bench also refuses values that break a rule with other parameters";

/// What the bench says of one parameter set: the field its validation refuses and why
/// (`None`: accepted).
type Refusal<'a> = &'a dyn Fn(&Value) -> Option<(String, String)>;

/// The bench's validation, probed one field at a time: each parameter's range in the schema
/// is found by asking the bench itself (its other parameters at their defaults), so that the
/// document states what the bench enforces and cannot drift from it.
struct Probe<'a> {
    defaults: &'a Value,
    refusal: Refusal<'a>,
}

impl Probe<'_> {
    /// The refusal's message when the bench refuses `x` at `ptr` naming that field.
    fn refuses(&self, ptr: &[String], x: Value) -> Option<String> {
        let mut v = self.defaults.clone();
        *v.pointer_mut(&format!("/{}", ptr.join("/")))? = x;
        let (field, why) = (self.refusal)(&v)?;
        (field == field_name(ptr)).then_some(why)
    }

    /// A numeric parameter's bounds (`minimum`, `exclusiveMinimum`, `maximum`), and the rule
    /// with other parameters that refuses some of its values where it has one. Integer
    /// bounds are found by bisection between the default and the type's limits; a real
    /// parameter's lower bound is 0 (inclusive or not), its upper bound 1, or a rule.
    fn range(&self, ptr: &[String], default: f64, integer: bool) -> (Map<String, Value>, Option<String>) {
        let at = |x: f64| self.refuses(ptr, if integer { json!(x as i64) } else { json!(x) });
        let mut bounds = Map::new();
        let mut rule = None;
        if integer {
            // The smallest and largest accepted values (the JSON integers of a u32 at most).
            let (mut lo, mut hi) = (-1.0f64, default);
            if at(lo).is_some() {
                while hi - lo > 1.0 {
                    let mid = ((lo + hi) / 2.0).floor();
                    if at(mid).is_some() { lo = mid } else { hi = mid }
                }
                bounds.insert("minimum".into(), json!(hi as i64));
            }
            let (mut lo, mut hi) = (default, f64::from(u32::MAX));
            if at(hi).is_some() {
                while hi - lo > 1.0 {
                    let mid = ((lo + hi) / 2.0).floor();
                    if at(mid).is_some() { hi = mid } else { lo = mid }
                }
                bounds.insert("maximum".into(), json!(lo as i64));
            } else {
                bounds.insert("maximum".into(), json!(u32::MAX));
            }
            return (bounds, None);
        }
        if let Some(why) = at(-1.0).or_else(|| at(-1e6)) {
            if at(0.0).is_none() {
                bounds.insert("minimum".into(), json!(0));
            } else if at(1e-9).is_none() {
                bounds.insert("exclusiveMinimum".into(), json!(0));
            } else {
                rule = Some(why);
            }
        }
        if let Some(why) = at(1e6) {
            if at(1.0).is_none() && at(1.0 + 1e-6).is_some() {
                bounds.insert("maximum".into(), json!(1));
            } else {
                rule = rule.or(Some(why));
            }
        }
        (bounds, rule)
    }
}

/// The field a bench's validation names for the parameter at `ptr` (`a.b[2].c`).
fn field_name(ptr: &[String]) -> String {
    let mut f = String::from("bench.params");
    for seg in ptr {
        if seg.parse::<usize>().is_ok() {
            f.push_str(&format!("[{seg}]"));
        } else {
            f.push('.');
            f.push_str(seg);
        }
    }
    f
}

/// The schema of a parameter-override object generated from a bench's defaults: every field,
/// its type, its default and its range (probed from the bench, [`Probe`]). A field left out
/// keeps its default, except inside the structs that have no default of their own
/// (`requires_all(path)` says which: it asks serde whether an empty object reads at that
/// path), where every field is required. `path` names the field (an array's items share it);
/// `ptr` locates it, array indices included.
fn overrides_schema(default: &Value, path: &[String], ptr: &[String], requires_all: &dyn Fn(&[String]) -> bool, probe: &Probe) -> Value {
    let name = path.last().map_or("", String::as_str);
    match default {
        Value::Object(m) => {
            let props: Map<String, Value> = m
                .iter()
                .map(|(k, v)| {
                    let (mut p, mut q) = (path.to_vec(), ptr.to_vec());
                    p.push(k.clone());
                    q.push(k.clone());
                    (k.clone(), overrides_schema(v, &p, &q, requires_all, probe))
                })
                .collect();
            let mut s = json!({"type": "object", "additionalProperties": false, "properties": props});
            if !path.is_empty() && requires_all(path) {
                s["required"] = json!(m.keys().collect::<Vec<_>>());
            }
            s
        }
        Value::Array(a) => {
            let each: Vec<Value> = a
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    let mut q = ptr.to_vec();
                    q.push(i.to_string());
                    overrides_schema(v, path, &q, requires_all, probe)
                })
                .collect();
            // One schema for every element where their ranges agree; else one per element.
            let all_same = each.windows(2).all(|w| w[0] == w[1]);
            let mut s = json!({"type": "array", "minItems": a.len(), "maxItems": a.len(), "default": default});
            if all_same {
                s["items"] = each.first().cloned().unwrap_or(json!({}));
            } else {
                s["items"] = json!({"type": "number"});
                s["prefixItems"] = json!(each);
            }
            s
        }
        Value::Number(n) => {
            let integer = !n.is_f64();
            let (bounds, rule) = probe.range(ptr, n.as_f64().unwrap_or(0.0), integer);
            let mut description = unit_of(name);
            if let Some(why) = rule {
                description.push_str(&format!("; {CROSS_RULE} (with them at their defaults: {why})"));
            }
            let mut s = json!({"type": if integer { "integer" } else { "number" }, "default": default, "description": description});
            for (k, v) in bounds {
                s[k.as_str()] = v;
            }
            s
        }
        Value::Bool(_) => json!({"type": "boolean", "default": default}),
        // The one string parameter is an enum: its variants, as serde writes them.
        Value::String(_) if name == "voltage_limit" => {
            let variants: Vec<Value> = [hexbench_sim::electric::VoltageLimit::Circle, hexbench_sim::electric::VoltageLimit::PerPhase]
                .iter()
                .filter_map(|v| serde_json::to_value(v).ok())
                .collect();
            json!({"type": "string", "enum": variants, "default": default})
        }
        Value::String(_) => json!({"type": "string", "default": default}),
        Value::Null => json!({"description": "optional (default: none)"}),
    }
}

/// The refusal of a bench's parameter set `v`: how serde reads it as `P` (a type error names
/// its path), then `build` (the bench's own validation, naming the field).
fn bench_refusal<P: serde::de::DeserializeOwned>(
    v: &Value,
    build: fn(P) -> Result<(), hexbench_sim::SimError>,
) -> Option<(String, String)> {
    match serde_path_to_error::deserialize::<_, P>(v.clone()) {
        Err(e) => Some((format!("bench.params.{}", e.path()), e.into_inner().to_string())),
        Ok(p) => build(p).err().map(|e| match e {
            hexbench_sim::SimError::Invalid { field, reason } => (field, reason),
            other => ("bench".to_owned(), other.to_string()),
        }),
    }
}

/// Whether the parameters `P` refuse an empty object at `path` (a struct without a default).
fn empty_refused<P: serde::de::DeserializeOwned>(default: &Value, path: &[String]) -> bool {
    // Arrays on the way (and at the end) stand for their first element: each must read.
    fn first(v: &mut Value) -> &mut Value {
        if v.is_array() { first(&mut v[0]) } else { v }
    }
    let mut v = default.clone();
    let mut at = &mut v;
    for k in path {
        match first(at).get_mut(k.as_str()) {
            Some(next) => at = next,
            None => return false,
        }
    }
    *first(at) = json!({});
    serde_json::from_value::<P>(v).is_err()
}

/// The unit suffixes of the bench parameters' names (the project's naming rule: units in
/// names), the longest match winning. `_m_s` is m/s (a speed) while `_n_s_per_m` is N s/m,
/// and `_m3_s_pa` is a sonic conductance, m^3/(s Pa) (ISO 6358): the suffixes are listed
/// whole, not parsed.
const UNITS: [(&str, &str); 32] = [
    ("_hz", "Hz"),
    ("_s", "s"),
    ("_m", "m"),
    ("_kg", "kg"),
    ("_pa", "Pa"),
    ("_n", "N"),
    ("_rad", "rad"),
    ("_m_s", "m/s"),
    ("_m_s2", "m/s^2"),
    ("_kg_m2", "kg m^2"),
    ("_n_m", "N m"),
    ("_v", "V"),
    ("_a", "A"),
    ("_ohm", "ohm"),
    ("_h", "H"),
    ("_k", "K"),
    ("_m3", "m^3"),
    ("_kg_m3", "kg/m^3"),
    ("_pct", "% (of the muscle's nominal length)"),
    ("_per_s", "1/s"),
    ("_per_s2", "1/s^2"),
    ("_per_rev", "counts per revolution"),
    ("_n_per_m", "N/m"),
    ("_n_s_per_m", "N s/m"),
    ("_v_per_a", "V/A"),
    ("_v_per_a_s", "V/(A s)"),
    ("_a_per_rad", "A/rad"),
    ("_a_s_per_rad", "A s/rad"),
    ("_n_m_per_a", "N m/A"),
    ("_rad_per_m", "rad/m"),
    ("_m3_s_pa", "m^3/(s Pa)"),
    ("_s_pa", "s Pa"),
];

/// Bench parameters whose name carries no unit: dimensionless ones, and the arrays whose
/// elements have units of their own (said here).
const NO_UNIT_IN_NAME: [(&str, &str); 18] = [
    ("stiffness", "per DOF (x, y, z, roll, pitch, yaw), in N/m and N m/rad"),
    ("cubic_stiffness", "per DOF (x, y, z, roll, pitch, yaw), in N/m^3 and N m/rad^3"),
    ("a", "muscle force coefficients a_0..a_4, in N / (bar %^j)"),
    ("b", "muscle force coefficients b_0..b_7, in N / %^k"),
    ("acceleration_limit_fraction", "dimensionless"),
    ("speed_limit_fraction", "dimensionless"),
    ("critical_pressure_ratio", "dimensionless"),
    ("friction_scale", "dimensionless"),
    ("opening_exponent", "dimensionless"),
    ("polytropic_exponent", "dimensionless"),
    ("overlap", "dimensionless (a fraction of the spool's travel)"),
    ("position_damping", "dimensionless (a damping ratio)"),
    ("volume_growth", "dimensionless"),
    ("z_ba_factor", "dimensionless"),
    ("z_ss_factor", "dimensionless"),
    ("substeps", "integration steps per control cycle"),
    ("pole_pairs", "a count"),
    ("detent_harmonic", "the detent torque's harmonic order, an integer"),
];

/// What a bench parameter's description says of its unit.
fn unit_phrase(name: &str) -> Option<String> {
    if let Some((_, what)) = NO_UNIT_IN_NAME.iter().find(|(n, _)| *n == name) {
        return Some((*what).to_owned());
    }
    let unit = UNITS.iter().filter(|(suffix, _)| name.ends_with(suffix)).max_by_key(|(suffix, _)| suffix.len()).map(|(_, u)| *u)?;
    Some(format!("in {unit} (the unit of its name)"))
}

/// A bench parameter's description: its unit, and how it is checked.
fn unit_of(name: &str) -> String {
    match unit_phrase(name) {
        Some(u) => format!("{u}; checked by the bench at submit (422 naming the field)"),
        None => "checked by the bench at submit (422 naming the field)".to_owned(),
    }
}

/// The job spec's schemas (`JobSpec` and its parts), as `sim` reads and validates them.
pub fn job_spec_schemas() -> Map<String, Value> {
    use hexbench_sim::payload::MAX_LOOSE_PARTS;
    let r = |n: &str| json!({"$ref": format!("#/components/schemas/{n}")});
    let pneumatic = serde_json::to_value(PneumaticParams::default()).unwrap_or(Value::Null);
    let electric = serde_json::to_value(ElectricParams::default()).unwrap_or(Value::Null);
    let dofs_props = |what: &str| {
        let mut m = Map::new();
        for d in ["x", "y", "z", "roll", "pitch", "yaw"] {
            let unit = if ["x", "y", "z"].contains(&d) { "m-related units (translation)" } else { "rad-related units (rotation)" };
            m.insert(d.into(), json!({"type": "number", "default": 0, "minimum": -1e300, "maximum": 1e300, "description": format!("{what} {d}, in {unit}")}));
        }
        Value::Object(m)
    };
    let pivot = vec3(-1e300, 1e300, "Point the rotations turn about, in the platform frame, in m (default: [0, 0, 0]).");
    let fade = |which: &str| {
        json!({"type": "number", "minimum": 0, "maximum": 1e300, "default": 1.0,
            "description": format!("Length of the cosine fade-{which}, in s (default 1; fade-in plus fade-out fit in the duration).")})
    };
    let dur = json!({"type": "number", "exclusiveMinimum": 0, "maximum": 1e300,
        "description": "Duration, in s (duration times sample rate at most 1.2 million samples)."});
    let mut m = Map::new();
    m.insert(
        "JobSpec".into(),
        json!({
            "type": "object", "additionalProperties": false,
            "description": "A test job (job spec version 1): the bench, the test object, the commanded motion, sampling, noise and seed. Every field is checked at submit, and the whole trajectory against the bench's limits (leg stroke, joint angles, velocity, acceleration): a violation is a 422 naming the field.",
            "required": ["bench", "payload", "excitation"],
            "properties": {
                "version": {"type": "integer", "enum": [1], "default": 1, "description": "Spec version (the only one: 1)."},
                "bench": r("BenchSpec"),
                "payload": r("Payload"),
                "excitation": r("Excitation"),
                "sample_rate_hz": num(Some(100.0), Some(20000.0), "Sample rate of sensors and controller, in Hz (default 1000)."),
                "noise": r("NoiseSpec"),
                "seed": {"type": "integer", "minimum": 0, "maximum": u64::MAX, "default": 0, "description": "Seed of every random number of the run (default 0)."},
                "confirm": {"type": "string", "enum": ["auto", "off", "always"], "default": "auto",
                    "description": "Which findings get a confirmation measurement in the same job (a slow, narrow sweep around each on the same bench, beside its rigid twin): `auto` the uncertain ones (low snr, near the band's edge, non-linear, broad, mass not resolved or, without a mass estimate, not significant in the driven DOF), `always` every one, `off` none. A finding that needed it counts only once confirmed (default auto)."}
            }
        }),
    );
    m["JobSpec"]["properties"]["sample_rate_hz"]["default"] = json!(1000.0);
    m.insert(
        "NoiseSpec".into(),
        json!({"type": "object", "additionalProperties": false, "description": "Sensor noise.",
            "properties": {"scale": {"type": "number", "minimum": 0, "maximum": 1000, "default": 1.0,
                "description": "Factor on every sensor noise of the bench, dimensionless (default 1)."}}}),
    );
    m.insert(
        "BenchSpec".into(),
        json!({"description": "The bench model and overrides of its parameters (fields left out keep the bench's default).",
            "oneOf": [r("PneumaticBenchSpec"), r("ElectricBenchSpec")],
            "discriminator": {"propertyName": "model", "mapping": {
                "pneumatic": "#/components/schemas/PneumaticBenchSpec", "electric": "#/components/schemas/ElectricBenchSpec"}}}),
    );
    for (name, model, params, what) in [
        ("PneumaticBenchSpec", "pneumatic", &pneumatic, "The pneumatic muscle hexapod of seed 001 (sim/src/pneumatic/)."),
        ("ElectricBenchSpec", "electric", &electric, "The stepper linear-drive hexapod of seed 000 (sim/src/electric/)."),
    ] {
        let refusal = |v: &Value| {
            if model == "pneumatic" {
                bench_refusal::<PneumaticParams>(v, |p| hexbench_sim::pneumatic::PneumaticBench::new(p).map(drop))
            } else {
                bench_refusal::<ElectricParams>(v, |p| hexbench_sim::electric::ElectricBench::new(p).map(drop))
            }
        };
        let probe = Probe { defaults: params, refusal: &refusal };
        let requires_all = |path: &[String]| {
            if model == "pneumatic" {
                empty_refused::<PneumaticParams>(params, path)
            } else {
                empty_refused::<ElectricParams>(params, path)
            }
        };
        let mut p = overrides_schema(params, &[], &[], &requires_all, &probe);
        p["description"] = json!("Overrides of the bench's parameters; each field's default is the bench's (or the preset's).");
        let mut props = json!({"model": {"type": "string", "enum": [model]}, "params": p});
        if model == "pneumatic" {
            let names: Vec<&str> = hexbench_sim::pneumatic::PneumaticPreset::ALL.iter().map(|p| p.name()).collect();
            props["preset"] = json!({"type": "string", "enum": names,
                "description": "A named parameter set (README, bench presets); `params` override its values. Default: seed001-fig5 (the same as no preset)."});
        }
        m.insert(
            name.into(),
            json!({"type": "object", "additionalProperties": false, "description": what, "required": ["model"], "properties": props}),
        );
    }
    m.insert(
        "Payload".into(),
        json!({
            "type": "object", "additionalProperties": false, "required": ["mass_kg"],
            "description": "The test object: body P and the parts that may be loose.",
            "properties": {
                "mass_kg": {"type": "number", "exclusiveMinimum": 0, "maximum": hexbench_sim::payload::MAX_MASS_KG, "description": "Mass of body P, in kg."},
                "cog_m": {"type": "array", "items": {"type": "number", "minimum": -hexbench_sim::payload::MAX_OFFSET_M, "maximum": hexbench_sim::payload::MAX_OFFSET_M},
                    "minItems": 3, "maxItems": 3, "default": [0.0, 0.0, 0.03],
                    "description": "Centre of gravity of P in the platform frame, relative to the centre of the platform joint circle, in m."},
                "inertia_kg_m2": r("Inertia"),
                "loose_parts": {"type": "array", "items": r("LoosePart"), "maxItems": MAX_LOOSE_PARTS, "default": [],
                    "description": "Parts that may be loose (default none)."}
            }
        }),
    );
    m.insert(
        "Inertia".into(),
        json!({"type": ["array", "null"], "default": null,
            "items": {"type": "number", "exclusiveMinimum": 0, "maximum": hexbench_sim::payload::MAX_INERTIA_KG_M2},
            "minItems": 3, "maxItems": 3,
            "description": "Principal moments of inertia about the centre of gravity, axes along the platform frame, in kg m^2; they must satisfy the triangle inequality (default: a solid steel cube of the same mass)."}),
    );
    let freq = |d: &str| {
        json!({"type": "number", "exclusiveMinimum": 0, "maximum": 20000.0 / 8.0,
            "description": format!("Natural frequency of the {d} mount, in Hz (below a quarter of the Nyquist frequency, i.e. sample_rate_hz / 8).")})
    };
    m.insert(
        "DofFrequencies".into(),
        json!({"type": "object", "additionalProperties": false, "required": ["x", "y", "z", "roll", "pitch", "yaw"],
            "description": "Natural frequencies of a loose part on its mount, per relative DOF, in Hz.",
            "properties": {"x": freq("x"), "y": freq("y"), "z": freq("z"), "roll": freq("roll"), "pitch": freq("pitch"), "yaw": freq("yaw")}}),
    );
    m.insert(
        "LoosePart".into(),
        json!({
            "type": "object", "additionalProperties": false, "required": ["mass_kg", "position_m", "freq_hz", "damping_ratio"],
            "description": "A second body on a spring: a part that has worked loose (seed 001's body B).",
            "properties": {
                "name": {"type": ["string", "null"], "default": null, "description": "Optional label."},
                "mass_kg": {"type": "number", "exclusiveMinimum": 0, "maximum": hexbench_sim::payload::MAX_MASS_KG, "description": "Mass of B, in kg."},
                "inertia_kg_m2": r("Inertia"),
                "position_m": {"type": "array", "items": {"type": "number", "minimum": -hexbench_sim::payload::MAX_OFFSET_M, "maximum": hexbench_sim::payload::MAX_OFFSET_M},
                    "minItems": 3, "maxItems": 3, "description": "Where B's centre of gravity sits, in the platform frame relative to the centre of the platform joint circle, in m."},
                "freq_hz": r("DofFrequencies"),
                "damping_ratio": {"type": "number", "minimum": 0, "exclusiveMaximum": 1, "description": "Damping ratio of every relative DOF, dimensionless."},
                "onset_s": {"type": ["number", "null"], "minimum": 0, "maximum": 1e300, "default": null,
                    "description": "Time at which the part works loose, in s, within the run (default: loose from the start)."},
                "gap_m": {"type": ["number", "null"], "exclusiveMinimum": 0, "exclusiveMaximum": 0.02, "default": null,
                    "description": "Clearance of the translational mount, in m: the part rattles (default: none)."},
                "rigid": {"type": "boolean", "default": false, "description": "Merged into P for the whole run (default false)."}
            }
        }),
    );
    m.insert(
        "Dofs".into(),
        json!({"type": "object", "additionalProperties": false, "description": "One value per DOF; missing keys are 0.", "properties": dofs_props("along/about")}),
    );
    m.insert(
        "Amplitude".into(),
        json!({"type": "object", "additionalProperties": false,
            "description": "Either `{displacement}` or `{acceleration, max_displacement}`.",
            "properties": {
                "displacement": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e300, "description": "Displacement amplitude, in m (rad along rotational weights)."},
                "acceleration": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e300, "description": "Acceleration amplitude, in m/s^2 (rad/s^2 along rotational weights)."},
                "max_displacement": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e300, "description": "Cap of the displacement with `acceleration`, in m (rad)."}
            },
            "oneOf": [{"required": ["displacement"], "not": {"anyOf": [{"required": ["acceleration"]}, {"required": ["max_displacement"]}]}},
                      {"required": ["acceleration", "max_displacement"], "not": {"required": ["displacement"]}}]}),
    );
    let freq_hz = |what: &str| json!({"type": "number", "minimum": 0, "maximum": 10000, "description": format!("{what}, in Hz (below the Nyquist frequency).")});
    m.insert(
        "SweepExcitation".into(),
        json!({"type": "object", "additionalProperties": false, "required": ["type", "dofs", "law", "start_hz", "end_hz", "amplitude"],
            "description": "A sine sweep between two frequencies: give `duration_s`, or the rate of its law (`rate_hz_per_s` linear, `rate_oct_per_min` logarithmic).",
            "properties": {
                "type": {"type": "string", "enum": ["sweep"]},
                "dofs": r("Dofs"),
                "law": {"type": "string", "enum": ["linear", "logarithmic"], "description": "`linear`: f = f0 + k t; `logarithmic`: f = f0 2^(t R / 60), needs start_hz > 0."},
                "start_hz": freq_hz("Start frequency"), "end_hz": freq_hz("End frequency"),
                "duration_s": dur,
                "rate_hz_per_s": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e300, "description": "Linear sweep rate, in Hz/s."},
                "rate_oct_per_min": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e300, "description": "Logarithmic sweep rate, in octaves/min."},
                "amplitude": r("Amplitude"), "fade_in_s": fade("in"), "fade_out_s": fade("out"), "pivot_m": pivot}}),
    );
    m.insert(
        "DwellExcitation".into(),
        json!({"type": "object", "additionalProperties": false, "required": ["type", "dofs", "freq_hz", "duration_s", "amplitude"],
            "description": "A sine at one constant frequency.",
            "properties": {"type": {"type": "string", "enum": ["dwell"]}, "dofs": r("Dofs"),
                "freq_hz": {"type": "number", "exclusiveMinimum": 0, "maximum": 10000, "description": "Frequency, in Hz (below the Nyquist frequency)."},
                "duration_s": dur, "amplitude": r("Amplitude"), "fade_in_s": fade("in"), "fade_out_s": fade("out"), "pivot_m": pivot}}),
    );
    m.insert(
        "MoveExcitation".into(),
        json!({"type": "object", "additionalProperties": false, "required": ["type", "move_s"],
            "description": "A smooth move to a pose (offsets from the neutral pose), then a hold.",
            "properties": {"type": {"type": "string", "enum": ["move"]}, "target": r("Dofs"),
                "move_s": {"type": "number", "exclusiveMinimum": 0, "maximum": 1e300, "description": "Time of the move, in s."},
                "hold_s": {"type": "number", "minimum": 0, "maximum": 1e300, "default": 0, "description": "Time held at the target, in s (default 0)."},
                "pivot_m": pivot}}),
    );
    m.insert(
        "Excitation".into(),
        json!({"description": "The commanded motion: `{\"type\": \"sweep\" | \"dwell\" | \"move\", ...}`.",
            "oneOf": [r("SweepExcitation"), r("DwellExcitation"), r("MoveExcitation")],
            "discriminator": {"propertyName": "type", "mapping": {
                "sweep": "#/components/schemas/SweepExcitation", "dwell": "#/components/schemas/DwellExcitation",
                "move": "#/components/schemas/MoveExcitation"}}}),
    );
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every key a value holds, as JSON paths with array indices dropped.
    fn keys(v: &Value, at: &str, out: &mut Vec<String>) {
        match v {
            Value::Object(m) => {
                for (k, v) in m {
                    let p = format!("{at}.{k}");
                    out.push(p.clone());
                    keys(v, &p, out);
                }
            }
            Value::Array(a) => a.iter().for_each(|v| keys(v, at, out)),
            _ => {}
        }
    }

    /// The schema's properties at a path, following `$ref`s and `oneOf`s.
    fn has(schemas: &Map<String, Value>, schema: &Value, path: &[&str]) -> bool {
        let s = match schema.get("$ref").and_then(Value::as_str) {
            Some(r) => &schemas[r.trim_start_matches("#/components/schemas/")],
            None => schema,
        };
        if let Some(alts) = s.get("oneOf").and_then(Value::as_array).filter(|_| s.get("properties").is_none()) {
            return alts.iter().any(|a| has(schemas, a, path));
        }
        let Some((first, rest)) = path.split_first() else { return true };
        if let Some(items) = s.get("items") {
            return has(schemas, items, path);
        }
        s.get("properties").and_then(|p| p.get(*first)).is_some_and(|p| has(schemas, p, rest))
    }

    #[test]
    fn every_field_the_catalog_jobs_use_is_in_the_job_spec_schema() {
        let schemas = job_spec_schemas();
        let catalog = crate::catalog::Catalog::embedded().unwrap();
        assert!(!catalog.cases.is_empty());
        for case in &catalog.cases {
            // The spec as the server stores it: every field written out, defaults included.
            let spec: hexbench_sim::JobSpec = serde_json::from_value(case.job.clone()).unwrap();
            let mut paths = Vec::new();
            keys(&serde_json::to_value(&spec).unwrap(), "", &mut paths);
            for p in paths {
                let parts: Vec<&str> = p.trim_start_matches('.').split('.').collect();
                assert!(has(&schemas, &schemas["JobSpec"], &parts), "{}: `{p}` is not in the JobSpec schema", case.name);
            }
        }
    }

    /// Every numeric bench parameter's description gives its unit, read from its name with
    /// the whole suffixes of `UNITS` (or says why its name has none): a new parameter whose
    /// unit suffix is not known fails here. Spot checks of suffixes a parser would get wrong.
    #[test]
    fn every_numeric_bench_parameter_has_its_unit() {
        fn walk(v: &Value, name: &str, out: &mut Vec<String>) {
            match v {
                Value::Object(m) => m.iter().for_each(|(k, x)| walk(x, k, out)),
                Value::Array(a) => a.iter().for_each(|x| walk(x, name, out)),
                Value::Number(_) => out.push(name.to_owned()),
                _ => {}
            }
        }
        let mut names = Vec::new();
        walk(&serde_json::to_value(PneumaticParams::default()).unwrap(), "", &mut names);
        walk(&serde_json::to_value(ElectricParams::default()).unwrap(), "", &mut names);
        names.sort();
        names.dedup();
        assert!(names.len() > 60, "{names:?}");
        let missing: Vec<&String> = names.iter().filter(|n| unit_phrase(n).is_none()).collect();
        assert!(missing.is_empty(), "bench parameters without a unit: {missing:?}");
        for (name, unit) in [
            ("max_leg_velocity_m_s", "in m/s "),
            ("muscle_damping_n_s_per_m", "in N s/m "),
            ("sonic_conductance_m3_s_pa", "in m^3/(s Pa) "),
            ("current_ki_v_per_a_s", "in V/(A s) "),
            ("density_kg_m3", "in kg/m^3 "),
            ("pressure_kp_per_s", "in 1/s "),
            ("temperature_k", "in K "),
            ("neutral_height_m", "in m "),
        ] {
            assert!(unit_of(name).starts_with(unit), "{name}: {}", unit_of(name));
        }
    }

    /// Every string the bench parameters hold is an enum in the schema (a free string would let
    /// a client send a value the server refuses: schemathesis found `voltage_limit: ""`).
    #[test]
    fn every_string_bench_parameter_is_an_enum_the_server_reads() {
        fn walk(v: &Value, path: &str, out: &mut Vec<(String, Value)>) {
            if v.get("type") == Some(&json!("string")) {
                out.push((path.to_owned(), v.clone()));
            }
            for key in ["properties"] {
                if let Some(m) = v.get(key).and_then(Value::as_object) {
                    for (k, c) in m {
                        walk(c, &format!("{path}.{k}"), out);
                    }
                }
            }
            if let Some(items) = v.get("items") {
                walk(items, &format!("{path}[]"), out);
            }
        }
        let schemas = job_spec_schemas();
        let mut strings = Vec::new();
        for (name, s) in &schemas {
            if name.ends_with("Params") || name.contains("Bench") {
                walk(s, name, &mut strings);
            }
        }
        assert!(strings.iter().any(|(p, _)| p.ends_with("voltage_limit")), "{strings:?}");
        for (path, s) in strings {
            let variants = s["enum"].as_array().unwrap_or_else(|| panic!("{path} is a free string: {s}"));
            assert!(!variants.is_empty(), "{path}");
            if path.ends_with("voltage_limit") {
                for v in variants {
                    let ok: Result<hexbench_sim::electric::VoltageLimit, _> = serde_json::from_value(v.clone());
                    assert!(ok.is_ok(), "{path}: the server does not read {v}");
                }
            }
        }
    }

    #[test]
    fn operation_ids_are_unique_and_every_response_has_a_description() {
        let doc = document();
        let mut ids = std::collections::HashSet::new();
        for (path, item) in doc["paths"].as_object().unwrap() {
            for (method, op) in item.as_object().unwrap() {
                let id = op["operationId"].as_str().unwrap();
                assert!(ids.insert(id.to_owned()), "{method} {path}: duplicate operationId {id}");
                assert!(op["summary"].as_str().is_some_and(|s| !s.is_empty()), "{method} {path}: no summary");
                for (status, r) in op["responses"].as_object().unwrap() {
                    assert!(r["description"].as_str().is_some_and(|s| !s.is_empty()), "{method} {path} {status}");
                }
            }
        }
        assert!(doc["paths"]["/metrics"]["get"].is_object());
        assert!(doc["paths"]["/api/jobs/{id}/events"]["get"]["responses"]["200"]["content"]["text/event-stream"].is_object());
    }
}
