"""Reference loaders (CSV, OpenSim .mot/.sto) and the periodic Fourier fit."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import exoctl
from conftest import GRF_MOT, PACKAGE_CSV
from exoctl import ConfigError, reference
from exoctl.reference import FourierSeries, GaitSamples, fit_cycle, fit_fourier

# ----------------------------------------------------------------------------- bundled CSV


def test_bundled_csv_shape_dtype_and_time_grid() -> None:
    s = reference.load_bundled()
    assert len(s) == 75
    assert s.t.shape == (75,) and s.q.shape == (2, 75)
    assert s.t.dtype == np.float64 and s.q.dtype == np.float64
    assert s.q.flags.c_contiguous
    assert s.t[0] == 0.0
    assert s.t[-1] == pytest.approx(74 / 60, abs=1e-6)
    np.testing.assert_allclose(np.diff(s.t), 1 / 60, atol=1e-6)


def test_bundled_csv_ranges_match_the_data_readme() -> None:
    # data README: hip -29.9..+20.2 deg; knee flexion -4.6..+69.4 deg; q2 = -knee flexion.
    s = reference.load_bundled()
    hip = np.degrees(s.q[0])
    knee_flexion = -np.degrees(s.q[1])
    assert round(hip.min(), 1) == -29.9
    assert round(hip.max(), 1) == 20.2
    assert round(knee_flexion.min(), 1) == -4.6
    assert round(knee_flexion.max(), 1) == 69.4


def test_bundled_csv_seam_values_match_the_data_readme() -> None:
    # "hip 13.50 -> 14.51 deg, knee flexion -2.55 -> -1.76 deg" (first row -> last row)
    s = reference.load_bundled()
    assert np.degrees(s.q[0, 0]) == pytest.approx(13.50, abs=0.005)
    assert np.degrees(s.q[0, -1]) == pytest.approx(14.51, abs=0.005)
    assert -np.degrees(s.q[1, 0]) == pytest.approx(-2.55, abs=0.005)
    assert -np.degrees(s.q[1, -1]) == pytest.approx(-1.76, abs=0.005)


def test_knee_sign_convention_is_flexion_negative() -> None:
    # Swing-phase knee flexion is ~69 deg, so q2 must reach about -1.2 rad.
    s = reference.load_bundled()
    assert s.q[1].min() == pytest.approx(-math.radians(69.4), abs=math.radians(0.05))
    first_row = PACKAGE_CSV.read_text().splitlines()[1].split(",")
    assert s.q[1, 0] == -float(first_row[2])
    assert s.q[0, 0] == float(first_row[1])


def test_package_copy_is_identical_to_the_shared_data(shared_data: Path) -> None:
    assert PACKAGE_CSV.read_bytes() == (shared_data / "healthy_gait_hip_knee.csv").read_bytes()


def test_load_dispatches_on_extension(tmp_path: Path) -> None:
    assert np.array_equal(reference.load().q, reference.load_bundled().q)
    assert np.array_equal(reference.load(PACKAGE_CSV).q, reference.load_bundled().q)
    bad = tmp_path / "stride.txt"
    bad.write_text("x")
    with pytest.raises(ConfigError, match=r"unknown reference file type '\.txt'"):
        reference.load(bad)


# ----------------------------------------------------------------------------- CSV errors


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t,hip,knee\n0,0,0\n1,0,0\n", "line 1: expected the header"),
        ("", "empty file"),
        (
            "time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n1,abc,0\n",
            "line 3: hip_flexion_rad is not a number: 'abc'",
        ),
        ("time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n1,0\n", "line 3: expected 3 values"),
        ("time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n0,0,0\n", "strictly increasing"),
        ("time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n1,nan,0\n", "line 3: hip angle is not"),
        ("time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n", "at least 2 samples"),
    ],
)
def test_csv_errors_name_the_problem(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message) as info:
        reference.load_csv(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, ValueError)


def test_csv_missing_file_is_an_os_error(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError):
        reference.load_csv(tmp_path / "missing.csv")


# ----------------------------------------------------------------------------- OpenSim .mot


def test_mot_in_degrees_matches_the_csv_stride(ik_mot: Path) -> None:
    full = reference.load_mot(ik_mot)
    assert len(full) == 151
    assert full.t[0] == 0.0 and full.t[-1] == pytest.approx(2.5)
    # The CSV is the stride 0.616667..1.850000 s of this file (data README, step 2-3).
    stride = reference.load_mot(ik_mot, window=(0.616667, 1.85))
    csv = reference.load_bundled()
    assert len(stride) == len(csv) == 75
    np.testing.assert_allclose(stride.t - stride.t[0], csv.t, atol=1e-6)
    # CSV stores 8 decimals: agreement to rounding proves degrees -> rad and the knee sign.
    np.testing.assert_allclose(stride.q, csv.q, atol=5.1e-9, rtol=0)


def test_mot_columns_are_read_by_name(ik_mot: Path) -> None:
    lines = ik_mot.read_text().splitlines()
    end = next(i for i, line in enumerate(lines) if line.strip() == "endheader")
    labels = lines[end + 1].split()
    first = dict(zip(labels, map(float, lines[end + 2].split()), strict=True))
    s = reference.load_mot(ik_mot)
    assert s.q[0, 0] == pytest.approx(math.radians(first["hip_flexion_r"]), rel=1e-15)
    assert s.q[1, 0] == pytest.approx(math.radians(first["knee_angle_r"]), rel=1e-15)


def _sto(in_degrees: str | None, body: str = "0.0\t0.5\t-1.0\n0.1\t0.6\t-1.1\n") -> str:
    header = ["walk", "version=1", "nRows=2", "nColumns=3"]
    if in_degrees is not None:
        header.append(f"inDegrees={in_degrees}")
    return "\n".join([*header, "endheader", "time\thip_flexion_r\tknee_angle_r", body])


def test_sto_in_radians_is_not_converted(tmp_path: Path) -> None:
    path = tmp_path / "walk.sto"
    path.write_text(_sto("no"))
    s = reference.load(path)
    np.testing.assert_array_equal(s.q, [[0.5, 0.6], [-1.0, -1.1]])
    path.write_text(_sto("yes"))
    np.testing.assert_allclose(reference.load(path).q, np.radians([[0.5, 0.6], [-1.0, -1.1]]))


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (_sto(None), "no inDegrees=yes/no line"),
        (_sto("maybe"), "inDegrees must be 'yes' or 'no'"),
        ("time\thip_flexion_r\tknee_angle_r\n0\t0\t0\n", "no 'endheader' line"),
        (_sto("yes", "0.0\t0.5\n"), "line 8: expected 3 values, got 2"),
        (_sto("yes", "0.0\tx\t1\n0.1\t1\t1\n"), "line 8: hip_flexion_r is not a number: 'x'"),
    ],
)
def test_mot_errors(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.mot"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        reference.load_mot(path)


def test_mot_without_the_leg_columns(shared_data: Path) -> None:
    with pytest.raises(ConfigError, match="missing column 'hip_flexion_r'"):
        reference.load_mot(GRF_MOT)


def test_window_errors() -> None:
    s = reference.load_bundled()
    with pytest.raises(ConfigError, match="fewer than 2 samples"):
        s.window(5.0, 6.0)
    with pytest.raises(ConfigError, match="start < stop"):
        s.window(1.0, 0.5)


# ----------------------------------------------------------------------------- Fourier fit


def _trig(
    t: np.ndarray, period: float, mean: np.ndarray, a: np.ndarray, b: np.ndarray
) -> np.ndarray:
    h = np.arange(1, a.shape[1] + 1)
    phase = np.outer(h, t) * (2 * np.pi / period)
    q: np.ndarray = mean[:, None] + a @ np.cos(phase) + b @ np.sin(phase)
    return q


def test_fit_is_exact_on_a_trig_polynomial() -> None:
    rng = np.random.default_rng(1)
    period, n_h = 1.7, 4
    mean, a, b = rng.normal(size=2), rng.normal(size=(2, n_h)), rng.normal(size=(2, n_h))
    t = np.sort(rng.uniform(0.0, period, 25))  # non-uniform samples
    q = _trig(t, period, mean, a, b)
    for harmonics in (n_h, n_h + 3):  # extra harmonics must come out as zero
        fit = fit_fourier(t, q, harmonics=harmonics, period=period)
        assert fit.harmonics == harmonics
        np.testing.assert_allclose(fit.mean, mean, atol=1e-12)
        np.testing.assert_allclose(fit.cos[:, :n_h], a, atol=1e-12)
        np.testing.assert_allclose(fit.sin[:, :n_h], b, atol=1e-12)
        np.testing.assert_allclose(fit.cos[:, n_h:], 0.0, atol=1e-12)
        tt = np.linspace(-1.0, 3.0, 50)
        np.testing.assert_allclose(fit.position(tt), _trig(tt, period, mean, a, b), atol=1e-11)


def test_derivatives_of_a_single_harmonic_by_hand() -> None:
    # q = 2 + 3 cos(w t) - 0.5 sin(w t), w = 2 pi / 2
    w = math.pi
    fit = FourierSeries(
        period=2.0,
        mean=np.array([2.0, 0.0]),
        cos=np.array([[3.0], [0.0]]),
        sin=np.array([[-0.5], [1.0]]),
    )
    t = np.array([0.0, 0.3, 1.1])
    np.testing.assert_allclose(fit.position(t)[0], 2 + 3 * np.cos(w * t) - 0.5 * np.sin(w * t))
    np.testing.assert_allclose(fit.velocity(t)[0], -3 * w * np.sin(w * t) - 0.5 * w * np.cos(w * t))
    np.testing.assert_allclose(
        fit.acceleration(t)[0], -3 * w**2 * np.cos(w * t) + 0.5 * w**2 * np.sin(w * t)
    )
    np.testing.assert_allclose(fit.acceleration(t)[1], -(w**2) * np.sin(w * t), atol=1e-15)
    # Third and fourth derivatives: cos -> w^3 sin -> w^4 cos; sin -> -w^3 cos -> w^4 sin.
    np.testing.assert_allclose(fit.derivative(t, 3)[1], -(w**3) * np.cos(w * t))
    np.testing.assert_allclose(
        fit.derivative(t, 4)[0], w**4 * (3 * np.cos(w * t) - 0.5 * np.sin(w * t))
    )


def test_derivatives_agree_with_finite_differences() -> None:
    fit = fit_cycle(reference.load_bundled())
    t = np.linspace(0.0, fit.period, 37)
    h = 1e-5
    fd_velocity = (fit.position(t + h) - fit.position(t - h)) / (2 * h)
    fd_acceleration = (fit.velocity(t + h) - fit.velocity(t - h)) / (2 * h)
    scale_v = np.abs(fit.velocity(t)).max()
    scale_a = np.abs(fit.acceleration(t)).max()
    np.testing.assert_allclose(fit.velocity(t), fd_velocity, atol=1e-7 * scale_v)
    np.testing.assert_allclose(fit.acceleration(t), fd_acceleration, atol=1e-6 * scale_a)


def test_series_is_periodic_and_time_last() -> None:
    fit = fit_cycle(reference.load_bundled())
    t = np.linspace(0.0, 1.0, 11)
    for order in (0, 1, 2):
        value = fit.derivative(t, order)
        assert value.shape == (2, 11) and value.dtype == np.float64 and value.flags.c_contiguous
        np.testing.assert_allclose(fit.derivative(t + 2 * fit.period, order), value, atol=1e-9)
    assert fit.position(0.25).shape == (2, 1)


@settings(max_examples=40, deadline=None)
@given(
    coefficients=st.lists(
        st.floats(-2.0, 2.0, allow_nan=False), min_size=2 * (2 * 3 + 1), max_size=2 * (2 * 3 + 1)
    ),
    period=st.floats(0.2, 5.0),
)
def test_fit_recovers_any_trig_polynomial(coefficients: list[float], period: float) -> None:
    c = np.array(coefficients).reshape(2, 7)
    t = np.arange(15) * (period / 15)  # uniform samples over one period
    q = _trig(t, period, c[:, 0], c[:, 1:4], c[:, 4:])
    fit = fit_fourier(t, q, harmonics=3, period=period)
    np.testing.assert_allclose(fit.position(t), q, atol=1e-9)
    np.testing.assert_allclose(fit.cos, c[:, 1:4], atol=1e-9)


def test_cycle_period_is_derived_from_the_data() -> None:
    samples = reference.load_bundled()
    cycle, period = reference.cycle_period(samples)
    assert len(cycle) == 74  # the last row (next heel strike) is dropped
    assert period == pytest.approx(74 / 60, abs=1e-6)
    assert cycle.t[-1] == samples.t[-2]
    open_cycle, open_period = reference.cycle_period(samples, closed=False)
    assert len(open_cycle) == 75
    assert open_period == pytest.approx(75 / 60, abs=1e-6)
    # A different spacing gives a different period: nothing is hard-coded.
    slow = GaitSamples(samples.t * 2.0, samples.q, "slow")
    assert reference.cycle_period(slow)[1] == pytest.approx(2 * 74 / 60, abs=1e-6)


def test_default_fit_residual_is_a_fraction_of_a_degree() -> None:
    # Numbers behind DEFAULT_HARMONICS (scripts/fit_reference.py): max 0.30 / 0.21 deg.
    samples = reference.load_bundled()
    cycle, _ = reference.cycle_period(samples)
    fit = fit_cycle(samples)
    assert fit.harmonics == reference.DEFAULT_HARMONICS == 12
    residual = np.degrees(np.abs(fit.position(cycle.t) - cycle.q)).max(axis=1)
    np.testing.assert_allclose(residual, [0.2987, 0.2060], atol=1e-3)
    # The seam: the fit closes the 1 deg jump between the last row and the first.
    assert np.degrees(abs(fit.position(fit.period)[0, 0] - samples.q[0, 0])) < 0.35


def test_fit_errors() -> None:
    t = np.linspace(0.0, 1.0, 5, endpoint=False)
    q = np.zeros((2, 5))
    with pytest.raises(ConfigError, match="3 harmonics need at least 7 samples, got 5"):
        fit_fourier(t, q, harmonics=3, period=1.0)
    with pytest.raises(ConfigError, match="period must be finite and > 0"):
        fit_fourier(t, q, harmonics=1, period=0.0)
    with pytest.raises(ConfigError, match="harmonics must be >= 0"):
        fit_fourier(t, q, harmonics=-1, period=1.0)
    with pytest.raises(ConfigError, match="harmonics must be an integer"):
        fit_fourier(t, q, harmonics=2.0, period=1.0)  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match=r"shape \(2, 5\)"):
        fit_fourier(t, np.zeros((3, 5)), harmonics=1, period=1.0)
    # Samples one period apart have the same phase: 6 samples, only 3 distinct phases.
    t_rep = np.array([0.0, 0.3, 0.6, 1.0, 1.3, 1.6])
    with pytest.raises(ConfigError, match="do not determine 2 harmonics"):
        fit_fourier(t_rep, np.zeros((2, 6)), harmonics=2, period=1.0)


def test_non_uniform_samples_have_no_derived_period() -> None:
    s = GaitSamples(np.array([0.0, 0.1, 0.3, 0.4]), np.zeros((2, 4)), "uneven")
    with pytest.raises(ConfigError, match="not uniformly spaced"):
        reference.cycle_period(s)


def test_containers_are_read_only_without_freezing_inputs() -> None:
    t, q = np.array([0.0, 0.5, 1.0]), np.zeros((2, 3))
    s = GaitSamples(t, q, "x")
    assert not s.t.flags.writeable and not s.q.flags.writeable
    assert t.flags.writeable and q.flags.writeable
    mean = np.zeros(2)
    fit = FourierSeries(1.0, mean, np.zeros((2, 1)), np.zeros((2, 1)))
    assert not fit.mean.flags.writeable and mean.flags.writeable


def test_harmonics_above_the_bound_are_refused_before_the_fit(tmp_path: Path) -> None:
    # The report's 20,000-sample file with 9,999 harmonics allocated a 1.49 GiB design
    # matrix; the bound is checked before any array is built.
    t = np.arange(20_000) * 1e-3
    q = np.vstack([np.sin(2 * np.pi * t), np.cos(2 * np.pi * t)])
    with pytest.raises(exoctl.ConfigError, match=r"harmonics must be <= 100, got 9999"):
        reference.fit_fourier(t, q, harmonics=9999, period=20.0)
    with pytest.raises(exoctl.ConfigError, match=r"ReferenceSpec.harmonics must be <= 100"):
        exoctl.ReferenceSpec(harmonics=reference.MAX_HARMONICS + 1)
    assert exoctl.ReferenceSpec(harmonics=reference.MAX_HARMONICS).harmonics == 100
    path = tmp_path / "s.toml"
    path.write_text('controller = "csmc"\n[reference]\nharmonics = 9999\n')
    with pytest.raises(exoctl.ConfigError, match=r"harmonics must be <= 100, got 9999"):
        exoctl.Scenario.load(path)


def test_a_duplicate_column_is_refused_by_name(tmp_path: Path) -> None:
    # The first of two hip_flexion_r columns was used silently.
    path = tmp_path / "dup.mot"
    path.write_text(
        "walk\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\thip_flexion_r\n"
        "0.0\t1\t2\t3\n0.1\t1\t2\t3\n"
    )
    with pytest.raises(
        ConfigError, match=r"dup.mot: line 4: column 'hip_flexion_r' appears 2 times"
    ):
        reference.load_mot(path)
    csv_path = tmp_path / "dup.csv"
    csv_path.write_text("t,hip,knee,hip\n0,0,0,1\n0.1,0,0,1\n")
    with pytest.raises(ConfigError, match=r"dup.csv: line 1: column 'hip' appears 2 times"):
        reference.load_csv(csv_path, columns=("t", "hip", "knee"))


@pytest.mark.parametrize("cell", ["1_0", "1_000.5", "\u0661", "\uff11"])
def test_underscores_and_non_ascii_digits_are_not_numbers(tmp_path: Path, cell: str) -> None:
    # float("1_0") is 10 and float("\u0661") (an Arabic-Indic one) is 1: a typo in a file
    # became a value.
    path = tmp_path / "u.csv"
    path.write_text(f"time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n0.1,{cell},0\n")
    with pytest.raises(
        ConfigError, match=r"u.csv: line 3: hip_flexion_rad is not a plain number: "
    ):
        reference.load_csv(path)
    table = tmp_path / "torque.csv"
    table.write_text(f"hip,knee\n0,{cell}\n")
    with pytest.raises(ConfigError, match=r"torque.csv: line 2: knee is not a plain number"):
        reference.load_torque_table(table)


def _dense_fit(t: np.ndarray, q: np.ndarray, harmonics: int, period: float) -> np.ndarray:
    # The fit as it was: one lstsq of the whole n x (2H + 1) design matrix.
    phase = np.outer(t, np.arange(1, harmonics + 1) * (2.0 * math.pi / period))
    design = np.hstack([np.ones((t.size, 1)), np.cos(phase), np.sin(phase)])
    return np.linalg.lstsq(design, q.T, rcond=None)[0]


def _dense_derivative(series: FourierSeries, t: np.ndarray, order: int) -> np.ndarray:
    w = np.arange(1, series.harmonics + 1) * series.omega
    d = np.zeros((2, t.size))
    for h in range(series.harmonics):
        # d^r/dt^r cos(wt) = w^r cos(wt + r pi/2); sin likewise.
        shift = w[h] * t + order * math.pi / 2
        d += w[h] ** order * (
            np.outer(series.cos[:, h], np.cos(shift)) + np.outer(series.sin[:, h], np.sin(shift))
        )
    return d + (series.mean[:, None] if order == 0 else 0.0)


@pytest.mark.parametrize("harmonics", [0, 1, 12, 30])
def test_blockwise_fit_and_evaluation_equal_the_dense_ones(
    harmonics: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Blocks of 4096 values: the 3000 samples are fitted by the blockwise normal
    # equations, and evaluated in several blocks of times.
    monkeypatch.setattr(reference, "_BLOCK_ELEMENTS", 2**12)
    t = np.linspace(0.0, 1.2, 3000, endpoint=False)
    q = np.vstack([np.sin(2 * np.pi * t / 1.2) + 0.1 * np.cos(6 * np.pi * t / 1.2), 0.3 * t])
    series = fit_fourier(t, q, harmonics=harmonics, period=1.2)
    coef = _dense_fit(t, q, harmonics, 1.2)
    np.testing.assert_allclose(series.mean, coef[0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(series.cos, coef[1 : harmonics + 1].T, rtol=0, atol=1e-12)
    np.testing.assert_allclose(series.sin, coef[harmonics + 1 :].T, rtol=0, atol=1e-12)
    times = np.linspace(-3.0, 7.0, 70_001)  # several blocks of times
    for order in range(4):
        dense = _dense_derivative(series, times, order)
        scale = max(1.0, float(np.abs(dense).max()))
        got = series.derivative(times, order)
        np.testing.assert_allclose(got, dense, rtol=0, atol=1e-12 * scale)


def test_a_max_steps_evaluation_stays_within_its_output_memory() -> None:
    import tracemalloc

    series = fit_cycle(reference.load_bundled(), reference.DEFAULT_HARMONICS)
    t = np.arange(exoctl._core.MAX_STEPS + 1) * 1e-3  # duration 10,000 s at 1 ms
    tracemalloc.start()
    try:
        out = series.velocity(t)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert out.shape == (2, t.size)
    # The result (160 MB) and a few blocks; the dense phases were 12 x 10^7 x 8 B = 0.9 GB.
    assert peak < out.nbytes + 64 * 2**20


def test_a_large_fit_needs_no_design_matrix() -> None:
    import tracemalloc

    n, harmonics = 200_000, reference.MAX_HARMONICS
    t = np.arange(n) * 1e-5
    q = np.vstack([np.sin(2 * np.pi * t / 2.0), np.cos(2 * np.pi * t / 2.0)])
    tracemalloc.start()
    try:
        series = fit_fourier(t, q, harmonics=harmonics, period=2.0)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert series.cos[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert series.sin[0, 0] == pytest.approx(1.0, abs=1e-9)
    # The whole design matrix alone would be n x 201 x 8 B = 322 MB.
    assert peak < 32 * 2**20


def test_a_directory_as_reference_path_says_so(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="a directory, not a reference file"):
        reference.load(tmp_path)


def test_a_small_fit_is_the_dense_least_squares_bit_for_bit() -> None:
    # The bundled stride (74 samples) is below one block: the SVD of the whole design
    # matrix, as before, so every documented run is unchanged.
    cycle, period = reference.cycle_period(reference.load_bundled())
    t = cycle.t - cycle.t[0]
    series = fit_fourier(t, cycle.q, harmonics=12, period=period)
    coef = _dense_fit(t, cycle.q, 12, period)
    assert np.array_equal(series.mean, coef[0]) and np.array_equal(series.cos, coef[1:13].T)
