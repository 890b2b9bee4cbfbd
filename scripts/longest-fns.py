#!/usr/bin/env python3
"""The longest non-test Rust functions of the workspace.

    scripts/longest-fns.py [-n N] [--max LINES] [DIR...]

Lists the N longest functions (default 10) of the `.rs` files under DIR (default: the
workspace's crates, core sim analysis server), as `lines  path:line  name`: the lines from
the `fn` line to its closing brace. Test code is left out: `#[cfg(test)]` items, `#[test]`
functions and the `tests/` folders. With `--max LINES`, exits 1 when a function is longer.
"""

import argparse
import re
import sys
from pathlib import Path

FN = re.compile(r"^\s*(?:pub(?:\([^)]*\))?\s+)?(?:(?:const|async|unsafe|extern\s+\"[^\"]*\")\s+)*fn\s+(\w+)")


def blank_strings(line: str) -> str:
    """The line without comments, string and char literals (so braces in them do not count)."""
    line = re.sub(r'r#*"[^"]*"#*', '""', line)
    line = re.sub(r'"(?:\\.|[^"\\])*"', '""', line)
    line = re.sub(r"'(?:\\.|[^'\\])'", "' '", line)
    return line.split("//", 1)[0]


def functions(path: Path):
    """(name, first line, length) of every non-test function of a file."""
    lines = path.read_text(encoding="utf-8").splitlines()
    code = [blank_strings(l) for l in lines]
    # Multi-line raw strings and block comments: drop their inner lines.
    in_raw = False
    for i, l in enumerate(lines):
        if in_raw:
            code[i] = ""
            if re.search(r'"#+', l):
                in_raw = False
            continue
        if re.search(r'r#+"', l) and not re.search(r'r#+"[^"]*"#+', l):
            code[i] = code[i].split('r#', 1)[0]
            in_raw = True
    out = []
    i, test_attr = 0, False
    while i < len(code):
        l = code[i]
        if re.match(r"\s*#\[(cfg\(test\)|test|tokio::test)", l):
            test_attr = True
            i += 1
            continue
        m = FN.match(l)
        opens_item = test_attr and re.match(r"\s*(pub\s+)?(mod|fn|impl)\b", l)
        if m or opens_item:
            # Find the body: the first `{` (or a `;` first: a declaration without body).
            depth, j, started = 0, i, False
            while j < len(code):
                for ch in code[j]:
                    if ch == "{":
                        depth += 1
                        started = True
                    elif ch == "}":
                        depth -= 1
                    elif ch == ";" and not started:
                        break
                else:
                    if started and depth == 0:
                        break
                    j += 1
                    continue
                break
            if m and not test_attr and started:
                out.append((m.group(1), i + 1, j - i + 1))
                # Nested fns (closures are not fns) are counted inside their parent only.
            i = j + 1 if (test_attr or started) else i + 1
            test_attr = False
            continue
        if l.strip() and not l.strip().startswith("#["):
            test_attr = False
        i += 1
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("-n", type=int, default=10)
    ap.add_argument("--max", type=int)
    ap.add_argument("dirs", nargs="*", default=["core/src", "sim/src", "analysis/src", "server/src"])
    a = ap.parse_args()
    found = []
    for d in a.dirs:
        for p in sorted(Path(d).rglob("*.rs")):
            if "tests" in p.parts or "benches" in p.parts:
                continue
            found += [(n, p, line, length) for n, line, length in functions(p)]
    found.sort(key=lambda f: -f[3])
    for name, p, line, length in found[: a.n]:
        print(f"{length:5}  {p}:{line}  {name}")
    if a.max is not None:
        over = [f for f in found if f[3] > a.max]
        if over:
            print(f"{len(over)} function(s) over {a.max} lines", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
