//! A `no_std`, allocation-free 6-DOF underwater-vehicle model in Fossen's
//! formulation and SNAME notation — the plant that every other part of
//! rovnet is judged against.
//!
//! # Layers
//!
//! * [`linalg`] — 3- and 6-vectors and 6×6 matrices on plain arrays,
//!   Cholesky inverse of the mass matrix.
//! * [`kinematics`] — ZYX Euler angles, `R(Θ)` (body → NED) and `T(Θ)`
//!   (Euler rates); θ = ±90° is reported as [`KinematicsError::GimbalLock`].
//! * [`params`] — the vehicle file as a serde struct ([`VehicleParams`]),
//!   field-by-field validation with errors that name the TOML field, and the
//!   presets [`ZAK110`] and [`BLUEROV2_HEAVY`].
//! * [`model`] — a validated [`Vehicle`]: `M_RB` (CG offset, products of
//!   inertia), `M_A`, `C_RB(ν)` and `C_A(ν_r)` from the general Kirchhoff
//!   formula, `D(ν_r)` linear + quadratic, `g(η)`, and the acceleration
//!   `ν̇` of
//!   `M_RB ν̇ + C_RB(ν)ν + M_A ν̇_r + C_A(ν_r)ν_r + D(ν_r)ν_r + g(η) = τ`
//!   with `ν_r = ν − ν_c` and `ν̇_c = [−ω × v_c^b + Rᵀ v̇_c^n; 0]`.
//! * [`current`] — NED ocean current, constant or Gauss–Markov.
//! * [`integrate`] — classic RK4 at a fixed step, τ saturated and counted.
//! * [`thrusters`] — the T200 thrust table, ArduSub's `AP_Motors6DOF`
//!   mixing, and a thruster layout: motor PWM ↔ body τ.
//!
//! Everything is `f64`; the crate never allocates and never panics on its
//! inputs: bad parameters are a [`ParamError`], a singular or non-finite
//! state a [`StepError`].
//!
//! ```
//! use dynamics::{Plant, Vehicle, ZAK110};
//! let mut plant = Plant::new(Vehicle::new(ZAK110).unwrap());
//! // Full surge thrust in a 0.2 m/s current flowing east, for 10 s.
//! for _ in 0..1000 {
//!     plant.step(&[460.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0, 0.2, 0.0], &[0.0; 3], 0.01).unwrap();
//! }
//! assert!(plant.state.nu[0] > 1.0);
//! ```
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod current;
pub mod integrate;
pub mod kinematics;
pub mod linalg;
pub mod model;
pub mod params;
pub mod thrusters;

pub use current::{current_ned, GaussMarkov, GaussMarkovParams};
pub use integrate::{rk4_step, Plant, State, StepError, DEFAULT_DT};
pub use kinematics::KinematicsError;
pub use model::{coriolis_matrix, coriolis_times, Vehicle};
pub use params::{
    preset, Name, ParamError, Problem, VehicleParams, BLUEROV2_HEAVY, HEAVY_THRUSTERS,
    PRESET_NAMES, VECTORED_THRUSTERS, ZAK110,
};

#[cfg(test)]
mod tests;
