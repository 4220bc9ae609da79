//! The recurrent neural state-space model: the physical state
//! `x` (e.g. `[u v w p q r φ θ]`) is the memory, and one or two tanh layers
//! give its increment:
//!
//! ```text
//! x̂ = (x − μ_x)/σ_x,   û = clamp((u − μ_u)/σ_u)
//! z = F(W₁ · [x̂; û] + b₁)             (h neurons)
//! z ← F(W₁₂ · z + b₁₂)                 (second layer, h₂ neurons, optional)
//! x(k+1) = x(k) + Δt · S ⊙ (W₂ · z + b₂)
//! y(k)   = x(k)[..n_out]            (the velocity part)
//! ```
//!
//! `F` is `tanh` (libm) or the fast rational tanh
//! ([`Activation::FastTanh`]: one division, no `exp`, what an MCU wants).
//!
//! Because the state is the velocity itself, an estimator can start it from
//! a DVL fix ([`StateSpace::set_state`]) and correct it at every fix. Same
//! guarantees as [`Network`](crate::Network): no allocation, generic
//! `f32`/`f64`, non-finite inputs rejected, and the state is kept within
//! `μ_x ± STATE_SIGMAS·σ_x`, so it can never diverge to infinity.

use crate::activation::{fast_tanh_layer, Activation};
use crate::network::{NetError, StepError, INPUT_CLAMP, PARAM_LIMIT, SCALE_LIMIT};
use crate::real::Real;

/// The state is clamped to `μ_x ± STATE_SIGMAS·σ_x`.
pub const STATE_SIGMAS: f64 = 100.0;

/// The shape of a state-space model: `nx` states (the first `n_out` are
/// the outputs), `nu` inputs, hidden layers of `h` and `h2` neurons
/// (`h2 = 0`: one hidden layer), and the hidden layers' activation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct StateSpaceShape {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Neurons of the first hidden layer.
    pub h: usize,
    /// Neurons of the second hidden layer (0: none).
    pub h2: usize,
    /// Outputs: the first `n_out` states.
    pub n_out: usize,
    /// Activation of both hidden layers: [`Activation::Tanh`] or
    /// [`Activation::FastTanh`].
    pub activation: Activation,
}

impl StateSpaceShape {
    /// Number of runtime parameters of a model of this shape (the
    /// [`StateSpace::to_flat`] length: normalisation, scales, weights and
    /// biases).
    pub const fn param_count(&self) -> usize {
        let (nx, nu, h, h2) = (self.nx, self.nu, self.h, self.h2);
        let last = if h2 == 0 { h } else { h2 };
        3 * nx + 2 * nu + h * (nx + nu) + h + h2 * h + h2 + nx * last + nx
    }
}

/// The hidden layers of one step ([`StateSpace::step_hidden`]): each
/// layer's outputs `z` and the activation's derivative `F'` at its
/// pre-activation.
#[derive(Clone, Copy, Debug)]
pub struct Hidden<T, const H: usize, const H2: usize> {
    /// First layer's outputs.
    pub z1: [T; H],
    /// `F'` of the first layer.
    pub d1: [T; H],
    /// Second layer's outputs.
    pub z2: [T; H2],
    /// `F'` of the second layer.
    pub d2: [T; H2],
}

impl<T: Real, const H: usize, const H2: usize> Default for Hidden<T, H, H2> {
    fn default() -> Self {
        let z = T::zero();
        Hidden {
            z1: [z; H],
            d1: [z; H],
            z2: [z; H2],
            d2: [z; H2],
        }
    }
}

/// The fields of a [`StateSpace`], for building one at compile time (a
/// build script turns a model file into a `static` of these, so that the
/// weights stay in flash); see [`StateSpace::from_flat`] for their meaning.
/// Unused entries are ignored.
#[derive(Clone, Copy, Debug)]
#[allow(missing_docs)]
pub struct SsParts<T, const NX: usize, const NU: usize, const H: usize, const H2: usize> {
    pub shape: StateSpaceShape,
    pub dt: T,
    pub x_mean: [T; NX],
    pub x_std: [T; NX],
    /// `1 / x_std`, rounded as the loader rounds it.
    pub x_inv: [T; NX],
    /// The state's bounds `μ_x ∓ STATE_SIGMAS·σ_x`, rounded as the loader
    /// rounds them.
    pub x_lo: [T; NX],
    /// See `x_lo`.
    pub x_hi: [T; NX],
    pub u_mean: [T; NU],
    pub u_std: [T; NU],
    /// `1 / u_std`, rounded as the loader rounds it.
    pub u_inv: [T; NU],
    pub scale: [T; NX],
    /// `Δt·S`, rounded as the loader rounds it (a step's increment is
    /// `(Δt·S)·d`, bit for bit `Δt·S·d` as written left to right).
    pub dt_scale: [T; NX],
    /// `W₁`'s state part by columns: `w1x[i][j]` weighs state `i` into
    /// neuron `j` (column-major, so that a step streams it).
    pub w1x: [[T; H]; NX],
    /// `W₁`'s input part by columns: `w1u[i][j]` weighs input `i` into
    /// neuron `j`.
    pub w1u: [[T; H]; NU],
    pub b1: [T; H],
    /// `W₁₂` by columns: `w12[i][j]` weighs first-layer neuron `i` into
    /// second-layer neuron `j`.
    pub w12: [[T; H2]; H],
    pub b12: [T; H2],
    /// `W₂` by columns: `w2[j][i]` weighs hidden neuron `j` into state `i`.
    pub w2: [[T; NX]; H],
    pub b2: [T; NX],
}

/// A state-space model with capacities `NX` states, `NU` inputs, `H`
/// neurons in the first hidden layer and `H2` in the optional second one
/// (which must also fit in `H`; `H2 = 0`: one layer only).
#[derive(Clone, Debug)]
pub struct StateSpace<T, const NX: usize, const NU: usize, const H: usize, const H2: usize = 0> {
    nx: usize,
    nu: usize,
    h: usize,
    h2: usize,
    n_out: usize,
    act: Activation,
    dt: T,
    x_mean: [T; NX],
    x_std: [T; NX],
    x_inv: [T; NX],
    x_lo: [T; NX],
    x_hi: [T; NX],
    u_mean: [T; NU],
    u_std: [T; NU],
    u_inv: [T; NU],
    scale: [T; NX],
    dt_scale: [T; NX],
    w1x: [[T; H]; NX],
    w1u: [[T; H]; NU],
    b1: [T; H],
    w12: [[T; H2]; H],
    b12: [T; H2],
    w2: [[T; NX]; H],
    b2: [T; NX],
    x: [T; NX],
}

impl<T: Real, const NX: usize, const NU: usize, const H: usize, const H2: usize>
    StateSpace<T, NX, NU, H, H2>
{
    /// Builds a model from its runtime parameters, in this order: `μ_x σ_x`
    /// (nx each), `μ_u σ_u` (nu each), `S` (nx), `W₁` (h rows of nx + nu:
    /// the state part then the input part), `b₁` (h), with a second hidden
    /// layer `W₁₂` (h2 rows of h) and `b₁₂` (h2), then `W₂` (nx rows of h,
    /// or of h2 with a second layer), `b₂` (nx). The state starts at `μ_x`.
    pub fn from_flat(shape: StateSpaceShape, dt: T, p: &[T]) -> Result<Self, NetError> {
        let mut m = Self::placeholder();
        m.assign_from_flat_iter(shape, dt, p.iter().copied(), p.len())?;
        Ok(m)
    }

    /// A valid, trivial model (1 state, 1 input, 1 hidden neuron, zero
    /// weights): the starting value of storage that
    /// [`StateSpace::assign_from_flat_iter`] or
    /// [`crate::load_state_space_into`] fills in place.
    pub fn placeholder() -> Self {
        let z = T::zero();
        StateSpace {
            nx: 1,
            nu: 1,
            h: 1,
            h2: 0,
            n_out: 1,
            act: Activation::Tanh,
            dt: T::one(),
            x_mean: [z; NX],
            x_std: [T::one(); NX],
            x_inv: [T::one(); NX],
            x_lo: [-T::of(STATE_SIGMAS); NX],
            x_hi: [T::of(STATE_SIGMAS); NX],
            u_mean: [z; NU],
            u_std: [T::one(); NU],
            u_inv: [T::one(); NU],
            scale: [z; NX],
            dt_scale: [z; NX],
            w1x: [[z; H]; NX],
            w1u: [[z; H]; NU],
            b1: [z; H],
            w12: [[z; H2]; H],
            b12: [z; H2],
            w2: [[z; NX]; H],
            b2: [z; NX],
            x: [z; NX],
        }
    }

    /// Validates `len` parameters (first pass) and, if they are valid,
    /// overwrites this model with them in place (second pass); on error the
    /// model is unchanged. The state starts at `μ_x`.
    pub fn assign_from_flat_iter<I: Iterator<Item = T> + Clone>(
        &mut self,
        shape: StateSpaceShape,
        dt: T,
        p: I,
        len: usize,
    ) -> Result<(), NetError> {
        Self::check(shape, dt, p.clone(), len)?;
        let StateSpaceShape {
            nx,
            nu,
            h,
            h2,
            n_out,
            activation,
        } = shape;
        let m = self;
        m.nx = nx;
        m.nu = nu;
        m.h = h;
        m.h2 = h2;
        m.n_out = n_out;
        m.act = activation;
        m.dt = dt;
        let mut it = p;
        let mut take = || it.next().unwrap_or_else(T::zero);
        for i in 0..nx {
            m.x_mean[i] = take();
        }
        for i in 0..nx {
            let s = take();
            m.x_std[i] = s;
            m.x_inv[i] = T::one() / s;
        }
        let sig = T::of(STATE_SIGMAS);
        for i in 0..nx {
            m.x_lo[i] = m.x_mean[i] - sig * m.x_std[i];
            m.x_hi[i] = m.x_mean[i] + sig * m.x_std[i];
        }
        for i in 0..nu {
            m.u_mean[i] = take();
        }
        for i in 0..nu {
            let s = take();
            m.u_std[i] = s;
            m.u_inv[i] = T::one() / s;
        }
        for i in 0..nx {
            m.scale[i] = take();
            m.dt_scale[i] = dt * m.scale[i];
        }
        for j in 0..h {
            for i in 0..nx {
                m.w1x[i][j] = take();
            }
            for i in 0..nu {
                m.w1u[i][j] = take();
            }
        }
        for j in 0..h {
            m.b1[j] = take();
        }
        for j in 0..h2 {
            for i in 0..h {
                m.w12[i][j] = take();
            }
        }
        for j in 0..h2 {
            m.b12[j] = take();
        }
        let last = if h2 == 0 { h } else { h2 };
        for i in 0..nx {
            for j in 0..last {
                m.w2[j][i] = take();
            }
        }
        for i in 0..nx {
            m.b2[i] = take();
        }
        let (mean, x) = (m.x_mean, &mut m.x);
        x[..nx].copy_from_slice(&mean[..nx]);
        Ok(())
    }

    /// Checks a shape against the capacities (a `const fn`, so that
    /// [`StateSpace::from_parts`] checks at compile time with the same
    /// code).
    pub const fn check_shape(shape: StateSpaceShape) -> Result<(), NetError> {
        let StateSpaceShape {
            nx,
            nu,
            h,
            h2,
            n_out,
            activation,
        } = shape;
        if !matches!(activation, Activation::Tanh | Activation::FastTanh) {
            return Err(NetError::Activation);
        }
        if nx == 0 || nx > NX {
            return Err(NetError::LayerWidth {
                layer: 0,
                got: nx,
                capacity: NX,
            });
        }
        if nu == 0 || nu > NU {
            return Err(NetError::InputCount {
                got: nu,
                capacity: NU,
            });
        }
        if h == 0 || h > H {
            return Err(NetError::LayerWidth {
                layer: 1,
                got: h,
                capacity: H,
            });
        }
        if h2 > H2 || h2 > H {
            return Err(NetError::LayerWidth {
                layer: 2,
                got: h2,
                capacity: if H2 < H { H2 } else { H },
            });
        }
        if n_out == 0 || n_out > nx {
            return Err(NetError::LayerWidth {
                layer: 3,
                got: n_out,
                capacity: nx,
            });
        }
        Ok(())
    }

    fn check<I: Iterator<Item = T>>(
        shape: StateSpaceShape,
        dt: T,
        p: I,
        len: usize,
    ) -> Result<(), NetError> {
        Self::check_shape(shape)?;
        let StateSpaceShape { nx, nu, .. } = shape;
        let expected = shape.param_count();
        if len != expected {
            return Err(NetError::ParamCount { expected, got: len });
        }
        if !dt.is_finite() || !(dt > T::zero()) {
            return Err(NetError::BadScale { index: usize::MAX });
        }
        let n_norm = 2 * nx + 2 * nu + nx;
        for (i, v) in p.enumerate() {
            if !v.is_finite() {
                return Err(NetError::NonFinite { index: i });
            }
            let limit = if i < n_norm { SCALE_LIMIT } else { PARAM_LIMIT };
            if v.abs().to_f64() > limit {
                return Err(NetError::OutOfRange { index: i });
            }
            let is_std = (nx..2 * nx).contains(&i) || (2 * nx + nu..2 * nx + 2 * nu).contains(&i);
            if is_std && !(v.to_f64() >= 1.0 / SCALE_LIMIT) {
                return Err(NetError::BadScale { index: i });
            }
        }
        Ok(())
    }

    /// The runtime parameters in the [`StateSpace::from_flat`] layout,
    /// one at a time (no buffer: what validating weights in flash needs).
    pub fn flat(&self) -> impl Iterator<Item = T> + Clone + '_ {
        let (nx, nu, h, h2) = (self.nx, self.nu, self.h, self.h2);
        let last = if h2 == 0 { h } else { h2 };
        self.x_mean[..nx]
            .iter()
            .chain(&self.x_std[..nx])
            .chain(&self.u_mean[..nu])
            .chain(&self.u_std[..nu])
            .chain(&self.scale[..nx])
            .copied()
            .chain((0..h).flat_map(move |j| {
                (0..nx)
                    .map(move |i| self.w1x[i][j])
                    .chain((0..nu).map(move |i| self.w1u[i][j]))
            }))
            .chain(self.b1[..h].iter().copied())
            .chain((0..h2).flat_map(move |j| (0..h).map(move |i| self.w12[i][j])))
            .chain(self.b12[..h2].iter().copied())
            .chain((0..nx).flat_map(move |i| (0..last).map(move |j| self.w2[j][i])))
            .chain(self.b2[..nx].iter().copied())
    }

    /// Checks everything [`StateSpace::from_flat`] checks, and that the
    /// stored reciprocal scales are the loader's: for a model built at
    /// compile time with [`StateSpace::from_parts`], before it is used.
    pub fn validate(&self) -> Result<(), NetError> {
        Self::check(self.shape(), self.dt, self.flat(), self.param_count())?;
        let sig = T::of(STATE_SIGMAS);
        for i in 0..self.nx {
            if self.x_inv[i] != T::one() / self.x_std[i]
                || self.x_lo[i] != self.x_mean[i] - sig * self.x_std[i]
                || self.x_hi[i] != self.x_mean[i] + sig * self.x_std[i]
            {
                return Err(NetError::BadScale { index: self.nx + i });
            }
            if self.dt_scale[i] != self.dt * self.scale[i] {
                return Err(NetError::BadScale {
                    index: 2 * self.nx + 2 * self.nu + i,
                });
            }
        }
        for i in 0..self.nu {
            if self.u_inv[i] != T::one() / self.u_std[i] {
                return Err(NetError::BadScale {
                    index: 2 * self.nx + self.nu + i,
                });
            }
        }
        Ok(())
    }

    /// A model from its fields, checking the shape against the capacity
    /// (so that a step cannot index out of bounds); a `const fn`, so that a
    /// build script can put a model into a `static` in flash. The values
    /// are not checked here: call [`StateSpace::validate`] before use. The
    /// state starts at `μ_x`.
    pub const fn from_parts(p: SsParts<T, NX, NU, H, H2>) -> Result<Self, NetError> {
        let sh = p.shape;
        if let Err(e) = Self::check_shape(sh) {
            return Err(e);
        }
        Ok(StateSpace {
            nx: sh.nx,
            nu: sh.nu,
            h: sh.h,
            h2: sh.h2,
            n_out: sh.n_out,
            act: sh.activation,
            dt: p.dt,
            x_mean: p.x_mean,
            x_std: p.x_std,
            x_inv: p.x_inv,
            x_lo: p.x_lo,
            x_hi: p.x_hi,
            u_mean: p.u_mean,
            u_std: p.u_std,
            u_inv: p.u_inv,
            scale: p.scale,
            dt_scale: p.dt_scale,
            w1x: p.w1x,
            w1u: p.w1u,
            b1: p.b1,
            w12: p.w12,
            b12: p.b12,
            w2: p.w2,
            b2: p.b2,
            x: p.x_mean,
        })
    }

    /// The fields (what a build script writes out as a `static`).
    pub fn parts(&self) -> SsParts<T, NX, NU, H, H2> {
        SsParts {
            shape: self.shape(),
            dt: self.dt,
            x_mean: self.x_mean,
            x_std: self.x_std,
            x_inv: self.x_inv,
            x_lo: self.x_lo,
            x_hi: self.x_hi,
            u_mean: self.u_mean,
            u_std: self.u_std,
            u_inv: self.u_inv,
            scale: self.scale,
            dt_scale: self.dt_scale,
            w1x: self.w1x,
            w1u: self.w1u,
            b1: self.b1,
            w12: self.w12,
            b12: self.b12,
            w2: self.w2,
            b2: self.b2,
        }
    }

    /// Writes the runtime parameters in the [`StateSpace::from_flat`] layout;
    /// returns how many, or `None` if `out` is too short.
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

    /// Runtime parameters (the [`StateSpace::to_flat`] length).
    pub fn param_count(&self) -> usize {
        self.shape().param_count()
    }

    /// States, inputs, hidden neurons and outputs.
    pub fn shape(&self) -> StateSpaceShape {
        StateSpaceShape {
            nx: self.nx,
            nu: self.nu,
            h: self.h,
            h2: self.h2,
            n_out: self.n_out,
            activation: self.act,
        }
    }

    /// The state now (physical units).
    pub fn state(&self) -> &[T] {
        &self.x[..self.nx]
    }

    fn clamp_state(&mut self) {
        let mut x = self.x;
        self.clamp(&mut x);
        self.x = x;
    }

    /// Keeps `x` within `μ_x ± STATE_SIGMAS·σ_x`.
    fn clamp(&self, x: &mut [T; NX]) {
        self.clamp_n(x, self.nx);
    }

    #[inline(always)]
    fn clamp_n(&self, x: &mut [T; NX], nx: usize) {
        for i in 0..nx {
            let (lo, hi) = (self.x_lo[i], self.x_hi[i]);
            let v = x[i];
            x[i] = if v > hi {
                hi
            } else if v < lo {
                lo
            } else {
                v
            };
        }
    }

    /// Sample time Δt, s.
    pub fn dt(&self) -> T {
        self.dt
    }

    /// The state clamped as the model keeps its own (for a caller-owned
    /// state, see [`StateSpace::step_state`]); non-finite values become
    /// `μ_x`.
    pub fn sanitise(&self, x: &mut [T; NX]) {
        self.sanitise_n(x, self.nx);
    }

    #[inline(always)]
    fn sanitise_n(&self, x: &mut [T; NX], nx: usize) {
        for i in 0..nx {
            if !x[i].is_finite() {
                x[i] = self.x_mean[i];
            }
        }
        self.clamp_n(x, nx);
    }

    /// Whether the model has these `[nx, nu, h, h2]` (the shape an
    /// exact-shape kernel was compiled for).
    pub fn is_shape(&self, dims: [usize; 4]) -> bool {
        [self.nx, self.nu, self.h, self.h2] == dims
    }

    /// [`StateSpace::step_state`] through a kernel compiled for one shape
    /// (`NXE` states, `NUE` inputs, `HE` and `H2E` hidden neurons), whose
    /// loops the compiler unrolls (what an MCU image built for one model
    /// wants), computing the same bits as [`StateSpace::step_state`]. A
    /// model of another shape is [`StepError::Shape`] (so that an image
    /// with only this kernel links no general one); see
    /// [`StateSpace::is_shape`].
    #[inline]
    pub fn step_state_exact<
        const NXE: usize,
        const NUE: usize,
        const HE: usize,
        const H2E: usize,
    >(
        &self,
        x: &mut [T; NX],
        u: &[T],
        y: &mut [T],
    ) -> Result<(), StepError> {
        // One comparison per dimension (an array comparison compiles to
        // a `memcmp` call).
        let exact = self.nx == NXE
            && self.nu == NUE
            && self.h == HE
            && self.h2 == H2E
            && NXE <= NX
            && NUE <= NU
            && HE <= H
            && H2E <= H2;
        if !exact {
            return Err(StepError::Shape);
        }
        if u.len() != NUE || y.len() != self.n_out {
            return Err(StepError::Shape);
        }
        self.sanitise_n(x, NXE);
        y.copy_from_slice(&x[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        let mut hid = [T::zero(); H];
        self.advance_dims(x, u, &mut hid, None, None, [NXE, NUE, HE, H2E]);
        Ok(())
    }

    /// [`StateSpace::step`] on a state the caller owns (the model's own
    /// state is untouched): one set of weights can propagate several states,
    /// e.g. an open-loop and a DVL-corrected one. `x` is kept bounded like
    /// the model's own state.
    pub fn step_state(&self, x: &mut [T; NX], u: &[T], y: &mut [T]) -> Result<(), StepError> {
        let mut hid = [T::zero(); H];
        if u.len() != self.nu || y.len() != self.n_out {
            return Err(StepError::Shape);
        }
        self.sanitise(x);
        y.copy_from_slice(&x[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        self.advance(x, u, &mut hid, None, None);
        Ok(())
    }

    /// Starts the model from a measured state (e.g. a DVL fix). A
    /// non-finite value is rejected and the state is left unchanged.
    ///
    /// ```
    /// let bytes = include_bytes!("../tests/fixtures/v1_state_space.rvnt");
    /// let mut m: dynnet::McuStateSpace<f32> = dynnet::load_state_space(bytes).unwrap().model;
    /// let nx = m.shape().nx;
    /// let mut x0 = [0.0f32; 9];
    /// x0[0] = 0.5; // surging at 0.5 m/s
    /// m.set_state(&x0[..nx]).unwrap();
    /// assert_eq!(m.state()[0], 0.5);
    /// x0[1] = f32::NAN;
    /// assert!(m.set_state(&x0[..nx]).is_err());
    /// assert_eq!(m.state()[0], 0.5, "unchanged");
    /// ```
    pub fn set_state(&mut self, x0: &[T]) -> Result<(), StepError> {
        if x0.len() != self.nx {
            return Err(StepError::Shape);
        }
        if x0.iter().any(|v| !v.is_finite()) {
            return Err(StepError::NonFiniteInput);
        }
        self.x[..self.nx].copy_from_slice(x0);
        self.clamp_state();
        Ok(())
    }

    /// Overwrites states `start..start + v.len()` (e.g. the rates and
    /// attitude from the AHRS), keeping the others. A non-finite value or a
    /// range past the states is rejected and the state left unchanged.
    pub fn set_states(&mut self, start: usize, v: &[T]) -> Result<(), StepError> {
        if start.checked_add(v.len()).is_none_or(|end| end > self.nx) {
            return Err(StepError::Shape);
        }
        if v.iter().any(|x| !x.is_finite()) {
            return Err(StepError::NonFiniteInput);
        }
        self.x[start..start + v.len()].copy_from_slice(v);
        self.clamp_state();
        Ok(())
    }

    /// Overwrites the first `v.len()` states (the velocities), keeping the
    /// rest (e.g. roll and pitch): how an estimator corrects at a fix.
    pub fn set_velocities(&mut self, v: &[T]) -> Result<(), StepError> {
        self.set_states(0, v)
    }

    /// One step: writes `y = x(k)[..n_out]`, then advances to `x(k+1)` with
    /// the input `u(k)`. A non-finite input is rejected (state unchanged,
    /// `y` still the current output).
    ///
    /// ```
    /// let bytes = include_bytes!("../tests/fixtures/v1_state_space.rvnt");
    /// let mut m: dynnet::McuStateSpace<f32> = dynnet::load_state_space(bytes).unwrap().model;
    /// let nx = m.shape().nx;
    /// m.set_state(&[0.0; 9][..nx]).unwrap();
    /// let mut y = [0.0f32; 6];
    /// for _ in 0..100 {
    ///     m.step(&[460.0, 0.0, 0.0], &mut y).unwrap(); // full surge thrust, 10 s
    /// }
    /// assert!(y[0] > 0.5, "the vehicle is moving forward: u = {}", y[0]);
    /// assert!(m.step(&[f32::INFINITY, 0.0, 0.0], &mut y).is_err());
    /// ```
    pub fn step(&mut self, u: &[T], y: &mut [T]) -> Result<(), StepError> {
        let mut hid = [T::zero(); H];
        self.step_with(u, y, &mut hid, None, None)
    }

    /// [`StateSpace::step`] that also reports the hidden layers (their
    /// outputs and the activation's derivative, which the trainer's
    /// back-propagation needs; the second layer's are untouched with one
    /// layer).
    pub fn step_hidden(
        &mut self,
        u: &[T],
        y: &mut [T],
        hidden: &mut Hidden<T, H, H2>,
    ) -> Result<(), StepError> {
        let Hidden { z1, d1, z2, d2 } = hidden;
        self.step_with(u, y, z1, Some(z2), Some((d1, d2)))
    }

    #[inline(always)]
    fn step_with(
        &mut self,
        u: &[T],
        y: &mut [T],
        hid: &mut [T; H],
        hid2: Option<&mut [T; H2]>,
        deriv: Option<(&mut [T; H], &mut [T; H2])>,
    ) -> Result<(), StepError> {
        if u.len() != self.nu || y.len() != self.n_out {
            return Err(StepError::Shape);
        }
        y.copy_from_slice(&self.x[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        let mut x = self.x;
        self.advance(&mut x, u, hid, hid2, deriv);
        self.x = x;
        Ok(())
    }

    /// `F` over a layer of pre-activations (the match outside the loop),
    /// and `F'` into `d` if given.
    #[inline(always)]
    fn activate(&self, z: &mut [T], d: Option<&mut [T]>) {
        if let Some(d) = d {
            for (v, dv) in z.iter_mut().zip(d.iter_mut()) {
                let a = *v;
                *v = self.act.apply(a);
                *dv = self.act.derivative(a, *v);
            }
            return;
        }
        // Pre-activations are finite (bounded state, clamped inputs,
        // bounded weights): the NaN test of `fast_tanh` is moot.
        match self.act {
            Activation::FastTanh => fast_tanh_layer(z),
            _ => z.iter_mut().for_each(|v| *v = v.tanh_libm()),
        }
    }

    /// `x ← clamp(x + Δt·S⊙(W₂·F(W₁·[x̂; û] + b₁) + b₂))` for a finite
    /// input `u` of the right length.
    #[inline(always)]
    fn advance(
        &self,
        x: &mut [T; NX],
        u: &[T],
        hid: &mut [T; H],
        hid2: Option<&mut [T; H2]>,
        deriv: Option<(&mut [T; H], &mut [T; H2])>,
    ) {
        self.advance_dims(x, u, hid, hid2, deriv, [self.nx, self.nu, self.h, self.h2]);
    }

    /// [`StateSpace::advance`] with the dimensions `[nx, nu, h, h2]` given
    /// (the model's own, or the same as constants for an exact-shape
    /// kernel, whose loops the compiler then unrolls): one code for both.
    #[inline(always)]
    fn advance_dims(
        &self,
        x: &mut [T; NX],
        u: &[T],
        hid: &mut [T; H],
        hid2: Option<&mut [T; H2]>,
        deriv: Option<(&mut [T; H], &mut [T; H2])>,
        [nx, nu, h, h2]: [usize; 4],
    ) {
        let (d1, d2) = match deriv {
            Some((a, b)) => (Some(&mut a[..h]), Some(&mut b[..h2])),
            None => (None, None),
        };
        let c = T::of(INPUT_CLAMP);
        let mut xn = [T::zero(); NX];
        let mut un = [T::zero(); NU];
        for i in 0..nx {
            xn[i] = (x[i] - self.x_mean[i]) * self.x_inv[i];
        }
        for i in 0..nu {
            let v = (u[i] - self.u_mean[i]) * self.u_inv[i];
            un[i] = if v > c {
                c
            } else if v < -c {
                -c
            } else {
                v
            };
        }
        // Column by column, in blocks of neurons whose sums stay in
        // registers; each neuron still adds its terms in row order
        // (states, then inputs), so the bits are those of a row-by-row
        // product.
        dense(
            hid,
            &self.b1,
            h,
            &[(&self.w1x[..], &xn[..nx]), (&self.w1u[..], &un[..nu])],
        );
        self.activate(&mut hid[..h], d1);
        let mut d = [T::zero(); NX];
        if h2 > 0 {
            // The second layer's buffer: the caller's (to report it) or
            // one here (zeroed only when there is a second layer).
            let mut own = [T::zero(); H2];
            let hid2 = hid2.unwrap_or(&mut own);
            dense(hid2, &self.b12, h2, &[(&self.w12[..], &hid[..h])]);
            self.activate(&mut hid2[..h2], d2);
            dense(&mut d, &self.b2, nx, &[(&self.w2[..], &hid2[..h2])]);
        } else {
            dense(&mut d, &self.b2, nx, &[(&self.w2[..], &hid[..h])]);
        }
        for i in 0..nx {
            x[i] = x[i] + self.dt_scale[i] * d[i];
        }
        self.clamp_n(x, nx);
    }
}

/// Neurons per block of [`dense`]: their sums stay in registers.
const BLOCK: usize = 16;

/// `out[j] = bias[j] + Σ over the parts, over i, cols[i][j]·v[i]` for
/// `j < n`, the terms added in the order of the parts and of `i` (so the
/// result is bit for bit a row-by-row product), computed column by column
/// in blocks of [`BLOCK`] neurons: each weight is loaded once, the inputs
/// once per block. With constant `n` and input lengths (an exact-shape
/// kernel) the compiler unrolls it all.
#[inline(always)]
fn dense<T: Real, const M: usize>(
    out: &mut [T; M],
    bias: &[T; M],
    n: usize,
    parts: &[(&[[T; M]], &[T])],
) {
    let mut j0 = 0;
    while j0 < n {
        let w = if n - j0 < BLOCK { n - j0 } else { BLOCK };
        let mut acc = [T::zero(); BLOCK];
        acc[..w].copy_from_slice(&bias[j0..j0 + w]);
        for (cols, v) in parts {
            for (col, &x) in cols.iter().zip(v.iter()) {
                let c = &col[j0..j0 + w];
                for k in 0..w {
                    acc[k] = acc[k] + c[k] * x;
                }
            }
        }
        out[j0..j0 + w].copy_from_slice(&acc[..w]);
        j0 += w;
    }
}
