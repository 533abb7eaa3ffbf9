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
