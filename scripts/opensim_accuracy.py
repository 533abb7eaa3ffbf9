"""Accuracy evidence for the OpenSim plants (the numbers in docs/opensim.md).

1. ``opensim-leg`` released from 30 deg hip flexion with zero torque, 1 s, against the
   built-in RK4 plant (one step per ms, as ``plant = "continuous"``) and against RK4 with 16
   substeps (converged), for three integrator accuracies.
2. The paper's closed loop (3 s, each controller) on ``opensim-leg`` against the built-in
   continuous plant.
3. The start-up timing self-check on both plants at the paper's initial state.
4. ``opensim-human`` convergence in the integrator accuracy: each controller for
   ``--human-duration`` s at accuracies 1e-6, 1e-8 (the default) and 1e-10.

Run from the repository root::

    python scripts/opensim_accuracy.py [--human-duration 1.0]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import exoctl
from _replay import builtin_open_loop
from exoctl import _core
from exoctl.plants import opensim as opensim_plant
from exoctl.plants.opensim import OpenSimPlant

CONTROLLERS = ("afoftsmc", "csmc", "ftsmc")


def zero_torque_swing() -> None:
    """Section 1."""
    leg = exoctl.LegParams.winter()
    x0 = (math.radians(30.0), 0.0, 0.0, 0.0)
    n = 1000
    zero = np.zeros((2, n))
    rk4 = builtin_open_loop(leg, x0, zero, 0.001)
    fine = builtin_open_loop(leg, x0, zero, 0.001, substeps=16)
    print("1. opensim-leg, zero torque from 30 deg hip flexion, 1 s (max over the run)")
    print(
        f"   built-in RK4 ({_core.DEFAULT_SUBSTEPS} steps/ms) vs RK4 16 substeps: "
        f"|dq| {np.abs(rk4 - fine)[:2].max():.2e}"
    )
    for accuracy in (1e-8, opensim_plant.LEG_ACCURACY, 1e-12):
        plant = OpenSimPlant.leg(leg, accuracy=accuracy)
        plant.reset(x0)
        states = []
        t0 = time.perf_counter()
        for _ in range(n):
            states.append(plant.state())
            plant.step((0.0, 0.0))
        cost = (time.perf_counter() - t0) / n
        x = np.array(states).T
        print(
            f"   accuracy {accuracy:.0e}: |dq| vs built-in {np.abs(x - rk4)[:2].max():.2e} rad, "
            f"|dqd| {np.abs(x - rk4)[2:].max():.2e} rad/s; vs 16 substeps "
            f"{np.abs(x - fine)[:2].max():.2e} rad; {cost * 1e6:.0f} µs/step"
        )


def closed_loop() -> None:
    """Section 2."""
    print("2. paper closed loop, 3 s: opensim-leg vs the built-in continuous plant")
    for c in CONTROLLERS:
        sc = exoctl.Scenario.paper().replace(controller=c)
        a = exoctl.simulate(sc)
        b = exoctl.simulate(sc.replace(plant="opensim-leg"))
        print(
            f"   {c:<9} max |dq| {np.abs(a.q - b.q).max():.2e} rad, |dqd| "
            f"{np.abs(a.qd - b.qd).max():.2e} rad/s, |dtau| {np.abs(a.tau - b.tau).max():.2e} "
            f"N·m (peak |tau| {np.abs(a.tau).max():.1f})"
        )


def timing() -> None:
    """Section 3."""
    print("3. timing self-check at the paper's initial state (probe 10 N·m at both joints)")
    for plant_name in opensim_plant.OPENSIM_PLANTS:
        sc = exoctl.Scenario.paper(plant=plant_name)
        if plant_name == "opensim-human":  # the nominal response of the model's own leg
            sc = sc.replace(leg=exoctl.LegSpec(params=opensim_plant.model_leg(sc)))
        q_ref, qd_ref = exoctl.simulation.reference_trajectory(sc)
        x0 = np.array([q_ref[0, 0], q_ref[1, 0], qd_ref[0, 0], qd_ref[1, 0]])
        plant = opensim_plant.plant_for(sc)
        plant.reset(tuple(x0 - np.asarray(sc.initial_error)))  # runs the check
        check = plant.timing
        assert check is not None
        print(
            f"   {plant_name:<13} ratio dq/(T dqd) = ({check.ratio[0]:.6f}, {check.ratio[1]:.6f}) "
            f"(1/2 = held over step k); dqd = ({check.dqd[0]:.5f}, {check.dqd[1]:.5f}) rad/s, "
            f"nominal T M^-1 probe = ({check.expected_dqd[0]:.5f}, {check.expected_dqd[1]:.5f}); "
            f"ok = {check.ok}"
        )


def human_convergence(duration: float) -> None:
    """Section 4."""
    print(f"4. opensim-human, {duration:g} s: integrator accuracy vs 1e-10")
    accuracies = (1e-6, opensim_plant.HUMAN_ACCURACY, 1e-10)
    for c in CONTROLLERS:
        sc = exoctl.Scenario.paper(plant="opensim-human").replace(controller=c, duration=duration)
        sc = sc.replace(leg=exoctl.LegSpec(params=opensim_plant.model_leg(sc)))
        runs, costs = {}, {}
        for accuracy in accuracies:
            t0 = time.perf_counter()
            plant = opensim_plant.plant_for(sc, accuracy=accuracy)
            runs[accuracy] = exoctl.simulate(sc, plant=plant)
            costs[accuracy] = (time.perf_counter() - t0) / sc.n_steps
        ref = runs[1e-10]
        for accuracy in accuracies[:-1]:
            r = runs[accuracy]
            print(
                f"   {c:<9} accuracy {accuracy:.0e}: max |dq| {np.abs(r.q - ref.q).max():.1e} rad, "
                f"|dtau| {np.abs(r.tau - ref.tau).max():.1e} N·m; {costs[accuracy] * 1e3:.2f} "
                f"ms/step (1e-10: {costs[1e-10] * 1e3:.2f})"
            )


def main(argv: list[str] | None = None) -> int:
    """Print the four sections; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--human-duration", type=float, default=1.0)
    parser.add_argument("--skip-human", action="store_true", help="sections 1-3 only")
    args = parser.parse_args(argv)
    zero_torque_swing()
    closed_loop()
    timing()
    if not args.skip_human:
        human_convergence(args.human_duration)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
