//! Plants: what the controller drives. Each advances the true leg by one sampling period
//! under a torque held constant over the period (zero-order hold).

use alloc::sync::Arc;

use nalgebra::Vector2;

use crate::discrete::DiscreteModel;
use crate::error::{Error, check};
use crate::leg::{Dynamics, LegParams, State};
use crate::math::{sin, tanh};

/// An external disturbance torque added to the control torque at the joints.
///
/// Eq. (53) gives `ξ(k) = [5 sin k, −5 sin k]` N·m. It is applied here as a joint torque
/// (errata item 15), with `k` the step index: read as time in seconds the baseline
/// controllers drift far beyond Table 1.
#[derive(Debug, Clone, PartialEq, Default)]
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
    /// Given samples `ξ(k)`, one per step (a recorded or generated disturbance); a run
    /// must not have more steps than samples ([`crate::sim::Job::new`] checks).
    Table(Arc<[Vector2<f64>]>),
}

impl Disturbance {
    /// The paper's disturbance, eq. (53).
    pub const PAPER: Self = Self::PaperSin { amplitude: 5.0 };

    /// The names of the disturbance kinds, as scenario files spell them.
    pub const NAMES: [&'static str; 4] = ["none", "paper", "sin_time", "table"];

    /// The disturbance called `name` (one of [`Disturbance::NAMES`]), validated;
    /// `frequency` is used by `sin_time` only, `amplitude` by all but `none`.
    ///
    /// # Errors
    /// [`Error::UnknownName`] for any other name; [`Error::InvalidSetting`] for `table` (its
    /// samples come from [`Disturbance::table`]); or the errors of [`Disturbance::validate`].
    pub fn from_name(name: &str, amplitude: f64, frequency: f64) -> Result<Self, Error> {
        let d = match name {
            "none" => Self::None,
            "paper" => Self::PaperSin { amplitude },
            "sin_time" => Self::TimeSin {
                amplitude,
                frequency,
            },
            "table" => {
                return Err(Error::InvalidSetting {
                    name: "disturbance",
                    expected: "samples for a `table` disturbance (Disturbance::table)",
                });
            }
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
            Self::Table(_) => "table",
        }
    }

    /// A [`Disturbance::Table`] of the samples `[hip, knee]` per step, validated.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] (`disturbance`) for a non-finite sample.
    pub fn table(samples: Arc<[Vector2<f64>]>) -> Result<Self, Error> {
        let d = Self::Table(samples);
        d.validate()?;
        Ok(d)
    }

    /// # Errors
    /// [`Error::InvalidParam`] for a negative or non-finite amplitude or frequency, or a
    /// non-finite table sample.
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Self::None => Ok(()),
            Self::Table(ref samples) => {
                for v in samples.iter().flat_map(|v| v.iter()) {
                    check::finite("disturbance", *v)?;
                }
                Ok(())
            }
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

    /// The disturbance torque at step `k` (time `k dt`); zero past a table's end.
    #[inline]
    pub fn at(&self, k: usize, dt: f64) -> Vector2<f64> {
        let v = match *self {
            Self::Table(ref samples) => {
                return samples.get(k).copied().unwrap_or_else(Vector2::zeros);
            }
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

/// Passive torques at the plant's joints: friction of the exoskeleton's drives and the
/// passive stiffness and damping of the human joint. They act inside the plant (in every
/// RK4 stage of the continuous plant; at the state of the period's start for the discrete
/// one) and are not part of the recorded control torque.
///
/// Per joint, the torque added to the joint is
///
/// `−(F_c tanh(q̇ / v_s) + (b_v + d) q̇ + k (q − q_rest))`:
///
/// Coulomb friction `F_c` smoothed by `tanh` with velocity scale `v_s` (RK4 needs a
/// right-hand side that is smooth on the scale of its step), viscous friction `b_v`, and
/// the human joint's passive damping `d` and stiffness `k` about its rest angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLoad {
    /// Coulomb friction torque `F_c` per joint, N·m (≥ 0).
    pub coulomb: [f64; 2],
    /// Viscous friction `b_v`, N·m·s/rad (≥ 0).
    pub viscous: [f64; 2],
    /// Velocity scale `v_s` of the smoothed Coulomb term, rad/s (> 0).
    pub velocity_scale: f64,
    /// Passive stiffness `k` of the human joint, N·m/rad (≥ 0).
    pub stiffness: [f64; 2],
    /// Passive damping `d` of the human joint, N·m·s/rad (≥ 0).
    pub damping: [f64; 2],
    /// Rest angle of the passive stiffness, rad.
    pub rest: [f64; 2],
}

impl JointLoad {
    /// No passive torque (the paper's plant).
    pub const NONE: Self = Self {
        coulomb: [0.0; 2],
        viscous: [0.0; 2],
        velocity_scale: 0.01,
        stiffness: [0.0; 2],
        damping: [0.0; 2],
        rest: [0.0; 2],
    };

    /// True when every torque coefficient is zero.
    pub fn is_none(&self) -> bool {
        [self.coulomb, self.viscous, self.stiffness, self.damping]
            .iter()
            .all(|p| *p == [0.0; 2])
    }

    /// # Errors
    /// [`Error::InvalidParam`] naming the field (`joints.coulomb`, …) for a negative or
    /// non-finite coefficient, a velocity scale that is not > 0, a non-finite rest angle.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, pair) in [
            ("joints.coulomb", self.coulomb),
            ("joints.viscous", self.viscous),
            ("joints.stiffness", self.stiffness),
            ("joints.damping", self.damping),
        ] {
            for v in pair {
                check::non_negative(name, v)?;
            }
        }
        check::positive("joints.velocity_scale", self.velocity_scale)?;
        for v in self.rest {
            check::finite("joints.rest", v)?;
        }
        Ok(())
    }

    /// The passive torque at the joints in state `(q, q̇)`, N·m.
    #[inline]
    pub fn torque(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Vector2<f64> {
        Vector2::from_fn(|i, _| {
            -(self.coulomb[i] * tanh(qd[i] / self.velocity_scale)
                + (self.viscous[i] + self.damping[i]) * qd[i]
                + self.stiffness[i] * (q[i] - self.rest[i]))
        })
    }
}

impl Default for JointLoad {
    fn default() -> Self {
        Self::NONE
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
    load: Option<JointLoad>,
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
            load: None,
        }
    }

    /// The same plant with passive joint torques (none when `load` is all zero).
    ///
    /// # Errors
    /// As [`JointLoad::validate`].
    pub fn with_load(mut self, load: JointLoad) -> Result<Self, Error> {
        load.validate()?;
        self.load = (!load.is_none()).then_some(load);
        Ok(self)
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
        let x = &self.x;
        self.x = match (&self.model, &self.load) {
            (m, None) => m.step(x, tau),
            (PlantModel::Discrete(m), Some(l)) => m.step(x, &(tau + l.torque(&x.q, &x.qd))),
            (PlantModel::Continuous(p), Some(l)) => p.step_with(x, |q, qd| tau + l.torque(q, qd)),
        };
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
        self.step_with(x, |_, _| *tau)
    }

    /// Advances one period `dt` under the joint torque `tau(q, q̇)`: the held torque plus
    /// whatever depends on the state within the period (friction, passive joints).
    #[inline]
    pub fn step_with<F>(&self, x: &State, tau: F) -> State
    where
        F: Fn(&Vector2<f64>, &Vector2<f64>) -> Vector2<f64>,
    {
        let h = self.dt / f64::from(self.substeps);
        let mut s = *x;
        for _ in 0..self.substeps {
            s = self.rk4(&s, &tau, h);
        }
        s
    }

    #[inline]
    fn rk4<F>(&self, x: &State, tau: &F, h: f64) -> State
    where
        F: Fn(&Vector2<f64>, &Vector2<f64>) -> Vector2<f64>,
    {
        let f = |q: &Vector2<f64>, qd: &Vector2<f64>| self.dynamics.forward(q, qd, &tau(q, qd));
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
