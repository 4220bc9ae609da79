//! The recurrent neural state-space model: the physical state
//! `x` (e.g. `[u v w p q r φ θ]`) is the memory, and one or two tanh layers
//! give its increment:
//!
//! ```text
//! x̂ = (x − μ_x)/σ_x,   û = clamp((u − μ_u)/σ_u)
//! z = F(W₁ · [x̂; û] + b₁)             (h neurons)
//! z ← F(W₁₂ · z + b₁₂)                 (second layer, h₂ neurons, optional)
//! d = b₂ + L_u · û + W₂ · z + L_x · x̂  (the linear part L optional)
//! x(k+1) = x(k) + Δt · S ⊙ d
//! y(k)   = x(k)[..n_out]            (the velocity part)
//! ```
//!
//! With the linear part `L = [L_x L_u]` (`StateSpaceShape::linear`), the
//! normalised step is `x̂⁺ = A·x̂ + B·û + B_z·z + b` with
//! `A = I + diag(Δt·S/σ_x)·L_x`: the form in which the trainer keeps the
//! model contracting for every parameter value (host-tools'
//! `identify::state_space::stable`, `docs/model.md` §9). Without it (older files), `A = I`
//! and the network alone gives the increment.
//!
//! `F` is `tanh` (libm) or the fast rational tanh
//! ([`Activation::FastTanh`]: one division, no `exp`, what an MCU wants).
//!
//! Because the state is the velocity itself, an estimator can start it from
//! a DVL fix ([`StateSpace::set_state`]) and correct it at every fix. Same
//! guarantees as [`Network`](crate::Network): no allocation, generic
//! `f32`/`f64`, non-finite inputs rejected, and the state is kept within
//! `μ_x ± STATE_SIGMAS·σ_x` (a caller-owned state is clamped into it when
//! a step reads it), so it can never diverge to infinity.

use crate::activation::{fast_tanh_layer, Activation};
use crate::network::{NetError, StepError, INPUT_CLAMP, PARAM_LIMIT, SCALE_LIMIT};
use crate::real::Real;

/// The state is clamped to `μ_x ± STATE_SIGMAS·σ_x`.
pub const STATE_SIGMAS: f64 = 100.0;

/// The shape of a state-space model: `nx` states (the first `n_out` are
/// the outputs), `nu` inputs, hidden layers of `h` and `h2` neurons
/// (`h2 = 0`: one hidden layer), and the hidden layers' activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StateSpaceShape {
    /// States (the first `n_out` are the outputs).
    pub nx: usize,
    /// Inputs (thrust or commands).
    pub nu: usize,
    /// Neurons of the first hidden layer.
    pub h: usize,
    /// Neurons of the second hidden layer (0: none).
    pub h2: usize,
    /// Outputs: the first `n_out` states.
    pub n_out: usize,
    /// Activation of both hidden layers: [`Activation::Tanh`] or
    /// [`Activation::FastTanh`].
    pub activation: Activation,
    /// Whether the parameters hold the linear part `L = [L_x L_u]` (`nx`
    /// rows of `nx + nu`); without it `L` is zero.
    pub linear: bool,
}

impl StateSpaceShape {
    /// Number of runtime parameters of a model of this shape (the
    /// [`StateSpace::to_flat`] length: normalisation, scales, weights and
    /// biases).
    pub const fn param_count(&self) -> usize {
        let (nx, nu, h, h2) = (self.nx, self.nu, self.h, self.h2);
        let last = if h2 == 0 { h } else { h2 };
        let lin = if self.linear { nx * (nx + nu) } else { 0 };
        3 * nx + 2 * nu + h * (nx + nu) + h + h2 * h + h2 + nx * last + nx + lin
    }
}

/// The hidden layers of one step ([`StateSpace::step_hidden`]): each
/// layer's outputs `z` and the activation's derivative `F'` at its
/// pre-activation.
#[derive(Clone, Copy, Debug)]
pub struct Hidden<T, const H: usize, const H2: usize> {
    /// First layer's outputs.
    pub z1: [T; H],
    /// `F'` of the first layer.
    pub d1: [T; H],
    /// Second layer's outputs.
    pub z2: [T; H2],
    /// `F'` of the second layer.
    pub d2: [T; H2],
}

impl<T: Real, const H: usize, const H2: usize> Default for Hidden<T, H, H2> {
    fn default() -> Self {
        let z = T::zero();
        Hidden {
            z1: [z; H],
            d1: [z; H],
            z2: [z; H2],
            d2: [z; H2],
        }
    }
}

/// The fields of a [`StateSpace`], for building one at compile time (a
/// build script turns a model file into a `static` of these, so that the
/// weights stay in flash); see [`StateSpace::from_flat`] for their meaning.
/// Unused entries are ignored.
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct SsParts<T, const NX: usize, const NU: usize, const H: usize, const H2: usize> {
    pub shape: StateSpaceShape,
    pub dt: T,
    pub x_mean: [T; NX],
    pub x_std: [T; NX],
    /// `1 / x_std`, rounded as the loader rounds it.
    pub x_inv: [T; NX],
    /// The state's bounds `μ_x ∓ STATE_SIGMAS·σ_x`, rounded as the loader
    /// rounds them.
    pub x_lo: [T; NX],
    /// The upper bounds `μ_x + STATE_SIGMAS·σ_x`, rounded as `x_lo`.
    pub x_hi: [T; NX],
    pub u_mean: [T; NU],
    pub u_std: [T; NU],
    /// `1 / u_std`, rounded as the loader rounds it.
    pub u_inv: [T; NU],
    pub scale: [T; NX],
    /// `Δt·S`, rounded as the loader rounds it (a step's increment is
    /// `(Δt·S)·d`, bit for bit `Δt·S·d` as written left to right).
    pub dt_scale: [T; NX],
    /// `W₁`'s state part by columns: `w1x[i][j]` weighs state `i` into
    /// neuron `j` (column-major, so that a step streams it).
    pub w1x: [[T; H]; NX],
    /// `W₁`'s input part by columns: `w1u[i][j]` weighs input `i` into
    /// neuron `j`.
    pub w1u: [[T; H]; NU],
    pub b1: [T; H],
    /// `W₁₂` by columns: `w12[i][j]` weighs first-layer neuron `i` into
    /// second-layer neuron `j`.
    pub w12: [[T; H2]; H],
    pub b12: [T; H2],
    /// `W₂` by columns: `w2[j][i]` weighs hidden neuron `j` into state `i`.
    pub w2: [[T; NX]; H],
    pub b2: [T; NX],
    /// `L_x` by columns: `lx[j][i]` weighs state `j` into state `i`'s
    /// increment.
    pub lx: [[T; NX]; NX],
    /// `L_u` by columns: `lu[j][i]` weighs input `j` into state `i`'s
    /// increment.
    pub lu: [[T; NX]; NU],
}

/// A state-space model with capacities `NX` states, `NU` inputs, `H`
/// neurons in the first hidden layer and `H2` in the optional second one
/// (which must also fit in `H`; `H2 = 0`: one layer only).
#[derive(Clone, Debug)]
pub struct StateSpace<T, const NX: usize, const NU: usize, const H: usize, const H2: usize = 0> {
    nx: usize,
    nu: usize,
    h: usize,
    h2: usize,
    n_out: usize,
    act: Activation,
    dt: T,
    x_mean: [T; NX],
    x_std: [T; NX],
    x_inv: [T; NX],
    x_lo: [T; NX],
    x_hi: [T; NX],
    u_mean: [T; NU],
    u_std: [T; NU],
    u_inv: [T; NU],
    scale: [T; NX],
    dt_scale: [T; NX],
    w1x: [[T; H]; NX],
    w1u: [[T; H]; NU],
    b1: [T; H],
    w12: [[T; H2]; H],
    b12: [T; H2],
    w2: [[T; NX]; H],
    b2: [T; NX],
    linear: bool,
    lx: [[T; NX]; NX],
    lu: [[T; NX]; NU],
    x: [T; NX],
}

mod build;
mod kernel;
mod pair;
mod step;
