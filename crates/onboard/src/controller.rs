//! The controller: building it from a model (file bytes or weights in
//! flash), stick shaping and heading hold (the tick is the `tick`
//! module's).

use crate::*;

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
            physics,
        } = storage;
        let names_fit = |meta: &dynnet::ModelMeta<'_>| {
            meta.inputs_are(&MODEL_INPUTS) && meta.outputs_are(&MODEL_OUTPUTS)
        };
        // One decode to find the kind, then the matching in-place loader.
        let mut measured = None;
        let weights = match dynnet::model::kind_of(model) {
            Ok(dynnet::model::KIND_DYNAMIC) => match dynnet::load_into(model, network) {
                Ok(meta) if names_fit(&meta) => Some(WeightsRef::Network(network.weights())),
                _ => None,
            },
            Ok(dynnet::model::KIND_STATE_SPACE) => {
                match dynnet::load_state_space_into(model, state_space) {
                    Ok(meta) if names_fit(&meta) => {
                        measured = Measured::of(state_space.shape().nx, meta.states.iter());
                        Some(WeightsRef::StateSpace(state_space))
                    }
                    _ => None,
                }
            }
            Ok(dynnet::model::KIND_PHYSICS) => match dynnet::load_physics(model) {
                Ok(m) if names_fit(&m.meta) => Some(WeightsRef::Physics(physics.insert(m.model))),
                _ => None,
            },
            Ok(dynnet::model::KIND_HYBRID) => {
                match dynnet::model::load_hybrid_into(model, state_space) {
                    Ok((ph, mask, meta)) if names_fit(&meta) => {
                        Some(WeightsRef::Hybrid(physics.insert(ph), state_space, mask))
                    }
                    _ => None,
                }
            }
            _ => None,
        };
        Self::flying(config, weights, measured)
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
        let (valid, measured) = match model.weights {
            WeightsRef::Network(w) => (w.validate().is_ok(), None),
            WeightsRef::StateSpace(m) => (
                m.validate().is_ok(),
                Measured::of(m.shape().nx, model.states.iter().copied()),
            ),
            // A physics model's states are u v w p q r φ θ by its kind
            // (the loader refuses a file that names others).
            WeightsRef::Physics(m) => (m.validate().is_ok(), None),
            WeightsRef::Hybrid(m, r, mask) => (
                m.validate().is_ok()
                    && r.validate().is_ok()
                    && mask != 0
                    && mask & !dynnet::model::HYBRID_MASK_BITS == 0,
                None,
            ),
        };
        Self::flying(config, (names && valid).then_some(model.weights), measured)
    }

    /// The controller with these (validated, correctly named) weights, if
    /// their shape is one the controller flies (a state-space model: with
    /// these measured states, see [`Measured::of`]).
    fn flying(
        config: Config,
        weights: Option<WeightsRef<'n>>,
        measured: Option<(Measured, usize)>,
    ) -> Controller<'n, K> {
        let model = match (weights.filter(|w| K::fits(*w)), measured) {
            (Some(WeightsRef::Network(w)), _) if w.n_inputs() == 3 && w.n_outputs() == 6 => {
                Some(Model::Network(w, w.zero_state()))
            }
            (Some(WeightsRef::StateSpace(m)), Some((meas, _)))
                if m.shape().nu == 3
                    && m.shape().n_out == 6
                    && K::MEASURED.is_none_or(|k| k == meas) =>
            {
                Some(Model::StateSpace(m, meas.rest(), meas))
            }
            (Some(WeightsRef::Physics(m)), _) if m.n_inputs() == 3 => {
                Some(Model::Physics(m, PhysStates::default()))
            }
            // The residual's rest: zero (its states are corrections).
            (Some(WeightsRef::Hybrid(m, r, mask)), _)
                if K::HYBRID && m.n_inputs() == 3 && r.shape().nu == 3 && r.shape().n_out == 6 =>
            {
                Some(Model::Hybrid(
                    m,
                    PhysStates::default(),
                    r,
                    [0.0; SS_CAP],
                    mask,
                ))
            }
            _ => None,
        };
        Controller {
            kernels: core::marker::PhantomData,
            config,
            model,
            fused: [0.0; SS_CAP],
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
            Some(Model::Physics(..)) => ModelKind::Physics,
            Some(Model::Hybrid(..)) => ModelKind::Hybrid,
        }
    }

    /// The weights flown, if a model is.
    pub fn weights(&self) -> Option<WeightsRef<'n>> {
        match &self.model {
            Some(Model::Network(w, _)) => Some(WeightsRef::Network(w)),
            Some(Model::StateSpace(m, ..)) => Some(WeightsRef::StateSpace(m)),
            Some(Model::Physics(m, ..)) => Some(WeightsRef::Physics(m)),
            Some(Model::Hybrid(m, _, r, _, mask)) => Some(WeightsRef::Hybrid(m, r, *mask)),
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
    pub(crate) fn shape(&mut self, s: &Sticks, flags: &mut u16) -> [f32; 3] {
        let c = &self.config;
        let d = [s.surge, s.heave, s.yaw];
        let mut out = [0.0; 3];
        let db = c.deadband.clamp(0.0, 0.99);
        let e = c.expo.clamp(0.0, 1.0);
        for i in 0..3 {
            // Two comparisons in the common case (inside ±1, which a NaN
            // is not); a non-finite deflection is rejected as zero.
            let mut x = d[i];
            if !(-1.0..=1.0).contains(&x) {
                x = if x.is_finite() {
                    x.clamp(-1.0, 1.0)
                } else {
                    *flags |= flags::STICK_REJECTED;
                    0.0
                };
            }
            let a = libm::fabsf(x);
            let y = if a <= db { 0.0 } else { (a - db) / (1.0 - db) };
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
}
