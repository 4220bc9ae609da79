//! Stepping two states with one input: [`StateSpace::step_pair`] and its
//! exact-shape kernel, each weight loaded once for both states and each
//! state getting the bits of a single step.

use super::*;

impl<T: Real, const NX: usize, const NU: usize, const H: usize, const H2: usize>
    StateSpace<T, NX, NU, H, H2>
{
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
    /// loops would not be unrolled).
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
        // states, then each state's part. The layer is activated after the
        // blocks, not in them: on a Cortex-M4F the tanh's constants and
        // temporaries would push the block's sums out of the registers.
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
    /// inputs, states (as [`dense`](super::kernel::dense) adds them), so
    /// the bits of a single step.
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

/// [`dense`](super::kernel::dense) of one part for two vectors `v.0`,
/// `v.1` at once (each with its bias): each weight loaded once for both,
/// each sum's terms in the order of `i`. Blocks of constant width (8, then
/// 4, 2, 1 for what is left), so that no block copies through a `memcpy`
/// call.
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
