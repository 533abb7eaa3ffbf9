"""Fourier-fit residuals of the bundled stride for 1..20 harmonics: evidence for the default.

Run from the repository root (after ``maturin develop``)::

    python scripts/fit_reference.py [--max-harmonics 20] [--file PATH] [--open]

For each harmonic count H the script fits one stride with :func:`exoctl.reference.fit_cycle`
(bundled stride: the last row, the next heel strike, is dropped; period = 74/60 s) and prints,
per joint, the residual at the samples (RMS and max, in rad and deg) and the leave-one-out
(LOO) RMS error: the error at each sample of a fit made without that sample. The in-sample
residual can only shrink as H grows; the LOO error stops shrinking (or rises) once the extra
harmonics fit measurement noise instead of the gait.

Choice of :data:`exoctl.reference.DEFAULT_HARMONICS` = 12, by the rule this script applies
and prints: *the smallest H whose LOO RMS error is within 10 % of its minimum over
H = 1..20, at both joints*. Output for the bundled stride (deg):

====  =========  =========  =========  =========  =========  =========
H     hip RMS    hip max    hip LOO    knee RMS   knee max   knee LOO
====  =========  =========  =========  =========  =========  =========
8     0.168      0.430      0.219      0.153      0.433      0.199
10    0.110      0.301      0.153      0.101      0.306      0.141
11    0.110      0.299      0.159      0.083      0.225      0.120
12    0.095      0.299      0.143      0.082      0.206      0.123
15    0.081      0.204      0.140      0.075      0.194      0.129
20    0.064      0.146      0.144      0.068      0.144      0.151
====  =========  =========  =========  =========  =========  =========

With H = 12 the max residual is 0.30 deg (hip) and 0.21 deg (knee), RMS 0.09 and 0.08 deg,
and both LOO errors (0.14 and 0.12 deg) are within 3 % of their minima (knee: H = 11, hip:
H = 15). Beyond H = 12 the in-sample residual keeps falling (to 0.15 deg max at H = 20)
while the LOO error improves by less than 3 % and then rises: the extra harmonics fit
noise. The knee alone would be served by H = 11, but there the hip's LOO error is 14 %
above its minimum.
"""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np

from exoctl import reference

#: LOO RMS within this factor of its minimum counts as "as good as the best fit".
LOO_TOLERANCE = 1.10


def leave_one_out_rms(cycle: reference.GaitSamples, period: float, harmonics: int) -> np.ndarray:
    """RMS over samples of the error at each sample of a fit made without it.

    Parameters
    ----------
    cycle : GaitSamples
        The distinct samples of one cycle.
    period : float
        Period of the fit, s.
    harmonics : int
        Number of harmonics.

    Returns
    -------
    ndarray, shape (2,)
        Per joint, rad; ``nan`` if dropping a sample leaves too few for the fit.
    """
    t = cycle.t - cycle.t[0]
    n = t.shape[0]
    if n - 1 < 2 * harmonics + 1:
        return np.full(2, np.nan)
    errors = np.empty((2, n))
    for i in range(n):
        keep = np.arange(n) != i
        fit = reference.fit_fourier(t[keep], cycle.q[:, keep], harmonics=harmonics, period=period)
        errors[:, i] = fit.position(t[i : i + 1])[:, 0] - cycle.q[:, i]
    rms: np.ndarray = np.sqrt(np.mean(errors**2, axis=1))
    return rms


def main(argv: list[str] | None = None) -> int:
    """Print the residual table and the harmonic count chosen by the rule above."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--max-harmonics", type=int, default=20)
    parser.add_argument("--file", default=None, help="a .csv/.mot/.sto stride (default: bundled)")
    parser.add_argument(
        "--open",
        action="store_true",
        help="the last sample does not repeat the first (default: it does, as bundled)",
    )
    args = parser.parse_args(argv)

    samples = reference.load(args.file)
    cycle, period = reference.cycle_period(samples, closed=not args.open)
    t = cycle.t - cycle.t[0]
    print(f"{samples.source}: {len(samples)} rows, {len(cycle)} kept, period {period:.6f} s")
    header = (
        f"{'H':>3}  {'joint':<5} {'RMS rad':>9} {'max rad':>9} {'RMS deg':>8} "
        f"{'max deg':>8} {'LOO deg':>8}"
    )
    print(header)
    print("-" * len(header))
    loo = {}
    for h in range(1, args.max_harmonics + 1):
        if len(cycle) < 2 * h + 1:
            print(f"{h:>3}  too few samples ({len(cycle)}) for {h} harmonics")
            break
        fit = reference.fit_fourier(t, cycle.q, harmonics=h, period=period)
        res = fit.position(t) - cycle.q
        rms = np.sqrt(np.mean(res**2, axis=1))
        mx = np.max(np.abs(res), axis=1)
        loo[h] = leave_one_out_rms(cycle, period, h)
        for j, joint in enumerate(("hip", "knee")):
            print(
                f"{h if j == 0 else '':>3}  {joint:<5} {rms[j]:9.5f} {mx[j]:9.5f} "
                f"{math.degrees(rms[j]):8.4f} {math.degrees(mx[j]):8.4f} "
                f"{math.degrees(loo[h][j]):8.4f}"
            )
    if not loo:
        return 1
    best = np.nanmin(np.array(list(loo.values())), axis=0)
    chosen = next(h for h, v in loo.items() if np.all(v <= LOO_TOLERANCE * best))
    print()
    print(
        f"smallest H with LOO RMS within {LOO_TOLERANCE - 1:.0%} of its minimum at both "
        f"joints: {chosen} (minimum LOO: hip {math.degrees(best[0]):.4f} deg, "
        f"knee {math.degrees(best[1]):.4f} deg)"
    )
    print(f"exoctl.reference.DEFAULT_HARMONICS = {reference.DEFAULT_HARMONICS}")
    if args.file is None and not args.open and chosen != reference.DEFAULT_HARMONICS:
        print("note: the rule no longer selects the default; update DEFAULT_HARMONICS and docs")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
