//! Issue 20 points 7 and 8 over HTTP: a job's name, notes and operator (kept, editable,
//! searchable, validated), and a run's printable report.

use super::*;

fn patch(s: &Server, p: &str, body: &Value) -> Response {
    client().patch(s.url(p)).json(body).send().unwrap()
}

fn field_of(r: Response) -> (u16, Value, String) {
    let st = r.status().as_u16();
    let body: Value = r.json().unwrap();
    (st, body["field"].clone(), body["message"].as_str().unwrap_or_default().to_owned())
}

#[test]
fn notes_and_operator_are_kept_searched_and_printed_on_the_report() {
    let s = start(&[], &[]);
    // Validation names the field: blank, too long, wrong type.
    let job = case(1)["job"].clone();
    for (body, field) in [
        (json!({"job": job, "notes": "   "}), "notes"),
        (json!({"job": job, "notes": "n".repeat(4001)}), "notes"),
        (json!({"job": job, "operator": "o".repeat(101)}), "operator"),
        (json!({"job": job, "operator": 7}), "operator"),
    ] {
        let (st, f, msg) = field_of(s.post("/api/jobs", &body));
        assert!(st == 400 || st == 422, "{st} {msg}");
        assert_eq!(f, field, "{msg}");
    }
    // Kept, trimmed, with the job; 4000 characters (not bytes) are accepted.
    let notes = format!("after re-torquing the bracket <b>&</b> {}", "ü".repeat(3900));
    let r = s.post("/api/jobs", &json!({"job": job, "name": "config 1 report", "notes": notes, "operator": " A. Tester "}));
    assert_eq!(r.status(), 201, "{:?}", r.text());
    let id = r.json::<Value>().unwrap()["id"].as_i64().unwrap();
    let other = s.submit(&case(0)["job"])["id"].as_i64().unwrap();
    let j = s.wait(id, 300);
    assert_eq!((j["state"].as_str(), j["verdict"].as_str()), (Some("succeeded"), Some("loose_part")), "{j}");
    assert_eq!(j["notes"].as_str(), Some(notes.as_str()));
    assert_eq!(j["operator"], "A. Tester");
    s.wait(other, 300);

    // Search: name, notes or operator, case-insensitive; LIKE's own characters are literal.
    let ids = |q: &str| -> Vec<i64> {
        s.get_json(&format!("/api/jobs?q={q}"))["items"].as_array().unwrap().iter().map(|j| j["id"].as_i64().unwrap()).collect()
    };
    assert_eq!(ids("RE-TORQUING"), vec![id]);
    assert_eq!(ids("tester"), vec![id]);
    assert_eq!(ids("report"), vec![id]);
    assert_eq!(ids("%25"), Vec::<i64>::new(), "a % is matched literally");
    assert_eq!(ids("_"), Vec::<i64>::new(), "an _ is matched literally");
    assert_eq!(s.get_json("/api/jobs?q=nothing-like-it")["total"], 0);
    assert_eq!(field_of(s.get(&format!("/api/jobs?q={}", "q".repeat(101)))).1, "q");

    // PATCH: a field left out is kept, null clears, bad values name the field, 404 for no job.
    let r = patch(&s, &format!("/api/jobs/{id}"), &json!({"notes": "bracket loose at 11 Hz"}));
    assert_eq!(r.status(), 200);
    let p: Value = r.json().unwrap();
    assert_eq!(
        (p["notes"].as_str(), p["operator"].as_str(), p["name"].as_str()),
        (Some("bracket loose at 11 Hz"), Some("A. Tester"), Some("config 1 report"))
    );
    assert_eq!(s.get_json(&format!("/api/jobs/{other}"))["notes"], Value::Null, "only the patched job changed");
    let (st, f, _) = field_of(patch(&s, &format!("/api/jobs/{id}"), &json!({"operator": ""})));
    assert_eq!((st, f), (422, json!("operator")));
    let (st, f, _) = field_of(patch(&s, &format!("/api/jobs/{id}"), &json!({"colour": "red"})));
    assert_eq!(st, 400, "{f}");
    assert_eq!(patch(&s, "/api/jobs/999999", &json!({"notes": "x"})).status(), 404);
    assert_eq!(patch(&s, &format!("/api/jobs/{other}"), &json!({"name": null, "notes": "rigid, as built"})).status(), 200);
    assert_eq!(ids("as%20built"), vec![other]);

    // The report: HTML with the test's facts, the finding and its figures.
    let run_id = j["run_id"].as_i64().unwrap();
    let r = s.get(&format!("/api/runs/{run_id}/report"));
    assert_eq!(r.status(), 200);
    assert!(r.headers()["content-type"].to_str().unwrap().starts_with("text/html"));
    let page = r.text().unwrap();
    for want in [
        "hexbench test report: run",
        "A. Tester",
        "bracket loose at 11 Hz",
        "config 1 report",
        "loose_part",
        "Bench parameters",
        "excitation.end_hz",
        "z over cmd_z, magnitude",
        "@page { size: A4",
    ] {
        assert!(page.contains(want), "the report lacks {want:?}");
    }
    // The finding's row with the frequency the API reports, and a marker in the figures.
    let f = s.get_json(&format!("/api/runs/{run_id}/findings"));
    let hz = f[0]["frequency_hz"].as_f64().unwrap();
    assert!(page.contains(&format!("<td>{hz:.3}</td>")), "the report lacks the finding at {hz:.3} Hz");
    assert!(page.matches("class=\"finding-marker\"").count() >= 2, "finding markers in the figures");
    assert!(page.matches("<svg").count() >= 4, "magnitude and ratio figures");
    assert!(!page.contains("<b>&</b>"), "notes are escaped");
    assert_eq!(s.get("/api/runs/999999/report").status(), 404);
    assert_eq!(s.get("/api/runs/abc/report").status(), 404, "a path id that is not a run id is no run, as on every route");
}
