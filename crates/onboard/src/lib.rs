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
    /// AHRS.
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
}

/// What a tick returns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Output {
    /// Thrust command τ_X, τ_Z, τ_N (N, N, N·m).
    pub tau: [f32; 3],
    /// State estimate.
    pub estimate: Estimate,
    /// [`flags`] bits.
    pub flags: u16,
}

/// Controller settings.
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
    /// zak110 (`SPEC.md` §3.1) at 10 Hz.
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

/// The state-space model type the controller runs (capacity: 9 states —
/// u v w p q r and the gravity direction g_x g_y g_z —, 4 inputs, one or
/// two hidden layers of up to 32 neurons).
pub type SsNet = dynnet::McuStateSpace<f32>;

/// States of a state-space model the controller flies: the six velocities,
/// optionally followed by roll and pitch (8, older models) or by the
/// gravity direction in body axes (9).
pub const SS_STATES: [usize; 3] = [6, 8, 9];

/// The rest state of a state-space model with `nx` states: zero velocity,
/// level attitude (`g = [0, 0, 1]` for the gravity-direction states).
pub fn ss_rest_state(nx: usize) -> [f32; 9] {
    let mut x = [0.0f32; 9];
    if nx == 9 {
        x[8] = 1.0;
    }
    x
}

/// Storage for either kind of model, owned by the caller (a `static` on
/// the MCU, a `Box` on a desktop); the model file is loaded into it in
/// place.
#[derive(Debug)]
pub struct ModelStorage {
    /// The paper's dynamic network.
    pub network: Net,
    /// The recurrent state-space model.
    pub state_space: SsNet,
}

impl ModelStorage {
    /// Empty storage (valid placeholder models).
    pub fn placeholder() -> ModelStorage {
        ModelStorage {
            network: Net::placeholder(),
            state_space: SsNet::placeholder(),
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
}

/// A model whose weights live elsewhere, e.g. a `static` in flash that a
/// build script made from a model file (see the `mcu` crate), with the
/// names of its inputs and outputs. [`Controller::with_weights`] validates
/// it before flying it.
#[derive(Clone, Copy, Debug)]
pub struct ModelRef<'n> {
    /// The weights.
    pub weights: WeightsRef<'n>,
    /// Input names (must be [`MODEL_INPUTS`]).
    pub inputs: &'n [&'n str],
    /// Output names (must be [`MODEL_OUTPUTS`]).
    pub outputs: &'n [&'n str],
}

/// Weights of either kind.
#[derive(Clone, Copy, Debug)]
pub enum WeightsRef<'n> {
    /// The paper's dynamic network.
    Network(&'n NetWeights),
    /// The recurrent state-space model.
    StateSpace(&'n SsNet),
}

// No allocation on the MCU, and one model at a time: the 328 B variant
// is the network's filter memory, held in place.
#[allow(clippy::large_enum_variant)]
#[derive(Debug)]
enum Model<'n> {
    /// The weights, and the network's memory.
    Network(&'n NetWeights, NetState),
    /// The weights, and the open-loop state (driven by thrust alone).
    StateSpace(&'n SsNet, [f32; 9]),
}

/// How the controller steps its model. [`Generic`] runs any shape; an MCU
/// image built for one model supplies a type whose methods call dynnet's
/// exact-shape kernels ([`dynnet::NetWeights::step_exact`],
/// [`dynnet::StateSpace::step_state_exact`]) with that model's dimensions,
/// so that the compiler unrolls the model's loops inside
/// [`Controller::tick`]. Both compute the same bits.
pub trait Kernels {
    /// Whether these kernels step this model (an exact-shape kernel steps
    /// one shape only; a controller with a model they do not fit flies
    /// without it and reports [`flags::MODEL_INVALID`]).
    fn fits(_model: WeightsRef<'_>) -> bool {
        true
    }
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
        x: &mut [f32; 9],
        u: &[f32],
        y: &mut [f32],
    ) -> Result<(), dynnet::StepError> {
        m.step_state(x, u, y)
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
    fused: [f32; 9],
    tau: [f32; 3],
    est: Estimate,
    dvl_age: f32,
    ahrs_age: f32,
    started: bool,
    heading_ref: Option<f32>,
    dvl_offset: [f32; 3],
}

/// `v` limited to ±|l| (±0 for a NaN limit). Unlike `f32::clamp`, it
/// cannot panic on a configuration whose limit is negative or NaN.
fn within(v: f32, l: f32) -> f32 {
    let l = if l.is_nan() { 0.0 } else { libm::fabsf(l) };
    if v > l {
        l
    } else if v < -l {
        -l
    } else {
        v
    }
}

/// An angle wrapped to [−π, π).
pub fn wrap_pi(a: f32) -> f32 {
    let two_pi = 2.0 * core::f32::consts::PI;
    let w = a - two_pi * libm::floorf((a + core::f32::consts::PI) / two_pi);
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

fn finite3(v: &[f32; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `sin x` and `cos x` in `f32` for |x| ≤ 2π: Cody–Waite reduction to
/// [−π/4, π/4] and minimax polynomials, max error ≈ 1 ulp (test
/// `sincos_accuracy`). Written here because `libm::sinf` computes in `f64`,
/// which a Cortex-M4F (single-precision FPU) emulates in software (~10× the
/// instructions), and `micromath`'s ≈1e-3 error is too coarse for dead
/// reckoning.
pub fn sincosf(x: f32) -> (f32, f32) {
    if !x.is_finite() {
        return (f32::NAN, f32::NAN);
    }
    const FRAC_2_PI: f32 = core::f32::consts::FRAC_2_PI;
    // π/2 split in three parts so that k·(π/2) is exact for |k| < 2^8.
    const P1: f32 = 1.570_312_5;
    const P2: f32 = 4.837_513e-4;
    const P3: f32 = 7.549_79e-8;
    let k = libm::roundf(x * FRAC_2_PI);
    let r = ((x - k * P1) - k * P2) - k * P3;
    let r2 = r * r;
    // sin and cos on [−π/4, π/4] (Taylor/minimax, error < 1e-7 there).
    let s = r + r
        * r2
        * (-1.666_666_6e-1 + r2 * (8.333_331e-3 + r2 * (-1.980_741e-4 + r2 * 2.601_903e-6)));
    let c =
        1.0 - 0.5 * r2 + r2 * r2 * (4.166_664_6e-2 + r2 * (-1.388_731_6e-3 + r2 * 2.443_315_7e-5));
    match (k as i32) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// The rotation `R(φ,θ,ψ)` (body → NED), row major.
pub fn rotation(att: &[f32; 3]) -> [[f32; 3]; 3] {
    let (sf, cf) = sincosf(att[0]);
    let (st, ct) = sincosf(att[1]);
    let (sp, cp) = sincosf(att[2]);
    [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ]
}

/// `R·v`.
pub fn rotate(r: &[[f32; 3]; 3], v: &[f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// `Rᵀ·v`.
pub fn rotate_t(r: &[[f32; 3]; 3], v: &[f32; 3]) -> [f32; 3] {
    [
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    ]
}

/// `R(φ,θ,ψ)·v` (body → NED).
pub fn body_to_ned(att: &[f32; 3], v: &[f32; 3]) -> [f32; 3] {
    rotate(&rotation(att), v)
}

/// `Rᵀ·v` (NED → body).
pub fn ned_to_body(att: &[f32; 3], v: &[f32; 3]) -> [f32; 3] {
    rotate_t(&rotation(att), v)
}

/// The inputs a model must have, in this order, for the controller to
/// fly it (the model file's input names).
pub const MODEL_INPUTS: [&str; 3] = ["tau_x", "tau_z", "tau_n"];
/// The outputs a model must have, in this order.
pub const MODEL_OUTPUTS: [&str; 6] = ["u", "v", "w", "p", "q", "r"];

impl<'n> Controller<'n> {
    /// A controller with the model file `model` (e.g. `include_bytes!`) of
    /// either kind, loaded into `storage` (start it as
    /// [`ModelStorage::placeholder()`]). The model must map τ_X, τ_Z, τ_N to
    /// u v w p q r (a state-space model: those states first, then
    /// optionally φ θ). An invalid or unsuitable model is not an error: the
    /// controller runs without aiding and reports [`flags::MODEL_INVALID`].
    pub fn new(config: Config, storage: &'n mut ModelStorage, model: &[u8]) -> Controller<'n> {
        let ModelStorage {
            network,
            state_space,
        } = storage;
        let names_fit = |meta: &dynnet::ModelMeta<'_>| {
            meta.inputs_are(&MODEL_INPUTS) && meta.outputs_are(&MODEL_OUTPUTS)
        };
        // One decode to find the kind, then the matching in-place loader.
        let weights = match dynnet::model::kind_of(model) {
            Ok(dynnet::model::KIND_DYNAMIC) => match dynnet::load_into(model, network) {
                Ok(meta) if names_fit(&meta) => Some(WeightsRef::Network(network.weights())),
                _ => None,
            },
            Ok(dynnet::model::KIND_STATE_SPACE) => {
                match dynnet::load_state_space_into(model, state_space) {
                    Ok(meta) if names_fit(&meta) => Some(WeightsRef::StateSpace(state_space)),
                    _ => None,
                }
            }
            _ => None,
        };
        Self::flying(config, weights)
    }

    /// A controller flying weights kept elsewhere (a `static` in flash):
    /// they are validated first (every check the model-file loader makes
    /// of the values, and the shape and names the controller needs). An
    /// invalid or unsuitable model is not an error: the controller runs
    /// without aiding and reports [`flags::MODEL_INVALID`].
    pub fn with_weights(config: Config, model: ModelRef<'n>) -> Controller<'n> {
        Self::with_kernels(config, model)
    }
}

impl<'n, K: Kernels> Controller<'n, K> {
    /// [`Controller::with_weights`], stepping the model with the kernels
    /// `K` (e.g. `Controller::<MyKernels>::with_kernels(…)`).
    pub fn with_kernels(config: Config, model: ModelRef<'n>) -> Controller<'n, K> {
        let names = model.inputs == MODEL_INPUTS && model.outputs == MODEL_OUTPUTS;
        let valid = match model.weights {
            WeightsRef::Network(w) => w.validate().is_ok(),
            WeightsRef::StateSpace(m) => m.validate().is_ok(),
        };
        Self::flying(config, (names && valid).then_some(model.weights))
    }

    /// The controller with these (validated, correctly named) weights, if
    /// their shape is one the controller flies.
    fn flying(config: Config, weights: Option<WeightsRef<'n>>) -> Controller<'n, K> {
        let model = match weights.filter(|w| K::fits(*w)) {
            Some(WeightsRef::Network(w)) if w.n_inputs() == 3 && w.n_outputs() == 6 => {
                Some(Model::Network(w, w.zero_state()))
            }
            Some(WeightsRef::StateSpace(m))
                if SS_STATES.contains(&m.shape().nx)
                    && m.shape().nu == 3
                    && m.shape().n_out == 6 =>
            {
                Some(Model::StateSpace(m, ss_rest_state(m.shape().nx)))
            }
            _ => None,
        };
        Controller {
            kernels: core::marker::PhantomData,
            config,
            model,
            fused: [0.0; 9],
            tau: [0.0; 3],
            est: Estimate::default(),
            dvl_age: f32::INFINITY,
            ahrs_age: f32::INFINITY,
            started: false,
            heading_ref: None,
            dvl_offset: [0.0; 3],
        }
    }

    /// Whether a valid model is loaded.
    pub fn has_model(&self) -> bool {
        self.model.is_some()
    }

    /// Which model is loaded.
    pub fn model_kind(&self) -> ModelKind {
        match &self.model {
            None => ModelKind::None,
            Some(Model::Network(..)) => ModelKind::Network,
            Some(Model::StateSpace(..)) => ModelKind::StateSpace,
        }
    }

    /// The weights flown, if a model is.
    pub fn weights(&self) -> Option<WeightsRef<'n>> {
        match &self.model {
            Some(Model::Network(w, _)) => Some(WeightsRef::Network(w)),
            Some(Model::StateSpace(m, _)) => Some(WeightsRef::StateSpace(m)),
            None => None,
        }
    }

    /// Sets the dead-reckoned position (e.g. from a USBL or GPS fix).
    pub fn set_position(&mut self, p: [f32; 3]) {
        if finite3(&p) {
            self.est.position = p;
        }
    }

    /// Stick deflection → τ: clamp, deadband, expo, scale, rate limit.
    fn shape(&mut self, s: &Sticks, flags: &mut u16) -> [f32; 3] {
        let c = &self.config;
        let d = [s.surge, s.heave, s.yaw];
        let mut out = [0.0; 3];
        for i in 0..3 {
            let mut x = d[i];
            if !x.is_finite() {
                *flags |= flags::STICK_REJECTED;
                x = 0.0;
            }
            x = x.clamp(-1.0, 1.0);
            let a = libm::fabsf(x);
            let db = c.deadband.clamp(0.0, 0.99);
            let y = if a <= db { 0.0 } else { (a - db) / (1.0 - db) };
            let e = c.expo.clamp(0.0, 1.0);
            let y = ((1.0 - e) * y + e * y * y * y) * if x < 0.0 { -1.0 } else { 1.0 };
            let mut target = y * c.tau_max[i];
            if i == 2 && c.heading_hold && self.ahrs_age <= c.ahrs_timeout {
                let psi = self.est.attitude[2];
                if y == 0.0 {
                    let r = *self.heading_ref.get_or_insert(psi);
                    let e = wrap_pi(r - psi);
                    target = within(
                        c.heading_kp * e - c.heading_kd * self.est.nu[5],
                        c.tau_max[2],
                    );
                } else {
                    self.heading_ref = None;
                }
            }
            let step = c.rate_limit * c.tau_max[i] * c.dt;
            let delta = target - self.tau[i];
            out[i] = if delta > step {
                *flags |= flags::TAU_LIMITED;
                self.tau[i] + step
            } else if delta < -step {
                *flags |= flags::TAU_LIMITED;
                self.tau[i] - step
            } else {
                target
            };
        }
        self.tau = out;
        out
    }

    /// One control period: stick shaping to τ, sensor validation, the
    /// model-aided estimate, dead reckoning and the health flags.
    ///
    /// ```
    /// use onboard::{flags, Config, Controller, ModelStorage, Sensors, Sticks};
    /// let model = include_bytes!("../../../firmware-sim/models/zak110.rvnt");
    /// let mut storage = ModelStorage::placeholder();
    /// let mut ctl = Controller::new(Config::ZAK110, &mut storage, model);
    /// assert!(ctl.has_model());
    /// let full_ahead = Sticks { surge: 1.0, ..Default::default() };
    /// let mut out = ctl.tick(&full_ahead, &Sensors::default());
    /// for _ in 0..50 {
    ///     // No DVL: the model carries the velocity (and says so).
    ///     out = ctl.tick(&full_ahead, &Sensors::default());
    /// }
    /// assert!(out.tau[0] > 400.0, "full surge thrust: {}", out.tau[0]);
    /// assert!(out.estimate.nu[0] > 0.5, "moving ahead: {}", out.estimate.nu[0]);
    /// assert!(out.flags & flags::DVL_STALE != 0);
    /// // A corrupt reading is rejected, never propagated.
    /// let bad = Sensors { dvl: Some([f32::NAN, 0.0, 0.0]), ..Default::default() };
    /// let out = ctl.tick(&full_ahead, &bad);
    /// assert!(out.flags & flags::DVL_REJECTED != 0);
    /// assert!(out.estimate.nu.iter().all(|v| v.is_finite()));
    /// ```
    pub fn tick(&mut self, sticks: &Sticks, sensors: &Sensors) -> Output {
        let c = self.config;
        let mut fl = 0u16;
        // Sensor validation: reject, never propagate.
        let dvl = match sensors.dvl {
            Some(v) if finite3(&v) && v.iter().all(|x| libm::fabsf(*x) <= c.max_speed) => Some(v),
            Some(_) => {
                fl |= flags::DVL_REJECTED;
                None
            }
            None => None,
        };
        let ahrs = match sensors.ahrs {
            Some(a)
                if finite3(&a.attitude)
                    && finite3(&a.rates)
                    && libm::fabsf(a.attitude[0]) <= core::f32::consts::PI
                    && libm::fabsf(a.attitude[1]) < 1.5
                    && a.rates.iter().all(|x| libm::fabsf(*x) <= c.max_rate) =>
            {
                Some(a)
            }
            Some(_) => {
                fl |= flags::AHRS_REJECTED;
                None
            }
            None => None,
        };
        let depth = match sensors.depth {
            Some(z) if z.is_finite() && (-10.0..=c.max_depth).contains(&z) => Some(z),
            Some(_) => {
                fl |= flags::DEPTH_REJECTED;
                None
            }
            None => None,
        };
        self.dvl_age = if dvl.is_some() {
            0.0
        } else {
            self.dvl_age + c.dt
        };
        self.ahrs_age = if ahrs.is_some() {
            0.0
        } else {
            self.ahrs_age + c.dt
        };
        if let Some(a) = ahrs {
            self.est.attitude = [a.attitude[0], a.attitude[1], wrap_pi(a.attitude[2])];
            self.est.nu[3..6].copy_from_slice(&a.rates);
        }
        let att = self.est.attitude;
        let rot = rotation(&att);
        let tau = self.shape(sticks, &mut fl);
        // The model's water-relative prediction: `net_nu` open loop (the
        // network, or the state-space model driven by thrust alone), and
        // for the state-space kind `fused_nu`, the state corrected at every
        // fix and propagated between fixes.
        let mut net_nu = [0.0f32; 6];
        let mut fused_nu: Option<[f32; 6]> = None;
        let mut have_net = false;
        let lim = |i: usize| if i < 3 { c.max_speed } else { c.max_rate };
        let started = self.started;
        // The current estimate in the body frame (updated below, after
        // the model has used it).
        let cur_b = rotate_t(&rot, &self.est.current);
        match self.model.as_mut() {
            Some(Model::Network(w, st)) => {
                if !started {
                    // Cannot fail: τ is finite and of the network's width.
                    let _ = w.reset_to_rest(st, &tau, &mut net_nu);
                }
                have_net = K::net_step(w, st, &tau, &mut net_nu).is_ok();
            }
            Some(Model::StateSpace(m, open)) => {
                let nx = m.shape().nx;
                if !started {
                    let rest = ss_rest_state(nx);
                    *open = rest;
                    self.fused = rest;
                }
                let f = &mut self.fused;
                if let Some(a) = ahrs {
                    // Measured states, in both: rates, and the attitude when
                    // the model has it (roll and pitch as states 6 and 7 of
                    // 8, or the gravity direction as states 6..9 of 9).
                    let r = a.rates;
                    let meas: [f32; 6] = if nx == 9 {
                        let (sf, cf) = sincosf(a.attitude[0]);
                        let (st, ct) = sincosf(a.attitude[1]);
                        [r[0], r[1], r[2], -st, ct * sf, ct * cf]
                    } else {
                        [r[0], r[1], r[2], a.attitude[0], a.attitude[1], 0.0]
                    };
                    // All six (a fixed-size copy, not a `memcpy` call):
                    // past `nx` the model never reads them.
                    f[3..9].copy_from_slice(&meas);
                    open[3..9].copy_from_slice(&meas);
                }
                if let Some(v) = dvl {
                    let g = c.fix_gain.clamp(0.0, 1.0);
                    for i in 0..3 {
                        f[i] += g * ((v[i] - cur_b[i]) - f[i]);
                    }
                }
                let mut y = [0.0f32; 6];
                if K::ss_step(m, f, &tau, &mut y).is_ok() {
                    fused_nu = Some(y);
                }
                have_net = K::ss_step(m, open, &tau, &mut net_nu).is_ok();
            }
            None => fl |= flags::MODEL_INVALID,
        }
        if have_net {
            for (i, v) in net_nu.iter_mut().enumerate() {
                if !(libm::fabsf(*v) <= lim(i)) {
                    fl |= flags::ESTIMATOR_SATURATED;
                    *v = if v.is_finite() {
                        within(*v, lim(i))
                    } else {
                        0.0
                    };
                }
            }
        }
        if let Some(y) = fused_nu.as_mut() {
            for (i, v) in y.iter_mut().enumerate() {
                if !(libm::fabsf(*v) <= lim(i)) {
                    fl |= flags::ESTIMATOR_SATURATED;
                    *v = within(*v, lim(i));
                }
            }
        }
        self.started = true;
        // Linear velocity.
        let lin = match (dvl, fused_nu) {
            (Some(v), _) => {
                if have_net {
                    // Track the current as the low-passed DVL − open-loop
                    // model difference, in NED so that it survives turns.
                    let diff = rotate(
                        &rot,
                        &[v[0] - net_nu[0], v[1] - net_nu[1], v[2] - net_nu[2]],
                    );
                    let k = (c.dt / c.current_time_constant.max(c.dt)).clamp(0.0, 1.0);
                    for i in 0..3 {
                        self.est.current[i] += k * (diff[i] - self.est.current[i]);
                        self.dvl_offset[i] = v[i] - (net_nu[i] + cur_b[i]);
                    }
                }
                v
            }
            // State-space kind between fixes: the corrected state,
            // propagated by the model from the last fix.
            (None, Some(y)) => [y[0] + cur_b[0], y[1] + cur_b[1], y[2] + cur_b[2]],
            // Network between fixes: the last fix carried forward by the
            // network's predicted change.
            (None, None) if self.dvl_age <= c.dvl_timeout && have_net => [
                net_nu[0] + cur_b[0] + self.dvl_offset[0],
                net_nu[1] + cur_b[1] + self.dvl_offset[1],
                net_nu[2] + cur_b[2] + self.dvl_offset[2],
            ],
            (None, None) if self.dvl_age <= c.dvl_timeout => {
                [self.est.nu[0], self.est.nu[1], self.est.nu[2]]
            }
            (None, None) if have_net => [
                net_nu[0] + cur_b[0],
                net_nu[1] + cur_b[1],
                net_nu[2] + cur_b[2],
            ],
            (None, None) => [self.est.nu[0], self.est.nu[1], self.est.nu[2]],
        };
        if self.dvl_age > c.dvl_timeout {
            fl |= flags::DVL_STALE;
        }
        if self.ahrs_age > c.ahrs_timeout {
            fl |= flags::AHRS_STALE;
        }
        let rates = match (ahrs, fused_nu) {
            (Some(a), _) => a.rates,
            (None, Some(y)) => [y[3], y[4], y[5]],
            (None, None) if have_net => [net_nu[3], net_nu[4], net_nu[5]],
            (None, None) => [self.est.nu[3], self.est.nu[4], self.est.nu[5]],
        };
        self.est.nu = [lin[0], lin[1], lin[2], rates[0], rates[1], rates[2]];
        // Dead reckoning.
        let v_ned = rotate(&rot, &lin);
        for i in 0..3 {
            self.est.position[i] += c.dt * v_ned[i];
        }
        if let Some(z) = depth {
            self.est.position[2] = z;
        }
        Output {
            tau,
            estimate: self.est,
            flags: fl,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: &[u8] = include_bytes!("../../dynnet/tests/fixtures/reference.rvnt");

    /// A configuration with negative or NaN limits is odd but not a
    /// panic (`f32::clamp` would panic on it).
    #[test]
    fn odd_limits_in_the_configuration_do_not_panic() {
        let ss_file: &[u8] = include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt");
        for file in [MODEL, ss_file] {
            for bad in [-1.0f32, f32::NAN] {
                let mut config = Config::ZAK110;
                config.max_speed = bad;
                config.max_rate = bad;
                config.tau_max = [bad; 3];
                let mut storage = ModelStorage::placeholder();
                let mut c = Controller::new(config, &mut storage, file);
                for k in 0..100 {
                    let (sticks, sensors) = selftest::inputs(k);
                    let o = c.tick(&sticks, &sensors);
                    assert!(o.estimate.nu.iter().all(|v| !v.is_infinite()));
                }
            }
        }
    }

    /// Weights built from their parts (as the MCU's build script does)
    /// fly exactly as the model file they came from, for both kinds; a
    /// non-finite or unstable weight, or other names, is refused.
    #[test]
    fn weights_kept_elsewhere_fly_bit_for_bit_as_the_loaded_file() {
        let ss_file: &[u8] = include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt");
        for file in [MODEL, ss_file] {
            let mut storage = ModelStorage::placeholder();
            let mut loaded = Controller::new(Config::ZAK110, &mut storage, file);
            assert!(loaded.has_model());
            // Copies built from their parts, as a build script would.
            let weights = match loaded.weights().unwrap() {
                WeightsRef::Network(w) => WeightsRef::Network(std::boxed::Box::leak(
                    std::boxed::Box::new(NetWeights::from_parts(w.parts()).unwrap()),
                )),
                WeightsRef::StateSpace(m) => WeightsRef::StateSpace(std::boxed::Box::leak(
                    std::boxed::Box::new(SsNet::from_parts(m.parts()).unwrap()),
                )),
            };
            let model = ModelRef {
                weights,
                inputs: &MODEL_INPUTS,
                outputs: &MODEL_OUTPUTS,
            };
            let mut flown = Controller::with_weights(Config::ZAK110, model);
            assert_eq!(flown.model_kind(), loaded.model_kind());
            for k in 0..selftest::TICKS {
                let (sticks, sensors) = selftest::inputs(k);
                let (a, b) = (
                    loaded.tick(&sticks, &sensors),
                    flown.tick(&sticks, &sensors),
                );
                assert_eq!(selftest::record(&a), selftest::record(&b), "tick {k}");
            }
            let other = ModelRef {
                outputs: &["u", "v", "w", "p", "q", "yaw"],
                ..model
            };
            assert!(!Controller::with_weights(Config::ZAK110, other).has_model());
        }
        // A NaN weight, an unstable filter, a NaN state-space weight.
        let mut storage = ModelStorage::placeholder();
        let _ = Controller::new(Config::ZAK110, &mut storage, MODEL);
        let mut p = storage.network.weights().parts();
        p.w[3] = f32::NAN;
        let nan = NetWeights::from_parts(p).unwrap();
        let mut p = storage.network.weights().parts();
        p.sec[0][2][0].a = [-1.99, 0.999];
        let unstable = NetWeights::from_parts(p).unwrap();
        let _ = Controller::new(
            Config::ZAK110,
            &mut storage,
            include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt"),
        );
        let mut p = storage.state_space.parts();
        p.w1x[1][4] = f32::INFINITY;
        let bad_ss = SsNet::from_parts(p).unwrap();
        for weights in [
            WeightsRef::Network(&nan),
            WeightsRef::Network(&unstable),
            WeightsRef::StateSpace(&bad_ss),
        ] {
            let mut c = Controller::with_weights(
                Config::ZAK110,
                ModelRef {
                    weights,
                    inputs: &MODEL_INPUTS,
                    outputs: &MODEL_OUTPUTS,
                },
            );
            assert!(!c.has_model());
            let (sticks, sensors) = selftest::inputs(0);
            assert!(c.tick(&sticks, &sensors).flags & flags::MODEL_INVALID != 0);
        }
        // A shape beyond the capacity cannot even be built.
        let mut p = storage.network.weights().parts();
        p.n_layers = 3;
        assert!(NetWeights::from_parts(p).is_err());
    }

    #[test]
    fn stick_shaping_deadband_expo_saturation_and_rate_limit() {
        let mut cfg = Config::ZAK110;
        cfg.rate_limit = 100.0; // effectively off
        let mut st = ModelStorage::placeholder();
        let mut c = Controller::new(cfg, &mut st, MODEL);
        let s = |x: f32| Sticks {
            surge: x,
            heave: -x,
            yaw: 0.03,
        };
        let o = c.tick(&s(0.04), &Sensors::default());
        assert_eq!(o.tau, [0.0, 0.0, 0.0], "inside the deadband");
        let o = c.tick(&s(1.0), &Sensors::default());
        assert_eq!(o.tau[0], 460.0);
        assert_eq!(o.tau[1], -300.0);
        let o = c.tick(&s(7.0), &Sensors::default());
        assert_eq!(o.tau[0], 460.0, "saturated to the limit");
        let o = c.tick(
            &Sticks {
                surge: f32::NAN,
                heave: 0.0,
                yaw: 0.0,
            },
            &Sensors::default(),
        );
        assert_eq!(o.tau[0], 0.0);
        assert!(o.flags & flags::STICK_REJECTED != 0);
        // Rate limit: 2 full-scale/s at 10 Hz → 92 N per tick for τ_X.
        let mut st = ModelStorage::placeholder();
        let mut c = Controller::new(Config::ZAK110, &mut st, MODEL);
        let o = c.tick(&s(1.0), &Sensors::default());
        assert!((o.tau[0] - 92.0).abs() < 1e-3 && o.flags & flags::TAU_LIMITED != 0);
        // Expo: half stick gives less than half thrust.
        let mut cfg = Config::ZAK110;
        cfg.expo = 1.0;
        cfg.deadband = 0.0;
        cfg.rate_limit = 100.0;
        let mut st = ModelStorage::placeholder();
        let mut c = Controller::new(cfg, &mut st, MODEL);
        let o = c.tick(&s(0.5), &Sensors::default());
        assert!((o.tau[0] - 0.125 * 460.0).abs() < 1e-3);
    }

    #[test]
    fn sincos_accuracy() {
        let mut worst: f64 = 0.0;
        for i in -700_000..=700_000 {
            let x = i as f32 * 9e-6;
            let (s, c) = sincosf(x);
            let xd = x as f64;
            worst = worst
                .max((s as f64 - xd.sin()).abs())
                .max((c as f64 - xd.cos()).abs());
        }
        std::println!("sincosf max abs error {worst:e}");
        assert!(worst < 3e-7, "{worst}");
        assert!(sincosf(f32::NAN).0.is_nan());
    }

    const SS_MODEL: &[u8] = include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt");

    fn sensors(dvl: Option<[f32; 3]>) -> Sensors {
        Sensors {
            dvl,
            ahrs: Some(Ahrs {
                attitude: [0.0, 0.0, 0.3],
                rates: [0.0, 0.0, 0.0],
            }),
            depth: Some(5.0),
        }
    }

    #[test]
    fn state_space_model_is_reset_at_each_fix_and_propagated_between_fixes() {
        let mut st = ModelStorage::placeholder();
        let mut c = Controller::new(Config::ZAK110, &mut st, SS_MODEL);
        assert_eq!(c.model_kind(), ModelKind::StateSpace);
        assert!(matches!(c.weights(), Some(WeightsRef::StateSpace(_))));
        let full = Sticks {
            surge: 1.0,
            heave: 0.0,
            yaw: 0.0,
        };
        // Accelerate under DVL for 20 s: the estimate is the DVL.
        let fix = [0.8f32, 0.0, 0.02];
        let mut o = c.tick(&full, &sensors(Some(fix)));
        for _ in 0..200 {
            o = c.tick(&full, &sensors(Some(fix)));
        }
        assert_eq!(&o.estimate.nu[..3], &fix[..]);
        // A fix, then no DVL: the first estimate starts from the fix (the
        // state was reset to it) and moves with the model's dynamics
        // (full thrust: faster), not held.
        let fix2 = [0.5f32, 0.0, 0.0];
        let att = [0.0f32, 0.0, 0.3];
        let c_before = c.est.current;
        let o = c.tick(&full, &sensors(Some(fix2)));
        let c_after = c.est.current;
        let a = c.tick(&full, &sensors(None)).estimate.nu;
        // By hand: the corrected state was reset to the fix minus the
        // current (in the body frame), then stepped once with this tick's τ.
        let mut m = dynnet::load_state_space::<9, 4, 32, 32>(SS_MODEL)
            .unwrap()
            .model;
        let cb = ned_to_body(&att, &c_before);
        m.set_state(&[
            fix2[0] - cb[0],
            fix2[1] - cb[1],
            fix2[2] - cb[2],
            0.0,
            0.0,
            0.0,
            0.0,
            0.0,
        ])
        .unwrap();
        let mut y = [0.0f32; 6];
        m.step(&o.tau, &mut y).unwrap();
        m.step(&o.tau, &mut y).unwrap();
        let ca = ned_to_body(&att, &c_after);
        for i in 0..3 {
            assert!(
                (a[i] - (y[i] + ca[i])).abs() < 1e-6,
                "axis {i}: estimate {} vs the model from the fix {}",
                a[i],
                y[i] + ca[i]
            );
        }
        let mut b = a;
        for _ in 0..20 {
            b = c.tick(&full, &sensors(None)).estimate.nu;
        }
        assert!(
            b[0] > a[0] + 0.05,
            "full thrust accelerates: {} → {}",
            a[0],
            b[0]
        );
        assert!(b.iter().all(|v| v.is_finite()));
        // Bad readings are rejected and never reach the state.
        let o = c.tick(&full, &sensors(Some([f32::NAN, 0.0, 0.0])));
        assert!(o.flags & flags::DVL_REJECTED != 0);
        assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
        // A blend instead of a reset: the state moves only part way.
        let mut cfg = Config::ZAK110;
        cfg.fix_gain = 0.25;
        let mut st2 = ModelStorage::placeholder();
        let mut c2 = Controller::new(cfg, &mut st2, SS_MODEL);
        let _ = c2.tick(&Sticks::default(), &sensors(Some([1.0, 0.0, 0.0])));
        let u = c2.tick(&Sticks::default(), &sensors(None)).estimate.nu[0];
        assert!((0.15..0.35).contains(&u), "blend 0.25 of a 1 m/s fix: {u}");
    }

    #[test]
    fn corrupted_model_flags_and_sticks_still_work() {
        let mut bad = MODEL.to_vec();
        bad[100] ^= 0x55;
        let mut cfg = Config::ZAK110;
        cfg.rate_limit = 100.0;
        let mut st = ModelStorage::placeholder();
        let mut c = Controller::new(cfg, &mut st, &bad);
        assert!(!c.has_model());
        let o = c.tick(
            &Sticks {
                surge: 1.0,
                heave: 0.0,
                yaw: 0.0,
            },
            &Sensors::default(),
        );
        assert!(o.flags & flags::MODEL_INVALID != 0);
        assert_eq!(o.tau[0], 460.0);
        assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
        let mut st2 = ModelStorage::placeholder();
        let c = Controller::new(cfg, &mut st2, &[]);
        assert!(!c.has_model());
    }
}

/// The self-test input sequence that the MCU image runs and that the host
/// test replays through the same code to compare outputs bit for bit:
/// operator-like sticks, DVL at 5 Hz with a dropout, AHRS, depth, and a few
/// injected bad readings. Pure `f32`/`libm` arithmetic, so it is the same on
/// every target.
pub mod selftest {
    use super::{Ahrs, Sensors, Sticks};

    /// Ticks in the sequence (60 s at 10 Hz).
    pub const TICKS: usize = 600;
    /// DVL dropout, ticks `[start, end)`.
    pub const DROPOUT: (usize, usize) = (250, 400);

    /// The values of an [`Output`](super::Output) that the MCU prints and
    /// the host compares: τ, u v w r, position, current north, flags — as
    /// exact `f32` bit patterns.
    pub fn record(o: &super::Output) -> [u32; 12] {
        let e = &o.estimate;
        [
            o.tau[0].to_bits(),
            o.tau[1].to_bits(),
            o.tau[2].to_bits(),
            e.nu[0].to_bits(),
            e.nu[1].to_bits(),
            e.nu[2].to_bits(),
            e.nu[5].to_bits(),
            e.position[0].to_bits(),
            e.position[1].to_bits(),
            e.position[2].to_bits(),
            e.current[0].to_bits(),
            o.flags as u32,
        ]
    }

    /// Inputs of tick `k`.
    pub fn inputs(k: usize) -> (Sticks, Sensors) {
        let t = k as f32 * 0.1;
        let step = |period: usize, levels: &[f32]| levels[(k / period) % levels.len()];
        let sticks = Sticks {
            surge: step(53, &[0.0, 0.8, 0.8, 0.3, -0.4, 0.9]),
            heave: step(71, &[0.0, 0.5, -0.3, 0.0]),
            yaw: step(37, &[0.0, 0.0, 0.6, 0.0, -0.5, 0.0]),
        };
        // onboard's own sincosf, so that the image links no libm
        // trigonometry (arguments up to 18 rad: accurate enough for a
        // test signal, and the host computes the same bits).
        let sin = |x: f32| super::sincosf(x).0;
        let cos = |x: f32| super::sincosf(x).1;
        let u = 0.9 * sin(0.05 * t) + 0.2;
        let v = 0.1 * sin(0.13 * t);
        let w = 0.2 * cos(0.07 * t);
        let in_drop = k >= DROPOUT.0 && k < DROPOUT.1;
        let mut dvl = (k.is_multiple_of(2) && !in_drop).then_some([u, v, w]);
        if k == 120 {
            dvl = Some([f32::NAN, 0.0, 0.0]);
        }
        let mut ahrs = Ahrs {
            attitude: [0.02 * sin(0.3 * t), -0.03 * cos(0.2 * t), 0.01 * t],
            rates: [0.0, 0.0, 0.01],
        };
        if k == 121 {
            ahrs.attitude[0] = f32::INFINITY;
        }
        let mut depth = 20.0 + 0.05 * t;
        if k == 122 {
            depth = 1e9;
        }
        (
            sticks,
            Sensors {
                dvl,
                ahrs: Some(ahrs),
                depth: Some(depth),
            },
        )
    }
}
