//! The physics-structured model: Fossen's 6-DOF equations of an
//! underwater vehicle with identified coefficients, in the water-relative
//! form (no current term: the velocity is the water-relative one, as the
//! trainer's `--current relative` learns it):
//!
//! ```text
//! M ν̇ + C(M)(ν)·ν + (D_l + D_q·|ν|)·ν + g(φ, θ) = τ
//! φ̇ = p + (q·sφ + r·cφ)·tθ,    θ̇ = q·cφ − r·sφ
//! ```
//!
//! * `M` is the total (rigid-body plus added) mass: a diagonal `M₁₁ … M₆₆`
//!   and the couplings `m·x_g`, `m·y_g`, `m·z_g` of a centre of gravity off
//!   the origin, in the places `M_RB = [[m·I, −m·S(r_g)], [m·S(r_g), I_o]]`
//!   puts them; `C(M)` is its Coriolis–centripetal matrix (Kirchhoff:
//!   `C(M)(ν)·ν = [−p₁ × ω; −p₁ × v − p₂ × ω]`, `p = M ν`), skew-symmetric,
//!   so it does no work.
//! * `D_l`, `D_q` are the linear and quadratic damping magnitudes (≥ 0).
//! * `g(φ, θ)` is the restoring force of `W − B` and the moments
//!   `x_g·W − x_b·B`, `y_g·W − y_b·B`, `z_g·W − z_b·B` (those of
//!   `dynamics::Vehicle::restoring`).
//! * `τ` comes from the inputs through the **input map**: per input `j` a
//!   dead band `z = c − δ·c/√(c² + δ²)` (smooth; `δ = 0`: none) and a
//!   quadratic term `s = z + Q·z·|z|`, then `τ = K·s + b` (`K` maps each
//!   input to every degree of freedom: its own gain and its
//!   cross-coupling), and the **alignment** `α ∈ [0, 1]`: the force over a
//!   sample is `(1 − α)·τ(u_k) + α·τ(u_{k−1})`, a command that takes effect
//!   `α` of a sample late. Forces given in N and N·m are a map with `K` a
//!   selection, `Q = δ = b = 0`.
//!
//! The state is `x = [u v w p q r φ θ]`; one sample is `substeps` classic
//! RK4 steps with the force held, more at speeds where the quadratic
//! damping makes the equations stiff ([`Physics::steps_for`]). With `M` positive definite and the
//! damping non-negative the model is passive: its energy `½νᵀMν` plus the
//! restoring potential only falls without input, so no parameter value the
//! loader accepts lets it run away. The state is kept finite: a step that
//! would leave `±`[`STATE_LIMIT`] is clamped.
//!
//! One code path serves `f32` (the controller) and `f64` (the evaluator):
//! sines and cosines through [`Real::sincos`], which for `f32` is a
//! polynomial computing the same bits on every target.

use crate::real::Real;

mod step;
pub use step::ADAPTIVE_MAX;

/// States of the physics model: `u v w p q r φ θ`.
pub const PHYS_STATES: usize = 8;
/// The state names a physics model file holds, in order (its outputs are
/// the first six).
pub const PHYS_STATE_NAMES: [&str; PHYS_STATES] = ["u", "v", "w", "p", "q", "r", "phi", "theta"];
/// Most inputs of a physics model.
pub const PHYS_MAX_INPUTS: usize = 6;
/// Most RK4 sub-steps per sample.
pub const PHYS_MAX_SUBSTEPS: usize = 16;
/// A state beyond ±this value (m/s, rad/s, rad) is clamped.
pub const STATE_LIMIT: f64 = 1e4;
/// Largest |coefficient| the loader accepts.
pub const COEF_LIMIT: f64 = 1e9;
/// Smallest diagonal mass the loader accepts (kg or kg·m²).
pub const MASS_MIN: f64 = 1e-6;
/// Largest |entry| of `M⁻¹` the loader accepts: with the state within
/// ±[`STATE_LIMIT`] every value of a step stays far inside `f32` range.
pub const INVERSE_LIMIT: f64 = 1e9;

/// Offsets of the coefficient groups in the flat parameter vector (the
/// model file's `params`), for `n` inputs: [`Layout::of`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Layout {
    /// The number of inputs (forces) the layout is for.
    pub n_in: usize,
}

impl Layout {
    /// Diagonal of `M`, 6 values > 0.
    pub const MASS: usize = 0;
    /// `m·x_g, m·y_g, m·z_g`.
    pub const COUPLING: usize = 6;
    /// Linear damping magnitudes, 6 values ≥ 0.
    pub const LINEAR: usize = 9;
    /// Quadratic damping magnitudes, 6 values ≥ 0.
    pub const QUADRATIC: usize = 15;
    /// `W − B, x_g·W − x_b·B, y_g·W − y_b·B, z_g·W − z_b·B`.
    pub const RESTORING: usize = 21;
    /// `K`, row by row (degree of freedom `i`, then input `j`).
    pub const GAIN: usize = 25;

    /// The layout of a model with `n_in` inputs.
    pub const fn of(n_in: usize) -> Layout {
        Layout { n_in }
    }
    /// Quadratic terms `Q`, one per input.
    pub const fn quad(&self) -> usize {
        Self::GAIN + 6 * self.n_in
    }
    /// Dead bands `δ ≥ 0`, one per input.
    pub const fn dead_band(&self) -> usize {
        self.quad() + self.n_in
    }
    /// Biases `b`, one per degree of freedom.
    pub const fn bias(&self) -> usize {
        self.dead_band() + self.n_in
    }
    /// The alignment `α ∈ [0, 1]`.
    pub const fn align(&self) -> usize {
        self.bias() + 6
    }
    /// Number of parameters.
    pub const fn count(&self) -> usize {
        self.align() + 1
    }
}

/// Why physics parameters were refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum PhysError {
    /// No inputs, or more than [`PHYS_MAX_INPUTS`].
    InputCount,
    /// Sub-steps outside `1..=`[`PHYS_MAX_SUBSTEPS`].
    Substeps,
    /// The flat parameter vector has the wrong length.
    ParamCount,
    /// A parameter is NaN, infinite or beyond ±[`COEF_LIMIT`].
    NonFinite {
        /// Index in the flat vector.
        index: usize,
    },
    /// A mass, damping or dead band below its bound (mass under
    /// [`MASS_MIN`], damping or dead band < 0), or the alignment outside
    /// [0, 1].
    OutOfRange {
        /// Index in the flat vector.
        index: usize,
    },
    /// The mass matrix is not positive definite (or so close to singular
    /// that an entry of its inverse exceeds [`INVERSE_LIMIT`]).
    NotPositiveDefinite,
    /// The sample time is not a finite number > 0.
    SampleTime,
    /// A model file whose states are not `u v w p q r phi theta` (and
    /// outputs `u v w p q r`), in this order.
    States,
}

impl core::fmt::Display for PhysError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            PhysError::InputCount => write!(f, "1 to {PHYS_MAX_INPUTS} inputs"),
            PhysError::Substeps => write!(f, "1 to {PHYS_MAX_SUBSTEPS} RK4 steps per sample"),
            PhysError::ParamCount => write!(f, "the parameter count does not match the inputs"),
            PhysError::NonFinite { index } => {
                write!(f, "coefficient {index} is not finite or out of range")
            }
            PhysError::OutOfRange { index } => write!(
                f,
                "coefficient {index} is outside its bounds (mass > 0, damping and dead band ≥ 0, alignment in [0, 1])"
            ),
            PhysError::NotPositiveDefinite => {
                write!(f, "the mass matrix is not positive definite (or nearly singular)")
            }
            PhysError::SampleTime => write!(f, "the sample time must be a finite number > 0"),
            PhysError::States => write!(
                f,
                "a physics model's states are u v w p q r phi theta and its outputs u v w p q r"
            ),
        }
    }
}

impl core::error::Error for PhysError {}

/// The fields of a [`Physics`] model, for building one at compile time (a
/// build script turns a model file into a `static` of these); see the
/// module documentation for their meaning. `m_inv` is `M⁻¹` as
/// [`Physics::from_flat`] computes it.
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct PhysParts<T> {
    pub n_in: usize,
    pub substeps: usize,
    pub dt: T,
    pub mass: [T; 6],
    pub coupling: [T; 3],
    pub linear: [T; 6],
    pub quadratic: [T; 6],
    pub restoring: [T; 4],
    /// `gain[j][i]`: input `j` into degree of freedom `i`.
    pub gain: [[T; 6]; PHYS_MAX_INPUTS],
    pub quad: [T; PHYS_MAX_INPUTS],
    pub dead_band: [T; PHYS_MAX_INPUTS],
    pub bias: [T; 6],
    pub align: T,
    pub m_inv: [[T; 6]; 6],
    /// `substeps` as a float.
    pub steps: T,
    /// `dt / substeps`.
    pub h: T,
}

/// A physics model: the coefficients and `M⁻¹`. Its state is the
/// caller's ([`PhysState`]), so that the weights can be a `static` and
/// one model can propagate several states.
#[derive(Clone, Copy, Debug)]
pub struct Physics<T> {
    p: PhysParts<T>,
}

/// The state a [`Physics`] model propagates: `x = [u v w p q r φ θ]` and
/// the force of the previous sample (for the alignment).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhysState<T> {
    /// `u v w p q r φ θ`.
    pub x: [T; PHYS_STATES],
    /// The input map's force of the previous sample.
    pub prev: [T; 6],
}

/// The full mass matrix of a diagonal and the couplings `m·x_g, m·y_g,
/// m·z_g` (the pattern of `M_RB`'s off-diagonal blocks).
pub fn mass_matrix<T: Real>(diag: &[T; 6], c: &[T; 3]) -> [[T; 6]; 6] {
    let mut m = [[T::zero(); 6]; 6];
    for i in 0..6 {
        m[i][i] = diag[i];
    }
    let [x, y, z] = *c;
    let mut set = |i: usize, j: usize, v: T| {
        m[i][j] = v;
        m[j][i] = v;
    };
    set(0, 4, z);
    set(0, 5, -y);
    set(1, 3, -z);
    set(1, 5, x);
    set(2, 3, y);
    set(2, 4, -x);
    m
}

/// The inverse of a symmetric positive definite 6×6 matrix by
/// Gauss–Jordan elimination without pivoting (stable for such a matrix),
/// or `None` when a pivot is not positive (not positive definite).
pub fn spd_inverse<T: Real>(a: &[[T; 6]; 6]) -> Option<[[T; 6]; 6]> {
    let mut m = *a;
    let mut inv = [[T::zero(); 6]; 6];
    for i in 0..6 {
        inv[i][i] = T::one();
    }
    for c in 0..6 {
        let d = m[c][c];
        if !(d > T::zero()) || !d.is_finite() {
            return None;
        }
        let r = T::one() / d;
        for j in 0..6 {
            m[c][j] = m[c][j] * r;
            inv[c][j] = inv[c][j] * r;
        }
        for i in 0..6 {
            if i != c {
                let f = m[i][c];
                for j in 0..6 {
                    m[i][j] = m[i][j] - f * m[c][j];
                    inv[i][j] = inv[i][j] - f * inv[c][j];
                }
            }
        }
    }
    Some(inv)
}

impl<T: Real> Physics<T> {
    /// A model from the flat parameter vector (the [`Layout`] of `n_in`
    /// inputs), `substeps` RK4 steps per sample of `dt` s. Refuses
    /// non-finite values, masses ≤ 0, negative damping or dead bands, an
    /// alignment outside [0, 1] and a mass matrix that is not positive
    /// definite.
    pub fn from_flat(n_in: usize, substeps: usize, dt: T, p: &[T]) -> Result<Self, PhysError> {
        Self::from_flat_iter(n_in, substeps, dt, p.iter().copied(), p.len())
    }

    /// [`Physics::from_flat`] from `len` values of an iterator.
    pub fn from_flat_iter(
        n_in: usize,
        substeps: usize,
        dt: T,
        values: impl Iterator<Item = T>,
        len: usize,
    ) -> Result<Self, PhysError> {
        if n_in == 0 || n_in > PHYS_MAX_INPUTS {
            return Err(PhysError::InputCount);
        }
        if substeps == 0 || substeps > PHYS_MAX_SUBSTEPS {
            return Err(PhysError::Substeps);
        }
        if !(dt > T::zero()) || !dt.is_finite() {
            return Err(PhysError::SampleTime);
        }
        let l = Layout::of(n_in);
        if len != l.count() {
            return Err(PhysError::ParamCount);
        }
        let z = T::zero();
        let mut p = PhysParts {
            n_in,
            substeps,
            dt,
            mass: [z; 6],
            coupling: [z; 3],
            linear: [z; 6],
            quadratic: [z; 6],
            restoring: [z; 4],
            gain: [[z; 6]; PHYS_MAX_INPUTS],
            quad: [z; PHYS_MAX_INPUTS],
            dead_band: [z; PHYS_MAX_INPUTS],
            bias: [z; 6],
            align: z,
            m_inv: [[z; 6]; 6],
            steps: <T as num_traits::NumCast>::from(substeps).unwrap_or(T::one()),
            h: z,
        };
        p.h = dt / p.steps;
        let lim = T::of(COEF_LIMIT);
        let mut n = 0;
        for (i, v) in values.take(len).enumerate() {
            n += 1;
            if !v.is_finite() || v.abs() > lim {
                return Err(PhysError::NonFinite { index: i });
            }
            let bad = PhysError::OutOfRange { index: i };
            match i {
                0..6 if !(v >= T::of(MASS_MIN)) => return Err(bad),
                0..6 => p.mass[i] = v,
                6..9 => p.coupling[i - 6] = v,
                9..21 if v < z => return Err(bad),
                9..15 => p.linear[i - 9] = v,
                15..21 => p.quadratic[i - 15] = v,
                21..25 => p.restoring[i - 21] = v,
                _ if i < l.quad() => p.gain[(i - 25) % n_in][(i - 25) / n_in] = v,
                _ if i < l.dead_band() => p.quad[i - l.quad()] = v,
                _ if i < l.bias() && v < z => return Err(bad),
                _ if i < l.bias() => p.dead_band[i - l.dead_band()] = v,
                _ if i < l.align() => p.bias[i - l.bias()] = v,
                _ if !(v >= z && v <= T::one()) => return Err(bad),
                _ => p.align = v,
            }
        }
        if n != len {
            return Err(PhysError::ParamCount);
        }
        p.m_inv = spd_inverse(&mass_matrix(&p.mass, &p.coupling))
            .filter(|m| m.iter().flatten().all(|v| v.abs() <= T::of(INVERSE_LIMIT)))
            .ok_or(PhysError::NotPositiveDefinite)?;
        Ok(Self::from_parts(p))
    }

    /// A model from its fields (`m_inv` as [`Physics::from_flat`] computes
    /// it; [`Physics::validate`] checks them).
    pub const fn from_parts(p: PhysParts<T>) -> Self {
        Physics { p }
    }

    /// The fields, as [`Physics::from_parts`] takes them.
    pub fn parts(&self) -> PhysParts<T> {
        self.p
    }

    /// Checks the fields as [`Physics::from_flat`] does (bounds and
    /// finiteness), and that `m_inv`, `steps` and `h` are the values it
    /// computes, bit for bit.
    pub fn validate(&self) -> Result<(), PhysError> {
        let p = &self.p;
        if p.n_in == 0 || p.n_in > PHYS_MAX_INPUTS {
            return Err(PhysError::InputCount);
        }
        if p.substeps == 0 || p.substeps > PHYS_MAX_SUBSTEPS {
            return Err(PhysError::Substeps);
        }
        if !(p.dt > T::zero()) || !p.dt.is_finite() {
            return Err(PhysError::SampleTime);
        }
        let l = Layout::of(p.n_in);
        let lim = T::of(COEF_LIMIT);
        // Every coefficient finite and within its bounds, in the flat
        // order (one loop: the image keeps this small).
        let mut flat = [T::zero(); Layout::of(PHYS_MAX_INPUTS).count()];
        let n = self.to_flat(&mut flat);
        for (i, v) in flat[..n].iter().enumerate() {
            if !v.is_finite() || v.abs() > lim {
                return Err(PhysError::NonFinite { index: i });
            }
            let low = if i < Layout::COUPLING {
                T::of(MASS_MIN)
            } else if (Layout::LINEAR..Layout::RESTORING).contains(&i)
                || (l.dead_band()..l.bias()).contains(&i)
                || i == l.align()
            {
                T::zero()
            } else {
                -lim
            };
            if !(*v >= low) || (i == l.align() && !(*v <= T::one())) {
                return Err(PhysError::OutOfRange { index: i });
            }
        }
        let inv = spd_inverse(&mass_matrix(&p.mass, &p.coupling))
            .ok_or(PhysError::NotPositiveDefinite)?;
        let steps = <T as num_traits::NumCast>::from(p.substeps).unwrap_or(T::one());
        // Equal values (none is NaN: the inverse of a checked matrix).
        let mut same = steps == p.steps && p.dt / steps == p.h;
        for (a, b) in inv.iter().flatten().zip(p.m_inv.iter().flatten()) {
            same &= *a == *b && a.abs() <= T::of(INVERSE_LIMIT);
        }
        if same {
            Ok(())
        } else {
            Err(PhysError::NotPositiveDefinite)
        }
    }

    /// Writes the flat parameter vector into `out` (at least
    /// [`Layout::count`] long) and returns its length.
    pub fn to_flat(&self, out: &mut [T]) -> usize {
        let p = &self.p;
        let n_in = p.n_in.min(PHYS_MAX_INPUTS);
        let mut all = [T::zero(); Layout::of(PHYS_MAX_INPUTS).count()];
        let mut k = 0;
        let mut push = |vs: &[T]| {
            for v in vs {
                all[k] = *v;
                k += 1;
            }
        };
        push(&p.mass);
        push(&p.coupling);
        push(&p.linear);
        push(&p.quadratic);
        push(&p.restoring);
        for i in 0..6 {
            for j in 0..n_in {
                push(&[p.gain[j][i]]);
            }
        }
        push(&p.quad[..n_in]);
        push(&p.dead_band[..n_in]);
        push(&p.bias);
        push(&[p.align]);
        let n = k.min(out.len());
        out[..n].copy_from_slice(&all[..n]);
        n
    }

    /// The number of inputs (forces) the model takes.
    pub fn n_inputs(&self) -> usize {
        self.p.n_in
    }

    /// RK4 steps per sample.
    pub fn substeps(&self) -> usize {
        self.p.substeps
    }

    /// Sample time, s.
    pub fn dt(&self) -> T {
        self.p.dt
    }

    /// Number of parameters ([`Layout::count`]).
    pub fn param_count(&self) -> usize {
        Layout::of(self.p.n_in).count()
    }
}

#[cfg(test)]
mod tests;
