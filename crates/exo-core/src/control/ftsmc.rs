//! Discrete fast terminal SMC, eqs. (51)–(52) (paper ref. [27]).
//!
//! Surface (52): `s_f(k) = c1 ∘ e(k) + ė(k) + c2 ∘ |e(k)|^α sgn e(k)`.
//!
//! Law (51) as printed ends with `− C_fc2 |s_f|^α sgn s_f`, a term that does not follow
//! from (52) and makes the reaching law anti-stable (errata item 12). Two laws are offered:
//! - [`FtsmcLaw::Consistent`] (default): derived from (52) by requiring Gao's reaching law
//!   `s_f(k+1) = (1 − q_c T) s_f(k) − ε_c T sgn(s_f(k))` on the nominal model. The
//!   terminal term at k+1 is known at step k because `e(k+1) = q_d(k+1) − q_k − T q̇_k`
//!   does not depend on the torque.
//! - [`FtsmcLaw::Literal`]: eq. (51) as printed (with `sgn(s_f)` for its `sgn(s)`).

use nalgebra::Vector2;

use super::{
    ControlOutput, Controller, Snapshot, StateReader, StateWriter, check_inputs, gao_reaching_law,
    non_negative2, positive2, reaching_rate2, scale, torque_for,
};
use crate::discrete::DiscreteModel;
use crate::error::{Error, check};
use crate::leg::{LegParams, State};
use crate::math::spow;

/// Which FTSMC control law to use; see the module docs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FtsmcLaw {
    /// Derived from surface (52) with Gao's reaching law.
    #[default]
    Consistent,
    /// Eq. (51) exactly as printed.
    Literal,
}

/// FTSMC parameters; defaults are the paper's where it gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FtsmcParams {
    /// Linear slopes `c_fc1` (paper: `[15, 10]`).
    pub c1: [f64; 2],
    /// Terminal gains `c_fc2` (paper: `[0.05, 0.05]`).
    pub c2: [f64; 2],
    /// Terminal exponent α, in (0, 1). **Not given in the paper** (errata item 11); the
    /// default 3/5 is AFOFTSMC's β, the exponent with the same role in its surface.
    pub alpha: f64,
    /// Reaching rates `q_c`; not given, default 0.6 as for CSMC (see [`super::CsmcParams::q_c`]).
    pub q_c: [f64; 2],
    /// Switching gains `ε_c` (paper: `[0.01, 0.01]`, as for CSMC).
    pub eps: [f64; 2],
    /// Control law variant.
    pub law: FtsmcLaw,
}

impl Default for FtsmcParams {
    fn default() -> Self {
        Self {
            c1: [15.0, 10.0],
            c2: [0.05, 0.05],
            alpha: 3.0 / 5.0,
            q_c: [0.6, 0.6],
            eps: [0.01, 0.01],
            law: FtsmcLaw::Consistent,
        }
    }
}

impl FtsmcParams {
    /// # Errors
    /// [`Error::InvalidParam`] naming the offending field.
    pub fn validate(&self, dt: f64) -> Result<(), Error> {
        positive2("c1", self.c1)?;
        positive2("c2", self.c2)?;
        check::open_unit("alpha", self.alpha)?;
        reaching_rate2("q_c", self.q_c, dt)?;
        non_negative2("eps", self.eps)
    }
}

/// The FTSMC controller.
#[derive(Debug, Clone)]
pub struct Ftsmc {
    p: FtsmcParams,
    model: DiscreteModel,
}

impl Ftsmc {
    /// # Errors
    /// Parameter, leg or `dt` validation errors.
    pub fn new(p: FtsmcParams, nominal: LegParams, dt: f64) -> Result<Self, Error> {
        let model = DiscreteModel::new(nominal, dt)?;
        p.validate(dt)?;
        Ok(Self { p, model })
    }

    /// The parameters.
    pub fn params(&self) -> &FtsmcParams {
        &self.p
    }

    fn terminal(&self, e: &Vector2<f64>) -> Vector2<f64> {
        Vector2::new(
            self.p.c2[0] * spow(e[0], self.p.alpha),
            self.p.c2[1] * spow(e[1], self.p.alpha),
        )
    }
}

impl Controller for Ftsmc {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        check_inputs(x, x_ref, x_ref_next)?;
        let t = self.model.dt();
        let e = x_ref.q - x.q;
        let s = scale(&self.p.c1, &e) + (x_ref.qd - x.qd) + self.terminal(&e);
        let gao = gao_reaching_law(&s, &self.p.q_c, &self.p.eps, t);
        let a = self.model.affine(x);
        let target = match self.p.law {
            FtsmcLaw::Consistent => gao - self.terminal(&(x_ref_next.q - a.f.q)),
            FtsmcLaw::Literal => {
                gao + Vector2::new(
                    self.p.c2[0] * spow(s[0], self.p.alpha),
                    self.p.c2[1] * spow(s[1], self.p.alpha),
                )
            }
        };
        Ok(ControlOutput {
            tau: torque_for(&a, &self.p.c1, x_ref_next, &target),
            s,
        })
    }

    fn reset(&mut self) {}
}

/// No state beyond the tag: the law is a function of the current sample.
impl Snapshot for Ftsmc {
    fn save(&self, w: &mut StateWriter<'_>) {
        w.counter(super::tag::FTSMC);
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        r.expect(super::tag::CONTROLLER, super::tag::FTSMC)
    }
}
