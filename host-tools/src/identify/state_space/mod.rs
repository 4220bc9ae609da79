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

/// What a state-space model is made of, besides the data.
#[derive(Clone, Debug)]
pub struct Spec {
    /// The width of the hidden layer (one layer of neurons).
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

    /// The runtime model's dimensions and activation (the same for every
    /// θ).
    pub fn shape(&self) -> dynnet::StateSpaceShape {
        self.shape
    }

    /// The data's sample time, which is the model's step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// The sequences the cost runs over (the training data, or the
    /// validation data of [`StateProblem::on`]).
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
mod cost;
pub mod encoder;
mod init;
mod runtime;
pub mod stable;
pub use crate::identify::window::Window;
use bptt::Buffers;
use cost::Windows;
pub use encoder::Encoder;

#[cfg(test)]
mod tests;
