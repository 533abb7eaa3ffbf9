"""Study throughput side by side with the core's batches, on this computer.

Runs one Monte Carlo design (the paper's scenario, AFOFTSMC or CSMC, true-leg mass x
U(0.8, 1.2), disturbance amplitude U(0, 10)) several ways in one process and prints runs
per second of each:

- ``core traces``: ``_core.simulate_batch`` of the design's jobs (built beforehand) in
  batches of ``--chunk`` runs: the core's trace-keeping batch (every run's series kept
  and returned as arrays), what a study ran before metrics mode;
- ``core metrics``: ``_core.summarize_batch`` of the same jobs: the core's metrics-only
  batch (each run reduced to its row as it runs, no trace);
- ``simulate_batch``: ``exoctl.simulate_batch`` of the design's scenarios (jobs built,
  traces kept and wrapped as Results, nothing stored);
- ``study local``: ``exoctl.run_study`` with the local backend (planning, scenario
  and job building, the core's metrics batch, chunk files and the table included), fresh
  output directory;
- ``study ray (2 nodes)``: the same on a two-node Ray cluster started here on 127.0.0.1
  (``ray.cluster_utils.Cluster``, one CPU per node; cluster start-up not timed), if Ray
  is installed. Each ``run_study`` call connects to the cluster as a new Ray job, whose
  worker processes start and import exoctl: a cost per study, not per run. So both study
  paths also run a design of ``--small`` runs, and the script reports each one's fixed
  cost and its marginal throughput, ``(runs - small) / (t(runs) - t(small))``, beside the
  plain rate.

The paths alternate over ``--rounds`` rounds and the median time of each is kept. Then
``exoctl.simulate`` of the design's first scenario is timed alone (``--single`` calls
after one warm-up call, median), the reference cached as in any repeated use.

Run from the repository root::

    python scripts/bench_study.py [--runs 2048] [--chunk 256] [--controller afoftsmc]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
import timeit
from collections.abc import Callable
from pathlib import Path
from typing import Any

import exoctl
from exoctl import _core
from exoctl.scenario import Scenario
from exoctl.simulation import job_for
from exoctl.study.spec import Study, scenario_hash

# The benchmark cluster lives on 127.0.0.1; Ray keeps loopback addresses with this switch,
# read when ray is imported (see docs/studies.md, "Backends").
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")


def design(runs: int, chunk: int, controller: str, duration: float | None = None) -> Study:
    """The benchmark study: `runs` draws, chunks of `chunk` runs; the paper's scenario,
    or with `duration` the paper's scenario shortened to it."""
    base = "paper" if duration is None else Scenario.paper().replace(duration=duration).to_dict()
    return Study.from_dict(
        {
            "base": base,
            "study": {"name": "bench", "seed": 1, "samples": runs, "chunk_size": chunk},
            "factors": [
                {"field": "controller", "choice": [controller]},
                {"field": "true_leg.scale.mass", "uniform": [0.8, 1.2]},
                {"field": "disturbance.amplitude", "uniform": [0.0, 10.0]},
            ],
        }
    )


def scenarios_of(study: Study) -> list[exoctl.Scenario]:
    """The design's scenarios, in run order."""
    return [
        exoctl.Scenario.from_dict(study.run_doc(study.run_values(j))) for j in range(study.n_runs)
    ]


def chunked(batch: Callable[[list[Any]], object], items: list[Any], chunk: int) -> float:
    """Seconds for `batch` over `items`, in calls of `chunk` items."""
    start = time.perf_counter()
    for i in range(0, len(items), chunk):
        batch(items[i : i + chunk])
    return time.perf_counter() - start


def single_run_ms(scenario: exoctl.Scenario, calls: int) -> float:
    """Median wall time of ``exoctl.simulate(scenario)``, ms, after one warm-up call."""
    exoctl.simulate(scenario)
    walls = []
    for _ in range(calls):
        start = time.perf_counter()
        exoctl.simulate(scenario)
        walls.append(time.perf_counter() - start)
    return 1e3 * statistics.median(walls)


def best_of(call: Callable[[], object], number: int, repeat: int) -> float:
    """Best mean seconds per call of `repeat` rounds of `number` calls (``timeit``)."""
    return min(timeit.repeat(call, number=number, repeat=repeat)) / number


def python_layer(study: Study, scenario: exoctl.Scenario) -> dict[str, float]:
    """Per-run costs of the Python layer, in µs, best of 7 or 15 rounds: a run's scenario
    document parsed (``Scenario.from_dict``), its content hash, and one run through
    ``exoctl.simulate`` beside the core's own ``_core.simulate`` of the prebuilt job."""
    docs = [study.run_doc(study.run_values(j)) for j in range(min(64, study.n_runs))]
    job = job_for(scenario)
    exoctl.simulate(scenario)  # the reference cached, as in any repeated use
    n = len(docs)
    return {
        "Scenario.from_dict": 1e6
        * best_of(lambda: [Scenario.from_dict(d) for d in docs], 5, 7)
        / n,
        "scenario_hash": 1e6 * best_of(lambda: [scenario_hash(d) for d in docs], 5, 7) / n,
        "_core.simulate(job)": 1e6 * best_of(lambda: _core.simulate(job), 10, 15),
        "exoctl.simulate(scenario)": 1e6 * best_of(lambda: exoctl.simulate(scenario), 10, 15),
    }


def timed_study(study: Study, **kwargs: object) -> float:
    """Seconds for run_study in a fresh output directory."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        result = exoctl.run_study(study, Path(tmp) / "out", quiet=True, **kwargs)  # type: ignore[arg-type]
        elapsed = time.perf_counter() - start
        assert result.computed == study.n_runs
    return elapsed


def main(argv: list[str] | None = None) -> int:
    """Print runs/s of the three paths (or JSON): the median of interleaved rounds."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=2048)
    parser.add_argument("--chunk", type=int, default=256)
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds (median kept)")
    parser.add_argument("--controller", default="afoftsmc", choices=exoctl.scenario.CONTROLLERS)
    parser.add_argument("--no-ray", action="store_true", help="skip the Ray measurement")
    parser.add_argument("--single", type=int, default=50, help="exoctl.simulate calls timed")
    parser.add_argument(
        "--small",
        type=int,
        default=256,
        help="runs of the second, small study design (fixed cost and marginal throughput)",
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    study = design(args.runs, args.chunk, args.controller)
    small = design(args.small, args.chunk, args.controller)
    if not 0 < args.small < args.runs:
        parser.error("--small must be between 0 and --runs")
    timed_study(design(2, 2, args.controller))  # warm-up: first imports (pyarrow, pandas)
    scenarios = scenarios_of(study)
    jobs = [job_for(sc) for sc in scenarios]
    paths: dict[str, Callable[[], float]] = {
        "core traces": lambda: chunked(_core.simulate_batch, jobs, args.chunk),
        "core metrics": lambda: chunked(_core.summarize_batch, jobs, args.chunk),
        "simulate_batch": lambda: chunked(
            lambda s: exoctl.simulate_batch(s, on_error="return"), scenarios, args.chunk
        ),
        "study local": lambda: timed_study(study),
        "study local (small)": lambda: timed_study(small),
    }
    cluster = None
    if not args.no_ray:
        try:
            import ray
            from ray.cluster_utils import Cluster
        except ImportError:
            print("ray not installed: no Ray measurement")
        else:
            node = {"node_ip_address": "127.0.0.1", "num_cpus": 1}
            cluster = Cluster(
                initialize_head=True, head_node_args={**node, "include_dashboard": False}
            )
            cluster.add_node(**node)
            cluster.wait_for_nodes()
            address = cluster.address
            paths["study ray (2 nodes)"] = lambda: timed_study(
                study, backend="ray", address=address
            )
            paths["study ray (small)"] = lambda: timed_study(small, backend="ray", address=address)
    # Rounds alternate the paths, so that a change of machine load hits them alike.
    times: dict[str, list[float]] = {name: [] for name in paths}
    # CPU seconds of this process (every thread; the core's batch threads included): what
    # a path costs even when a shared machine takes CPUs away for a while, which moves
    # wall-clock rates by tens of percent between rounds. Not for Ray, whose runs are in
    # its worker processes.
    cpu: dict[str, list[float]] = {name: [] for name in paths if "ray" not in name}
    try:
        for _ in range(args.rounds):
            for name, run in paths.items():
                before = time.process_time()
                times[name].append(run())
                if name in cpu:
                    cpu[name].append(time.process_time() - before)
    finally:
        if cluster is not None:
            if ray.is_initialized():
                ray.shutdown()
            cluster.shutdown()
    medians = {name: statistics.median(t) for name, t in times.items()}
    sizes = {name: args.small if name.endswith("(small)") else args.runs for name in paths}
    rates = {name: sizes[name] / t for name, t in medians.items()}
    # t = fixed + runs / marginal, from the two sizes' medians.
    marginal, fixed = {}, {}
    for big, little in (
        ("study local", "study local (small)"),
        ("study ray (2 nodes)", "study ray (small)"),
    ):
        if big in medians:
            slope = (medians[big] - medians[little]) / (args.runs - args.small)
            marginal[big] = 1.0 / slope if slope > 0 else float("inf")
            fixed[big] = medians[little] - args.small * slope
    single = single_run_ms(scenarios[0], args.single)
    layer = python_layer(study, scenarios[0])
    ratios = {
        "core metrics / core traces": rates["core metrics"] / rates["core traces"],
        "study local / core metrics": rates["study local"] / rates["core metrics"],
    }
    if "study ray (2 nodes)" in rates:
        ratios["study ray / study local"] = rates["study ray (2 nodes)"] / rates["study local"]
        ratios["marginal: study ray / study local"] = (
            marginal["study ray (2 nodes)"] / marginal["study local"]
        )
    cpu_ms = {name: 1e3 * statistics.median(c) / sizes[name] for name, c in cpu.items()}
    ratios["CPU: core metrics / study local"] = cpu_ms["core metrics"] / cpu_ms["study local"]
    if args.json:
        doc = {
            "runs_per_second": rates,
            "cpu_ms_per_run": cpu_ms,
            "ratios": ratios,
            "marginal_runs_per_second": marginal,
            "fixed_seconds": fixed,
            "simulate_ms": single,
            "python_layer_us": layer,
        }
        print(json.dumps(doc, indent=2))
        return 0
    print(
        f"{args.runs} runs of {args.controller} (3 s each), chunks of {args.chunk}, "
        f"{exoctl._core.batch_threads()} batch threads, median of {args.rounds} "
        f"interleaved rounds, load average {os.getloadavg()[0]:.1f}"
    )
    for name, rate in rates.items():
        cost = f"   {cpu_ms[name]:6.3f} CPU ms/run" if name in cpu_ms else ""
        print(f"{name:<22} {rate:8.0f} runs/s{cost}")
    for name in marginal:
        print(
            f"{name:<22} {marginal[name]:8.0f} runs/s marginal, fixed cost"
            f" {fixed[name]:6.2f} s per study ({args.small} and {args.runs} runs)"
        )
    for name, ratio in ratios.items():
        print(f"{name:<32} {ratio:6.1%}")
    print(f"exoctl.simulate, one run   {single:6.2f} ms (median of {args.single})")
    for name, us in layer.items():
        print(f"{name:<28} {us:8.1f} µs per run (best of rounds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
