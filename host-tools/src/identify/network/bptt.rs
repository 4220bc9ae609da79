//! The exact gradient of the network's cost: back-propagation through
//! time through the filters, in checkpointed segments.

use super::*;

/// Records the internals of each step for the backward pass.
struct Trace {
    /// Per step: for each layer, for each neuron, [φ, v_1..v_S, y].
    offsets: Vec<usize>,
    stride: usize,
    data: Vec<f64>,
    inputs: Vec<f64>,
    n_in: usize,
}

impl Trace {
    fn new(arch: &Arch, steps: usize) -> Trace {
        let mut offsets = Vec::new();
        let mut o = 0;
        for s in &arch.shapes {
            offsets.push(o);
            o += s.width as usize * (s.sections() + 2);
        }
        Trace {
            offsets,
            stride: o,
            data: Vec::with_capacity(o * steps),
            inputs: Vec::with_capacity(arch.n_inputs * steps),
            n_in: arch.n_inputs,
        }
    }
}

impl Tracer<f64> for Trace {
    #[inline]
    fn neuron(&mut self, _l: usize, _j: usize, phi: f64, sections: &[f64], y: f64) {
        self.data.push(phi);
        self.data.extend_from_slice(sections);
        self.data.push(y);
    }
    fn inputs(&mut self, x: &[f64]) {
        self.inputs.extend_from_slice(x);
    }
}

impl Problem {
    /// Sum of squared errors of one sequence and its gradient w.r.t. the
    /// runtime parameters, scaled by 1/total (so that it is dJ/dp), by
    /// back-propagation through time in segments of [`SEGMENT`] samples:
    /// a first pass keeps the network's memory at the start of every
    /// segment (two samples early, for the filters' history); the backward
    /// pass then re-runs one segment at a time from its checkpoint,
    /// recording its internals, and carries each filter section's adjoint
    /// (μ at the two samples after the segment) into the segment before.
    /// Memory is one segment's trace plus a checkpoint per segment, and
    /// every segment's trace stays in cache: time and memory grow linearly
    /// with the length of the data.
    pub(super) fn seq_grad(&self, p: &[f64], s: &Sequence, total: f64) -> (f64, Vec<f64>) {
        self.seq_grad_in(p, s, total, SEGMENT)
    }

    /// [`Problem::seq_grad`] in segments of `seg` ≥ 1 samples.
    pub(super) fn seq_grad_in(
        &self,
        p: &[f64],
        s: &Sequence,
        total: f64,
        seg: usize,
    ) -> (f64, Vec<f64>) {
        let fail = || (f64::INFINITY, vec![0.0; p.len()]);
        let a = &self.arch;
        let nl = a.shapes.len();
        let tlen = s.x.len();
        if tlen == 0 {
            return (0.0, vec![0.0; p.len()]);
        }
        let Some(mut net) = self.network(p) else {
            return fail();
        };
        let n_out = net.n_outputs();
        let mut y = vec![0.0; n_out];
        // Steady (rest) internals.
        let mut rest = Trace::new(a, 1);
        if net
            .reset_to_rest_traced(&s.x[0], &mut y, &mut rest)
            .is_err()
        {
            return fail();
        }
        // Pass 1: the memory before the first sample each segment re-runs.
        let nseg = tlen.div_ceil(seg);
        let first = |sg: usize| (sg * seg).saturating_sub(2);
        let mut checkpoints = Vec::with_capacity(nseg);
        for (k, xk) in s.x.iter().enumerate() {
            while checkpoints.len() < nseg && k == first(checkpoints.len()) {
                checkpoints.push(net.state().clone());
            }
            if net.step(xk, &mut y).is_err() {
                // A rejected step has no gradient: this point costs +∞.
                return fail();
            }
        }
        let nm = &self.norm;
        // Layer offsets in the flat runtime parameter vector.
        let mut poff = Vec::with_capacity(nl);
        let mut k = 2 * a.n_inputs + 2 * n_out;
        let mut m = a.n_inputs;
        for sh in &a.shapes {
            poff.push((k, m));
            let n = sh.width as usize;
            k += n * m + 2 * n + 5 * n * sh.sections();
            m = n;
        }
        let mut dp = vec![0.0; p.len()];
        let mut sse = 0.0;
        // μ(b), μ(b+1) of every section, from the segment after.
        let mut carries: Vec<Vec<[f64; 2]>> = a
            .shapes
            .iter()
            .map(|sh| vec![[0.0; 2]; sh.width as usize * sh.sections()])
            .collect();
        // The adjoints of each section's pre-history (its input and output
        // before sample 0, the steady state), from samples 0 and 1, which
        // may lie in different segments.
        let mut pre = carries.clone();
        let last = &a.shapes[nl - 1];
        let ns_last = last.sections();
        let mut tr = Trace::new(a, seg + 2);
        for sg in (0..nseg).rev() {
            let (a0, b) = (sg * seg, ((sg + 1) * seg).min(tlen));
            let r0 = first(sg);
            let (len, h) = (b - a0, a0 - r0);
            net.restore_state(&checkpoints[sg]);
            tr.data.clear();
            tr.inputs.clear();
            for xk in &s.x[r0..b] {
                if net.step_traced(xk, &mut y, &mut tr).is_err() {
                    return fail();
                }
            }
            let stride = tr.stride;
            let off_last = tr.offsets[nl - 1];
            // Adjoint of each neuron's output over the segment (normalised
            // units), and (first segment) of its steady output.
            let mut lam_y = vec![0.0; len * last.width as usize];
            let mut lam_y_ss = vec![0.0; last.width as usize];
            for kk in 0..len {
                let t = kk + h;
                for i in 0..n_out {
                    let yk = tr.data[t * stride + off_last + i * (ns_last + 2) + ns_last + 1];
                    let target = (s.y[a0 + kk][i] - nm.out_mean[i]) / nm.out_std[i];
                    let e = yk - target;
                    if a0 + kk >= self.burn_in {
                        sse += e * e;
                        lam_y[kk * n_out + i] = e / total;
                    }
                }
            }
            let steady = sg == 0;
            for l in (0..nl).rev() {
                let sh = a.shapes[l];
                let n = sh.width as usize;
                let ns = sh.sections();
                let (pk, m) = poff[l];
                let w = &p[pk..pk + n * m];
                let slope = &p[pk + n * m + n..pk + n * m + 2 * n];
                let sec0 = pk + n * m + 2 * n;
                let off = tr.offsets[l];
                // Internals at trace index t (sample r0 + t).
                let val =
                    |t: usize, j: usize, idx: usize| tr.data[t * stride + off + j * (ns + 2) + idx];
                let rval = |j: usize, idx: usize| rest.data[off + j * (ns + 2) + idx];
                let input = |t: usize, i: usize| -> f64 {
                    if l == 0 {
                        tr.inputs[t * tr.n_in + i]
                    } else {
                        let ps = a.shapes[l - 1];
                        tr.data[t * stride
                            + tr.offsets[l - 1]
                            + i * (ps.sections() + 2)
                            + ps.sections()
                            + 1]
                    }
                };
                let rinput = |i: usize| -> f64 {
                    if l == 0 {
                        rest.inputs[i]
                    } else {
                        let ps = a.shapes[l - 1];
                        rest.data[rest.offsets[l - 1] + i * (ps.sections() + 2) + ps.sections() + 1]
                    }
                };
                let mut lam_in = vec![0.0; len * m];
                let mut lam_in_ss = vec![0.0; m];
                let mut lam_v = vec![0.0; len];
                let mut mu = vec![0.0; len];
                for j in 0..n {
                    let g = slope[j];
                    // Through the activation: adjoint of γ (last section output).
                    for kk in 0..len {
                        let gam = val(kk + h, j, ns);
                        let yv = val(kk + h, j, ns + 1);
                        lam_v[kk] = lam_y[kk * n + j] * sh.activation.derivative(g * gam, yv) * g;
                    }
                    let (gam_ss, y_ss) = (rval(j, ns), rval(j, ns + 1));
                    let mut lam_v_ss = lam_y_ss[j] * sh.activation.derivative(g * gam_ss, y_ss) * g;
                    // Sections, last to first.
                    for q in (0..ns).rev() {
                        let c = sec0 + (j * ns + q) * 5;
                        let (b0, b1, b2, a1, a2) = (p[c], p[c + 1], p[c + 2], p[c + 3], p[c + 4]);
                        let carry = &mut carries[l][j * ns + q];
                        let [lam_u_ss, lam_vh_ss] = &mut pre[l][j * ns + q];
                        // μ at segment index i (i ≥ len: from the carry).
                        let u_at = |t: usize| if q == 0 { val(t, j, 0) } else { val(t, j, q) };
                        let v_at = |t: usize| val(t, j, q + 1);
                        let u_ss = if q == 0 { rval(j, 0) } else { rval(j, q) };
                        let v_ss = rval(j, q + 1);
                        // μ(k) = λ_v(k) − a1 μ(k+1) − a2 μ(k+2)
                        for kk in (0..len).rev() {
                            let at = |i: usize| if i < len { mu[i] } else { carry[i - len] };
                            mu[kk] = lam_v[kk] - a1 * at(kk + 1) - a2 * at(kk + 2);
                        }
                        let (mut db0, mut db1, mut db2, mut da1, mut da2) =
                            (0.0, 0.0, 0.0, 0.0, 0.0);
                        for kk in 0..len {
                            let (mk, t, k) = (mu[kk], kk + h, a0 + kk);
                            let u0 = u_at(t);
                            let u1 = if k >= 1 { u_at(t - 1) } else { u_ss };
                            let u2 = if k >= 2 { u_at(t - 2) } else { u_ss };
                            let v1 = if k >= 1 { v_at(t - 1) } else { v_ss };
                            let v2 = if k >= 2 { v_at(t - 2) } else { v_ss };
                            db0 += mk * u0;
                            db1 += mk * u1;
                            db2 += mk * u2;
                            da1 -= mk * v1;
                            da2 -= mk * v2;
                            // Pre-history: u = u_ss, v = v_ss before sample 0.
                            if k < 1 {
                                *lam_u_ss += b1 * mk;
                                *lam_vh_ss -= a1 * mk;
                            }
                            if k < 2 {
                                *lam_u_ss += b2 * mk;
                                *lam_vh_ss -= a2 * mk;
                            }
                        }
                        if steady {
                            // The steady state v_ss = G·u_ss, G = B(1)/A(1).
                            let lam_vss = lam_v_ss + *lam_vh_ss;
                            let den = 1.0 + a1 + a2;
                            let gdc = (b0 + b1 + b2) / den;
                            db0 += lam_vss * u_ss / den;
                            db1 += lam_vss * u_ss / den;
                            db2 += lam_vss * u_ss / den;
                            da1 -= lam_vss * v_ss / den;
                            da2 -= lam_vss * v_ss / den;
                            lam_v_ss = *lam_u_ss + gdc * lam_vss;
                        }
                        dp[c] += db0;
                        dp[c + 1] += db1;
                        dp[c + 2] += db2;
                        dp[c + 3] += da1;
                        dp[c + 4] += da2;
                        // Adjoint of this section's input: λ_u(k) = Σ_m b_m μ(k+m).
                        for kk in 0..len {
                            let at = |i: usize| if i < len { mu[i] } else { carry[i - len] };
                            lam_v[kk] = b0 * mu[kk] + b1 * at(kk + 1) + b2 * at(kk + 2);
                        }
                        // μ(a0), μ(a0 + 1) for the segment before.
                        *carry = [mu[0], if len > 1 { mu[1] } else { carry[0] }];
                    }
                    // lam_v now holds λ_φ(k), lam_v_ss holds λ_φ_ss.
                    let row = &w[j * m..(j + 1) * m];
                    let mut dc = if steady { lam_v_ss } else { 0.0 };
                    for i in 0..m {
                        let mut dw = if steady { lam_v_ss * rinput(i) } else { 0.0 };
                        for kk in 0..len {
                            dw += lam_v[kk] * input(kk + h, i);
                        }
                        dp[pk + j * m + i] += dw;
                        lam_in_ss[i] += row[i] * lam_v_ss;
                    }
                    for kk in 0..len {
                        dc += lam_v[kk];
                        let lv = lam_v[kk];
                        for i in 0..m {
                            lam_in[kk * m + i] += row[i] * lv;
                        }
                    }
                    dp[pk + n * m + j] += dc;
                }
                lam_y = lam_in;
                lam_y_ss = lam_in_ss;
            }
        }
        (sse, dp)
    }
}
