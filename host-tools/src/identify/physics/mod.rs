//! Identification of the physics-structured model (`rovnet train --model
//! physics`): Fossen's equations with identified coefficients
//! ([`dynnet::physics`] is the model the controller flies).
//!
//! * [`params`]: the coefficients, their names and units, which are free,
//!   and the transforms that keep masses positive and damping
//!   non-negative (the model is passive, so it cannot run away);
//! * [`deriv`]: the derivative with its Jacobians, by hand;
//! * [`ls`]: the least-squares start on the equation error;
//! * [`sim`]: free runs over windows from the measured state, the exact
//!   gradient through the RK4 steps, and the forward sensitivities;
//! * this module: the simulation-error objective the one trainer
//!   ([`crate::identify::trainer`]) minimises, over windows growing to
//!   whole files;
//! * [`start`]: which least-squares start the training takes, and
//!   [`repair`]: what a model that fails the boundedness check gets;
//! * [`intervals`]: standard errors and identifiability from the
//!   Gauss–Newton Hessian;
//! * [`vehicle`]: the identified vehicle as a vehicle TOML file;
//! * [`data`]: the fit's options checked and its data loaded once;
//! * [`fit`]: data to model file, vehicle file and report.

pub mod data;
pub mod deriv;
pub mod fit;
pub mod intervals;
pub mod linalg;
pub mod ls;
pub mod params;
pub mod repair;
pub mod sim;
pub mod start;
pub mod vehicle;

use crate::identify::window::Window;
use deriv::Coefs;
use params::{Free, Spec};
use rayon::prelude::*;
use sim::{Seq, Setup};

/// The simulation-error problem: `½·mean(((x̂ − x)/σ)²)` over windows of
/// every sequence that start from the measured state, all eight states.
#[derive(Clone, Debug)]
pub struct PhysProblem {
    /// The model's inputs and free coefficients.
    pub spec: Spec,
    /// Sample time, sub-steps, error scales.
    pub setup: Setup,
    /// The training sequences: inputs and measured states per sample.
    pub seqs: Vec<Seq>,
    /// The coefficients that are not free take these values (and the free
    /// ones start here).
    pub base: Vec<f64>,
    /// The free coefficients.
    pub free: Vec<Free>,
    /// The training windows' length.
    pub window: Window,
    /// The training schedule: one stage per window length.
    pub schedule: Vec<Window>,
    /// The trainer's variables `z` map to θ by `θ = θ₀ + P·z`
    /// ([`PhysProblem::precondition`]; `None`: `z = θ`).
    pub precond: Option<Precond>,
    /// Hold runs of the repair ([`PhysProblem::add_holds`]): free runs
    /// from rest under held or random inputs, penalised where a velocity
    /// leaves its bound. Empty: none.
    pub holds: Vec<(Seq, [f64; 6])>,
}

/// A linear change of the trainer's variables, `θ = θ₀ + P·z`, with
/// `Pᵀ·H·P ≈ I` for the Gauss–Newton Hessian `H` at `θ₀`: BFGS starts
/// from the identity, so that in `z` its first steps are Gauss–Newton
/// steps. Without it, the simulation error's valleys (all masses together
/// against the alignment, a damping against its quadratic term) hold
/// BFGS for hundreds of iterations short of the optimum.
#[derive(Clone, Debug)]
pub struct Precond {
    /// The point `θ₀` the change is centred on, one entry per coefficient.
    pub theta0: Vec<f64>,
    /// `P`, row by row.
    pub p: Vec<Vec<f64>>,
}

/// The random input runs the repair trains on: other seeds than the
/// boundedness check's ([`crate::identify::stability::CHECK_SEEDS`]), so that the
/// check stays a test the repair did not see.
const REPAIR_SEEDS: [u64; 3] = [101, 102, 103];

impl Precond {
    /// θ of `z`.
    pub fn theta(&self, z: &[f64]) -> Vec<f64> {
        self.theta0
            .iter()
            .zip(&self.p)
            .map(|(t, row)| t + row.iter().zip(z).map(|(a, b)| a * b).sum::<f64>())
            .collect()
    }

    /// `Pᵀ·g`: a gradient in θ as one in `z`.
    pub fn grad(&self, g: &[f64]) -> Vec<f64> {
        let n = self.p.first().map_or(0, Vec::len);
        (0..n)
            .map(|j| self.p.iter().zip(g).map(|(row, gi)| row[j] * gi).sum())
            .collect()
    }
}

impl PhysProblem {
    /// The coefficients at θ.
    pub fn coefficients(&self, theta: &[f64]) -> Vec<f64> {
        params::coefficients(&self.base, &self.free, theta)
    }

    /// The unpacked coefficients at θ, `None` outside what the model
    /// accepts (a mass matrix that is not positive definite).
    pub fn coefs(&self, theta: &[f64]) -> Option<Coefs> {
        Coefs::new(self.spec.n_in(), &self.coefficients(theta))
    }

    /// θ of the start (`base`).
    pub fn start(&self) -> Vec<f64> {
        params::thetas(&self.base, &self.free)
    }

    /// θ of the trainer's variables `x` (see [`PhysProblem::precond`]).
    pub fn theta(&self, x: &[f64]) -> Vec<f64> {
        match &self.precond {
            Some(p) => p.theta(x),
            None => x.to_vec(),
        }
    }

    /// The trainer's start: `z = 0` with a preconditioner, else θ of the
    /// start.
    pub fn start_x(&self) -> Vec<f64> {
        match &self.precond {
            Some(_) => vec![0.0; self.free.len()],
            None => self.start(),
        }
    }

    /// The Gauss–Newton information `Σ JᵀJ` of the free runs over the
    /// current windows (of the data; no hold runs) at θ, in the free
    /// coefficients (the natural units).
    pub fn information(&self, theta: &[f64]) -> Option<sim::Info> {
        self.information_at(&self.coefficients(theta))
    }

    /// [`PhysProblem::information`] at the coefficients `c`.
    pub fn information_at(&self, c: &[f64]) -> Option<sim::Info> {
        let co = Coefs::new(self.spec.n_in(), c)?;
        let cols: Vec<usize> = self.free.iter().map(|f| f.index).collect();
        let block = ((intervals::BLOCK_S / self.setup.dt).round() as usize).max(2);
        let n = self.seqs.len();
        let tasks: Vec<(usize, usize, usize)> =
            self.tasks().into_iter().filter(|t| t.0 < n).collect();
        let infos: Vec<sim::Info> = tasks
            .par_iter()
            .map(|&(i, a, b)| {
                let mut info = sim::Info::default();
                sim::sensitivities(
                    &co,
                    &self.setup,
                    &self.seqs[i],
                    a,
                    b,
                    &cols,
                    block,
                    &mut info,
                );
                info
            })
            .collect();
        let mut info = sim::Info::default();
        for i in infos {
            info.add(i);
        }
        Some(info)
    }

    /// Sets [`PhysProblem::precond`] from the Gauss–Newton Hessian at θ₀
    /// (eigenvalues floored at 10⁻⁸ of the largest: directions the data
    /// do not see keep a bounded scale).
    pub fn precondition(&mut self, theta0: &[f64]) {
        self.precond = None;
        let Some(info) = self.information(theta0) else {
            return;
        };
        let n = theta0.len();
        // H in θ: D·H_c·D with D = dc/dθ, scaled like the cost (½·sse/total).
        let total = self.total();
        let d: Vec<f64> = self
            .free
            .iter()
            .zip(theta0)
            .map(|(f, t)| f.slope(*t))
            .collect();
        let h: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| d[i] * info.h[i][j] * d[j] / total).collect())
            .collect();
        // A free run whose sensitivities overflow (a start that tumbles)
        // gives no Hessian: BFGS starts from the identity instead.
        if h.iter().flatten().any(|v| !v.is_finite()) {
            return;
        }
        let (lam, v) = linalg::sym_eigen(&h);
        let top = lam.iter().cloned().fold(0.0f64, f64::max);
        if !(top > 0.0) || !top.is_finite() || lam.iter().any(|l| !l.is_finite()) {
            return;
        }
        let p: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                (0..n)
                    .map(|k| v[i][k] / lam[k].max(1e-8 * top).sqrt())
                    .collect()
            })
            .collect();
        self.precond = Some(Precond {
            theta0: theta0.to_vec(),
            p,
        });
    }

    /// Windows `(start, end)` of a sequence of `n` samples: half
    /// overlapping, the last one ending at the sequence's end.
    pub fn windows(&self, n: usize) -> Vec<(usize, usize)> {
        crate::identify::window::half_overlapping(n, self.window.samples(self.setup.dt, n))
    }

    /// The runs of a cost: `(sequence, start, end)`, sequences past the
    /// data being hold runs (each whole).
    fn tasks(&self) -> Vec<(usize, usize, usize)> {
        let n = self.seqs.len();
        self.seqs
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
                    .map(|(j, (h, _))| (n + j, 0, h.u.len())),
            )
            .collect()
    }

    /// The number of errors the cost averages (the data's; hold runs add
    /// their penalty on the same scale).
    pub fn total(&self) -> f64 {
        self.tasks()
            .iter()
            .filter(|(i, _, _)| *i < self.seqs.len())
            .map(|(_, a, b)| (b - a - 1) as f64 * 8.0)
            .sum()
    }

    /// Adds the repair's hold runs of `seconds` from rest: at zero, at
    /// the training inputs' largest and smallest values (all inputs at
    /// once, as the boundedness check holds them), and under random
    /// piecewise-constant inputs of the repair's seeds (not the check's),
    /// each velocity penalised beyond `fraction` of the check's bound
    /// (`bound`: [`crate::identify::stability::BOUND`]× its largest training
    /// magnitude, for every run).
    pub fn add_holds(&mut self, bound: &[f64; 6], seconds: f64, fraction: f64) {
        let nu = self.spec.n_in();
        let (mut lo, mut hi) = (vec![f64::INFINITY; nu], vec![f64::NEG_INFINITY; nu]);
        for s in &self.seqs {
            for u in &s.u {
                for j in 0..nu {
                    lo[j] = lo[j].min(u[j]);
                    hi[j] = hi[j].max(u[j]);
                }
            }
        }
        let steps = ((seconds / self.setup.dt).round() as usize).max(2);
        let levels =
            crate::identify::stability::input_levels(self.seqs.iter().flat_map(|s| s.u.clone()));
        let b: [f64; 6] = bound.map(|v| fraction * v);
        let random = REPAIR_SEEDS.map(|seed| {
            crate::identify::stability::random_inputs(&levels, &[], steps, self.setup.dt, seed)
        });
        self.holds = [vec![0.0; nu], hi, lo]
            .into_iter()
            .map(|u| (vec![u; steps], b))
            .chain(random.into_iter().map(|u| (u, b)))
            .map(|(u, b)| {
                (
                    Seq {
                        u,
                        x: vec![[0.0; 8]],
                    },
                    b,
                )
            })
            .collect();
    }

    /// Cost and (with `grad`) its gradient in θ.
    fn eval(&self, theta: &[f64], grad: bool) -> (f64, Vec<f64>) {
        let n = if grad { theta.len() } else { 0 };
        let Some(co) = self.coefs(theta) else {
            return (f64::INFINITY, vec![0.0; n]);
        };
        let count = self.spec.layout().count();
        let tasks = self.tasks();
        let parts: Vec<(f64, Vec<f64>)> = tasks
            .par_iter()
            .map(|&(i, a, b)| {
                let mut g = vec![0.0; if grad { count } else { 0 }];
                let (seq, bound) = match self.seqs.get(i) {
                    Some(s) => (s, None),
                    None => {
                        let (s, b) = &self.holds[i - self.seqs.len()];
                        (s, Some(b))
                    }
                };
                let sse = sim::window(
                    &co,
                    &self.setup,
                    seq,
                    a,
                    b,
                    bound,
                    grad.then_some(&mut g[..]),
                );
                (sse, g)
            })
            .collect();
        let total = self.total();
        let mut sse = 0.0;
        let mut gc = vec![0.0; if grad { count } else { 0 }];
        for (e, g) in &parts {
            sse += e;
            for (a, b) in gc.iter_mut().zip(g) {
                *a += b;
            }
        }
        let cost = 0.5 * sse / total;
        if !cost.is_finite() {
            return (f64::INFINITY, vec![0.0; n]);
        }
        let g = if grad {
            self.free
                .iter()
                .zip(theta)
                .map(|(f, t)| 0.5 * gc[f.index] * f.slope(*t) / total)
                .collect()
        } else {
            vec![]
        };
        (cost, g)
    }

    /// Cost at θ (+∞ outside the valid region or for a run that does not
    /// stay finite).
    pub fn cost(&self, theta: &[f64]) -> f64 {
        self.eval(theta, false).0
    }

    /// Cost and exact gradient at θ.
    pub fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>) {
        self.eval(theta, true)
    }
}

/// The trainer's variables are `z` ([`PhysProblem::precond`]).
impl crate::identify::trainer::Objective for PhysProblem {
    fn n_params(&self) -> usize {
        self.free.len()
    }
    fn init(&self, _seed: u64) -> Vec<f64> {
        // The least-squares start, the same for every seed.
        self.start_x()
    }
    fn cost(&self, x: &[f64]) -> f64 {
        PhysProblem::cost(self, &self.theta(x))
    }
    fn cost_grad(&self, x: &[f64]) -> (f64, Vec<f64>) {
        let (c, g) = PhysProblem::cost_grad(self, &self.theta(x));
        match &self.precond {
            Some(p) => (c, p.grad(&g)),
            None => (c, g),
        }
    }
    fn stages(&self) -> usize {
        self.schedule.len().max(1)
    }
    fn set_stage(&mut self, stage: usize) {
        if let Some(w) = self.schedule.get(stage) {
            self.window = *w;
        }
    }
    fn stage_label(&self, stage: usize) -> String {
        self.schedule
            .get(stage)
            .copied()
            .unwrap_or(Window::Whole)
            .label()
    }
}

#[cfg(test)]
mod tests;
