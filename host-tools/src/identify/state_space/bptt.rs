//! One window's free-run error and its exact gradient: the forward pass
//! with checkpoints, then back-propagation through time one segment at a
//! time.

use super::*;

/// A window's recorded internals, reused from window to window.
#[derive(Default)]
pub(super) struct Buffers {
    states: Vec<f64>,
    hids: Vec<f64>,
    hids2: Vec<f64>,
    ders: Vec<f64>,
    ders2: Vec<f64>,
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
    /// Per measured state, the squared normalised error summed over the
    /// windows (when [`Windows::per_state`] asks for it).
    pub(super) per_state: Vec<f64>,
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
    /// the latent states from the encoder): adds the window's gradient to
    /// `g` (if non-empty), returns its squared normalised error. With
    /// `hinge` (a hold run, from rest: latent states zero), the error of a
    /// state is its distance outside [`StateProblem::bounds`] times the
    /// hold's scale, instead of its distance from `s.x`.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn window(
        &self,
        w: &Windows,
        model: &mut HostStateSpace,
        s: &StateSequence,
        a: usize,
        b: usize,
        hinge: Option<f64>,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        let (theta, total) = (w.theta, w.total);
        let bounds = &self.bounds;
        let (hinge, scale) = (hinge.is_some(), hinge.unwrap_or(1.0));
        // The target of state q whose value is `x[q]` at measured sample k.
        let target = |x: &[f64], q: usize, k: usize| -> f64 {
            let v = x[q];
            if hinge {
                v.clamp(scale * bounds[q].0, scale * bounds[q].1)
            } else {
                s.x[k][q]
            }
        };
        let (nx, nu, h, h2) = (self.nx, self.nu, self.h, self.h2);
        let last = self.last();
        let xs = &self.fixed[nx..2 * nx];
        let xm = &self.fixed[..nx];
        let um = &self.fixed[2 * nx..2 * nx + nu];
        let us = &self.fixed[2 * nx + nu..2 * nx + 2 * nu];
        let sc = &self.fixed[2 * nx + 2 * nu..3 * nx + 2 * nu];
        // θ = W₁ b₁ [W₁₂ b₁₂] W₂ b₂
        let (o_w1, o_b1) = (0, h * (nx + nu));
        let o_w12 = o_b1 + h;
        let o_b12 = o_w12 + h2 * h;
        let o_w2 = o_b12 + h2;
        let o_b2 = o_w2 + nx * last;
        let len = b - a;
        let mut y = [0.0; MAX_STATES];
        let mut hidden = dynnet::Hidden::<f64, 64, 64>::default();
        // The start: the measured states, then the latent ones (zero from
        // rest; else the encoder's).
        let m = self.n_meas;
        let mut x0 = [0.0f64; MAX_STATES];
        x0[..m].copy_from_slice(&s.x[a][..m]);
        let encoded = match &self.encoder {
            Some(e) if !hinge => {
                e.start(w.enc_w, &s.x, &s.u, a, &mut buf.feat, &mut x0[m..nx]);
                true
            }
            _ => false,
        };
        if model.set_state(&x0[..nx]).is_err() {
            return f64::INFINITY;
        }
        // The states with an error: the measured ones (all, in a hold run).
        let n_err = if hinge { nx } else { m };
        // Forward: the error of the free run, one step at a time, and the
        // state at the start of every segment of the backward pass.
        let steps = len - 1;
        let nseg = steps.div_ceil(self.segment.max(1));
        let seg = self.segment.max(1);
        // One segment: record its internals now, not in a second run.
        let record = !g.is_empty() && nseg == 1;
        buf.checkpoints.clear();
        for v in [
            &mut buf.states,
            &mut buf.hids,
            &mut buf.hids2,
            &mut buf.ders,
            &mut buf.ders2,
        ] {
            v.clear();
        }
        if record {
            append(&mut buf.states, model.state());
        }
        let mut inv_xs = [0.0f64; MAX_STATES];
        for q in 0..nx {
            inv_xs[q] = 1.0 / xs[q];
        }
        // Each state's error weight (1 in a hold run, or without weights).
        let mut wq = [1.0f64; MAX_STATES];
        if !hinge {
            for (q, v) in self.weights.iter().enumerate().take(n_err) {
                wq[q] = *v;
            }
        }
        let mut sse = 0.0;
        for (i, k) in (a..b - 1).enumerate() {
            if !g.is_empty() && i % seg == 0 {
                append(&mut buf.checkpoints, model.state());
            }
            if record {
                if model
                    .step_hidden(&s.u[k], &mut y[..self.n_out], &mut hidden)
                    .is_err()
                {
                    return f64::INFINITY;
                }
                append(&mut buf.states, model.state());
                append(&mut buf.hids, &hidden.z1[..h]);
                append(&mut buf.hids2, &hidden.z2[..h2]);
                append(&mut buf.ders, &hidden.d1[..h]);
                append(&mut buf.ders2, &hidden.d2[..h2]);
            } else if model.step(&s.u[k], &mut y[..self.n_out]).is_err() {
                return f64::INFINITY;
            }
            let here = model.state();
            for q in 0..n_err {
                let e = (here[q] - target(here, q, k + 1)) * inv_xs[q];
                sse += wq[q] * (e * e);
                if w.per_state && !hinge {
                    buf.per_state[q] += e * e;
                }
            }
        }
        if g.is_empty() {
            return sse;
        }
        // Back-propagation through time over the window. The per-state
        // factors are computed once (no division in the loops), and θ and
        // the gradient are split into their blocks, so that the loops run
        // over slices of known length that the compiler vectorises.
        let mut lam = [0.0f64; MAX_STATES];
        let mut da = [0.0f64; 64];
        let mut dz = [0.0f64; 64];
        let mut w_err = [0.0f64; MAX_STATES];
        let mut dts = [0.0f64; MAX_STATES];
        let mut inv_us = [0.0f64; 8];
        for q in 0..nx {
            w_err[q] = wq[q] / (xs[q] * xs[q] * total);
            dts[q] = self.dt * sc[q];
        }
        for q in 0..nu {
            inv_us[q] = 1.0 / us[q];
        }
        let ni = nx + nu;
        let w1 = &theta[o_w1..o_b1];
        let w12 = &theta[o_w12..o_b12];
        let w2 = &theta[o_w2..o_b2];
        let (_, rest) = g.split_at_mut(o_b1);
        let (g_b1, rest) = rest.split_at_mut(h);
        let (g_w12, rest) = rest.split_at_mut(h2 * h);
        let (g_b12, rest) = rest.split_at_mut(h2);
        let (g_w2, rest) = rest.split_at_mut(nx * last);
        let (g_b2, g_enc) = rest.split_at_mut(nx);
        if buf.g_w1t.len() != ni * h {
            buf.g_w1t = vec![0.0; ni * h];
        }
        let Buffers {
            states,
            hids,
            hids2,
            ders,
            ders2,
            checkpoints,
            g_w1t,
            rec_dd,
            rec_da,
            rec_in,
            feat,
            per_state: _,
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
                hids2.clear();
                ders.clear();
                ders2.clear();
                append(states, model.state());
                for k in a + i0..a + i1 {
                    if model
                        .step_hidden(&s.u[k], &mut y[..self.n_out], &mut hidden)
                        .is_err()
                    {
                        return f64::INFINITY;
                    }
                    append(states, model.state());
                    append(hids, &hidden.z1[..h]);
                    append(hids2, &hidden.z2[..h2]);
                    append(ders, &hidden.d1[..h]);
                    append(ders2, &hidden.d2[..h2]);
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
                // Adjoint of x̂(i+1): its own error plus what flows back.
                let k = a + i + 1;
                let li = i - i0;
                let next = &states[(li + 1) * nx..(li + 2) * nx];
                for q in 0..n_err {
                    lam[q] += (next[q] - target(next, q, k)) * w_err[q];
                }
                let hk = &hids[li * h..(li + 1) * h];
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
                    inp[nx + q] = ((uk[q] - um[q]) * inv_us[q]).clamp(-1e3, 1e3);
                }
                // Output layer: d = W₂·z + b₂ (its weights' gradient
                // after the sweep).
                let dz = &mut dz[..last];
                dz.fill(0.0);
                for (gb, d) in g_b2.iter_mut().zip(dd.iter()) {
                    *gb += d;
                }
                matvec(dz, last, w2, last, dd);
                // Second layer: z = F(W₁₂·h₁ + b₁₂), back to h₁.
                let da = &mut da[..h];
                if h2 == 0 {
                    da.copy_from_slice(dz);
                } else {
                    da.fill(0.0);
                    let d2k = &ders2[li * h2..(li + 1) * h2];
                    for (j, (wr, gr)) in w12
                        .chunks_exact(h)
                        .zip(g_w12.chunks_exact_mut(h))
                        .enumerate()
                    {
                        let d2 = dz[j] * d2k[j];
                        g_b12[j] += d2;
                        for ((gm, hm), (wm, dam)) in
                            gr.iter_mut().zip(hk).zip(wr.iter().zip(da.iter_mut()))
                        {
                            *gm += d2 * hm;
                            *dam += wm * d2;
                        }
                    }
                }
                // First layer: h₁ = F(W₁·[x̂; û] + b₁). x̂(i+1) = x̂(i) + …:
                // the adjoint passes to x̂(i) unchanged plus this path.
                let mut back = [0.0f64; MAX_STATES];
                let dak = &mut rec_da[li * h..(li + 1) * h];
                for j in 0..h {
                    dak[j] = da[j] * dk[j];
                    g_b1[j] += dak[j];
                }
                matvec(&mut back, nx, w1, ni, dak);
                for q in 0..nx {
                    lam[q] += back[q] * inv_xs[q];
                }
            }
            // The weights' gradients over the segment's steps.
            let z = if h2 == 0 { &hids[..] } else { &hids2[..] };
            outer_sum(g_w2, nx, last, rec_dd, nx, z, last, n);
            outer_sum(g_w1t, ni, h, rec_in, ni, rec_da, h, n);
        }
        // λ is now ∂J/∂x(a): the latent part flows into the encoder.
        if let (Some(e), true) = (&self.encoder, encoded) {
            e.add_gradient(&lam[m..nx], feat, g_enc);
        }
        sse
    }
}
