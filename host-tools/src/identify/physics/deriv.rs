//! The physics model's derivative and its Jacobians in f64, written out
//! by hand: `ẋ = f(x, τ; c)` (the equations of [`dynnet::physics`]), its
//! Jacobian in the state, the parts of its Jacobian in the coefficients,
//! and the input map's force with its Jacobian. The trainer's forward
//! sensitivities and its adjoint are both built from these; a test checks
//! every one against central differences.

use dynnet::physics::{mass_matrix, spd_inverse, Layout};

/// `|cos θ|` at least this (as dynnet's step keeps it).
const COS_MIN: f64 = 1e-6;

/// The coefficients unpacked, with `M⁻¹`.
#[derive(Clone, Debug)]
pub struct Coefs {
    /// How many inputs (command columns) the model's input map takes.
    pub n_in: usize,
    /// Diagonal of `M`.
    pub mass: [f64; 6],
    /// `m·x_g, m·y_g, m·z_g`.
    pub coupling: [f64; 3],
    /// Linear damping magnitudes.
    pub linear: [f64; 6],
    /// Quadratic damping magnitudes.
    pub quadratic: [f64; 6],
    /// `W − B` and the three restoring moments.
    pub restoring: [f64; 4],
    /// `gain[j][i]`: input `j` into degree of freedom `i`.
    pub gain: Vec<[f64; 6]>,
    /// Quadratic term per input.
    pub quad: Vec<f64>,
    /// Dead band per input.
    pub dead_band: Vec<f64>,
    /// Bias per degree of freedom.
    pub bias: [f64; 6],
    /// The alignment `α ∈ [0, 1]`: the weight of the previous sample's
    /// command in the force, `τ = (1 − α)·F(u_now) + α·F(u_prev)`.
    pub align: f64,
    /// The full `M`.
    pub m: [[f64; 6]; 6],
    /// The inverse of the full `M`, for solving `M ν̇ = rhs`.
    pub m_inv: [[f64; 6]; 6],
}

impl Coefs {
    /// From the flat vector; `None` if `M` is not positive definite or a
    /// value is outside what the runtime accepts.
    pub fn new(n_in: usize, c: &[f64]) -> Option<Coefs> {
        let l = Layout::of(n_in);
        if c.len() != l.count() || c.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let arr6 = |o: usize| -> [f64; 6] { core::array::from_fn(|i| c[o + i]) };
        let mass = arr6(Layout::MASS);
        if mass.iter().any(|m| !(*m >= dynnet::physics::MASS_MIN)) {
            return None;
        }
        let coupling = [c[6], c[7], c[8]];
        let m = mass_matrix(&mass, &coupling);
        let m_inv = spd_inverse(&m)?;
        let align = c[l.align()];
        if !(0.0..=1.0).contains(&align) {
            return None;
        }
        Some(Coefs {
            n_in,
            mass,
            coupling,
            linear: arr6(Layout::LINEAR),
            quadratic: arr6(Layout::QUADRATIC),
            restoring: [c[21], c[22], c[23], c[24]],
            gain: (0..n_in)
                .map(|j| core::array::from_fn(|i| c[Layout::GAIN + i * n_in + j]))
                .collect(),
            quad: c[l.quad()..l.quad() + n_in].to_vec(),
            dead_band: c[l.dead_band()..l.dead_band() + n_in].to_vec(),
            bias: arr6(l.bias()),
            align,
            m,
            m_inv,
        })
    }
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn mat6(m: &[[f64; 6]; 6], v: &[f64; 6]) -> [f64; 6] {
    core::array::from_fn(|i| (0..6).map(|j| m[i][j] * v[j]).sum())
}

/// `[p₁ × ω; p₁ × v + p₂ × ω]` for momenta `p` and velocities `ν`: minus
/// the Coriolis–centripetal force `C(M)(ν)·ν` when `p = M ν`, and its
/// derivative along a change of `p` or `ν` by linearity.
fn coriolis(p: &[f64; 6], nu: &[f64; 6]) -> [f64; 6] {
    let (p1, p2) = ([p[0], p[1], p[2]], [p[3], p[4], p[5]]);
    let (v, w) = ([nu[0], nu[1], nu[2]], [nu[3], nu[4], nu[5]]);
    let a = cross(p1, w);
    let b = cross(p1, v);
    let c = cross(p2, w);
    [a[0], a[1], a[2], b[0] + c[0], b[1] + c[1], b[2] + c[2]]
}

/// The restoring force `g(φ, θ)` per unit of each of its four
/// coefficients (`W − B`, then the moments of x, y, z), from the sines and
/// cosines.
fn restoring_basis(sf: f64, cf: f64, st: f64, ct: f64) -> [[f64; 6]; 4] {
    [
        [st, -ct * sf, -ct * cf, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, ct * cf, -ct * sf],
        [0.0, 0.0, 0.0, -ct * cf, 0.0, -st],
        [0.0, 0.0, 0.0, ct * sf, st, 0.0],
    ]
}

/// Its derivative in φ (`[0]`) and θ (`[1]`).
fn restoring_basis_d(sf: f64, cf: f64, st: f64, ct: f64) -> [[[f64; 6]; 4]; 2] {
    [
        [
            [0.0, -ct * cf, ct * sf, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, -ct * sf, -ct * cf],
            [0.0, 0.0, 0.0, ct * sf, 0.0, 0.0],
            [0.0, 0.0, 0.0, ct * cf, 0.0, 0.0],
        ],
        [
            [ct, st * sf, st * cf, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, -st * cf, st * sf],
            [0.0, 0.0, 0.0, st * cf, 0.0, -ct],
            [0.0, 0.0, 0.0, -st * sf, ct, 0.0],
        ],
    ]
}

/// `∂M/∂c · v` for the coupling `k` (0: m·x_g, 1: m·y_g, 2: m·z_g).
fn coupling_times(k: usize, v: &[f64; 6]) -> [f64; 6] {
    let [u, vv, w, p, q, r] = *v;
    match k {
        0 => [0.0, r, -q, 0.0, -w, vv],
        1 => [-r, 0.0, p, w, 0.0, -u],
        _ => [q, -p, 0.0, -vv, u, 0.0],
    }
}

/// The sines, cosines and `cos θ` as the step uses it.
fn trig(x: &[f64; 8]) -> (f64, f64, f64, f64, f64) {
    let (sf, cf) = libm::sincos(x[6]);
    let (st, ct) = libm::sincos(x[7]);
    let cs = if ct.abs() < COS_MIN {
        COS_MIN.copysign(ct)
    } else {
        ct
    };
    (sf, cf, st, ct, cs)
}

/// The derivative at one point and what its Jacobians need.
#[derive(Clone, Debug)]
pub struct Point {
    /// The state derivative `ẋ` at the point, one entry per state.
    pub f: [f64; 8],
    /// `∂rhs/∂x` (rhs = `M ν̇`), 6 × 8.
    pub a: [[f64; 8]; 6],
    /// `∂(φ̇, θ̇)/∂x`, 2 × 8.
    pub ang: [[f64; 8]; 2],
    /// `∂(M ν̇)/∂c − (∂M/∂c)·ν̇` for each of the 25 physics coefficients
    /// (the columns of `M·∂ν̇/∂c`): 25 × 6.
    pub r: [[f64; 6]; Layout::GAIN],
}

/// `ẋ` at `x` under the force `tau`.
pub fn derivative(co: &Coefs, x: &[f64; 8], tau: &[f64; 6]) -> [f64; 8] {
    let nu: [f64; 6] = core::array::from_fn(|i| x[i]);
    let (sf, cf, st, ct, cs) = trig(x);
    let cor = coriolis(&mat6(&co.m, &nu), &nu);
    let g = restoring_basis(sf, cf, st, ct);
    let mut rhs = [0.0; 6];
    for i in 0..6 {
        let d = (co.linear[i] + co.quadratic[i] * nu[i].abs()) * nu[i];
        let gi: f64 = (0..4).map(|k| co.restoring[k] * g[k][i]).sum();
        rhs[i] = tau[i] + cor[i] - d - gi;
    }
    let nd = mat6(&co.m_inv, &rhs);
    let [_, _, _, p, q, r] = nu;
    [
        nd[0],
        nd[1],
        nd[2],
        nd[3],
        nd[4],
        nd[5],
        p + (q * sf + r * cf) * (st / cs),
        q * cf - r * sf,
    ]
}

/// [`derivative`] with the Jacobians of [`Point`].
pub fn linearise(co: &Coefs, x: &[f64; 8], tau: &[f64; 6]) -> Point {
    let nu: [f64; 6] = core::array::from_fn(|i| x[i]);
    let f = derivative(co, x, tau);
    let nd: [f64; 6] = core::array::from_fn(|i| f[i]);
    let (sf, cf, st, ct, cs) = trig(x);
    let mut a = [[0.0; 8]; 6];
    // ∂cor/∂ν_j: the momentum changes by M's column j, the velocity by e_j.
    let p = mat6(&co.m, &nu);
    for j in 0..6 {
        let dp: [f64; 6] = core::array::from_fn(|i| co.m[i][j]);
        let mut e = [0.0; 6];
        e[j] = 1.0;
        let d1 = coriolis(&dp, &nu);
        let d2 = coriolis(&p, &e);
        for i in 0..6 {
            a[i][j] = d1[i] + d2[i];
        }
        a[j][j] -= co.linear[j] + 2.0 * co.quadratic[j] * nu[j].abs();
    }
    let gd = restoring_basis_d(sf, cf, st, ct);
    for i in 0..6 {
        for (t, gd) in gd.iter().enumerate() {
            a[i][6 + t] = -(0..4).map(|k| co.restoring[k] * gd[k][i]).sum::<f64>();
        }
    }
    let [_, _, _, pp, q, r] = nu;
    let tt = st / cs;
    let mut ang = [[0.0; 8]; 2];
    ang[0][3] = 1.0;
    ang[0][4] = sf * tt;
    ang[0][5] = cf * tt;
    ang[0][6] = (q * cf - r * sf) * tt;
    ang[0][7] = if ct.abs() < COS_MIN {
        0.0
    } else {
        (q * sf + r * cf) / (ct * ct)
    };
    ang[1][4] = cf;
    ang[1][5] = -sf;
    ang[1][6] = -q * sf - r * cf;
    let _ = pp;
    // The coefficients' columns.
    let mut rc = [[0.0; 6]; Layout::GAIN];
    for i in 0..6 {
        let mut dp = [0.0; 6];
        dp[i] = nu[i];
        let d = coriolis(&dp, &nu);
        rc[i] = d;
        rc[i][i] -= nd[i];
    }
    for k in 0..3 {
        let dp = coupling_times(k, &nu);
        let d = coriolis(&dp, &nu);
        let gm = coupling_times(k, &nd);
        rc[6 + k] = core::array::from_fn(|i| d[i] - gm[i]);
    }
    for i in 0..6 {
        rc[Layout::LINEAR + i][i] = -nu[i];
        rc[Layout::QUADRATIC + i][i] = -nu[i].abs() * nu[i];
    }
    let g = restoring_basis(sf, cf, st, ct);
    for k in 0..4 {
        rc[Layout::RESTORING + k] = g[k].map(|v| -v);
    }
    Point { f, a, ang, r: rc }
}

fn dot6(a: &[f64; 6], b: &[f64; 6]) -> f64 {
    (0..6).map(|i| a[i] * b[i]).sum()
}

/// The vector–Jacobian product of `ẋ = f(x, τ)` with `g` (the adjoint of
/// `ẋ`), by reverse mode through the formula (what [`linearise`]'s
/// matrices give, without forming them): returns `gᵀ·∂f/∂x`, adds
/// `gᵀ·∂f/∂c` of the 25 physics coefficients into `gc` and `gᵀ·∂f/∂τ`
/// into `gt`.
pub fn vjp(
    co: &Coefs,
    x: &[f64; 8],
    tau: &[f64; 6],
    g: &[f64; 8],
    gc: &mut [f64],
    gt: &mut [f64; 6],
) -> [f64; 8] {
    let nu: [f64; 6] = core::array::from_fn(|i| x[i]);
    let f = derivative(co, x, tau);
    let nd: [f64; 6] = core::array::from_fn(|i| f[i]);
    let (sf, cf, st, ct, cs) = trig(x);
    let gn: [f64; 6] = core::array::from_fn(|i| g[i]);
    // μ = M⁻¹·g_ν: the adjoint of rhs (M ν̇ = rhs).
    let mu = mat6(&co.m_inv, &gn);
    let p = mat6(&co.m, &nu);
    let (m1, m2) = ([mu[0], mu[1], mu[2]], [mu[3], mu[4], mu[5]]);
    let (v, w) = ([nu[0], nu[1], nu[2]], [nu[3], nu[4], nu[5]]);
    let (p1, p2) = ([p[0], p[1], p[2]], [p[3], p[4], p[5]]);
    // cor = [p₁ × ω; p₁ × v + p₂ × ω]: μ·(a × b) = a·(b × μ) = b·(μ × a).
    let gp1 = {
        let a = cross(w, m1);
        let b = cross(v, m2);
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    };
    let gp2 = cross(w, m2);
    let gp = [gp1[0], gp1[1], gp1[2], gp2[0], gp2[1], gp2[2]];
    let gv = cross(m2, p1);
    let gw = {
        let a = cross(m1, p1);
        let b = cross(m2, p2);
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    };
    let mg = mat6(&co.m, &gp);
    let mut out = [0.0; 8];
    for i in 0..3 {
        out[i] = gv[i] + mg[i];
        out[3 + i] = gw[i] + mg[3 + i];
    }
    for i in 0..6 {
        out[i] -= mu[i] * (co.linear[i] + 2.0 * co.quadratic[i] * nu[i].abs());
    }
    let gd = restoring_basis_d(sf, cf, st, ct);
    for (t, gd) in gd.iter().enumerate() {
        out[6 + t] -= (0..4)
            .map(|k| co.restoring[k] * dot6(&gd[k], &mu))
            .sum::<f64>();
    }
    // The angle rows.
    let [_, _, _, _, q, r] = nu;
    let tt = st / cs;
    out[3] += g[6];
    out[4] += g[6] * sf * tt + g[7] * cf;
    out[5] += g[6] * cf * tt - g[7] * sf;
    out[6] += g[6] * (q * cf - r * sf) * tt - g[7] * (q * sf + r * cf);
    if ct.abs() >= COS_MIN {
        out[7] += g[6] * (q * sf + r * cf) / (ct * ct);
    }
    // The coefficients.
    for i in 0..6 {
        gc[i] += gp[i] * nu[i] - mu[i] * nd[i];
        gc[Layout::LINEAR + i] -= mu[i] * nu[i];
        gc[Layout::QUADRATIC + i] -= mu[i] * nu[i].abs() * nu[i];
    }
    for k in 0..3 {
        gc[6 + k] += dot6(&gp, &coupling_times(k, &nu)) - dot6(&mu, &coupling_times(k, &nd));
    }
    let gb = restoring_basis(sf, cf, st, ct);
    for k in 0..4 {
        gc[Layout::RESTORING + k] -= dot6(&gb[k], &mu);
    }
    for i in 0..6 {
        gt[i] += mu[i];
    }
    out
}

/// The input map's force of one sample's inputs `u` and, with `jac`, its
/// Jacobian in the map's coefficients: `(coefficient index, ∂τ/∂c)` for
/// every gain, quadratic term, dead band and bias.
pub fn force(co: &Coefs, u: &[f64], jac: Option<&mut Vec<(usize, [f64; 6])>>) -> [f64; 6] {
    let l = Layout::of(co.n_in);
    let mut tau = co.bias;
    let mut rows = jac;
    if let Some(r) = rows.as_deref_mut() {
        r.clear();
    }
    for j in 0..co.n_in {
        let c = u[j];
        let d = co.dead_band[j];
        let (z, dz_dd) = if d > 0.0 {
            let rho = (c * c + d * d).sqrt();
            (c - d * c / rho, -(c * c * c) / (rho * rho * rho))
        } else {
            (c, if c == 0.0 { 0.0 } else { -c.signum() })
        };
        let q = co.quad[j];
        let s = z + q * z * z.abs();
        let ds_dz = 1.0 + 2.0 * q * z.abs();
        for i in 0..6 {
            tau[i] += co.gain[j][i] * s;
        }
        if let Some(r) = rows.as_deref_mut() {
            for i in 0..6 {
                let mut e = [0.0; 6];
                e[i] = s;
                r.push((Layout::GAIN + i * co.n_in + j, e));
            }
            let k = co.gain[j];
            r.push((l.quad() + j, k.map(|g| g * z * z.abs())));
            r.push((l.dead_band() + j, k.map(|g| g * ds_dz * dz_dd)));
        }
    }
    if let Some(r) = rows {
        for i in 0..6 {
            let mut e = [0.0; 6];
            e[i] = 1.0;
            r.push((l.bias() + i, e));
        }
    }
    tau
}

/// The dead band and quadratic term of one input: `(z, s, ∂z/∂δ, ∂s/∂z)`.
fn shape(co: &Coefs, j: usize, c: f64) -> (f64, f64, f64, f64) {
    let d = co.dead_band[j];
    let (z, dz_dd) = if d > 0.0 {
        let rho = (c * c + d * d).sqrt();
        (c - d * c / rho, -(c * c * c) / (rho * rho * rho))
    } else {
        (c, if c == 0.0 { 0.0 } else { -c.signum() })
    };
    let q = co.quad[j];
    (z, z + q * z * z.abs(), dz_dd, 1.0 + 2.0 * q * z.abs())
}

/// The vector–Jacobian product of the force over a sample,
/// `τ = (1 − α)·F(u_now) + α·F(u_prev)`, with `gt` (the adjoint of τ):
/// adds `gtᵀ·∂τ/∂c` of the input map's coefficients and of the alignment
/// into `g`.
pub fn force_vjp(co: &Coefs, u_now: &[f64], u_prev: &[f64], gt: &[f64; 6], g: &mut [f64]) {
    let l = Layout::of(co.n_in);
    let n = co.n_in;
    let a = co.align;
    let mut f_now = co.bias;
    let mut f_prev = co.bias;
    for j in 0..n {
        let (zn, sn, dn, qn) = shape(co, j, u_now[j]);
        let (zp, sp, dp, qp) = shape(co, j, u_prev[j]);
        let kg = dot6(&co.gain[j], gt);
        let s_eff = (1.0 - a) * sn + a * sp;
        for i in 0..6 {
            g[Layout::GAIN + i * n + j] += gt[i] * s_eff;
            f_now[i] += co.gain[j][i] * sn;
            f_prev[i] += co.gain[j][i] * sp;
        }
        g[l.quad() + j] += kg * ((1.0 - a) * zn * zn.abs() + a * zp * zp.abs());
        g[l.dead_band() + j] += kg * ((1.0 - a) * qn * dn + a * qp * dp);
    }
    for i in 0..6 {
        g[l.bias() + i] += gt[i];
    }
    g[l.align()] += (0..6).map(|i| (f_prev[i] - f_now[i]) * gt[i]).sum::<f64>();
}

/// The damping's stiffness rule of dynnet's step: the RK4 steps of a
/// sample from `x` (at least `substeps`).
pub fn steps_for(co: &Coefs, substeps: usize, dt: f64, x: &[f64; 8]) -> usize {
    let mut k = 0.0f64;
    for i in 0..6 {
        let s = (co.linear[i] + 2.0 * co.quadratic[i] * x[i].abs()) * co.m_inv[i][i];
        if s > k {
            k = s;
        }
    }
    let need = dt * k * 0.5;
    if !(need > substeps as f64) {
        substeps
    } else if need >= dynnet::physics::ADAPTIVE_MAX as f64 {
        dynnet::physics::ADAPTIVE_MAX
    } else {
        need.ceil() as usize
    }
}
