"""Metrics against hand-worked values, their ordering, the table, and the published Table 1."""

from __future__ import annotations

import math
import re
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from exoctl import metrics, paper

# Worked by hand:
#   hip  e = [1, -1, 1, -1]: RMSE = sqrt(4/4) = 1, MAE = 4/4 = 1, max = 1
#   knee e = [0, 0, 3, -4]:  RMSE = sqrt((9 + 16)/4) = 2.5, MAE = 7/4 = 1.75, max = 4
E = np.array([[1.0, -1.0, 1.0, -1.0], [0.0, 0.0, 3.0, -4.0]])
#   hip  u = [0, 2, -1, -1]: |du| = 2, 3, 0 -> chattering 5/3, peak 2
#   knee u = [1, 1, 1, -5]:  |du| = 0, 0, 6 -> chattering 2,   peak 5
TAU = np.array([[0.0, 2.0, -1.0, -1.0], [1.0, 1.0, 1.0, -5.0]])


def test_error_metrics_by_hand() -> None:
    np.testing.assert_allclose(metrics.rmse(E), [1.0, 2.5])
    np.testing.assert_allclose(metrics.mae(E), [1.0, 1.75])
    np.testing.assert_allclose(metrics.max_error(E), [1.0, 4.0])


def test_rmse_neither_underflows_nor_overflows() -> None:
    # sqrt((9 + 16) / 2) = sqrt(12.5); squaring 3e-200 or 3e200 directly would not work.
    e = np.array([[3e-200, -4e-200], [3e200, -4e200]])
    np.testing.assert_allclose(metrics.rmse(e), [math.sqrt(12.5) * 1e-200, math.sqrt(12.5) * 1e200])
    assert metrics.rmse([[0.0, 0.0]])[0] == 0.0
    assert np.isnan(metrics.rmse([[np.nan, 1.0]])[0])


def test_torque_metrics_by_hand() -> None:
    np.testing.assert_allclose(metrics.peak_torque(TAU), [2.0, 5.0])
    np.testing.assert_allclose(metrics.chattering(TAU), [5.0 / 3.0, 2.0])


def test_metrics_reduce_the_last_axis_and_return_float64() -> None:
    e = np.ones((3, 2, 7), dtype=np.float32)
    for f in (metrics.rmse, metrics.mae, metrics.max_error, metrics.peak_torque):
        out = f(e)
        assert out.shape == (3, 2) and out.dtype == np.float64
    assert metrics.chattering(e).shape == (3, 2)


@given(arrays(np.float64, st.tuples(st.just(2), st.integers(1, 60)), elements=st.floats(-1e3, 1e3)))
def test_mae_le_rmse_le_max(e: np.ndarray) -> None:
    mae, rmse, mx = metrics.mae(e), metrics.rmse(e), metrics.max_error(e)
    assert np.all(mae <= rmse * (1 + 1e-12) + 1e-300)
    assert np.all(rmse <= mx * (1 + 1e-12) + 1e-300)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: metrics.rmse(3.0), "must have a time axis"),
        (lambda: metrics.mae(np.zeros((2, 0))), "at least 1 sample"),
        (lambda: metrics.chattering(np.zeros((2, 1))), "at least 2 sample"),
    ],
)
def test_metric_input_errors(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ValueError, match=message):
        call()


def _run(label: str, e: np.ndarray, tau: np.ndarray) -> SimpleNamespace:
    return SimpleNamespace(e=e, tau=tau, controller=label)


def test_summarize_and_table() -> None:
    row = metrics.summarize(_run("csmc", E, TAU))
    assert row.controller == "csmc"
    assert (row.hip_rmse, row.hip_mae, row.hip_max) == (1.0, 1.0, 1.0)
    assert (row.knee_rmse, row.knee_mae, row.knee_max) == (2.5, 1.75, 4.0)
    assert (row.hip_peak_torque, row.knee_peak_torque) == (2.0, 5.0)
    assert row.hip_chattering == pytest.approx(5.0 / 3.0) and row.knee_chattering == 2.0
    assert list(row.as_dict()) == list(metrics.COLUMNS)
    assert len(row.values()) == len(metrics.COLUMNS) - 1
    assert set(metrics.UNITS) == set(metrics.COLUMNS[1:])

    rows = metrics.table({"b": _run("x", E, TAU), "a": _run("y", 2 * E, TAU)})
    assert [r.controller for r in rows] == ["b", "a"]  # labels from the keys, order kept
    assert rows[1].knee_max == 8.0
    assert [r.controller for r in metrics.table(_run("ftsmc", E, TAU))] == ["ftsmc"]
    with pytest.raises(ValueError, match=r"shape \(2, N\)"):
        metrics.summarize(_run("bad", E[:1], TAU[:1]))


def test_format_table_is_aligned_with_every_value() -> None:
    rows = metrics.table({"afoftsmc": _run("", E * 1e-5, TAU), "csmc": _run("", E, TAU)})
    lines = metrics.format_table(rows).splitlines()
    assert len(lines) == 4
    data = [line.split() for line in lines[2:]]
    assert [d[0] for d in data] == ["afoftsmc", "csmc"]
    for d, row in zip(data, rows, strict=True):
        np.testing.assert_allclose([float(x) for x in d[1:]], row.values(), rtol=5e-3, atol=5e-5)
    assert "1.00e-05" in lines[2]  # small values keep their significant digits
    # Columns line up: every numeric column ends at the same offset in every row.
    ends = [[m.end() for m in re.finditer(r"\S+", line)][1:] for line in lines[2:]]
    assert ends[0] == ends[1]


# ----------------------------------------------------------------------------- paper


def test_published_table1_as_printed() -> None:
    t = paper.table1()
    assert list(t) == ["afoftsmc", "csmc", "ftsmc"]
    assert [r.label for r in paper.TABLE1] == ["AFOFTSMC (Proposed)", "CSMC [26]", "FTSMC [27]"]
    a, c, f = t["afoftsmc"], t["csmc"], t["ftsmc"]
    assert (a.hip_rmse, a.hip_mae, a.hip_max) == (0.0056, 0.0026, 0.0300)
    assert (a.knee_rmse, a.knee_mae, a.knee_max) == (0.0075, 0.0057, 0.0529)
    assert (c.hip_rmse, c.hip_mae, c.hip_max) == (0.0066, 0.0056, 0.0174)
    assert (c.knee_rmse, c.knee_mae, c.knee_max) == (0.0189, 0.0166, 0.0529)
    assert (f.hip_rmse, f.hip_mae, f.hip_max) == (0.0056, 0.0370, 0.0253)
    assert (f.knee_rmse, f.knee_mae, f.knee_max) == (0.0128, 0.0105, 0.0529)


def test_only_the_ftsmc_hip_mae_is_inconsistent() -> None:
    problems = {r.controller: paper.check_consistency(r) for r in paper.TABLE1}
    assert problems == {"afoftsmc": [], "csmc": [], "ftsmc": ["hip: MAE 0.037 > RMSE 0.0056"]}
    assert set(paper.INCONSISTENT) == {("ftsmc", "hip_mae")}
    assert "errata item 17" in paper.INCONSISTENT["ftsmc", "hip_mae"]


def test_format_comparison_pairs_our_rows_with_the_published_ones() -> None:
    rows = metrics.table({"csmc": _run("", E, TAU), "ftsmc": _run("", E, TAU)})
    text = paper.format_comparison(rows, note="plant=continuous")
    lines = text.splitlines()
    assert "plant=continuous" in lines[0]
    ours = [line.split() for line in lines if line.split()[1:2] == ["exoctl"]]
    published = [line.split() for line in lines if line.split()[:1] == ["paper"]]
    assert [o[0] for o in ours] == ["CSMC", "FTSMC"] and len(published) == 2
    assert [float(x) for x in ours[0][2:]] == pytest.approx([1.0, 1.0, 1.0, 2.5, 1.75, 4.0])
    assert published[1][1:] == ["0.0056", "0.0370*", "0.0253", "0.0128", "0.0105", "0.0529"]
    assert lines[-1].startswith("* FTSMC:") and "MAE <= RMSE" in lines[-1]
    assert all(math.isfinite(float(x)) for o in ours for x in o[2:])


def test_metrics_of_no_samples_are_config_errors() -> None:
    import exoctl

    with pytest.raises(exoctl.ConfigError, match="at least 1 sample"):
        metrics.rmse([])
    sc = exoctl.Scenario.paper()
    empty = {k: np.zeros((2, 0)) for k in exoctl.simulation.SERIES} | {"t": np.zeros(0)}
    stopped = exoctl.Result.from_arrays(sc, empty)  # a joint-limit stop at step 0
    message = r"a run of 0 sample\(s\) has no metrics \(they need 2\)"
    with pytest.raises(exoctl.ConfigError, match=message):
        metrics.summarize(stopped)
