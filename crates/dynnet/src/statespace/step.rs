//! Stepping a state-space model: its own state or a caller's, through
//! the general or an exact-shape kernel, and the one forward pass they
//! share (blocks of neurons summed column by column).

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
    fn is_exact<const NXE: usize, const NUE: usize, const HE: usize, const H2E: usize>(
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
    fn activate(&self, z: &mut [T], d: Option<&mut [T]>) {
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
    fn lin_input(&self, un: &[T; NU], nx: usize, nu: usize) -> [T; NX] {
        if !self.linear {
            return self.b2;
        }
        let mut lin = [T::zero(); NX];
        dense(&mut lin, &self.b2, nx, &[(&self.lu[..], &un[..nu])]);
        lin
    }

    /// The normalised, clamped input `û` (its first `nu` entries).
    #[inline(always)]
    fn norm_input(&self, u: &[T], nu: usize) -> [T; NU] {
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

    /// [`StateSpace::step_state`] on two states `xa` and `xb` with the
    /// same input `u` (e.g. an estimator's corrected and open-loop
    /// states): each weight is loaded once for both, and the inputs' part
    /// of the first layer is summed once. Each state gets the same bits
    /// as from [`StateSpace::step_state`]; an error is both states'.
    pub fn step_pair(
        &self,
        xa: &mut [T; NX],
        xb: &mut [T; NX],
        u: &[T],
        ya: &mut [T],
        yb: &mut [T],
    ) -> Result<(), StepError> {
        if u.len() != self.nu || ya.len() != self.n_out || yb.len() != self.n_out {
            return Err(StepError::Shape);
        }
        let xna = self.sanitised_norm(xa, self.nx);
        let xnb = self.sanitised_norm(xb, self.nx);
        ya.copy_from_slice(&xa[..self.n_out]);
        yb.copy_from_slice(&xb[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        let dims = [self.nx, self.nu, self.h, self.h2];
        self.advance_pair_dims((xa, xb), (&xna, &xnb), u, dims);
        Ok(())
    }

    /// [`StateSpace::step_pair`] through a kernel compiled for one shape,
    /// as [`StateSpace::step_state_exact`] is for one state (kept out of
    /// line: inlined into a caller as large as a controller's tick, its
    /// loops are no longer unrolled).
    #[inline(never)]
    pub fn step_pair_exact<
        const NXE: usize,
        const NUE: usize,
        const HE: usize,
        const H2E: usize,
    >(
        &self,
        xa: &mut [T; NX],
        xb: &mut [T; NX],
        u: &[T],
        ya: &mut [T],
        yb: &mut [T],
    ) -> Result<(), StepError> {
        if !self.is_exact::<NXE, NUE, HE, H2E>()
            || u.len() != NUE
            || ya.len() != self.n_out
            || yb.len() != self.n_out
        {
            return Err(StepError::Shape);
        }
        let xna = self.sanitised_norm(xa, NXE);
        let xnb = self.sanitised_norm(xb, NXE);
        ya.copy_from_slice(&xa[..self.n_out]);
        yb.copy_from_slice(&xb[..self.n_out]);
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        self.advance_pair_dims((xa, xb), (&xna, &xnb), u, [NXE, NUE, HE, H2E]);
        Ok(())
    }

    /// [`StateSpace::advance_dims`] for two states with one input: the
    /// same operations on each neuron in the same order, so the same bits.
    #[inline(always)]
    fn advance_pair_dims(
        &self,
        (xa, xb): (&mut [T; NX], &mut [T; NX]),
        (xna, xnb): (&[T; NX], &[T; NX]),
        u: &[T],
        [nx, nu, h, h2]: [usize; 4],
    ) {
        let un = self.norm_input(u, nu);
        // First layer, in blocks of neurons: `b₁ + W₁ᵤ·û` once for both
        // states, then each state's part. (Activating in the block, while
        // the sums are in registers, measured slower on a Cortex-M4F: the
        // tanh's constants and temporaries push the sums out of them.)
        // Both states' hidden layers in one array (one clearing, and one
        // activation loop over both when the layer fills it).
        let mut hab = [[T::zero(); H]; 2];
        let [ha, hb] = &mut hab;
        let l1 = Layer1 {
            b1: &self.b1,
            w1u: &self.w1u[..],
            w1x: &self.w1x[..],
            un: &un[..nu],
            xa: &xna[..nx],
            xb: &xnb[..nx],
        };
        let mut j0 = 0;
        while h - j0 >= PAIR_BLOCK {
            l1.block::<PAIR_BLOCK>(ha, hb, j0);
            j0 += PAIR_BLOCK;
        }
        if h - j0 >= 4 {
            l1.block::<4>(ha, hb, j0);
            j0 += 4;
        }
        if h - j0 >= 2 {
            l1.block::<2>(ha, hb, j0);
            j0 += 2;
        }
        if h - j0 >= 1 {
            l1.block::<1>(ha, hb, j0);
        }
        if h == H {
            self.activate(hab.as_flattened_mut(), None);
        } else {
            self.activate(&mut hab[0][..h], None);
            self.activate(&mut hab[1][..h], None);
        }
        let [ha, hb] = &hab;
        let lin = self.lin_input(&un, nx, nu);
        let (mut da, mut db) = ([T::zero(); NX], [T::zero(); NX]);
        if h2 > 0 {
            let (mut ga, mut gb) = ([T::zero(); H2], [T::zero(); H2]);
            dense_pair(
                (&mut ga, &mut gb),
                (&self.b12, &self.b12),
                h2,
                &self.w12[..],
                (&ha[..h], &hb[..h]),
            );
            self.activate(&mut ga[..h2], None);
            self.activate(&mut gb[..h2], None);
            dense_pair(
                (&mut da, &mut db),
                (&lin, &lin),
                nx,
                &self.w2[..],
                (&ga[..h2], &gb[..h2]),
            );
        } else {
            dense_pair(
                (&mut da, &mut db),
                (&lin, &lin),
                nx,
                &self.w2[..],
                (&ha[..h], &hb[..h]),
            );
        }
        if self.linear {
            let (pa, pb) = (da, db);
            dense_pair(
                (&mut da, &mut db),
                (&pa, &pb),
                nx,
                &self.lx[..],
                (&xna[..nx], &xnb[..nx]),
            );
        }
        for i in 0..nx {
            xa[i] = xa[i] + self.dt_scale[i] * da[i];
            xb[i] = xb[i] + self.dt_scale[i] * db[i];
        }
    }
}

/// Neurons per block of [`dense_pair`] (two states' sums in registers).
const PAIR_BLOCK: usize = 8;

/// The first layer of [`StateSpace::step_pair`] for two normalised
/// states `xa`, `xb` and one input `un`.
struct Layer1<'a, T, const H: usize> {
    b1: &'a [T; H],
    w1u: &'a [[T; H]],
    w1x: &'a [[T; H]],
    un: &'a [T],
    xa: &'a [T],
    xb: &'a [T],
}

impl<T: Real, const H: usize> Layer1<'_, T, H> {
    /// Neurons `j0..j0 + W`: each neuron's terms in the order bias,
    /// inputs, states (as [`dense`] adds them), so the bits of a single
    /// step.
    #[inline(always)]
    fn block<const W: usize>(&self, ha: &mut [T; H], hb: &mut [T; H], j0: usize) {
        let mut a = [T::zero(); W];
        a.copy_from_slice(&self.b1[j0..j0 + W]);
        for (col, &u) in self.w1u.iter().zip(self.un.iter()) {
            let c = &col[j0..j0 + W];
            for k in 0..W {
                a[k] = a[k] + c[k] * u;
            }
        }
        let mut b = a;
        let done = match (
            <&mut [T; 8]>::try_from(&mut a[..]),
            <&mut [T; 8]>::try_from(&mut b[..]),
        ) {
            (Ok(a8), Ok(b8)) => T::mac8x2(a8, b8, self.w1x, j0, self.xa, self.xb),
            _ => false,
        };
        if !done {
            pair_sums(&mut a, &mut b, j0, self.w1x, (self.xa, self.xb));
        }
        ha[j0..j0 + W].copy_from_slice(&a);
        hb[j0..j0 + W].copy_from_slice(&b);
    }
}

/// `a[k] += Σᵢ cols[i][j0 + k]·v.0[i]` and `b` likewise with `v.1`, the
/// terms in the order of `i`: the two sums of a [`pair_block`].
#[inline(always)]
fn pair_sums<T: Real, const M: usize, const W: usize>(
    a: &mut [T; W],
    b: &mut [T; W],
    j0: usize,
    cols: &[[T; M]],
    v: (&[T], &[T]),
) {
    for ((col, &xa), &xb) in cols.iter().zip(v.0.iter()).zip(v.1.iter()) {
        let c = &col[j0..j0 + W];
        for k in 0..W {
            a[k] = a[k] + c[k] * xa;
            b[k] = b[k] + c[k] * xb;
        }
    }
}

/// [`dense`] of one part for two vectors `v.0`, `v.1` at once (each with
/// its bias): each weight loaded once for both, each sum's terms in the
/// order of `i`. Blocks of constant
/// width (8, then 4, 2, 1 for what is left), so that no block copies
/// through a `memcpy` call.
#[inline(always)]
fn dense_pair<T: Real, const M: usize>(
    out: (&mut [T; M], &mut [T; M]),
    bias: (&[T; M], &[T; M]),
    n: usize,
    cols: &[[T; M]],
    v: (&[T], &[T]),
) {
    if T::out10x2(out.0, out.1, bias, cols, v.0, v.1) {
        return;
    }
    let mut j0 = 0;
    while n - j0 >= PAIR_BLOCK {
        pair_block::<T, M, PAIR_BLOCK>(out.0, out.1, bias, j0, cols, v);
        j0 += PAIR_BLOCK;
    }
    if n - j0 >= 4 {
        pair_block::<T, M, 4>(out.0, out.1, bias, j0, cols, v);
        j0 += 4;
    }
    if n - j0 >= 2 {
        pair_block::<T, M, 2>(out.0, out.1, bias, j0, cols, v);
        j0 += 2;
    }
    if n - j0 >= 1 {
        pair_block::<T, M, 1>(out.0, out.1, bias, j0, cols, v);
    }
}

/// Outputs `j0..j0 + W` of [`dense_pair`].
#[inline(always)]
fn pair_block<T: Real, const M: usize, const W: usize>(
    oa: &mut [T; M],
    ob: &mut [T; M],
    bias: (&[T; M], &[T; M]),
    j0: usize,
    cols: &[[T; M]],
    v: (&[T], &[T]),
) {
    let mut a = [T::zero(); W];
    a.copy_from_slice(&bias.0[j0..j0 + W]);
    let mut b = [T::zero(); W];
    b.copy_from_slice(&bias.1[j0..j0 + W]);
    pair_sums(&mut a, &mut b, j0, cols, v);
    oa[j0..j0 + W].copy_from_slice(&a);
    ob[j0..j0 + W].copy_from_slice(&b);
}
/// libm's `tanh` over a layer, out of line: a kernel whose model flies
/// the fast tanh still compiles this path, and inlined and unrolled it
/// would be a call site per neuron.
#[inline(never)]
fn tanh_layer_libm<T: Real>(z: &mut [T]) {
    z.iter_mut().for_each(|v| *v = v.tanh_libm());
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
    // Blocks of 16 neurons, then what is left. With `std` (the host,
    // whose trainer runs shapes known only at run time) what is left goes
    // in blocks of 8 and 4 first, each of constant width (its loop
    // unrolled, the sums in registers); the MCU's exact-shape kernels
    // know every width at compile time and keep the smaller code. The
    // same bits either way: each neuron adds its terms in the same order
    // whatever the blocking.
    let mut j0 = 0;
    while j0 < n {
        let left = n - j0;
        #[cfg(feature = "std")]
        let w = if left >= BLOCK {
            dense_block(out, bias, j0, BLOCK, parts);
            BLOCK
        } else if left >= BLOCK / 2 {
            dense_block(out, bias, j0, BLOCK / 2, parts);
            BLOCK / 2
        } else if left >= BLOCK / 4 {
            dense_block(out, bias, j0, BLOCK / 4, parts);
            BLOCK / 4
        } else {
            dense_block(out, bias, j0, left, parts);
            left
        };
        #[cfg(not(feature = "std"))]
        let w = {
            let w = if left < BLOCK { left } else { BLOCK };
            dense_block(out, bias, j0, w, parts);
            w
        };
        j0 += w;
    }
}

/// `out[i] = bias[i] + Σⱼ cols[j][i]·tanh(z[j])` for `i < n` (the fast
/// tanh of a finite `z`): [`dense`] of the activated layer, each neuron
/// activated as its column is taken (in a register, neither stored nor
/// reloaded), its terms added in the order of `j` as [`dense`] adds
/// them, so the same bits.
#[inline(always)]
fn dense_tanh<T: Real, const M: usize>(
    out: &mut [T; M],
    bias: &[T; M],
    n: usize,
    cols: &[[T; M]],
    z: &[T],
) {
    use crate::activation::fast_tanh_finite;
    let mut acc = *bias;
    let m = cols.len().min(z.len());
    let (cols, z) = (&cols[..m], &z[..m]);
    // Four neurons per loop trip (a quarter of the loop's overhead).
    let mut cp = cols.chunks_exact(4);
    let mut zp = z.chunks_exact(4);
    for (c, zz) in (&mut cp).zip(&mut zp) {
        let (t0, t1) = (fast_tanh_finite(zz[0]), fast_tanh_finite(zz[1]));
        let (t2, t3) = (fast_tanh_finite(zz[2]), fast_tanh_finite(zz[3]));
        for i in 0..n {
            acc[i] = acc[i] + c[0][i] * t0;
            acc[i] = acc[i] + c[1][i] * t1;
            acc[i] = acc[i] + c[2][i] * t2;
            acc[i] = acc[i] + c[3][i] * t3;
        }
    }
    for (col, &zj) in cp.remainder().iter().zip(zp.remainder().iter()) {
        let t = fast_tanh_finite(zj);
        for i in 0..n {
            acc[i] = acc[i] + col[i] * t;
        }
    }
    out[..n].copy_from_slice(&acc[..n]);
}

/// Neurons `j0..j0 + w` of [`dense`].
#[inline(always)]
fn dense_block<T: Real, const M: usize>(
    out: &mut [T; M],
    bias: &[T; M],
    j0: usize,
    w: usize,
    parts: &[(&[[T; M]], &[T])],
) {
    let mut acc = [T::zero(); BLOCK];
    acc[..w].copy_from_slice(&bias[j0..j0 + w]);
    for (cols, v) in parts {
        if w == BLOCK && T::mac16(&mut acc, cols, j0, v) {
            continue;
        }
        for (col, &x) in cols.iter().zip(v.iter()) {
            let c = &col[j0..j0 + w];
            for k in 0..w {
                acc[k] = acc[k] + c[k] * x;
            }
        }
    }
    out[j0..j0 + w].copy_from_slice(&acc[..w]);
}
