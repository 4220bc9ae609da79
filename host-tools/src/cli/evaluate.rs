//! `rovnet evaluate`: its arguments and their conversion into an
//! [`EvalConfig`].

use crate::error::Result;
use crate::evaluate::{ArxBaseline, EvalConfig, Start};
use std::path::PathBuf;

/// A baseline model scored beside the given ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Baseline {
    /// Linear ARX, orders chosen on validation data.
    Arx,
}

/// Evaluate model files on CSV logs, side by side.
///
/// Each model is scored per output (RMSE, FIT %) in two ways:
///
/// * free run over each whole file: both models from the first measured
///   state (the paper's network from the least-squares steady state that
///   reproduces it; --start rest: from rest), never fed measured states
///   afterwards;
/// * horizon-H predictions: the file is cut into windows of H s, each
///   predicted from its start — the models from the measured state there
///   (--start rest: the network from rest after a burn-in on the preceding
///   --burn-in s of inputs), ARX from the measured past outputs — and
///   scored on the predicted samples only (not the start).
///
/// With --arx-data (or --baseline arx), a linear ARX model is scored too.
/// Each model's 30-minute free runs at zero, full ± and random input are
/// checked for boundedness.
///
/// Example:
///
///   rovnet evaluate --model net.rvnt --model ss.rvnt --data test.csv --arx-data train.csv --report report.html
#[derive(Debug, Clone, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct EvalArgs {
    /// Model file(s) written by `rovnet train` (either kind; repeat to compare).
    #[arg(long, required = true)]
    pub model: Vec<PathBuf>,
    /// Data files to evaluate on.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Fit an ARX baseline: on --arx-data if given, else on the evaluated
    /// data itself (an optimistic baseline).
    #[arg(long, value_enum)]
    pub baseline: Option<Baseline>,
    /// Training data for the ARX baseline (implies --baseline arx).
    #[arg(long)]
    pub arx_data: Vec<PathBuf>,
    /// Validation data on which the ARX orders are chosen (default: the
    /// last --arx-data file, or the last 30 % of a single one).
    #[arg(long)]
    pub arx_val: Vec<PathBuf>,
    /// Fix the ARX orders NA,NB,NK (NK = 0: a direct term) instead of
    /// choosing them.
    #[arg(long, value_name = "NA,NB,NK", value_parser = crate::identify::arx::parse_orders)]
    pub arx_orders: Option<(usize, usize, usize)>,
    /// Resample irregular logs to this sample time, s (inputs held, states
    /// interpolated, angles the short way round), as `rovnet train
    /// --resample`; usually the model's own sample time.
    #[arg(long, value_name = "DT", conflicts_with = "dt")]
    pub resample: Option<f64>,
    /// Files without a time column: their rows are samples DT seconds
    /// apart, as `rovnet train --dt`.
    #[arg(long, value_name = "DT")]
    pub dt: Option<f64>,
    /// How the paper's network starts each run: `measured` (the steady
    /// state whose output best reproduces the first measured output) or
    /// `rest` (the steady state of the first input; horizon windows then
    /// burn in on the preceding --burn-in s of inputs).
    #[arg(long, value_enum, default_value = "measured")]
    pub start: Start,
    /// Prediction horizons, s (windows of this length, each predicted from
    /// its start); default 10,60, those shorter than the longest file.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
    pub horizons: Option<Vec<f64>>,
    /// Seconds of preceding inputs the paper's network runs on (from rest)
    /// before each horizon window, to initialise its filter states.
    #[arg(long, default_value_t = 60.0)]
    pub burn_in: f64,
    /// Write the paper's figures (PNG and SVG) into this directory.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Write a report (.html, or markdown otherwise) referencing the figures.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Training report (JSON from `rovnet train`) of the first model for
    /// Fig. 11; default: each model's path with .json, if it exists.
    #[arg(long)]
    pub train_report: Option<PathBuf>,
    /// Print the metrics as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl EvalArgs {
    /// The evaluation these flags ask for (the values themselves are
    /// checked by [`crate::evaluate::evaluate`]). ARX is scored when any
    /// of its flags is given.
    pub fn config(&self) -> Result<EvalConfig> {
        let want_arx = self.baseline.is_some()
            || !self.arx_data.is_empty()
            || !self.arx_val.is_empty()
            || self.arx_orders.is_some();
        Ok(EvalConfig {
            models: self.model.clone(),
            data: self.data.clone(),
            arx: want_arx.then(|| ArxBaseline {
                data: self.arx_data.clone(),
                val: self.arx_val.clone(),
                orders: self.arx_orders,
            }),
            sampling: crate::cli::sampling(self.dt, self.resample, None)?,
            start: self.start,
            horizons: self.horizons.clone(),
            burn_in: self.burn_in,
            plots: self.plots.clone(),
            report: self.report.clone(),
            train_report: self.train_report.clone(),
        })
    }
}
