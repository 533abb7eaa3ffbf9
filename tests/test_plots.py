"""Figures from synthetic results: content of each axes, PNG output, input checks."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from exoctl import plots
from exoctl.scenario import Scenario
from exoctl.simulation import SERIES, Result


def _result(controller: str, scale: float, n: int = 50) -> Result:
    t = np.arange(n) * 0.001
    base = np.vstack([np.sin(t), np.cos(t)])
    arrays: dict[str, np.ndarray] = {k: base * scale for k in SERIES}
    arrays["q_ref"] = base
    arrays["t"] = t
    return Result.from_arrays(Scenario.paper().replace(controller=controller), arrays)


@pytest.fixture
def results() -> dict[str, Result]:
    return {
        "csmc": _result("csmc", 1.0),
        "ftsmc": _result("ftsmc", 2.0),
        "afoftsmc": _result("afoftsmc", 3.0),
    }


@pytest.mark.parametrize(
    ("make", "series", "with_reference"),
    [
        (plots.tracking_figure, "q", True),
        (plots.torque_figure, "tau", False),
        (plots.tracking_error_figure, "e", False),
        (plots.sliding_figure, "s", False),
    ],
)
def test_figures_plot_each_run_per_joint(
    results: dict[str, Result], make: object, series: str, with_reference: bool
) -> None:
    fig = make(results)  # type: ignore[operator]
    axes = fig.get_axes()
    assert len(axes) == 2
    for j, ax in enumerate(axes):
        lines = ax.get_lines()
        labels = [line.get_label() for line in lines]
        expected = ["reference"] if with_reference else []
        assert labels == [*expected, "CSMC", "FTSMC", "AFOFTSMC"]
        for line, (name, res) in zip(lines[len(expected) :], results.items(), strict=True):
            np.testing.assert_array_equal(line.get_xdata(), res.t)
            np.testing.assert_array_equal(line.get_ydata(), getattr(res, series)[j], name)
        if with_reference:
            np.testing.assert_array_equal(lines[0].get_ydata(), results["csmc"].q_ref[j])
        assert ax.get_ylabel()
    assert axes[1].get_xlabel() == "time (s)"
    # Each controller keeps its colour across figures.
    assert lines[-1].get_color() == "tab:red"


def test_save_all_writes_four_pngs(results: dict[str, Result], tmp_path: Path) -> None:
    out = tmp_path / "figs"
    written = plots.save_all(results, out)
    assert [p.name for p in written] == list(plots.FIGURES)
    assert sorted(p.name for p in out.iterdir()) == sorted(plots.FIGURES)  # no temp files
    import matplotlib.image

    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = matplotlib.image.imread(path)
        assert image.shape[0] > 300 and image.shape[1] > 500
        assert image[..., :3].std() > 0.01  # not a blank canvas


def test_plot_input_checks(results: dict[str, Result]) -> None:
    with pytest.raises(ValueError, match="no results"):
        plots.tracking_figure({})
    mixed = {**results, "short": _result("csmc", 1.0, n=40)}
    with pytest.raises(ValueError, match="'short' has a different time grid"):
        plots.torque_figure(mixed)


def test_plotting_leaves_pyplot_alone(results: dict[str, Result]) -> None:
    plots.sliding_figure(results)
    pyplot = sys.modules.get("matplotlib.pyplot")
    assert pyplot is None or pyplot.get_fignums() == []


def test_matplotlib_is_imported_lazily() -> None:
    code = "import sys, exoctl, exoctl.plots; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
