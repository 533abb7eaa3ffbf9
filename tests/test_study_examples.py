"""Every shipped study in examples/studies runs (with fewer draws) and reports."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import exoctl
from exoctl.study.report import report

pytest.importorskip("pyarrow")
pytest.importorskip("pandas")
pytest.importorskip("scipy")

STUDIES = Path(__file__).resolve().parents[1] / "examples" / "studies"
#: Reduced draws per shipped file (None: the file has no drawn factor and runs whole).
REDUCED = {
    "limits.toml": None,
    "mass-mc.toml": 6,
    "memory-sweep.toml": None,
    "qc-gap.toml": None,
    "sobol.toml": 8,
}


def test_every_shipped_study_is_listed() -> None:
    assert sorted(p.name for p in STUDIES.glob("*.toml")) == sorted(REDUCED)


@pytest.mark.parametrize("name", sorted(REDUCED))
def test_shipped_study_runs_and_reports(name: str, tmp_path: Path) -> None:
    if name == "sobol.toml":
        pytest.importorskip("SALib")
    study = exoctl.Study.load(STUDIES / name, samples=REDUCED[name])
    res = exoctl.run_study(study, tmp_path / "out", quiet=True)
    assert len(res) == study.n_runs == res.computed
    assert res.table.column("outcome").to_pylist().count("ok") >= 1
    files = report(tmp_path / "out", echo=False)
    assert all(p.stat().st_size > 0 for p in files)
    assert any(p.suffix == ".png" for p in files)


def test_memory_sweep_keeps_the_default_memory_rule(tmp_path: Path) -> None:
    """scripts/sweep_memory.py's rule on the study's table picks the default L."""
    res = exoctl.run_study(STUDIES / "memory-sweep.toml", tmp_path / "out", quiet=True)
    df = res.to_pandas()
    ok = df[df.outcome == "ok"].set_index("params.memory")
    late = ok[["hip_late_max", "knee_late_max"]]
    floor = late.loc[1].to_numpy()
    within = [int(n) for n, v in late.iterrows() if np.all(v.to_numpy() <= 10.0 * floor)]
    assert max(within) == exoctl.controller_defaults("afoftsmc")["memory"]
