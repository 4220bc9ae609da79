//! Training of the recurrent state-space model (issue #8): free-run
//! simulation error over windows that start from the measured state, with
//! the exact gradient by back-propagation through time. The forward pass is
//! dynnet's `StateSpace::step_hidden` in f64.
//!
//! `x(k+1) = x(k) + Δt·S⊙(W₂·tanh(W₁·[x̂; û] + b₁) + b₂)`; the trainable
//! parameters θ are `W₁ b₁ W₂ b₂` (the tail of the runtime layout), the
//! normalisation and the per-state scale `S` (the standard deviation of the
//! one-step change per second, from the training data) are fixed.

use dynnet::StateSpace;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Host capacity: up to 8 states, 8 inputs, 64 hidden neurons.
pub type HostStateSpace = StateSpace<f64, 8, 8, 64>;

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
    /// Hidden neurons.
    pub h: usize,
    /// Outputs.
    pub n_out: usize,
    /// Sample time, s.
    pub dt: f64,
    /// `μ_x σ_x μ_u σ_u S`, the fixed head of the runtime parameters.
    pub fixed: Vec<f64>,
    /// Sequences.
    pub seqs: Vec<StateSequence>,
    /// Window length in samples (the whole sequence if longer).
    pub window: usize,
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
            n_out,
            dt,
            fixed,
            seqs,
            window,
        }
    }

    /// Trainable parameters.
    pub fn n_params(&self) -> usize {
        self.h * (self.nx + self.nu) + self.h + self.nx * self.h + self.nx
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
        for _ in 0..self.nx * self.h {
            t.push(0.1 * normal() / (self.h as f64).sqrt());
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

    /// The runtime model for θ.
    pub fn model(&self, theta: &[f64]) -> Box<HostStateSpace> {
        Box::new(
            HostStateSpace::from_flat(
                self.nx,
                self.nu,
                self.h,
                self.n_out,
                self.dt,
                &self.runtime(theta),
            )
            .expect("a validated state-space shape"),
        )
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
        let total = self.total();
        let parts: Vec<(f64, Vec<f64>)> = self
            .seqs
            .par_iter()
            .map(|s| self.seq(theta, s, total, grad))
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

    fn seq(&self, theta: &[f64], s: &StateSequence, total: f64, grad: bool) -> (f64, Vec<f64>) {
        let (nx, nu, h) = (self.nx, self.nu, self.h);
        let xs = &self.fixed[nx..2 * nx];
        let xm = &self.fixed[..nx];
        let um = &self.fixed[2 * nx..2 * nx + nu];
        let us = &self.fixed[2 * nx + nu..2 * nx + 2 * nu];
        let sc = &self.fixed[2 * nx + 2 * nu..3 * nx + 2 * nu];
        let (o_w1, o_b1) = (0, h * (nx + nu));
        let o_w2 = o_b1 + h;
        let o_b2 = o_w2 + nx * h;
        let mut model = self.model(theta);
        let mut y = vec![0.0; self.n_out];
        let mut hid = [0.0f64; 64];
        let mut sse = 0.0;
        let mut g = vec![0.0; if grad { theta.len() } else { 0 }];
        for (a, b) in self.windows(s.x.len()) {
            let len = b - a;
            let _ = model.set_state(&s.x[a]);
            let mut states = Vec::with_capacity(len);
            let mut hids = Vec::with_capacity(len);
            for k in a..b {
                states.push(model.state().to_vec());
                if k + 1 < b {
                    let _ = model.step_hidden(&s.u[k], &mut y, &mut hid);
                    hids.push(hid[..h].to_vec());
                }
            }
            for (i, k) in (a + 1..b).enumerate() {
                for q in 0..nx {
                    let e = (states[i + 1][q] - s.x[k][q]) / xs[q];
                    sse += e * e;
                }
            }
            if !grad {
                continue;
            }
            // Back-propagation through time over the window.
            let mut lam = vec![0.0; nx];
            for i in (0..len - 1).rev() {
                // Adjoint of x̂(i+1): its own error plus what flows back.
                let k = a + i + 1;
                for q in 0..nx {
                    lam[q] += (states[i + 1][q] - s.x[k][q]) / (xs[q] * xs[q] * total);
                }
                let hk = &hids[i];
                let xn: Vec<f64> = (0..nx).map(|q| (states[i][q] - xm[q]) / xs[q]).collect();
                let un: Vec<f64> = (0..nu)
                    .map(|q| ((s.u[a + i][q] - um[q]) / us[q]).clamp(-1e3, 1e3))
                    .collect();
                let dd: Vec<f64> = (0..nx).map(|q| self.dt * sc[q] * lam[q]).collect();
                let mut da = vec![0.0; h];
                for q in 0..nx {
                    g[o_b2 + q] += dd[q];
                    for j in 0..h {
                        g[o_w2 + q * h + j] += dd[q] * hk[j];
                        da[j] += theta[o_w2 + q * h + j] * dd[q];
                    }
                }
                for j in 0..h {
                    da[j] *= 1.0 - hk[j] * hk[j];
                    g[o_b1 + j] += da[j];
                    let row = o_w1 + j * (nx + nu);
                    for q in 0..nx {
                        g[row + q] += da[j] * xn[q];
                    }
                    for q in 0..nu {
                        g[row + nx + q] += da[j] * un[q];
                    }
                }
                // x̂(i+1) = x̂(i) + …: pass the adjoint to x̂(i).
                let mut back = lam.clone();
                for j in 0..h {
                    let row = o_w1 + j * (nx + nu);
                    for q in 0..nx {
                        back[q] += theta[row + q] * da[j] / xs[q];
                    }
                }
                lam = back;
            }
        }
        (sse, g)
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
        for window in [10, 35, 1000] {
            let pr = StateProblem::new(seqs.clone(), 5, 2, 0.1, window);
            let mut theta = pr.init(3);
            for t in theta.iter_mut() {
                *t += rng.random_range(-0.2..0.2);
            }
            let (_, g) = pr.cost_grad(&theta);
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
                "window {window}: worst relative error {worst:e}"
            );
        }
    }
}

/// Trains with BFGS over a growing window schedule (e.g. 6 s → 30 s →
/// whole sequence): each stage starts from the previous stage's result.
/// Returns θ and the cost per iteration.
pub fn train(
    pr: &mut StateProblem,
    windows_s: &[f64],
    iters_per_stage: usize,
    seed: u64,
    time_limit: f64,
) -> (Vec<f64>, Vec<f64>) {
    use crate::bfgs::{Method, Settings, State};
    let start = std::time::Instant::now();
    let mut theta = pr.init(seed);
    let mut costs = vec![];
    for &w in windows_s {
        pr.window = ((w / pr.dt).round() as usize).max(2);
        let s = Settings {
            max_iters: iters_per_stage,
            ..Default::default()
        };
        let mut f = |t: &[f64]| pr.cost_grad(t);
        let mut st = State::new(&mut f, theta.clone(), Method::Bfgs);
        while start.elapsed().as_secs_f64() < time_limit {
            if st.step(&mut f, &s).is_some() {
                break;
            }
            costs.push(st.f);
        }
        theta = st.x.clone();
    }
    (theta, costs)
}

#[cfg(test)]
mod experiment {
    use super::*;
    use crate::pipeline::{load_sequences, CurrentMode};

    /// `cargo test --release -p host-tools --lib ss_experiment -- --ignored --nocapture`
    /// after `rovnet demo --out /tmp/dfinal`: FIT of a state-space model.
    #[test]
    #[ignore]
    fn ss_experiment() {
        let d = std::path::Path::new("/tmp/dfinal/data");
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let load = |files: &[&str]| {
            let paths: Vec<_> = files.iter().map(|f| d.join(f)).collect();
            load_sequences(
                &paths,
                &names(&["tau_x", "tau_z", "tau_n"]),
                &names(&["u", "v", "w", "p", "q", "r", "phi", "theta"]),
                CurrentMode::Relative,
                None,
            )
            .unwrap()
            .0
        };
        let to_ss = |s: Vec<crate::train::Sequence>| {
            s.into_iter()
                .map(|q| StateSequence { u: q.x, x: q.y })
                .collect::<Vec<_>>()
        };
        let train_s = to_ss(load(&[
            "train_operator.csv",
            "train_multisine.csv",
            "train_prbs.csv",
        ]));
        let test_s = to_ss(load(&["test_operator.csv", "test_multisine.csv"]));
        let mut pr = StateProblem::new(train_s, 32, 6, 0.1, 60);
        let t0 = std::time::Instant::now();
        let (theta, costs) = train(&mut pr, &[6.0, 30.0, 1e9], 150, 1, 240.0);
        println!(
            "{} params, {} iterations, {:.1} s, final cost {:e}",
            pr.n_params(),
            costs.len(),
            t0.elapsed().as_secs_f64(),
            costs.last().unwrap()
        );
        let mut m = pr.model(&theta);
        let mut fits = vec![];
        let (mut ys, mut yh) = (vec![], vec![]);
        for s in &test_s {
            m.set_state(&s.x[0]).unwrap();
            let mut y = vec![0.0; 6];
            for k in 0..s.x.len() {
                m.step(&s.u[k], &mut y).unwrap();
                ys.push(s.x[k][..6].to_vec());
                yh.push(y.clone());
            }
        }
        for o in 0..6 {
            fits.push(crate::pipeline::fit(&ys, &yh, o));
        }
        println!(
            "free-run test FIT u v w p q r: {:?}",
            fits.iter()
                .map(|f| (f * 10.0).round() / 10.0)
                .collect::<Vec<_>>()
        );
    }
}
