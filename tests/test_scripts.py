"""The evidence scripts in scripts/ run, and the harmonic-count rule still picks the default."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import exoctl
from conftest import REPO
from exoctl.reference import DEFAULT_HARMONICS

SCRIPTS = REPO / "scripts"


def _run(script: str, *args: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(SCRIPTS / script), *args],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    return proc.stdout


def test_fit_reference_rule_selects_the_default_harmonics() -> None:
    out = _run("fit_reference.py")
    rows = [line.split() for line in out.splitlines() if line.split()[:1] == ["12"]]
    # H = 12: hip max residual 0.2987 deg, knee 0.2060 deg (the numbers in the docstring)
    assert rows and rows[0][1] == "hip" and rows[0][5] == "0.2987"
    assert f"both joints: {DEFAULT_HARMONICS} " in out


def test_sweep_memory_prints_one_line_per_length() -> None:
    out = _run("sweep_memory.py", "--plant", "discrete", "--lengths", "1", "100")
    lines = [line.split() for line in out.splitlines() if line.startswith("L=")]
    assert [line[0] for line in lines] == ["L=1", "L=100"]
    assert all(line[1] == "no" and len(line) == 12 for line in lines)


def test_sweep_variants_covers_both_readings() -> None:
    out = _run("sweep_variants.py", "--plant", "continuous")
    for case in ("fractional_at=next", "fractional_at=current", "law=consistent", "law=literal"):
        assert case in out


def test_sweep_gaps_measures_every_gap_filler() -> None:
    out = _run("sweep_gaps.py", "--plant", "discrete")
    for section in ("reaching rate q_c", "terminal exponent alpha", "initial error", "k = step"):
        assert section in out
    assert "csmc q_c=50.0" in out and "afoftsmc k=seconds" in out


def test_sweep_memory_rule_picks_the_default() -> None:
    out = _run("sweep_memory.py", "--plant", "continuous")
    default = exoctl.controller_defaults("afoftsmc")["memory"]
    assert f"rule (longest L within 10x the L=1 floor): L = {default}" in out


def test_mutants_report_fails_on_an_unlisted_survivor(tmp_path) -> None:
    out = tmp_path / "run" / "mutants.out"
    out.mkdir(parents=True)
    survivor = (
        "crates/exo-core/src/limits.rs:64:9: replace ActuatorLimits::is_none -> bool with false"
    )
    (out / "caught.txt").write_text("a.rs:1:1: replace x with y\n", encoding="utf-8")
    (out / "timeout.txt").write_text("a.rs:2:1: replace x with z\n", encoding="utf-8")
    (out / "missed.txt").write_text(survivor + "\n", encoding="utf-8")
    docs = tmp_path / "testing.md"
    docs.write_text("| mutant | why |\n", encoding="utf-8")

    def report() -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [sys.executable, str(SCRIPTS / "_mutants_report.py"), str(out.parent), str(docs)],
            capture_output=True,
            text=True,
        )

    proc = report()
    assert proc.returncode == 1
    assert (
        "2 of 3 viable mutants caught (1 of them by a timeout; 1 missed, 0 unviable)" in proc.stdout
    )
    # Listed without its line and column (they move with every edit): accepted.
    listed = "crates/exo-core/src/limits.rs: replace ActuatorLimits::is_none -> bool with false"
    docs.write_text(f"| `{listed}` | equivalent because ... |\n", encoding="utf-8")
    assert report().returncode == 0


def test_mutants_report_counts_a_mutant_caught_by_the_other_pass(tmp_path) -> None:
    # The std pass does not compile the no_std backend (and the other way round): a mutant
    # there is missed by one pass and caught by the other, at the same line and column.
    std, no_std = tmp_path / "std" / "mutants.out", tmp_path / "no-std" / "mutants.out"
    libm_exp = "crates/exo-core/src/math.rs:68:9: replace backend::exp -> f64 with 0.0"
    std_exp = "crates/exo-core/src/math.rs:23:9: replace backend::exp -> f64 with 0.0"
    for out, caught, missed in ((std, std_exp, libm_exp), (no_std, libm_exp, std_exp)):
        out.mkdir(parents=True)
        (out / "caught.txt").write_text(caught + "\n", encoding="utf-8")
        (out / "missed.txt").write_text(missed + "\n", encoding="utf-8")
    docs = tmp_path / "testing.md"
    docs.write_text("| mutant | why |\n", encoding="utf-8")

    def report(*outs: Path) -> subprocess.CompletedProcess[str]:
        args = [str(o.parent) for o in outs]
        return subprocess.run(
            [sys.executable, str(SCRIPTS / "_mutants_report.py"), *args, str(docs)],
            capture_output=True,
            text=True,
        )

    assert report(std, no_std).returncode == 0
    # Alone, each pass leaves the other backend's mutant unexplained; the same description
    # at another line does not count as caught.
    alone = report(std)
    assert alone.returncode == 1
    assert f"not caught and not listed in {docs}: {libm_exp}" in alone.stdout
