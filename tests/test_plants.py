"""Python plants through the one Rust runner: same loop, same limits, same stops."""

from __future__ import annotations

import os
import signal
import threading
from typing import Any

import numpy as np
import pytest

import exoctl
from exoctl import _core, plants
from exoctl.scenario import Scenario

SERIES = ("q", "qd", "tau", "s", "disturbance")


class Builtin:
    """The built-in continuous plant, stepped from Python (exoctl._core.integrate)."""

    def __init__(self, leg: exoctl.LegParams, dt: float = 0.001) -> None:
        self.leg, self.dt = leg, dt
        self.resets = 0

    def reset(self, x0: np.ndarray) -> None:
        assert x0.dtype == np.float64 and x0.shape == (4,)
        self.x = x0.copy()
        self.resets += 1

    def step(self, tau: np.ndarray) -> np.ndarray:
        assert tau.shape == (2,)
        out = _core.integrate(leg=self.leg, x0=self.x, tau=tau.reshape(2, 1), dt=self.dt)
        self.x = np.concatenate([out["q"][:, 1], out["qd"][:, 1]])
        return self.x


def test_a_python_plant_runs_the_same_loop_bit_for_bit() -> None:
    sc = Scenario.paper().replace(duration=0.3)
    plant = Builtin(sc.leg.build())
    ours = exoctl.simulate(sc, plant=plant)
    builtin = exoctl.simulate(sc)
    for name in SERIES:
        assert getattr(ours, name).tobytes() == getattr(builtin, name).tobytes(), name
    assert plant.resets == 1


def test_a_python_plant_gets_the_same_limits_and_safe_stop() -> None:
    limits = exoctl.LimitsSpec(max_torque=(100.0, 60.0), max_rate=(1e4, 1e4))
    sc = Scenario.paper().replace(duration=0.3, limits=limits)
    ours = exoctl.simulate(sc, plant=Builtin(sc.leg.build()))
    assert np.all(np.abs(ours.tau[0]) <= 100.0) and np.all(np.abs(ours.tau[1]) <= 60.0)
    assert np.all(np.abs(np.diff(ours.tau, axis=1)) <= 1e4 * sc.dt * (1 + 1e-12))
    assert ours.tau.tobytes() == exoctl.simulate(sc).tau.tobytes()
    runaway = Scenario.paper().replace(
        controller="ftsmc", params={"law": "literal"}, limits=exoctl.LimitsSpec.exoskeleton()
    )
    with pytest.raises(exoctl.JointLimitError) as builtin:
        exoctl.simulate(runaway)
    with pytest.raises(exoctl.JointLimitError) as py:
        exoctl.simulate(runaway, plant=Builtin(runaway.leg.build()))
    assert (py.value.step, py.value.joint) == (builtin.value.step, builtin.value.joint)
    assert py.value.partial["q"].tobytes() == builtin.value.partial["q"].tobytes()


class Failing:
    def __init__(self, at: int, error: BaseException) -> None:
        self.at, self.error, self.k = at, error, 0

    def reset(self, x0: Any) -> None:
        self.x = list(x0)
        self.k = 0

    def step(self, tau: Any) -> list[float]:
        if self.k == self.at:
            raise self.error
        self.k += 1
        return self.x


def test_a_plant_exception_stops_the_run_with_its_step_and_partial_trace() -> None:
    sc = Scenario.paper().replace(duration=0.1)
    with pytest.raises(exoctl.PlantError, match=r"step 40 .*ZeroDivisionError: boom") as info:
        exoctl.simulate(sc, plant=Failing(40, ZeroDivisionError("boom")))
    err = info.value
    assert isinstance(err, exoctl.ExoError) and isinstance(err.__cause__, ZeroDivisionError)
    assert err.step == 40 and err.t == pytest.approx(0.04)
    partial = exoctl.Result.from_arrays(sc, err.partial)
    assert partial.n_steps == 41  # step 40's torque was computed and recorded
    assert np.all(np.isfinite(partial.tau))


class Returns:
    def __init__(self, value: Any) -> None:
        self.value = value

    def reset(self, x0: Any) -> None:
        pass

    def step(self, tau: Any) -> Any:
        return self.value


@pytest.mark.parametrize(
    ("value", "cause"),
    [
        ([0.0, 0.0, 0.0], "sequence of 4 real numbers"),
        ("abcd", "sequence of 4 real numbers"),
        ([0.0, 0.0, 0.0, 1j], "real number"),
        (None, "sequence of 4 real numbers"),
    ],
)
def test_a_wrong_state_from_the_plant_is_a_plant_error(value: Any, cause: str) -> None:
    sc = Scenario.paper().replace(duration=0.01)
    with pytest.raises(exoctl.PlantError, match=cause) as info:
        exoctl.simulate(sc, plant=Returns(value))
    assert info.value.step == 0 and isinstance(info.value.__cause__, exoctl.ConfigError)


def test_a_non_finite_state_from_the_plant_is_divergence() -> None:
    sc = Scenario.paper().replace(duration=0.01)
    with pytest.raises(exoctl.DivergenceError) as info:
        exoctl.simulate(sc, plant=Returns([np.nan, 0.0, 0.0, 0.0]))
    assert info.value.step == 1


def test_an_object_without_the_methods_is_refused() -> None:
    with pytest.raises(exoctl.ConfigError, match=r"needs methods reset\(x0\) and step\(tau\)"):
        exoctl.simulate(Scenario.paper().replace(duration=0.01), plant=object())  # type: ignore[arg-type]


def test_ctrl_c_inside_a_plant_step_is_an_interrupt() -> None:
    sc = Scenario.paper().replace(duration=0.01)
    with pytest.raises(KeyboardInterrupt):
        exoctl.simulate(sc, plant=Failing(3, KeyboardInterrupt()))


@pytest.mark.skipif(not hasattr(signal, "SIGINT"), reason="needs SIGINT")
def test_ctrl_c_stops_a_python_plant_run() -> None:
    sc = Scenario.paper().replace(duration=1000.0, controller="csmc")

    class Slow(Returns):
        def step(self, tau: Any) -> Any:
            return self.value

    plant = Slow(list(exoctl.job_for(sc).x0))
    timer = threading.Timer(0.2, os.kill, args=(os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            exoctl.simulate(sc, plant=plant)
    finally:
        timer.cancel()


def test_the_registry_lists_core_and_python_plants() -> None:
    assert plants.names()[:2] == tuple(_core.PLANTS) == ("continuous", "discrete")
    assert {"opensim-leg", "opensim-human"} <= set(plants.names())
    assert plants.get("continuous").in_core and not plants.get("opensim-leg").in_core
    with pytest.raises(exoctl.ConfigError, match="unknown plant 'mujoco'"):
        plants.get("mujoco")
    for not_a_name in (5, None, True):
        with pytest.raises(exoctl.ConfigError, match=r"plant must be a plant's name, got \w+ \("):
            exoctl.Scenario.realistic(plant=not_a_name)  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match="core's plants"):
        plants.register(plants.PlantEntry("discrete", "mine", factory="x:y"))


def test_a_registered_plant_is_named_by_scenarios() -> None:
    plants.register(
        plants.PlantEntry("test-numpy", "a test plant", factory=f"{__name__}:_numpy_plant_for")
    )
    try:
        sc = Scenario.paper().replace(duration=0.2, plant="test-numpy")
        ours = exoctl.simulate(sc)
        assert ours.q.tobytes() == exoctl.simulate(sc.replace(plant="continuous")).q.tobytes()
        (batch,) = exoctl.simulate_batch([sc])
        assert batch.q.tobytes() == ours.q.tobytes()
    finally:
        plants._REGISTRY.pop("test-numpy")


def _numpy_plant_for(scenario: Scenario) -> Builtin:
    return Builtin(scenario.plant_leg.build(), scenario.dt)


def test_an_endless_state_from_the_plant_is_refused_not_drained() -> None:
    import itertools

    sc = Scenario.paper().replace(duration=0.01)
    with pytest.raises(exoctl.PlantError, match="sequence of 4 real numbers"):
        exoctl.simulate(sc, plant=Returns(itertools.count()))


@pytest.mark.parametrize("error", [SystemExit(3), GeneratorExit(), KeyboardInterrupt()])
def test_a_plant_asking_to_stop_the_program_is_not_a_plant_fault(error: BaseException) -> None:
    # SystemExit and GeneratorExit were wrapped as a PlantError (a fault of this run, and
    # a batch went on with the next scenario); they propagate unchanged, as Ctrl-C does.
    sc = Scenario.paper().replace(duration=0.05)
    with pytest.raises(type(error)) as info:
        exoctl.simulate(sc, plant=Failing(10, error))
    assert info.value is error and not isinstance(info.value, exoctl.ExoError)
    # In a batch too, whose Python-plant runs go through simulate().
    _EXITING[:] = [error]
    plants.register(
        plants.PlantEntry("test-exiting", "a test plant", factory=f"{__name__}:_exiting_plant")
    )
    try:
        with pytest.raises(type(error)) as info:
            exoctl.simulate_batch([sc.replace(plant="test-exiting"), sc], on_error="return")
        assert info.value is error
    finally:
        plants._REGISTRY.pop("test-exiting")
    # And in the core's metrics mode, which studies use: the core lets it through.
    with pytest.raises(type(error)) as info:
        job = exoctl.job_for(sc.replace(plant="opensim-leg"))
        exoctl._core.summarize(job, plant=Failing(10, error))
    assert info.value is error
    # An Exception is still this run's PlantError.
    with pytest.raises(exoctl.PlantError, match="RuntimeError: x"):
        exoctl.simulate(sc, plant=Failing(10, RuntimeError("x")))


_EXITING: list[BaseException] = []


def _exiting_plant(scenario: Scenario) -> Failing:
    return Failing(5, _EXITING[0])
