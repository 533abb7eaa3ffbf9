"""Property and fuzz tests of the scenario and reference-file parsers.

Bounded: each test draws at most a few hundred examples, so the file runs in seconds.
Invariant: any input either parses or raises ``exoctl.ConfigError`` (a ``ValueError``)
with a message; nothing else escapes (no ``KeyError``, ``TypeError``, ``IndexError``...).
"""

from __future__ import annotations

from pathlib import Path

import hypothesis.strategies as st
from hypothesis import HealthCheck, given, settings

import exoctl
from exoctl import DisturbanceSpec, LegSpec, ReferenceSpec, Scenario, reference

FUZZ = settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)

finite = st.floats(-10.0, 10.0, allow_nan=False, allow_infinity=False)


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    controller = draw(st.sampled_from(["csmc", "ftsmc", "afoftsmc"]))
    params: dict[str, object] = {}
    if controller == "afoftsmc":
        if draw(st.booleans()):
            params["memory"] = draw(st.integers(1, 5000))
        if draw(st.booleans()):
            params["beta"] = draw(st.floats(0.05, 0.95))
        if draw(st.booleans()):
            params["fractional_at"] = draw(st.sampled_from(["next", "current"]))
    else:
        if draw(st.booleans()):
            params["q_c"] = [draw(st.floats(0.01, 400.0)), draw(st.floats(0.01, 400.0))]
        if draw(st.booleans()):
            params["eps"] = draw(st.floats(0.0, 1.0))
    if controller == "ftsmc" and draw(st.booleans()):
        params["law"] = draw(st.sampled_from(["consistent", "literal"]))
    dt = draw(st.sampled_from([1e-3, 5e-4, 2e-3]))
    kind = draw(st.sampled_from(["paper", "none", "sin_time"]))
    return Scenario(
        controller=controller,
        params=params,
        leg=LegSpec(body_mass=draw(st.floats(20.0, 150.0)), height=draw(st.floats(1.0, 2.2))),
        plant=draw(st.sampled_from(["continuous", "discrete"])),
        substeps=draw(st.integers(1, 8)),
        reference=ReferenceSpec(harmonics=draw(st.integers(1, 20))),
        disturbance=DisturbanceSpec(
            kind=kind, amplitude=draw(st.floats(0.0, 50.0)), frequency=draw(st.floats(0.0, 20.0))
        ),
        initial_error=tuple(draw(finite) for _ in range(4)),
        dt=dt,
        duration=draw(st.integers(1, 5000)) * dt,
    )


@FUZZ
@given(scenarios())
def test_toml_round_trip_of_random_scenarios(sc: Scenario) -> None:
    assert Scenario.from_toml(sc.to_toml()) == sc


def _parses_or_config_error(parse, *args) -> None:  # type: ignore[no-untyped-def]
    try:
        parse(*args)
    except exoctl.ConfigError as exc:
        assert str(exc)


@FUZZ
@given(st.text(max_size=400))
def test_arbitrary_text_as_scenario_toml(text: str) -> None:
    _parses_or_config_error(Scenario.from_toml, text)


# Mutations of a valid document: each line may be replaced by junk of TOML's own shapes.
_JUNK = st.sampled_from(
    [
        'controller = "pid"',
        "dt = -1.0",
        "dt = nan",
        'duration = "3"',
        "substeps = 0",
        "initial_error = [1.0, 2.0]",
        "[params]\nmemory = 1.5",
        "[params]\nq_c = [1e9, 1]",
        "[leg]\nbody_mass = -3",
        "[reference]\nharmonics = 0",
        "[disturbance]\nkind = 7",
        "unknown = 1",
        "[",
        "",
    ]
)


@FUZZ
@given(st.data())
def test_mutated_scenario_documents(data: st.DataObject) -> None:
    lines = Scenario.paper().to_toml().splitlines()
    for i in range(len(lines)):
        if data.draw(st.booleans(), label=f"mutate line {i}"):
            lines[i] = data.draw(_JUNK)
    _parses_or_config_error(Scenario.from_toml, "\n".join(lines))


_CSV_CELL = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", " ", "x", "1e400", "-0", "nan"]),
)


@FUZZ
@given(st.lists(st.lists(_CSV_CELL, min_size=0, max_size=4), max_size=30), st.booleans())
def test_arbitrary_csv_reference_files(tmp_path: Path, rows: list[list[str]], header: bool) -> None:
    path = tmp_path / "ref.csv"
    lines = (["time_s,hip_flexion_rad,knee_flexion_rad"] if header else []) + [
        ",".join(r) for r in rows
    ]
    path.write_text("\n".join(lines), encoding="utf-8")
    _parses_or_config_error(reference.load_csv, path)


@FUZZ
@given(st.text(max_size=600))
def test_arbitrary_mot_reference_files(tmp_path: Path, text: str) -> None:
    path = tmp_path / "ref.mot"
    path.write_text("inDegrees=yes\nendheader\n" + text, encoding="utf-8")
    _parses_or_config_error(reference.load_mot, path)


@settings(max_examples=20, deadline=None)
@given(scenarios())
def test_identical_inputs_give_bit_identical_outputs(sc: Scenario) -> None:
    sc = sc.replace(duration=min(sc.duration, 200 * sc.dt))
    try:
        a = exoctl.simulate(sc)
    except exoctl.DivergenceError as exc:
        try:
            exoctl.simulate(sc)
        except exoctl.DivergenceError as again:
            assert (again.step, again.t) == (exc.step, exc.t)
        return
    b = exoctl.simulate(sc)
    for name in ("t", "q", "qd", "q_ref", "qd_ref", "tau", "s", "disturbance"):
        assert getattr(a, name).tobytes() == getattr(b, name).tobytes(), name
