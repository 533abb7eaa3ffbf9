"""Peak memory of a large study: runs it in a child process and prints the child's peak RSS.

The study is the benchmark Monte Carlo of ``scripts/bench_study.py`` (the paper's
scenario, true-leg mass x U(0.8, 1.2), disturbance amplitude U(0, 10)) with ``--runs``
draws, chunks of ``--chunk`` runs, on the local backend, into a temporary directory. The
child reports ``resource.getrusage(RUSAGE_SELF).ru_maxrss`` (the peak resident set of the
whole process: interpreter, imports, the plan of every run, the chunks, the table and its
Parquet/CSV writing) after the study returned, and its RSS right after importing, before
the study. ``--duration`` shortens each run (the memory of a run in metrics mode does not
depend on its length; the time does).

Run from the repository root::

    python scripts/bench_study_memory.py [--runs 100000] [--chunk 256] [--duration 3.0]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

CHILD = """
import json, resource, sys, tempfile, time
from pathlib import Path
sys.path.insert(0, {scripts!r})
import exoctl
from exoctl.study.spec import Study
from bench_study import design

def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

study = design({runs}, {chunk}, {controller!r}, {duration!r})
after_import = rss_mb()
start = time.perf_counter()
with tempfile.TemporaryDirectory() as tmp:
    res = exoctl.run_study(study, Path(tmp) / "out", quiet=True)
    assert res.computed == {runs}, res.computed
    outcomes = res.table.column("outcome").to_pylist()
print(json.dumps({{
    "runs": {runs},
    "ok": outcomes.count("ok"),
    "seconds": time.perf_counter() - start,
    "rss_after_import_mb": after_import,
    "peak_rss_mb": rss_mb(),
}}))
"""


def main(argv: list[str] | None = None) -> int:
    """Run the study in a child process and print its peak RSS; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=100_000)
    parser.add_argument("--chunk", type=int, default=256)
    parser.add_argument("--duration", type=float, default=3.0, help="s per run")
    parser.add_argument("--controller", default="afoftsmc")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    here = os.path.dirname(os.path.abspath(__file__))
    code = CHILD.format(
        scripts=here,
        runs=args.runs,
        chunk=args.chunk,
        controller=args.controller,
        duration=args.duration,
    )
    load = os.getloadavg()[0]
    start = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    doc = json.loads(out.stdout.strip().splitlines()[-1])
    doc.update(duration=args.duration, chunk=args.chunk, load_average=load)
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(
        f"{doc['runs']} runs of {args.controller} ({args.duration:g} s each, {doc['ok']} ok), "
        f"chunks of {args.chunk}: {doc['seconds']:.0f} s "
        f"({time.perf_counter() - start:.0f} s with start-up), load average {load:.1f}"
    )
    rss = doc["rss_after_import_mb"], doc["peak_rss_mb"]
    print(f"RSS after imports {rss[0]:.0f} MB; peak {rss[1]:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
