//! How the paper's network starts a run: from rest, or from the steady
//! state whose output best reproduces the measured one (least squares).

use dynnet::HostNetwork;

/// How the paper's network starts a free run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// The steady state whose output best reproduces the first measured
    /// output (least squares): for logs that start in motion, or at rest
    /// with a non-zero first command.
    Measured,
    /// The steady state of the first input.
    Rest,
}

/// Starts `net` from the measured output `y0`: at the steady state of the
/// constant input `u*` whose steady output is closest to `y0` in the
/// network's normalised output units (Levenberg–Marquardt over `u*`, from
/// the first input `u_first` and from the mean input; `u*` kept within ±4
/// standard deviations of the training inputs). Returns the residual
/// (root-mean-square, normalised).
pub fn reset_to_measured(net: &mut HostNetwork<f64>, u_first: &[f64], y0: &[f64]) -> f64 {
    let (n_in, n_out) = (net.n_inputs(), net.n_outputs());
    let mut flat = vec![0.0; net.param_count()];
    net.to_flat(&mut flat);
    let (in_mean, in_std) = (flat[..n_in].to_vec(), flat[n_in..2 * n_in].to_vec());
    let out_std = flat[2 * n_in + n_out..2 * n_in + 2 * n_out].to_vec();
    let mut y = vec![0.0; n_out];
    let mut u = vec![0.0; n_in];
    // Residual of the normalised input z.
    let mut resid = |net: &mut HostNetwork<f64>, z: &[f64], r: &mut [f64]| -> f64 {
        for i in 0..n_in {
            u[i] = in_mean[i] + in_std[i] * z[i].clamp(-4.0, 4.0);
        }
        if net.reset_to_rest(&u, &mut y).is_err() {
            return f64::INFINITY;
        }
        let mut s = 0.0;
        for o in 0..n_out {
            r[o] = (y[o] - y0[o]) / out_std[o];
            s += r[o] * r[o];
        }
        if s.is_finite() {
            s
        } else {
            f64::INFINITY
        }
    };
    let z_first: Vec<f64> = (0..n_in)
        .map(|i| ((u_first[i] - in_mean[i]) / in_std[i]).clamp(-4.0, 4.0))
        .collect();
    let mut best = (f64::INFINITY, z_first.clone());
    let mut r = vec![0.0; n_out];
    let mut rp = vec![0.0; n_out];
    for start in [z_first, vec![0.0; n_in]] {
        let mut z = start;
        let mut f = resid(net, &z, &mut r);
        let mut lambda = 1e-3;
        for _ in 0..40 {
            if !f.is_finite() || f < 1e-14 {
                break;
            }
            // Forward-difference Jacobian (n_out × n_in).
            let mut jac = vec![vec![0.0; n_in]; n_out];
            for i in 0..n_in {
                let mut zp = z.clone();
                let h = 1e-6 * (1.0 + z[i].abs());
                zp[i] += h;
                resid(net, &zp, &mut rp);
                for o in 0..n_out {
                    jac[o][i] = (rp[o] - r[o]) / h;
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut a = vec![vec![0.0; n_in]; n_in];
                let mut g = vec![0.0; n_in];
                for i in 0..n_in {
                    for o in 0..n_out {
                        g[i] -= jac[o][i] * r[o];
                        for j in 0..n_in {
                            a[i][j] += jac[o][i] * jac[o][j];
                        }
                    }
                    a[i][i] += lambda * (1.0 + a[i][i]);
                }
                let step = solve_small(a, g);
                let zn: Vec<f64> = z
                    .iter()
                    .zip(&step)
                    .map(|(a, b)| (a + b).clamp(-4.0, 4.0))
                    .collect();
                let fn_ = resid(net, &zn, &mut rp);
                if fn_ < f {
                    z = zn;
                    f = fn_;
                    r.copy_from_slice(&rp);
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = true;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        if f < best.0 {
            best = (f, z);
        }
    }
    resid(net, &best.1, &mut r);
    (best.0 / n_out as f64).sqrt()
}

/// Solves a small dense system by Gaussian elimination with partial
/// pivoting (zero for a singular direction).
pub(crate) fn solve_small(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap_or(c);
        a.swap(c, p);
        b.swap(c, p);
        let d = a[c][c];
        if d.abs() < 1e-300 {
            continue;
        }
        for i in c + 1..n {
            let f = a[i][c] / d;
            for j in c..n {
                a[i][j] -= f * a[c][j];
            }
            b[i] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i][j] * x[j]).sum();
        x[i] = if a[i][i].abs() > 1e-300 {
            (b[i] - s) / a[i][i]
        } else {
            0.0
        };
    }
    x
}
