"""`exoctl.Controller`: the per-step controller for external loops."""

from __future__ import annotations

import numpy as np
import pytest

import exoctl
from exoctl import Scenario


@pytest.mark.parametrize("name", ["csmc", "ftsmc", "afoftsmc"])
def test_step_reproduces_the_runner_bit_for_bit(name: str) -> None:
    # Feeding the states a closed-loop run recorded back into a fresh Controller must
    # give the same torques and sliding variables: the runner and the per-step object
    # are the same core code.
    sc = Scenario.paper().replace(controller=name, duration=0.3)
    res = exoctl.simulate(sc)
    ctrl = exoctl.Controller(name, dt=sc.dt)
    x = np.vstack([res.q, res.qd])
    xr = np.vstack([res.q_ref, res.qd_ref])
    n = res.t.size
    for k in range(n - 1):
        tau, s = ctrl.step(x[:, k].tolist(), xr[:, k].tolist(), xr[:, k + 1].tolist())
        assert tau == (res.tau[0, k], res.tau[1, k])
        assert s == (res.s[0, k], res.s[1, k])


def test_reset_and_properties() -> None:
    ctrl = exoctl.Controller("afoftsmc", params={"memory": 10, "sigma": 2.0})
    x, r = [0.1, -0.2, 0.0, 0.0], [0.12, -0.25, 0.1, -0.1]
    first = ctrl.step(x, r, r)
    ctrl.step(x, r, r)
    ctrl.reset()
    assert ctrl.step(x, r, r) == first
    assert ctrl.name == "afoftsmc" and ctrl.dt == 0.001
    assert ctrl.params["memory"] == 10 and ctrl.params["sigma"] == [2.0, 2.0]
    assert ctrl.params["lambda"] == -1.7
    assert isinstance(ctrl.leg, exoctl.LegParams)


def test_accepts_numpy_arrays_and_tuples() -> None:
    ctrl = exoctl.Controller("csmc")
    a = ctrl.step(np.zeros(4), np.full(4, 0.01), np.full(4, 0.01))
    ctrl.reset()
    b = ctrl.step((0.0,) * 4, (0.01,) * 4, (0.01,) * 4)
    assert a == b


def test_bad_construction_raises_config_error() -> None:
    with pytest.raises(exoctl.ConfigError, match="unknown controller `pid`"):
        exoctl.Controller("pid")
    with pytest.raises(exoctl.ConfigError, match="`memory`"):
        exoctl.Controller("afoftsmc", params={"memory": 0})
    with pytest.raises(exoctl.ConfigError, match="`dt`"):
        exoctl.Controller("csmc", dt=-1.0)
    with pytest.raises(ValueError, match="length 4"):
        exoctl.Controller("csmc").step([0.0] * 3, [0.0] * 4, [0.0] * 4)
