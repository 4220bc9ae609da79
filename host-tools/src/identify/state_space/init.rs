//! The linear start of a state-space model: the one-step least-squares
//! model of the measured states, in normalised coordinates, and a slow
//! decay for the latent states.

use super::StateProblem;
use nalgebra::{DMatrix, DVector};

/// A linear model in the parametrisation's state order: the contracting
/// rows `x_c⁺ = A·x_c + B_u·u + b` and the integrating rows
/// `x_p⁺ = x_p + C_p·x_c + D_p·u + e_p`.
pub(super) struct Linear {
    pub a: DMatrix<f64>,
    pub bu: DMatrix<f64>,
    pub b: DVector<f64>,
    pub cp: DMatrix<f64>,
    pub dp: DMatrix<f64>,
    pub ep: DVector<f64>,
}

/// Ridge of the least squares, relative to the regressors' mean square
/// (normalised regressors: about 1): keeps a channel that never moves
/// from making the system singular.
const RIDGE: f64 = 1e-6;

/// Each measured state regressed on the measured contracting states, the
/// inputs and a constant, one step ahead (integrating states: their
/// increment), by the normal equations.
pub(super) fn linear(pr: &StateProblem) -> Linear {
    let dynnet::StateSpaceShape { nx, nu, .. } = pr.shape;
    let d = &pr.dims;
    let (n, m) = (d.n, d.m);
    let inv = pr.inverse_perm();
    let f = &pr.fixed;
    let (xm, xs) = (&f[..nx], &f[nx..2 * nx]);
    let (um, us) = (&f[2 * nx..2 * nx + nu], &f[2 * nx + nu..2 * nx + 2 * nu]);
    // Regressors: measured contracting states (runtime indices), inputs, 1.
    let meas_c: Vec<usize> = (0..pr.n_meas).filter(|&i| inv[i] < n).collect();
    let nr = meas_c.len() + m + 1;
    let mut ata = DMatrix::<f64>::zeros(nr, nr);
    let mut atb = DMatrix::<f64>::zeros(nr, pr.n_meas);
    let mut rows = 0.0f64;
    let mut phi = vec![0.0; nr];
    let mut tgt = vec![0.0; pr.n_meas];
    for s in &pr.seqs {
        for k in 0..s.x.len().saturating_sub(1) {
            let (x, x1, u) = (&s.x[k], &s.x[k + 1], &s.u[k]);
            for (r, &i) in meas_c.iter().enumerate() {
                phi[r] = (x[i] - xm[i]) / xs[i];
            }
            for l in 0..m {
                phi[meas_c.len() + l] = (u[l] - um[l]) / us[l];
            }
            phi[nr - 1] = 1.0;
            for i in 0..pr.n_meas {
                let next = (x1[i] - xm[i]) / xs[i];
                tgt[i] = if inv[i] < n {
                    next
                } else {
                    next - (x[i] - xm[i]) / xs[i]
                };
            }
            for a in 0..nr {
                for b in 0..nr {
                    ata[(a, b)] += phi[a] * phi[b];
                }
                for i in 0..pr.n_meas {
                    atb[(a, i)] += phi[a] * tgt[i];
                }
            }
            rows += 1.0;
        }
    }
    for a in 0..nr {
        ata[(a, a)] += RIDGE * rows.max(1.0);
    }
    let coef = ata
        .cholesky()
        .map(|c| c.solve(&atb))
        .unwrap_or_else(|| DMatrix::zeros(nr, pr.n_meas));
    let p = d.p;
    let mut lin = Linear {
        a: DMatrix::zeros(n, n),
        bu: DMatrix::zeros(n, m),
        b: DVector::zeros(n),
        cp: DMatrix::zeros(p, n),
        dp: DMatrix::zeros(p, m),
        ep: DVector::zeros(p),
    };
    for i in 0..pr.n_meas {
        let k = inv[i];
        let c = coef.column(i);
        if k < n {
            for (r, &j) in meas_c.iter().enumerate() {
                lin.a[(k, inv[j])] = c[r];
            }
            for l in 0..m {
                lin.bu[(k, l)] = c[meas_c.len() + l];
            }
            lin.b[k] = c[nr - 1];
        } else {
            let kp = k - n;
            for (r, &j) in meas_c.iter().enumerate() {
                lin.cp[(kp, inv[j])] = c[r];
            }
            for l in 0..m {
                lin.dp[(kp, l)] = c[meas_c.len() + l];
            }
            lin.ep[kp] = c[nr - 1];
        }
    }
    // Latent states: decays of 0.5, 0.75, 0.875, … per step.
    let mut decay = 0.5;
    for i in pr.n_meas..nx {
        lin.a[(inv[i], inv[i])] = 1.0 - decay;
        decay *= 0.5;
    }
    lin
}
