//! One loader for either model kind.

use super::{
    decode, load, load_hybrid, load_physics, load_state_space, HybridModel, LoadError, Model,
    ModelMeta, PhysicsModel, StateSpaceModel, KIND_DYNAMIC, KIND_HYBRID, KIND_PHYSICS,
    KIND_STATE_SPACE,
};

/// A model file of either kind, loaded at the capacities
/// `(L, N, W, S)` for the network and `(NX, NU, H, H2)` for the
/// state-space model (see the presets [`McuModel`](crate::McuModel) and
/// [`HostModel`](crate::HostModel)).
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum AnyModel<
    'a,
    const L: usize,
    const N: usize,
    const W: usize,
    const S: usize,
    const NX: usize,
    const NU: usize,
    const H: usize,
    const H2: usize,
> {
    /// The paper's dynamic feedforward network (kind 0).
    Network(Model<'a, L, N, W, S>),
    /// The recurrent state-space model (kind 1).
    StateSpace(StateSpaceModel<'a, NX, NU, H, H2>),
    /// The physics-structured model (kind 2).
    Physics(PhysicsModel<'a>),
    /// The physics model plus a state-space residual (kind 3), the
    /// residual at the state-space capacities.
    Hybrid(HybridModel<'a, NX, NU, H, H2>),
}

impl<
        'a,
        const L: usize,
        const N: usize,
        const W: usize,
        const S: usize,
        const NX: usize,
        const NU: usize,
        const H: usize,
        const H2: usize,
    > AnyModel<'a, L, N, W, S, NX, NU, H, H2>
{
    /// Validates and loads a model file of either kind ([`load_any`]).
    pub fn load(bytes: &'a [u8]) -> Result<Self, LoadError> {
        load_any(bytes)
    }

    /// What the file says about the model.
    pub fn meta(&self) -> &ModelMeta<'a> {
        match self {
            AnyModel::Network(m) => &m.meta,
            AnyModel::StateSpace(m) => &m.meta,
            AnyModel::Physics(m) => &m.meta,
            AnyModel::Hybrid(m) => &m.meta,
        }
    }

    /// `"network"`, `"statespace"`, `"physics"` or `"hybrid"`.
    pub fn kind_name(&self) -> &'static str {
        match self {
            AnyModel::Network(_) => "network",
            AnyModel::StateSpace(_) => "statespace",
            AnyModel::Physics(_) => "physics",
            AnyModel::Hybrid(_) => "hybrid",
        }
    }

    /// Number of runtime parameters the file holds (the `f32` values of
    /// its parameter block, normalisation included).
    pub fn param_count(&self) -> usize {
        match self {
            AnyModel::Network(m) => m.network.param_count(),
            AnyModel::StateSpace(m) => m.model.param_count(),
            AnyModel::Physics(m) => m.model.param_count(),
            AnyModel::Hybrid(m) => m.physics.param_count() + m.residual.param_count(),
        }
    }
}

/// Validates and loads a model file of either kind.
pub fn load_any<
    const L: usize,
    const N: usize,
    const W: usize,
    const S: usize,
    const NX: usize,
    const NU: usize,
    const H: usize,
    const H2: usize,
>(
    bytes: &[u8],
) -> Result<AnyModel<'_, L, N, W, S, NX, NU, H, H2>, LoadError> {
    match decode(bytes)?.kind {
        KIND_DYNAMIC => load(bytes).map(AnyModel::Network),
        KIND_STATE_SPACE => load_state_space(bytes).map(AnyModel::StateSpace),
        KIND_PHYSICS => load_physics(bytes).map(AnyModel::Physics),
        KIND_HYBRID => load_hybrid(bytes).map(AnyModel::Hybrid),
        kind => Err(LoadError::UnknownKind { kind }),
    }
}
