//! The architecture and solver flags of `rovnet train` ([`NetArgs`]) and
//! their conversion into a plain [`Recipe`].

use crate::error::Result;
pub use crate::identify::recipe::{ModelFamily, Recipe};
use dynnet::Activation;
use std::path::PathBuf;

/// Architecture and solver options.
#[derive(Debug, Clone, clap::Args)]
pub struct NetArgs {
    /// Hidden layer widths, e.g. 16 or 16,8 (default 16; the state-space
    /// model: one or two tanh layers, e.g. 32 or 32,32, default 32).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(1..=64))]
    pub hidden: Vec<u8>,
    /// Filter order of the hidden neurons [default: 2].
    #[arg(long, value_parser = crate::cli::whole::<u8>)]
    pub order: Option<u8>,
    /// Filter order of the output neurons [default: 2].
    #[arg(long, value_parser = crate::cli::whole::<u8>)]
    pub output_order: Option<u8>,
    /// Hidden activation. Default for the network: fast-tanh, the rational
    /// tanh the demo trains and the firmware flies (one division, no `exp`;
    /// within 2e-4 of tanh). Default for the state-space model: tanh
    /// (libm), the more accurate of the two (BENCHMARKS.md); pass fast-tanh
    /// to fly it on an MCU in fewer instructions per step, as the demo
    /// does. The state-space model takes tanh or fast-tanh.
    #[arg(long, value_enum)]
    pub activation: Option<Act>,
    /// Neurons without bias.
    #[arg(long)]
    pub no_bias: bool,
    /// Samples at the start of each sequence excluded from the cost
    /// [default: 0].
    #[arg(long, value_parser = crate::cli::whole::<usize>)]
    pub burn_in: Option<usize>,
    /// BFGS iteration cap (default 300; the state-space model: per window
    /// stage, default 800).
    #[arg(long, value_parser = crate::cli::whole::<usize>)]
    pub iters: Option<usize>,
    /// Wall-clock limit, s, shared by the restarts (and the state-space
    /// model's window stages); default none: --iters and --patience decide.
    #[arg(long)]
    pub time_limit: Option<f64>,
    /// Scale V(0) by sᵀr/rᵀr after the first step (the textbook start)
    /// instead of the paper's V(0) = I, the default because it reaches the
    /// same cost in fewer iterations on the demo's data (BENCHMARKS.md).
    #[arg(long)]
    pub scaled_start: bool,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 1, value_parser = crate::cli::whole::<u64>)]
    pub seed: u64,
    /// Stop after this many iterations without a better validation cost
    /// (default 40; the state-space model: 100, in its last stage).
    #[arg(long, value_parser = crate::cli::whole::<usize>)]
    pub patience: Option<usize>,
    /// Use L-BFGS with this many correction pairs instead of dense BFGS
    /// (for large networks: O(m·P) instead of O(P²) per iteration).
    /// Default: dense BFGS up to 2,000 trainable parameters, L-BFGS with 20
    /// pairs above (the dense matrix of 5,448 parameters alone is 237 MB).
    #[arg(long, value_name = "M", value_parser = crate::cli::whole::<usize>)]
    pub lbfgs: Option<usize>,
    /// Seeded random restarts (seed, seed+1, …; at most 1,000, within
    /// --time-limit); the best on validation is kept.
    #[arg(long, default_value_t = 1, value_parser = crate::cli::whole::<usize>)]
    pub restarts: usize,
    /// Checkpoint file (written atomically every --checkpoint-every iterations).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Iterations between checkpoints.
    #[arg(long, default_value_t = 10, value_parser = crate::cli::whole::<usize>)]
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
}

/// Hidden activation choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Act {
    /// The hyperbolic tangent, output in (−1, 1).
    Tanh,
    /// The logistic sigmoid `1 / (1 + e^−x)`, output in (0, 1).
    Logistic,
    /// Rational approximation of tanh (fast on the MCU).
    FastTanh,
}

impl Act {
    /// The activation this choice names.
    pub fn activation(self) -> Activation {
        match self {
            Act::Tanh => Activation::Tanh,
            Act::Logistic => Activation::Logistic,
            Act::FastTanh => Activation::FastTanh,
        }
    }
}

impl NetArgs {
    /// The recipe these flags ask for when training `family`: the flags
    /// given, the family's defaults for the rest, checked.
    pub fn recipe(&self, family: ModelFamily) -> Result<Recipe> {
        let d = Recipe::of(family);
        let r = Recipe {
            family,
            hidden: if self.hidden.is_empty() {
                d.hidden
            } else {
                self.hidden.clone()
            },
            order: self.order.unwrap_or(d.order),
            output_order: self.output_order.unwrap_or(d.output_order),
            activation: self.activation.map_or(d.activation, Act::activation),
            bias: !self.no_bias,
            burn_in: self.burn_in.unwrap_or(d.burn_in),
            iters: self.iters.unwrap_or(d.iters),
            time_limit: self.time_limit.unwrap_or(f64::INFINITY),
            scaled_start: self.scaled_start,
            seed: self.seed,
            patience: self.patience.unwrap_or(d.patience),
            lbfgs: self.lbfgs,
            restarts: self.restarts,
            checkpoint: self.checkpoint.clone(),
            checkpoint_every: self.checkpoint_every,
            resume: self.resume,
            arx_orders: self.arx_orders,
            allow_unbounded: self.allow_unbounded,
            latent: d.latent,
            past: d.past,
            integrate: d.integrate,
        };
        r.check()?;
        Ok(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::identify::bfgs::Method;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        net: NetArgs,
    }

    fn recipe(args: &[&str], family: ModelFamily) -> Result<Recipe> {
        use clap::{CommandFactory, FromArgMatches};
        let m = crate::cli::negative_numbers(Cli::command())
            .try_get_matches_from(std::iter::once("train").chain(args.iter().copied()))
            .unwrap();
        Cli::from_arg_matches(&m).unwrap().net.recipe(family)
    }

    #[test]
    fn flags_not_given_take_the_family_defaults() {
        assert_eq!(
            recipe(&[], ModelFamily::Network).unwrap(),
            Recipe::network()
        );
        assert_eq!(
            recipe(&[], ModelFamily::Statespace).unwrap(),
            Recipe::state_space()
        );
        let r = recipe(
            &["--lbfgs", "5", "--activation", "tanh", "--time-limit", "30"],
            ModelFamily::Network,
        )
        .unwrap();
        assert_eq!(r.method(100), Method::Lbfgs(5));
        assert_eq!(r.activation, Activation::Tanh);
        assert_eq!(r.time_limit, 30.0);
        assert_eq!(r.settings().time_limit, 30.0);
    }

    #[test]
    fn flags_training_cannot_run_with_are_errors_naming_the_flag() {
        for (args, flag) in [
            (&["--iters", "0"][..], "--iters"),
            (&["--restarts", "0"], "--restarts"),
            (&["--time-limit", "-1"], "--time-limit"),
        ] {
            let e = recipe(args, ModelFamily::Network).unwrap_err().to_string();
            assert!(e.contains(flag), "{e}");
        }
        let e = recipe(&["--activation", "logistic"], ModelFamily::Statespace)
            .unwrap_err()
            .to_string();
        assert!(e.contains("logistic"), "{e}");
        assert!(recipe(&["--activation", "logistic"], ModelFamily::Network).is_ok());
    }
}
