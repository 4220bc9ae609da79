//! Training of the recurrent state-space model: free-run simulation error
//! over windows that start from the measured state, with the exact
//! gradient by back-propagation through time. The forward pass is dynnet's
//! `StateSpace::step_hidden` in f64; the backward pass is in `bptt`.
//!
//! The model is stable for every parameter value ([`stable`]): its
//! linear part contracts and its hidden layer's contribution is bounded,
//! so a free run cannot run away and training needs no guard against
//! instability. In dynnet's runtime form
//!
//! ```text
//! x(k+1) = x(k) + Δt·S⊙(b₂ + L_u·û + W₂·F(W₁·[x̂; û] + b₁) + L_x·x̂)
//! ```
//!
//! the runtime weights are a function of θ (the parametrisation's free
//! matrices, and the latent states' encoder); the normalisation and the
//! per-state scale `S` (the standard deviation of the one-step change per
//! second, from the training data) are fixed.
//!
//! With latent states (`--states N`) the state is `[measured; latent]`:
//! the error is the measured states' only, and a window starts its latent
//! states from the [`encoder`]. States that integrate (`--integrate`, e.g.
//! a position) are the integrating states of the parametrisation.

use nalgebra::DMatrix;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use stable::{Dims, Explicit};

/// Host capacity: up to [`MAX_STATES`] states, 8 inputs, 64 hidden neurons.
pub type HostStateSpace = dynnet::HostStateSpace<f64>;

/// Default steps per segment of the back-propagation: 16,384 steps (27 min
/// at 10 Hz; about 10 MB of internals for 32 hidden neurons).
pub const SEGMENT: usize = 16_384;

/// Most states of a host state-space model.
pub const MAX_STATES: usize = 12;

/// Most inputs of a host state-space model.
pub const MAX_INPUTS: usize = 8;

/// One sequence: inputs `u` and measured states `x` per sample.
#[derive(Clone, Debug)]
pub struct StateSequence {
    /// `T × nu`.
    pub u: Vec<Vec<f64>>,
    /// `T × n_meas`.
    pub x: Vec<Vec<f64>>,
}

/// How long a training window is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Window {
    /// This many seconds (at least two samples).
    Seconds(f64),
    /// The whole sequence.
    Whole,
}

impl Window {
    /// `0` is the whole sequence, any other value seconds.
    pub fn from_seconds(s: f64) -> Window {
        if s <= 0.0 {
            Window::Whole
        } else {
            Window::Seconds(s)
        }
    }

    /// Samples of a window at sample time `dt` in a sequence of `n`.
    fn samples(self, dt: f64, n: usize) -> usize {
        match self {
            Window::Seconds(s) => ((s / dt).round() as usize).clamp(2, n.max(2)),
            Window::Whole => n.max(2),
        }
    }

    /// Its description in progress lines.
    pub fn label(self) -> String {
        match self {
            Window::Seconds(s) => format!("{} s windows", crate::data::sequences::short(s)),
            Window::Whole => "whole-sequence windows".into(),
        }
    }
}

/// What a state-space model is made of, besides the data.
#[derive(Clone, Debug)]
pub struct Spec {
    /// Hidden neurons.
    pub hidden: usize,
    /// Outputs (the leading states).
    pub n_out: usize,
    /// Latent states (after the measured ones).
    pub latent: usize,
    /// Past samples the latent states' encoder reads.
    pub past: usize,
    /// The measured states at rest (the encoder's zero).
    pub rest: Vec<f64>,
    /// The measured states that integrate (indices).
    pub integrating: Vec<usize>,
    /// States that share one scale (the gravity direction's components).
    pub shared_scale: Vec<usize>,
    /// The hidden layer's activation (tanh or the fast tanh).
    pub activation: dynnet::Activation,
    /// The window schedule, one training stage each.
    pub schedule: Vec<Window>,
}

impl Spec {
    /// `hidden` tanh neurons over `n_states` measured states (the first
    /// `n_out` the outputs), at rest at zero, no latent or integrating
    /// state, one stage of `window`.
    pub fn plain(hidden: usize, n_out: usize, n_states: usize, window: Window) -> Spec {
        Spec {
            hidden,
            n_out,
            latent: 0,
            past: 10,
            rest: vec![0.0; n_states],
            integrating: vec![],
            shared_scale: vec![],
            activation: dynnet::Activation::Tanh,
            schedule: vec![window],
        }
    }
}

/// The state-space identification problem: the data, the model's shape
/// and normalisation, and the window of the current stage.
#[derive(Debug)]
pub struct StateProblem {
    shape: dynnet::StateSpaceShape,
    dims: Dims,
    /// `perm[k]`: the runtime state of the parametrisation's state `k`
    /// (contracting states first, then the integrating ones).
    perm: Vec<usize>,
    n_meas: usize,
    dt: f64,
    /// `μ_x σ_x μ_u σ_u S`, the fixed head of the runtime parameters.
    fixed: Vec<f64>,
    seqs: Vec<StateSequence>,
    schedule: Vec<Window>,
    window: Window,
    segment: usize,
    wide: bool,
    encoder: Option<Encoder>,
}

/// The windows one task runs: `(sequence, start, end)`.
struct Windows<'a> {
    /// The encoder's weights (the tail of θ; empty without latent states).
    enc_w: &'a [f64],
    tasks: &'a [(usize, usize, usize)],
    total: f64,
}

/// Whether this CPU runs the AVX2 kernel.
pub fn wide_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

fn mean_std<'a>(rows: impl Iterator<Item = &'a [f64]>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let (mut s, mut s2, mut c) = (vec![0.0; n], vec![0.0; n], 0.0f64);
    for r in rows {
        for i in 0..n {
            s[i] += r[i];
            s2[i] += r[i] * r[i];
        }
        c += 1.0;
    }
    let m: Vec<f64> = s.iter().map(|v| v / c.max(1.0)).collect();
    let sd = (0..n)
        .map(|i| {
            ((s2[i] / c.max(1.0) - m[i] * m[i]).max(0.0))
                .sqrt()
                .max(1e-6)
        })
        .collect();
    (m, sd)
}

impl StateProblem {
    /// The problem of training `spec` on `seqs` (sample time `dt`): the
    /// normalisation and scales from the data, the first stage's windows.
    pub fn new(seqs: Vec<StateSequence>, spec: &Spec, dt: f64) -> StateProblem {
        let m = seqs[0].x[0].len();
        let nu = seqs[0].u[0].len();
        let (xm, mut xs) = mean_std(seqs.iter().flat_map(|s| s.x.iter().map(Vec::as_slice)), m);
        let (um, us) = mean_std(seqs.iter().flat_map(|s| s.u.iter().map(Vec::as_slice)), nu);
        let diffs: Vec<Vec<f64>> = seqs
            .iter()
            .flat_map(|s| {
                s.x.windows(2)
                    .map(|w| (0..m).map(|i| (w[1][i] - w[0][i]) / dt).collect())
            })
            .collect();
        let (_, ds) = mean_std(diffs.iter().map(Vec::as_slice), m);
        // A unit vector's components share a scale: near level g_z alone
        // would have a tiny σ that lets its error dominate the cost.
        let shared = spec
            .shared_scale
            .iter()
            .map(|&i| xs[i])
            .fold(0.0f64, f64::max);
        for &i in &spec.shared_scale {
            xs[i] = shared;
        }
        let n = spec.latent;
        // Latent states: mean 0, σ 1, and the measured states' mean speed.
        let speed = (0..m).map(|q| ds[q] / xs[q]).sum::<f64>() / m.max(1) as f64;
        let mut fixed = Vec::new();
        fixed.extend(&xm);
        fixed.extend(std::iter::repeat_n(0.0, n));
        fixed.extend(&xs);
        fixed.extend(std::iter::repeat_n(1.0, n));
        fixed.extend(&um);
        fixed.extend(&us);
        fixed.extend(&ds);
        fixed.extend(std::iter::repeat_n(speed, n));
        let nx = m + n;
        let perm: Vec<usize> = (0..nx)
            .filter(|i| !spec.integrating.contains(i))
            .chain(spec.integrating.iter().copied())
            .collect();
        let p = spec.integrating.len();
        let shape = dynnet::StateSpaceShape {
            nx,
            nu,
            h: spec.hidden,
            h2: 0,
            n_out: spec.n_out,
            activation: spec.activation,
            linear: true,
        };
        let encoder = (n > 0).then(|| Encoder {
            latent: n,
            past: spec.past.max(1),
            n_meas: m,
            nu,
            rest: spec.rest[..m].to_vec(),
            inv_xs: xs.iter().map(|s| 1.0 / s).collect(),
            inv_us: us.iter().map(|s| 1.0 / s).collect(),
        });
        let schedule = if spec.schedule.is_empty() {
            vec![Window::Whole]
        } else {
            spec.schedule.clone()
        };
        // δ per stable state: Δt·S/σ, the typical increment per step in
        // normalised units.
        let delta = perm[..nx - p]
            .iter()
            .map(|&i| dt * fixed[2 * nx + 2 * nu + i] / fixed[nx + i])
            .collect();
        StateProblem {
            shape,
            dims: Dims {
                n: nx - p,
                q: spec.hidden,
                m: nu,
                p,
                delta,
            },
            perm,
            n_meas: m,
            dt,
            fixed,
            seqs,
            window: schedule[0],
            schedule,
            segment: SEGMENT,
            wide: wide_available(),
            encoder,
        }
    }

    /// The same model on other data (validation), with this problem's
    /// normalisation, over whole sequences.
    pub fn on(&self, seqs: Vec<StateSequence>) -> StateProblem {
        StateProblem {
            shape: self.shape,
            dims: self.dims.clone(),
            perm: self.perm.clone(),
            n_meas: self.n_meas,
            dt: self.dt,
            fixed: self.fixed.clone(),
            seqs,
            schedule: vec![Window::Whole],
            window: Window::Whole,
            segment: self.segment,
            wide: self.wide,
            encoder: self.encoder.clone(),
        }
    }

    /// Steps per segment of the back-propagation (the same bits for any).
    pub fn set_segment(&mut self, segment: usize) {
        self.segment = segment.max(1);
    }

    /// Whether to run the AVX2 kernel (the same bits as the plain one).
    pub fn set_wide(&mut self, wide: bool) {
        self.wide = wide;
    }

    /// The model's shape.
    pub fn shape(&self) -> dynnet::StateSpaceShape {
        self.shape
    }

    /// Sample time, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The training sequences.
    pub fn seqs(&self) -> &[StateSequence] {
        &self.seqs
    }

    /// The latent states' encoder, if there are latent states.
    pub fn encoder(&self) -> Option<&Encoder> {
        self.encoder.as_ref()
    }

    /// Parameters of the model itself (θ without the encoder).
    pub fn n_model_params(&self) -> usize {
        self.dims.len()
    }

    /// Trainable parameters: the model's, then the encoder's.
    pub fn n_params(&self) -> usize {
        self.n_model_params() + self.encoder.as_ref().map_or(0, Encoder::n_weights)
    }

    /// The encoder's weights in θ.
    pub fn encoder_weights<'a>(&self, theta: &'a [f64]) -> &'a [f64] {
        &theta[self.n_model_params()..]
    }

    /// `Δt·S/σ_x` per state: the runtime increment's scale in normalised
    /// units.
    fn delta(&self) -> Vec<f64> {
        let nx = self.shape.nx;
        let nu = self.shape.nu;
        let f = &self.fixed;
        (0..nx)
            .map(|i| self.dt * f[2 * nx + 2 * nu + i] / f[nx + i])
            .collect()
    }

    /// The runtime trainable parameters (`W₁ b₁ W₂ b₂ L`, the tail of the
    /// runtime layout) of an explicit model.
    fn runtime_tail(&self, ex: &Explicit) -> Vec<f64> {
        let dynnet::StateSpaceShape { nx, nu, h, .. } = self.shape;
        let delta = self.delta();
        let inv = self.inverse_perm();
        let mut t = Vec::with_capacity(h * (nx + nu) + h + nx * h + nx + nx * (nx + nu));
        for j in 0..h {
            t.extend((0..nx).map(|i| ex.w1[(j, inv[i])]));
            t.extend((0..nu).map(|l| ex.u1[(j, l)]));
        }
        t.extend(ex.b1.iter());
        for i in 0..nx {
            t.extend((0..h).map(|j| ex.bz[(inv[i], j)] / delta[i]));
        }
        t.extend((0..nx).map(|i| ex.b[inv[i]] / delta[i]));
        for i in 0..nx {
            let k = inv[i];
            t.extend((0..nx).map(|i2| {
                let eye = if i2 == i { 1.0 } else { 0.0 };
                (ex.a[(k, inv[i2])] - eye) / delta[i]
            }));
            t.extend((0..nu).map(|l| ex.bu[(k, l)] / delta[i]));
        }
        t
    }

    /// The gradient with respect to the explicit model of a gradient `g`
    /// with respect to the runtime tail ([`StateProblem::runtime_tail`]).
    fn explicit_grad(&self, g: &[f64]) -> Explicit {
        let dynnet::StateSpaceShape { nx, nu, h, .. } = self.shape;
        let delta = self.delta();
        let inv = self.inverse_perm();
        let mut gx = Explicit::zeros(&self.dims);
        let ni = nx + nu;
        for j in 0..h {
            for i in 0..nx {
                gx.w1[(j, inv[i])] = g[j * ni + i];
            }
            for l in 0..nu {
                gx.u1[(j, l)] = g[j * ni + nx + l];
            }
        }
        let mut it = h * ni;
        for j in 0..h {
            gx.b1[j] = g[it + j];
        }
        it += h;
        for i in 0..nx {
            for j in 0..h {
                gx.bz[(inv[i], j)] = g[it + i * h + j] / delta[i];
            }
        }
        it += nx * h;
        for i in 0..nx {
            gx.b[inv[i]] = g[it + i] / delta[i];
        }
        it += nx;
        for i in 0..nx {
            for i2 in 0..nx {
                gx.a[(inv[i], inv[i2])] = g[it + i * ni + i2] / delta[i];
            }
            for l in 0..nu {
                gx.bu[(inv[i], l)] = g[it + i * ni + nx + l] / delta[i];
            }
        }
        gx
    }

    /// `inv[i]`: the parametrisation's index of runtime state `i`.
    fn inverse_perm(&self) -> Vec<usize> {
        let mut inv = vec![0; self.perm.len()];
        for (k, &i) in self.perm.iter().enumerate() {
            inv[i] = k;
        }
        inv
    }

    /// The runtime parameter vector for θ (`None` where θ has no finite
    /// model).
    pub fn runtime(&self, theta: &[f64]) -> Option<Vec<f64>> {
        let mut p = self.fixed.clone();
        let (ex, _) = self.dims.explicit(&theta[..self.n_model_params()])?;
        p.extend(self.runtime_tail(&ex));
        Some(p)
    }

    /// The runtime model for θ, or `None` when θ has no model dynnet
    /// accepts (a trial point of the line search can be far out).
    pub fn model(&self, theta: &[f64]) -> Option<Box<HostStateSpace>> {
        let p = self.runtime(theta)?;
        HostStateSpace::from_flat(self.shape, self.dt, &p)
            .ok()
            .map(Box::new)
    }

    /// Window start indices of a sequence of length `n`: windows of the
    /// current stage's length, overlapping by half.
    fn windows(&self, n: usize) -> Vec<(usize, usize)> {
        let w = self.window.samples(self.dt, n).min(n).max(2);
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

    fn tasks(&self) -> Vec<(usize, usize, usize)> {
        self.seqs
            .iter()
            .enumerate()
            .flat_map(|(i, s)| {
                self.windows(s.x.len())
                    .into_iter()
                    .map(move |(a, b)| (i, a, b))
            })
            .collect()
    }

    fn total(&self, tasks: &[(usize, usize, usize)]) -> f64 {
        tasks
            .iter()
            .map(|(_, a, b)| (b - a - 1) as f64)
            .sum::<f64>()
            * self.n_meas as f64
    }

    /// Cost `½·mean(((x̂ − x)/σ_x)²)` over all windows, measured states and
    /// predicted samples.
    pub fn cost(&self, theta: &[f64]) -> f64 {
        self.cost_grad_impl(theta, false).0
    }

    /// Cost and exact gradient.
    pub fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        self.cost_grad_impl(theta, true)
    }

    fn cost_grad_impl(&self, theta: &[f64], grad: bool) -> (f64, Vec<f64>) {
        let n_model = self.n_model_params();
        let infinite = || {
            let n = if grad { theta.len() } else { 0 };
            (f64::INFINITY, vec![0.0; n])
        };
        let Some((ex, cache)) = self.dims.explicit(&theta[..n_model]) else {
            return infinite();
        };
        let tail = self.runtime_tail(&ex);
        let mut p = self.fixed.clone();
        p.extend(&tail);
        let Ok(proto) = HostStateSpace::from_flat(self.shape, self.dt, &p) else {
            return infinite();
        };
        let proto = Box::new(proto);
        let tasks = self.tasks();
        let total = self.total(&tasks);
        let n_enc = theta.len() - n_model;
        let n_grad = tail.len() + n_enc;
        // One task per window (not per sequence): balanced on any core
        // count, and deterministic (summed in a fixed order).
        let chunk = tasks.len().div_ceil(8).max(1);
        let parts: Vec<(f64, Vec<f64>)> = tasks
            .par_chunks(chunk)
            .map(|ts| {
                let mut model = proto.clone();
                let mut g = vec![0.0; if grad { n_grad } else { 0 }];
                // The thread's scratch buffers, kept from call to call (no
                // allocation and no fresh pages per evaluation); every
                // value in them is written before it is read.
                let sse = SCRATCH.with(|cell| {
                    let mut buf = cell.take();
                    let run = Windows {
                        enc_w: self.encoder_weights(theta),
                        tasks: ts,
                        total,
                    };
                    let sse =
                        self.run_windows(&run, &tail, &mut model, &mut g, &mut buf, self.wide);
                    if grad {
                        buf.flush(&mut g, self.shape.h, self.shape.nx + self.shape.nu);
                    }
                    cell.set(buf);
                    sse
                });
                (sse, g)
            })
            .collect();
        let mut g = vec![0.0; if grad { n_grad } else { 0 }];
        let mut j = 0.0;
        for (c, gs) in &parts {
            j += c;
            for (a, b) in g.iter_mut().zip(gs) {
                *a += b;
            }
        }
        let c = 0.5 * j / total;
        if !grad {
            return (c, vec![]);
        }
        let gx = self.explicit_grad(&g[..tail.len()]);
        let mut out = self.dims.pullback(&cache, &gx);
        out.extend_from_slice(&g[tail.len()..]);
        (c, out)
    }

    /// Runs a task's windows, with the AVX2 kernel if `wide`. Both
    /// kernels are this code compiled twice: AVX2 only widens the vectors
    /// (no fused multiply-add, every value computed in the same order), so
    /// the result has the same bits on any x86-64, as the tests check.
    fn run_windows(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
        wide: bool,
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if wide && wide_available() {
            // SAFETY: the CPU has AVX2, checked on the line above.
            #[allow(unsafe_code)]
            let sse = unsafe { self.run_windows_avx2(w, tail, model, g, buf) };
            return sse;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = wide;
        self.run_windows_plain(w, tail, model, g, buf)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_windows_avx2(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        self.run_windows_plain(w, tail, model, g, buf)
    }

    #[inline(always)]
    fn run_windows_plain(
        &self,
        w: &Windows,
        tail: &[f64],
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        let mut sse = 0.0;
        for &(i, a, b) in w.tasks {
            sse += self.window(w, tail, model, &self.seqs[i], a, b, g, buf);
        }
        sse
    }

    /// The seeded initial θ: the linear one-step least-squares model of
    /// the measured states (made stable if it is not), the latent states
    /// a slow decay moved a little by the inputs, a random hidden layer
    /// (`W₁ ~ N(0, 1/(nx + nu))`) with a small output, the encoder zero.
    pub fn init(&self, seed: u64) -> Vec<f64> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut normal = || crate::identify::normal(&mut rng);
        let (n, q, m) = (self.dims.n, self.dims.q, self.dims.m);
        let lin = init::linear(self);
        let fan = ((self.shape.nx + m) as f64).sqrt();
        let w1 = DMatrix::from_fn(q, n, |_, _| normal() / fan);
        let u1 = DMatrix::from_fn(q, m, |_, _| normal() / fan);
        let bz = DMatrix::from_fn(n, q, |_, _| 0.1 * normal() / (q as f64).sqrt());
        let mut bu = lin.bu.clone();
        // Latent states (stable, not measured): inputs move them.
        for k in 0..n {
            if self.perm[k] >= self.n_meas {
                for l in 0..m {
                    bu[(k, l)] = 0.1 * normal() * self.dims.delta[k];
                }
            }
        }
        let mut t = self.dims.start(
            &lin.a,
            (&bu, &lin.b),
            (&w1, &u1, &bz),
            (&lin.cp, &lin.dp, &lin.ep),
        );
        t.extend(std::iter::repeat_n(0.0, self.n_params() - t.len()));
        t
    }
}

/// The state-space model trains through the one trainer, one stage per
/// window length of its schedule (e.g. 6 s → 30 s → whole sequence), each
/// starting from the previous stage's result.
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
        self.schedule.len()
    }
    fn set_stage(&mut self, stage: usize) {
        if let Some(w) = self.schedule.get(stage) {
            self.window = *w;
        }
    }
    fn stage_label(&self, stage: usize) -> String {
        self.schedule
            .get(stage)
            .map_or_else(String::new, |w| w.label())
    }
}

mod bptt;
pub mod encoder;
mod init;
pub mod stable;
use bptt::Buffers;
pub use encoder::Encoder;

thread_local! {
    /// Each thread's [`Buffers`] for [`StateProblem::window`].
    static SCRATCH: std::cell::Cell<Buffers> = std::cell::Cell::new(Buffers::default());
}
#[cfg(test)]
mod tests;
