"""The core's metrics mode (``_core.summarize``/``summarize_batch``): each row equals the
indicators computed from the run's trace with :mod:`exoctl.metrics`, for every controller,
for finished runs and for runs that stopped (diverged, joint limit)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import exoctl
from exoctl import _core
from exoctl.scenario import DisturbanceSpec, LimitsSpec, Scenario
from exoctl.simulation import job_for
from exoctl.study import engine

NAMES = [c[0] for c in _core.METRIC_COLUMNS]


def from_trace(sc: Scenario, arrays: dict[str, np.ndarray]) -> dict[str, float]:
    """The row computed from a (possibly partial) trace: the oracle."""
    res = exoctl.Result.from_arrays(sc, arrays)
    e, tau, qd, dt = res.e, res.tau, res.qd, sc.dt
    n, steps = e.shape[1], sc.n_steps
    nan2 = np.full(2, math.nan)

    def window(f, a: np.ndarray, need: int = 1) -> np.ndarray:  # type: ignore[no-untyped-def]
        return f(a) if a.shape[1] >= need else nan2

    dtau = np.abs(np.diff(tau, axis=1))
    cols = {
        "rmse": window(exoctl.metrics.rmse, e),
        "mae": window(exoctl.metrics.mae, e),
        "mte": window(exoctl.metrics.max_error, e),
        "rmse_paper": window(exoctl.metrics.rmse, e[:, 1:]),
        "mae_paper": window(exoctl.metrics.mae, e[:, 1:]),
        "mte_paper": window(exoctl.metrics.max_error, e[:, 1:]),
        "late_max": window(exoctl.metrics.max_error, e[:, math.ceil(steps / 2) :]),
        "peak_tau": window(exoctl.metrics.peak_torque, tau),
        "peak_dtau": window(lambda d: np.max(d, axis=1) / dt, dtau),
        "chattering": window(exoctl.metrics.chattering, tau, 2),
        "energy": np.sum(np.abs(tau * qd), axis=1) * dt if n else nan2,
    }
    row = {f"{j}_{k}": float(v[i]) for i, j in enumerate(("hip", "knee")) for k, v in cols.items()}
    hit = np.zeros(n, dtype=bool)
    lim = sc.limits
    if lim.max_torque is not None:
        hit |= np.any(np.abs(tau) >= np.asarray(lim.max_torque)[:, None] * (1 - 1e-12), axis=0)
    if lim.max_rate is not None and n > 1:
        cap = np.asarray(lim.max_rate)[:, None] * dt * (1 - 1e-9)
        hit[1:] |= np.any(dtau >= cap, axis=0)
    row["saturated"] = float(np.mean(hit)) if n else math.nan
    return row


def assert_row_equals(got: np.ndarray, want: dict[str, float]) -> None:
    assert list(want) == NAMES
    for name, g in zip(NAMES, got.tolist(), strict=True):
        w = want[name]
        if math.isnan(w):
            assert math.isnan(g), name
        else:
            assert g == pytest.approx(w, rel=1e-12, abs=1e-300), name


def run_trace(sc: Scenario) -> tuple[str, int, dict[str, np.ndarray]]:
    """Outcome, stop step and the trace of `sc`, from ``exoctl.simulate``."""
    try:
        res = exoctl.simulate(sc)
    except exoctl.DivergenceError as err:
        return "diverged", err.step, err.partial
    except exoctl.JointLimitError as err:
        return "joint_limit", err.step, err.partial
    return "ok", -1, {"t": res.t, **{k: getattr(res, k) for k in exoctl.simulation.SERIES}}


BASE = Scenario.paper().replace(duration=0.6)
CASES = {
    f"{c}-{kind}": sc.replace(controller=c)
    for c in exoctl.scenario.CONTROLLERS
    for kind, sc in {
        "ok": BASE,
        "limits": BASE.replace(limits=LimitsSpec.exoskeleton()),
        "mismatch": BASE.replace(
            disturbance=DisturbanceSpec(kind="paper", amplitude=8.0),
            initial_error=(0.02, -0.04, 0.1, 0.0),
        ),
        # The reference hip angle passes -0.35 rad at about 0.52 s.
        "joint_limit": BASE.replace(
            limits=LimitsSpec(joint_min=(-0.35, -2.0), joint_max=(1.0, 1.0))
        ),
        "diverged": BASE.replace(disturbance=DisturbanceSpec(kind="paper", amplitude=1e306)),
    }.items()
}
CASES["csmc-diverged-late"] = BASE.replace(controller="csmc", params={"c": [1e9, 1e9]})


@pytest.mark.parametrize("name", sorted(CASES))
def test_core_row_equals_metrics_on_the_trace(name: str) -> None:
    sc = CASES[name]
    outcome, step, arrays = run_trace(sc)
    expected = name.rsplit("-", 1)[-1] if "-diverged" in name or "joint_limit" in name else "ok"
    if name == "csmc-diverged-late":
        expected = "diverged"
    assert outcome == expected
    row = _core.summarize(job_for(sc))
    assert (row["outcome"], row["stop_step"]) == (outcome, step)
    assert row["steps"] == arrays["q"].shape[1]
    assert_row_equals(row["metrics"], from_trace(sc, arrays))
    if outcome == "ok":
        assert row["error"] == ""
    else:
        assert f"step {step}" in row["error"]


def test_stopped_runs_keep_the_steps_before_the_stop() -> None:
    late = _core.summarize(job_for(CASES["csmc-diverged-late"]))
    assert 0 < late["stop_step"] < BASE.n_steps and late["steps"] == late["stop_step"]
    assert np.isfinite(late["metrics"][NAMES.index("hip_rmse")])
    limited = _core.summarize(job_for(CASES["afoftsmc-joint_limit"]))
    assert limited["outcome"] == "joint_limit"
    assert BASE.n_steps // 2 < limited["stop_step"] < BASE.n_steps  # late window not empty
    assert np.isfinite(limited["metrics"][NAMES.index("hip_late_max")])


def test_batch_rows_are_bit_identical_to_single_runs() -> None:
    scenarios = [CASES[k] for k in sorted(CASES)]
    batch = _core.summarize_batch([job_for(sc) for sc in scenarios])
    assert batch["metrics"].shape == (len(scenarios), len(NAMES))
    assert batch["metrics"].dtype == np.float64 and batch["stop_step"].dtype == np.int64
    for i, sc in enumerate(scenarios):
        one = _core.summarize(job_for(sc))
        np.testing.assert_array_equal(batch["metrics"][i], one["metrics"])
        assert batch["outcome"][i] == one["outcome"] and batch["error"][i] == one["error"]
        assert batch["stop_step"][i] == one["stop_step"] and batch["steps"][i] == one["steps"]
    assert _core.summarize_batch([])["metrics"].shape == (0, len(NAMES))


def test_python_plant_runs_in_metrics_mode_through_the_same_runner() -> None:
    class Core:
        """A Python plant replaying the core's own plant, step by step."""

        def __init__(self, sc: Scenario) -> None:
            self.sc = sc

        def reset(self, x0: np.ndarray) -> None:
            self.x = np.array(x0, dtype=float)
            self.leg = self.sc.true_leg or self.sc.leg

        def step(self, tau: np.ndarray) -> np.ndarray:
            out = _core.integrate(
                leg=self.leg.build(), x0=self.x, tau=np.asarray(tau)[:, None], dt=self.sc.dt
            )
            self.x = np.concatenate([out["q"][:, 1], out["qd"][:, 1]])
            return self.x

    sc = BASE.replace(duration=0.05)
    via_python = _core.summarize(job_for(sc), plant=Core(sc))
    np.testing.assert_array_equal(via_python["metrics"], _core.summarize(job_for(sc))["metrics"])

    class Failing(Core):
        def step(self, tau: np.ndarray) -> np.ndarray:
            raise RuntimeError("sensor lost")

    with pytest.raises(exoctl.PlantError, match="sensor lost") as info:
        _core.summarize(job_for(sc), plant=Failing(sc))
    assert info.value.partial["steps"] == 1  # step 0 was recorded before the plant failed


def test_the_table_columns_are_the_cores() -> None:
    assert [c.name for c in engine.METRIC_COLUMNS] == NAMES
    assert engine.METRICS[:3] == ("hip_rmse", "hip_mae", "hip_mte")
    assert {c.name: c.unit for c in engine.METRIC_COLUMNS}["knee_energy"] == "J"
    assert list(_core.OUTCOMES) == list(engine.OUTCOMES[:3])
