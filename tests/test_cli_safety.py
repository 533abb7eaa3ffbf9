"""`exoctl run`/`paper` when things go wrong: a run that stops (joint limit, divergence),
an output directory in use or holding files, SIGTERM, `--out ''`, a closed stdout."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import exoctl
from exoctl import LimitsSpec, Scenario, cli
from exoctl._io import OutputSet

LIMITED = Scenario.paper().replace(
    controller="ftsmc", params={"law": "literal"}, limits=LimitsSpec.exoskeleton()
)
QUICK = Scenario.paper().replace(controller="csmc", duration=0.05)


def _main(*argv: str) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = cli.main(list(argv))
    return status, out.getvalue(), err.getvalue()


def _scenario(tmp_path: Path, scenario: Scenario, name: str = "s.toml") -> Path:
    path = tmp_path / name
    scenario.save(path)
    return path


def _leftovers(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


# ----------------------------------------------------------------------------- safe stop


def test_joint_limit_stop_writes_partial_results_and_exits_4(tmp_path: Path) -> None:
    out = tmp_path / "out"
    status, stdout, stderr = _main("run", str(_scenario(tmp_path, LIMITED)), "--out", str(out))
    assert status == cli.EXIT_JOINT_LIMIT == 4
    # One line: controller, step, time, joint, value.
    assert stderr == (
        "exoctl: error: ftsmc: safe stop at step 186 (t = 0.186 s): knee angle -2.1090 rad "
        "is outside its allowed range\n"
    )
    assert "Traceback" not in stderr
    assert "ftsmc: partial run, stopped at step 186" in stdout
    series = np.loadtxt(out / "timeseries_ftsmc.csv", delimiter=",", skiprows=1)
    assert series.shape[0] == 186  # every step up to the stop
    (row,) = csv.DictReader((out / "metrics.csv").open())
    assert (row["steps"], row["partial"], row["stop_reason"]) == ("186", "true", "joint_limit")
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["partial"] is True
    entry = doc["results"]["ftsmc"]
    assert entry["partial"] is True and entry["steps"] == 186
    stop = entry["stop"]
    assert (stop["reason"], stop["step"], stop["joint"]) == ("joint_limit", 186, "knee")
    assert stop["t"] == pytest.approx(0.186) and stop["q"] == pytest.approx(-2.109, abs=1e-4)
    # The metrics are those of the samples kept.
    e = series[:, [5, 6]] - series[:, [1, 2]]  # q_ref - q
    assert float(row["knee_max"]) == pytest.approx(np.abs(e[:, 1]).max(), rel=1e-12)
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "partial"
    assert manifest["files"] == sorted(p.name for p in out.iterdir())


def test_divergence_writes_partial_results_and_exits_3(tmp_path: Path) -> None:
    diverging = QUICK.replace(duration=3.0, params={"c": [1e9, 1e9]})
    out = tmp_path / "out"
    status, _, stderr = _main("run", str(_scenario(tmp_path, diverging)), "--out", str(out))
    assert status == cli.EXIT_DIVERGED == 3
    assert stderr.startswith("exoctl: error: csmc: simulation diverged at step 2 (t = 0.002 s)")
    assert stderr.count("\n") == 1
    (row,) = csv.DictReader((out / "metrics.csv").open())
    assert (row["partial"], row["stop_reason"]) == ("true", "diverged")


def test_a_stop_at_the_first_step_has_no_metrics_but_valid_files(tmp_path: Path) -> None:
    overflow = QUICK.replace(params={"c": 1e300})
    out = tmp_path / "out"
    status, _, _ = _main("run", str(_scenario(tmp_path, overflow)), "--out", str(out))
    assert status == 3
    (row,) = csv.DictReader((out / "metrics.csv").open())
    assert row["steps"] == "1" and row["hip_rmse"] == ""
    entry = json.loads((out / "metrics.json").read_text())["results"]["csmc"]
    assert entry["hip_rmse"] is None and entry["stop"]["reason"] == "diverged"


def test_paper_with_one_stopped_run_keeps_the_others(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = exoctl.simulate

    def ftsmc_hits_the_limit(scenario: Scenario, **kwargs: Any) -> exoctl.Result:
        if scenario.controller == "ftsmc":
            scenario = scenario.replace(params={"law": "literal"}, limits=LimitsSpec.exoskeleton())
        return real(scenario, **kwargs)

    monkeypatch.setattr(cli, "simulate", ftsmc_hits_the_limit)
    out = tmp_path / "paper"
    status, stdout, stderr = _main("paper", "--out", str(out))
    assert status == 4
    assert stderr.startswith("exoctl: error: ftsmc: safe stop at step 186")
    rows = {r["controller"]: r for r in csv.DictReader((out / "metrics.csv").open())}
    assert [rows[c]["partial"] for c in ("afoftsmc", "csmc", "ftsmc")] == ["false", "false", "true"]
    assert rows["csmc"]["steps"] == "3000"
    assert {f"fig{k}" for k in "3456"} <= {p.name[:4] for p in out.iterdir()}
    assert "FTSMC       exoctl" in stdout  # its partial metrics are still shown
    assert json.loads((out / "manifest.json").read_text())["status"] == "partial"


def test_exit_statuses_are_documented() -> None:
    help_text = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", "run", "--help"], capture_output=True, text=True
    ).stdout
    flat = " ".join(help_text.split())
    for status, words in [
        (3, "3 simulation diverged"),
        (4, "4 stopped at a joint limit"),
        (143, "143 terminated (SIGTERM)"),
    ]:
        assert words in flat, status
        assert str(status) in (cli.__doc__ or "")


# ----------------------------------------------------------------------------- output sets


def test_an_existing_run_is_not_mixed_into(tmp_path: Path) -> None:
    out = tmp_path / "out"
    path = _scenario(tmp_path, QUICK)
    assert _main("run", str(path), "--out", str(out))[0] == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    status, _, stderr = _main("run", str(path), "--out", str(out))
    assert status == 1
    assert "already holds another run's files" in stderr and "--force" in stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert _leftovers(tmp_path) == []


def test_force_replaces_the_set_whole(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert _main("run", str(_scenario(tmp_path, QUICK)), "--out", str(out))[0] == 0
    ftsmc = _scenario(tmp_path, QUICK.replace(controller="ftsmc"), "f.toml")
    status, _, stderr = _main("run", str(ftsmc), "--out", str(out), "--force")
    assert status == 0, stderr
    names = {p.name for p in out.iterdir()}
    assert "timeseries_ftsmc.csv" in names and "timeseries_csmc.csv" not in names
    assert _leftovers(tmp_path) == []


def test_foreign_files_are_never_replaced(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for extra in ((), ("--force",)):
        status, _, stderr = _main("run", str(_scenario(tmp_path, QUICK)), "--out", str(out), *extra)
        assert status == 1 and "holds files this program does not write (notes.txt)" in stderr
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_an_empty_directory_is_used(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    assert _main("run", str(_scenario(tmp_path, QUICK)), "--out", str(out))[0] == 0
    assert (out / "metrics.csv").is_file()


def test_an_empty_out_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SystemExit) as info, contextlib.redirect_stderr(io.StringIO()) as err:
        cli.main(["run", str(_scenario(tmp_path, QUICK)), "--out", ""])
    assert info.value.code == 2
    assert "--out: the output directory must not be empty" in err.getvalue()
    for nameless in ("", ".", "..", "/"):
        with pytest.raises(OSError, match="needs a name of its own"):
            OutputSet(Path(nameless), force=False, ours=lambda name: True)
    status, _, stderr = _main("run", str(_scenario(tmp_path, QUICK)), "--out", ".")
    assert status == 1 and "cannot write '.': an output directory needs a name" in stderr


def test_a_second_writer_fails_at_once(tmp_path: Path) -> None:
    out = tmp_path / "out"
    path = _scenario(tmp_path, QUICK)
    with OutputSet(out, force=False, ours=cli._is_output) as first:
        status, _, stderr = _main("run", str(path), "--out", str(out))
        assert status == 1
        assert f"cannot write {out}: another exoctl command (pid {os.getpid()})" in stderr
        (first.path / "metrics.csv").write_text("first\n")
        first.commit()
    assert [p.name for p in out.iterdir()] == ["metrics.csv"]
    assert _leftovers(tmp_path) == []


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "exoctl.cli", *args],
        cwd=cwd,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for(predicate, what: str, timeout: float = 60.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.02)


def test_two_commands_into_one_out(tmp_path: Path) -> None:
    first = _start(["paper", "--out", "shared"], tmp_path)
    _wait_for(lambda: (tmp_path / ".shared.lock").exists(), "the first command's lock")
    second = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", "paper", "--plant", "discrete", "--out", "shared"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert second.returncode == 1
    assert "another exoctl command (pid" in second.stderr and "is writing it" in second.stderr
    _, stderr = first.communicate(timeout=300)
    assert first.returncode == 0, stderr
    toml = (tmp_path / "shared" / "scenario.toml").read_text()
    assert "--plant continuous" in toml  # every file is the first command's
    assert json.loads((tmp_path / "shared" / "metrics.json").read_text())["plant"] == "continuous"
    assert _leftovers(tmp_path) == []


def test_sigterm_is_handled_like_ctrl_c(tmp_path: Path) -> None:
    proc = _start(["paper", "--out", "p"], tmp_path)
    _wait_for(lambda: any(p.suffix == ".tmp" for p in tmp_path.iterdir()), "the staging directory")
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == cli.EXIT_TERMINATED == 143, stderr
    assert stderr.strip().splitlines()[-1] == "exoctl: terminated"
    assert "Traceback" not in stderr
    assert _leftovers(tmp_path) == []  # no staging directory, no lock file
    out = tmp_path / "p"
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")]
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["status"] == "interrupted"
    assert manifest["files"] == sorted(p.name for p in out.iterdir())


# ----------------------------------------------------------------------------- stdout


def test_a_reader_that_stops_early(tmp_path: Path) -> None:
    proc = _start(["paper", "--out", "p"], tmp_path)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("Table 1")
    proc.stdout.close()  # like `exoctl paper | head -1`
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 0 and stderr == ""
    assert (tmp_path / "p" / "manifest.json").is_file()


def test_a_closed_stdout_is_not_an_input_error(tmp_path: Path) -> None:
    code = (
        "import os, sys; os.close(1); from exoctl.cli import main; "
        f"sys.exit(main(['run', {str(_scenario(tmp_path, QUICK))!r}, '--out', 'o']))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode == 0 and proc.stderr == ""
    assert (tmp_path / "o" / "metrics.csv").is_file()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_stdout_is_an_output_error(tmp_path: Path) -> None:
    with open("/dev/full", "w") as full:
        proc = subprocess.run(
            [sys.executable, "-m", "exoctl.cli", "run", str(_scenario(tmp_path, QUICK))],
            cwd=tmp_path,
            stdout=full,
            stderr=subprocess.PIPE,
            text=True,
        )
    assert proc.returncode == 1
    assert proc.stderr == "exoctl: error: cannot write to stdout: No space left on device\n"


def test_a_reader_that_stops_early_on_a_printing_command(tmp_path: Path) -> None:
    # `exoctl params | head -1`: the commands that print with print() end quietly too.
    proc = _start(["params"], tmp_path)
    assert proc.stdout is not None
    assert proc.stdout.readline().startswith("csmc:")
    proc.stdout.close()
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 0 and "cannot read" not in stderr
