//! Scalar helpers shared by the model and the controllers.
//!
//! With the `std` feature the transcendental functions are the platform's; without it
//! they come from `libm`, so the same controller code builds for firmware targets. The
//! sines and cosines of joint angles ([`angle_sin`], [`angle_cos`], [`angle_sin_cos`]),
//! the bulk of the model's and the plant's cost, are libm's in both builds: faster for
//! such arguments, and the same bits on firmware and desktop.

// Thin one-line wrappers, documented by the module; they exist only to pick a backend.
#[cfg(feature = "std")]
#[allow(missing_docs)]
mod backend {
    #[inline]
    pub fn sin(x: f64) -> f64 {
        x.sin()
    }
    #[inline]
    pub fn cos(x: f64) -> f64 {
        x.cos()
    }
    #[inline]
    pub fn exp(x: f64) -> f64 {
        x.exp()
    }
    #[inline]
    pub fn floor(x: f64) -> f64 {
        x.floor()
    }
    #[inline]
    pub fn exp_m1(x: f64) -> f64 {
        x.exp_m1()
    }
    #[inline]
    pub fn powf(x: f64, a: f64) -> f64 {
        x.powf(a)
    }
    #[inline]
    pub fn sqrt(x: f64) -> f64 {
        x.sqrt()
    }
    #[inline]
    pub fn ln(x: f64) -> f64 {
        x.ln()
    }
    #[inline]
    pub fn tanh(x: f64) -> f64 {
        x.tanh()
    }
    #[inline]
    pub fn round(x: f64) -> f64 {
        x.round()
    }
}

#[cfg(not(feature = "std"))]
#[allow(missing_docs)]
mod backend {
    #[inline]
    pub fn sin(x: f64) -> f64 {
        libm::sin(x)
    }
    #[inline]
    pub fn cos(x: f64) -> f64 {
        libm::cos(x)
    }
    #[inline]
    pub fn exp(x: f64) -> f64 {
        libm::exp(x)
    }
    #[inline]
    pub fn floor(x: f64) -> f64 {
        libm::floor(x)
    }
    #[inline]
    pub fn exp_m1(x: f64) -> f64 {
        libm::expm1(x)
    }
    #[inline]
    pub fn powf(x: f64, a: f64) -> f64 {
        libm::pow(x, a)
    }
    #[inline]
    pub fn sqrt(x: f64) -> f64 {
        libm::sqrt(x)
    }
    #[inline]
    pub fn ln(x: f64) -> f64 {
        libm::log(x)
    }
    #[inline]
    pub fn tanh(x: f64) -> f64 {
        libm::tanh(x)
    }
    #[inline]
    pub fn round(x: f64) -> f64 {
        libm::round(x)
    }
}

pub use backend::{cos, exp, exp_m1, floor, ln, powf, round, sin, sqrt, tanh};

/// `sin` of a joint angle or a small angle difference: the model's hot path.
///
/// libm's algorithm (FreeBSD/musl, error below 1 ulp) in `std` and `no_std` builds alike.
/// It is plain Rust, so it inlines; for the arguments the model sees (a few radians) it
/// measured about twice the throughput of the platform's `sin` on x86-64 glibc
/// (BENCHMARKS.md), and the model then gives the same bits on firmware and desktop. For
/// large arguments (the disturbance's `sin k`) the platform's [`sin`] is faster.
#[inline]
pub fn angle_sin(x: f64) -> f64 {
    libm::sin(x)
}

/// `cos` of a joint angle; see [`angle_sin`].
#[inline]
pub fn angle_cos(x: f64) -> f64 {
    libm::cos(x)
}

/// `(sin x, cos x)` of a joint angle with one argument reduction; see [`angle_sin`].
#[inline]
pub fn angle_sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// Sign function with `sgn(0) = 0`, as the paper's formulas use it.
///
/// `f64::signum` returns `+1` for `+0.0`, which would inject a switching term of full
/// size on an exact sliding surface (errata item 13). NaN stays NaN so that a fault is
/// seen by the runner's finiteness check instead of being masked.
#[inline]
pub fn sgn(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        // x itself: ±0 for ±0, NaN for NaN.
        x
    }
}

/// `sin(π x)`, exact at integers (where `sin(π * x)` would leave a rounding residue).
#[inline]
pub fn sin_pi(x: f64) -> f64 {
    // x = n + f with n an integer and |f| <= 1/2: sin(π x) = (−1)^n sin(π f).
    let n = floor(x + 0.5);
    let s = sin(core::f64::consts::PI * (x - n));
    // |n| < 2^53 for every x where the result is not already 0.
    if (n as i64) % 2 == 0 { s } else { -s }
}

/// An exponent `a` prepared once, so that `x^a` (x ≥ 0) takes the cheapest route:
/// `sqrt` for `a = 1/2`, repeated multiplication for a whole `a` from 1 to 16, `powf`
/// otherwise. The paper's `|s/ε|^(2m)` with `m = 2` and `|s|^α` with `α = 0.5` then cost a
/// few multiplications instead of two `powf` calls; the results agree with `powf` to an ulp
/// or two (`sqrt` is correctly rounded).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Power(PowerKind);

#[derive(Debug, Clone, Copy, PartialEq)]
enum PowerKind {
    Sqrt,
    Whole(u32),
    Real(f64),
}

impl Power {
    /// Prepares exponent `a`.
    pub fn new(a: f64) -> Self {
        Self(if a == 0.5 {
            PowerKind::Sqrt
        } else if (1.0..=16.0).contains(&a) && floor(a) == a {
            PowerKind::Whole(a as u32)
        } else {
            PowerKind::Real(a)
        })
    }

    /// `x^a` for `x ≥ 0` (NaN stays NaN).
    #[inline]
    pub fn of(&self, x: f64) -> f64 {
        match self.0 {
            PowerKind::Sqrt => sqrt(x),
            PowerKind::Whole(n) => {
                // Square and multiply, most significant bit first.
                let mut acc = x;
                let top = 31 - n.leading_zeros();
                for bit in (0..top).rev() {
                    acc *= acc;
                    if n & (1 << bit) != 0 {
                        acc *= x;
                    }
                }
                acc
            }
            PowerKind::Real(a) => powf(x, a),
        }
    }
}

/// Signed power `|z|^a · sgn(z)`.
///
/// The paper writes `z^β` with β = q/p a ratio of odd integers, which is real for
/// negative z; `powf` of a negative base is NaN, so the odd-root meaning is spelled out
/// (errata item 8).
#[inline]
pub fn spow(z: f64, a: f64) -> f64 {
    powf(z.abs(), a) * sgn(z)
}

/// `sin(x)/x`, continued by 1 at 0.
///
/// `sin` is correctly rounded to about one ulp even for tiny `x`, so the quotient is
/// accurate everywhere except at the removable point itself; no threshold is needed.
#[inline]
pub fn sinc(x: f64) -> f64 {
    if x == 0.0 { 1.0 } else { angle_sin(x) / x }
}

/// Divided difference `-(cos(x + d) - cos x) / d = sin(x + d/2) · sinc(d/2)`.
///
/// This is the exact quotient the discrete Lagrangian needs, written without the
/// cancellation of `cos(x + d) - cos x` and finite at `d = 0` (errata item 5).
#[inline]
pub fn neg_cos_quotient(x: f64, d: f64) -> f64 {
    neg_cos_quotient_with(x, d, sinc(0.5 * d))
}

/// [`neg_cos_quotient`] with `sinc(d/2)` given, for callers that share it between
/// several quotients of the same step `d` (the result is the same to the bit).
#[inline]
pub fn neg_cos_quotient_with(x: f64, d: f64, sinc_half_d: f64) -> f64 {
    angle_sin(x + 0.5 * d) * sinc_half_d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sgn_of_zero_is_zero() {
        assert_eq!(sgn(0.0), 0.0);
        assert_eq!(sgn(-0.0), 0.0);
        // Zero keeps its sign, as it always has (x * 0.0 before): results are unchanged.
        assert!(sgn(-0.0).is_sign_negative() && sgn(0.0).is_sign_positive());
        assert_eq!(sgn(2.0), 1.0);
        assert_eq!(sgn(-1e-300), -1.0);
        assert!(sgn(f64::NAN).is_nan());
    }

    #[test]
    fn prepared_powers_match_powf() {
        for a in [0.5, 1.0, 2.0, 3.0, 4.0, 7.0, 16.0, 0.6, 2.5, 17.0] {
            let p = Power::new(a);
            for x in [0.0, 1e-300, 0.003, 0.7, 1.0, 3.5, 1e10] {
                let (got, want) = (p.of(x), powf(x, a));
                assert!(
                    (got - want).abs() <= 4.0 * f64::EPSILON * want,
                    "{x}^{a}: {got} vs {want}"
                );
            }
            assert!(p.of(f64::NAN).is_nan());
        }
        assert_eq!(Power::new(4.0), Power(PowerKind::Whole(4)));
        assert_eq!(Power::new(0.5), Power(PowerKind::Sqrt));
    }

    #[test]
    fn sin_pi_is_exact_at_integers() {
        for n in -4..=4 {
            assert_eq!(sin_pi(f64::from(n)), 0.0);
        }
        assert!((sin_pi(0.5) - 1.0).abs() < 1e-16 && (sin_pi(-1.5) - 1.0).abs() < 1e-16);
        for x in [-1.9, -1.7, -0.3, 0.25, 0.9] {
            assert!((sin_pi(x) - (core::f64::consts::PI * x).sin()).abs() < 1e-15);
        }
    }

    #[test]
    fn spow_is_odd_root_for_negative_base() {
        // (-8)^(1/3) = -2 as a real odd root.
        assert!((spow(-8.0, 1.0 / 3.0) + 2.0).abs() < 1e-12);
        assert_eq!(spow(0.0, 0.6), 0.0);
        assert!((spow(-0.25, 0.5) + 0.5).abs() < 1e-15);
    }

    #[test]
    fn cos_quotient_matches_difference_and_limit() {
        let x = 0.7;
        for d in [1e-1, 1e-3, 1e-6] {
            let direct = -(f64::cos(x + d) - f64::cos(x)) / d;
            // The direct quotient carries a cancellation error of about eps/d.
            assert!((neg_cos_quotient(x, d) - direct).abs() < 4.0 * f64::EPSILON / d + 1e-15);
        }
        assert_eq!(neg_cos_quotient(x, 0.0), x.sin());
        // Continuity at 0: the tiny-step value is the derivative to rounding.
        assert!((neg_cos_quotient(x, 1e-300) - x.sin()).abs() < 1e-15);
    }
}
