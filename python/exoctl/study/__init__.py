"""Studies at scale: sweeps, Monte Carlo and sensitivity studies from one study file.

A study file names a base scenario and factors (:mod:`exoctl.study.spec`); each run
reduces to one row of indicators (:mod:`exoctl.study.engine`); runs go in chunks, stored
under the output directory by content hash so that an interrupted or changed study
resumes, on the local machine or on a Ray cluster (:mod:`exoctl.study.runner`); the
table is ``results.parquet`` and ``results.csv``. ``exoctl study run FILE`` and
``exoctl study report DIR`` are the command line (:mod:`exoctl.study.cli`). The optional
dependencies are ``pip install "exoctl[study]"`` (and ``[ray]``, ``[sobol]``).

Examples
--------
>>> import exoctl
>>> study = exoctl.Study.from_dict({
...     "study": {"name": "qc"},
...     "factors": [{"field": "controller", "choice": ["csmc"]},
...                 {"field": "params.q_c", "grid": [0.6, 5.0]}],
... })
>>> study.n_runs
2
"""

from __future__ import annotations

from exoctl.study.engine import METRICS, SCHEMA, run_chunk
from exoctl.study.runner import StudyResult, run_study
from exoctl.study.spec import MAX_RUNS, Study

__all__ = ["MAX_RUNS", "METRICS", "SCHEMA", "Study", "StudyResult", "run_chunk", "run_study"]
