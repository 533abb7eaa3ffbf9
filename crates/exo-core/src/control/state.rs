//! Controller snapshots: the whole internal state as flat numbers, restorable bit for bit.
//!
//! A [`ControllerState`] is a format version, a list of counters (layout tags, sizes,
//! ring positions, flags) and a list of `f64` values (memory samples, running sums), each
//! in the order the controller wrote them. Parameters are not part of it: a state is
//! restored into a controller built from the same configuration, which checks that the
//! layout fits (controller, kernel, memory and, for the SOE kernel, the order λ its
//! exponentials were fitted for) and that every position is in range. Nothing in a state
//! can make a later step panic or read out of bounds.
//!
//! Writers and readers are public so that a wrapper of your own can implement
//! [`Snapshot`] by writing its fields and then delegating to the controller it wraps.

use alloc::vec::Vec;

use super::Controller;
use crate::error::Error;

/// The layout version [`Snapshot::snapshot`] writes and [`Snapshot::restore`] accepts.
pub const STATE_VERSION: u32 = 1;

/// Layout tags: the first counter of each component's part of a state.
pub(crate) mod tag {
    /// What a controller's tag is called in an error.
    pub const CONTROLLER: &str = "controller tag (1 csmc, 2 ftsmc, 3 afoftsmc, 4 limited)";
    /// What a fractional operator's tag is called in an error.
    pub const KERNEL: &str = "fractional kernel tag (10 exact, 11 soe)";
    pub const CSMC: u64 = 1;
    pub const FTSMC: u64 = 2;
    pub const AFOFTSMC: u64 = 3;
    pub const LIMITED: u64 = 4;
    pub const GL_EXACT: u64 = 10;
    pub const GL_SOE: u64 = 11;
}

/// A controller's internal state (see the module docs).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ControllerState {
    /// Layout version, [`STATE_VERSION`] when written by this build.
    pub version: u32,
    /// Layout tags, sizes, positions and flags, in writing order.
    pub counters: Vec<u64>,
    /// Memory samples and running sums, in writing order; all finite.
    pub values: Vec<f64>,
}

/// Appends a component's state to a [`ControllerState`].
#[derive(Debug)]
pub struct StateWriter<'a>(&'a mut ControllerState);

impl StateWriter<'_> {
    /// Appends a counter.
    pub fn counter(&mut self, v: u64) {
        self.0.counters.push(v);
    }

    /// Appends a position or size.
    pub fn index(&mut self, v: usize) {
        // usize is at most 64 bits on every supported target.
        self.0.counters.push(v as u64);
    }

    /// Appends values.
    pub fn values(&mut self, v: &[f64]) {
        self.0.values.extend_from_slice(v);
    }
}

/// Reads a [`ControllerState`] back in writing order, validating as it goes.
#[derive(Debug)]
pub struct StateReader<'a> {
    state: &'a ControllerState,
    counter: usize,
    value: usize,
}

impl<'a> StateReader<'a> {
    fn next_counter(&mut self) -> Result<u64, Error> {
        let v = self
            .state
            .counters
            .get(self.counter)
            .copied()
            .ok_or(Error::InvalidState {
                what: "number of counters (too few)",
                found: self.state.counters.len() as u64,
                expected: self.counter as u64 + 1,
            })?;
        self.counter += 1;
        Ok(v)
    }

    /// The next counter, which must equal `expected` (a layout tag or a size).
    ///
    /// # Errors
    /// [`Error::InvalidState`] naming `what` if it differs or the counters ran out.
    pub fn expect(&mut self, what: &'static str, expected: u64) -> Result<(), Error> {
        let found = self.next_counter()?;
        if found == expected {
            Ok(())
        } else {
            Err(Error::InvalidState {
                what,
                found,
                expected,
            })
        }
    }

    /// The next counter as a position, which must be below `bound`.
    ///
    /// # Errors
    /// [`Error::InvalidState`] naming `what` if it is not, or the counters ran out.
    pub fn index(&mut self, what: &'static str, bound: usize) -> Result<usize, Error> {
        let found = self.next_counter()?;
        match usize::try_from(found) {
            Ok(i) if i < bound => Ok(i),
            _ => Err(Error::InvalidState {
                what,
                found,
                expected: bound as u64,
            }),
        }
    }

    /// The next `n` values, all finite.
    ///
    /// # Errors
    /// [`Error::InvalidState`] if fewer remain, [`Error::InvalidParam`] for a non-finite one.
    pub fn values(&mut self, n: usize) -> Result<&'a [f64], Error> {
        let end = self.value.saturating_add(n);
        let v = self
            .state
            .values
            .get(self.value..end)
            .ok_or(Error::InvalidState {
                what: "number of values (too few)",
                found: self.state.values.len() as u64,
                expected: end as u64,
            })?;
        if let Some(&bad) = v.iter().find(|x| !x.is_finite()) {
            return Err(Error::InvalidParam {
                name: "saved controller state",
                value: bad,
                expected: "finite values only",
            });
        }
        self.value = end;
        Ok(v)
    }

    /// The next `N` values as an array.
    ///
    /// # Errors
    /// As [`StateReader::values`].
    pub fn array<const N: usize>(&mut self) -> Result<[f64; N], Error> {
        let v = self.values(N)?;
        Ok(core::array::from_fn(|i| v[i]))
    }

    /// Everything must have been read.
    fn finish(&self) -> Result<(), Error> {
        if self.counter != self.state.counters.len() {
            return Err(Error::InvalidState {
                what: "number of counters",
                found: self.state.counters.len() as u64,
                expected: self.counter as u64,
            });
        }
        if self.value != self.state.values.len() {
            return Err(Error::InvalidState {
                what: "number of values",
                found: self.state.values.len() as u64,
                expected: self.value as u64,
            });
        }
        Ok(())
    }
}

/// A controller whose internal state can be saved and restored, so that a restored
/// controller continues bit for bit where the saved one was.
pub trait Snapshot: Controller {
    /// Writes the state (implementations: own fields first, then the wrapped controller's).
    fn save(&self, w: &mut StateWriter<'_>);

    /// Reads back what [`Snapshot::save`] wrote, into `self`.
    ///
    /// # Errors
    /// [`Error::InvalidState`] or [`Error::InvalidParam`] if the state does not fit.
    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error>;

    /// The whole internal state. Allocates: not for the control loop.
    fn snapshot(&self) -> ControllerState {
        let mut s = ControllerState {
            version: STATE_VERSION,
            ..ControllerState::default()
        };
        self.save(&mut StateWriter(&mut s));
        s
    }

    /// Replaces the internal state by `state`, taken from a controller of the same
    /// configuration. The parameters stay `self`'s.
    ///
    /// # Errors
    /// [`Error::InvalidState`] for another layout version, controller, kernel or memory,
    /// a position out of range, or a truncated or padded state; [`Error::InvalidParam`]
    /// for a non-finite value. The controller is then [reset](Controller::reset), never
    /// left half-restored.
    fn restore(&mut self, state: &ControllerState) -> Result<(), Error> {
        let mut r = StateReader {
            state,
            counter: 0,
            value: 0,
        };
        let result = if state.version == STATE_VERSION {
            self.load(&mut r).and_then(|()| r.finish())
        } else {
            Err(Error::InvalidState {
                what: "state format version",
                found: u64::from(state.version),
                expected: u64::from(STATE_VERSION),
            })
        };
        if result.is_err() {
            self.reset();
        }
        result
    }
}
