"""Shared fixtures: data locations and the three paper runs (computed once per session)."""

from __future__ import annotations

from pathlib import Path

import pytest

import exoctl

REPO = Path(__file__).resolve().parents[1]
#: The project's shared data directory, next to the repository (absent in a bare clone).
SHARED_DATA = REPO.parent / "shared" / "data"
IK_MOT = (
    SHARED_DATA
    / "opensim-models/Pipelines/Gait10dof18musc/OutputReference/IK/subject01_walk_IK.mot"
)
GRF_MOT = (
    SHARED_DATA / "opensim-models/Pipelines/Gait10dof18musc/ExperimentalData/subject01_walk_grf.mot"
)
PACKAGE_CSV = REPO / "python" / "exoctl" / "data" / "healthy_gait_hip_knee.csv"


@pytest.fixture(scope="session")
def shared_data() -> Path:
    """The shared data directory; tests that need it are skipped when it is absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA


@pytest.fixture(scope="session")
def ik_mot(shared_data: Path) -> Path:
    """OpenSim's subject01 IK motion file (degrees)."""
    return IK_MOT


@pytest.fixture(scope="session")
def paper_results() -> dict[str, exoctl.Result]:
    """The three controllers on Scenario.paper(), in Table 1 order."""
    base = exoctl.Scenario.paper()
    return {c: exoctl.simulate(base.replace(controller=c)) for c in ("afoftsmc", "csmc", "ftsmc")}
