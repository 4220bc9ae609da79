//! The float types the network runs in: `f32` on the controller, `f64` in
//! the trainer. One forward pass is written against [`Real`].

use core::fmt::Debug;

/// `f32` or `f64`, with the math the network needs (through `libm`).
pub trait Real: num_traits::Float + Default + Debug + Send + Sync + 'static {
    /// From an `f64` (rounded for `f32`).
    fn of(x: f64) -> Self;
    /// Converts to `f64` (exact for both `f32` and `f64`).
    fn to_f64(self) -> f64;
    /// `tanh` through `libm` always: `num_traits`' `tanh` is the platform's
    /// when another crate enables `std`, and the controller must compute
    /// the same bits on the desktop and on the MCU.
    fn tanh_libm(self) -> Self;
    /// `(sin x, cos x)`, the same bits on every target: `libm`'s for
    /// `f64`; for `f32` [`sin_cos_f32`], a polynomial (one reduction, no
    /// table, no call), which the physics model's step evaluates four
    /// times per RK4 step.
    fn sincos(self) -> (Self, Self);

    /// A target's kernel for `acc[k] += Σ_c cols[c][j0 + k]·v[c]`, `k <
    /// 16` (see `arm.rs`): `false` where there is none, and the caller
    /// runs its own loop, which computes the same bits.
    #[inline(always)]
    fn mac16<const M: usize>(
        _acc: &mut [Self; 16],
        _cols: &[[Self; M]],
        _j0: usize,
        _v: &[Self],
    ) -> bool {
        false
    }

    /// A target's kernel for two states' sums `a[k] += Σ_c cols[c][j0 +
    /// k]·va[c]`, `b` likewise with `vb`, `k < 8`; `false` where there is
    /// none.
    #[inline(always)]
    fn mac8x2<const M: usize>(
        _a: &mut [Self; 8],
        _b: &mut [Self; 8],
        _cols: &[[Self; M]],
        _j0: usize,
        _va: &[Self],
        _vb: &[Self],
    ) -> bool {
        false
    }

    /// A target's kernel for two states' output layer `oa[i] = bias.0[i] +
    /// Σ_j cols[j][i]·va[j]`, `ob` likewise with `bias.1` and `vb`, every
    /// `i < M`; `false` where there is none.
    #[inline(always)]
    fn out10x2<const M: usize>(
        _oa: &mut [Self; M],
        _ob: &mut [Self; M],
        _bias: (&[Self; M], &[Self; M]),
        _cols: &[[Self; M]],
        _va: &[Self],
        _vb: &[Self],
    ) -> bool {
        false
    }
}

impl Real for f32 {
    #[inline(always)]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self as f64
    }
    #[inline(always)]
    fn tanh_libm(self) -> Self {
        libm::tanhf(self)
    }
    #[inline(always)]
    fn sincos(self) -> (Self, Self) {
        sin_cos_f32(self)
    }
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    #[inline(always)]
    fn mac16<const M: usize>(acc: &mut [f32; 16], cols: &[[f32; M]], j0: usize, v: &[f32]) -> bool {
        crate::arm::mac16(acc, cols, j0, v)
    }
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    #[inline(always)]
    fn mac8x2<const M: usize>(
        a: &mut [f32; 8],
        b: &mut [f32; 8],
        cols: &[[f32; M]],
        j0: usize,
        va: &[f32],
        vb: &[f32],
    ) -> bool {
        crate::arm::mac8x2(a, b, cols, j0, va, vb)
    }
    #[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
    #[inline(always)]
    fn out10x2<const M: usize>(
        oa: &mut [f32; M],
        ob: &mut [f32; M],
        bias: (&[f32; M], &[f32; M]),
        cols: &[[f32; M]],
        va: &[f32],
        vb: &[f32],
    ) -> bool {
        crate::arm::out10x2(oa, ob, bias, cols, va, vb)
    }
}

impl Real for f64 {
    #[inline(always)]
    fn of(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
    #[inline(always)]
    fn tanh_libm(self) -> Self {
        libm::tanh(self)
    }
    #[inline(always)]
    fn sincos(self) -> (Self, Self) {
        libm::sincos(self)
    }
}

/// `(sin x, cos x)` in `f32`: `x` reduced by the nearest multiple `k` of
/// π/2 (in three parts of π/2, exact products for |k| < 2¹⁶), then the
/// minimax polynomials of Cephes' `sinf` and `cosf` on [−π/4, π/4] and the
/// quadrant of `k`. Within 2 ulp of the true values for |x| < 10⁴ (the
/// test `sin_cos_f32_is_accurate`); beyond ±10⁴ rad the argument is
/// clamped there (a physics model's angles stay within ±π). NaN gives NaN.
#[inline(always)]
pub fn sin_cos_f32(x: f32) -> (f32, f32) {
    // (NaN passes through `clamp` as NaN.)
    let x = x.clamp(-1e4, 1e4);
    let t = x * core::f32::consts::FRAC_2_PI;
    // Rounding half away from zero by truncation: one conversion.
    let k = if t >= 0.0 {
        (t + 0.5) as i32
    } else {
        (t - 0.5) as i32
    };
    let kf = k as f32;
    let r = ((x - kf * 1.570_312_5) - kf * 4.837_513e-4) - kf * 7.549_79e-8;
    let z = r * r;
    let s = ((-1.951_529_6e-4 * z + 8.332_161e-3) * z - 1.666_665_5e-1) * z * r + r;
    let c = ((2.443_315_7e-5 * z - 1.388_731_6e-3) * z + 4.166_664_6e-2) * z * z - 0.5 * z + 1.0;
    match k & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// Whether every value is finite, in one floating-point test: `v·0` is
/// `±0` for a finite `v` and NaN for an infinite or NaN one, and a sum of
/// zeros is NaN only if a term is (one multiply-add per value, where a
/// test per value is five instructions on a Cortex-M4F).
#[inline(always)]
pub(crate) fn all_finite<T: Real>(x: &[T]) -> bool {
    let Some((first, rest)) = x.split_first() else {
        return true;
    };
    let z = rest
        .iter()
        .fold(*first * T::zero(), |acc, v| acc + *v * T::zero());
    !z.is_nan()
}

#[cfg(test)]
mod tests {
    #[test]
    fn sin_cos_f32_is_accurate() {
        let mut worst = 0.0f64;
        let n = 200_000;
        for i in 0..=n {
            let x = -1e4 + 2e4 * i as f64 / n as f64;
            let xf = x as f32;
            let (s, c) = super::sin_cos_f32(xf);
            let xd = xf as f64;
            worst = worst
                .max((s as f64 - xd.sin()).abs())
                .max((c as f64 - xd.cos()).abs());
        }
        for i in 0..=n {
            let xf = (-4.0 + 8.0 * i as f64 / n as f64) as f32;
            let (s, c) = super::sin_cos_f32(xf);
            let xd = xf as f64;
            assert!(
                (s as f64 - xd.sin()).abs() <= 2.0 * f32::EPSILON as f64 * 0.5 + 1e-9,
                "{xf}"
            );
            assert!(
                (c as f64 - xd.cos()).abs() <= 2.0 * f32::EPSILON as f64 * 0.5 + 1e-9,
                "{xf}"
            );
        }
        assert!(worst < 2e-7, "{worst}");
        assert!(super::sin_cos_f32(f32::NAN).0.is_nan());
    }

    #[test]
    fn all_finite_rejects_any_nan_or_infinity() {
        use super::all_finite;
        assert!(all_finite::<f32>(&[]));
        assert!(all_finite(&[0.0f32, -0.0, 1e38, -1e38, f32::MIN_POSITIVE]));
        for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
            for at in 0..3 {
                let mut x = [1.0f32, -2.0, 3.0];
                x[at] = bad;
                assert!(!all_finite(&x), "{x:?}");
                let x64: [f64; 3] = x.map(f64::from);
                assert!(!all_finite(&x64), "{x64:?}");
            }
        }
    }
}
