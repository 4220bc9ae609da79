//! Building, checking and reading a state-space model: from flat
//! parameters (checked, in place), from compile-time parts, validated; its
//! shape, state and bounds.

use super::*;

impl<T: Real, const NX: usize, const NU: usize, const H: usize, const H2: usize>
    StateSpace<T, NX, NU, H, H2>
{
    /// Builds a model from its runtime parameters, in this order: `μ_x σ_x`
    /// (nx each), `μ_u σ_u` (nu each), `S` (nx), `W₁` (h rows of nx + nu:
    /// the state part then the input part), `b₁` (h), with a second hidden
    /// layer `W₁₂` (h2 rows of h) and `b₁₂` (h2), then `W₂` (nx rows of h,
    /// or of h2 with a second layer), `b₂` (nx), and with the linear part
    /// ([`StateSpaceShape::linear`]) `L` (nx rows of nx + nu: the state
    /// part then the input part). The state starts at `μ_x`.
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
            linear: false,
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
            lx: [[z; NX]; NX],
            lu: [[z; NX]; NU],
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
            linear,
        } = shape;
        let m = self;
        m.nx = nx;
        m.nu = nu;
        m.h = h;
        m.h2 = h2;
        m.n_out = n_out;
        m.act = activation;
        m.linear = linear;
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
        // Without a linear part, `L` is zero (what older files mean).
        for i in 0..nx {
            for j in 0..nx {
                m.lx[j][i] = if linear { take() } else { T::zero() };
            }
            for j in 0..nu {
                m.lu[j][i] = if linear { take() } else { T::zero() };
            }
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
            linear: _,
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
            .chain((0..if self.linear { nx } else { 0 }).flat_map(move |i| {
                (0..nx)
                    .map(move |j| self.lx[j][i])
                    .chain((0..nu).map(move |j| self.lu[j][i]))
            }))
    }

    /// Checks everything [`StateSpace::from_flat`] checks, and that the
    /// stored reciprocal scales are the loader's: for a model built at
    /// compile time with [`StateSpace::from_parts`], before it is used.
    pub fn validate(&self) -> Result<(), NetError> {
        Self::check(self.shape(), self.dt, self.flat(), self.param_count())?;
        // Without a linear part the step still adds `L_x·x̂` in no term:
        // `L` must be the zeros that mean so.
        let stray = |c: &[T; NX]| c.iter().any(|v| *v != T::zero());
        if !self.linear && (self.lx.iter().any(stray) || self.lu.iter().any(stray)) {
            return Err(NetError::ParamCount {
                expected: self.param_count(),
                got: self.param_count() + self.nx * (self.nx + self.nu),
            });
        }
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
            linear: sh.linear,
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
            lx: p.lx,
            lu: p.lu,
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
            lx: self.lx,
            lu: self.lu,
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
            linear: self.linear,
        }
    }

    /// The state now (physical units).
    pub fn state(&self) -> &[T] {
        &self.x[..self.nx]
    }

    pub(super) fn clamp_state(&mut self) {
        let mut x = self.x;
        self.clamp(&mut x);
        self.x = x;
    }

    /// Keeps `x` within `μ_x ± STATE_SIGMAS·σ_x`.
    pub(super) fn clamp(&self, x: &mut [T; NX]) {
        self.clamp_n(x, self.nx);
    }

    #[inline(always)]
    pub(super) fn clamp_n(&self, x: &mut [T; NX], nx: usize) {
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
    /// `μ_x`. The sanitising every caller-state step does first.
    pub fn sanitise(&self, x: &mut [T; NX]) {
        self.sanitised_norm(x, self.nx);
    }
}
