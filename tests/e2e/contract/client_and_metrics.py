"""The OpenAPI document, a generated client and the metrics, each read by a third-party tool.

Usage: client_and_metrics.py BASE_URL WORKDIR

1. openapi-spec-validator validates the served document: 0 errors.
2. openapi-python-client generates a client from it; the client submits a short job, follows it
   to the end and reads its findings.
3. prometheus_client's OpenMetrics parser reads /metrics: histograms with _bucket/_sum/_count,
   the request counter labelled by method, route and status, job counters by kind and outcome.
Prints a JSON summary; exits non-zero on any failure.
"""

import importlib
import json
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

base, work = sys.argv[1].rstrip("/"), Path(sys.argv[2])
work.mkdir(parents=True, exist_ok=True)
summary = {}

# 1. The validator.
doc = json.load(urllib.request.urlopen(f"{base}/api/openapi.json"))
from openapi_spec_validator.validation import OpenAPIV31SpecValidator

errors = [str(e).splitlines()[0] for e in OpenAPIV31SpecValidator(doc).iter_errors()]
summary["validator_errors"] = len(errors)
assert not errors, f"openapi-spec-validator: {len(errors)} errors, first: {errors[:3]}"

# 2. The generated client.
spec = work / "openapi.json"
spec.write_text(json.dumps(doc))
out = work / "client"
gen = subprocess.run(
    [sys.executable, "-m", "openapi_python_client", "generate", "--path", str(spec), "--output-path", str(out), "--meta", "none", "--overwrite"],
    capture_output=True, text=True)
assert gen.returncode == 0, f"openapi-python-client failed:\n{gen.stdout}\n{gen.stderr}"
warnings = [l for l in (gen.stdout + gen.stderr).splitlines() if "Warning" in l or "Unable" in l]
summary["generator_warnings"] = warnings
sys.path.insert(0, str(work))
client_pkg = importlib.import_module("client")
from client.api.jobs import jobs_create, jobs_get_job
from client.api.runs import runs_findings
from client.models import CreateJob

job = {
    "version": 1,
    "bench": {"model": "pneumatic"},
    "payload": {"mass_kg": 20.0, "loose_parts": [{
        "mass_kg": 0.5, "position_m": [0.0, 0.0, 0.07],
        "freq_hz": {"x": 60, "y": 60, "z": 11, "roll": 60, "pitch": 60, "yaw": 60},
        "damping_ratio": 0.02}]},
    "excitation": {"type": "sweep", "dofs": {"z": 1.0}, "law": "linear", "start_hz": 6, "end_hz": 16,
                   "duration_s": 12, "amplitude": {"displacement": 0.001}, "fade_in_s": 1, "fade_out_s": 1},
    "seed": 7,
}
c = client_pkg.Client(base_url=base, raise_on_unexpected_status=True)
created = jobs_create.sync_detailed(client=c, body=CreateJob.from_dict({"job": job}))
assert created.status_code == 201, (created.status_code, created.content)
job_id = created.parsed.id
deadline = time.time() + 240
while True:
    row = jobs_get_job.sync(id=job_id, client=c)
    state = str(getattr(row.state, "value", row.state))
    if state in ("succeeded", "failed", "cancelled"):
        break
    assert time.time() < deadline, f"job {job_id} still {state}"
    time.sleep(0.5)
assert state == "succeeded", (state, row.to_dict())
verdict = str(getattr(row.verdict, "value", row.verdict))
findings = runs_findings.sync(id=row.run_id, client=c)
assert isinstance(findings, list), findings
freqs = [f.frequency_hz for f in findings]
summary.update(job_id=job_id, verdict=verdict, findings_hz=freqs)
assert verdict == "loose_part" and any(abs(f - 11.0) < 0.5 for f in freqs), summary

# 3. The metrics, read by the Prometheus project's own parser.
from prometheus_client.openmetrics.parser import text_string_to_metric_families

resp = urllib.request.urlopen(f"{base}/metrics")
ctype = resp.headers.get("content-type", "")
assert ctype.startswith("application/openmetrics-text"), ctype
families = {f.name: f for f in text_string_to_metric_families(resp.read().decode())}
summary["metric_families"] = sorted(families)


def samples(name, suffix=""):
    return [s for s in families[name].samples if s.name == name + suffix]


for h in ("hexbench_http_request_duration_seconds", "hexbench_job_duration_seconds"):
    assert families[h].type == "histogram", (h, families[h].type)
    assert samples(h, "_bucket") and samples(h, "_sum") and samples(h, "_count"), h
req = families["hexbench_http_requests"]
assert req.type == "counter"
routes = {(s.labels["method"], s.labels["route"], s.labels["status"]) for s in req.samples if s.name.endswith("_total")}
assert ("POST", "/api/jobs", "201") in routes and ("GET", "/api/jobs/{id}", "200") in routes, routes
done = {(s.labels["kind"], s.labels["outcome"]): s.value for s in samples("hexbench_jobs_finished", "_total")}
assert done.get(("simulation", "succeeded")) == 1.0, done
count = {(s.labels["kind"], s.labels["outcome"]): s.value for s in samples("hexbench_job_duration_seconds", "_count")}
assert count.get(("simulation", "succeeded")) == 1.0, count
for g in ("hexbench_queue_depth", "hexbench_bench_slots_busy", "hexbench_bench_slots", "hexbench_runs_stored", "hexbench_store_bytes"):
    assert families[g].type == "gauge", g
assert families["hexbench_runs_stored"].samples[0].value >= 1
print(json.dumps(summary))
