"""Figures from synthetic results: content of each axes, the caller's axes, references,
Fig. 4's clipped spike, Fig. 6's envelope, line styles, style sheets, PNG output."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.style
import numpy as np
import pytest
from cycler import cycler
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.text import Annotation

from exoctl import plots
from exoctl.result import SERIES, SIGNALS, Result
from exoctl.scenario import Scenario

MAKERS: list[Callable[..., Figure]] = [
    plots.tracking_figure,
    plots.torque_figure,
    plots.tracking_error_figure,
    plots.sliding_figure,
]


def _result(
    controller: str,
    scale: float,
    n: int = 50,
    *,
    ref_scale: float = 1.0,
    edit: Callable[[dict[str, np.ndarray]], None] | None = None,
) -> Result:
    t = np.arange(n) * 0.001
    base = np.vstack([np.sin(t), np.cos(t)])
    arrays: dict[str, np.ndarray] = {k: base * scale for k in SERIES}
    arrays["q_ref"] = base * ref_scale
    arrays["t"] = t
    if edit is not None:
        edit(arrays)
    return Result.from_arrays(Scenario.paper().replace(controller=controller), arrays)


@pytest.fixture
def results() -> dict[str, Result]:
    return {
        "csmc": _result("csmc", 1.0),
        "ftsmc": _result("ftsmc", 2.0),
        "afoftsmc": _result("afoftsmc", 3.0),
    }


def _caller_figure(n_axes: int = 2) -> tuple[Figure, list[Any]]:
    fig = Figure()
    FigureCanvasAgg(fig)
    return fig, list(fig.subplots(n_axes, 1, squeeze=False)[:, 0])


def _runs(ax: Any) -> list[Any]:
    return [line for line in ax.get_lines() if not line.get_label().startswith("reference")]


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
    results: dict[str, Result], make: Callable[..., Figure], series: str, with_reference: bool
) -> None:
    fig = make(results)
    axes = fig.get_axes()
    assert len(axes) == 2
    for j, (ax, joint) in enumerate(zip(axes, ("hip", "knee"), strict=True)):
        lines = ax.get_lines()
        labels = [line.get_label() for line in lines]
        expected = ["reference"] if with_reference else []
        assert labels == [*expected, "CSMC", "FTSMC", "AFOFTSMC"]
        for line, (name, res) in zip(lines[len(expected) :], results.items(), strict=True):
            np.testing.assert_array_equal(line.get_xdata(), res.t)
            np.testing.assert_array_equal(line.get_ydata(), getattr(res, series)[j], name)
        if with_reference:
            np.testing.assert_array_equal(lines[0].get_ydata(), results["csmc"].q_ref[j])
        # Axis labels come from Result's one table of units.
        assert ax.get_ylabel() == SIGNALS[series].axis_label(joint)
        assert f"({SIGNALS[series].unit})" in ax.get_ylabel()
    assert axes[1].get_xlabel() == "time t (s)"
    # Each controller keeps its colour across figures (the colour cycle's C3).
    assert matplotlib.colors.same_color(lines[-1].get_color(), "C3")


def test_sliding_variable_is_labelled_in_rad_per_s(results: dict[str, Result]) -> None:
    # s = c e + de/dt (CSMC), + c2 |e|^a sgn e (FTSMC), + c2 D^l[...] (AFOFTSMC): rad/s.
    fig = plots.sliding_figure(results)
    assert [ax.get_ylabel() for ax in fig.get_axes()] == [
        "hip sliding variable s (rad/s)",
        "knee sliding variable s (rad/s)",
    ]


@pytest.mark.parametrize("make", MAKERS)
def test_axes_draws_into_the_callers_axes(
    results: dict[str, Result], make: Callable[..., Figure], monkeypatch: pytest.MonkeyPatch
) -> None:
    fig, axes = _caller_figure()
    made = []
    original = Figure.__init__

    def counting_init(self: Figure, *args: Any, **kwargs: Any) -> None:
        made.append(self)
        original(self, *args, **kwargs)

    monkeypatch.setattr(Figure, "__init__", counting_init)
    returned = make(results, axes=axes)
    assert returned is fig
    assert made == []  # no new figure
    assert fig.get_axes() == axes  # no new axes either
    for ax in axes:
        assert len(_runs(ax)) == 3
    assert fig.get_suptitle() == ""  # the caller's figure keeps its own title


@pytest.mark.parametrize("make", MAKERS)
def test_one_axes_for_one_joint(results: dict[str, Result], make: Callable[..., Figure]) -> None:
    fig, (ax,) = _caller_figure(1)
    assert make(results, axes=ax, joints=("knee",)) is fig
    line = _runs(ax)[0]
    assert ax.get_ylabel().startswith("knee ")
    if make is not plots.tracking_error_figure:
        series = {
            plots.tracking_figure: "q",
            plots.torque_figure: "tau",
            plots.sliding_figure: "s",
        }[make]
        np.testing.assert_array_equal(line.get_ydata(), getattr(results["csmc"], series)[1])


def test_axes_of_a_subfigure_return_the_root_figure(results: dict[str, Result]) -> None:
    fig = Figure()
    FigureCanvasAgg(fig)
    left, _right = fig.subfigures(1, 2)
    axes = list(left.subplots(2, 1))
    assert plots.tracking_error_figure(results, axes=axes) is fig


def test_axes_and_joints_are_checked(results: dict[str, Result]) -> None:
    _, axes = _caller_figure(2)
    with pytest.raises(ValueError, match="one Axes per joint"):
        plots.torque_figure(results, axes=axes[:1])
    with pytest.raises(ValueError, match="joints must be some of"):
        plots.torque_figure(results, joints=("ankle",))
    with pytest.raises(ValueError, match="max_points"):
        plots.sliding_figure(results, max_points=1)


def test_each_distinct_reference_is_drawn_once() -> None:
    runs = {
        "csmc": _result("csmc", 1.0),
        "ftsmc": _result("ftsmc", 2.0),
        # Another reference, on a longer time grid.
        "afoftsmc": _result("afoftsmc", 3.0, n=80, ref_scale=2.0),
    }
    fig = plots.tracking_figure(runs)
    for j, ax in enumerate(fig.get_axes()):
        refs = [line for line in ax.get_lines() if line.get_label().startswith("reference")]
        assert [r.get_label() for r in refs] == [
            "reference (CSMC, FTSMC)",
            "reference (AFOFTSMC)",
        ]
        np.testing.assert_array_equal(refs[0].get_ydata(), runs["csmc"].q_ref[j])
        np.testing.assert_array_equal(refs[1].get_xdata(), runs["afoftsmc"].t)
        np.testing.assert_array_equal(refs[1].get_ydata(), runs["afoftsmc"].q_ref[j])
        # A shared reference takes the colour of its first run.
        assert refs[1].get_color() == _runs(ax)[2].get_color()
        # Every run is drawn against its own time.
        assert len(_runs(ax)[2].get_xdata()) == 80


def test_one_shared_reference_is_one_line(results: dict[str, Result]) -> None:
    for ax in plots.tracking_figure(results).get_axes():
        assert [line.get_label() for line in ax.get_lines()].count("reference") == 1


def _spiky(n: int = 1000) -> dict[str, Result]:
    """Torques of tens of N·m, AFOFTSMC's first one 530 (hip) and -240 (knee) N·m."""
    t = np.arange(n) * 0.001

    def torque(offset: float, spike: tuple[float, float] | None) -> Callable[..., None]:
        def edit(arrays: dict[str, np.ndarray]) -> None:
            tau = 30.0 * np.vstack([np.sin(20 * t + offset), np.cos(20 * t + offset)])
            if spike is not None:
                tau[:, 0] = spike
            arrays["tau"] = tau

        return edit

    return {
        "afoftsmc": _result("afoftsmc", 1.0, n, edit=torque(0.0, (530.0, -240.0))),
        "csmc": _result("csmc", 1.0, n, edit=torque(0.1, None)),
    }


def test_torque_spike_is_clipped_and_annotated() -> None:
    runs = _spiky()
    fig = plots.torque_figure(runs)
    for ax, peak in zip(fig.get_axes(), (530.0, -240.0), strict=True):
        lo, hi = ax.get_ylim()
        assert lo < -30.0 and hi > 30.0  # the bulk is on scale
        assert hi < 100.0 and lo > -100.0  # the spike is not
        (note,) = [c for c in ax.get_children() if isinstance(c, Annotation)]
        assert note.get_text().startswith(f"AFOFTSMC: {peak:.4g} N·m at t = 0 s")
        assert note.xy == (0.0, hi if peak > 0 else lo)  # the arrow points at the spike


def test_torque_without_spike_or_clip_is_not_clipped() -> None:
    runs = _spiky()
    fig = plots.torque_figure(runs, clip=False)
    hip = fig.get_axes()[0]
    assert hip.get_ylim()[1] >= 530.0
    assert not [c for c in hip.get_children() if isinstance(c, Annotation)]
    smooth = plots.torque_figure({"csmc": runs["csmc"]})
    for ax in smooth.get_axes():
        assert not [c for c in ax.get_children() if isinstance(c, Annotation)]
        assert ax.get_ylim()[0] <= -29.9 and ax.get_ylim()[1] >= 29.9


def test_sliding_variable_is_an_envelope_with_bounded_points() -> None:
    n = 3000
    k = np.arange(n)

    def swinging(arrays: dict[str, np.ndarray]) -> None:
        # A slow trend plus a swing every step, as under the paper's 5 sin(k).
        arrays["s"] = np.vstack([0.02 * np.sin(k), 0.5 * np.exp(-k / 1000) + 0.05 * np.sin(k)])

    runs = {c: _result(c, 1.0, n, edit=swinging) for c in ("csmc", "ftsmc", "afoftsmc")}
    fig = plots.sliding_figure(runs, max_points=150)
    for j, ax in enumerate(fig.get_axes()):
        lines = _runs(ax)
        assert len(lines) == 3
        for line in lines:
            assert 2 <= len(line.get_ydata()) <= 150
        # The band spans exactly the data's range; the line is each bin's mean.
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert len(bands) == 3
        s = runs["csmc"].s[j]
        ys = np.concatenate([p.vertices[:, 1] for p in bands[0].get_paths()])
        assert ys.min() == pytest.approx(s.min()) and ys.max() == pytest.approx(s.max())
        np.testing.assert_allclose(lines[0].get_ydata()[0], s[:20].mean())
        legend = ax.get_legend()
        assert legend is not None and "20 steps" in legend.get_title().get_text()


def _looks(ax: Any) -> dict[str, tuple[Any, ...]]:
    return {
        line.get_label(): (str(line.get_linestyle()), line.get_marker(), line.get_dashes())
        for line in _runs(ax)
    }


@pytest.mark.parametrize("make", MAKERS)
def test_overlapping_controllers_stay_visible(
    results: dict[str, Result], make: Callable[..., Figure]
) -> None:
    # CSMC and FTSMC track almost identically: identical data here.
    same = {name: _result(name, 1.0) for name in results}
    for ax in make(same).get_axes():
        lines = {line.get_label(): line for line in _runs(ax)}
        looks = [(ln.get_linestyle(), ln.get_marker()) for ln in lines.values()]
        assert len(set(looks)) == 3  # no two runs share dash pattern and marker
        assert len({ln.get_marker() for ln in lines.values()}) == 3
        csmc, ftsmc = lines["CSMC"], lines["FTSMC"]
        # CSMC is wider and below; FTSMC is dashed on top, so both show.
        assert csmc.get_linewidth() > ftsmc.get_linewidth()
        assert csmc.get_zorder() < ftsmc.get_zorder()
        assert ftsmc.get_linestyle() != "-"
        # Markers are staggered so that they do not cover each other.
        assert len({str(ln.get_markevery()) for ln in lines.values()}) == 3


def test_other_labels_get_distinct_styles() -> None:
    runs = {f"run {i}": _result("csmc", 1.0 + i) for i in range(5)}
    runs["csmc"] = _result("csmc", 9.0)
    ax = plots.tracking_error_figure(runs).get_axes()[0]
    looks = [(ln.get_color(), ln.get_marker()) for ln in _runs(ax)]
    assert len(set(looks)) == len(runs)
    assert len({ln.get_marker() for ln in _runs(ax)}) == len(runs)


@pytest.fixture
def isolated_rc() -> Iterator[None]:
    with matplotlib.rc_context():
        yield


@pytest.mark.usefixtures("isolated_rc")
def test_a_style_sheet_restyles_the_figures(results: dict[str, Result]) -> None:
    colours = ["#101010", "#202020", "#303030", "#404040"]
    style = {
        "axes.prop_cycle": cycler(color=colours),
        "lines.linewidth": 3.0,
        "figure.figsize": (4.0, 3.0),
        "axes.grid": False,
        "text.color": "#0000ff",
    }
    with matplotlib.style.context(style):
        fig = plots.tracking_figure(results)
    assert tuple(fig.get_size_inches()) == (4.0, 3.0)
    ax = fig.get_axes()[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    assert matplotlib.colors.same_color(lines["CSMC"].get_color(), colours[0])
    assert matplotlib.colors.same_color(lines["AFOFTSMC"].get_color(), colours[3])
    assert lines["FTSMC"].get_linewidth() == pytest.approx(3.0)  # 1x lines.linewidth
    assert matplotlib.colors.same_color(lines["reference"].get_color(), "#0000ff")
    assert not any(g.get_visible() for g in ax.xaxis.get_gridlines())
    with matplotlib.style.context({"axes.grid": True}):
        ax = plots.tracking_figure(results).get_axes()[0]
    assert all(g.get_visible() for g in ax.xaxis.get_gridlines())


def test_save_all_writes_four_pngs(results: dict[str, Result], tmp_path: Path) -> None:
    out = tmp_path / "figs"
    written = plots.save_all(results, out)
    assert [p.name for p in written] == list(plots.FIGURES)
    assert sorted(p.name for p in out.iterdir()) == sorted(plots.FIGURES)  # no temp files
    import matplotlib.image

    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = matplotlib.image.imread(path)
        # STYLE's 8 x 6 inches at 120 dpi.
        assert image.shape[:2] == (720, 960)
        assert image[..., :3].std() > 0.01  # not a blank canvas


def test_plot_input_checks() -> None:
    with pytest.raises(ValueError, match="no results"):
        plots.tracking_figure({})


def test_plotting_leaves_pyplot_alone(results: dict[str, Result]) -> None:
    plots.sliding_figure(results)
    pyplot = sys.modules.get("matplotlib.pyplot")
    assert pyplot is None or pyplot.get_fignums() == []


def test_matplotlib_is_imported_lazily() -> None:
    code = "import sys, exoctl, exoctl.plots; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
