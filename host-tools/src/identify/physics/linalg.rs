//! The small dense linear algebra the physics identification needs
//! (a few dozen unknowns): normal equations with a scaled ridge, and the
//! symmetric eigendecomposition (cyclic Jacobi) behind the pseudo-inverse
//! of the information matrix. Written here because rovnet otherwise needs
//! no linear-algebra crate and these are a few dozen lines each.

/// Accumulated normal equations `AᵀWA·x = AᵀWy` of a least-squares
/// problem given row by row.
#[derive(Clone, Debug)]
pub struct Normal {
    /// The accumulated matrix `AᵀWA`, one row and column per unknown.
    pub ata: Vec<Vec<f64>>,
    /// The accumulated right-hand side `AᵀWy`, one entry per unknown.
    pub aty: Vec<f64>,
    /// The weighted sum of squared targets `Σ w·y²` (the residual's constant part).
    pub yy: f64,
    /// How many rows [`Normal::add`] has added.
    pub rows: usize,
}

impl Normal {
    /// Empty equations in `n` unknowns.
    pub fn new(n: usize) -> Normal {
        Normal {
            ata: vec![vec![0.0; n]; n],
            aty: vec![0.0; n],
            yy: 0.0,
            rows: 0,
        }
    }

    /// Adds the row `a·x = y` with weight `w` (`a` dense; its zeros are
    /// skipped).
    pub fn add(&mut self, a: &[f64], y: f64, w: f64) {
        let nz: Vec<usize> = (0..a.len()).filter(|&i| a[i] != 0.0).collect();
        for &i in &nz {
            let wa = w * a[i];
            self.aty[i] += wa * y;
            for &j in &nz {
                self.ata[i][j] += wa * a[j];
            }
        }
        self.yy += w * y * y;
        self.rows += 1;
    }

    /// The solution with a ridge of `ridge` times each unknown's diagonal
    /// (so that an unknown no row informs comes out 0 instead of
    /// undetermined), and `None` if the system is singular all the same.
    pub fn solve(&self, ridge: f64) -> Option<Vec<f64>> {
        let scale = self
            .ata
            .iter()
            .enumerate()
            .map(|(i, r)| r[i])
            .fold(0.0f64, f64::max)
            .max(1e-300);
        let mut a = self.ata.clone();
        for (i, row) in a.iter_mut().enumerate() {
            row[i] += ridge * row[i] + 1e-14 * scale;
        }
        cholesky_solve(a, self.aty.clone())
    }
}

impl Normal {
    /// The solution with `x[i] ≥ lower[i]` where `lower[i]` is given (the
    /// others free): Lawson and Hanson's active-set method on the normal
    /// equations, with the ridge of [`Normal::solve`]. `None` if a
    /// subproblem is singular.
    pub fn solve_bounded(&self, ridge: f64, lower: &[Option<f64>]) -> Option<Vec<f64>> {
        let n = self.aty.len();
        let scale = (0..n)
            .map(|i| self.ata[i][i])
            .fold(0.0f64, f64::max)
            .max(1e-300);
        let mut g = self.ata.clone();
        for (i, row) in g.iter_mut().enumerate() {
            row[i] += ridge * row[i] + 1e-14 * scale;
        }
        let h = &self.aty;
        // Solves on the set `free` with the rest at their bounds.
        let sub = |free: &[bool]| -> Option<Vec<f64>> {
            let idx: Vec<usize> = (0..n).filter(|&i| free[i]).collect();
            let fixed: Vec<f64> = (0..n)
                .map(|i| {
                    if free[i] {
                        0.0
                    } else {
                        lower[i].unwrap_or(0.0)
                    }
                })
                .collect();
            let a: Vec<Vec<f64>> = idx
                .iter()
                .map(|&i| idx.iter().map(|&j| g[i][j]).collect())
                .collect();
            let b: Vec<f64> = idx
                .iter()
                .map(|&i| h[i] - (0..n).map(|j| g[i][j] * fixed[j]).sum::<f64>())
                .collect();
            let z = cholesky_solve(a, b)?;
            let mut x = fixed;
            for (k, &i) in idx.iter().enumerate() {
                x[i] = z[k];
            }
            Some(x)
        };
        let mut free: Vec<bool> = lower.iter().map(|l| l.is_none()).collect();
        let mut x = sub(&free)?;
        for _outer in 0..(3 * n + 10) {
            // The bound variable whose release lowers the cost most.
            let w: Vec<f64> = (0..n)
                .map(|i| h[i] - (0..n).map(|j| g[i][j] * x[j]).sum::<f64>())
                .collect();
            let tol = 1e-12 * scale * x.iter().map(|v| v.abs()).fold(1.0, f64::max);
            let Some(t) = (0..n)
                .filter(|&i| !free[i] && w[i] > tol)
                .max_by(|&a, &b| (w[a] / g[a][a].sqrt()).total_cmp(&(w[b] / g[b][b].sqrt())))
            else {
                return Some(x);
            };
            free[t] = true;
            for _inner in 0..(3 * n + 10) {
                let z = sub(&free)?;
                let viol: Vec<usize> = (0..n)
                    .filter(|&i| free[i] && lower[i].is_some_and(|l| z[i] < l))
                    .collect();
                if viol.is_empty() {
                    x = z;
                    break;
                }
                let alpha = viol
                    .iter()
                    .map(|&i| {
                        let l = lower[i].unwrap_or(0.0);
                        (x[i] - l) / (x[i] - z[i])
                    })
                    .fold(1.0f64, f64::min)
                    .clamp(0.0, 1.0);
                for i in 0..n {
                    x[i] += alpha * (z[i] - x[i]);
                }
                for i in 0..n {
                    if let Some(l) = lower[i] {
                        if free[i] && x[i] <= l + 1e-12 * l.abs().max(1e-300) {
                            x[i] = l;
                            free[i] = false;
                        }
                    }
                }
            }
        }
        Some(x)
    }
}

/// Solves `A x = b` for a symmetric positive definite `A` by Cholesky;
/// `None` if a pivot is not positive.
pub fn cholesky_solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Option<Vec<f64>> {
    let n = b.len();
    for j in 0..n {
        let mut d = a[j][j];
        for k in 0..j {
            d -= a[j][k] * a[j][k];
        }
        if !(d > 0.0) {
            return None;
        }
        let d = d.sqrt();
        a[j][j] = d;
        for i in j + 1..n {
            let mut s = a[i][j];
            for k in 0..j {
                s -= a[i][k] * a[j][k];
            }
            a[i][j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i][k] * b[k];
        }
        b[i] = s / a[i][i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k][i] * b[k];
        }
        b[i] = s / a[i][i];
    }
    Some(b)
}

/// Eigenvalues and eigenvectors (as columns: `vectors[i][k]` is component
/// `i` of vector `k`) of a symmetric matrix, by cyclic Jacobi rotations.
pub fn sym_eigen(a: &[Vec<f64>]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let n = a.len();
    let mut m = a.to_vec();
    let mut v = vec![vec![0.0; n]; n];
    for (i, r) in v.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| m[i][j] * m[i][j])
            .sum();
        let diag: f64 = (0..n).map(|i| m[i][i] * m[i][i]).sum();
        if off <= 1e-30 * diag.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                if m[p][q] == 0.0 {
                    continue;
                }
                let theta = (m[q][q] - m[p][p]) / (2.0 * m[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (mkp, mkq) = (m[k][p], m[k][q]);
                    m[k][p] = c * mkp - s * mkq;
                    m[k][q] = s * mkp + c * mkq;
                }
                for k in 0..n {
                    let (mpk, mqk) = (m[p][k], m[q][k]);
                    m[p][k] = c * mpk - s * mqk;
                    m[q][k] = s * mpk + c * mqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k][p], v[k][q]);
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| m[i][i]).collect(), v)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn least_squares_and_eigenvectors_are_right() {
        let mut ne = Normal::new(2);
        for k in 0..10 {
            let x = k as f64;
            ne.add(&[1.0, x], 3.0 - 2.0 * x, 1.0);
        }
        let s = ne.solve(0.0).unwrap();
        assert!(
            (s[0] - 3.0).abs() < 1e-9 && (s[1] + 2.0).abs() < 1e-9,
            "{s:?}"
        );
        let a = vec![
            vec![4.0, 1.0, 0.5],
            vec![1.0, 3.0, 0.2],
            vec![0.5, 0.2, 1.0],
        ];
        let (l, v) = sym_eigen(&a);
        for k in 0..3 {
            for i in 0..3 {
                let av: f64 = (0..3).map(|j| a[i][j] * v[j][k]).sum();
                assert!((av - l[k] * v[i][k]).abs() < 1e-10);
            }
        }
        assert!(cholesky_solve(vec![vec![1.0, 2.0], vec![2.0, 1.0]], vec![1.0, 1.0]).is_none());
        // y = 3 − 2x with the slope bounded below by −1: the best line
        // with slope −1 (intercept at the mean).
        let b = ne.solve_bounded(0.0, &[None, Some(-1.0)]).unwrap();
        assert!((b[1] + 1.0).abs() < 1e-12, "{b:?}");
        assert!((b[0] - (3.0 - 2.0 * 4.5 + 4.5)).abs() < 1e-9, "{b:?}");
        // An inactive bound changes nothing.
        let b = ne.solve_bounded(0.0, &[Some(0.0), None]).unwrap();
        assert!(
            (b[0] - 3.0).abs() < 1e-9 && (b[1] + 2.0).abs() < 1e-9,
            "{b:?}"
        );
    }
}
