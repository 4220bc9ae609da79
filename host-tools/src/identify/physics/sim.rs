//! Free runs of the physics model over windows that start from the
//! measured state: the simulation error, its exact gradient by the adjoint
//! of the RK4 steps (reverse mode, one backward sweep per window), and the
//! forward sensitivities `∂x̂/∂c` that give the Gauss–Newton information
//! for the intervals.

use super::deriv::{derivative, force, linearise, steps_for, Coefs};
use dynnet::physics::Layout;

/// One sequence: inputs and the measured states `u v w p q r φ θ`.
#[derive(Clone, Debug)]
pub struct Seq {
    /// Inputs per sample.
    pub u: Vec<Vec<f64>>,
    /// Measured states per sample.
    pub x: Vec<[f64; 8]>,
}

/// What the runs need besides the coefficients.
#[derive(Clone, Debug)]
pub struct Setup {
    /// Sample time, s.
    pub dt: f64,
    /// RK4 steps per sample (at least).
    pub substeps: usize,
    /// Per state, the scale its error is divided by.
    pub sigma: [f64; 8],
}

/// `a` wrapped into (−π, π].
fn wrap(a: f64) -> f64 {
    crate::data::sequences::wrap_angle(a)
}

/// The normalised error of a predicted state against the measured one
/// (angles the short way round), or with `bound` the hinge: how far each
/// velocity is beyond `±bound` (the attitude unbounded).
fn error(s: &Setup, xh: &[f64; 8], x: &[f64; 8], bound: Option<&[f64; 6]>) -> [f64; 8] {
    core::array::from_fn(|i| {
        let d = match bound {
            Some(b) if i < 6 => xh[i] - xh[i].clamp(-b[i], b[i]),
            Some(_) => 0.0,
            None if i == 6 => wrap(xh[i] - x[i]),
            None => xh[i] - x[i],
        };
        d / s.sigma[i]
    })
}

/// One sample's RK4 steps (for the backward sweep): the step size, the
/// force, and where its steps' stage points start in the window's list.
struct Sample {
    h: f64,
    tau: [f64; 6],
    first: usize,
    steps: usize,
}

/// One sample from `x` under `tau`: the next state; with `points`, each
/// RK4 step's four stage points appended.
fn rk4(
    co: &Coefs,
    s: &Setup,
    x: &[f64; 8],
    tau: &[f64; 6],
    mut points: Option<&mut Vec<[[f64; 8]; 4]>>,
) -> ([f64; 8], Sample) {
    let n = steps_for(co, s.substeps, s.dt, x);
    let h = s.dt / n as f64;
    let mut y = *x;
    let first = points.as_ref().map_or(0, |p| p.len());
    for _ in 0..n {
        let k1 = derivative(co, &y, tau);
        let x2: [f64; 8] = core::array::from_fn(|i| y[i] + 0.5 * h * k1[i]);
        let k2 = derivative(co, &x2, tau);
        let x3: [f64; 8] = core::array::from_fn(|i| y[i] + 0.5 * h * k2[i]);
        let k3 = derivative(co, &x3, tau);
        let x4: [f64; 8] = core::array::from_fn(|i| y[i] + h * k3[i]);
        let k4 = derivative(co, &x4, tau);
        if let Some(p) = points.as_deref_mut() {
            p.push([y, x2, x3, x4]);
        }
        for i in 0..8 {
            y[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
        }
        y[6] = wrap(y[6]);
    }
    (
        y,
        Sample {
            h,
            tau: *tau,
            first,
            steps: n,
        },
    )
}

/// The force of the sample before `k` (the first sample's own at the
/// start of a sequence).
fn prev_input(seq: &Seq, k: usize) -> &[f64] {
    &seq.u[k.saturating_sub(1)]
}

/// The sum of squared normalised errors of a free run over samples
/// `a..b` of `seq` from the measured `x[a]` (with `bound`, of the hinge
/// beyond ±bound instead: a hold run of the repair), and, with `grad`,
/// its gradient in every coefficient added into `grad` (the flat layout).
/// A run that does not stay finite is +∞.
pub fn window(
    co: &Coefs,
    s: &Setup,
    seq: &Seq,
    a: usize,
    b: usize,
    bound: Option<&[f64; 6]>,
    grad: Option<&mut [f64]>,
) -> f64 {
    let keep = grad.is_some();
    let mut x = seq.x[a];
    let mut f_prev = force(co, prev_input(seq, a), None);
    let mut sse = 0.0;
    let mut samples = Vec::with_capacity(if keep { b - a } else { 0 });
    let mut errors = Vec::with_capacity(if keep { b - a } else { 0 });
    let mut points = Vec::with_capacity(if keep { b - a } else { 0 });
    for k in a..b - 1 {
        let f_now = force(co, &seq.u[k], None);
        let tau: [f64; 6] =
            core::array::from_fn(|i| (1.0 - co.align) * f_now[i] + co.align * f_prev[i]);
        let (y, sample) = rk4(co, s, &x, &tau, keep.then_some(&mut points));
        if y.iter()
            .any(|v| !v.is_finite() || v.abs() > dynnet::physics::STATE_LIMIT)
        {
            return f64::INFINITY;
        }
        let e = error(s, &y, seq.x.get(k + 1).unwrap_or(&y), bound);
        sse += e.iter().map(|v| v * v).sum::<f64>();
        if keep {
            samples.push(sample);
            errors.push(e);
        }
        x = y;
        f_prev = f_now;
    }
    if let Some(g) = grad {
        backward(co, s, seq, a, &samples, &points, &errors, g);
    }
    sse
}

/// The adjoint sweep of [`window`]: `∂sse/∂c` added into `g`.
fn backward(
    co: &Coefs,
    s: &Setup,
    seq: &Seq,
    a: usize,
    samples: &[Sample],
    points: &[[[f64; 8]; 4]],
    errors: &[[f64; 8]],
    g: &mut [f64],
) {
    let mut lam = [0.0f64; 8];
    for (idx, (smp, e)) in samples.iter().zip(errors).enumerate().rev() {
        let k = a + idx;
        // The hinge's derivative is the error's (zero inside the bound).
        for i in 0..8 {
            lam[i] += 2.0 * e[i] / s.sigma[i];
        }
        let h = smp.h;
        let mut gt = [0.0f64; 6];
        // Each RK4 step backwards: y' = y + h/6·(k₁ + 2k₂ + 2k₃ + k₄),
        // the stage k_s evaluated at z_s (z₄ = y + h·k₃, z₃ = y + h/2·k₂,
        // z₂ = y + h/2·k₁, z₁ = y).
        for pts in points[smp.first..smp.first + smp.steps].iter().rev() {
            let mut out = lam;
            let mut carry = [0.0f64; 8];
            for (st, w, back) in [
                (3, h / 6.0, h),
                (2, h / 3.0, 0.5 * h),
                (1, h / 3.0, 0.5 * h),
                (0, h / 6.0, 0.0),
            ] {
                let gk: [f64; 8] = core::array::from_fn(|i| w * lam[i] + carry[i]);
                let vx = stage_vjp(co, &pts[st], &smp.tau, &gk, g, &mut gt);
                for j in 0..8 {
                    out[j] += vx[j];
                    carry[j] = back * vx[j];
                }
            }
            lam = out;
        }
        // τ = (1 − α)·F(u_k) + α·F(u_{k−1}).
        super::deriv::force_vjp(co, &seq.u[k], prev_input(seq, k), &gt, g);
    }
}

/// The vector–Jacobian product of one stage `k = f(z, τ)` with the
/// adjoint `gk` of `k` ([`super::deriv::vjp`]).
fn stage_vjp(
    co: &Coefs,
    z: &[f64; 8],
    tau: &[f64; 6],
    gk: &[f64; 8],
    gc: &mut [f64],
    gt: &mut [f64; 6],
) -> [f64; 8] {
    super::deriv::vjp(co, z, tau, gk, gc, gt)
}

/// What [`sensitivities`] accumulates over the free coefficients `cols`.
#[derive(Clone, Debug, Default)]
pub struct Info {
    /// `Σ JᵀJ` (the Gauss–Newton information of the sum of squared
    /// normalised errors, halved), P × P.
    pub h: Vec<Vec<f64>>,
    /// Per block of samples, `Σ Jᵀe` (the block's half gradient).
    pub blocks: Vec<Vec<f64>>,
    /// Sum of squared normalised errors.
    pub sse: f64,
    /// Errors summed (samples × states).
    pub n: usize,
    /// Per state, the lag-1 sums `Σ e_k·e_{k−1}` and `Σ e_k²`.
    pub lag: [[f64; 2]; 8],
}

impl Info {
    /// Adds another run's information (of the same coefficients).
    pub fn add(&mut self, other: Info) {
        if self.h.is_empty() {
            *self = other;
            return;
        }
        for (a, b) in self.h.iter_mut().zip(&other.h) {
            for (x, y) in a.iter_mut().zip(b) {
                *x += y;
            }
        }
        self.blocks.extend(other.blocks);
        self.sse += other.sse;
        self.n += other.n;
        for (a, b) in self.lag.iter_mut().zip(&other.lag) {
            a[0] += b[0];
            a[1] += b[1];
        }
    }
}

/// Forward sensitivities of a free run over `a..b` in the coefficients
/// `cols` (flat indices): adds into `info` the information `Σ JᵀJ`, the
/// error, and a half-gradient `Σ Jᵀe` per block of `block` samples.
pub fn sensitivities(
    co: &Coefs,
    s: &Setup,
    seq: &Seq,
    a: usize,
    b: usize,
    cols: &[usize],
    block: usize,
    info: &mut Info,
) {
    let np = cols.len();
    let l = Layout::of(co.n_in);
    if info.h.is_empty() {
        info.h = vec![vec![0.0; np]; np];
    }
    let mut x = seq.x[a];
    let mut sx = vec![[0.0f64; 8]; np];
    let mut jn = Vec::new();
    let mut jp = Vec::new();
    let mut f_prev = force(co, prev_input(seq, a), None);
    let mut blk = vec![0.0; np];
    let mut in_block = 0;
    let mut last_e = [0.0f64; 8];
    for k in a..b - 1 {
        let f_now = force(co, &seq.u[k], Some(&mut jn));
        force(co, prev_input(seq, k), Some(&mut jp));
        let tau: [f64; 6] =
            core::array::from_fn(|i| (1.0 - co.align) * f_now[i] + co.align * f_prev[i]);
        // ∂τ/∂c per column.
        let mut dtau = vec![[0.0f64; 6]; np];
        for (p, &c) in cols.iter().enumerate() {
            if c == l.align() {
                dtau[p] = core::array::from_fn(|i| f_prev[i] - f_now[i]);
            } else if c >= Layout::GAIN {
                for (cc, d) in &jn {
                    if *cc == c {
                        for i in 0..6 {
                            dtau[p][i] += (1.0 - co.align) * d[i];
                        }
                    }
                }
                for (cc, d) in &jp {
                    if *cc == c {
                        for i in 0..6 {
                            dtau[p][i] += co.align * d[i];
                        }
                    }
                }
            }
        }
        let n = steps_for(co, s.substeps, s.dt, &x);
        let h = s.dt / n as f64;
        let mut y = x;
        for _ in 0..n {
            let stage = |z: &[f64; 8], sz: &[[f64; 8]]| -> ([f64; 8], Vec<[f64; 8]>) {
                let pt = linearise(co, z, &tau);
                let dk = (0..np)
                    .map(|p| {
                        let c = cols[p];
                        let mut rhs = dtau[p];
                        if c < Layout::GAIN {
                            for i in 0..6 {
                                rhs[i] += pt.r[c][i];
                            }
                        }
                        for i in 0..6 {
                            rhs[i] += (0..8).map(|j| pt.a[i][j] * sz[p][j]).sum::<f64>();
                        }
                        let mut d = [0.0; 8];
                        for i in 0..6 {
                            d[i] = (0..6).map(|j| co.m_inv[i][j] * rhs[j]).sum();
                        }
                        for r in 0..2 {
                            d[6 + r] = (0..8).map(|j| pt.ang[r][j] * sz[p][j]).sum();
                        }
                        d
                    })
                    .collect();
                (pt.f, dk)
            };
            let comb = |base: &[[f64; 8]], d: &[[f64; 8]], w: f64| -> Vec<[f64; 8]> {
                base.iter()
                    .zip(d)
                    .map(|(b, d)| core::array::from_fn(|i| b[i] + w * d[i]))
                    .collect()
            };
            let (k1, d1) = stage(&y, &sx);
            let x2: [f64; 8] = core::array::from_fn(|i| y[i] + 0.5 * h * k1[i]);
            let (k2, d2) = stage(&x2, &comb(&sx, &d1, 0.5 * h));
            let x3: [f64; 8] = core::array::from_fn(|i| y[i] + 0.5 * h * k2[i]);
            let (k3, d3) = stage(&x3, &comb(&sx, &d2, 0.5 * h));
            let x4: [f64; 8] = core::array::from_fn(|i| y[i] + h * k3[i]);
            let (k4, d4) = stage(&x4, &comb(&sx, &d3, h));
            for i in 0..8 {
                y[i] += h / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
            }
            y[6] = wrap(y[6]);
            for p in 0..np {
                for i in 0..8 {
                    sx[p][i] += h / 6.0 * (d1[p][i] + 2.0 * (d2[p][i] + d3[p][i]) + d4[p][i]);
                }
            }
        }
        x = y;
        f_prev = f_now;
        let e = error(s, &x, &seq.x[k + 1], None);
        for i in 0..8 {
            info.sse += e[i] * e[i];
            if k > a {
                info.lag[i][0] += e[i] * last_e[i];
            }
            info.lag[i][1] += e[i] * e[i];
            let inv = 1.0 / s.sigma[i];
            for p in 0..np {
                let jp_ = sx[p][i] * inv;
                if jp_ == 0.0 {
                    continue;
                }
                blk[p] += jp_ * e[i];
                for q in 0..np {
                    info.h[p][q] += jp_ * sx[q][i] * inv;
                }
            }
        }
        last_e = e;
        info.n += 8;
        in_block += 1;
        if in_block == block {
            info.blocks.push(std::mem::replace(&mut blk, vec![0.0; np]));
            in_block = 0;
        }
    }
    if in_block > 0 {
        info.blocks.push(blk);
    }
}
