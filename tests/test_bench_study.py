"""The study benchmark scripts run and report every figure (never timed: speed and memory
are measured by running the scripts, BENCHMARKS.md)."""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

import pytest

from conftest import REPO

pytest.importorskip("pyarrow")
pytest.importorskip("pandas")
pytest.importorskip("scipy")


def _json(script: str, *args: str) -> dict[str, Any]:
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / script), *args, "--json"],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    doc: dict[str, Any] = json.loads(proc.stdout)
    return doc


def test_bench_study_reports_every_path_and_ratio() -> None:
    doc = _json(
        "bench_study.py", "--runs", "8", "--small", "4", "--chunk", "4", "--rounds", "1", "--no-ray"
    )
    doc_paths = {"core traces", "core metrics", "simulate_batch", "study local"}
    doc_paths.add("study local (small)")
    assert set(doc["runs_per_second"]) == doc_paths
    assert all(v > 0 for v in doc["runs_per_second"].values())
    assert set(doc["ratios"]) == {
        "core metrics / core traces",
        "study local / core metrics",
        "CPU: core metrics / study local",
    }
    assert set(doc["cpu_ms_per_run"]) == doc_paths
    assert all(v > 0 for v in doc["cpu_ms_per_run"].values())
    assert doc["simulate_ms"] > 0
    layer = doc["python_layer_us"]
    assert set(layer) == {
        "Scenario.from_dict",
        "scenario_hash",
        "_core.simulate(job)",
        "exoctl.simulate(scenario)",
    }
    assert all(v > 0 for v in layer.values())
    # The study's fixed cost and marginal rate from its two sizes (a rate, or infinite
    # when the small design happened to take longer on a noisy machine).
    assert set(doc["marginal_runs_per_second"]) == set(doc["fixed_seconds"]) == {"study local"}
    assert doc["marginal_runs_per_second"]["study local"] > 0


def test_bench_study_memory_reports_the_peak_of_a_child() -> None:
    doc = _json("bench_study_memory.py", "--runs", "40", "--chunk", "16", "--duration", "0.05")
    assert doc["runs"] == 40 and doc["ok"] == 40
    assert doc["peak_rss_mb"] >= doc["rss_after_import_mb"] > 0
