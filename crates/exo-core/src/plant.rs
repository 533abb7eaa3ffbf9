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
/// (errata item 15), with `k` the step index: read as time in seconds the baseline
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

    /// The names of the disturbance kinds, as scenario files spell them.
    pub const NAMES: [&'static str; 3] = ["none", "paper", "sin_time"];

    /// The disturbance called `name` (one of [`Disturbance::NAMES`]), validated;
    /// `frequency` is used by `sin_time` only, `amplitude` by all but `none`.
    ///
    /// # Errors
    /// [`Error::UnknownName`] for any other name, or the errors of [`Disturbance::validate`].
    pub fn from_name(name: &str, amplitude: f64, frequency: f64) -> Result<Self, Error> {
        let d = match name {
            "none" => Self::None,
            "paper" => Self::PaperSin { amplitude },
            "sin_time" => Self::TimeSin {
                amplitude,
                frequency,
            },
            _ => return Err(check::unknown("disturbance", name, &Self::NAMES)),
        };
        // Parameters a kind does not use are still checked: a scenario file with a
        // negative frequency is wrong whatever its kind.
        check::non_negative("amplitude", amplitude)?;
        check::non_negative("frequency", frequency)?;
        d.validate()?;
        Ok(d)
    }

    /// Its name in [`Disturbance::NAMES`].
    pub fn name(&self) -> &'static str {
        match self {
            Self::None => "none",
            Self::PaperSin { .. } => "paper",
            Self::TimeSin { .. } => "sin_time",
        }
    }

    /// # Errors
    /// [`Error::InvalidParam`] for a negative or non-finite amplitude or frequency.
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Self::None => Ok(()),
            Self::PaperSin { amplitude } => check::non_negative("amplitude", amplitude).map(|_| ()),
            Self::TimeSin {
                amplitude,
                frequency,
            } => {
                check::non_negative("amplitude", amplitude)?;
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

impl PlantKind {
    /// The names of the built-in plant kinds, as scenario files spell them.
    pub const NAMES: [&'static str; 2] = ["continuous", "discrete"];

    /// The kind called `name` (one of [`PlantKind::NAMES`]); `substeps` is used by the
    /// continuous plant only.
    ///
    /// # Errors
    /// [`Error::UnknownName`] for any other name; [`Error::InvalidParam`] for `substeps`
    /// outside `1..=MAX_SUBSTEPS`.
    pub fn from_name(name: &str, substeps: u32) -> Result<Self, Error> {
        let kind = match name {
            "continuous" => Self::Continuous { substeps },
            "discrete" => Self::Discrete,
            _ => return Err(check::unknown("plant", name, &Self::NAMES)),
        };
        kind.validate()?;
        Ok(kind)
    }

    /// Its name in [`PlantKind::NAMES`].
    pub fn name(&self) -> &'static str {
        match self {
            Self::Continuous { .. } => "continuous",
            Self::Discrete => "discrete",
        }
    }

    /// # Errors
    /// [`Error::InvalidParam`] for `substeps` outside `1..=MAX_SUBSTEPS`.
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Self::Continuous { substeps } if substeps == 0 || substeps > MAX_SUBSTEPS => {
                Err(Error::InvalidParam {
                    name: "substeps",
                    value: f64::from(substeps),
                    expected: "an integer in 1 ..= 100000 (MAX_SUBSTEPS)",
                })
            }
            _ => Ok(()),
        }
    }
}

impl Default for PlantKind {
    /// The continuous plant with [`DEFAULT_SUBSTEPS`] RK4 steps per period.
    fn default() -> Self {
        Self::Continuous {
            substeps: DEFAULT_SUBSTEPS,
        }
    }
}

/// The largest RK4 substep count a plant accepts: one period then costs about 10 ms, so a
/// run still answers Ctrl-C within a fraction of a second (the runner checks between
/// steps), and a typo such as `2**63` is refused instead of hanging.
pub const MAX_SUBSTEPS: u32 = 100_000;

/// RK4 steps per sampling period of the default plant.
///
/// Two, not one: replaying the paper's closed-loop torque sequences open loop, one step
/// per millisecond stays within 1e-9 rad of a converged integration for CSMC/FTSMC but
/// not for AFOFTSMC, whose nearly dead-beat first torque (530 N·m) excites the leg hardest
/// (about 1.4e-9 rad on the paper's reference); two steps divide RK4's error by 16.
/// Checked by `tests/model.rs::continuous_plant_accuracy` and `tests/test_plant.py`.
pub const DEFAULT_SUBSTEPS: u32 = 2;

/// The built-in physics, ready to step: the kind, the true leg and the sampling period.
///
/// Stateless: [`PlantModel::step`] maps `x(k)` to `x(k+1)`. [`BuiltinPlant`] wraps it in
/// the [`Plant`] interface the runner drives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlantModel {
    /// See [`PlantKind::Discrete`].
    Discrete(DiscreteModel),
    /// See [`PlantKind::Continuous`].
    Continuous(ContinuousPlant),
}

impl PlantModel {
    /// # Errors
    /// Leg or `dt` validation errors; `substeps` outside `1..=MAX_SUBSTEPS`.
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

/// What the runner drives: a leg (simulated, co-simulated or real) advanced one sampling
/// period at a time under a torque held over the period.
///
/// The runner calls [`Plant::reset`] once with `x(0)`, then [`Plant::step`] with the torque
/// applied at the joints during step `k` (control plus disturbance) for `k = 0, 1, …`; each
/// call returns `x(k+1)`. A plant that cannot go on (a co-simulator that failed, a Python
/// plant that raised) returns an error: the run stops there and keeps the steps before.
/// The runner itself checks every returned state for finiteness and the joint range.
pub trait Plant {
    /// The sampling period T the plant advances per step, s.
    fn dt(&self) -> f64;

    /// Sets the state to `x0` at step 0.
    ///
    /// # Errors
    /// A plant-specific failure (e.g. [`Error::PlantFailed`]).
    fn reset(&mut self, x0: &State) -> Result<(), Error>;

    /// Holds `tau` (N·m at the joints) over step `k` and returns `x(k+1)`.
    ///
    /// # Errors
    /// A plant-specific failure (e.g. [`Error::PlantFailed`]).
    fn step(&mut self, tau: &Vector2<f64>, k: usize) -> Result<State, Error>;
}

/// A [`PlantModel`] with its current state: the built-in plants as a [`Plant`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BuiltinPlant {
    model: PlantModel,
    x: State,
}

impl BuiltinPlant {
    /// The `kind` plant of `leg` at period `dt`, at rest at zero angles until reset.
    ///
    /// # Errors
    /// As [`PlantModel::new`].
    pub fn new(kind: PlantKind, leg: LegParams, dt: f64) -> Result<Self, Error> {
        Ok(Self::from_model(PlantModel::new(kind, leg, dt)?))
    }

    /// Wraps a model.
    pub fn from_model(model: PlantModel) -> Self {
        Self {
            model,
            x: State::default(),
        }
    }

    /// The physics it steps.
    pub fn model(&self) -> &PlantModel {
        &self.model
    }
}

impl Plant for BuiltinPlant {
    #[inline]
    fn dt(&self) -> f64 {
        self.model.dt()
    }

    fn reset(&mut self, x0: &State) -> Result<(), Error> {
        self.x = *x0;
        Ok(())
    }

    #[inline]
    fn step(&mut self, tau: &Vector2<f64>, _k: usize) -> Result<State, Error> {
        self.x = self.model.step(&self.x, tau);
        Ok(self.x)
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
        if substeps == 0 || substeps > MAX_SUBSTEPS {
            return Err(Error::InvalidParam {
                name: "substeps",
                value: f64::from(substeps),
                expected: "an integer in 1 ..= 100000 (MAX_SUBSTEPS)",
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
