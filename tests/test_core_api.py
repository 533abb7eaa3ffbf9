"""The compiled core's Python API and exoctl.simulate: shapes, dtypes, error mapping."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import exoctl
from exoctl import _core
from exoctl.scenario import DisturbanceSpec, LegSpec, Scenario
from exoctl.simulation import SERIES, Result, reference_trajectory

KEYS = ("t", *SERIES)


# ----------------------------------------------------------------------------- exceptions


def test_exception_hierarchy() -> None:
    assert issubclass(_core.ConfigError, _core.ExoError)
    assert issubclass(_core.ConfigError, ValueError)
    assert issubclass(_core.DivergenceError, _core.ExoError)
    assert not issubclass(_core.DivergenceError, ValueError)
    assert exoctl.ConfigError is _core.ConfigError
    assert exoctl.DivergenceError is _core.DivergenceError
    assert exoctl.ExoError is _core.ExoError


def test_package_exports() -> None:
    for name in exoctl.__all__:
        assert hasattr(exoctl, name), name
    assert exoctl.LegParams is _core.LegParams
    assert exoctl.PlantError is _core.PlantError and issubclass(_core.PlantError, _core.ExoError)
    assert isinstance(exoctl.__version__, str) and exoctl.__version__[0].isdigit()


# ----------------------------------------------------------------------------- Leg


def test_leg_attributes_and_dict() -> None:
    leg = _core.LegParams(8.0, 5.0, 0.45, 0.42, 0.2, 0.26, 0.18, 0.13)
    assert leg.to_dict() == {
        "m1": 8.0,
        "m2": 5.0,
        "l1": 0.45,
        "l2": 0.42,
        "lc1": 0.2,
        "lc2": 0.26,
        "i1": 0.18,
        "i2": 0.13,
        "g": 9.81,
    }
    assert (leg.m1, leg.lc2, leg.g) == (8.0, 0.26, 9.81)
    with pytest.raises(AttributeError):
        leg.m1 = 1.0  # type: ignore[misc]


def test_winter_leg_of_the_paper_subject() -> None:
    leg = _core.LegParams.winter()
    assert leg.to_dict() == _core.LegParams.winter(72.6, 1.814).to_dict()
    # Winter's table: thigh 0.100 BM and 0.245 H, shank + foot 0.061 BM and 0.246 H.
    assert leg.m1 == pytest.approx(7.26) and leg.m2 == pytest.approx(0.061 * 72.6)
    assert leg.l1 == pytest.approx(0.245 * 1.814) and leg.l2 == pytest.approx(0.246 * 1.814)


def test_with_exo_adds_the_link_masses() -> None:
    leg = _core.LegParams.winter()
    heavier = leg.with_exo(2.0, 0.2, 0.05, 1.0, 0.15, 0.02)
    assert heavier.m1 == pytest.approx(leg.m1 + 2.0)
    assert heavier.m2 == pytest.approx(leg.m2 + 1.0)
    assert heavier.l1 == leg.l1 and heavier.l2 == leg.l2
    assert leg.m1 == pytest.approx(7.26)  # the original is unchanged


@pytest.mark.parametrize(
    ("make", "name"),
    [
        (lambda: _core.LegParams(-1.0, 5.0, 0.45, 0.42, 0.2, 0.26, 0.18, 0.13), "m1"),
        (lambda: _core.LegParams(8.0, 5.0, 0.45, 0.42, 0.5, 0.26, 0.18, 0.13), "lc1"),
        (lambda: _core.LegParams(8.0, 5.0, 0.45, 0.42, 0.2, 0.26, 0.18, float("nan")), "i2"),
        (lambda: _core.LegParams.winter(0.0, 1.8), "body_mass"),
        (lambda: _core.LegParams.winter().with_exo(thigh_mass=-1.0), "thigh_mass"),
    ],
)
def test_leg_validation(make: Any, name: str) -> None:
    with pytest.raises(_core.ConfigError, match=name):
        make()


def test_leg_dynamics_shapes_and_consistency() -> None:
    leg = _core.LegParams.winter()
    q, qd = np.array([0.3, -0.8]), np.array([1.2, -2.0])
    m = leg.mass_matrix(q)
    assert m.shape == (2, 2) and m.dtype == np.float64
    np.testing.assert_allclose(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0)
    assert leg.coriolis(q, qd).shape == (2, 2)
    assert leg.gravity(q).shape == (2,)
    assert isinstance(leg.potential(q), float)
    # kinetic energy is the quadratic form of the mass matrix
    assert leg.kinetic(q, qd) == pytest.approx(0.5 * qd @ m @ qd, rel=1e-12)
    # gravity torque is the gradient of the potential
    h = 1e-6
    grad = [(leg.potential(q + h * d) - leg.potential(q - h * d)) / (2 * h) for d in np.eye(2)]
    np.testing.assert_allclose(leg.gravity(q), grad, rtol=1e-6)


# ----------------------------------------------------------------------------- defaults


def test_controller_defaults_have_the_documented_keys() -> None:
    expected = {
        "csmc": {"c", "q_c", "eps"},
        "ftsmc": {"c1", "c2", "alpha", "q_c", "eps", "law"},
        "afoftsmc": {
            "c1",
            "c2",
            "lambda",
            "beta",
            "eps",
            "m",
            "delta",
            "sigma",
            "alpha",
            "memory",
            "fractional_at",
            "fractional_kernel",
        },
    }
    for name, keys in expected.items():
        assert set(_core.controller_defaults(name)) == keys
    csmc = _core.controller_defaults("csmc")
    assert csmc["c"] == [15.0, 10.0] and csmc["eps"] == [0.01, 0.01]  # Section 4
    afo = _core.controller_defaults("afoftsmc")
    assert (afo["eps"], afo["m"], afo["delta"], afo["alpha"]) == (500.0, 2.0, 160.0, 0.5)
    assert afo["sigma"] == [0.6, 0.6] and afo["lambda"] == -1.7
    assert isinstance(afo["memory"], int) and afo["fractional_at"] in ("next", "current")
    assert afo["fractional_kernel"] == "exact"
    assert _core.controller_defaults("ftsmc")["law"] in ("consistent", "literal")
    with pytest.raises(_core.ConfigError, match="pid"):
        _core.controller_defaults("pid")


# ----------------------------------------------------------------------------- _core.simulate


def _reference(n: int = 20) -> _core.Reference:
    t = np.arange(n + 1) * 0.001
    q_ref = np.vstack([0.2 * np.sin(t), -0.5 + 0.1 * np.cos(t)])
    qd_ref = np.vstack([0.2 * np.cos(t), -0.1 * np.sin(t)])
    return _core.Reference(q_ref, qd_ref, 0.001)


def _job_inputs(**changes: Any) -> dict[str, Any]:
    inputs: dict[str, Any] = dict(
        reference=_reference(),
        leg=_core.LegParams.winter(),
        controller="csmc",
        params={},
        plant="continuous",
        substeps=1,
    )
    inputs.update(changes)
    return inputs


@pytest.mark.parametrize("controller", ["csmc", "ftsmc", "afoftsmc"])
@pytest.mark.parametrize("plant", ["continuous", "discrete"])
def test_core_simulate_shapes_and_dtypes(controller: str, plant: str) -> None:
    inputs = _job_inputs(controller=controller, plant=plant)
    out = _core.simulate(_core.Job(**inputs))
    assert set(out) == set(KEYS)
    assert out["t"].shape == (20,)
    np.testing.assert_allclose(out["t"], np.arange(20) * 0.001, rtol=0, atol=1e-15)
    for key in SERIES:
        assert out[key].shape == (2, 20), key
        assert out[key].dtype == np.float64 and out[key].flags.c_contiguous, key
    ref = inputs["reference"]
    np.testing.assert_array_equal(out["q_ref"], ref.q[:, :20])
    np.testing.assert_array_equal(out["q"][:, 0], ref.q[:, 0])


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"params": {"gain": 1.0}}, "unknown parameter `gain`"),
        ({"params": {"c": [1.0, 2.0, 3.0]}}, "parameter `c`"),
        ({"params": {"q_c": [1e6, 1e6]}}, "q_c"),
        ({"controller": "pid"}, "unknown controller"),
        ({"plant": "rk4"}, "unknown plant"),
        ({"substeps": 0}, "substeps"),
        ({"substeps": 2.0}, "non-negative integer"),
        ({"disturbance": "step"}, "unknown disturbance"),
        ({"initial_error": [0.0, 0.0, 0.0]}, "initial_error"),
        ({"initial_error": [np.nan, 0.0, 0.0, 0.0]}, "x0"),
        ({"amplitude": 1 + 2j}, "real number"),
        ({"max_torque": [100.0, -1.0]}, "max_torque"),
    ],
)
def test_core_job_config_errors(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(_core.ConfigError, match=message):
        _core.Job(**_job_inputs(**changes))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: _core.Reference(np.zeros((2, 20)), np.zeros((2, 21)), 0.001),
            r"shape \(2, N\+1\)",
        ),
        (lambda: _core.Reference(np.zeros((2, 1)), np.zeros((2, 1)), 0.001), "N >= 1"),
        (lambda: _core.Reference(np.zeros((2, 5)), np.zeros((2, 5)), -0.001), "dt"),
        (lambda: _core.Reference(np.zeros((2, 5)), np.zeros((2, 5)), True), "real number"),
    ],
)
def test_core_reference_errors(make: Any, message: str) -> None:
    with pytest.raises(_core.ConfigError, match=message):
        make()


def test_non_finite_reference_is_refused_by_the_job() -> None:
    q = np.zeros((2, 5))
    q[1, 3] = np.inf
    ref = _core.Reference(q, np.zeros((2, 5)), 0.001)
    with pytest.raises(_core.ConfigError, match="reference"):
        _core.Job(reference=ref, leg=_core.LegParams.winter(), controller="csmc")


def test_absurd_gains_raise_divergence_with_partial_results() -> None:
    sc = Scenario.paper().replace(controller="csmc", params={"c": [1e9, 1e9]})
    with pytest.raises(exoctl.DivergenceError) as info:
        exoctl.simulate(sc)
    err = info.value
    assert isinstance(err.step, int) and 0 < err.step < sc.n_steps
    assert err.t == pytest.approx(err.step * sc.dt)
    assert set(err.partial) == set(KEYS)
    assert err.partial["t"].shape == (err.step,)
    partial = Result.from_arrays(sc, err.partial)
    assert partial.n_steps == err.step
    assert np.all(np.isfinite(partial.q))  # the steps done are finite
    assert f"step {err.step}" in str(err)


# ----------------------------------------------------------------------------- exoctl.simulate


def test_simulate_result_arrays(paper_results: dict[str, Result]) -> None:
    res = paper_results["afoftsmc"]
    assert res.controller == "afoftsmc" and res.scenario == Scenario.paper()
    assert res.n_steps == 3000
    assert res.t.shape == (3000,)
    np.testing.assert_allclose(res.t, np.arange(3000) * 0.001, rtol=0, atol=1e-12)
    for key in SERIES:
        a = getattr(res, key)
        assert a.shape == (2, 3000) and a.dtype == np.float64 and a.flags.c_contiguous, key
        assert not a.flags.writeable, key
    np.testing.assert_array_equal(res.e, res.q_ref - res.q)
    np.testing.assert_array_equal(res.ed, res.qd_ref - res.qd)
    assert np.all(np.isfinite(res.tau))


def test_simulate_inputs_reference_and_initial_error(paper_results: dict[str, Result]) -> None:
    sc = Scenario.paper()
    q_ref, qd_ref = reference_trajectory(sc)
    assert q_ref.shape == qd_ref.shape == (2, 3001)
    for res in paper_results.values():
        np.testing.assert_array_equal(res.q_ref, q_ref[:, :3000])
        np.testing.assert_array_equal(res.qd_ref, qd_ref[:, :3000])
        # e(0) = x_d(0) - x(0) = initial_error
        np.testing.assert_allclose(res.e[:, 0], sc.initial_error[:2], atol=1e-15)
        np.testing.assert_allclose(res.ed[:, 0], sc.initial_error[2:], atol=1e-15)
        # eq. (53): [5 sin k, -5 sin k] with k the step index
        k = np.arange(3000)
        np.testing.assert_allclose(res.disturbance, [5 * np.sin(k), -5 * np.sin(k)], atol=1e-12)
    # The reference repeats with the stride period (74/60 s = 1233.3 steps).
    series = sc.reference.series()
    np.testing.assert_allclose(series.position([0.0]), series.position([series.period]))


@pytest.mark.parametrize("plant", ["continuous", "discrete"])
@pytest.mark.parametrize("controller", ["csmc", "ftsmc", "afoftsmc"])
def test_zero_error_no_disturbance_stays_near_zero(controller: str, plant: str) -> None:
    sc = Scenario.paper().replace(
        controller=controller,
        plant=plant,
        initial_error=(0.0, 0.0, 0.0, 0.0),
        disturbance=DisturbanceSpec.none(),
    )
    res = exoctl.simulate(sc)
    assert np.all(res.e[:, 0] == 0.0)
    assert np.all(res.disturbance == 0.0)
    # Starting on the reference, the error stays below 0.2 deg over the 3 s run
    # (about 2.4 strides), compared with 3 deg (0.0529 rad) in the paper scenario.
    assert np.abs(res.e).max() < 3.5e-3


def test_disturbance_and_model_mismatch_change_the_run(paper_results: dict[str, Result]) -> None:
    base = Scenario.paper().replace(controller="csmc")
    nominal = paper_results["csmc"]
    heavy = exoctl.simulate(base.replace(true_leg=LegSpec(body_mass=90.0, height=1.814)))
    assert not np.array_equal(heavy.q, nominal.q)
    assert np.abs(heavy.tau - nominal.tau).max() > 1.0  # a heavier plant needs more torque
    sin_time = exoctl.simulate(
        base.replace(disturbance=DisturbanceSpec(kind="sin_time", amplitude=2.0, frequency=3.0))
    )
    t = sin_time.t
    expected = 2.0 * np.sin(2 * np.pi * 3.0 * t)
    np.testing.assert_allclose(sin_time.disturbance, [expected, -expected], atol=1e-12)


def test_substeps_refine_the_continuous_plant() -> None:
    base = Scenario.paper().replace(controller="csmc", duration=0.5)
    one, four = (exoctl.simulate(base.replace(substeps=n)) for n in (1, 4))
    assert one.n_steps == four.n_steps == 500
    assert not np.array_equal(one.q, four.q)
    # RK4 at 1 ms is already accurate: substeps change the result only slightly.
    assert np.abs(one.q - four.q).max() < 1e-6


def test_core_parameter_range_errors_name_the_controller() -> None:
    # The core judges ranges when the scenario is built, not only when it runs.
    with pytest.raises(exoctl.ConfigError, match=r"controller 'csmc': .*q_c.*1/dt"):
        Scenario.paper().replace(controller="csmc", params={"q_c": [1e6, 1e6]})


def test_check_controller_judges_ranges_without_running() -> None:
    exoctl._core.check_controller("afoftsmc", {"memory": 10}, 0.001)
    with pytest.raises(exoctl.ConfigError, match=r"`beta` = 1\.5"):
        exoctl._core.check_controller("afoftsmc", {"beta": 1.5}, 0.001)
    with pytest.raises(exoctl.ConfigError, match="unknown parameter `gain`"):
        exoctl._core.check_controller("csmc", {"gain": 1.0}, 0.001)


def test_core_runs_refuse_what_is_not_a_job_with_config_errors() -> None:
    # pyo3's own conversion raised TypeError ("'str' object is not an instance of 'Job'").
    job = exoctl.simulation.job_for(Scenario.paper().replace(duration=0.01))
    core = exoctl._core
    cases = [
        (
            lambda: core.summarize_batch([job, "x"]),
            r"^jobs\[1\] must be an exoctl\._core\.Job, got a str$",
        ),
        (
            lambda: core.simulate_batch("abc"),
            "^jobs must be a sequence of exoctl._core.Job, got a str$",
        ),
        (lambda: core.summarize_batch({"a": job}), "got a dict$"),
        (lambda: core.summarize(None), "^job must be an exoctl._core.Job, got a NoneType$"),
        (lambda: core.simulate(3), "^job must be an exoctl._core.Job, got a int$"),
    ]
    for call, message in cases:
        with pytest.raises(exoctl.ConfigError, match=message):
            call()
    assert len(core.summarize_batch((job, job))["outcome"]) == 2  # a tuple is a sequence


def test_simulate_needs_a_scenario() -> None:
    # Plain TypeError / ValueError before: a caller catching ConfigError missed them.
    for call, name in ((exoctl.simulate, "simulate"), (exoctl.job_for, "job_for")):
        with pytest.raises(
            exoctl.ConfigError,
            match=rf"^{name}\(\) needs an exoctl.Scenario, got {{'controller': 'csmc'}} "
            r"\(dict\) \(build one with Scenario.from_dict\)$",
        ):
            call({"controller": "csmc"})  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match=r"needs an exoctl.Scenario, got 3 \(int\)$"):
        exoctl.job_for(3)  # type: ignore[arg-type]
    with pytest.raises(
        exoctl.ConfigError,
        match=r"simulate_batch\(\) on_error must be one of 'raise', 'return', got 'ignore'",
    ):
        exoctl.simulate_batch([Scenario.paper()], on_error="ignore")  # type: ignore[call-overload]


def test_result_validation() -> None:
    sc = Scenario.paper()
    arrays: dict[str, np.ndarray] = {k: np.zeros((2, 5)) for k in SERIES}
    arrays["t"] = np.zeros(5)
    assert Result.from_arrays(sc, arrays).n_steps == 5
    with pytest.raises(ValueError, match=r"Result.tau must have shape \(2, 5\)"):
        Result.from_arrays(sc, {**arrays, "tau": np.zeros((2, 4))})
    with pytest.raises(ValueError, match="lack s"):
        Result.from_arrays(sc, {k: v for k, v in arrays.items() if k != "s"})


def test_result_does_not_freeze_the_callers_arrays() -> None:
    arrays: dict[str, np.ndarray] = {k: np.zeros((2, 3)) for k in SERIES}
    arrays["t"] = np.zeros(3)
    res = Result.from_arrays(Scenario.paper(), arrays)
    assert not res.q.flags.writeable
    assert arrays["q"].flags.writeable
    arrays["q"][0, 0] = 1.0  # the caller may still write to its own array


# ----------------------------------------------------------------------------- SOE kernel


def test_soe_kernel_tracks_the_exact_kernel() -> None:
    base = Scenario.paper().replace(controller="afoftsmc", duration=1.0)
    for memory in (100, 2000):
        exact = exoctl.simulate(base.replace(params={"memory": memory}))
        soe = exoctl.simulate(base.replace(params={"memory": memory, "fractional_kernel": "soe"}))
        # The kernels differ by ~1e-9 relative in the weights; the closed loop keeps it small.
        assert np.max(np.abs(soe.q - exact.q)) < 1e-8
        assert np.max(np.abs(soe.tau - exact.tau)) < 1e-5 * np.max(np.abs(exact.tau))


def test_soe_kernel_rejects_bad_input() -> None:
    with pytest.raises(_core.ConfigError, match="fractional_kernel"):
        _core.check_controller("afoftsmc", {"fractional_kernel": "fast"})
    with pytest.raises(_core.ConfigError, match="lambda"):
        _core.check_controller("afoftsmc", {"fractional_kernel": "soe", "lambda": -2.5})
    _core.check_controller("afoftsmc", {"fractional_kernel": "soe", "memory": 10**6})
