//! Standard errors, 95 % intervals and identifiability of the identified
//! coefficients, from the Gauss–Newton Hessian `H = Σ JᵀJ` of the
//! simulation error (forward sensitivities of the free runs,
//! [`super::sim::sensitivities`]).
//!
//! The errors of a free run are strongly correlated from sample to
//! sample (a model error persists), so the textbook `s²·H⁻¹` (independent
//! errors) is far too narrow. The covariance is the sandwich
//! `H⁻¹·(Σ_b g_b g_bᵀ)·H⁻¹` over blocks of [`BLOCK_S`] seconds (`g_b` a
//! block's gradient: errors within a block may be correlated, blocks
//! hardly), and at least `s²·H⁻¹` inflated by the lag-1 autocorrelation
//! `(1 + ρ)/(1 − ρ)`. A coefficient whose direction `H` does not see (a
//! degree of freedom the data never moves: pitch damping when `q` is never
//! excited) has no interval: it is reported as not identifiable, as is
//! one whose 95 % half-width exceeds [`IDENTIFIABLE`] of its magnitude.

use super::linalg::sym_eigen;
use super::sim::Info;

/// Length of the sandwich's blocks, s.
pub const BLOCK_S: f64 = 30.0;

/// A coefficient whose 95 % half-width exceeds this share of its
/// magnitude (or of its group's typical magnitude, for one near zero) is
/// not identifiable from the data.
pub const IDENTIFIABLE: f64 = 0.5;

/// The 95 % normal quantile.
const Z95: f64 = 1.959_963_984_540_054;

/// One coefficient's estimate and interval.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Interval {
    /// The coefficient's position in the model's flat coefficient vector.
    pub index: usize,
    /// The coefficient's name, as the model file and report show it.
    pub name: String,
    /// The unit of `value` and of the interval's ends.
    pub unit: String,
    /// The fitted value, in `unit`.
    pub value: f64,
    /// Standard error (`None`: the data do not see the coefficient; 0 for
    /// a fixed one).
    pub se: Option<f64>,
    /// The 95 % interval.
    pub lo: Option<f64>,
    /// The upper end of the 95 % interval (`None` as for `lo`).
    pub hi: Option<f64>,
    /// Whether the data identify it.
    pub identifiable: bool,
    /// Whether it was fixed rather than identified (the map of forces
    /// given in N, the scale mass of unitless commands).
    pub fixed: bool,
    /// The true value, when the data came from a known vehicle.
    pub truth: Option<f64>,
}

/// The covariance of the free coefficients from the information of
/// [`super::sim::sensitivities`]: the larger, per coefficient, of the
/// block sandwich and the autocorrelation-inflated `s²·H⁻¹`; `None` on a
/// diagonal where `H` does not see the coefficient.
pub fn standard_errors(info: &Info) -> Vec<Option<f64>> {
    let p = info.h.len();
    if p == 0 {
        return vec![];
    }
    // Scale to unit diagonal, so that the eigenvalue cut is relative.
    let d: Vec<f64> = (0..p).map(|i| info.h[i][i].max(0.0).sqrt()).collect();
    let seen: Vec<bool> = d.iter().map(|v| *v > 1e-300).collect();
    let hs: Vec<Vec<f64>> = (0..p)
        .map(|i| {
            (0..p)
                .map(|j| {
                    if seen[i] && seen[j] {
                        info.h[i][j] / (d[i] * d[j])
                    } else {
                        (i == j) as u8 as f64
                    }
                })
                .collect()
        })
        .collect();
    let (lam, v) = sym_eigen(&hs);
    let top = lam.iter().cloned().fold(0.0f64, f64::max);
    let keep: Vec<bool> = lam.iter().map(|l| *l > 1e-10 * top).collect();
    // Loading of each coefficient on the directions H does not see.
    let blind: Vec<f64> = (0..p)
        .map(|i| {
            (0..p)
                .filter(|k| !keep[*k])
                .map(|k| v[i][k] * v[i][k])
                .sum()
        })
        .collect();
    // H⁺ in the original units.
    let mut hinv = vec![vec![0.0; p]; p];
    for i in 0..p {
        for j in 0..p {
            if !(seen[i] && seen[j]) {
                continue;
            }
            let s: f64 = (0..p)
                .filter(|k| keep[*k])
                .map(|k| v[i][k] * v[j][k] / lam[k])
                .sum();
            hinv[i][j] = s / (d[i] * d[j]);
        }
    }
    // Meat of the sandwich.
    let mut meat = vec![vec![0.0; p]; p];
    for g in &info.blocks {
        for i in 0..p {
            for j in 0..p {
                meat[i][j] += g[i] * g[j];
            }
        }
    }
    let dof = (info.n as f64 - p as f64).max(1.0);
    let s2 = info.sse / dof;
    let (mut num, mut den) = (0.0, 0.0);
    for l in &info.lag {
        num += l[0];
        den += l[1];
    }
    let rho = if den > 0.0 {
        (num / den).clamp(0.0, 0.999)
    } else {
        0.0
    };
    let inflate = (1.0 + rho) / (1.0 - rho);
    (0..p)
        .map(|i| {
            if !seen[i] || blind[i] > 1e-2 {
                return None;
            }
            let mut sand = 0.0;
            for a in 0..p {
                for b in 0..p {
                    sand += hinv[i][a] * meat[a][b] * hinv[b][i];
                }
            }
            let classic = s2 * inflate * hinv[i][i];
            Some(sand.max(classic).max(0.0).sqrt())
        })
        .collect()
}

/// The 95 % interval of a coefficient of value `c` and standard error
/// `se` (`None`: not seen by the data), `typical` its group's typical
/// magnitude, and whether it is identifiable.
pub fn interval(c: f64, se: Option<f64>, typical: f64) -> (Option<(f64, f64)>, bool) {
    match se {
        Some(se) => {
            let half = Z95 * se;
            (
                Some((c - half, c + half)),
                half <= IDENTIFIABLE * c.abs().max(typical),
            )
        }
        None => (None, false),
    }
}
