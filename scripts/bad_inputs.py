"""Try each kind of bad input and each run-time fault through the public API.

Prints two Markdown tables, bad inputs (input, exception type, message) and faults while
running (what happens, what survives), that ``docs/reliability.md``
embeds; ``tests/test_docs.py`` checks that the document still shows this output. Run from
the repository root::

    python scripts/bad_inputs.py
"""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

import exoctl
from exoctl import DisturbanceSpec, LegSpec, LimitsSpec, ReferenceSpec, Scenario, reference

PAPER = Scenario.paper()
WORK = Path(tempfile.mkdtemp(prefix="exoctl-bad-inputs-"))


def _file(name: str, text: str) -> Path:
    path = WORK / name
    path.write_text(text, encoding="utf-8")
    return path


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
    (
        "leg with both Winter and explicit parameters",
        lambda: LegSpec(
            body_mass=70.0, height=1.7, params=exoctl.LegParams(7, 4, 0.4, 0.4, 0.2, 0.2, 0.1, 0.1)
        ),
    ),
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
]


def _row(label: str, call: Callable[[], object]) -> str:
    try:
        call()
    except Exception as exc:
        message = str(exc).replace("|", "\\|").replace("\n", " ")
        message = message.replace(str(WORK), "DIR")
        return f"| {label} | `{type(exc).__name__}` | {message} |"
    return f"| {label} | (accepted) | |"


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


def main() -> int:
    """Print both tables; return 0."""
    print("| bad input | raises | message |")
    print("|---|---|---|")
    for label, call in CASES:
        print(_row(label, call))
    print()
    print("| fault | outcome | steps kept |")
    print("|---|---|---|")
    for label, scenario in FAULTS:
        print(_fault_row(label, scenario))
    return 0


if __name__ == "__main__":
    sys.exit(main())
