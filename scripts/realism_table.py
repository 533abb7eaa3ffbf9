"""Each non-ideality of ``Scenario.realistic()`` alone, then all of them, for the three
controllers with the paper's gains: the tables of ``docs/realism.md``.

Every condition is ``Scenario.paper()`` with one section of the preset added (the last
row adds them all: the preset). A run that diverges or leaves the joint range is shown
with the time it stopped. ``tests/test_docs.py`` checks that the document shows this
script's output. Run from the repository root::

    python scripts/realism_table.py
"""

from __future__ import annotations

import numpy as np

import exoctl
from exoctl import Scenario, metrics
from exoctl.scenario import (
    REALISTIC_ACTUATION,
    REALISTIC_JOINTS,
    REALISTIC_SENSING,
    ActuationSpec,
    LimitsSpec,
    SensingSpec,
)

PAPER = Scenario.paper()
COUNTS = REALISTIC_SENSING.counts

CONDITIONS: list[tuple[str, Scenario]] = [
    ("paper (ideal loop)", PAPER),
    ("14-bit encoders, true velocity", PAPER.replace(sensing=SensingSpec(counts=COUNTS))),
    (
        "14-bit encoders, backward difference",
        PAPER.replace(sensing=SensingSpec(counts=COUNTS, velocity="backward_difference")),
    ),
    (
        "14-bit encoders, low-pass 50 Hz",
        PAPER.replace(sensing=SensingSpec(counts=COUNTS, velocity="low_pass", cutoff=50.0)),
    ),
    ("14-bit encoders, Levant (preset)", PAPER.replace(sensing=REALISTIC_SENSING)),
    ("1 sample of delay", PAPER.replace(actuation=ActuationSpec(delay=1))),
    (
        f"{REALISTIC_ACTUATION.bandwidth:g} Hz motors",
        PAPER.replace(actuation=ActuationSpec(bandwidth=REALISTIC_ACTUATION.bandwidth)),
    ),
    ("delay + motors (preset)", PAPER.replace(actuation=REALISTIC_ACTUATION)),
    ("exoskeleton limits", PAPER.replace(limits=LimitsSpec.exoskeleton())),
    ("joint friction (preset)", PAPER.replace(joints=REALISTIC_JOINTS)),
    ("realistic preset (all)", Scenario.realistic()),
]


def _cells(sc: Scenario) -> list[str]:
    try:
        res = exoctl.simulate(sc)
    except (exoctl.DivergenceError, exoctl.JointLimitError) as exc:
        kind = "diverged" if isinstance(exc, exoctl.DivergenceError) else "joint limit"
        return [f"{kind} at t = {exc.t:.3f} s", "", "", ""]  # type: ignore[attr-defined]
    row = metrics.summarize(res)
    return [
        f"{row.hip_rmse:.2e}",
        f"{row.knee_rmse:.2e}",
        f"{max(row.hip_peak_torque, row.knee_peak_torque):.1f}",
        f"{max(row.hip_chattering, row.knee_chattering):.3f}",
    ]


def _peak_acceleration() -> str:
    """The measured |q̈| that Levant's bound L must exceed, per joint."""
    ref = exoctl.simulation.reference_for(PAPER)
    a_ref = np.abs(np.diff(ref.qd, axis=1)).max(axis=1) / PAPER.dt
    res = exoctl.simulate(PAPER.replace(controller="csmc"))
    a_run = np.abs(np.diff(res.qd, axis=1)).max(axis=1) / PAPER.dt
    return (
        f"peak |q''| (rad/s^2): reference hip {a_ref[0]:.0f}, knee {a_ref[1]:.0f}; "
        f"CSMC closed loop hip {a_run[0]:.0f}, knee {a_run[1]:.0f}; "
        f"preset L = {REALISTIC_SENSING.lipschitz:.0f}"
    )


def main() -> None:
    print(_peak_acceleration())
    print()
    print(
        "| condition | controller | hip RMSE (rad) | knee RMSE (rad) "
        "| peak torque (N·m) | chattering (N·m) |"
    )
    print("|" + "---|" * 6)
    for label, sc in CONDITIONS:
        for c in exoctl.scenario.CONTROLLERS:
            cells = _cells(sc.replace(controller=c))
            print(f"| {label} | {c.upper()} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
