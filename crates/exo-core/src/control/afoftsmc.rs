//! The paper's adaptive fractional-order fast terminal SMC, eqs. (15)–(21).
//!
//! Surface (15): `s(k) = c1 ∘ e1(k) + e2(k) + c2 ∘ D^λ[|e1(k)|^β sgn e1(k)]`, with the
//! Grünwald–Letnikov operator of finite memory `L` (eq. 13).
//!
//! Reaching law (19): `s(k+1) = P Q s(k) − T P Φ |s(k)|^α sgn s(k)` with
//! `P_i = 1 − exp(−(s_i/ε)^{2m})`, `Q_i = 1 − σ_i T`, `Φ_i = δ |s_i|`.
//!
//! With the paper's ε = 500 and m = 2, `P_i ≈ (s_i/500)^4` is practically zero for the
//! sliding variables that occur, so the law is nearly dead-beat (`s(k+1) ≈ 0`) and σ, δ
//! and α hardly act (errata item 9). That is what the printed parameters do; exoctl
//! implements them as printed. `(s/ε)^{2m}` is taken as `|s/ε|^{2m}` so that a real `m`
//! is allowed.

use nalgebra::Vector2;

use super::{
    ControlOutput, Controller, Snapshot, StateReader, StateWriter, check_inputs, positive2,
    reaching_rate2, scale, tag, torque_for,
};
use crate::discrete::DiscreteModel;
use crate::error::{Error, check};
use crate::fractional::{Fractional, FractionalKernel, MAX_MEMORY};
use crate::leg::{LegParams, State};
use crate::math::{Power, exp_m1, sgn, spow};

/// At which step the equivalent control evaluates the fractional term (errata item 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FractionalAt {
    /// `D^λ` at k+1, from the predicted `e1(k+1) = q_d(k+1) − q_k − T q̇_k`, which does not
    /// depend on the torque. On the nominal model the closed loop then obeys reaching
    /// law (19) exactly, which is what the paper's stability proof (eq. 22) assumes.
    /// The prediction is replaced by the measured error at the next step.
    #[default]
    Next,
    /// `D^λ` at k, as eqs. (17)–(18) are printed; the closed loop then obeys (19) plus
    /// `c2 (D^λ(k+1) − D^λ(k))`.
    Current,
}

/// AFOFTSMC parameters. Defaults are the paper's Section 3.4 values where it gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AfoftsmcParams {
    /// Linear slopes `c_1i` (paper: `[15, 10]`).
    pub c1: [f64; 2],
    /// Fractional gains `c_2i` (paper: `[100, 100]`).
    pub c2: [f64; 2],
    /// Fractional order λ (paper: −1.7, an integral of order 1.7).
    pub lambda: f64,
    /// Terminal exponent β = q_β/p_β in (0, 1) (paper: 3/5).
    pub beta: f64,
    /// Adaptation width ε of `P` (paper: 500).
    pub eps: f64,
    /// Adaptation exponent m of `P` (paper: 2).
    pub m: f64,
    /// Gain δ of `Φ = δ|s|` (paper: 160).
    pub delta: f64,
    /// Reaching rates σ_i of `Q = 1 − σT` (paper: `[0.6, 0.6]`).
    pub sigma: [f64; 2],
    /// Reaching exponent α in (0, 1) (paper: 0.5).
    pub alpha: f64,
    /// GL memory length `L` in samples. **Not given in the paper** (errata item 6).
    ///
    /// With λ = −1.7 the weights grow like `j^0.7`, so the oldest samples weigh most and
    /// `L` sets how strongly the fractional term acts. The default, 100 samples (0.1 s),
    /// is what the rule in `scripts/sweep_memory.py` picks on the paper's scenario: the
    /// longest memory of its grid whose late tracking error stays within 10× that of
    /// L = 1. From about 150 samples on the 1.7-order integral makes the slow error loop
    /// oscillate with growing amplitude; full memory (3000 samples, the whole run, where
    /// (13) equals (11)) leaves knee errors near 0.1 rad. `docs/paper-gaps.md` has the
    /// numbers and the rule's limits.
    pub memory: usize,
    /// Step of the fractional term in the equivalent control.
    pub fractional_at: FractionalAt,
    /// Kernel of the GL operator. [`FractionalKernel::Exact`] (default) is the paper's
    /// sum, O(L) per step; [`FractionalKernel::Soe`] keeps the newest 32 samples exact and
    /// compresses the older weights into 5 to 7 exponentials per decade of `L`, O(1) in
    /// `L` per step and within about 10⁻⁹ relative of the exact weights (needs
    /// −2 < λ < 1). For long memories only: at the default `L = 100` it is not faster.
    pub fractional_kernel: FractionalKernel,
}

impl Default for AfoftsmcParams {
    fn default() -> Self {
        Self {
            c1: [15.0, 10.0],
            c2: [100.0, 100.0],
            lambda: -1.7,
            beta: 3.0 / 5.0,
            eps: 500.0,
            m: 2.0,
            delta: 160.0,
            sigma: [0.6, 0.6],
            alpha: 0.5,
            memory: 100,
            fractional_at: FractionalAt::Next,
            fractional_kernel: FractionalKernel::Exact,
        }
    }
}

impl AfoftsmcParams {
    /// β from the paper's odd-integer ratio `q_β / p_β`.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] unless both are odd and `0 < q < p`.
    pub fn beta_from_odd_ratio(q: u32, p: u32) -> Result<f64, Error> {
        if q % 2 == 1 && p % 2 == 1 && q < p {
            Ok(f64::from(q) / f64::from(p))
        } else {
            Err(Error::InvalidParam {
                name: "beta",
                value: f64::from(q) / f64::from(p),
                expected: "q/p with q, p odd positive integers and q < p",
            })
        }
    }

    /// # Errors
    /// [`Error::InvalidParam`] or [`Error::InvalidLength`] naming the offending field.
    pub fn validate(&self, dt: f64) -> Result<(), Error> {
        positive2("c1", self.c1)?;
        positive2("c2", self.c2)?;
        check::finite("lambda", self.lambda)?;
        check::open_unit("beta", self.beta)?;
        check::positive("eps", self.eps)?;
        check::positive("m", self.m)?;
        check::positive("delta", self.delta)?;
        reaching_rate2("sigma", self.sigma, dt)?;
        check::open_unit("alpha", self.alpha)?;
        if self.memory == 0 || self.memory > MAX_MEMORY {
            return Err(Error::InvalidLength {
                name: "memory",
                len: self.memory,
                expected: "1 ..= 10^7 samples",
            });
        }
        Ok(())
    }
}

/// The AFOFTSMC controller. Its fractional memory is allocated in [`Afoftsmc::new`].
#[derive(Debug, Clone)]
pub struct Afoftsmc {
    p: AfoftsmcParams,
    model: DiscreteModel,
    gl: Fractional<2>,
    /// True when the newest GL sample is a prediction awaiting its measured value.
    predicted: bool,
    /// `x^(2m)` and `x^α`, prepared once.
    pow_2m: Power,
    pow_alpha: Power,
}

impl Afoftsmc {
    /// # Errors
    /// Parameter, leg or `dt` validation errors.
    pub fn new(p: AfoftsmcParams, nominal: LegParams, dt: f64) -> Result<Self, Error> {
        let model = DiscreteModel::new(nominal, dt)?;
        p.validate(dt)?;
        let gl = Fractional::new(p.fractional_kernel, p.lambda, p.memory, dt)?;
        Ok(Self {
            p,
            model,
            gl,
            predicted: false,
            pow_2m: Power::new(2.0 * p.m),
            pow_alpha: Power::new(p.alpha),
        })
    }

    /// The parameters.
    pub fn params(&self) -> &AfoftsmcParams {
        &self.p
    }

    /// The GL operator (read-only), e.g. to inspect its weights.
    pub fn fractional(&self) -> &Fractional<2> {
        &self.gl
    }

    fn terminal(&self, e: &Vector2<f64>) -> [f64; 2] {
        [spow(e[0], self.p.beta), spow(e[1], self.p.beta)]
    }

    /// The reaching law (19): the desired `s(k+1)` given `s(k)`.
    pub fn reaching_law(&self, s: &Vector2<f64>) -> Vector2<f64> {
        let t = self.model.dt();
        Vector2::from_fn(|i, _| {
            let si = s[i];
            let p = -exp_m1(-self.pow_2m.of((si / self.p.eps).abs()));
            let q = 1.0 - self.p.sigma[i] * t;
            let phi = self.p.delta * si.abs();
            p * q * si - t * p * phi * self.pow_alpha.of(si.abs()) * sgn(si)
        })
    }
}

impl Controller for Afoftsmc {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        check_inputs(x, x_ref, x_ref_next)?;
        // Checked inputs are within ±MAX_SAMPLE, so what enters the memory is finite.
        let e1 = x_ref.q - x.q;
        let a = self.model.affine(x);
        let e1_next = match self.p.fractional_at {
            FractionalAt::Current => None,
            FractionalAt::Next => Some(x_ref_next.q - a.f.q),
        };
        let phi = self.terminal(&e1);
        let d_now = if self.predicted {
            self.gl.replace_latest(phi)
        } else {
            self.gl.push(phi)
        };
        let s =
            scale(&self.p.c1, &e1) + (x_ref.qd - x.qd) + scale(&self.p.c2, &Vector2::from(d_now));
        let desired = self.reaching_law(&s);
        let d_used = match e1_next {
            None => d_now,
            Some(e) => {
                self.predicted = true;
                self.gl.push(self.terminal(&e))
            }
        };
        let target = desired - scale(&self.p.c2, &Vector2::from(d_used));
        Ok(ControlOutput {
            tau: torque_for(&a, &self.p.c1, x_ref_next, &target),
            s,
        })
    }

    fn reset(&mut self) {
        self.gl.reset();
        self.predicted = false;
    }
}

/// The prediction flag and the fractional operator's memory. The adaptation (`P`, `Q`,
/// `Φ` of eq. 19) is a function of the current `s` and holds no state.
impl Snapshot for Afoftsmc {
    fn save(&self, w: &mut StateWriter<'_>) {
        w.counter(tag::AFOFTSMC);
        w.counter(u64::from(self.predicted));
        self.gl.save(w);
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        r.expect(tag::CONTROLLER, tag::AFOFTSMC)?;
        // With the fractional term at k there is never a pending prediction.
        let flags = match self.p.fractional_at {
            FractionalAt::Next => 2,
            FractionalAt::Current => 1,
        };
        let predicted = r.index("AFOFTSMC prediction flag", flags)? == 1;
        self.gl.load(r)?;
        self.predicted = predicted;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beta_odd_ratio() {
        assert_eq!(AfoftsmcParams::beta_from_odd_ratio(3, 5).unwrap(), 0.6);
        assert!(AfoftsmcParams::beta_from_odd_ratio(2, 5).is_err());
        assert!(AfoftsmcParams::beta_from_odd_ratio(5, 3).is_err());
    }

    #[test]
    fn paper_adaptation_is_nearly_dead_beat() {
        // errata item 9: with ε = 500, m = 2 the desired s(k+1) is ~ (s/500)^4 s.
        let c = Afoftsmc::new(AfoftsmcParams::default(), LegParams::paper_subject(), 1e-3).unwrap();
        let s = Vector2::new(1.0, -5.0);
        let d = c.reaching_law(&s);
        assert!(d[0].abs() < 1e-10 && d[1].abs() < 1e-7);
        assert!(d[1] < 0.0);
    }

    #[test]
    fn reaching_law_19_by_hand_with_active_adaptation() {
        // With ε = 0.1, m = 1 the adaptation P is far from 0, so every term of (19) acts.
        let p = AfoftsmcParams {
            eps: 0.1,
            m: 1.0,
            delta: 160.0,
            sigma: [0.6, 30.0],
            alpha: 0.5,
            ..Default::default()
        };
        let c = Afoftsmc::new(p, LegParams::paper_subject(), 1e-3).unwrap();
        let s = Vector2::new(0.05, -0.2);
        let got = c.reaching_law(&s);
        // s = 0.05:  P = 1 − e^{−0.25}, Q = 1 − 0.0006, Φ = 8, |s|^α = √0.05.
        let p0 = 1.0 - (-0.25f64).exp();
        let want0 = p0 * 0.9994 * 0.05 - 1e-3 * p0 * 8.0 * 0.05f64.sqrt();
        // s = −0.2:  P = 1 − e^{−4}, Q = 1 − 0.03, Φ = 32, sgn = −1.
        let p1 = 1.0 - (-4.0f64).exp();
        let want1 = p1 * 0.97 * -0.2 + 1e-3 * p1 * 32.0 * 0.2f64.sqrt();
        assert!((got[0] - want0).abs() < 1e-15, "{} vs {want0}", got[0]);
        assert!((got[1] - want1).abs() < 1e-15, "{} vs {want1}", got[1]);
    }

    #[test]
    fn rejects_bad_parameters() {
        let leg = LegParams::paper_subject();
        let bad = [
            AfoftsmcParams {
                alpha: 1.0,
                ..Default::default()
            },
            AfoftsmcParams {
                beta: 0.0,
                ..Default::default()
            },
            AfoftsmcParams {
                memory: 0,
                ..Default::default()
            },
            AfoftsmcParams {
                sigma: [0.6, 2000.0],
                ..Default::default()
            },
            AfoftsmcParams {
                eps: -1.0,
                ..Default::default()
            },
            AfoftsmcParams {
                lambda: f64::NAN,
                ..Default::default()
            },
        ];
        for p in bad {
            assert!(Afoftsmc::new(p, leg, 1e-3).is_err(), "{p:?}");
        }
    }
}
