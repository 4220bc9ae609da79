//! What can go wrong building a network from parameters, and stepping it.

/// Why a network could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NetError {
    /// No layers, or more than the capacity `L`.
    LayerCount {
        /// How many the parameters ask for.
        got: usize,
        /// How many this build's capacity holds.
        capacity: usize,
    },
    /// Zero inputs, or more than the width capacity `N`.
    InputCount {
        /// How many the parameters ask for.
        got: usize,
        /// How many this build's capacity holds.
        capacity: usize,
    },
    /// A layer with zero neurons or more than `N`.
    LayerWidth {
        /// The layer (0 is the first hidden layer).
        layer: usize,
        /// How many the parameters ask for.
        got: usize,
        /// How many this build's capacity holds.
        capacity: usize,
    },
    /// A filter order of 0 or above `2·S`.
    FilterOrder {
        /// The layer (0 is the first hidden layer).
        layer: usize,
        /// How many the parameters ask for.
        got: usize,
        /// How many this build's capacity holds.
        capacity: usize,
    },
    /// More weights in total than the capacity `W`.
    WeightCount {
        /// How many the parameters ask for.
        got: usize,
        /// How many this build's capacity holds.
        capacity: usize,
    },
    /// The flat parameter slice has the wrong length.
    ParamCount {
        /// Expected from the shape.
        expected: usize,
        /// How many were given.
        got: usize,
    },
    /// A parameter is NaN or infinite.
    NonFinite {
        /// Index in the flat parameter vector.
        index: usize,
    },
    /// A weight, bias, slope or numerator coefficient beyond
    /// ±[`PARAM_LIMIT`], or a mean beyond ±[`SCALE_LIMIT`].
    ///
    /// [`PARAM_LIMIT`]: crate::network::PARAM_LIMIT
    /// [`SCALE_LIMIT`]: crate::network::SCALE_LIMIT
    OutOfRange {
        /// Index in the flat parameter vector.
        index: usize,
    },
    /// A normalisation standard deviation outside
    /// [1/[`SCALE_LIMIT`], [`SCALE_LIMIT`]].
    ///
    /// [`SCALE_LIMIT`]: crate::network::SCALE_LIMIT
    BadScale {
        /// Index in the flat parameter vector.
        index: usize,
    },
    /// An activation the model kind does not support (a state-space model
    /// takes tanh or the fast rational tanh).
    Activation,
    /// A filter section has a pole outside [`POLE_RADIUS`], or a first-order
    /// section has non-zero second-order coefficients.
    ///
    /// [`POLE_RADIUS`]: crate::filter::POLE_RADIUS
    Unstable {
        /// The layer (0 is the first hidden layer).
        layer: usize,
        /// The neuron within the layer (0 is the first).
        neuron: usize,
        /// The section within the neuron's filter (0 is the first).
        section: usize,
    },
}

impl core::fmt::Display for NetError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match *self {
            NetError::LayerCount { got, capacity } => write!(f, "{got} layers (capacity 1..={capacity})"),
            NetError::InputCount { got, capacity } => write!(f, "{got} inputs (capacity 1..={capacity})"),
            NetError::LayerWidth { layer, got, capacity } => {
                write!(f, "layer {layer} has {got} neurons (capacity 1..={capacity})")
            }
            NetError::FilterOrder { layer, got, capacity } => {
                write!(f, "layer {layer} has filter order {got} (capacity 1..={capacity})")
            }
            NetError::WeightCount { got, capacity } => write!(f, "{got} weights (capacity {capacity})"),
            NetError::ParamCount { expected, got } => {
                write!(f, "{got} parameters where the shape needs {expected}")
            }
            NetError::NonFinite { index } => write!(f, "parameter {index} is not finite"),
            NetError::OutOfRange { index } => write!(f, "parameter {index} is out of range"),
            NetError::BadScale { index } => write!(f, "normalisation scale {index} is out of range"),
            NetError::Activation => write!(f, "an activation this kind of model does not support"),
            NetError::Unstable { layer, neuron, section } => write!(
                f,
                "layer {layer} neuron {neuron} section {section} is not stable (a pole beyond the allowed radius)"
            ),
        }
    }
}

/// Why a step was not taken.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum StepError {
    /// `x` or `y` has the wrong length.
    Shape,
    /// An input was NaN or infinite: the sample was rejected, the filter
    /// states are unchanged and `y` holds the previous output.
    NonFiniteInput,
    /// The step would not have stayed finite (a physics model with a
    /// nearly singular mass matrix): the state is unchanged.
    NonFiniteState,
}

impl core::fmt::Display for StepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::Shape => write!(f, "input or output slice of the wrong length"),
            StepError::NonFiniteInput => write!(f, "a non-finite input (the sample was rejected)"),
            StepError::NonFiniteState => {
                write!(f, "the step did not stay finite (the state is unchanged)")
            }
        }
    }
}

impl core::error::Error for StepError {}

impl core::error::Error for NetError {}
