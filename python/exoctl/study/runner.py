"""Run a study: plan chunks, skip finished ones, execute on a backend, assemble the table.

Output directory layout::

    OUT/chunks/<sha256>.json   finished chunks (one JSON each, written atomically)
    OUT/results.parquet        the table, units and descriptions in the schema metadata
    OUT/results.csv            the same table
    OUT/study.json             the study's shape (factors, kinds, bounds) for reports
    OUT/traces/run_NNNNNN.npz  traces of the runs chosen by keep_traces
    OUT/.exoctl-study.json     the study the directory belongs to (written first)

``study.json`` is written last, after the table and the traces: while it is missing the
study is visibly unfinished (:meth:`StudyResult.load` says so), so a kill during the table
or the trace phase cannot leave a table beside traces of another table. ``traces/`` is
built whole in ``.traces.tmp/`` and swapped in, so it holds exactly the current runs.

Every run is keyed by :func:`~exoctl.study.spec.scenario_hash` of its scenario; a chunk
file is named by the SHA-256 of its runs' keys (and the format, row schema and exoctl
version) and lists them. A rerun reads the keys of every valid chunk file, so it computes
only runs no chunk holds: an interrupted study resumes, and a changed study recomputes
only its new runs. Identical scenarios (e.g. replicates of a study without draws) run
once. Floats go through JSON as ``repr`` (exact), so the assembled table does not depend
on which process, backend or chunk computed a run. A chunk file that is not a regular file
or whose rows do not match the format is recomputed (never copied into the table), and
the directory is refused to any other study and to files a study does not write.
"""

from __future__ import annotations

import contextlib
import errno
import fnmatch
import hashlib
import json
import math
import os
import re
import shutil
import stat
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exoctl import __version__, _progress
from exoctl._io import OutputSet, atomic_save, atomic_write, file_path, listed, read_text
from exoctl._validate import config_error, shown
from exoctl.study.engine import (
    METRICS,
    OUTCOMES,
    RUN_COLUMNS,
    SCHEMA,
    Column,
    Prepared,
    execute,
    finish,
    prepare,
)
from exoctl.study.spec import MAX_CHUNK_SIZE, Study, scenario_hash

__all__ = [
    "BACKENDS",
    "CHUNK_FORMAT",
    "MAX_CHUNK_BYTES",
    "OUTPUT_FILES",
    "OWNER_FILE",
    "StudyResult",
    "run_study",
]

#: Execution backends.
BACKENDS = ("local", "ray")
#: Version of the chunk file layout; a chunk of another format is ignored (recomputed).
CHUNK_FORMAT = 1
#: Largest chunk file read, bytes: :data:`~exoctl.study.spec.MAX_CHUNK_SIZE` runs of 4 KiB
#: (a row is about 700 bytes; a failed run's message adds at most a few hundred more).
#: A larger file is not a chunk this program wrote: it is skipped and its runs recomputed.
MAX_CHUNK_BYTES = MAX_CHUNK_SIZE * 4096
#: What a study's output directory may hold (``fnmatch`` patterns): the chunks, the
#: table, the traces, :func:`exoctl.study.report`'s files, the owner file and the
#: temporary files of an atomic write a kill left behind. A directory holding anything
#: else is not a study's, and a study does not write into it.
_REPORT_FILES = (
    "summary.csv",
    "report.txt",
    "sweep_*.png",
    "heatmap_*.png",
    "box_*.png",
    "sobol_*.png",
    "sobol_*.csv",
)
#: The owner file: the name of the study whose directory this is, written first.
OWNER_FILE = ".exoctl-study.json"
OUTPUT_FILES = (
    "chunks",
    "traces",
    "results.parquet",
    "results.csv",
    "study.json",
    *_REPORT_FILES,
    OWNER_FILE,
    ".*.tmp",
)
#: The traces being written (a set, swapped in as ``traces``; left by a kill, rebuilt).
_TRACES_TMP = ".traces.tmp"
_DIRECTORIES = ("chunks", "traces", _TRACES_TMP)
#: Largest owner or study.json file read (either is a few hundred bytes).
_MAX_INFO_BYTES = 2**20
_HASH = re.compile(r"[0-9a-f]{64}")

Progress = _progress.Progress


@dataclass(frozen=True)
class _Task:
    key: str
    hashes: tuple[str, ...]
    docs: tuple[dict[str, Any], ...]


def _schema_names() -> list[str]:
    return [c.name for c in RUN_COLUMNS]


def _chunk_key(hashes: Sequence[str]) -> str:
    h = hashlib.sha256(f"exoctl-study-chunk {CHUNK_FORMAT} {__version__}\n".encode())
    h.update(",".join(_schema_names()).encode())
    for x in hashes:
        h.update(b"\n" + x.encode())
    return h.hexdigest()


def _read_chunk(path: Path, warn: bool = False) -> dict[str, Any] | None:
    """A chunk file's content, or None if it is not a valid chunk of this format/version.

    Read as :func:`exoctl._io.read_text` reads input files: a regular file only (a FIFO
    or a device such as ``/dev/zero`` behind a symlink would hang or exhaust memory), at
    most :data:`MAX_CHUNK_BYTES`. A chunk of this format and version whose rows do not
    match it (:func:`_damage`) is damaged: None, so its runs are recomputed, and with
    `warn` a line on stderr names it. A chunk of another version is not damaged; it is
    left for that version, silently.
    """
    from exoctl._core import ConfigError

    def damaged(why: str) -> None:
        if warn:
            print(f"exoctl: {path}: {why}; its runs are recomputed", file=sys.stderr)

    try:
        text = read_text(path, MAX_CHUNK_BYTES)
    except ConfigError as exc:  # names the file; the message after it says what it is
        damaged(str(exc).removeprefix(f"{path}: "))
        return None
    except OSError as exc:
        damaged(f"cannot read it ({exc.strerror or exc})")
        return None
    try:
        data = json.loads(text)
    except ValueError:
        damaged("not a chunk (not JSON)")
        return None
    if not (
        isinstance(data, dict)
        and data.get("format") == CHUNK_FORMAT
        and data.get("exoctl_version") == __version__
        and data.get("columns") == _schema_names()
    ):
        return None  # another version's or format's chunk: not ours to judge
    why = _damage(data, path)
    if why is not None:
        damaged(why)
        return None
    return data


def _damage(data: Mapping[str, Any], path: Path) -> str | None:
    """What makes a chunk of this format not one this program wrote, or None.

    The rows must be as :func:`_write_chunk` writes them: one list per run of one value
    per column, metrics numbers that are NaN or >= 0 (every metric is an RMS, a peak, a
    mean of magnitudes, an energy or a fraction), ``outcome`` one of
    :data:`~exoctl.study.engine.OUTCOMES`, ``stop_step`` an integer >= -1, ``error`` a
    string; the hashes SHA-256 hex digests whose key names the file.
    """
    hashes, rows = data.get("hashes"), data.get("rows")
    if not isinstance(hashes, list) or not isinstance(rows, list) or len(hashes) != len(rows):
        return "not a chunk (hashes and rows are not lists of one length)"
    if not all(isinstance(h, str) and _HASH.fullmatch(h) for h in hashes):
        return "not a chunk (a hash is not 64 hex digits)"
    if path.stem != _chunk_key(hashes):
        return "not a chunk (its name is not the key of its runs)"
    wall = data.get("wall_time")
    if isinstance(wall, bool) or not isinstance(wall, int | float) or not wall >= 0:
        return f"damaged (wall_time {shown(wall)})"
    width = len(RUN_COLUMNS)
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != width:
            return f"damaged (row {i} does not hold {width} values)"
        for c, x in zip(RUN_COLUMNS, row, strict=True):
            if c.dtype == "float64":
                ok = not isinstance(x, bool) and isinstance(x, int | float)
                ok = ok and (math.isnan(x) or x >= 0)
            elif c.dtype == "int64":
                ok = not isinstance(x, bool) and isinstance(x, int) and -1 <= x < 2**63
            else:
                ok = isinstance(x, str) and (c.name != "outcome" or x in OUTCOMES)
            if not ok:
                return f"damaged (row {i}: {c.name} = {shown(x)})"
    return None


def _chunk_files(chunks: Path) -> list[Path]:
    return sorted(chunks.glob("*.json"))


# --------------------------------------------------------------------------- backends


def _local(tasks: Iterable[_Task], address: str | None) -> Iterator[tuple[_Task, dict[str, Any]]]:
    if address is not None:
        raise config_error("--address is for the ray backend")
    todo = iter(tasks)

    def ready() -> tuple[_Task, Prepared] | None:
        task = next(todo, None)
        return None if task is None else (task, prepare(task.docs))

    # A pipeline of two: while the core runs a chunk on this thread (GIL released, Ctrl-C
    # answered here), a thread builds the next chunk's scenarios and jobs, the Python
    # half of a chunk, which would otherwise leave the cores idle.
    pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="exoctl-study-prepare")
    try:
        pending = pool.submit(ready)
        while (item := pending.result()) is not None:
            pending = pool.submit(ready)
            task, prepared = item
            yield task, finish(prepared)
    finally:
        pool.shutdown(wait=False, cancel_futures=True)


#: Ray replaces a loopback address by the machine's outward IP unless its "no cluster"
#: switch is set (read when ray is imported); a Ray on 127.0.0.1 needs it.
_RAY_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"


def _is_loopback(address: str | None) -> bool:
    return address is None or address.rsplit(":", 1)[0] in ("127.0.0.1", "localhost")


def _ray(tasks: Iterable[_Task], address: str | None) -> Iterator[tuple[_Task, dict[str, Any]]]:
    if _is_loopback(address) and "ray" not in sys.modules:
        os.environ.setdefault(_RAY_LOOPBACK_ENV, "0")
    try:
        import ray
    except ImportError:
        raise config_error('the ray backend needs Ray: pip install "exoctl[ray]"') from None
    started = not ray.is_initialized()
    if started:
        if address is not None:
            ray.init(address=address, log_to_driver=False)
        else:
            # "local": a new Ray of our own, not one found on this machine (e.g. `ray start`).
            ray.init(
                address="local",
                include_dashboard=False,
                _node_ip_address="127.0.0.1",
                log_to_driver=False,
            )
    # One task per CPU Ray schedules, so the core's batch in it gets one thread.
    remote = ray.remote(num_cpus=1, runtime_env={"env_vars": {"RAYON_NUM_THREADS": "1"}})(execute)
    inflight: dict[Any, _Task] = {}
    try:
        todo = iter(tasks)
        limit = max(2, 2 * int(ray.cluster_resources().get("CPU", 1)))
        while True:
            while len(inflight) < limit and (task := next(todo, None)) is not None:
                inflight[remote.remote(task.docs)] = task
            if not inflight:
                break
            ready, _ = ray.wait(list(inflight), num_returns=1)
            for ref in ready:
                yield inflight.pop(ref), ray.get(ref)
    finally:
        for ref in inflight:  # interrupted: the finished chunks are already written
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


_BACKENDS = {"local": _local, "ray": _ray}


# --------------------------------------------------------------------------- result


class StudyResult:
    """The table of a finished study and where it is stored.

    Attributes
    ----------
    out : Path
        The output directory.
    table : pyarrow.Table
        One row per run (:data:`exoctl.study.engine.SCHEMA`, factor columns after ``run``).
    info : dict
        The study's shape (``study.json``).
    computed, reused : int
        Runs computed by this call and runs taken from finished chunks.
    nodes : dict
        Chunks computed by this call per node id (``local:HOST:PID`` or a Ray node id).
    """

    def __init__(
        self,
        out: Path,
        table: Any,
        info: Mapping[str, Any],
        computed: int = 0,
        reused: int = 0,
        nodes: Mapping[str, int] | None = None,
    ) -> None:
        self.out = out
        self.table = table
        self.info = dict(info)
        self.computed = computed
        self.reused = reused
        self.nodes = dict(nodes or {})

    @classmethod
    def load(cls, out: str | Path) -> StudyResult:
        """Read a study's output directory (``results.parquet`` and ``study.json``).

        Raises
        ------
        ConfigError
            If either file is missing (the study has not finished), is not a regular
            file, or is not what ``exoctl study run`` writes; the message names the file
            and says to rerun the study, which rewrites both from its chunks.
        """
        import pyarrow as pa
        import pyarrow.parquet as pq

        from exoctl._core import ConfigError

        out = Path(out)
        if out.is_file():
            raise config_error(_not_a_directory(out))
        rerun = f"rerun `exoctl study run STUDY.toml --out {out}` to write it again"
        info_path, table_path = out / "study.json", out / "results.parquet"
        for path in (info_path, table_path):
            if not os.path.lexists(path):
                raise config_error(
                    f"{path}: missing: the study has not finished (interrupted?) or {out} is "
                    f"not a study's output directory; {rerun} (finished chunks are kept)"
                )
        try:
            info = json.loads(read_text(info_path, _MAX_INFO_BYTES))
        except ConfigError as exc:
            raise config_error(f"{exc}; {rerun}") from None
        except ValueError as exc:
            raise config_error(f"{info_path}: not JSON ({exc}); {rerun}") from None
        why = _bad_info(info)
        if why is not None:
            raise config_error(f"{info_path}: not a study's study.json ({why}); {rerun}")
        # A regular file only, as exoctl._io.read_bytes checks (a FIFO would hang the
        # parquet reader). Not read through it: the table may be gigabytes, and
        # read_bytes allocates its whole bound up front.
        if not stat.S_ISREG(os.stat(table_path).st_mode):
            raise config_error(f"{table_path}: not a regular file; {rerun}")
        try:
            table = pq.read_table(table_path)
        except (pa.ArrowException, OSError) as exc:
            first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise config_error(
                f"{table_path}: not a results table ({shown(first)}); {rerun}"
            ) from None
        wanted = [c.name for c in SCHEMA] + [p for f in info["factors"] for p in f["fields"]]
        missing = [c for c in wanted if c not in table.column_names]
        if missing:
            raise config_error(
                f"{table_path}: not this study's results table (no column "
                f"{shown(missing[0])}); {rerun}"
            )
        return cls(out, table, info)

    def __len__(self) -> int:
        return int(self.table.num_rows)

    def to_pandas(self) -> Any:
        """The table as a pandas DataFrame."""
        return self.table.to_pandas()

    def to_polars(self) -> Any:
        """The table as a polars DataFrame (needs polars)."""
        import polars as pl

        return pl.from_arrow(self.table)

    def summary(
        self,
        by: str | Sequence[str] | None = None,
        metrics: str | Sequence[str] = ("knee_rmse",),
    ) -> Any:
        """Grouped summary: median, IQR and worst (largest) of each metric, failure rate.

        Quantiles are over the ``ok`` runs; ``failure_rate`` is the fraction of runs of
        the group whose outcome is not ``ok``.

        Parameters
        ----------
        by : str or sequence of str, optional
            Group columns; default ``controller`` if it is a factor, else no grouping.
        metrics : str or sequence of str
            Metric columns (one name: that metric).

        Returns
        -------
        pandas.DataFrame
            One row per group; columns ``runs``, ``failure_rate`` and
            ``METRIC_median``, ``METRIC_iqr``, ``METRIC_worst`` per metric.
        """
        import pandas as pd

        df = self.to_pandas()
        # One name is one metric, as for `by` (a str is a sequence of its characters).
        metrics = [metrics] if isinstance(metrics, str) else list(metrics)
        unknown = [m for m in metrics if m not in METRICS]
        if unknown:
            raise config_error(
                f"unknown metric {shown(unknown[0])} (metrics: {', '.join(METRICS)})"
            )
        if by is None:
            by = ["controller"] if "controller" in df.columns else []
        by = [by] if isinstance(by, str) else list(by)
        missing = [b for b in by if b not in df.columns]
        if missing:
            raise config_error(f"no column {missing[0]!r} to group by")
        groups = df.groupby(by, sort=True) if by else [((), df)]
        out = []
        for key, g in groups:
            key = key if isinstance(key, tuple) else (key,)
            ok = g[g["outcome"] == "ok"]
            row: dict[str, Any] = dict(zip(by, key, strict=True))
            row["runs"] = len(g)
            row["failure_rate"] = float((g["outcome"] != "ok").mean())
            for m in metrics:
                x = ok[m].to_numpy(dtype=float)
                q25, q50, q75 = np.quantile(x, [0.25, 0.5, 0.75]) if len(x) else (math.nan,) * 3
                row[f"{m}_median"] = q50
                row[f"{m}_iqr"] = q75 - q25
                row[f"{m}_worst"] = float(np.max(x)) if len(x) else math.nan
            out.append(row)
        return pd.DataFrame(out)


def _not_a_directory(path: Path) -> str:
    """Why `path`, a file, is not a study's output directory, and which one to give."""
    from exoctl._core import ConfigError

    try:
        study = Study.load(path)
    except (ConfigError, OSError, ValueError):
        return f"{path}: a file, not a study's output directory (give that directory)"
    out = study.default_out()
    return (
        f"{path}: a study file, not its output directory; `exoctl study run {path}` "
        f"writes {out} (without --out): report on that, or on the --out you gave"
    )


# --------------------------------------------------------------------------- run


def _info(study: Study) -> dict[str, Any]:
    return {
        "name": study.name,
        "kind": study.kind,
        "seed": study.seed,
        "samples": study.samples,
        "runs": study.n_runs,
        "factors": [
            {
                "fields": list(f.fields),
                "kind": f.kind,
                "levels": len(f.levels),
                "args": list(f.args),
            }
            for f in study.factors
        ],
        "exoctl_version": __version__,
    }


def _bar(total: int, initial: int, quiet: bool) -> Any:
    return _progress.bar(total, unit="run", quiet=quiet, initial=initial)


def run_study(
    study: Study | str | Path,
    out: str | Path | None = None,
    *,
    backend: str = "local",
    address: str | None = None,
    quiet: bool = False,
    progress: Progress | None = None,
    samples: int | None = None,
) -> StudyResult:
    """Run a study (or finish it), write its table and return it.

    Parameters
    ----------
    study : Study, or a study file
    out : str or Path, optional
        Output directory; default beside the study file, named after the study.
    backend : {"local", "ray"}
        ``"local"``: chunks one after another in this process, each on every core
        (:func:`exoctl.simulate_batch`). ``"ray"``: chunks as Ray tasks (one CPU each).
    address : str, optional
        Ray only: join this cluster (e.g. ``"127.0.0.1:6379"``); without it a local Ray is
        started (bound to 127.0.0.1, no dashboard) and shut down at the end.
    quiet : bool
        No progress bar (it shows only when stderr is a terminal anyway).
    progress : callable, optional
        Called as ``progress(done, total)`` (runs) at the start and after each chunk.
    samples : int, optional
        With a study file: overrides its ``[study] samples``.

    Returns
    -------
    StudyResult

    Raises
    ------
    ConfigError
        For an invalid study or backend.
    KeyboardInterrupt
        On Ctrl-C; every chunk finished so far is on disk and a rerun resumes.
    """
    progress = _progress.checked(progress)
    if not isinstance(study, Study):
        study = Study.load(file_path(study, "run_study's study"), samples=samples)
    elif samples is not None:
        raise config_error("samples= applies to a study file; Study.load takes it")
    if backend not in _BACKENDS:
        raise config_error(f"unknown backend {backend!r} (backends: {', '.join(BACKENDS)})")
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise config_error('studies need pyarrow: pip install "exoctl[study]"') from None
    out = file_path(out, "run_study's out") if out is not None else study.default_out()
    # Held to the end: a second command writing the same directory fails at once.
    with _Claim(out, str(study.name)):
        return _run(study, out, backend, address, quiet, progress)


def _run(
    study: Study,
    out: Path,
    backend: str,
    address: str | None,
    quiet: bool,
    progress: Progress | None,
) -> StudyResult:
    chunks = out / "chunks"
    chunks.mkdir(exist_ok=True)

    # Plan: every run's factor values and key; the docs are rebuilt only for runs to do.
    n = study.n_runs
    values = [study.run_values(j) for j in range(n)]
    hashes = [scenario_hash(study.run_doc(v)) for v in values]
    positions: dict[str, list[int]] = {}
    for j, h in enumerate(hashes):
        positions.setdefault(h, []).append(j)
    done: set[str] = set()
    for path in _chunk_files(chunks):
        data = _read_chunk(path, warn=True)  # the one warning per damaged chunk
        if data is not None:
            done.update(h for h in data["hashes"] if h in positions)
    todo = [h for h in positions if h not in done]

    def tasks() -> Iterator[_Task]:
        # Made as the backend asks for them: a chunk's scenario documents (a few KB per
        # run) exist only while it is queued or running, not for the whole study at once.
        for i in range(0, len(todo), study.chunk_size):
            group = tuple(todo[i : i + study.chunk_size])
            docs = tuple(study.run_doc(values[positions[h][0]]) for h in group)
            yield _Task(_chunk_key(group), group, docs)

    reused = sum(len(positions[h]) for h in done)
    total_done = reused
    bar = _bar(n, reused, quiet)
    if progress is not None:
        progress(total_done, n)
    nodes: dict[str, int] = {}
    try:
        for task, result in _BACKENDS[backend](tasks(), address):
            _write_chunk(chunks / f"{task.key}.json", task, result)
            nodes[result["node"]] = nodes.get(result["node"], 0) + 1
            k = sum(len(positions[h]) for h in task.hashes)
            total_done += k
            if bar is not None:
                bar.update(k)
            if progress is not None:
                progress(total_done, n)
    finally:
        if bar is not None:
            bar.close()

    info = _info(study)
    table = _assemble(study, values, hashes, positions, chunks)
    table = table.replace_schema_metadata({"exoctl.study": json.dumps(info)})
    _drop_stale_report(out, info)
    # Unfinished until study.json is back: the table and the traces below are one set.
    with contextlib.suppress(FileNotFoundError):
        (out / "study.json").unlink()
    _write_table(out, table)
    _keep_traces(study, table, values, out)
    atomic_write(out / "study.json", json.dumps(info, indent=2) + "\n")
    return StudyResult(out, table, info, computed=n - reused, reused=reused, nodes=nodes)


def _bad_info(info: Any) -> str | None:
    """What a ``study.json`` lacks of what :func:`_info` writes and reports read, or None."""
    if not isinstance(info, dict):
        return "not a table"
    for key, kind in (("name", str), ("kind", str), ("seed", int), ("factors", list)):
        if not isinstance(info.get(key), kind):
            return f"no {key!r} of type {kind.__name__}"
    for f in info["factors"]:
        if not (
            isinstance(f, dict)
            and isinstance(f.get("fields"), list)
            and all(isinstance(p, str) for p in f["fields"])
            and isinstance(f.get("kind"), str)
            and isinstance(f.get("args"), list)
        ):
            return f"a factor is not a table of fields, kind and args: {shown(f)}"
    return None


def _is_output(name: str) -> bool:
    return any(fnmatch.fnmatchcase(name, pattern) for pattern in OUTPUT_FILES)


class _Claim:
    """Claim `out` for the study named `name`: lock it, check it is the study's, mark it.

    The lock is :class:`exoctl._io.OutputSet`'s (``.NAME.lock`` beside the directory,
    ``flock``), so ``exoctl run`` and a study refuse each other's directory the same way,
    and the same names are refused (``""``, ``"."``, ``"/"``: no name of its own). A
    study's directory is not staged and swapped as an output set is: it is resumed in
    place. So instead of ``--force``, the directory must be absent, empty or this
    study's: its owner file (written here, before any run) names the study, or, for a
    directory of an earlier version without one, its ``study.json`` does.

    Raises
    ------
    OSError
        EINVAL for a directory without a name; EEXIST if it holds files a study does
        not write or another study's results; ENOTDIR if it is a file; EBUSY if another
        command holds the lock. Each message says what to do.
    """

    def __init__(self, out: Path, name: str) -> None:
        self.out = out
        self.name = name
        self.lock = OutputSet(out, force=False, ours=_is_output)  # refuses a nameless out

    def __enter__(self) -> None:
        out = self.out
        out.parent.mkdir(parents=True, exist_ok=True)
        # OutputSet's lock alone: its staging and swap do not fit a resumable directory.
        self.lock.hold_lock()
        try:
            if out.exists() and not out.is_dir():
                raise OSError(errno.ENOTDIR, "it exists and is not a directory", str(out))
            out.mkdir(exist_ok=True)
            _check_owner(out, self.name)
            atomic_write(
                out / OWNER_FILE,
                json.dumps({"study": self.name, "exoctl_version": __version__}) + "\n",
            )
        except BaseException:
            self.lock.release_lock()
            raise

    def __exit__(self, *exc: object) -> None:
        self.lock.release_lock()


def _check_owner(out: Path, name: str) -> None:
    """Refuse `out` unless every entry is a study's and the study it names is `name`."""
    names = sorted(os.listdir(out))
    foreign = [
        n
        for n in names
        if not _is_output(n) or (out / n).is_dir() != (n in _DIRECTORIES) or (out / n).is_symlink()
    ]
    if foreign:
        raise OSError(
            errno.EEXIST,
            f"it holds files a study does not write ({listed(foreign)}); not writing a study into "
            "it: choose another --out (a new or empty directory)",
            str(out),
        )
    owner = _owner(out)
    if owner is not None and owner != name:
        raise OSError(
            errno.EEXIST,
            f"it holds the results of study {shown(owner)}, not of {shown(name)}; choose "
            "another --out, or delete the directory to start afresh",
            str(out),
        )


def _owner(out: Path) -> str | None:
    """The study name `out` belongs to (owner file, else study.json), None if neither."""
    from exoctl._core import ConfigError

    for file, key in ((OWNER_FILE, "study"), ("study.json", "name")):
        path = out / file
        if not path.exists():
            continue
        try:
            doc = json.loads(read_text(path, _MAX_INFO_BYTES))
        except (ConfigError, OSError, ValueError):
            doc = None
        if not isinstance(doc, dict) or not isinstance(doc.get(key), str):
            raise OSError(
                errno.EEXIST,
                f"its {file} does not name the study the directory belongs to (damaged?); "
                "choose another --out, or delete the directory to start afresh",
                str(out),
            )
        return str(doc[key])
    return None


def _drop_stale_report(out: Path, info: Mapping[str, Any]) -> None:
    """Remove a report of another shape of this study: it would sit beside a new table."""
    from exoctl._core import ConfigError

    try:
        old = json.loads(read_text(out / "study.json", _MAX_INFO_BYTES))
    except (ConfigError, OSError, ValueError):  # none yet, or unreadable: not this shape
        old = None
    if old == json.loads(json.dumps(info)):
        return
    for name in os.listdir(out):
        if any(fnmatch.fnmatchcase(name, p) for p in _REPORT_FILES):
            (out / name).unlink()


def _write_chunk(path: Path, task: _Task, result: Mapping[str, Any]) -> None:
    names = _schema_names()
    data = {
        "format": CHUNK_FORMAT,
        "exoctl_version": __version__,
        "columns": names,
        "node": result["node"],
        "wall_time": result["wall_time"],
        "hashes": list(task.hashes),
        "rows": [[row[c] for c in names] for row in result["rows"]],
    }
    # json writes floats as repr (exact) and NaN as NaN, which it reads back.
    atomic_write(path, json.dumps(data, separators=(",", ":")))


def _factor_column(name: str, data: list[Any]) -> tuple[Any, Column]:
    import pyarrow as pa

    if all(isinstance(x, str) for x in data):
        return pa.array(data, pa.string()), Column(name, "", f"factor: field {name}", "string")
    if any(isinstance(x, str) for x in data):
        # Numbers beside other spellings of numbers (params.beta = ["3/5", 0.7]): one
        # string column, each value as the study file would write it.
        text = [x if isinstance(x, str) else repr(x) for x in data]
        return pa.array(text, pa.string()), Column(name, "", f"factor: field {name}", "string")
    if all(isinstance(x, int) and not isinstance(x, bool) for x in data):
        return pa.array(data, pa.int64()), Column(name, "", f"factor: field {name}", "int64")
    return (
        pa.array([float(x) for x in data], pa.float64()),
        Column(name, "", f"factor: field {name}", "float64"),
    )


def _assemble(
    study: Study,
    values: Sequence[Mapping[str, Any]],
    hashes: Sequence[str],
    positions: Mapping[str, list[int]],
    chunks: Path,
) -> Any:
    import pyarrow as pa

    n = len(values)
    names = _schema_names()
    cols: dict[str, Any] = {}
    for c in RUN_COLUMNS:
        if c.dtype == "float64":
            cols[c.name] = np.full(n, np.nan)
        elif c.dtype == "int64":
            cols[c.name] = np.full(n, -1, dtype=np.int64)
        else:
            cols[c.name] = np.full(n, "", dtype=object)
    wall = np.full(n, np.nan)
    filled = np.zeros(n, dtype=bool)
    for path in _chunk_files(chunks):
        data = _read_chunk(path)
        if data is None:
            continue
        per_run = data["wall_time"] / max(len(data["rows"]), 1)
        for h, row in zip(data["hashes"], data["rows"], strict=True):
            for j in positions.get(h, ()):
                if filled[j]:
                    continue
                filled[j] = True
                wall[j] = per_run
                for name, x in zip(names, row, strict=True):
                    cols[name][j] = x
    if not filled.all():
        missing = int(np.flatnonzero(~filled)[0])
        raise RuntimeError(f"run {missing} has no row in {chunks} (removed during the study?)")

    arrays, columns = [], []

    def add(array: Any, column: Column) -> None:
        arrays.append(array)
        columns.append(column)

    schema = {c.name: c for c in SCHEMA}
    add(pa.array(np.arange(n, dtype=np.int64)), schema["run"])
    for name in study.columns[:-1]:
        add(*_factor_column(name, [study.column_value(name, v[name]) for v in values]))
    add(pa.array([v["replicate"] for v in values], pa.int64()), schema["replicate"])
    add(pa.array([study.sample_index(j) for j in range(n)], pa.int64()), schema["sample"])
    add(pa.array(np.full(n, study.seed, dtype=np.int64)), schema["seed"])
    types = {"float64": pa.float64(), "int64": pa.int64(), "string": pa.string()}
    for c in RUN_COLUMNS:
        data = cols[c.name]
        add(pa.array(data.tolist() if c.dtype == "string" else data, types[c.dtype]), c)
    add(pa.array(list(hashes), pa.string()), schema["scenario_hash"])
    add(pa.array([__version__] * n, pa.string()), schema["exoctl_version"])
    add(pa.array(wall), schema["wall_time"])
    fields = [
        pa.field(c.name, a.type, metadata={"unit": c.unit, "description": c.description})
        for a, c in zip(arrays, columns, strict=True)
    ]
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields))


def _write_table(out: Path, table: Any) -> None:
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    atomic_save(out / "results.parquet", lambda f: pq.write_table(table, f))
    atomic_save(out / "results.csv", lambda f: pacsv.write_csv(table, f))


def _keep_traces(study: Study, table: Any, values: Sequence[Mapping[str, Any]], out: Path) -> None:
    """Rerun the chosen runs with traces (bit-identical to the study's runs) and save them.

    ``traces/`` becomes exactly these runs' traces: written into ``.traces.tmp/`` and
    swapped in (an earlier table's traces are removed, and none are left for
    ``keep_traces = 0``).
    """
    from exoctl.scenario import Scenario
    from exoctl.simulation import SERIES, simulate

    outcome = table.column("outcome").to_pylist()
    ok = [j for j, o in enumerate(outcome) if o == "ok"]
    if study.keep_traces_by != "first":
        order, metric = study.keep_traces_by.split(":", 1)
        x = np.asarray(table.column(metric).to_numpy(zero_copy_only=False))
        ok.sort(key=lambda j: (x[j] if order == "best" else -x[j], j))
    traces, tmp = out / "traces", out / _TRACES_TMP
    shutil.rmtree(tmp, ignore_errors=True)  # a killed earlier attempt's
    tmp.mkdir()
    for j in ok[: study.keep_traces]:
        sc = Scenario.from_dict(study.run_doc(values[j]), source="scenario")
        res = simulate(sc)
        arrays = {"t": res.t, **{k: getattr(res, k) for k in SERIES}}

        def save(f: Any, arrays: dict[str, Any] = arrays, sc: Scenario = sc) -> None:
            np.savez(f, scenario=np.array(sc.to_toml()), **arrays)

        atomic_save(tmp / f"run_{j:06d}.npz", save)
    if traces.exists():
        shutil.rmtree(traces)
    if study.keep_traces:
        os.rename(tmp, traces)
    else:
        tmp.rmdir()
