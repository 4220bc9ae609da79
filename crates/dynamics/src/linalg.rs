//! Fixed-size linear algebra on plain arrays.
//!
//! The plant only ever needs 3-vectors, 6-vectors and 6×6 matrices, and the
//! RK4 hot path calls these a few dozen times per step, so they are written
//! out on arrays: no dependency, no generic machinery, and the compiler
//! unrolls everything. (A general crate such as `nalgebra` would do the same
//! job with a much longer no_std build.)

/// A 3-vector (a position, velocity or force in x, y, z).
pub type V3 = [f64; 3];
/// A 6-vector (SNAME order u v w p q r, or X Y Z K M N).
pub type V6 = [f64; 6];
/// A 3×3 matrix, row major.
pub type M3 = [[f64; 3]; 3];
/// A 6×6 matrix, row major.
pub type M6 = [[f64; 6]; 6];

/// Cross product `a × b`.
#[inline(always)]
pub fn cross(a: &V3, b: &V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Skew-symmetric matrix `S(a)` with `S(a)·b = a × b`.
pub fn skew(a: &V3) -> M3 {
    [[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
}

/// `m · v` for 3×3.
#[inline(always)]
pub fn mat3_vec(m: &M3, v: &V3) -> V3 {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// `mᵀ · v` for 3×3.
#[inline(always)]
pub fn mat3t_vec(m: &M3, v: &V3) -> V3 {
    [
        m[0][0] * v[0] + m[1][0] * v[1] + m[2][0] * v[2],
        m[0][1] * v[0] + m[1][1] * v[1] + m[2][1] * v[2],
        m[0][2] * v[0] + m[1][2] * v[1] + m[2][2] * v[2],
    ]
}

/// `m · v` for 6×6.
#[inline(always)]
pub fn mat6_vec(m: &M6, v: &V6) -> V6 {
    let mut out = [0.0; 6];
    for i in 0..6 {
        let mut s = 0.0;
        for j in 0..6 {
            s += m[i][j] * v[j];
        }
        out[i] = s;
    }
    out
}

/// Element-wise sum of two 6×6 matrices.
pub fn mat6_add(a: &M6, b: &M6) -> M6 {
    let mut out = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            out[i][j] = a[i][j] + b[i][j];
        }
    }
    out
}

/// The largest `|a_ij − a_ji|`.
pub fn asymmetry(a: &M6) -> f64 {
    let mut worst: f64 = 0.0;
    for i in 0..6 {
        for j in 0..6 {
            worst = worst.max(libm::fabs(a[i][j] - a[j][i]));
        }
    }
    worst
}

/// Cholesky factor `L` (lower triangular, `A = L Lᵀ`) of a symmetric matrix,
/// or `None` when `A` is not positive definite (or not finite).
pub fn cholesky(a: &M6) -> Option<M6> {
    let mut l = [[0.0; 6]; 6];
    for j in 0..6 {
        let mut d = a[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        // `!(d > 0)` also rejects NaN.
        if !(d > 0.0) || !d.is_finite() {
            return None;
        }
        let ljj = libm::sqrt(d);
        l[j][j] = ljj;
        for i in (j + 1)..6 {
            let mut s = a[i][j];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / ljj;
        }
    }
    Some(l)
}

/// Inverse of a symmetric positive-definite 6×6 matrix via Cholesky, or
/// `None` when it is not positive definite.
pub fn spd_inverse(a: &M6) -> Option<M6> {
    let l = cholesky(a)?;
    let mut inv = [[0.0; 6]; 6];
    for col in 0..6 {
        // Solve L y = e_col, then Lᵀ x = y.
        let mut y = [0.0; 6];
        for i in 0..6 {
            let mut s = if i == col { 1.0 } else { 0.0 };
            for k in 0..i {
                s -= l[i][k] * y[k];
            }
            y[i] = s / l[i][i];
        }
        let mut x = [0.0; 6];
        for i in (0..6).rev() {
            let mut s = y[i];
            for k in (i + 1)..6 {
                s -= l[k][i] * x[k];
            }
            x[i] = s / l[i][i];
        }
        for i in 0..6 {
            inv[i][col] = x[i];
        }
    }
    // Symmetrise against round-off so that M⁻¹ is exactly symmetric.
    for i in 0..6 {
        for j in (i + 1)..6 {
            let m = 0.5 * (inv[i][j] + inv[j][i]);
            inv[i][j] = m;
            inv[j][i] = m;
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_of_spd_is_inverse() {
        let mut a = [[0.0; 6]; 6];
        for i in 0..6 {
            for j in 0..6 {
                a[i][j] = 1.0 / (1.0 + (i + j) as f64);
            }
            a[i][i] += 2.0;
        }
        let inv = spd_inverse(&a).unwrap();
        for i in 0..6 {
            for j in 0..6 {
                let mut s = 0.0;
                for k in 0..6 {
                    s += a[i][k] * inv[k][j];
                }
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-12, "({i},{j}) = {s}");
            }
        }
    }

    #[test]
    fn not_positive_definite_is_rejected() {
        let mut a = [[0.0; 6]; 6];
        for i in 0..6 {
            a[i][i] = 1.0;
        }
        a[3][3] = -1.0;
        assert!(cholesky(&a).is_none());
        a[3][3] = f64::NAN;
        assert!(cholesky(&a).is_none());
    }

    #[test]
    fn skew_is_cross() {
        let a = [1.0, -2.0, 0.5];
        let b = [0.3, 4.0, -1.0];
        assert_eq!(mat3_vec(&skew(&a), &b), cross(&a, &b));
    }
}
