"""Stability of AFOFTSMC's error loop on its sliding surface, with a finite GL memory.

On the nominal model AFOFTSMC's reaching law is nearly dead-beat (docs/paper-gaps.md
item 9), so from the first step on the closed loop stays on its surface ``s(k) = 0``.
With the fractional term at k+1 (the default) and the discrete model's position update
``q(k+1) = q(k) + T qd(k)``, the surface gives, per joint (``e = e1``, ``phi(e) =
|e|^beta sgn e``, ``w_j`` the Grünwald-Letnikov weights of order ``lambda``)::

    e(k+1) = (1 - c1 T) e(k) - c2 T^(1 - lambda) sum_{j=0..L} w_j phi(e(k - j)) + r(k)

where ``r(k) = q_d(k+1) - q_d(k) - T qd_d(k)`` comes from the reference alone.
:func:`surface_recursion` evaluates this right-hand side (the test checks it against a
run of the controller on the discrete plant). ``phi`` has an infinite slope at 0, so it
is replaced by its describing function for a sinusoid of amplitude ``A``,
``phi ~ n_beta A^(beta - 1)``, which leaves a linear recursion of order ``L + 1`` (the
current sample and ``L`` past ones) with the loop gain ``K = n_beta A^(beta - 1) c2
T^(1 - lambda)``::

    e(k+1) = (1 - c1 T) e(k) - K sum_{j=0..L} w_j e(k - j)

:func:`companion` is its companion matrix, :func:`spectral_radius` the largest
magnitude of its eigenvalues. At ``K = 0`` the radius is ``1 - c1 T < 1``; it first
reaches 1 at the critical gain :func:`critical_gain`, found on the unit circle (a root
``z = exp(i w)`` needs ``K = (1 - c1 T - z) / W(w)`` real and positive, ``W(w) =
sum_j w_j exp(-i j w)``). Since the equivalent gain falls as the amplitude grows, an
error smaller than :func:`limit_cycle_amplitude` (where ``K`` equals the critical gain)
grows and a larger one decays: the describing-function prediction of a self-sustained
oscillation of that amplitude, at the frequency of the critical root.

numpy and scipy only; ``docs/studies.md`` derives it and compares it with the memory sweep.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from exoctl import _core
from exoctl import _validate as v

__all__ = [
    "MAX_COMPANION_ORDER",
    "MAX_GRID",
    "Critical",
    "companion",
    "critical_gain",
    "describing_gain",
    "first_memory",
    "gl_weights",
    "limit_cycle_amplitude",
    "loop_gain",
    "onset_memory",
    "simulate_linear",
    "spectral_radius",
    "surface_recursion",
]

FloatArray = NDArray[np.float64]


def _check(dt: float | None = None, **params: float) -> None:
    """AFOFTSMC's parameters (``lambda``, ``beta``, ``memory``, ...) judged by the core,
    and ``dt > 0``: a ConfigError naming the refused value, before a formula divides by
    ``beta - 1`` or ``c2`` or allocates a memory of 10⁹ weights."""
    if dt is not None:
        _core.steps_for(dt, dt)
    # At the paper's period: the ranges of these parameters do not depend on it (sigma's
    # would, and is left at its default).
    _core.check_controller("afoftsmc", params, 1e-3)


#: Largest companion matrix (:func:`companion`, :func:`spectral_radius`): ``L + 1`` at most
#: 2048, i.e. a 32 MiB matrix whose eigenvalues take seconds. The docs' radius table goes
#: to L = 300; a memory of 10**6 asked for a 7.3 TiB matrix. Longer memories:
#: :func:`critical_gain`, which needs no matrix.
MAX_COMPANION_ORDER = 2048
#: Most grid points of :func:`critical_gain` (its arrays are about 150 MB at the bound).
#: The grid is raised to ``16 (L + 1)``, so its weights may hold at most
#: ``MAX_GRID // 16`` = 131,072 values (L up to 131,071; the onset search stops at
#: 100,000 by default).
MAX_GRID = 1 << 21


def _gain(gain: float) -> float:
    """A loop gain: a finite real (a NaN made the eigenvalue solver raise LinAlgError)."""
    return v.real("gain", gain)


def _weights(weights: FloatArray, most: int, why: str, name: str = "weights") -> FloatArray:
    """`weights` as a 1-D float array of 1 to `most` finite values (`why`: the bound's
    reason, `name`: the argument, for the message), checked before anything is built
    from its length."""
    try:
        w = np.asarray(weights)
    except (TypeError, ValueError):
        raise v.config_error(
            f"{name} must be a 1-D array of numbers, got {v.shown(weights)}"
        ) from None
    if w.dtype.kind not in "iuf" or w.ndim != 1 or w.size == 0:
        raise v.config_error(
            f"{name} must be a non-empty 1-D array of real numbers (one per weight w_0..w_L, "
            f"see gl_weights), got shape {w.shape} of {w.dtype}"
        )
    if w.size > most:
        raise v.config_error(f"{name} has {w.size} values; at most {most} ({why})")
    w = w.astype(np.float64)
    if not np.isfinite(w).all():
        raise v.config_error(f"{name} must be finite")
    return w


def _samples(x: FloatArray, name: str) -> FloatArray:
    """`x` as a 1-D float array of 1 to the core's ``MAX_STEPS`` finite samples (a run's
    longest), checked before anything is built from its length."""
    try:
        a = np.asarray(x)
    except (TypeError, ValueError):
        raise v.config_error(f"{name} must be a 1-D array of numbers, got {v.shown(x)}") from None
    if a.dtype.kind not in "iuf" or a.ndim != 1 or a.size == 0:
        raise v.config_error(
            f"{name} must be a non-empty 1-D array of real numbers (one per step), got shape "
            f"{a.shape} of {a.dtype}"
        )
    if a.size > _core.MAX_STEPS:
        raise v.config_error(
            f"{name} has {a.size} samples; at most {_core.MAX_STEPS} (the core's MAX_STEPS)"
        )
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        i = int(np.flatnonzero(~np.isfinite(a))[0])
        raise v.config_error(f"{name} must be finite; {name}[{i}] is {float(a[i])!r}")
    return a


def _overflowed(what: str, where: str) -> OverflowError:
    """The error for a result beyond float64: an inf or NaN returned would read as data."""
    return OverflowError(
        f"{what} overflowed float64 ({where}): the loop diverges with these inputs; use "
        "fewer steps or a smaller gain (spectral_radius tells the growth per step)"
    )


def _loop(c1: float, dt: float) -> None:
    """`c1` in AFOFTSMC's range (the core's) and ``dt > 0``."""
    _check(dt, c1=c1)


def gl_weights(lam: float, memory: int) -> FloatArray:
    """Grünwald-Letnikov weights ``w_0..w_L`` of order ``lam``, as the core computes them.

    ``w_0 = 1``, ``w_j = w_{j-1} (j - 1 - lam) / j``; ``memory`` in the core's range
    (ConfigError otherwise).
    """
    _check(**{"lambda": lam, "memory": memory})
    j = np.arange(1, memory + 1, dtype=np.float64)
    return np.concatenate(([1.0], np.cumprod((j - 1.0 - lam) / j)))


def describing_gain(amplitude: float | FloatArray, beta: float) -> FloatArray:
    """Describing function of ``|x|^beta sgn x`` for ``x = A sin(theta)``.

    The fundamental of the output over ``A``: ``(2 / sqrt(pi)) Gamma(beta/2 + 1) /
    Gamma(beta/2 + 3/2) A^(beta - 1)`` (for ``beta = 1`` it is 1).

    ``amplitude`` must be finite and > 0 (``A^(beta - 1)`` is infinite at 0 for
    ``beta < 1``), ``beta`` finite and > 0 (the law is unbounded at 0 below that, and the
    Gamma function has poles); ConfigError otherwise.
    """
    beta = v.real("beta", beta, positive=True)
    try:
        a = np.asarray(amplitude)
    except (TypeError, ValueError):
        a = np.asarray(None)
    if a.dtype.kind not in "iuf" or not (np.isfinite(a).all() and (a > 0).all()):
        raise v.config_error(f"amplitude must be finite and > 0, got {v.shown(amplitude)}")
    n_beta = 2.0 / math.sqrt(math.pi) * math.gamma(beta / 2 + 1) / math.gamma(beta / 2 + 1.5)
    return np.asarray(n_beta * np.power(amplitude, beta - 1.0), dtype=np.float64)


def loop_gain(amplitude: float, *, c2: float, lam: float, beta: float, dt: float) -> float:
    """The linearised loop's gain ``K = n_beta A^(beta-1) c2 T^(1 - lambda)``."""
    return float(describing_gain(amplitude, beta)) * c2 * float(dt ** (1.0 - lam))


def companion(gain: float, weights: FloatArray, *, c1: float, dt: float) -> FloatArray:
    """Companion matrix of ``e(k+1) = (1 - c1 T) e(k) - K sum_j w_j e(k - j)``.

    The state is ``(e(k), e(k-1), ..., e(k-L))``; the first row holds the recursion,
    the subdiagonal shifts the window by one sample. At most
    :data:`MAX_COMPANION_ORDER` weights (ConfigError).
    """
    gain = _gain(gain)
    weights = _weights(weights, MAX_COMPANION_ORDER, "MAX_COMPANION_ORDER: an (L+1)^2 matrix")
    _loop(c1, dt)
    n = len(weights)
    a = np.zeros((n, n))
    a[0] = -gain * np.asarray(weights)
    a[0, 0] += 1.0 - c1 * dt
    a[np.arange(1, n), np.arange(n - 1)] = 1.0
    return a


def spectral_radius(gain: float, weights: FloatArray, *, c1: float, dt: float) -> float:
    """Largest eigenvalue modulus of :func:`companion`: the loop is stable iff it is < 1."""
    return float(np.abs(np.linalg.eigvals(companion(gain, weights, c1=c1, dt=dt))).max())


def simulate_linear(
    gain: float, weights: FloatArray, history: FloatArray, steps: int, *, c1: float, dt: float
) -> FloatArray:
    """Runs the linear recursion for ``steps`` steps from ``history`` (newest first).

    Returns ``e(1..steps)``; ``history`` is ``(e(0), e(-1), ..., e(-L))``, one value per
    weight. ``steps`` is 0 to the core's ``MAX_STEPS`` (a run's longest), the weights at
    most ``MAX_MEMORY + 1`` (the core's longest memory); ConfigError otherwise. An
    ``e`` beyond float64 is an OverflowError naming the step, not an inf returned.
    """
    gain = _gain(gain)
    steps = v.integer("steps", steps, minimum=0, maximum=_core.MAX_STEPS)
    w = _weights(weights, _core.MAX_MEMORY + 1, "the core's MAX_MEMORY + 1")
    _loop(c1, dt)
    h = _weights(history, _core.MAX_MEMORY + 1, "the core's MAX_MEMORY + 1", "history")
    if h.shape != w.shape:
        raise v.config_error(
            f"history must hold one value per weight, (e(0), ..., e(-L)): {w.size} values, "
            f"got {h.size}"
        )
    window = list(h)
    out = np.empty(steps)
    with np.errstate(over="ignore", invalid="ignore"):  # checked below, per step
        for k in range(steps):
            nxt = (1.0 - c1 * dt) * window[0] - gain * float(np.dot(w, window))
            if not math.isfinite(nxt):
                raise _overflowed("simulate_linear: e", f"at step {k + 1} of {steps}")
            window = [nxt, *window[:-1]]
            out[k] = nxt
    return out


def surface_recursion(
    e: FloatArray,
    r: FloatArray,
    *,
    c1: float,
    c2: float,
    lam: float,
    beta: float,
    memory: int,
    dt: float,
) -> FloatArray:
    """The right-hand side of the surface recursion for ``e(k+1)``, ``k = 0..len(e)-1``.

    ``e`` is one joint's position error ``e1(0..N-1)`` (history before 0 is zero, as in
    the core), ``r`` the reference term ``q_d(k+1) - q_d(k) - T qd_d(k)``, one value
    per sample of ``e``. Both are finite, 1 to the core's ``MAX_STEPS`` samples
    (ConfigError otherwise); a result beyond float64 is an OverflowError.
    """
    _check(dt, c1=c1, c2=c2, beta=beta, **{"lambda": lam, "memory": memory})
    e = _samples(e, "e")
    r = _samples(r, "r")
    if r.shape != e.shape:
        raise v.config_error(f"r must hold one value per sample of e: {e.size}, got {r.size}")
    with np.errstate(over="ignore", invalid="ignore"):  # checked below
        phi = np.abs(e) ** beta * np.sign(e)
        frac = np.convolve(phi, gl_weights(lam, memory))[: len(e)]
        out: FloatArray = (1.0 - c1 * dt) * e - c2 * dt ** (1.0 - lam) * frac + r
    if not np.isfinite(out).all():
        i = int(np.flatnonzero(~np.isfinite(out))[0])
        raise _overflowed("surface_recursion", f"at sample {i}")
    return out


@dataclass(frozen=True)
class Critical:
    """Where the linearised loop first loses stability as its gain grows.

    Attributes
    ----------
    gain : float
        The critical loop gain ``K_c`` (``inf`` if no root reaches the unit circle).
    omega : float
        The critical root's angle, rad per sample (``nan`` if none).
    """

    gain: float
    omega: float

    def frequency(self, dt: float) -> float:
        """The critical root's frequency, Hz."""
        return self.omega / (2.0 * math.pi * dt)


def critical_gain(weights: FloatArray, *, c1: float, dt: float, grid: int = 1 << 14) -> Critical:
    """The smallest positive ``K`` that puts a root of the recursion on the unit circle.

    ``z = exp(i w)`` is a root when ``K = (1 - c1 T - z) / W(w)`` with ``W(w) = sum_j w_j
    exp(-i j w)``; this finds the angles where its imaginary part changes sign on a grid
    of ``grid`` points over ``[0, pi]`` (``W`` by FFT) and refines each by bisection on
    the exact sum. ``grid`` is raised to at least ``16 (L + 1)`` so that ``W`` is resolved.

    ``grid`` is 1 to :data:`MAX_GRID`, the weights at most ``MAX_GRID // 16`` and not all
    zero (ConfigError otherwise).
    """
    from scipy.optimize import brentq

    grid = v.integer("grid", grid, minimum=1, maximum=MAX_GRID)
    w = _weights(weights, MAX_GRID // 16, "MAX_GRID // 16: the grid has 16 points per weight")
    if not np.any(w):
        # W(w) = 0 everywhere: K = (1 - c1 T - z) / W has no value; inf/nan came back.
        raise v.config_error(
            "weights are all zero, so the memory term vanishes and no gain moves a root; "
            "give GL weights (gl_weights) with at least one nonzero value"
        )
    _loop(c1, dt)
    a = 1.0 - c1 * dt
    n = max(grid, 16 * len(w))
    n_fft = 2 * n
    spectrum = np.fft.rfft(w, n_fft)[: n + 1]  # W(w) at w = pi m / n, m = 0..n
    omega = np.pi * np.arange(n + 1) / n
    with np.errstate(divide="ignore", invalid="ignore"):  # a zero of W: a pole, skipped
        k_of = (a - np.exp(1j * omega)) / spectrum
    j = np.arange(len(w))

    def im_k(om: float) -> float:
        return float(((a - np.exp(1j * om)) / np.dot(w, np.exp(-1j * j * om))).imag)

    def re_k(om: float) -> float:
        return float(((a - np.exp(1j * om)) / np.dot(w, np.exp(-1j * j * om))).real)

    im = k_of.imag
    crossings = np.nonzero((np.sign(im[:-1]) * np.sign(im[1:]) < 0) & (k_of.real[:-1] > 0))[0]
    # Refine the crossings in order of their estimated gain; a grid cell straddling a
    # zero of W (where K has a pole, not a crossing) fails the residual check below.
    order = crossings[np.argsort(k_of.real[crossings])]
    best = Critical(math.inf, math.nan)
    for m in order[:8]:
        if k_of.real[m] > 2.0 * best.gain:
            break
        root = float(brentq(im_k, float(omega[m]), float(omega[m + 1]), xtol=1e-15))
        gain = re_k(root)
        if 0.0 < gain < best.gain and abs(im_k(root)) <= 1e-9 * max(abs(gain), 1.0):
            best = Critical(gain, root)
    for m in (0, n):  # z = 1 and z = -1, where K is real by symmetry
        gain = float(k_of[m].real)
        if 0.0 < gain < best.gain:
            best = Critical(gain, float(omega[m]))
    return best


def limit_cycle_amplitude(
    memory: int, *, c1: float, c2: float, lam: float, beta: float, dt: float
) -> tuple[float, float]:
    """The describing-function limit cycle: its amplitude (rad) and frequency (Hz).

    The amplitude ``A`` at which the loop gain equals :func:`critical_gain`: errors
    smaller than ``A`` grow, larger ones decay. ``(0, nan)`` if the loop is stable at
    every gain.
    """
    _check(dt, c1=c1, c2=c2, beta=beta, **{"lambda": lam, "memory": memory})
    crit = critical_gain(gl_weights(lam, memory), c1=c1, dt=dt)
    if not math.isfinite(crit.gain):
        return 0.0, math.nan
    per_amplitude = crit.gain / (c2 * dt ** (1.0 - lam) * float(describing_gain(1.0, beta)))
    return per_amplitude ** (1.0 / (beta - 1.0)), crit.frequency(dt)


def onset_memory(
    amplitude: float,
    *,
    c1: float,
    c2: float,
    lam: float,
    beta: float,
    dt: float,
    max_memory: int = 100_000,
) -> int | None:
    """The shortest memory whose limit cycle is larger than ``amplitude``.

    Doubling then bisection over ``L`` in ``1..max_memory``, assuming the amplitude grows with ``L``
    (it does for ``lambda < -1``, where every added weight is positive and larger than
    the last); ``None`` if even ``max_memory`` stays below ``amplitude``. ``max_memory``
    is at most ``MAX_GRID // 16 - 1`` (:func:`critical_gain`'s bound).
    """

    _check(dt, c1=c1, c2=c2, beta=beta, **{"lambda": lam})
    # Each memory tried gets a critical_gain, whose weights are bounded.
    max_memory = v.integer("max_memory", max_memory, minimum=1, maximum=MAX_GRID // 16 - 1)

    def above(memory: int) -> bool:
        a, _ = limit_cycle_amplitude(memory, c1=c1, c2=c2, lam=lam, beta=beta, dt=dt)
        return a > amplitude

    return first_memory(above, max_memory)


def first_memory(above: Callable[[int], bool], max_memory: int) -> int | None:
    """The shortest ``L`` in ``1..max_memory`` with ``above(L)``, for a monotone predicate;
    ``None`` if ``above(max_memory)`` is false.

    Doubling first keeps the bisection away from memories far beyond the onset, whose
    evaluations (a critical gain, a simulation) cost more as ``L`` grows.
    """
    max_memory = v.integer("max_memory", max_memory, minimum=1)
    if above(1):
        return 1
    hi = 2
    while not above(hi):
        if hi >= max_memory:
            return None
        hi = min(2 * hi, max_memory)
    lo = hi // 2
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if above(mid):
            hi = mid
        else:
            lo = mid
    return hi
