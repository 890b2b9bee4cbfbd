#!/usr/bin/env python3
"""Key-level difference of two catalog snapshots (scripts/catalog-snapshot.sh BIN OUT).

    scripts/snapshot-diff.py OLD_SNAPSHOT NEW_SNAPSHOT

Prints, for every JSON key path that differs, how many times it differs over all cases
(`(added)` / `(removed)` for keys only one side has), and every non-JSON file that differs
(the SHA-256 lists of the recorded samples). Exit code 0 when the snapshots are identical,
1 otherwise: a deliberate detection change shows which outputs it moved, and only those.
"""
import collections
import json
import os
import sys


def walk(a, b, path, out):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a:
                out[f"{path}.{k}(added)"] += 1
            elif k not in b:
                out[f"{path}.{k}(removed)"] += 1
            else:
                walk(a[k], b[k], f"{path}.{k}", out)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out[f"{path}[len]"] += 1
            return
        for x, y in zip(a, b):
            walk(x, y, f"{path}[]", out)
    elif a != b:
        out[path] += 1


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    old, new = sys.argv[1:]
    paths, files = collections.Counter(), []
    for case in sorted(set(os.listdir(old)) | set(os.listdir(new))):
        names = set(os.listdir(os.path.join(old, case))) if os.path.isdir(os.path.join(old, case)) else set()
        names |= set(os.listdir(os.path.join(new, case))) if os.path.isdir(os.path.join(new, case)) else set()
        for f in sorted(names):
            pa, pb = os.path.join(old, case, f), os.path.join(new, case, f)
            if not (os.path.exists(pa) and os.path.exists(pb)):
                files.append(f"{case}/{f} (only in {'new' if os.path.exists(pb) else 'old'})")
                continue
            a, b = open(pa, "rb").read(), open(pb, "rb").read()
            if a == b:
                continue
            if f.endswith(".json"):
                walk(json.loads(a), json.loads(b), f, paths)
            else:
                files.append(f"{case}/{f}")
    for p, n in sorted(paths.items()):
        print(f"{n:5} {p}")
    for f in files:
        print(f"differs: {f}")
    if not paths and not files:
        print("IDENTICAL")
    sys.exit(0 if not paths and not files else 1)


if __name__ == "__main__":
    main()
