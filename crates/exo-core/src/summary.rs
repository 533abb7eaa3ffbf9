//! A run reduced to one row of indicators as it runs, with no trace kept.
//!
//! [`Summary`] is a [`Recorder`] that folds each step into a few dozen accumulators
//! (allocation-free, a fixed size whatever the run's length), and [`Summary::finish`]
//! turns them into a [`SummaryRow`]: the values of [`COLUMNS`] plus the run's
//! [`Outcome`]. [`summarize`] and [`summarize_batch`] run jobs this way; the batch is
//! [`simulate_batch`] with this recorder.
//!
//! The column list ([`JOINT_METRICS`] per joint of [`JOINTS`], then [`RUN_METRICS`]) is
//! the one definition of a study's metric columns: the Python layer reads it (with the
//! units) instead of repeating it.
//!
//! Windows, with `e(k) = q_ref(k) − q(k)` over the recorded samples `k = 0..n−1` of a run
//! of N steps (`n = N` when it finished):
//!
//! - `rmse`, `mae`, `mte`: every sample `k = 0..n−1` (`e(0)` is the initial error);
//! - `*_paper`: `k = 1..n−1` (the paper's sums start at `k = 1`);
//! - `late_max`: `k ≥ ⌈N/2⌉`, i.e. `t_k ≥ duration / 2` of the planned duration;
//! - `peak_dtau`, `chattering`: the changes `τ(k) − τ(k−1)`, `k = 1..n−1`.
//!
//! A column whose window holds no sample is NaN (a run stopped at step 0 or 1, or before
//! half its duration for `late_max`). The RMSE accumulates `(|e| / max|e|)²` with a
//! running maximum (LAPACK's `dlassq` update), so it neither underflows nor overflows
//! where `e²` would.

use alloc::vec::Vec;
use core::borrow::Borrow;
use core::sync::atomic::AtomicBool;

use nalgebra::Vector2;

use crate::error::Error;
use crate::limits::ActuatorLimits;
use crate::sim::{Job, Recorder, RunOptions, Sample, simulate_batch};

/// One indicator: its name (without the joint prefix for a per-joint one), SI unit (`"1"`
/// for a ratio) and meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Metric {
    /// Column name, or its suffix after `hip_` / `knee_`.
    pub name: &'static str,
    /// SI unit; `"1"` for a ratio.
    pub unit: &'static str,
    /// What it measures, in words.
    pub description: &'static str,
}

/// The joints, in the order of the per-joint columns.
pub const JOINTS: [&str; 2] = ["hip", "knee"];

/// Indicators computed for each joint; column `"{joint}_{name}"`.
pub const JOINT_METRICS: [Metric; 11] = [
    Metric {
        name: "rmse",
        unit: "rad",
        description: "RMSE of q_ref - q over k = 0..N-1 (exoctl's window)",
    },
    Metric {
        name: "mae",
        unit: "rad",
        description: "mean |q_ref - q| over k = 0..N-1",
    },
    Metric {
        name: "mte",
        unit: "rad",
        description: "max |q_ref - q| over k = 0..N-1 (Table 1's MTE)",
    },
    Metric {
        name: "rmse_paper",
        unit: "rad",
        description: "RMSE over k = 1..N-1 (the paper's sum from k = 1; no e(0))",
    },
    Metric {
        name: "mae_paper",
        unit: "rad",
        description: "mean |e| over k = 1..N-1",
    },
    Metric {
        name: "mte_paper",
        unit: "rad",
        description: "max |e| over k = 1..N-1",
    },
    Metric {
        name: "late_max",
        unit: "rad",
        description: "max |e| over t >= duration / 2",
    },
    Metric {
        name: "peak_tau",
        unit: "N·m",
        description: "max |tau(k)|",
    },
    Metric {
        name: "peak_dtau",
        unit: "N·m/s",
        description: "max |tau(k) - tau(k-1)| / T",
    },
    Metric {
        name: "chattering",
        unit: "N·m per step",
        description: "mean |tau(k) - tau(k-1)| over k = 1..N-1",
    },
    Metric {
        name: "energy",
        unit: "J",
        description: "actuator energy sum_k |tau(k) qd(k)| T (ZOH torque, step-start speed)",
    },
];

/// Indicators of the whole run, after the per-joint ones.
pub const RUN_METRICS: [Metric; 1] = [Metric {
    name: "saturated",
    unit: "1",
    description: "fraction of steps with a joint at its torque or torque-rate limit (0 without limits)",
}];

/// The number of columns of a [`SummaryRow`]: every joint's [`JOINT_METRICS`], then
/// [`RUN_METRICS`].
pub const COLUMNS: usize = JOINTS.len() * JOINT_METRICS.len() + RUN_METRICS.len();

/// Column `i` of a row: the joint it belongs to (`None` for a run-level one) and its
/// indicator; `None` past the last column.
pub fn column(i: usize) -> Option<(Option<&'static str>, &'static Metric)> {
    let per_joint = JOINT_METRICS.len();
    if i < JOINTS.len() * per_joint {
        Some((Some(JOINTS[i / per_joint]), &JOINT_METRICS[i % per_joint]))
    } else {
        RUN_METRICS
            .get(i - JOINTS.len() * per_joint)
            .map(|m| (None, m))
    }
}

/// How a run ended, as a study records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every step ran.
    Ok,
    /// A state, torque or sliding variable stopped being finite.
    Diverged,
    /// A joint left its range: the run stopped safely.
    JointLimit,
}

impl SummaryRow {
    /// The step at which a run that did not finish stopped (the `step` of its error).
    pub fn stop_step(&self) -> Option<usize> {
        match self.stop {
            Some(Error::Diverged { step, .. } | Error::JointLimit { step, .. }) => Some(step),
            _ => None,
        }
    }
}

impl Outcome {
    /// The names of the outcomes, in declaration order.
    pub const NAMES: [&'static str; 3] = ["ok", "diverged", "joint_limit"];

    /// Its name: `"ok"`, `"diverged"` or `"joint_limit"`.
    pub fn name(self) -> &'static str {
        Self::NAMES[self as usize]
    }
}

/// One run reduced to its indicators.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// The values of the columns, in [`column()`] order (NaN where a window is empty).
    pub values: [f64; COLUMNS],
    /// How the run ended.
    pub outcome: Outcome,
    /// What stopped a run that did not finish ([`Error::Diverged`] or
    /// [`Error::JointLimit`]).
    pub stop: Option<Error>,
    /// The steps recorded: every step of a finished run, those before `stop_step` else.
    pub steps: usize,
}

/// Running sums and extremes of one joint.
#[derive(Debug, Clone, Copy, Default)]
struct JointSums {
    /// `|e(0)|`.
    e0: f64,
    /// `Σ_{k≥1} |e(k)|`.
    abs_sum: f64,
    /// `max_{k≥1} |e(k)|`, also the scale of `ssq`.
    max: f64,
    /// `1 / max` (0 while `max` is 0).
    inv_max: f64,
    /// `Σ_{k≥1} (|e(k)| / max)²`.
    ssq: f64,
    /// `max |e(k)|` over `k ≥ ⌈N/2⌉`.
    late_max: f64,
    /// `max |τ(k)|`.
    peak_tau: f64,
    /// `max_{k≥1} |τ(k) − τ(k−1)|`.
    peak_dtau: f64,
    /// `Σ_{k≥1} |τ(k) − τ(k−1)|`.
    dtau_sum: f64,
    /// `Σ_k |τ(k) q̇(k)|`.
    work: f64,
}

impl JointSums {
    #[inline]
    fn add_error(&mut self, k: usize, e: f64, late: bool) {
        let a = e.abs();
        if late {
            self.late_max = self.late_max.max(a);
        }
        if k == 0 {
            self.e0 = a;
            return;
        }
        self.abs_sum += a;
        if a > self.max {
            // Rescale the sum to the new maximum (dlassq): one division on the rare steps
            // that raise it, a multiplication on the others.
            let r = self.max / a;
            self.ssq = 1.0 + self.ssq * r * r;
            self.max = a;
            self.inv_max = 1.0 / a;
        } else {
            let r = a * self.inv_max;
            self.ssq += r * r;
        }
    }

    /// `[rmse, mae, mte, rmse_paper, mae_paper, mte_paper, late_max, peak_tau, peak_dtau,
    /// chattering, energy]` over `n` recorded samples of a run of `steps` steps.
    fn values(&self, n: usize, late_from: usize, dt: f64) -> [f64; 11] {
        let nan = f64::NAN;
        if n == 0 {
            return [nan; 11];
        }
        let nf = n as f64;
        let mte = self.e0.max(self.max);
        // The whole window's sum of squares on the scale of its maximum.
        let rmse = if mte > 0.0 && mte.is_finite() {
            let (r0, r1) = (self.e0 / mte, self.max / mte);
            mte * crate::math::sqrt((r0 * r0 + self.ssq * r1 * r1) / nf)
        } else {
            mte
        };
        let mae = (self.e0 + self.abs_sum) / nf;
        let (rmse_p, mae_p, mte_p, peak_dtau, chattering) = if n >= 2 {
            let m = (n - 1) as f64;
            (
                self.max * crate::math::sqrt(self.ssq / m),
                self.abs_sum / m,
                self.max,
                self.peak_dtau / dt,
                self.dtau_sum / m,
            )
        } else {
            (nan, nan, nan, nan, nan)
        };
        let late = if n > late_from { self.late_max } else { nan };
        [
            rmse,
            mae,
            mte,
            rmse_p,
            mae_p,
            mte_p,
            late,
            self.peak_tau,
            peak_dtau,
            chattering,
            self.work * dt,
        ]
    }
}

/// The metrics-only recorder: see the [module documentation](self).
///
/// It needs the run's period and actuator limits: [`Summary::new`] takes them, and a
/// [`Job`] gives its own to any recorder it runs ([`Recorder::prepare`]), so
/// `Summary::default()` works for jobs and is refused by [`Recorder::start`] otherwise.
#[derive(Debug, Clone)]
pub struct Summary {
    dt: f64,
    /// `max_torque (1 − 10⁻¹²)`: a delivered torque at or above it is at the limit.
    torque_at_limit: [f64; 2],
    /// `max_rate T (1 − 10⁻⁹)`: a change at or above it is at the rate limit (the
    /// tolerance covers the rounding of `τ(k−1) + max_rate T − τ(k−1)`).
    rate_at_limit: [f64; 2],
    late_from: usize,
    len: usize,
    saturated: usize,
    previous: Vector2<f64>,
    joints: [JointSums; 2],
}

impl Default for Summary {
    /// Not configured: a [`Job`] configures it when it runs it.
    fn default() -> Self {
        Self {
            dt: f64::NAN,
            torque_at_limit: [f64::INFINITY; 2],
            rate_at_limit: [f64::INFINITY; 2],
            late_from: 0,
            len: 0,
            saturated: 0,
            previous: Vector2::zeros(),
            joints: [JointSums::default(); 2],
        }
    }
}

impl Summary {
    /// A recorder for runs at period `dt` behind `limits` (for `saturated`;
    /// [`ActuatorLimits::NONE`] for none).
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for a bad `dt` or bad limits.
    pub fn new(dt: f64, limits: &ActuatorLimits) -> Result<Self, Error> {
        crate::error::check::positive("dt", dt)?;
        limits.validate()?;
        let mut s = Self::default();
        s.configure(dt, limits);
        Ok(s)
    }

    fn configure(&mut self, dt: f64, limits: &ActuatorLimits) {
        self.dt = dt;
        self.torque_at_limit = limits.max_torque.map(|m| m * (1.0 - 1e-12));
        self.rate_at_limit = limits.max_rate.map(|m| m * dt * (1.0 - 1e-9));
    }

    /// Steps recorded by the last run.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The column values of the steps recorded so far, in [`column()`] order.
    pub fn values(&self) -> [f64; COLUMNS] {
        let mut out = [f64::NAN; COLUMNS];
        let per_joint = JOINT_METRICS.len();
        for (j, sums) in self.joints.iter().enumerate() {
            out[j * per_joint..(j + 1) * per_joint].copy_from_slice(&sums.values(
                self.len,
                self.late_from,
                self.dt,
            ));
        }
        if self.len > 0 {
            out[COLUMNS - 1] = self.saturated as f64 / self.len as f64;
        }
        out
    }

    /// The row of the run that just ended with `result`: a finished run, or one that
    /// diverged or reached its joint limit (its row covers the steps before it stopped).
    ///
    /// # Errors
    /// Any other error of the run (interrupted, the plant failed, bad input), unchanged.
    pub fn finish(&self, result: Result<(), Error>) -> Result<SummaryRow, Error> {
        let (outcome, stop) = match result {
            Ok(()) => (Outcome::Ok, None),
            Err(e @ Error::Diverged { .. }) => (Outcome::Diverged, Some(e)),
            Err(e @ Error::JointLimit { .. }) => (Outcome::JointLimit, Some(e)),
            Err(e) => return Err(e),
        };
        Ok(SummaryRow {
            values: self.values(),
            outcome,
            stop,
            steps: self.len,
        })
    }
}

impl Recorder for Summary {
    fn prepare(&mut self, job: &Job) {
        self.configure(job.scenario().dt, &job.safety().actuator);
    }

    fn start(&mut self, steps: usize) -> Result<(), Error> {
        crate::error::check::positive("dt", self.dt)?;
        self.late_from = steps.div_ceil(2);
        self.len = 0;
        self.saturated = 0;
        self.previous = Vector2::zeros();
        self.joints = [JointSums::default(); 2];
        Ok(())
    }

    #[inline]
    fn record(&mut self, x: &Sample) {
        let k = x.k;
        let late = k >= self.late_from;
        let mut hit = false;
        for (j, sums) in self.joints.iter_mut().enumerate() {
            sums.add_error(k, x.reference.q[j] - x.x.q[j], late);
            let tau = x.tau[j];
            sums.peak_tau = sums.peak_tau.max(tau.abs());
            sums.work += (tau * x.x.qd[j]).abs();
            hit |= tau.abs() >= self.torque_at_limit[j];
            if k > 0 {
                let d = (tau - self.previous[j]).abs();
                sums.peak_dtau = sums.peak_dtau.max(d);
                sums.dtau_sum += d;
                hit |= d >= self.rate_at_limit[j];
            }
        }
        self.saturated += usize::from(hit);
        self.previous = x.tau;
        self.len = k + 1;
    }
}

/// Runs `job` (on its built-in plant unless `options` gives one) into a [`Summary`].
///
/// # Errors
/// As [`Summary::finish`]; and [`Job::run`]'s errors before the first step.
pub fn summarize(job: &Job, options: RunOptions<'_>) -> Result<SummaryRow, Error> {
    let mut summary = Summary::default();
    let result = job.run(&mut summary, options);
    summary.finish(result)
}

/// [`summarize`] of every job on its built-in plant, on every core: [`simulate_batch`]
/// with a [`Summary`] per thread, so each row is bit-identical to [`summarize`] of its
/// job alone. When `stop` is set, runs end with [`Error::Interrupted`].
pub fn summarize_batch<J>(jobs: &[J], stop: &AtomicBool) -> Vec<Result<SummaryRow, Error>>
where
    J: Borrow<Job> + Sync,
{
    simulate_batch(jobs, Summary::default, |_, s, r| s.finish(r), stop)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::leg::State;

    fn sample(k: usize, e: [f64; 2], tau: [f64; 2], qd: [f64; 2]) -> Sample {
        let z = Vector2::zeros();
        Sample {
            k,
            t: k as f64,
            x: State::new(z, Vector2::from(qd)),
            reference: State::new(Vector2::from(e), z),
            tau: Vector2::from(tau),
            s: z,
            disturbance: z,
        }
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-15 * b.abs().max(1e-300)
    }

    /// Hip: e = [3, −4, 0, 2], τ = [1, −1, 2, 2], q̇ = [1, 2, −1, 0.5], T = 0.5; the knee
    /// all zeros; hip torque limit 2 N·m and rate 4 N·m/s (2 N·m per step).
    fn hand_run(n: usize) -> Summary {
        let limits = ActuatorLimits {
            max_torque: [2.0, f64::INFINITY],
            max_rate: [4.0, f64::INFINITY],
        };
        let mut s = Summary::new(0.5, &limits).unwrap();
        s.start(4).unwrap();
        let e = [3.0, -4.0, 0.0, 2.0];
        let tau = [1.0, -1.0, 2.0, 2.0];
        let qd = [1.0, 2.0, -1.0, 0.5];
        for k in 0..n {
            s.record(&sample(k, [e[k], 0.0], [tau[k], 0.0], [qd[k], 0.0]));
        }
        s
    }

    #[test]
    fn row_matches_a_hand_computation() {
        let row = hand_run(4).finish(Ok(())).unwrap();
        let want = [
            (29.0f64 / 4.0).sqrt(), // rmse
            9.0 / 4.0,              // mae
            4.0,                    // mte
            (20.0f64 / 3.0).sqrt(), // rmse_paper
            2.0,                    // mae_paper
            4.0,                    // mte_paper
            2.0,                    // late_max: k >= 2
            2.0,                    // peak_tau
            3.0 / 0.5,              // peak_dtau
            5.0 / 3.0,              // chattering
            (1.0 + 2.0 + 2.0 + 1.0) * 0.5,
        ];
        for (i, w) in want.iter().enumerate() {
            assert!(
                close(row.values[i], *w),
                "{:?}: {} vs {w}",
                column(i),
                row.values[i]
            );
            assert_eq!(row.values[11 + i], 0.0, "{:?}", column(11 + i));
        }
        // k = 1 (rate: |−1 − 1| = 2), k = 2 and 3 (torque 2).
        assert_eq!(row.values[COLUMNS - 1], 0.75);
        assert_eq!(
            (row.outcome, row.stop_step(), row.steps),
            (Outcome::Ok, None, 4)
        );
    }

    #[test]
    fn empty_windows_are_nan_and_stopped_runs_keep_their_outcome() {
        let one = hand_run(1)
            .finish(Err(Error::Diverged { step: 1, t: 0.5 }))
            .unwrap();
        assert_eq!(
            (one.outcome, one.stop_step(), one.steps),
            (Outcome::Diverged, Some(1), 1)
        );
        assert_eq!(one.values[0], 3.0);
        assert_eq!(one.values[2], 3.0);
        for i in [3, 4, 5, 6, 8, 9] {
            assert!(one.values[i].is_nan(), "{:?}", column(i));
        }
        let none = hand_run(0)
            .finish(Err(Error::JointLimit {
                step: 0,
                t: 0.0,
                joint: 1,
                q: 1.0,
            }))
            .unwrap();
        assert_eq!(
            (none.outcome, none.stop_step()),
            (Outcome::JointLimit, Some(0))
        );
        assert!(none.values.iter().all(|v| v.is_nan()));
        let stopped = hand_run(2).finish(Err(Error::Interrupted { step: 2, t: 1.0 }));
        assert!(matches!(stopped, Err(Error::Interrupted { .. })));
    }

    #[test]
    fn rmse_neither_underflows_nor_overflows() {
        for scale in [1e-200, 1e200] {
            let mut s = Summary::new(1.0, &ActuatorLimits::NONE).unwrap();
            s.start(3).unwrap();
            for (k, e) in [3.0, 4.0, 0.0].into_iter().enumerate() {
                s.record(&sample(k, [e * scale, 0.0], [0.0; 2], [0.0; 2]));
            }
            let v = s.values();
            assert!(close(v[0], scale * (25.0f64 / 3.0).sqrt()), "{}", v[0]);
            assert!(close(v[3], scale * (16.0f64 / 2.0).sqrt()), "{}", v[3]);
        }
    }

    #[test]
    fn columns_are_named_once() {
        assert_eq!(COLUMNS, 23);
        assert_eq!(column(0), Some((Some("hip"), &JOINT_METRICS[0])));
        assert_eq!(column(11).map(|c| c.0), Some(Some("knee")));
        assert_eq!(column(22), Some((None, &RUN_METRICS[0])));
        assert_eq!(column(23), None);
        assert_eq!(Outcome::JointLimit.name(), "joint_limit");
    }

    #[test]
    fn an_unconfigured_summary_is_refused() {
        assert!(Summary::default().start(10).is_err());
    }
}
