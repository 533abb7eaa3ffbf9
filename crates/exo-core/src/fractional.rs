//! The Grünwald–Letnikov fractional operator with finite memory, eqs. (11)–(14).
//!
//! ```text
//! D^λ f(k) = h^(−λ) Σ_{j=0}^{L} w_j f(k − j),   w_0 = 1,   w_j = w_{j−1} (j − 1 − λ)/j
//! ```
//! `w_j = (−1)^j binom(λ, j)`. For `λ > 0` this is a differentiator (λ = 1 is the backward
//! difference), for `λ < 0` an integrator (λ = −1 is the rectangle sum). History before
//! the first sample is zero (the paper's `a = 0`).
//!
//! The memory is `L + 1` samples (the current one and `L` past ones); the paper does not
//! give `L` (errata item 6). For `λ < −1` the weights grow like `j^(−λ−1)/Γ(−λ)`, so in a
//! finite window the oldest sample weighs most; `L` matters.
//!
//! Layout: each channel's window is stored twice in a buffer of `2(L + 1)` samples,
//! newest first, so that the `L + 1` most recent samples are always one contiguous slice
//! and the value is a plain dot product with the weights — no modulo and no bounds check
//! in the inner loop. One operator carries `C` channels (one per joint) in a
//! structure-of-arrays layout, evaluated in the same pass over the weights.

use alloc::boxed::Box;
use alloc::vec;

use crate::control::{StateReader, StateWriter, tag};
use crate::error::{Error, check};
use crate::math::powf;
use crate::simd;

mod soe;
pub use soe::{DEFAULT_SOE_WINDOW, SoeOperator, check_soe_order};

/// Largest memory accepted, in samples: 10⁷. A two-channel [`GlOperator`] then holds
/// 320 MB of samples (the window is stored twice) and 80 MB of weights, and a step costs
/// about 2·10⁷ multiply-adds — a study setting, far beyond a 1 kHz real-time budget; a
/// two-channel [`SoeOperator`] holds 160 MB and steps in under 100 ns. Larger is a
/// configuration mistake.
pub const MAX_MEMORY: usize = 10_000_000;

/// GL weights `w_j`, `j = 0..=memory`, for order `lambda`.
///
/// # Errors
/// [`Error::InvalidParam`] if `lambda` is not finite, [`Error::InvalidLength`] if
/// `memory > MAX_MEMORY`.
pub fn gl_weights(lambda: f64, memory: usize) -> Result<Box<[f64]>, Error> {
    check::finite("lambda", lambda)?;
    if memory > MAX_MEMORY {
        return Err(Error::InvalidLength {
            name: "memory",
            len: memory,
            expected: "at most 10^7 samples",
        });
    }
    let mut w = vec![0.0; memory + 1].into_boxed_slice();
    w[0] = 1.0;
    for j in 1..=memory {
        w[j] = next_weight(w[j - 1], lambda, j);
    }
    check_weights(lambda, memory)?;
    Ok(w)
}

/// `w_j` from `w_{j−1}`: `(j − 1 − λ)/j` rather than `1 − (λ + 1)/j`, the same number
/// without the cancellation that costs digits when λ is near 0 (w_1 = −λ exactly).
#[inline]
fn next_weight(previous: f64, lambda: f64, j: usize) -> f64 {
    let jf = j as f64;
    previous * ((jf - 1.0 - lambda) / jf)
}

/// Checks, without allocating, that the GL weights of order `lambda` up to `memory` and
/// the sum of their magnitudes are finite: an order that passes its own range check
/// (λ = 1e308 is a finite number) can still overflow them, and a controller built on
/// them would return NaN from finite inputs.
///
/// # Errors
/// [`Error::InvalidParam`] (`lambda`) when they are not.
pub fn check_weights(lambda: f64, memory: usize) -> Result<(), Error> {
    check::finite("lambda", lambda)?;
    let (mut w, mut sum) = (1.0f64, 1.0f64);
    for j in 1..=memory {
        w = next_weight(w, lambda, j);
        sum += w.abs();
        if !sum.is_finite() {
            return Err(Error::InvalidParam {
                name: "lambda",
                value: lambda,
                expected: "an order whose Grunwald-Letnikov weights and their sum are finite for this memory",
            });
        }
    }
    Ok(())
}

/// A `C`-channel GL operator with memory `L`, allocation-free after construction.
#[derive(Debug, Clone)]
pub struct GlOperator<const C: usize> {
    lambda: f64,
    /// `h^(−λ)`.
    scale: f64,
    weights: Box<[f64]>,
    /// Structure of arrays: channel `c` owns `buf[2cn .. 2(c+1)n]` with `n = L + 1`, a
    /// ring written twice, so that its window `head .. head + n` (newest first) is one
    /// contiguous slice and the dot product vectorises without a modulo or a gather.
    buf: Box<[f64]>,
    head: usize,
    value: [f64; C],
}

impl<const C: usize> GlOperator<C> {
    /// An operator of order `lambda`, memory `memory` (`L`) and step `h`, with zero history.
    ///
    /// # Errors
    /// [`Error::InvalidParam`] for a non-finite `lambda` or non-positive `h`;
    /// [`Error::InvalidLength`] for `memory` outside `1..=MAX_MEMORY`.
    pub fn new(lambda: f64, memory: usize, h: f64) -> Result<Self, Error> {
        check::positive("h", h)?;
        if memory == 0 {
            return Err(Error::InvalidLength {
                name: "memory",
                len: 0,
                expected: "at least 1 sample",
            });
        }
        let weights = gl_weights(lambda, memory)?;
        let n = memory + 1;
        Ok(Self {
            lambda,
            scale: powf(h, -lambda),
            weights,
            buf: vec![0.0; 2 * n * C].into_boxed_slice(),
            head: 0,
            value: [0.0; C],
        })
    }

    /// The order λ.
    pub fn order(&self) -> f64 {
        self.lambda
    }

    /// The memory length `L` (the window holds `L + 1` samples).
    pub fn memory(&self) -> usize {
        self.weights.len() - 1
    }

    /// The weights `w_0..=w_L` (without the factor `h^(−λ)`).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// `h^(−λ)`.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// The operator's value after the latest `push`.
    pub fn value(&self) -> [f64; C] {
        self.value
    }

    /// The window of channel `c`, newest sample first (`L + 1` samples).
    ///
    /// # Panics
    /// If `c >= C`.
    pub fn window(&self, c: usize) -> &[f64] {
        let n = self.weights.len();
        &self.buf[2 * n * c + self.head..][..n]
    }

    /// Clears the history to zero.
    pub fn reset(&mut self) {
        self.buf.fill(0.0);
        self.head = 0;
        self.value = [0.0; C];
    }

    /// Appends sample `x` (time step k) and returns `D^λ f(k)`. O(L), no allocation.
    pub fn push(&mut self, x: [f64; C]) -> [f64; C] {
        let n = self.weights.len();
        self.head = if self.head == 0 { n - 1 } else { self.head - 1 };
        self.write_head(x);
        let windows: [&[f64]; C] =
            core::array::from_fn(|c| &self.buf[2 * n * c + self.head..][..n]);
        let acc = dot(&self.weights, windows);
        self.value = core::array::from_fn(|c| acc[c] * self.scale);
        self.value
    }

    /// Replaces the newest sample by `x` and returns the corrected value.
    ///
    /// The newest sample has weight `w_0 = 1`, so this is O(1). AFOFTSMC uses it to push
    /// a predicted error one step ahead and correct it with the measured one.
    pub fn replace_latest(&mut self, x: [f64; C]) -> [f64; C] {
        let n = self.weights.len();
        let old: [f64; C] = core::array::from_fn(|c| self.buf[2 * n * c + self.head]);
        self.write_head(x);
        for c in 0..C {
            self.value[c] += self.scale * (x[c] - old[c]);
        }
        self.value
    }

    /// Appends the history (ring position, value, one copy of each ring) to `w`.
    pub fn save(&self, w: &mut StateWriter<'_>) {
        let n = self.weights.len();
        w.counter(tag::GL_EXACT);
        w.index(self.memory());
        w.index(self.head);
        w.values(&self.value);
        for c in 0..C {
            w.values(&self.buf[2 * n * c..][..n]);
        }
    }

    /// Reads back what [`GlOperator::save`] wrote, from an operator of the same memory.
    ///
    /// # Errors
    /// [`Error::InvalidState`] or [`Error::InvalidParam`] if it does not fit; the
    /// history may then be partly overwritten (`Snapshot::restore` resets it).
    pub fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        let n = self.weights.len();
        r.expect(tag::KERNEL, tag::GL_EXACT)?;
        r.expect("GL memory (samples)", self.memory() as u64)?;
        self.head = r.index("GL ring head (must be below)", n)?;
        self.value = r.array()?;
        for c in 0..C {
            let ring = &mut self.buf[2 * n * c..][..2 * n];
            let saved = r.values(n)?;
            ring[..n].copy_from_slice(saved);
            ring[n..].copy_from_slice(saved);
        }
        Ok(())
    }

    /// Writes `x` at the head of every channel's ring, in both copies.
    #[inline]
    fn write_head(&mut self, x: [f64; C]) {
        let n = self.weights.len();
        for (c, &v) in x.iter().enumerate() {
            let ring = &mut self.buf[2 * n * c..][..2 * n];
            ring[self.head] = v;
            ring[self.head + n] = v;
        }
    }
}

/// `Σ_j w_j x_c[j]` for every channel `c`: two channels (the joints) in one pass over
/// the weights, other counts one channel at a time. See [`crate::simd`] for why the
/// result does not depend on the instruction set.
#[inline]
pub(crate) fn dot<const C: usize>(w: &[f64], x: [&[f64]; C]) -> [f64; C] {
    if C == 2 {
        let d = simd::dot2(w, x[0], x[1]);
        core::array::from_fn(|c| d[c])
    } else {
        core::array::from_fn(|c| simd::dot1(w, x[c]))
    }
}

/// Which kernel a fractional term uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FractionalKernel {
    /// [`GlOperator`]: the exact finite-memory sum, O(L) per step.
    #[default]
    Exact,
    /// [`SoeOperator`]: exact recent window plus sum-of-exponentials tail, O(1) in `L`
    /// per step, weights within about 10⁻⁹ relative of the exact ones (−2 < λ < 1).
    Soe,
}

/// A GL operator with either kernel, statically dispatched.
#[derive(Debug, Clone)]
pub enum Fractional<const C: usize> {
    /// See [`GlOperator`].
    Exact(GlOperator<C>),
    /// See [`SoeOperator`] (boxed: its fixed part is several times the exact one's).
    Soe(Box<SoeOperator<C>>),
}

impl<const C: usize> Fractional<C> {
    /// An operator of order `lambda`, memory `memory` and step `h` with `kernel`.
    ///
    /// # Errors
    /// As [`GlOperator::new`] or [`SoeOperator::new`].
    pub fn new(
        kernel: FractionalKernel,
        lambda: f64,
        memory: usize,
        h: f64,
    ) -> Result<Self, Error> {
        Ok(match kernel {
            FractionalKernel::Exact => Self::Exact(GlOperator::new(lambda, memory, h)?),
            FractionalKernel::Soe => Self::Soe(Box::new(SoeOperator::new(lambda, memory, h)?)),
        })
    }

    /// The kernel.
    pub fn kernel(&self) -> FractionalKernel {
        match self {
            Self::Exact(_) => FractionalKernel::Exact,
            Self::Soe(_) => FractionalKernel::Soe,
        }
    }

    /// The order λ.
    pub fn order(&self) -> f64 {
        match self {
            Self::Exact(op) => op.order(),
            Self::Soe(op) => op.order(),
        }
    }

    /// The memory length `L`.
    pub fn memory(&self) -> usize {
        match self {
            Self::Exact(op) => op.memory(),
            Self::Soe(op) => op.memory(),
        }
    }

    /// `h^(−λ)`.
    pub fn scale(&self) -> f64 {
        match self {
            Self::Exact(op) => op.scale(),
            Self::Soe(op) => op.scale(),
        }
    }

    /// The weight of lag `j` (without `h^(−λ)`), zero beyond `L`.
    pub fn weight(&self, j: usize) -> f64 {
        match self {
            Self::Exact(op) => op.weights().get(j).copied().unwrap_or(0.0),
            Self::Soe(op) => op.weight(j),
        }
    }

    /// The value after the latest `push`.
    pub fn value(&self) -> [f64; C] {
        match self {
            Self::Exact(op) => op.value(),
            Self::Soe(op) => op.value(),
        }
    }

    /// See [`GlOperator::push`].
    #[inline]
    pub fn push(&mut self, x: [f64; C]) -> [f64; C] {
        match self {
            Self::Exact(op) => op.push(x),
            Self::Soe(op) => op.push(x),
        }
    }

    /// See [`GlOperator::replace_latest`].
    #[inline]
    pub fn replace_latest(&mut self, x: [f64; C]) -> [f64; C] {
        match self {
            Self::Exact(op) => op.replace_latest(x),
            Self::Soe(op) => op.replace_latest(x),
        }
    }

    /// Clears the history to zero.
    pub fn reset(&mut self) {
        match self {
            Self::Exact(op) => op.reset(),
            Self::Soe(op) => op.reset(),
        }
    }

    /// See [`GlOperator::save`] and [`SoeOperator::save`].
    pub fn save(&self, w: &mut StateWriter<'_>) {
        match self {
            Self::Exact(op) => op.save(w),
            Self::Soe(op) => op.save(w),
        }
    }

    /// See [`GlOperator::load`] and [`SoeOperator::load`].
    ///
    /// # Errors
    /// As those.
    pub fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), Error> {
        match self {
            Self::Exact(op) => op.load(r),
            Self::Soe(op) => op.load(r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn order_one_is_backward_difference() {
        let h = 0.01;
        let mut d = GlOperator::<1>::new(1.0, 5, h).unwrap();
        let f = |k: usize| (k as f64 * h).sin();
        let mut prev = 0.0;
        for k in 0..50 {
            let v = d.push([f(k)])[0];
            assert!((v - (f(k) - prev) / h).abs() < 1e-12);
            prev = f(k);
        }
    }

    #[test]
    fn order_minus_one_is_rectangle_sum() {
        let h = 0.1;
        let l = 7;
        let mut d = GlOperator::<2>::new(-1.0, l, h).unwrap();
        let xs: alloc::vec::Vec<f64> = (0..40).map(|k| 1.0 + 0.3 * k as f64).collect();
        for k in 0..xs.len() {
            let v = d.push([xs[k], -xs[k]]);
            let lo = k.saturating_sub(l);
            let want: f64 = h * xs[lo..=k].iter().sum::<f64>();
            assert!((v[0] - want).abs() < 1e-12 && (v[1] + want).abs() < 1e-12);
        }
    }

    #[test]
    fn replace_latest_equals_fresh_push() {
        let mut a = GlOperator::<1>::new(-1.7, 20, 1e-3).unwrap();
        let mut b = a.clone();
        for k in 0..60 {
            a.push([k as f64 * 0.1]);
            let va = a.replace_latest([k as f64 * 0.2])[0];
            let vb = b.push([k as f64 * 0.2])[0];
            assert!((va - vb).abs() <= 1e-12 * vb.abs().max(1.0));
        }
    }

    #[test]
    fn rejects_bad_configuration() {
        assert!(GlOperator::<1>::new(0.5, 0, 1e-3).is_err());
        assert!(GlOperator::<1>::new(f64::NAN, 3, 1e-3).is_err());
        assert!(GlOperator::<1>::new(0.5, 3, 0.0).is_err());
        assert!(GlOperator::<1>::new(0.5, MAX_MEMORY + 1, 1e-3).is_err());
    }

    #[test]
    fn reset_clears_history() {
        let mut a = GlOperator::<1>::new(-0.5, 4, 1e-2).unwrap();
        let first = a.push([1.0])[0];
        a.push([2.0]);
        a.reset();
        assert_eq!(a.value(), [0.0]);
        assert_eq!(a.push([1.0])[0], first);
    }
}
