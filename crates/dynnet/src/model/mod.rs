//! The model file: postcard, magic, version, CRC-32, and what a model
//! says about itself in typed fields.
//!
//! # Wire format (version 3)
//!
//! A model file is one [postcard] message followed by the CRC-32
//! (`CRC_32_ISO_HDLC`, the zlib/PNG CRC) of the message bytes, 4 bytes
//! little-endian, as postcard's `use-crc` flavour writes it. The message is
//! a struct of these fields, in this order (postcard encodes integers as
//! varints, `f32` as 4 bytes little-endian, byte strings and strings as a
//! varint length then the bytes, a sequence as a varint count then its
//! items, an `Option` as a byte 0 / 1 then the value):
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `magic` | `[u8; 4]` | `b"RVNT"` |
//! | `version` | `u16` | format version, [`VERSION`] |
//! | `kind` | `u8` | 0 = dynamic feedforward network (paper §3), 1 = state-space model, 2 = physics model, 3 = hybrid (physics model plus a state-space residual) |
//! | `sample_time` | `f32` | s, > 0 and ≤ [`MAX_SAMPLE_TIME`] |
//! | `n_inputs` | `u8` | model inputs |
//! | `layers` | bytes | kind 0: 3 bytes per layer: width, filter order, activation code (0 tanh, 1 logistic, 2 linear, 3 fast tanh); kind 1: `nx, nu, h, n_out[, h2[, activation[, 1]]]` (no `h2`: one hidden layer; no activation byte: tanh; a last byte 1: the parameters hold the linear part, version 3 on); kind 2: `n_inputs, substeps`; kind 3: `n_inputs, substeps, mask, nx, nu, h, n_out, h2, activation, linear` (the physics model's, the output mask, the residual's shape) |
//! | `inputs` | bytes: seq of [`Channel`] | one per input: name, unit, training range |
//! | `outputs` | bytes: seq of [`Channel`] | one per output: name, unit, training range |
//! | `states` | bytes: seq of str | kinds 1 and 2: the name of every state (outputs first; kind 2: `u v w p q r phi theta`); kind 3: kind 2's then the residual's; kind 0: empty |
//! | `current` | `u8` | how the ocean current entered training, [`CurrentUse`] |
//! | `params` | bytes | the runtime parameters as `f32` little-endian, in the layout of [`Network::from_flat`](crate::Network::from_flat) (kind 0), [`StateSpace::from_flat`](crate::StateSpace::from_flat) (kind 1) or [`Physics::from_flat`](crate::Physics::from_flat) (kind 2: the coefficients of [`Layout`](crate::physics::Layout)); kind 3: kind 2's then kind 1's (the residual) |
//! | `notes` | str | free-text training record (the trainer writes JSON: data hashes, flags, seed, costs) |
//!
//! A [`Channel`] is `name: str, unit: str, range: Option<[f32; 2]>`: the
//! unit is SI text (`"N"`, `"N·m"`, `"m/s"`, `"rad/s"`), `"1"` for a
//! dimensionless value (a unitless stick command in [-1, 1], a gravity
//! direction), `""` when unknown; the range is the smallest and largest
//! value in the training data.
//!
//! A hybrid file (kind 3) is a physics model and a state-space residual
//! whose outputs, for the outputs its mask selects, add to the physics
//! model's ([`load_hybrid`]; the `hybrid` module says the rest). Kind 3 is
//! new in version 3 without changing the other kinds: a reader of version
//! 3 that predates it refuses it as an unknown kind.
//!
//! Version 2 is version 3 without the state-space model's linear part
//! (a state-space model's `layers` has at most 6 bytes); version 2 files
//! load unchanged, with the linear part zero. `docs/formats.md` §3 restates
//! this format.
//!
//! Version 1 files (the same fields up to `n_inputs`, then comma-separated
//! `input_names` and `output_names` strings, `params`, and a free-text
//! `metadata` string) still load: names come from the strings, units are
//! unknown, ranges and states are absent, the text becomes `notes`.
//!
//! The loader checks, in order: length, magic, version (a newer one is
//! refused), CRC, the message structure, the shape against the capacity,
//! the channel counts, the ranges, finiteness and filter stability — each a
//! distinct [`LoadError`]. It borrows from the input (`&[u8]`, e.g. from
//! `include_bytes!`) and allocates nothing. The three lists are byte
//! strings holding a postcard sequence, so that [`Channels`] and [`Names`]
//! read them in place, one item at a time: the metadata costs no RAM.

mod any;
mod lists;
#[cfg(feature = "std")]
pub mod write;

mod error;
mod hybrid;
mod load;
pub use any::{load_any, AnyModel};
pub use error::LoadError;
pub use hybrid::{load_hybrid, load_hybrid_into, HybridModel, HYBRID_MASK_BITS};
pub use lists::{ChannelIter, Channels, NameIter, Names};
use load::decode;
pub use load::*;

use crate::network::{param_count, LayerShape, NetError, Network};
use crate::statespace::{StateSpace, StateSpaceShape};
use crate::Activation;
use serde::{Deserialize, Serialize};

/// The first four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"RVNT";
/// The format version this crate writes and the newest it reads.
pub const VERSION: u16 = 3;
/// `kind` of the paper's dynamic feedforward network.
pub const KIND_DYNAMIC: u8 = 0;
/// `kind` of the recurrent neural state-space model.
pub const KIND_STATE_SPACE: u8 = 1;
/// `kind` of the physics-structured model (Fossen's equations).
pub const KIND_PHYSICS: u8 = 2;
/// `kind` of the hybrid model: the physics model plus a state-space
/// residual ([`load_hybrid`]).
pub const KIND_HYBRID: u8 = 3;
/// Most inputs, outputs or states a model file may name.
pub const MAX_CHANNELS: usize = 255;
/// Longest sample time a model file may have, s (about 28 h): with every
/// parameter within its limit, the state-space model's increment over one
/// step, `Δt·S⊙MLP`, then stays finite in `f32`, so its state does too.
pub const MAX_SAMPLE_TIME: f32 = 1e5;
/// Largest model file, bytes: the parameters of the largest model a host
/// loads ([`crate::HostModel`]) take under 64 KiB; the rest is room for up
/// to [`MAX_CHANNELS`] named channels per list and the training notes.
/// The writer refuses a larger model, and a reader need hold no more
/// bytes than this before refusing a file.
pub const MAX_FILE_BYTES: usize = 4 << 20;

static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// One input or output signal of a model: its column name, unit and the
/// range it had in the training data.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Channel<'a> {
    /// Column name in the data (`tau_x`, `u`, …).
    pub name: &'a str,
    /// SI unit text; `"1"` dimensionless (e.g. a unitless command), `""`
    /// unknown.
    pub unit: &'a str,
    /// Smallest and largest value in the training data, if recorded.
    pub range: Option<[f32; 2]>,
}

impl<'a> Channel<'a> {
    /// A channel with only a name (unit unknown, no range).
    pub const fn named(name: &'a str) -> Self {
        Channel {
            name,
            unit: "",
            range: None,
        }
    }
}

/// How the ocean current entered training (the `current` field).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum CurrentUse {
    /// Not used (no current in the data, or ignored): outputs are
    /// velocities over ground.
    #[default]
    Ignored = 0,
    /// Outputs are water-relative velocities `ν − ν_c`.
    Relative = 1,
    /// The current in body axes is three extra inputs.
    Input = 2,
}

impl CurrentUse {
    /// The mode with this wire code.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(CurrentUse::Ignored),
            1 => Some(CurrentUse::Relative),
            2 => Some(CurrentUse::Input),
            _ => None,
        }
    }
}

/// Versions 2 and 3 on the wire (borrowing from the file bytes).
#[derive(Debug, Serialize, Deserialize)]
struct Wire<'a> {
    magic: [u8; 4],
    version: u16,
    kind: u8,
    sample_time: f32,
    n_inputs: u8,
    #[serde(borrow)]
    layers: &'a [u8],
    inputs: &'a [u8],
    outputs: &'a [u8],
    states: &'a [u8],
    current: u8,
    params: &'a [u8],
    notes: &'a str,
}

/// Version 1 on the wire.
#[derive(Debug, Deserialize)]
struct WireV1<'a> {
    #[allow(dead_code)]
    magic: [u8; 4],
    #[allow(dead_code)]
    version: u16,
    kind: u8,
    sample_time: f32,
    n_inputs: u8,
    #[serde(borrow)]
    layers: &'a [u8],
    input_names: &'a str,
    output_names: &'a str,
    params: &'a [u8],
    metadata: &'a str,
}

/// What a model file says besides the model itself (borrowed from the
/// file).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelMeta<'a> {
    /// Format version of the file (1 to 3).
    pub version: u16,
    /// Sample time, s.
    pub sample_time: f32,
    /// The inputs, in the model's order.
    pub inputs: Channels<'a>,
    /// The outputs, in the model's order.
    pub outputs: Channels<'a>,
    /// A state-space model's states, outputs first (empty for the network
    /// and for version 1 files).
    pub states: Names<'a>,
    /// How the current entered training (version 1: [`CurrentUse::Input`]
    /// when an input is `current_bx`, else [`CurrentUse::Ignored`]; the
    /// host reads the rest from the notes).
    pub current: CurrentUse,
    /// Free-text training record (JSON by convention).
    pub notes: &'a str,
}

impl<'a> ModelMeta<'a> {
    /// Whether the input names are exactly `names`, in order.
    pub fn inputs_are(&self, names: &[&str]) -> bool {
        self.inputs.names_are(names)
    }

    /// Whether the output names are exactly `names`, in order.
    pub fn outputs_are(&self, names: &[&str]) -> bool {
        self.outputs.names_are(names)
    }
}

/// A loaded network and what the file says about it.
#[derive(Clone, Debug)]
pub struct Model<'a, const L: usize, const N: usize, const W: usize, const S: usize> {
    /// The network, filter states at zero.
    pub network: Network<f32, L, N, W, S>,
    /// Names, units, ranges, sample time, notes.
    pub meta: ModelMeta<'a>,
}

/// A loaded physics model and what the file says about it.
#[derive(Clone, Debug)]
pub struct PhysicsModel<'a> {
    /// The physics model's coefficients, ready to step.
    pub model: crate::physics::Physics<f32>,
    /// Names, units, ranges, sample time, notes.
    pub meta: ModelMeta<'a>,
}

/// A loaded state-space model and what the file says about it.
#[derive(Clone, Debug)]
pub struct StateSpaceModel<
    'a,
    const NX: usize,
    const NU: usize,
    const H: usize,
    const H2: usize = 0,
> {
    /// The model, state at its mean.
    pub model: StateSpace<f32, NX, NU, H, H2>,
    /// Names, units, ranges, sample time, notes (also the model's Δt).
    pub meta: ModelMeta<'a>,
}
