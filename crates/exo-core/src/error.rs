//! The crate's one error type.

use alloc::string::String;
use core::fmt;

/// Everything that can go wrong when building or running an exoctl system.
///
/// Construction validates every number. A controller step refuses a non-finite sample
/// with [`Error::NonFiniteInput`] and changes nothing (see `control::Controller`); any
/// other numerical fault surfaces in the runner as [`Error::Diverged`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Error {
    /// A scalar parameter is outside its allowed range (or not finite).
    InvalidParam {
        /// Parameter name as it appears in the API and in scenario files.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// The allowed range, in words.
        expected: &'static str,
    },
    /// A setting that is wrong with what it is combined with, or missing: there is no one
    /// value to show (a joint limit without its pair, friction with a plant of its own).
    InvalidSetting {
        /// Parameter name as it appears in the API and in scenario files.
        name: &'static str,
        /// What is required, in words.
        expected: &'static str,
    },
    /// A buffer or series has the wrong length.
    InvalidLength {
        /// What was measured.
        name: &'static str,
        /// Its length.
        len: usize,
        /// The length required, in words.
        expected: &'static str,
    },
    /// A matrix the controllers invert is too ill-conditioned to invert reliably.
    IllConditioned {
        /// Which matrix.
        what: &'static str,
        /// Its (worst-case) condition number.
        cond: f64,
        /// The largest accepted.
        max: f64,
    },
    /// The run produced a non-finite state, torque or sliding variable.
    Diverged {
        /// Index of the first step whose output is not finite.
        step: usize,
        /// Time of that step in seconds.
        t: f64,
    },
    /// A name (controller, plant, disturbance kind, …) that is not one of its choices.
    UnknownName {
        /// What was named: `"controller"`, `"plant"`, …
        what: &'static str,
        /// The name given (at most 80 characters of it).
        given: String,
        /// The valid names.
        choices: &'static [&'static str],
    },
    /// A buffer of a run (a trace, a reference) could not be allocated.
    OutOfMemory {
        /// What was being allocated.
        what: &'static str,
        /// About how many bytes it needed.
        bytes: usize,
    },
    /// The plant could not advance (a co-simulator failed, a Python plant raised).
    PlantFailed {
        /// Index of the step the plant was asked to compute.
        step: usize,
        /// Its time in seconds.
        t: f64,
    },
    /// The caller asked the run to stop (a [`Watch`](crate::sim::Watch) said so).
    Interrupted {
        /// Index of the first step not computed.
        step: usize,
        /// Its time in seconds.
        t: f64,
    },
    /// A controller step was given a sample with a component that is not finite or
    /// beyond ±[`MAX_SAMPLE`](crate::control::MAX_SAMPLE), and refused it, leaving the
    /// controller exactly as it was.
    NonFiniteInput {
        /// `"x"`, `"x_ref"` or `"x_ref_next"`.
        input: &'static str,
        /// Component `0..4` of `[q_hip, q_knee, q̇_hip, q̇_knee]`.
        component: usize,
        /// The offending value.
        value: f64,
    },
    /// A saved controller state does not fit the controller it is restored into (another
    /// controller, kernel, memory or format version, or a truncated or padded state).
    InvalidState {
        /// What does not fit.
        what: &'static str,
        /// Its value in the saved state.
        found: u64,
        /// This controller's value there: the one required (a layout tag, a size, the
        /// format version) or, for a position, the bound it must stay below.
        expected: u64,
    },
    /// An environment was stepped after its episode ended (see `env::EnvBatch`): it
    /// needs a reset first.
    EpisodeEnded {
        /// The step at which the episode ended.
        step: usize,
    },
    /// A joint left its allowed range: the run stopped safely (see `limits::JointRange`).
    JointLimit {
        /// Index of the first step whose state is outside the range.
        step: usize,
        /// Time of that step in seconds.
        t: f64,
        /// 0 for the hip, 1 for the knee.
        joint: usize,
        /// The joint angle, rad.
        q: f64,
    },
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::InvalidParam {
                name,
                value,
                expected,
            } => write!(
                f,
                "invalid parameter `{name}` = {}: expected {expected}",
                Num(*value)
            ),
            Error::InvalidSetting { name, expected } => {
                write!(f, "invalid parameter `{name}`: expected {expected}")
            }
            Error::InvalidLength {
                name,
                len,
                expected,
            } => write!(f, "invalid length of `{name}`: {len}, expected {expected}"),
            Error::IllConditioned { what, cond, max } => write!(
                f,
                "ill-conditioned {what}: condition number {cond:e} exceeds {max:e}; check the segment masses and inertias"
            ),
            Error::Diverged { step, t } => write!(
                f,
                "simulation diverged at step {step} (t = {t} s): state, torque or sliding variable not finite, or a controller input (measured state, reference) beyond ±1e6 (MAX_SAMPLE)"
            ),
            Error::UnknownName {
                what,
                given,
                choices,
            } => {
                write!(f, "unknown {what} `{given}`: expected one of ")?;
                for (i, c) in choices.iter().enumerate() {
                    write!(f, "{}\"{c}\"", if i == 0 { "" } else { ", " })?;
                }
                Ok(())
            }
            Error::OutOfMemory { what, bytes } => {
                write!(f, "cannot allocate the {what}: about {bytes} bytes")
            }
            Error::PlantFailed { step, t } => {
                write!(f, "the plant failed at step {step} (t = {t} s)")
            }
            Error::Interrupted { step, t } => {
                write!(f, "run interrupted at step {step} (t = {t} s)")
            }
            Error::NonFiniteInput {
                input,
                component,
                value,
            } => write!(
                f,
                "controller input `{input}[{component}]` = {}: not finite or beyond ±1e6 (MAX_SAMPLE); the sample was refused and the controller is unchanged",
                Num(*value)
            ),
            Error::InvalidState {
                what,
                found,
                expected,
            } => write!(
                f,
                "saved controller state does not fit this controller: {what} is {found} (this controller: {expected})"
            ),
            Error::EpisodeEnded { step } => write!(
                f,
                "the episode ended at step {step}: reset the environment before stepping it again"
            ),
            Error::JointLimit { step, t, joint, q } => write!(
                f,
                "safe stop at step {step} (t = {t} s): {} angle {q:.4} rad is outside its allowed range",
                if *joint == 0 { "hip" } else { "knee" }
            ),
        }
    }
}

impl core::error::Error for Error {}

/// A number as a message shows it: plainly, or in exponent form when plain would be long
/// (`1e308`, not 309 digits).
struct Num(f64);

impl fmt::Display for Num {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if v == 0.0 || !v.is_finite() || (1e-6..1e16).contains(&v.abs()) {
            write!(f, "{v}")
        } else {
            write!(f, "{v:e}")
        }
    }
}

/// Checks shared by every constructor, so messages are uniform.
pub(crate) mod check {
    use super::Error;
    use alloc::string::String;

    /// `Err(UnknownName)` for `given`, quoting at most 80 characters of it.
    pub fn unknown(what: &'static str, given: &str, choices: &'static [&'static str]) -> Error {
        let given: String = given.chars().take(80).collect();
        Error::UnknownName {
            what,
            given,
            choices,
        }
    }

    pub fn finite(name: &'static str, v: f64) -> Result<f64, Error> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(Error::InvalidParam {
                name,
                value: v,
                expected: "a finite number",
            })
        }
    }

    pub fn positive(name: &'static str, v: f64) -> Result<f64, Error> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(Error::InvalidParam {
                name,
                value: v,
                expected: "a finite number > 0",
            })
        }
    }

    pub fn non_negative(name: &'static str, v: f64) -> Result<f64, Error> {
        if v.is_finite() && v >= 0.0 {
            Ok(v)
        } else {
            Err(Error::InvalidParam {
                name,
                value: v,
                expected: "a finite number >= 0",
            })
        }
    }

    pub fn open_unit(name: &'static str, v: f64) -> Result<f64, Error> {
        if v.is_finite() && v > 0.0 && v < 1.0 {
            Ok(v)
        } else {
            Err(Error::InvalidParam {
                name,
                value: v,
                expected: "a number in the open interval (0, 1)",
            })
        }
    }

    pub fn in_range(
        name: &'static str,
        v: f64,
        lo: f64,
        hi: f64,
        expected: &'static str,
    ) -> Result<f64, Error> {
        if v.is_finite() && v >= lo && v <= hi {
            Ok(v)
        } else {
            Err(Error::InvalidParam {
                name,
                value: v,
                expected,
            })
        }
    }
}
