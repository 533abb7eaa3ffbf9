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
    """
    n_beta = 2.0 / math.sqrt(math.pi) * math.gamma(beta / 2 + 1) / math.gamma(beta / 2 + 1.5)
    return np.asarray(n_beta * np.power(amplitude, beta - 1.0), dtype=np.float64)


def loop_gain(amplitude: float, *, c2: float, lam: float, beta: float, dt: float) -> float:
    """The linearised loop's gain ``K = n_beta A^(beta-1) c2 T^(1 - lambda)``."""
    return float(describing_gain(amplitude, beta)) * c2 * float(dt ** (1.0 - lam))


def companion(gain: float, weights: FloatArray, *, c1: float, dt: float) -> FloatArray:
    """Companion matrix of ``e(k+1) = (1 - c1 T) e(k) - K sum_j w_j e(k - j)``.

    The state is ``(e(k), e(k-1), ..., e(k-L))``; the first row holds the recursion,
    the subdiagonal shifts the window by one sample.
    """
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

    Returns ``e(1..steps)``; ``history`` is ``(e(0), e(-1), ..., e(-L))``.
    """
    w = np.asarray(weights)
    window = list(np.asarray(history, dtype=np.float64))
    out = np.empty(steps)
    for k in range(steps):
        nxt = (1.0 - c1 * dt) * window[0] - gain * float(np.dot(w, window))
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
    the core), ``r`` the reference term ``q_d(k+1) - q_d(k) - T qd_d(k)``.
    """
    _check(dt, c1=c1, c2=c2, beta=beta, **{"lambda": lam, "memory": memory})
    e = np.asarray(e, dtype=np.float64)
    phi = np.abs(e) ** beta * np.sign(e)
    frac = np.convolve(phi, gl_weights(lam, memory))[: len(e)]
    out: FloatArray = (1.0 - c1 * dt) * e - c2 * dt ** (1.0 - lam) * frac + np.asarray(r)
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
    """
    from scipy.optimize import brentq

    w = np.asarray(weights, dtype=np.float64)
    a = 1.0 - c1 * dt
    n = max(grid, 16 * len(w))
    n_fft = 2 * n
    spectrum = np.fft.rfft(w, n_fft)[: n + 1]  # W(w) at w = pi m / n, m = 0..n
    omega = np.pi * np.arange(n + 1) / n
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
    the last); ``None`` if even ``max_memory`` stays below ``amplitude``.
    """

    _check(dt, c1=c1, c2=c2, beta=beta, **{"lambda": lam})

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
