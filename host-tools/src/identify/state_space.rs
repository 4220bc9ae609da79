//! Training of the recurrent state-space model: free-run
//! simulation error over windows that start from the measured state, with
//! the exact gradient by back-propagation through time. The forward pass is
//! dynnet's `StateSpace::step_hidden` in f64.
//!
//! `x(k+1) = x(k) + Δt·S⊙(W₂·F(W₁·[x̂; û] + b₁) + b₂)` (`F`: tanh or the
//! fast rational tanh, whose exact derivative the step reports); the trainable
//! parameters θ are `W₁ b₁ W₂ b₂` (the tail of the runtime layout), the
//! normalisation and the per-state scale `S` (the standard deviation of the
//! one-step change per second, from the training data) are fixed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Host capacity: up to [`MAX_STATES`] states, 8 inputs, 64 hidden neurons.
pub type HostStateSpace = dynnet::HostStateSpace<f64>;

/// Default [`StateProblem::segment`]: 16,384 steps (27 min at 10 Hz; about
/// 10 MB of internals for 32 hidden neurons).
pub const SEGMENT: usize = 16_384;

/// Most states of a host state-space model.
pub const MAX_STATES: usize = 12;

/// One sequence: inputs `u` and measured states `x` per sample.
#[derive(Clone, Debug)]
pub struct StateSequence {
    /// `T × nu`.
    pub u: Vec<Vec<f64>>,
    /// `T × nx`.
    pub x: Vec<Vec<f64>>,
}

/// The state-space identification problem.
#[derive(Debug)]
pub struct StateProblem {
    /// States, inputs, hidden neurons, outputs (leading states).
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Hidden neurons (first layer).
    pub h: usize,
    /// Neurons of the second hidden layer (0: one layer). Set before
    /// [`StateProblem::init`].
    pub h2: usize,
    /// Outputs.
    pub n_out: usize,
    /// Activation of the hidden layers (tanh or the fast rational tanh).
    pub activation: dynnet::Activation,
    /// Sample time, s.
    pub dt: f64,
    /// `μ_x σ_x μ_u σ_u S`, the fixed head of the runtime parameters.
    pub fixed: Vec<f64>,
    /// Sequences.
    pub seqs: Vec<StateSequence>,
    /// Window length in samples (the whole sequence if longer).
    pub window: usize,
    /// Steps per segment of the back-propagation through a window: longer
    /// windows keep one state per segment and re-run one segment at a time
    /// (the same bits; memory one segment's internals, not the window's).
    pub segment: usize,
    /// The training schedule: window lengths in seconds, one stage each
    /// (≥ 1e9 s: the whole sequence). Empty: one stage at `window`.
    pub schedule: Vec<f64>,
    /// Hold runs: free runs from a rest state (`x[0]`) at constant inputs
    /// (`u`), penalised only where a state leaves [`StateProblem::bounds`]
    /// (a hinge, `½·((x̂ − clamp(x̂))/σ_x)²`): the penalty that keeps the
    /// free run bounded at zero and full ± input, where the data has
    /// nothing to say. Empty: no penalty.
    pub holds: Vec<StateSequence>,
    /// Per state, the (low, high) range outside which hold runs are
    /// penalised.
    pub bounds: Vec<(f64, f64)>,
}

fn mean_std(rows: impl Iterator<Item = Vec<f64>>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut s, mut s2, mut c) = (vec![0.0; n], vec![0.0; n], 0.0);
    for r in rows {
        for i in 0..n {
            s[i] += r[i];
            s2[i] += r[i] * r[i];
        }
        c += 1.0;
    }
    let m: Vec<f64> = s.iter().map(|v| v / c).collect();
    let sd = (0..n)
        .map(|i| ((s2[i] / c - m[i] * m[i]).max(0.0)).sqrt().max(1e-6))
        .collect();
    (m, sd)
}

impl StateProblem {
    /// Normalisation and scales from the training sequences.
    pub fn new(
        seqs: Vec<StateSequence>,
        h: usize,
        n_out: usize,
        dt: f64,
        window: usize,
    ) -> StateProblem {
        let nx = seqs[0].x[0].len();
        let nu = seqs[0].u[0].len();
        let (xm, xs) = mean_std(seqs.iter().flat_map(|s| s.x.clone()), nx);
        let (um, us) = mean_std(seqs.iter().flat_map(|s| s.u.clone()), nu);
        let diffs = seqs.iter().flat_map(|s| {
            s.x.windows(2)
                .map(|w| {
                    (0..w[0].len())
                        .map(|i| (w[1][i] - w[0][i]) / dt)
                        .collect::<Vec<f64>>()
                })
                .collect::<Vec<_>>()
        });
        let (_, ds) = mean_std(diffs, nx);
        let mut fixed = Vec::new();
        fixed.extend(&xm);
        fixed.extend(&xs);
        fixed.extend(&um);
        fixed.extend(&us);
        fixed.extend(&ds);
        StateProblem {
            nx,
            nu,
            h,
            h2: 0,
            n_out,
            activation: dynnet::Activation::Tanh,
            segment: SEGMENT,
            dt,
            fixed,
            seqs,
            window,
            schedule: vec![],
            holds: vec![],
            bounds: vec![],
        }
    }

    /// Gives the states `idx` one common scale σ (the largest of theirs),
    /// e.g. the three components of the gravity direction: a unit vector's
    /// components share a scale, and near level g_z alone would have a
    /// tiny σ that lets its error dominate the cost.
    pub fn share_scale(&mut self, idx: &[usize]) {
        let nx = self.nx;
        let s = idx
            .iter()
            .map(|&i| self.fixed[nx + i])
            .fold(0.0f64, f64::max);
        for &i in idx {
            self.fixed[nx + i] = s;
        }
    }

    /// Adds hold runs of `seconds` from `rest` at zero and at each input's
    /// training extremes (all inputs at once, as the boundedness check
    /// holds them), each state penalised beyond `fraction` of the bound
    /// that check enforces (3× the state's largest training magnitude), so
    /// the penalty acts before a model fails it.
    pub fn add_holds(&mut self, rest: &[f64], seconds: f64, fraction: f64) {
        let (nx, nu) = (self.nx, self.nu);
        let mut lo_u = vec![f64::INFINITY; nu];
        let mut hi_u = vec![f64::NEG_INFINITY; nu];
        let mut lo_x = vec![f64::INFINITY; nx];
        let mut hi_x = vec![f64::NEG_INFINITY; nx];
        for s in &self.seqs {
            for (u, x) in s.u.iter().zip(&s.x) {
                for i in 0..nu {
                    lo_u[i] = lo_u[i].min(u[i]);
                    hi_u[i] = hi_u[i].max(u[i]);
                }
                for i in 0..nx {
                    lo_x[i] = lo_x[i].min(x[i]);
                    hi_x[i] = hi_x[i].max(x[i]);
                }
            }
        }
        let steps = ((seconds / self.dt).round() as usize).max(2);
        self.bounds = (0..nx)
            .map(|i| {
                let b = fraction * 3.0 * lo_x[i].abs().max(hi_x[i].abs()).max(1e-9);
                (-b, b)
            })
            .collect();
        self.holds = [vec![0.0; nu], hi_u, lo_u]
            .into_iter()
            .map(|u| StateSequence {
                u: vec![u; steps],
                x: vec![rest.to_vec()],
            })
            .collect();
    }

    /// Trainable parameters.
    pub fn n_params(&self) -> usize {
        self.shape().param_count() - self.fixed.len()
    }

    /// The model's shape.
    pub fn shape(&self) -> dynnet::StateSpaceShape {
        dynnet::StateSpaceShape {
            nx: self.nx,
            nu: self.nu,
            h: self.h,
            h2: self.h2,
            n_out: self.n_out,
            activation: self.activation,
        }
    }

    /// Width of the layer that feeds the output (h2, or h with one layer).
    fn last(&self) -> usize {
        if self.h2 == 0 {
            self.h
        } else {
            self.h2
        }
    }

    /// Seeded initial θ: `W₁ ~ N(0, 1/(nx+nu))`, small `W₂`.
    pub fn init(&self, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || -> f64 {
            let (a, b): (f64, f64) = (rng.random::<f64>().max(1e-300), rng.random::<f64>());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        let mut t = Vec::with_capacity(self.n_params());
        let fan = ((self.nx + self.nu) as f64).sqrt();
        for _ in 0..self.h * (self.nx + self.nu) {
            t.push(normal() / fan);
        }
        t.extend(std::iter::repeat_n(0.0, self.h));
        for _ in 0..self.h2 * self.h {
            t.push(normal() / (self.h as f64).sqrt());
        }
        t.extend(std::iter::repeat_n(0.0, self.h2));
        for _ in 0..self.nx * self.last() {
            t.push(0.1 * normal() / (self.last() as f64).sqrt());
        }
        t.extend(std::iter::repeat_n(0.0, self.nx));
        t
    }

    /// The runtime parameter vector for θ.
    pub fn runtime(&self, theta: &[f64]) -> Vec<f64> {
        let mut p = self.fixed.clone();
        p.extend_from_slice(theta);
        p
    }

    /// The runtime model for θ, or `None` when a parameter is outside what
    /// dynnet accepts (a trial point of the line search can be).
    pub fn model(&self, theta: &[f64]) -> Option<Box<HostStateSpace>> {
        HostStateSpace::from_flat(self.shape(), self.dt, &self.runtime(theta))
            .ok()
            .map(Box::new)
    }

    /// Window start indices of a sequence of length `n`.
    fn windows(&self, n: usize) -> Vec<(usize, usize)> {
        let w = self.window.min(n).max(2);
        let mut out = vec![];
        let mut k = 0;
        while k + 1 < n {
            out.push((k, (k + w).min(n)));
            if k + w >= n {
                break;
            }
            k += w / 2;
        }
        out
    }

    fn total(&self) -> f64 {
        self.seqs
            .iter()
            .map(|s| {
                self.windows(s.x.len())
                    .iter()
                    .map(|(a, b)| (b - a - 1) as f64)
                    .sum::<f64>()
            })
            .sum::<f64>()
            * self.nx as f64
    }

    /// Cost `½·mean(((x̂ − x)/σ_x)²)` over all windows, states and samples.
    pub fn cost(&self, theta: &[f64]) -> f64 {
        self.cost_grad_impl(theta, false).0
    }

    /// Cost and exact gradient.
    pub fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        self.cost_grad_impl(theta, true)
    }

    fn cost_grad_impl(&self, theta: &[f64], grad: bool) -> (f64, Vec<f64>) {
        // Outside the valid region: +∞, and the line search backs off.
        let Some(proto) = self.model(theta) else {
            return (f64::INFINITY, vec![0.0; if grad { theta.len() } else { 0 }]);
        };
        let total = self.total();
        // One task per window (not per sequence): balanced on any core
        // count, and deterministic (summed in a fixed order).
        let n_data = self.seqs.len();
        let tasks: Vec<(usize, usize, usize)> = self
            .seqs
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                self.windows(s.x.len())
                    .into_iter()
                    .map(move |(a, b)| (i, a, b))
            })
            .chain(
                self.holds
                    .iter()
                    .enumerate()
                    .map(|(j, hs)| (n_data + j, 0, hs.u.len())),
            )
            .collect();
        let chunk = tasks.len().div_ceil(8).max(1);
        let parts: Vec<(f64, Vec<f64>)> = tasks
            .par_chunks(chunk)
            .map(|ts| {
                let mut model = proto.clone();
                let mut g = vec![0.0; if grad { theta.len() } else { 0 }];
                let mut buf = Buffers::default();
                let mut sse = 0.0;
                for &(i, a, b) in ts {
                    let (seq, hinge) = if i < n_data {
                        (&self.seqs[i], false)
                    } else {
                        (&self.holds[i - n_data], true)
                    };
                    sse +=
                        self.window(theta, &mut model, seq, a, b, total, hinge, &mut g, &mut buf);
                }
                (sse, g)
            })
            .collect();
        let mut g = vec![0.0; if grad { theta.len() } else { 0 }];
        let mut j = 0.0;
        for (c, gs) in &parts {
            j += c;
            for (a, b) in g.iter_mut().zip(gs) {
                *a += b;
            }
        }
        (0.5 * j / total, g)
    }

    /// Free run over samples `a..b` of `s` from the measured `x(a)`: adds
    /// the window's gradient to `g` (if non-empty), returns its squared
    /// normalised error. With `hinge`, the error of a state is its distance
    /// outside [`StateProblem::bounds`] (a hold run) instead of its
    /// distance from `s.x`.
    fn window(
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

#[derive(Default)]
struct Buffers {
    states: Vec<f64>,
    hids: Vec<f64>,
    hids2: Vec<f64>,
    ders: Vec<f64>,
    ders2: Vec<f64>,
    checkpoints: Vec<f64>,
}

impl StateProblem {
    /// Window length in samples of a stage given in seconds (≥ 1e9 s: the
    /// whole sequence).
    fn stage_window(&self, seconds: f64) -> usize {
        if seconds >= 1e9 {
            usize::MAX / 4
        } else {
            ((seconds / self.dt).round() as usize).max(2)
        }
    }
}

/// The state-space model trains through the one trainer, one stage per
/// window length of [`StateProblem::schedule`] (e.g. 6 s → 30 s → whole
/// sequence), each starting from the previous stage's result.
impl crate::identify::trainer::Objective for StateProblem {
    fn n_params(&self) -> usize {
        StateProblem::n_params(self)
    }
    fn init(&self, seed: u64) -> Vec<f64> {
        StateProblem::init(self, seed)
    }
    fn cost(&self, theta: &[f64]) -> f64 {
        StateProblem::cost(self, theta)
    }
    fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        StateProblem::cost_grad(self, theta)
    }
    fn stages(&self) -> usize {
        self.schedule.len().max(1)
    }
    fn set_stage(&mut self, stage: usize) {
        if let Some(w) = self.schedule.get(stage) {
            self.window = self.stage_window(*w);
        }
    }
    fn stage_label(&self, stage: usize) -> String {
        match self.schedule.get(stage) {
            Some(w) if *w < 1e9 => format!("{} s windows", crate::data::sequences::short(*w)),
            _ => "whole-sequence windows".into(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_matches_central_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let seqs: Vec<StateSequence> = (0..2)
            .map(|q| {
                let n = 90;
                let u: Vec<Vec<f64>> = (0..n)
                    .map(|k| {
                        vec![
                            100.0 * ((k / 15 + q) % 3) as f64 - 100.0,
                            20.0 * rng.random_range(-1.0..1.0),
                        ]
                    })
                    .collect();
                let mut x = vec![vec![0.0, 0.0, 0.1]];
                for k in 1..n {
                    let p = &x[k - 1];
                    x.push(vec![
                        0.9 * p[0] + 0.001 * u[k - 1][0],
                        0.95 * p[1] + 0.3 * p[0] * p[2],
                        0.1 + 0.05 * (k as f64 * 0.1).sin(),
                    ]);
                }
                StateSequence { u, x }
            })
            .collect();
        use dynnet::Activation::{FastTanh, Tanh};
        for (window, h2, act) in [
            (10, 0, Tanh),
            (35, 0, Tanh),
            (1000, 0, Tanh),
            (35, 4, Tanh),
            (1000, 3, Tanh),
            (35, 0, FastTanh),
            (1000, 3, FastTanh),
        ] {
            let mut pr = StateProblem::new(seqs.clone(), 5, 2, 0.1, window);
            pr.h2 = h2;
            pr.activation = act;
            if h2 > 0 {
                // Hold runs with tight bounds, so the hinge is active.
                pr.add_holds(&[0.0, 0.0, 0.1], 3.0, 0.1);
            }
            let mut theta = pr.init(3);
            for t in theta.iter_mut() {
                *t += rng.random_range(-0.2..0.2);
            }
            if !pr.holds.is_empty() {
                // The hinge must be active for this to test it.
                let holds = std::mem::take(&mut pr.holds);
                let without = pr.cost(&theta);
                pr.holds = holds;
                assert!(pr.cost(&theta) > without, "hold penalty inactive");
            }
            let (c, g) = pr.cost_grad(&theta);
            // Segmented back-propagation: the same bits for any segment.
            for seg in [1, 2, 7, 40] {
                let mut p2 = StateProblem::new(seqs.clone(), 5, 2, 0.1, window);
                p2.h2 = pr.h2;
                p2.activation = pr.activation;
                p2.holds = pr.holds.clone();
                p2.bounds = pr.bounds.clone();
                p2.segment = seg;
                let (c2, g2) = p2.cost_grad(&theta);
                assert_eq!(c2.to_bits(), c.to_bits(), "segment {seg}");
                assert!(
                    g2.iter().zip(&g).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "segment {seg}"
                );
            }
            let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            let mut worst: f64 = 0.0;
            for i in 0..theta.len() {
                let hstep = 1e-6 * (1.0 + theta[i].abs());
                let mut tp = theta.clone();
                tp[i] += hstep;
                let mut tm = theta.clone();
                tm[i] -= hstep;
                let fd = (pr.cost(&tp) - pr.cost(&tm)) / (2.0 * hstep);
                worst = worst.max((fd - g[i]).abs() / g[i].abs().max(fd.abs()).max(1e-3 * gn));
            }
            assert!(
                worst <= 1e-6,
                "window {window}, h2 {h2}: worst relative error {worst:e}"
            );
        }
    }
}
