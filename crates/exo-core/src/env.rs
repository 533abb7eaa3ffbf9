//! Reinforcement-learning environments: the closed loop of [`crate::sim`] advanced one
//! control step per call, the action entering as the joint torque or as a residual added
//! to a sliding-mode controller's torque.
//!
//! An [`EnvBatch`] holds any number of environments over one set of [`Job`]s, the
//! episodes an environment can be reset to (subjects, strides, disturbances). Every step
//! is the runner's own step function, so the torque passes the same actuator limits and
//! the state the same divergence and joint-range checks as in [`crate::sim::run`], and an
//! episode whose action is the controller's own torque (or a zero residual) is the
//! runner's run of that job, step for step and bit for bit. Steps allocate nothing; a
//! reset allocates only when it switches to a job whose controller differs from the one
//! the environment holds (another controller, its parameters, the nominal leg, `dt` or
//! the actuator limits).
//!
//! # Observation
//!
//! At step `k` (after `k` steps, state `x(k)`), states in the order `[q_hip, q_knee,
//! q̇_hip, q̇_knee]` (rad, rad/s):
//!
//! `[x(k), x_d(k), x_d(k+1)]`, 12 numbers, and with [`EnvConfig::observe_sliding`] the
//! controller's sliding variable of the last step, `s(k−1)` (zero after a reset): 14.
//! At the last step of an episode, `k = N`, the reference has no `x_d(N+1)` and
//! `x_d(N)` stands in for it.
//!
//! # Reward
//!
//! For the step from `k` to `k + 1`, with `e = x_d(k+1) − x(k+1)` and `u` the torque the
//! motors deliver (after any actuator limits; `u(−1) = 0`, motors at rest):
//!
//! `r(k) = −Σ_j [w_q,j e_q,j² + w_v,j e_v,j²] − Σ_j w_u,j (u_j(k) − u_j(k−1))²`
//!
//! minus [`Reward::stop_penalty`] when the step ends the episode at a joint-limit stop;
//! a step that diverges gets `−stop_penalty` alone.

use alloc::vec::Vec;

use nalgebra::Vector2;

use crate::control::{AnyController, ControlOutput, Controller};
use crate::error::{Error, check};
use crate::leg::State;
use crate::limits::Limited;
use crate::plant::{BuiltinPlant, Plant};
use crate::sim::{Job, Recorder, Sample, StepInputs, advance, check_state};

/// What an environment's action is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActionMode {
    /// The joint torque demand `u(k)`, N·m. The job's controller is stepped only when
    /// its sliding variable is observed.
    #[default]
    Torque,
    /// A torque added to the job's controller's torque, N·m.
    Residual,
}

/// The weights of the reward (see the [module docs](self)); every one finite and ≥ 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reward {
    /// `w_q` per joint `[hip, knee]`, 1/rad².
    pub position: [f64; 2],
    /// `w_v` per joint, s²/rad².
    pub velocity: [f64; 2],
    /// `w_u` per joint, 1/(N·m)².
    pub rate: [f64; 2],
    /// Subtracted once at the step that ends an episode at a stop. Every other term is
    /// a cost, so without it ending early would pay.
    pub stop_penalty: f64,
}

impl Reward {
    /// # Errors
    /// [`Error::InvalidParam`] for a weight that is negative or not finite.
    pub fn validate(&self) -> Result<(), Error> {
        for (name, pair) in [
            ("position_weight", self.position),
            ("velocity_weight", self.velocity),
            ("rate_weight", self.rate),
        ] {
            for w in pair {
                check::non_negative(name, w)?;
            }
        }
        check::non_negative("stop_penalty", self.stop_penalty)?;
        Ok(())
    }

    /// The cost terms of one step: tracking error at the new state and torque change.
    #[inline]
    fn cost(&self, x: &State, reference: &State, du: &Vector2<f64>) -> f64 {
        let (eq, ev) = (reference.q - x.q, reference.qd - x.qd);
        (0..2)
            .map(|j| {
                self.position[j] * eq[j] * eq[j]
                    + self.velocity[j] * ev[j] * ev[j]
                    + self.rate[j] * du[j] * du[j]
            })
            .sum()
    }
}

/// How the environments of a batch act, observe and are rewarded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvConfig {
    /// What the action is.
    pub action: ActionMode,
    /// Whether the observation ends with the sliding variable `s(k−1)`.
    pub observe_sliding: bool,
    /// The reward's weights.
    pub reward: Reward,
}

impl EnvConfig {
    /// Numbers in one observation: 12, or 14 with the sliding variable.
    pub fn obs_dim(&self) -> usize {
        if self.observe_sliding { 14 } else { 12 }
    }
}

/// Why an episode ended before its last step, as [`EnvBatch::step_all`] reports it.
pub mod stop {
    /// The episode goes on, or ended at its last step.
    pub const NONE: u8 = 0;
    /// A joint left the job's joint range ([`crate::Error::JointLimit`]).
    pub const JOINT_LIMIT: u8 = 1;
    /// The state, torque or sliding variable stopped being finite
    /// ([`crate::Error::Diverged`]).
    pub const DIVERGED: u8 = 2;
    /// The codes' names, indexed by code.
    pub const NAMES: [&str; 3] = ["", "joint_limit", "diverged"];
}

/// One environment step's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct StepResult {
    /// The step's reward.
    pub reward: f64,
    /// The episode ended at a stop (joint limit, divergence).
    pub terminated: bool,
    /// The episode reached the job's last step.
    pub truncated: bool,
    /// The runner's error that stopped the episode ([`Error::JointLimit`] or
    /// [`Error::Diverged`], with its step, time and joint), if one did.
    pub stop: Option<Error>,
}

impl StepResult {
    /// [`stop`] code of [`StepResult::stop`].
    pub fn stop_code(&self) -> u8 {
        match self.stop {
            None => stop::NONE,
            Some(Error::JointLimit { .. }) => stop::JOINT_LIMIT,
            Some(_) => stop::DIVERGED,
        }
    }
}

/// The torque an environment step demands, as a [`Controller`] so that the runner's step
/// function drives it: the action alone, or the action added to the job's controller's
/// torque. The sliding variable is the job's controller's (zero without one).
#[derive(Debug, Clone)]
struct Actuated {
    smc: Option<AnyController>,
    mode: ActionMode,
    action: Vector2<f64>,
}

impl Controller for Actuated {
    #[inline]
    fn try_step(
        &mut self,
        x: &State,
        x_ref: &State,
        x_ref_next: &State,
    ) -> Result<ControlOutput, Error> {
        let out = match &mut self.smc {
            Some(c) => c.try_step(x, x_ref, x_ref_next)?,
            None => ControlOutput::default(),
        };
        let tau = match self.mode {
            ActionMode::Torque => self.action,
            ActionMode::Residual => out.tau + self.action,
        };
        Ok(ControlOutput { tau, s: out.s })
    }

    fn reset(&mut self) {
        if let Some(c) = &mut self.smc {
            c.reset();
        }
        self.action = Vector2::zeros();
    }
}

/// Keeps the last sample the step function recorded.
struct Last(Option<Sample>);

impl Recorder for Last {
    fn start(&mut self, _steps: usize) -> Result<(), Error> {
        Ok(())
    }

    #[inline]
    fn record(&mut self, sample: &Sample) {
        self.0 = Some(*sample);
    }
}

/// One environment: a job's controller (behind the job's actuator limits), its plant
/// and where the episode is.
#[derive(Debug, Clone)]
struct Slot {
    job: usize,
    /// The controller class ([`EnvBatch`]'s `classes`) `controller` was built for.
    class: usize,
    controller: Limited<Actuated>,
    plant: BuiltinPlant,
    x: State,
    k: usize,
    /// Torque delivered at the last step, `u(k−1)`.
    tau: Vector2<f64>,
    /// Sliding variable of the last step, `s(k−1)`.
    s: Vector2<f64>,
    ended: bool,
}

/// The environment's controller for `job`: its controller (if the action needs it) and
/// the action, behind the job's actuator limits. With no limits the wrapper passes the
/// torque unchanged (a clamp to ±∞), so the runner's bare controller and this agree.
fn controller_for(job: &Job, config: &EnvConfig) -> Result<Limited<Actuated>, Error> {
    let sc = job.scenario();
    let smc = match (config.action, config.observe_sliding) {
        (ActionMode::Torque, false) => None,
        _ => Some(sc.controller.build(sc.nominal, sc.dt)?),
    };
    let actuated = Actuated {
        smc,
        mode: config.action,
        action: Vector2::zeros(),
    };
    Limited::new(actuated, job.safety().actuator, sc.dt)
}

/// True when `a` and `b` need the same controller (so a reset from one to the other
/// keeps the controller's memory, cleared).
fn same_controller(a: &Job, b: &Job) -> bool {
    let (sa, sb) = (a.scenario(), b.scenario());
    sa.controller == sb.controller
        && sa.nominal == sb.nominal
        && sa.dt == sb.dt
        && a.safety().actuator == b.safety().actuator
}

/// Where [`EnvBatch::step_all`] writes, one entry (one row of `obs`) per environment.
pub struct BatchOut<'a> {
    /// Observations, `len × obs_dim`, row-major.
    pub obs: &'a mut [f64],
    /// Rewards.
    pub reward: &'a mut [f64],
    /// Ended at a stop.
    pub terminated: &'a mut [bool],
    /// Reached the last step.
    pub truncated: &'a mut [bool],
    /// [`stop`] codes.
    pub stop: &'a mut [u8],
}

/// Environments over a shared set of jobs, stepped one control step per call, alone
/// ([`EnvBatch::step`]) or all at once ([`EnvBatch::step_all`]).
#[derive(Debug, Clone)]
pub struct EnvBatch {
    jobs: Vec<Job>,
    /// `classes[j]`: the first job that needs the same controller as job `j`.
    classes: Vec<usize>,
    config: EnvConfig,
    envs: Vec<Slot>,
}

fn out_of_range(name: &'static str, index: usize, expected: &'static str) -> Error {
    Error::InvalidLength {
        name,
        len: index,
        expected,
    }
}

impl EnvBatch {
    /// `count` environments over `jobs`, each reset to job 0.
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for no jobs or no environments; [`Error::InvalidSetting`]
    /// for a job without a built-in plant or a job with sensors, delay or motor dynamics
    /// (the environments see the exact state and drive ideal motors; joint friction of
    /// the plant is kept); [`Error::InvalidParam`] for an invalid reward; a controller's
    /// construction errors; the stop at step 0 of job 0 (its `x(0)` outside its joint
    /// range).
    pub fn new(jobs: Vec<Job>, count: usize, config: EnvConfig) -> Result<Self, Error> {
        if jobs.is_empty() {
            return Err(out_of_range("jobs", 0, "at least one job"));
        }
        if count == 0 {
            return Err(out_of_range("environments", 0, "at least one"));
        }
        config.reward.validate()?;
        for job in &jobs {
            job.builtin_plant()?;
            if !job.realism().controller_side_is_ideal() {
                return Err(Error::InvalidSetting {
                    name: "sensing",
                    expected: "ideal sensing and actuation in an environment (the agent \
                               sees the exact state; joint friction is supported)",
                });
            }
        }
        let classes = (0..jobs.len())
            .map(|j| {
                (0..j)
                    .find(|&i| same_controller(&jobs[i], &jobs[j]))
                    .unwrap_or(j)
            })
            .collect();
        let first = Self::slot(&jobs[0], 0, 0, &config)?;
        let mut envs = Vec::new();
        envs.try_reserve_exact(count)
            .map_err(|_| Error::OutOfMemory {
                what: "environments",
                bytes: count.saturating_mul(core::mem::size_of::<Slot>()),
            })?;
        envs.resize(count, first);
        Ok(Self {
            jobs,
            classes,
            config,
            envs,
        })
    }

    /// A fresh environment at step 0 of `job`.
    fn slot(job: &Job, index: usize, class: usize, config: &EnvConfig) -> Result<Slot, Error> {
        let mut slot = Slot {
            job: index,
            class,
            controller: controller_for(job, config)?,
            plant: job.builtin_plant()?,
            x: State::default(),
            k: 0,
            tau: Vector2::zeros(),
            s: Vector2::zeros(),
            ended: false,
        };
        Self::restart(&mut slot, job)?;
        Ok(slot)
    }

    /// Puts `slot` (whose controller is already `job`'s) at step 0 of `job`, as the
    /// runner starts a run.
    fn restart(slot: &mut Slot, job: &Job) -> Result<(), Error> {
        let sc = job.scenario();
        slot.plant = job.builtin_plant()?;
        slot.x = sc.x0;
        slot.k = 0;
        slot.tau = Vector2::zeros();
        slot.s = Vector2::zeros();
        // As the runner: a start outside the joint range is a stop at step 0.
        slot.ended = true;
        check_state(&sc.x0, 0, sc.dt, job.safety().joint_range.as_ref())?;
        slot.plant.reset(&sc.x0)?;
        slot.ended = false;
        Ok(())
    }

    /// The number of environments.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Never true: a batch has at least one environment.
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// The jobs an environment can be reset to.
    pub fn jobs(&self) -> &[Job] {
        &self.jobs
    }

    /// How the environments act, observe and are rewarded.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }

    /// Numbers in one observation ([`EnvConfig::obs_dim`]).
    pub fn obs_dim(&self) -> usize {
        self.config.obs_dim()
    }

    /// The job environment `env` runs and the steps it has done.
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for an environment index out of range.
    pub fn position(&self, env: usize) -> Result<(usize, usize), Error> {
        let slot = self.envs.get(env).ok_or_else(|| Self::no_env(env))?;
        Ok((slot.job, slot.k))
    }

    fn no_env(env: usize) -> Error {
        out_of_range("env", env, "an environment index below len()")
    }

    /// Starts environment `env` at step 0 of job `job`. Allocation-free unless the job
    /// needs another controller than the environment's last one.
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for an index out of range; the controller's construction
    /// errors; the job's stop at step 0 ([`Error::JointLimit`], [`Error::Diverged`]),
    /// after which the environment needs another reset.
    pub fn reset(&mut self, env: usize, job: usize) -> Result<(), Error> {
        let j = self
            .jobs
            .get(job)
            .ok_or_else(|| out_of_range("job", job, "a job index below the number of jobs"))?;
        let class = self.classes.get(job).copied().unwrap_or(job);
        let slot = self.envs.get_mut(env).ok_or_else(|| Self::no_env(env))?;
        if slot.class == class {
            slot.controller.reset();
        } else {
            // Built before the old one is dropped, so a failure leaves the slot whole.
            slot.controller = controller_for(j, &self.config)?;
            slot.class = class;
        }
        slot.job = job;
        Self::restart(slot, j)
    }

    /// Writes environment `env`'s observation (see the [module docs](self)) into `out`.
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for an index out of range or an `out` that is not
    /// [`EnvBatch::obs_dim`] long.
    pub fn observe(&self, env: usize, out: &mut [f64]) -> Result<(), Error> {
        let slot = self.envs.get(env).ok_or_else(|| Self::no_env(env))?;
        if out.len() != self.obs_dim() {
            return Err(out_of_range("obs", out.len(), "obs_dim() numbers"));
        }
        Self::write_obs(&self.jobs[slot.job], slot, out);
        Ok(())
    }

    #[inline]
    fn write_obs(job: &Job, slot: &Slot, out: &mut [f64]) {
        let reference = job.reference();
        let last = reference.len() - 1;
        let now = reference[slot.k.min(last)];
        let next = reference[(slot.k + 1).min(last)];
        out[..4].copy_from_slice(&slot.x.to_array());
        out[4..8].copy_from_slice(&now.to_array());
        out[8..12].copy_from_slice(&next.to_array());
        if out.len() > 12 {
            out[12] = slot.s[0];
            out[13] = slot.s[1];
        }
    }

    /// Advances environment `env` by one control step under `action` (N·m; see
    /// [`ActionMode`]). Allocation-free.
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for an index out of range; [`Error::NonFiniteInput`]
    /// (input `"action"`) for an action that is not finite or beyond ±1e6 N·m
    /// ([`MAX_SAMPLE`](crate::control::MAX_SAMPLE)); [`Error::EpisodeEnded`] when the
    /// episode has ended (reset it). The environment is then unchanged. A joint-limit
    /// stop or a divergence is not an error but the end of the episode
    /// ([`StepResult::stop`]).
    pub fn step(&mut self, env: usize, action: [f64; 2]) -> Result<StepResult, Error> {
        let slot = self.envs.get_mut(env).ok_or_else(|| Self::no_env(env))?;
        Self::check_action(slot, &action)?;
        Self::advance_slot(&self.jobs[slot.job], &self.config, slot, action)
    }

    fn check_action(slot: &Slot, action: &[f64; 2]) -> Result<(), Error> {
        if slot.ended {
            return Err(Error::EpisodeEnded { step: slot.k });
        }
        // Beyond ±1e6 N·m no actuator and no finite plant step: refused as a sample is.
        match action.iter().position(|&a| !crate::control::plausible(a)) {
            None => Ok(()),
            Some(component) => Err(Error::NonFiniteInput {
                input: "action",
                component,
                value: action[component],
            }),
        }
    }

    #[inline]
    fn advance_slot(
        job: &Job,
        config: &EnvConfig,
        slot: &mut Slot,
        action: [f64; 2],
    ) -> Result<StepResult, Error> {
        let sc = job.scenario();
        let inputs = StepInputs {
            reference: job.reference(),
            disturbance: &sc.disturbance,
            dt: sc.dt,
            joint_range: job.safety().joint_range.as_ref(),
        };
        slot.controller.inner_mut().action = Vector2::from(action);
        let mut last = Last(None);
        let outcome = advance(
            &mut slot.controller,
            &mut slot.plant,
            &mut last,
            &inputs,
            slot.k,
            &mut slot.x,
        );
        let stop = match outcome {
            Ok(()) => None,
            Err(e @ (Error::JointLimit { .. } | Error::Diverged { .. })) => Some(e),
            Err(e) => {
                slot.ended = true;
                return Err(e);
            }
        };
        slot.k += 1;
        let previous = slot.tau;
        if let Some(sample) = last.0 {
            slot.tau = sample.tau;
            slot.s = sample.s;
        }
        let penalty = config.reward.stop_penalty;
        let reward = match stop {
            Some(Error::Diverged { .. }) => -penalty,
            _ => {
                let reference = &inputs.reference[slot.k];
                let cost = config
                    .reward
                    .cost(&slot.x, reference, &(slot.tau - previous));
                if stop.is_some() {
                    -cost - penalty
                } else {
                    -cost
                }
            }
        };
        let terminated = stop.is_some();
        let truncated = !terminated && slot.k == job.steps();
        slot.ended = terminated || truncated;
        Ok(StepResult {
            reward,
            terminated,
            truncated,
            stop,
        })
    }

    /// Every environment one step, with the autoreset of Gymnasium's vector
    /// environments (next-step mode): an environment whose `reset_to` entry is a job
    /// index (≥ 0) is reset to that job instead of stepped (its action is ignored, its
    /// reward 0, both flags false); the others are stepped under their row of `actions`
    /// (`len × 2`, row-major). Each entry of `out` then holds the environment's outcome
    /// and its observation. Allocation-free unless a reset needs another controller.
    ///
    /// # Errors
    /// [`Error::InvalidLength`] for buffers of the wrong length or a job index out of
    /// range; [`Error::NonFiniteInput`] and [`Error::EpisodeEnded`] as in
    /// [`EnvBatch::step`]. These are checked for every environment before any is
    /// stepped, so the batch is then unchanged. A reset's own errors (see
    /// [`EnvBatch::reset`]) stop the call there.
    pub fn step_all(
        &mut self,
        actions: &[f64],
        reset_to: &[i64],
        out: BatchOut<'_>,
    ) -> Result<(), Error> {
        let (n, dim) = (self.envs.len(), self.obs_dim());
        for (name, len, want) in [
            ("actions", actions.len(), 2 * n),
            ("reset_to", reset_to.len(), n),
            ("obs", out.obs.len(), dim * n),
            ("reward", out.reward.len(), n),
            ("terminated", out.terminated.len(), n),
            ("truncated", out.truncated.len(), n),
            ("stop", out.stop.len(), n),
        ] {
            if len != want {
                return Err(out_of_range(
                    name,
                    len,
                    "one entry per environment (obs_dim per row of obs, 2 per row of actions)",
                ));
            }
        }
        for (i, slot) in self.envs.iter().enumerate() {
            match usize::try_from(reset_to[i]) {
                Ok(job) if job >= self.jobs.len() => {
                    return Err(out_of_range(
                        "reset_to",
                        job,
                        "a job index below the number of jobs (or < 0: no reset)",
                    ));
                }
                Ok(_) => {}
                Err(_) => Self::check_action(slot, &[actions[2 * i], actions[2 * i + 1]])?,
            }
        }
        for i in 0..n {
            let result = match usize::try_from(reset_to[i]) {
                Ok(job) => {
                    self.reset(i, job)?;
                    StepResult {
                        reward: 0.0,
                        terminated: false,
                        truncated: false,
                        stop: None,
                    }
                }
                Err(_) => {
                    let slot = &mut self.envs[i];
                    let job = &self.jobs[slot.job];
                    Self::advance_slot(
                        job,
                        &self.config,
                        slot,
                        [actions[2 * i], actions[2 * i + 1]],
                    )?
                }
            };
            let slot = &self.envs[i];
            Self::write_obs(
                &self.jobs[slot.job],
                slot,
                &mut out.obs[i * dim..(i + 1) * dim],
            );
            out.reward[i] = result.reward;
            out.terminated[i] = result.terminated;
            out.truncated[i] = result.truncated;
            out.stop[i] = result.stop_code();
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerConfig;
    use crate::leg::LegParams;
    use crate::plant::{Disturbance, PlantKind};
    use crate::sim::{Safety, Scenario, Trace};
    use alloc::sync::Arc;
    use alloc::vec;

    const REWARD: Reward = Reward {
        position: [1e4, 1e4],
        velocity: [1.0, 1.0],
        rate: [1e-4, 1e-4],
        stop_penalty: 100.0,
    };

    fn job(controller: &str, steps: usize, safety: Safety) -> Job {
        let dt = 1e-3;
        let reference: Arc<[State]> = (0..=steps)
            .map(|k| {
                let t = k as f64 * dt;
                State::from_array([
                    0.3 * libm::sin(5.0 * t),
                    -0.5,
                    1.5 * libm::cos(5.0 * t),
                    0.0,
                ])
            })
            .collect();
        let leg = LegParams::paper_subject();
        let sc = Scenario {
            nominal: leg,
            true_leg: leg,
            controller: ControllerConfig::default_for(controller).unwrap(),
            plant: Some(PlantKind::default()),
            disturbance: Disturbance::PAPER,
            x0: State::from_array([0.0, -0.45, 0.0, 0.0]),
            dt,
        };
        Job::new(sc, safety, reference).unwrap()
    }

    fn config(action: ActionMode) -> EnvConfig {
        EnvConfig {
            action,
            observe_sliding: true,
            reward: REWARD,
        }
    }

    #[test]
    fn zero_residual_is_the_runner_and_episodes_end_at_the_last_step() {
        for name in ControllerConfig::NAMES {
            let j = job(name, 300, Safety::NONE);
            let mut trace = Trace::default();
            j.run(&mut trace, Default::default()).unwrap();
            let mut batch =
                EnvBatch::new(vec![j.clone()], 1, config(ActionMode::Residual)).unwrap();
            // Two episodes: the second one starts from a reset controller.
            for _ in 0..2 {
                batch.reset(0, 0).unwrap();
                for k in 0..300 {
                    let r = batch.step(0, [0.0, 0.0]).unwrap();
                    assert_eq!(r.truncated, k == 299);
                    assert!(!r.terminated);
                    let mut obs = [0.0; 14];
                    batch.observe(0, &mut obs).unwrap();
                    if k + 1 < 300 {
                        let s = trace.sample(k + 1);
                        assert_eq!(&obs[..4], &s.x.to_array()[..], "{name} step {k}");
                        assert_eq!(&obs[12..], &[trace.s()[0][k], trace.s()[1][k]][..]);
                    }
                }
                assert_eq!(
                    batch.step(0, [0.0, 0.0]),
                    Err(Error::EpisodeEnded { step: 300 })
                );
            }
        }
    }

    #[test]
    fn joint_limit_terminates_with_the_penalty() {
        let safety = Safety {
            joint_range: Some(crate::limits::JointRange {
                min: [-0.2, -1.0],
                max: [0.2, 0.0],
            }),
            ..Safety::NONE
        };
        let mut batch = EnvBatch::new(
            vec![job("csmc", 1000, safety)],
            1,
            config(ActionMode::Torque),
        )
        .unwrap();
        let mut k = 0;
        let r = loop {
            let r = batch.step(0, [80.0, 0.0]).unwrap();
            k += 1;
            if r.terminated || r.truncated {
                break r;
            }
        };
        assert!(r.terminated && !r.truncated);
        assert!(matches!(r.stop, Some(Error::JointLimit { joint: 0, step, .. }) if step == k));
        assert_eq!(r.stop_code(), stop::JOINT_LIMIT);
        assert!(r.reward < -REWARD.stop_penalty);
    }

    #[test]
    fn step_all_autoresets_and_checks_before_stepping() {
        let jobs = vec![
            job("afoftsmc", 5, Safety::NONE),
            job("csmc", 5, Safety::NONE),
        ];
        let mut batch = EnvBatch::new(jobs, 2, config(ActionMode::Residual)).unwrap();
        let mut obs = [0.0; 28];
        let (mut rew, mut term, mut trunc, mut code) = ([0.0; 2], [false; 2], [false; 2], [0u8; 2]);
        let mut call = |b: &mut EnvBatch, actions: &[f64], reset: &[i64]| {
            b.step_all(
                actions,
                reset,
                BatchOut {
                    obs: &mut obs,
                    reward: &mut rew,
                    terminated: &mut term,
                    truncated: &mut trunc,
                    stop: &mut code,
                },
            )
            .map(|()| rew)
        };
        for _ in 0..5 {
            call(&mut batch, &[0.0; 4], &[-1, -1]).unwrap();
        }
        assert_eq!(batch.position(0).unwrap(), (0, 5));
        // Ended: stepping env 0 again is refused, and nothing moves.
        assert!(call(&mut batch, &[0.0; 4], &[-1, 1]).is_err());
        assert_eq!(batch.position(1).unwrap(), (0, 5));
        let rewards = call(&mut batch, &[f64::NAN; 4], &[1, 0]).unwrap();
        assert_eq!(batch.position(0).unwrap(), (1, 0));
        assert_eq!(rewards, [0.0, 0.0]);
        assert!(
            call(&mut batch, &[f64::NAN, 0.0, 0.0, 0.0], &[-1, -1]).is_err(),
            "a NaN action is refused"
        );
        assert_eq!(batch.position(1).unwrap(), (0, 0));
        assert!(call(&mut batch, &[0.0; 4], &[2, -1]).is_err());
    }

    #[test]
    fn refuses_bad_inputs() {
        let j = job("csmc", 5, Safety::NONE);
        assert!(EnvBatch::new(vec![], 1, config(ActionMode::Torque)).is_err());
        assert!(EnvBatch::new(vec![j.clone()], 0, config(ActionMode::Torque)).is_err());
        let mut bad = config(ActionMode::Torque);
        bad.reward.rate = [-1.0, 0.0];
        assert!(EnvBatch::new(vec![j.clone()], 1, bad).is_err());
        let mut batch = EnvBatch::new(vec![j], 1, config(ActionMode::Torque)).unwrap();
        assert!(batch.reset(1, 0).is_err() && batch.reset(0, 1).is_err());
        assert!(matches!(
            batch.step(0, [f64::INFINITY, 0.0]),
            Err(Error::NonFiniteInput {
                input: "action",
                component: 0,
                ..
            })
        ));
        // An absurd finite torque too, as a controller's sample is.
        assert!(matches!(
            batch.step(0, [0.0, -1.0000001e6]),
            Err(Error::NonFiniteInput {
                input: "action",
                component: 1,
                ..
            })
        ));
        assert_eq!(batch.position(0).unwrap(), (0, 0));
    }

    #[test]
    fn realistic_jobs_keep_friction_and_refuse_sensors_and_delay() {
        use crate::actuation::ActuationSpec;
        use crate::plant::JointLoad;
        use crate::sensing::SensingSpec;
        use crate::sim::Realism;
        let with = |realism| job("csmc", 5, Safety::NONE).with_realism(realism).unwrap();
        let friction = Realism {
            joints: JointLoad {
                viscous: [1.0, 1.0],
                ..JointLoad::NONE
            },
            ..Realism::NONE
        };
        assert!(EnvBatch::new(vec![with(friction)], 1, config(ActionMode::Torque)).is_ok());
        let encoders = Realism {
            sensing: SensingSpec {
                counts: Some([4096; 2]),
                ..SensingSpec::OFF
            },
            ..Realism::NONE
        };
        let delay = Realism {
            actuation: ActuationSpec {
                delay: 2,
                ..ActuationSpec::IDEAL
            },
            ..Realism::NONE
        };
        for realism in [encoders, delay] {
            assert!(matches!(
                EnvBatch::new(vec![with(realism)], 1, config(ActionMode::Torque)),
                Err(Error::InvalidSetting {
                    name: "sensing",
                    ..
                })
            ));
        }
    }
}
