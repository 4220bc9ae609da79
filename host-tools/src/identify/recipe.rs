//! A training recipe as plain data: the model family, its architecture
//! and the solver's settings, with every default resolved. The command
//! line builds one from its flags (`cli::net`); the demo and library
//! users build one directly ([`Recipe::network`], [`Recipe::state_space`]).

use crate::error::{bail, flag_bail, Result};
use crate::identify::bfgs::{Method, Settings};
use crate::identify::network::{Arch, Sequence};
use crate::identify::trainer::TrainOptions;
use dynnet::{Activation, LayerShape};
use std::path::PathBuf;

/// Most trainable parameters for which dense BFGS is the default (its
/// P×P inverse-Hessian is 32 MB at 2,000 parameters).
pub const DENSE_BFGS_MAX: usize = 2000;
/// Correction pairs of the default L-BFGS.
pub const LBFGS_PAIRS: usize = 20;
/// Most seeded restarts of one training.
pub const MAX_RESTARTS: usize = 1000;

/// The model families rovnet fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelFamily {
    /// The paper's dynamic feedforward network.
    Network,
    /// The recurrent neural state-space model.
    Statespace,
    /// Fossen's equations with identified coefficients.
    Physics,
    /// The physics model plus a state-space residual on what it leaves.
    Hybrid,
}

impl ModelFamily {
    /// Its name on the command line and in reports: `network`,
    /// `statespace`, `physics` or `hybrid`.
    pub fn name(self) -> &'static str {
        match self {
            ModelFamily::Network => "network",
            ModelFamily::Statespace => "statespace",
            ModelFamily::Physics => "physics",
            ModelFamily::Hybrid => "hybrid",
        }
    }
}

impl std::fmt::Display for ModelFamily {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// How the state-space model carries the attitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Attitude {
    /// The gravity direction in body axes, g = Rᵀ·e₃.
    Gravity,
    /// Roll and pitch angles.
    Euler,
}

/// Architecture and solver of one training, every default resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct Recipe {
    /// Which model is trained.
    pub family: ModelFamily,
    /// Hidden layer widths (the state-space model: one or two).
    pub hidden: Vec<u8>,
    /// Filter order of the network's hidden neurons.
    pub order: u8,
    /// Filter order of the network's output neurons.
    pub output_order: u8,
    /// The activation function of the hidden neurons.
    pub activation: Activation,
    /// Neurons with a bias.
    pub bias: bool,
    /// Samples at the start of each sequence excluded from the cost.
    pub burn_in: usize,
    /// Iteration cap (the state-space model: per window stage).
    pub iters: usize,
    /// Wall-clock limit shared by the restarts and stages, s (infinite:
    /// iterations and patience decide).
    pub time_limit: f64,
    /// Scale V(0) by sᵀr/rᵀr after the first step instead of V(0) = I.
    pub scaled_start: bool,
    /// Seed of the initialisation (restarts use seed, seed+1, …).
    pub seed: u64,
    /// Iterations without a better validation cost before stopping.
    pub patience: usize,
    /// L-BFGS with this many pairs; `None`: dense BFGS up to
    /// [`DENSE_BFGS_MAX`] parameters, L-BFGS with [`LBFGS_PAIRS`] above.
    pub lbfgs: Option<usize>,
    /// Seeded random restarts; the best on validation is kept.
    pub restarts: usize,
    /// Checkpoint file, written atomically.
    pub checkpoint: Option<PathBuf>,
    /// Iterations between checkpoints.
    pub checkpoint_every: usize,
    /// Continue from the checkpoint.
    pub resume: bool,
    /// The ARX baseline's orders NA, NB, NK (`None`: chosen on validation).
    pub arx_orders: Option<(usize, usize, usize)>,
    /// Write the model even if it fails the 30-minute boundedness check.
    pub allow_unbounded: bool,
    /// The state-space model's latent states (not measured; started by an
    /// encoder from the past), after the measured ones.
    pub latent: usize,
    /// Past samples the latent states' encoder reads.
    pub past: usize,
    /// The state-space model's states that integrate (a position whose
    /// velocity the model carries): never fed back into the dynamics.
    pub integrate: Vec<String>,
}

impl Recipe {
    /// The paper's network with rovnet's defaults: 16 fast-tanh neurons of
    /// order 2, 300 iterations, patience 40.
    pub fn network() -> Recipe {
        Recipe {
            family: ModelFamily::Network,
            hidden: vec![16],
            order: 2,
            output_order: 2,
            activation: Activation::FastTanh,
            bias: true,
            burn_in: 0,
            iters: 300,
            time_limit: f64::INFINITY,
            scaled_start: false,
            seed: 1,
            patience: 40,
            lbfgs: None,
            restarts: 1,
            checkpoint: None,
            checkpoint_every: 10,
            resume: false,
            arx_orders: None,
            allow_unbounded: false,
            latent: 0,
            past: 10,
            integrate: vec![],
        }
    }

    /// The state-space model with rovnet's defaults: 32 tanh neurons, 800
    /// iterations per window stage, patience 100.
    pub fn state_space() -> Recipe {
        Recipe {
            family: ModelFamily::Statespace,
            hidden: vec![32],
            activation: Activation::Tanh,
            iters: 800,
            patience: 100,
            ..Recipe::network()
        }
    }

    /// The physics model with rovnet's defaults: 200 iterations per
    /// window stage from the least-squares start, patience 40.
    pub fn physics() -> Recipe {
        Recipe {
            family: ModelFamily::Physics,
            iters: 200,
            patience: 40,
            ..Recipe::network()
        }
    }

    /// The defaults of `family`.
    pub fn of(family: ModelFamily) -> Recipe {
        match family {
            ModelFamily::Network => Recipe::network(),
            ModelFamily::Statespace => Recipe::state_space(),
            ModelFamily::Physics => Recipe::physics(),
            ModelFamily::Hybrid => Recipe {
                family: ModelFamily::Hybrid,
                ..Recipe::physics()
            },
        }
    }

    /// Errors for settings with which training cannot run.
    pub fn check(&self) -> Result<()> {
        if self.iters == 0 {
            flag_bail!("--iters", "0: training needs at least one iteration");
        }
        if !(self.time_limit > 0.0) {
            bail!(
                "--time-limit {}: must be a number of seconds > 0",
                self.time_limit
            );
        }
        if self.restarts == 0 {
            flag_bail!(
                "--restarts",
                "0: at least one training run is needed (default 1)"
            );
        }
        if self.restarts > MAX_RESTARTS {
            bail!(
                "--restarts {}: at most {MAX_RESTARTS} (each restart is a whole training; --time-limit bounds them by time)",
                self.restarts
            );
        }
        if let Some(w) = self.hidden.iter().find(|w| **w == 0 || **w > 64) {
            flag_bail!("--hidden", "{w}: each hidden layer has 1 to 64 neurons");
        }
        if self.hidden.is_empty() {
            bail!("--hidden: at least one hidden layer");
        }
        if self.past == 0 || self.past > 1000 {
            bail!(
                "--past {}: the encoder reads 1 to 1000 past samples",
                self.past
            );
        }
        if self.family == ModelFamily::Statespace && self.activation == Activation::Logistic {
            flag_bail!(
                "--activation",
                "logistic: the state-space model takes tanh or fast-tanh"
            );
        }
        Ok(())
    }

    /// The network's architecture for `n_inputs` inputs and `n_outputs`
    /// outputs, checked against dynnet's host capacity.
    pub(crate) fn arch(&self, n_inputs: usize, n_outputs: usize) -> Result<Arch> {
        let mut shapes: Vec<LayerShape> = self
            .hidden
            .iter()
            .map(|&w| LayerShape {
                width: w,
                order: self.order,
                activation: self.activation,
            })
            .collect();
        shapes.push(LayerShape {
            width: n_outputs as u8,
            order: self.output_order,
            activation: Activation::Linear,
        });
        dynnet::HostNetwork::<f64>::check_shape(n_inputs, &shapes).map_err(|e| {
            crate::error::err!(
                "--hidden/--order: the network does not fit dynnet's host capacity: {e}"
            )
        })?;
        Ok(Arch {
            n_inputs,
            shapes,
            bias: self.bias,
        })
    }

    /// The solver's settings.
    pub(crate) fn settings(&self) -> Settings {
        Settings {
            max_iters: self.iters,
            time_limit: self.time_limit,
            scaled_start: self.scaled_start,
            ..Default::default()
        }
    }

    pub(crate) fn options<'s>(
        &self,
        arch: &Arch,
        seqs: impl IntoIterator<Item = &'s Sequence>,
        n_params: usize,
    ) -> TrainOptions {
        self.options_for(&format!("{arch:?}"), seqs, n_params)
    }

    /// The optimiser for `n_params` trainable parameters: `lbfgs`, or
    /// dense BFGS up to [`DENSE_BFGS_MAX`] parameters and L-BFGS above.
    pub(crate) fn method(&self, n_params: usize) -> Method {
        match self.lbfgs {
            Some(m) => Method::Lbfgs(m),
            None if n_params > DENSE_BFGS_MAX => Method::Lbfgs(LBFGS_PAIRS),
            None => Method::Bfgs,
        }
    }

    /// The trainer's options, with a fingerprint of the data (training
    /// and validation: a checkpoint resumes only with the same of both),
    /// `model` (a description of the architecture) and the settings that
    /// change the iterates.
    pub(crate) fn options_for<'s>(
        &self,
        model: &str,
        seqs: impl IntoIterator<Item = &'s Sequence>,
        n_params: usize,
    ) -> TrainOptions {
        let method = self.method(n_params);
        if self.lbfgs.is_none() && method != Method::Bfgs {
            eprintln!(
                "note: {n_params} parameters: L-BFGS with {LBFGS_PAIRS} pairs (dense BFGS above {DENSE_BFGS_MAX} parameters would need a {n_params}×{n_params} matrix; --lbfgs M chooses)"
            );
        }
        // FNV-1a over the data bits, the architecture and the options that
        // change the iterates: a checkpoint only resumes the same problem.
        let mut h: u64 = 0xcbf29ce484222325;
        let mut eat = |b: &[u8]| {
            for &x in b {
                h ^= x as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        };
        for s in seqs {
            for row in s.x.iter().chain(&s.y) {
                for v in row {
                    eat(&v.to_bits().to_le_bytes());
                }
            }
        }
        eat(format!(
            "{model}{}{:?}{}{}{}",
            self.seed, method, self.scaled_start, self.burn_in, self.restarts
        )
        .as_bytes());
        TrainOptions {
            settings: self.settings(),
            method,
            seed: self.seed,
            patience: self.patience,
            restarts: self.restarts.max(1),
            checkpoint: self.checkpoint.clone(),
            checkpoint_every: self.checkpoint_every,
            resume: self.resume,
            fingerprint: format!("{h:016x}"),
            stop_flag: Some(rovnet_io::signals::stop_flag()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn large_models_default_to_lbfgs_and_the_activation_defaults_per_family() {
        let net = Recipe::network();
        assert_eq!(net.method(648), Method::Bfgs);
        assert_eq!(net.method(DENSE_BFGS_MAX), Method::Bfgs);
        assert_eq!(net.method(5448), Method::Lbfgs(LBFGS_PAIRS));
        assert_eq!(net.activation, Activation::FastTanh);
        assert_eq!(Recipe::state_space().activation, Activation::Tanh);
        let fixed = Recipe {
            lbfgs: Some(5),
            ..Recipe::network()
        };
        assert_eq!(fixed.method(100), Method::Lbfgs(5));
    }

    #[test]
    fn iterations_not_the_clock_decide_when_training_ends() {
        // No default time limit (a slow machine must not change the
        // result).
        for family in [
            ModelFamily::Network,
            ModelFamily::Statespace,
            ModelFamily::Physics,
            ModelFamily::Hybrid,
        ] {
            let r = Recipe::of(family);
            assert!(r.time_limit.is_infinite());
            assert!(r.check().is_ok());
            assert!(r.settings().time_limit.is_infinite());
        }
    }

    #[test]
    fn settings_training_cannot_run_with_are_errors() {
        let bad = [
            Recipe {
                iters: 0,
                ..Recipe::network()
            },
            Recipe {
                restarts: 0,
                ..Recipe::network()
            },
            Recipe {
                time_limit: 0.0,
                ..Recipe::network()
            },
            Recipe {
                hidden: vec![65],
                ..Recipe::network()
            },
            Recipe {
                activation: Activation::Logistic,
                ..Recipe::state_space()
            },
        ];
        for r in bad {
            assert!(r.check().is_err(), "{r:?}");
        }
    }
}
