"""Validation rules that live in the core, seen from Python."""

from __future__ import annotations

import pytest

import exoctl
from exoctl import Scenario


def test_beta_accepts_the_papers_odd_ratio() -> None:
    sc = Scenario.paper().replace(params={"beta": "3/5"})
    assert Scenario.from_toml(sc.to_toml()) == sc
    assert exoctl.simulate(sc).tau.tobytes() == exoctl.simulate(Scenario.paper()).tau.tobytes()


@pytest.mark.parametrize(
    ("beta", "message"),
    [("2/5", "odd positive integers"), ("5/3", "q < p"), ("x", "ratio"), (1.2, "open interval")],
)
def test_bad_beta(beta: object, message: str) -> None:
    with pytest.raises(exoctl.ConfigError, match=message):
        Scenario.paper().replace(params={"beta": beta})


def test_ill_conditioned_leg_is_refused() -> None:
    with pytest.raises(exoctl.ConfigError, match="ill-conditioned mass matrix"):
        exoctl.LegParams(7.0, 1e-9, 0.4, 0.4, 0.2, 0.2, 0.1, 1e-12)
    # A human leg is far from the bound.
    assert exoctl.LegParams.winter() is not None


def _huge_int_cases() -> list[tuple[str, object]]:
    import numpy as np

    from exoctl import scenario as s

    big = 10**400
    sc = Scenario()
    return [
        ("duration", lambda: sc.replace(duration=big)),
        ("dt", lambda: sc.replace(dt=big)),
        ("initial_error", lambda: sc.replace(initial_error=(big, 0, 0, 0))),
        ("params", lambda: sc.replace(params={"eps": big})),
        ("LimitsSpec", lambda: s.LimitsSpec(max_torque=(big, 1.0))),
        ("DisturbanceSpec.amplitude", lambda: s.DisturbanceSpec(amplitude=big)),
        ("SensingSpec.noise", lambda: s.SensingSpec(noise=(big, 0.0))),
        ("LegSpec.body_mass", lambda: s.LegSpec(body_mass=big)),
        ("start_times", lambda: exoctl.envs.GaitTrackingEnv(sc, start_times=np.array([big]))),
        ("start_times", lambda: exoctl.envs.GaitTrackingEnv(sc, start_times=[big])),
    ]


@pytest.mark.parametrize(("name", "build"), _huge_int_cases())
def test_int_beyond_the_float_range_is_a_config_error(name: str, build: object) -> None:
    # float(10**400) raises OverflowError; the check turns it into a message naming the
    # field, with the 401-digit value cut short.
    import exoctl.envs

    with pytest.raises(exoctl.ConfigError, match=rf"{name}.*must be (finite|within)") as info:
        build()  # type: ignore[operator]
    assert "(401 characters)" in str(info.value)
    assert len(str(info.value)) < 200
