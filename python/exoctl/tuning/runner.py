"""Run a tune: ask the sampler, evaluate candidates as studies, pick, hold out, write.

Per controller, an optuna study (in memory, minimising, its sampler seeded from the tune
seed and the controller's name) is asked ``batch`` candidates at a time; each batch runs
as one :class:`exoctl.Study` over the ``[train]`` conditions through
:func:`exoctl.run_study`, and each candidate is told its objective. The starting gains
(the base scenario's) are evaluated the same way, apart from the sampler. The best
candidate and the starting gains then run on the ``[heldout]`` conditions.

Every study writes its resumable chunk store under ``STORE/<controller>/`` (default
``OUT.store``, beside the output directory): a rerun asks the same candidates (the
sampler is seeded and is told bit-identical values) and so finds every finished run on
disk; a larger ``trials`` computes only the new rounds. The outputs (``report.txt``,
``heldout.csv``, ``trials.csv``, ``tune.json``, one ``tuned_<controller>.toml`` per
controller) are written as one set (:class:`exoctl._io.OutputSet`): whole or absent.
"""

from __future__ import annotations

import csv
import errno
import io
import json
import math
import sys
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from exoctl import __version__, _progress
from exoctl._io import OutputSet, atomic_write, read_text, resolve_path
from exoctl._validate import config_error, shown
from exoctl.study.runner import OWNER_FILE, run_study
from exoctl.tuning.spec import ConditionSet, Objective, TuneSpec

__all__ = ["OUTPUT_FILES", "Score", "TuneResult", "score_rows", "tune"]

#: The files of a tune's output directory (``force`` replaces only a set of these).
OUTPUT_FILES = ("report.txt", "heldout.csv", "trials.csv", "tune.json")
_TUNED = "tuned_{}.toml"

Progress = Callable[[int, int], None]


@dataclass(frozen=True)
class Score:
    """A set of gains on a condition set.

    Attributes
    ----------
    objective : float
        :class:`~exoctl.tuning.spec.Objective` over the conditions (rad).
    conditions, failed : int
        Conditions run, and those whose outcome is not ``ok``.
    hip_rmse, knee_rmse : float
        Mean over the finished conditions (rad; NaN if none finished).
    hip_peak_tau, knee_peak_tau : float
        Largest ``|tau|`` over the finished conditions (N·m).
    hip_chattering, knee_chattering : float
        Mean over the finished conditions (N·m per step).
    hip_peak_dtau, knee_peak_dtau : float
        Largest ``|tau(k) - tau(k-1)| / T`` over the finished conditions (N·m/s).
    """

    objective: float
    conditions: int
    failed: int
    hip_rmse: float
    knee_rmse: float
    hip_peak_tau: float
    knee_peak_tau: float
    hip_chattering: float
    knee_chattering: float
    hip_peak_dtau: float
    knee_peak_dtau: float


def score_rows(rows: Sequence[Mapping[str, Any]], objective: Objective) -> Score:
    """Score one candidate from its conditions' rows (the study table's columns).

    Parameters
    ----------
    rows : sequence of mapping
        One per condition: ``outcome`` and the metric columns of
        :data:`exoctl.study.engine.METRICS`.
    objective : Objective

    Returns
    -------
    Score
    """
    cap = objective.failure_cost
    term = objective.torque_rate
    costs, ok = [], []
    for row in rows:
        if row["outcome"] != "ok":
            costs.append(cap)
            continue
        ok.append(row)
        cost = (
            row["hip_rmse"]
            + row["knee_rmse"]
            + objective.weight * (row[f"hip_{term}"] + row[f"knee_{term}"])
        )
        costs.append(min(cap, cost) if math.isfinite(cost) else cap)

    def mean(key: str) -> float:
        return float(np.mean([r[key] for r in ok])) if ok else math.nan

    def peak(key: str) -> float:
        return float(np.max([r[key] for r in ok])) if ok else math.nan

    return Score(
        objective=float(np.mean(costs)),
        conditions=len(rows),
        failed=len(rows) - len(ok),
        hip_rmse=mean("hip_rmse"),
        knee_rmse=mean("knee_rmse"),
        hip_peak_tau=peak("hip_peak_tau"),
        knee_peak_tau=peak("knee_peak_tau"),
        hip_chattering=mean("hip_chattering"),
        knee_chattering=mean("knee_chattering"),
        hip_peak_dtau=peak("hip_peak_dtau"),
        knee_peak_dtau=peak("knee_peak_dtau"),
    )


@dataclass(frozen=True)
class Trial:
    """One evaluated candidate: its number (-1: the starting gains), gains and score."""

    controller: str
    number: int
    gains: dict[str, float | int]
    score: Score


@dataclass
class TuneResult:
    """What a tune found and where it wrote it.

    Attributes
    ----------
    spec : TuneSpec
    out : Path
        The output directory.
    store : Path
        The chunk store of the tune's studies.
    trials : list of Trial
        Per controller: the starting gains (number -1), then every candidate in order.
    best : dict of str to Trial
        Per controller: the tune's result, the candidate with the lowest training
        objective (the first of equals) if it improved on the starting gains, else the
        starting gains themselves (number -1; see `improved`).
    candidate : dict of str to Trial
        Per controller: the candidate with the lowest training objective, improved or not.
    improved : dict of str to bool
        Per controller: whether that candidate has a lower training objective than the
        starting gains without failing more conditions. If not, the starting gains are
        the result (``best``, ``tuned_<controller>.toml``), marked so in the outputs.
    start : dict of str to Trial
        Per controller: the starting gains on the training conditions.
    heldout : dict of str to dict of str to Score
        Per controller: ``{"start": Score, "tuned": Score}`` on the held-out conditions.
    computed, reused : int
        Runs computed by this call and runs taken from finished chunks.
    """

    spec: TuneSpec
    out: Path
    store: Path
    trials: list[Trial] = field(default_factory=list)
    best: dict[str, Trial] = field(default_factory=dict)
    candidate: dict[str, Trial] = field(default_factory=dict)
    improved: dict[str, bool] = field(default_factory=dict)
    start: dict[str, Trial] = field(default_factory=dict)
    heldout: dict[str, dict[str, Score]] = field(default_factory=dict)
    computed: int = 0
    reused: int = 0

    def table(self) -> list[dict[str, Any]]:
        """The held-out table: one row per controller and gains (``start``, ``tuned``)."""
        rows = []
        for c, scores in self.heldout.items():
            for gains, score in scores.items():
                rows.append({"controller": c, "gains": gains, **asdict(score)})
        return rows


class _Evaluator:
    def __init__(self, spec: TuneSpec, store: Path) -> None:
        self.spec = spec
        self.store = store
        self.computed = 0
        self.reused = 0

    def __call__(
        self,
        controller: str,
        conditions: ConditionSet,
        candidates: Sequence[Mapping[str, float | int]] | None,
        tag: str,
    ) -> list[Score]:
        """Scores of `candidates` (or of the starting gains, ``None``) on `conditions`."""
        study = self.spec.study(controller, conditions, candidates, tag)
        out = self.store / controller / f"{conditions.label}-{tag}"
        result = run_study(study, out, quiet=True)
        self.computed += result.computed
        self.reused += result.reused
        table = result.table
        columns = table.column_names
        data = {name: table.column(name).to_pylist() for name in columns}
        rows = [{k: data[k][j] for k in columns} for j in range(table.num_rows)]
        if candidates is None:
            return [score_rows(rows, self.spec.objective)]
        # The gains factor is the last structured one, so it varies fastest among the
        # cells: run j belongs to candidate (j // points) % candidates (spec's design order).
        n = len(candidates)
        groups: list[list[dict[str, Any]]] = [[] for _ in range(n)]
        for row in rows:
            groups[(int(row["run"]) // study.points) % n].append(row)
        return [score_rows(group, self.spec.objective) for group in groups]


def _sampler(spec: TuneSpec, controller: str) -> Any:
    import optuna

    seed = int(
        np.random.SeedSequence([spec.seed, zlib.crc32(controller.encode())]).generate_state(1)[0]
    )
    if spec.sampler == "cmaes":
        try:
            import cmaes  # noqa: F401
        except ImportError:
            raise config_error(
                f'{spec.source}: [tune] sampler = "cmaes" needs cmaes: pip install "exoctl[tune]"'
            ) from None
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=spec.startup)
    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=spec.startup)


def _distributions(spec: TuneSpec, controller: str) -> dict[str, Any]:
    from optuna.distributions import FloatDistribution, IntDistribution

    out: dict[str, Any] = {}
    for g in spec.spaces[controller]:
        if g.integer:
            out[g.name] = IntDistribution(int(g.low), int(g.high), log=g.log)
        else:
            out[g.name] = FloatDistribution(g.low, g.high, log=g.log)
    return out


def _bar(total: int, quiet: bool) -> Any:
    if quiet or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit="trial", file=sys.stderr, dynamic_ncols=True)


def tune(
    spec: TuneSpec | str | Path,
    out: str | Path | None = None,
    *,
    trials: int | None = None,
    seed: int | None = None,
    store: str | Path | None = None,
    force: bool = False,
    quiet: bool = False,
    progress: Progress | None = None,
) -> TuneResult:
    """Tune each controller's gains, evaluate the best on held-out conditions, write them.

    Parameters
    ----------
    spec : TuneSpec, or a tune file
    out : str or Path, optional
        Output directory; default beside the tune file, named after the tune. Written
        whole or not at all; it must be absent or empty unless `force`.
    trials : int, optional
        With a tune file: overrides ``[tune] trials``.
    seed : int, optional
        With a tune file: overrides ``[tune] seed``.
    store : str or Path, optional
        The studies' chunk store; default ``OUT.store`` beside `out`. Kept, so that a
        rerun resumes.
    force : bool
        Replace an output directory that holds an earlier tune's files.
    quiet : bool
        No progress bar (it shows only when stderr is a terminal anyway).
    progress : callable, optional
        Called as ``progress(done, total)`` in candidates (starting gains and held-out
        evaluations included).

    Returns
    -------
    TuneResult

    Raises
    ------
    ConfigError
        For an invalid tune file, or without optuna (``pip install "exoctl[tune]"``).
    OSError
        If the output directory cannot be written (it holds other files, ...).
    KeyboardInterrupt
        On Ctrl-C; finished chunks are in the store and a rerun resumes.
    """
    progress = _progress.checked(progress)
    if not isinstance(spec, TuneSpec):
        spec = TuneSpec.load(spec, trials=trials, seed=seed)
    elif trials is not None or seed is not None:
        given = "trials=" if trials is not None else "seed="
        raise config_error(f"{given} applies to a tune file; TuneSpec.load takes it")
    try:
        import optuna
    except ImportError:
        raise config_error('tuning needs optuna: pip install "exoctl[tune]"') from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out = Path(out) if out is not None else spec.default_out()
    # Built first: it refuses an out without a name ("", "."), which has no OUT.store.
    outputs = OutputSet(out, force=force, ours=_is_output)
    outputs.force = force or _rerun(spec, out)
    store = Path(store) if store is not None else out.with_name(out.name + ".store")
    _check_store(store, out)
    evaluate = _Evaluator(spec, store)
    result = TuneResult(spec, out, store)
    per_controller = spec.trials + 3  # the candidates, the start, two held-out scores
    total = per_controller * len(spec.controllers)
    done = 0
    bar = _bar(total, quiet)

    def advance(k: int) -> None:
        nonlocal done
        done += k
        if bar is not None:
            bar.update(k)
        if progress is not None:
            progress(done, total)

    if progress is not None:
        progress(0, total)
    # Entered first: a target that cannot be replaced, or one another command is writing,
    # fails before any run.
    with outputs:
        try:
            _optimise(spec, evaluate, result, advance)
        finally:
            if bar is not None:
                bar.close()
        result.computed, result.reused = evaluate.computed, evaluate.reused
        _write(result, outputs)
    return result


#: Files marking a directory as an exoctl command's output (a tune's, ``exoctl run``'s,
#: a study's): a store is not planted in one, whose owner would then refuse its own files.
_OUTPUT_MARKERS = ("tune.json", "manifest.json", OWNER_FILE, "study.json")
#: Largest earlier tune.json read (one is a few KB).
_MAX_SUMMARY_BYTES = 2**20


def _earlier(out: Path) -> dict[str, Any] | None:
    """The tune.json in `out`, if it holds a readable one."""
    from exoctl._core import ConfigError

    try:
        doc = json.loads(read_text(out / "tune.json", _MAX_SUMMARY_BYTES))
    except (ConfigError, OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) else None


def _rerun(spec: TuneSpec, out: Path) -> bool:
    """Whether `out` holds this very tune's outputs, which its rerun replaces (no --force).

    The rerun resumes from the store and writes the same set again. The outputs of any
    other tune (or of this file with other content, trials or seed) need ``force``.

    Raises
    ------
    OSError
        EEXIST for another tune's outputs, naming that tune.
    """
    earlier = _earlier(out)
    if earlier is None:
        return False  # none, or not a tune's: OutputSet's checks say what it holds
    if earlier.get("digest") == spec.digest:
        return True
    raise OSError(
        errno.EEXIST,
        f"it holds the outputs of another tune ({shown(earlier.get('name'))} from "
        f"{shown(earlier.get('source'))}, {shown(earlier.get('trials'))} candidates, seed "
        f"{shown(earlier.get('seed'))}) or of this file before a change; use --force to "
        "replace them (finished runs stay in the store), or choose another --out",
        str(out),
    )


def _check_store(store: Path, out: Path) -> None:
    """Refuse a store that is the output directory, in it or around it, before any run.

    The output set replaces `out` whole at the end, and refuses a directory holding
    files it does not write: a store there would be lost or would fail the whole tune.
    A store inside any other exoctl output (a tune's, a run's, a study's) is refused too.
    """
    if not str(store).strip() or store.name in ("", ".", ".."):
        raise OSError(errno.EINVAL, "a chunk store needs a name of its own", repr(str(store)))
    a, b = resolve_path(store), resolve_path(out)  # a symlink loop: a clear OSError
    if a == b or b in a.parents or a in b.parents:
        raise config_error(
            f"the chunk store {shown(str(store))} and the output directory {shown(str(out))} "
            "overlap: the output directory is replaced whole at the end; give --store a "
            "directory outside --out (default OUT.store, beside it)"
        )
    for d in (a, *a.parents):
        marker = next((m for m in _OUTPUT_MARKERS if (d / m).is_file()), None)
        if marker is not None:
            raise config_error(
                f"the chunk store {shown(str(store))} is {'' if d == a else 'in '}"
                f"{shown(str(d))}, another exoctl "
                f"command's output (it holds {marker}); give --store a directory of its own "
                "(default OUT.store, beside --out)"
            )


def _optimise(
    spec: TuneSpec, evaluate: _Evaluator, result: TuneResult, advance: Callable[[int], None]
) -> None:
    import optuna

    for controller in spec.controllers:
        (start,) = evaluate(controller, spec.train, None, "start")
        result.start[controller] = Trial(controller, -1, {}, start)
        result.trials.append(result.start[controller])
        advance(1)
        study = optuna.create_study(direction="minimize", sampler=_sampler(spec, controller))
        dists = _distributions(spec, controller)
        number, round_ = 0, 0
        while number < spec.trials:
            asked = [study.ask(dists) for _ in range(min(spec.batch, spec.trials - number))]
            candidates = [dict(t.params) for t in asked]
            scores = evaluate(controller, spec.train, candidates, f"{round_:04d}")
            for t, gains, score in zip(asked, candidates, scores, strict=True):
                study.tell(t, score.objective)
                result.trials.append(Trial(controller, number, gains, score))
                number += 1
            advance(len(asked))
            round_ += 1
        mine = [t for t in result.trials if t.controller == controller and t.number >= 0]
        best = min(mine, key=lambda t: (t.score.objective, t.number))
        result.candidate[controller] = best
        improved = _improves(best.score, start)
        result.improved[controller] = improved
        (held_start,) = evaluate(controller, spec.heldout, None, "start")
        if improved:
            result.best[controller] = best
            (held_tuned,) = evaluate(controller, spec.heldout, [best.gains], "tuned")
        else:
            # Never presented as tuned: a candidate worse than the start (every one
            # diverging, say) is not a result. The start is kept and is what is held out.
            result.best[controller] = result.start[controller]
            held_tuned = held_start
            print(f"exoctl: warning: {_no_improvement(controller)}", file=sys.stderr)
        result.heldout[controller] = {"start": held_start, "tuned": held_tuned}
        advance(2)


def _improves(candidate: Score, start: Score) -> bool:
    """Whether `candidate` beats `start` on training: a lower objective, no more failures.

    NaN compares false: a candidate without an objective does not improve.
    """
    return candidate.objective < start.objective and candidate.failed <= start.failed


def _no_improvement(controller: str) -> str:
    return (
        f"no candidate improved on the starting gains of {controller} (training objective "
        "or failed conditions): the result keeps the starting gains"
    )


# --------------------------------------------------------------------------- outputs


def _is_output(name: str) -> bool:
    return name in OUTPUT_FILES or (name.startswith("tuned_") and name.endswith(".toml"))


_TABLE_HEADS = (
    ("controller", "{}"),
    ("gains", "{}"),
    ("objective", "{:.4g}"),
    ("hip RMSE", "{:.3g}"),
    ("knee RMSE", "{:.3g}"),
    ("hip peak tau", "{:.4g}"),
    ("knee peak tau", "{:.4g}"),
    ("hip chatter", "{:.3g}"),
    ("knee chatter", "{:.3g}"),
    ("failed", "{}"),
)


def format_table(result: TuneResult) -> str:
    """The report: training objectives, the held-out table, the tuned gains."""
    spec = result.spec
    lines = [
        f"tune {spec.name!r}: {spec.trials} candidates per controller ({spec.sampler}, seed "
        f"{spec.seed}), {spec.train.count} training and {spec.heldout.count} held-out "
        "conditions",
        f"objective (rad): {spec.objective.describe()}",
        "",
        "training objective: starting gains -> best candidate",
    ]
    for c in spec.controllers:
        s, b = result.start[c], result.candidate[c]
        lines.append(
            f"  {c.upper():<9} {s.score.objective:.4g} -> {b.score.objective:.4g} "
            f"(candidate {b.number}; failed conditions {s.score.failed} -> {b.score.failed})"
        )
    lines += [f"warning: {_no_improvement(c)}" for c in spec.controllers if not result.improved[c]]
    lines += [
        "",
        f"held-out conditions ({spec.heldout.count}): means over finished runs, "
        "peak tau the largest; tau in N·m, chattering in N·m per step",
    ]
    cells = []
    for row in result.table():
        values = [
            row["controller"].upper() if row["gains"] == "start" else "",
            row["gains"],
            row["objective"],
            row["hip_rmse"],
            row["knee_rmse"],
            row["hip_peak_tau"],
            row["knee_peak_tau"],
            row["hip_chattering"],
            row["knee_chattering"],
            f"{row['failed']}/{row['conditions']}",
        ]
        cells.append([fmt.format(v) for (_, fmt), v in zip(_TABLE_HEADS, values, strict=True)])
    heads = [h for h, _ in _TABLE_HEADS]
    widths = [max(len(r[i]) for r in [heads, *cells]) for i in range(len(heads))]
    for r in [heads, *cells]:
        lines.append(
            "  ".join(
                x.rjust(w) if i > 1 else x.ljust(w)
                for i, (x, w) in enumerate(zip(r, widths, strict=True))
            ).rstrip()
        )
    lines += ["", "tuned gains:"]
    for c in spec.controllers:
        gains = ", ".join(f"{k} = {v:.6g}" for k, v in result.best[c].gains.items())
        if not result.improved[c]:
            gains = "the starting gains (kept: no candidate improved on them)"
        lines.append(f"  {c.upper():<9} {gains}")
    return "\n".join(lines)


def _csv(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(columns), lineterminator="\n", restval="")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return buf.getvalue()


def _write(result: TuneResult, outputs: OutputSet) -> None:
    spec = result.spec
    score_cols = list(Score.__dataclass_fields__)
    gain_cols: list[str] = []
    for c in spec.controllers:
        gain_cols += [g.name for g in spec.spaces[c] if g.name not in gain_cols]
    trials = [
        {"controller": t.controller, "trial": t.number, **t.gains, **asdict(t.score)}
        for t in result.trials
    ]
    files = {
        "report.txt": format_table(result) + "\n",
        "heldout.csv": _csv(result.table(), ["controller", "gains", *score_cols]),
        "trials.csv": _csv(trials, ["controller", "trial", *gain_cols, *score_cols]),
    }
    summary = {
        "exoctl_version": __version__,
        "source": spec.source,
        "name": spec.name,
        "seed": spec.seed,
        "sampler": spec.sampler,
        "trials": spec.trials,
        "batch": spec.batch,
        "digest": spec.digest,
        "objective": {**asdict(spec.objective), "formula": spec.objective.describe()},
        "conditions": {"train": spec.train.count, "heldout": spec.heldout.count},
        "controllers": {
            c: {
                "space": [asdict(g) for g in spec.spaces[c]],
                "best": result.best[c].gains,
                "best_trial": result.best[c].number,
                # false: no candidate improved; best is {} (the starting gains, trial -1)
                "improved": result.improved[c],
                "best_candidate": {
                    "trial": result.candidate[c].number,
                    "gains": result.candidate[c].gains,
                    "train": asdict(result.candidate[c].score),
                },
                "train": {
                    "start": asdict(result.start[c].score),
                    "tuned": asdict(result.best[c].score),
                },
                "heldout": {k: asdict(s) for k, s in result.heldout[c].items()},
            }
            for c in spec.controllers
        },
        "store": str(result.store),
    }
    files["tune.json"] = json.dumps(_finite(summary), indent=2, allow_nan=False) + "\n"
    for c in spec.controllers:
        sc = spec.scenario(c, result.best[c].gains)
        head = (
            f"# exoctl scenario: {c} with the gains tuned by {spec.source} (tune "
            f"{spec.name!r}, seed {spec.seed}, {spec.trials} candidates)\n"
        )
        if not result.improved[c]:
            head = (
                f"# exoctl scenario: {c} with its STARTING gains, NOT tuned: no candidate of "
                f"{spec.source} (tune {spec.name!r}, seed {spec.seed}, {spec.trials} "
                "candidates) improved on them\n"
            )
        files[_TUNED.format(c)] = head + sc.to_toml()
    for name, text in files.items():
        atomic_write(outputs.path / name, text)
    outputs.commit()


def _finite(doc: Any) -> Any:
    """`doc` with NaN (no finished condition) as null: tune.json is strict JSON."""
    if isinstance(doc, dict):
        return {k: _finite(v) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_finite(v) for v in doc]
    if isinstance(doc, float) and not math.isfinite(doc):
        return None
    return doc
