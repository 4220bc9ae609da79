//! Identification of the dynamic network (`docs/model.md` §6): the cost of a free
//! run from rest, its exact gradient by back-propagation through time
//! through the filters, the rest initialisation and the stable
//! parametrisation, and the mapping between trainable and runtime
//! parameters.
//!
//! The forward pass is dynnet's own (`Network::step_traced` in f64); this
//! module only adds the backward pass (`bptt`).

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

pub use crate::data::sequences::Sequence;

/// Mean and standard deviation of inputs and outputs (training data only).
#[derive(Clone, Debug, serde::Serialize)]
pub struct Norm {
    /// Per input, the mean over the training data, in its physical
    /// unit.
    pub in_mean: Vec<f64>,
    /// Input standard deviations.
    pub in_std: Vec<f64>,
    /// Per output, the mean over the training data, in its physical
    /// unit.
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
    /// The network to identify: inputs, layers and their shapes.
    pub arch: Arch,
    /// Means and standard deviations that map the data to normalised
    /// units.
    pub norm: Norm,
    /// The training sequences.
    pub seqs: Vec<Sequence>,
    /// Samples at the start of each sequence excluded from the cost.
    pub burn_in: usize,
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
        let mut normal = || crate::identify::normal(&mut rng);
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

mod bptt;
#[cfg(test)]
mod tests;
