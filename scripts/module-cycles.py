#!/usr/bin/env python3
"""Import cycles between the modules (files) of a crate.

    scripts/module-cycles.py server/src [--tests]

A module is one file (`foo.rs` or `foo/mod.rs`). Module A depends on module B when A names
an item of B through a path (`use crate::b::x`, `crate::b::x(..)`, `super::x`, or a module
brought into scope by a `use` and named as `b::x`). A parent declaring and re-exporting its
own children is ownership, not a dependency, so edges from a module to its descendants are
left out; a child naming its parent's items (`super::AppState`) is a dependency. Test code
(`#[cfg(test)]` items) is left out unless `--tests`. Prints each strongly connected group of
more than one module and exits 1 when there is one.
"""

import re
import sys
from pathlib import Path


def strip(text: str, keep_tests: bool) -> str:
    """Drops comments, string contents and (unless keep_tests) `#[cfg(test)]` items."""
    text = re.sub(r"//[^\n]*", "", text)
    text = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    text = re.sub(r'r#*"(?:.|\n)*?"#*', '""', text)
    text = re.sub(r'"(?:\\.|[^"\\])*"', '""', text)
    if keep_tests:
        return text
    out, i = [], 0
    for m in re.finditer(r"#\[cfg\(test\)\]", text):
        if m.start() < i:
            continue
        out.append(text[i : m.start()])
        j = m.end()
        # The item ends at its matching closing brace, or at a `;` before any brace.
        depth, k = 0, j
        while k < len(text):
            c = text[k]
            if c == "{":
                depth += 1
            elif c == "}":
                depth -= 1
                if depth == 0:
                    k += 1
                    break
            elif c == ";" and depth == 0:
                k += 1
                break
            k += 1
        i = k
    out.append(text[i:])
    return "".join(out)


def module_of(root: Path, f: Path) -> tuple:
    rel = f.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] in ("mod", "lib", "main"):
        parts = parts[:-1]
    return tuple(parts)


def expand_use(tree: str, prefix: list) -> list:
    """Paths of a use tree (`a::{b, c::{d}}`), without `as` renames; `self` stands for the prefix."""
    tree = tree.strip()
    out = []
    depth, start, parts = 0, 0, []
    for k, c in enumerate(tree):
        if c == "{":
            depth += 1
        elif c == "}":
            depth -= 1
        elif c == "," and depth == 0:
            parts.append(tree[start:k])
            start = k + 1
    parts.append(tree[start:])
    if len(parts) > 1:
        for p in parts:
            out += expand_use(p, prefix)
        return out
    b = tree.find("{")
    if b >= 0:
        head = [s for s in tree[:b].split("::") if s.strip()]
        return expand_use(tree[b + 1 : tree.rfind("}")], prefix + [h.strip() for h in head])
    tree = re.split(r"\s+as\s+", tree)[0].strip()
    if not tree:
        return []
    segs = [s.strip() for s in tree.split("::")]
    if segs == ["self"]:
        return [prefix]
    return [prefix + segs]


def main() -> int:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    keep_tests = "--tests" in sys.argv
    root = Path(args[0] if args else "server/src")
    files = sorted(root.rglob("*.rs"))
    mods = {module_of(root, f): f for f in files}

    def resolve(me: tuple, path: list):
        """The module (a key of `mods`) that a path names, or None outside the crate."""
        if not path:
            return None
        if path[0] == "crate":
            base, rest = (), path[1:]
        elif path[0] in ("super", "self"):
            base = me
            rest = path
            while rest and rest[0] in ("super", "self"):
                if rest[0] == "super":
                    base = base[:-1]
                rest = rest[1:]
        else:
            return None
        best = base if base in mods else None
        cur = base
        for s in rest:
            cur = cur + (s,)
            if cur in mods:
                best = cur
            else:
                break
        return best

    edges = {m: set() for m in mods}
    for m, f in mods.items():
        text = strip(f.read_text(), keep_tests)
        paths = []
        aliases = {}
        for u in re.finditer(r"\buse\s+([^;]+);", text):
            for p in expand_use(u.group(1), []):
                paths.append(p)
                target = resolve(m, p)
                # A `use` that names a module itself (`use crate::store;`) brings it into scope.
                if target is not None and p[-1] not in ("self", "super", "crate") and target[-1:] == (p[-1],):
                    aliases[p[-1]] = list(target)
                elif target is not None and p[-1] == "self":
                    aliases[p[-2]] = list(target)
        for p in re.finditer(r"\b(?:crate|super|self)(?:::\w+)+", text):
            paths.append(p.group(0).split("::"))
        # Paths through a module brought into scope by a `use` (`store::library::x`).
        for name, target in aliases.items():
            for p in re.finditer(rf"(?<![:\w]){re.escape(name)}((?:::\w+)+)", text):
                paths.append(["crate"] + target + p.group(1).split("::")[1:])
        # Child modules named from the file itself (`jobs::router()` in http/mod.rs).
        for p in re.finditer(r"(?<![:\w])(\w+)((?:::\w+)+)", text):
            if m + (p.group(1),) in mods:
                paths.append(["self", p.group(1)] + p.group(2).split("::")[1:])
        for p in paths:
            t = resolve(m, p)
            if t is None or t == m:
                continue
            if t[: len(m)] == m:  # a descendant: ownership
                continue
            edges[m].add(t)

    # Tarjan's strongly connected components.
    index, low, stack, on, sccs = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            sccs.append(comp)

    sys.setrecursionlimit(10000)
    for v in mods:
        if v not in index:
            visit(v)
    name = lambda m: "::".join(m) or "crate"
    cycles = [c for c in sccs if len(c) > 1]
    for c in cycles:
        group = sorted(c)
        print("cycle: " + ", ".join(name(m) for m in group))
        for a in group:
            for b in sorted(edges[a]):
                if b in c:
                    print(f"    {name(a)} -> {name(b)}")
    if not cycles:
        print(f"no import cycle among {len(mods)} modules of {root}")
    return 1 if cycles else 0


if __name__ == "__main__":
    sys.exit(main())
