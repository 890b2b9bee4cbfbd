//! `/api/docs` in a real browser (issue 19 point 1): request and response bodies are rendered
//! as schemas (every `$ref` resolved into the fields it names), not as a raw `{"$ref": ...}`.

use serde_json::{Value, json};

use super::webdriver::ChromeDriver;
use super::{start_server, target_dir};

/// Whether `v` holds a `$ref` anywhere.
fn has_ref(v: &Value) -> bool {
    match v {
        Value::Object(m) => m.contains_key("$ref") || m.values().any(has_ref),
        Value::Array(a) => a.iter().any(has_ref),
        _ => false,
    }
}

#[test]
fn api_docs_render_bodies_as_schemas_not_refs() {
    let out = target_dir().join("browser");
    std::fs::create_dir_all(&out).unwrap();
    let server = start_server();
    let driver = ChromeDriver::start();
    let s = driver.session(1280, 900);
    s.goto(&format!("{}/api/docs", server.base));
    s.wait("the operations to render", 30, || s.try_find("#ops .op"));

    // Every rendered body, as the page shows it: (operation, body kind, the <pre>'s JSON).
    let bodies = s.exec(
        "return [...document.querySelectorAll('#ops .op')].flatMap(op => {
            const name = op.querySelector('code').textContent + ' ' + op.querySelector('.m').textContent;
            return [...op.querySelectorAll('details')].flatMap(d => [...d.querySelectorAll('pre')].map(p =>
                [name, d.querySelector('summary').textContent, p.textContent]));
        })",
        json!([]),
    );
    let bodies = bodies.as_array().unwrap();
    assert!(bodies.len() > 50, "only {} bodies rendered", bodies.len());
    let mut refs = Vec::new();
    let mut create_job = None;
    for b in bodies {
        let (op, kind, text) = (b[0].as_str().unwrap(), b[1].as_str().unwrap(), b[2].as_str().unwrap());
        let v: Value = serde_json::from_str(text).unwrap_or_else(|e| panic!("{op} {kind}: not JSON ({e}): {text}"));
        if has_ref(&v) || text.contains("$ref") {
            refs.push(format!("{op} {kind}"));
        }
        if op == "/api/jobs post" && kind == "Request body" {
            create_job = Some(v);
        }
    }
    assert!(refs.is_empty(), "bodies shown as a raw $ref: {refs:?}");

    // The job submission's body shows the job spec's fields with their units and ranges.
    let body = create_job.expect("POST /api/jobs shows its request body");
    let job = &body["properties"]["job"];
    assert_eq!(job["required"], json!(["bench", "payload", "excitation"]), "{job}");
    let mass = &job["properties"]["payload"]["properties"]["mass_kg"];
    assert_eq!(mass["type"], "number", "{mass}");
    assert_eq!(mass["exclusiveMinimum"], 0, "{mass}");
    assert!(mass["maximum"].as_f64().is_some(), "{mass}");
    let part = &job["properties"]["payload"]["properties"]["loose_parts"]["items"];
    assert!(part["properties"]["freq_hz"]["properties"]["z"]["maximum"].is_number(), "{part}");
    let excitation = &job["properties"]["excitation"]["oneOf"];
    assert_eq!(excitation.as_array().map(Vec::len), Some(3), "sweep, dwell and move: {excitation}");
    assert!(excitation[0]["properties"]["start_hz"]["maximum"].is_number(), "{excitation}");

    // The Schemas section resolves too (a schema inside itself is named, not a pointer).
    let schemas = s.exec("return [...document.querySelectorAll('#schemas pre')].map(p => p.textContent)", json!([]));
    let schemas = schemas.as_array().unwrap();
    assert!(schemas.len() > 20, "{} schemas", schemas.len());
    for t in schemas {
        assert!(!t.as_str().unwrap().contains("$ref"), "a schema shown as a $ref: {t}");
    }
    s.screenshot(&out.join("api-docs.png"));
    let severe: Vec<Value> = s.browser_log().into_iter().filter(|l| l["level"] == "SEVERE").collect();
    assert!(severe.is_empty(), "browser errors on /api/docs: {severe:#?}");
}
