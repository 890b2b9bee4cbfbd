#!/usr/bin/env bash
# Memory of large signal reads (issue 19): starts `hexbench serve` on a temporary database,
# runs one 1200 s sweep (seed 001's config 1 stretched: 1.2 M samples per channel), then
# reads its full-rate signals as CSV once, twice at once, and as JSON, printing the server's
# resident (VmRSS) and peak (VmHWM) memory after each.
#   scripts/read-memory.sh [BIN]   (default: target/release/hexbench)
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${1:-target/release/hexbench}
D=$(mktemp -d)
trap 'kill $PID 2>/dev/null || true; rm -rf "$D"' EXIT
"$BIN" serve --addr 127.0.0.1:0 --db "$D/h.db" --sim-benches 1 > "$D/out" 2>/dev/null &
PID=$!
for _ in $(seq 100); do grep -q listening "$D/out" 2>/dev/null && break; sleep 0.1; done
BASE=$(sed -n 's/^listening on //p' "$D/out")
"$BIN" catalog show seed001-config1 | python3 -c 'import json,sys; j=json.load(sys.stdin); j["excitation"]["duration_s"]=1200.0; print(json.dumps({"job": j}))' > "$D/job.json"
ID=$(curl -sf -H 'content-type: application/json' -d @"$D/job.json" "$BASE/api/jobs" | python3 -c 'import json,sys; print(json.load(sys.stdin)["id"])')
while :; do
  S=$(curl -sf "$BASE/api/jobs/$ID" | python3 -c 'import json,sys; j=json.load(sys.stdin); print(j["state"], j.get("run_id"))')
  case "$S" in succeeded*|failed*|cancelled*) break ;; esac
  sleep 1
done
RUN=${S#* }
mem() { awk '/VmRSS|VmHWM/ {printf "%s %d MB  ", $1, $2 / 1024}' "/proc/$PID/status"; echo; }
echo "after the job ($S):           $(mem)"
curl -sf -o "$D/a.csv" "$BASE/api/runs/$RUN/signals?format=csv"
echo "after one CSV read ($(($(stat -c %s "$D/a.csv") / 1000000)) MB): $(mem)"
curl -sf -o "$D/b.csv" "$BASE/api/runs/$RUN/signals?format=csv" & curl -sf -o "$D/c.csv" "$BASE/api/runs/$RUN/signals?format=csv" & wait %2 %3
echo "after two CSV reads at once:  $(mem)"
curl -sf -o "$D/d.json" "$BASE/api/runs/$RUN/signals"
echo "after one JSON read ($(($(stat -c %s "$D/d.json") / 1000000)) MB): $(mem)"
cmp -s "$D/a.csv" "$D/b.csv" && echo "the reads are identical"
