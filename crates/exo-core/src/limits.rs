//! Actuator and joint limits: what stands between a controller's demand and a patient.
//!
//! - [`ActuatorLimits`] saturate each joint's torque and its rate of change. They are a
//!   property of the motors, so they wrap a controller ([`Limited`]): the torque the
//!   plant receives and the runner records is the limited one.
//! - [`JointRange`] is a safe stop: the runner ends the run with
//!   [`Error::JointLimit`] when a joint leaves its range.
//!
//! Both are off in the paper reproduction (the paper has no limits).

use nalgebra::Vector2;

use crate::control::{ControlOutput, Controller, Snapshot, StateReader, StateWriter, tag};
use crate::error::{Error, check};
use crate::leg::State;

/// Per-joint torque and torque-rate limits; `f64::INFINITY` switches a limit off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorLimits {
    /// Largest |τ| per joint `[hip, knee]`, N·m.
    pub max_torque: [f64; 2],
    /// Largest |τ(k) − τ(k−1)| / T per joint, N·m/s.
    pub max_rate: [f64; 2],
}

impl ActuatorLimits {
    /// No limits.
    pub const NONE: Self = Self {
        max_torque: [f64::INFINITY; 2],
        max_rate: [f64::INFINITY; 2],
    };

    /// A representative profile of a powered hip–knee rehabilitation exoskeleton:
    /// 100 N·m peak per joint and 10⁴ N·m/s (full torque in 10 ms).
    ///
    /// Not a specific product: the peak sits above the ~93 N·m hip torque the paper's
    /// gait needs under CSMC here, so the reference stays trackable, and the rate is that
    /// of a current-controlled motor behind a harmonic drive (a torque bandwidth of tens
    /// of Hz at full amplitude). `docs/reliability.md` measures each controller under it.
    pub const EXOSKELETON: Self = Self {
        max_torque: [100.0, 100.0],
        max_rate: [1e4, 1e4],
    };

    /// # Errors
    /// [`Error::InvalidParam`] unless every limit is > 0 (infinity allowed, NaN not).
    pub fn validate(&self) -> Result<(), Error> {
        for (name, pair) in [("max_torque", self.max_torque), ("max_rate", self.max_rate)] {
            for v in pair {
                if v.is_nan() || v <= 0.0 {
                    return Err(Error::InvalidParam {
                        name,
                        value: v,
                        expected: "a number > 0 (inf for no limit)",
                    });
                }
            }
        }
        Ok(())
    }

    /// True when no limit is active.
    pub fn is_none(&self) -> bool {
        self.max_torque
            .iter()
            .chain(&self.max_rate)
            .all(|v| v.is_infinite())
    }

    /// `demand` limited in rate around `previous` (over `dt`) and then in magnitude.
    #[inline]
    pub fn apply(&self, demand: &Vector2<f64>, previous: &Vector2<f64>, dt: f64) -> Vector2<f64> {
        // `f64::clamp` panics on NaN or inverted bounds; neither can occur: limits are
        // validated > 0 and not NaN, and `Limited` keeps `previous` finite.
        Vector2::from_fn(|i, _| {
            let step = self.max_rate[i] * dt;
            let rated = demand[i].clamp(previous[i] - step, previous[i] + step);
            rated.clamp(-self.max_torque[i], self.max_torque[i])
        })
    }
}

impl Default for ActuatorLimits {
    fn default() -> Self {
        Self::NONE
    }
}

/// A controller behind actuator limits. The sliding variable is the inner controller's.
#[derive(Debug, Clone)]
pub struct Limited<C> {
    inner: C,
    limits: ActuatorLimits,
    dt: f64,
    previous: Vector2<f64>,
}

impl<C: Controller> Limited<C> {
    /// Wraps `inner`; the torque before the first step is taken as zero (motors at rest).
    ///
    /// # Errors
    /// Invalid limits or `dt`.
    pub fn new(inner: C, limits: ActuatorLimits, dt: f64) -> Result<Self, Error> {
        limits.validate()?;
        check::positive("dt", dt)?;
        Ok(Self {
            inner,
            limits,
            dt,
            previous: Vector2::zeros(),
        })
    }

    /// The wrapped controller.
    pub fn inner(&self) -> &C {
        &self.inner
    }

    /// The wrapped controller, to change it between steps (an environment sets its
    /// action there); its torque still passes the limits.
    pub fn inner_mut(&mut self) -> &mut C {
        &mut self.inner
    }
}

impl<C: Controller> Controller for Limited<C> {
    /// A sample the inner controller refuses leaves the previous torque as it was.
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        let out = self.inner.try_step(x, x_ref, x_ref_next)?;
        let tau = self.limits.apply(&out.tau, &self.previous, self.dt);
        // A NaN demand (from finite input) stays NaN through `clamp`, so the runner still
        // sees the fault; keep the last finite torque as the rate reference.
        if tau.iter().all(|v| v.is_finite()) {
            self.previous = tau;
        }
        Ok(ControlOutput { tau, s: out.s })
    }

    fn reset(&mut self) {
        self.inner.reset();
        self.previous = Vector2::zeros();
    }
}

/// The previous torque, then the inner controller's state.
impl<C: Snapshot> Snapshot for Limited<C> {
    fn save(&self, w: &mut StateWriter<'_>) {
        w.counter(tag::LIMITED);
        w.values(self.previous.as_slice());
        self.inner.save(w);
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        r.expect(tag::CONTROLLER, tag::LIMITED)?;
        let previous = Vector2::from(r.array::<2>()?);
        self.inner.load(r)?;
        self.previous = previous;
        Ok(())
    }
}

/// Joint-angle range for a safe stop, rad.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointRange {
    /// Lower bounds `[hip, knee]`.
    pub min: [f64; 2],
    /// Upper bounds `[hip, knee]`.
    pub max: [f64; 2],
}

impl JointRange {
    /// Hip −40°..+120°, knee −120°..+10° (flexion negative): the knee range of OpenSim's
    /// `knee_angle_r`, and a hip range with margin around the −30° of walking extension.
    pub const EXOSKELETON: Self = Self {
        min: [
            -40.0 * core::f64::consts::PI / 180.0,
            -120.0 * core::f64::consts::PI / 180.0,
        ],
        max: [
            120.0 * core::f64::consts::PI / 180.0,
            10.0 * core::f64::consts::PI / 180.0,
        ],
    };

    /// # Errors
    /// [`Error::InvalidParam`] unless every bound is finite and `min < max`.
    pub fn validate(&self) -> Result<(), Error> {
        for j in 0..2 {
            check::finite("joint_min", self.min[j])?;
            check::finite("joint_max", self.max[j])?;
            if self.min[j] >= self.max[j] {
                return Err(Error::InvalidParam {
                    name: "joint_max",
                    value: self.max[j],
                    expected: "joint_max > joint_min",
                });
            }
        }
        Ok(())
    }

    /// The first joint outside the range, if any.
    #[inline]
    pub fn violation(&self, q: &Vector2<f64>) -> Option<usize> {
        (0..2).find(|&j| !(self.min[j]..=self.max[j]).contains(&q[j]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{AfoftsmcParams, ControllerConfig};
    use crate::leg::LegParams;

    #[test]
    fn apply_limits_rate_then_magnitude() {
        let l = ActuatorLimits {
            max_torque: [10.0, 5.0],
            max_rate: [1000.0, f64::INFINITY],
        };
        let prev = Vector2::new(2.0, 0.0);
        let out = l.apply(&Vector2::new(50.0, -50.0), &prev, 1e-3);
        assert_eq!(out, Vector2::new(3.0, -5.0));
        assert_eq!(
            ActuatorLimits::NONE.apply(&Vector2::new(1e9, -1e9), &prev, 1e-3),
            Vector2::new(1e9, -1e9)
        );
    }

    #[test]
    fn limited_controller_respects_both_limits() {
        let leg = LegParams::paper_subject();
        // AFOFTSMC's nearly dead-beat law demands hundreds of N·m for this step.
        let inner = ControllerConfig::Afoftsmc(AfoftsmcParams::default())
            .build(leg, 1e-3)
            .unwrap();
        let mut c = Limited::new(inner, ActuatorLimits::EXOSKELETON, 1e-3).unwrap();
        let x = State::from_array([0.0, 0.0, 0.0, 0.0]);
        let r = State::from_array([0.5, -0.5, 0.0, 0.0]);
        let mut prev = Vector2::zeros();
        for _ in 0..50 {
            let tau = c.step(&x, &r, &r).tau;
            assert!(tau.amax() <= 100.0);
            assert!((tau - prev).amax() <= 1e4 * 1e-3 + 1e-12);
            prev = tau;
        }
        assert_eq!(
            prev.amax(),
            100.0,
            "a large demand ends at the torque limit"
        );
    }

    #[test]
    fn rejects_bad_limits() {
        let bad = ActuatorLimits {
            max_torque: [0.0, 1.0],
            ..ActuatorLimits::NONE
        };
        assert!(bad.validate().is_err());
        let nan = ActuatorLimits {
            max_rate: [f64::NAN, 1.0],
            ..ActuatorLimits::NONE
        };
        assert!(nan.validate().is_err());
        let r = JointRange {
            min: [0.0, 0.0],
            max: [0.0, 1.0],
        };
        assert!(r.validate().is_err());
        assert!(JointRange::EXOSKELETON.validate().is_ok());
    }

    #[test]
    fn joint_range_reports_the_violating_joint() {
        let r = JointRange::EXOSKELETON;
        assert_eq!(r.violation(&Vector2::new(0.1, -0.5)), None);
        assert_eq!(r.violation(&Vector2::new(0.1, 0.5)), Some(1));
        assert_eq!(r.violation(&Vector2::new(f64::NAN, -0.5)), Some(0));
    }
}
