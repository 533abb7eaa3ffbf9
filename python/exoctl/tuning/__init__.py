"""Gain tuning: optimise each controller's free gains on training conditions, hold out.

A tune file (:mod:`exoctl.tuning.spec`, format in ``docs/tuning.md``) names a base
scenario, the controllers, a search space per gain, an objective, and the training and
held-out conditions in the study file's factor syntax. :func:`tune` asks optuna's
seeded sampler (TPE, or CMA-ES) for candidates and evaluates them as studies through
:func:`exoctl.run_study` (the core's batch, resumable chunks); the best gains are then
evaluated on the held-out conditions and written with a scenario file per controller
(:mod:`exoctl.tuning.runner`). ``exoctl tune FILE`` is the command line
(:mod:`exoctl.tuning.cli`); ``pip install "exoctl[tune]"`` brings optuna.

Examples
--------
>>> import exoctl
>>> spec = exoctl.TuneSpec.from_dict({
...     "tune": {"controllers": ["csmc"], "trials": 4},
...     "space": {"csmc": {"q_c": {"low": 0.1, "high": 100.0, "log": True}}},
...     "train": {}, "heldout": {},
... })
>>> spec.train.count, spec.spaces["csmc"][0].field
(1, 'params.q_c')
"""

from __future__ import annotations

from exoctl.tuning.runner import Score, TuneResult, score_rows, tune
from exoctl.tuning.spec import Gain, Objective, TuneSpec

__all__ = ["Gain", "Objective", "Score", "TuneResult", "TuneSpec", "score_rows", "tune"]
