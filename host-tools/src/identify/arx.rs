//! The "common method" baseline: a linear MIMO ARX model fitted by least
//! squares, `y(k) = Σ_{m=1..na} A_m y(k−m) + Σ_{m=nk..nk+nb−1} B_m u(k−m) + c`
//! (`nk = 0`: a direct term), orders chosen on validation data,
//! evaluated like the network: simulated freely from the first sample
//! (an output-error evaluation of the equation-error fit).

use crate::identify::network::{Norm, Sequence};

/// A fitted ARX model (normalised units).
#[derive(Clone, Debug)]
pub struct Arx {
    /// Past outputs per output the model reads: `y(k−1) … y(k−na)`.
    pub na: usize,
    /// Past inputs per input the model reads (see `nk`).
    pub nb: usize,
    /// Input delay: the inputs used are `u(k−nk) … u(k−nk−nb+1)`; `nk = 0`
    /// is a direct term.
    pub nk: usize,
    /// Per output, coefficients over [past outputs (na·n_out), inputs (nb·n_in), 1].
    pub theta: Vec<Vec<f64>>,
    norm: Norm,
}

/// The orders ARX order selection tries: `na, nb ∈ 1..=4`, `nk ∈ {0, 1}`.
pub fn order_grid() -> Vec<(usize, usize, usize)> {
    let mut g = vec![];
    for na in 1..=4 {
        for nb in 1..=4 {
            for nk in 0..=1 {
                g.push((na, nb, nk));
            }
        }
    }
    g
}

/// An error when `seqs` hold too few samples to fit the ARX baseline
/// (`what` names them): the richest order of [`order_grid`] must have
/// twice as many equations as parameters per output, or the least squares
/// would return its ridge, not a fit.
pub fn require_samples(seqs: &[Sequence], what: &str) -> crate::error::Result<()> {
    let Some(first) = seqs.first() else {
        return Ok(());
    };
    let (n_in, n_out) = (
        first.x.first().map_or(0, Vec::len),
        first.y.first().map_or(0, Vec::len),
    );
    let lag = 5; // na = nb = 4, nk = 1
    let params = 4 * n_out + 4 * n_in + 1;
    let equations: usize = seqs.iter().map(|s| s.x.len().saturating_sub(lag)).sum();
    if equations < 2 * params {
        let samples: usize = seqs.iter().map(|s| s.x.len()).sum();
        crate::error::bail!(
            "{what}: {samples} samples, too few to fit the ARX baseline ({params} parameters per output at its richest order: at least {} samples are needed, {lag} more per file)",
            2 * params + lag
        );
    }
    Ok(())
}

fn regressor(
    na: usize,
    nb: usize,
    nk: usize,
    yh: &[Vec<f64>],
    u: &[Vec<f64>],
    k: usize,
    r: &mut Vec<f64>,
) {
    r.clear();
    for m in 1..=na {
        r.extend_from_slice(&yh[k.saturating_sub(m)]);
    }
    for m in nk..nk + nb {
        r.extend_from_slice(&u[k.saturating_sub(m)]);
    }
    r.push(1.0);
}

/// Least squares by Givens rotations, one row at a time: `R` (upper
/// triangular, `dim × dim`) and `Qᵀ·b` (`dim × n_rhs`) are updated in
/// place, so memory does not grow with the data and the conditioning is
/// that of the regressors, not of their normal equations.
struct GivensLs {
    dim: usize,
    r: Vec<f64>,
    qtb: Vec<f64>,
    n_rhs: usize,
}

impl GivensLs {
    /// Starts from `√ridge·I` (a ridge of `ridge` on every coefficient).
    fn new(dim: usize, n_rhs: usize, ridge: f64) -> GivensLs {
        let mut r = vec![0.0; dim * dim];
        for i in 0..dim {
            r[i * dim + i] = ridge.sqrt();
        }
        GivensLs {
            dim,
            r,
            qtb: vec![0.0; dim * n_rhs],
            n_rhs,
        }
    }

    fn add_row(&mut self, row: &mut [f64], rhs: &mut [f64]) {
        let (d, m) = (self.dim, self.n_rhs);
        for i in 0..d {
            let x = row[i];
            if x == 0.0 {
                continue;
            }
            let rii = self.r[i * d + i];
            let h = rii.hypot(x);
            let (c, s) = (rii / h, x / h);
            for j in i..d {
                let a = self.r[i * d + j];
                let b = row[j];
                self.r[i * d + j] = c * a + s * b;
                row[j] = -s * a + c * b;
            }
            for o in 0..m {
                let a = self.qtb[i * m + o];
                let b = rhs[o];
                self.qtb[i * m + o] = c * a + s * b;
                rhs[o] = -s * a + c * b;
            }
        }
    }

    /// Back substitution: the coefficients for each right-hand side.
    fn solve(&self) -> Vec<Vec<f64>> {
        let (d, m) = (self.dim, self.n_rhs);
        (0..m)
            .map(|o| {
                let mut x = vec![0.0; d];
                for i in (0..d).rev() {
                    let s: f64 = (i + 1..d).map(|j| self.r[i * d + j] * x[j]).sum();
                    let rii = self.r[i * d + i];
                    x[i] = if rii.abs() > 1e-300 {
                        (self.qtb[i * m + o] - s) / rii
                    } else {
                        0.0
                    };
                }
                x
            })
            .collect()
    }
}

/// Which orders were tried and which chosen, for the report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct OrderSelection {
    /// The chosen `(na, nb, nk)`.
    pub chosen: (usize, usize, usize),
    /// How: `fixed (--arx-orders)`, or the data it was chosen on.
    pub how: String,
    /// Validation cost (½·mean squared normalised free-run error) per
    /// order tried.
    pub tried: Vec<((usize, usize, usize), f64)>,
}

impl OrderSelection {
    /// `ARX(na=2, nb=3, nk=0), chosen on validation data`.
    pub fn describe(&self) -> String {
        let (na, nb, nk) = self.chosen;
        if self.tried.is_empty() {
            format!("ARX(na={na}, nb={nb}, nk={nk}), {}", self.how)
        } else {
            format!(
                "ARX(na={na}, nb={nb}, nk={nk}), chosen among {} orders (na, nb 1–4, nk 0–1) on {}",
                self.tried.len(),
                self.how
            )
        }
    }
}

/// Free-run validation cost of an ARX model: ½·mean squared error in the
/// normalised units of `norm`.
fn free_run_cost(a: &Arx, seqs: &[Sequence], norm: &Norm) -> f64 {
    let mut sse = 0.0;
    let mut count = 0.0;
    for s in seqs {
        if s.x.len() < 2 {
            continue;
        }
        let p = a.simulate(&s.x, &s.y[0]);
        for (yk, pk) in s.y.iter().zip(&p) {
            for i in 0..yk.len() {
                let e = (yk[i] - pk[i]) / norm.out_std[i];
                sse += e * e;
                count += 1.0;
            }
        }
    }
    if count > 0.0 && sse.is_finite() {
        0.5 * sse / count
    } else {
        f64::INFINITY
    }
}

impl Arx {
    /// Least-squares fit (Givens QR, a tiny ridge) on the training sequences.
    pub fn fit(seqs: &[Sequence], norm: &Norm, na: usize, nb: usize, nk: usize) -> Arx {
        let n_out = norm.out_mean.len();
        let n_in = norm.in_mean.len();
        let dim = na * n_out + nb * n_in + 1;
        let mut ls = GivensLs::new(dim, n_out, 1e-6);
        let mut arx = Arx {
            na,
            nb,
            nk,
            theta: vec![],
            norm: norm.clone(),
        };
        let mut r = Vec::with_capacity(dim);
        for s in seqs {
            let u = arx.norm_u(&s.x);
            let y: Vec<Vec<f64>> = s.y.iter().map(|v| arx.norm_y(v)).collect();
            for k in na.max(nb + nk)..y.len() {
                regressor(na, nb, nk, &y, &u, k, &mut r);
                let mut rhs = y[k].clone();
                ls.add_row(&mut r, &mut rhs);
            }
        }
        arx.theta = ls.solve();
        arx
    }

    /// Fits with the orders chosen on `val` (free-run simulation error of
    /// every order in [`order_grid`]), or with `fixed` orders; the chosen
    /// orders are refitted on `train`. Without `val`, the last training
    /// sequence is held out for the choice (or, with one sequence, its last
    /// 30 %).
    pub fn select(
        train: &[Sequence],
        val: &[Sequence],
        norm: &Norm,
        fixed: Option<(usize, usize, usize)>,
    ) -> (Arx, OrderSelection) {
        if let Some((na, nb, nk)) = fixed {
            return (
                Arx::fit(train, norm, na, nb, nk),
                OrderSelection {
                    chosen: (na, nb, nk),
                    how: "fixed (--arx-orders)".into(),
                    tried: vec![],
                },
            );
        }
        let (fit_on, check_on, how): (Vec<Sequence>, Vec<Sequence>, String) = if !val.is_empty() {
            (train.to_vec(), val.to_vec(), "validation data".into())
        } else if train.len() >= 2 {
            (
                train[..train.len() - 1].to_vec(),
                train[train.len() - 1..].to_vec(),
                format!("held-out {}", train[train.len() - 1].name),
            )
        } else {
            let s = &train[0];
            let cut = (s.x.len() * 7 / 10).max(1);
            let part = |a: usize, b: usize| Sequence {
                name: s.name.clone(),
                x: s.x[a..b].to_vec(),
                y: s.y[a..b].to_vec(),
            };
            (
                vec![part(0, cut)],
                vec![part(cut, s.x.len())],
                "the last 30 % of the training data".into(),
            )
        };
        let tried: Vec<((usize, usize, usize), f64)> = order_grid()
            .into_iter()
            .map(|(na, nb, nk)| {
                let a = Arx::fit(&fit_on, norm, na, nb, nk);
                ((na, nb, nk), free_run_cost(&a, &check_on, norm))
            })
            .collect();
        let chosen = tried
            .iter()
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|t| t.0)
            .unwrap_or((2, 2, 1));
        let (na, nb, nk) = chosen;
        (
            Arx::fit(train, norm, na, nb, nk),
            OrderSelection { chosen, how, tried },
        )
    }

    fn norm_u(&self, x: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let nm = &self.norm;
        x.iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(i, v)| (v - nm.in_mean[i]) / nm.in_std[i])
                    .collect()
            })
            .collect()
    }

    fn norm_y(&self, y: &[f64]) -> Vec<f64> {
        let nm = &self.norm;
        y.iter()
            .enumerate()
            .map(|(i, v)| (v - nm.out_mean[i]) / nm.out_std[i])
            .collect()
    }

    /// Runs the recursion from `k0 + 1` to `end` on the normalised history
    /// `yh` (which holds samples `..=k0`); returns samples `k0..end` in
    /// physical units.
    fn run(&self, u: &[Vec<f64>], mut yh: Vec<Vec<f64>>, k0: usize, end: usize) -> Vec<Vec<f64>> {
        let nm = &self.norm;
        let mut r = vec![];
        for k in k0 + 1..end {
            regressor(self.na, self.nb, self.nk, &yh, u, k, &mut r);
            let next: Vec<f64> = self
                .theta
                .iter()
                .map(|t| {
                    t.iter()
                        .zip(&r)
                        .map(|(a, b)| a * b)
                        .sum::<f64>()
                        .clamp(-1e3, 1e3)
                })
                .collect();
            yh.push(next);
        }
        yh[k0..end]
            .iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .map(|(i, v)| v * nm.out_std[i] + nm.out_mean[i])
                    .collect()
            })
            .collect()
    }

    /// Free-run simulation (physical units) from the first measured output.
    pub fn simulate(&self, x: &[Vec<f64>], y0: &[f64]) -> Vec<Vec<f64>> {
        if x.is_empty() {
            return vec![];
        }
        self.run(&self.norm_u(x), vec![self.norm_y(y0)], 0, x.len())
    }

    /// Outputs over `k0..end` predicted from the measured outputs up to
    /// `k0` (and the measured inputs): a horizon-(end − k0) prediction.
    pub fn predict(&self, x: &[Vec<f64>], y: &[Vec<f64>], k0: usize, end: usize) -> Vec<Vec<f64>> {
        let lo = k0.saturating_sub(self.na.max(self.nb + self.nk));
        let u = self.norm_u(&x[lo..end]);
        let yh: Vec<Vec<f64>> = y[lo..=k0].iter().map(|r| self.norm_y(r)).collect();
        self.run(&u, yh, k0 - lo, end - lo)
    }
}

/// Parses `--arx-orders NA,NB,NK` (na, nb ≥ 1, nk ≥ 0, each at most 20).
pub fn parse_orders(s: &str) -> Result<(usize, usize, usize), String> {
    let v: Vec<usize> = s
        .split(',')
        .map(|x| x.trim().parse::<usize>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("--arx-orders: expected NA,NB,NK, e.g. 2,2,0 (got {s:?})"))?;
    match v[..] {
        [na, nb, nk] if (1..=20).contains(&na) && (1..=20).contains(&nb) && nk <= 20 => {
            Ok((na, nb, nk))
        }
        _ => Err(format!(
            "--arx-orders: NA and NB in 1..=20, NK in 0..=20 (got {s:?})"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A SISO ARX(2,2,1) system `y(k) = 1.5y(k−1) − 0.7y(k−2) + 0.5u(k−1)
    /// + 0.25u(k−2)` driven by pseudo-random steps (noise-free).
    fn system(n: usize, seed: u64) -> Sequence {
        let mut r = seed;
        let mut u = 0.0;
        let mut x = Vec::with_capacity(n);
        let mut y = vec![vec![0.0]; n];
        for k in 0..n {
            if k % 7 == 0 {
                r = r
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                u = ((r >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
            }
            x.push(vec![u]);
        }
        for k in 2..n {
            y[k][0] =
                1.5 * y[k - 1][0] - 0.7 * y[k - 2][0] + 0.5 * x[k - 1][0] + 0.25 * x[k - 2][0];
        }
        Sequence {
            name: format!("sys{seed}"),
            x,
            y,
        }
    }

    #[test]
    fn a_noise_free_arx_system_is_recovered_and_simulated_exactly() {
        let train = [system(2000, 1)];
        let norm = Norm::from_data(&train);
        let arx = Arx::fit(&train, &norm, 2, 2, 1);
        let test = system(500, 2);
        let sim = arx.simulate(&test.x, &test.y[0]);
        // After the start-up transient (the run knows only y(0), not the
        // outputs and inputs before it), the free run is the system's.
        let err = sim
            .iter()
            .zip(&test.y)
            .skip(100)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(err < 1e-3, "free-run error {err}");
        // The coefficients, in normalised units, scale back to the true
        // ones: the autoregressive part is unit-free.
        let a = &arx.theta[0];
        assert!(
            (a[0] - 1.5).abs() < 1e-3 && (a[1] + 0.7).abs() < 1e-3,
            "{a:?}"
        );
    }

    #[test]
    fn orders_are_chosen_on_validation_and_a_horizon_starts_from_the_measurement() {
        let (train, val) = ([system(2000, 3)], [system(600, 4)]);
        let norm = Norm::from_data(&train);
        let (arx, sel) = Arx::select(&train, &val, &norm, None);
        // The true orders (or richer ones that contain them) fit best;
        // the direct term nk = 0 is not needed.
        let (na, nb, nk) = sel.chosen;
        assert!(na >= 2 && nb + nk >= 2 && nk <= 1, "{sel:?}");
        assert_eq!(sel.tried.len(), order_grid().len());
        // A 5-sample prediction from sample 100 starts at the measured
        // output and follows the system.
        let p = arx.predict(&val[0].x, &val[0].y, 100, 105);
        assert_eq!(p.len(), 5);
        assert!((p[0][0] - val[0].y[100][0]).abs() < 1e-9);
        assert!((p[4][0] - val[0].y[104][0]).abs() < 1e-3, "{p:?}");
        // Fixed orders are taken as given.
        let (_, fixed) = Arx::select(&train, &val, &norm, Some((1, 1, 0)));
        assert_eq!(fixed.chosen, (1, 1, 0));
        assert!(parse_orders("2,2,0").is_ok() && parse_orders("0,1,1").is_err());
    }
}
