"""Progress of single runs: exoctl.simulate(..., progress=...) and the CLI's bar."""

from __future__ import annotations

import io
import time
from pathlib import Path

import numpy as np
import pytest

import exoctl
from exoctl import _progress, cli


class Slow:
    """A Python plant that holds the leg still and sleeps 1 ms a step."""

    def reset(self, x0):  # type: ignore[no-untyped-def]
        self.x = np.array(x0, dtype=float)

    def step(self, tau):  # type: ignore[no-untyped-def]
        time.sleep(1e-3)
        return self.x


class Recorder:
    def __init__(self) -> None:
        self.calls: list[tuple[int, int]] = []

    def __call__(self, done: int, total: int) -> None:
        self.calls.append((done, total))


def check_calls(calls: list[tuple[int, int]], total: int) -> None:
    assert calls[0] == (0, total)
    assert calls[-1] == (total, total)
    done = [d for d, _ in calls]
    assert done == sorted(done), "progress went backwards"
    assert all(t == total for _, t in calls)


def test_builtin_run_reports_progress_and_is_unchanged() -> None:
    # 300 000 steps (about 0.3 s or more): long enough to be reported on the way, not
    # only at the start and the end.
    sc = exoctl.Scenario.paper().replace(duration=300.0)
    rec = Recorder()
    with_progress = exoctl.simulate(sc, progress=rec)
    check_calls(rec.calls, sc.n_steps)
    assert len(rec.calls) > 2
    bare = exoctl.simulate(sc)
    np.testing.assert_array_equal(with_progress.q, bare.q)
    np.testing.assert_array_equal(with_progress.tau, bare.tau)


def test_short_run_reports_start_and_end() -> None:
    sc = exoctl.Scenario.paper().replace(duration=0.05)
    rec = Recorder()
    exoctl.simulate(sc, progress=rec)
    check_calls(rec.calls, 50)


def test_python_plant_run_reports_progress() -> None:
    sc = exoctl.Scenario.paper().replace(duration=0.2)
    rec = Recorder()
    exoctl.simulate(sc, plant=Slow(), progress=rec)
    check_calls(rec.calls, 200)
    assert len(rec.calls) > 2  # 200 ms of steps, reported every 20 ms


@pytest.mark.parametrize("plant", [None, Slow()])
def test_an_exception_in_the_callback_stops_the_run(plant: object) -> None:
    sc = exoctl.Scenario.paper().replace(duration=300.0 if plant is None else 1.0)
    calls = []

    def fail_on_the_way(done: int, total: int) -> None:
        calls.append(done)
        if done > 0:
            raise RuntimeError("stop here")

    with pytest.raises(RuntimeError, match="stop here"):
        exoctl.simulate(sc, plant=plant, progress=fail_on_the_way)  # type: ignore[arg-type]
    assert 0 < calls[-1] < sc.n_steps


def test_a_stopped_run_does_not_report_completion() -> None:
    sc = exoctl.Scenario.paper().replace(
        controller="ftsmc", params={"law": "literal"}, limits=exoctl.LimitsSpec.exoskeleton()
    )
    rec = Recorder()
    with pytest.raises(exoctl.JointLimitError) as info:
        exoctl.simulate(sc, progress=rec)
    assert rec.calls[0] == (0, sc.n_steps)
    assert all(d <= info.value.step for d, _ in rec.calls)


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_only_on_a_terminal_and_not_quiet(monkeypatch: pytest.MonkeyPatch) -> None:
    pytest.importorskip("tqdm")
    monkeypatch.setattr("sys.stderr", io.StringIO())
    assert _progress.bar(10, unit="step") is None
    monkeypatch.setattr("sys.stderr", Terminal())
    assert _progress.bar(10, unit="step", quiet=True) is None
    b = _progress.bar(10, unit="step")
    assert b is not None
    _progress.to_bar(b)(7, 10)
    assert b.n == 7
    b.close()


@pytest.mark.parametrize("quiet", [False, True])
def test_cli_run_draws_a_bar_unless_quiet(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, quiet: bool
) -> None:
    pytest.importorskip("tqdm")
    path = tmp_path / "sc.toml"
    exoctl.Scenario.paper().replace(duration=0.5).save(path)
    monkeypatch.setattr(cli, "BAR_DELAY", 0.0)  # draw even for a run of milliseconds
    err = Terminal()
    monkeypatch.setattr("sys.stderr", err)
    argv = ["run", str(path), "--out", str(tmp_path / "out")] + (["--quiet"] if quiet else [])
    assert cli.main(argv) == 0
    text = err.getvalue()
    if quiet:
        assert text == ""
    else:
        assert "500/500" in text and "afoftsmc" in text


@pytest.mark.parametrize("progress", [5, "bar", [print]])
def test_a_progress_that_is_not_callable_is_refused_before_any_work(
    tmp_path: Path, progress: object
) -> None:
    # It would otherwise fail as a bare TypeError at its first call, after a study had
    # made its output directory.
    sc = exoctl.Scenario.paper().replace(duration=0.01)
    message = "progress must be a callable progress(done, total) or None"
    with pytest.raises(exoctl.ConfigError, match=message.replace("(", r"\(").replace(")", r"\)")):
        exoctl.simulate(sc, progress=progress)  # type: ignore[arg-type]
    study = exoctl.Study.from_dict({"base": "paper", "study": {"name": "p"}})
    with pytest.raises(exoctl.ConfigError, match="progress must be a callable"):
        exoctl.run_study(study, tmp_path / "out", progress=progress, quiet=True)  # type: ignore[arg-type]
    assert not (tmp_path / "out").exists()
