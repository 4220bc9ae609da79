//! The model file: postcard, magic, version, CRC-32.
//!
//! # Wire format (version 1)
//!
//! A model file is one [postcard] message followed by the CRC-32
//! (`CRC_32_ISO_HDLC`, the zlib/PNG CRC) of the message bytes, 4 bytes
//! little-endian, as postcard's `use-crc` flavour writes it. The message is
//! a struct of these fields, in this order (postcard encodes integers as
//! varints, `f32` as 4 bytes little-endian, byte strings and strings as a
//! varint length then the bytes):
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `magic` | `[u8; 4]` | `b"RVNT"` |
//! | `version` | `u16` | format version, [`VERSION`] |
//! | `kind` | `u8` | 0 = dynamic feedforward network (paper §3), 1 = state-space model |
//! | `sample_time` | `f32` | s, > 0 |
//! | `n_inputs` | `u8` | network inputs |
//! | `layers` | bytes | kind 0: 3 bytes per layer: width, filter order, activation code (0 tanh, 1 logistic, 2 linear, 3 fast tanh); kind 1: `nx, nu, h, n_out` |
//! | `input_names` | str | comma-separated, one per input |
//! | `output_names` | str | comma-separated, one per output |
//! | `params` | bytes | the runtime parameters as `f32` little-endian, in the layout of [`Network::from_flat`](crate::Network::from_flat) (kind 0) or [`StateSpace::from_flat`](crate::StateSpace::from_flat) (kind 1) |
//! | `metadata` | str | free text (the trainer writes JSON: data hashes, flags, seed, costs) |
//!
//! The loader checks, in order: length, magic, version (a newer one is
//! refused), CRC, the message structure, the shape against the capacity,
//! the name counts, finiteness and filter stability — each a distinct
//! [`LoadError`]. It borrows from the input (`&[u8]`, e.g. from
//! `include_bytes!`) and allocates nothing.

use crate::network::{param_count, LayerShape, NetError, Network};
use crate::statespace::StateSpace;
use crate::Activation;
use serde::{Deserialize, Serialize};

/// The first four bytes of every model file.
pub const MAGIC: [u8; 4] = *b"RVNT";
/// The format version this crate writes and the newest it reads.
pub const VERSION: u16 = 1;
/// `kind` of the paper's dynamic feedforward network.
pub const KIND_DYNAMIC: u8 = 0;
/// `kind` of the recurrent neural state-space model.
pub const KIND_STATE_SPACE: u8 = 1;

static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The message as it is on the wire (borrowing from the file bytes).
#[derive(Debug, Serialize, Deserialize)]
struct Wire<'a> {
    magic: [u8; 4],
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
    /// The message does not decode (cut short, or fields malformed).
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
    /// The number of names does not match the inputs or outputs.
    NameCount,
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
                write!(f, "model format version {found} is not supported (this build reads up to {VERSION})")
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
                "input/output names do not match the network's inputs/outputs"
            ),
            LoadError::ParamBytes => write!(f, "parameter block does not match the shape"),
            LoadError::Network(e) => write!(f, "{e}"),
        }
    }
}

/// A loaded model: the network and what the file says about it.
#[derive(Clone, Debug)]
pub struct Model<'a, const L: usize, const N: usize, const W: usize, const S: usize> {
    /// The network, filter states at zero.
    pub network: Network<f32, L, N, W, S>,
    /// Sample time, s.
    pub sample_time: f32,
    /// Comma-separated input names.
    pub input_names: &'a str,
    /// Comma-separated output names.
    pub output_names: &'a str,
    /// Free-text training metadata.
    pub metadata: &'a str,
}

/// Number of comma-separated names (0 for an empty string).
fn count_names(s: &str) -> usize {
    if s.is_empty() {
        0
    } else {
        s.split(',').count()
    }
}

/// Length, magic, version, CRC and message structure: the checks every
/// kind of model shares.
fn decode(bytes: &[u8]) -> Result<Wire<'_>, LoadError> {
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
    if version != VERSION {
        return Err(LoadError::UnsupportedVersion { found: version });
    }
    // Check the CRC over the whole message first, so that any corruption is
    // reported as such (postcard checks it again while decoding).
    let n = bytes.len() - 4;
    let stored = u32::from_le_bytes([bytes[n], bytes[n + 1], bytes[n + 2], bytes[n + 3]]);
    if CRC.checksum(&bytes[..n]) != stored {
        return Err(LoadError::BadCrc);
    }
    let wire: Wire<'_> = match postcard::from_bytes_crc32(bytes, CRC.digest()) {
        Ok(w) => w,
        Err(postcard::Error::DeserializeBadCrc) => return Err(LoadError::BadCrc),
        Err(_) => return Err(LoadError::Malformed),
    };
    Ok(wire)
}

fn wrong_kind(found: u8, expected: u8) -> LoadError {
    if found == KIND_DYNAMIC || found == KIND_STATE_SPACE {
        LoadError::WrongKind { found, expected }
    } else {
        LoadError::UnknownKind { kind: found }
    }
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
    /// Sample time, s (also the model's Δt).
    pub sample_time: f32,
    /// Comma-separated input names.
    pub input_names: &'a str,
    /// Comma-separated output names.
    pub output_names: &'a str,
    /// Free-text training metadata.
    pub metadata: &'a str,
}

/// Validates and loads a state-space model file (kind 1): `layers` holds
/// `[nx, nu, h, n_out]` (one hidden layer) or `[nx, nu, h, n_out, h2]`
/// (two), `params` the layout of [`StateSpace::from_flat2`].
pub fn load_state_space<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    bytes: &[u8],
) -> Result<StateSpaceModel<'_, NX, NU, H, H2>, LoadError> {
    let mut model = StateSpace::placeholder();
    let meta = load_state_space_into(bytes, &mut model)?;
    Ok(StateSpaceModel {
        model,
        sample_time: meta.sample_time,
        input_names: meta.input_names,
        output_names: meta.output_names,
        metadata: meta.metadata,
    })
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
    let wire = decode(bytes)?;
    if wire.kind != KIND_STATE_SPACE {
        return Err(wrong_kind(wire.kind, KIND_STATE_SPACE));
    }
    if !(wire.sample_time > 0.0) || !wire.sample_time.is_finite() {
        return Err(LoadError::BadSampleTime);
    }
    let [nx, nu, h, n_out, h2] = match wire.layers {
        [a, b, c, d] => [*a as usize, *b as usize, *c as usize, *d as usize, 0],
        [a, b, c, d, e] if *e > 0 => [
            *a as usize,
            *b as usize,
            *c as usize,
            *d as usize,
            *e as usize,
        ],
        _ => return Err(LoadError::Malformed),
    };
    if wire.n_inputs as usize != nu
        || count_names(wire.input_names) != nu
        || count_names(wire.output_names) != n_out
    {
        return Err(LoadError::NameCount);
    }
    let count = crate::statespace::state_space_param_count2(nx, nu, h, h2);
    if wire.params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    let values = wire
        .params
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]));
    model.assign_from_flat_iter(nx, nu, h, h2, n_out, wire.sample_time, values, count)?;
    Ok(ModelMeta {
        sample_time: wire.sample_time,
        input_names: wire.input_names,
        output_names: wire.output_names,
        metadata: wire.metadata,
    })
}

/// What a model file says besides the network (borrowed from the file).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelMeta<'a> {
    /// Sample time, s.
    pub sample_time: f32,
    /// Comma-separated input names.
    pub input_names: &'a str,
    /// Comma-separated output names.
    pub output_names: &'a str,
    /// Free-text training metadata.
    pub metadata: &'a str,
}

/// Validates and loads a model file into a network of capacity
/// `(L, N, W, S)`.
pub fn load<const L: usize, const N: usize, const W: usize, const S: usize>(
    bytes: &[u8],
) -> Result<Model<'_, L, N, W, S>, LoadError> {
    let mut network = Network::placeholder();
    let meta = load_into(bytes, &mut network)?;
    Ok(Model {
        network,
        sample_time: meta.sample_time,
        input_names: meta.input_names,
        output_names: meta.output_names,
        metadata: meta.metadata,
    })
}

/// [`load`] into existing storage, in place: the way to load on an MCU
/// without a second copy of the network on the stack. On error `network`
/// is unchanged.
pub fn load_into<'a, const L: usize, const N: usize, const W: usize, const S: usize>(
    bytes: &'a [u8],
    network: &mut Network<f32, L, N, W, S>,
) -> Result<ModelMeta<'a>, LoadError> {
    let wire = decode(bytes)?;
    if wire.kind != KIND_DYNAMIC {
        return Err(wrong_kind(wire.kind, KIND_DYNAMIC));
    }
    if !(wire.sample_time > 0.0) || !wire.sample_time.is_finite() {
        return Err(LoadError::BadSampleTime);
    }
    if !wire.layers.len().is_multiple_of(3) || wire.layers.is_empty() || wire.layers.len() / 3 > L {
        return Err(LoadError::Network(NetError::LayerCount {
            got: wire.layers.len() / 3,
            capacity: L,
        }));
    }
    let n_layers = wire.layers.len() / 3;
    let mut shapes = [LayerShape {
        width: 0,
        order: 0,
        activation: Activation::Linear,
    }; L];
    for l in 0..n_layers {
        let c = &wire.layers[3 * l..3 * l + 3];
        shapes[l] = LayerShape {
            width: c[0],
            order: c[1],
            activation: Activation::from_code(c[2])
                .ok_or(LoadError::UnknownActivation { layer: l })?,
        };
    }
    let shapes = &shapes[..n_layers];
    let n_inputs = wire.n_inputs as usize;
    Network::<f32, L, N, W, S>::check_shape(n_inputs, shapes)?;
    if count_names(wire.input_names) != n_inputs
        || count_names(wire.output_names) != shapes[n_layers - 1].width as usize
    {
        return Err(LoadError::NameCount);
    }
    let count = param_count(n_inputs, shapes);
    if wire.params.len() != 4 * count {
        return Err(LoadError::ParamBytes);
    }
    network.assign_from_flat_bytes(n_inputs, shapes, wire.params)?;
    Ok(ModelMeta {
        sample_time: wire.sample_time,
        input_names: wire.input_names,
        output_names: wire.output_names,
        metadata: wire.metadata,
    })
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

/// Writing model files (feature `std`, for the trainer).
#[cfg(feature = "std")]
pub mod write {
    use super::*;
    extern crate std;
    use std::string::String;
    use std::vec::Vec;

    /// Everything a model file holds besides the network.
    #[derive(Debug, Clone, Default)]
    pub struct ModelInfo {
        /// Sample time, s.
        pub sample_time: f32,
        /// Input names.
        pub input_names: Vec<String>,
        /// Output names.
        pub output_names: Vec<String>,
        /// Free-text metadata (JSON by convention).
        pub metadata: String,
    }

    /// Encodes a state-space model (kind 1) from its shape and runtime
    /// parameters (rounded to `f32`).
    pub fn state_space_to_bytes(
        nx: usize,
        nu: usize,
        h: usize,
        n_out: usize,
        params: &[f64],
        info: &ModelInfo,
    ) -> Vec<u8> {
        let layers = [nx as u8, nu as u8, h as u8, n_out as u8];
        encode(KIND_STATE_SPACE, nu, &layers, params, info)
    }

    /// [`state_space_to_bytes`] with a second hidden layer of `h2` neurons
    /// (`layers` = `[nx, nu, h, n_out, h2]`; `h2 = 0` writes the
    /// one-layer form).
    pub fn state_space2_to_bytes(
        nx: usize,
        nu: usize,
        h: usize,
        h2: usize,
        n_out: usize,
        params: &[f64],
        info: &ModelInfo,
    ) -> Vec<u8> {
        if h2 == 0 {
            return state_space_to_bytes(nx, nu, h, n_out, params, info);
        }
        let layers = [nx as u8, nu as u8, h as u8, n_out as u8, h2 as u8];
        encode(KIND_STATE_SPACE, nu, &layers, params, info)
    }

    fn encode(
        kind: u8,
        n_inputs: usize,
        layers: &[u8],
        params: &[f64],
        info: &ModelInfo,
    ) -> Vec<u8> {
        let mut pbytes = Vec::with_capacity(4 * params.len());
        for p in params {
            pbytes.extend_from_slice(&(*p as f32).to_le_bytes());
        }
        let input_names = info.input_names.join(",");
        let output_names = info.output_names.join(",");
        let wire = Wire {
            magic: MAGIC,
            version: VERSION,
            kind,
            sample_time: info.sample_time,
            n_inputs: n_inputs as u8,
            layers,
            input_names: &input_names,
            output_names: &output_names,
            params: &pbytes,
            metadata: &info.metadata,
        };
        // Serialising into a Vec cannot fail for this struct.
        postcard::to_stdvec_crc32(&wire, CRC.digest()).unwrap_or_default()
    }

    /// Encodes a model from its shape and runtime parameters (rounded to
    /// `f32`). The result loads with [`load`] into any network whose
    /// capacity fits the shape.
    pub fn to_bytes(
        n_inputs: usize,
        shapes: &[LayerShape],
        params: &[f64],
        info: &ModelInfo,
    ) -> Vec<u8> {
        let mut layers = Vec::with_capacity(3 * shapes.len());
        for s in shapes {
            layers.extend_from_slice(&[s.width, s.order, s.activation as u8]);
        }
        encode(KIND_DYNAMIC, n_inputs, &layers, params, info)
    }
}
