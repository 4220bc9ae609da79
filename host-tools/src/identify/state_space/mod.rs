//! Training of the recurrent state-space model: free-run
//! simulation error over windows that start from the measured state, with
//! the exact gradient by back-propagation through time. The forward pass is
//! dynnet's `StateSpace::step_hidden` in f64; the backward pass is in
//! `bptt`.
//!
//! `x(k+1) = x(k) + Δt·S⊙(W₂·F(W₁·[x̂; û] + b₁) + b₂)` (`F`: tanh or the
//! fast rational tanh, whose exact derivative the step reports); the trainable
//! parameters θ are `W₁ b₁ W₂ b₂` (the tail of the runtime layout), the
//! normalisation and the per-state scale `S` (the standard deviation of the
//! one-step change per second, from the training data) are fixed.
//!
//! With latent states ([`StateProblem::set_latent`], `--states N`) the
//! state is `[measured; latent]`: the error is the measured states' only,
//! and a window starts its latent states from the [`encoder`] (trained in
//! θ after the model's parameters).

use rand::SeedableRng;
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
    /// Inputs per sample.
    pub nu: usize,
    /// Hidden neurons (first layer).
    pub h: usize,
    /// Neurons of the second hidden layer (0: one layer). Set before
    /// [`StateProblem::init`].
    pub h2: usize,
    /// Outputs: the leading states.
    pub n_out: usize,
    /// Activation of the hidden layers (tanh or the fast rational tanh).
    pub activation: dynnet::Activation,
    /// Sample time, s.
    pub dt: f64,
    /// `μ_x σ_x μ_u σ_u S`, the fixed head of the runtime parameters.
    pub fixed: Vec<f64>,
    /// The training sequences (inputs and measured states).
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
    /// Per hold run, the factor on [`StateProblem::bounds`] (missing: 1):
    /// the random-input runs are held to the check's looser bound.
    pub hold_scale: Vec<f64>,
    /// Run the windows through the kernel compiled for AVX2 (set by
    /// [`StateProblem::new`] when the CPU has it; the same bits as
    /// without, only faster).
    pub wide: bool,
    /// Measured states (the first `n_meas` of `nx`; the rest are latent).
    pub n_meas: usize,
    /// The latent states' encoder (`None`: every state is measured).
    pub encoder: Option<Encoder>,
    /// A validation problem's guard: each measured state's cost
    /// ([`StateProblem::state_costs`]) may not exceed these, or
    /// [`StateProblem::cost`] is +∞ (so that the trainer's choice of the
    /// best validation iterate never makes any output worse than they
    /// say).
    pub guard: Option<Vec<f64>>,
    /// Per measured state, the weight of its error in the cost (empty:
    /// all 1). [`StateProblem::state_costs`] and the guard stay unweighted.
    pub weights: Vec<f64>,
    /// The run-away test of [`StateProblem::runs_away`] (`None`: none).
    pub run_away: Option<RunAway>,
    /// A pull towards a reference model (`None`: none): the cost adds
    /// `k·Σ(θᵢ − θ₀ᵢ)²` over the model's parameters (not the encoder's).
    pub anchor: Option<Anchor>,
}

/// The reference of [`StateProblem::anchor`].
#[derive(Clone, Debug)]
pub struct Anchor {
    /// The reference model's parameters (the first `theta0.len()` of θ).
    pub theta0: Vec<f64>,
    /// The penalty's weight.
    pub k: f64,
}

/// The states whose costs `per` exceed `limit`'s (beyond rounding).
pub fn worse_than(per: &[f64], limit: &[f64]) -> Vec<usize> {
    (0..per.len().min(limit.len()))
        .filter(|&q| per[q] > limit[q] * (1.0 + 1e-12))
        .collect()
}

/// What [`StateProblem::runs_away`] tests: free runs from rest under
/// random piecewise-constant input ([`crate::evaluate::random_inputs`],
/// seeds [`crate::evaluate::REPAIR_SEEDS`]: not the boundedness check's),
/// against the check's random-input bound.
#[derive(Clone, Debug)]
pub struct RunAway {
    /// Per input, the training inputs' quantiles.
    pub levels: Vec<Vec<f64>>,
    /// Per output, the bound ([`crate::evaluate::RANDOM_BOUND`]× the
    /// largest training |output|).
    pub bound: Vec<f64>,
    /// The measured states at rest (latent states start at 0).
    pub rest: Vec<f64>,
    /// Length of each run, s.
    pub seconds: f64,
}

/// The windows one task runs: `(sequence, start, end)`, sequences past
/// the data being hold runs.
struct Windows<'a> {
    theta: &'a [f64],
    /// The encoder's weights (the tail of θ; empty without latent states).
    enc_w: &'a [f64],
    /// Also sum each measured state's error ([`Buffers::per_state`]).
    per_state: bool,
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

impl StateProblem {
    /// Runs a task's windows, with the AVX2 kernel if `wide`. Both
    /// kernels are this code compiled twice: AVX2 only widens the vectors
    /// (no fused multiply-add, every value computed in the same order), so
    /// the result has the same bits on any x86-64, as the tests check.
    fn run_windows(
        &self,
        w: &Windows,
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
        wide: bool,
    ) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if wide && wide_available() {
            // SAFETY: the CPU has AVX2, checked on the line above.
            #[allow(unsafe_code)]
            let sse = unsafe { self.run_windows_avx2(w, model, g, buf) };
            return sse;
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = wide;
        self.run_windows_plain(w, model, g, buf)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn run_windows_avx2(
        &self,
        w: &Windows,
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        self.run_windows_plain(w, model, g, buf)
    }

    #[inline(always)]
    fn run_windows_plain(
        &self,
        w: &Windows,
        model: &mut HostStateSpace,
        g: &mut [f64],
        buf: &mut Buffers,
    ) -> f64 {
        let n_data = self.seqs.len();
        let mut sse = 0.0;
        for &(i, a, b) in w.tasks {
            let (seq, hinge) = if i < n_data {
                (&self.seqs[i], None)
            } else {
                let j = i - n_data;
                (
                    &self.holds[j],
                    Some(self.hold_scale.get(j).copied().unwrap_or(1.0)),
                )
            };
            sse += self.window(w, model, seq, a, b, hinge, g, buf);
        }
        sse
    }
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
            hold_scale: vec![],
            wide: wide_available(),
            n_meas: nx,
            encoder: None,
            guard: None,
            weights: vec![],
            run_away: None,
            anchor: None,
        }
    }

    /// Adds `n` latent states (after the measured ones), each window
    /// starting them from the encoder of `past` samples (measured states
    /// at `rest` and zero input: latent states zero). Their normalisation
    /// is fixed: mean 0, σ 1, and a scale `S` that gives them the measured
    /// states' mean speed (`S/σ`). Call before [`StateProblem::add_holds`].
    pub fn set_latent(&mut self, n: usize, past: usize, rest: &[f64]) {
        if n == 0 {
            return;
        }
        let (m, nu) = (self.n_meas, self.nu);
        let f = &self.fixed;
        let (xm, xs) = (&f[..m], &f[m..2 * m]);
        let (um, us) = (&f[2 * m..2 * m + nu], &f[2 * m + nu..2 * m + 2 * nu]);
        let ds = &f[2 * m + 2 * nu..3 * m + 2 * nu];
        let speed = (0..m).map(|q| ds[q] / xs[q]).sum::<f64>() / m.max(1) as f64;
        let mut fixed = Vec::with_capacity(f.len() + 3 * n);
        fixed.extend(xm);
        fixed.extend(std::iter::repeat_n(0.0, n));
        fixed.extend(xs);
        fixed.extend(std::iter::repeat_n(1.0, n));
        fixed.extend(um);
        fixed.extend(us);
        fixed.extend(ds);
        fixed.extend(std::iter::repeat_n(speed, n));
        self.fixed = fixed;
        self.nx = m + n;
        self.encoder = Some(Encoder {
            latent: n,
            past: past.max(1),
            n_meas: m,
            nu,
            rest: rest[..m].to_vec(),
            inv_xs: vec![],
            inv_us: vec![],
        });
        self.sync_encoder();
    }

    /// Sets the fixed normalisation (e.g. the training problem's, for a
    /// validation problem) and the encoder's with it.
    pub fn set_fixed(&mut self, fixed: Vec<f64>) {
        self.fixed = fixed;
        self.sync_encoder();
    }

    fn sync_encoder(&mut self) {
        let (m, nx, nu) = (self.n_meas, self.nx, self.nu);
        let inv_xs = self.fixed[nx..nx + m].iter().map(|s| 1.0 / s).collect();
        let inv_us = self.fixed[2 * nx + nu..2 * nx + 2 * nu]
            .iter()
            .map(|s| 1.0 / s)
            .collect();
        if let Some(e) = self.encoder.as_mut() {
            e.inv_xs = inv_xs;
            e.inv_us = inv_us;
        }
    }

    /// Parameters of the model itself (θ without the encoder).
    pub(crate) fn n_model_params(&self) -> usize {
        self.shape().param_count() - self.fixed.len()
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
    /// holds them), and under random piecewise-constant inputs drawn as the
    /// training inputs (seeds [`crate::evaluate::REPAIR_SEEDS`], not the
    /// check's), each state penalised beyond `fraction` of the bound
    /// that check enforces (3× the state's largest training magnitude, the
    /// random runs [`crate::evaluate::RANDOM_BOUND`]×), so the penalty acts
    /// before a model fails it. Without `random`, only the constant holds.
    pub fn add_holds(&mut self, rest: &[f64], seconds: f64, fraction: f64, random: bool) {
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
                for i in 0..self.n_meas {
                    lo_x[i] = lo_x[i].min(x[i]);
                    hi_x[i] = hi_x[i].max(x[i]);
                }
            }
        }
        let steps = ((seconds / self.dt).round() as usize).max(2);
        let m = self.n_meas;
        self.bounds = (0..nx)
            .map(|i| {
                // Latent states (σ 1): beyond 10σ.
                let b = if i < m {
                    fraction * 3.0 * lo_x[i].abs().max(hi_x[i].abs()).max(1e-9)
                } else {
                    fraction * 30.0
                };
                (-b, b)
            })
            .collect();
        let levels = crate::evaluate::input_levels(self.seqs.iter().flat_map(|s| s.u.clone()));
        let seeds: &[u64] = if random {
            &crate::evaluate::REPAIR_SEEDS
        } else {
            &[]
        };
        let random = seeds
            .iter()
            .map(|&seed| crate::evaluate::random_inputs(&levels, &[], steps, self.dt, seed));
        self.hold_scale = [1.0; 3]
            .into_iter()
            .chain(seeds.iter().map(|_| crate::evaluate::RANDOM_BOUND / 3.0))
            .collect();
        self.holds = [vec![0.0; nu], hi_u, lo_u]
            .into_iter()
            .map(|u| vec![u; steps])
            .chain(random)
            .map(|u| StateSequence {
                u,
                x: vec![rest.to_vec()],
            })
            .collect();
    }

    /// Trainable parameters: the model's, then the encoder's.
    pub fn n_params(&self) -> usize {
        self.n_model_params() + self.encoder.as_ref().map_or(0, Encoder::n_weights)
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
        let mut normal = || crate::identify::normal(&mut rng);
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
        // The encoder from zero: latent states start at zero until the
        // gradient (λ_latent·pᵀ) moves it.
        t.extend(std::iter::repeat_n(0.0, self.n_params() - t.len()));
        t
    }

    /// θ for this problem (with latent states) from `theta0`, the θ of
    /// the same model trained without them: its measured states' dynamics
    /// exactly (the latent states' columns of `W₁` zero, so that they do
    /// not feed back yet), the latent states' rows of `W₂` small and
    /// seeded (so that they move and the gradient reaches their columns),
    /// the encoder zero. Training from here starts at the model without
    /// latent states.
    pub fn warm_start(&self, theta0: &[f64], seed: u64) -> Vec<f64> {
        let (m, nx, nu, h, h2) = (self.n_meas, self.nx, self.nu, self.h, self.h2);
        let last = self.last();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut t = Vec::with_capacity(self.n_params());
        let (w1, rest) = theta0.split_at(h * (m + nu));
        for row in w1.chunks_exact(m + nu) {
            t.extend(&row[..m]);
            t.extend(std::iter::repeat_n(0.0, nx - m));
            t.extend(&row[m..]);
        }
        let (mid, rest) = rest.split_at(h + h2 * h + h2);
        t.extend(mid);
        let (w2, b2) = rest.split_at(m * last);
        t.extend(w2);
        for _ in 0..(nx - m) * last {
            t.push(0.1 * crate::identify::normal(&mut rng) / (last as f64).sqrt());
        }
        t.extend(&b2[..m]);
        t.extend(std::iter::repeat_n(0.0, nx - m));
        t.extend(std::iter::repeat_n(0.0, self.n_params() - t.len()));
        t
    }

    /// The encoder's weights in θ.
    pub fn encoder_weights<'a>(&self, theta: &'a [f64]) -> &'a [f64] {
        &theta[self.n_model_params()..]
    }

    /// The runtime parameter vector for θ.
    pub fn runtime(&self, theta: &[f64]) -> Vec<f64> {
        let mut p = self.fixed.clone();
        p.extend_from_slice(&theta[..self.n_model_params()]);
        p
    }

    /// The runtime model for θ, or `None` when a parameter is outside what
    /// dynnet accepts (a trial point of the line search can be).
    pub fn model(&self, theta: &[f64]) -> Option<Box<HostStateSpace>> {
        HostStateSpace::from_flat(self.shape(), self.dt, &self.runtime(theta))
            .ok()
            .map(Box::new)
    }

    /// Whether the model at θ, as its file will hold it (parameters and
    /// sample time rounded to f32), leaves [`RunAway::bound`] in a free run
    /// from rest under any of the [`RunAway`] test's random inputs (false
    /// without a test).
    pub fn runs_away(&self, theta: &[f64]) -> bool {
        let Some(c) = &self.run_away else {
            return false;
        };
        let p: Vec<f64> = self
            .runtime(theta)
            .iter()
            .map(|v| *v as f32 as f64)
            .collect();
        let dt = self.dt as f32 as f64;
        let Ok(m) = HostStateSpace::from_flat(self.shape(), dt, &p) else {
            return true;
        };
        let mut m = Box::new(m);
        let steps = ((c.seconds / dt).round() as usize).max(10);
        let mut x0 = c.rest.clone();
        x0.resize(self.nx, 0.0);
        let mut y = vec![0.0; self.n_out];
        crate::evaluate::REPAIR_SEEDS.iter().any(|&seed| {
            let u = crate::evaluate::random_inputs(&c.levels, &[], steps, dt, seed);
            m.set_state(&x0).is_err()
                || u.iter().any(|uk| {
                    m.step(uk, &mut y).is_err()
                        || y.iter().zip(&c.bound).any(|(v, b)| !(v.abs() <= *b))
                })
        })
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
            * self.n_meas as f64
    }

    /// Cost `½·mean(((x̂ − x)/σ_x)²)` over all windows, states and samples
    /// (+∞ where a [`StateProblem::guard`] is exceeded).
    pub fn cost(&self, theta: &[f64]) -> f64 {
        match &self.guard {
            None => self.cost_grad_impl(theta, false, false).0,
            Some(_) => {
                let (c, per) = self.cost_and_states(theta);
                if self.over_guard(&per).is_empty() {
                    c
                } else {
                    f64::INFINITY
                }
            }
        }
    }

    /// The measured states whose costs `per` (as
    /// [`StateProblem::state_costs`] gives them) exceed the
    /// [`StateProblem::guard`] (none without one).
    pub fn over_guard(&self, per: &[f64]) -> Vec<usize> {
        worse_than(per, self.guard.as_deref().unwrap_or_default())
    }

    /// Each measured state's part of [`StateProblem::cost`] (they add up to
    /// it, but for rounding).
    pub fn state_costs(&self, theta: &[f64]) -> Vec<f64> {
        self.cost_and_states(theta).1
    }

    fn cost_and_states(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        let (c, per) = self.cost_grad_impl(theta, false, true);
        let total = self.total();
        (c, per.iter().map(|e| 0.5 * e / total).collect())
    }

    /// Cost and exact gradient.
    pub fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        self.cost_grad_impl(theta, true, false)
    }

    /// Cost, and the gradient (if `grad`) or each measured state's summed
    /// squared error (if `per_state`; else empty).
    fn cost_grad_impl(&self, theta: &[f64], grad: bool, per_state: bool) -> (f64, Vec<f64>) {
        // Outside the valid region: +∞, and the line search backs off.
        let Some(proto) = self.model(theta) else {
            let n = if grad {
                theta.len()
            } else if per_state {
                self.n_meas
            } else {
                0
            };
            return (f64::INFINITY, vec![f64::INFINITY * (!grad as u8 as f64); n]);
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
                // The thread's scratch buffers, kept from call to call (no
                // allocation and no fresh pages per evaluation); every
                // value in them is written before it is read.
                let sse = SCRATCH.with(|cell| {
                    let mut buf = cell.take();
                    if per_state {
                        buf.per_state.clear();
                        buf.per_state.resize(self.n_meas, 0.0);
                    }
                    let run = Windows {
                        theta,
                        enc_w: self.encoder_weights(theta),
                        per_state,
                        tasks: ts,
                        total,
                    };
                    let sse = self.run_windows(&run, &mut model, &mut g, &mut buf, self.wide);
                    if grad {
                        buf.flush(&mut g, self.h, self.nx + self.nu);
                    }
                    if per_state {
                        g = buf.per_state.clone();
                    }
                    cell.set(buf);
                    sse
                });
                (sse, g)
            })
            .collect();
        let n = if grad {
            theta.len()
        } else if per_state {
            self.n_meas
        } else {
            0
        };
        let mut g = vec![0.0; n];
        let mut j = 0.0;
        for (c, gs) in &parts {
            j += c;
            for (a, b) in g.iter_mut().zip(gs) {
                *a += b;
            }
        }
        let mut c = 0.5 * j / total;
        if let Some(a) = &self.anchor {
            let mut pen = 0.0;
            for (i, (t, t0)) in theta.iter().zip(&a.theta0).enumerate() {
                let d = t - t0;
                pen += d * d;
                if grad {
                    g[i] += 2.0 * a.k * d;
                }
            }
            c += a.k * pen;
        }
        (c, g)
    }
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
    fn acceptable(&self, theta: &[f64]) -> bool {
        !self.runs_away(theta)
    }
    fn stage_label(&self, stage: usize) -> String {
        match self.schedule.get(stage) {
            Some(w) if *w < 1e9 => format!("{} s windows", crate::data::sequences::short(*w)),
            _ => "whole-sequence windows".into(),
        }
    }
}

mod bptt;
pub mod encoder;
use bptt::Buffers;
pub use encoder::Encoder;

thread_local! {
    /// Each thread's [`Buffers`] for [`StateProblem::window`].
    static SCRATCH: std::cell::Cell<Buffers> = std::cell::Cell::new(Buffers::default());
}
#[cfg(test)]
mod tests;
