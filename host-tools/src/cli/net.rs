//! The architecture and solver options shared by `rovnet train` and the
//! demo ([`NetArgs`]), and their conversion into the trainer's settings.

use crate::cli::train::stop_flag;
use crate::error::{bail, Result};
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

/// Architecture and solver options.
#[derive(Debug, Clone, clap::Args)]
pub struct NetArgs {
    /// Hidden layer widths, e.g. 16 or 16,8 (default 16; the state-space
    /// model: one or two tanh layers, e.g. 32 or 32,32, default 32).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(1..=64))]
    pub hidden: Vec<u8>,
    /// Filter order of the hidden neurons.
    #[arg(long, default_value_t = 2)]
    pub order: u8,
    /// Filter order of the output neurons.
    #[arg(long, default_value_t = 2)]
    pub output_order: u8,
    /// Hidden activation. Default for the network: fast-tanh, the rational
    /// tanh the demo trains and the firmware flies (one division, no `exp`;
    /// within 2e-4 of tanh). Default for the state-space model: tanh
    /// (libm), which scored better on a real-style log (mean free-run FIT
    /// 62.2 % against 61.2 %); pass fast-tanh to fly it on an MCU with
    /// about a quarter fewer instructions per step, as the demo does. The
    /// state-space model takes tanh or fast-tanh.
    #[arg(long, value_enum)]
    pub activation: Option<Act>,
    /// Neurons without bias.
    #[arg(long)]
    pub no_bias: bool,
    /// Samples at the start of each sequence excluded from the cost.
    #[arg(long, default_value_t = 0)]
    pub burn_in: usize,
    /// BFGS iteration cap (default 300; the state-space model: per window
    /// stage, default 800).
    #[arg(long)]
    pub iters: Option<usize>,
    /// Wall-clock limit, s, shared by the restarts (and the state-space
    /// model's window stages); default none: --iters and --patience decide.
    #[arg(long, allow_negative_numbers = true)]
    pub time_limit: Option<f64>,
    /// Scale V(0) by sᵀr/rᵀr after the first step (the textbook start)
    /// instead of the paper's V(0) = I. On the zak110 demo data the paper's
    /// start reached the same cost in about half the iterations (3 seeds).
    #[arg(long)]
    pub scaled_start: bool,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many iterations without a better validation cost
    /// (default 40; the state-space model: 100, in its last stage).
    #[arg(long)]
    pub patience: Option<usize>,
    /// Use L-BFGS with this many correction pairs instead of dense BFGS
    /// (for large networks: O(m·P) instead of O(P²) per iteration).
    /// Default: dense BFGS up to 2,000 trainable parameters, L-BFGS with 20
    /// pairs above (the dense matrix of 5,448 parameters alone is 237 MB).
    #[arg(long, value_name = "M")]
    pub lbfgs: Option<usize>,
    /// Seeded random restarts (seed, seed+1, …); the best on validation is kept.
    #[arg(long, default_value_t = 1)]
    pub restarts: usize,
    /// Checkpoint file (written atomically every --checkpoint-every iterations).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Iterations between checkpoints.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: usize,
    /// Continue from --checkpoint (same data and options required).
    #[arg(long, requires = "checkpoint")]
    pub resume: bool,
    /// Fix the ARX baseline's orders NA,NB,NK (NK = 0: a direct term)
    /// instead of choosing them on the validation data.
    #[arg(long, value_name = "NA,NB,NK", value_parser = crate::identify::arx::parse_orders)]
    pub arx_orders: Option<(usize, usize, usize)>,
    /// Write the model even if it fails the 30-minute boundedness check
    /// (the report says so).
    #[arg(long)]
    pub allow_unbounded: bool,
    /// Set for the state-space family (its defaults differ).
    #[arg(skip)]
    pub state_space: bool,
}

/// Hidden activation choice.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Act {
    /// tanh.
    Tanh,
    /// Logistic sigmoid.
    Logistic,
    /// Rational approximation of tanh (fast on the MCU).
    FastTanh,
}

impl NetArgs {
    /// Hidden widths, with the family's default.
    pub fn hidden(&self) -> Vec<u8> {
        if !self.hidden.is_empty() {
            self.hidden.clone()
        } else if self.state_space {
            vec![32]
        } else {
            vec![16]
        }
    }

    /// Iteration cap (per stage for the state-space model).
    pub fn iters(&self) -> usize {
        self.iters
            .unwrap_or(if self.state_space { 800 } else { 300 })
    }

    /// Wall-clock limit, s: none unless the user asks (an iteration
    /// limit, not the machine's speed, decides when training ends).
    pub fn time_limit(&self) -> f64 {
        self.time_limit.unwrap_or(f64::INFINITY)
    }

    /// Errors for options with which training cannot run.
    pub fn check(&self) -> Result<()> {
        if self.iters == Some(0) {
            bail!("--iters 0: training needs at least one iteration");
        }
        if let Some(t) = self.time_limit {
            if !(t > 0.0) {
                bail!("--time-limit {t}: must be a number of seconds > 0");
            }
        }
        if self.restarts == 0 {
            bail!("--restarts 0: at least one training run is needed (default 1)");
        }
        if let Some(w) = self.hidden().iter().find(|w| **w == 0 || **w > 64) {
            bail!("--hidden {w}: each hidden layer has 1 to 64 neurons");
        }
        Ok(())
    }

    /// Early-stop patience.
    pub fn patience(&self) -> usize {
        self.patience
            .unwrap_or(if self.state_space { 100 } else { 40 })
    }

    /// The hidden activation.
    pub(crate) fn hidden_activation(&self) -> Activation {
        let default = if self.state_space {
            Act::Tanh
        } else {
            Act::FastTanh
        };
        match self.activation.unwrap_or(default) {
            Act::Tanh => Activation::Tanh,
            Act::Logistic => Activation::Logistic,
            Act::FastTanh => Activation::FastTanh,
        }
    }

    pub(crate) fn arch(&self, n_inputs: usize, n_outputs: usize) -> Result<Arch> {
        let act = self.hidden_activation();
        let mut shapes: Vec<LayerShape> = self
            .hidden()
            .iter()
            .map(|&w| LayerShape {
                width: w,
                order: self.order,
                activation: act,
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
            bias: !self.no_bias,
        })
    }

    pub(crate) fn settings(&self) -> Settings {
        Settings {
            max_iters: self.iters(),
            time_limit: self.time_limit(),
            scaled_start: self.scaled_start,
            ..Default::default()
        }
    }

    pub(crate) fn options(&self, arch: &Arch, seqs: &[Sequence], n_params: usize) -> TrainOptions {
        self.options_for(&format!("{arch:?}"), seqs, n_params)
    }

    /// The optimiser for `n_params` trainable parameters: `--lbfgs M`, or
    /// dense BFGS up to [`DENSE_BFGS_MAX`] parameters and L-BFGS above.
    pub(crate) fn method(&self, n_params: usize) -> Method {
        match self.lbfgs {
            Some(m) => Method::Lbfgs(m),
            None if n_params > DENSE_BFGS_MAX => Method::Lbfgs(LBFGS_PAIRS),
            None => Method::Bfgs,
        }
    }

    /// Options with a fingerprint of the data, `model` (a description of
    /// the architecture) and the options that change the iterates.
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
            patience: self.patience(),
            restarts: self.restarts.max(1),
            checkpoint: self.checkpoint.clone(),
            checkpoint_every: self.checkpoint_every,
            resume: self.resume,
            fingerprint: format!("{h:016x}"),
            stop_flag: Some(stop_flag()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cli::train::{ModelFamily, TrainArgs};
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        train: TrainArgs,
    }

    #[test]
    fn large_models_default_to_lbfgs_and_the_activation_defaults_per_family() {
        let c = Cli::try_parse_from(["train", "--data", "x.csv", "--out", "m.rvnt"]).unwrap();
        let net = &c.train.net;
        assert_eq!(net.method(648), Method::Bfgs);
        assert_eq!(net.method(DENSE_BFGS_MAX), Method::Bfgs);
        assert_eq!(net.method(5448), Method::Lbfgs(LBFGS_PAIRS));
        assert_eq!(net.hidden_activation(), Activation::FastTanh);
        let ss = NetArgs {
            state_space: true,
            ..net.clone()
        };
        assert_eq!(ss.hidden_activation(), Activation::Tanh);
        let c = Cli::try_parse_from([
            "train",
            "--data",
            "x.csv",
            "--out",
            "m.rvnt",
            "--lbfgs",
            "5",
            "--activation",
            "tanh",
        ])
        .unwrap();
        assert_eq!(c.train.net.method(100), Method::Lbfgs(5));
        assert_eq!(c.train.net.hidden_activation(), Activation::Tanh);
    }

    #[test]
    fn iterations_not_the_clock_decide_when_training_ends() {
        // No default time limit (a slow machine must not change the
        // result); one only when the user asks.
        let c = Cli::try_parse_from(["train", "--data", "x.csv", "--out", "m.rvnt"]).unwrap();
        assert!(c.train.net.time_limit().is_infinite());
        assert!(c.train.net.check().is_ok());
        let c = Cli::try_parse_from([
            "train",
            "--data",
            "x.csv",
            "--out",
            "m.rvnt",
            "--time-limit",
            "30",
        ])
        .unwrap();
        assert_eq!(c.train.net.time_limit(), 30.0);
        for model in [ModelFamily::Network, ModelFamily::Statespace] {
            let net = NetArgs {
                state_space: model == ModelFamily::Statespace,
                ..c.train.net.clone()
            };
            assert_eq!(net.settings().time_limit, 30.0);
        }
    }
}
