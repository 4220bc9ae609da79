//! Stepping a network: its rest state, one step (traced for the
//! trainer, untraced, or through an exact-shape kernel), the layers'
//! forward pass, and the filters' coefficients.

use super::*;

impl<T: Real, const L: usize, const N: usize, const W: usize, const S: usize>
    NetWeights<T, L, N, W, S>
{
    /// Puts every filter at the steady state that the constant input `x0`
    /// (physical units) would hold — "from rest" in `docs/model.md` §5 — and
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
    /// let bytes = include_bytes!("../../tests/fixtures/reference.rvnt");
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
