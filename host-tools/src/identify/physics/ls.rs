//! The least-squares start: Fossen's equations are linear in their
//! coefficients, so one weighted least-squares solve of the equation
//! error over every sample gives them, in seconds, from the measured
//! states and their differences.
//!
//! Over each sample interval `k → k+1` (the force held), the trapezoid
//! `M·(ν_{k+1} − ν_k)/Δt + ½·[n(x_k) + n(x_{k+1})] = τ_eff,k` with
//! `n(x) = C(M)(ν)ν + D(ν)ν + g(φ, θ)`, one row per degree of freedom,
//! all six rows sharing the masses (the Coriolis terms couple them). Each
//! degree of freedom's rows are weighed by the inverse of its residual
//! variance (two reweighting passes). With forces as inputs the alignment
//! is one more linear unknown; with unitless commands the gains, couplings
//! and biases are, with `M₁₁` fixed (the scale), the alignment chosen from
//! a grid, and the quadratic terms and dead bands start at zero for the
//! simulation-error refinement.

use super::linalg::Normal;
use super::params::{dof_of, Spec};
use super::sim::Seq;
use dynnet::physics::{mass_matrix, spd_inverse, Layout};

/// The least-squares start's coefficients and what it found.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Start {
    /// The flat coefficient vector.
    pub coefficients: Vec<f64>,
    /// Per degree of freedom, the RMS of the equation error (N, N·m).
    pub rms: [f64; 6],
    /// Coefficients the start had to move into their bounds (negative
    /// damping, a mass not above zero), by flat index.
    pub clipped: Vec<usize>,
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// `[p₁ × ω; p₁ × v + p₂ × ω]` (minus the Coriolis force of momentum `p`).
fn coriolis(p: &[f64; 6], nu: &[f64]) -> [f64; 6] {
    let (p1, p2) = ([p[0], p[1], p[2]], [p[3], p[4], p[5]]);
    let (v, w) = ([nu[0], nu[1], nu[2]], [nu[3], nu[4], nu[5]]);
    let a = cross(p1, w);
    let b = cross(p1, v);
    let c = cross(p2, w);
    [a[0], a[1], a[2], b[0] + c[0], b[1] + c[1], b[2] + c[2]]
}

/// `∂M/∂c · v` for the physics coefficient `c` that is a mass.
fn mass_times(c: usize, v: &[f64]) -> [f64; 6] {
    let mut diag = [0.0; 6];
    let mut cpl = [0.0; 3];
    if c < 6 {
        diag[c] = 1.0;
    } else {
        cpl[c - 6] = 1.0;
    }
    let m = mass_matrix(&diag, &cpl);
    core::array::from_fn(|i| (0..6).map(|j| m[i][j] * v[j]).sum())
}

/// The restoring force per unit of each of its coefficients.
fn restoring_basis(x: &[f64; 8]) -> [[f64; 6]; 4] {
    let (sf, cf) = x[6].sin_cos();
    let (st, ct) = x[7].sin_cos();
    [
        [st, -ct * sf, -ct * cf, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, ct * cf, -ct * sf],
        [0.0, 0.0, 0.0, -ct * cf, 0.0, -st],
        [0.0, 0.0, 0.0, ct * sf, st, 0.0],
    ]
}

/// The six rows of one interval: `(row, rhs)` per degree of freedom, over
/// the flat coefficient vector (the map's columns from the inputs `s_now`,
/// `s_prev` as given: forces, or the commands themselves).
fn rows(
    spec: &Spec,
    dt: f64,
    xa: &[f64; 8],
    xb: &[f64; 8],
    s_now: &[f64],
    s_prev: &[f64],
    align: f64,
) -> [(Vec<f64>, f64); 6] {
    let l = spec.layout();
    let acc: Vec<f64> = (0..6).map(|i| (xb[i] - xa[i]) / dt).collect();
    let mut out: [(Vec<f64>, f64); 6] = core::array::from_fn(|_| (vec![0.0; l.count()], 0.0));
    for c in 0..9 {
        let ma = mass_times(c, &acc);
        let ca = coriolis(&mass_times(c, &xa[..6]), &xa[..6]);
        let cb = coriolis(&mass_times(c, &xb[..6]), &xb[..6]);
        for r in 0..6 {
            out[r].0[c] = ma[r] - 0.5 * (ca[r] + cb[r]);
        }
    }
    for i in 0..6 {
        out[i].0[Layout::LINEAR + i] = 0.5 * (xa[i] + xb[i]);
        out[i].0[Layout::QUADRATIC + i] = 0.5 * (xa[i].abs() * xa[i] + xb[i].abs() * xb[i]);
    }
    let (ga, gb) = (restoring_basis(xa), restoring_basis(xb));
    for k in 0..4 {
        for r in 0..6 {
            out[r].0[Layout::RESTORING + k] = 0.5 * (ga[k][r] + gb[k][r]);
        }
    }
    let n = spec.n_in();
    for (j, name) in spec.inputs.iter().enumerate() {
        if spec.forces {
            if let Some(d) = dof_of(name) {
                out[d].1 += s_now[j];
                out[d].0[l.align()] -= s_prev[j] - s_now[j];
            }
        } else {
            let s = (1.0 - align) * s_now[j] + align * s_prev[j];
            for r in 0..6 {
                out[r].0[Layout::GAIN + r * n + j] = -s;
            }
        }
    }
    if !spec.forces {
        for r in 0..6 {
            out[r].0[l.bias() + r] = -1.0;
        }
    }
    out
}

/// One weighted solve for the alignment `align`, with per-DOF weights
/// `w`: the coefficients (fixed ones at `fixed`) and each DOF's residual
/// mean square.
fn solve(
    spec: &Spec,
    seqs: &[Seq],
    dt: f64,
    align: f64,
    w: &[f64; 6],
    fixed: &[Option<f64>],
    floor: &[Option<f64>],
) -> Option<(Vec<f64>, [f64; 6])> {
    let count = spec.layout().count();
    let unknown: Vec<usize> = (0..count).filter(|i| fixed[*i].is_none()).collect();
    let mut ne = Normal::new(unknown.len());
    let mut all_rows = vec![];
    for s in seqs {
        for k in 0..s.x.len().saturating_sub(1) {
            let prev = &s.u[k.saturating_sub(1)];
            for (r, (row, mut y)) in rows(spec, dt, &s.x[k], &s.x[k + 1], &s.u[k], prev, align)
                .into_iter()
                .enumerate()
            {
                for (c, v) in fixed.iter().enumerate() {
                    if let Some(v) = v {
                        y -= row[c] * v;
                    }
                }
                let a: Vec<f64> = unknown.iter().map(|&c| row[c]).collect();
                ne.add(&a, y, w[r]);
                all_rows.push((r, a, y));
            }
        }
    }
    // Bounds: masses above zero, damping non-negative, each input's gain on
    // its own degree of freedom non-negative (a command moves the vehicle
    // its own way). Without them the equations of degrees of freedom that
    // a stabiliser holds (commands that are a linear function of the
    // state) come out sign-flipped: negative mass and gain.
    let l = spec.layout();
    let lower: Vec<Option<f64>> = unknown
        .iter()
        .map(|&c| match c {
            0..6 => Some(0.0),
            _ if (Layout::LINEAR..Layout::RESTORING).contains(&c) => Some(0.0),
            _ if c >= Layout::GAIN && c < l.quad() => {
                let (i, j) = (
                    (c - Layout::GAIN) / spec.n_in(),
                    (c - Layout::GAIN) % spec.n_in(),
                );
                (dof_of(&spec.inputs[j]) == Some(i)).then_some(0.0)
            }
            _ => None,
        })
        .zip(unknown.iter())
        .map(|(l, &c)| match (l, floor.get(c).copied().flatten()) {
            (Some(a), Some(b)) => Some(f64::max(a, b)),
            (a, b) => a.or(b),
        })
        .collect();
    let x = ne.solve_bounded(1e-9, &lower)?;
    let mut rss = [0.0f64; 6];
    let mut cnt = [0.0f64; 6];
    for (r, a, y) in &all_rows {
        let e: f64 = a.iter().zip(&x).map(|(a, x)| a * x).sum::<f64>() - y;
        rss[*r] += e * e;
        cnt[*r] += 1.0;
    }
    let mut c = vec![0.0; count];
    for (i, v) in fixed.iter().enumerate() {
        if let Some(v) = v {
            c[i] = *v;
        }
    }
    for (k, &i) in unknown.iter().enumerate() {
        c[i] = x[k];
    }
    Some((c, core::array::from_fn(|r| rss[r] / cnt[r].max(1.0))))
}

/// The least-squares start of `spec` on the sequences (sample time `dt`),
/// with the further lower bounds `floor` (by flat index; empty: none) and,
/// with `masses`, the diagonal masses fixed there (unitless commands
/// without known gains: each equation's scale).
pub fn start(
    spec: &Spec,
    seqs: &[Seq],
    dt: f64,
    floor: &[Option<f64>],
    masses: Option<[f64; 6]>,
) -> crate::error::Result<Start> {
    let l = spec.layout();
    let count = l.count();
    let mut fixed: Vec<Option<f64>> = vec![None; count];
    if spec.forces {
        for i in Layout::GAIN..l.align() {
            fixed[i] = Some(0.0);
        }
        for (j, name) in spec.inputs.iter().enumerate() {
            if let Some(d) = dof_of(name) {
                fixed[Layout::GAIN + d * spec.n_in() + j] = Some(1.0);
            }
        }
    } else {
        if let Some(g) = &spec.own_gain {
            for (j, name) in spec.inputs.iter().enumerate() {
                if let Some(d) = dof_of(name) {
                    fixed[Layout::GAIN + d * spec.n_in() + j] = Some(g[j]);
                }
            }
        }
        if let Some(m) = masses {
            for i in 0..6 {
                fixed[i] = Some(m[i]);
            }
        }
        for i in l.quad()..l.bias() {
            fixed[i] = Some(0.0);
        }
        fixed[l.align()] = Some(0.0);
    }
    let aligns: &[f64] = if spec.forces {
        &[0.0]
    } else {
        &[0.0, 0.25, 0.5, 0.75, 1.0]
    };
    // Pass 0 weighs every DOF equally; then by the inverse residual
    // variance, twice. The grid's alignments compare at the weights of
    // the first.
    let mut w = [1.0; 6];
    let mut best: Option<(f64, Vec<f64>, [f64; 6])> = None;
    for (n, &a) in aligns.iter().enumerate() {
        let mut fx = fixed.clone();
        if !spec.forces {
            fx[l.align()] = Some(a);
        }
        let mut got = None;
        for pass in 0..3 {
            if n > 0 && pass > 0 {
                break;
            }
            let (c, ms) = solve(spec, seqs, dt, a, &w, &fx, floor).ok_or_else(|| {
                crate::error::err!(
                    "the least-squares start is singular: the data does not move the vehicle"
                )
            })?;
            if n == 0 && pass < 2 {
                w = core::array::from_fn(|r| 1.0 / ms[r].max(1e-300));
            }
            got = Some((c, ms));
        }
        let (c, ms) = got.unwrap_or_else(|| unreachable!());
        let score: f64 = (0..6).map(|r| ms[r] * w[r]).sum();
        if best.as_ref().is_none_or(|b| score < b.0) {
            best = Some((score, c, ms));
        }
    }
    let (_, mut c, mut ms) = best.unwrap_or_else(|| unreachable!());
    // A degree of freedom whose equation the data do not scale (no input
    // of its own and weak couplings) comes out with its mass at zero: its
    // mass is set to the mean of its group's (linear or rotational), and
    // the rest solved again around it.
    let mut fixed2 = fixed.clone();
    if !spec.forces {
        fixed2[l.align()] = Some(c[l.align()]);
    }
    let mut refit = false;
    for group in [0..3usize, 3..6] {
        let pos: Vec<f64> = c[group.clone()]
            .iter()
            .copied()
            .filter(|m| *m > 0.0)
            .collect();
        let mean = if pos.is_empty() {
            1.0
        } else {
            pos.iter().sum::<f64>() / pos.len() as f64
        };
        for i in group {
            if !(c[i] > 1e-6 * mean) {
                fixed2[i] = Some(mean);
                refit = true;
            }
        }
    }
    if refit {
        if let Some((c2, ms2)) = solve(spec, seqs, dt, c[l.align()], &w, &fixed2, floor) {
            c = c2;
            ms = ms2;
        }
    }
    let clipped = project(spec, &mut c);
    Ok(Start {
        coefficients: c,
        rms: ms.map(f64::sqrt),
        clipped,
    })
}

/// The further bounds of the self-righting start: the vertical restoring
/// moment `z_g·W − z_b·B` non-negative (the centre of gravity below the
/// centre of buoyancy) and every quadratic damping at least 1 % of its
/// degree of freedom's mass in `a` (per metre or radian). Where a
/// stabiliser flies a degree of freedom, its commands are a function of
/// the state, and the equation error fits the controller's law as well as
/// the vehicle's — negative restoring and no damping, a start whose free
/// run runs away. Stable vehicles, and most ROVs, are self-righting.
pub fn self_righting(spec: &Spec, a: &Start) -> Vec<Option<f64>> {
    let mut f = vec![None; spec.layout().count()];
    f[Layout::RESTORING + 3] = Some(0.0);
    for i in 0..6 {
        f[Layout::QUADRATIC + i] = Some(0.01 * a.coefficients[i]);
    }
    f
}

/// Moves the coefficients into the model's bounds: masses above zero (a
/// mass not above zero takes the mean of its group's positive ones),
/// damping and dead bands non-negative, the alignment in [0, 1], and the
/// couplings shrunk until the mass matrix is positive definite. Returns
/// the indices it changed.
pub fn project(spec: &Spec, c: &mut [f64]) -> Vec<usize> {
    let l = spec.layout();
    let mut changed = vec![];
    for group in [0..3, 3..6] {
        let pos: Vec<f64> = c[group.clone()]
            .iter()
            .copied()
            .filter(|m| *m > 0.0)
            .collect();
        let mean = if pos.is_empty() {
            1.0
        } else {
            pos.iter().sum::<f64>() / pos.len() as f64
        };
        for i in group {
            if !(c[i] > 1e-6 * mean) {
                c[i] = mean;
                changed.push(i);
            }
        }
    }
    for i in (Layout::LINEAR..Layout::RESTORING).chain(l.dead_band()..l.bias()) {
        if c[i] < 0.0 {
            c[i] = 0.0;
            changed.push(i);
        }
    }
    if !(0.0..=1.0).contains(&c[l.align()]) {
        c[l.align()] = c[l.align()].clamp(0.0, 1.0);
        changed.push(l.align());
    }
    for _ in 0..60 {
        let diag: [f64; 6] = core::array::from_fn(|i| c[i]);
        let cpl = [c[6], c[7], c[8]];
        if spd_inverse(&mass_matrix(&diag, &cpl)).is_some() {
            break;
        }
        for i in 6..9 {
            c[i] *= 0.5;
            if !changed.contains(&i) {
                changed.push(i);
            }
        }
    }
    changed
}
