//! Actuation: how the controller's torque reaches the joints, and the loop around a
//! controller that a real exoskeleton adds.
//!
//! - [`ActuationSpec`]: a computation delay of whole samples (the torque computed from
//!   `x(k)` is applied at step `k + delay`), then first-order motor dynamics of bandwidth
//!   `f_b` Hz. Torque and rate limits stay where they are ([`crate::limits::Limited`],
//!   on the commanded torque); joint friction is the plant's
//!   ([`crate::plant::JointLoad`]).
//! - [`Instrumented`]: a controller seen through a [`Sensor`] and driving an
//!   [`Actuator`]. The runner records the torque it returns, i.e. the torque applied at
//!   the joints.
//!
//! [`ActuationSpec::IDEAL`] (the default) is the paper's: torque applied at once, exactly.

use alloc::boxed::Box;
use alloc::vec;

use nalgebra::Vector2;

use crate::control::{ControlOutput, Controller};
use crate::error::{Error, check};
use crate::leg::State;
use crate::math::{exp, exp_m1};
use crate::sensing::Sensor;

/// The longest computation delay accepted, samples (1 s at 1 kHz).
pub const MAX_DELAY: u32 = 1000;

/// Delay and motor dynamics between the controller and the joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuationSpec {
    /// Computation delay, whole samples (0: the paper's loop).
    pub delay: u32,
    /// Motor torque bandwidth, Hz; `None`: ideal (the torque is the command).
    pub bandwidth: Option<f64>,
}

impl ActuationSpec {
    /// No delay, ideal motors.
    pub const IDEAL: Self = Self {
        delay: 0,
        bandwidth: None,
    };

    /// True for [`ActuationSpec::IDEAL`].
    pub fn is_ideal(&self) -> bool {
        *self == Self::IDEAL
    }

    /// # Errors
    /// [`Error::InvalidParam`] for a delay above [`MAX_DELAY`] or a bandwidth that is not
    /// a finite number > 0.
    pub fn validate(&self) -> Result<(), Error> {
        if self.delay > MAX_DELAY {
            return Err(Error::InvalidParam {
                name: "actuation.delay",
                value: f64::from(self.delay),
                expected: "an integer in 0 ..= 1000 samples (MAX_DELAY)",
            });
        }
        match self.bandwidth {
            Some(b) => check::positive("actuation.bandwidth", b).map(|_| ()),
            None => Ok(()),
        }
    }
}

impl Default for ActuationSpec {
    fn default() -> Self {
        Self::IDEAL
    }
}

/// An [`ActuationSpec`] at work: a ring of the last `delay` commands and the motor state.
#[derive(Debug, Clone)]
pub struct Actuator {
    spec: ActuationSpec,
    /// Commands not yet applied, oldest at `head` (empty without delay).
    queue: Box<[Vector2<f64>]>,
    head: usize,
    /// Motor torque at the start of the step.
    torque: Vector2<f64>,
    /// `e^{−2π f_b T}` and `(1 − e^{−2π f_b T}) / (2π f_b T)`.
    decay: f64,
    mean: f64,
}

impl Actuator {
    /// Motors at rest: the torque and the queued commands are zero before step 0 (as
    /// [`crate::limits::Limited`] takes the torque before the first step). The queue is
    /// allocated here, once.
    ///
    /// # Errors
    /// Invalid `spec` or `dt`.
    pub fn new(spec: ActuationSpec, dt: f64) -> Result<Self, Error> {
        spec.validate()?;
        check::positive("dt", dt)?;
        let (decay, mean) = match spec.bandwidth {
            Some(b) => {
                let wt = 2.0 * core::f64::consts::PI * b * dt;
                // 1 − e^{−wt} as −expm1(−wt): for wt below about 1e-16 the subtraction
                // gives 0, and a motor of any small bandwidth would act as an ideal one.
                (exp(-wt), -exp_m1(-wt) / wt)
            }
            None => (0.0, 0.0),
        };
        Ok(Self {
            spec,
            queue: vec![Vector2::zeros(); spec.delay as usize].into_boxed_slice(),
            head: 0,
            torque: Vector2::zeros(),
            decay,
            mean,
        })
    }

    /// The torque applied at the joints over this step, given this step's command.
    ///
    /// The delayed command `c` drives `τ̇ = 2π f_b (c − τ)`, solved exactly over the
    /// period; the plant holds one torque per period, so the step applies the period's
    /// mean, `c + (τ − c)(1 − e^{−2π f_b T}) / (2π f_b T)`.
    #[inline]
    pub fn apply(&mut self, command: &Vector2<f64>) -> Vector2<f64> {
        let c = match self.queue.get_mut(self.head) {
            Some(slot) => {
                let oldest = *slot;
                *slot = *command;
                self.head += 1;
                if self.head == self.queue.len() {
                    self.head = 0;
                }
                oldest
            }
            None => *command,
        };
        if self.spec.bandwidth.is_none() {
            return c;
        }
        let start = self.torque;
        self.torque = c + (start - c) * self.decay;
        c + (start - c) * self.mean
    }

    /// Back to rest.
    pub fn reset(&mut self) {
        self.queue.fill(Vector2::zeros());
        self.head = 0;
        self.torque = Vector2::zeros();
    }
}

/// A controller behind a sensor and in front of an actuator. Either may be absent.
#[derive(Debug, Clone)]
pub struct Instrumented<C> {
    inner: C,
    sensor: Option<Sensor>,
    actuator: Option<Actuator>,
}

impl<C: Controller> Instrumented<C> {
    /// Wraps `inner`.
    pub fn new(inner: C, sensor: Option<Sensor>, actuator: Option<Actuator>) -> Self {
        Self {
            inner,
            sensor,
            actuator,
        }
    }

    /// The wrapped controller.
    pub fn inner(&self) -> &C {
        &self.inner
    }
}

impl<C: Controller> Controller for Instrumented<C> {
    /// The inner controller steps on the measured state; the returned torque is the
    /// applied one and the sliding variable the controller's.
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        let seen = match self.sensor.as_mut() {
            Some(s) => s.measure(x),
            None => *x,
        };
        let out = self.inner.try_step(&seen, x_ref, x_ref_next)?;
        let tau = match self.actuator.as_mut() {
            Some(a) => a.apply(&out.tau),
            None => out.tau,
        };
        Ok(ControlOutput { tau, s: out.s })
    }

    fn reset(&mut self) {
        self.inner.reset();
        if let Some(s) = self.sensor.as_mut() {
            s.reset();
        }
        if let Some(a) = self.actuator.as_mut() {
            a.reset();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delay_shifts_commands_by_whole_samples() {
        let mut a = Actuator::new(
            ActuationSpec {
                delay: 2,
                bandwidth: None,
            },
            1e-3,
        )
        .unwrap();
        let out: alloc::vec::Vec<f64> = (1..=5)
            .map(|k| a.apply(&Vector2::new(f64::from(k), 0.0)).x)
            .collect();
        assert_eq!(out, [0.0, 0.0, 1.0, 2.0, 3.0]);
        a.reset();
        assert_eq!(a.apply(&Vector2::new(9.0, 0.0)).x, 0.0);
    }

    #[test]
    fn first_order_motor_reaches_a_step_with_its_time_constant() {
        let (b, dt) = (10.0, 1e-3);
        let spec = ActuationSpec {
            delay: 0,
            bandwidth: Some(b),
        };
        let mut a = Actuator::new(spec, dt).unwrap();
        let tau_c = 1.0 / (2.0 * core::f64::consts::PI * b);
        let steps = libm::round(tau_c / dt) as usize;
        let mut applied = 0.0;
        for _ in 0..steps {
            applied = a.apply(&Vector2::new(1.0, 1.0)).x;
        }
        // After one time constant the motor torque is 1 − 1/e; the applied value is the
        // mean over the last period, a little below it.
        let end = a.torque.x;
        let expected = 1.0 - exp(-(steps as f64) * dt / tau_c);
        assert!((end - expected).abs() < 1e-12, "{end} vs {expected}");
        assert!(applied < end && applied > end - dt / tau_c);
        assert!(
            ActuationSpec {
                delay: 0,
                bandwidth: Some(-1.0)
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn a_motor_of_tiny_bandwidth_barely_moves() {
        // 2π f T of 6e-18 (f = 1e-15 Hz) and of a subnormal: 1 − e^{−2π f T} rounds to 0.
        for b in [1e-15, 1e-300] {
            let spec = ActuationSpec {
                delay: 0,
                bandwidth: Some(b),
            };
            let mut a = Actuator::new(spec, 1e-3).unwrap();
            let applied = a.apply(&Vector2::new(100.0, -100.0));
            assert!(
                applied.x.abs() < 1e-9 && applied.y.abs() < 1e-9,
                "{b}: {applied}"
            );
        }
    }
}
