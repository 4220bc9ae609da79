//! The forward pass's kernels: a dense layer summed column by column in
//! blocks of neurons (each neuron adding its terms in row order, so the
//! bits of a row-by-row product), and the output layer over a fast-tanh
//! hidden layer activated as it is read.

use super::*;

/// Neurons per block of [`dense`]: their sums stay in registers.
const BLOCK: usize = 16;

/// `out[j] = bias[j] + Σ over the parts, over i, cols[i][j]·v[i]` for
/// `j < n`, the terms added in the order of the parts and of `i` (so the
/// result is bit for bit a row-by-row product), computed column by column
/// in blocks of [`BLOCK`] neurons: each weight is loaded once, the inputs
/// once per block. With constant `n` and input lengths (an exact-shape
/// kernel) the compiler unrolls it all.
#[inline(always)]
pub(super) fn dense<T: Real, const M: usize>(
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
pub(super) fn dense_tanh<T: Real, const M: usize>(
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
