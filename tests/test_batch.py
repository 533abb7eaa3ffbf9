"""exoctl.simulate_batch: bit-identical to exoctl.simulate, input order, failures, GIL."""

from __future__ import annotations

import os
import signal
import threading

import numpy as np
import pytest

import exoctl
from exoctl import _core
from exoctl.scenario import DisturbanceSpec, LegSpec, LimitsSpec, ReferenceSpec, Scenario
from exoctl.simulation import SERIES, job_for

KEYS = ("t", *SERIES)


def _mixed() -> list[Scenario]:
    """Every controller, both plants, gains, the SOE kernel, limits, model mismatch,
    another reference and another duration."""
    base = Scenario.paper().replace(duration=0.6)
    return [
        base,
        base.replace(controller="csmc"),
        base.replace(controller="ftsmc", plant="discrete"),
        base.replace(controller="csmc", params={"q_c": 15.0}),
        base.replace(params={"memory": 700, "fractional_kernel": "soe"}),
        base.replace(controller="ftsmc", limits=LimitsSpec(max_torque=(40.0, 20.0))),
        base.replace(true_leg=LegSpec(body_mass=80.0)),
        base.replace(reference=ReferenceSpec(harmonics=6), disturbance=DisturbanceSpec.none()),
        base.replace(duration=0.25, substeps=3),
        base.replace(controller="csmc"),
    ]


def _assert_same(a: exoctl.Result, b: exoctl.Result) -> None:
    assert a.scenario == b.scenario
    for key in KEYS:
        x, y = getattr(a, key), getattr(b, key)
        assert x.shape == y.shape and x.dtype == y.dtype, key
        assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), key


def test_batch_is_bit_identical_to_single_runs_in_order() -> None:
    scenarios = _mixed()
    batch = exoctl.simulate_batch(scenarios)
    assert len(batch) == len(scenarios)
    for sc, got in zip(scenarios, batch, strict=True):
        assert isinstance(got, exoctl.Result)
        _assert_same(got, exoctl.simulate(sc))
    # Results are independent arrays, not views of one another.
    assert not np.shares_memory(batch[1].q, batch[9].q)
    assert exoctl.simulate_batch([]) == []


def test_batch_accepts_any_sequence_and_rejects_non_scenarios() -> None:
    sc = Scenario.paper().replace(duration=0.05, controller="csmc")
    (got,) = exoctl.simulate_batch((sc,))
    _assert_same(got, exoctl.simulate(sc))
    with pytest.raises(exoctl.ConfigError, match=r"scenarios\[1\]: not a Scenario"):
        exoctl.simulate_batch([sc, "paper"])  # type: ignore[list-item]
    with pytest.raises(ValueError, match="on_error"):
        exoctl.simulate_batch([sc], on_error="ignore")  # type: ignore[call-overload]


def _with_failures() -> list[Scenario]:
    base = Scenario.paper().replace(duration=0.3)
    return [
        base.replace(controller="csmc"),
        # Overflows the state in the first step.
        base.replace(disturbance=DisturbanceSpec(kind="paper", amplitude=1e308)),
        base.replace(controller="ftsmc"),
        # Leaves a narrow knee range at once.
        base.replace(limits=LimitsSpec(joint_min=(-1.0, -0.01), joint_max=(1.0, 0.01))),
    ]


def test_first_failure_is_raised_after_every_run_finished() -> None:
    scenarios = _with_failures()
    with pytest.raises(exoctl.DivergenceError, match=r"^scenarios\[1\]: ") as info:
        exoctl.simulate_batch(scenarios)
    err = info.value
    assert err.index == 1  # type: ignore[attr-defined]
    single = pytest.raises(exoctl.DivergenceError)
    with single as one:
        exoctl.simulate(scenarios[1])
    assert (err.step, err.t) == (one.value.step, one.value.t)
    for key in KEYS:
        assert np.array_equal(err.partial[key], one.value.partial[key])
    results = err.results  # type: ignore[attr-defined]
    assert isinstance(results[0], exoctl.Result) and isinstance(results[2], exoctl.Result)
    _assert_same(results[2], exoctl.simulate(scenarios[2]))
    assert isinstance(results[1], exoctl.DivergenceError)
    assert isinstance(results[3], exoctl.JointLimitError)


def test_failures_can_be_returned_in_place() -> None:
    scenarios = _with_failures()
    results = exoctl.simulate_batch(scenarios, on_error="return")
    assert [type(r).__name__ for r in results] == [
        "Result",
        "DivergenceError",
        "Result",
        "JointLimitError",
    ]
    stop = results[3]
    assert isinstance(stop, exoctl.JointLimitError)
    with pytest.raises(exoctl.JointLimitError) as one:
        exoctl.simulate(scenarios[3])
    assert (stop.step, stop.joint, stop.q) == (one.value.step, one.value.joint, one.value.q)
    partial = exoctl.Result.from_arrays(scenarios[3], stop.partial)
    assert partial.n_steps == stop.step


def test_a_bad_scenario_fails_in_its_own_slot_and_the_others_run() -> None:
    sc = Scenario.paper().replace(duration=0.05)
    missing = sc.replace(reference=exoctl.ReferenceSpec(path="/nonexistent/ref.csv"))
    results = exoctl.simulate_batch([sc, missing, "not a scenario", sc], on_error="return")  # type: ignore[list-item]
    assert isinstance(results[0], exoctl.Result) and isinstance(results[3], exoctl.Result)
    assert isinstance(results[1], exoctl.ConfigError) and "ref.csv" in str(results[1])
    assert isinstance(results[2], exoctl.ConfigError) and "not a Scenario" in str(results[2])
    with pytest.raises(exoctl.ConfigError, match="sequence of Scenarios"):
        exoctl.simulate_batch(sc)  # type: ignore[arg-type]


def test_jobs_are_validated_by_the_core_when_built() -> None:
    ref = job_for(Scenario.paper().replace(duration=0.05)).reference
    leg = exoctl.LegParams.winter()
    with pytest.raises(_core.ConfigError, match=r"controller `csmc`.*q_c"):
        _core.Job(reference=ref, leg=leg, controller="csmc", params={"q_c": -1.0})
    with pytest.raises(_core.ConfigError, match=r"unknown plant `opensim`"):
        _core.Job(reference=ref, leg=leg, controller="csmc", plant="opensim")
    with pytest.raises(_core.ConfigError, match=r"amplitude"):
        _core.Job(reference=ref, leg=leg, controller="csmc", disturbance="paper", amplitude=-1)
    with pytest.raises(_core.ConfigError, match=r"joint_m(in|ax)"):
        _core.Job(reference=ref, leg=leg, controller="csmc", joint_min=[-1, -2])
    with pytest.raises(_core.ConfigError, match="real number"):
        _core.Job(reference=ref, leg=leg, controller="csmc", amplitude=True)
    with pytest.raises(_core.ConfigError, match="substeps"):
        _core.Job(reference=ref, leg=leg, controller="csmc", substeps=_core.MAX_SUBSTEPS + 1)
    job = _core.Job(reference=ref, leg=leg, controller="CSMC", initial_error=[0, 0.05, 0, 0])
    assert job.controller == "csmc" and job.steps == 50 and job.reference is ref
    assert job.x0 == pytest.approx((ref.q[0, 0], ref.q[1, 0] - 0.05, ref.qd[0, 0], ref.qd[1, 0]))


def test_jobs_share_one_reference_and_its_output_arrays() -> None:
    sc = Scenario.paper().replace(duration=0.05)
    a, b = job_for(sc), job_for(sc.replace(controller="csmc"))
    assert a.reference is b.reference
    out = _core.simulate_batch([a, b])
    assert all(out[0][k] is out[1][k] for k in ("t", "q_ref", "qd_ref"))
    assert not out[0]["q_ref"].flags.writeable


def test_batch_releases_the_gil_while_it_computes() -> None:
    # While the core computes, another Python thread keeps running. If the GIL were held,
    # the counter could only advance before the call starts and after it returns.
    jobs = [job_for(Scenario.paper().replace(controller="afoftsmc"))] * 96
    started = threading.Event()

    def work() -> None:
        started.set()
        _core.simulate_batch(jobs)

    thread = threading.Thread(target=work)
    thread.start()
    started.wait()
    count = 0
    while thread.is_alive():
        count += 1
    thread.join()
    assert count > 100_000, count


def test_opensim_plants_run_in_order_beside_core_runs() -> None:
    pytest.importorskip("opensim")
    base = Scenario.paper().replace(duration=0.02)
    scenarios = [
        base.replace(plant="opensim-leg"),
        base.replace(controller="csmc"),
        base.replace(plant="opensim-leg", controller="ftsmc"),
    ]
    batch = exoctl.simulate_batch(scenarios)
    for sc, got in zip(scenarios, batch, strict=True):
        assert got.scenario.plant == sc.plant
        _assert_same(got, exoctl.simulate(sc))


def test_ctrl_c_stops_a_batch() -> None:
    # 2048 runs (about a second on two cores); SIGINT arrives after 30 ms, the runs in
    # progress stop at their next step and the batch raises KeyboardInterrupt.
    jobs = [job_for(Scenario.paper().replace(controller="csmc", duration=1.0))] * 2048
    timer = threading.Timer(0.03, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            _core.simulate_batch(jobs)
    finally:
        timer.cancel()


def test_metrics_table_names_a_failed_slot() -> None:
    sc = Scenario.paper().replace(duration=0.05)
    bad = sc.replace(controller="csmc", params={"c": [1e300, 1e300]})
    good, failed = exoctl.simulate_batch([sc, bad], on_error="return")
    assert isinstance(failed, exoctl.DivergenceError)
    with pytest.raises(ValueError, match=r"results\['bad'\] is a failed run \(DivergenceError"):
        exoctl.metrics.table({"good": good, "bad": failed})  # type: ignore[dict-item]


def test_a_batch_too_large_to_keep_is_refused_before_it_runs() -> None:
    job = job_for(Scenario.paper().replace(duration=1000.0))  # 10^6 steps
    n = _core.MAX_BATCH_STEPS // job.steps + 1
    with pytest.raises(exoctl.ConfigError, match=r"MAX_BATCH_STEPS.*exoctl\.study"):
        _core.simulate_batch([job] * n)
