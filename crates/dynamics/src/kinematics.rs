//! Frames and kinematics: ZYX Euler angles, `R(Θ)` and `T(Θ)`.
//!
//! `ṗ = R(Θ)·ν₁` maps body linear velocity to NED; `Θ̇ = T(Θ)·ν₂` maps body
//! angular velocity to Euler-angle rates. `T` is singular at θ = ±90°; that
//! case is an error ([`KinematicsError::GimbalLock`]), never a NaN.

use crate::linalg::{mat3_vec, M3, V3, V6};

/// Why the kinematics could not be evaluated.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum KinematicsError {
    /// |cos θ| fell below [`GIMBAL_LOCK_COS`]: pitch is ±90° and the Euler
    /// rates are undefined.
    GimbalLock {
        /// The pitch angle that was reached, rad.
        theta: f64,
    },
    /// An attitude angle was NaN or infinite.
    NonFinite,
}

impl core::fmt::Display for KinematicsError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            KinematicsError::GimbalLock { theta } => write!(
                f,
                "pitch reached {:.3}° (gimbal lock of ZYX Euler angles at ±90°)",
                theta.to_degrees()
            ),
            KinematicsError::NonFinite => write!(f, "attitude is not finite"),
        }
    }
}

impl core::error::Error for KinematicsError {}

/// Below this |cos θ| the Euler-rate matrix is treated as singular.
pub const GIMBAL_LOCK_COS: f64 = 1e-6;

/// `R = Rz(ψ)·Ry(θ)·Rx(φ)`, body → NED.
pub fn rotation(phi: f64, theta: f64, psi: f64) -> M3 {
    let (sf, cf) = libm::sincos(phi);
    let (st, ct) = libm::sincos(theta);
    let (sp, cp) = libm::sincos(psi);
    [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ]
}

/// `T(Θ)` with `Θ̇ = T·ω`, or an error at θ = ±90°.
pub fn euler_rate_matrix(phi: f64, theta: f64) -> Result<M3, KinematicsError> {
    if !phi.is_finite() || !theta.is_finite() {
        return Err(KinematicsError::NonFinite);
    }
    let (sf, cf) = libm::sincos(phi);
    let (st, ct) = libm::sincos(theta);
    if libm::fabs(ct) < GIMBAL_LOCK_COS {
        return Err(KinematicsError::GimbalLock { theta });
    }
    let tt = st / ct;
    Ok([
        [1.0, sf * tt, cf * tt],
        [0.0, cf, -sf],
        [0.0, sf / ct, cf / ct],
    ])
}

/// `η̇ = J(η)·ν`: NED position rates and Euler-angle rates from the body
/// velocities.
pub fn eta_dot(eta: &V6, nu: &V6) -> Result<V6, KinematicsError> {
    let r = rotation(eta[3], eta[4], eta[5]);
    let t = euler_rate_matrix(eta[3], eta[4])?;
    let p = mat3_vec(&r, &[nu[0], nu[1], nu[2]]);
    let a = mat3_vec(&t, &[nu[3], nu[4], nu[5]]);
    Ok([p[0], p[1], p[2], a[0], a[1], a[2]])
}

/// NED velocity of the body-frame vector `v_b` at attitude (φ, θ, ψ).
pub fn body_to_ned(phi: f64, theta: f64, psi: f64, v_b: &V3) -> V3 {
    mat3_vec(&rotation(phi, theta, psi), v_b)
}

/// Body-frame components `Rᵀ·v_n` of the NED vector `v_n`.
pub fn ned_to_body(phi: f64, theta: f64, psi: f64, v_n: &V3) -> V3 {
    crate::linalg::mat3t_vec(&rotation(phi, theta, psi), v_n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotation_is_orthonormal() {
        let r = rotation(0.3, -0.7, 2.1);
        for i in 0..3 {
            for j in 0..3 {
                let mut s = 0.0;
                for k in 0..3 {
                    s += r[k][i] * r[k][j];
                }
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn pure_yaw_rotates_surge_to_heading() {
        let v = body_to_ned(0.0, 0.0, core::f64::consts::FRAC_PI_2, &[1.0, 0.0, 0.0]);
        assert!((v[0]).abs() < 1e-15 && (v[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn gimbal_lock_is_an_error_not_nan() {
        let e = euler_rate_matrix(0.1, core::f64::consts::FRAC_PI_2).unwrap_err();
        assert!(matches!(e, KinematicsError::GimbalLock { .. }));
        assert!(eta_dot(
            &[0.0, 0.0, 0.0, 0.0, -core::f64::consts::FRAC_PI_2, 0.0],
            &[1.0; 6]
        )
        .is_err());
        assert_eq!(
            euler_rate_matrix(f64::NAN, 0.0),
            Err(KinematicsError::NonFinite)
        );
    }
}
