"""exoctl.analysis: the surface recursion, its companion matrix and the critical gain."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import exoctl
from conftest import REPO
from exoctl import analysis

T = 1e-3
PAPER = {"c1": 10.0, "c2": 100.0, "lam": -1.7, "beta": 0.6, "dt": T}


def test_weights_are_the_cores() -> None:
    # The operator's weights as the controller uses them (exoctl.fractional_weights is
    # the core's gl_weights).
    w = analysis.gl_weights(-1.7, 50)
    assert w[0] == 1.0 and w[1] == pytest.approx(1.7)
    j = np.arange(1, 51)
    np.testing.assert_allclose(w[1:] / w[:-1], (j - 1 + 1.7) / j, rtol=1e-15)


def test_surface_recursion_is_the_controllers_closed_loop() -> None:
    # On the discrete plant (true = nominal model) without disturbance, the dead-beat
    # reaching law keeps s = 0 from step 1 on, so e1(k+1) is the recursion's right-hand
    # side to rounding: the derivation in docs/studies.md matches the code.
    sc = exoctl.Scenario.paper().replace(
        controller="afoftsmc",
        plant="discrete",
        disturbance=exoctl.DisturbanceSpec(amplitude=0.0),
    )
    p = exoctl.controller_defaults("afoftsmc")
    for memory in (1, 150):
        res = exoctl.simulate(sc.replace(params={"memory": memory}))
        e = res.q_ref - res.q
        for i in range(2):
            r = res.q_ref[i, 1:] - res.q_ref[i, :-1] - T * res.qd_ref[i, :-1]
            rhs = analysis.surface_recursion(
                e[i, :-1],
                r,
                c1=p["c1"][i],
                c2=p["c2"][i],
                lam=p["lambda"],
                beta=p["beta"],
                memory=memory,
                dt=T,
            )
            assert np.abs(e[i]).max() > 1e-4  # the loop is exercised, not at rest
            np.testing.assert_allclose(rhs[1:], e[i, 2:], rtol=0, atol=1e-14)


def test_companion_matrix_reproduces_the_recursion() -> None:
    rng = np.random.default_rng(3)
    for memory in (1, 7, 40):
        w = analysis.gl_weights(-1.7, memory)
        gain = 1e-3
        history = rng.standard_normal(memory + 1)
        steps = 60
        e = analysis.simulate_linear(gain, w, history, steps, c1=10.0, dt=T)
        a = analysis.companion(gain, w, c1=10.0, dt=T)
        x = history.copy()
        for k in range(steps):
            x = a @ x
            assert x[0] == pytest.approx(e[k], rel=1e-12, abs=1e-14)
        # And powers of the matrix: x(k) = A^k x(0).
        np.testing.assert_allclose(np.linalg.matrix_power(a, steps) @ history, x, rtol=1e-10)


def test_memory_one_closed_form() -> None:
    # L = 1: e(k+1) = (a - K) e(k) - 1.7 K e(k-1), roots of z^2 - (a - K) z + 1.7 K.
    w = analysis.gl_weights(-1.7, 1)
    a = 1.0 - 10.0 * T
    for gain in (1e-4, 0.05, 0.4, 0.7):
        roots = np.roots([1.0, -(a - gain), 1.7 * gain])
        want = float(np.abs(roots).max())
        assert analysis.spectral_radius(gain, w, c1=10.0, dt=T) == pytest.approx(want, rel=1e-12)
    # Complex roots have |z|^2 = 1.7 K, so the radius reaches 1 at K = 1/1.7 when the
    # discriminant (a - K)^2 - 6.8 K is negative there (it is: a ~ 0.99).
    crit = analysis.critical_gain(w, c1=10.0, dt=T)
    assert crit.gain == pytest.approx(1 / 1.7, rel=1e-9)
    assert math.cos(crit.omega) == pytest.approx((a - crit.gain) / 2, rel=1e-9)


def test_critical_gain_is_where_the_spectral_radius_reaches_one() -> None:
    for memory in (10, 60, 150):
        w = analysis.gl_weights(-1.7, memory)
        crit = analysis.critical_gain(w, c1=15.0, dt=T)
        assert analysis.spectral_radius(crit.gain, w, c1=15.0, dt=T) == pytest.approx(1, abs=1e-9)
        assert analysis.spectral_radius(0.9 * crit.gain, w, c1=15.0, dt=T) < 1
        assert analysis.spectral_radius(1.1 * crit.gain, w, c1=15.0, dt=T) > 1
        # Stable at every smaller gain, not only at 0.9 of it.
        for f in (1e-3, 0.1, 0.5, 0.99):
            assert analysis.spectral_radius(f * crit.gain, w, c1=15.0, dt=T) < 1


def test_describing_gain() -> None:
    # beta = 1 is the identity; otherwise the fundamental of |sin|^beta sgn(sin), by
    # quadrature.
    assert float(analysis.describing_gain(0.3, 1.0)) == pytest.approx(1.0)
    theta = np.linspace(0, 2 * np.pi, 200_000, endpoint=False)
    a = 2e-3
    y = np.abs(a * np.sin(theta)) ** 0.6 * np.sign(np.sin(theta))
    b1 = 2 * np.mean(y * np.sin(theta))  # (1/pi) of the integral over one period
    assert float(analysis.describing_gain(a, 0.6)) == pytest.approx(b1 / a, rel=1e-6)


def test_limit_cycle_grows_with_memory_and_onset_is_consistent() -> None:
    amps = [analysis.limit_cycle_amplitude(n, **PAPER)[0] for n in (50, 100, 150, 200)]
    assert amps == sorted(amps)
    onset = analysis.onset_memory(1e-3, **PAPER)
    assert onset is not None
    assert analysis.limit_cycle_amplitude(onset, **PAPER)[0] > 1e-3
    assert analysis.limit_cycle_amplitude(onset - 1, **PAPER)[0] <= 1e-3


def test_docs_quote_the_scripts_tables() -> None:
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "stability_memory.py")],
        capture_output=True,
        text=True,
        check=True,
        cwd=REPO,
    )
    doc = (REPO / "docs" / "studies.md").read_text(encoding="utf-8")
    tables = [t for t in proc.stdout.strip().split("\n\n") if t.startswith("|")]
    assert len(tables) == 4
    for table in tables:
        assert table in doc, "docs/studies.md is stale: rerun scripts/stability_memory.py"
    onset = next(line for line in tables[2].splitlines() if line.startswith("| either"))
    assert onset in doc


W10 = analysis.gl_weights(-1.7, 10)
H10 = np.zeros(11)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        # beta = 1 divided by beta - 1; c2 = 0 and dt = 0 divided by zero.
        (lambda: analysis.limit_cycle_amplitude(10, **{**PAPER, "beta": 1.0}), "`beta` = 1"),
        (lambda: analysis.limit_cycle_amplitude(10, **{**PAPER, "c2": 0.0}), "`c2` = 0"),
        (lambda: analysis.limit_cycle_amplitude(10, **{**PAPER, "dt": 0.0}), "`dt` = 0"),
        # beta outside (0, 1) gave numbers for a law the controller refuses.
        (lambda: analysis.limit_cycle_amplitude(10, **{**PAPER, "beta": 1.5}), "`beta` = 1.5"),
        (lambda: analysis.limit_cycle_amplitude(-1, **PAPER), "`memory` must be a non-negative"),
        # memory = 1.5 silently used weights up to L = 2.
        (lambda: analysis.gl_weights(-1.7, 1.5), "`memory` must be a non-negative integer"),
        (lambda: analysis.gl_weights(-1.7, 10**9), "invalid length of `memory`"),
        (lambda: analysis.gl_weights(math.nan, 3), "`lambda` = NaN"),
        (lambda: analysis.onset_memory(1e-3, **PAPER, max_memory=0), "max_memory must be >= 1"),
        (lambda: analysis.first_memory(lambda n: n > 1, 1.5), "max_memory must be an integer"),  # type: ignore[arg-type]
        # The hostile pass: a 7.3 TiB companion matrix, MemoryErrors, a LinAlgError, an
        # IndexError, a ValueError and "math domain error" became these messages.
        (
            lambda: analysis.spectral_radius(1, analysis.gl_weights(-1.7, 10**6), c1=15, dt=T),
            "weights has 1000001 values; at most 2048 (MAX_COMPANION_ORDER",
        ),
        (lambda: analysis.simulate_linear(1e-3, W10, H10, 10**12, c1=10, dt=T), "steps must be <="),
        (lambda: analysis.simulate_linear(1e-3, W10, H10, -1, c1=10, dt=T), "steps must be >= 0"),
        (
            lambda: analysis.simulate_linear(1e-3, W10, H10[:3], 5, c1=10, dt=T),
            "history must hold one value per weight",
        ),
        (lambda: analysis.critical_gain(W10, c1=15, dt=T, grid=10**12), "grid must be <= 2097152"),
        (lambda: analysis.critical_gain(W10, c1=15, dt=T, grid=0), "grid must be >= 1, got 0"),
        (
            lambda: analysis.critical_gain(np.ones(200_000), c1=15, dt=T),
            "weights has 200000 values; at most 131072",
        ),
        (lambda: analysis.spectral_radius(math.nan, W10, c1=15, dt=T), "gain must be finite"),
        (lambda: analysis.critical_gain([], c1=15, dt=T), "weights must be a non-empty 1-D"),
        (lambda: analysis.companion(0.1, [[1.0]], c1=15, dt=T), "weights must be a non-empty 1-D"),
        (lambda: analysis.spectral_radius(0.1, W10, c1=math.nan, dt=T), "`c1` = NaN"),
        (lambda: analysis.describing_gain(1, -5), "beta must be > 0, got -5.0"),
        (lambda: analysis.describing_gain(0.0, 0.5), "amplitude must be finite and > 0"),
        (
            lambda: analysis.onset_memory(1e-3, **PAPER, max_memory=10**6),
            "max_memory must be <= 131071",
        ),
    ],
)
def test_parameters_are_the_cores_ranges(call: object, message: str) -> None:
    with pytest.raises(exoctl.ConfigError, match=message.replace("(", r"\(")):
        call()  # type: ignore[operator]


def test_an_overflowing_linear_run_is_an_error_not_an_inf() -> None:
    w = analysis.gl_weights(-1.7, 10)
    with pytest.raises(OverflowError, match=r"overflowed float64 \(at step 1 of 100\)"):
        analysis.simulate_linear(1e308, w, np.ones(11), 100, c1=10, dt=1e-3)


def test_all_zero_weights_have_no_critical_gain() -> None:
    with pytest.raises(exoctl.ConfigError, match="weights are all zero"):
        analysis.critical_gain(np.zeros(5), c1=10, dt=1e-3)


def test_surface_recursion_checks_its_samples() -> None:
    kw = {"c1": 10.0, "c2": 1.0, "lam": 0.5, "beta": 0.5, "memory": 5, "dt": 1e-3}
    with pytest.raises(exoctl.ConfigError, match="r must hold one value per sample of e: 5"):
        analysis.surface_recursion(np.ones(5), np.ones(4), **kw)
    with pytest.raises(exoctl.ConfigError, match=r"e must be finite; e\[2\] is nan"):
        analysis.surface_recursion(np.array([0.0, 1.0, np.nan]), np.zeros(3), **kw)
    with pytest.raises(exoctl.ConfigError, match="at most 10000000"):
        # A view of 10^8 samples: refused from its length, before any work on it.
        analysis.surface_recursion(np.broadcast_to(0.0, (10**8,)), np.zeros(5), **kw)
    with pytest.raises(OverflowError, match="surface_recursion overflowed"):
        analysis.surface_recursion(np.full(3, 1e308), np.full(3, 1e308), **kw)
    out = analysis.surface_recursion(np.ones(3), np.zeros(3), **kw)
    assert out.shape == (3,) and np.isfinite(out).all()
