"""The numbers the README quotes are the ones `exoctl paper` prints."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import subprocess
import sys
import tomllib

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
    # The accelerations, the paper-gains table, the tuned-gains table, the held-out table.
    blocks = proc.stdout.strip().split("\n\n")
    assert len(blocks) == 4 and all(b.count("\n") >= 30 for b in blocks[1:3]), blocks
    for block in blocks:
        assert block in doc, "docs/realism.md is stale: rerun scripts/realism_table.py"
    # The shipped gains reproduce the tune's own held-out scores (its "all" rows).
    shipped = json.loads(
        (REPO / "examples" / "tune" / "realistic.tuned.json").read_text(encoding="utf-8")
    )
    for controller, entry in shipped["controllers"].items():
        score = entry["heldout"]["tuned"]
        row = next(
            line.split(" | ")
            for line in blocks[3].splitlines()
            if line.startswith(f"| {controller.upper()} | tuned | all |")
        )
        assert row[3].startswith(f"{score['failed']}/{score['conditions']}")
        if score["hip_rmse"] is not None:
            assert row[4:6] == [f"{score['hip_rmse']:.2e}", f"{score['knee_rmse']:.2e}"]


def test_rl_doc_examples_run(capsys) -> None:
    # docs/rl.md runs as written, its blocks in one namespace (the later ones use the
    # imports of the first).
    pytest.importorskip("gymnasium")
    code = "\n\n".join(_python_blocks((REPO / "docs" / "rl.md").read_text(encoding="utf-8")))
    assert "residual_to" in code and "make_vec" in code
    namespace: dict[str, object] = {}
    exec(compile(code, "docs/rl.md", "exec"), namespace)
    assert namespace["obs"].shape == (64, 12)
    assert "return" in capsys.readouterr().out


# --------------------------------------------------------------------------- README snippets

#: A README block whose first line is ``# pip install "exoctl[a,b]"`` needs those extras.
_NEEDS = re.compile(r'^# pip install "exoctl\[([\w,]+)\]"')


def _readme_blocks() -> list[tuple[str, str]]:
    """(nearest heading, code) of every python block of the README, in order."""
    text = (REPO / "README.md").read_text(encoding="utf-8")
    heading, out, fence, current = "README", [], None, []
    for line in text.splitlines():
        if fence is None and line.startswith("```"):
            fence, current = line.strip(), []
        elif fence is not None and line.strip() == "```":
            if fence == "```python":
                out.append((heading, "\n".join(current)))
            fence = None
        elif fence is not None:
            current.append(line)
        elif line.startswith("#"):
            heading = line.lstrip("#").strip()
    return out


def _missing_requirement(extra: str) -> str | None:
    """Why `extra` is unavailable here (not an extra of pyproject.toml, or a package of it
    cannot be imported), or ``None`` if it is installed."""
    extras = tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))["project"][
        "optional-dependencies"
    ]
    if extra not in extras:
        return f"exoctl has no extra {extra!r} on this branch"
    for requirement in extras[extra]:
        name = re.split(r"[<>=!~\[ ;]", requirement, maxsplit=1)[0]
        if name.startswith("exoctl"):
            continue
        # Import names are the distribution names in lower case, except SALib's.
        module = name if name == "SALib" else name.lower().replace("-", "_")
        if importlib.util.find_spec(module) is None:
            return f"{requirement} is not installed"
    return None


_BLOCKS = _readme_blocks()


def test_readme_has_the_user_sections() -> None:
    headings = [h for h, _ in _BLOCKS]
    for section in ("OpenSim users", "pandas", "reinforcement-learning"):
        assert any(section in h for h in headings), f"README lacks a snippet under {section!r}"


@pytest.mark.parametrize(
    "heading, code", _BLOCKS, ids=[f"{i}-{h[:30]}" for i, (h, _) in enumerate(_BLOCKS)]
)
def test_readme_snippet_runs(heading: str, code: str, tmp_path, monkeypatch) -> None:
    # Each snippet runs on its own, as a reader pastes it, in an empty directory.
    needs = _NEEDS.match(code)
    for extra in needs.group(1).split(",") if needs else ():
        why = _missing_requirement(extra)
        if why is not None:
            if extra == "opensim" and os.environ.get("EXOCTL_REQUIRE_OPENSIM"):
                pytest.fail(f"EXOCTL_REQUIRE_OPENSIM is set but {why}")
            pytest.skip(f"README snippet under {heading!r} needs exoctl[{extra}]: {why}")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, f"README.md ({heading})", "exec"), {"__name__": "readme_snippet"})
