//! The 2-DOF swing leg: parameters, state and continuous Lagrangian dynamics.
//!
//! Conventions (fixed across exo-core, the data loaders and the OpenSim plants):
//! `q1` is the hip flexion angle, the thigh's angle from the downward vertical,
//! positive when the thigh swings forward; `q2` is the knee angle of the shank relative
//! to the thigh in the same rotational sense, so knee flexion is **negative**, exactly as
//! OpenSim's `knee_angle_r`. With `x` forward and `y` up the thigh COM is at
//! `lc1 (sin q1, −cos q1)` and the shank COM at `l1 (sin q1, −cos q1) + lc2 (sin(q1+q2), −cos(q1+q2))`.
//!
//! The model is eq. (3) of the paper without the uncertainty term:
//! `M(q) q̈ + C(q, q̇) q̇ + G(q) = τ`.

use nalgebra::{Matrix2, Vector2};

use crate::error::{Error, check};
use crate::math::{angle_cos, angle_sin, angle_sin_cos};

/// Largest accepted condition number of the inertia matrix. The controllers solve with
/// `C1 b = T M⁻¹` at every step; beyond ~1e8 a solve loses half the double-precision
/// digits, which only absurd parameter sets (e.g. a shank of a milligram) reach — a
/// human leg is near 30.
pub const MAX_MASS_MATRIX_CONDITION: f64 = 1e8;

/// Standard gravity in m/s², the default for every leg.
pub const STANDARD_GRAVITY: f64 = 9.81;

/// Body mass of the paper's subject, OpenSim's "subject01", in kg.
pub const PAPER_BODY_MASS: f64 = 72.6;
/// Height the paper gives for its subject, in m (OpenSim's scale file says 1.8034 m).
pub const PAPER_HEIGHT: f64 = 1.814;

/// Joint angles and velocities of the leg: `x = [q1, q2, q̇1, q̇2]` of eq. (8).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct State {
    /// Joint angles `[hip, knee]` in rad.
    pub q: Vector2<f64>,
    /// Joint velocities `[hip, knee]` in rad/s.
    pub qd: Vector2<f64>,
}

impl State {
    /// A state from angles and velocities.
    pub fn new(q: Vector2<f64>, qd: Vector2<f64>) -> Self {
        Self { q, qd }
    }

    /// A state from the array `[q1, q2, q̇1, q̇2]`.
    pub fn from_array(x: [f64; 4]) -> Self {
        Self {
            q: Vector2::new(x[0], x[1]),
            qd: Vector2::new(x[2], x[3]),
        }
    }

    /// The array `[q1, q2, q̇1, q̇2]`.
    pub fn to_array(&self) -> [f64; 4] {
        [self.q[0], self.q[1], self.qd[0], self.qd[1]]
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.q.iter().chain(self.qd.iter()).all(|v| v.is_finite())
    }
}

/// Mass, COM position and inertia of one exoskeleton link, rigidly attached to a segment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LinkMass {
    /// Mass in kg (0 for no link).
    pub mass: f64,
    /// Distance of the link's COM from the segment's proximal joint, in m.
    pub com: f64,
    /// Moment of inertia about the link's own COM, sagittal axis, in kg·m².
    pub inertia: f64,
}

/// Physical parameters of the two-link leg (paper Fig. 1).
///
/// Segment 1 is the thigh (hip to knee), segment 2 the shank with the foot lumped in.
/// Inertias are about each segment's own COM, about the sagittal (mediolateral) axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegParams {
    /// Thigh mass, kg.
    pub m1: f64,
    /// Shank + foot mass, kg.
    pub m2: f64,
    /// Thigh length (hip to knee), m.
    pub l1: f64,
    /// Shank length (knee to ankle), m; enters only validation and kinematics.
    pub l2: f64,
    /// Hip to thigh COM, m.
    pub lc1: f64,
    /// Knee to shank + foot COM, m.
    pub lc2: f64,
    /// Thigh inertia about its COM, kg·m².
    pub i1: f64,
    /// Shank + foot inertia about its COM, kg·m².
    pub i2: f64,
    /// Gravitational acceleration, m/s².
    pub g: f64,
}

impl Default for LegParams {
    /// The paper's subject by Winter's table: 72.6 kg, 1.814 m.
    fn default() -> Self {
        Self::paper_subject()
    }
}

impl LegParams {
    /// Builds and validates a parameter set.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] when a mass, length or inertia is not finite and > 0, a COM
    /// lies beyond its segment (`lc1 ≤ l1`, `lc2 ≤ l2`), or `g` is negative or not finite.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        m1: f64,
        m2: f64,
        l1: f64,
        l2: f64,
        lc1: f64,
        lc2: f64,
        i1: f64,
        i2: f64,
        g: f64,
    ) -> Result<Self, Error> {
        let p = Self {
            m1,
            m2,
            l1,
            l2,
            lc1,
            lc2,
            i1,
            i2,
            g,
        };
        p.validate()?;
        Ok(p)
    }

    /// The leg with its masses scaled by `mass`, its lengths (segments and COM distances)
    /// by `length`, and its inertias by `mass · length² · inertia` — a heavier, taller or
    /// differently built subject of the same proportions. `(1, 1, 1)` is the leg itself.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] unless every factor is finite and > 0, and the errors of
    /// [`LegParams::validate`] for the result.
    pub fn scaled(&self, mass: f64, length: f64, inertia: f64) -> Result<Self, Error> {
        check::positive("scale.mass", mass)?;
        check::positive("scale.length", length)?;
        check::positive("scale.inertia", inertia)?;
        let i = mass * length * length * inertia;
        Self::new(
            self.m1 * mass,
            self.m2 * mass,
            self.l1 * length,
            self.l2 * length,
            self.lc1 * length,
            self.lc2 * length,
            self.i1 * i,
            self.i2 * i,
            self.g,
        )
    }

    /// Checks every field; see [`LegParams::new`].
    ///
    /// # Errors
    /// As [`LegParams::new`].
    pub fn validate(&self) -> Result<(), Error> {
        check::positive("m1", self.m1)?;
        check::positive("m2", self.m2)?;
        check::positive("l1", self.l1)?;
        check::positive("l2", self.l2)?;
        check::positive("lc1", self.lc1)?;
        check::positive("lc2", self.lc2)?;
        check::positive("i1", self.i1)?;
        check::positive("i2", self.i2)?;
        check::non_negative("g", self.g)?;
        check::in_range("lc1", self.lc1, 0.0, self.l1, "0 < lc1 <= l1")?;
        check::in_range("lc2", self.lc2, 0.0, self.l2, "0 < lc2 <= l2")?;
        let cond = self.worst_mass_matrix_condition();
        if cond.is_nan() || cond > MAX_MASS_MATRIX_CONDITION {
            return Err(Error::IllConditioned {
                what: "mass matrix M(q) (and with it C1*b = T*M^-1)",
                cond,
                max: MAX_MASS_MATRIX_CONDITION,
            });
        }
        self.check_derived()
    }

    /// What the models derive from the parameters must be finite too: values that pass
    /// their own range (a mass of 5e-324 kg, g = 1e308 m/s²) can still make `M(q)⁻¹` or
    /// the gravity torque overflow, and a controller built on them would return NaN from
    /// finite inputs.
    fn check_derived(&self) -> Result<(), Error> {
        let overflow = |name: &'static str, value: f64| Error::InvalidParam {
            name,
            value,
            expected: "parameters whose derived M(q), M(q)^-1 and gravity torque are finite",
        };
        for c in [1.0, -1.0, 0.0] {
            let m = self.mass_matrix_from_cos(c);
            let det = m.determinant();
            let inverse_finite = det.is_normal()
                && det > 0.0
                && m.iter().all(|v| v.is_finite() && (v / det).is_finite());
            if !inverse_finite {
                return Err(overflow("mass matrix determinant", det));
            }
        }
        let (a, b) = self.gravity_coefficients();
        if !(a.is_finite() && b.is_finite() && (a + b).is_finite()) {
            return Err(overflow("g", self.g));
        }
        Ok(())
    }

    /// The largest 2-norm condition number of `M(q)` over all postures.
    ///
    /// `M` depends on `q2` only, through `c = cos q2`. The 2×2 condition number grows with
    /// `tr²/det`, whose numerator is convex and denominator concave and positive in `c`:
    /// the ratio is quasi-convex, so its maximum over `c ∈ [−1, 1]` is at `c = ±1`.
    pub fn worst_mass_matrix_condition(&self) -> f64 {
        [1.0, -1.0]
            .iter()
            .map(|&c| {
                let m = self.mass_matrix_from_cos(c);
                let (tr, det) = (m.trace(), m.determinant());
                let disc = crate::math::sqrt((0.25 * tr * tr - det).max(0.0));
                let (hi, lo) = (0.5 * tr + disc, 0.5 * tr - disc);
                if lo > 0.0 { hi / lo } else { f64::INFINITY }
            })
            .fold(0.0, f64::max)
    }

    /// A leg from body mass (kg) and height (m) by Winter's anthropometric table.
    ///
    /// Thigh: mass 0.100·BM, length 0.245·H, COM 0.433·l1 from the hip, radius of
    /// gyration 0.323·l1 about the COM. Shank and foot lumped: mass 0.061·BM, length
    /// 0.246·H, COM 0.606·l2 from the knee, radius of gyration 0.416·l2 (Winter,
    /// *Biomechanics and Motor Control of Human Movement*, Table 4.1). The paper gives no
    /// segment parameters (errata item 1); this is the documented default.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] when `body_mass` or `height` is not finite and > 0.
    pub fn winter(body_mass: f64, height: f64) -> Result<Self, Error> {
        check::positive("body_mass", body_mass)?;
        check::positive("height", height)?;
        let l1 = 0.245 * height;
        let l2 = 0.246 * height;
        let m1 = 0.100 * body_mass;
        let m2 = 0.061 * body_mass;
        let k1 = 0.323 * l1;
        let k2 = 0.416 * l2;
        Self::new(
            m1,
            m2,
            l1,
            l2,
            0.433 * l1,
            0.606 * l2,
            m1 * k1 * k1,
            m2 * k2 * k2,
            STANDARD_GRAVITY,
        )
    }

    /// The paper's subject (72.6 kg, 1.814 m) by Winter's table.
    pub fn paper_subject() -> Self {
        // Constant inputs that validate; the match keeps this function panic-free.
        match Self::winter(PAPER_BODY_MASS, PAPER_HEIGHT) {
            Ok(p) => p,
            Err(_) => unreachable!("paper subject parameters are valid"),
        }
    }

    /// The leg with an exoskeleton link rigidly added to each segment.
    ///
    /// Masses add, the COM moves to the combined centre and the inertia about it follows
    /// the parallel-axis theorem.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] when a link mass or inertia is negative or not finite, or a
    /// link COM lies outside `[0, segment length]`.
    pub fn with_exo(&self, thigh: LinkMass, shank: LinkMass) -> Result<Self, Error> {
        fn combine(
            m: f64,
            lc: f64,
            i: f64,
            link: LinkMass,
            length: f64,
            names: [&'static str; 3],
        ) -> Result<(f64, f64, f64), Error> {
            check::non_negative(names[0], link.mass)?;
            check::in_range(
                names[1],
                link.com,
                0.0,
                length,
                "0 <= com <= segment length",
            )?;
            check::non_negative(names[2], link.inertia)?;
            let mt = m + link.mass;
            let c = (m * lc + link.mass * link.com) / mt;
            let it = i
                + m * (lc - c) * (lc - c)
                + link.inertia
                + link.mass * (link.com - c) * (link.com - c);
            Ok((mt, c, it))
        }
        let (m1, lc1, i1) = combine(
            self.m1,
            self.lc1,
            self.i1,
            thigh,
            self.l1,
            ["thigh_mass", "thigh_com", "thigh_inertia"],
        )?;
        let (m2, lc2, i2) = combine(
            self.m2,
            self.lc2,
            self.i2,
            shank,
            self.l2,
            ["shank_mass", "shank_com", "shank_inertia"],
        )?;
        Self::new(m1, m2, self.l1, self.l2, lc1, lc2, i1, i2, self.g)
    }

    /// `m2·l1·lc2`, the coefficient of every `q2`-dependent term.
    #[inline]
    pub(crate) fn coupling(&self) -> f64 {
        self.m2 * self.l1 * self.lc2
    }

    /// Gravity coefficients `(a, b)` with `V = −a cos q1 − b cos(q1 + q2)`.
    #[inline]
    pub(crate) fn gravity_coefficients(&self) -> (f64, f64) {
        (
            (self.m1 * self.lc1 + self.m2 * self.l1) * self.g,
            self.m2 * self.lc2 * self.g,
        )
    }

    /// The inertia matrix as a function of `cos q2`, so that the conditioning check can
    /// evaluate it at the extremes `cos q2 = ±1` directly.
    #[inline]
    pub(crate) fn mass_matrix_from_cos(&self, cos_q2: f64) -> Matrix2<f64> {
        Dynamics::new(self).mass_matrix_from_cos(cos_q2)
    }

    /// Inertia matrix `M(q)`; symmetric positive definite for valid parameters.
    pub fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        Dynamics::new(self).mass_matrix(q)
    }

    /// Coriolis and centrifugal matrix `C(q, q̇)` in Christoffel form, so that
    /// `Ṁ − 2C` is skew-symmetric.
    pub fn coriolis(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> Matrix2<f64> {
        coriolis_from(self.coupling() * angle_sin(q[1]), qd)
    }

    /// Gravity vector `G(q) = ∂V/∂q`.
    pub fn gravity(&self, q: &Vector2<f64>) -> Vector2<f64> {
        let (a, b) = self.gravity_coefficients();
        let s12 = b * angle_sin(q[0] + q[1]);
        Vector2::new(a * angle_sin(q[0]) + s12, s12)
    }

    /// Potential energy `V(q)`, zero with both COMs at hip height.
    pub fn potential(&self, q: &Vector2<f64>) -> f64 {
        let (a, b) = self.gravity_coefficients();
        -a * angle_cos(q[0]) - b * angle_cos(q[0] + q[1])
    }

    /// Kinetic energy `½ q̇ᵀ M(q) q̇`.
    pub fn kinetic(&self, q: &Vector2<f64>, qd: &Vector2<f64>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }

    /// Joint accelerations `q̈ = M⁻¹ (τ − C q̇ − G)`.
    ///
    /// Returns NaNs if `M` is singular, which only happens for non-finite input.
    pub fn forward_dynamics(
        &self,
        q: &Vector2<f64>,
        qd: &Vector2<f64>,
        tau: &Vector2<f64>,
    ) -> Vector2<f64> {
        Dynamics::new(self).forward(q, qd, tau)
    }
}

/// `C(q, q̇)` from `h = m2 l1 lc2 sin q2`.
#[inline]
fn coriolis_from(h: f64, qd: &Vector2<f64>) -> Matrix2<f64> {
    Matrix2::new(-h * qd[1], -h * (qd[0] + qd[1]), h * qd[0], 0.0)
}

/// The leg's constant coefficients, computed once by the plants and models that evaluate
/// the dynamics every step (the same expressions as [`LegParams`]'s methods, so the same
/// bits).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Dynamics {
    /// `m2 l1 lc2`.
    pub coupling: f64,
    /// `M22 = m2 lc2² + I2`.
    m22: f64,
    /// `M11` without its `2 m2 l1 lc2 cos q2` term.
    m11_base: f64,
    /// Gravity coefficients `(a, b)`, see [`LegParams::gravity`].
    pub gravity: (f64, f64),
}

impl Dynamics {
    #[inline]
    pub fn new(p: &LegParams) -> Self {
        let m22 = p.m2 * p.lc2 * p.lc2 + p.i2;
        Self {
            coupling: p.coupling(),
            m22,
            m11_base: p.m1 * p.lc1 * p.lc1 + p.i1 + p.m2 * p.l1 * p.l1 + m22,
            gravity: p.gravity_coefficients(),
        }
    }

    /// `M(q)` from `cos q2`.
    #[inline]
    pub fn mass_matrix_from_cos(&self, cos_q2: f64) -> Matrix2<f64> {
        let h = self.coupling * cos_q2;
        let m11 = self.m11_base + 2.0 * h;
        let m12 = self.m22 + h;
        Matrix2::new(m11, m12, m12, self.m22)
    }

    /// `M(q)`.
    #[inline]
    pub fn mass_matrix(&self, q: &Vector2<f64>) -> Matrix2<f64> {
        self.mass_matrix_from_cos(angle_cos(q[1]))
    }

    /// `q̈ = M⁻¹ (τ − C q̇ − G)`, see [`LegParams::forward_dynamics`].
    #[inline]
    pub fn forward(&self, q: &Vector2<f64>, qd: &Vector2<f64>, tau: &Vector2<f64>) -> Vector2<f64> {
        // One argument reduction for sin q2 and cos q2.
        let (s2, c2) = angle_sin_cos(q[1]);
        let (a, b) = self.gravity;
        let s12 = b * angle_sin(q[0] + q[1]);
        let g = Vector2::new(a * angle_sin(q[0]) + s12, s12);
        let rhs = tau - coriolis_from(self.coupling * s2, qd) * qd - g;
        solve2(&self.mass_matrix_from_cos(c2), &rhs)
    }
}

/// Solves `A x = b` for a 2×2 `A`, NaN when singular.
///
/// Per-step code must not fail; a NaN result is caught by the runner's finiteness check.
#[inline]
pub(crate) fn solve2(a: &Matrix2<f64>, b: &Vector2<f64>) -> Vector2<f64> {
    match a.try_inverse() {
        Some(inv) => inv * b,
        None => Vector2::repeat(f64::NAN),
    }
}

#[cfg(test)]
mod scale_tests {
    use super::*;

    #[test]
    fn derived_overflow_is_refused() {
        let p = LegParams::paper_subject();
        let tiny = 5e-324;
        let all_tiny = LegParams {
            m1: tiny,
            m2: tiny,
            i1: tiny,
            i2: tiny,
            ..p
        };
        assert!(all_tiny.validate().is_err());
        assert!(LegParams { g: 1e308, ..p }.validate().is_err());
        assert!(LegParams { m1: 1e308, ..p }.validate().is_err());
        assert!(p.validate().is_ok());
    }

    #[test]
    fn scaling_by_one_is_the_leg_and_factors_act_where_documented() {
        let p = LegParams::paper_subject();
        assert_eq!(p.scaled(1.0, 1.0, 1.0).unwrap(), p);
        let s = p.scaled(1.2, 1.1, 0.9).unwrap();
        assert_eq!(s.m1, p.m1 * 1.2);
        assert_eq!(s.lc2, p.lc2 * 1.1);
        assert_eq!(s.i2, p.i2 * (1.2 * 1.1 * 1.1 * 0.9));
        assert_eq!(s.g, p.g);
        assert!(p.scaled(0.0, 1.0, 1.0).is_err());
        assert!(p.scaled(1.0, f64::NAN, 1.0).is_err());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leg() -> LegParams {
        LegParams::paper_subject()
    }

    #[test]
    fn winter_values_for_paper_subject() {
        let p = leg();
        assert!((p.m1 - 7.26).abs() < 1e-12);
        assert!((p.m2 - 0.061 * 72.6).abs() < 1e-12);
        assert!((p.l1 - 0.245 * 1.814).abs() < 1e-12);
        assert!((p.lc2 - 0.606 * 0.246 * 1.814).abs() < 1e-12);
        let k1 = 0.323 * p.l1;
        assert!((p.i1 - 7.26 * k1 * k1).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_parameters() {
        let p = leg();
        let e = LegParams::new(-1.0, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, p.i2, 9.81);
        assert!(matches!(e, Err(Error::InvalidParam { name: "m1", .. })));
        let e = LegParams::new(p.m1, p.m2, p.l1, p.l2, 2.0 * p.l1, p.lc2, p.i1, p.i2, 9.81);
        assert!(matches!(e, Err(Error::InvalidParam { name: "lc1", .. })));
        let e = LegParams::new(p.m1, p.m2, p.l1, p.l2, p.lc1, p.lc2, p.i1, f64::NAN, 9.81);
        assert!(matches!(e, Err(Error::InvalidParam { name: "i2", .. })));
        assert!(LegParams::winter(0.0, 1.8).is_err());
    }

    #[test]
    fn exo_links_combine_by_parallel_axis() {
        let p = leg();
        let link = LinkMass {
            mass: 2.0,
            com: 0.1,
            inertia: 0.01,
        };
        let e = p.with_exo(link, LinkMass::default()).unwrap();
        assert!((e.m1 - (p.m1 + 2.0)).abs() < 1e-12);
        let c = (p.m1 * p.lc1 + 2.0 * 0.1) / (p.m1 + 2.0);
        assert!((e.lc1 - c).abs() < 1e-12);
        // Inertia about the hip is additive; check through it.
        let hip = |m: f64, lc: f64, i: f64| i + m * lc * lc;
        let want = hip(p.m1, p.lc1, p.i1) + hip(2.0, 0.1, 0.01);
        assert!((hip(e.m1, e.lc1, e.i1) - want).abs() < 1e-12);
        assert_eq!(e.m2, p.m2);
        assert!(
            p.with_exo(LinkMass { mass: -1.0, ..link }, LinkMass::default())
                .is_err()
        );
    }

    #[test]
    fn rejects_ill_conditioned_leg() {
        let p = leg();
        assert!(p.worst_mass_matrix_condition() < 100.0);
        let e = LegParams::new(p.m1, 1e-9, p.l1, p.l2, p.lc1, p.lc2, p.i1, 1e-12, 9.81);
        assert!(matches!(e, Err(Error::IllConditioned { .. })), "{e:?}");
    }

    #[test]
    fn mass_matrix_is_spd() {
        let p = leg();
        for q2 in [-2.0, -1.0, 0.0, 0.5, 3.0] {
            let m = p.mass_matrix(&Vector2::new(0.3, q2));
            assert_eq!(m[(0, 1)], m[(1, 0)]);
            assert!(m[(0, 0)] > 0.0 && m.determinant() > 0.0);
        }
    }
}
