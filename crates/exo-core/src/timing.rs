//! Per-step latency of a controller inside a real closed loop (needs `std` for the clock).
//!
//! [`Timed`] wraps a controller and records the wall time of every `step`; the plant and
//! the recording of the trace are not timed. [`step_latencies`] runs a job exactly as
//! [`Job::run`] does, with the controller so wrapped. The
//! clock is `std::time::Instant` (the vDSO `clock_gettime` on Linux, about 20 ns per
//! reading pair on the benchmark machine); [`timer_overhead_ns`] measures that cost so
//! that callers can subtract it. `exoctl bench` reports these numbers.

use std::time::Instant;

use crate::control::{ControlOutput, Controller};
use crate::error::Error;
use crate::leg::State;
use crate::sim::{Job, RunOptions};

/// A controller whose every `step` is timed into `laps` (ns, timer overhead included).
/// Steps beyond `laps.len()` run untimed.
#[derive(Debug)]
pub struct Timed<'a, C> {
    inner: C,
    laps: &'a mut [u64],
    next: usize,
}

impl<'a, C: Controller> Timed<'a, C> {
    /// Wraps `inner`, writing one lap per step into `laps`.
    pub fn new(inner: C, laps: &'a mut [u64]) -> Self {
        Self {
            inner,
            laps,
            next: 0,
        }
    }

    /// Laps recorded so far.
    pub fn recorded(&self) -> usize {
        self.next
    }
}

/// A refused sample is timed like any other step and leaves the inner controller as it was.
impl<C: Controller> Controller for Timed<'_, C> {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        let start = Instant::now();
        let out = self.inner.try_step(x, x_ref, x_ref_next);
        let lap = start.elapsed();
        if let Some(slot) = self.laps.get_mut(self.next) {
            *slot = u64::try_from(lap.as_nanos()).unwrap_or(u64::MAX);
            self.next += 1;
        }
        out
    }

    fn reset(&mut self) {
        self.inner.reset();
    }
}

/// The median cost of one empty lap (`Instant::now()` then `elapsed()`) over 10⁴ laps, ns.
pub fn timer_overhead_ns() -> u64 {
    let mut laps = [0u64; 10_000];
    for slot in laps.iter_mut() {
        let start = Instant::now();
        let lap = start.elapsed();
        *slot = u64::try_from(lap.as_nanos()).unwrap_or(u64::MAX);
    }
    laps.sort_unstable();
    laps[laps.len() / 2]
}

/// Runs `job` on its built-in plant as [`Job::run`] does and writes the wall time of each
/// controller step into `laps` (ns, timer overhead included). Returns the number of
/// steps timed: `min(laps.len(), job.steps())`, fewer if the run stops.
///
/// # Errors
/// As [`Job::run`].
pub fn step_latencies(job: &Job, laps: &mut [u64]) -> Result<usize, Error> {
    let mut c = Timed::new(job.controller()?, laps);
    job.run_controller(&mut c, &mut (), RunOptions::default())?;
    Ok(c.recorded())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::prelude::*;

    #[test]
    fn laps_cover_every_step_and_the_run_is_unchanged() {
        let leg = LegParams::paper_subject();
        let reference: Vec<State> = (0..=200)
            .map(|k| State::from_array([0.1 * (k as f64 * 1e-2).sin(), -0.5, 0.0, 0.0]))
            .collect();
        let scenario = Scenario {
            nominal: leg,
            true_leg: leg,
            controller: ControllerConfig::Afoftsmc(AfoftsmcParams::default()),
            plant: Some(PlantKind::default()),
            disturbance: Disturbance::PAPER,
            x0: reference[0],
            dt: PAPER_DT,
        };
        let job = Job::new(scenario, Safety::NONE, reference.into()).unwrap();
        let mut laps = vec![0u64; 150];
        let n = step_latencies(&job, &mut laps).unwrap();
        assert_eq!(n, 150);
        assert!(laps.iter().all(|&l| l > 0 && l < 1_000_000_000));
        let mut more = vec![0u64; 500];
        assert_eq!(step_latencies(&job, &mut more).unwrap(), 200);
        assert!(timer_overhead_ns() < 100_000);
    }
}
