"""Actuator limits and the joint-range safe stop, end to end from Python."""

from __future__ import annotations

import numpy as np
import pytest

import exoctl
from exoctl import LimitsSpec, Scenario

PROFILE = LimitsSpec.exoskeleton()


def test_exoskeleton_profile_is_the_documented_one() -> None:
    assert PROFILE.max_torque == (100.0, 100.0)
    assert PROFILE.max_rate == (1e4, 1e4)
    assert np.allclose(np.degrees(PROFILE.joint_min), [-40.0, -120.0])
    assert np.allclose(np.degrees(PROFILE.joint_max), [120.0, 10.0])


@pytest.mark.parametrize("name", ["csmc", "ftsmc", "afoftsmc"])
def test_recorded_torque_respects_the_limits(name: str) -> None:
    sc = Scenario.paper().replace(controller=name, limits=PROFILE)
    res = exoctl.simulate(sc)
    assert np.abs(res.tau).max() <= 100.0
    rate = np.abs(np.diff(res.tau, axis=1, prepend=0.0)) / sc.dt
    assert rate.max() <= 1e4 * (1 + 1e-12)


def test_no_limits_is_bit_identical_to_the_paper_run() -> None:
    sc = Scenario.paper().replace(duration=0.5)
    a = exoctl.simulate(sc)
    b = exoctl.simulate(sc.replace(limits=LimitsSpec()))
    assert a.tau.tobytes() == b.tau.tobytes()


def test_saturation_changes_the_dead_beat_start() -> None:
    # With the paper's parameters AFOFTSMC asks for 530 N·m at the first step (errata item 9).
    sc = Scenario.paper().replace(duration=0.5)
    free = exoctl.simulate(sc)
    capped = exoctl.simulate(sc.replace(limits=PROFILE))
    assert np.abs(free.tau[:, 0]).max() > 500.0
    assert capped.tau[0, 0] == pytest.approx(10.0)  # rate limit: 1e4 N·m/s times 1 ms from rest
    assert np.abs(capped.e[:, -1]).max() < 1e-3  # still converges, more slowly


def test_joint_range_stops_the_run_with_partial_results() -> None:
    # A hip range that the walking reference itself leaves (it extends to about -30°).
    narrow = LimitsSpec(joint_min=(-0.2, -2.0), joint_max=(1.0, 0.2))
    with pytest.raises(exoctl.JointLimitError, match="hip angle") as info:
        exoctl.simulate(Scenario.paper().replace(limits=narrow))
    err = info.value
    assert err.joint == 0 and err.q < -0.2
    assert err.partial["q"].shape == (2, err.step)
    assert err.t == pytest.approx(err.step * 0.001)
    assert np.all(err.partial["q"][0] >= -0.2)
    assert isinstance(err, exoctl.ExoError)


def test_limits_round_trip_through_toml() -> None:
    sc = Scenario.paper().replace(limits=PROFILE)
    assert Scenario.from_toml(sc.to_toml()) == sc
    assert "[limits]" in sc.to_toml() and "[limits]" not in Scenario.paper().to_toml()


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"max_torque": (0.0, 10.0)}, r"LimitsSpec: invalid parameter `max_torque` = 0"),
        ({"max_rate": (1.0,)}, "LimitsSpec.max_rate"),
        ({"joint_min": (0.0, 0.0)}, "together"),
        ({"joint_min": (0.0, 0.0), "joint_max": (1.0, -1.0)}, "joint_max > joint_min"),
        ({"max_rate": (float("nan"), 1.0)}, r"LimitsSpec.max_rate\[0\] must be a number"),
    ],
)
def test_bad_limits_raise_config_error(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(exoctl.ConfigError, match=message):
        LimitsSpec(**kwargs)  # type: ignore[arg-type]


def test_core_rejects_half_a_joint_range() -> None:
    ref = exoctl.job_for(Scenario.paper().replace(duration=0.01)).reference
    with pytest.raises(exoctl.ConfigError, match="together"):
        exoctl._core.Job(
            reference=ref, leg=exoctl.LegParams.winter(), controller="csmc", joint_min=[0, 0]
        )
    with pytest.raises(exoctl.ConfigError, match="together"):
        exoctl._core.check_limits(joint_max=[1.0, 1.0])


def test_infinite_limits_mean_no_limit_at_that_joint() -> None:
    sc = Scenario.paper().replace(duration=0.2)
    off = exoctl.simulate(sc.replace(limits=LimitsSpec(max_torque=(float("inf"), float("inf")))))
    assert np.array_equal(off.tau, exoctl.simulate(sc).tau)
