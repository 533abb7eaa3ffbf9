"""Scenario dataclasses: paper defaults, validation messages, TOML round trip and errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import exoctl
from conftest import PACKAGE_CSV
from exoctl import (
    ConfigError,
    DisturbanceSpec,
    ExoLinks,
    LegParams,
    LegSpec,
    Params,
    ReferenceSpec,
    Scenario,
)
from exoctl.reference import DEFAULT_HARMONICS

EXPLICIT = LegParams(
    m1=8.984, m2=5.094, l1=0.454, l2=0.425, lc1=0.195, lc2=0.262, i1=0.1795, i2=0.133
)


def _everything_changed(tmp_path: Path | None = None) -> Scenario:
    """A scenario in which every field differs from the default."""
    path = str(tmp_path / "stride.csv") if tmp_path else str(PACKAGE_CSV)
    return Scenario(
        controller="ftsmc",
        params={"c1": [20, 12.5], "alpha": 0.7, "law": "literal"},
        leg=LegSpec(params=EXPLICIT, exo=ExoLinks(2.0, 0.2, 0.05, 1.0, 0.15, 0.02)),
        true_leg=LegSpec(body_mass=80.0, height=1.75, exo=ExoLinks(thigh_mass=2.5, thigh_com=0.2)),
        plant="discrete",
        substeps=4,
        reference=ReferenceSpec(path=path, harmonics=7, window=(0.0, 1.2333), closed=False),
        disturbance=DisturbanceSpec(kind="sin_time", amplitude=2.5, frequency=0.8),
        initial_error=(0.01, -0.02, 0.1, -0.1),
        dt=0.002,
        duration=1.5,
    )


# ----------------------------------------------------------------------------- defaults


def test_paper_scenario_names_the_section_4_setup() -> None:
    sc = Scenario.paper()
    assert sc == Scenario()  # the defaults are the paper's setup
    assert sc.controller == "afoftsmc" and dict(sc.params) == {}
    assert (sc.leg.body_mass, sc.leg.height, sc.leg.params, sc.leg.exo) == (72.6, 1.814, None, None)
    assert sc.true_leg is None and sc.plant_leg is sc.leg
    assert (sc.plant, sc.substeps) == ("continuous", 2)
    assert sc.reference == ReferenceSpec(None, DEFAULT_HARMONICS, None, True)
    assert sc.disturbance == DisturbanceSpec("paper", 5.0, 1.0)
    assert sc.initial_error == (0.0, 0.0529, 0.0, 0.0)
    assert (sc.dt, sc.duration, sc.n_steps) == (0.001, 3.0, 3000)


def test_paper_leg_is_winters_table_for_the_subject() -> None:
    assert Scenario.paper().leg.build().to_dict() == exoctl.LegParams.winter(72.6, 1.814).to_dict()


def test_leg_spec_builds_explicit_and_exo_legs() -> None:
    leg = LegSpec(params=EXPLICIT).build()
    assert leg.to_dict() == exoctl.LegParams(**EXPLICIT.to_dict()).to_dict()
    links = ExoLinks(2.0, 0.2, 0.05, 1.0, 0.15, 0.02)
    with_exo = LegSpec(params=EXPLICIT, exo=links).build()
    assert with_exo.to_dict() == leg.with_exo(**dataclasses.asdict(links)).to_dict()
    assert with_exo.m1 == pytest.approx(EXPLICIT.m1 + 2.0)


def test_scenarios_are_frozen_and_hashable() -> None:
    sc = _everything_changed()
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.dt = 0.1  # type: ignore[misc]
    with pytest.raises(TypeError):
        sc.params["alpha"] = 1.0  # type: ignore[index]
    assert hash(sc) == hash(_everything_changed())
    assert len({Scenario.paper(), Scenario.paper().replace(controller="csmc")}) == 2


def test_params_are_normalised() -> None:
    sc = Scenario(
        controller="afoftsmc", params={"c1": [20, 10], "memory": 30, "delta": 160, "sigma": 1}
    )
    assert isinstance(sc.params, Params)
    assert sc.params["c1"] == (20.0, 10.0)
    assert sc.params["memory"] == 30 and isinstance(sc.params["memory"], int)
    assert sc.params["delta"] == 160.0 and isinstance(sc.params["delta"], float)
    assert sc.params["sigma"] == 1.0  # one number for both joints
    assert sc.params == {"c1": (20.0, 10.0), "memory": 30, "delta": 160.0, "sigma": 1.0}
    assert sc.core_params() == {
        "c1": [20.0, 10.0],
        "memory": 30,
        "delta": 160.0,
        "sigma": 1.0,
    }


def test_replace_returns_a_validated_copy() -> None:
    base = Scenario.paper()
    other = base.replace(controller="csmc", duration=1.0)
    assert (other.controller, other.duration, other.n_steps) == ("csmc", 1.0, 1000)
    assert base.controller == "afoftsmc"  # unchanged
    with pytest.raises(
        ConfigError,
        match=r"Scenario: invalid parameter `dt` = -0.001: expected a finite number > 0",
    ):
        base.replace(dt=-0.001)
    with pytest.raises(TypeError, match="Scenario has no field 'gains'"):
        base.replace(gains=1)
    with pytest.raises(ConfigError, match="'memory' is not a parameter of 'csmc'"):
        base.replace(params={"memory": 10}).replace(controller="csmc")


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"controller": "pid"}, r"Scenario.controller must be one of 'afoftsmc', 'csmc', 'ftsmc'"),
        (
            {"plant": "rk4"},
            r"Scenario.plant: unknown plant 'rk4': expected one of 'continuous', 'discrete', "
            r"'opensim-leg', 'opensim-human'",
        ),
        ({"substeps": 0}, r"Scenario: invalid parameter `substeps` = 0: expected an integer in 1"),
        ({"substeps": 2**63}, r"Scenario: invalid parameter `substeps`"),
        ({"substeps": 2.0}, r"Scenario.substeps must be an integer, got 2.0 \(float\)"),
        ({"dt": 0.0}, r"Scenario: invalid parameter `dt` = 0: expected a finite number > 0"),
        ({"dt": float("nan")}, r"Scenario.dt must be finite"),
        ({"duration": True}, r"Scenario.duration must be a number, got True \(bool\)"),
        (
            {"duration": 0.0025},
            r"Scenario: invalid parameter `duration` = 0.0025: expected a whole, positive "
            r"number of steps",
        ),
        ({"initial_error": (0.0, 0.1)}, r"Scenario.initial_error must have 4 elements, got 2"),
        ({"initial_error": "0000"}, r"Scenario.initial_error must be a sequence of 4 numbers"),
        ({"initial_error": (0, "x", 0, 0)}, r"Scenario.initial_error\[1\] must be a number"),
        (
            {"params": {"gain": 1.0}},
            r"'gain' is not a parameter of 'afoftsmc' \(its parameters: c1,",
        ),
        ({"params": {"c1": "15"}}, r"Scenario.params\['c1'\] must be a sequence of 2 numbers"),
        ({"params": {"c1": [1, 2, 3]}}, r"Scenario.params\['c1'\] must have 2 elements, got 3"),
        ({"params": {"memory": 10.5}}, r"Scenario.params\['memory'\] must be an integer"),
        ({"params": {"fractional_at": 1}}, r"Scenario.params\['fractional_at'\] must be a string"),
        ({"params": [("c1", 1)]}, r"Scenario.params must be a mapping"),
        ({"leg": {"body_mass": 70}}, r"Scenario.leg must be a LegSpec, got dict"),
        ({"true_leg": "heavy"}, r"Scenario.true_leg must be a LegSpec or None"),
        ({"reference": None}, r"Scenario.reference must be a ReferenceSpec"),
        ({"disturbance": "paper"}, r"Scenario.disturbance must be a DisturbanceSpec"),
    ],
)
def test_scenario_validation_names_the_field(changes: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Scenario.paper().replace(**changes)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: LegSpec(body_mass=-1.0),
            r"LegSpec: invalid parameter `body_mass` = -1: expected a finite number > 0",
        ),
        (lambda: LegSpec(height=0), r"LegSpec: invalid parameter `height` = 0"),
        (lambda: LegSpec(body_mass=70.0, params=EXPLICIT), r"either body_mass/height .* not both"),
        (lambda: LegSpec(params={"m1": 1}), r"LegSpec.params must be a LegParams, got dict"),  # type: ignore[arg-type]
        (lambda: LegSpec(exo=(1, 2)), r"LegSpec.exo must be a ExoLinks, got tuple"),  # type: ignore[arg-type]
        (lambda: LegParams(**{**EXPLICIT.to_dict(), "m1": -8.0}), r"invalid parameter `m1` = -8"),
        (lambda: LegParams(**{**EXPLICIT.to_dict(), "g": -9.81}), r"invalid parameter `g` = -9.81"),
        # Checked by the core when the leg is built: COM beyond the segment end.
        (lambda: LegParams(**{**EXPLICIT.to_dict(), "lc1": 0.5}), r"lc1"),
        (
            lambda: LegSpec(exo=ExoLinks(thigh_mass=-1.0)),
            r"LegSpec: invalid parameter `thigh_mass` = -1",
        ),
        (lambda: LegSpec(exo=ExoLinks(shank_mass=1.0, shank_com=2.0)), r"LegSpec: .*shank_com"),
        (lambda: ReferenceSpec(harmonics=0), r"ReferenceSpec.harmonics must be >= 1, got 0"),
        (lambda: ReferenceSpec(path=""), r"ReferenceSpec.path must be a non-empty string"),
        (lambda: ReferenceSpec(window=(1.0, 0.5)), r"ReferenceSpec.window must have start < stop"),
        (lambda: ReferenceSpec(window=(1.0,)), r"ReferenceSpec.window must have 2 elements"),  # type: ignore[arg-type]
        (lambda: ReferenceSpec(closed=1), r"ReferenceSpec.closed must be true or false"),  # type: ignore[arg-type]
        (lambda: DisturbanceSpec(kind="step"), r"DisturbanceSpec.kind must be one of 'none'"),
        (
            lambda: DisturbanceSpec(amplitude=-5.0),
            r"DisturbanceSpec: invalid parameter `amplitude` = -5: expected a finite number >= 0",
        ),
        (lambda: DisturbanceSpec(frequency=float("inf")), r"DisturbanceSpec.frequency must be"),
    ],
)
def test_part_validation_names_the_field(make, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError, match=message):
        make()


def test_reference_path_accepts_pathlike() -> None:
    assert ReferenceSpec(path=PACKAGE_CSV).path == str(PACKAGE_CSV)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- TOML


def test_paper_toml_round_trip_is_exact() -> None:
    sc = Scenario.paper()
    text = sc.to_toml()
    assert Scenario.from_toml(text) == sc
    assert Scenario.from_toml(text).to_toml() == text
    assert 'controller = "afoftsmc"' in text and "body_mass = 72.6" in text


def test_round_trip_of_every_field_is_exact(tmp_path: Path) -> None:
    sc = _everything_changed()
    back = Scenario.from_toml(sc.to_toml())
    assert back == sc
    for f in dataclasses.fields(Scenario):
        assert getattr(back, f.name) == getattr(sc, f.name), f.name
    # Floats survive bit for bit.
    odd = sc.replace(dt=0.1 / 3, duration=0.1 / 3 * 30, initial_error=(1e-17, 0.1 + 0.2, 0, -0.0))
    assert Scenario.from_toml(odd.to_toml()) == odd
    assert Scenario.from_toml(odd.to_toml()).dt == 0.1 / 3


def test_save_and_load(tmp_path: Path) -> None:
    sc = _everything_changed()
    path = tmp_path / "run.toml"
    sc.save(path)
    assert Scenario.load(path) == sc
    assert [p.name for p in tmp_path.iterdir()] == ["run.toml"]  # no temporary file left


def test_load_resolves_a_relative_reference_path(tmp_path: Path) -> None:
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "stride.csv").write_bytes(PACKAGE_CSV.read_bytes())
    path = tmp_path / "run.toml"
    path.write_text('controller = "csmc"\n[reference]\npath = "data/stride.csv"\n')
    sc = Scenario.load(path)
    assert sc.reference.path == str((tmp_path / "data" / "stride.csv").resolve())
    assert Scenario.from_toml(path.read_text()).reference.path == "data/stride.csv"
    assert len(sc.reference.samples()) == 75


def test_missing_keys_take_defaults() -> None:
    sc = Scenario.from_toml('controller = "csmc"\n[disturbance]\nkind = "none"\n')
    assert sc == Scenario.paper().replace(
        controller="csmc", disturbance=DisturbanceSpec(kind="none")
    )


def test_malformed_toml_gives_file_and_line(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('controller = "csmc"\ndt = 0.001\nduration = = 3\n')
    with pytest.raises(ConfigError, match=r"bad\.toml: invalid TOML: .*line 3") as info:
        Scenario.load(path)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("speed = 1.0\n", r"run\.toml: unknown key 'speed' \(allowed: controller, params, leg,"),
        ("[leg]\nbodymass = 70.0\n", r"run\.toml: \[leg\] unknown key 'bodymass'"),
        ("[leg.params]\nm1 = 1.0\n", r"run\.toml: \[leg.params\] missing key 'm2'"),
        ("[leg.exo]\nmass = 1.0\n", r"run\.toml: \[leg.exo\] unknown key 'mass'"),
        (
            "[true_leg]\nheight = -1.8\n",
            r"run\.toml: \[true_leg\] LegSpec: invalid parameter `height` = -1.8",
        ),
        ("[reference]\nharmonic = 3\n", r"run\.toml: \[reference\] unknown key 'harmonic'"),
        ("[disturbance]\nkind = 5\n", r"run\.toml: \[disturbance\] DisturbanceSpec.kind must be"),
        ("[params]\ngamma = 1.0\n", r"run\.toml: Scenario.params: 'gamma' is not a parameter"),
        ('dt = "1ms"\n', r"run\.toml: Scenario.dt must be a number, got '1ms' \(str\)"),
        ("leg = 5\n", r"run\.toml: \[leg\] must be a table, got int"),
    ],
)
def test_toml_content_errors_name_file_table_and_key(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        Scenario.from_toml(text, source="run.toml")


def test_explicit_leg_params_in_toml() -> None:
    body = "\n".join(f"{k} = {v!r}" for k, v in EXPLICIT.to_dict().items() if k != "g")
    sc = Scenario.from_toml(f"[leg.params]\n{body}\n")
    assert sc.leg == LegSpec(params=EXPLICIT)
    assert sc.leg.params is not None and sc.leg.params.g == 9.81
    with pytest.raises(ConfigError, match=r"\[leg\] LegSpec: give either body_mass/height"):
        Scenario.from_toml(f"[leg]\nbody_mass = 70.0\n[leg.params]\n{body}\n")


def test_disturbance_table_longer_than_any_run_is_refused_on_its_shape() -> None:
    import tracemalloc

    import numpy as np

    n = exoctl._core.MAX_STEPS + 1
    # A broadcast view: 10 million rows that take no memory, so the test shows the
    # check comes before the copy (the report's 2,000,000 rows took 634 MB).
    huge = np.broadcast_to(np.zeros(2), (n, 2))
    tracemalloc.start()
    try:
        with pytest.raises(exoctl.ConfigError, match=r"more than 10000000 rows.*MAX_STEPS"):
            exoctl.DisturbanceSpec.from_array(huge)
        with pytest.raises(exoctl.ConfigError, match=r"DisturbanceSpec.values has shape"):
            exoctl.DisturbanceSpec(kind="table", amplitude=0.0, values=huge.T)
        assert tracemalloc.get_traced_memory()[1] < 2**20
    finally:
        tracemalloc.stop()
    assert len(exoctl.DisturbanceSpec.from_array(np.zeros((3, 2))).values or ()) == 3


def test_from_toml_of_bytes_says_it_needs_a_str() -> None:
    # A TypeError about "'in <string>' requires string as left operand" before.
    with pytest.raises(
        exoctl.ConfigError,
        match=r"^<toml>: Scenario.from_toml needs the document as a str, got bytes; decode",
    ):
        Scenario.from_toml(b'controller = "csmc"')  # type: ignore[arg-type]
    with pytest.raises(exoctl.ConfigError, match=r"s.toml: .* as a str, got NoneType$"):
        Scenario.from_toml(None, source="s.toml")  # type: ignore[arg-type]


def test_disturbance_from_a_square_two_by_two_array_is_refused() -> None:
    import numpy as np

    with pytest.raises(
        exoctl.ConfigError, match=r"\(2, 2\) array is ambiguous.*\(2, N\) or \(N, 2\)"
    ):
        exoctl.DisturbanceSpec.from_array(np.eye(2))
    # Both unambiguous layouts give the same table.
    a = np.arange(6.0).reshape(3, 2)
    assert exoctl.DisturbanceSpec.from_array(a) == exoctl.DisturbanceSpec.from_array(a.T)
