"""``exoctl bench``: what it prints and its JSON (no timing is asserted: speed goals are
checked by the benchmarks, see BENCHMARKS.md)."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

from exoctl import _core, cli
from exoctl.bench import Latency, measure
from exoctl.scenario import Scenario
from exoctl.simulation import job_for

QUICK = ["--repeats", "1", "--calls", "200", "--runs", "4", "--rounds", "1"]


def _run(argv: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = cli.main(argv)
    return status, out.getvalue()


def test_bench_prints_every_controller_and_section() -> None:
    status, text = _run(["bench", *QUICK])
    assert status == 0
    assert "batch threads" in text and "logical CPUs" in text
    for heading in ("timed in Rust", "exoctl.Controller.step from Python", "runs per second"):
        assert heading in text
    for name in ("afoftsmc", "csmc", "ftsmc"):
        assert text.count(f"\n{name} ") == 3, name


def test_bench_json_has_the_numbers() -> None:
    status, text = _run(["bench", *QUICK, "--controller", "csmc", "--json"])
    assert status == 0
    doc = json.loads(text)
    assert set(doc["step"]) == {"csmc"} and set(doc["runs_per_second"]) == {"csmc"}
    step = doc["step"]["csmc"]
    assert 0 <= step["median"] <= step["p99"] <= step["max"]
    assert step["count"] == 3000
    assert doc["python_step"]["csmc"]["count"] == 200
    assert doc["runs_per_second"]["csmc"] > 0
    assert doc["machine"]["batch_threads"] == _core.batch_threads() >= 1


def test_bench_rejects_negative_counts(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["bench", "--runs", "-1"]) == 2
    assert "--runs" in capsys.readouterr().err


def test_measure_can_skip_the_python_and_batch_parts() -> None:
    report = measure(["ftsmc"], repeats=2, calls=0, runs=0)
    assert report.step["ftsmc"].count == 6000
    assert report.python_step == {} and report.runs_per_second == {}


def test_step_latencies_cover_every_step() -> None:
    sc = Scenario.paper().replace(duration=0.2)
    laps = _core.step_latencies(job_for(sc), repeats=3)
    assert laps.shape == (600,) and laps.dtype == np.float64
    assert np.all(laps >= 0) and np.all(np.isfinite(laps))
    lat = Latency.of(laps)
    assert lat.median <= lat.p99 <= lat.max and lat.count == 600
