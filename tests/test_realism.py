"""Sensing, actuation, joint friction, table disturbances and the realistic preset from
Python: the paper is unchanged, a seed repeats, the sections round-trip through TOML and
bad values are ConfigErrors naming the field."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import exoctl
from exoctl import (
    ActuationSpec,
    ConfigError,
    DisturbanceSpec,
    JointSpec,
    Scenario,
    SensingSpec,
)

SHORT = 0.5


def _short(sc: Scenario) -> Scenario:
    return sc.replace(duration=SHORT)


def _same(a: exoctl.Result, b: exoctl.Result) -> bool:
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("q", "qd", "tau", "s"))


@pytest.mark.parametrize("controller", ["csmc", "ftsmc", "afoftsmc"])
@pytest.mark.parametrize("plant", ["continuous", "discrete"])
def test_ideal_sections_are_the_paper_bit_for_bit(controller: str, plant: str) -> None:
    paper = _short(Scenario.paper(plant=plant).replace(controller=controller))
    ideal = paper.replace(
        sensing=SensingSpec(counts=None, noise=(0.0, 0.0), velocity="true", seed=7),
        actuation=ActuationSpec(delay=0, bandwidth=None),
        joints=JointSpec(),
    )
    # The ideal parts are stored as None: one spelling, the paper's TOML unchanged.
    assert ideal.actuation is None and ideal.joints is None
    assert _same(exoctl.simulate(paper), exoctl.simulate(ideal))
    assert "[sensing]" not in Scenario.paper().to_toml()


def test_delay_one_shifts_the_applied_torque_when_the_command_ignores_the_state() -> None:
    # A plant that never moves makes every step's command depend on the reference only,
    # so the delayed run's torque is the undelayed one, one sample later.
    class Frozen:
        def reset(self, x0: object) -> None:
            self.x = np.array(x0, dtype=float)

        def step(self, tau: object) -> np.ndarray:
            return self.x

    sc = _short(Scenario.paper().replace(controller="csmc"))
    now = exoctl.simulate(sc, plant=Frozen())
    late = exoctl.simulate(sc.replace(actuation=ActuationSpec(delay=1)), plant=Frozen())
    assert np.array_equal(late.tau[:, 0], [0.0, 0.0])
    assert np.array_equal(late.tau[:, 1:], now.tau[:, :-1])


def _noisy(seed: int) -> Scenario:
    return _short(
        Scenario.paper().replace(
            controller="csmc",
            sensing=SensingSpec(
                counts=(2**14, 2**14), noise=(1e-4, 1e-4), velocity="levant", seed=seed
            ),
        )
    )


def test_noise_repeats_per_seed_alone_and_in_batches_of_any_size() -> None:
    seeds = [1, 2, 1, 3]
    alone = [exoctl.simulate(_noisy(s)) for s in seeds]
    assert _same(alone[0], alone[2])
    assert not _same(alone[0], alone[1])
    for chunk in (1, 3, 4):
        for start in range(0, len(seeds), chunk):
            part = seeds[start : start + chunk]
            batch = exoctl.simulate_batch([_noisy(s) for s in part])
            for i, res in enumerate(batch):
                assert _same(res, alone[start + i])


def test_realistic_preset_round_trips_through_toml(tmp_path: Path) -> None:
    sc = Scenario.realistic()
    assert sc.sensing is not None and sc.sensing.counts == (16384, 16384)
    assert sc.actuation == ActuationSpec(delay=1, bandwidth=20.0)
    assert Scenario.from_toml(sc.to_toml()) == sc
    sc.save(tmp_path / "realistic.toml")
    assert Scenario.load(tmp_path / "realistic.toml") == sc
    # CSMC runs under it within the exoskeleton's torque limit (AFOFTSMC with the paper's
    # gains does not: docs/realism.md).
    res = exoctl.simulate(_short(sc.replace(controller="csmc")))
    assert np.all(np.abs(res.tau) <= 100.0)


def test_table_disturbance_from_array_csv_and_function(tmp_path: Path) -> None:
    paper = _short(Scenario.paper())
    n = paper.n_steps
    k = np.arange(n)
    sin = np.vstack([5.0 * np.sin(k), -5.0 * np.sin(k)])
    ref = exoctl.simulate(paper)
    from_array = exoctl.simulate(paper.replace(disturbance=DisturbanceSpec.from_array(sin)))
    # The same numbers through a table: the paper's run (the core's sin and NumPy's agree
    # to the last bit on these arguments, or the torques would differ slightly).
    assert np.allclose(from_array.q, ref.q, rtol=0, atol=1e-12)
    csv = tmp_path / "push.csv"
    np.savetxt(csv, sin.T, delimiter=",", header="hip,knee", comments="")
    sc = paper.replace(disturbance=DisturbanceSpec(kind="table", amplitude=0.0, path="push.csv"))
    text = sc.to_toml().replace(str(csv), "push.csv")
    loaded = Scenario.from_toml(text, base_dir=tmp_path)
    assert np.array_equal(exoctl.simulate(loaded).q, from_array.q)
    calls = []

    def push(t: float) -> tuple[float, float]:
        calls.append(t)
        return (1.0 if t < 0.1 else 0.0, 0.0)

    spec = DisturbanceSpec.from_function(push, dt=paper.dt, duration=paper.duration)
    assert len(calls) == n  # sampled once, before any run
    res = exoctl.simulate(paper.replace(disturbance=spec))
    assert len(calls) == n
    assert np.array_equal(res.disturbance[0, :3], [1.0, 1.0, 1.0])


@pytest.mark.parametrize(
    ("samples", "kind"),
    [
        # The cast to float dropped the imaginary part with only a warning.
        (np.full((10, 2), 1 + 2j), "complex"),
        (np.ones((10, 2), dtype=bool), "boolean"),
        ([["a", "b"]] * 10, "string"),  # was a bare ValueError
        ([[None, None]] * 10, "object"),  # was a table of NaN
    ],
)
def test_table_samples_must_be_real_numbers(samples: object, kind: str) -> None:
    with pytest.raises(ConfigError, match=f"rows of 2 real numbers, got {kind} values"):
        DisturbanceSpec.from_array(samples)
    with pytest.raises(ConfigError, match=f"got {kind} values"):
        DisturbanceSpec(kind="table", amplitude=0.0, values=samples)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hip,knee\n", "no rows after the header line"),
        ("hip,knee\n1,2,3\n", "line 2: expected 2 values (hip, knee), got 3"),
        ("hip,knee\n1,2\n\n3,x\n", "line 4: knee is not a number: 'x'"),
        ("hip,knee\n1,2\nnan,0\n", "line 3: torque is not finite"),
        ("hip,knee\n1e999,0\n", "line 2: torque is not finite"),
        (b"hip,knee\n1,\xe9\n", "line 2: not UTF-8 text"),
    ],
)
def test_table_csv_errors_name_the_file_and_line(
    tmp_path: Path, text: str | bytes, message: str
) -> None:
    path = tmp_path / "push.csv"
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text)
    spec = DisturbanceSpec(kind="table", amplitude=0.0, path=str(path))
    with pytest.raises(
        ConfigError, match=f"^{path}: " + message.replace("(", r"\(").replace(")", r"\)")
    ):
        spec.samples()


@pytest.mark.parametrize("kind", ["directory", "dev-zero-symlink"])
def test_a_table_csv_must_be_a_regular_file(tmp_path: Path, kind: str) -> None:
    # np.loadtxt read /dev/zero for ever, and a directory was an IsADirectoryError.
    path = tmp_path / "push.csv"
    if kind == "directory":
        path.mkdir()
    else:
        path.symlink_to("/dev/zero")
    sc = _short(Scenario.paper()).replace(
        disturbance=DisturbanceSpec(kind="table", amplitude=0.0, path=str(path))
    )
    with pytest.raises(ConfigError, match="not a regular file"):
        exoctl.simulate(sc)


def test_a_motor_of_tiny_bandwidth_is_not_an_ideal_one() -> None:
    # 1 - exp(-2 pi f T) rounded to 0 below 2 pi f T ~ 1e-16: the mean torque over a period
    # was then the command itself, as with ideal motors.
    paper = _short(Scenario.paper())
    slow = exoctl.simulate(paper.replace(actuation=ActuationSpec(bandwidth=1e-300)))
    assert np.abs(slow.tau).max() < 1e-9
    assert np.abs(exoctl.simulate(paper).tau).max() > 100.0


def test_a_low_pass_cutoff_at_or_above_nyquist_is_refused() -> None:
    # A sampled signal has nothing above 1 / (2 T): at 1 ms a 5 kHz "low-pass" was run as
    # asked, and is nearly the backward difference.
    paper = _short(Scenario.paper())
    exoctl.simulate(paper.replace(sensing=SensingSpec(velocity="low_pass", cutoff=499.0)))
    for cutoff in (500.0, 5000.0):
        sc = paper.replace(sensing=SensingSpec(velocity="low_pass", cutoff=cutoff))
        with pytest.raises(ConfigError, match=r"`sensing\.cutoff` = .*below the Nyquist"):
            exoctl.simulate(sc)


def test_friction_is_refused_on_a_python_plant() -> None:
    class Still:
        def reset(self, x0: object) -> None:
            self.x = np.array(x0, dtype=float)

        def step(self, tau: object) -> np.ndarray:
            return self.x

    sc = _short(Scenario.paper().replace(joints=JointSpec(coulomb=(1.0, 1.0))))
    with pytest.raises(ConfigError, match="joints"):
        exoctl.simulate(sc, plant=Still())


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: SensingSpec(counts=(1, 4)), "sensing.counts"),
        (lambda: SensingSpec(noise=(-1.0, 0.0)), "sensing.noise"),
        (lambda: SensingSpec(velocity="kalman"), "SensingSpec.velocity"),
        (lambda: SensingSpec(velocity="low_pass", cutoff=0.0), "sensing.cutoff"),
        (lambda: SensingSpec(lipschitz=-1.0), "sensing.lipschitz"),
        (lambda: ActuationSpec(delay=5000), "actuation.delay"),
        (lambda: ActuationSpec(bandwidth=0.0), "actuation.bandwidth"),
        (lambda: JointSpec(viscous=(0.0, -1.0)), "joints.viscous"),
        (lambda: JointSpec(velocity_scale=0.0), "joints.velocity_scale"),
        (lambda: DisturbanceSpec(kind="table"), "table"),
        (lambda: DisturbanceSpec(kind="paper", values=((1.0, 1.0),)), "table"),
    ],
)
def test_bad_values_are_config_errors_naming_the_field(make: object, field: str) -> None:
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        make()  # type: ignore[operator]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SensingSpec(counts=(2**40, 4)), "`sensing.counts` = 1099511627776: expected"),
        (lambda: ActuationSpec(delay=2**40), "`actuation.delay` = 1099511627776: expected"),
    ],
)
def test_values_beyond_32_bits_are_quoted_as_given(make: object, message: str) -> None:
    # The binding saturated them to 2^32 - 1, and the message quoted 4294967295.
    with pytest.raises(ConfigError, match=message):
        make()  # type: ignore[operator]


def test_bad_values_in_a_toml_section_name_the_section() -> None:
    text = Scenario.realistic().to_toml().replace("delay = 1", "delay = -1")
    with pytest.raises(ConfigError, match="actuation"):
        Scenario.from_toml(text)
    text = Scenario.realistic().to_toml().replace("[sensing]", "[sensing]\nbogus = 1")
    with pytest.raises(ConfigError, match="bogus"):
        Scenario.from_toml(text)


def test_cli_paper_preset_realistic(tmp_path: Path) -> None:
    import contextlib
    import io

    from exoctl import cli

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        status = cli.main(["paper", "--preset", "realistic", "--out", str(tmp_path / "p")])
    text = out.getvalue()
    assert "preset=realistic" in text
    # With the paper's gains AFOFTSMC leaves the joint range under the preset (the
    # safe stop), which the command reports in its status; CSMC and FTSMC complete.
    assert status == cli.EXIT_JOINT_LIMIT
    assert "AFOFTSMC: partial run" in text or "afoftsmc: partial run" in text
    saved = (tmp_path / "p" / "scenario.toml").read_text(encoding="utf-8")
    assert saved.startswith("# `exoctl paper --plant continuous --preset realistic`")
    body = "\n".join(line for line in saved.splitlines() if not line.startswith("#"))
    assert Scenario.from_toml(body) == Scenario.realistic()
