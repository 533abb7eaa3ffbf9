"""``exoctl bench``: what it prints and its JSON (no timing is asserted: speed goals are
checked by the benchmarks, see BENCHMARKS.md)."""

from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest

import exoctl
from exoctl import _core, bench, cli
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


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        # 10**14 rounds ran for ever, 10**14 calls or runs were a MemoryError traceback.
        (["--rounds", "100000000000000"], "--rounds must be <= 100, got 100000000000000"),
        (["--calls", "100000000000000"], "--calls must be <= 1000000, got 100000000000000"),
        (["--runs", "100000000000000"], "--runs must be <= 33333, got 100000000000000"),
        # 0 repeats (and 0 rounds) ran one silently.
        (["--repeats", "0"], "--repeats must be >= 1, got 0"),
        (["--rounds", "0"], "--rounds must be >= 1, got 0"),
        (["--runs", "-1"], "--runs must be >= 0, got -1"),
    ],
)
def test_bench_refuses_counts_out_of_range_before_running(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    import time

    began = time.perf_counter()
    assert cli.main(["bench", *argv]) == cli.EXIT_BAD_INPUT
    out, err = capsys.readouterr()
    assert message in err and out == ""
    assert time.perf_counter() - began < 2.0


def test_measure_checks_its_counts_and_the_run_bound_is_the_cores() -> None:
    assert Scenario.paper().n_steps == bench.PAPER_STEPS
    assert bench.SIZES["runs"][1] * bench.PAPER_STEPS <= _core.MAX_BATCH_STEPS
    with pytest.raises(exoctl.ConfigError, match="runs must be <= 33333"):
        measure(["csmc"], runs=10**14)
    with pytest.raises(exoctl.ConfigError, match="repeats must be an integer"):
        measure(["csmc"], repeats=1.5)  # type: ignore[arg-type]
