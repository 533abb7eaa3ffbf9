"""The numbers the README quotes are the ones `exoctl paper` prints."""

from __future__ import annotations

import subprocess
import sys

from conftest import REPO


def test_readme_table_is_what_exoctl_paper_prints(tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", "paper", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        check=True,
    )
    table = proc.stdout.strip().split("\n\n")[0].strip()
    readme = (REPO / "README.md").read_text(encoding="utf-8")
    assert table.count("\n") == 8, table
    assert table in readme, "README's Table 1 block is stale: rerun `exoctl paper`"


def test_reliability_tables_are_what_the_script_prints() -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bad_inputs.py")],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    doc = (REPO / "docs" / "reliability.md").read_text(encoding="utf-8")
    tables = proc.stdout.strip().split("\n\n")
    assert len(tables) == 3
    for table in tables:
        assert table in doc, "docs/reliability.md is stale: rerun scripts/bad_inputs.py"
