//! The model file: postcard, magic, version, CRC-32, and what a model
//! says about itself in typed fields.
//!
//! # Wire format (version 2)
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
//! | `kind` | `u8` | 0 = dynamic feedforward network (paper §3), 1 = state-space model |
//! | `sample_time` | `f32` | s, > 0 |
//! | `n_inputs` | `u8` | model inputs |
//! | `layers` | bytes | kind 0: 3 bytes per layer: width, filter order, activation code (0 tanh, 1 logistic, 2 linear, 3 fast tanh); kind 1: `nx, nu, h, n_out[, h2[, activation]]` (no `h2`: one hidden layer; no activation byte: tanh) |
//! | `inputs` | bytes: seq of [`Channel`] | one per input: name, unit, training range |
//! | `outputs` | bytes: seq of [`Channel`] | one per output: name, unit, training range |
//! | `states` | bytes: seq of str | kind 1: the name of every state (outputs first); kind 0: empty |
//! | `current` | `u8` | how the ocean current entered training, [`CurrentUse`] |
//! | `params` | bytes | the runtime parameters as `f32` little-endian, in the layout of [`Network::from_flat`](crate::Network::from_flat) (kind 0) or [`StateSpace::from_flat`](crate::StateSpace::from_flat) (kind 1) |
//! | `notes` | str | free-text training record (the trainer writes JSON: data hashes, flags, seed, costs) |
//!
//! A [`Channel`] is `name: str, unit: str, range: Option<[f32; 2]>`: the
//! unit is SI text (`"N"`, `"N·m"`, `"m/s"`, `"rad/s"`), `"1"` for a
//! dimensionless value (a unitless stick command in [-1, 1], a gravity
//! direction), `""` when unknown; the range is the smallest and largest
//! value in the training data.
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

pub use any::{load_any, AnyModel};
pub use lists::{ChannelIter, Channels, NameIter, Names};

use crate::network::{param_count, LayerShape, NetError, Network};
use crate::statespace::{StateSpace, StateSpaceShape};
use crate::Activation;
use serde::{Deserialize, Serialize};

/// The first four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"RVNT";
/// The format version this crate writes and the newest it reads.
pub const VERSION: u16 = 2;
/// `kind` of the paper's dynamic feedforward network.
pub const KIND_DYNAMIC: u8 = 0;
/// `kind` of the recurrent neural state-space model.
pub const KIND_STATE_SPACE: u8 = 1;
/// Most inputs, outputs or states a model file may name.
pub const MAX_CHANNELS: usize = 255;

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

/// Version 2 on the wire (borrowing from the file bytes).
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

/// Why a model file was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum LoadError {
    /// Shorter than the smallest possible file.
    Truncated,
    /// The first four bytes are not `RVNT`.
    BadMagic,
    /// A format version this build does not read.
    UnsupportedVersion {
        /// The file's version.
        found: u16,
    },
    /// The CRC-32 does not match the content.
    BadCrc,
    /// The message does not decode (cut short or fields malformed).
    Malformed,
    /// A known model kind, but not the one asked for (e.g. a state-space
    /// file given to the feedforward loader).
    WrongKind {
        /// The file's kind.
        found: u8,
        /// The kind the caller loads.
        expected: u8,
    },
    /// A model kind this build does not know.
    UnknownKind {
        /// The file's kind code.
        kind: u8,
    },
    /// An activation code this build does not know.
    UnknownActivation {
        /// Layer index.
        layer: usize,
    },
    /// The sample time is not a finite number > 0.
    BadSampleTime,
    /// The number of names does not match the inputs, outputs or states.
    NameCount,
    /// A training range that is not finite or has min > max.
    BadRange,
    /// A current code this build does not know.
    UnknownCurrent {
        /// The file's code.
        code: u8,
    },
    /// The parameter bytes are not `4 ×` the shape's parameter count.
    ParamBytes,
    /// The shape or parameters are invalid for this network type.
    Network(NetError),
}

impl From<NetError> for LoadError {
    fn from(e: NetError) -> Self {
        LoadError::Network(e)
    }
}

impl core::fmt::Display for LoadError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LoadError::Truncated => write!(f, "file too short to be a model"),
            LoadError::BadMagic => write!(f, "not a rovnet model file (bad magic)"),
            LoadError::UnsupportedVersion { found } => {
                write!(f, "model format version {found} is not supported (this build reads 1 to {VERSION})")
            }
            LoadError::BadCrc => write!(f, "CRC mismatch: the file is corrupted"),
            LoadError::Malformed => write!(f, "the file's structure is malformed or cut short"),
            LoadError::UnknownKind { kind } => write!(f, "unknown model kind {kind}"),
            LoadError::WrongKind { found, expected } => {
                write!(
                    f,
                    "the file holds model kind {found}, expected kind {expected}"
                )
            }
            LoadError::UnknownActivation { layer } => {
                write!(f, "layer {layer}: unknown activation")
            }
            LoadError::BadSampleTime => write!(f, "sample time must be a finite number > 0"),
            LoadError::NameCount => write!(
                f,
                "the input/output/state names do not match the model's inputs/outputs/states"
            ),
            LoadError::BadRange => write!(f, "a training range is not finite or has min > max"),
            LoadError::UnknownCurrent { code } => write!(f, "unknown current mode {code}"),
            LoadError::ParamBytes => write!(f, "parameter block does not match the shape"),
            LoadError::Network(e) => write!(f, "{e}"),
        }
    }
}

impl core::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            LoadError::Network(e) => Some(e),
            _ => None,
        }
    }
}

/// What a model file says besides the model itself (borrowed from the
/// file).
#[derive(Clone, Debug, PartialEq)]
pub struct ModelMeta<'a> {
    /// Format version of the file (1 or 2).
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

/// A decoded message of either version, before the shape is checked.
struct Decoded<'a> {
    kind: u8,
    n_inputs: u8,
    layers: &'a [u8],
    params: &'a [u8],
    meta: ModelMeta<'a>,
}

/// Length, magic, version, CRC and message structure: the checks every
/// kind of model shares.
fn decode(bytes: &[u8]) -> Result<Decoded<'_>, LoadError> {
    if bytes.len() < 4 + 1 + 4 {
        return Err(if bytes.len() >= 4 && bytes[..4] != MAGIC {
            LoadError::BadMagic
        } else {
            LoadError::Truncated
        });
    }
    if bytes[..4] != MAGIC {
        return Err(LoadError::BadMagic);
    }
    let (version, _) =
        postcard::take_from_bytes::<u16>(&bytes[4..]).map_err(|_| LoadError::Truncated)?;
    if version == 0 || version > VERSION {
        return Err(LoadError::UnsupportedVersion { found: version });
    }
    // Check the CRC over the whole message first, so that any corruption is
    // reported as such (postcard checks it again while decoding).
    let n = bytes.len() - 4;
    let stored = u32::from_le_bytes([bytes[n], bytes[n + 1], bytes[n + 2], bytes[n + 3]]);
    if CRC.checksum(&bytes[..n]) != stored {
        return Err(LoadError::BadCrc);
    }
    // The CRC of the whole message has passed: whatever fails now is the
    // structure (postcard would report a short parse as a CRC error).
    let map = |_| LoadError::Malformed;
    let d = if version == 1 {
        let w: WireV1<'_> = postcard::from_bytes_crc32(bytes, CRC.digest()).map_err(map)?;
        let inputs = Channels::from_names(w.input_names);
        let current = if inputs.iter().any(|c| c.name == "current_bx") {
            CurrentUse::Input
        } else {
            CurrentUse::Ignored
        };
        Decoded {
            kind: w.kind,
            n_inputs: w.n_inputs,
            layers: w.layers,
            params: w.params,
            meta: ModelMeta {
                version,
                sample_time: w.sample_time,
                inputs,
                outputs: Channels::from_names(w.output_names),
                states: Names::empty(),
                current,
                notes: w.metadata,
            },
        }
    } else {
        let w: Wire<'_> = postcard::from_bytes_crc32(bytes, CRC.digest()).map_err(map)?;
        let current = CurrentUse::from_code(w.current)
            .ok_or(LoadError::UnknownCurrent { code: w.current })?;
        Decoded {
            kind: w.kind,
            n_inputs: w.n_inputs,
            layers: w.layers,
            params: w.params,
            meta: ModelMeta {
                version,
                sample_time: w.sample_time,
                inputs: Channels::from_wire(w.inputs)?,
                outputs: Channels::from_wire(w.outputs)?,
                states: Names::from_wire(w.states)?,
                current,
                notes: w.notes,
            },
        }
    };
    if !(d.meta.sample_time > 0.0) || !d.meta.sample_time.is_finite() {
        return Err(LoadError::BadSampleTime);
    }
    let bad_range = |c: Channel<'_>| {
        c.range
            .is_some_and(|[lo, hi]| !(lo <= hi) || !lo.is_finite() || !hi.is_finite())
    };
    if d.meta
        .inputs
        .iter()
        .chain(d.meta.outputs.iter())
        .any(bad_range)
    {
        return Err(LoadError::BadRange);
    }
    Ok(d)
}

/// The kind check's error: a kind this build knows, or one it does not.
pub(crate) fn wrong_kind(found: u8, expected: u8) -> LoadError {
    if found == KIND_DYNAMIC || found == KIND_STATE_SPACE {
        LoadError::WrongKind { found, expected }
    } else {
        LoadError::UnknownKind { kind: found }
    }
}

/// The kind code of a model file that passes the common checks (magic,
/// version, CRC, structure), for callers that dispatch on it.
pub fn kind_of(bytes: &[u8]) -> Result<u8, LoadError> {
    decode(bytes).map(|d| d.kind)
}

/// Validates and loads a state-space model file (kind 1): `layers` holds
/// `[nx, nu, h, n_out]` (one hidden layer, tanh), `[nx, nu, h, n_out, h2]`
/// (two, tanh) or `[nx, nu, h, n_out, h2, activation]` (`h2` may be 0),
/// `params` the layout of [`StateSpace::from_flat`].
pub fn load_state_space<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<StateSpaceModel<'_, NX, NU, H, H2>, LoadError> {
    let mut model = StateSpace::placeholder();
    let meta = load_state_space_into(bytes, &mut model)?;
    Ok(StateSpaceModel { model, meta })
}

/// [`load_state_space`] into existing storage, in place (no second copy
/// on the stack, for an MCU). On error `model` is unchanged.
pub fn load_state_space_into<
    'a,
    const NX: usize,
    const NU: usize,
    const H: usize,
    const H2: usize,
>(
    bytes: &'a [u8],
    model: &mut StateSpace<f32, NX, NU, H, H2>,
) -> Result<ModelMeta<'a>, LoadError> {
    let d = decode(bytes)?;
    if d.kind != KIND_STATE_SPACE {
        return Err(wrong_kind(d.kind, KIND_STATE_SPACE));
    }
    let (nx, nu, h, n_out) = match d.layers {
        [a, b, c, e, ..] => (*a as usize, *b as usize, *c as usize, *e as usize),
        _ => return Err(LoadError::Malformed),
    };
    let (h2, activation) = match d.layers[4..] {
        [] => (0, Activation::Tanh),
        [g] if g > 0 => (g as usize, Activation::Tanh),
        [g, code] => match Activation::from_code(code) {
            Some(a @ (Activation::Tanh | Activation::FastTanh)) => (g as usize, a),
            _ => return Err(LoadError::UnknownActivation { layer: 0 }),
        },
        _ => return Err(LoadError::Malformed),
    };
    if d.n_inputs as usize != nu
        || d.meta.inputs.len() != nu
        || d.meta.outputs.len() != n_out
        || (d.meta.version >= 2 && d.meta.states.len() != nx)
    {
        return Err(LoadError::NameCount);
    }
    let shape = StateSpaceShape {
        nx,
        nu,
        h,
        h2,
        n_out,
        activation,
    };
    let count = shape.param_count();
    if d.params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    let values = d
        .params
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    model.assign_from_flat_iter(shape, d.meta.sample_time, values, count)?;
    Ok(d.meta)
}

/// Validates and loads a model file into a network of capacity
/// `(L, N, W, S)`.
pub fn load<const L: usize, const N: usize, const W: usize, const S: usize>(
    bytes: &[u8],
) -> Result<Model<'_, L, N, W, S>, LoadError> {
    let mut network = Network::placeholder();
    let meta = load_into(bytes, &mut network)?;
    Ok(Model { network, meta })
}

/// [`load`] into existing storage, in place: the way to load on an MCU
/// without a second copy of the network on the stack. On error `network`
/// is unchanged.
pub fn load_into<'a, const L: usize, const N: usize, const W: usize, const S: usize>(
    bytes: &'a [u8],
    network: &mut Network<f32, L, N, W, S>,
) -> Result<ModelMeta<'a>, LoadError> {
    let d = decode(bytes)?;
    if d.kind != KIND_DYNAMIC {
        return Err(wrong_kind(d.kind, KIND_DYNAMIC));
    }
    if !d.layers.len().is_multiple_of(3) || d.layers.is_empty() || d.layers.len() / 3 > L {
        return Err(LoadError::Network(NetError::LayerCount {
            got: d.layers.len() / 3,
            capacity: L,
        }));
    }
    let n_layers = d.layers.len() / 3;
    let mut shapes = [LayerShape {
        width: 0,
        order: 0,
        activation: Activation::Linear,
    }; L];
    for l in 0..n_layers {
        let c = &d.layers[3 * l..3 * l + 3];
        shapes[l] = LayerShape {
            width: c[0],
            order: c[1],
            activation: Activation::from_code(c[2])
                .ok_or(LoadError::UnknownActivation { layer: l })?,
        };
    }
    let shapes = &shapes[..n_layers];
    let n_inputs = d.n_inputs as usize;
    Network::<f32, L, N, W, S>::check_shape(n_inputs, shapes)?;
    if d.meta.inputs.len() != n_inputs
        || d.meta.outputs.len() != shapes[n_layers - 1].width as usize
        || !d.meta.states.is_empty()
    {
        return Err(LoadError::NameCount);
    }
    let count = param_count(n_inputs, shapes);
    if d.params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    network.assign_from_flat_bytes(n_inputs, shapes, d.params)?;
    Ok(d.meta)
}

impl<const L: usize, const N: usize, const W: usize, const S: usize> Network<f32, L, N, W, S> {
    /// [`Network::from_flat`] from `f32` little-endian bytes, decoding in
    /// place (no second copy of the parameters).
    pub fn from_flat_bytes(
        n_inputs: usize,
        shapes: &[LayerShape],
        bytes: &[u8],
    ) -> Result<Self, NetError> {
        let mut net = Self::placeholder();
        net.assign_from_flat_bytes(n_inputs, shapes, bytes)?;
        Ok(net)
    }

    /// [`Network::assign_from_flat_iter`] from `f32` little-endian bytes.
    pub fn assign_from_flat_bytes(
        &mut self,
        n_inputs: usize,
        shapes: &[LayerShape],
        bytes: &[u8],
    ) -> Result<(), NetError> {
        Self::check_shape(n_inputs, shapes)?;
        let expected = param_count(n_inputs, shapes);
        if bytes.len() != 4 * expected {
            return Err(NetError::ParamCount {
                expected,
                got: bytes.len() / 4,
            });
        }
        let values = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
        self.assign_from_flat_iter(n_inputs, shapes, values, expected)
    }
}
