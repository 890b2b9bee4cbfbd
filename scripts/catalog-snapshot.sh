#!/usr/bin/env bash
# Snapshot every catalog output of a hexbench build, to compare two builds bit for bit
# (a refactor must keep them all).
#
#   scripts/catalog-snapshot.sh BIN OUT [CASE_DIR...]
#   diff -r OUT_BEFORE OUT_AFTER        # no output: the builds agree bit for bit
#
# For each case file (default: tests/faults and tests/faults-pending) it runs
# `BIN run CASE --report --out` and keeps, under OUT/<case>/:
#   summary.json  the printed summary without its `timing` and `software_version`
#   report.json   the full analysis report (every curve the verdict rests on)
#   recordings.sha256  the SHA-256 of the run's and baseline's CSV recordings (every sample)
# Cases run two at a time (`JOBS` overrides).
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: $0 BIN OUT [CASE_DIR...]" >&2; exit 2; }
bin=$(realpath "$1"); out=$2; shift 2
dirs=("$@"); [ ${#dirs[@]} -gt 0 ] || dirs=(tests/faults tests/faults-pending)
mkdir -p "$out"; out=$(realpath "$out")
export bin out
one() {
    case_file=$1; name=$(basename "$case_file" .json); dir="$out/$name"; tmp=$(mktemp -d)
    mkdir -p "$dir"
    if "$bin" run "$case_file" --report "$tmp/report.json" --out "$tmp/rec" > "$tmp/summary.json" 2> "$tmp/stderr"; then
        python3 - "$tmp/summary.json" > "$dir/summary.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
for k in ("timing", "software_version"):
    s.pop(k, None)
print(json.dumps(s, indent=1, sort_keys=True))
PY
        [ -f "$tmp/report.json" ] && cp "$tmp/report.json" "$dir/report.json"
        (cd "$tmp/rec" && sha256sum *.csv) > "$dir/recordings.sha256"
    else
        echo "exit $?" > "$dir/failed"; cat "$tmp/stderr" >> "$dir/failed"
    fi
    rm -rf "$tmp"
    echo "$name" >&2
}
export -f one
find "${dirs[@]}" -maxdepth 1 -name '*.json' | sort | xargs -P "${JOBS:-2}" -I{} bash -c 'one "$@"' _ {}
echo "snapshot of $(ls "$out" | wc -l) cases in $out" >&2
