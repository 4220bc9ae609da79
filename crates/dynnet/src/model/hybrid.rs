//! The hybrid model's file (kind 3): a physics model and a state-space
//! residual in one file, loaded in place.
//!
//! `layers` holds `n_inputs, substeps, mask, nx, nu, h, n_out, h2,
//! activation, linear`: the physics model's two bytes, the output mask
//! (bit `i` set: the residual corrects output `i`; at least one of the six
//! bits, no other), and the residual's shape in kind 1's long form (the
//! last byte 0 or 1). The residual's inputs are the model's inputs and its
//! outputs the model's six; `states` names the physics model's eight states
//! then the residual's `nx`; `params` holds the physics coefficients
//! ([`Layout`](crate::physics::Layout)) then the residual's parameters
//! ([`StateSpace::from_flat`]). Every check of kinds 1 and 2 applies to its
//! part.

use super::load::{assign_state_space, physics_of, state_space_shape, wrong_kind};
use super::*;
use crate::physics::{Layout, Physics, PHYS_STATES, PHYS_STATE_NAMES};

/// The bits of a hybrid model's output mask (one per output).
pub const HYBRID_MASK_BITS: u8 = 0x3f;

/// A loaded hybrid model and what the file says about it.
#[derive(Clone, Debug)]
pub struct HybridModel<'a, const NX: usize, const NU: usize, const H: usize, const H2: usize> {
    /// The physics model.
    pub physics: Physics<f32>,
    /// The residual, state at its mean.
    pub residual: StateSpace<f32, NX, NU, H, H2>,
    /// Bit `i`: the residual corrects output `i`.
    pub mask: u8,
    /// Names, units, ranges, sample time, notes (the states: the physics
    /// model's, then the residual's).
    pub meta: ModelMeta<'a>,
}

/// Validates and loads a hybrid model file (kind 3; the module
/// documentation gives its layout).
pub fn load_hybrid<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<HybridModel<'_, NX, NU, H, H2>, LoadError> {
    let mut residual = StateSpace::placeholder();
    let (physics, mask, meta) = load_hybrid_into(bytes, &mut residual)?;
    Ok(HybridModel {
        physics,
        residual,
        mask,
        meta,
    })
}

/// [`load_hybrid`] with the residual written into existing storage, in
/// place (the physics model is small and returned by value); on error
/// `residual` is unchanged. Returns the physics model, the mask and the
/// metadata.
#[allow(clippy::type_complexity)]
pub fn load_hybrid_into<'a, const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    bytes: &'a [u8],
    residual: &mut StateSpace<f32, NX, NU, H, H2>,
) -> Result<(Physics<f32>, u8, ModelMeta<'a>), LoadError> {
    let d = decode(bytes)?;
    if d.kind != KIND_HYBRID {
        return Err(wrong_kind(d.kind, KIND_HYBRID));
    }
    let (n_in, substeps, mask) = match d.layers {
        [a, b, m, rest @ ..] if rest.len() == 7 => (*a as usize, *b as usize, *m),
        _ => return Err(LoadError::Malformed),
    };
    if mask == 0 || mask & !HYBRID_MASK_BITS != 0 {
        return Err(LoadError::HybridMask { mask });
    }
    let shape = state_space_shape(&d.layers[3..], d.meta.version)?;
    if d.layers[9] > 1 {
        return Err(LoadError::Malformed);
    }
    if d.n_inputs as usize != n_in || d.meta.inputs.len() != n_in {
        return Err(LoadError::NameCount);
    }
    // The residual takes the model's inputs and corrects its six outputs.
    if shape.nu != n_in || shape.n_out != 6 {
        return Err(LoadError::HybridShape);
    }
    let named = d.meta.outputs.names_are(&PHYS_STATE_NAMES[..6])
        && d.meta.states.len() == PHYS_STATES + shape.nx
        && d.meta.states.iter().take(PHYS_STATES).eq(PHYS_STATE_NAMES);
    if !named {
        return Err(crate::physics::PhysError::States.into());
    }
    if n_in == 0 || n_in > crate::physics::PHYS_MAX_INPUTS {
        return Err(crate::physics::PhysError::InputCount.into());
    }
    let split = 4 * Layout::of(n_in).count();
    if d.params.len() != split + 4 * shape.param_count() {
        return Err(LoadError::ParamBytes);
    }
    let (phys, res) = d.params.split_at(split);
    let physics = physics_of(n_in, substeps, d.meta.sample_time, phys)?;
    assign_state_space(shape, d.meta.sample_time, res, residual)?;
    Ok((physics, mask, d.meta))
}
