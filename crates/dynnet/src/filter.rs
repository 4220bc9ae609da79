//! The IIR filter of a dynamic neuron (eq. 8), as a cascade of second-order
//! sections, and the parametrisation that keeps it stable.
//!
//! A filter of order n is `⌊n/2⌋` second-order sections plus one
//! first-order section when n is odd:
//!
//! ```text
//! H(z) = Π_s (b0_s + b1_s z⁻¹ + b2_s z⁻²) / (1 + a1_s z⁻¹ + a2_s z⁻²)
//! ```
//!
//! The first section carries a free gain `b0`; the others have `b0 = 1`, so
//! the numerator has exactly the n + 1 degrees of freedom of eq. 8. A
//! first-order section has `b2 = a2 = 0`.
//!
//! # Stable by construction
//!
//! The optimiser works on unconstrained reals `(α1, α2)` per section, mapped
//! onto the stability triangle and shrunk by [`POLE_RADIUS`]:
//!
//! ```text
//! â1 = 2·tanh(α1),  â2 = |â1| + (2 − |â1|)·σ(α2) − 1,   (σ = logistic)
//! a1 = ρ·â1,        a2 = ρ²·â2                          (ρ = POLE_RADIUS)
//! ```
//!
//! `(â1, â2)` lies in the closed triangle `|â2| ≤ 1, |â1| ≤ 1 + â2` for
//! every real input (even ±1e6, where tanh and σ round to their limits), so
//! its poles have modulus ≤ 1 and the scaled poles modulus ≤ ρ < 1. A
//! first-order section uses `a1 = ρ·tanh(α)`. The runtime form is the
//! transposed direct form II, which is well conditioned in `f32` for poles
//! of moderate radius.

use crate::real::Real;

/// Largest pole modulus any filter can reach: `1 − 1e-3` (at 10 Hz, a
/// time constant of at most 100 s).
pub const POLE_RADIUS: f64 = 0.999;

/// Saturates at ±[`STATE_LIMIT`](crate::network::STATE_LIMIT).
#[inline(always)]
fn sat<T: Real>(x: T) -> T {
    // Comparisons rather than min/max (library calls on Cortex-M), one on
    // |x| in the common case: the same result as `x > l → l, x < −l → −l`.
    let l = T::of(crate::network::STATE_LIMIT);
    if x.abs() > l {
        if x > T::zero() {
            l
        } else {
            -l
        }
    } else {
        x
    }
}

/// A section's coefficients.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Section<T> {
    /// Numerator `b0 b1 b2`.
    pub b: [T; 3],
    /// Denominator `a1 a2` (the leading 1 implied).
    pub a: [T; 2],
}

/// A section's two delay states (transposed direct form II).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct SectionState<T> {
    /// The delay states `s1, s2`, in the units of the section's output.
    pub s: [T; 2],
}

impl<T: Real> Section<T> {
    /// One step: input `u`, returns the output.
    #[inline(always)]
    pub fn step(&self, st: &mut SectionState<T>, u: T) -> T {
        // Saturating y alone bounds the states too: they are fixed linear
        // combinations of bounded u and y.
        let y = sat(self.b[0] * u + st.s[0]);
        st.s[0] = self.b[1] * u - self.a[0] * y + st.s[1];
        st.s[1] = self.b[2] * u - self.a[1] * y;
        y
    }

    /// DC gain `H(1) = (b0 + b1 + b2)/(1 + a1 + a2)`; finite for a stable
    /// section (the denominator is ≥ (1 − ρ)² > 0).
    #[inline]
    pub fn dc_gain(&self) -> T {
        (self.b[0] + self.b[1] + self.b[2]) / (T::one() + self.a[0] + self.a[1])
    }

    /// The state in which a constant input `u` gives a constant output, and
    /// that output.
    #[inline]
    pub fn rest(&self, u: T) -> (SectionState<T>, T) {
        let y = sat(self.dc_gain() * u);
        let s2 = sat(self.b[2] * u - self.a[1] * y);
        let s1 = sat(self.b[1] * u - self.a[0] * y + s2);
        (SectionState { s: [s1, s2] }, y)
    }

    /// Whether the poles have modulus ≤ `radius` (with a little slack for
    /// the rounding of stored coefficients), and all coefficients finite.
    pub fn is_stable(&self, radius: f64) -> bool {
        let (a1, a2) = (self.a[0].to_f64(), self.a[1].to_f64());
        if !(a1.is_finite() && a2.is_finite()) || self.b.iter().any(|b| !b.is_finite()) {
            return false;
        }
        // Scale back to the unit triangle: poles p of z² + a1 z + a2 have
        // |p| ≤ r iff (a1/r, a2/r²) lies in the triangle.
        let slack = 1e-6;
        let (x, y) = (a1 / radius, a2 / (radius * radius));
        y <= 1.0 + slack && x.abs() <= 1.0 + y + slack
    }
}

fn logistic(x: f64) -> f64 {
    if x >= 0.0 {
        1.0 / (1.0 + libm::exp(-x))
    } else {
        let e = libm::exp(x);
        e / (1.0 + e)
    }
}

/// `(α1, α2) → (a1, a2)` for a second-order section, and the Jacobian
/// `∂(a1, a2)/∂(α1, α2)` (row-major) for the trainer.
pub fn stable_pair(alpha1: f64, alpha2: f64) -> ([f64; 2], [[f64; 2]; 2]) {
    let rho = POLE_RADIUS;
    let t = libm::tanh(alpha1);
    let a1h = 2.0 * t;
    let da1h = 2.0 * (1.0 - t * t);
    let s = logistic(alpha2);
    let ds = s * (1.0 - s);
    let abs = libm::fabs(a1h);
    let sign = if a1h >= 0.0 { 1.0 } else { -1.0 };
    let a2h = abs + (2.0 - abs) * s - 1.0;
    // ∂â2/∂â1 = sign·(1 − s); ∂â2/∂α2 = (2 − |â1|)·s'
    let da2_da1h = sign * (1.0 - s);
    let a = [rho * a1h, rho * rho * a2h];
    let j = [
        [rho * da1h, 0.0],
        [rho * rho * da2_da1h * da1h, rho * rho * (2.0 - abs) * ds],
    ];
    (a, j)
}

/// `α → a1` for a first-order section, with `da1/dα`.
pub fn stable_single(alpha: f64) -> (f64, f64) {
    let t = libm::tanh(alpha);
    (POLE_RADIUS * t, POLE_RADIUS * (1.0 - t * t))
}

/// Inverse of [`stable_pair`] for initialisation: `(α1, α2)` for `(a1, a2)`
/// strictly inside the scaled triangle.
pub fn unstable_pair(a1: f64, a2: f64) -> [f64; 2] {
    let rho = POLE_RADIUS;
    let a1h = (a1 / rho).clamp(-1.999_999, 1.999_999);
    let a2h = a2 / (rho * rho);
    let alpha1 = libm::atanh(a1h / 2.0);
    let abs = libm::fabs(a1h);
    let s = ((a2h + 1.0 - abs) / (2.0 - abs)).clamp(1e-9, 1.0 - 1e-9);
    [alpha1, libm::log(s / (1.0 - s))]
}

/// Polynomial coefficients of eq. 8 for a cascade: returns `(order, a, b)`
/// with `a = [1, a_1 … a_n]` and `b = [b_0 … b_n]` (unused tail zero).
/// `MAXC` must be ≥ 2·sections + 1.
pub fn direct_form<T: Real, const MAXC: usize>(
    sections: &[Section<T>],
    order: usize,
) -> ([f64; MAXC], [f64; MAXC]) {
    let mut a = [0.0; MAXC];
    let mut b = [0.0; MAXC];
    a[0] = 1.0;
    b[0] = 1.0;
    let mut len = 1;
    for s in sections {
        let sa = [1.0, s.a[0].to_f64(), s.a[1].to_f64()];
        let sb = [s.b[0].to_f64(), s.b[1].to_f64(), s.b[2].to_f64()];
        let mut na = [0.0; MAXC];
        let mut nb = [0.0; MAXC];
        for i in 0..len {
            for j in 0..3 {
                if i + j < MAXC {
                    na[i + j] += a[i] * sa[j];
                    nb[i + j] += b[i] * sb[j];
                }
            }
        }
        a = na;
        b = nb;
        len = (len + 2).min(MAXC);
    }
    for i in (order + 1)..MAXC {
        a[i] = 0.0;
        b[i] = 0.0;
    }
    (a, b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parametrisation_is_stable_for_any_reals() {
        for &x in &[-1e6, -50.0, -3.0, -0.5, 0.0, 0.7, 4.0, 1e6] {
            for &y in &[-1e6, -20.0, -1.0, 0.0, 2.0, 30.0, 1e6] {
                let (a, _) = stable_pair(x, y);
                let s = Section::<f64> {
                    b: [1.0, 0.0, 0.0],
                    a,
                };
                assert!(s.is_stable(POLE_RADIUS), "({x},{y}) -> {a:?}");
                // Poles explicitly.
                let disc = a[0] * a[0] - 4.0 * a[1];
                let r = if disc >= 0.0 {
                    let sq = disc.sqrt();
                    ((-a[0] + sq) / 2.0).abs().max(((-a[0] - sq) / 2.0).abs())
                } else {
                    a[1].sqrt()
                };
                assert!(r <= POLE_RADIUS + 1e-12, "radius {r}");
            }
        }
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        for &(x, y) in &[(0.3, -0.4), (-1.2, 0.8), (0.01, 2.0), (2.0, -3.0)] {
            let (_, j) = stable_pair(x, y);
            let h = 1e-6;
            for k in 0..2 {
                let (p, _) = stable_pair(
                    x + if k == 0 { h } else { 0.0 },
                    y + if k == 1 { h } else { 0.0 },
                );
                let (m, _) = stable_pair(
                    x - if k == 0 { h } else { 0.0 },
                    y - if k == 1 { h } else { 0.0 },
                );
                for r in 0..2 {
                    let fd = (p[r] - m[r]) / (2.0 * h);
                    assert!(
                        (fd - j[r][k]).abs() < 1e-7,
                        "d a{r}/d alpha{k}: {fd} vs {}",
                        j[r][k]
                    );
                }
            }
        }
    }

    #[test]
    fn inverse_round_trips() {
        for &(a1, a2) in &[(-1.5, 0.6), (0.3, -0.2), (-0.9, 0.05)] {
            let al = unstable_pair(a1, a2);
            let (a, _) = stable_pair(al[0], al[1]);
            assert!((a[0] - a1).abs() < 1e-9 && (a[1] - a2).abs() < 1e-9);
        }
    }

    #[test]
    fn rest_state_is_a_fixed_point() {
        let s = Section::<f64> {
            b: [0.2, 0.3, -0.1],
            a: [-1.2, 0.5],
        };
        let (mut st, y) = s.rest(2.0);
        for _ in 0..5 {
            assert!((s.step(&mut st, 2.0) - y).abs() < 1e-12);
        }
    }
}
