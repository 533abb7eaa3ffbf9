"""Try each kind of bad input and each run-time fault through the public API and the CLI.

Prints three Markdown tables, bad inputs (input, exception type, message), faults while
running (what happens, what survives) and the ``exoctl`` command in trouble (exit status,
message, what is on disk), that ``docs/reliability.md`` embeds; ``tests/test_docs.py``
checks that the document still shows this output. Run from the repository root::

    python scripts/bad_inputs.py
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from importlib import resources
from pathlib import Path

import numpy as np

import exoctl
from exoctl import (
    ActuationSpec,
    DisturbanceSpec,
    JointSpec,
    LegSpec,
    LimitsSpec,
    ReferenceSpec,
    Scenario,
    SensingSpec,
    analysis,
    bench,
    cli,
    envs,
    reference,
)
from exoctl._io import OutputSet
from exoctl.tuning.spec import TuneSpec

PAPER = Scenario.paper()
WORK = Path(tempfile.mkdtemp(prefix="exoctl-bad-inputs-"))
HEADER = "time_s,hip_flexion_rad,knee_flexion_rad\n"
BUNDLED = (
    resources.files("exoctl").joinpath("data", reference.BUNDLED_CSV).read_text(encoding="utf-8")
)


def _file(name: str, text: str | bytes) -> Path:
    path = WORK / name
    if isinstance(text, bytes):
        path.write_bytes(text)
    else:
        path.write_text(text, encoding="utf-8")
    return path


def _scaled(name: str, time: float = 1.0, angle: float = 1.0, rows: int | None = None) -> Path:
    """The bundled stride with time and angles scaled, or only its first `rows` rows."""
    lines = BUNDLED.splitlines()
    body = [[float(x) for x in row.split(",")] for row in lines[1:]][:rows]
    text = "".join(f"{t * time!r},{h * angle!r},{k * angle!r}\n" for t, h, k in body)
    return _file(name, lines[0] + "\n" + text)


def _special(name: str, make: Callable[[Path], object]) -> Path:
    path = WORK / name
    if not path.exists() and not path.is_symlink():
        make(path)
    return path


def _sparse(path: Path, size: int) -> None:
    with path.open("wb") as f:
        f.truncate(size)


SHORT = PAPER.replace(duration=0.01)


def _peak_torque(actuation: ActuationSpec) -> str:
    tau = exoctl.simulate(SHORT.replace(actuation=actuation)).tau
    return f"peak applied torque {abs(tau).max():.3g} N·m"


def _samples(samples: reference.GaitSamples) -> str:
    return f"{len(samples)} samples"


DEG = 180.0 / math.pi


def _explicit_leg() -> exoctl.LegParams:
    return exoctl.LegParams(7, 4, 0.4, 0.4, 0.2, 0.2, 0.1, 0.1)


CASES: list[tuple[str, Callable[[], object]]] = [
    ("negative thigh mass", lambda: exoctl.LegParams(-1, 4, 0.4, 0.4, 0.2, 0.2, 0.1, 0.1)),
    ("thigh COM beyond the thigh", lambda: exoctl.LegParams(7, 4, 0.4, 0.4, 0.5, 0.2, 0.1, 0.1)),
    ("NaN inertia", lambda: exoctl.LegParams(7, 4, 0.4, 0.4, 0.2, 0.2, float("nan"), 0.1)),
    ("zero body mass", lambda: exoctl.LegParams.winter(0.0, 1.8)),
    (
        "ill-conditioned leg (1 mg shank)",
        lambda: exoctl.LegParams(7, 1e-9, 0.4, 0.4, 0.2, 0.2, 0.1, 1e-12),
    ),
    ("negative exoskeleton link mass", lambda: exoctl.LegParams.winter().with_exo(thigh_mass=-1.0)),
    ("unknown controller", lambda: exoctl.Controller("pid")),
    ("unknown parameter", lambda: exoctl.Controller("csmc", params={"gain": 1.0})),
    ("alpha = 1", lambda: exoctl.Controller("afoftsmc", params={"alpha": 1.0})),
    ("beta = 0", lambda: exoctl.Controller("afoftsmc", params={"beta": 0.0})),
    ("beta = '2/5' (even q)", lambda: exoctl.Controller("afoftsmc", params={"beta": "2/5"})),
    ("memory L = 0", lambda: exoctl.Controller("afoftsmc", params={"memory": 0})),
    ("memory L = 10^8", lambda: exoctl.Controller("afoftsmc", params={"memory": 10**8})),
    ("memory L = 1.5", lambda: exoctl.Controller("afoftsmc", params={"memory": 1.5})),
    ("1 - sigma*T <= 0", lambda: exoctl.Controller("afoftsmc", params={"sigma": 2000.0})),
    ("eps <= 0", lambda: exoctl.Controller("afoftsmc", params={"eps": 0.0})),
    ("lambda = NaN", lambda: exoctl.Controller("afoftsmc", params={"lambda": float("nan")})),
    (
        "lambda = 1e308 (GL weights overflow)",
        lambda: PAPER.replace(params={"lambda": 1e308}),
    ),
    ("complex gain eps", lambda: exoctl.Controller("csmc", params={"eps": 1 + 2j})),
    ("dt = True", lambda: exoctl.Controller("csmc", dt=True)),
    ("thigh mass 1e308 (M overflows)", lambda: exoctl.LegParams.winter().scaled(mass=1e306)),
    ("negative gain c1", lambda: exoctl.Controller("ftsmc", params={"c1": [-1.0, 10.0]})),
    ("q_c >= 1/T", lambda: exoctl.Controller("csmc", params={"q_c": 1000.0})),
    ("FTSMC law 'fast'", lambda: exoctl.Controller("ftsmc", params={"law": "fast"})),
    ("dt = 0", lambda: PAPER.replace(dt=0.0)),
    ("duration = -1", lambda: PAPER.replace(duration=-1.0)),
    ("duration not a whole number of steps", lambda: PAPER.replace(duration=0.0015)),
    ("substeps = 0", lambda: PAPER.replace(substeps=0)),
    ("plant 'mujoco'", lambda: PAPER.replace(plant="mujoco")),
    ("initial error of 3 numbers", lambda: PAPER.replace(initial_error=(0.0, 0.0, 0.0))),
    ("NaN disturbance amplitude", lambda: DisturbanceSpec(amplitude=float("nan"))),
    ("0 harmonics", lambda: ReferenceSpec(harmonics=0)),
    ("torque limit 0", lambda: LimitsSpec(max_torque=(0.0, 10.0))),
    ("joint min without max", lambda: LimitsSpec(joint_min=(0.0, 0.0))),
    ("encoder of 1 count per revolution", lambda: SensingSpec(counts=(1, 16384))),
    ("negative angle noise", lambda: SensingSpec(noise=(-1e-3, 0.0))),
    ("unknown velocity estimator", lambda: SensingSpec(velocity="kalman")),
    ("low-pass cutoff 0 Hz", lambda: SensingSpec(velocity="low_pass", cutoff=0.0)),
    ("Levant bound L = 0", lambda: SensingSpec(velocity="levant", lipschitz=0.0)),
    ("negative noise seed", lambda: SensingSpec(seed=-1)),
    ("delay of 2000 samples", lambda: ActuationSpec(delay=2000)),
    ("actuator bandwidth -5 Hz", lambda: ActuationSpec(bandwidth=-5.0)),
    ("negative Coulomb friction", lambda: JointSpec(coulomb=(-1.0, 0.0))),
    ("friction velocity scale 0", lambda: JointSpec(velocity_scale=0.0)),
    (
        "table disturbance without samples",
        lambda: DisturbanceSpec(kind="table", amplitude=0.0),
    ),
    (
        "table disturbance shorter than the run",
        lambda: exoctl.simulate(
            PAPER.replace(disturbance=DisturbanceSpec.from_array([[1.0, 1.0]] * 10))
        ),
    ),
    (
        "table disturbance CSV is /dev/zero behind a symlink",
        lambda: DisturbanceSpec(
            kind="table",
            amplitude=0.0,
            path=str(_special("zero-push.csv", lambda p: p.symlink_to("/dev/zero"))),
        ).samples(),
    ),
    (
        "table disturbance CSV with a NaN torque",
        lambda: DisturbanceSpec(
            kind="table", amplitude=0.0, path=str(_file("push.csv", "hip,knee\n1,2\nnan,0\n"))
        ).samples(),
    ),
    ("complex table disturbance samples", lambda: DisturbanceSpec.from_array([[1j, 0.0]] * 10)),
    ("motor bandwidth of 1e-300 Hz", lambda: _peak_torque(ActuationSpec(bandwidth=1e-300))),
    ("`Result.to_sto` onto a directory", lambda: exoctl.simulate(SHORT).to_sto(WORK)),
    ("progress that is not callable", lambda: exoctl.simulate(SHORT, progress=5)),  # type: ignore[arg-type]
    (
        "tune file tuning `c` and `c[0]`",
        lambda: TuneSpec.from_dict(
            {
                "space": {"csmc": {"c": {"low": 1, "high": 2}, "c[0]": {"low": 1, "high": 2}}},
                "train": {},
                "heldout": {},
            },
            source="bad.toml",
        ),
    ),
    (
        "study named `..` (its default output directory)",
        lambda: exoctl.Study.from_dict(
            {
                "base": "paper",
                "study": {"name": ".."},
                "factors": [{"field": "disturbance.amplitude", "grid": [0.0]}],
            },
            source="bad.toml",
        ),
    ),
    (
        "`Controller.step` with a finite sample of 1e300",
        lambda: exoctl.Controller("afoftsmc").step([0, 0, 1e300, 0], [0] * 4, [0] * 4),
    ),
    (
        "`Controller.step` with a complex array",
        lambda: exoctl.Controller("csmc").step(np.ones(4, complex), [0] * 4, [0] * 4),
    ),
    (
        "environment starting at t = 1e300 s",
        lambda: exoctl.job_for(SHORT, start=1e300),
    ),
    # -- studies and tuning against hostile input (fix-studies) ------------------------
    # -- studies and tuning against hostile input, third pass (fix-studies2) ----------
    (
        "study drawing sensing.noise[0] from a base without [sensing]",
        lambda: exoctl.Study.from_dict(
            {
                "base": {"controller": "csmc"},
                "study": {"samples": 4},
                "factors": [{"field": "sensing.noise[0]", "normal": [0.0, 0.01]}],
            },
            source="bad.toml",
        ),
    ),
    (
        "study report given the study file instead of its output directory",
        lambda: exoctl.study.StudyResult.load(
            _file(
                "s1.toml", '[study]\nname = "s1"\n[[factors]]\nfield = "duration"\ngrid = [0.05]\n'
            )
        ),
    ),
    (
        "tune with the store inside an earlier tune's output directory",
        lambda: exoctl.tune(
            "examples/tune/paper.toml",
            WORK / "tuned-2",
            store=_special("tuned-1", lambda p: (p.mkdir(), (p / "tune.json").write_text("{}"))),
            trials=1,
        ),
    ),
    (
        "study grid of linspace count 1e11",
        lambda: exoctl.Study.from_dict(
            {"factors": [{"field": "params.c1", "grid": {"linspace": [0.1, 10, 100000000000]}}]},
            source="bad.toml",
        ),
    ),
    (
        "study with replicates = 1e12",
        lambda: exoctl.Study.from_dict({"factors": [{"replicates": 10**12}]}, source="bad.toml"),
    ),
    (
        "study drawing params.memory from uniform [1e30, 1e31]",
        lambda: exoctl.Study.from_dict(
            {
                "study": {"samples": 2},
                "factors": [{"field": "params.memory", "uniform": [1e30, 1e31]}],
            },
            source="bad.toml",
        ),
    ),
    (
        "study seed 2**70",
        lambda: exoctl.Study.from_dict({"study": {"seed": 2**70}}, source="bad.toml"),
    ),
    (
        "study samples override without a drawn factor",
        lambda: exoctl.Study.from_dict(
            {"factors": [{"field": "params.c1", "grid": [1.0]}]}, source="bad.toml", samples=3
        ),
    ),
    (
        'study factor params.beta = ["3/5"]',
        lambda: repr(
            exoctl.Study.from_dict({"factors": [{"field": "params.beta", "grid": ["3/5"]}]})
        ),
    ),
    (
        "study run into a directory holding notes.txt",
        lambda: exoctl.run_study(
            exoctl.Study.from_dict({"factors": [{"field": "duration", "grid": [0.05]}]}),
            _special("notes", lambda p: (p.mkdir(), (p / "notes.txt").write_text("mine"))),
            quiet=True,
        ),
    ),
    ("study run with out = ''", lambda: exoctl.run_study(exoctl.Study.from_dict({}), "")),
    (
        "study report on a study.json of {}",
        lambda: exoctl.study.StudyResult.load(
            _special(
                "report-of-nothing",
                lambda p: (
                    p.mkdir(),
                    (p / "study.json").write_text("{}"),
                    (p / "results.parquet").write_bytes(b"PAR1"),
                ),
            )
        ),
    ),
    (
        "tune with the store its output directory",
        lambda: exoctl.tune(
            "examples/tune/paper.toml", WORK / "tuned", store=WORK / "tuned", trials=1
        ),
    ),
    ("tune seed 1e23", lambda: TuneSpec.load("examples/tune/paper.toml", seed=10**23)),
    (
        "low-pass cutoff at the Nyquist frequency",
        lambda: exoctl.simulate(
            SHORT.replace(sensing=SensingSpec(velocity="low_pass", cutoff=500.0))
        ),
    ),
    (
        "`_core.summarize_batch` of a str item",
        lambda: exoctl._core.summarize_batch([exoctl.simulation.job_for(SHORT), "x"]),
    ),
    (
        "stability analysis with beta = 1",
        lambda: analysis.limit_cycle_amplitude(10, c1=10.0, c2=100.0, lam=-1.7, beta=1.0, dt=1e-3),
    ),
    (
        "leg with both Winter and explicit parameters",
        lambda: LegSpec(
            body_mass=70.0, height=1.7, params=exoctl.LegParams(7, 4, 0.4, 0.4, 0.2, 0.2, 0.1, 0.1)
        ),
    ),
    # -- hostile-input pass: files, sizes and messages of the Python layer --
    # -- third hostile-input pass: reference memory, file names, analysis, envs --
    (
        "reference path in a symlink loop",
        lambda: Scenario.from_dict(
            {"reference": {"path": "loop-a.csv"}},
            base_dir=_special(
                "loops",
                lambda p: (
                    p.mkdir(),
                    (p / "loop-a.csv").symlink_to("loop-b.csv"),
                    (p / "loop-b.csv").symlink_to("loop-a.csv"),
                ),
            ),
        ),
    ),
    ("reference file name with a NUL", lambda: reference.load(WORK / "x\0.csv")),
    ('reference path = "."', lambda: reference.load(".")),
    ("Result.to_sto(b'x.sto')", lambda: exoctl.simulate(SHORT).to_sto(b"x.sto")),
    (
        "Result.from_arrays of t, q and qd only",
        lambda: exoctl.Result.from_arrays(
            SHORT, {"t": np.zeros(1)} | {k: np.zeros((2, 1)) for k in ("q", "qd")}
        ),
    ),
    ("metrics.rmse([])", lambda: exoctl.metrics.rmse([])),
    ("disturbance table of shape (2, 2)", lambda: DisturbanceSpec.from_array(np.eye(2))),
    (
        "linear loop with gain 1e308 (overflow)",
        lambda: analysis.simulate_linear(
            1e308, analysis.gl_weights(-1.7, 10), np.ones(11), 100, c1=10.0, dt=1e-3
        ),
    ),
    (
        "critical gain of all-zero weights",
        lambda: analysis.critical_gain(np.zeros(5), c1=10.0, dt=1e-3),
    ),
    (
        "surface recursion with e and r of different lengths",
        lambda: analysis.surface_recursion(
            np.ones(5), np.ones(4), c1=10.0, c2=1.0, lam=0.5, beta=0.5, memory=5, dt=1e-3
        ),
    ),
    (
        "env reset(options={'epsiode': 0})",
        lambda: envs.GaitTrackingEnv(SHORT).reset(options={"epsiode": 0}),
    ),
    (
        "vector env action NaN in environment 1",
        lambda: (
            vec := envs.GaitTrackingVectorEnv(2, SHORT),
            vec.reset(seed=0),
            vec.step(np.array([[0.0, 0.0], [np.nan, 0.0]])),
        ),
    ),
    (
        "TOML key of 50,000 dotted parts",
        lambda: Scenario.from_toml(".".join(["a"] * 50_000) + " = 1", source="bad.toml"),
    ),
    ("duration = 10**400 (an int beyond float)", lambda: PAPER.replace(duration=10**400)),
    ("9999 harmonics", lambda: ReferenceSpec(harmonics=9999)),
    (
        "disturbance table of 10,000,001 rows",
        lambda: DisturbanceSpec.from_array(np.broadcast_to(0.0, (exoctl._core.MAX_STEPS + 1, 2))),
    ),
    (
        "environment of 100,001 start times",
        lambda: envs.GaitTrackingEnv(SHORT, start_times=[0.0] * 100_001),
    ),
    (
        "environment reset to episode 5 of 1",
        lambda: envs.GaitTrackingEnv(SHORT).reset(options={"episode": 5}),
    ),
    (
        "spectral radius of a memory of 10**6",
        lambda: analysis.spectral_radius(1, analysis.gl_weights(-1.7, 10**6), c1=15, dt=1e-3),
    ),
    ("describing gain with beta = -5", lambda: analysis.describing_gain(1, -5)),
    ("bench with 10**14 rounds", lambda: bench.measure(rounds=10**14)),
    (
        "CSV cell 1_0 (a Python digit separator)",
        lambda: reference.load_csv(_file("u.csv", HEADER + "0,0,0\n0.1,1_0,0\n")),
    ),
    (
        ".mot with two hip_flexion_r columns",
        lambda: reference.load_mot(
            _file(
                "dup.mot",
                "walk\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\t"
                "hip_flexion_r\n0\t1\t2\t3\n",
            )
        ),
    ),
    ("job_for of a dict", lambda: exoctl.job_for({"controller": "csmc"})),
    (
        "simulate_batch with on_error='ignore'",
        lambda: exoctl.simulate_batch([SHORT], on_error="ignore"),
    ),
    ("Scenario.from_toml of bytes", lambda: Scenario.from_toml(b'controller = "csmc"')),
    # -- end of the hostile-input block --
    ("TOML syntax error", lambda: Scenario.from_toml("dt = = 1", source="bad.toml")),
    ("TOML unknown key", lambda: Scenario.from_toml("speed = 3", source="bad.toml")),
    ("TOML wrong type", lambda: Scenario.from_toml('duration = "3"', source="bad.toml")),
    ("CSV wrong header", lambda: reference.load_csv(_file("a.csv", "t,hip,knee\n0,0,0\n"))),
    (
        "CSV non-numeric cell",
        lambda: reference.load_csv(
            _file("b.csv", "time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n0.1,x,0\n")
        ),
    ),
    (
        "CSV time not increasing",
        lambda: reference.load_csv(
            _file("c.csv", "time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n0,0.1,0.1\n")
        ),
    ),
    (
        "CSV NaN angle",
        lambda: reference.load_csv(
            _file("d.csv", "time_s,hip_flexion_rad,knee_flexion_rad\n0,0,0\n0.1,nan,0\n")
        ),
    ),
    (
        ".mot without inDegrees",
        lambda: reference.load_mot(
            _file("e.mot", "endheader\ntime\thip_flexion_r\tknee_angle_r\n0\t1\t2\n")
        ),
    ),
    (
        "too few samples for the harmonics",
        lambda: exoctl.simulate(
            PAPER.replace(
                reference=ReferenceSpec(
                    path=str(
                        _file(
                            "f.csv",
                            "time_s,hip_flexion_rad,knee_flexion_rad\n"
                            + "".join(f"{k / 10},0.1,0.2\n" for k in range(6)),
                        )
                    )
                )
            )
        ),
    ),
    ("missing reference file", lambda: reference.load_csv(Path("/nonexistent/ref.csv"))),
    ("scenario file is a directory", lambda: Scenario.load(WORK)),
    ("reference file is a FIFO", lambda: reference.load_csv(_special("g.csv", os.mkfifo))),
    (
        "reference is /dev/zero behind a symlink",
        lambda: reference.load_csv(_special("h.csv", lambda p: p.symlink_to("/dev/zero"))),
    ),
    (
        "scenario file of 2 MiB",
        lambda: Scenario.load(_special("big.toml", lambda p: _sparse(p, 2**21))),
    ),
    (
        "reference file of 65 MiB",
        lambda: reference.load_csv(_special("big.csv", lambda p: _sparse(p, 65 * 2**20))),
    ),
    (
        "CSV with a UTF-8 byte-order mark",
        lambda: _samples(reference.load_csv(_file("i.csv", b"\xef\xbb\xbf" + BUNDLED.encode()))),
    ),
    (
        "CSV in Latin-1",
        lambda: reference.load_csv(_file("j.csv", HEADER.encode() + b"0,0,0\n0.1,0,\xe9\n")),
    ),
    (
        "TOML nested 5000 levels deep",
        lambda: Scenario.load(_file("deep.toml", "[params]\nc = " + "[" * 5000 + "]" * 5000)),
    ),
    (
        "time step of 1e-310 s",
        lambda: reference.load_csv(
            _file("k.csv", HEADER + "".join(f"{n * 1e-310!r},0.1,0.2\n" for n in range(30)))
        ),
    ),
    (
        "time going backwards",
        lambda: reference.load_csv(_file("l.csv", HEADER + "0,0,0\n0.1,0,0\n0.05,0,0\n")),
    ),
    (
        "5 MB controller name",
        lambda: Scenario.from_toml(f'controller = "{"x" * 5_000_000}"', source="bad.toml"),
    ),
    (
        "5 MB cell in a .mot",
        lambda: reference.load_mot(
            _file(
                "m.mot",
                "inDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n"
                f"0\t{'x' * 5_000_000}\t0\n",
            )
        ),
    ),
    (
        "angles in degrees, header says rad",
        lambda: ReferenceSpec(path=str(_scaled("deg.csv", angle=DEG))).fit(),
    ),
    (
        "the same with units = 'deg'",
        lambda: (
            ReferenceSpec(path=str(_scaled("deg.csv", angle=DEG)), units="deg")
            .fit()[1]
            .summary()
            .replace(str(WORK), "DIR")
        ),
    ),
    (
        "time in milliseconds",
        lambda: ReferenceSpec(path=str(_scaled("ms.csv", time=1000.0))).fit(),
    ),
    (
        "half a stride",
        lambda: ReferenceSpec(path=str(_scaled("half.csv", rows=38))).fit(),
    ),
    ("side = 'l' for a CSV", lambda: ReferenceSpec(side="l").samples()),
    (
        "columns and side together",
        lambda: ReferenceSpec(columns=("time", "hip_flexion_l", "knee_angle_l"), side="l"),
    ),
    ("units = 'grad'", lambda: ReferenceSpec(units="grad")),
]


def _cell(text: str) -> str:
    text = text.replace(str(WORK), "DIR").replace(f"pid {os.getpid()}", "pid PID")
    return text.replace("|", "\\|").replace("\n", " ").strip()


def _row(label: str, call: Callable[[], object]) -> str:
    try:
        value = call()
    except Exception as exc:
        return f"| {label} | `{type(exc).__name__}` | {_cell(str(exc))} |"
    return f"| {label} | (accepted) | {_cell(value) if isinstance(value, str) else ''} |"


PROFILE = LimitsSpec.exoskeleton()

FAULTS: list[tuple[str, Scenario]] = [
    ("CSMC with c = 1e300 (overflow)", PAPER.replace(controller="csmc", params={"c": 1e300})),
    ("AFOFTSMC with c2 = 1e12", PAPER.replace(params={"c2": 1e12})),
    ("FTSMC literal law (51)", PAPER.replace(controller="ftsmc", params={"law": "literal"})),
    (
        "FTSMC literal law (51), exoskeleton limits",
        PAPER.replace(controller="ftsmc", params={"law": "literal"}, limits=PROFILE),
    ),
    ("AFOFTSMC with L = 1000", PAPER.replace(params={"memory": 1000})),
    (
        "AFOFTSMC with L = 1000, exoskeleton limits",
        PAPER.replace(params={"memory": 1000}, limits=PROFILE),
    ),
]


def _fault_row(label: str, scenario: Scenario) -> str:
    n = scenario.n_steps
    try:
        result = exoctl.simulate(scenario)
    except (exoctl.DivergenceError, exoctl.JointLimitError) as exc:
        kept = exc.partial["q"].shape[1]
        return f"| {label} | `{type(exc).__name__}`: {exc} | {kept} of {n} |"
    worst = abs(result.e).max()
    return f"| {label} | completes, max \\|e\\| = {worst:.4g} rad | {n} of {n} |"


def _on_disk(out: Path, *, count: bool = True) -> str:
    hidden = [p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.")]
    extra = f", temporary files left: {', '.join(hidden)}" if hidden else ""
    if not out.is_dir():
        return "nothing" + extra
    n = len(list(out.iterdir()))
    manifest = out / "manifest.json"
    status = json.loads(manifest.read_text())["status"] if manifest.is_file() else "no manifest"
    files = f"{n} file{'s' if n != 1 else ''}, " if count else ""
    return f"{files}{status}{extra}"


def _exoctl(*argv: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            status = cli.main(list(argv))
        except SystemExit as exc:  # argparse
            status = int(exc.code or 0)
    lines = err.getvalue().strip().splitlines()
    return status, lines[-1] if lines else ""


def _subprocess(argv: list[str], **kwargs: object) -> tuple[int, str]:
    proc = subprocess.run(
        [sys.executable, "-m", "exoctl.cli", *argv],
        cwd=WORK,
        stderr=subprocess.PIPE,
        text=True,
        check=False,
        **kwargs,  # type: ignore[arg-type]
    )
    lines = proc.stderr.strip().splitlines()
    return proc.returncode, lines[-1] if lines else ""


def _sigterm(out: Path) -> tuple[int, str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "exoctl.cli", "paper", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60.0
    # Wait for the staging directory (the lock file comes first), i.e. a run has begun.
    while not any(
        p.name.startswith(f".{out.name}.") and p.suffix == ".tmp" for p in out.parent.iterdir()
    ):
        if time.monotonic() > deadline:
            proc.kill()
            break
        time.sleep(0.02)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate()
    return proc.returncode, stderr.strip().splitlines()[-1]


def _cli_cases() -> list[tuple[str, Callable[[Path], tuple[int, str]]]]:
    limited = _file(
        "limited.toml",
        PAPER.replace(
            controller="ftsmc", params={"law": "literal"}, limits=LimitsSpec.exoskeleton()
        ).to_toml(),
    )
    diverging = _file(
        "diverging.toml", PAPER.replace(controller="csmc", params={"c": [1e9, 1e9]}).to_toml()
    )
    quick = _file("quick.toml", PAPER.replace(controller="csmc", duration=0.05).to_toml())
    degrees = ReferenceSpec(path=str(_scaled("deg.csv", angle=DEG)))
    wrong = _file("wrong-ref.toml", PAPER.replace(duration=0.05, reference=degrees).to_toml())

    def held(out: Path) -> tuple[int, str]:
        with OutputSet(out, force=False, ours=cli._is_output):
            return _exoctl("run", str(quick), "--out", str(out))

    def twice(*extra: str) -> Callable[[Path], tuple[int, str]]:
        def run(out: Path) -> tuple[int, str]:
            _exoctl("run", str(quick), "--out", str(out))
            return _exoctl("run", str(quick), "--out", str(out), *extra)

        return run

    def foreign(out: Path) -> tuple[int, str]:
        out.mkdir()
        (out / "notes.txt").write_text("mine")
        return _exoctl("run", str(quick), "--out", str(out), "--force")

    def closed_stdout(out: Path) -> tuple[int, str]:
        code = (
            "import os, sys; os.close(1); from exoctl.cli import main; "
            f"sys.exit(main(['run', {str(quick)!r}, '--out', {str(out)!r}]))"
        )
        proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        return proc.returncode, proc.stderr.strip()

    def full_stdout(out: Path) -> tuple[int, str]:
        with open("/dev/full", "w") as full:
            return _subprocess(["run", str(quick), "--out", str(out)], stdout=full)

    def head(out: Path) -> tuple[int, str]:
        proc = subprocess.Popen(
            [sys.executable, "-m", "exoctl.cli", "run", str(quick), "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        assert proc.stdout is not None
        proc.stdout.readline()
        proc.stdout.close()
        _, stderr = proc.communicate()
        return proc.returncode, stderr.strip()

    return [
        (
            "`run`: FTSMC literal law, exoskeleton limits",
            lambda out: _exoctl("run", str(limited), "--out", str(out)),
        ),
        (
            "`run`: CSMC with c = 1e9 (diverges)",
            lambda out: _exoctl("run", str(diverging), "--out", str(out)),
        ),
        (
            "`run`: reference in degrees, header says rad",
            lambda out: _exoctl("run", str(wrong), "--out", str(out)),
        ),
        ("`run` twice into one `--out`", twice()),
        ("`run` twice into one `--out`, `--force`", twice("--force")),
        ("`--force` over a directory with notes.txt", foreign),
        ("`run` while another command writes that `--out`", held),
        ("`--out ''`", lambda out: _exoctl("run", str(quick), "--out", "")),
        ("`--out .`", lambda out: _exoctl("run", str(quick), "--out", ".")),
        ("`paper`, SIGTERM during the first run", _sigterm),
        ("`run \\| head -1`", head),
        ("`run` with stdout closed", closed_stdout),
        ("`run` with stdout on /dev/full", full_stdout),
        (
            "`ref check` of the degrees file",
            lambda out: _exoctl("ref", "check", degrees.path or "", "--out", str(out) + ".png"),
        ),
    ]


def _cli_row(label: str, case: Callable[[Path], tuple[int, str]], index: int) -> str:
    out = WORK / f"out{index}"
    status, message = case(out)
    # How many runs finish before SIGTERM arrives depends on the machine.
    disk = _on_disk(out, count="SIGTERM" not in label)
    if label.startswith("`ref check`"):
        disk = "the plot" if Path(str(out) + ".png").is_file() else "nothing"
    return f"| {label} | {status} | {_cell(message) or '(none)'} | {disk} |"


def main() -> int:
    """Print the three tables; return 0."""
    print("| bad input | raises | message |")
    print("|---|---|---|")
    for label, call in CASES:
        print(_row(label, call))
    print()
    print("| fault | outcome | steps kept |")
    print("|---|---|---|")
    for label, scenario in FAULTS:
        print(_fault_row(label, scenario))
    print()
    print("| command | exit status | last line on stderr | output directory |")
    print("|---|---|---|---|")
    for index, (label, case) in enumerate(_cli_cases()):
        print(_cli_row(label, case, index))
    return 0


if __name__ == "__main__":
    sys.exit(main())
