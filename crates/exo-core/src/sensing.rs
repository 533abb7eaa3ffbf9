//! Sensing: what the controller sees of the leg.
//!
//! The paper's controllers read the exact state `x(k)`. A real exoskeleton reads joint
//! encoders: angles quantised to a count, with some noise, and a velocity that must be
//! estimated from them. [`SensingSpec`] describes that chain per joint and [`Sensor`] runs
//! it, one sample per control step, without allocating:
//!
//! 1. quantisation to `counts` per revolution (`round(q / r) r` with `r = 2π / counts`);
//! 2. additive Gaussian noise of standard deviation `noise` (rad), from a generator seeded
//!    by the run's seed (xoshiro256++ from `rand_xoshiro`, Box–Muller for the normals), so
//!    a seed gives the same run alone, in a batch, on any thread;
//! 3. the velocity the controller sees ([`Velocity`]): the exact one, a backward
//!    difference of the measured angle, that difference through a first-order low-pass,
//!    or Levant's robust exact differentiator.
//!
//! [`SensingSpec::OFF`] (the default) is the paper's exact state: the runner then passes
//! `x(k)` through untouched, bit for bit.

use nalgebra::Vector2;
use rand_xoshiro::Xoshiro256PlusPlus;
use rand_xoshiro::rand_core::{RngCore, SeedableRng};

use crate::error::{Error, check};
use crate::leg::State;
use crate::math::{cos, exp, ln, round, sgn, sin, sqrt};

/// The largest encoder resolution accepted, counts per revolution (2³⁰: far beyond any
/// encoder, and still exactly representable steps).
pub const MAX_COUNTS: u32 = 1 << 30;

/// Levant's differentiator gains λ₀ = 1.1, λ₁ = 1.5 (Levant 1998, Automatica 34(3),
/// eq. 7 and the choice α = 1.1 C, λ = 1.5 C^½ below it; Levant 2003, Int. J. Control
/// 76(9/10), the first-order row of the gain list).
pub const LEVANT_LAMBDA0: f64 = 1.1;
/// See [`LEVANT_LAMBDA0`].
pub const LEVANT_LAMBDA1: f64 = 1.5;

/// How the controller's velocity is obtained from the measured angles.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Velocity {
    /// The exact joint velocity (a perfect velocity sensor; noise is not added to it).
    True,
    /// `(q_m(k) − q_m(k−1)) / T` of the measured angle.
    BackwardDifference,
    /// The backward difference through a first-order low-pass of cutoff `cutoff` Hz,
    /// discretised exactly for a held input: `v ← v + (1 − e^{−2π f_c T}) (d − v)`.
    LowPass {
        /// Cutoff frequency, Hz (> 0).
        cutoff: f64,
    },
    /// Levant's first-order robust exact differentiator, explicit Euler at period T:
    ///
    /// `z₀ ← z₀ + T (−λ₁ L^½ |z₀ − f|^½ sign(z₀ − f) + z₁)`,
    /// `z₁ ← z₁ − T λ₀ L sign(z₀ − f)`,
    ///
    /// with `f` the measured angle; `z₁` is the velocity. Exact after a finite time for
    /// a signal whose second derivative is bounded by `L` (continuous time), within
    /// `O(L T)` when sampled at T and `O((L ε)^½)` under noise of size ε.
    Levant {
        /// `L`, a bound on |q̈| of the measured signal, rad/s² (> 0).
        lipschitz: f64,
        /// λ₀ (> 0); [`LEVANT_LAMBDA0`] from the literature.
        lambda0: f64,
        /// λ₁ (> 0); [`LEVANT_LAMBDA1`] from the literature.
        lambda1: f64,
    },
}

impl Velocity {
    /// The names of the estimators, as scenario files spell them.
    pub const NAMES: [&'static str; 4] = ["true", "backward_difference", "low_pass", "levant"];

    /// The estimator called `name`; `cutoff` is used by `low_pass`, the last three by
    /// `levant`. Parameters a kind does not use are still checked.
    ///
    /// # Errors
    /// [`Error::UnknownName`] for another name; [`Error::InvalidParam`] for a value out
    /// of range.
    pub fn from_name(
        name: &str,
        cutoff: f64,
        lipschitz: f64,
        lambda0: f64,
        lambda1: f64,
    ) -> Result<Self, Error> {
        check::positive("sensing.cutoff", cutoff)?;
        check::positive("sensing.lipschitz", lipschitz)?;
        check::positive("sensing.lambda0", lambda0)?;
        check::positive("sensing.lambda1", lambda1)?;
        Ok(match name {
            "true" => Self::True,
            "backward_difference" => Self::BackwardDifference,
            "low_pass" => Self::LowPass { cutoff },
            "levant" => Self::Levant {
                lipschitz,
                lambda0,
                lambda1,
            },
            _ => return Err(check::unknown("sensing.velocity", name, &Self::NAMES)),
        })
    }

    /// Its name in [`Velocity::NAMES`].
    pub fn name(&self) -> &'static str {
        match self {
            Self::True => "true",
            Self::BackwardDifference => "backward_difference",
            Self::LowPass { .. } => "low_pass",
            Self::Levant { .. } => "levant",
        }
    }

    /// # Errors
    /// [`Error::InvalidParam`] for a non-positive or non-finite parameter.
    pub fn validate(&self) -> Result<(), Error> {
        match *self {
            Self::True | Self::BackwardDifference => Ok(()),
            Self::LowPass { cutoff } => check::positive("sensing.cutoff", cutoff).map(|_| ()),
            Self::Levant {
                lipschitz,
                lambda0,
                lambda1,
            } => {
                check::positive("sensing.lipschitz", lipschitz)?;
                check::positive("sensing.lambda0", lambda0)?;
                check::positive("sensing.lambda1", lambda1).map(|_| ())
            }
        }
    }
}

/// What the controller's sensors do; [`SensingSpec::OFF`] is the exact state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensingSpec {
    /// Encoder counts per revolution `[hip, knee]`; `None`: exact angles.
    pub counts: Option<[u32; 2]>,
    /// Standard deviation of the additive angle noise `[hip, knee]`, rad (≥ 0).
    pub noise: [f64; 2],
    /// The velocity estimator.
    pub velocity: Velocity,
    /// Seed of the noise generator.
    pub seed: u64,
}

impl SensingSpec {
    /// Exact angles and velocities: the paper's loop.
    pub const OFF: Self = Self {
        counts: None,
        noise: [0.0; 2],
        velocity: Velocity::True,
        seed: 0,
    };

    /// True when the controller sees the exact state (the seed does not matter then).
    pub fn is_off(&self) -> bool {
        self.counts.is_none() && self.noise == [0.0; 2] && self.velocity == Velocity::True
    }

    /// # Errors
    /// [`Error::InvalidParam`] naming the field: counts outside `2..=MAX_COUNTS`, a
    /// negative or non-finite noise, or a bad estimator parameter.
    pub fn validate(&self) -> Result<(), Error> {
        if let Some(counts) = self.counts {
            for c in counts {
                if !(2..=MAX_COUNTS).contains(&c) {
                    return Err(Error::InvalidParam {
                        name: "sensing.counts",
                        value: f64::from(c),
                        expected: "an integer in 2 ..= 2^30 counts per revolution",
                    });
                }
            }
        }
        for s in self.noise {
            check::non_negative("sensing.noise", s)?;
        }
        self.velocity.validate()
    }
}

impl Default for SensingSpec {
    fn default() -> Self {
        Self::OFF
    }
}

/// Standard normal pairs from a seeded xoshiro256++ stream (Box–Muller: each call uses
/// two 64-bit draws and returns two independent N(0, 1) values).
#[derive(Debug, Clone)]
pub struct Gaussian {
    rng: Xoshiro256PlusPlus,
    seed: u64,
}

impl Gaussian {
    /// The stream of `seed` (expanded by SplitMix64, as `seed_from_u64` documents).
    pub fn new(seed: u64) -> Self {
        Self {
            rng: Xoshiro256PlusPlus::seed_from_u64(seed),
            seed,
        }
    }

    /// Back to the start of the stream.
    pub fn reset(&mut self) {
        self.rng = Xoshiro256PlusPlus::seed_from_u64(self.seed);
    }

    /// A uniform in (0, 1]: the top 53 bits, shifted off zero so `ln` is finite.
    #[inline]
    fn open_unit(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// Two independent standard normal values.
    #[inline]
    pub fn pair(&mut self) -> [f64; 2] {
        let (u1, u2) = (self.open_unit(), self.open_unit());
        let r = sqrt(-2.0 * ln(u1));
        let phi = 2.0 * core::f64::consts::PI * u2;
        [r * cos(phi), r * sin(phi)]
    }
}

/// A velocity estimator's state, per joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Differentiator {
    kind: Velocity,
    dt: f64,
    /// Low-pass factor `1 − e^{−2π f_c T}`.
    alpha: f64,
    /// Previous measured angle (difference, low-pass) or `z₀` (Levant).
    z0: Vector2<f64>,
    /// Current velocity estimate (`z₁` for Levant).
    z1: Vector2<f64>,
}

impl Differentiator {
    /// An estimator of `kind` at period `dt`; call [`Differentiator::start`] before the
    /// first [`Differentiator::update`].
    ///
    /// # Errors
    /// Invalid `kind` or `dt`.
    pub fn new(kind: Velocity, dt: f64) -> Result<Self, Error> {
        kind.validate()?;
        check::positive("dt", dt)?;
        if let Velocity::LowPass { cutoff } = kind {
            // A sampled signal has nothing above 1 / (2 T): a cutoff there is not the
            // filter asked for (at 5 kHz and T = 1 ms the filter is nearly the
            // backward difference).
            if cutoff >= 0.5 / dt {
                return Err(Error::InvalidParam {
                    name: "sensing.cutoff",
                    value: cutoff,
                    expected: "a cutoff below the Nyquist frequency 1 / (2 dt)",
                });
            }
        }
        let alpha = match kind {
            Velocity::LowPass { cutoff } => 1.0 - exp(-2.0 * core::f64::consts::PI * cutoff * dt),
            _ => 1.0,
        };
        Ok(Self {
            kind,
            dt,
            alpha,
            z0: Vector2::zeros(),
            z1: Vector2::zeros(),
        })
    }

    /// Starts from the measured angle `q` and the velocity `v` believed at step 0 (the
    /// state a run starts from is known).
    pub fn start(&mut self, q: &Vector2<f64>, v: &Vector2<f64>) {
        self.z0 = *q;
        self.z1 = *v;
    }

    /// The velocity estimate after the measured angle `f` of the next step.
    #[inline]
    pub fn update(&mut self, f: &Vector2<f64>) -> Vector2<f64> {
        let dt = self.dt;
        match self.kind {
            Velocity::True => {}
            Velocity::BackwardDifference => {
                self.z1 = (f - self.z0) / dt;
                self.z0 = *f;
            }
            Velocity::LowPass { .. } => {
                let d = (f - self.z0) / dt;
                self.z1 += (d - self.z1) * self.alpha;
                self.z0 = *f;
            }
            Velocity::Levant {
                lipschitz,
                lambda0,
                lambda1,
            } => {
                let root_l = sqrt(lipschitz);
                for i in 0..2 {
                    let e = self.z0[i] - f[i];
                    let s = sgn(e);
                    let z1 = self.z1[i];
                    self.z0[i] += dt * (-lambda1 * root_l * sqrt(e.abs()) * s + z1);
                    self.z1[i] = z1 - dt * lambda0 * lipschitz * s;
                }
            }
        }
        self.z1
    }

    /// The current velocity estimate.
    pub fn velocity(&self) -> Vector2<f64> {
        self.z1
    }
}

/// A [`SensingSpec`] at work: turns the true state into the measured one, step by step.
#[derive(Debug, Clone)]
pub struct Sensor {
    spec: SensingSpec,
    /// Encoder step `2π / counts` per joint (0: exact).
    resolution: [f64; 2],
    noise: Gaussian,
    velocity: Differentiator,
    started: bool,
}

impl Sensor {
    /// # Errors
    /// Invalid `spec` or `dt`.
    pub fn new(spec: SensingSpec, dt: f64) -> Result<Self, Error> {
        spec.validate()?;
        let resolution = spec.counts.map_or([0.0; 2], |c| {
            c.map(|n| 2.0 * core::f64::consts::PI / f64::from(n))
        });
        Ok(Self {
            spec,
            resolution,
            noise: Gaussian::new(spec.seed),
            velocity: Differentiator::new(spec.velocity, dt)?,
            started: false,
        })
    }

    /// What it does.
    pub fn spec(&self) -> &SensingSpec {
        &self.spec
    }

    /// The measured angles of the true angles `q`: quantised, then noisy.
    #[inline]
    fn angles(&mut self, q: &Vector2<f64>) -> Vector2<f64> {
        let mut m = *q;
        for (i, r) in self.resolution.into_iter().enumerate() {
            if r > 0.0 {
                m[i] = round(m[i] / r) * r;
            }
        }
        if self.spec.noise != [0.0; 2] {
            let n = self.noise.pair();
            m[0] += self.spec.noise[0] * n[0];
            m[1] += self.spec.noise[1] * n[1];
        }
        m
    }

    /// The state the controller sees at this step, from the true state `x`. The first
    /// call after construction or [`Sensor::reset`] starts the velocity estimator from
    /// the measured angle and the true velocity (a run starts from a known state).
    #[inline]
    pub fn measure(&mut self, x: &State) -> State {
        let q = self.angles(&x.q);
        let qd = match self.spec.velocity {
            Velocity::True => x.qd,
            _ if !self.started => {
                self.velocity.start(&q, &x.qd);
                x.qd
            }
            _ => self.velocity.update(&q),
        };
        self.started = true;
        State::new(q, qd)
    }

    /// Back to the state before the first step (the noise stream restarts too).
    pub fn reset(&mut self) {
        self.noise.reset();
        self.started = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantisation_rounds_to_the_nearest_count() {
        let spec = SensingSpec {
            counts: Some([4, 8]),
            ..SensingSpec::OFF
        };
        let mut s = Sensor::new(spec, 1e-3).unwrap();
        let x = State::new(Vector2::new(0.8, -0.4), Vector2::new(1.0, 2.0));
        let y = s.measure(&x);
        let quarter = core::f64::consts::FRAC_PI_2;
        assert_eq!(y.q, Vector2::new(quarter, -quarter / 2.0));
        assert_eq!(y.qd, x.qd);
    }

    #[test]
    fn gaussian_pairs_have_unit_variance_and_repeat_per_seed() {
        let mut g = Gaussian::new(7);
        let n = 20_000;
        let (mut sum, mut sq, mut fourth, mut within) = (0.0, 0.0, 0.0, 0usize);
        for _ in 0..n {
            for v in g.pair() {
                sum += v;
                sq += v * v;
                fourth += v * v * v * v;
                within += usize::from(v.abs() < 1.0);
            }
        }
        let count = (2 * n) as f64;
        let m = sum / count;
        let var = sq / count - m * m;
        // 4 standard errors of the mean and of the variance for 4e4 samples.
        assert!(m.abs() < 4.0 / 200.0, "mean {m}");
        assert!(
            (var - 1.0).abs() < 4.0 * (2.0f64 / 4e4).sqrt(),
            "variance {var}"
        );
        // The shape, not only the variance: a constant radius (√2 cos φ) has variance 1
        // too, but E z⁴ = 1.5 and P(|z| < 1) = 0.5. Normal: 3 and 0.6827, to 4 standard
        // errors (√(96/4e4) and √(0.68·0.32/4e4)).
        let kurtosis = fourth / count;
        assert!(
            (kurtosis - 3.0).abs() < 4.0 * (96.0f64 / 4e4).sqrt(),
            "E z^4 {kurtosis}"
        );
        let p1 = within as f64 / count;
        assert!(
            (p1 - 0.6827).abs() < 4.0 * (0.2171f64 / 4e4).sqrt(),
            "P(|z|<1) {p1}"
        );
        let first = Gaussian::new(7).pair();
        g.reset();
        assert_eq!(g.pair(), first);
        assert_ne!(Gaussian::new(8).pair(), first);
    }

    #[test]
    fn bad_values_name_their_field() {
        let bad = |spec: SensingSpec| match spec.validate() {
            Err(Error::InvalidParam { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        let off = SensingSpec::OFF;
        assert_eq!(
            bad(SensingSpec {
                counts: Some([1, 4]),
                ..off
            }),
            "sensing.counts"
        );
        assert_eq!(
            bad(SensingSpec {
                noise: [-1.0, 0.0],
                ..off
            }),
            "sensing.noise"
        );
        assert_eq!(
            bad(SensingSpec {
                velocity: Velocity::LowPass { cutoff: 0.0 },
                ..off
            }),
            "sensing.cutoff"
        );
        assert!(Velocity::from_name("kalman", 1.0, 1.0, 1.0, 1.0).is_err());
    }

    #[test]
    fn a_low_pass_cutoff_must_be_below_the_nyquist_frequency() {
        let at = |cutoff| Differentiator::new(Velocity::LowPass { cutoff }, 1e-3);
        assert!(at(499.0).is_ok());
        for cutoff in [500.0, 5000.0] {
            match at(cutoff) {
                Err(Error::InvalidParam { name, value, .. }) => {
                    assert_eq!((name, value), ("sensing.cutoff", cutoff));
                }
                other => panic!("{cutoff}: {other:?}"),
            }
        }
    }
}
