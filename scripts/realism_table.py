"""Each non-ideality of ``Scenario.realistic()`` alone, then all of them, for the three
controllers with the paper's gains and with the gains tuned under the preset, and those
tuned gains on the tune's held-out conditions: the tables of ``docs/realism.md``.

Every condition is ``Scenario.paper()`` with one section of the preset added (the last
row adds them all: the preset). A run that diverges or leaves the joint range is shown
with the time it stopped. The tuned gains are the ``tune.json`` that
``exoctl tune examples/tune/realistic.toml`` writes, shipped as a copy,
``examples/tune/realistic.tuned.json``, so the tables need no tune to rerun.
``tests/test_docs.py`` checks that the document shows this script's output. Run from
the repository root::

    python scripts/realism_table.py
    python scripts/realism_table.py --gains /tmp/tune-realistic/tune.json   # another tune's
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np

import exoctl
from exoctl import Scenario, metrics
from exoctl.metrics import Row
from exoctl.scenario import (
    REALISTIC_ACTUATION,
    REALISTIC_JOINTS,
    REALISTIC_SENSING,
    ActuationSpec,
    LimitsSpec,
    SensingSpec,
)
from exoctl.study.spec import apply_path
from exoctl.tuning import TuneSpec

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


Gains = Mapping[str, float | int]

REPO = Path(__file__).resolve().parents[1]
TUNE = REPO / "examples" / "tune" / "realistic.toml"
#: ``cp examples/tune/realistic/tune.json examples/tune/realistic.tuned.json`` after
#: ``exoctl tune examples/tune/realistic.toml`` (tune outputs are not committed).
GAINS = REPO / "examples" / "tune" / "realistic.tuned.json"


def _with_gains(sc: Scenario, controller: str, gains: Gains | None) -> Scenario:
    """`sc` run by `controller`, with the tune's `gains` (``None``: the paper's)."""
    doc = sc.replace(controller=controller).to_dict()
    if gains is not None:
        doc.pop("params", None)  # the tune set these gains on the defaults, not on others
        for name, value in gains.items():
            apply_path(doc, f"params.{name}", value)
    return Scenario.from_dict(doc, source="realism_table")


class Stop(NamedTuple):
    """How a run that did not finish stopped; sorts by time."""

    t: float
    kind: str

    def __str__(self) -> str:
        return f"{self.kind} at t = {self.t:.3f} s"


def _outcome(sc: Scenario) -> Row | Stop:
    """The run's metrics, or how it stopped."""
    try:
        return metrics.summarize(exoctl.simulate(sc))
    except (exoctl.DivergenceError, exoctl.JointLimitError) as exc:
        kind = "diverged" if isinstance(exc, exoctl.DivergenceError) else "joint limit"
        return Stop(exc.t, kind)


def _cells(sc: Scenario) -> list[str]:
    row = _outcome(sc)
    if isinstance(row, Stop):
        return [str(row), "", "", ""]
    return [
        f"{row.hip_rmse:.2e}",
        f"{row.knee_rmse:.2e}",
        f"{max(row.hip_peak_torque, row.knee_peak_torque):.1f}",
        f"{max(row.hip_chattering, row.knee_chattering):.3f}",
    ]


def _tuned_gains(path: Path) -> dict[str, dict[str, float | int]]:
    """The best gains per controller in a tune's ``tune.json``."""
    doc = json.loads(path.read_text(encoding="utf-8"))
    return {c: entry["best"] for c, entry in doc["controllers"].items()}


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


HEADER = (
    "| condition | controller | hip RMSE (rad) | knee RMSE (rad) "
    "| peak torque (N·m) | chattering (N·m) |"
)


def _condition_table(tuned: Mapping[str, Gains] | None) -> None:
    print(HEADER)
    print("|" + "---|" * 6)
    for label, sc in CONDITIONS:
        for c in exoctl.scenario.CONTROLLERS:
            gains = None if tuned is None else tuned[c]
            cells = _cells(_with_gains(sc, c, gains))
            print(f"| {label} | {c.upper()} | " + " | ".join(cells) + " |")


def _varied(study: exoctl.Study) -> list[str]:
    """The fields of the study's structured factors with several levels: a row's cell."""
    return [
        field
        for factor in study.factors
        if factor.structured and len(factor.levels) > 1
        for field in factor.fields
    ]


def _heldout_table(spec: TuneSpec, tuned: Mapping[str, Gains]) -> None:
    """Starting and tuned gains on the tune's held-out conditions, per structured cell."""
    print(
        "| controller | gains | held-out conditions | failed | hip RMSE (rad) "
        "| knee RMSE (rad) | peak torque (N·m) | chattering (N·m) |"
    )
    print("|" + "---|" * 8)
    for c in spec.controllers:
        for name, gains in (("paper", None), ("tuned", tuned[c])):
            study = spec.study(c, spec.heldout, None if gains is None else [gains], "table")
            varied = _varied(study)
            groups: dict[str, list[Row | Stop]] = {}
            for j in range(study.n_runs):
                values = study.run_values(j)
                sc = Scenario.from_dict(study.run_doc(values), source="realism_table")
                cell = ", ".join(f"{f.split('.')[-1]} {values[f]:g}" for f in varied)
                groups.setdefault(cell, []).append(_outcome(sc))
            groups["all"] = [o for outs in list(groups.values()) for o in outs]
            for label, outs in groups.items():
                print(f"| {c.upper()} | {name} | {label} | " + " | ".join(_summary(outs)) + " |")


def _summary(outs: list[Row | Stop]) -> list[str]:
    """Failures, then means over the finished runs (peak torque: the largest)."""
    rows = [o for o in outs if isinstance(o, Row)]
    stops = sorted(o for o in outs if isinstance(o, Stop))
    failed = f"{len(stops)}/{len(outs)}"
    if stops:
        failed += f" ({stops[0]}{' …' if len(stops) > 1 else ''})"
    if not rows:
        return [failed, "", "", "", ""]
    return [
        failed,
        f"{np.mean([r.hip_rmse for r in rows]):.2e}",
        f"{np.mean([r.knee_rmse for r in rows]):.2e}",
        f"{max(max(r.hip_peak_torque, r.knee_peak_torque) for r in rows):.1f}",
        f"{np.mean([max(r.hip_chattering, r.knee_chattering) for r in rows]):.3f}",
    ]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--tune", type=Path, default=TUNE, help="the tune file")
    parser.add_argument(
        "--gains", type=Path, default=GAINS, help="the tune.json of that file's tune"
    )
    args = parser.parse_args(argv)
    spec = TuneSpec.load(args.tune)
    tuned = _tuned_gains(args.gains)
    print(_peak_acceleration())
    print()
    _condition_table(None)
    print()
    _condition_table(tuned)
    print()
    _heldout_table(spec, tuned)


if __name__ == "__main__":
    main()
