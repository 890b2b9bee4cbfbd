#!/usr/bin/env bash
# Mutation testing of the detector (issue 24): cargo-mutants on analysis's detection stages
# (analysis/src/detect), the resonance fit (resonance.rs) and the onset model (onset.rs), with
# analysis's unit and integration tests as the oracle. It runs in a scratch clone of HEAD,
# in place (one build tree, no copy per mutant), without debug info (faster links).
#
# usage: scripts/mutants.sh [SHARD] [OUT]
#   SHARD  round-robin sample, default 0/20 (the README's figures); "all" for every mutant
#   OUT    where mutants.out goes, default ./mutants-<shard>
set -euo pipefail
shard=${1:-0/20}
out=${2:-$PWD/mutants-${shard//\//-}}
repo=$(cd "$(dirname "$0")" && git rev-parse --show-toplevel)
command -v cargo-mutants > /dev/null || cargo install cargo-mutants --version 27.1.0 --locked
work=$(mktemp -d)/hexbench
git clone -q "$repo" "$work"
args=(-p hexbench-analysis --file 'analysis/src/detect/**' --file analysis/src/resonance.rs
    --file analysis/src/onset.rs --in-place --timeout 120)
[ "$shard" = all ] || args+=(--sharding round-robin --shard "$shard")
mkdir -p "$out"
rc=0
(cd "$work" && CARGO_PROFILE_DEV_DEBUG=0 cargo mutants "${args[@]}" -o "$out") || rc=$?
# cargo-mutants: 0 all caught, 2 some missed, 3 some timed out; anything else is an error.
case $rc in 0 | 2 | 3) ;; *) exit "$rc" ;; esac
for k in caught missed timeout unviable; do
    printf '%-9s %s\n' "$k" "$(wc -l < "$out/mutants.out/$k.txt")"
done
rm -rf "$(dirname "$work")"
