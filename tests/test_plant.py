"""The built-in continuous plant against a converged integration, on the paper's runs."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import exoctl
from exoctl import Scenario, _core


def test_integrate_default_is_the_core_default() -> None:
    assert "substeps=2" in (inspect.signature(_core.integrate).__str__())
    assert _core.DEFAULT_SUBSTEPS == 2 == Scenario.paper().substeps


@pytest.mark.parametrize("name", ["csmc", "ftsmc", "afoftsmc"])
def test_default_plant_within_1e9_rad_of_converged_integration(name: str) -> None:
    # The torque sequence (control plus disturbance) of the paper's 3 s closed loop,
    # replayed open loop: the default plant must stay within 1e-9 rad of 64 RK4 steps
    # per period, itself converged (64 vs 128 steps agree to 1e-13 rad).
    sc = Scenario.paper().replace(controller=name)
    res = exoctl.simulate(sc)
    leg = sc.leg.build()
    tau = np.ascontiguousarray(res.tau + res.disturbance)
    x0 = [*res.q[:, 0], *res.qd[:, 0]]

    def replay(substeps: int) -> np.ndarray:
        out = _core.integrate(leg=leg, x0=x0, tau=tau, dt=sc.dt, substeps=substeps)
        return out["q"]

    default, converged, finer = replay(_core.DEFAULT_SUBSTEPS), replay(64), replay(128)
    assert np.abs(converged - finer).max() < 1e-13
    assert np.abs(default - converged).max() < 1e-9
    # And the replay is exactly the closed loop's own trajectory.
    assert default[:, :-1].tobytes() == res.q.tobytes()


def test_integrate_rejects_bad_shapes() -> None:
    leg = Scenario.paper().leg.build()
    with pytest.raises(exoctl.ConfigError, match=r"shape \(2, N\)"):
        _core.integrate(leg=leg, x0=[0.0] * 4, tau=np.zeros((3, 5)), dt=0.001)
    with pytest.raises(exoctl.ConfigError, match="substeps"):
        _core.integrate(leg=leg, x0=[0.0] * 4, tau=np.zeros((2, 5)), dt=0.001, substeps=0)
