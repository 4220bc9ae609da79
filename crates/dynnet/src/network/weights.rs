//! Building, checking and reading a network's weights: from flat
//! parameters (checked in two passes, in place), from compile-time parts,
//! validated, and back out in the same layout.

use super::*;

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
}
