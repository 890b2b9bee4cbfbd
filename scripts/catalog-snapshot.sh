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
#
# REPORT_DROP_KEYS="k1 k2" (or comma-separated) drops those top-level keys from each
# report.json and leaves every other byte as the binary wrote it, so a build whose report
# gained a field compares bit for bit on the rest with a snapshot made before it:
#   REPORT_DROP_KEYS=rejected scripts/catalog-snapshot.sh target/release/hexbench /tmp/snap
#   diff -r /work/snapshots/base /tmp/snap      # (a key the report lacks is no change)
set -euo pipefail
[ $# -ge 2 ] || { echo "usage: $0 BIN OUT [CASE_DIR...]" >&2; exit 2; }
bin=$(realpath "$1"); out=$2; shift 2
dirs=("$@"); [ ${#dirs[@]} -gt 0 ] || dirs=(tests/faults tests/faults-pending)
mkdir -p "$out"; out=$(realpath "$out")
export bin out REPORT_DROP_KEYS="${REPORT_DROP_KEYS:-}"
# Copies report $1 to $2 without the top-level keys in REPORT_DROP_KEYS, byte for byte
# otherwise (the object is walked value by value; nothing is re-serialised; the members left
# are joined by "," as in the compact JSON hexbench writes).
strip_report() {
    [ -n "$REPORT_DROP_KEYS" ] || { cp "$1" "$2"; return; }
    python3 - "$1" "$2" <<'PY'
import json, os, re, sys
drop = set(k for k in re.split(r"[\s,]+", os.environ.get("REPORT_DROP_KEYS", "")) if k)
text = open(sys.argv[1], encoding="utf-8", newline="").read()
dec, ws = json.JSONDecoder(), re.compile(r"\s*")
def skip(i):
    return ws.match(text, i).end()
i = skip(0)
assert text[i] == "{", "report is not a JSON object"
kept, spans, i = [], [], skip(i + 1)
first = i
while text[i] != "}":
    start = i
    key, i = dec.raw_decode(text, i)
    i = skip(i)
    assert text[i] == ":"
    _, i = dec.raw_decode(text, skip(i + 1))
    spans.append(text[start:i])
    if key not in drop:
        kept.append(text[start:i])
    i = skip(i)
    if text[i] == ",":
        i = skip(i + 1)
out = text if len(kept) == len(spans) else text[:first] + ",".join(kept) + text[i:]
open(sys.argv[2], "w", encoding="utf-8", newline="").write(out)
PY
}
export -f strip_report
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
        [ -f "$tmp/report.json" ] && strip_report "$tmp/report.json" "$dir/report.json"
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
