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
    /// Activation F.
    pub activation: Activation,
}

impl LayerShape {
    /// Number of filter sections per neuron: ⌈n/2⌉.
    pub const fn sections(&self) -> usize {
        (self.order as usize).div_ceil(2)
    }
}

/// Why a network could not be built.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum NetError {
    /// No layers, or more than the capacity `L`.
    LayerCount {
        /// Requested.
        got: usize,
        /// Capacity.
        capacity: usize,
    },
    /// Zero inputs, or more than the width capacity `N`.
    InputCount {
        /// Requested.
        got: usize,
        /// Capacity.
        capacity: usize,
    },
    /// A layer with zero neurons or more than `N`.
    LayerWidth {
        /// Layer index.
        layer: usize,
        /// Requested.
        got: usize,
        /// Capacity.
        capacity: usize,
    },
    /// A filter order of 0 or above `2·S`.
    FilterOrder {
        /// Layer index.
        layer: usize,
        /// Requested.
        got: usize,
        /// Capacity.
        capacity: usize,
    },
    /// More weights in total than the capacity `W`.
    WeightCount {
        /// Requested.
        got: usize,
        /// Capacity.
        capacity: usize,
    },
    /// The flat parameter slice has the wrong length.
    ParamCount {
        /// Expected from the shape.
        expected: usize,
        /// Given.
        got: usize,
    },
    /// A parameter is NaN or infinite.
    NonFinite {
        /// Index in the flat parameter vector.
        index: usize,
    },
    /// A weight, bias, slope or numerator coefficient beyond ±[`PARAM_LIMIT`],
    /// or a mean beyond ±[`SCALE_LIMIT`].
    OutOfRange {
        /// Index in the flat parameter vector.
        index: usize,
    },
    /// A normalisation standard deviation outside
    /// [1/[`SCALE_LIMIT`], [`SCALE_LIMIT`]].
    BadScale {
        /// Index in the flat parameter vector.
        index: usize,
    },
    /// An activation the model kind does not support (a state-space model
    /// takes tanh or the fast rational tanh).
    Activation,
    /// A filter section has a pole outside [`POLE_RADIUS`], or a first-order
    /// section has non-zero second-order coefficients.
    Unstable {
        /// Layer index.
        layer: usize,
        /// Neuron index.
        neuron: usize,
        /// Section index.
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
}

impl core::fmt::Display for StepError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            StepError::Shape => write!(f, "input or output slice of the wrong length"),
            StepError::NonFiniteInput => write!(f, "a non-finite input (the sample was rejected)"),
        }
    }
}

impl core::error::Error for StepError {}

impl core::error::Error for NetError {}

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
    /// Biases `c`.
    pub bias: [[T; N]; L],
    /// Slopes `g_s`.
    pub slope: [[T; N]; L],
    /// Filter sections.
    pub sec: [[[Section<T>; S]; N]; L],
    /// Input means.
    pub in_mean: [T; N],
    /// Input standard deviations.
    pub in_std: [T; N],
    /// Their reciprocals (`1 / in_std`, rounded as the loader rounds it).
    pub in_inv_std: [T; N],
    /// Output means.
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
    NetWeights<T, L, N, W, S>
{
    /// Checks a shape against the capacities.
    /// A `const fn`, so that [`NetWeights::from_parts`] checks at compile
    /// time with the same code.
    pub const fn check_shape(n_inputs: usize, shapes: &[LayerShape]) -> Result<(), NetError> {
        if shapes.is_empty() || shapes.len() > L {
            return Err(NetError::LayerCount {
                got: shapes.len(),
                capacity: L,
            });
        }
        if n_inputs == 0 || n_inputs > N {
            return Err(NetError::InputCount {
                got: n_inputs,
                capacity: N,
            });
        }
        let (mut weights, mut m, mut l) = (0, n_inputs, 0);
        while l < shapes.len() {
            let s = shapes[l];
            let n = s.width as usize;
            if n == 0 || n > N {
                return Err(NetError::LayerWidth {
                    layer: l,
                    got: n,
                    capacity: N,
                });
            }
            if s.order == 0 || s.sections() > S {
                return Err(NetError::FilterOrder {
                    layer: l,
                    got: s.order as usize,
                    capacity: 2 * S,
                });
            }
            weights += n * m;
            m = n;
            l += 1;
        }
        if weights > W {
            return Err(NetError::WeightCount {
                got: weights,
                capacity: W,
            });
        }
        Ok(())
    }

    /// Builds a network from its runtime parameters, in this order:
    /// input mean and std (n_inputs each), output mean and std (n_outputs
    /// each), then per layer: weights (row per neuron), biases `c`, slopes
    /// `g_s`, and per neuron per section `b0 b1 b2 a1 a2`.
    /// The filter states start at zero; see [`Network::reset_to_rest`].
    pub fn from_flat(n_inputs: usize, shapes: &[LayerShape], p: &[T]) -> Result<Self, NetError> {
        Self::from_flat_iter(n_inputs, shapes, p.iter().copied(), p.len())
    }

    /// Weights from their fields, checking the shape against the capacity
    /// (so that a step cannot index out of bounds); a `const fn`, so that a
    /// build script can put a model into a `static` in flash. The values
    /// are not checked here: call [`NetWeights::validate`] before use.
    pub const fn from_parts(p: NetParts<T, L, N, W, S>) -> Result<Self, NetError> {
        let used = match p.shapes.split_at_checked(p.n_layers) {
            Some((used, _)) => used,
            None => {
                return Err(NetError::LayerCount {
                    got: p.n_layers,
                    capacity: L,
                })
            }
        };
        if let Err(e) = Self::check_shape(p.n_inputs, used) {
            return Err(e);
        }
        Ok(NetWeights {
            n_inputs: p.n_inputs,
            n_layers: p.n_layers,
            shapes: p.shapes,
            w: p.w,
            bias: p.bias,
            slope: p.slope,
            sec: p.sec,
            in_mean: p.in_mean,
            in_std: p.in_std,
            in_inv_std: p.in_inv_std,
            out_mean: p.out_mean,
            out_std: p.out_std,
        })
    }

    /// The fields (what a build script writes out as a `static`).
    pub fn parts(&self) -> NetParts<T, L, N, W, S> {
        NetParts {
            n_inputs: self.n_inputs,
            n_layers: self.n_layers,
            shapes: self.shapes,
            w: self.w,
            bias: self.bias,
            slope: self.slope,
            sec: self.sec,
            in_mean: self.in_mean,
            in_std: self.in_std,
            in_inv_std: self.in_inv_std,
            out_mean: self.out_mean,
            out_std: self.out_std,
        }
    }

    /// Valid, trivial weights (1 input → 1 linear neuron of order 1 with
    /// zero weights).
    pub fn placeholder() -> Self {
        let z = T::zero();
        let mut net = NetWeights {
            n_inputs: 1,
            n_layers: 1,
            shapes: [LayerShape {
                width: 1,
                order: 1,
                activation: Activation::Linear,
            }; L],
            w: [z; W],
            bias: [[z; N]; L],
            slope: [[T::one(); N]; L],
            sec: [[[Section::default(); S]; N]; L],
            in_mean: [z; N],
            in_std: [T::one(); N],
            in_inv_std: [T::one(); N],
            out_mean: [z; N],
            out_std: [T::one(); N],
        };
        net.shapes[0] = LayerShape {
            width: 1,
            order: 1,
            activation: Activation::Linear,
        };
        net
    }

    /// [`NetWeights::from_flat`] from an iterator of `len` parameters.
    pub fn from_flat_iter<I: Iterator<Item = T> + Clone>(
        n_inputs: usize,
        shapes: &[LayerShape],
        p: I,
        len: usize,
    ) -> Result<Self, NetError> {
        let mut net = Self::placeholder();
        net.assign_from_flat_iter(n_inputs, shapes, p, len)?;
        Ok(net)
    }

    /// Replaces these weights, in place, by the ones the parameters
    /// describe (no second copy on the stack: what an MCU wants).
    /// Everything is validated before anything is written, so on error the
    /// weights are left as they were.
    pub fn assign_from_flat_iter<I: Iterator<Item = T> + Clone>(
        &mut self,
        n_inputs: usize,
        shapes: &[LayerShape],
        p: I,
        len: usize,
    ) -> Result<(), NetError> {
        Self::fill(None, n_inputs, shapes, p.clone(), len)?;
        Self::fill(Some(self), n_inputs, shapes, p, len)
    }

    fn fill<I: Iterator<Item = T>>(
        mut target: Option<&mut Self>,
        n_inputs: usize,
        shapes: &[LayerShape],
        mut p: I,
        len: usize,
    ) -> Result<(), NetError> {
        Self::check_shape(n_inputs, shapes)?;
        let expected = param_count(n_inputs, shapes);
        if len != expected {
            return Err(NetError::ParamCount { expected, got: len });
        }
        let z = T::zero();
        let mut k = 0usize;
        let n_out = shapes[shapes.len() - 1].width as usize;
        let n_norm = 2 * n_inputs + 2 * n_out;
        let mut next = || -> Result<T, NetError> {
            let v = p.next().ok_or(NetError::ParamCount { expected, got: k })?;
            if !v.is_finite() {
                return Err(NetError::NonFinite { index: k });
            }
            let limit = if k < n_norm { SCALE_LIMIT } else { PARAM_LIMIT };
            if v.abs().to_f64() > limit {
                return Err(NetError::OutOfRange { index: k });
            }
            k += 1;
            Ok(v)
        };
        if let Some(net) = target.as_deref_mut() {
            net.n_inputs = n_inputs;
            net.n_layers = shapes.len();
            net.shapes[..shapes.len()].copy_from_slice(shapes);
        }
        for i in 0..n_inputs {
            let v = next()?;
            if let Some(net) = target.as_deref_mut() {
                net.in_mean[i] = v;
            }
        }
        for i in 0..n_inputs {
            let sd = next()?;
            if !(sd.to_f64() >= 1.0 / SCALE_LIMIT) {
                return Err(NetError::BadScale {
                    index: n_inputs + i,
                });
            }
            if let Some(net) = target.as_deref_mut() {
                net.in_std[i] = sd;
                net.in_inv_std[i] = T::one() / sd;
            }
        }
        for i in 0..n_out {
            let v = next()?;
            if let Some(net) = target.as_deref_mut() {
                net.out_mean[i] = v;
            }
        }
        for i in 0..n_out {
            let sd = next()?;
            if !(sd.to_f64() >= 1.0 / SCALE_LIMIT) {
                return Err(NetError::BadScale {
                    index: 2 * n_inputs + n_out + i,
                });
            }
            if let Some(net) = target.as_deref_mut() {
                net.out_std[i] = sd;
            }
        }
        let mut woff = 0;
        let mut m = n_inputs;
        for (l, s) in shapes.iter().enumerate() {
            let n = s.width as usize;
            for q in 0..n * m {
                let v = next()?;
                if let Some(net) = target.as_deref_mut() {
                    net.w[woff + q] = v;
                }
            }
            woff += n * m;
            for j in 0..n {
                let v = next()?;
                if let Some(net) = target.as_deref_mut() {
                    net.bias[l][j] = v;
                }
            }
            for j in 0..n {
                let v = next()?;
                if let Some(net) = target.as_deref_mut() {
                    net.slope[l][j] = v;
                }
            }
            let ns = s.sections();
            for j in 0..n {
                for q in 0..ns {
                    let c = [next()?, next()?, next()?, next()?, next()?];
                    let section = Section {
                        b: [c[0], c[1], c[2]],
                        a: [c[3], c[4]],
                    };
                    let first_order = (s.order as usize) % 2 == 1 && q == ns - 1;
                    if !section.is_stable(POLE_RADIUS) || (first_order && (c[2] != z || c[4] != z))
                    {
                        return Err(NetError::Unstable {
                            layer: l,
                            neuron: j,
                            section: q,
                        });
                    }
                    if let Some(net) = target.as_deref_mut() {
                        net.sec[l][j][q] = section;
                    }
                }
            }
            m = n;
        }
        Ok(())
    }

    /// Writes the runtime parameters in the [`NetWeights::from_flat`]
    /// layout; returns how many were written, or `None` if `out` is too
    /// short.
    pub fn to_flat(&self, out: &mut [T]) -> Option<usize> {
        let count = self.param_count();
        if out.len() < count {
            return None;
        }
        for (o, v) in out.iter_mut().zip(self.flat()) {
            *o = v;
        }
        Some(count)
    }

    /// The runtime parameters in the [`NetWeights::from_flat`] layout, one
    /// at a time (no buffer: what validating weights in flash needs).
    pub fn flat(&self) -> impl Iterator<Item = T> + Clone + '_ {
        let ni = self.n_inputs;
        let no = self.n_outputs();
        let width = move |l: usize| -> usize {
            if l == 0 {
                ni
            } else {
                self.shapes[l - 1].width as usize
            }
        };
        let head = self.in_mean[..ni]
            .iter()
            .chain(&self.in_std[..ni])
            .chain(&self.out_mean[..no])
            .chain(&self.out_std[..no])
            .copied();
        let layers = (0..self.n_layers).flat_map(move |l| {
            let s = self.shapes[l];
            let (n, ns, m) = (s.width as usize, s.sections(), width(l));
            let woff: usize = (0..l)
                .map(|k| width(k) * self.shapes[k].width as usize)
                .sum();
            self.w[woff..woff + n * m]
                .iter()
                .chain(&self.bias[l][..n])
                .chain(&self.slope[l][..n])
                .copied()
                .chain(self.sec[l][..n].iter().flat_map(move |neuron| {
                    neuron[..ns]
                        .iter()
                        .flat_map(|c| [c.b[0], c.b[1], c.b[2], c.a[0], c.a[1]])
                }))
        });
        head.chain(layers)
    }

    /// Checks everything [`NetWeights::from_flat`] checks (shape, finite
    /// and bounded values, scales, stable filters) and that the stored
    /// reciprocal scales are the loader's: for weights built at compile
    /// time with [`NetWeights::from_parts`], before they are used.
    pub fn validate(&self) -> Result<(), NetError> {
        Self::fill(
            None,
            self.n_inputs,
            self.shapes(),
            self.flat(),
            self.param_count(),
        )?;
        for i in 0..self.n_inputs {
            if self.in_inv_std[i] != T::one() / self.in_std[i] {
                return Err(NetError::BadScale {
                    index: self.n_inputs + i,
                });
            }
        }
        Ok(())
    }

    /// Number of inputs.
    pub fn n_inputs(&self) -> usize {
        self.n_inputs
    }

    /// Number of outputs (width of the last layer).
    pub fn n_outputs(&self) -> usize {
        self.shapes[self.n_layers - 1].width as usize
    }

    /// The layer shapes.
    pub fn shapes(&self) -> &[LayerShape] {
        &self.shapes[..self.n_layers]
    }

    /// Total number of runtime parameters.
    pub fn param_count(&self) -> usize {
        param_count(self.n_inputs, self.shapes())
    }

    /// A state with every filter at zero and the last output at the output
    /// mean (zero is *not* rest when inputs are normalised; see
    /// [`NetWeights::reset_to_rest`]).
    pub fn zero_state(&self) -> NetState<T, L, N, S> {
        NetState {
            st: [[[SectionState::default(); S]; N]; L],
            last_out: self.out_mean,
        }
    }

    /// Puts every filter at the steady state that the constant input `x0`
    /// (physical units) would hold — "from rest" in `SPEC.md` §5 — and
    /// writes the corresponding steady output to `y`.
    pub fn reset_to_rest(
        &self,
        state: &mut NetState<T, L, N, S>,
        x0: &[T],
        y: &mut [T],
    ) -> Result<(), StepError> {
        self.reset_to_rest_traced(state, x0, y, &mut NoTrace)
    }

    /// [`NetWeights::reset_to_rest`] reporting the steady internals (φ, the
    /// sections' steady outputs, y) to a [`Tracer`].
    pub fn reset_to_rest_traced<R: Tracer<T>>(
        &self,
        state: &mut NetState<T, L, N, S>,
        x0: &[T],
        y: &mut [T],
        tr: &mut R,
    ) -> Result<(), StepError> {
        if x0.len() != self.n_inputs || y.len() != self.n_outputs() {
            return Err(StepError::Shape);
        }
        if x0.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFiniteInput);
        }
        let mut a = [T::zero(); N];
        let mut b = [T::zero(); N];
        self.normalise_into(x0, &mut a[..self.n_inputs]);
        tr.inputs(&a[..self.n_inputs]);
        let mut m = self.n_inputs;
        let mut woff = 0;
        let mut outs = [T::zero(); S];
        for l in 0..self.n_layers {
            let s = self.shapes[l];
            let n = s.width as usize;
            for j in 0..n {
                let row = &self.w[woff + j * m..woff + (j + 1) * m];
                let mut phi = self.bias[l][j];
                for i in 0..m {
                    phi = phi + row[i] * a[i];
                }
                let mut u = phi;
                for q in 0..s.sections() {
                    let (st, out) = self.sec[l][j][q].rest(u);
                    state.st[l][j][q] = st;
                    u = out;
                    outs[q] = u;
                }
                b[j] = s.activation.apply(self.slope[l][j] * u);
                tr.neuron(l, j, phi, &outs[..s.sections()], b[j]);
            }
            woff += n * m;
            m = n;
            core::mem::swap(&mut a, &mut b);
        }
        for i in 0..m {
            let v = a[i] * self.out_std[i] + self.out_mean[i];
            state.last_out[i] = v;
            y[i] = v;
        }
        Ok(())
    }

    /// One time step: input `x` (physical units, length `n_inputs`) →
    /// output `y` (physical units, length `n_outputs`).
    ///
    /// Non-finite inputs are rejected: the states stay as they were, `y`
    /// repeats the last output, and [`StepError::NonFiniteInput`] is
    /// returned. Finite inputs are clamped to ±[`INPUT_CLAMP`] standard
    /// deviations after normalisation, so the states always stay finite.
    ///
    /// ```
    /// use dynnet::{StepError, RefNetwork};
    /// let bytes = include_bytes!("../tests/fixtures/reference.rvnt");
    /// let net: RefNetwork<f32> = dynnet::load(bytes).unwrap().network;
    /// // The weights never change; the state is the network's memory.
    /// let w = net.weights();
    /// let mut state = w.zero_state();
    /// let mut y = [0.0f32; 6];
    /// w.reset_to_rest(&mut state, &[0.0; 3], &mut y).unwrap();
    /// w.step(&mut state, &[460.0, 0.0, 0.0], &mut y).unwrap();
    /// let before = y;
    /// // A NaN input is rejected: the states stay, the output repeats.
    /// assert_eq!(w.step(&mut state, &[f32::NAN, 0.0, 0.0], &mut y), Err(StepError::NonFiniteInput));
    /// assert_eq!(y, before);
    /// // A slice of the wrong length is an error, not a panic.
    /// assert_eq!(w.step(&mut state, &[1.0], &mut y), Err(StepError::Shape));
    /// ```
    #[inline]
    pub fn step(
        &self,
        state: &mut NetState<T, L, N, S>,
        x: &[T],
        y: &mut [T],
    ) -> Result<(), StepError> {
        self.step_traced(state, x, y, &mut NoTrace)
    }

    /// [`NetWeights::step`] reporting its internals to a [`Tracer`].
    #[inline]
    pub fn step_traced<R: Tracer<T>>(
        &self,
        state: &mut NetState<T, L, N, S>,
        x: &[T],
        y: &mut [T],
        tr: &mut R,
    ) -> Result<(), StepError> {
        let n_out = self.n_outputs();
        if x.len() != self.n_inputs || y.len() != n_out {
            return Err(StepError::Shape);
        }
        if !crate::real::all_finite(x) {
            y.copy_from_slice(&state.last_out[..n_out]);
            return Err(StepError::NonFiniteInput);
        }
        if !R::ACTIVE {
            self.forward(state, x, y, self.n_inputs, self.n_layers, |l| {
                self.shapes[l].width as usize
            });
            return Ok(());
        }
        // Two layer buffers used alternately (no copying between layers).
        let mut bufs = [[T::zero(); N]; 2];
        self.normalise_into(x, &mut bufs[0][..self.n_inputs]);
        tr.inputs(&bufs[0][..self.n_inputs]);
        let mut m = self.n_inputs;
        let mut woff = 0;
        let mut outs = [T::zero(); S];
        for l in 0..self.n_layers {
            let s = self.shapes[l];
            let n = s.width as usize;
            let ns = s.sections();
            let (lo, hi) = bufs.split_at_mut(1);
            let (a, b) = if l % 2 == 0 {
                (&lo[0], &mut hi[0])
            } else {
                (&hi[0], &mut lo[0])
            };
            let inputs = &a[..m];
            let act = s.activation;
            let neurons = self.w[woff..woff + n * m]
                .chunks_exact(m)
                .zip(self.sec[l].iter().zip(state.st[l].iter_mut()))
                .zip(self.bias[l].iter().zip(self.slope[l].iter()))
                .zip(b.iter_mut());
            for (j, (((row, (sec, st)), (&c, &g)), out)) in neurons.enumerate() {
                let mut phi = c;
                for (w, x) in row.iter().zip(inputs) {
                    phi = phi + *w * *x;
                }
                let mut u = phi;
                for (q, (sq, sst)) in sec[..ns].iter().zip(st[..ns].iter_mut()).enumerate() {
                    u = sq.step(sst, u);
                    outs[q] = u;
                }
                let y = act.apply(g * u);
                tr.neuron(l, j, phi, &outs[..ns], y);
                *out = y;
            }
            woff += n * m;
            m = n;
        }
        let a = &bufs[self.n_layers % 2];
        for i in 0..n_out {
            let v = a[i] * self.out_std[i] + self.out_mean[i];
            state.last_out[i] = v;
            y[i] = v;
        }
        Ok(())
    }

    /// Whether the network has `n_inputs` inputs and layers of these
    /// widths (the shape an exact-shape kernel was compiled for).
    #[inline]
    pub fn is_shape(&self, n_inputs: usize, widths: &[usize]) -> bool {
        n_inputs == self.n_inputs
            && widths.len() == self.n_layers
            && widths
                .iter()
                .zip(self.shapes())
                .all(|(w, s)| *w == s.width as usize)
    }

    /// [`NetWeights::step`] through a kernel compiled for one shape: a
    /// two-layer network of `I` inputs, `H` hidden and `O` output neurons,
    /// whose loops the compiler unrolls (what an MCU image built for one
    /// model wants), computing the same bits as [`NetWeights::step`]. A
    /// network of another shape is [`StepError::Shape`].
    #[inline]
    pub fn step_exact<const I: usize, const H: usize, const O: usize>(
        &self,
        state: &mut NetState<T, L, N, S>,
        x: &[T],
        y: &mut [T],
    ) -> Result<(), StepError> {
        let exact = self.n_layers == 2
            && self.n_inputs == I
            && self.shapes[0].width as usize == H
            && self.shapes[1].width as usize == O
            && I <= N
            && H <= N
            && O <= N
            && I * H + H * O <= W;
        if !exact {
            return Err(StepError::Shape);
        }
        if x.len() != I || y.len() != O {
            return Err(StepError::Shape);
        }
        if !crate::real::all_finite(x) {
            y.copy_from_slice(&state.last_out[..O]);
            return Err(StepError::NonFiniteInput);
        }
        self.forward_exact::<I, H, O>(state, x, y);
        Ok(())
    }

    /// The untraced forward pass for a finite `x` of `n_in` values and `y`
    /// of the last layer's width, over `n_layers` layers of `width(l)`
    /// neurons, with two buffers used alternately.
    #[inline(always)]
    fn forward(
        &self,
        state: &mut NetState<T, L, N, S>,
        x: &[T],
        y: &mut [T],
        n_in: usize,
        n_layers: usize,
        width: impl Fn(usize) -> usize,
    ) {
        let mut bufs = [[T::zero(); N]; 2];
        self.normalise_into(x, &mut bufs[0][..n_in]);
        let mut m = n_in;
        let mut woff = 0;
        for l in 0..n_layers {
            let n = width(l);
            let (lo, hi) = bufs.split_at_mut(1);
            let (a, b) = if l % 2 == 0 {
                (&lo[0], &mut hi[0])
            } else {
                (&hi[0], &mut lo[0])
            };
            self.layer(l, woff, &a[..m], &mut state.st[l], &mut b[..n]);
            woff += n * m;
            m = n;
        }
        self.output(&bufs[n_layers % 2][..m], y, &mut state.last_out);
    }

    /// [`NetWeights::forward`] of a two-layer network of `I` inputs, `H`
    /// hidden and `O` output neurons, with layers of exactly those sizes
    /// (nothing to clear): the exact-shape kernel, on the same neuron code.
    #[inline(always)]
    fn forward_exact<const I: usize, const H: usize, const O: usize>(
        &self,
        state: &mut NetState<T, L, N, S>,
        x: &[T],
        y: &mut [T],
    ) {
        let mut a = [T::zero(); I];
        self.normalise_into(x, &mut a);
        let (st0, st1) = state.st.split_at_mut(1);
        // The hidden layer built as an array of its neurons (no buffer to
        // clear first: zeroing 16 floats is a `memset` call on a
        // Cortex-M4F).
        let mut h: [T; H] = core::array::from_fn(|j| self.neuron(0, j, 0, &a, &mut st0[0][j]));
        self.activate(0, &mut h);
        let mut o = [T::zero(); O];
        self.layer(1, I * H, &h, &mut st1[0], &mut o);
        self.output(&o, y, &mut state.last_out);
    }

    /// `(x − μ)/σ`, clamped to ±[`INPUT_CLAMP`], into `a` (its length).
    #[inline(always)]
    fn normalise_into(&self, x: &[T], a: &mut [T]) {
        let c = T::of(INPUT_CLAMP);
        for (i, (ai, xi)) in a.iter_mut().zip(x).enumerate() {
            let v = (*xi - self.in_mean[i]) * self.in_inv_std[i];
            // One test on |v| in the common case.
            *ai = if v.abs() > c {
                if v > T::zero() {
                    c
                } else {
                    -c
                }
            } else {
                v
            };
        }
    }

    /// Layer `l` (weights from `woff`, `inputs.len()` inputs) into `out`
    /// (its width): weighted sums and filters first, then the activation
    /// over the whole layer with the match outside the loop.
    #[inline(always)]
    fn layer(
        &self,
        l: usize,
        woff: usize,
        inputs: &[T],
        st: &mut [[SectionState<T>; S]; N],
        out: &mut [T],
    ) {
        for (j, o) in out.iter_mut().enumerate() {
            *o = self.neuron(l, j, woff, inputs, &mut st[j]);
        }
        self.activate(l, out);
    }

    /// Neuron `j` of layer `l` before its activation: the weighted sum,
    /// the filter sections, the slope.
    #[inline(always)]
    fn neuron(
        &self,
        l: usize,
        j: usize,
        woff: usize,
        inputs: &[T],
        st: &mut [SectionState<T>; S],
    ) -> T {
        let m = inputs.len();
        // With one section per neuron of capacity, every layer has one.
        let ns = if S == 1 { 1 } else { self.shapes[l].sections() };
        let row = &self.w[woff + j * m..woff + (j + 1) * m];
        let mut u = self.bias[l][j];
        for i in 0..m {
            u = u + row[i] * inputs[i];
        }
        let sec = &self.sec[l][j];
        for q in 0..ns {
            u = sec[q].step(&mut st[q], u);
        }
        self.slope[l][j] * u
    }

    /// Layer `l`'s activation over its outputs.
    #[inline(always)]
    fn activate(&self, l: usize, out: &mut [T]) {
        match self.shapes[l].activation {
            Activation::Linear => {}
            Activation::Tanh => out.iter_mut().for_each(|v| *v = v.tanh_libm()),
            // Every value in a step is finite (inputs checked, weights
            // and states bounded): the NaN test of `fast_tanh` is moot.
            Activation::FastTanh => crate::activation::fast_tanh_layer(out),
            Activation::Logistic => out
                .iter_mut()
                .for_each(|v| *v = Activation::Logistic.apply(*v)),
        }
    }

    /// `y = a·σ + μ` (physical units), remembered as the last output.
    #[inline(always)]
    fn output(&self, a: &[T], y: &mut [T], last: &mut [T; N]) {
        for (i, (yi, ai)) in y.iter_mut().zip(a).enumerate() {
            let v = *ai * self.out_std[i] + self.out_mean[i];
            last[i] = v;
            *yi = v;
        }
    }

    /// The direct-form coefficients of eq. 8 for one neuron:
    /// `a = [1, a_1 … a_n]`, `b = [b_0 … b_n]` written into the first n + 1
    /// entries of `a` and `b`. Returns n, or `None` for an index out of
    /// range or slices shorter than n + 1.
    pub fn direct_form(
        &self,
        layer: usize,
        neuron: usize,
        a: &mut [f64],
        b: &mut [f64],
    ) -> Option<usize> {
        if layer >= self.n_layers || neuron >= self.shapes[layer].width as usize {
            return None;
        }
        let s = self.shapes[layer];
        let order = s.order as usize;
        if a.len() <= order || b.len() <= order {
            return None;
        }
        let (da, db) = crate::filter::direct_form::<T, 9>(
            &self.sec[layer][neuron][..s.sections().min(4)],
            order,
        );
        a[..=order].copy_from_slice(&da[..=order]);
        b[..=order].copy_from_slice(&db[..=order]);
        Some(order)
    }

    /// The sections of one neuron.
    pub fn sections(&self, layer: usize, neuron: usize) -> &[Section<T>] {
        if layer >= self.n_layers {
            return &[];
        }
        &self.sec[layer][neuron.min(N - 1)][..self.shapes[layer].sections()]
    }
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

    /// The weights.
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
    /// let bytes = include_bytes!("../tests/fixtures/reference.rvnt");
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
