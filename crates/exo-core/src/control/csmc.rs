//! Conventional discrete SMC with Gao's reaching law, eqs. (49)–(50) (paper ref. [26]).
//!
//! `s_c(k) = c ∘ e(k) + ė(k)`, and the torque makes the nominal model obey
//! `s_c(k+1) = (1 − q_c T) s_c(k) − ε_c T sgn(s_c(k))`.

use super::{
    ControlOutput, Controller, Snapshot, StateReader, StateWriter, check_inputs, gao_reaching_law,
    non_negative2, positive2, reaching_rate2, scale, torque_for,
};
use crate::discrete::DiscreteModel;
use crate::error::Error;
use crate::leg::{LegParams, State};

/// CSMC parameters; defaults are the paper's where it gives them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CsmcParams {
    /// Surface slopes `c_c` (paper: `[15, 10]`).
    pub c: [f64; 2],
    /// Reaching rates `q_c`, 1/s. **Not given in the paper** (errata item 11); the default
    /// 0.6 is AFOFTSMC's σ, which has the same place (`1 − σT`) in its reaching law, so
    /// the comparison is between surfaces and not between reaching speeds.
    pub q_c: [f64; 2],
    /// Switching gains `ε_c` (paper: `[0.01, 0.01]`).
    pub eps: [f64; 2],
}

impl Default for CsmcParams {
    fn default() -> Self {
        Self {
            c: [15.0, 10.0],
            q_c: [0.6, 0.6],
            eps: [0.01, 0.01],
        }
    }
}

impl CsmcParams {
    /// # Errors
    /// [`Error::InvalidParam`] naming the offending field.
    pub fn validate(&self, dt: f64) -> Result<(), Error> {
        positive2("c", self.c)?;
        reaching_rate2("q_c", self.q_c, dt)?;
        non_negative2("eps", self.eps)
    }
}

/// The CSMC controller.
#[derive(Debug, Clone)]
pub struct Csmc {
    p: CsmcParams,
    model: DiscreteModel,
}

impl Csmc {
    /// # Errors
    /// Parameter, leg or `dt` validation errors.
    pub fn new(p: CsmcParams, nominal: LegParams, dt: f64) -> Result<Self, Error> {
        let model = DiscreteModel::new(nominal, dt)?;
        p.validate(dt)?;
        Ok(Self { p, model })
    }

    /// The parameters.
    pub fn params(&self) -> &CsmcParams {
        &self.p
    }
}

impl Controller for Csmc {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        check_inputs(x, x_ref, x_ref_next)?;
        let t = self.model.dt();
        let s = scale(&self.p.c, &(x_ref.q - x.q)) + (x_ref.qd - x.qd);
        let desired = gao_reaching_law(&s, &self.p.q_c, &self.p.eps, t);
        let a = self.model.affine(x);
        Ok(ControlOutput {
            tau: torque_for(&a, &self.p.c, x_ref_next, &desired),
            s,
        })
    }

    fn reset(&mut self) {}
}

/// No state beyond the tag: the law is a function of the current sample.
impl Snapshot for Csmc {
    fn save(&self, w: &mut StateWriter<'_>) {
        w.counter(super::tag::CSMC);
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        r.expect(super::tag::CONTROLLER, super::tag::CSMC)
    }
}
