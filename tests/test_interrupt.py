"""Ctrl-C during `exoctl paper` keeps the finished runs and leaves no partial file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from exoctl import cli
from exoctl.scenario import CONTROLLERS


def test_interrupt_keeps_finished_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    real = cli._run_one
    calls: list[str] = []

    def interrupted_second_run(scenario, *args):  # type: ignore[no-untyped-def]
        calls.append(scenario.controller)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(scenario, *args)

    monkeypatch.setattr(cli, "_run_one", interrupted_second_run)
    out = tmp_path / "paper"
    assert cli.main(["paper", "--out", str(out)]) == cli.EXIT_INTERRUPTED
    files = sorted(p.name for p in out.iterdir())
    first = CONTROLLERS[0]
    runs = [f"timeseries_{first}.csv", f"states_{first}.sto", f"controls_{first}.sto"]
    kept = sorted(["fit_report.json", "manifest.json", "scenario.toml", *runs])
    assert files == kept
    manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
    assert manifest["status"] == "interrupted" and manifest["files"] == kept
    text = (out / f"timeseries_{first}.csv").read_text(encoding="utf-8")
    assert len(text.splitlines()) == 3001  # header + every step of the finished run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper"]  # no temporary sibling
