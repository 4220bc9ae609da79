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
