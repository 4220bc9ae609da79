//! `rovnet train`: its arguments and their conversion into a
//! [`TrainConfig`].

pub use crate::cli::net::*;
pub use crate::commands::train::TrainConfig;
use crate::data::sequences::CurrentMode;
use crate::error::{bail, Result};
pub use crate::identify::recipe::Attitude;
use std::path::PathBuf;

/// Identify a dynamic neural network from CSV logs with BFGS.
///
/// The network is run freely from rest over each whole sequence (simulation
/// error, not one-step prediction) and its exact gradient is computed by
/// back-propagation through time. Writes the model (postcard, for the
/// controller) and a JSON report with the cost per iteration.
///
/// Example:
///
///   rovnet train --data run1.csv --data run2.csv --val val.csv --out model.rvnt
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct TrainArgs {
    /// Training CSV files (one sequence each, regular sampling).
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Validation CSV files (early stop and model selection).
    #[arg(long)]
    pub val: Vec<PathBuf>,
    /// Model file to write.
    #[arg(long, short)]
    pub out: PathBuf,
    /// JSON report (default: the model path with .json).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Input columns (default: every tau_* column of the training data that
    /// is not constant; the constant ones are named in a note).
    #[arg(long, value_delimiter = ',')]
    pub inputs: Vec<String>,
    /// Output columns.
    #[arg(long, value_delimiter = ',', default_value = "u,v,w,p,q,r")]
    pub outputs: Vec<String>,
    /// How current columns are used.
    #[arg(long, value_enum, default_value = "relative")]
    pub current: CurrentMode,
    /// Resample irregular logs to this sample time, s (inputs held, states
    /// interpolated). Without it, irregular sampling is an error.
    #[arg(long, value_name = "DT", conflicts_with = "dt")]
    pub resample: Option<f64>,
    /// Files without a time column: their rows are samples DT seconds
    /// apart (a file with a `t` column must be sampled at DT).
    #[arg(long, value_name = "DT")]
    pub dt: Option<f64>,
    /// With --resample: a gap longer than this (s) splits the log into
    /// separate sequences (default 5·DT).
    #[arg(long, value_name = "S", requires = "resample")]
    pub max_gap: Option<f64>,
    /// Model family: `network` (the paper's dynamic network) or
    /// `statespace` (recurrent state-space model x(k+1) = x(k) + Δt·S⊙MLP;
    /// its state is the outputs plus roll and pitch; one or two --hidden
    /// widths, --iters per --windows stage).
    #[arg(long, value_enum, default_value = "network")]
    pub model: ModelFamily,
    /// How the state-space model carries the attitude (when the data has
    /// phi and theta): `gravity`, the gravity direction in body axes
    /// g_x g_y g_z (continuous through φ = ±π, no tan θ singularity), or
    /// `euler`, raw roll and pitch (vehicles that stay near level).
    #[arg(long, value_enum, default_value = "gravity")]
    pub attitude: Attitude,
    /// State-space training windows in seconds, growing (0 = whole sequence).
    #[arg(long, value_delimiter = ',', default_value = "6,30,0")]
    pub windows: Vec<f64>,
    /// Latent states of the state-space model: N states no column
    /// measures (thruster spin-up, a tether, a sensor's lag; all but the
    /// outputs of input-output data), after the measured ones, started at
    /// each window by a linear encoder from --past samples of the measured
    /// states and inputs, and trained with the model (0: none).
    #[arg(long = "states", value_name = "N", default_value_t = 0)]
    pub latent: usize,
    /// Past samples the latent states' encoder reads.
    #[arg(long, value_name = "K", default_value_t = 10)]
    pub past: usize,
    /// States of the state-space model that integrate (e.g. a position
    /// whose velocity the latent states carry, as EMPS's axis): their
    /// increment is a read-out of the other states and the inputs, and
    /// they never feed back, so the rest of the model stays contracting.
    /// Their boundedness is checked on that increment.
    #[arg(long, value_delimiter = ',', value_name = "STATE,...")]
    pub integrate: Vec<String>,
    /// Also check whether the data suffice: train the same recipe again on
    /// the first 25 % and 50 % of each training file, score every model
    /// (and ARX) in free run on --val, and report the FIT against the
    /// amount of data: a sentence per model, "sufficiency" in the JSON
    /// report, and a figure beside the model (`<out>_data_sufficiency.png`
    /// and `.svg`). Takes about 1.75× the training time.
    #[arg(long, requires = "val")]
    pub sufficiency: bool,
    /// Architecture and solver.
    #[command(flatten)]
    pub net: NetArgs,
}

impl TrainArgs {
    /// The training these flags ask for: the recipe with the family's
    /// defaults, `name:unit` split off the column names, the sampling;
    /// notes for flags of the other family, errors for flags training
    /// cannot run with. The data is not read here.
    pub fn config(&self) -> Result<TrainConfig> {
        self.check_family()?;
        let mut recipe = self.net.recipe(self.model)?;
        recipe.latent = self.latent;
        recipe.past = self.past;
        recipe.integrate = self.integrate.clone();
        recipe.check()?;
        let (inputs, mut units) = if self.inputs.is_empty() {
            (None, vec![])
        } else {
            let (i, u) = crate::data::signals::split_units(&self.inputs, "--inputs")?;
            (Some(i), u)
        };
        let (outputs, out_units) = crate::data::signals::split_units(&self.outputs, "--outputs")?;
        units.extend(out_units);
        Ok(TrainConfig {
            data: self.data.clone(),
            val: self.val.clone(),
            out: self.out.clone(),
            report: self
                .report
                .clone()
                .unwrap_or_else(|| self.out.with_extension("json")),
            inputs,
            outputs,
            units,
            current: self.current,
            sampling: crate::cli::sampling(self.dt, self.resample, self.max_gap)?,
            attitude: self.attitude,
            windows: self.windows.clone(),
            sufficiency: self.sufficiency,
            recipe,
        })
    }

    /// Warnings for options of the other model family (they would be
    /// ignored without a word), and an error for a window schedule that does
    /// not grow.
    fn check_family(&self) -> Result<()> {
        let a = self;
        let ss = a.model == ModelFamily::Statespace;
        let n = &a.net;
        let mut ignored = vec![];
        if ss {
            if n.order != 2 || n.output_order != 2 {
                ignored.push("--order/--output-order (filter orders of the paper's network)");
            }
            if n.burn_in != 0 {
                ignored.push("--burn-in");
            }
        } else {
            if a.windows != [6.0, 30.0, 0.0] {
                ignored.push("--windows (state-space training windows)");
            }
            if a.attitude != Attitude::Gravity {
                ignored.push("--attitude (state-space states)");
            }
            if a.latent != 0 || a.past != 10 || !a.integrate.is_empty() {
                ignored.push("--states/--past/--integrate (the state-space model's states)");
            }
        }
        for o in ignored {
            eprintln!("note: {o} does not apply to --model {}: ignored", a.model);
        }
        if ss {
            let w: Vec<f64> = a
                .windows
                .iter()
                .map(|w| if *w <= 0.0 { f64::INFINITY } else { *w })
                .collect();
            if w.windows(2).any(|p| p[1] <= p[0]) {
                bail!(
                    "--windows {}: the window lengths must grow (e.g. 6,30,0; 0 = the whole sequence, last)",
                    a.windows
                        .iter()
                        .map(|v| crate::data::sequences::short(*v))
                        .collect::<Vec<_>>()
                        .join(",")
                );
            }
        }
        Ok(())
    }
}
