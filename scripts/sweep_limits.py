"""How each controller behaves behind actuator limits (issue: trustworthy under faults).

A thin wrapper over the study ``examples/studies/limits.toml``: the paper's scenario for
each controller with no limits, with the documented exoskeleton profile
(``LimitsSpec.exoskeleton()``: 100 N·m, 1e4 N·m/s, joint range) and with a tighter
40 N·m / 2e3 N·m/s profile. It runs the study (``exoctl study run``'s one loop) and prints
its table as docs/reliability.md quotes it: errors (rad), peak torques (N·m) and the
share of steps with a joint at its torque or torque-rate limit (the study's
``saturated``). Needs ``exoctl[study]``. Run from the repository root::

    python scripts/sweep_limits.py [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import exoctl

STUDY = Path(__file__).resolve().parents[1] / "examples" / "studies" / "limits.toml"
NAMES = {"csmc": "CSMC", "ftsmc": "FTSMC", "afoftsmc": "AFOFTSMC"}
PROFILES = {"none": "none", "exoskeleton": "exoskeleton", "tight": "40 N·m, 2e3 N·m/s"}


def fmt(x: float) -> str:
    """Three significant digits; small errors in scientific notation."""
    return f"{x:.2e}" if abs(x) < 1e-3 else f"{x:.3g}"


def print_table(result: exoctl.StudyResult) -> None:
    """The study's rows as docs/reliability.md's Markdown table, in design order."""
    print(
        "| controller | limits | hip RMSE | knee RMSE | knee MTE | peak hip / knee torque "
        "| steps at a torque or rate limit | outcome |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for row in result.to_pandas().itertuples(index=False):
        r = row._asdict()
        sat = "—" if r["limits"] == "none" else f"{100 * r['saturated']:.2f} %"
        print(
            f"| {NAMES[r['controller']]} | {PROFILES[r['limits']]} | {fmt(r['hip_rmse'])} "
            f"| {fmt(r['knee_rmse'])} | {fmt(r['knee_mte'])} "
            f"| {r['hip_peak_tau']:.1f} / {r['knee_peak_tau']:.1f} | {sat} | {r['outcome']} |"
        )


def main(argv: list[str] | None = None) -> int:
    """Run the study and print its table; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, help="study output directory (default: temporary)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out if args.out is not None else Path(tmp) / "limits"
        print_table(exoctl.run_study(STUDY, out, quiet=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
