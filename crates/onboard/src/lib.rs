//! The controller application that flies on the vehicle — and runs
//! unchanged in `firmware-sim` and the MCU image.
//!
//! One [`Controller::tick`] per control period (default 0.1 s) takes the
//! operator's stick deflections and the sensor readings of this tick (plain
//! data, [`Sticks`] and [`Sensors`]) and returns the thrust command and the
//! state estimate ([`Output`]). No allocation, no panics, `f32`.
//!
//! # Estimator
//!
//! The dynnet network predicts the **water-relative** body velocity
//! `ν̂_r` from the thrust command (the trainer's default `--current
//! relative`). A slowly varying ocean current `ĉ` (NED) is tracked as the
//! low-passed difference between the DVL's ground velocity and the network,
//! so that
//!
//! * with a valid DVL fix, the linear velocity estimate is the DVL's and `ĉ`
//!   is updated: `ĉ ← ĉ + (dt/T_c)·(R·(v_dvl − ν̂_r) − ĉ)`;
//! * when the DVL is stale (dropout), the estimate is `ν̂_r + Rᵀ·ĉ`.
//!
//! With a **state-space** model (`rovnet train --model statespace`, whose
//! state is the water-relative velocity itself, plus the attitude as the
//! gravity direction in body axes `g = [−sθ, cθ·sφ, cθ·cφ]`, or as roll and
//! pitch in older models), the
//! same model weights propagate two states: an open-loop one, driven by the
//! thrust alone (it tracks the current exactly as the network does), and a
//! corrected one that is reset to the DVL fix (`ν_r ← v_dvl − Rᵀ·ĉ`, or
//! blended with [`Config::fix_gain`] < 1) at every fix, its rates and
//! attitude set from the AHRS at every tick, and propagated by the model
//! between fixes: during a dropout it carries the last fix forward with the
//! vehicle's learned dynamics.
//!
//! Angular rates and attitude come from the AHRS (the model's rates when
//! the AHRS is missing), depth from the pressure sensor. The NED position is
//! dead-reckoned, `p ← p + dt·R(Θ)·v̂`, with `z` reset to the measured
//! depth. Values that are non-finite or out of range are rejected (never
//! propagated) and flagged.
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![warn(missing_docs)]

use dynnet::RefNetwork;

/// Stick deflections, each in [−1, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sticks {
    /// Surge (forward +).
    pub surge: f32,
    /// Heave (down +).
    pub heave: f32,
    /// Yaw (starboard +).
    pub yaw: f32,
}

/// AHRS reading: attitude and body rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Ahrs {
    /// Roll, pitch, yaw (ZYX Euler), rad.
    pub attitude: [f32; 3],
    /// p, q, r, rad/s.
    pub rates: [f32; 3],
}

/// The sensor readings available this tick (`None` = no new reading).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sensors {
    /// DVL body velocity over ground u, v, w, m/s.
    pub dvl: Option<[f32; 3]>,
    /// Attitude and rates from the AHRS, if it gave a reading this tick.
    pub ahrs: Option<Ahrs>,
    /// Depth from the pressure sensor, m (down +).
    pub depth: Option<f32>,
}

/// The state estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Estimate {
    /// Body velocities over ground u v w p q r.
    pub nu: [f32; 6],
    /// NED position, m.
    pub position: [f32; 3],
    /// Attitude φ θ ψ, rad.
    pub attitude: [f32; 3],
    /// Estimated ocean current, NED, m/s.
    pub current: [f32; 3],
}

/// Health flags (bits of [`Output::flags`]).
pub mod flags {
    /// The model blob is missing or invalid: no network aiding.
    pub const MODEL_INVALID: u16 = 1 << 0;
    /// No DVL fix within the timeout: the network carries the velocity.
    pub const DVL_STALE: u16 = 1 << 1;
    /// A DVL reading was rejected this tick (non-finite or out of range).
    pub const DVL_REJECTED: u16 = 1 << 2;
    /// An AHRS reading was rejected this tick.
    pub const AHRS_REJECTED: u16 = 1 << 3;
    /// A depth reading was rejected this tick.
    pub const DEPTH_REJECTED: u16 = 1 << 4;
    /// A stick value was non-finite (treated as 0).
    pub const STICK_REJECTED: u16 = 1 << 5;
    /// The network's output was outside the plausible range (clamped).
    pub const ESTIMATOR_SATURATED: u16 = 1 << 6;
    /// The thrust command hit its limit or rate limit.
    pub const TAU_LIMITED: u16 = 1 << 7;
    /// No AHRS reading within the timeout: attitude is held.
    pub const AHRS_STALE: u16 = 1 << 8;
    /// A τ given to [`Controller::estimate`](super::Controller::estimate)
    /// was non-finite (treated as 0).
    pub const THRUST_REJECTED: u16 = 1 << 9;
}

/// What a tick returns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Output {
    /// Thrust command τ_X, τ_Z, τ_N (N, N, N·m).
    pub tau: [f32; 3],
    /// The estimator's velocity and position after this tick.
    pub estimate: Estimate,
    /// Status bits of this tick, from [`flags`].
    pub flags: u16,
}

/// The controller's settings: period, thrust limits, stick shaping, timeouts and speed limit.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// Control period, s.
    pub dt: f32,
    /// Thrust limits τ_X, τ_Z, τ_N.
    pub tau_max: [f32; 3],
    /// Stick deadband (fraction of full deflection).
    pub deadband: f32,
    /// Expo: 0 = linear, 1 = cubic.
    pub expo: f32,
    /// Thrust rate limit, full scale per second.
    pub rate_limit: f32,
    /// A DVL older than this is stale, s.
    pub dvl_timeout: f32,
    /// An AHRS older than this is stale, s.
    pub ahrs_timeout: f32,
    /// Time constant of the current estimate, s.
    pub current_time_constant: f32,
    /// Plausible |linear velocity|, m/s (beyond: rejected / clamped).
    pub max_speed: f32,
    /// Plausible |angular rate|, rad/s.
    pub max_rate: f32,
    /// Plausible depth range, m.
    pub max_depth: f32,
    /// Heading hold: with the yaw stick centred, τ_N holds the heading the
    /// vehicle had when the stick was released (ROV hulls are yaw-unstable
    /// in a cross current: the Munk moment turns them).
    pub heading_hold: bool,
    /// Heading-hold proportional gain, N·m/rad.
    pub heading_kp: f32,
    /// Heading-hold rate gain, N·m/(rad/s).
    pub heading_kd: f32,
    /// State-space models only: weight of a DVL fix in the corrected
    /// velocity state, in (0, 1] (1 = reset the state to the fix).
    pub fix_gain: f32,
}

impl Config {
    /// zak110, the paper's vehicle (`vehicles/zak110.toml`), at 10 Hz.
    pub const ZAK110: Config = Config {
        dt: 0.1,
        tau_max: [460.0, 300.0, 120.0],
        deadband: 0.05,
        expo: 0.0,
        rate_limit: 2.0,
        dvl_timeout: 0.5,
        ahrs_timeout: 0.5,
        current_time_constant: 20.0,
        max_speed: 5.0,
        max_rate: 5.0,
        max_depth: 6000.0,
        heading_hold: true,
        heading_kp: 150.0,
        heading_kd: 150.0,
        fix_gain: 1.0,
    };
}

/// The network type the controller runs (capacity of the reference
/// network: 3 → 16 → 6, order ≤ 2).
pub type Net = RefNetwork<f32>;

/// The weights of a [`Net`]: what stays in flash.
pub type NetWeights = dynnet::RefNetWeights<f32>;

/// The memory of a [`Net`]: what the controller keeps in RAM.
pub type NetState = dynnet::RefNetState<f32>;

/// The state-space model type the controller runs (capacity: 10 states
/// — u v w p q r, the attitude and latent states —, 4 inputs, one or two
/// hidden layers of up to 32 neurons).
pub type SsNet = dynnet::McuStateSpace<f32>;

/// Most states of a state-space model the controller flies.
pub const SS_CAP: usize = dynnet::MCU_STATES;

/// A state of the state-space model (its first `nx` entries).
pub type SsState = [f32; SS_CAP];

/// The measured states of a state-space model the controller flies (after
/// them come its latent states, if any: `latent1`, `latent2`, …, which no
/// sensor measures and the model alone propagates).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Measured {
    /// u v w p q r.
    Velocities,
    /// u v w p q r φ θ.
    Euler,
    /// u v w p q r g_x g_y g_z (the gravity direction in body axes).
    Gravity,
}

impl Measured {
    /// How many states are measured.
    pub const fn count(self) -> usize {
        match self {
            Measured::Velocities => 6,
            Measured::Euler => 8,
            Measured::Gravity => 9,
        }
    }

    /// The measured states of a model with these state names (outputs
    /// first) and `nx` states, and how many latent states follow them;
    /// `None` for states the controller cannot fill. Without names (a
    /// format-1 file): 6, 8 or 9 states as their count says, no latent.
    pub fn of<'a>(
        nx: usize,
        names: impl Iterator<Item = &'a str> + Clone,
    ) -> Option<(Measured, usize)> {
        if names.clone().next().is_none() {
            return match nx {
                6 => Some((Measured::Velocities, 0)),
                8 => Some((Measured::Euler, 0)),
                9 => Some((Measured::Gravity, 0)),
                _ => None,
            };
        }
        const V: [&str; 6] = ["u", "v", "w", "p", "q", "r"];
        let mut it = names.clone();
        if !V.iter().all(|v| it.next() == Some(*v)) {
            return None;
        }
        let rest = |k: usize| names.clone().skip(k);
        let m = if rest(6).take(2).eq(["phi", "theta"]) {
            Measured::Euler
        } else if rest(6).take(3).eq(["g_x", "g_y", "g_z"]) {
            Measured::Gravity
        } else {
            Measured::Velocities
        };
        let latent = rest(m.count()).count();
        let named = rest(m.count()).all(|n| n.starts_with("latent"));
        (named && m.count() + latent == nx && nx <= SS_CAP).then_some((m, latent))
    }

    /// The rest state: zero velocity, level attitude (`g = [0, 0, 1]`),
    /// latent states zero (what their encoder gives at rest).
    pub fn rest(self) -> SsState {
        let mut x = [0.0f32; SS_CAP];
        if self == Measured::Gravity {
            x[8] = 1.0;
        }
        x
    }
}

/// The physics model the controller flies (Fossen's equations with
/// identified coefficients; its state `u v w p q r φ θ`).
pub type PhysNet = dynnet::Physics<f32>;

/// The physics model's states in the controller.
#[derive(Clone, Copy, Debug, Default)]
struct PhysStates {
    /// Corrected at every DVL fix.
    fused: [f32; 8],
    /// Driven by thrust alone.
    open: [f32; 8],
    /// The previous tick's force.
    prev: [f32; 6],
}

/// Storage for any kind of model, owned by the caller (a `static` on
/// the MCU, a `Box` on a desktop); the model file is loaded into it in
/// place.
#[derive(Debug)]
pub struct ModelStorage {
    /// The paper's dynamic network.
    pub network: Net,
    /// The recurrent state-space model.
    pub state_space: SsNet,
    /// The physics model (`None` until a physics or hybrid model file is
    /// loaded; a hybrid's residual goes into `state_space`).
    pub physics: Option<PhysNet>,
}

impl ModelStorage {
    /// Empty storage (valid placeholder models).
    pub fn placeholder() -> ModelStorage {
        ModelStorage {
            network: Net::placeholder(),
            state_space: SsNet::placeholder(),
            physics: None,
        }
    }
}

/// Which model the controller flies.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum ModelKind {
    /// No valid model: no aiding.
    None,
    /// The paper's dynamic network.
    Network,
    /// The recurrent state-space model.
    StateSpace,
    /// The physics model.
    Physics,
    /// The physics model plus a state-space residual.
    Hybrid,
}

/// A model whose weights live elsewhere, e.g. a `static` in flash that a
/// build script made from a model file (see the `mcu` crate), with the
/// names of its inputs and outputs. [`Controller::with_weights`] validates
/// it before flying it.
#[derive(Clone, Copy, Debug)]
pub struct ModelRef<'n> {
    /// The network's weights, as the build script laid them out.
    pub weights: WeightsRef<'n>,
    /// Input names (must be [`MODEL_INPUTS`]).
    pub inputs: &'n [&'n str],
    /// Output names (must be [`MODEL_OUTPUTS`]).
    pub outputs: &'n [&'n str],
    /// State names of a state-space model (outputs first, then the
    /// attitude and latent states; see [`Measured::of`]); empty: as many
    /// as the model has, 6, 8 or 9, none latent.
    pub states: &'n [&'n str],
}

/// Weights of any kind.
#[derive(Clone, Copy, Debug)]
pub enum WeightsRef<'n> {
    /// The paper's dynamic network.
    Network(&'n NetWeights),
    /// The recurrent state-space model.
    StateSpace(&'n SsNet),
    /// The physics model.
    Physics(&'n PhysNet),
    /// The hybrid (`dynnet::hybrid`): the physics model, the residual
    /// driven by the same inputs, the mask (bit `i`: it corrects output `i`).
    Hybrid(&'n PhysNet, &'n SsNet, u8),
}

// No allocation on the MCU, and one model at a time: the 328 B variant
// is the network's filter memory, held in place.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Model<'n> {
    /// The weights, and the network's memory.
    Network(&'n NetWeights, NetState),
    /// The weights, the open-loop state (driven by thrust alone), and
    /// which states are measured.
    StateSpace(&'n SsNet, SsState, Measured),
    /// The coefficients, the corrected and the open-loop state
    /// `u v w p q r φ θ`, and the previous tick's force (which both
    /// share).
    Physics(&'n PhysNet, PhysStates),
    /// The hybrid's parts and mask, the physics model's states, and the
    /// residual's state (one for both: it reads the inputs alone).
    Hybrid(&'n PhysNet, PhysStates, &'n SsNet, SsState, u8),
}

/// How the controller steps its model. [`Generic`] runs any shape; an MCU
/// image built for one model supplies a type whose methods call dynnet's
/// exact-shape kernels ([`dynnet::NetWeights::step_exact`],
/// [`dynnet::StateSpace::step_state_exact`]) with that model's dimensions,
/// so that the compiler unrolls the model's loops inside
/// [`Controller::tick`]. Both compute the same bits.
pub trait Kernels {
    /// The measured states of the state-space model these kernels step,
    /// when fixed at build time (an image built for one model: the tick's
    /// handling of them then compiles to that one case, and a model with
    /// other states is not flown); `None`: any, as the model's state names
    /// say ([`Measured::of`]).
    const MEASURED: Option<Measured> = None;
    /// Whether these kernels step this model (an exact-shape kernel steps
    /// one shape only; a controller with a model they do not fit flies
    /// without it and reports [`flags::MODEL_INVALID`]).
    fn fits(_model: WeightsRef<'_>) -> bool {
        true
    }
    /// Whether these kernels fly the hybrid (`false`: the tick's hybrid case
    /// compiles out, for an image built for other models).
    const HYBRID: bool = true;
    /// One network step ([`dynnet::NetWeights::step`]).
    #[inline(always)]
    fn net_step(
        w: &NetWeights,
        st: &mut NetState,
        x: &[f32],
        y: &mut [f32],
    ) -> Result<(), dynnet::StepError> {
        w.step(st, x, y)
    }
    /// One state-space step on a state the controller owns
    /// ([`dynnet::StateSpace::step_state`]).
    #[inline(always)]
    fn ss_step(
        m: &SsNet,
        x: &mut SsState,
        u: &[f32],
        y: &mut [f32],
    ) -> Result<(), dynnet::StepError> {
        m.step_state(x, u, y)
    }
    /// One state-space step of two states the controller owns with the
    /// same input ([`dynnet::StateSpace::step_pair`]): the same bits as
    /// two [`Kernels::ss_step`]s, for less work.
    #[inline(always)]
    fn ss_step_pair(
        m: &SsNet,
        xa: &mut SsState,
        xb: &mut SsState,
        u: &[f32],
        ya: &mut [f32],
        yb: &mut [f32],
    ) -> Result<(), dynnet::StepError> {
        m.step_pair(xa, xb, u, ya, yb)
    }
    /// One physics step of two states the controller owns with the same
    /// input and previous force ([`dynnet::Physics::step_pair`]).
    #[inline(always)]
    fn phys_step_pair(
        m: &PhysNet,
        xa: &mut [f32; 8],
        xb: &mut [f32; 8],
        prev: &mut [f32; 6],
        u: &[f32],
        ya: &mut [f32],
        yb: &mut [f32],
    ) -> Result<(), dynnet::StepError> {
        m.step_pair(xa, xb, prev, u, ya, yb)
    }
}

/// The kernels for any shape.
#[derive(Clone, Copy, Debug, Default)]
pub struct Generic;
impl Kernels for Generic {}

/// The controller state. The model's weights live outside it, never
/// changed: in storage the caller owns and loads a model file into (a
/// `Box` on a desktop, [`Controller::new`]) or in a `static` in flash
/// ([`Controller::with_weights`]); the controller holds only their
/// memory, so it is small and never copies the weights.
#[derive(Debug)]
pub struct Controller<'n, K: Kernels = Generic> {
    kernels: core::marker::PhantomData<K>,
    config: Config,
    model: Option<Model<'n>>,
    /// State-space models: the DVL-corrected state.
    fused: SsState,
    tau: [f32; 3],
    est: Estimate,
    dvl_age: f32,
    ahrs_age: f32,
    started: bool,
    heading_ref: Option<f32>,
    dvl_offset: [f32; 3],
}

/// The inputs a model must have, in this order, for the controller to
/// fly it (the model file's input names).
pub const MODEL_INPUTS: [&str; 3] = ["tau_x", "tau_z", "tau_n"];
/// The outputs a model must have, in this order.
pub const MODEL_OUTPUTS: [&str; 6] = ["u", "v", "w", "p", "q", "r"];

mod controller;
mod geometry;
pub mod link;
pub mod selftest;
#[cfg(test)]
mod tests;
mod tick;

pub use geometry::*;
