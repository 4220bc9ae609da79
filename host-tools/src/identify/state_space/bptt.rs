//! One window's free-run error and its exact gradient: the forward pass
//! with checkpoints, then back-propagation through time one segment at a
//! time.

use super::*;

/// A window's recorded internals, reused from window to window.
#[derive(Default)]
pub(super) struct Buffers {
    states: Vec<f64>,
    hids: Vec<f64>,
    ders: Vec<f64>,
    checkpoints: Vec<f64>,
    /// The first layer's gradient, transposed (input-major: one row of
    /// `h` per input, so that a step adds whole rows), summed over this
    /// buffer's windows; [`Buffers::flush`] adds it to the gradient.
    g_w1t: Vec<f64>,
    /// Per step of a segment: the output layer's adjoint `Δt·S⊙λ`
    /// (`nx`), the first layer's (`h`) and the normalised input `[x̂; û]`
    /// (`nx + nu`), for the weight gradients summed after the sweep.
    rec_dd: Vec<f64>,
    rec_da: Vec<f64>,
    rec_in: Vec<f64>,
    /// The encoder's input `p(a)` of the window's start.
    feat: Vec<f64>,
}

/// Appends `v` (a few to 64 values, once per step) to `buf` in blocks of
/// four of constant size: no call to `memcpy` per step.
#[inline(always)]
fn append(buf: &mut Vec<f64>, v: &[f64]) {
    buf.reserve(v.len());
    let mut blocks = v.chunks_exact(4);
    for b in &mut blocks {
        let b: &[f64; 4] = b.try_into().unwrap_or(&[0.0; 4]);
        buf.extend_from_slice(b);
    }
    for &x in blocks.remainder() {
        buf.push(x);
    }
}

/// `out[..n] += Σ_r rows[r][..n]·v[r]` (rows of `stride`, as many as `v`),
/// the terms of each `out[c]` added in the order of `r`, computed in
/// column blocks of constant width whose sums stay in registers.
#[inline(always)]
fn matvec(out: &mut [f64], n: usize, rows: &[f64], stride: usize, v: &[f64]) {
    let mut c = 0;
    while n - c >= 16 {
        matvec_block::<16>(out, c, rows, stride, v);
        c += 16;
    }
    if n - c >= 8 {
        matvec_block::<8>(out, c, rows, stride, v);
        c += 8;
    }
    if n - c >= 4 {
        matvec_block::<4>(out, c, rows, stride, v);
        c += 4;
    }
    for c in c..n {
        let mut acc = out[c];
        for (row, x) in rows.chunks_exact(stride).zip(v) {
            acc += row[c] * x;
        }
        out[c] = acc;
    }
}

#[inline(always)]
fn matvec_block<const W: usize>(
    out: &mut [f64],
    c0: usize,
    rows: &[f64],
    stride: usize,
    v: &[f64],
) {
    let mut acc = [0.0f64; W];
    acc.copy_from_slice(&out[c0..c0 + W]);
    for (row, x) in rows.chunks_exact(stride).zip(v) {
        let r = &row[c0..c0 + W];
        for k in 0..W {
            acc[k] += r[k] * x;
        }
    }
    out[c0..c0 + W].copy_from_slice(&acc);
}

/// `g[a][c] += left[t][a]·right[t][c]` for `a < rows`, `c < cols` (`g`
/// row-major with `cols` per row), summed over the `n` recorded steps `t`
/// from the last to the first: each element's terms in the order in which
/// the backward sweep reaches the steps, so the bits are those of adding
/// at each step. Column blocks of constant width keep the sums in
/// registers over the steps.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn outer_sum(
    g: &mut [f64],
    rows: usize,
    cols: usize,
    left: &[f64],
    ls: usize,
    right: &[f64],
    rs: usize,
    n: usize,
) {
    let (left, right) = (&left[..n * ls], &right[..n * rs]);
    for (a, grow) in g[..rows * cols].chunks_exact_mut(cols).enumerate() {
        let mut c = 0;
        while cols - c >= 8 {
            outer_block::<8>(grow, c, a, left, ls, right, rs);
            c += 8;
        }
        if cols - c >= 4 {
            outer_block::<4>(grow, c, a, left, ls, right, rs);
            c += 4;
        }
        for c in c..cols {
            let mut acc = grow[c];
            for (l, r) in left
                .chunks_exact(ls)
                .rev()
                .zip(right.chunks_exact(rs).rev())
            {
                acc += l[a] * r[c];
            }
            grow[c] = acc;
        }
    }
}

#[inline(always)]
fn outer_block<const W: usize>(
    grow: &mut [f64],
    c0: usize,
    a: usize,
    left: &[f64],
    ls: usize,
    right: &[f64],
    rs: usize,
) {
    let mut acc = [0.0f64; W];
    acc.copy_from_slice(&grow[c0..c0 + W]);
    for (l, r) in left
        .chunks_exact(ls)
        .rev()
        .zip(right.chunks_exact(rs).rev())
    {
        let x = l[a];
        let r = &r[c0..c0 + W];
        for k in 0..W {
            acc[k] += x * r[k];
        }
    }
    grow[c0..c0 + W].copy_from_slice(&acc);
}

impl Buffers {
    /// Adds the transposed first-layer gradient to `g`'s `W₁` block (of
    /// `h` rows of `ni` inputs) and clears it. Into a `g` whose block is
    /// zero, the result has the bits of summing into `g` directly.
    pub(super) fn flush(&mut self, g: &mut [f64], h: usize, ni: usize) {
        if self.g_w1t.is_empty() {
            return;
        }
        for (j, row) in g[..h * ni].chunks_exact_mut(ni).enumerate() {
            for (q, v) in row.iter_mut().enumerate() {
                *v += self.g_w1t[q * h + j];
            }
        }
        self.g_w1t.iter_mut().for_each(|v| *v = 0.0);
    }
}

impl StateProblem {
    /// Free run over samples `a..b` of `s` from the measured `x(a)` (and
    /// the latent states from the encoder) of the model whose runtime
    /// weights are `tail`: adds the window's gradient with respect to
    /// `tail` and the encoder to `g` (if non-empty), returns its squared
    /// normalised error.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn window(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        s: &StateSequence,
        a: usize,
        b: usize,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        let total = w.total;
        let dynnet::StateSpaceShape { nx, nu, h, .. } = self.shape;
        let ni = nx + nu;
        let xs = &self.fixed[nx..2 * nx];
        let xm = &self.fixed[..nx];
        let um = &self.fixed[2 * nx..2 * nx + nu];
        let us = &self.fixed[2 * nx + nu..2 * nx + 2 * nu];
        let sc = &self.fixed[2 * nx + 2 * nu..3 * nx + 2 * nu];
        // tail = W₁ b₁ W₂ b₂ L
        let (o_b1, o_w2) = (h * ni, h * ni + h);
        let o_b2 = o_w2 + nx * h;
        let o_l = o_b2 + nx;
        let len = b - a;
        let mut y = [0.0; MAX_STATES];
        let mut hidden = dynnet::Hidden::<f64, 64, 64>::default();
        // The start: the measured states, then the latent ones from the
        // encoder.
        let m = self.n_meas;
        let mut x0 = [0.0f64; MAX_STATES];
        x0[..m].copy_from_slice(&s.x[a][..m]);
        let encoded = match &self.encoder {
            Some(e) => {
                e.start(w.enc_w, &s.x, &s.u, a, &mut buf.feat, &mut x0[m..nx]);
                true
            }
            None => false,
        };
        if model.set_state(&x0[..nx]).is_err() {
            return f64::INFINITY;
        }
        // Forward: the error of the free run, one step at a time, and the
        // state at the start of every segment of the backward pass.
        let steps = len - 1;
        let seg = self.segment.max(1);
        let nseg = steps.div_ceil(seg);
        // One segment: record its internals now, not in a second run.
        let record = !g.is_empty() && nseg == 1;
        buf.checkpoints.clear();
        for v in [&mut buf.states, &mut buf.hids, &mut buf.ders] {
            v.clear();
        }
        if record {
            append(&mut buf.states, model.state());
        }
        let mut inv_xs = [0.0f64; MAX_STATES];
        for q in 0..nx {
            inv_xs[q] = 1.0 / xs[q];
        }
        let mut sse = 0.0;
        for (i, k) in (a..b - 1).enumerate() {
            if !g.is_empty() && i % seg == 0 {
                append(&mut buf.checkpoints, model.state());
            }
            if record {
                if model
                    .step_hidden(&s.u[k], &mut y[..self.shape.n_out], &mut hidden)
                    .is_err()
                {
                    return f64::INFINITY;
                }
                append(&mut buf.states, model.state());
                append(&mut buf.hids, &hidden.z1[..h]);
                append(&mut buf.ders, &hidden.d1[..h]);
            } else if model.step(&s.u[k], &mut y[..self.shape.n_out]).is_err() {
                return f64::INFINITY;
            }
            let here = model.state();
            let meas = &s.x[k + 1];
            for q in 0..m {
                let e = (here[q] - meas[q]) * inv_xs[q];
                sse += e * e;
            }
        }
        if g.is_empty() {
            return sse;
        }
        // Back-propagation through time over the window. The per-state
        // factors are computed once (no division in the loops), and the
        // weights and the gradient are split into their blocks, so that
        // the loops run over slices of known length that the compiler
        // vectorises.
        let mut lam = [0.0f64; MAX_STATES];
        let mut da = [0.0f64; 64];
        let mut dz = [0.0f64; 64];
        let mut w_err = [0.0f64; MAX_STATES];
        let mut dts = [0.0f64; MAX_STATES];
        let mut inv_us = [0.0f64; MAX_INPUTS];
        for q in 0..nx {
            w_err[q] = 1.0 / (xs[q] * xs[q] * total);
            dts[q] = self.dt * sc[q];
        }
        for q in 0..nu {
            inv_us[q] = 1.0 / us[q];
        }
        let w1 = &tail[..o_b1];
        let w2 = &tail[o_w2..o_b2];
        let lw = &tail[o_l..o_l + nx * ni];
        let (_, rest) = g.split_at_mut(o_b1);
        let (g_b1, rest) = rest.split_at_mut(h);
        let (g_w2, rest) = rest.split_at_mut(nx * h);
        let (g_b2, rest) = rest.split_at_mut(nx);
        let (g_l, g_enc) = rest.split_at_mut(nx * ni);
        if buf.g_w1t.len() != ni * h {
            buf.g_w1t = vec![0.0; ni * h];
        }
        let Buffers {
            states,
            hids,
            ders,
            checkpoints,
            g_w1t,
            rec_dd,
            rec_da,
            rec_in,
            feat,
        } = buf;
        for sg in (0..nseg).rev() {
            // Re-run the segment's steps i0..i1 from its checkpoint (the
            // same bits as the forward pass), recording the internals.
            let (i0, i1) = (sg * seg, ((sg + 1) * seg).min(steps));
            if !record {
                if model
                    .set_state(&checkpoints[sg * nx..(sg + 1) * nx])
                    .is_err()
                {
                    return f64::INFINITY;
                }
                states.clear();
                hids.clear();
                ders.clear();
                append(states, model.state());
                for k in a + i0..a + i1 {
                    if model
                        .step_hidden(&s.u[k], &mut y[..self.shape.n_out], &mut hidden)
                        .is_err()
                    {
                        return f64::INFINITY;
                    }
                    append(states, model.state());
                    append(hids, &hidden.z1[..h]);
                    append(ders, &hidden.d1[..h]);
                }
            }
            let n = i1 - i0;
            // Grown once, never cleared: the sweep writes every value of
            // its n rows before the sums read them.
            for (v, w) in [(&mut *rec_dd, nx), (&mut *rec_da, h), (&mut *rec_in, ni)] {
                if v.len() < n * w {
                    v.resize(n * w, 0.0);
                }
            }
            for i in (i0..i1).rev() {
                // Adjoint of x(i+1): its own error plus what flows back.
                let k = a + i + 1;
                let li = i - i0;
                let next = &states[(li + 1) * nx..(li + 2) * nx];
                let meas = &s.x[k];
                for q in 0..m {
                    lam[q] += (next[q] - meas[q]) * w_err[q];
                }
                let dk = &ders[li * h..(li + 1) * h];
                let here = &states[li * nx..(li + 1) * nx];
                let inp = &mut rec_in[li * ni..(li + 1) * ni];
                let dd = &mut rec_dd[li * nx..(li + 1) * nx];
                for q in 0..nx {
                    inp[q] = (here[q] - xm[q]) * inv_xs[q];
                    dd[q] = dts[q] * lam[q];
                }
                let uk = &s.u[a + i];
                for q in 0..nu {
                    inp[nx + q] = ((uk[q] - um[q]) * inv_us[q])
                        .clamp(-dynnet::INPUT_CLAMP, dynnet::INPUT_CLAMP);
                }
                // Increment d = b₂ + L·[x̂; û] + W₂·z (the weights'
                // gradients after the sweep).
                let dz = &mut dz[..h];
                dz.fill(0.0);
                for (gb, d) in g_b2.iter_mut().zip(dd.iter()) {
                    *gb += d;
                }
                matvec(dz, h, w2, h, dd);
                // Hidden layer: z = F(W₁·[x̂; û] + b₁).
                let da = &mut da[..h];
                let dak = &mut rec_da[li * h..(li + 1) * h];
                for j in 0..h {
                    da[j] = dz[j] * dk[j];
                    dak[j] = da[j];
                    g_b1[j] += dak[j];
                }
                // x(i+1) = x(i) + Δt·S⊙d: the adjoint passes to x(i)
                // unchanged, plus the paths through x̂(i) in W₁ and L.
                let mut back = [0.0f64; MAX_STATES];
                matvec(&mut back, nx, w1, ni, dak);
                matvec(&mut back, nx, lw, ni, dd);
                for q in 0..nx {
                    lam[q] += back[q] * inv_xs[q];
                }
            }
            // The weights' gradients over the segment's steps.
            outer_sum(g_w2, nx, h, rec_dd, nx, hids, h, n);
            outer_sum(g_l, nx, ni, rec_dd, nx, rec_in, ni, n);
            outer_sum(g_w1t, ni, h, rec_in, ni, rec_da, h, n);
        }
        // λ is now ∂J/∂x(a): the latent part flows into the encoder.
        if let (Some(e), true) = (&self.encoder, encoded) {
            e.add_gradient(&lam[m..nx], feat, g_enc);
        }
        sse
    }
}
