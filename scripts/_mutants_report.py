"""Summarises cargo-mutants runs and checks every survivor against docs/testing.md.

Usage: ``python3 scripts/_mutants_report.py OUT_DIR [OUT_DIR ...] DOCS_FILE`` (called by
``scripts/mutants.sh``). A survivor is accepted when its description, with the line and
column numbers removed (they move with every edit), appears in DOCS_FILE's table of
equivalent mutants. A mutant missed by one pass but caught by another (same file, line and
column: the passes run on one tree) is caught: code under ``#[cfg(not(feature = "std"))]``
is not even compiled by the std pass, and the other way round. Exits 1 while any survivor
is neither caught nor listed.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

KINDS = ("caught", "missed", "timeout", "unviable")
POSITION = re.compile(r":\d+:\d+:")


def normalise(line: str) -> str:
    """``file:12:5: replace x with y`` -> ``file: replace x with y``."""
    return POSITION.sub(":", line.strip(), count=1)


def main(argv: list[str]) -> int:
    *outs, docs = argv
    listed = Path(docs).read_text(encoding="utf-8")
    missed: list[str] = []
    caught_anywhere: set[str] = set()
    for out in outs:
        base = Path(out) / "mutants.out"
        if not base.is_dir():
            print(f"{out}: no results (cargo-mutants did not run)")
            return 1
        counts = {}
        for kind in KINDS:
            path = base / f"{kind}.txt"
            lines = path.read_text(encoding="utf-8").splitlines() if path.exists() else []
            counts[kind] = len(lines)
            # A timeout fails the suite (the mutant made a test hang), so it counts as caught.
            if kind in ("caught", "timeout"):
                caught_anywhere.update(line.strip() for line in lines)
            elif kind == "missed":
                missed += [line.strip() for line in lines]
        caught = counts["caught"] + counts["timeout"]
        viable = caught + counts["missed"]
        print(
            f"{out}: {caught} of {viable} viable mutants caught"
            f" ({counts['timeout']} of them by a timeout; {counts['missed']} missed,"
            f" {counts['unviable']} unviable)"
        )
    unexplained = [
        m
        for m in dict.fromkeys(missed)
        if m not in caught_anywhere and f"`{normalise(m)}`" not in listed
    ]
    for m in unexplained:
        print(f"not caught and not listed in {docs}: {m}")
    return 1 if unexplained else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
