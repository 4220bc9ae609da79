//! The "common method" baseline: a linear MIMO ARX model fitted by least
//! squares, `y(k) = Σ_{m=1..na} A_m y(k−m) + Σ_{m=1..nb} B_m u(k−m) + c`,
//! evaluated like the network: simulated freely from the first sample
//! (an output-error evaluation of the equation-error fit).

use crate::train::{Norm, Sequence};

/// A fitted ARX model (normalised units).
#[derive(Clone, Debug)]
pub struct Arx {
    /// Output order.
    pub na: usize,
    /// Input order.
    pub nb: usize,
    /// Per output, coefficients over [past outputs (na·n_out), past inputs (nb·n_in), 1].
    pub theta: Vec<Vec<f64>>,
    norm: Norm,
}

fn regressor(na: usize, nb: usize, yh: &[Vec<f64>], u: &[Vec<f64>], k: usize) -> Vec<f64> {
    let mut r = Vec::new();
    for m in 1..=na {
        r.extend_from_slice(&yh[k.saturating_sub(m)]);
    }
    for m in 1..=nb {
        r.extend_from_slice(&u[k.saturating_sub(m)]);
    }
    r.push(1.0);
    r
}

fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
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
        for i in (c + 1)..n {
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

impl Arx {
    /// Least-squares fit (with a tiny ridge) on the training sequences.
    pub fn fit(seqs: &[Sequence], norm: &Norm, na: usize, nb: usize) -> Arx {
        let n_out = norm.out_mean.len();
        let nu = |s: &Sequence| -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
            let u =
                s.x.iter()
                    .map(|r| {
                        r.iter()
                            .enumerate()
                            .map(|(i, v)| (v - norm.in_mean[i]) / norm.in_std[i])
                            .collect()
                    })
                    .collect();
            let y =
                s.y.iter()
                    .map(|r| {
                        r.iter()
                            .enumerate()
                            .map(|(i, v)| (v - norm.out_mean[i]) / norm.out_std[i])
                            .collect()
                    })
                    .collect();
            (u, y)
        };
        let dim = na * n_out + nb * norm.in_mean.len() + 1;
        let mut ata = vec![vec![0.0; dim]; dim];
        let mut atb = vec![vec![0.0; dim]; n_out];
        for s in seqs {
            let (u, y) = nu(s);
            for k in na.max(nb)..y.len() {
                let r = regressor(na, nb, &y, &u, k);
                for i in 0..dim {
                    for j in 0..dim {
                        ata[i][j] += r[i] * r[j];
                    }
                    for o in 0..n_out {
                        atb[o][i] += r[i] * y[k][o];
                    }
                }
            }
        }
        for i in 0..dim {
            ata[i][i] += 1e-6;
        }
        let theta = (0..n_out)
            .map(|o| solve(ata.clone(), atb[o].clone()))
            .collect();
        Arx {
            na,
            nb,
            theta,
            norm: norm.clone(),
        }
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
        for k in k0 + 1..end {
            let r = regressor(self.na, self.nb, &yh, u, k);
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
        let lo = k0.saturating_sub(self.na.max(self.nb));
        let u = self.norm_u(&x[lo..end]);
        let yh: Vec<Vec<f64>> = y[lo..=k0].iter().map(|r| self.norm_y(r)).collect();
        self.run(&u, yh, k0 - lo, end - lo)
    }
}
