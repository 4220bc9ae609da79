//! Stepping a state-space model: its own state or a caller's, through
//! the general or an exact-shape kernel, and the one forward pass they
//! share (its dense layers are [`super::kernel`]'s; two states at once are
//! [`super::pair`]'s).

use super::kernel::{dense, dense_tanh};
use super::*;

impl<T: Real, const NX: usize, const NU: usize, const H: usize, const H2: usize>
    StateSpace<T, NX, NU, H, H2>
{
    /// Whether the model has these `[nx, nu, h, h2]` (the shape an
    /// exact-shape kernel was compiled for).
    pub fn is_shape(&self, dims: [usize; 4]) -> bool {
        [self.nx, self.nu, self.h, self.h2] == dims
    }

    /// Whether the model has the shape `[NXE, NUE, HE, H2E]` an
    /// exact-shape kernel was compiled for, within the capacities (one
    /// comparison per dimension: an array comparison compiles to a
    /// `memcmp` call).
    #[inline(always)]
    pub(super) fn is_exact<
        const NXE: usize,
        const NUE: usize,
        const HE: usize,
        const H2E: usize,
    >(
        &self,
    ) -> bool {
        self.nx == NXE
            && self.nu == NUE
            && self.h == HE
            && self.h2 == H2E
            && NXE <= NX
            && NUE <= NU
            && HE <= H
            && H2E <= H2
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
        if !self.is_exact::<NXE, NUE, HE, H2E>() || u.len() != NUE || y.len() != self.n_out {
            return Err(StepError::Shape);
        }
        let xn = self.sanitised_norm(x, NXE);
        y.copy_from_slice(&x[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        let mut hid = [T::zero(); H];
        self.advance_dims(x, &xn, u, &mut hid, None, None, [NXE, NUE, HE, H2E], false);
        Ok(())
    }

    /// [`StateSpace::step`] on a state the caller owns (the model's own
    /// state is untouched): one set of weights can propagate several states,
    /// e.g. an open-loop and a DVL-corrected one. `x` is sanitised before
    /// it is used (a non-finite value becomes `μ_x`, the rest is clamped to
    /// the model's bounds), so whatever the caller wrote into it, the step
    /// sees and outputs a bounded state; after the step it is within one
    /// increment of the bounds, and the next step clamps it again.
    pub fn step_state(&self, x: &mut [T; NX], u: &[T], y: &mut [T]) -> Result<(), StepError> {
        let mut hid = [T::zero(); H];
        if u.len() != self.nu || y.len() != self.n_out {
            return Err(StepError::Shape);
        }
        let xn = self.sanitised_norm(x, self.nx);
        y.copy_from_slice(&x[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        self.advance(x, &xn, u, &mut hid, None, None, false);
        Ok(())
    }

    /// Starts the model from a measured state (e.g. a DVL fix). A
    /// non-finite value is rejected and the state is left unchanged.
    ///
    /// ```
    /// let bytes = include_bytes!("../../tests/fixtures/v1_state_space.rvnt");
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
    /// let bytes = include_bytes!("../../tests/fixtures/v1_state_space.rvnt");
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
        let xn = self.norm_state(&x, self.nx);
        self.advance(&mut x, &xn, u, hid, hid2, deriv, true);
        self.x = x;
        Ok(())
    }

    /// `F` over a layer of pre-activations (the match outside the loop),
    /// and `F'` into `d` if given.
    #[inline(always)]
    pub(super) fn activate(&self, z: &mut [T], d: Option<&mut [T]>) {
        if let Some(d) = d {
            if self.act == Activation::FastTanh {
                crate::activation::fast_tanh_layer_deriv(z, d);
                return;
            }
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
            _ => tanh_layer_libm(z),
        }
    }

    /// `x ← x + Δt·S⊙(b₂ + L_u·û + W₂·F(W₁·[x̂; û] + b₁) + L_x·x̂)` for a finite input
    /// `u` of the right length, clamped into the bounds if `clamp` (the
    /// model's own state; a caller's is sanitised on entry to the next
    /// step instead, which gives the next step the same values).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn advance(
        &self,
        x: &mut [T; NX],
        xn: &[T; NX],
        u: &[T],
        hid: &mut [T; H],
        hid2: Option<&mut [T; H2]>,
        deriv: Option<(&mut [T; H], &mut [T; H2])>,
        clamp: bool,
    ) {
        let dims = [self.nx, self.nu, self.h, self.h2];
        self.advance_dims(x, xn, u, hid, hid2, deriv, dims, clamp);
    }

    /// [`StateSpace::advance`] with the dimensions `[nx, nu, h, h2]` given
    /// (the model's own, or the same as constants for an exact-shape
    /// kernel, whose loops the compiler then unrolls): one code for both.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    fn advance_dims(
        &self,
        x: &mut [T; NX],
        xn: &[T; NX],
        u: &[T],
        hid: &mut [T; H],
        hid2: Option<&mut [T; H2]>,
        deriv: Option<(&mut [T; H], &mut [T; H2])>,
        [nx, nu, h, h2]: [usize; 4],
        clamp: bool,
    ) {
        let (d1, d2) = match deriv {
            Some((a, b)) => (Some(&mut a[..h]), Some(&mut b[..h2])),
            None => (None, None),
        };
        let un = self.norm_input(u, nu);
        // Column by column, in blocks of neurons whose sums stay in
        // registers; each neuron still adds its terms in row order
        // (inputs, then states: the inputs' part can be shared by two
        // states, [`StateSpace::step_pair`]), so the bits are those of a
        // row-by-row product.
        let parts = [(&self.w1u[..], &un[..nu]), (&self.w1x[..], &xn[..nx])];
        dense(hid, &self.b1, h, &parts);
        let lin = self.lin_input(&un, nx, nu);
        let mut d = [T::zero(); NX];
        if h2 == 0 && d1.is_none() && self.act == Activation::FastTanh {
            // One layer of fast tanh, nothing to report: each neuron is
            // activated as the output layer takes it, in a register
            // (no store and reload of the layer), the sums in the same
            // order as `dense`, so the same bits.
            dense_tanh(&mut d, &lin, nx, &self.w2[..h], &hid[..h]);
        } else if h2 > 0 {
            self.activate(&mut hid[..h], d1);
            // The second layer's buffer: the caller's (to report it) or
            // one here (zeroed only when there is a second layer).
            let mut own = [T::zero(); H2];
            let hid2 = hid2.unwrap_or(&mut own);
            dense(hid2, &self.b12, h2, &[(&self.w12[..], &hid[..h])]);
            self.activate(&mut hid2[..h2], d2);
            dense(&mut d, &lin, nx, &[(&self.w2[..], &hid2[..h2])]);
        } else {
            self.activate(&mut hid[..h], d1);
            dense(&mut d, &lin, nx, &[(&self.w2[..], &hid[..h])]);
        }
        if self.linear {
            let part = d;
            dense(&mut d, &part, nx, &[(&self.lx[..], &xn[..nx])]);
        }
        for i in 0..nx {
            x[i] = x[i] + self.dt_scale[i] * d[i];
        }
        if clamp {
            self.clamp_n(x, nx);
        }
    }

    /// `b₂ + L_u·û`, the increment's start (`b₂` without a linear part).
    #[inline(always)]
    pub(super) fn lin_input(&self, un: &[T; NU], nx: usize, nu: usize) -> [T; NX] {
        if !self.linear {
            return self.b2;
        }
        let mut lin = [T::zero(); NX];
        dense(&mut lin, &self.b2, nx, &[(&self.lu[..], &un[..nu])]);
        lin
    }

    /// The normalised, clamped input `û` (its first `nu` entries).
    #[inline(always)]
    pub(super) fn norm_input(&self, u: &[T], nu: usize) -> [T; NU] {
        let c = T::of(INPUT_CLAMP);
        let mut un = [T::zero(); NU];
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
        un
    }

    /// Sanitises a caller's state (a non-finite value becomes `μ_x`, one
    /// outside the bounds the bound) and returns it normalised: the bounds are tested on `x̂` against
    /// `±STATE_SIGMAS` (constants, not two loads per state), `x` and `x̂`
    /// fixed only where that fails.
    #[inline(always)]
    pub(super) fn sanitised_norm(&self, x: &mut [T; NX], nx: usize) -> [T; NX] {
        let s = T::of(STATE_SIGMAS);
        let mut xn = [T::zero(); NX];
        for i in 0..nx {
            let mut n = (x[i] - self.x_mean[i]) * self.x_inv[i];
            // One comparison: |x̂| ≤ STATE_SIGMAS fails for a NaN too.
            if !(n.abs() <= s) {
                let v = x[i];
                x[i] = if !v.is_finite() {
                    self.x_mean[i]
                } else if v > self.x_hi[i] {
                    self.x_hi[i]
                } else if v < self.x_lo[i] {
                    self.x_lo[i]
                } else {
                    v
                };
                n = (x[i] - self.x_mean[i]) * self.x_inv[i];
            }
            xn[i] = n;
        }
        xn
    }

    /// The normalised state `x̂` (its first `nx` entries).
    #[inline(always)]
    fn norm_state(&self, x: &[T; NX], nx: usize) -> [T; NX] {
        let mut xn = [T::zero(); NX];
        for i in 0..nx {
            xn[i] = (x[i] - self.x_mean[i]) * self.x_inv[i];
        }
        xn
    }
}

/// libm's `tanh` over a layer, out of line: a kernel whose model flies
/// the fast tanh still compiles this path, and inlined and unrolled it
/// would be a call site per neuron.
#[inline(never)]
fn tanh_layer_libm<T: Real>(z: &mut [T]) {
    z.iter_mut().for_each(|v| *v = v.tanh_libm());
}
