//! Why a model file could not be loaded.

use super::VERSION;
use crate::network::NetError;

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
        /// The layer (0 is the first hidden layer).
        layer: usize,
    },
    /// The sample time is not a number in (0, [`MAX_SAMPLE_TIME`](super::MAX_SAMPLE_TIME)] s.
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
    /// The physics model's coefficients or shape are invalid.
    Physics(crate::physics::PhysError),
    /// A hybrid model's output mask is empty or has bits past the six
    /// outputs.
    HybridMask {
        /// The file's mask.
        mask: u8,
    },
    /// A hybrid model's residual does not take the model's inputs or give
    /// its six outputs.
    HybridShape,
}

impl From<crate::physics::PhysError> for LoadError {
    fn from(e: crate::physics::PhysError) -> Self {
        LoadError::Physics(e)
    }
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
            LoadError::BadSampleTime => write!(
                f,
                "sample time must be a number of seconds > 0 and at most {}",
                super::MAX_SAMPLE_TIME
            ),
            LoadError::NameCount => write!(
                f,
                "the input/output/state names do not match the model's inputs/outputs/states"
            ),
            LoadError::BadRange => write!(f, "a training range is not finite or has min > max"),
            LoadError::UnknownCurrent { code } => write!(f, "unknown current mode {code}"),
            LoadError::ParamBytes => write!(f, "parameter block does not match the shape"),
            LoadError::Network(e) => write!(f, "{e}"),
            LoadError::Physics(e) => write!(f, "physics model: {e}"),
            LoadError::HybridMask { mask } => write!(
                f,
                "hybrid model: output mask {mask:#04x} corrects no output or names one past the six"
            ),
            LoadError::HybridShape => write!(
                f,
                "hybrid model: the residual does not take the model's inputs or give its six outputs"
            ),
        }
    }
}

impl core::error::Error for LoadError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            LoadError::Network(e) => Some(e),
            LoadError::Physics(e) => Some(e),
            _ => None,
        }
    }
}
