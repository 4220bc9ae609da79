//! The kinetics: `M_RB ν̇ + C_RB(ν)ν + M_A ν̇_r + C_A(ν_r)ν_r + D(ν_r)ν_r + g(η) = τ`.

use crate::kinematics::{self, KinematicsError};
use crate::linalg::{cross, mat3_vec, mat6_add, mat6_vec, spd_inverse, M3, M6, V3, V6};
use crate::params::{ParamError, Problem, VehicleParams};

/// A validated vehicle with its constant matrices precomputed.
///
/// If a `Vehicle` exists its mass matrix is symmetric positive definite and
/// every parameter is finite, so [`Vehicle::acceleration`] can only fail on
/// the state (gimbal lock, non-finite values), never on the parameters.
#[derive(Clone, Debug)]
pub struct Vehicle {
    params: VehicleParams,
    m_rb: M6,
    m_a: M6,
    m_inv: M6,
    weight: f64,
    buoyancy: f64,
}

/// Body-frame kinematic quantities of an ocean current at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurrentInBody {
    /// `v_c^b = Rᵀ v_c^n`.
    pub v_b: V3,
    /// `v̇_c^b` as seen in the body frame: `−ω × v_c^b + Rᵀ v̇_c^n`.
    pub v_b_dot: V3,
}

/// Coriolis–centripetal matrix of any symmetric 6×6 mass matrix (`docs/model.md` §3):
/// `C(ν) = [[0, −S(p1)], [−S(p1), −S(p2)]]` with `p = M ν`.
pub fn coriolis_matrix(m: &M6, nu: &V6) -> M6 {
    let p = mat6_vec(m, nu);
    let s1 = crate::linalg::skew(&[p[0], p[1], p[2]]);
    let s2 = crate::linalg::skew(&[p[3], p[4], p[5]]);
    let mut c = [[0.0; 6]; 6];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j + 3] = -s1[i][j];
            c[i + 3][j] = -s1[i][j];
            c[i + 3][j + 3] = -s2[i][j];
        }
    }
    c
}

/// `C(M, ν)·x` without forming the matrix:
/// `[−p1 × x2; −p1 × x1 − p2 × x2]`, `p = M ν`.
#[inline(always)]
pub fn coriolis_times(m: &M6, nu: &V6, x: &V6) -> V6 {
    let p = mat6_vec(m, nu);
    let p1 = [p[0], p[1], p[2]];
    let p2 = [p[3], p[4], p[5]];
    let x1 = [x[0], x[1], x[2]];
    let x2 = [x[3], x[4], x[5]];
    let a = cross(&p1, &x2);
    let b = cross(&p1, &x1);
    let c = cross(&p2, &x2);
    [
        -a[0],
        -a[1],
        -a[2],
        -b[0] - c[0],
        -b[1] - c[1],
        -b[2] - c[2],
    ]
}

impl Vehicle {
    /// Validates the parameters and builds the matrices.
    pub fn new(params: VehicleParams) -> Result<Vehicle, ParamError> {
        params.validate_fields()?;
        let rb = &params.rigid_body;
        let m = rb.mass;
        let [ix, iy, iz] = rb.inertia;
        let [ixy, ixz, iyz] = rb.products_of_inertia;
        let io: M3 = [[ix, -ixy, -ixz], [-ixy, iy, -iyz], [-ixz, -iyz, iz]];
        let srg = crate::linalg::skew(&rb.r_g);
        let mut m_rb = [[0.0; 6]; 6];
        for i in 0..3 {
            m_rb[i][i] = m;
            for j in 0..3 {
                m_rb[i][j + 3] = -m * srg[i][j];
                m_rb[i + 3][j] = m * srg[i][j];
                m_rb[i + 3][j + 3] = io[i][j];
            }
        }
        let mut m_a = [[0.0; 6]; 6];
        for i in 0..6 {
            m_a[i][i] = params.hydrodynamics.added_mass[i];
        }
        let not_pd = |field| ParamError {
            field,
            index: None,
            value: f64::NAN,
            problem: Problem::NotPositiveDefinite,
        };
        // M_RB itself must be positive definite (a physical rigid body),
        // and so must the total M that is inverted.
        spd_inverse(&m_rb).ok_or(not_pd("rigid_body.inertia"))?;
        let m_inv =
            spd_inverse(&mat6_add(&m_rb, &m_a)).ok_or(not_pd("hydrodynamics.added_mass"))?;
        Ok(Vehicle {
            weight: params.weight(),
            buoyancy: params.buoyancy(),
            params,
            m_rb,
            m_a,
            m_inv,
        })
    }

    /// Replaces the diagonal added mass by a full symmetric 6×6 `M_A`.
    pub fn with_added_mass_matrix(mut self, m_a: M6) -> Result<Vehicle, ParamError> {
        let err = |problem| ParamError {
            field: "hydrodynamics.added_mass",
            index: None,
            value: f64::NAN,
            problem,
        };
        if m_a.iter().flatten().any(|v| !v.is_finite()) {
            return Err(err(Problem::NonFinite));
        }
        if crate::linalg::asymmetry(&m_a) > 1e-12 {
            return Err(err(Problem::NotPositiveDefinite));
        }
        self.m_inv =
            spd_inverse(&mat6_add(&self.m_rb, &m_a)).ok_or(err(Problem::NotPositiveDefinite))?;
        self.m_a = m_a;
        Ok(self)
    }

    /// The parameters this vehicle was built from.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// Rigid-body mass matrix `M_RB` about CO.
    pub fn m_rb(&self) -> &M6 {
        &self.m_rb
    }

    /// Added-mass matrix `M_A`.
    pub fn m_a(&self) -> &M6 {
        &self.m_a
    }

    /// Total mass matrix `M = M_RB + M_A`.
    pub fn mass_matrix(&self) -> M6 {
        mat6_add(&self.m_rb, &self.m_a)
    }

    /// The inverse of the mass matrix `M = M_RB + M_A`, computed once
    /// when the vehicle is built.
    pub fn mass_matrix_inverse(&self) -> &M6 {
        &self.m_inv
    }

    /// Kinetic energy `½ νᵀ M ν` (with `M = M_RB + M_A`).
    pub fn kinetic_energy(&self, nu: &V6) -> f64 {
        let mnu = mat6_vec(&self.mass_matrix(), nu);
        0.5 * (0..6).map(|i| nu[i] * mnu[i]).sum::<f64>()
    }

    /// Damping force `D(ν_r)·ν_r = (D_lin + diag(D_quad ∘ |ν_r|))·ν_r`.
    #[inline(always)]
    pub fn damping(&self, nu_r: &V6) -> V6 {
        let h = &self.params.hydrodynamics;
        let mut out = [0.0; 6];
        for i in 0..6 {
            out[i] = (h.linear_damping[i] + h.quadratic_damping[i] * libm::fabs(nu_r[i])) * nu_r[i];
        }
        out
    }

    /// Restoring forces `g(η)` (`docs/model.md` §3), depending only on roll and pitch.
    #[inline(always)]
    pub fn restoring(&self, phi: f64, theta: f64) -> V6 {
        let (sf, cf) = libm::sincos(phi);
        let (st, ct) = libm::sincos(theta);
        let w = self.weight;
        let b = self.buoyancy;
        let rg = &self.params.rigid_body.r_g;
        let rb = &self.params.rigid_body.r_b;
        let wb = w - b;
        let xm = rg[0] * w - rb[0] * b;
        let ym = rg[1] * w - rb[1] * b;
        let zm = rg[2] * w - rb[2] * b;
        [
            wb * st,
            -wb * ct * sf,
            -wb * ct * cf,
            -ym * ct * cf + zm * ct * sf,
            zm * st + xm * ct * cf,
            -xm * ct * sf - ym * st,
        ]
    }

    /// Saturates τ to `±tau_max` per DOF (0 = not actuated). Returns the
    /// saturated τ and whether any component was clipped. Non-finite
    /// components become 0 and count as clipped.
    pub fn saturate(&self, tau: &V6) -> (V6, bool) {
        let mut out = [0.0; 6];
        let mut clipped = false;
        for i in 0..6 {
            let lim = self.params.actuation.tau_max[i];
            let t = tau[i];
            out[i] = if !t.is_finite() {
                clipped = true;
                0.0
            } else if t > lim {
                clipped = true;
                lim
            } else if t < -lim {
                clipped = true;
                -lim
            } else {
                t
            };
        }
        (out, clipped)
    }

    /// The current's body-frame velocity and its body-frame rate, for a
    /// current `v_c_n` (NED) changing at `v_c_n_dot`.
    #[inline(always)]
    pub fn current_in_body(&self, r: &M3, nu: &V6, v_c_n: &V3, v_c_n_dot: &V3) -> CurrentInBody {
        let v_b = crate::linalg::mat3t_vec(r, v_c_n);
        let w = [nu[3], nu[4], nu[5]];
        let wx = cross(&w, &v_b);
        let extra = crate::linalg::mat3t_vec(r, v_c_n_dot);
        CurrentInBody {
            v_b,
            v_b_dot: [-wx[0] + extra[0], -wx[1] + extra[1], -wx[2] + extra[2]],
        }
    }

    /// `ν̇` from the full equation (`docs/model.md` §3): rigid-body terms in ν, added
    /// mass and damping in ν_r, and `M_A ν̇_c` moved to the right-hand side:
    ///
    /// `(M_RB + M_A) ν̇ = τ − C_RB(ν)ν − C_A(ν_r)ν_r − D(ν_r)ν_r − g(η) + M_A ν̇_c`.
    #[inline(always)]
    pub fn acceleration(&self, eta: &V6, nu: &V6, tau: &V6, v_c_n: &V3, v_c_n_dot: &V3) -> V6 {
        let r = kinematics::rotation(eta[3], eta[4], eta[5]);
        let c = self.current_in_body(&r, nu, v_c_n, v_c_n_dot);
        self.acceleration_with(eta, nu, tau, &c, true)
    }

    /// As [`Vehicle::acceleration`] with the current already in the body
    /// frame; `with_nu_c_dot = false` drops the `M_A ν̇_c` term (a wrong
    /// model, exposed for the test that checks the term matters).
    #[inline(always)]
    pub fn acceleration_with(
        &self,
        eta: &V6,
        nu: &V6,
        tau: &V6,
        c: &CurrentInBody,
        with_nu_c_dot: bool,
    ) -> V6 {
        let nu_r = [
            nu[0] - c.v_b[0],
            nu[1] - c.v_b[1],
            nu[2] - c.v_b[2],
            nu[3],
            nu[4],
            nu[5],
        ];
        let crb = coriolis_times(&self.m_rb, nu, nu);
        let ca = coriolis_times(&self.m_a, &nu_r, &nu_r);
        let d = self.damping(&nu_r);
        let g = self.restoring(eta[3], eta[4]);
        let mut rhs = [0.0; 6];
        for i in 0..6 {
            rhs[i] = tau[i] - crb[i] - ca[i] - d[i] - g[i];
        }
        if with_nu_c_dot {
            let nu_c_dot = [c.v_b_dot[0], c.v_b_dot[1], c.v_b_dot[2], 0.0, 0.0, 0.0];
            let ma = mat6_vec(&self.m_a, &nu_c_dot);
            for i in 0..6 {
                rhs[i] += ma[i];
            }
        }
        mat6_vec(&self.m_inv, &rhs)
    }

    /// `ν̇` from the second form of the equation, relative velocity in all
    /// terms: `M ν̇_r + C_RB(ν_r)ν_r + C_A(ν_r)ν_r + D(ν_r)ν_r + g = τ`, then
    /// `ν̇ = ν̇_r + ν̇_c`. Valid for a current constant in NED (irrotational);
    /// used to cross-check [`Vehicle::acceleration`].
    pub fn acceleration_relative_form(&self, eta: &V6, nu: &V6, tau: &V6, v_c_n: &V3) -> V6 {
        let r = kinematics::rotation(eta[3], eta[4], eta[5]);
        let c = self.current_in_body(&r, nu, v_c_n, &[0.0; 3]);
        let nu_r = [
            nu[0] - c.v_b[0],
            nu[1] - c.v_b[1],
            nu[2] - c.v_b[2],
            nu[3],
            nu[4],
            nu[5],
        ];
        let crb = coriolis_times(&self.m_rb, &nu_r, &nu_r);
        let ca = coriolis_times(&self.m_a, &nu_r, &nu_r);
        let d = self.damping(&nu_r);
        let g = self.restoring(eta[3], eta[4]);
        let mut rhs = [0.0; 6];
        for i in 0..6 {
            rhs[i] = tau[i] - crb[i] - ca[i] - d[i] - g[i];
        }
        let nu_r_dot = mat6_vec(&self.m_inv, &rhs);
        let mut out = nu_r_dot;
        for i in 0..3 {
            out[i] += c.v_b_dot[i];
        }
        out
    }

    /// Full state derivative `[η̇; ν̇]`.
    #[inline(always)]
    pub fn derivative(
        &self,
        eta: &V6,
        nu: &V6,
        tau: &V6,
        v_c_n: &V3,
        v_c_n_dot: &V3,
    ) -> Result<(V6, V6), KinematicsError> {
        let r = kinematics::rotation(eta[3], eta[4], eta[5]);
        let t = kinematics::euler_rate_matrix(eta[3], eta[4])?;
        let p = mat3_vec(&r, &[nu[0], nu[1], nu[2]]);
        let a = mat3_vec(&t, &[nu[3], nu[4], nu[5]]);
        let c = self.current_in_body(&r, nu, v_c_n, v_c_n_dot);
        let nu_dot = self.acceleration_with(eta, nu, tau, &c, true);
        Ok(([p[0], p[1], p[2], a[0], a[1], a[2]], nu_dot))
    }
}
