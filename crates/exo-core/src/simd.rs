//! Dot products for the fractional operators' inner loops.
//!
//! Every kernel here computes the same floating-point operations in the same order,
//! whatever the instruction set: [`LANES`] partial sums per channel (lane `l` takes the
//! terms `j ≡ l mod LANES`, in increasing `j`), then the remainder `j ≥ n − n % LANES`
//! in increasing `j`, then the lanes combined pairwise by [`reduce`]. Products and sums
//! are rounded separately (no fused multiply-add). So the SSE2 kernel (baseline on
//! x86-64), the AVX kernel (chosen at run time when the CPU has it and `std` is on) and
//! the portable kernel (every other target) return bit-identical results; the unit
//! tests check it.
//!
//! Why explicit SIMD: the compiler's own vectoriser pairs the two channels of one term
//! (a broadcast weight times a 2-sample row) instead of consecutive terms, which is the
//! ~0.4 ns per term of a plain ring buffer. Independent lanes over a structure-of-arrays
//! window reach the machine's load bandwidth (see BENCHMARKS.md).
//!
//! All slices are cut to the length of the weights first; the kernels read only inside
//! them.

/// Independent partial sums per channel: enough to hide the add latency at two vector
/// adds per cycle, few enough to stay in registers for two channels with SSE2.
pub(crate) const LANES: usize = 8;

/// Combines the lanes pairwise and adds the remainder.
#[inline(always)]
fn reduce(a: &[f64; LANES], tail: f64) -> f64 {
    ((a[0] + a[4]) + (a[2] + a[6])) + ((a[1] + a[5]) + (a[3] + a[7])) + tail
}

/// `Σ_{j ≥ start} w_j x_j` in increasing `j`.
#[inline(always)]
fn tail(w: &[f64], x: &[f64], start: usize) -> f64 {
    w[start..]
        .iter()
        .zip(&x[start..])
        .fold(0.0, |s, (wj, xj)| s + wj * xj)
}

/// `Σ_j w_j x_j`.
///
/// # Panics
/// If `x` is shorter than `w`.
#[inline]
pub(crate) fn dot1(w: &[f64], x: &[f64]) -> f64 {
    let x = &x[..w.len()];
    let (acc, start) = lanes1(w, x);
    reduce(&acc, tail(w, x, start))
}

/// `[Σ_j w_j x0_j, Σ_j w_j x1_j]` in one pass over the weights.
///
/// # Panics
/// If `x0` or `x1` is shorter than `w`.
#[inline]
pub(crate) fn dot2(w: &[f64], x0: &[f64], x1: &[f64]) -> [f64; 2] {
    let (x0, x1) = (&x0[..w.len()], &x1[..w.len()]);
    let (a0, a1, start) = lanes2(w, x0, x1);
    [
        reduce(&a0, tail(w, x0, start)),
        reduce(&a1, tail(w, x1, start)),
    ]
}

/// The lane sums of one channel and the index where the remainder starts.
#[inline(always)]
fn lanes1(w: &[f64], x: &[f64]) -> ([f64; LANES], usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx() {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { x86::lanes1_avx(w, x) };
        }
        x86::lanes1_sse2(w, x)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        portable::lanes1(w, x)
    }
}

/// The lane sums of two channels and the index where the remainder starts.
#[inline(always)]
fn lanes2(w: &[f64], x0: &[f64], x1: &[f64]) -> ([f64; LANES], [f64; LANES], usize) {
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx() {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { x86::lanes2_avx(w, x0, x1) };
        }
        x86::lanes2_sse2(w, x0, x1)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        portable::lanes2(w, x0, x1)
    }
}

/// The reference kernel: plain Rust, the same operations in the same order.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
pub(crate) mod portable {
    use super::LANES;

    #[inline(always)]
    fn madd(acc: &mut [f64; LANES], w: &[f64], x: &[f64]) {
        for ((a, wj), xj) in acc.iter_mut().zip(w).zip(x) {
            *a += wj * xj;
        }
    }

    pub(crate) fn lanes1(w: &[f64], x: &[f64]) -> ([f64; LANES], usize) {
        let mut a = [0.0; LANES];
        for (wk, xk) in w.chunks_exact(LANES).zip(x.chunks_exact(LANES)) {
            madd(&mut a, wk, xk);
        }
        (a, w.len() - w.len() % LANES)
    }

    pub(crate) fn lanes2(w: &[f64], x0: &[f64], x1: &[f64]) -> ([f64; LANES], [f64; LANES], usize) {
        let (mut a0, mut a1) = ([0.0; LANES], [0.0; LANES]);
        for ((wk, xk0), xk1) in w
            .chunks_exact(LANES)
            .zip(x0.chunks_exact(LANES))
            .zip(x1.chunks_exact(LANES))
        {
            madd(&mut a0, wk, xk0);
            madd(&mut a1, wk, xk1);
        }
        (a0, a1, w.len() - w.len() % LANES)
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use super::LANES;
    use core::arch::x86_64::{
        __m128d, __m256d, _mm_add_pd, _mm_loadu_pd, _mm_mul_pd, _mm_setzero_pd, _mm_storeu_pd,
        _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_setzero_pd, _mm256_storeu_pd,
    };

    /// True when the AVX kernels may run: enabled at compile time (`-C target-feature`,
    /// `target-cpu`), or detected at run time with `std` (one cached atomic load).
    #[inline(always)]
    pub(crate) fn has_avx() -> bool {
        #[cfg(target_feature = "avx")]
        {
            true
        }
        #[cfg(all(not(target_feature = "avx"), feature = "std"))]
        {
            std::arch::is_x86_feature_detected!("avx")
        }
        #[cfg(all(not(target_feature = "avx"), not(feature = "std")))]
        {
            false
        }
    }

    // Each chunk below comes from `chunks_exact(LANES)`, so it holds exactly 8 f64 and
    // every load at offset 0, 2, 4, 6 (SSE2) or 0, 4 (AVX) reads inside it.

    #[inline(always)]
    fn store2(v: &[__m128d; 4]) -> [f64; LANES] {
        let mut out = [0.0; LANES];
        for (p, chunk) in out.chunks_exact_mut(2).enumerate() {
            // SAFETY: `chunk` holds 2 f64; SSE2 is part of x86-64.
            unsafe { _mm_storeu_pd(chunk.as_mut_ptr(), v[p]) };
        }
        out
    }

    #[inline(always)]
    fn store4(v: &[__m256d; 2]) -> [f64; LANES] {
        let mut out = [0.0; LANES];
        for (p, chunk) in out.chunks_exact_mut(4).enumerate() {
            // SAFETY: `chunk` holds 4 f64; callers run only with AVX enabled.
            unsafe { _mm256_storeu_pd(chunk.as_mut_ptr(), v[p]) };
        }
        out
    }

    /// SSE2 (always available on x86-64): 4 registers of 2 lanes per channel.
    #[inline(always)]
    pub(crate) fn lanes1_sse2(w: &[f64], x: &[f64]) -> ([f64; LANES], usize) {
        // SAFETY: see the module comment; SSE2 is part of x86-64.
        unsafe {
            let mut a = [_mm_setzero_pd(); 4];
            for (wk, xk) in w.chunks_exact(LANES).zip(x.chunks_exact(LANES)) {
                for (p, ap) in a.iter_mut().enumerate() {
                    let wv = _mm_loadu_pd(wk.as_ptr().add(2 * p));
                    *ap = _mm_add_pd(*ap, _mm_mul_pd(wv, _mm_loadu_pd(xk.as_ptr().add(2 * p))));
                }
            }
            (store2(&a), w.len() - w.len() % LANES)
        }
    }

    /// SSE2, two channels sharing each weight load.
    #[inline(always)]
    pub(crate) fn lanes2_sse2(
        w: &[f64],
        x0: &[f64],
        x1: &[f64],
    ) -> ([f64; LANES], [f64; LANES], usize) {
        // SAFETY: see the module comment; SSE2 is part of x86-64.
        unsafe {
            let mut a0 = [_mm_setzero_pd(); 4];
            let mut a1 = [_mm_setzero_pd(); 4];
            for ((wk, xk0), xk1) in w
                .chunks_exact(LANES)
                .zip(x0.chunks_exact(LANES))
                .zip(x1.chunks_exact(LANES))
            {
                for p in 0..4 {
                    let wv = _mm_loadu_pd(wk.as_ptr().add(2 * p));
                    a0[p] =
                        _mm_add_pd(a0[p], _mm_mul_pd(wv, _mm_loadu_pd(xk0.as_ptr().add(2 * p))));
                    a1[p] =
                        _mm_add_pd(a1[p], _mm_mul_pd(wv, _mm_loadu_pd(xk1.as_ptr().add(2 * p))));
                }
            }
            (store2(&a0), store2(&a1), w.len() - w.len() % LANES)
        }
    }

    /// AVX: 2 registers of 4 lanes per channel.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn lanes1_avx(w: &[f64], x: &[f64]) -> ([f64; LANES], usize) {
        // SAFETY: see the module comment; AVX is enabled for this function.
        unsafe {
            let mut a = [_mm256_setzero_pd(); 2];
            for (wk, xk) in w.chunks_exact(LANES).zip(x.chunks_exact(LANES)) {
                for (p, ap) in a.iter_mut().enumerate() {
                    let wv = _mm256_loadu_pd(wk.as_ptr().add(4 * p));
                    *ap = _mm256_add_pd(
                        *ap,
                        _mm256_mul_pd(wv, _mm256_loadu_pd(xk.as_ptr().add(4 * p))),
                    );
                }
            }
            (store4(&a), w.len() - w.len() % LANES)
        }
    }

    /// AVX, two channels sharing each weight load.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn lanes2_avx(
        w: &[f64],
        x0: &[f64],
        x1: &[f64],
    ) -> ([f64; LANES], [f64; LANES], usize) {
        // SAFETY: see the module comment; AVX is enabled for this function.
        unsafe {
            let mut a0 = [_mm256_setzero_pd(); 2];
            let mut a1 = [_mm256_setzero_pd(); 2];
            for ((wk, xk0), xk1) in w
                .chunks_exact(LANES)
                .zip(x0.chunks_exact(LANES))
                .zip(x1.chunks_exact(LANES))
            {
                for p in 0..2 {
                    let wv = _mm256_loadu_pd(wk.as_ptr().add(4 * p));
                    a0[p] = _mm256_add_pd(
                        a0[p],
                        _mm256_mul_pd(wv, _mm256_loadu_pd(xk0.as_ptr().add(4 * p))),
                    );
                    a1[p] = _mm256_add_pd(
                        a1[p],
                        _mm256_mul_pd(wv, _mm256_loadu_pd(xk1.as_ptr().add(4 * p))),
                    );
                }
            }
            (store4(&a0), store4(&a1), w.len() - w.len() % LANES)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use alloc::vec::Vec;

    fn data(n: usize, seed: f64) -> Vec<f64> {
        (0..n)
            .map(|i| ((i as f64 + seed) * 0.7301).sin() * (1.0 + i as f64).powf(0.3))
            .collect()
    }

    #[test]
    fn every_kernel_gives_the_same_bits() {
        for n in [0usize, 1, 7, 8, 9, 63, 64, 65, 1001] {
            let (w, x0, x1) = (data(n, 0.1), data(n, 2.0), data(n, 5.0));
            let (p0, p1, ps) = portable::lanes2(&w, &x0, &x1);
            let (q0, qs) = portable::lanes1(&w, &x0);
            assert_eq!((p0, ps), (q0, qs));
            #[cfg(target_arch = "x86_64")]
            {
                assert_eq!(x86::lanes2_sse2(&w, &x0, &x1), (p0, p1, ps));
                assert_eq!(x86::lanes1_sse2(&w, &x1), (p1, ps));
                if x86::has_avx() {
                    // SAFETY: AVX checked.
                    unsafe {
                        assert_eq!(x86::lanes2_avx(&w, &x0, &x1), (p0, p1, ps));
                        assert_eq!(x86::lanes1_avx(&w, &x1), (p1, ps));
                    }
                }
            }
            let d = dot2(&w, &x0, &x1);
            assert_eq!(d[0].to_bits(), dot1(&w, &x0).to_bits());
            let naive: f64 = w.iter().zip(&x1).map(|(a, b)| a * b).sum();
            assert!((d[1] - naive).abs() <= 1e-12 * (1.0 + naive.abs()), "n={n}");
        }
    }
}
