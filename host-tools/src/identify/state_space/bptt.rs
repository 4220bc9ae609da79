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
}

impl StateProblem {
    /// Free run over samples `a..b` of `s` from the measured `x(a)`: adds
    /// the window's gradient to `g` (if non-empty), returns its squared
    /// normalised error. With `hinge`, the error of a state is its distance
    /// outside [`StateProblem::bounds`] (a hold run) instead of its
    /// distance from `s.x`.
    pub(super) fn window(
        &self,
        theta: &[f64],
        model: &mut HostStateSpace,
        s: &StateSequence,
        a: usize,
        b: usize,
        total: f64,
        hinge: bool,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        let bounds = &self.bounds;
        // The target of state q whose value is `x[q]` at measured sample k.
        let target = |x: &[f64], q: usize, k: usize| -> f64 {
            let v = x[q];
            if hinge {
                v.clamp(bounds[q].0, bounds[q].1)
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
        if model.set_state(&s.x[a]).is_err() {
            return f64::INFINITY;
        }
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
            buf.states.extend_from_slice(model.state());
        }
        let mut sse = 0.0;
        let mut here = [0.0; MAX_STATES];
        for (i, k) in (a..b - 1).enumerate() {
            if !g.is_empty() && i % seg == 0 {
                buf.checkpoints.extend_from_slice(model.state());
            }
            if record {
                if model
                    .step_hidden(&s.u[k], &mut y[..self.n_out], &mut hidden)
                    .is_err()
                {
                    return f64::INFINITY;
                }
                buf.states.extend_from_slice(model.state());
                buf.hids.extend_from_slice(&hidden.z1[..h]);
                buf.hids2.extend_from_slice(&hidden.z2[..h2]);
                buf.ders.extend_from_slice(&hidden.d1[..h]);
                buf.ders2.extend_from_slice(&hidden.d2[..h2]);
            } else if model.step(&s.u[k], &mut y[..self.n_out]).is_err() {
                return f64::INFINITY;
            }
            here[..nx].copy_from_slice(model.state());
            for q in 0..nx {
                let e = (here[q] - target(&here[..nx], q, k + 1)) / xs[q];
                sse += e * e;
            }
        }
        if g.is_empty() {
            return sse;
        }
        // Back-propagation through time over the window.
        let mut lam = [0.0f64; MAX_STATES];
        let mut xn = [0.0f64; MAX_STATES];
        let mut un = [0.0f64; 8];
        let mut dd = [0.0f64; MAX_STATES];
        let mut da = [0.0f64; 64];
        let mut dz = [0.0f64; 64];
        let Buffers {
            states,
            hids,
            hids2,
            ders,
            ders2,
            checkpoints,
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
                states.extend_from_slice(model.state());
                for k in a + i0..a + i1 {
                    if model
                        .step_hidden(&s.u[k], &mut y[..self.n_out], &mut hidden)
                        .is_err()
                    {
                        return f64::INFINITY;
                    }
                    states.extend_from_slice(model.state());
                    hids.extend_from_slice(&hidden.z1[..h]);
                    hids2.extend_from_slice(&hidden.z2[..h2]);
                    ders.extend_from_slice(&hidden.d1[..h]);
                    ders2.extend_from_slice(&hidden.d2[..h2]);
                }
            }
            for i in (i0..i1).rev() {
                // Adjoint of x̂(i+1): its own error plus what flows back.
                let k = a + i + 1;
                let li = i - i0;
                let next = &states[(li + 1) * nx..(li + 2) * nx];
                for q in 0..nx {
                    lam[q] += (next[q] - target(next, q, k)) / (xs[q] * xs[q] * total);
                }
                let hk = &hids[li * h..(li + 1) * h];
                let dk = &ders[li * h..(li + 1) * h];
                let zk = if h2 == 0 {
                    hk
                } else {
                    &hids2[li * h2..(li + 1) * h2]
                };
                for q in 0..nx {
                    xn[q] = (states[li * nx + q] - xm[q]) / xs[q];
                    dd[q] = self.dt * sc[q] * lam[q];
                }
                for q in 0..nu {
                    un[q] = ((s.u[a + i][q] - um[q]) / us[q]).clamp(-1e3, 1e3);
                }
                // Output layer: d = W₂·z + b₂.
                dz[..last].fill(0.0);
                for q in 0..nx {
                    g[o_b2 + q] += dd[q];
                    let w2 = &theta[o_w2 + q * last..o_w2 + (q + 1) * last];
                    let g2 = &mut g[o_w2 + q * last..o_w2 + (q + 1) * last];
                    for j in 0..last {
                        g2[j] += dd[q] * zk[j];
                        dz[j] += w2[j] * dd[q];
                    }
                }
                // Second layer: z = F(W₁₂·h₁ + b₁₂), back to h₁.
                if h2 == 0 {
                    da[..h].copy_from_slice(&dz[..h]);
                } else {
                    da[..h].fill(0.0);
                    for j in 0..h2 {
                        let d2 = dz[j] * ders2[li * h2 + j];
                        g[o_b12 + j] += d2;
                        let row = o_w12 + j * h;
                        for m in 0..h {
                            g[row + m] += d2 * hk[m];
                            da[m] += theta[row + m] * d2;
                        }
                    }
                }
                // First layer: h₁ = F(W₁·[x̂; û] + b₁). x̂(i+1) = x̂(i) + …:
                // the adjoint passes to x̂(i) unchanged plus this path.
                for j in 0..h {
                    da[j] *= dk[j];
                    g[o_b1 + j] += da[j];
                    let row = o_w1 + j * (nx + nu);
                    for q in 0..nx {
                        g[row + q] += da[j] * xn[q];
                        lam[q] += theta[row + q] * da[j] / xs[q];
                    }
                    for q in 0..nu {
                        g[row + nx + q] += da[j] * un[q];
                    }
                }
            }
        }
        sse
    }
}
