"""Shared helpers of the sweep scripts: run scenarios and print one aligned table."""

from __future__ import annotations

from collections.abc import Iterable

import exoctl
from exoctl import metrics

HEADS = metrics.HEADS


def run_table(cases: Iterable[tuple[str, exoctl.Scenario]]) -> list[metrics.Row | None]:
    """Run each labelled scenario and print one line per case.

    Errors in rad, peak torque in N·m, chattering (mean |u(k) - u(k-1)|) in N·m per step.
    A run that diverges prints the step and time instead of numbers.

    Parameters
    ----------
    cases : iterable of (label, Scenario)

    Returns
    -------
    list of Row or None
        ``None`` for a run that diverged.
    """
    cases = list(cases)
    width = max(len("case"), *(len(label) for label, _ in cases))
    print(f"{'case':<{width}}  {'diverged':<22} " + " ".join(f"{h:>11}" for h in HEADS))
    rows: list[metrics.Row | None] = []
    for label, scenario in cases:
        try:
            result = exoctl.simulate(scenario)
        except exoctl.DivergenceError as exc:
            print(f"{label:<{width}}  {f'at step {exc.step} (t={exc.t:.3f} s)':<22}")
            rows.append(None)
            continue
        row = metrics.summarize(result, label)
        cells = " ".join(f"{x:>11.3e}" if abs(x) < 1e-3 else f"{x:>11.5f}" for x in row.values())
        print(f"{label:<{width}}  {'no':<22} {cells}")
        rows.append(row)
    return rows
