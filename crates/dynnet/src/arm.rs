//! Hand-written Cortex-M4F kernels for the state-space model's
//! multiply-accumulate blocks: the only `unsafe` code in `dynnet`.
//!
//! Why by hand: each weight is used once per step, so a block of sums is
//! bound by its loads. The compiler loads each weight with its own
//! `vldr` (two instructions per multiply-add); `vldmia` loads eight or
//! ten consecutive weights in one instruction, which no safe Rust makes
//! the compiler emit (it only forms `vldm` when the register allocator
//! happens to pick consecutive registers). With these kernels a
//! state-space step and a tick take fewer instructions on the MCU;
//! `.ci/mcu-report` prints the counts and BENCHMARKS.md records them.
//!
//! Each kernel computes exactly what the safe loop it replaces computes:
//! `vmla.f32` is the unfused multiply-add (the product rounded, then the
//! sum), the same two roundings as `a + w * v`, and each sum takes its
//! terms in the same order (column by column), so the bits are those of
//! the host. Every pointer the assembly reads or writes is derived from a
//! slice whose length the safe wrapper has checked first; a shape the
//! kernel was not written for returns `false` and the caller runs the safe
//! loop.
#![allow(unsafe_code)]

use core::arch::asm;

/// `asm!` with every single-precision register clobbered (each kernel
/// uses most of them; the compiler saves what it needs across the call)
/// and no stack.
macro_rules! vfp_asm {
    ($($body:tt)*) => {
        asm!(
            $($body)*
            out("s0") _, out("s1") _, out("s2") _, out("s3") _,
            out("s4") _, out("s5") _, out("s6") _, out("s7") _,
            out("s8") _, out("s9") _, out("s10") _, out("s11") _,
            out("s12") _, out("s13") _, out("s14") _, out("s15") _,
            out("s16") _, out("s17") _, out("s18") _, out("s19") _,
            out("s20") _, out("s21") _, out("s22") _, out("s23") _,
            out("s24") _, out("s25") _, out("s26") _, out("s27") _,
            out("s28") _, out("s29") _, out("s30") _, out("s31") _,
            options(nostack),
        )
    };
}

/// `acc[k] += Σ_c cols[c][j0 + k]·v[c]` for `k < 16`, the terms
/// in the order of `c` (`c < min(cols.len(), v.len())`). `false` (and
/// nothing written) if `j0 + 16 > M`.
#[inline(always)]
pub(crate) fn mac16<const M: usize>(
    acc: &mut [f32; 16],
    cols: &[[f32; M]],
    j0: usize,
    v: &[f32],
) -> bool {
    if j0 + 16 > M {
        return false;
    }
    let n = cols.len().min(v.len());
    if n == 0 {
        return true;
    }
    let acc_p = acc.as_mut_ptr();
    // Column c's block starts at cols[c][j0]: one column is M floats on.
    let w = cols[0][j0..].as_ptr();
    let adv = M * 4 - 32;
    // SAFETY: the loop reads `n` columns of 16 floats at `cols[c][j0..j0 +
    // 16]` (j0 + 16 <= M, c < n <= cols.len()) and `n` floats of `v`
    // (n <= v.len()), and reads then writes the 16 floats of `acc`. `n >=
    // 1`, so the count-down loop ends.
    unsafe {
        vfp_asm!(
            "vldmia {acc}, {{s0-s15}}",
            "2:",
            "vldmia {v}!, {{s16}}",
            "vldmia {w}!, {{s17-s24}}",
            "vmla.f32 s0, s17, s16",
            "vmla.f32 s1, s18, s16",
            "vmla.f32 s2, s19, s16",
            "vmla.f32 s3, s20, s16",
            "vmla.f32 s4, s21, s16",
            "vmla.f32 s5, s22, s16",
            "vmla.f32 s6, s23, s16",
            "vmla.f32 s7, s24, s16",
            "vldmia {w}, {{s17-s24}}",
            "vmla.f32 s8, s17, s16",
            "vmla.f32 s9, s18, s16",
            "vmla.f32 s10, s19, s16",
            "vmla.f32 s11, s20, s16",
            "vmla.f32 s12, s21, s16",
            "vmla.f32 s13, s22, s16",
            "vmla.f32 s14, s23, s16",
            "vmla.f32 s15, s24, s16",
            "add {w}, {w}, {adv}",
            "subs {n}, {n}, #1",
            "bne 2b",
            "vstmia {acc}, {{s0-s15}}",
            acc = in(reg) acc_p,
            v = inout(reg) v.as_ptr() => _,
            w = inout(reg) w => _,
            adv = in(reg) adv,
            n = inout(reg) n => _,
        );
    }
    true
}

/// `a[k] += Σ_c cols[c][j0 + k]·va[c]` and `b[k] += Σ_c cols[c][j0 +
/// k]·vb[c]` for `k < 8`, the terms in the order of `c` (`c <
/// min(cols.len(), va.len(), vb.len())`): two states' sums with each
/// weight loaded once. `false` (and nothing written) if `j0 + 8 > M`.
#[inline(always)]
pub(crate) fn mac8x2<const M: usize>(
    a: &mut [f32; 8],
    b: &mut [f32; 8],
    cols: &[[f32; M]],
    j0: usize,
    va: &[f32],
    vb: &[f32],
) -> bool {
    if j0 + 8 > M {
        return false;
    }
    let n = cols.len().min(va.len()).min(vb.len());
    if n == 0 {
        return true;
    }
    let w = cols[0][j0..].as_ptr();
    let stride = M * 4;
    // SAFETY: reads `n` blocks of 8 floats at `cols[c][j0..j0 + 8]` (j0 +
    // 8 <= M, c < n <= cols.len()), `n` floats of `va` and of `vb`, reads
    // then writes the 8 floats of `a` and of `b`; `n >= 1`.
    unsafe {
        vfp_asm!(
            "vldmia {a}, {{s0-s7}}",
            "vldmia {b}, {{s8-s15}}",
            "2:",
            "vldmia {va}!, {{s16}}",
            "vldmia {vb}!, {{s17}}",
            "vldmia {w}, {{s18-s25}}",
            "vmla.f32 s0, s18, s16",
            "vmla.f32 s1, s19, s16",
            "vmla.f32 s2, s20, s16",
            "vmla.f32 s3, s21, s16",
            "vmla.f32 s4, s22, s16",
            "vmla.f32 s5, s23, s16",
            "vmla.f32 s6, s24, s16",
            "vmla.f32 s7, s25, s16",
            "vmla.f32 s8, s18, s17",
            "vmla.f32 s9, s19, s17",
            "vmla.f32 s10, s20, s17",
            "vmla.f32 s11, s21, s17",
            "vmla.f32 s12, s22, s17",
            "vmla.f32 s13, s23, s17",
            "vmla.f32 s14, s24, s17",
            "vmla.f32 s15, s25, s17",
            "add {w}, {w}, {stride}",
            "subs {n}, {n}, #1",
            "bne 2b",
            "vstmia {a}, {{s0-s7}}",
            "vstmia {b}, {{s8-s15}}",
            a = in(reg) a.as_mut_ptr(),
            b = in(reg) b.as_mut_ptr(),
            va = inout(reg) va.as_ptr() => _,
            vb = inout(reg) vb.as_ptr() => _,
            w = inout(reg) w => _,
            stride = in(reg) stride,
            n = inout(reg) n => _,
        );
    }
    true
}

/// `oa[i] ← bias.0[i] + Σ_j cols[j][i]·va[j]` and `ob` likewise with
/// `bias.1` and `vb`,
/// for all `i < M`, the terms in the order of `j` (`j < min(cols.len(),
/// va.len(), vb.len())`): the output layer for two states, each neuron's
/// ten weights loaded in one instruction. `false` (and nothing written)
/// unless `M == 10`.
#[inline(always)]
pub(crate) fn out10x2<const M: usize>(
    oa: &mut [f32; M],
    ob: &mut [f32; M],
    bias: (&[f32; M], &[f32; M]),
    cols: &[[f32; M]],
    va: &[f32],
    vb: &[f32],
) -> bool {
    if M != 10 {
        return false;
    }
    let n = cols.len().min(va.len()).min(vb.len());
    *oa = *bias.0;
    *ob = *bias.1;
    if n == 0 {
        return true;
    }
    // SAFETY: with M == 10 the columns are consecutive runs of 10 floats:
    // the loop reads `n * 10` floats from `cols[0]` on (n <= cols.len()),
    // `n` floats of `va` and of `vb`, and reads then writes the 10 floats
    // of `oa` and of `ob`; `n >= 1`.
    unsafe {
        vfp_asm!(
            "vldmia {oa}, {{s0-s9}}",
            "vldmia {ob}, {{s10-s19}}",
            "2:",
            "vldmia {va}!, {{s20}}",
            "vldmia {vb}!, {{s21}}",
            "vldmia {w}!, {{s22-s31}}",
            "vmla.f32 s0, s22, s20",
            "vmla.f32 s1, s23, s20",
            "vmla.f32 s2, s24, s20",
            "vmla.f32 s3, s25, s20",
            "vmla.f32 s4, s26, s20",
            "vmla.f32 s5, s27, s20",
            "vmla.f32 s6, s28, s20",
            "vmla.f32 s7, s29, s20",
            "vmla.f32 s8, s30, s20",
            "vmla.f32 s9, s31, s20",
            "vmla.f32 s10, s22, s21",
            "vmla.f32 s11, s23, s21",
            "vmla.f32 s12, s24, s21",
            "vmla.f32 s13, s25, s21",
            "vmla.f32 s14, s26, s21",
            "vmla.f32 s15, s27, s21",
            "vmla.f32 s16, s28, s21",
            "vmla.f32 s17, s29, s21",
            "vmla.f32 s18, s30, s21",
            "vmla.f32 s19, s31, s21",
            "subs {n}, {n}, #1",
            "bne 2b",
            "vstmia {oa}, {{s0-s9}}",
            "vstmia {ob}, {{s10-s19}}",
            oa = in(reg) oa.as_mut_ptr(),
            ob = in(reg) ob.as_mut_ptr(),
            va = inout(reg) va.as_ptr() => _,
            vb = inout(reg) vb.as_ptr() => _,
            w = inout(reg) cols.as_ptr() => _,
            n = inout(reg) n => _,
        );
    }
    true
}
