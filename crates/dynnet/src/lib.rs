//! The dynamic neural network of Żak (2009) — neurons with an IIR filter
//! between the weighted sum and the activation — as a `no_std`,
//! allocation-free library that runs the same forward pass in `f64` (the
//! trainer) and `f32` (the controller).
//!
//! # Layers of the design
//!
//! * **Neuron** (`docs/model.md` §5): `φ = Σ wᵢxᵢ + c` (eq. 7) → IIR filter of
//!   order n, `γ(k) = −Σ a_m γ(k−m) + Σ b_m φ(k−m)` (eq. 8) →
//!   `y = F(g_s·γ)` (eq. 9).
//! * **Filter** ([`filter`]): order n as cascaded second-order sections in
//!   transposed direct form II (robust in `f32`), stable by construction
//!   through a parametrisation over the stability triangle with pole radius
//!   ≤ [`POLE_RADIUS`]; [`Network::direct_form`] recovers eq. 8's `a`, `b`.
//! * **Network** ([`Network`]): layers fully connected between neighbours,
//!   no recurrent or skip connections, capacities as const generics
//!   (`L` layers, `N` neurons per layer, `W` weights, `S` sections), input
//!   and output normalisation inside, "from rest" initialisation
//!   ([`Network::reset_to_rest`]). A `Network` that exists is valid and
//!   stable; [`Network::step`] never panics.
//! * **Non-finite inputs**: the sample is rejected — states untouched, the
//!   previous output repeated, [`StepError::NonFiniteInput`] returned — and
//!   finite inputs are clamped to ±[`INPUT_CLAMP`] standard deviations, so
//!   no input can poison the filter states.
//! * **Model file** ([`model`]): postcard with magic, version and CRC-32;
//!   [`load`] validates everything and returns a typed [`LoadError`].
//!
//! ```
//! let bytes = include_bytes!("../tests/fixtures/reference.rvnt");
//! let model = dynnet::load::<2, 16, 160, 1>(bytes).unwrap();
//! let mut net = model.network;
//! let mut y = [0.0f32; 6];
//! net.reset_to_rest(&[0.0, 0.0, 0.0], &mut y).unwrap();
//! net.step(&[460.0, 0.0, 0.0], &mut y).unwrap();
//! assert!(y.iter().all(|v| v.is_finite()));
//! ```
#![cfg_attr(not(any(test, feature = "std")), no_std)]
#![deny(unsafe_code)]
#![warn(missing_docs)]

pub mod activation;
#[cfg(all(target_arch = "arm", target_abi = "eabihf"))]
mod arm;
pub mod filter;
pub mod hybrid;
pub mod model;
pub mod network;
pub mod physics;
pub mod real;
pub mod statespace;

pub use activation::{fast_tanh, Activation, FAST_TANH_MAX_ERROR};
pub use filter::{Section, SectionState, POLE_RADIUS};
pub use model::{
    load, load_any, load_hybrid, load_into, load_physics, load_state_space, load_state_space_into,
    AnyModel, Channel, CurrentUse, HybridModel, LoadError, Model, ModelMeta, PhysicsModel,
    StateSpaceModel, MAGIC, MAX_CHANNELS, VERSION,
};
pub use network::{
    param_count, LayerShape, NetError, NetParts, NetState, NetWeights, Network, NoTrace, StepError,
    Tracer, INPUT_CLAMP,
};
pub use physics::{PhysParts, PhysState, Physics};
pub use real::Real;
pub use statespace::{Hidden, SsParts, StateSpace, StateSpaceShape, STATE_SIGMAS};

/// Capacity of the reference network of the controller: 3 inputs → 16 tanh
/// → 6 linear, filter order 2 (`L = 2`, `N = 16`, `W = 160`, `S = 1`).
pub type RefNetwork<T> = Network<T, 2, 16, 160, 1>;
/// The weights of a [`RefNetwork`] (what an MCU keeps in flash).
pub type RefNetWeights<T> = NetWeights<T, 2, 16, 160, 1>;
/// The memory of a [`RefNetwork`].
pub type RefNetState<T> = NetState<T, 2, 16, 1>;
/// The fields of [`RefNetWeights`], for a build script.
pub type RefNetParts<T> = NetParts<T, 2, 16, 160, 1>;
/// A generous host-side capacity (trainer): 4 layers of up to 64 neurons,
/// order up to 4.
pub type HostNetwork<T> = Network<T, 4, 64, 8192, 2>;
/// States of an [`McuStateSpace`] at most.
pub const MCU_STATES: usize = 10;
/// The state-space model the controller flies: up to [`MCU_STATES`]
/// states (the measured ones and latent ones), 4 inputs, two hidden
/// layers of up to 32 neurons.
pub type McuStateSpace<T> = StateSpace<T, MCU_STATES, 4, 32, 32>;
/// The fields of an [`McuStateSpace`], for a build script.
pub type McuSsParts<T> = SsParts<T, MCU_STATES, 4, 32, 32>;
/// A generous host-side state-space capacity (trainer, evaluator): 12
/// states, 8 inputs, two hidden layers of up to 64 neurons.
pub type HostStateSpace<T> = StateSpace<T, 12, 8, 64, 64>;
/// A model file of either kind at the controller's capacities
/// ([`RefNetwork`], [`McuStateSpace`]).
pub type McuModel<'a> = AnyModel<'a, 2, 16, 160, 1, MCU_STATES, 4, 32, 32>;
/// A model file of either kind at the host's capacities ([`HostNetwork`],
/// [`HostStateSpace`]).
pub type HostModel<'a> = AnyModel<'a, 4, 64, 8192, 2, 12, 8, 64, 64>;
