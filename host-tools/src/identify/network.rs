//! Identification of the dynamic network (`SPEC.md` §6): the cost of a free
//! run from rest, its exact gradient by back-propagation through time
//! through the filters, the rest initialisation and the stable
//! parametrisation, and the mapping between trainable and runtime
//! parameters.
//!
//! The forward pass is dynnet's own (`Network::step_traced` in f64); this
//! module only adds the backward pass.

use dynnet::filter::{stable_pair, stable_single, unstable_pair};
use dynnet::{HostNetwork, LayerShape, Tracer};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Samples per segment of the checkpointed back-propagation through time
/// (one segment's trace, about 0.5 MB for the paper's network, stays in
/// cache).
const SEGMENT: usize = 1024;

/// Free run from rest over `x` (physical units): the filters start at the
/// steady state of the first input, then one step per sample.
pub fn run_free(net: &mut HostNetwork<f64>, x: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let mut y = vec![0.0; net.n_outputs()];
    if x.is_empty() {
        return vec![];
    }
    // A rejected sample (a non-finite input) is a NaN output, never a
    // silently repeated one.
    if net.reset_to_rest(&x[0], &mut y).is_err() {
        y.fill(f64::NAN);
    }
    x.iter()
        .map(|xk| {
            if net.step(xk, &mut y).is_err() {
                y.fill(f64::NAN);
            }
            y.clone()
        })
        .collect()
}

/// One training sequence in physical units: inputs and target outputs per
/// sample.
#[derive(Clone, Debug)]
pub struct Sequence {
    /// Name for messages.
    pub name: String,
    /// `T × n_inputs`.
    pub x: Vec<Vec<f64>>,
    /// `T × n_outputs`.
    pub y: Vec<Vec<f64>>,
}

/// Mean and standard deviation of inputs and outputs (training data only).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Norm {
    /// Input means.
    pub in_mean: Vec<f64>,
    /// Input standard deviations.
    pub in_std: Vec<f64>,
    /// Output means.
    pub out_mean: Vec<f64>,
    /// Output standard deviations.
    pub out_std: Vec<f64>,
}

impl Norm {
    /// Statistics over all samples of all sequences; a constant column gets
    /// std 1 so that it normalises to 0.
    pub fn from_data(seqs: &[Sequence]) -> Norm {
        let stats = |get: &dyn Fn(&Sequence) -> &Vec<Vec<f64>>| {
            let n = get(&seqs[0])[0].len();
            let mut s = vec![0.0; n];
            let mut s2 = vec![0.0; n];
            let mut c = 0.0;
            for q in seqs {
                for row in get(q) {
                    for i in 0..n {
                        s[i] += row[i];
                        s2[i] += row[i] * row[i];
                    }
                    c += 1.0;
                }
            }
            let mean: Vec<f64> = s.iter().map(|v| v / c).collect();
            let std: Vec<f64> = (0..n)
                .map(|i| {
                    let v = (s2[i] / c - mean[i] * mean[i]).max(0.0).sqrt();
                    if v > 1e-9 {
                        v
                    } else {
                        1.0
                    }
                })
                .collect();
            (mean, std)
        };
        let (in_mean, in_std) = stats(&|q| &q.x);
        let (out_mean, out_std) = stats(&|q| &q.y);
        Norm {
            in_mean,
            in_std,
            out_mean,
            out_std,
        }
    }
}

/// The network to identify.
#[derive(Clone, Debug)]
pub struct Arch {
    /// Number of inputs.
    pub n_inputs: usize,
    /// Layers, the last one linear with one neuron per output.
    pub shapes: Vec<LayerShape>,
    /// Whether the neurons have a trainable bias `c` (else c = 0).
    pub bias: bool,
}

/// The identification problem: architecture, normalisation, data.
#[derive(Debug)]
pub struct Problem {
    /// Architecture.
    pub arch: Arch,
    /// Normalisation.
    pub norm: Norm,
    /// Sequences.
    pub seqs: Vec<Sequence>,
    /// Samples at the start of each sequence excluded from the cost.
    pub burn_in: usize,
}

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
    /// Number of trainable parameters.
    pub fn n_params(&self) -> usize {
        let mut count = 0;
        let mut m = self.arch.n_inputs;
        for s in &self.arch.shapes {
            let n = s.width as usize;
            count += n * m + if self.arch.bias { n } else { 0 };
            // numerator: order + 1 free; denominator: order.
            count += n * (2 * s.order as usize + 1);
            m = n;
        }
        count
    }

    /// Runtime parameters (dynnet's flat layout) for trainable `theta`.
    pub fn runtime(&self, theta: &[f64]) -> Vec<f64> {
        let a = &self.arch;
        let nm = &self.norm;
        let mut p = Vec::with_capacity(dynnet::param_count(a.n_inputs, &a.shapes));
        p.extend_from_slice(&nm.in_mean);
        p.extend_from_slice(&nm.in_std);
        p.extend_from_slice(&nm.out_mean);
        p.extend_from_slice(&nm.out_std);
        let mut t = 0;
        let mut m = a.n_inputs;
        for s in &a.shapes {
            let n = s.width as usize;
            p.extend_from_slice(&theta[t..t + n * m]);
            t += n * m;
            if a.bias {
                p.extend_from_slice(&theta[t..t + n]);
                t += n;
            } else {
                p.extend(std::iter::repeat_n(0.0, n));
            }
            p.extend(std::iter::repeat_n(1.0, n)); // slopes g_s fixed at 1
            let ns = s.sections();
            for _ in 0..n {
                for q in 0..ns {
                    let single = s.order % 2 == 1 && q == ns - 1;
                    let b0 = if q == 0 {
                        t += 1;
                        theta[t - 1]
                    } else {
                        1.0
                    };
                    if single {
                        let (a1, _) = stable_single(theta[t + 1]);
                        p.extend_from_slice(&[b0, theta[t], 0.0, a1, 0.0]);
                        t += 2;
                    } else {
                        let (aa, _) = stable_pair(theta[t + 2], theta[t + 3]);
                        p.extend_from_slice(&[b0, theta[t], theta[t + 1], aa[0], aa[1]]);
                        t += 4;
                    }
                }
            }
            m = n;
        }
        p
    }

    /// `dJ/dθ` from `dJ/dp` (runtime gradient) through the mapping.
    fn pullback(&self, theta: &[f64], dp: &[f64]) -> Vec<f64> {
        let a = &self.arch;
        let mut g = vec![0.0; theta.len()];
        let mut k = 2 * a.n_inputs + 2 * a.shapes.last().map(|s| s.width as usize).unwrap_or(0);
        let mut t = 0;
        let mut m = a.n_inputs;
        for s in &a.shapes {
            let n = s.width as usize;
            g[t..t + n * m].copy_from_slice(&dp[k..k + n * m]);
            t += n * m;
            k += n * m;
            if a.bias {
                g[t..t + n].copy_from_slice(&dp[k..k + n]);
                t += n;
            }
            k += 2 * n; // biases, slopes
            let ns = s.sections();
            for _ in 0..n {
                for q in 0..ns {
                    let single = s.order % 2 == 1 && q == ns - 1;
                    if q == 0 {
                        g[t] = dp[k];
                        t += 1;
                    }
                    if single {
                        let (_, d) = stable_single(theta[t + 1]);
                        g[t] = dp[k + 1];
                        g[t + 1] = dp[k + 3] * d;
                        t += 2;
                    } else {
                        let (_, j) = stable_pair(theta[t + 2], theta[t + 3]);
                        g[t] = dp[k + 1];
                        g[t + 1] = dp[k + 2];
                        g[t + 2] = dp[k + 3] * j[0][0] + dp[k + 4] * j[1][0];
                        g[t + 3] = dp[k + 3] * j[0][1] + dp[k + 4] * j[1][1];
                        t += 4;
                    }
                    k += 5;
                }
            }
            m = n;
        }
        g
    }

    /// Seeded initial parameters: weights ~ N(0, 1/m), poles spread in
    /// radius 0.5–0.95 (slow and fast neurons), numerators at DC gain ≈ 1.
    pub fn init(&self, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || -> f64 {
            let (u1, u2): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let mut theta = Vec::with_capacity(self.n_params());
        let mut m = self.arch.n_inputs;
        let mut rng2 = ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9);
        for s in &self.arch.shapes {
            let n = s.width as usize;
            for _ in 0..n * m {
                theta.push(normal() / (m as f64).sqrt());
            }
            if self.arch.bias {
                for _ in 0..n {
                    theta.push(0.1 * normal());
                }
            }
            let ns = s.sections();
            for _ in 0..n {
                for q in 0..ns {
                    let single = s.order % 2 == 1 && q == ns - 1;
                    let r: f64 = rng2.random_range(0.5..0.95);
                    if single {
                        let a1: f64 = -r;
                        let gain = 1.0 + a1; // b0 + b1 = 1 + a1 → DC gain 1
                        if q == 0 {
                            theta.push(gain);
                            theta.push(0.0);
                        } else {
                            theta.push(gain - 1.0);
                        }
                        theta.push((a1 / dynnet::POLE_RADIUS).atanh());
                    } else {
                        // Two real poles at r and r/2.
                        let (p1, p2) = (r, 0.5 * r);
                        let (a1, a2) = (-(p1 + p2), p1 * p2);
                        let dc = 1.0 + a1 + a2;
                        if q == 0 {
                            theta.extend_from_slice(&[dc, 0.0, 0.0]);
                        } else {
                            theta.extend_from_slice(&[dc - 1.0, 0.0]);
                        }
                        let al = unstable_pair(a1, a2);
                        theta.extend_from_slice(&al);
                    }
                }
            }
            m = n;
        }
        theta
    }

    /// The runtime network of `p`, or `None` when a parameter is outside
    /// what dynnet accepts (a trial point of the line search can be).
    fn network(&self, p: &[f64]) -> Option<Box<HostNetwork<f64>>> {
        HostNetwork::<f64>::from_flat(self.arch.n_inputs, &self.arch.shapes, p)
            .ok()
            .map(Box::new)
    }

    /// Whether the runtime parameters `p` make a valid network.
    pub fn valid(&self, p: &[f64]) -> bool {
        self.network(p).is_some()
    }

    /// Free-run outputs (physical units) of the network with runtime
    /// parameters `p` over inputs `x`, from rest; NaN outputs when `p` is
    /// not a valid network.
    pub fn simulate(&self, p: &[f64], x: &[Vec<f64>]) -> Vec<Vec<f64>> {
        match self.network(p) {
            Some(mut net) => run_free(&mut net, x),
            None => vec![vec![f64::NAN; self.norm.out_mean.len()]; x.len()],
        }
    }

    fn total_samples(&self) -> f64 {
        let n_out = self.norm.out_mean.len() as f64;
        self.seqs
            .iter()
            .map(|s| s.x.len().saturating_sub(self.burn_in) as f64)
            .sum::<f64>()
            * n_out
    }

    /// Cost `J = ½ mean(e²)` in normalised units.
    /// A parameter vector outside the valid region costs +∞ (the line
    /// search backs off from it).
    pub fn cost(&self, theta: &[f64]) -> f64 {
        let p = self.runtime(theta);
        if !self.valid(&p) {
            return f64::INFINITY;
        }
        let total = self.total_samples();
        let parts: Vec<f64> = self.seqs.par_iter().map(|s| self.seq_sse(&p, s)).collect();
        0.5 * parts.iter().sum::<f64>() / total
    }

    /// Sum of squared normalised errors of the free run over `s`, one
    /// sample at a time (no stored outputs: memory does not grow with the
    /// data); NaN when a step is rejected or `p` is not a network.
    fn seq_sse(&self, p: &[f64], s: &Sequence) -> f64 {
        let Some(mut net) = self.network(p) else {
            return f64::NAN;
        };
        let Some(x0) = s.x.first() else {
            return 0.0;
        };
        let nm = &self.norm;
        let mut y = vec![0.0; nm.out_mean.len()];
        if net.reset_to_rest(x0, &mut y).is_err() {
            return f64::NAN;
        }
        let mut sse = 0.0;
        for (k, (xk, yk)) in s.x.iter().zip(&s.y).enumerate() {
            if net.step(xk, &mut y).is_err() {
                return f64::NAN;
            }
            if k >= self.burn_in {
                for i in 0..y.len() {
                    let e = (y[i] - yk[i]) / nm.out_std[i];
                    sse += e * e;
                }
            }
        }
        sse
    }

    /// Cost and exact gradient. Sequences are processed in parallel and
    /// their gradients summed in sequence order, so the result does not
    /// depend on the number of threads.
    pub fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        let p = self.runtime(theta);
        if !self.valid(&p) {
            return (f64::INFINITY, vec![0.0; theta.len()]);
        }
        let total = self.total_samples();
        let parts: Vec<(f64, Vec<f64>)> = self
            .seqs
            .par_iter()
            .map(|s| self.seq_grad(&p, s, total))
            .collect();
        let mut dp = vec![0.0; p.len()];
        let mut j = 0.0;
        for (c, g) in &parts {
            j += c;
            for (a, b) in dp.iter_mut().zip(g) {
                *a += b;
            }
        }
        (0.5 * j / total, self.pullback(theta, &dp))
    }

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
    fn seq_grad(&self, p: &[f64], s: &Sequence, total: f64) -> (f64, Vec<f64>) {
        self.seq_grad_in(p, s, total, SEGMENT)
    }

    /// [`Problem::seq_grad`] in segments of `seg` ≥ 1 samples.
    fn seq_grad_in(&self, p: &[f64], s: &Sequence, total: f64, seg: usize) -> (f64, Vec<f64>) {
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

/// The paper's network trains through the one trainer, in one stage.
impl crate::identify::trainer::Objective for Problem {
    fn n_params(&self) -> usize {
        Problem::n_params(self)
    }
    fn init(&self, seed: u64) -> Vec<f64> {
        Problem::init(self, seed)
    }
    fn cost(&self, theta: &[f64]) -> f64 {
        Problem::cost(self, theta)
    }
    fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        Problem::cost_grad(self, theta)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dynnet::Activation;

    fn problem(order_h: u8, order_o: u8, bias: bool, seed: u64) -> Problem {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let seqs: Vec<Sequence> = (0..3)
            .map(|q| {
                let x: Vec<Vec<f64>> = (0..80)
                    .map(|k| {
                        vec![
                            (k as f64 * 0.1 + q as f64).sin() * 100.0 + 20.0,
                            rng.random_range(-1.0..1.0),
                            if k > 30 { 5.0 } else { -2.0 },
                        ]
                    })
                    .collect();
                let y = x
                    .iter()
                    .map(|r| vec![0.01 * r[0] + rng.random_range(-0.1..0.1), r[1] * r[2]])
                    .collect();
                Sequence {
                    name: format!("s{q}"),
                    x,
                    y,
                }
            })
            .collect();
        let norm = Norm::from_data(&seqs);
        Problem {
            arch: Arch {
                n_inputs: 3,
                shapes: vec![
                    LayerShape {
                        width: 4,
                        order: order_h,
                        activation: Activation::Tanh,
                    },
                    LayerShape {
                        width: 2,
                        order: order_o,
                        activation: Activation::Linear,
                    },
                ],
                bias,
            },
            norm,
            seqs,
            burn_in: 3,
        }
    }

    /// The segmented back-propagation is the whole-sequence one (one
    /// segment, no carries) to rounding, for any segment length,
    /// boundaries included.
    #[test]
    fn segmented_gradient_equals_the_whole_sequence_gradient() {
        for (oh, oo, bias) in [(2, 2, true), (3, 1, false), (1, 2, true)] {
            let pr = problem(oh, oo, bias, 5);
            let theta = pr.init(3);
            let p = pr.runtime(&theta);
            let total = pr.total_samples();
            for s in &pr.seqs {
                let (c0, g0) = pr.seq_grad_in(&p, s, total, s.x.len());
                let gn = g0.iter().map(|v| v * v).sum::<f64>().sqrt();
                for seg in [1, 2, 3, 7, 79, 80, 1024] {
                    let (c, g) = pr.seq_grad_in(&p, s, total, seg);
                    assert!((c - c0).abs() <= 1e-12 * c0.abs(), "cost, segment {seg}");
                    let worst = g
                        .iter()
                        .zip(&g0)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    assert!(
                        worst <= 1e-12 * gn,
                        "orders ({oh},{oo}), segment {seg}: {worst:e} of {gn:e}"
                    );
                }
            }
        }
    }

    #[test]
    fn gradient_matches_central_differences() {
        for (oh, oo, bias) in [
            (1, 1, true),
            (2, 1, false),
            (3, 2, true),
            (2, 3, true),
            (1, 2, false),
        ] {
            let pr = problem(oh, oo, bias, oh as u64 * 10 + oo as u64);
            let mut theta = pr.init(7);
            // Move away from the symmetric initialisation.
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            for t in theta.iter_mut() {
                *t += rng.random_range(-0.3..0.3);
            }
            let (_, g) = pr.cost_grad(&theta);
            assert_eq!(g.len(), pr.n_params());
            let mut worst: f64 = 0.0;
            let gnorm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            for i in 0..theta.len() {
                let h = 1e-6 * (1.0 + theta[i].abs());
                let mut tp = theta.clone();
                tp[i] += h;
                let mut tm = theta.clone();
                tm[i] -= h;
                let fd = (pr.cost(&tp) - pr.cost(&tm)) / (2.0 * h);
                let rel = (fd - g[i]).abs() / (g[i].abs().max(fd.abs()).max(1e-3 * gnorm));
                worst = worst.max(rel);
            }
            assert!(
                worst <= 1e-6,
                "orders {oh}/{oo} bias {bias}: worst relative error {worst:e}"
            );
        }
    }
}
