//! Writing model files (feature `std`, for the trainer).

use super::*;
use crate::StateSpaceShape;
extern crate std;
use std::string::String;
use std::vec::Vec;

/// One input or output as the trainer describes it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ChannelInfo {
    /// The channel's column name in the data files.
    pub name: String,
    /// SI unit text, `"1"` dimensionless, `""` unknown.
    pub unit: String,
    /// Smallest and largest training value.
    pub range: Option<[f32; 2]>,
}

impl ChannelInfo {
    /// A channel with only a name.
    pub fn named(name: &str) -> Self {
        ChannelInfo {
            name: name.into(),
            ..Default::default()
        }
    }
}

/// Everything a model file holds besides the model.
#[derive(Debug, Clone, Default)]
pub struct ModelInfo {
    /// Sample time, s.
    pub sample_time: f32,
    /// The inputs, in the model's order.
    pub inputs: Vec<ChannelInfo>,
    /// The outputs, in the model's order.
    pub outputs: Vec<ChannelInfo>,
    /// A state-space model's state names, outputs first (empty for the
    /// network).
    pub states: Vec<String>,
    /// How the current entered training.
    pub current: CurrentUse,
    /// Free-text training record (JSON by convention).
    pub notes: String,
}

impl ModelInfo {
    /// Names only (units unknown, no ranges), no states, no notes.
    pub fn named(sample_time: f32, inputs: &[&str], outputs: &[&str]) -> Self {
        ModelInfo {
            sample_time,
            inputs: inputs.iter().map(|n| ChannelInfo::named(n)).collect(),
            outputs: outputs.iter().map(|n| ChannelInfo::named(n)).collect(),
            ..Default::default()
        }
    }
}

/// Why a model could not be encoded.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// More inputs, outputs or states than a file may name.
    TooManyChannels {
        /// `"inputs"`, `"outputs"` or `"states"`.
        field: &'static str,
        /// How many were given.
        got: usize,
    },
    /// A layer width, input count or filter order above 255.
    ShapeTooLarge,
    /// A file over [`MAX_FILE_BYTES`] (the notes or names are too long).
    TooLarge {
        /// Its size, bytes.
        bytes: usize,
    },
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::TooManyChannels { field, got } => write!(
                f,
                "{got} {field}: a model file names at most {MAX_CHANNELS}"
            ),
            EncodeError::ShapeTooLarge => {
                write!(f, "a layer width, input count or order above 255")
            }
            EncodeError::TooLarge { bytes } => write!(
                f,
                "{bytes} bytes: a model file holds at most {MAX_FILE_BYTES} (shorter notes or names)"
            ),
        }
    }
}

impl core::error::Error for EncodeError {}

fn byte(v: usize) -> Result<u8, EncodeError> {
    u8::try_from(v).map_err(|_| EncodeError::ShapeTooLarge)
}

/// Encodes a state-space model (kind 1) from its shape and runtime
/// parameters (rounded to `f32`).
pub fn state_space_to_bytes(
    shape: StateSpaceShape,
    params: &[f64],
    info: &ModelInfo,
) -> Result<Vec<u8>, EncodeError> {
    let StateSpaceShape {
        nx,
        nu,
        h,
        h2,
        n_out,
        activation,
        linear,
    } = shape;
    let mut layers = std::vec![byte(nx)?, byte(nu)?, byte(h)?, byte(n_out)?];
    // The shortest form that says the shape: the activation byte only when
    // it is not tanh or the linear part follows.
    if linear {
        layers.extend_from_slice(&[byte(h2)?, activation as u8, 1]);
    } else if activation != crate::Activation::Tanh {
        layers.extend_from_slice(&[byte(h2)?, activation as u8]);
    } else if h2 > 0 {
        layers.push(byte(h2)?);
    }
    encode(KIND_STATE_SPACE, nu, &layers, params, info)
}

/// Encodes a physics model (kind 2) of `n_inputs` inputs and `substeps`
/// RK4 steps per sample from its coefficients (the
/// [`Layout`](crate::physics::Layout), rounded to `f32`). The states are
/// always [`PHYS_STATE_NAMES`](crate::physics::PHYS_STATE_NAMES): `info`'s
/// `states` are ignored.
pub fn physics_to_bytes(
    n_inputs: usize,
    substeps: usize,
    params: &[f64],
    info: &ModelInfo,
) -> Result<Vec<u8>, EncodeError> {
    let mut info = info.clone();
    info.states = crate::physics::PHYS_STATE_NAMES
        .iter()
        .map(|s| String::from(*s))
        .collect();
    let layers = [byte(n_inputs)?, byte(substeps)?];
    encode(KIND_PHYSICS, n_inputs, &layers, params, &info)
}

/// Encodes a hybrid model (kind 3): the physics model of `n_inputs`
/// inputs and `substeps` RK4 steps (its coefficients `physics`), the
/// state-space residual of `shape` (its parameters `residual`, its state
/// names `residual_states`) and the output mask (bit `i`: the residual
/// corrects output `i`). `info`'s `states` are ignored.
pub fn hybrid_to_bytes(
    n_inputs: usize,
    substeps: usize,
    physics: &[f64],
    shape: StateSpaceShape,
    residual: &[f64],
    residual_states: &[String],
    mask: u8,
    info: &ModelInfo,
) -> Result<Vec<u8>, EncodeError> {
    let mut info = info.clone();
    info.states = crate::physics::PHYS_STATE_NAMES
        .iter()
        .map(|s| String::from(*s))
        .chain(residual_states.iter().cloned())
        .collect();
    let layers = [
        byte(n_inputs)?,
        byte(substeps)?,
        mask,
        byte(shape.nx)?,
        byte(shape.nu)?,
        byte(shape.h)?,
        byte(shape.n_out)?,
        byte(shape.h2)?,
        shape.activation as u8,
        shape.linear as u8,
    ];
    let params: Vec<f64> = physics.iter().chain(residual).copied().collect();
    encode(KIND_HYBRID, n_inputs, &layers, &params, &info)
}

/// Encodes a network from its shape and runtime parameters (rounded to
/// `f32`). The result loads with [`load`] into any network whose capacity
/// fits the shape.
pub fn to_bytes(
    n_inputs: usize,
    shapes: &[LayerShape],
    params: &[f64],
    info: &ModelInfo,
) -> Result<Vec<u8>, EncodeError> {
    let mut layers = Vec::with_capacity(3 * shapes.len());
    for s in shapes {
        layers.extend_from_slice(&[s.width, s.order, s.activation as u8]);
    }
    encode(KIND_DYNAMIC, n_inputs, &layers, params, info)
}

/// A list as the file holds it: the postcard sequence as bytes.
fn list<T: serde::Serialize>(field: &'static str, items: &[T]) -> Result<Vec<u8>, EncodeError> {
    if items.len() > MAX_CHANNELS {
        return Err(EncodeError::TooManyChannels {
            field,
            got: items.len(),
        });
    }
    // Serialising into a Vec cannot fail for these types.
    Ok(postcard::to_stdvec(items).unwrap_or_default())
}

fn channels(field: &'static str, given: &[ChannelInfo]) -> Result<Vec<u8>, EncodeError> {
    let items: Vec<Channel<'_>> = given
        .iter()
        .map(|c| Channel {
            name: &c.name,
            unit: &c.unit,
            range: c.range,
        })
        .collect();
    list(field, &items)
}

fn encode(
    kind: u8,
    n_inputs: usize,
    layers: &[u8],
    params: &[f64],
    info: &ModelInfo,
) -> Result<Vec<u8>, EncodeError> {
    let mut pbytes = Vec::with_capacity(4 * params.len());
    for p in params {
        pbytes.extend_from_slice(&(*p as f32).to_le_bytes());
    }
    let states: Vec<&str> = info.states.iter().map(String::as_str).collect();
    let (inputs, outputs, states) = (
        channels("inputs", &info.inputs)?,
        channels("outputs", &info.outputs)?,
        list("states", &states)?,
    );
    let wire = Wire {
        magic: MAGIC,
        version: VERSION,
        kind,
        sample_time: info.sample_time,
        n_inputs: byte(n_inputs)?,
        layers,
        inputs: &inputs,
        outputs: &outputs,
        states: &states,
        current: info.current as u8,
        params: &pbytes,
        notes: &info.notes,
    };
    // Serialising into a Vec cannot fail for this struct.
    let bytes = postcard::to_stdvec_crc32(&wire, CRC.digest()).unwrap_or_default();
    if bytes.len() > MAX_FILE_BYTES {
        return Err(EncodeError::TooLarge { bytes: bytes.len() });
    }
    Ok(bytes)
}
