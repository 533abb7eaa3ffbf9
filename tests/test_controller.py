"""`exoctl.Controller`: the per-step controller for external loops."""

from __future__ import annotations

import copy
import math
import pickle
import struct
from collections.abc import Callable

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


def test_samples_that_are_not_four_reals_are_config_errors() -> None:
    ctrl = exoctl.Controller("afoftsmc")
    z = np.zeros(4)
    before = ctrl.__getstate__()
    cases = [
        ([True] * 4, "expected a real number, got True"),
        (np.ones(4, dtype=complex), "expected a real number, got np.complex128"),
        (np.zeros(5), "must be a sequence of 4 real numbers"),
        (np.zeros((2, 2)), "must be a sequence of 4 real numbers"),
        (["0"] * 4, "expected a real number, got '0'"),
        ([None] * 4, "expected a real number, got None"),
        (np.array(0.0), "must be a sequence of 4 real numbers"),
        ("abcd", "must be a sequence of 4 real numbers"),
    ]
    for bad, message in cases:
        for position, name in enumerate(("x", "x_ref", "x_ref_next")):
            args = [z, z, z]
            args[position] = bad
            with pytest.raises(exoctl.ConfigError, match=f"^`{name}`") as info:
                ctrl.step(*args)
            assert message in str(info.value)
    assert ctrl.__getstate__() == before
    # Any real dtype and NumPy scalars are numbers: float32, int and np.float64 items.
    a = ctrl.step(np.zeros(4, np.float32), [0, 0, 0, 0], [np.float64(0.0)] * 4)
    assert a == exoctl.Controller("afoftsmc").step(z, z, z)


def test_bad_construction_raises_config_error() -> None:
    with pytest.raises(exoctl.ConfigError, match="name must be a str, got b'csmc'"):
        exoctl.Controller(b"csmc")  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match=r"params must be a dict .*got \[1, 2\]"):
        exoctl.Controller("csmc", params=[1, 2])  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match="unknown controller `pid`"):
        exoctl.Controller("pid")
    with pytest.raises(exoctl.ConfigError, match="`memory`"):
        exoctl.Controller("afoftsmc", params={"memory": 0})
    with pytest.raises(exoctl.ConfigError, match="`dt`"):
        exoctl.Controller("csmc", dt=-1.0)
    with pytest.raises(exoctl.ConfigError, match="sequence of 4 real numbers"):
        exoctl.Controller("csmc").step([0.0] * 3, [0.0] * 4, [0.0] * 4)


# --- Non-finite samples and snapshots -------------------------------------------------

_CONFIGS: list[tuple[str, dict[str, object]]] = [
    ("csmc", {}),
    ("ftsmc", {}),
    ("afoftsmc", {"memory": 100}),
    ("afoftsmc", {"memory": 100, "fractional_at": "current"}),
    # Tail of 269 samples: the FIFO fills and the shadow states take over within the
    # 200 steps compared after a copy, so a state piece left out changes the output.
    ("afoftsmc", {"memory": 300, "fractional_kernel": "soe"}),
    ("afoftsmc", {"memory": 100_000, "fractional_kernel": "soe"}),
]
_IDS = [f"{n}-{'-'.join(f'{k}={v}' for k, v in p.items())}" for n, p in _CONFIGS]


@pytest.fixture(scope="module")
def samples() -> list[tuple[list[float], list[float], list[float]]]:
    """``(x(k), x_ref(k), x_ref(k+1))`` of a recorded closed-loop CSMC run (1.3 s)."""
    res = exoctl.simulate(Scenario.paper().replace(controller="csmc", duration=1.3))
    x = np.vstack([res.q, res.qd])
    xr = np.vstack([res.q_ref, res.qd_ref])
    return [
        (x[:, k].tolist(), xr[:, k].tolist(), xr[:, k + 1].tolist()) for k in range(res.t.size - 1)
    ]


def _bits(out: tuple[tuple[float, float], tuple[float, float]]) -> bytes:
    return struct.pack("4d", *out[0], *out[1])


@pytest.mark.parametrize(("name", "params"), _CONFIGS, ids=_IDS)
def test_a_non_finite_sample_is_refused_and_changes_nothing(
    name: str, params: dict[str, object], samples: list
) -> None:
    clean = exoctl.Controller(name, params=params)
    dirty = exoctl.Controller(name, params=params)
    # Absurd finite values too: beyond ±1e6 (MAX_SAMPLE) they would overflow the laws.
    values = (math.nan, math.inf, -math.inf, 1e300, -1.0000001e6)
    kinds = [(i, c, v) for v in values for i in range(3) for c in range(4)]
    for k, sample in enumerate(samples[:600]):
        if k % 5 == 2:
            which, component, value = kinds[(k // 5) % len(kinds)]
            bad = [list(s) for s in sample]
            bad[which][component] = value
            before = dirty.__getstate__()
            with pytest.raises(exoctl.NonFiniteInputError) as info:
                dirty.step(*bad)
            err = info.value
            assert isinstance(err, ValueError) and isinstance(err, exoctl.ExoError)
            assert not isinstance(err, exoctl.ConfigError)
            assert (err.input, err.component) == (["x", "x_ref", "x_ref_next"][which], component)
            assert struct.pack("d", err.value) == struct.pack("d", value)
            assert f"`{err.input}[{component}]`" in str(err)
            assert dirty.__getstate__() == before
        assert _bits(dirty.step(*sample)) == _bits(clean.step(*sample)), k
    assert dirty.__getstate__() == clean.__getstate__()


def _round_trips() -> list[tuple[str, Callable[[exoctl.Controller], exoctl.Controller]]]:
    return [
        ("copy", copy.copy),
        ("deepcopy", copy.deepcopy),
        ("pickle", lambda c: pickle.loads(pickle.dumps(c))),
        ("pickle-2", lambda c: pickle.loads(pickle.dumps(c, protocol=2))),
    ]


@pytest.mark.parametrize(("name", "params"), _CONFIGS, ids=_IDS)
def test_copies_and_pickles_continue_bit_for_bit(
    name: str, params: dict[str, object], samples: list
) -> None:
    leg = exoctl.LegParams.winter(80.0, 1.85)
    ctrl = exoctl.Controller(name, params=params, leg=leg, dt=0.001)
    head, tail = samples[:1000], samples[1000:1200]
    for sample in head:
        ctrl.step(*sample)
    state = ctrl.__getstate__()
    fresh = exoctl.Controller(name, params=params, leg=leg)
    for label, round_trip in _round_trips():
        twin = round_trip(ctrl)
        assert twin is not ctrl
        assert (twin.name, twin.dt, twin.leg, twin.params) == (
            ctrl.name,
            ctrl.dt,
            ctrl.leg,
            ctrl.params,
        )
        assert twin.__getstate__() == state, label
        for k, sample in enumerate(tail):
            assert _bits(twin.step(*sample)) == _bits(ctrl.step(*sample)), (label, k)
        # Had the two shared any state, each sample would have entered it twice and the
        # outputs would differ. Back to the snapshot for the next round trip.
        ctrl.__setstate__(state)
    if name == "afoftsmc":
        # The state is not empty: a fresh controller gives other torques.
        assert any(_bits(fresh.step(*s)) != _bits(ctrl.step(*s)) for s in tail)


class _Forged:
    """Pickles as ``Controller(*args)`` followed by ``__setstate__(state)``."""

    def __init__(self, args: tuple, state: object) -> None:
        self._reduced = (exoctl.Controller, args, state)

    def __reduce__(self) -> tuple:
        return self._reduced


def test_a_corrupt_state_raises_config_error(samples: list) -> None:
    params = {"memory": 300, "fractional_kernel": "soe"}
    ctrl = exoctl.Controller("afoftsmc", params=params)
    for sample in samples[:400]:
        ctrl.step(*sample)
    _, args, (version, counters, values) = ctrl.__reduce__()
    nan = struct.pack("<d", math.nan)
    bad: list[tuple[object, str]] = [
        ("nonsense", "not a tuple"),
        ((version, counters), "a tuple of 2 items"),
        ((version, counters, "text"), "wrong item types"),
        ((version, counters, values[:-3]), "not a whole number of f64"),
        ((version, counters, values[:-8]), "number of values \\(too few\\)"),
        ((version, counters, values + bytes(8)), "number of values is"),
        ((version, counters[:-1], values), "number of counters \\(too few\\)"),
        ((version + 1, counters, values), "state format version is 2 \\(this controller: 1\\)"),
        ((version, [1], b""), "controller tag"),
        ((version, [*counters[:7], 10**6, *counters[8:]], values), "SOE ring head"),
        ((version, counters, values[:80] + nan + values[88:]), "saved controller state"),
    ]
    for state, message in bad:
        with pytest.raises(exoctl.ConfigError, match=message):
            pickle.loads(pickle.dumps(_Forged(args, state)))
        target = exoctl.Controller("afoftsmc", params=params)
        target.step(*samples[0])
        with pytest.raises(exoctl.ConfigError, match=message):
            target.__setstate__(state)
        # Malformed or mismatched alike: the controller is reset, not left as it was.
        assert target.__getstate__() == exoctl.Controller("afoftsmc", params=params).__getstate__()
    # A state of another controller or kernel does not fit either.
    other = exoctl.Controller("afoftsmc", params={"memory": 300})
    with pytest.raises(exoctl.ConfigError, match="fractional kernel tag"):
        other.__setstate__((version, counters, values))
    # After a refused restore the controller is reset, never half-restored.
    fresh = exoctl.Controller("afoftsmc", params={"memory": 300})
    assert other.__getstate__() == fresh.__getstate__()


def test_a_controller_takes_a_leg_or_the_recipe_for_one() -> None:
    spec = exoctl.LegSpec(body_mass=80.0, height=1.85)
    by_spec = exoctl.Controller("csmc", leg=spec)
    assert by_spec.leg == spec.build() == exoctl.Controller("csmc", leg=spec.build()).leg
    with pytest.raises(exoctl.ConfigError, match=r"LegParams or an exoctl\.LegSpec"):
        exoctl.Controller("csmc", leg="paper")  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match="real number"):
        exoctl.Controller("csmc", dt=True)
    with pytest.raises(exoctl.ConfigError, match="must be a number"):
        exoctl.Controller("csmc", params={"eps": True})
