//! The discrete swing-leg model by the Neuman–Tourassis discrete Lagrangian criterion,
//! eqs. (5)–(10) of the paper, in the affine form `x(k+1) = f(k) + b(k) u(k)`.
//!
//! How the printed equations are read (errata items 2–5):
//! - Eq. (5) replaces `d/dt ∂L/∂q̇` by the change of momentum `M(q) q̇` over one step.
//! - Eq. (6) is applied one coordinate at a time: the kinetic quotient for `q_i` uses the
//!   change of `M` when only `q_i` moves. `M` depends on `q2` only, so the quotient is
//!   independent of the order in which the coordinates move. Eq. (7) evaluates it with
//!   `q̇_k` (both velocity factors at step k), which is what keeps the model affine in `u`.
//! - The discrete gravity term is the symmetric coordinate-wise quotient of `V`; it
//!   satisfies `Σ G_i Δq_i = V(q_{k+1}) − V(q_k)` exactly and tends to `∂V/∂q`.
//! - Eq. (9) is read as the vector `f(k)`: the state one step ahead with zero torque.
//! - Eq. (10) gets the factor `T` that eq. (7) has: `b(k) = [0; T M⁻¹(q_k + T q̇_k)]`.
//! - Every quotient is written with `sin`/`sinc` identities, so it is exact and finite
//!   when a joint does not move in a step.
//!
//! The resulting update is
//! ```text
//! q_{k+1} = q_k + T q̇_k
//! M(q_{k+1}) q̇_{k+1} = M(q_k) q̇_k + T [K(q_{k+1}, q_k, q̇_k) − G(q_{k+1}, q_k) + u_k]
//! ```
//! which is first-order accurate in `T` against the continuous model.

use nalgebra::{Matrix2, Vector2};

use crate::error::{Error, check};
use crate::leg::{Dynamics, LegParams, State};
use crate::math::{neg_cos_quotient_with, sinc};

/// The paper's sampling period, 1 ms.
pub const PAPER_DT: f64 = 1e-3;

/// `x(k+1) = f + b u` at one state, with `b = [0; b_lower]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Affine {
    /// The state one step ahead under zero torque.
    pub f: State,
    /// Lower 2×2 block of `b(k)`: `T M⁻¹(q_{k+1})`. The upper block is zero because the
    /// position update does not depend on the torque.
    pub b_lower: Matrix2<f64>,
}

impl Affine {
    /// The next state under torque `u`: `f + b u`.
    #[inline]
    pub fn apply(&self, u: &Vector2<f64>) -> State {
        State {
            q: self.f.q,
            qd: self.f.qd + self.b_lower * u,
        }
    }
}

/// A leg discretised with sampling period `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DiscreteModel {
    leg: LegParams,
    dynamics: Dynamics,
    dt: f64,
}

impl DiscreteModel {
    /// # Errors
    /// [`Error::InvalidParam`] when `dt` is not finite and > 0 or the leg is invalid.
    pub fn new(leg: LegParams, dt: f64) -> Result<Self, Error> {
        leg.validate()?;
        check::positive("dt", dt)?;
        Ok(Self {
            leg,
            dynamics: Dynamics::new(&leg),
            dt,
        })
    }

    /// The leg parameters.
    pub fn leg(&self) -> &LegParams {
        &self.leg
    }

    /// The sampling period in s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Discrete kinetic quotient `K(q_{k+1}, q_k, q̇_k)`, the discrete `∂T/∂q`.
    ///
    /// Only `M12, M11` depend on `q2`, through `cos q2`; `∂T/∂q1 = 0`.
    pub fn kinetic_quotient(
        &self,
        q: &Vector2<f64>,
        q_next: &Vector2<f64>,
        qd: &Vector2<f64>,
    ) -> Vector2<f64> {
        let d2 = q_next[1] - q[1];
        self.kinetic_quotient_with(q, d2, sinc(0.5 * d2), qd)
    }

    #[inline]
    fn kinetic_quotient_with(
        &self,
        q: &Vector2<f64>,
        d2: f64,
        sinc2: f64,
        qd: &Vector2<f64>,
    ) -> Vector2<f64> {
        let dcos = -neg_cos_quotient_with(q[1], d2, sinc2);
        Vector2::new(
            0.0,
            self.dynamics.coupling * dcos * (qd[0] * qd[0] + qd[0] * qd[1]),
        )
    }

    /// Energy-consistent discrete gravity `G(q_{k+1}, q_k)`.
    ///
    /// The symmetric average of the two coordinate orderings, so that
    /// `G · Δq = V(q_{k+1}) − V(q_k)` holds exactly.
    pub fn discrete_gravity(&self, q: &Vector2<f64>, q_next: &Vector2<f64>) -> Vector2<f64> {
        let d1 = q_next[0] - q[0];
        let d2 = q_next[1] - q[1];
        self.discrete_gravity_with(q, q_next, [d1, d2], [sinc(0.5 * d1), sinc(0.5 * d2)])
    }

    /// [`DiscreteModel::discrete_gravity`] with the steps `d` and `sinc(d/2)` given: each
    /// `sinc` is shared by three quotients (and `sinc(d₂/2)` with the kinetic quotient).
    #[inline]
    fn discrete_gravity_with(
        &self,
        q: &Vector2<f64>,
        q_next: &Vector2<f64>,
        [d1, d2]: [f64; 2],
        [s1, s2]: [f64; 2],
    ) -> Vector2<f64> {
        let (a, b) = self.dynamics.gravity;
        let g1 = a * neg_cos_quotient_with(q[0], d1, s1)
            + 0.5
                * b
                * (neg_cos_quotient_with(q[0] + q[1], d1, s1)
                    + neg_cos_quotient_with(q[0] + q_next[1], d1, s1));
        let g2 = 0.5
            * b
            * (neg_cos_quotient_with(q[0] + q[1], d2, s2)
                + neg_cos_quotient_with(q_next[0] + q[1], d2, s2));
        Vector2::new(g1, g2)
    }

    /// `f(k)` and `b(k)` at state `x`.
    ///
    /// With a singular `M` (only possible for non-finite input) the result is NaN.
    pub fn affine(&self, x: &State) -> Affine {
        let t = self.dt;
        let q_next = x.q + x.qd * t;
        let m_now = self.dynamics.mass_matrix(&x.q);
        let m_next = self.dynamics.mass_matrix(&q_next);
        let m_next_inv = m_next.try_inverse().unwrap_or(Matrix2::repeat(f64::NAN));
        let d = [q_next[0] - x.q[0], q_next[1] - x.q[1]];
        let sincs = [sinc(0.5 * d[0]), sinc(0.5 * d[1])];
        let rhs = m_now * x.qd
            + (self.kinetic_quotient_with(&x.q, d[1], sincs[1], &x.qd)
                - self.discrete_gravity_with(&x.q, &q_next, d, sincs))
                * t;
        Affine {
            f: State {
                q: q_next,
                qd: m_next_inv * rhs,
            },
            b_lower: m_next_inv * t,
        }
    }

    /// One step of the model: `f(x) + b(x) u`.
    pub fn step(&self, x: &State, u: &Vector2<f64>) -> State {
        self.affine(x).apply(u)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_gravity_is_energy_consistent() {
        let m = DiscreteModel::new(LegParams::paper_subject(), 1e-3).unwrap();
        let q = Vector2::new(0.3, -0.8);
        for dq in [
            Vector2::new(0.01, -0.02),
            Vector2::new(0.0, 0.5),
            Vector2::new(-1.0, 0.0),
            Vector2::zeros(),
        ] {
            let qn = q + dq;
            let g = m.discrete_gravity(&q, &qn);
            let dv = m.leg().potential(&qn) - m.leg().potential(&q);
            assert!((g.dot(&dq) - dv).abs() < 1e-13, "{} vs {}", g.dot(&dq), dv);
        }
        // Zero step: the quotient is the gradient itself.
        let g0 = m.discrete_gravity(&q, &q);
        assert!((g0 - m.leg().gravity(&q)).norm() < 1e-14);
    }

    #[test]
    fn kinetic_quotient_tends_to_dt_dq() {
        let m = DiscreteModel::new(LegParams::paper_subject(), 1e-3).unwrap();
        let q = Vector2::new(0.2_f64, -0.6);
        let qd = Vector2::new(1.3_f64, -2.1);
        // Continuous ∂T/∂q2 = -m2 l1 lc2 sin q2 (q̇1² + q̇1 q̇2).
        let p = m.leg();
        let want = -p.m2 * p.l1 * p.lc2 * q[1].sin() * (qd[0] * qd[0] + qd[0] * qd[1]);
        let k0 = m.kinetic_quotient(&q, &q, &qd);
        assert!((k0[1] - want).abs() < 1e-14 && k0[0] == 0.0);
        let k = m.kinetic_quotient(&q, &(q + Vector2::new(0.0, 1e-7)), &qd);
        assert!((k[1] - want).abs() < 1e-7);
    }

    #[test]
    fn affine_form_reproduces_step() {
        let m = DiscreteModel::new(LegParams::paper_subject(), 1e-3).unwrap();
        let x = State::from_array([0.2, -0.4, 1.0, -3.0]);
        let u = Vector2::new(12.0, -4.0);
        let a = m.affine(&x);
        let x1 = m.step(&x, &u);
        // Direct evaluation of the momentum balance.
        let p = m.leg();
        let qn = x.q + x.qd * 1e-3;
        let lhs = p.mass_matrix(&qn) * x1.qd;
        let rhs = p.mass_matrix(&x.q) * x.qd
            + (m.kinetic_quotient(&x.q, &qn, &x.qd) - m.discrete_gravity(&x.q, &qn) + u) * 1e-3;
        assert!((lhs - rhs).norm() < 1e-13);
        assert_eq!(a.apply(&u), x1);
        assert_eq!(x1.q, qn);
    }

    #[test]
    fn rejects_bad_dt() {
        assert!(DiscreteModel::new(LegParams::paper_subject(), 0.0).is_err());
        assert!(DiscreteModel::new(LegParams::paper_subject(), f64::INFINITY).is_err());
    }
}
