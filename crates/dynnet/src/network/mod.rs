//! The dynamic neural network (paper Fig. 6): layers of dynamic neurons,
//! fully connected between neighbours, all memory inside the filters.

use crate::activation::Activation;
use crate::filter::{Section, SectionState, POLE_RADIUS};
use crate::real::Real;

/// The shape of one layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct LayerShape {
    /// Number of neurons.
    pub width: u8,
    /// Filter order n ≥ 1 of every neuron in the layer.
    pub order: u8,
    /// The activation `F` of eq. 9 that every neuron of the layer
    /// applies.
    pub activation: Activation,
}

impl LayerShape {
    /// Number of filter sections per neuron: ⌈n/2⌉.
    pub const fn sections(&self) -> usize {
        (self.order as usize).div_ceil(2)
    }
}

/// Normalised inputs are clamped to ±this many standard deviations, so that
/// finite but absurd inputs cannot overflow the filter states.
pub const INPUT_CLAMP: f64 = 1e3;
/// Largest |weight|, |bias|, |slope| or |numerator coefficient| a network
/// accepts. With [`INPUT_CLAMP`], [`STATE_LIMIT`] and [`SCALE_LIMIT`] this
/// bounds every intermediate value well inside `f32` range, so a step can
/// never produce a non-finite output (found by fuzzing the loader).
pub const PARAM_LIMIT: f64 = 1e6;
/// Largest |mean| and standard deviation, and the inverse of the smallest
/// standard deviation, of the normalisation.
pub const SCALE_LIMIT: f64 = 1e9;
/// Filter outputs and states saturate at ±this value (normalised units;
/// trained networks stay many orders of magnitude below it).
pub const STATE_LIMIT: f64 = 1e15;

/// Observes the internals of a step (the trainer records them for
/// back-propagation through time). The default observer does nothing.
pub trait Tracer<T> {
    /// Whether the tracer records anything (`false` lets the step skip the
    /// bookkeeping entirely).
    const ACTIVE: bool = true;
    /// Called once per neuron per step with the weighted sum `φ` (eq. 7),
    /// each section's output (the last is `γ`, eq. 8) and `y` (eq. 9).
    fn neuron(&mut self, layer: usize, neuron: usize, phi: T, sections: &[T], y: T);
    /// Called once per step with the normalised, clamped network inputs.
    fn inputs(&mut self, _x: &[T]) {}
}

/// The tracer that records nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTrace;
impl<T> Tracer<T> for NoTrace {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn neuron(&mut self, _: usize, _: usize, _: T, _: &[T], _: T) {}
}

/// A dynamic neural network with fixed capacities: at most `L` layers, `N`
/// neurons (and inputs) per layer, `W` weights in all, and `S` filter
/// sections (order ≤ 2·S) per neuron.
///
/// If a `Network` exists, its shape fits its capacity, every parameter is
/// finite and every filter is stable, so [`Network::step`] cannot fail except
/// on the caller's slice lengths and non-finite inputs.
///
/// ```
/// use dynnet::{Activation, LayerShape, Network};
/// // 1 input → 1 linear neuron of order 1: γ(k) = 0.5 γ(k−1) + 0.5 φ(k).
/// let shape = [LayerShape { width: 1, order: 1, activation: Activation::Linear }];
/// // in mean, in std, out mean, out std, w, bias, slope, b0 b1 b2 a1 a2
/// let p = [0.0, 1.0, 0.0, 1.0, 1.0, 0.0, 1.0, 0.5, 0.0, 0.0, -0.5, 0.0];
/// let mut net = Network::<f32, 2, 4, 16, 1>::from_flat(1, &shape, &p).unwrap();
/// let mut y = [0.0];
/// net.step(&[1.0], &mut y).unwrap();
/// assert_eq!(y[0], 0.5);
/// net.step(&[1.0], &mut y).unwrap();
/// assert_eq!(y[0], 0.75);
/// ```
///
/// A `Network` is its weights ([`NetWeights`], never changed by a step)
/// and its memory ([`NetState`]); an MCU keeps the weights in flash (a
/// `static` built by [`NetWeights::from_parts`]) and only the state in RAM.
#[derive(Clone, Debug)]
pub struct Network<T, const L: usize, const N: usize, const W: usize, const S: usize> {
    weights: NetWeights<T, L, N, W, S>,
    state: NetState<T, L, N, S>,
}

/// The parameters of a [`Network`]: shape, weights, biases, slopes, filter
/// coefficients and normalisation. Nothing in it changes while the network
/// runs, so it can live in flash; [`NetWeights::step`] advances a
/// [`NetState`] kept elsewhere.
///
/// If a `NetWeights` exists, its shape fits its capacity, so a step cannot
/// panic; one built by [`NetWeights::from_flat`] (or loaded from a model
/// file) is also finite and stable, and [`NetWeights::validate`] checks
/// the same for one built at compile time by [`NetWeights::from_parts`].
#[derive(Clone, Debug)]
pub struct NetWeights<T, const L: usize, const N: usize, const W: usize, const S: usize> {
    n_inputs: usize,
    n_layers: usize,
    shapes: [LayerShape; L],
    w: [T; W],
    bias: [[T; N]; L],
    slope: [[T; N]; L],
    sec: [[[Section<T>; S]; N]; L],
    in_mean: [T; N],
    in_std: [T; N],
    in_inv_std: [T; N],
    out_mean: [T; N],
    out_std: [T; N],
}

/// The memory of a network: every filter's delay states and the last
/// output (repeated when an input is rejected).
#[derive(Clone, Debug)]
pub struct NetState<T, const L: usize, const N: usize, const S: usize> {
    st: [[[SectionState<T>; S]; N]; L],
    last_out: [T; N],
}

/// The fields of a [`NetWeights`], for building one at compile time (a
/// build script turns a model file into a `static` of these, so that the
/// weights stay in flash). The layout is that of the struct: `w` holds the
/// weight rows of every layer one after the other, `sec[l][j][q]` section
/// `q` of neuron `j` of layer `l`; unused entries are ignored.
#[derive(Clone, Copy, Debug)]
pub struct NetParts<T, const L: usize, const N: usize, const W: usize, const S: usize> {
    /// Number of inputs.
    pub n_inputs: usize,
    /// Number of layers used.
    pub n_layers: usize,
    /// Layer shapes (the first `n_layers`).
    pub shapes: [LayerShape; L],
    /// Weights, layer after layer, one row of `m` inputs per neuron.
    pub w: [T; W],
    /// The bias `c_j` of eq. 7 of each neuron, per layer.
    pub bias: [[T; N]; L],
    /// The slope `g_sj` of eq. 9 of each neuron, per layer.
    pub slope: [[T; N]; L],
    /// The IIR filter of eq. 8 of each neuron, as cascaded sections,
    /// per layer.
    pub sec: [[[Section<T>; S]; N]; L],
    /// Means subtracted from the inputs before the first layer
    /// (normalisation).
    pub in_mean: [T; N],
    /// Input standard deviations.
    pub in_std: [T; N],
    /// Their reciprocals (`1 / in_std`, rounded as the loader rounds it).
    pub in_inv_std: [T; N],
    /// Means added back to the outputs after the last layer
    /// (normalisation).
    pub out_mean: [T; N],
    /// Output standard deviations.
    pub out_std: [T; N],
}

/// The number of runtime parameters of a shape (the flat layout of
/// [`Network::from_flat`]), or `None` for an empty shape.
pub fn param_count(n_inputs: usize, shapes: &[LayerShape]) -> usize {
    let n_out = shapes.last().map(|s| s.width as usize).unwrap_or(0);
    let mut count = 2 * n_inputs + 2 * n_out;
    let mut m = n_inputs;
    for s in shapes {
        let n = s.width as usize;
        count += n * m + 2 * n + 5 * n * s.sections();
        m = n;
    }
    count
}

impl<T: Real, const L: usize, const N: usize, const W: usize, const S: usize>
    Network<T, L, N, W, S>
{
    /// A network of these weights, its filters at zero.
    pub fn from_weights(weights: NetWeights<T, L, N, W, S>) -> Self {
        let state = weights.zero_state();
        Network { weights, state }
    }

    /// Checks a shape against the capacities.
    pub fn check_shape(n_inputs: usize, shapes: &[LayerShape]) -> Result<(), NetError> {
        NetWeights::<T, L, N, W, S>::check_shape(n_inputs, shapes)
    }

    /// Builds a network from its runtime parameters ([`NetWeights::from_flat`]).
    /// The filter states start at zero; see [`Network::reset_to_rest`].
    pub fn from_flat(n_inputs: usize, shapes: &[LayerShape], p: &[T]) -> Result<Self, NetError> {
        NetWeights::from_flat(n_inputs, shapes, p).map(Self::from_weights)
    }

    /// A valid, trivial network (1 input → 1 linear neuron of order 1 with
    /// zero weights): the starting value of storage that
    /// [`Network::assign_from_flat_iter`] or [`crate::load_into`] fills in
    /// place.
    pub fn placeholder() -> Self {
        Self::from_weights(NetWeights::placeholder())
    }

    /// [`Network::from_flat`] from an iterator of `len` parameters.
    pub fn from_flat_iter<I: Iterator<Item = T> + Clone>(
        n_inputs: usize,
        shapes: &[LayerShape],
        p: I,
        len: usize,
    ) -> Result<Self, NetError> {
        NetWeights::from_flat_iter(n_inputs, shapes, p, len).map(Self::from_weights)
    }

    /// Replaces this network, in place, by the one the parameters describe
    /// (no second copy on the stack: what an MCU wants), its filters at
    /// zero. On error the network is left as it was.
    pub fn assign_from_flat_iter<I: Iterator<Item = T> + Clone>(
        &mut self,
        n_inputs: usize,
        shapes: &[LayerShape],
        p: I,
        len: usize,
    ) -> Result<(), NetError> {
        self.weights
            .assign_from_flat_iter(n_inputs, shapes, p, len)?;
        self.state = self.weights.zero_state();
        Ok(())
    }

    /// The weights, shapes and normalisation this network steps with.
    pub fn weights(&self) -> &NetWeights<T, L, N, W, S> {
        &self.weights
    }

    /// The memory (filter states, last output).
    pub fn state(&self) -> &NetState<T, L, N, S> {
        &self.state
    }

    /// Puts the network back into a memory saved with [`Network::state`]
    /// (a trainer's checkpoint).
    pub fn restore_state(&mut self, state: &NetState<T, L, N, S>) {
        self.state.clone_from(state);
    }

    /// Writes the runtime parameters ([`NetWeights::to_flat`]).
    pub fn to_flat(&self, out: &mut [T]) -> Option<usize> {
        self.weights.to_flat(out)
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.weights.n_inputs()
    }

    /// Number of outputs (width of the last layer).
    pub fn n_outputs(&self) -> usize {
        self.weights.n_outputs()
    }

    /// The layer shapes.
    pub fn shapes(&self) -> &[LayerShape] {
        self.weights.shapes()
    }

    /// Total number of runtime parameters.
    pub fn param_count(&self) -> usize {
        self.weights.param_count()
    }

    /// Sets every filter state to zero (zero is *not* rest when inputs are
    /// normalised; see [`Network::reset_to_rest`]).
    pub fn reset_zero(&mut self) {
        self.state = self.weights.zero_state();
    }

    /// Puts every filter at the steady state that the constant input `x0`
    /// would hold ([`NetWeights::reset_to_rest`]).
    pub fn reset_to_rest(&mut self, x0: &[T], y: &mut [T]) -> Result<(), StepError> {
        self.weights.reset_to_rest(&mut self.state, x0, y)
    }

    /// [`Network::reset_to_rest`] reporting to a [`Tracer`].
    pub fn reset_to_rest_traced<R: Tracer<T>>(
        &mut self,
        x0: &[T],
        y: &mut [T],
        tr: &mut R,
    ) -> Result<(), StepError> {
        self.weights
            .reset_to_rest_traced(&mut self.state, x0, y, tr)
    }

    /// One time step ([`NetWeights::step`]).
    ///
    /// ```
    /// use dynnet::{StepError, RefNetwork};
    /// let bytes = include_bytes!("../../tests/fixtures/reference.rvnt");
    /// let mut net: RefNetwork<f32> = dynnet::load(bytes).unwrap().network;
    /// let mut y = [0.0f32; 6];
    /// net.reset_to_rest(&[0.0; 3], &mut y).unwrap();
    /// net.step(&[460.0, 0.0, 0.0], &mut y).unwrap();
    /// let before = y;
    /// assert_eq!(net.step(&[f32::NAN, 0.0, 0.0], &mut y), Err(StepError::NonFiniteInput));
    /// assert_eq!(y, before);
    /// ```
    #[inline]
    pub fn step(&mut self, x: &[T], y: &mut [T]) -> Result<(), StepError> {
        self.weights.step(&mut self.state, x, y)
    }

    /// [`Network::step`] reporting its internals to a [`Tracer`].
    #[inline]
    pub fn step_traced<R: Tracer<T>>(
        &mut self,
        x: &[T],
        y: &mut [T],
        tr: &mut R,
    ) -> Result<(), StepError> {
        self.weights.step_traced(&mut self.state, x, y, tr)
    }

    /// The direct-form coefficients of eq. 8 for one neuron
    /// ([`NetWeights::direct_form`]).
    pub fn direct_form(
        &self,
        layer: usize,
        neuron: usize,
        a: &mut [f64],
        b: &mut [f64],
    ) -> Option<usize> {
        self.weights.direct_form(layer, neuron, a, b)
    }

    /// The sections of one neuron.
    pub fn sections(&self, layer: usize, neuron: usize) -> &[Section<T>] {
        self.weights.sections(layer, neuron)
    }
}

mod error;
mod step;
mod weights;
pub use error::{NetError, StepError};
