#!/usr/bin/env python3
"""Checks that confirmation changed nothing but what it adds: two catalog snapshots
(scripts/catalog-snapshot.sh), one from a build before confirmation measurements (or with
`confirm: off`), one after, agree on every case once the second's confirmation is undone:
each finding's `confirmation` dropped, the `unconfirmed` findings put back among the findings
(by frequency), the warnings confirmation adds removed, the verdict and its confidence as they
were, and the summary's `confirmations` dropped.

    python3 scripts/confirmation-undo-compare.py BEFORE_DIR AFTER_DIR

Prints each case that differs otherwise (exit 1), and the cases confirmation touched."""
import json
import pathlib
import sys

ADDED_WARNINGS = ("not confirmed: ", "needed confirmation, but only ")


def undo_verdict(v, before):
    """The verdict object `v` (with `findings`, `unconfirmed`, `warnings`, `verdict`,
    `confidence`) as it was before confirmation; `before` gives the verdict and confidence.
    Nothing to undo without findings (a positioning job)."""
    if "findings" not in v:
        return False
    findings = v.get("findings", []) + v.pop("unconfirmed", [])
    for f in findings:
        f.pop("confirmation", None)
        f["warnings"] = [w for w in f.get("warnings", []) if not w.startswith(ADDED_WARNINGS)]
    findings.sort(key=lambda f: f["frequency_hz"])
    v["findings"] = findings
    v["warnings"] = [w for w in v.get("warnings", []) if "not confirmed by a second measurement" not in w]
    touched = (v.get("verdict"), v.get("confidence")) != (before.get("verdict"), before.get("confidence"))
    v["verdict"], v["confidence"] = before.get("verdict"), before.get("confidence")
    return touched


def main():
    if len(sys.argv) != 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    a, b = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
    bad, touched = [], []
    for case in sorted(p.name for p in a.iterdir() if p.is_dir()):
        sa, sb = json.loads((a / case / "summary.json").read_text()), json.loads((b / case / "summary.json").read_text())
        has_report = (a / case / "report.json").exists()  # not for a positioning job
        ra = json.loads((a / case / "report.json").read_text()) if has_report else {"verdict": {}}
        rb = json.loads((b / case / "report.json").read_text()) if has_report else {"verdict": {}}
        changed = "confirmations" in sb or any("confirmation" in f for f in sb.get("findings", [])) or bool(sb.get("unconfirmed"))
        sb.pop("confirmations", None)
        undo_verdict(sb, sa)
        undo_verdict(rb["verdict"], ra["verdict"])
        if changed:
            touched.append(case)
        same_rec = (a / case / "recordings.sha256").read_text() == (b / case / "recordings.sha256").read_text()
        if sa != sb or ra != rb or not same_rec:
            bad.append(case)
    print(f"{len(touched)} case(s) with confirmation measurements: {', '.join(touched) or 'none'}")
    if bad:
        print(f"differ beyond confirmation: {', '.join(bad)}")
        sys.exit(1)
    print("every case agrees once confirmation is undone")


if __name__ == "__main__":
    main()
