//! Plants: what the controller drives. Each advances the true leg by one sampling period
//! under a torque held constant over the period (zero-order hold).

use nalgebra::Vector2;

use crate::discrete::DiscreteModel;
use crate::error::{Error, check};
use crate::leg::{Dynamics, LegParams, State};
use crate::math::sin;

/// An external disturbance torque added to the control torque at the joints.
///
/// Eq. (53) gives `ξ(k) = [5 sin k, −5 sin k]` N·m. It is applied here as a joint torque
/// (NOTES item 15), with `k` the step index: read as time in seconds the baseline
/// controllers drift far beyond Table 1.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Disturbance {
    /// No disturbance.
    #[default]
    None,
    /// `[A sin k, −A sin k]` with `k` the step index (paper: A = 5 N·m).
    PaperSin {
        /// Amplitude A, N·m.
        amplitude: f64,
    },
    /// `[A sin(2π f t), −A sin(2π f t)]` with `t = k T`.
    TimeSin {
        /// Amplitude A, N·m.
        amplitude: f64,
        /// Frequency f, Hz.
        frequency: f64,
    },
}

impl Disturbance {
    /// The paper's disturbance, eq. (53).
    pub const PAPER: Self = Self::PaperSin { amplitude: 5.0 };

    /// # Errors
    /// [`Error::InvalidParam`] for a non-finite amplitude or a negative or non-finite
    /// frequency.
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Self::None => Ok(()),
            Self::PaperSin { amplitude } => check::finite("amplitude", amplitude).map(|_| ()),
            Self::TimeSin {
                amplitude,
                frequency,
            } => {
                check::finite("amplitude", amplitude)?;
                check::non_negative("frequency", frequency).map(|_| ())
            }
        }
    }

    /// The disturbance torque at step `k` (time `k dt`).
    #[inline]
    pub fn at(&self, k: usize, dt: f64) -> Vector2<f64> {
        let v = match *self {
            Self::None => 0.0,
            Self::PaperSin { amplitude } => amplitude * sin(k as f64),
            Self::TimeSin {
                amplitude,
                frequency,
            } => amplitude * sin(2.0 * core::f64::consts::PI * frequency * k as f64 * dt),
        };
        Vector2::new(v, -v)
    }
}

/// Which plant a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantKind {
    /// The discrete model itself, `x(k+1) = f + b u`.
    Discrete,
    /// The continuous dynamics integrated by RK4 with `substeps` steps per period.
    Continuous {
        /// RK4 steps per sampling period, ≥ 1.
        substeps: u32,
    },
}

impl Default for PlantKind {
    /// The continuous plant with [`DEFAULT_SUBSTEPS`] RK4 steps per period.
    fn default() -> Self {
        Self::Continuous {
            substeps: DEFAULT_SUBSTEPS,
        }
    }
}

/// RK4 steps per sampling period of the default plant.
///
/// Two, not one: replaying the paper's closed-loop torque sequences open loop, one step
/// per millisecond stays within 1e-9 rad of a converged integration for CSMC/FTSMC but
/// not for AFOFTSMC, whose nearly dead-beat first torque (530 N·m) excites the leg hardest
/// (about 1.4e-9 rad on the paper's reference); two steps divide RK4's error by 16.
/// Checked by `tests/model.rs::continuous_plant_accuracy` and `tests/test_plant.py`.
pub const DEFAULT_SUBSTEPS: u32 = 2;

/// A plant ready to run: the kind, the true leg and the sampling period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Plant {
    /// See [`PlantKind::Discrete`].
    Discrete(DiscreteModel),
    /// See [`PlantKind::Continuous`].
    Continuous(ContinuousPlant),
}

impl Plant {
    /// # Errors
    /// Leg or `dt` validation errors; `substeps == 0`.
    pub fn new(kind: PlantKind, leg: LegParams, dt: f64) -> Result<Self, Error> {
        Ok(match kind {
            PlantKind::Discrete => Self::Discrete(DiscreteModel::new(leg, dt)?),
            PlantKind::Continuous { substeps } => {
                Self::Continuous(ContinuousPlant::new(leg, dt, substeps)?)
            }
        })
    }

    /// Advances one sampling period under torque `tau` (control plus disturbance).
    #[inline]
    pub fn step(&self, x: &State, tau: &Vector2<f64>) -> State {
        match self {
            Self::Discrete(m) => m.step(x, tau),
            Self::Continuous(p) => p.step(x, tau),
        }
    }

    /// The sampling period, s.
    pub fn dt(&self) -> f64 {
        match self {
            Self::Discrete(m) => m.dt(),
            Self::Continuous(p) => p.dt,
        }
    }

    /// Open loop: from `x0`, one period under each torque in turn; `out[k]` is the state
    /// after `torques[k]`, i.e. x(k+1).
    ///
    /// # Errors
    /// [`Error::InvalidLength`] unless `out` and `torques` have the same length.
    pub fn integrate(
        &self,
        x0: State,
        torques: &[Vector2<f64>],
        out: &mut [State],
    ) -> Result<(), Error> {
        if out.len() != torques.len() {
            return Err(Error::InvalidLength {
                name: "out",
                len: out.len(),
                expected: "the number of torques",
            });
        }
        let mut x = x0;
        for (u, slot) in torques.iter().zip(out.iter_mut()) {
            x = self.step(&x, u);
            *slot = x;
        }
        Ok(())
    }
}

/// The continuous model of eq. (3), classical RK4 under zero-order-hold torque.
///
/// `substeps` RK4 steps per period; [`DEFAULT_SUBSTEPS`] meets 1e-9 rad over the paper's
/// 3 s runs (see its docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContinuousPlant {
    leg: LegParams,
    dynamics: Dynamics,
    dt: f64,
    substeps: u32,
}

impl ContinuousPlant {
    /// # Errors
    /// Leg or `dt` validation errors; [`Error::InvalidParam`] for `substeps == 0`.
    pub fn new(leg: LegParams, dt: f64, substeps: u32) -> Result<Self, Error> {
        leg.validate()?;
        check::positive("dt", dt)?;
        if substeps == 0 {
            return Err(Error::InvalidParam {
                name: "substeps",
                value: 0.0,
                expected: "an integer >= 1",
            });
        }
        Ok(Self {
            leg,
            dynamics: Dynamics::new(&leg),
            dt,
            substeps,
        })
    }

    /// The true leg.
    pub fn leg(&self) -> &LegParams {
        &self.leg
    }

    /// Advances one period `dt` under constant torque `tau`.
    pub fn step(&self, x: &State, tau: &Vector2<f64>) -> State {
        let h = self.dt / f64::from(self.substeps);
        let mut s = *x;
        for _ in 0..self.substeps {
            s = self.rk4(&s, tau, h);
        }
        s
    }

    #[inline]
    fn rk4(&self, x: &State, tau: &Vector2<f64>, h: f64) -> State {
        let f = |q: &Vector2<f64>, qd: &Vector2<f64>| self.dynamics.forward(q, qd, tau);
        let (q, v) = (x.q, x.qd);
        let a1 = f(&q, &v);
        let (q2, v2) = (q + v * (0.5 * h), v + a1 * (0.5 * h));
        let a2 = f(&q2, &v2);
        let (q3, v3) = (q + v2 * (0.5 * h), v + a2 * (0.5 * h));
        let a3 = f(&q3, &v3);
        let (q4, v4) = (q + v3 * h, v + a3 * h);
        let a4 = f(&q4, &v4);
        State {
            q: q + (v + (v2 + v3) * 2.0 + v4) * (h / 6.0),
            qd: v + (a1 + (a2 + a3) * 2.0 + a4) * (h / 6.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_disturbance_uses_step_index() {
        let d = Disturbance::PAPER.at(3, 1e-3);
        assert!((d[0] - 5.0 * 3f64.sin()).abs() < 1e-15 && d[1] == -d[0]);
        assert_eq!(Disturbance::None.at(7, 1e-3), Vector2::zeros());
        let t = Disturbance::TimeSin {
            amplitude: 2.0,
            frequency: 1.0,
        }
        .at(250, 1e-3);
        assert!((t[0] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_zero_substeps() {
        assert!(ContinuousPlant::new(LegParams::paper_subject(), 1e-3, 0).is_err());
        assert!(
            Disturbance::TimeSin {
                amplitude: 1.0,
                frequency: -1.0
            }
            .validate()
            .is_err()
        );
    }
}
