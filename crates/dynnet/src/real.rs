//! The float types the network runs in: `f32` on the controller, `f64` in
//! the trainer. One forward pass is written against [`Real`].

use core::fmt::Debug;

/// `f32` or `f64`, with the math the network needs (through `libm`).
pub trait Real: num_traits::Float + Default + Debug + Send + Sync + 'static {
    /// From an `f64` (rounded for `f32`).
    fn of(x: f64) -> Self;
    /// To `f64`.
    fn to_f64(self) -> f64;
    /// `tanh` through `libm` always: `num_traits`' `tanh` is the platform's
    /// when another crate enables `std`, and the controller must compute
    /// the same bits on the desktop and on the MCU.
    fn tanh_libm(self) -> Self;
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
