"""How the OpenSim human model's mismatch changes each controller's errors and torques.

Every run is the paper's scenario (3 s, disturbance, initial knee error) with the
controller's nominal leg extracted from subject01
(``exoctl.plants.opensim.model_leg``), on four plants:

- ``nominal``: the built-in continuous plant with that same leg (no mismatch);
- ``skeleton``: the subject01 model without its muscles (the mismatch of the coupled knee
  translations, the COM offsets and the lumped foot only);
- ``human``: the ``opensim-human`` plant (skeleton plus passive muscles);
- ``human, Winter nominal``: the human plant with the controller on Winter's leg (the
  default ``Scenario.paper()`` leg) instead of the extracted one.

It first prints the mismatch itself: the generalized forces the models need to hold four
poses (gravity and passive muscle torque, from OpenSim's inverse dynamics with zero
velocity and acceleration) and their inertia matrices, beside the nominal model's. Then one
table row per controller and plant (columns as ``exoctl paper``), the torque the controller
spends on the mismatch (RMS of ``u_human - u_nominal`` over t >= 0.5 s, after the initial
error), and CSMC on the human plant for three reaching rates q_c.

Run from the repository root (about two minutes)::

    python scripts/opensim_mismatch.py
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

import exoctl
from _sweep import run_table
from exoctl.plants import opensim as opensim_plant
from exoctl.plants.opensim import OpenSimPlant

CONTROLLERS = ("afoftsmc", "csmc", "ftsmc")
POSES = ((0.0, 0.0), (0.3, -0.5), (-0.3, -1.0), (0.2, -1.2))


def _inverse_dynamics(model: Any, muscles: bool) -> list[tuple[np.ndarray, np.ndarray]]:
    """(generalized force at q̈ = 0, inertia matrix) at each pose, for hip and knee."""
    import opensim

    state = model.initSystem()
    coordinates = model.getCoordinateSet()
    hip, knee = (coordinates.get(c) for c in opensim_plant.COORDINATES)

    def mobility(c: Any) -> int:
        c.setSpeedValue(state, 1.0)
        u = state.getU()
        index = next(i for i in range(u.size()) if u.get(i) == 1.0)
        c.setSpeedValue(state, 0.0)
        return int(index)

    ih, ik = mobility(hip), mobility(knee)
    solver = opensim.InverseDynamicsSolver(model)
    out = []
    for q1, q2 in POSES:
        hip.setValue(state, q1, False)
        knee.setValue(state, q2, False)
        model.realizePosition(state)
        if muscles:
            model.equilibrateMuscles(state)
        model.realizeAcceleration(state)

        def tau(udot: dict[int, float]) -> np.ndarray:
            v = opensim.Vector(state.getNU(), 0.0)
            for i, a in udot.items():
                v.set(i, a)
            r = solver.solve(state, v)
            return np.array([r.get(ih), r.get(ik)])

        g = tau({})
        m = np.column_stack([tau({ih: 1.0}) - g, tau({ik: 1.0}) - g])
        out.append((g, m))
    return out


def mismatch_table(nominal: exoctl.LegParams) -> None:
    """Print hold torques and inertia matrices of the three models at :data:`POSES`."""
    skeleton = _inverse_dynamics(opensim_plant.build_human_model(muscles=False), False)
    human = _inverse_dynamics(opensim_plant.build_human_model(), True)
    print("hold torque [hip, knee] N·m at zero velocity (gravity + passive muscles), and M(q)")
    print("pose (q1, q2) rad | nominal G | skeleton | human | M nominal | M skeleton")
    for pose, (gs, ms), (gh, _) in zip(POSES, skeleton, human, strict=True):
        gn, mn = nominal.gravity(pose), nominal.mass_matrix(pose)

        def fmt(v: np.ndarray) -> str:
            return f"[{v[0]:7.2f} {v[1]:7.2f}]"

        def mat(m: np.ndarray) -> str:
            return f"[{m[0, 0]:.3f} {m[0, 1]:.3f}; {m[1, 1]:.3f}]"

        print(
            f"({pose[0]:4.1f}, {pose[1]:4.1f}) | {fmt(gn)} | {fmt(gs)} | {fmt(gh)} | "
            f"{mat(mn)} | {mat(ms)}"
        )


def main(argv: list[str] | None = None) -> int:
    """Print the mismatch, the tables and the torque differences; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.parse_args(argv)
    human = exoctl.Scenario.paper(plant="opensim-human")
    human = human.replace(leg=exoctl.LegSpec(params=opensim_plant.model_leg(human)))
    nominal = human.replace(plant="continuous")
    mismatch_table(human.leg.build())

    results: dict[tuple[str, str], exoctl.Result] = {}
    for c in CONTROLLERS:
        results[c, "nominal"] = exoctl.simulate(nominal.replace(controller=c))
        skeleton = OpenSimPlant.human(muscles=False)
        skeleton.nominal = human.leg.build()  # the same start-up check as the registry's
        results[c, "skeleton"] = exoctl.simulate(human.replace(controller=c), plant=skeleton)
        results[c, "human"] = exoctl.simulate(human.replace(controller=c))
        winter = human.replace(controller=c, leg=exoctl.Scenario.paper().leg)
        results[c, "human, Winter nominal"] = exoctl.simulate(winter)

    print("\nerrors (rad), peak torque (N·m), chattering (N·m/step); nominal leg = subject01's")
    _print_rows(results)

    print("\ntorque spent on the mismatch: RMS of u - u(nominal plant) over t >= 0.5 s, N·m")
    for c in CONTROLLERS:
        base = results[c, "nominal"]
        k = base.t >= 0.5
        parts = []
        for p in ("skeleton", "human", "human, Winter nominal"):
            d = results[c, p].tau[:, k] - base.tau[:, k]
            rms = np.sqrt(np.mean(d**2, axis=1))
            parts.append(f"{p}: hip {rms[0]:.2f}, knee {rms[1]:.2f}")
        print(f"  {c:<9} " + "; ".join(parts))

    print("\nCSMC on the human plant: reaching rate q_c (1/s), default 0.6")
    run_table(
        (f"csmc human q_c={q}", human.replace(controller="csmc", params={"q_c": q}))
        for q in (0.6, 5.0, 50.0)
    )
    return 0


def _print_rows(results: dict[tuple[str, str], exoctl.Result]) -> None:
    rows = exoctl.metrics.table({f"{c} {p}": r for (c, p), r in results.items()})
    heads = ("hip RMSE", "hip MAE", "hip MTE", "knee RMSE", "knee MAE", "knee MTE")
    tails = ("hip |u|max", "knee |u|max", "hip chat", "knee chat")
    print(f"{'':<32}" + "".join(f"{h:>12}" for h in (*heads, *tails)))
    for row in rows:
        values = (
            row.hip_rmse,
            row.hip_mae,
            row.hip_max,
            row.knee_rmse,
            row.knee_mae,
            row.knee_max,
        )
        cells = "".join(f"{v:12.2e}" if v < 1e-3 else f"{v:12.4f}" for v in values)
        torques = (row.hip_peak_torque, row.knee_peak_torque)
        chatter = (row.hip_chattering, row.knee_chattering)
        cells += "".join(f"{v:12.1f}" for v in torques) + "".join(f"{v:12.3f}" for v in chatter)
        print(f"{row.controller:<32}{cells}")


if __name__ == "__main__":
    raise SystemExit(main())
