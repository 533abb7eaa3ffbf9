"""Write one stride of OpenSim's subject01_walk1 trial as a CSV in the bundled format.

The bundled stride (``python/exoctl/data/healthy_gait_hip_knee.csv``) is the trial's right
leg from one right heel strike to the next. The same trial holds one complete stride of
the left leg too; ``examples/tune/subject01_left_stride.csv`` is that stride, made by this
script with the bundled stride's processing (``python/exoctl/data/README.md``): heel
strikes where the left foot's vertical ground force (``1_ground_force_vy``) rises through
20 N (linear interpolation), the IK samples nearest them, ``time_s = t - t0``, angles in
radians, knee flexion positive. Nothing else (no filtering, no resampling).

    python scripts/extract_stride.py --side l --out examples/tune/subject01_left_stride.csv

The inputs default to the copies under ``/work/shared/data/opensim-models`` (the
opensim-models snapshot named in ``python/exoctl/data/README.md``); ``--ik`` and ``--grf``
take other paths.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from exoctl.reference import load

MODELS = Path("/work/shared/data/opensim-models/Pipelines/Gait10dof18musc")
IK = MODELS / "OutputReference/IK/subject01_walk_IK.mot"
GRF = MODELS / "ExperimentalData/subject01_walk_grf.mot"
#: Vertical force of each foot in subject01_walk_grf.mot (``subject01_walk1_grf.xml``
#: applies the unprefixed force to calcn_r and the ``1_`` one to calcn_l).
FORCE = {"r": "ground_force_vy", "l": "1_ground_force_vy"}
THRESHOLD = 20.0  # N


def heel_strikes(grf: Path, side: str) -> list[float]:
    """Times where the foot's vertical force rises through :data:`THRESHOLD`."""
    lines = grf.read_text(encoding="utf-8").splitlines()
    start = next(i for i, line in enumerate(lines) if line.strip() == "endheader") + 1
    head = lines[start].split()
    data = np.array([[float(x) for x in line.split()] for line in lines[start + 1 :] if line])
    t, f = data[:, 0], data[:, head.index(FORCE[side])]
    up = np.flatnonzero((f[:-1] < THRESHOLD) & (f[1:] >= THRESHOLD))
    return [float(t[i] + (THRESHOLD - f[i]) / (f[i + 1] - f[i]) * (t[i + 1] - t[i])) for i in up]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--side", choices=("r", "l"), default="l")
    parser.add_argument("--ik", type=Path, default=IK)
    parser.add_argument("--grf", type=Path, default=GRF)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    strikes = heel_strikes(args.grf, args.side)
    if len(strikes) < 2:
        raise SystemExit(f"fewer than two {args.side} heel strikes in {args.grf}: {strikes}")
    whole = load(args.ik, side=args.side)
    t0, t1 = (float(whole.t[np.argmin(np.abs(whole.t - s))]) for s in strikes[:2])
    stride = load(args.ik, side=args.side, window=(t0 - 1e-9, t1 + 1e-9))
    rows = ["time_s,hip_flexion_rad,knee_flexion_rad"]
    for t, hip, knee in zip(stride.t, stride.q[0], stride.q[1], strict=True):
        rows.append(f"{t - stride.t[0]:.6f},{hip:.8f},{-knee:.8f}")
    args.out.write_text("\n".join(rows) + "\n", encoding="utf-8")
    print(
        f"heel strikes {strikes[0]:.4f} s and {strikes[1]:.4f} s; IK samples {t0:.6f} s to "
        f"{t1:.6f} s: {len(stride.t)} rows -> {args.out}"
    )


if __name__ == "__main__":
    main()
