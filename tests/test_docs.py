"""The numbers the README quotes are the ones `exoctl paper` prints."""

from __future__ import annotations

import subprocess
import sys

import pytest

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


def _python_blocks(text: str) -> list[str]:
    blocks, inside, current = [], False, []
    for line in text.splitlines():
        if line.strip() == "```python":
            inside, current = True, []
        elif inside and line.strip() == "```":
            inside = False
            blocks.append("\n".join(current))
        elif inside:
            current.append(line)
    return blocks


def test_plants_doc_examples_run(tmp_path, monkeypatch) -> None:
    # The "bring your own simulator" page runs as written, in one module namespace (its
    # registry example names `module:function`, so the module must be importable).
    import importlib

    from exoctl import plants

    code = "\n\n".join(_python_blocks((REPO / "docs" / "plants.md").read_text(encoding="utf-8")))
    assert "class DampedLeg" in code and "plants.register" in code
    (tmp_path / "doc_plants_example.py").write_text(code, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        module = importlib.import_module("doc_plants_example")
        assert module.res.n_steps == 500
    finally:
        plants._REGISTRY.pop("damped-leg", None)
        sys.modules.pop("doc_plants_example", None)


def test_reliability_limits_table_is_the_limits_study() -> None:
    pytest.importorskip("pyarrow")
    pytest.importorskip("pandas")
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "sweep_limits.py")],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    table = proc.stdout.strip()
    assert table.count("\n") == 10, table  # header, rule, 3 controllers x 3 profiles
    for doc in ("reliability.md", "studies.md"):
        text = (REPO / "docs" / doc).read_text(encoding="utf-8")
        assert table in text, f"docs/{doc} is stale: rerun scripts/sweep_limits.py"


def test_realism_table_is_what_the_script_prints() -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "realism_table.py")],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    doc = (REPO / "docs" / "realism.md").read_text(encoding="utf-8")
    blocks = proc.stdout.strip().split("\n\n")
    assert len(blocks) == 2 and blocks[1].count("\n") >= 30, blocks
    for block in blocks:
        assert block in doc, "docs/realism.md is stale: rerun scripts/realism_table.py"


def test_rl_doc_examples_run(capsys) -> None:
    # docs/rl.md runs as written, its blocks in one namespace (the later ones use the
    # imports of the first).
    import pytest

    pytest.importorskip("gymnasium")
    code = "\n\n".join(_python_blocks((REPO / "docs" / "rl.md").read_text(encoding="utf-8")))
    assert "residual_to" in code and "make_vec" in code
    namespace: dict[str, object] = {}
    exec(compile(code, "docs/rl.md", "exec"), namespace)
    assert namespace["obs"].shape == (64, 12)
    assert "return" in capsys.readouterr().out
