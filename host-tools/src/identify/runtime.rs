//! What a loaded model runs on the host, one [`Runtime`] per family: the
//! paper's network, the state-space model, the physics model and the
//! hybrid each say which states start a run, run free from the measured
//! state (or the network from rest), start at rest, step, and describe
//! themselves. [`crate::identify::model::LoadedModel`] holds one behind a
//! box, so that no code outside this module matches on the family.

use crate::identify::model::rest_state;
use crate::identify::recipe::ModelFamily;
use crate::identify::start::{reset_to_measured, Start};
use crate::identify::state_space::{Encoder, HostStateSpace};
use dynnet::HostNetwork;

/// A free run's data and span: inputs `x` and measured states `y` per
/// sample, the samples `k0..end` predicted, and how the paper's network
/// starts (from rest after `burn_in` inputs before `k0`, or from the
/// measured state).
#[derive(Debug)]
pub struct Span<'a> {
    /// Inputs per sample.
    pub x: &'a [Vec<f64>],
    /// Measured states per sample, columns as [`Runtime::state_names`].
    pub y: &'a [Vec<f64>],
    /// First sample predicted.
    pub k0: usize,
    /// One past the last sample predicted.
    pub end: usize,
    /// The network's burn-in from rest before `k0`, samples.
    pub burn_in: usize,
    /// How the network starts.
    pub start: Start,
}

/// A model of one family, in f64, with its run's state.
pub trait Runtime: std::fmt::Debug + Send {
    /// The model's family.
    fn family(&self) -> ModelFamily;
    /// The measured states a run starts from, for a model with the
    /// outputs `outputs`.
    fn state_names(&self, outputs: &[String]) -> Vec<String>;
    /// The outputs over `run.k0..run.end`, each handed to `sink` in turn;
    /// a sample the model rejects is NaN.
    fn free_run(&mut self, run: &Span<'_>, sink: &mut dyn FnMut(&[f64]));
    /// Starts a run at rest (velocities zero, level) under the inputs
    /// `zero`, the network's outputs into `y`; `false` if the model
    /// refuses it.
    fn start_rest(&mut self, zero: &[f64], y: &mut [f64]) -> bool;
    /// One sample under the inputs `u`, the outputs into `y`; `false` if
    /// the model rejects it.
    fn step(&mut self, u: &[f64], y: &mut [f64]) -> bool;
    /// One line: the family and its shape, for a model with `inputs`
    /// inputs, the outputs `outputs` and the training record `metadata`.
    fn describe(&self, inputs: usize, outputs: &[String], metadata: &serde_json::Value) -> String;
}

/// Outputs of `step` over `x[from..end]`, those from `k0` on handed to
/// `sink` (NaN where a step fails).
fn stepped(
    x: &[Vec<f64>],
    from: usize,
    k0: usize,
    end: usize,
    n_out: usize,
    started: bool,
    mut step: impl FnMut(&[f64], &mut [f64]) -> bool,
    sink: &mut dyn FnMut(&[f64]),
) {
    let mut out = vec![0.0; n_out];
    for (k, u) in x[from..end].iter().enumerate() {
        if !started || !step(u, &mut out) {
            out.fill(f64::NAN);
        }
        if from + k >= k0 {
            sink(&out);
        }
    }
}

impl Runtime for HostNetwork<f64> {
    fn family(&self) -> ModelFamily {
        ModelFamily::Network
    }
    fn state_names(&self, outputs: &[String]) -> Vec<String> {
        outputs.to_vec()
    }
    fn free_run(&mut self, r: &Span<'_>, sink: &mut dyn FnMut(&[f64])) {
        let n_out = self.n_outputs();
        if r.start == Start::Measured && r.y.get(r.k0).is_some_and(|row| !row.is_empty()) {
            reset_to_measured(self, &r.x[r.k0], &r.y[r.k0]);
            stepped(
                r.x,
                r.k0,
                r.k0,
                r.end,
                n_out,
                true,
                |u, y| self.step(u, y).is_ok(),
                sink,
            );
        } else {
            let b = r.k0.saturating_sub(r.burn_in);
            if b >= r.end {
                return;
            }
            // A refused rest start is seen in the steps' outputs.
            let _ = self.reset_to_rest(&r.x[b], &mut vec![0.0; n_out]);
            stepped(
                r.x,
                b,
                r.k0,
                r.end,
                n_out,
                true,
                |u, y| self.step(u, y).is_ok(),
                sink,
            );
        }
    }
    fn start_rest(&mut self, zero: &[f64], y: &mut [f64]) -> bool {
        self.reset_to_rest(zero, y).is_ok()
    }
    fn step(&mut self, u: &[f64], y: &mut [f64]) -> bool {
        HostNetwork::step(self, u, y).is_ok()
    }
    fn describe(&self, inputs: usize, _: &[String], _: &serde_json::Value) -> String {
        format!(
            "paper's dynamic network: {inputs} inputs → {}",
            self.shapes()
                .iter()
                .map(|s| format!("{} × order {} {}", s.width, s.order, s.activation))
                .collect::<Vec<_>>()
                .join(" → ")
        )
    }
}

/// The recurrent state-space model, the names of all its states (outputs
/// first, latent last) and its latent states' encoder with its weights.
#[derive(Debug)]
pub struct StateSpaceRun {
    /// The model.
    pub model: Box<HostStateSpace>,
    /// Its states' names.
    pub states: Vec<String>,
    /// The encoder of its latent states and its weights (`None`: every
    /// state is measured).
    pub encoder: Option<(Encoder, Vec<f64>)>,
}

impl Runtime for StateSpaceRun {
    fn family(&self) -> ModelFamily {
        ModelFamily::Statespace
    }
    fn state_names(&self, _: &[String]) -> Vec<String> {
        let latent = self.encoder.as_ref().map_or(0, |(e, _)| e.latent);
        self.states[..self.states.len() - latent].to_vec()
    }
    fn free_run(&mut self, r: &Span<'_>, sink: &mut dyn FnMut(&[f64])) {
        let n_out = self.model.shape().n_out;
        // The measured state, then the latent states from the encoder (the
        // past before the file's start: its first sample).
        let mut x0 = r.y[r.k0].clone();
        if let Some((e, w)) = &self.encoder {
            let mut lat = vec![0.0; e.latent];
            e.start(w, r.y, r.x, r.k0, &mut vec![], &mut lat);
            x0.extend(lat);
        }
        let started = self.model.set_state(&x0).is_ok();
        let m = &mut self.model;
        stepped(
            r.x,
            r.k0,
            r.k0,
            r.end,
            n_out,
            started,
            |u, y| m.step(u, y).is_ok(),
            sink,
        );
    }
    fn start_rest(&mut self, _: &[f64], _: &mut [f64]) -> bool {
        self.model.set_state(&rest_state(&self.states)).is_ok()
    }
    fn step(&mut self, u: &[f64], y: &mut [f64]) -> bool {
        self.model.step(u, y).is_ok()
    }
    fn describe(&self, _: usize, _: &[String], _: &serde_json::Value) -> String {
        let dynnet::StateSpaceShape { nx, nu, h, h2, .. } = self.model.shape();
        let hidden = match h2 {
            0 => format!("{h} tanh hidden"),
            h2 => format!("{h} + {h2} tanh hidden (two layers)"),
        };
        format!(
            "state-space model: {nx} states ({}), {nu} inputs, {hidden}",
            self.states.join(" ")
        )
    }
}

/// The physics model (Fossen's equations) and its run's state.
#[derive(Debug)]
pub struct PhysicsRun {
    /// The model.
    pub model: Box<dynnet::Physics<f64>>,
    /// Its state `u v w p q r φ θ` and the previous sample's force.
    pub state: dynnet::PhysState<f64>,
}

impl PhysicsRun {
    /// Starts at the state `x0` with the previous input `u_prev`.
    fn start(&mut self, x0: &[f64], u_prev: &[f64]) -> bool {
        match self.model.start(x0, u_prev) {
            Ok(st) => {
                self.state = st;
                true
            }
            Err(_) => false,
        }
    }
}

impl Runtime for PhysicsRun {
    fn family(&self) -> ModelFamily {
        ModelFamily::Physics
    }
    fn state_names(&self, _: &[String]) -> Vec<String> {
        crate::identify::physics::fit::states()
    }
    fn free_run(&mut self, r: &Span<'_>, sink: &mut dyn FnMut(&[f64])) {
        // From the measured state, the previous sample's input before the
        // file's start its first.
        let started = self.start(&r.y[r.k0], &r.x[r.k0.saturating_sub(1)]);
        stepped(
            r.x,
            r.k0,
            r.k0,
            r.end,
            6,
            started,
            |u, y| self.step(u, y),
            sink,
        );
    }
    fn start_rest(&mut self, zero: &[f64], _: &mut [f64]) -> bool {
        self.start(&[0.0; 8], zero)
    }
    fn step(&mut self, u: &[f64], y: &mut [f64]) -> bool {
        self.model.step_state(&mut self.state, u, y).is_ok()
    }
    fn describe(&self, _: usize, _: &[String], metadata: &serde_json::Value) -> String {
        let m = &self.model;
        format!(
            "physics model (Fossen's 6-DOF equations with identified coefficients): states u v w p q r φ θ, {} inputs ({}), {} RK4 step{} per sample",
            m.n_inputs(),
            if metadata["forces"] == true {
                "forces as given"
            } else {
                "unitless commands through an identified input map"
            },
            m.substeps(),
            if m.substeps() == 1 { "" } else { "s" }
        )
    }
}

impl Runtime for crate::identify::hybrid::Hybrid {
    fn family(&self) -> ModelFamily {
        ModelFamily::Hybrid
    }
    fn state_names(&self, _: &[String]) -> Vec<String> {
        crate::identify::physics::fit::states()
    }
    fn free_run(&mut self, r: &Span<'_>, sink: &mut dyn FnMut(&[f64])) {
        let started = self.start(&r.y[r.k0], &r.x[r.k0.saturating_sub(1)]);
        stepped(
            r.x,
            r.k0,
            r.k0,
            r.end,
            6,
            started,
            |u, y| Runtime::step(self, u, y),
            sink,
        );
    }
    fn start_rest(&mut self, zero: &[f64], _: &mut [f64]) -> bool {
        self.start(&[0.0; 8], zero)
    }
    fn step(&mut self, u: &[f64], y: &mut [f64]) -> bool {
        crate::identify::hybrid::Hybrid::step(self, u, y)
    }
    fn describe(&self, _: usize, outputs: &[String], _: &serde_json::Value) -> String {
        let dynnet::StateSpaceShape { nx, h: width, .. } = self.residual.shape();
        let corrected: Vec<&str> = outputs
            .iter()
            .enumerate()
            .filter(|(i, _)| self.mask >> i & 1 != 0)
            .map(|(_, n)| n.as_str())
            .collect();
        format!(
            "hybrid: the physics model ({} inputs, {} RK4 step{} per sample) plus a state-space residual ({nx} states, {width} hidden) correcting {}",
            self.physics.n_inputs(),
            self.physics.substeps(),
            if self.physics.substeps() == 1 { "" } else { "s" },
            corrected.join(" ")
        )
    }
}
