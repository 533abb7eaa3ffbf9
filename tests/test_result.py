"""Result's conveniences: the signal table, repr, HTML summary, pandas and python-control."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import exoctl
from exoctl import metrics, simulation
from exoctl.result import JOINTS, SERIES, SIGNALS, MissingExtraError, Result


@pytest.fixture(scope="module")
def result() -> Result:
    return exoctl.simulate(exoctl.Scenario.paper().replace(duration=0.2))


def test_result_lives_in_its_module_and_is_re_exported() -> None:
    assert exoctl.Result is Result is simulation.Result
    assert simulation.SERIES is SERIES


def test_signal_table_covers_every_series_with_units() -> None:
    assert Result.SIGNALS is SIGNALS
    assert set(SIGNALS) == {"t", *SERIES, "e", "ed"}
    units = {name: s.unit for name, s in SIGNALS.items()}
    assert units == {
        "t": "s",
        "q": "rad",
        "qd": "rad/s",
        "q_ref": "rad",
        "qd_ref": "rad/s",
        "tau": "N·m",
        # Every surface is c e + de/dt + ...: the unit of de/dt.
        "s": "rad/s",
        "disturbance": "N·m",
        "e": "rad",
        "ed": "rad/s",
    }
    assert all(s.label and s.meaning for s in SIGNALS.values())
    assert SIGNALS["tau"].axis_label("knee") == "knee torque u (N·m)"


def test_repr_is_short_and_holds_the_metrics(result: Result) -> None:
    text = repr(result)
    rmse = metrics.rmse(result.e)
    assert text == (
        f"Result(controller='afoftsmc', plant='continuous', 200 steps, 0.2 s, "
        f"RMSE hip {rmse[0]:.3g} rad, knee {rmse[1]:.3g} rad)"
    )
    assert len(text) < 120 and "array" not in text


def test_repr_of_an_empty_run() -> None:
    sc = exoctl.Scenario.paper()
    empty = {k: np.zeros((2, 0)) for k in SERIES} | {"t": np.zeros(0)}
    assert repr(Result.from_arrays(sc, empty)).endswith("0 steps, 0 s)")


def test_repr_html_is_a_metrics_table(result: Result) -> None:
    page = result._repr_html_()
    assert page.startswith("<table>") and page.endswith("</table>")
    assert "afoftsmc" in page and "array" not in page and len(page) < 2000
    row = metrics.summarize(result)
    # One row per metric, hip and knee cells, a unit column.
    assert page.count("<tr>") == 1 + 5
    assert f"<th>RMSE</th><td>{row.hip_rmse:.4g}</td><td>{row.knee_rmse:.4g}</td>" in page
    assert f"<td>{row.hip_peak_torque:.4g}</td><td>{row.knee_peak_torque:.4g}</td>" in page
    assert "<td>N·m</td>" in page and "<td>rad</td>" in page


def test_to_pandas_labels_columns_and_units(result: Result) -> None:
    # pandas and control are in the test extra: these tests run, not skip, in CI.
    df = result.to_pandas()
    assert df.index.name == "t [s]"
    np.testing.assert_array_equal(df.index.to_numpy(), result.t)
    expected = [f"{s}_{j} [{SIGNALS[s].unit}]" for s in SERIES for j in JOINTS]
    assert list(df.columns) == expected
    assert "q_hip [rad]" in df.columns and "tau_knee [N·m]" in df.columns
    assert "s_hip [rad/s]" in df.columns
    np.testing.assert_array_equal(df["tau_knee [N·m]"].to_numpy(), result.tau[1])
    np.testing.assert_array_equal(df["qd_ref_hip [rad/s]"].to_numpy(), result.qd_ref[0])
    assert df.attrs["units"]["q_hip [rad]"] == "rad"
    assert set(df.attrs["units"]) == set(df.columns)
    assert df.attrs["controller"] == "afoftsmc" and df.attrs["dt"] == 0.001
    # A copy: editing it leaves the read-only Result alone.
    df.iloc[0, 0] = 99.0
    assert result.q[0, 0] != 99.0


def test_to_control_gives_time_response_data(result: Result) -> None:
    import control

    resp = result.to_control()
    assert isinstance(resp, control.TimeResponseData)
    np.testing.assert_array_equal(resp.time, result.t)
    np.testing.assert_array_equal(resp.outputs, result.q)
    np.testing.assert_array_equal(resp.inputs, result.tau)
    np.testing.assert_array_equal(resp.states, np.vstack([result.q, result.qd]))
    assert resp.output_labels == ["q_hip", "q_knee"]
    assert resp.input_labels == ["tau_hip", "tau_knee"]
    assert resp.state_labels == ["q_hip", "q_knee", "qd_hip", "qd_knee"]


@pytest.mark.parametrize(
    ("method", "module", "extra"),
    [("to_pandas", "pandas", "pandas"), ("to_control", "control", "control")],
)
def test_missing_extra_names_the_install_command(
    result: Result, monkeypatch: pytest.MonkeyPatch, method: str, module: str, extra: str
) -> None:
    monkeypatch.setitem(sys.modules, module, None)  # makes `import module` fail
    with pytest.raises(MissingExtraError, match=rf'pip install "exoctl\[{extra}\]"') as info:
        getattr(result, method)()
    assert isinstance(info.value, ImportError) and isinstance(info.value, exoctl.ConfigError)


def test_to_sto_of_an_unknown_kind_quotes_little_of_it(result: Result) -> None:
    # The message quoted the whole value (the rule: at most about 80 characters).
    with pytest.raises(exoctl.ConfigError, match="kind must be one of") as info:
        result.to_sto("unused.sto", kind="x" * 10_000)
    assert len(str(info.value)) < 300 and "characters) (str)" in str(info.value)


def test_from_arrays_names_the_missing_keys() -> None:
    sc = exoctl.Scenario.paper()
    arrays = {k: np.zeros((2, 3)) for k in SERIES if k != "tau"} | {"t": np.zeros(3)}
    with pytest.raises(exoctl.ConfigError, match="the arrays lack tau"):
        Result.from_arrays(sc, arrays)
