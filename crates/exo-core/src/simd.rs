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
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx() {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { x86::dot1_avx(w, x) };
        }
        x86::dot1_sse2(w, x)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        portable::dot1(w, x)
    }
}

/// `[Σ_j w_j x0_j, Σ_j w_j x1_j]` in one pass over the weights.
///
/// # Panics
/// If `x0` or `x1` is shorter than `w`.
#[inline]
pub(crate) fn dot2(w: &[f64], x0: &[f64], x1: &[f64]) -> [f64; 2] {
    let (x0, x1) = (&x0[..w.len()], &x1[..w.len()]);
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx() {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { x86::dot2_avx(w, x0, x1) };
        }
        x86::dot2_sse2(w, x0, x1)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        portable::dot2(w, x0, x1)
    }
}

/// The constants of the sum-of-exponentials recursion (see `fractional::soe`), all of
/// one length, a multiple of [`LANES`] (padded with zeros).
#[derive(Debug, Clone, Copy)]
pub(crate) struct SoeCoefficients<'a> {
    /// `r_m`.
    pub rate: &'a [f64],
    /// Factor of the entering value.
    pub enter: &'a [f64],
    /// Factor of the leaving sample.
    pub leave: &'a [f64],
    /// Output weight `γ_m`.
    pub gamma: &'a [f64],
}

/// One channel's input to [`soe_step`]: the values entering the main and the shadow
/// states and the sample leaving the window.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SoeInput {
    pub enter: f64,
    pub enter_shadow: f64,
    pub leave: f64,
}

/// One step of the exponential states of two channels, fused with their weighted sum:
/// for every `m`,
/// `y[m] ← (r[m] y[m] + a[m] v) − b[m] x_out` and `s[m] ← r[m] s[m] + a[m] v_shadow`;
/// returns `Σ_m γ[m] y[m]` (new `y`) per channel, in [`LANES`] lanes by `m mod LANES`.
///
/// # Panics
/// If a state slice is shorter than the coefficients or their length is not a multiple
/// of [`LANES`].
#[inline]
pub(crate) fn soe_step(
    k: SoeCoefficients<'_>,
    y: [&mut [f64]; 2],
    s: [&mut [f64]; 2],
    input: [SoeInput; 2],
) -> [f64; 2] {
    let m = k.rate.len();
    assert!(
        m % LANES == 0 && [k.enter.len(), k.leave.len(), k.gamma.len()] == [m; 3],
        "SOE coefficients must be padded to a multiple of LANES"
    );
    let [y0, y1] = y;
    let [s0, s1] = s;
    let (y0, y1, s0, s1) = (&mut y0[..m], &mut y1[..m], &mut s0[..m], &mut s1[..m]);
    #[cfg(target_arch = "x86_64")]
    {
        if x86::has_avx() {
            // SAFETY: the CPU supports AVX (checked just above).
            return unsafe { x86::soe_step_avx(k, [y0, y1], [s0, s1], input) };
        }
        x86::soe_step_sse2(k, [y0, y1], [s0, s1], input)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        portable::soe_step(k, [y0, y1], [s0, s1], input)
    }
}

/// The reference kernels: plain Rust, the same operations in the same order.
#[cfg_attr(target_arch = "x86_64", allow(dead_code))]
pub(crate) mod portable {
    use super::{LANES, SoeCoefficients, SoeInput, reduce, tail};

    #[inline(always)]
    fn madd(acc: &mut [f64; LANES], w: &[f64], x: &[f64]) {
        for ((a, wj), xj) in acc.iter_mut().zip(w).zip(x) {
            *a += wj * xj;
        }
    }

    pub(crate) fn dot1(w: &[f64], x: &[f64]) -> f64 {
        let mut a = [0.0; LANES];
        for (wk, xk) in w.chunks_exact(LANES).zip(x.chunks_exact(LANES)) {
            madd(&mut a, wk, xk);
        }
        reduce(&a, tail(w, x, w.len() - w.len() % LANES))
    }

    pub(crate) fn dot2(w: &[f64], x0: &[f64], x1: &[f64]) -> [f64; 2] {
        let (mut a0, mut a1) = ([0.0; LANES], [0.0; LANES]);
        for ((wk, xk0), xk1) in w
            .chunks_exact(LANES)
            .zip(x0.chunks_exact(LANES))
            .zip(x1.chunks_exact(LANES))
        {
            madd(&mut a0, wk, xk0);
            madd(&mut a1, wk, xk1);
        }
        let start = w.len() - w.len() % LANES;
        [
            reduce(&a0, tail(w, x0, start)),
            reduce(&a1, tail(w, x1, start)),
        ]
    }

    pub(crate) fn soe_step(
        k: SoeCoefficients<'_>,
        y: [&mut [f64]; 2],
        s: [&mut [f64]; 2],
        input: [SoeInput; 2],
    ) -> [f64; 2] {
        let mut acc = [[0.0; LANES]; 2];
        for (c, (y, s)) in y.into_iter().zip(s).enumerate() {
            let i = input[c];
            for (m, (ym, sm)) in y.iter_mut().zip(s.iter_mut()).enumerate() {
                *ym = (k.rate[m] * *ym + k.enter[m] * i.enter) - k.leave[m] * i.leave;
                *sm = k.rate[m] * *sm + k.enter[m] * i.enter_shadow;
                acc[c][m % LANES] += k.gamma[m] * *ym;
            }
        }
        [reduce(&acc[0], 0.0), reduce(&acc[1], 0.0)]
    }
}

#[cfg(target_arch = "x86_64")]
pub(crate) mod x86 {
    use super::{LANES, SoeCoefficients, SoeInput, reduce, tail};
    use core::arch::x86_64::{
        __m128d, __m256d, _mm_add_pd, _mm_loadu_pd, _mm_mul_pd, _mm_set1_pd, _mm_setzero_pd,
        _mm_storeu_pd, _mm_sub_pd, _mm256_add_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd,
        _mm256_setzero_pd, _mm256_storeu_pd, _mm256_sub_pd,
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

    // Every chunk below comes from `chunks_exact(LANES)` (or an index range of the padded
    // coefficients), so it holds exactly 8 f64 and every load and store at offset
    // 0, 2, 4, 6 (SSE2) or 0, 4 (AVX) stays inside it.

    #[inline(always)]
    fn lanes2(v: &[__m128d; 4]) -> [f64; LANES] {
        let mut out = [0.0; LANES];
        for (p, chunk) in out.chunks_exact_mut(2).enumerate() {
            // SAFETY: `chunk` holds 2 f64; SSE2 is part of x86-64.
            unsafe { _mm_storeu_pd(chunk.as_mut_ptr(), v[p]) };
        }
        out
    }

    /// # Safety
    /// AVX must be enabled in the caller.
    #[inline(always)]
    unsafe fn lanes4(v: &[__m256d; 2]) -> [f64; LANES] {
        let mut out = [0.0; LANES];
        for (p, chunk) in out.chunks_exact_mut(4).enumerate() {
            // SAFETY: `chunk` holds 4 f64; AVX is enabled (caller's contract).
            unsafe { _mm256_storeu_pd(chunk.as_mut_ptr(), v[p]) };
        }
        out
    }

    /// SSE2 (always available on x86-64): 4 registers of 2 lanes.
    #[inline(always)]
    pub(crate) fn dot1_sse2(w: &[f64], x: &[f64]) -> f64 {
        // SAFETY: see the module comment; SSE2 is part of x86-64.
        let a = unsafe {
            let mut a = [_mm_setzero_pd(); 4];
            for (wk, xk) in w.chunks_exact(LANES).zip(x.chunks_exact(LANES)) {
                for (p, ap) in a.iter_mut().enumerate() {
                    let wv = _mm_loadu_pd(wk.as_ptr().add(2 * p));
                    *ap = _mm_add_pd(*ap, _mm_mul_pd(wv, _mm_loadu_pd(xk.as_ptr().add(2 * p))));
                }
            }
            lanes2(&a)
        };
        reduce(&a, tail(w, x, w.len() - w.len() % LANES))
    }

    /// SSE2, two channels sharing each weight load.
    #[inline(always)]
    pub(crate) fn dot2_sse2(w: &[f64], x0: &[f64], x1: &[f64]) -> [f64; 2] {
        // SAFETY: see the module comment; SSE2 is part of x86-64.
        let (a0, a1) = unsafe {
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
            (lanes2(&a0), lanes2(&a1))
        };
        let start = w.len() - w.len() % LANES;
        [
            reduce(&a0, tail(w, x0, start)),
            reduce(&a1, tail(w, x1, start)),
        ]
    }

    /// AVX: 2 registers of 4 lanes.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn dot1_avx(w: &[f64], x: &[f64]) -> f64 {
        // SAFETY: see the module comment; AVX is enabled for this function.
        let a = unsafe {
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
            lanes4(&a)
        };
        reduce(&a, tail(w, x, w.len() - w.len() % LANES))
    }

    /// AVX, two channels sharing each weight load.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn dot2_avx(w: &[f64], x0: &[f64], x1: &[f64]) -> [f64; 2] {
        // SAFETY: see the module comment; AVX is enabled for this function.
        let (a0, a1) = unsafe {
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
            (lanes4(&a0), lanes4(&a1))
        };
        let start = w.len() - w.len() % LANES;
        [
            reduce(&a0, tail(w, x0, start)),
            reduce(&a1, tail(w, x1, start)),
        ]
    }

    /// [`super::soe_step`] with SSE2.
    #[inline(always)]
    pub(crate) fn soe_step_sse2(
        k: SoeCoefficients<'_>,
        y: [&mut [f64]; 2],
        s: [&mut [f64]; 2],
        input: [SoeInput; 2],
    ) -> [f64; 2] {
        let m = k.rate.len();
        let mut out = [0.0; 2];
        for (c, (y, s)) in y.into_iter().zip(s).enumerate() {
            // SAFETY: `i..i + 8` lies inside every slice (all have length m, a multiple of
            // 8: asserted by the caller); SSE2 is part of x86-64.
            let acc = unsafe {
                let v = _mm_set1_pd(input[c].enter);
                let vs = _mm_set1_pd(input[c].enter_shadow);
                let xo = _mm_set1_pd(input[c].leave);
                let mut acc = [_mm_setzero_pd(); 4];
                for i in (0..m).step_by(LANES) {
                    for (p, ap) in acc.iter_mut().enumerate() {
                        let j = i + 2 * p;
                        let r = _mm_loadu_pd(k.rate.as_ptr().add(j));
                        let a = _mm_loadu_pd(k.enter.as_ptr().add(j));
                        let yp = y.as_mut_ptr().add(j);
                        let sp = s.as_mut_ptr().add(j);
                        let yn = _mm_sub_pd(
                            _mm_add_pd(_mm_mul_pd(r, _mm_loadu_pd(yp)), _mm_mul_pd(a, v)),
                            _mm_mul_pd(_mm_loadu_pd(k.leave.as_ptr().add(j)), xo),
                        );
                        _mm_storeu_pd(yp, yn);
                        _mm_storeu_pd(
                            sp,
                            _mm_add_pd(_mm_mul_pd(r, _mm_loadu_pd(sp)), _mm_mul_pd(a, vs)),
                        );
                        *ap =
                            _mm_add_pd(*ap, _mm_mul_pd(_mm_loadu_pd(k.gamma.as_ptr().add(j)), yn));
                    }
                }
                lanes2(&acc)
            };
            out[c] = reduce(&acc, 0.0);
        }
        out
    }

    /// [`super::soe_step`] with AVX.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[target_feature(enable = "avx")]
    pub(crate) unsafe fn soe_step_avx(
        k: SoeCoefficients<'_>,
        y: [&mut [f64]; 2],
        s: [&mut [f64]; 2],
        input: [SoeInput; 2],
    ) -> [f64; 2] {
        let m = k.rate.len();
        let mut out = [0.0; 2];
        for (c, (y, s)) in y.into_iter().zip(s).enumerate() {
            // SAFETY: as in `soe_step_sse2`; AVX is enabled for this function.
            let acc = unsafe {
                let v = _mm256_set1_pd(input[c].enter);
                let vs = _mm256_set1_pd(input[c].enter_shadow);
                let xo = _mm256_set1_pd(input[c].leave);
                let mut acc = [_mm256_setzero_pd(); 2];
                for i in (0..m).step_by(LANES) {
                    for (p, ap) in acc.iter_mut().enumerate() {
                        let j = i + 4 * p;
                        let r = _mm256_loadu_pd(k.rate.as_ptr().add(j));
                        let a = _mm256_loadu_pd(k.enter.as_ptr().add(j));
                        let yp = y.as_mut_ptr().add(j);
                        let sp = s.as_mut_ptr().add(j);
                        let yn = _mm256_sub_pd(
                            _mm256_add_pd(
                                _mm256_mul_pd(r, _mm256_loadu_pd(yp)),
                                _mm256_mul_pd(a, v),
                            ),
                            _mm256_mul_pd(_mm256_loadu_pd(k.leave.as_ptr().add(j)), xo),
                        );
                        _mm256_storeu_pd(yp, yn);
                        _mm256_storeu_pd(
                            sp,
                            _mm256_add_pd(
                                _mm256_mul_pd(r, _mm256_loadu_pd(sp)),
                                _mm256_mul_pd(a, vs),
                            ),
                        );
                        *ap = _mm256_add_pd(
                            *ap,
                            _mm256_mul_pd(_mm256_loadu_pd(k.gamma.as_ptr().add(j)), yn),
                        );
                    }
                }
                lanes4(&acc)
            };
            out[c] = reduce(&acc, 0.0);
        }
        out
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

    fn bits<const N: usize>(v: [f64; N]) -> [u64; N] {
        v.map(f64::to_bits)
    }

    #[test]
    fn every_dot_kernel_gives_the_same_bits() {
        for n in [0usize, 1, 7, 8, 9, 63, 64, 65, 1001] {
            let (w, x0, x1) = (data(n, 0.1), data(n, 2.0), data(n, 5.0));
            let p = portable::dot2(&w, &x0, &x1);
            assert_eq!(portable::dot1(&w, &x0).to_bits(), p[0].to_bits());
            #[cfg(target_arch = "x86_64")]
            {
                assert_eq!(bits(x86::dot2_sse2(&w, &x0, &x1)), bits(p));
                assert_eq!(x86::dot1_sse2(&w, &x1).to_bits(), p[1].to_bits());
                if x86::has_avx() {
                    // SAFETY: AVX checked.
                    unsafe {
                        assert_eq!(bits(x86::dot2_avx(&w, &x0, &x1)), bits(p));
                        assert_eq!(x86::dot1_avx(&w, &x1).to_bits(), p[1].to_bits());
                    }
                }
            }
            assert_eq!(bits(dot2(&w, &x0, &x1)), bits(p));
            let naive: f64 = w.iter().zip(&x1).map(|(a, b)| a * b).sum();
            assert!((p[1] - naive).abs() <= 1e-12 * (1.0 + naive.abs()), "n={n}");
        }
    }

    #[test]
    fn every_soe_kernel_gives_the_same_bits() {
        let m = 48;
        let (rate, enter, leave, gamma) = (data(m, 1.0), data(m, 2.0), data(m, 3.0), data(m, 4.0));
        let k = SoeCoefficients {
            rate: &rate,
            enter: &enter,
            leave: &leave,
            gamma: &gamma,
        };
        let input = [
            SoeInput {
                enter: 0.3,
                enter_shadow: -1.2,
                leave: 2.5,
            },
            SoeInput {
                enter: -0.7,
                enter_shadow: 0.4,
                leave: 1e-3,
            },
        ];
        let start: Vec<Vec<f64>> = (0..4).map(|c| data(m, 10.0 + c as f64)).collect();
        let run = |f: &dyn Fn(&mut [Vec<f64>]) -> [f64; 2]| {
            let mut st = start.clone();
            let mut outs = Vec::new();
            for _ in 0..3 {
                outs.push(bits(f(&mut st)));
            }
            (outs, st)
        };
        fn split(st: &mut [Vec<f64>]) -> ([&mut [f64]; 2], [&mut [f64]; 2]) {
            let (ys, ss) = st.split_at_mut(2);
            let (y0, y1) = ys.split_at_mut(1);
            let (s0, s1) = ss.split_at_mut(1);
            ([&mut y0[0], &mut y1[0]], [&mut s0[0], &mut s1[0]])
        }
        let reference = run(&|st| {
            let (y, s) = split(st);
            portable::soe_step(k, y, s, input)
        });
        let dispatched = run(&|st| {
            let (y, s) = split(st);
            soe_step(k, y, s, input)
        });
        assert_eq!(reference, dispatched);
        #[cfg(target_arch = "x86_64")]
        {
            let sse2 = run(&|st| {
                let (y, s) = split(st);
                x86::soe_step_sse2(k, y, s, input)
            });
            assert_eq!(reference, sse2);
            if x86::has_avx() {
                let avx = run(&|st| {
                    let (y, s) = split(st);
                    // SAFETY: AVX checked.
                    unsafe { x86::soe_step_avx(k, y, s, input) }
                });
                assert_eq!(reference, avx);
            }
        }
    }
}
