//! Discrete sliding-mode controllers: one trait, three laws.
//!
//! Each law picks a desired sliding variable `s(k+1)` (its reaching law) and solves the
//! nominal discrete model `x(k+1) = f(k) + b(k) u(k)` for the torque that produces it.
//! With `C = [diag(c) I]` the product `C b` is the lower block of `b`, `T M⁻¹(q_{k+1})`.
//!
//! Errors are `e = x_d − x` as in eq. (15).

mod afoftsmc;
mod csmc;
mod ftsmc;
mod state;

pub use afoftsmc::{Afoftsmc, AfoftsmcParams, FractionalAt};
pub use csmc::{Csmc, CsmcParams};
pub use ftsmc::{Ftsmc, FtsmcLaw, FtsmcParams};
pub(crate) use state::tag;
pub use state::{ControllerState, STATE_VERSION, Snapshot, StateReader, StateWriter};

use nalgebra::Vector2;

use crate::discrete::Affine;
use crate::error::{Error, check};
use crate::leg::{LegParams, State, solve2};

/// One control update's result: the torque and the sliding variable it came from.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControlOutput {
    /// Joint torques `[τ_hip, τ_knee]`, N·m.
    pub tau: Vector2<f64>,
    /// Sliding variable `s(k)` at the measured state.
    pub s: Vector2<f64>,
}

impl ControlOutput {
    /// What [`Controller::step`] returns for a refused sample: every number NaN.
    pub const REFUSED: Self = Self {
        tau: Vector2::new(f64::NAN, f64::NAN),
        s: Vector2::new(f64::NAN, f64::NAN),
    };
}

/// A discrete-time gait-tracking controller.
///
/// # Non-finite samples
///
/// A sensor glitch must not poison a controller with memory. A step **refuses** its sample
/// when any component of `x`, `x_ref` or `x_ref_next` is NaN, infinite or beyond
/// ±[`MAX_SAMPLE`] (an angle of 10⁶ rad or a speed of 10⁶ rad/s is no measurement of a
/// leg, and finite samples near 10³⁰⁸ would overflow the errors and torques the laws
/// compute from them). A refused sample changes nothing: fractional memory, SOE states, the
/// pending prediction and a [`Limited`](crate::limits::Limited) wrapper's previous torque
/// are exactly as before the call, so the next good sample gives bit for bit the output
/// it would have given had the bad one never arrived.
///
/// - [`Controller::try_step`] reports the refusal as [`Error::NonFiniteInput`] (which
///   input, which component, the value), without allocating. Firmware should call it and
///   choose its own fallback on `Err` (hold the last torque, ramp down, stop).
/// - [`Controller::step`] returns [`ControlOutput::REFUSED`] (all NaN) instead, so a loop
///   that checks the output for finiteness (as the runner does) still sees the fault.
///
/// Neither allocates, blocks or panics. An accepted sample can still give a non-finite
/// torque with gains so large that the law overflows (validation refuses only gains that
/// overflow on their own); callers check the output, as the runner does.
pub trait Controller {
    /// One control update at step k from the measured state `x(k)`, the reference
    /// `x_d(k)` and the reference one step ahead `x_d(k+1)`.
    ///
    /// # Errors
    /// [`Error::NonFiniteInput`] for a refused sample (see the trait docs); the
    /// controller is then unchanged.
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error>;

    /// [`Controller::try_step`] with a refused sample shown as [`ControlOutput::REFUSED`].
    #[inline]
    fn step(&mut self, x: &State, x_ref: &State, x_ref_next: &State) -> ControlOutput {
        self.try_step(x, x_ref, x_ref_next)
            .unwrap_or(ControlOutput::REFUSED)
    }

    /// Forgets all internal history (fractional memory, predictions).
    fn reset(&mut self);
}

/// The largest magnitude of a sample's component a controller accepts (rad, rad/s).
///
/// Far above any leg's motion, and far below where the laws' products overflow with
/// their default gains.
pub const MAX_SAMPLE: f64 = 1e6;

/// `true` for a component a controller accepts: finite and within ±[`MAX_SAMPLE`]
/// (the environments hold their actions, N·m, to the same bound).
#[inline]
pub(crate) fn plausible(v: f64) -> bool {
    // False for NaN too.
    v.abs() <= MAX_SAMPLE
}

/// `Ok` when every component of the three states is plausible, else the first that is not.
#[inline]
pub(crate) fn check_inputs(x: &State, x_ref: &State, x_ref_next: &State) -> Result<(), Error> {
    // One pass without branches (`&`, not `&&`): the common case costs a few vector
    // compares, and only a refusal looks for the culprit.
    let all = [x, x_ref, x_ref_next];
    let finite = all
        .iter()
        .flat_map(|s| s.q.iter().chain(s.qd.iter()))
        .fold(true, |ok, &v| ok & plausible(v));
    if finite {
        Ok(())
    } else {
        Err(first_non_finite(x, x_ref, x_ref_next))
    }
}

#[cold]
fn first_non_finite(x: &State, x_ref: &State, x_ref_next: &State) -> Error {
    for (input, state) in [("x", x), ("x_ref", x_ref), ("x_ref_next", x_ref_next)] {
        if let Some((component, &value)) = state
            .to_array()
            .iter()
            .enumerate()
            .find(|&(_, &v)| !plausible(v))
        {
            return Error::NonFiniteInput {
                input,
                component,
                value,
            };
        }
    }
    // Only reached if the caller's check was wrong; report something rather than panic.
    Error::NonFiniteInput {
        input: "x",
        component: 0,
        value: f64::NAN,
    }
}

/// The torque that makes the nominal model's linear surface `C e(k+1)` equal `target`.
///
/// `C e(k+1) = c ∘ (q_d(k+1) − f_q) + (q̇_d(k+1) − f_q̇) − b u`, hence
/// `u = (C b)⁻¹ [C (x_d(k+1) − f) − target]`.
#[inline]
pub(crate) fn torque_for(
    a: &Affine,
    c: &[f64; 2],
    x_ref_next: &State,
    target: &Vector2<f64>,
) -> Vector2<f64> {
    let e_q = x_ref_next.q - a.f.q;
    let free = Vector2::new(c[0] * e_q[0], c[1] * e_q[1]) + (x_ref_next.qd - a.f.qd);
    solve2(&a.b_lower, &(free - target))
}

/// Gao's discrete reaching law, the desired `s(k+1)` of CSMC and FTSMC:
/// `(1 − q_c T) s(k) − ε T sgn(s(k))` per joint.
#[inline]
pub(crate) fn gao_reaching_law(
    s: &Vector2<f64>,
    q_c: &[f64; 2],
    eps: &[f64; 2],
    dt: f64,
) -> Vector2<f64> {
    Vector2::from_fn(|i, _| (1.0 - q_c[i] * dt) * s[i] - eps[i] * dt * crate::math::sgn(s[i]))
}

/// `c ∘ v`.
#[inline]
pub(crate) fn scale(c: &[f64; 2], v: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(c[0] * v[0], c[1] * v[1])
}

/// Validation shared by the parameter structs.
pub(crate) fn positive2(name: &'static str, v: [f64; 2]) -> Result<(), Error> {
    check::positive(name, v[0])?;
    check::positive(name, v[1])?;
    Ok(())
}

pub(crate) fn non_negative2(name: &'static str, v: [f64; 2]) -> Result<(), Error> {
    check::non_negative(name, v[0])?;
    check::non_negative(name, v[1])?;
    Ok(())
}

/// A rate `r` of a reaching factor `1 − r T`, which must lie in (0, 1).
pub(crate) fn reaching_rate2(name: &'static str, v: [f64; 2], dt: f64) -> Result<(), Error> {
    for r in v {
        let factor = 1.0 - r * dt;
        if !(r.is_finite() && factor > 0.0 && factor < 1.0) {
            // 0 < rate < 1/dt can hold while 1 - rate*dt still rounds to 1: say why.
            let expected = if r > 0.0 && r * dt < 1.0 {
                "1 - rate*dt < 1 in floating point: rate*dt is below the resolution of \
                 doubles near 1 (the period dt is too small for this rate)"
            } else {
                "0 < 1 - rate*dt < 1, i.e. 0 < rate < 1/dt"
            };
            return Err(Error::InvalidParam {
                name,
                value: r,
                expected,
            });
        }
    }
    Ok(())
}

/// The parameters of any of the three controllers.
#[derive(Debug, Clone, PartialEq)]
pub enum ControllerConfig {
    /// Conventional SMC, eqs. (49)–(50).
    Csmc(CsmcParams),
    /// Fast terminal SMC, eqs. (51)–(52).
    Ftsmc(FtsmcParams),
    /// The paper's adaptive fractional-order fast terminal SMC, eqs. (15)–(21).
    Afoftsmc(AfoftsmcParams),
}

impl ControllerConfig {
    /// The controllers' names, in the order of the paper's Table 1.
    pub const NAMES: [&'static str; 3] = ["afoftsmc", "csmc", "ftsmc"];

    /// The default parameters of the controller called `name` (one of
    /// [`ControllerConfig::NAMES`], in any letter case).
    ///
    /// # Errors
    /// [`Error::UnknownName`] for any other name.
    pub fn default_for(name: &str) -> Result<Self, Error> {
        let is = |n: &str| name.eq_ignore_ascii_case(n);
        if is("csmc") {
            Ok(Self::Csmc(CsmcParams::default()))
        } else if is("ftsmc") {
            Ok(Self::Ftsmc(FtsmcParams::default()))
        } else if is("afoftsmc") {
            Ok(Self::Afoftsmc(AfoftsmcParams::default()))
        } else {
            Err(check::unknown("controller", name, &Self::NAMES))
        }
    }

    /// Checks every parameter for sampling period `dt` without allocating the controller.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] or [`Error::InvalidLength`] naming the offending field.
    pub fn validate(&self, dt: f64) -> Result<(), Error> {
        match self {
            Self::Csmc(p) => p.validate(dt),
            Self::Ftsmc(p) => p.validate(dt),
            Self::Afoftsmc(p) => {
                p.validate(dt)?;
                crate::fractional::check_weights(p.lambda, p.memory)?;
                // h^(−λ) scales the fractional term; 0 (underflow) is harmless, ∞ is not.
                if !libm::pow(dt, -p.lambda).is_finite() {
                    return Err(Error::InvalidParam {
                        name: "lambda",
                        value: p.lambda,
                        expected: "an order with T^(-lambda) finite",
                    });
                }
                match p.fractional_kernel {
                    crate::fractional::FractionalKernel::Soe => {
                        crate::fractional::check_soe_order(p.lambda)
                    }
                    crate::fractional::FractionalKernel::Exact => Ok(()),
                }
            }
        }
    }

    /// Short lowercase name: `csmc`, `ftsmc` or `afoftsmc`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::Csmc(_) => "csmc",
            Self::Ftsmc(_) => "ftsmc",
            Self::Afoftsmc(_) => "afoftsmc",
        }
    }

    /// Builds the controller around the nominal leg model with sampling period `dt`.
    ///
    /// # Errors
    /// Any parameter or leg validation error.
    pub fn build(&self, nominal: LegParams, dt: f64) -> Result<AnyController, Error> {
        Ok(match self {
            Self::Csmc(p) => AnyController::Csmc(Csmc::new(*p, nominal, dt)?),
            Self::Ftsmc(p) => AnyController::Ftsmc(Ftsmc::new(*p, nominal, dt)?),
            Self::Afoftsmc(p) => AnyController::Afoftsmc(Afoftsmc::new(*p, nominal, dt)?),
        })
    }
}

/// Any of the three controllers, statically dispatched.
#[derive(Debug, Clone)]
pub enum AnyController {
    /// See [`Csmc`].
    Csmc(Csmc),
    /// See [`Ftsmc`].
    Ftsmc(Ftsmc),
    /// See [`Afoftsmc`].
    Afoftsmc(Afoftsmc),
}

impl Controller for AnyController {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        match self {
            Self::Csmc(c) => c.try_step(x, x_ref, x_ref_next),
            Self::Ftsmc(c) => c.try_step(x, x_ref, x_ref_next),
            Self::Afoftsmc(c) => c.try_step(x, x_ref, x_ref_next),
        }
    }

    fn reset(&mut self) {
        match self {
            Self::Csmc(c) => c.reset(),
            Self::Ftsmc(c) => c.reset(),
            Self::Afoftsmc(c) => c.reset(),
        }
    }
}

impl Snapshot for AnyController {
    fn save(&self, w: &mut StateWriter<'_>) {
        match self {
            Self::Csmc(c) => c.save(w),
            Self::Ftsmc(c) => c.save(w),
            Self::Afoftsmc(c) => c.save(w),
        }
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        match self {
            Self::Csmc(c) => c.load(r),
            Self::Ftsmc(c) => c.load(r),
            Self::Afoftsmc(c) => c.load(r),
        }
    }
}
