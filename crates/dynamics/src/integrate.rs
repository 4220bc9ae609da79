//! Fixed-step classic RK4 with τ and current held over the step.

use crate::kinematics::KinematicsError;
use crate::linalg::{V3, V6};
use crate::model::Vehicle;

/// The plant state: `η = [x y z φ θ ψ]` (NED, ZYX Euler) and
/// `ν = [u v w p q r]` (body).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct State {
    /// Position and attitude.
    pub eta: V6,
    /// Body-frame velocities `ν = [u v w p q r]`: m/s for u, v, w and
    /// rad/s for p, q, r.
    pub nu: V6,
}

/// Why a step failed. The state passed in is left untouched.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum StepError {
    /// The attitude reached θ = ±90° (or became non-finite).
    Kinematics(KinematicsError),
    /// The step produced NaN or infinity (e.g. a non-finite input).
    NonFinite,
    /// The step size was not a finite positive number.
    BadStep,
}

impl From<KinematicsError> for StepError {
    fn from(e: KinematicsError) -> Self {
        StepError::Kinematics(e)
    }
}

impl core::fmt::Display for StepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::Kinematics(e) => write!(f, "{e}"),
            StepError::NonFinite => write!(f, "the state became non-finite"),
            StepError::BadStep => write!(f, "the step size must be finite and > 0"),
        }
    }
}

/// Default plant step, s (100 Hz).
pub const DEFAULT_DT: f64 = 0.01;

#[inline(always)]
fn axpy(x: &V6, a: f64, d: &V6) -> V6 {
    let mut o = [0.0; 6];
    for i in 0..6 {
        o[i] = x[i] + a * d[i];
    }
    o
}

/// One RK4 step of length `h` with `tau` (already saturated) and the NED
/// current `v_c_n` (changing at `v_c_n_dot`) held over the step.
#[inline]
pub fn rk4_step(
    v: &Vehicle,
    s: &State,
    tau: &V6,
    v_c_n: &V3,
    v_c_n_dot: &V3,
    h: f64,
) -> Result<State, StepError> {
    if !(h > 0.0) || !h.is_finite() {
        return Err(StepError::BadStep);
    }
    let (e1, n1) = v.derivative(&s.eta, &s.nu, tau, v_c_n, v_c_n_dot)?;
    let (e2, n2) = v.derivative(
        &axpy(&s.eta, 0.5 * h, &e1),
        &axpy(&s.nu, 0.5 * h, &n1),
        tau,
        v_c_n,
        v_c_n_dot,
    )?;
    let (e3, n3) = v.derivative(
        &axpy(&s.eta, 0.5 * h, &e2),
        &axpy(&s.nu, 0.5 * h, &n2),
        tau,
        v_c_n,
        v_c_n_dot,
    )?;
    let (e4, n4) = v.derivative(
        &axpy(&s.eta, h, &e3),
        &axpy(&s.nu, h, &n3),
        tau,
        v_c_n,
        v_c_n_dot,
    )?;
    let mut out = *s;
    let k = h / 6.0;
    for i in 0..6 {
        out.eta[i] += k * (e1[i] + 2.0 * e2[i] + 2.0 * e3[i] + e4[i]);
        out.nu[i] += k * (n1[i] + 2.0 * n2[i] + 2.0 * n3[i] + n4[i]);
    }
    if out.eta.iter().chain(out.nu.iter()).any(|x| !x.is_finite()) {
        return Err(StepError::NonFinite);
    }
    Ok(out)
}

/// A vehicle, its state, and counters: the thing a simulator steps.
#[derive(Clone, Debug)]
pub struct Plant {
    /// The vehicle model the plant steps (parameters and precomputed
    /// matrices).
    pub vehicle: Vehicle,
    /// The state now.
    pub state: State,
    /// Simulated time, s.
    pub time: f64,
    /// Integration steps taken since the plant was made.
    pub steps: u64,
    /// Steps in which the commanded τ was saturated.
    pub saturated_steps: u64,
}

impl Plant {
    /// A plant at rest at the origin.
    pub fn new(vehicle: Vehicle) -> Self {
        Plant {
            vehicle,
            state: State::default(),
            time: 0.0,
            steps: 0,
            saturated_steps: 0,
        }
    }

    /// Saturates the commanded τ, takes one RK4 step of `h`, and returns the
    /// τ actually applied. On error the state is unchanged.
    #[inline]
    pub fn step(
        &mut self,
        tau_cmd: &V6,
        v_c_n: &V3,
        v_c_n_dot: &V3,
        h: f64,
    ) -> Result<V6, StepError> {
        let (tau, clipped) = self.vehicle.saturate(tau_cmd);
        self.state = rk4_step(&self.vehicle, &self.state, &tau, v_c_n, v_c_n_dot, h)?;
        self.time += h;
        self.steps += 1;
        if clipped {
            self.saturated_steps += 1;
        }
        Ok(tau)
    }
}

impl core::error::Error for StepError {}
