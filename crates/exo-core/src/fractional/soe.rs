//! A Grünwald–Letnikov operator whose per-step cost does not grow with its memory:
//! the exact recent window plus a sum-of-exponentials (SOE) compression of the older
//! weights.
//!
//! # The representation
//!
//! The GL weights have an exact Laplace-type integral form. With `g(t) = (eᵗ − 1)^λ`
//! and `j ≥ 1`:
//!
//! ```text
//! −1 < λ < 1:   w_j = −(sin πλ / π) ∫₀^∞ e^(−jt) g(t) dt                    (A)
//! −2 < λ ≤ −1:  w_j = 1 + (sin πλ / π) ∫₀^∞ (1 − e^(−jt)) g(t) dt            (B)
//! ```
//!
//! (A) is Euler's Beta integral `Γ(j−λ)/Γ(j+1) = B(j−λ, λ+1)/Γ(λ+1)` with `u = e^(−t)`;
//! (B) follows from (A) at order `λ + 1` because `(1 − z)^λ = (1 − z)^(λ+1) (1 − z)^(−1)`
//! makes `w_j(λ)` the running sum of `w_i(λ + 1)`. The densities have one sign, so every
//! coefficient below has one sign and nothing cancels.
//!
//! The integral is discretised by the trapezoidal rule in `s = ln t` with step `h`,
//! which converges like `e^(−π²/h)` for these integrands (analytic in the strip
//! `|Im s| < π/2`). A node `t_m` becomes the exponential `r_m^j` with `r_m = e^(−t_m)`.
//! Nodes with `t_m < t_c = τ/L` (τ = 10⁻³) vary by less than τ over the whole window,
//! so their (infinite, geometric) sum is folded into a cubic polynomial in `j` by
//! Taylor expansion; nodes with `t_m > 36/n₀` have `e^(−n₀ t_m) < 3·10⁻¹⁶` and are
//! dropped in (A) and folded into the constant in (B). So for `n₀ ≤ j ≤ L`
//!
//! ```text
//! ŵ_j = Σ_{q≤3} ρ_q u^q + Σ_m γ_m φ_m(u),   u = j − n₀,   φ_m(u) = r_m^u (A) or 1 − r_m^u (B)
//! ```
//!
//! with one exponential per step `h` of `ln t` over `[10⁻³/L, 36/n₀]`: about 5 per decade
//! of `L` for λ ≤ −0.9, up to 6.6 as λ → 1 (47 for `L = 10⁶`, `n₀ = 32`, λ = −1.7). The
//! step `h` shrinks from 0.45 (λ ≤ −0.9) to 0.35 (λ → 1), where the rule needs it, so
//! that the measured relative weight error `max |ŵ_j − w_j| / |w_j|` stays below about
//! 10⁻⁹ for every `−2 < λ < 1` and `L ≤ 10⁷` (`tests/soe.rs`). An input-independent
//! bound on the operator follows:
//! `|D̂ − D| ≤ max_j(|ŵ_j − w_j|/|w_j|) · h^(−λ) Σ_{j≥n₀} |w_j x_{k−j}|` plus rounding.
//!
//! # The recursion, and the finite memory
//!
//! Each `φ_m` and each power `u^q` is a state updated in O(1) per step. With
//! `E = L − n₀ + 1` tail samples, the sample `x_in = x(k − n₀)` entering the tail and
//! `x_out = x(k − L − 1)` leaving it (taken from a FIFO of the last `E` tail samples, so
//! the finite memory `L` is exact and not approximated):
//!
//! ```text
//! (A)  Y_m ← r_m Y_m + x_in − r_m^E x_out                       Y_m = Σ_u r_m^u x
//! (B)  Z_m ← r_m Z_m + (1 − r_m) Q₀ − (1 − r_m^E) x_out          Z_m = Σ_u (1 − r_m^u) x
//!      Q_q ← Σ_{i≤q} C(q,i) Q_i + [q = 0] x_in − E^q x_out       Q_q = Σ_u u^q x
//! ```
//!
//! (B) is written for `Z` directly (with the old `Q₀`) so that the constant and the
//! exponentials never cancel. States with `r_m` near 1 forget slowly, so rounding errors
//! of the removal would accumulate over very long runs. To bound them, a shadow copy of
//! every state restarts from zero every `E` steps and receives only the samples that
//! enter after its restart (no removal needed); after `E` steps it holds exactly the
//! current tail and replaces the main copy. The error then never depends on how long the
//! operator has run, at the cost of one extra multiply-add per state and step.
//!
//! Memory: `2 n₀ + E` samples per channel (the window written twice and the FIFO), i.e.
//! about half of [`GlOperator`](super::GlOperator)'s `2(L + 1)` samples plus `L + 1`
//! weights. Time: `O(n₀ + M)` per step, independent of `L`.

use alloc::boxed::Box;
use alloc::vec;
use alloc::vec::Vec;

use super::{MAX_MEMORY, dot, gl_weights};
use crate::control::{StateReader, StateWriter, tag};
use crate::error::{Error, check};
use crate::math::{exp, exp_m1, powf, sin_pi};
use crate::simd::{self, LANES, SoeCoefficients, SoeInput};

/// Default exact window `n₀`: lags `0..n₀` use the exact weights.
pub const DEFAULT_SOE_WINDOW: usize = 32;

/// `τ`: nodes with `t < τ/L` are folded into the polynomial.
const TAU: f64 = 1e-3;
/// `n₀ t` beyond which `e^(−n₀ t)` is negligible.
const CUTOFF: f64 = 36.0;
/// Polynomial degree of the folded small-`t` nodes (the next term is below 10⁻¹⁰).
const DEGREE: usize = 3;

/// Trapezoidal step in `ln t`: small enough for a relative weight error near 10⁻⁹
/// (the rule's error grows with λ + 2, see the module docs).
fn step_for(lambda: f64) -> f64 {
    (0.45 - 0.1 * (lambda + 0.9) / 1.9).clamp(0.35, 0.45)
}

/// Which kernel the exponential states carry (module docs, (A) and (B)).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Form {
    /// `−1 < λ < 1`: `φ(u) = r^u`.
    Decay,
    /// `−2 < λ ≤ −1`: `φ(u) = 1 − r^u`.
    Complement,
}

/// The compressed tail kernel.
#[derive(Debug, Clone)]
struct Fit {
    form: Form,
    /// `ρ_q`, polynomial in `u = j − n₀`.
    poly: [f64; DEGREE + 1],
    /// `t_m`.
    nodes: Box<[f64]>,
    /// `γ_m`.
    gamma: Box<[f64]>,
}

impl Fit {
    fn new(lambda: f64, n0: usize, memory: usize) -> Self {
        let h = step_for(lambda);
        let t_c = TAU / memory as f64;
        let t_up = CUTOFF / n0 as f64;
        let g = |t: f64| powf(exp_m1(t), lambda);
        let (form, k) = if lambda > -1.0 {
            (Form::Decay, -sin_pi(lambda) / core::f64::consts::PI)
        } else {
            (Form::Complement, sin_pi(lambda) / core::f64::consts::PI)
        };

        // Folded small nodes t_i = t_c e^(−ih), i ≥ 1: S_p = h Σ_i t_i^(p+1) g(t_i), with
        // g(t) = t^λ (1 + λt/2 + (λ/24 + λ²/8) t² + O(t³)) and Σ_i t_i^a = t_c^a / (e^(ha) − 1).
        let geo = |a: f64| powf(t_c, a) / exp_m1(h * a);
        let (c1, c2) = (lambda / 2.0, lambda / 24.0 + lambda * lambda / 8.0);
        let small = |p: usize| {
            let a = p as f64 + 1.0 + lambda;
            h * (geo(a) + c1 * geo(a + 1.0) + c2 * geo(a + 2.0))
        };
        // e^(−jt) = Σ_p (−jt)^p / p!  (A);  1 − e^(−jt) = −Σ_{p≥1} (−jt)^p / p!  (B).
        let mut poly_j = [0.0; DEGREE + 1];
        let mut fact = 1.0;
        for (p, c) in poly_j.iter_mut().enumerate() {
            if p > 0 {
                fact *= p as f64;
            }
            let sign = if p % 2 == 0 { 1.0 } else { -1.0 };
            *c = match form {
                Form::Decay => k * small(p) * sign / fact,
                Form::Complement if p == 0 => 1.0,
                Form::Complement => -k * small(p) * sign / fact,
            };
        }

        // Mid nodes t_c ≤ t_m ≤ t_up: the exponential states.
        let mut nodes = Vec::new();
        let mut gamma = Vec::new();
        let mut m = 0u32;
        // Integer λ (K = 0): the tail weights are the polynomial alone (1 or 0).
        let mut t = t_c;
        while k != 0.0 && t <= t_up {
            let c = k * h * t * g(t);
            // c e^(−jt) = (c e^(−n₀t)) r^u;  c (1 − e^(−jt)) = c (1 − e^(−n₀t)) + c e^(−n₀t) (1 − r^u).
            let head = exp(-(n0 as f64) * t);
            if form == Form::Complement {
                poly_j[0] += c * -exp_m1(-(n0 as f64) * t);
            }
            nodes.push(t);
            gamma.push(c * head);
            m += 1;
            t = t_c * exp(h * f64::from(m));
        }
        // Large nodes (B only): only their constant part survives for j ≥ n₀.
        if form == Form::Complement && k != 0.0 {
            loop {
                let t = t_c * exp(h * f64::from(m));
                let c = k * h * t * g(t);
                if t > 50.0 || c <= 1e-20 * poly_j[0].abs() {
                    break;
                }
                poly_j[0] += c;
                m += 1;
            }
        }

        // Shift to u = j − n₀: ρ_q = Σ_{p≥q} poly_j[p] C(p, q) n₀^(p−q).
        let n0f = n0 as f64;
        let mut poly = [0.0; DEGREE + 1];
        for (q, rho) in poly.iter_mut().enumerate() {
            for (p, &c) in poly_j.iter().enumerate().skip(q) {
                *rho += c * binomial(p, q) * powi(n0f, p - q);
            }
        }
        Self {
            form,
            poly,
            nodes: nodes.into_boxed_slice(),
            gamma: gamma.into_boxed_slice(),
        }
    }

    /// `ŵ_{n₀+u}`.
    fn weight(&self, u: usize) -> f64 {
        let uf = u as f64;
        let mut w = 0.0;
        for &c in self.poly.iter().rev() {
            w = w * uf + c;
        }
        for (&t, &g) in self.nodes.iter().zip(self.gamma.iter()) {
            w += g * match self.form {
                Form::Decay => exp(-uf * t),
                Form::Complement => -exp_m1(-uf * t),
            };
        }
        w
    }
}

fn binomial(n: usize, k: usize) -> f64 {
    (0..k).fold(1.0, |acc, i| acc * (n - i) as f64 / (i + 1) as f64)
}

fn powi(x: f64, n: usize) -> f64 {
    (0..n).fold(1.0, |acc, _| acc * x)
}

/// The recursion's per-state constants, shared by every channel.
#[derive(Debug, Clone)]
struct Coefficients {
    /// `r_m`.
    rate: Box<[f64]>,
    /// Factor of the entering value: 1 (A) or `1 − r_m` (B).
    enter: Box<[f64]>,
    /// Factor of the leaving sample: `r_m^E` (A) or `1 − r_m^E` (B).
    leave: Box<[f64]>,
    /// `γ_m`.
    gamma: Box<[f64]>,
    /// `E^q`, `q = 0..=3`.
    e_pow: [f64; DEGREE + 1],
}

/// The running sums of one copy (main or shadow), all channels.
#[derive(Debug, Clone)]
struct States<const C: usize> {
    /// Exponential states, channel-major: channel `c` at `c M .. (c + 1) M`.
    exp: Box<[f64]>,
    /// Polynomial moments `Q_q` per channel.
    moments: [[f64; DEGREE + 1]; C],
}

impl<const C: usize> States<C> {
    fn zeros(m: usize) -> Self {
        Self {
            exp: vec![0.0; C * m].into_boxed_slice(),
            moments: [[0.0; DEGREE + 1]; C],
        }
    }

    fn clear(&mut self) {
        self.exp.fill(0.0);
        self.moments = [[0.0; DEGREE + 1]; C];
    }

    fn save(&self, w: &mut StateWriter<'_>) {
        w.values(&self.exp);
        for m in &self.moments {
            w.values(m);
        }
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        self.exp.copy_from_slice(r.values(self.exp.len())?);
        for m in &mut self.moments {
            *m = r.array()?;
        }
        Ok(())
    }
}

/// A `C`-channel GL operator of memory `L` with O(1)-in-`L` steps: the exact window of
/// the `n₀` newest samples plus a sum-of-exponentials compression of the weights
/// `n₀..=L` (module docs). Allocation-free after construction.
///
/// Same interface and semantics as [`GlOperator`](super::GlOperator): zero history,
/// `push` returns `D^λ f(k)`, `replace_latest` is O(1).
#[derive(Debug, Clone)]
pub struct SoeOperator<const C: usize> {
    lambda: f64,
    memory: usize,
    scale: f64,
    /// Exact weights `w_0..w_{n₀−1}`.
    window_weights: Box<[f64]>,
    /// Channel `c`'s window ring, written twice: `ring[2 n₀ c .. 2 n₀ (c + 1)]`.
    ring: Box<[f64]>,
    head: usize,
    fit: Fit,
    coef: Coefficients,
    /// Tail samples waiting to leave at lag `L + 1`, channel `c` at `c E .. (c + 1) E`.
    fifo: Box<[f64]>,
    fifo_pos: usize,
    main: States<C>,
    shadow: States<C>,
    /// Steps since the shadow copy restarted; it takes over at `E`.
    epoch: usize,
    value: [f64; C],
}

impl<const C: usize> SoeOperator<C> {
    /// An operator of order `lambda` (−2 < λ < 1), memory `memory` (`L`) and step `h`,
    /// with the default exact window [`DEFAULT_SOE_WINDOW`].
    ///
    /// # Errors
    /// As [`SoeOperator::with_window`].
    pub fn new(lambda: f64, memory: usize, h: f64) -> Result<Self, Error> {
        Self::with_window(lambda, memory, h, DEFAULT_SOE_WINDOW)
    }

    /// An operator whose `window` newest samples (lags `0..window`) use the exact weights.
    /// When `memory < window` the operator is exact and has no exponentials.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] unless `−2 < lambda < 1` and `h > 0` (finite);
    /// [`Error::InvalidLength`] for `memory` outside `1..=MAX_MEMORY` or `window == 0`.
    pub fn with_window(lambda: f64, memory: usize, h: f64, window: usize) -> Result<Self, Error> {
        check::positive("h", h)?;
        check_soe_order(lambda)?;
        if memory == 0 || memory > MAX_MEMORY {
            return Err(Error::InvalidLength {
                name: "memory",
                len: memory,
                expected: "1 ..= 10^7 samples",
            });
        }
        if window == 0 {
            return Err(Error::InvalidLength {
                name: "window",
                len: 0,
                expected: "at least 1 sample",
            });
        }
        let n0 = window.min(memory + 1);
        let tail = memory + 1 - n0;
        let fit = if tail == 0 {
            Fit {
                form: Form::Decay,
                poly: [0.0; DEGREE + 1],
                nodes: Box::new([]),
                gamma: Box::new([]),
            }
        } else {
            Fit::new(lambda, n0, memory)
        };
        let e = tail as f64;
        // Padded with inert states (all coefficients 0) to a multiple of the SIMD lanes.
        let padded = fit.nodes.len().div_ceil(LANES) * LANES;
        let pad = |v: Vec<f64>| -> Box<[f64]> {
            let mut v = v;
            v.resize(padded, 0.0);
            v.into_boxed_slice()
        };
        let coef = Coefficients {
            rate: pad(fit.nodes.iter().map(|&t| exp(-t)).collect()),
            enter: pad(fit
                .nodes
                .iter()
                .map(|&t| match fit.form {
                    Form::Decay => 1.0,
                    Form::Complement => -exp_m1(-t),
                })
                .collect()),
            leave: pad(fit
                .nodes
                .iter()
                .map(|&t| match fit.form {
                    Form::Decay => exp(-e * t),
                    Form::Complement => -exp_m1(-e * t),
                })
                .collect()),
            gamma: pad(fit.gamma.to_vec()),
            e_pow: core::array::from_fn(|q| powi(e, q)),
        };
        let m = padded;
        Ok(Self {
            lambda,
            memory,
            scale: powf(h, -lambda),
            window_weights: gl_weights(lambda, n0 - 1)?,
            ring: vec![0.0; 2 * n0 * C].into_boxed_slice(),
            head: 0,
            fit,
            coef,
            fifo: vec![0.0; tail * C].into_boxed_slice(),
            fifo_pos: 0,
            main: States::zeros(m),
            shadow: States::zeros(m),
            epoch: 0,
            value: [0.0; C],
        })
    }

    /// The order λ.
    pub fn order(&self) -> f64 {
        self.lambda
    }

    /// The memory length `L`.
    pub fn memory(&self) -> usize {
        self.memory
    }

    /// The number `n₀` of newest samples weighted exactly.
    pub fn window(&self) -> usize {
        self.window_weights.len()
    }

    /// The number of exponentials `M`.
    pub fn exponentials(&self) -> usize {
        self.fit.nodes.len()
    }

    /// `h^(−λ)`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The operator's value after the latest `push`.
    pub fn value(&self) -> [f64; C] {
        self.value
    }

    /// The weight the operator gives lag `j` (without `h^(−λ)`): exact below the window,
    /// the compressed `ŵ_j` from `n₀` to `L`, zero beyond.
    pub fn weight(&self, j: usize) -> f64 {
        let n0 = self.window();
        if j < n0 {
            self.window_weights[j]
        } else if j <= self.memory {
            self.fit.weight(j - n0)
        } else {
            0.0
        }
    }

    /// `max |ŵ_j − w_j| / |w_j|` over every lag of the compressed tail (0 if there is
    /// none). O(L·M): a diagnostic, not for the control loop. Lags with `w_j = 0` (integer
    /// λ) count their absolute error.
    pub fn max_weight_error(&self) -> f64 {
        let n0 = self.window();
        if self.memory < n0 {
            return 0.0;
        }
        let exact = match gl_weights(self.lambda, self.memory) {
            Ok(w) => w,
            Err(_) => return f64::NAN,
        };
        (n0..=self.memory)
            .map(|j| {
                let d = (self.fit.weight(j - n0) - exact[j]).abs();
                if exact[j] == 0.0 {
                    d
                } else {
                    d / exact[j].abs()
                }
            })
            .fold(0.0, f64::max)
    }

    /// Clears the history to zero.
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.fifo.fill(0.0);
        self.main.clear();
        self.shadow.clear();
        self.head = 0;
        self.fifo_pos = 0;
        self.epoch = 0;
        self.value = [0.0; C];
    }

    /// Appends the history (positions, value, the window ring, the FIFO, both copies of
    /// the running sums) to `w`, with the layout it needs: memory, window, the order λ the
    /// exponentials were fitted for and their padded number.
    pub fn save(&self, w: &mut StateWriter<'_>) {
        let n0 = self.window_weights.len();
        w.counter(tag::GL_SOE);
        w.index(self.memory);
        w.index(n0);
        w.counter(self.lambda.to_bits());
        w.index(self.coef.rate.len());
        w.index(self.head);
        w.index(self.fifo_pos);
        w.index(self.epoch);
        w.values(&self.value);
        for c in 0..C {
            w.values(&self.ring[2 * n0 * c..][..n0]);
        }
        w.values(&self.fifo);
        self.main.save(w);
        self.shadow.save(w);
    }

    /// Reads back what [`SoeOperator::save`] wrote, from an operator of the same order,
    /// memory and window.
    ///
    /// # Errors
    /// [`Error::InvalidState`] or [`Error::InvalidParam`] if it does not fit; the
    /// history may then be partly overwritten (`Snapshot::restore` resets it).
    pub fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        let n0 = self.window_weights.len();
        // The FIFO's length E; positions in it stay below max(E, 1) (0 when it is empty).
        let e = (self.fifo.len() / C).max(1);
        r.expect(tag::KERNEL, tag::GL_SOE)?;
        r.expect("SOE memory (samples)", self.memory as u64)?;
        r.expect("SOE exact window (samples)", n0 as u64)?;
        r.expect("SOE order lambda (f64 bits)", self.lambda.to_bits())?;
        r.expect("SOE exponentials (padded)", self.coef.rate.len() as u64)?;
        self.head = r.index("SOE ring head (must be below)", n0)?;
        self.fifo_pos = r.index("SOE FIFO position (must be below)", e)?;
        self.epoch = r.index("SOE shadow epoch (must be below)", e)?;
        self.value = r.array()?;
        for c in 0..C {
            let ring = &mut self.ring[2 * n0 * c..][..2 * n0];
            let saved = r.values(n0)?;
            ring[..n0].copy_from_slice(saved);
            ring[n0..].copy_from_slice(saved);
        }
        self.fifo.copy_from_slice(r.values(self.fifo.len())?);
        self.main.load(r)?;
        self.shadow.load(r)
    }

    /// Appends sample `x` (time step k) and returns `D^λ f(k)`. O(n₀ + M), no allocation.
    pub fn push(&mut self, x: [f64; C]) -> [f64; C] {
        let n0 = self.window_weights.len();
        self.head = if self.head == 0 {
            n0 - 1
        } else {
            self.head - 1
        };
        let mut x_in = [0.0; C];
        for (c, (&v, old)) in x.iter().zip(x_in.iter_mut()).enumerate() {
            let ring = &mut self.ring[2 * n0 * c..][..2 * n0];
            // The slot at the new head holds the sample that now reaches lag n₀.
            *old = ring[self.head];
            ring[self.head] = v;
            ring[self.head + n0] = v;
        }
        let tail = if self.fifo.is_empty() {
            [0.0; C]
        } else {
            self.advance_tail(x_in)
        };
        let windows: [&[f64]; C] =
            core::array::from_fn(|c| &self.ring[2 * n0 * c + self.head..][..n0]);
        let exact = dot(&self.window_weights, windows);
        self.value = core::array::from_fn(|c| self.scale * (exact[c] + tail[c]));
        self.value
    }

    /// Replaces the newest sample by `x` and returns the corrected value. O(1): the newest
    /// sample is in the exact window, with weight `w_0 = 1`.
    pub fn replace_latest(&mut self, x: [f64; C]) -> [f64; C] {
        let n0 = self.window_weights.len();
        for (c, &v) in x.iter().enumerate() {
            let ring = &mut self.ring[2 * n0 * c..][..2 * n0];
            self.value[c] += self.scale * (v - ring[self.head]);
            ring[self.head] = v;
            ring[self.head + n0] = v;
        }
        self.value
    }

    /// Moves `x_in` into the tail, `x_out` out of it, updates both state copies and
    /// returns the tail sums (without `h^(−λ)`).
    fn advance_tail(&mut self, x_in: [f64; C]) -> [f64; C] {
        let e = self.fifo.len() / C;
        let m = self.coef.rate.len();
        let mut x_out = [0.0; C];
        for c in 0..C {
            let slot = &mut self.fifo[c * e + self.fifo_pos];
            x_out[c] = *slot;
            *slot = x_in[c];
        }
        self.fifo_pos = if self.fifo_pos + 1 == e {
            0
        } else {
            self.fifo_pos + 1
        };

        let coef = &self.coef;
        let form = self.fit.form;
        let mut input = [SoeInput {
            enter: 0.0,
            enter_shadow: 0.0,
            leave: 0.0,
        }; C];
        for c in 0..C {
            let (qm, qs) = (self.main.moments[c], self.shadow.moments[c]);
            // (A) feeds x_in into every exponential, (B) the old Q₀.
            input[c] = SoeInput {
                enter: if form == Form::Decay { x_in[c] } else { qm[0] },
                enter_shadow: if form == Form::Decay { x_in[c] } else { qs[0] },
                leave: x_out[c],
            };
            self.main.moments[c] = advance_moments(&qm, x_in[c], x_out[c], &coef.e_pow);
            self.shadow.moments[c] = advance_moments(&qs, x_in[c], 0.0, &coef.e_pow);
        }
        let k = SoeCoefficients {
            rate: &coef.rate,
            enter: &coef.enter,
            leave: &coef.leave,
            gamma: &coef.gamma,
        };
        let exps: [f64; C] = if C == 2 {
            // Both channels in one fused, vectorised pass (update and weighted sum).
            let (y0, y1) = self.main.exp.split_at_mut(m);
            let (s0, s1) = self.shadow.exp.split_at_mut(m);
            let d = simd::soe_step(k, [y0, y1], [s0, s1], [input[0], input[C - 1]]);
            core::array::from_fn(|c| d[c])
        } else {
            // The same operations in the same order, one channel at a time.
            for (c, i) in input.iter().enumerate() {
                let main = &mut self.main.exp[c * m..][..m];
                let shadow = &mut self.shadow.exp[c * m..][..m];
                for ((((y, sh), &r), &a), &b) in main
                    .iter_mut()
                    .zip(shadow.iter_mut())
                    .zip(k.rate)
                    .zip(k.enter)
                    .zip(k.leave)
                {
                    *y = (r * *y + a * i.enter) - b * i.leave;
                    *sh = r * *sh + a * i.enter_shadow;
                }
            }
            core::array::from_fn(|c| simd::dot1(k.gamma, &self.main.exp[c * m..][..m]))
        };

        self.epoch += 1;
        if self.epoch == e {
            // The shadow now holds exactly the current tail, without the rounding residue
            // of any removal: it takes over and restarts.
            core::mem::swap(&mut self.main, &mut self.shadow);
            self.shadow.clear();
            self.epoch = 0;
        }

        let poly = &self.fit.poly;
        core::array::from_fn(|c| {
            let q = &self.main.moments[c];
            let e = if self.epoch == 0 {
                // Just swapped: the weighted sum must come from the new main states.
                simd::dot1(k.gamma, &self.main.exp[c * m..][..m])
            } else {
                exps[c]
            };
            e + (((poly[3] * q[3] + poly[2] * q[2]) + poly[1] * q[1]) + poly[0] * q[0])
        })
    }
}

/// `Q_q ← Σ_{i≤q} C(q,i) Q_i + [q = 0] x_in − E^q x_out`, from the old values.
#[inline]
fn advance_moments(
    q: &[f64; DEGREE + 1],
    x_in: f64,
    x_out: f64,
    e_pow: &[f64; DEGREE + 1],
) -> [f64; DEGREE + 1] {
    [
        q[0] + x_in - x_out,
        q[1] + q[0] - e_pow[1] * x_out,
        q[2] + 2.0 * q[1] + q[0] - e_pow[2] * x_out,
        q[3] + 3.0 * q[2] + 3.0 * q[1] + q[0] - e_pow[3] * x_out,
    ]
}

/// The orders the sum-of-exponentials kernel handles: `−2 < λ < 1` (finite).
///
/// # Errors
/// [`Error::InvalidParam`] (`lambda`) otherwise.
pub fn check_soe_order(lambda: f64) -> Result<(), Error> {
    if lambda.is_finite() && lambda > -2.0 && lambda < 1.0 {
        Ok(())
    } else {
        Err(Error::InvalidParam {
            name: "lambda",
            value: lambda,
            expected: "-2 < lambda < 1 for the sum-of-exponentials kernel",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fractional::GlOperator;

    /// The moments `Q_q = Σ_u u^q y_u` of the samples `y_u` that entered the tail `u`
    /// steps ago (`u < E`), kept by the binomial shift, against the sums themselves
    /// (integer samples: every value is exact, so the comparison is too).
    #[test]
    fn moments_follow_the_binomial_shift() {
        const E: usize = 7;
        let e_pow: [f64; DEGREE + 1] = core::array::from_fn(|q| powi(E as f64, q));
        let mut window = [0.0f64; E]; // window[u]: the sample that entered u steps ago
        let mut q = [0.0; DEGREE + 1];
        for k in 0..40 {
            let x_in = ((k * 37) % 11) as f64 - 5.0;
            let x_out = window[E - 1];
            window.rotate_right(1);
            window[0] = x_in;
            q = advance_moments(&q, x_in, x_out, &e_pow);
            for (degree, &got) in q.iter().enumerate() {
                let want: f64 = window
                    .iter()
                    .enumerate()
                    .map(|(u, &y)| powi(u as f64, degree) * y)
                    .sum();
                assert_eq!(got, want, "step {k}, Q_{degree}");
            }
        }
    }

    #[test]
    fn short_memory_is_exact() {
        let mut a = SoeOperator::<2>::new(-1.7, 20, 1e-3).unwrap();
        let mut b = GlOperator::<2>::new(-1.7, 20, 1e-3).unwrap();
        assert_eq!(a.exponentials(), 0);
        assert_eq!(a.window(), 21);
        for k in 0..100 {
            let x = [(k as f64 * 0.1).sin(), k as f64];
            assert_eq!(a.push(x), b.push(x));
        }
    }

    #[test]
    fn weights_are_close_for_the_paper_order() {
        let op = SoeOperator::<1>::new(-1.7, 3000, 1e-3).unwrap();
        assert!(op.exponentials() > 10 && op.exponentials() < 40);
        let e = op.max_weight_error();
        assert!(e < 1e-9, "{e}");
        assert_eq!(op.weight(3001), 0.0);
    }

    #[test]
    fn rejects_bad_configuration() {
        assert!(SoeOperator::<1>::new(-2.0, 100, 1e-3).is_err());
        assert!(SoeOperator::<1>::new(1.0, 100, 1e-3).is_err());
        assert!(SoeOperator::<1>::new(f64::NAN, 100, 1e-3).is_err());
        assert!(SoeOperator::<1>::new(0.5, 0, 1e-3).is_err());
        assert!(SoeOperator::<1>::new(0.5, MAX_MEMORY + 1, 1e-3).is_err());
        assert!(SoeOperator::<1>::new(0.5, 100, 0.0).is_err());
        assert!(SoeOperator::<1>::with_window(0.5, 100, 1e-3, 0).is_err());
    }

    #[test]
    fn integer_orders_are_exact() {
        // λ = −1: every weight is 1; λ = 0: every weight beyond w_0 is 0.
        for lambda in [-1.0, 0.0] {
            let op = SoeOperator::<1>::new(lambda, 5000, 1e-3).unwrap();
            assert!(op.max_weight_error() < 1e-12, "λ={lambda}");
        }
    }
}
