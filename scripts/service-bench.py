#!/usr/bin/env python3
"""Throughput and memory of `hexbench serve` (issue 21 point 4), as a benchmark.

    scripts/service-bench.py [--bin target/release/hexbench] [--benches 2] [--jobs 20]
                             [--rounds 5] [--idle-s 10] [--case seed001-config1]

Starts `BIN serve --sim-benches BENCHES` on a fresh SQLite file in a temp folder, then for
each round submits JOBS copies of the catalog case at once (seed 001's config 1 by default:
the same job, so from the second on its rigid twin may be reused) and waits for all of them.
It prints per round:

- jobs/min: JOBS over the time from the first submission to the last job's end
  (`finished_at_ms` of the API's jobs; the queue then is never empty, so this is the
  service's throughput on its bench slots);
- the server's CPU time (user + system) per job, and the jobs/min that gives on 2 cores
  kept busy: on a machine that others load too, this figure does not depend on their load
  the way the wall time does;
- the resident memory (VmRSS) right after the round, and after IDLE_S seconds idle;
- the peak resident memory (sampled every 5 ms) during the round, above the idle memory
  at the round's start: with BENCHES jobs running at once, the cost of a running job is
  at most that divided by BENCHES.

`--regression` instead submits the whole catalog as one regression per round (`POST
/api/regressions {"cases": "all"}`: one case job per case on the bench slots) and prints its
wall time from submission to its job's end, the cases passed, and the CPU time and memory as
above.

`--study N` instead submits a study of N draws per round (`POST /api/studies {"draws": N,
"seed": round}`: one draw job per draw on the bench slots) and prints its wall time from
submission to its job's end, and the CPU time and memory as above; `hexbench study --draws N
--seed S --jobs BENCHES` is the same study in one process.

`--single` instead runs one job at a time (rounds of one, `--benches 1`), which measures what
one running job costs above the idle server. It exits 1 when a job does not succeed.
The server's log goes to the temp folder; nothing else is written.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request


def rss_kb(pid, key="VmRSS"):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return 0


class Sampler(threading.Thread):
    """Samples a process' VmRSS every 5 ms; `peak` is the highest seen since `reset`."""

    def __init__(self, pid):
        super().__init__(daemon=True)
        self.pid, self.peak, self.stop = pid, 0, False

    def reset(self):
        self.peak = rss_kb(self.pid)

    def run(self):
        while not self.stop:
            try:
                self.peak = max(self.peak, rss_kb(self.pid))
            except OSError:
                return
            time.sleep(0.005)


def cpu_s(pid):
    """User plus system CPU time of a process, in s."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def call(base, path, body=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(base + path, data=data, headers={"content-type": "application/json"})
    with urllib.request.urlopen(req, timeout=60) as r:
        return json.load(r)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bin", default="target/release/hexbench")
    ap.add_argument("--benches", type=int, default=2)
    ap.add_argument("--jobs", type=int, default=20)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--idle-s", type=float, default=10.0)
    ap.add_argument("--case", default="seed001-config1")
    ap.add_argument("--single", action="store_true", help="one job at a time on one bench slot")
    ap.add_argument("--regression", action="store_true", help="the whole catalog as one regression per round")
    ap.add_argument("--study", type=int, default=0, help="a study of this many draws per round")
    a = ap.parse_args()
    if a.single:
        a.benches, a.jobs = 1, 1
    job = None if a.regression or a.study else json.loads(subprocess.check_output([a.bin, "catalog", "show", a.case]))
    tmp = tempfile.TemporaryDirectory(prefix="hexbench-bench-")
    log = open(os.path.join(tmp.name, "serve.log"), "w")
    srv = subprocess.Popen(
        [a.bin, "serve", "--addr", "127.0.0.1:0", "--db", os.path.join(tmp.name, "h.db"), "--sim-benches", str(a.benches),
         "--queue-capacity", str(max(1024, a.study) if a.regression or a.study else max(64, a.jobs))],
        stdout=subprocess.PIPE, stderr=log, text=True)
    try:
        line = srv.stdout.readline()
        if not line.startswith("listening on "):
            sys.exit(f"serve did not start: {line!r}")
        base = line.split()[-1]
        time.sleep(0.5)
        sampler = Sampler(srv.pid)
        sampler.start()
        what = ("the whole catalog as one regression" if a.regression else f"a study of {a.study} draws" if a.study
                else f"{a.jobs} x {a.case}")
        print(f"{a.bin}: serve --sim-benches {a.benches}; {what} per round; RSS at start {rss_kb(srv.pid) / 1024:.1f} MB;"
              f" load average {os.getloadavg()[0]:.2f}")
        failed = 0
        if a.study:
            for r in range(1, a.rounds + 1):
                idle = rss_kb(srv.pid)
                sampler.reset()
                cpu0 = cpu_s(srv.pid)
                t0 = time.time()
                created = call(base, "/api/studies", {"draws": a.study, "seed": r})
                while True:
                    j = call(base, f"/api/jobs/{created['job_id']}")
                    if j["state"] in ("succeeded", "failed", "cancelled"):
                        break
                    time.sleep(0.1)
                wall = time.time() - t0
                st = call(base, f"/api/studies/{created['id']}")
                cpu = cpu_s(srv.pid) - cpu0
                failed += j["state"] != "succeeded"
                rep = st["report"]
                after = rss_kb(srv.pid)
                time.sleep(a.idle_s)
                later = rss_kb(srv.pid)
                print(f"round {r}: study of {st['draws_total']} draws (seed {r}) {j['state']} in {wall:.1f} s ({st['draws_done']} stored;"
                      f" FPR {rep['false_alarms']}/{rep['rigid_runs']}, found {rep['found']}/{rep['loose_parts']});"
                      f" CPU {cpu:.1f} s ({cpu / max(1, st['draws_total']):.2f} s per draw); RSS idle before {idle / 1024:.1f} MB,"
                      f" peak {sampler.peak / 1024:.1f} MB, after {after / 1024:.1f} MB, {a.idle_s:g} s later {later / 1024:.1f} MB;"
                      f" load average {os.getloadavg()[0]:.2f}", flush=True)
            sampler.stop = True
            sys.exit(1 if failed else 0)
        if a.regression:
            for r in range(1, a.rounds + 1):
                idle = rss_kb(srv.pid)
                sampler.reset()
                cpu0 = cpu_s(srv.pid)
                t0 = time.time()
                created = call(base, "/api/regressions", {"cases": "all"})
                while True:
                    j = call(base, f"/api/jobs/{created['job_id']}")
                    if j["state"] in ("succeeded", "failed", "cancelled"):
                        break
                    time.sleep(0.05)
                wall = time.time() - t0
                reg = call(base, f"/api/regressions/{created['id']}")
                cpu = cpu_s(srv.pid) - cpu0
                failed += j["state"] != "succeeded" or reg["cases_passed"] != reg["cases_total"]
                after = rss_kb(srv.pid)
                time.sleep(a.idle_s)
                later = rss_kb(srv.pid)
                print(f"round {r}: regression of {reg['cases_total']} cases {j['state']} in {wall:.1f} s, {reg['cases_passed']} passed;"
                      f" CPU {cpu:.1f} s; RSS idle before {idle / 1024:.1f} MB, peak {sampler.peak / 1024:.1f} MB,"
                      f" after {after / 1024:.1f} MB, {a.idle_s:g} s later {later / 1024:.1f} MB; load average {os.getloadavg()[0]:.2f}",
                      flush=True)
            sampler.stop = True
            sys.exit(1 if failed else 0)
        for r in range(1, a.rounds + 1):
            idle = rss_kb(srv.pid)
            sampler.reset()
            cpu0 = cpu_s(srv.pid)
            ids = [call(base, "/api/jobs", {"job": job})["id"] for _ in range(a.jobs)]
            while True:
                jobs = [call(base, f"/api/jobs/{i}") for i in ids]
                if all(j["state"] in ("succeeded", "failed", "cancelled") for j in jobs):
                    break
                time.sleep(0.02)
            after = rss_kb(srv.pid)
            cpu = cpu_s(srv.pid) - cpu0
            peak = sampler.peak
            failed += sum(j["state"] != "succeeded" for j in jobs)
            span_ms = max(j["finished_at_ms"] for j in jobs) - min(j["created_at_ms"] for j in jobs)
            time.sleep(a.idle_s)
            later = rss_kb(srv.pid)
            print(f"round {r}: {a.jobs} jobs in {span_ms / 1000:.2f} s = {a.jobs * 60000 / span_ms:.0f} jobs/min;"
                  f" CPU {cpu / a.jobs:.3f} s per job (2 cores fully used: {2 * 60 * a.jobs / cpu:.0f} jobs/min);"
                  f" RSS idle before {idle / 1024:.1f} MB, peak {peak / 1024:.1f} MB (+{(peak - idle) / 1024:.1f} MB),"
                  f" after {after / 1024:.1f} MB, {a.idle_s:g} s later {later / 1024:.1f} MB;"
                  f" load average {os.getloadavg()[0]:.2f}", flush=True)
        print(f"peak RSS of the whole run (VmHWM) {rss_kb(srv.pid, 'VmHWM') / 1024:.1f} MB; {a.rounds * a.jobs} jobs, {failed} not succeeded")
        sampler.stop = True
        sys.exit(1 if failed else 0)
    finally:
        srv.terminate()
        srv.wait(timeout=30)
        log.close()
        tmp.cleanup()


if __name__ == "__main__":
    main()
