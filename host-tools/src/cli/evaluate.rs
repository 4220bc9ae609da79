//! `rovnet evaluate`: its arguments and the command.

use crate::error::Result;
use crate::evaluate::*;
use crate::report::*;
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
/// Each model's 30-minute free run at zero and full ± input is checked for
/// boundedness.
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
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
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
    /// Free run and the default horizons of `models` on `data`, nothing else.
    pub fn new(models: Vec<PathBuf>, data: Vec<PathBuf>) -> EvalArgs {
        EvalArgs {
            model: models,
            data,
            baseline: None,
            arx_data: vec![],
            arx_val: vec![],
            arx_orders: None,
            resample: None,
            dt: None,
            start: Start::Measured,
            horizons: None,
            burn_in: 60.0,
            plots: None,
            report: None,
            train_report: None,
            json: false,
        }
    }
}

/// Runs `rovnet evaluate` and prints the result.
pub fn evaluate_cmd(a: &EvalArgs) -> Result<()> {
    let ev = evaluate(a)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&ev)?);
    } else {
        if ev.models.iter().any(|m| m.kind == "arx") && a.arx_data.is_empty() {
            println!("(ARX fitted on the evaluated data itself: an optimistic baseline; give --arx-data for a fair one)");
        }
        println!("{}", table(&ev));
        for f in &ev.figures {
            println!("figure: {} (and .svg)", f.png.display());
        }
        if let Some(r) = &a.report {
            println!("report: {}", r.display());
        }
    }
    Ok(())
}
