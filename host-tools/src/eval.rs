//! `rovnet evaluate`: any model on any log, run freely from rest, scored per
//! output (RMSE, FIT %), against ARX; the paper's figures and a report.

use crate::arx::Arx;
use crate::data::read_table;
use crate::pipeline::{load_sequences, CurrentMode};
use crate::train::{Norm, Sequence};
use anyhow::{anyhow, bail, Context, Result};
use dynnet::HostNetwork;
use std::path::{Path, PathBuf};

/// Evaluate model files on CSV logs, side by side.
///
/// Each model is scored per output (RMSE, FIT %) in two ways:
///
/// * free run over each whole file: the paper's network from rest, the
///   state-space model from the first measured state (neither is ever fed
///   measured states afterwards);
/// * horizon-H predictions: the file is cut into windows of H s, each
///   predicted from its start — the state-space model from the measured
///   state there, the paper's network (whose filter states have no physical
///   meaning and cannot be set from a measurement) from rest after a burn-in
///   on the preceding --burn-in s of inputs, ARX from the measured past
///   outputs.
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
    #[arg(long, value_parser = ["arx"])]
    pub baseline: Option<String>,
    /// Training data for the ARX baseline (implies --baseline arx).
    #[arg(long)]
    pub arx_data: Vec<PathBuf>,
    /// Validation data on which the ARX orders are chosen (default: the
    /// last --arx-data file, or the last 30 % of a single one).
    #[arg(long)]
    pub arx_val: Vec<PathBuf>,
    /// Fix the ARX orders NA,NB,NK (NK = 0: a direct term) instead of
    /// choosing them.
    #[arg(long, value_name = "NA,NB,NK", value_parser = crate::arx::parse_orders)]
    pub arx_orders: Option<(usize, usize, usize)>,
    /// Resample irregular logs to this sample time, s (inputs held, states
    /// interpolated, angles the short way round), as `rovnet train
    /// --resample`; usually the model's own sample time.
    #[arg(long, value_name = "DT")]
    pub resample: Option<f64>,
    /// How the paper's network starts each run: `measured` (the steady
    /// state whose output best reproduces the first measured output) or
    /// `rest` (the steady state of the first input; horizon windows then
    /// burn in on the preceding --burn-in s of inputs).
    #[arg(long, value_enum, default_value = "measured")]
    pub start: Start,
    /// Prediction horizons, s (windows of this length, each predicted from
    /// its start).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "10,60",
        allow_hyphen_values = true
    )]
    pub horizons: Vec<f64>,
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
            start: Start::Measured,
            horizons: vec![10.0, 60.0],
            burn_in: 60.0,
            plots: None,
            report: None,
            train_report: None,
            json: false,
        }
    }
}

/// How the paper's network starts a free run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Start {
    /// The steady state whose output best reproduces the first measured
    /// output (least squares): for logs that start in motion, or at rest
    /// with a non-zero first command.
    Measured,
    /// The steady state of the first input.
    Rest,
}

/// Starts `net` from the measured output `y0`: at the steady state of the
/// constant input `u*` whose steady output is closest to `y0` in the
/// network's normalised output units (Levenberg–Marquardt over `u*`, from
/// the first input `u_first` and from the mean input; `u*` kept within ±4
/// standard deviations of the training inputs). Returns the residual
/// (root-mean-square, normalised).
pub fn reset_to_measured(net: &mut HostNetwork<f64>, u_first: &[f64], y0: &[f64]) -> f64 {
    let (n_in, n_out) = (net.n_inputs(), net.n_outputs());
    let mut flat = vec![0.0; net.param_count()];
    net.to_flat(&mut flat);
    let (in_mean, in_std) = (flat[..n_in].to_vec(), flat[n_in..2 * n_in].to_vec());
    let out_std = flat[2 * n_in + n_out..2 * n_in + 2 * n_out].to_vec();
    let mut y = vec![0.0; n_out];
    let mut u = vec![0.0; n_in];
    // Residual of the normalised input z.
    let mut resid = |net: &mut HostNetwork<f64>, z: &[f64], r: &mut [f64]| -> f64 {
        for i in 0..n_in {
            u[i] = in_mean[i] + in_std[i] * z[i].clamp(-4.0, 4.0);
        }
        if net.reset_to_rest(&u, &mut y).is_err() {
            return f64::INFINITY;
        }
        let mut s = 0.0;
        for o in 0..n_out {
            r[o] = (y[o] - y0[o]) / out_std[o];
            s += r[o] * r[o];
        }
        if s.is_finite() {
            s
        } else {
            f64::INFINITY
        }
    };
    let z_first: Vec<f64> = (0..n_in)
        .map(|i| ((u_first[i] - in_mean[i]) / in_std[i]).clamp(-4.0, 4.0))
        .collect();
    let mut best = (f64::INFINITY, z_first.clone());
    let mut r = vec![0.0; n_out];
    let mut rp = vec![0.0; n_out];
    for start in [z_first, vec![0.0; n_in]] {
        let mut z = start;
        let mut f = resid(net, &z, &mut r);
        let mut lambda = 1e-3;
        for _ in 0..40 {
            if !f.is_finite() || f < 1e-14 {
                break;
            }
            // Forward-difference Jacobian (n_out × n_in).
            let mut jac = vec![vec![0.0; n_in]; n_out];
            for i in 0..n_in {
                let mut zp = z.clone();
                let h = 1e-6 * (1.0 + z[i].abs());
                zp[i] += h;
                resid(net, &zp, &mut rp);
                for o in 0..n_out {
                    jac[o][i] = (rp[o] - r[o]) / h;
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut a = vec![vec![0.0; n_in]; n_in];
                let mut g = vec![0.0; n_in];
                for i in 0..n_in {
                    for o in 0..n_out {
                        g[i] -= jac[o][i] * r[o];
                        for j in 0..n_in {
                            a[i][j] += jac[o][i] * jac[o][j];
                        }
                    }
                    a[i][i] += lambda * (1.0 + a[i][i]);
                }
                let step = solve_small(a, g);
                let zn: Vec<f64> = z
                    .iter()
                    .zip(&step)
                    .map(|(a, b)| (a + b).clamp(-4.0, 4.0))
                    .collect();
                let fn_ = resid(net, &zn, &mut rp);
                if fn_ < f {
                    z = zn;
                    f = fn_;
                    r.copy_from_slice(&rp);
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = true;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        if f < best.0 {
            best = (f, z);
        }
    }
    resid(net, &best.1, &mut r);
    (best.0 / n_out as f64).sqrt()
}

/// Solves a small dense system by Gaussian elimination with partial
/// pivoting (zero for a singular direction).
fn solve_small(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for c in 0..n {
        let p = (c..n)
            .max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))
            .unwrap_or(c);
        a.swap(c, p);
        b.swap(c, p);
        let d = a[c][c];
        if d.abs() < 1e-300 {
            continue;
        }
        for i in c + 1..n {
            let f = a[i][c] / d;
            for j in c..n {
                a[i][j] -= f * a[c][j];
            }
            b[i] -= f * b[c];
        }
    }
    let mut x = vec![0.0; n];
    for i in (0..n).rev() {
        let s: f64 = (i + 1..n).map(|j| a[i][j] * x[j]).sum();
        x[i] = if a[i][i].abs() > 1e-300 {
            (b[i] - s) / a[i][i]
        } else {
            0.0
        };
    }
    x
}

/// A model file loaded for evaluation (in f64).
#[derive(Debug)]
pub struct LoadedModel {
    /// The network (paper) or the state-space model.
    pub kind: Kind,
    /// Parameters in the file.
    pub params: usize,
    /// Sample time, s.
    pub sample_time: f64,
    /// Input names.
    pub inputs: Vec<String>,
    /// Input units (`"1"` unitless, `""` unknown).
    pub input_units: Vec<String>,
    /// Output names.
    pub outputs: Vec<String>,
    /// Output units.
    pub output_units: Vec<String>,
    /// Each input's training range, when the file records it.
    pub input_range: Option<Vec<[f64; 2]>>,
    /// Each output's largest training magnitude, when the file records it.
    pub output_absmax: Option<Vec<f64>>,
    /// The model file's format version.
    pub version: u16,
    /// Training record (the file's notes, JSON by convention).
    pub metadata: serde_json::Value,
    /// How the current was used in training.
    pub current: CurrentMode,
    /// How the paper's network starts a run (the state-space model always
    /// starts from the measured state).
    pub start: Start,
}

/// The two model families.
#[derive(Debug)]
pub enum Kind {
    /// The paper's dynamic feedforward network, run from rest.
    Network(Box<HostNetwork<f64>>),
    /// The recurrent state-space model, started from the measured state;
    /// the names of all its states (outputs first).
    StateSpace(Box<crate::ss_train::HostStateSpace>, Vec<String>),
}

impl LoadedModel {
    /// Names of the columns the model needs as targets / initial state.
    pub fn state_names(&self) -> Vec<String> {
        match &self.kind {
            Kind::Network(_) => self.outputs.clone(),
            Kind::StateSpace(_, names) => names.clone(),
        }
    }

    /// `"network"` or `"statespace"`.
    pub fn kind_name(&self) -> &'static str {
        match &self.kind {
            Kind::Network(_) => "network",
            Kind::StateSpace(..) => "statespace",
        }
    }

    /// Free run over a sequence (inputs `x`, measured states `y`, columns as
    /// [`LoadedModel::state_names`]): the network from rest, the
    /// state-space model from the first measured state. Returns the outputs.
    pub fn run(&mut self, x: &[Vec<f64>], y: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.predict(x, y, 0, x.len(), 0)
    }

    /// Outputs over samples `k0..end`, predicted from `k0`: the state-space
    /// model from the measured state `y[k0]`; the network from rest after
    /// running on the `burn_in` inputs before `k0` (fewer at the start).
    pub fn predict(
        &mut self,
        x: &[Vec<f64>],
        y: &[Vec<f64>],
        k0: usize,
        end: usize,
        burn_in: usize,
    ) -> Vec<Vec<f64>> {
        match &mut self.kind {
            Kind::Network(net)
                if self.start == Start::Measured && y.get(k0).is_some_and(|r| !r.is_empty()) =>
            {
                let mut out = vec![0.0; net.n_outputs()];
                reset_to_measured(net, &x[k0], &y[k0]);
                x[k0..end]
                    .iter()
                    .map(|u| {
                        if net.step(u, &mut out).is_err() {
                            out.fill(f64::NAN);
                        }
                        out.clone()
                    })
                    .collect()
            }
            Kind::Network(net) => {
                let b = k0.saturating_sub(burn_in);
                let mut out = run_free(net, &x[b..end]);
                out.drain(..k0 - b);
                out
            }
            Kind::StateSpace(m, _) => {
                let n_out = m.shape().n_out;
                let _ = m.set_state(&y[k0]);
                let mut out = vec![0.0; n_out];
                x[k0..end]
                    .iter()
                    .map(|u| {
                        let _ = m.step(u, &mut out);
                        out.clone()
                    })
                    .collect()
            }
        }
    }

    /// Output after `steps` steps of the constant input `u` from rest
    /// (velocities zero; the state-space model's other states zero too),
    /// every output's largest magnitude, and the spread of the last 10 %.
    pub fn hold(&mut self, u: &[f64], steps: usize) -> (Vec<f64>, Vec<f64>) {
        let n_out = self.outputs.len();
        let mut y = vec![0.0; n_out];
        let mut max_abs = vec![0.0f64; n_out];
        let (mut lo, mut hi) = (vec![f64::INFINITY; n_out], vec![f64::NEG_INFINITY; n_out]);
        let tail = steps - steps / 10;
        let zero = vec![0.0; u.len()];
        match &mut self.kind {
            Kind::Network(net) => {
                let _ = net.reset_to_rest(&zero, &mut y);
            }
            Kind::StateSpace(m, names) => {
                let _ = m.set_state(&rest_state(names));
            }
        }
        for k in 0..steps {
            let ok = match &mut self.kind {
                Kind::Network(net) => net.step(u, &mut y).is_ok(),
                Kind::StateSpace(m, _) => m.step(u, &mut y).is_ok(),
            };
            for i in 0..n_out {
                let v = if ok && y[i].is_finite() {
                    y[i]
                } else {
                    f64::INFINITY
                };
                max_abs[i] = max_abs[i].max(v.abs());
                if k >= tail {
                    lo[i] = lo[i].min(v);
                    hi[i] = hi[i].max(v);
                }
            }
        }
        let spread = (0..n_out).map(|i| hi[i] - lo[i]).collect();
        (max_abs, spread)
    }
}

/// The rest state of a state-space model with these states: zero
/// velocities and level attitude (the gravity direction `g_z = 1`).
pub fn rest_state(names: &[String]) -> Vec<f64> {
    names
        .iter()
        .map(|n| if n == "g_z" { 1.0 } else { 0.0 })
        .collect()
}

/// Loads and validates a model file.
pub fn load_model(path: &Path) -> Result<LoadedModel> {
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read model {}", path.display()))?;
    load_model_bytes(path, &bytes)
}

/// Loads and validates a model file's bytes (`path` names it in errors).
pub fn load_model_bytes(path: &Path, bytes: &[u8]) -> Result<LoadedModel> {
    let any = dynnet::HostModel::load(bytes)
        .map_err(|e| anyhow!("{}: invalid model file: {e}", path.display()))?;
    let meta = any.meta().clone();
    // Version 1 kept these in its free-text JSON; version 2 has typed
    // fields, and its notes are the training record.
    let notes: serde_json::Value = if meta.notes.is_empty() {
        serde_json::Value::Null
    } else {
        serde_json::from_str(meta.notes).map_err(|e| {
            anyhow!(
                "{}: the model's training notes are not valid JSON: {e}",
                path.display()
            )
        })?
    };
    let names = |c: &dynnet::model::Channels<'_>| c.iter().map(|c| c.name.to_string()).collect();
    let units = |c: &dynnet::model::Channels<'_>| {
        c.iter()
            .map(|c| {
                if meta.version >= 2 {
                    c.unit.to_string()
                } else {
                    crate::signals::unit_of(c.name).to_string()
                }
            })
            .collect()
    };
    let inputs: Vec<String> = names(&meta.inputs);
    let (input_range, output_absmax) = if meta.version >= 2 {
        let plain: Vec<[f64; 2]> = meta
            .inputs
            .iter()
            .filter(|c| !c.name.starts_with("current_b"))
            .filter_map(|c| c.range.map(|[a, b]| [a as f64, b as f64]))
            .collect();
        let abs: Vec<f64> = meta
            .outputs
            .iter()
            .filter_map(|c| c.range.map(|[a, b]| (a as f64).abs().max((b as f64).abs())))
            .collect();
        (
            Some(plain).filter(|v| !v.is_empty()),
            Some(abs).filter(|v| v.len() == meta.outputs.len()),
        )
    } else {
        let range = notes["input_range"].as_array().map(|v| {
            v.iter()
                .filter_map(|r| Some([r[0].as_f64()?, r[1].as_f64()?]))
                .collect()
        });
        let abs = notes["output_absmax"]
            .as_array()
            .map(|v| v.iter().filter_map(|x| x.as_f64()).collect());
        (range, abs)
    };
    let current = match meta.current {
        dynnet::CurrentUse::Input => CurrentMode::Input,
        dynnet::CurrentUse::Relative => CurrentMode::Relative,
        dynnet::CurrentUse::Ignored if meta.version < 2 && notes["current"] == "relative" => {
            CurrentMode::Relative
        }
        dynnet::CurrentUse::Ignored => CurrentMode::Ignore,
    };
    let params = any.param_count();
    let kind = match &any {
        dynnet::AnyModel::Network(m) => {
            let mut flat = vec![0.0f32; m.network.param_count()];
            m.network.to_flat(&mut flat);
            let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
            Kind::Network(Box::new(
                HostNetwork::<f64>::from_flat(m.network.n_inputs(), m.network.shapes(), &flat64)
                    .map_err(|e| anyhow!("{}: {e}", path.display()))?,
            ))
        }
        dynnet::AnyModel::StateSpace(m) => {
            let shape = m.model.shape();
            let mut flat = vec![0.0f32; m.model.param_count()];
            m.model.to_flat(&mut flat);
            let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
            let model =
                crate::ss_train::HostStateSpace::from_flat(shape, meta.sample_time as f64, &flat64)
                    .map_err(|e| anyhow!("{}: {e}", path.display()))?;
            let states: Vec<String> = if meta.version >= 2 {
                meta.states.iter().map(|s| s.to_string()).collect()
            } else {
                notes["states"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|v| v.as_str().map(String::from))
                            .collect()
                    })
                    .unwrap_or_default()
            };
            if states.len() != shape.nx {
                bail!(
                    "{}: the model file lacks the names of its {} states",
                    path.display(),
                    shape.nx
                );
            }
            Kind::StateSpace(Box::new(model), states)
        }
    };
    Ok(LoadedModel {
        kind,
        params,
        sample_time: meta.sample_time as f64,
        input_units: units(&meta.inputs),
        outputs: names(&meta.outputs),
        output_units: units(&meta.outputs),
        input_range,
        output_absmax,
        version: meta.version,
        inputs,
        metadata: notes,
        current,
        start: Start::Measured,
    })
}

pub use crate::train::run_free;

/// Dead reckoning: NED positions from body linear velocities and attitude
/// (trapezoidal rule on `ṗ = R(Θ)·v`), starting at `p0`.
pub fn dead_reckon(
    t: &[f64],
    p0: [f64; 3],
    attitude: &[[f64; 3]],
    v_body: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    let mut p = p0;
    let mut out = Vec::with_capacity(t.len());
    let ned = |k: usize| {
        dynamics::kinematics::body_to_ned(
            attitude[k][0],
            attitude[k][1],
            attitude[k][2],
            &v_body[k],
        )
    };
    for k in 0..t.len() {
        if k > 0 {
            let (a, b) = (ned(k - 1), ned(k));
            let dt = t[k] - t[k - 1];
            for i in 0..3 {
                p[i] += 0.5 * dt * (a[i] + b[i]);
            }
        }
        out.push(p);
    }
    out
}

/// Metrics of one model on a set of sequences.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Metrics {
    /// FIT % per output.
    pub fit: Vec<f64>,
    /// RMSE per output, physical units.
    pub rmse: Vec<f64>,
}

/// Metrics of horizon-H predictions.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HorizonMetrics {
    /// H, s.
    pub seconds: f64,
    /// FIT and RMSE per output over all windows.
    #[serde(flatten)]
    pub metrics: Metrics,
}

/// One case of the boundedness check.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HoldCase {
    /// `zero`, `full+` or `full-`.
    pub case: String,
    /// The constant input.
    pub input: Vec<f64>,
    /// Largest |output| over the run, per output.
    pub max_abs: Vec<f64>,
    /// max − min over the last 10 % of the run, per output.
    pub final_spread: Vec<f64>,
}

/// The boundedness check: 30 minutes of free run at zero, full positive
/// and full negative input; bounded when every output stays finite and
/// within `bound` (3× the largest |output| of the reference data).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Stability {
    /// Length of each run, s.
    pub seconds: f64,
    /// Per output.
    pub bound: Vec<f64>,
    /// The three runs.
    pub cases: Vec<HoldCase>,
    /// All runs bounded.
    pub bounded: bool,
}

/// One model's scores.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelEval {
    /// `network`, `statespace` or `ARX` (with the file stem when two
    /// models share a kind).
    pub label: String,
    /// `network`, `statespace` or `arx`.
    pub kind: String,
    /// Model file (none for ARX).
    pub file: Option<PathBuf>,
    /// Parameters.
    pub params: usize,
    /// Free run of each whole sequence.
    pub free: Metrics,
    /// Horizon-H predictions, per H.
    pub horizon: Vec<HorizonMetrics>,
    /// Boundedness check (trained models only).
    pub stability: Option<Stability>,
}

/// What an evaluation produced.
#[derive(Debug, serde::Serialize)]
pub struct Evaluation {
    /// Output names.
    pub outputs: Vec<String>,
    /// Output units, from the (first) model file (`"1"` unitless, `""`
    /// unknown).
    pub units: Vec<String>,
    /// Horizons, s.
    pub horizons: Vec<f64>,
    /// Burn-in of the paper's network before each horizon window, s.
    pub burn_in: f64,
    /// The models (ARX last, if asked for).
    pub models: Vec<ModelEval>,
    /// Figure files written.
    pub figures: Vec<PathBuf>,
    /// The ARX baseline's orders and how they were chosen.
    pub arx: Option<crate::arx::OrderSelection>,
    /// How the paper's network started each run.
    pub network_start: Start,
}

fn metrics(seqs: &[Sequence], preds: &[Vec<Vec<f64>>], n: usize) -> Metrics {
    let (fit, rmse) = crate::pipeline::scores(seqs, preds, n);
    Metrics { fit, rmse }
}

/// Window starts `0, hs, 2·hs, …` of a sequence of length `n`.
fn window_starts(n: usize, hs: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..n)
        .step_by(hs.max(1))
        .map(move |k| (k, (k + hs.max(1)).min(n)))
}

/// Horizon-H predictions of `predict(k0, end)` over all windows of all
/// sequences, scored against the targets.
fn horizon_metrics(
    seqs: &[Sequence],
    n_out: usize,
    h_s: f64,
    dt: f64,
    mut predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
) -> HorizonMetrics {
    let hs = ((h_s / dt).round() as usize).max(1);
    let preds: Vec<Vec<Vec<f64>>> = seqs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            window_starts(s.x.len(), hs)
                .flat_map(|(k0, end)| predict(i, k0, end))
                .collect()
        })
        .collect();
    HorizonMetrics {
        seconds: h_s,
        metrics: metrics(seqs, &preds, n_out),
    }
}

/// The model's 30-minute runs at zero and full ± input. `range` gives each
/// input's (min, max) (inputs named `current_b*` are held at 0); `absmax`
/// each output's largest magnitude in the reference data.
pub fn stability(
    model: &mut LoadedModel,
    range: &[(f64, f64)],
    absmax: &[f64],
    seconds: f64,
) -> Stability {
    let steps = ((seconds / model.sample_time).round() as usize).max(10);
    let names = model.inputs.clone();
    let level = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f64> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                if n.starts_with("current_b") {
                    0.0
                } else {
                    range.get(i).map(|r| f(r.0, r.1)).unwrap_or(0.0)
                }
            })
            .collect()
    };
    let bound: Vec<f64> = absmax.iter().map(|a| 3.0 * a.max(1e-3)).collect();
    let mut cases = vec![];
    for (name, u) in [
        ("zero", level(&|_, _| 0.0)),
        ("full+", level(&|_, hi| hi)),
        ("full-", level(&|lo, _| lo)),
    ] {
        let (max_abs, final_spread) = model.hold(&u, steps);
        cases.push(HoldCase {
            case: name.into(),
            input: u,
            max_abs,
            final_spread,
        });
    }
    let bounded = cases.iter().all(|c| {
        c.max_abs
            .iter()
            .zip(&bound)
            .all(|(m, b)| m.is_finite() && m <= b)
    });
    Stability {
        // steps·dt, to the millisecond (dt comes from an f32 field).
        seconds: (steps as f64 * model.sample_time * 1e3).round() / 1e3,
        bound,
        cases,
        bounded,
    }
}

/// Per-column (min, max) and largest magnitude over sequences.
pub fn ranges(rows: impl Iterator<Item = Vec<f64>>) -> (Vec<(f64, f64)>, Vec<f64>) {
    let mut r: Vec<(f64, f64)> = vec![];
    for row in rows {
        if r.is_empty() {
            r = vec![(f64::INFINITY, f64::NEG_INFINITY); row.len()];
        }
        for (i, v) in row.iter().enumerate() {
            r[i] = (r[i].0.min(*v), r[i].1.max(*v));
        }
    }
    let absmax = r.iter().map(|(a, b)| a.abs().max(b.abs())).collect();
    (r, absmax)
}

/// Runs an evaluation.
pub fn evaluate(a: &EvalArgs) -> Result<Evaluation> {
    if a.model.is_empty() {
        bail!("no --model given");
    }
    // Every output path before the work.
    if let Some(r) = &a.report {
        crate::atomic::check_writable(r)?;
    }
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow!("cannot create plot directory {}: {e}", dir.display()))?;
        crate::atomic::check_writable(&dir.join("fig8_control.png"))?;
    }
    if a.horizons.iter().any(|h| !(*h > 0.0) || !h.is_finite()) {
        bail!("--horizons must be seconds > 0 (got {:?})", a.horizons);
    }
    if !(a.burn_in >= 0.0) || !a.burn_in.is_finite() {
        bail!("--burn-in must be seconds ≥ 0 (got {})", a.burn_in);
    }
    let resample = match a.resample {
        Some(dt) if !(dt > 0.0) || !dt.is_finite() => {
            bail!("--resample must be > 0 s (got {dt})")
        }
        Some(dt) => Some(crate::pipeline::Resample {
            dt,
            max_gap: 5.0 * dt,
        }),
        None => None,
    };
    let mut models: Vec<LoadedModel> = a
        .model
        .iter()
        .map(|p| load_model(p))
        .collect::<Result<_>>()?;
    for m in models.iter_mut() {
        m.start = a.start;
    }
    let first = &models[0];
    for (m, p) in models.iter().zip(&a.model).skip(1) {
        if m.outputs != first.outputs || m.sample_time != first.sample_time {
            bail!(
                "{}: outputs {} at {} s differ from {}'s {} at {} s: only models of the same outputs and rate compare",
                p.display(),
                m.outputs.join(","),
                m.sample_time as f32,
                a.model[0].display(),
                first.outputs.join(","),
                first.sample_time as f32
            );
        }
    }
    let outputs = first.outputs.clone();
    let n_out = outputs.len();
    let mut evals = vec![];
    let mut all_preds = vec![];
    let mut target_seqs: Option<Vec<Sequence>> = None;
    let mut dt = first.sample_time;
    let plain = |m: &LoadedModel| -> Vec<String> {
        m.inputs
            .iter()
            .filter(|n| !n.starts_with("current_b"))
            .cloned()
            .collect()
    };
    // ARX and the figures use the first model's inputs and targets.
    let (arx_inputs, current) = (plain(first), first.current);
    // A kind that appears twice is labelled with the file stems.
    let kinds: Vec<&'static str> = models.iter().map(|m| m.kind_name()).collect();
    for (mi, model) in models.iter_mut().enumerate() {
        let plain_inputs = plain(model);
        let (full, d) = load_sequences(
            &a.data,
            &plain_inputs,
            &model.state_names(),
            model.current,
            resample,
        )?;
        dt = d;
        if (dt - model.sample_time).abs() > 1e-4 * model.sample_time {
            bail!(
                "the data's sample time {dt} s differs from the model's {} s (resample the data, or train a model at this rate)",
                model.sample_time
            );
        }
        // Targets are the outputs (the leading states).
        let seqs: Vec<Sequence> = full
            .iter()
            .map(|s| Sequence {
                name: s.name.clone(),
                x: s.x.clone(),
                y: s.y.iter().map(|r| r[..n_out].to_vec()).collect(),
            })
            .collect();
        let preds: Vec<Vec<Vec<f64>>> = full.iter().map(|s| model.run(&s.x, &s.y)).collect();
        let burn = (a.burn_in / dt).round() as usize;
        let horizon = a
            .horizons
            .iter()
            .map(|&h| {
                horizon_metrics(&seqs, n_out, h, dt, |i, k0, end| {
                    model.predict(&full[i].x, &full[i].y, k0, end, burn)
                })
            })
            .collect();
        // Boundedness: the training data's ranges when the file has them.
        let meta_range: Option<Vec<(f64, f64)>> = model
            .input_range
            .as_ref()
            .map(|v| v.iter().map(|[a, b]| (*a, *b)).collect());
        let meta_abs = model.output_absmax.clone();
        let (data_range, _) = ranges(full.iter().flat_map(|s| s.x.clone()));
        let (_, data_abs) = ranges(seqs.iter().flat_map(|s| s.y.clone()));
        let range = meta_range
            .filter(|r| r.len() == plain_inputs.len())
            .unwrap_or(data_range);
        let absmax = meta_abs.filter(|v| v.len() == n_out).unwrap_or(data_abs);
        let stab = stability(model, &range, &absmax, 1800.0);
        let kind = kinds[mi];
        let label = if kinds.iter().filter(|k| **k == kind).count() > 1 {
            format!(
                "{kind}:{}",
                a.model[mi]
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
            )
        } else {
            kind.to_string()
        };
        evals.push(ModelEval {
            label,
            kind: kind.to_string(),
            file: Some(a.model[mi].clone()),
            params: model.params,
            free: metrics(&seqs, &preds, n_out),
            horizon,
            stability: Some(stab),
        });
        all_preds.push(preds);
        target_seqs.get_or_insert(seqs);
    }
    let seqs = target_seqs.unwrap_or_default();
    let want_arx = a.baseline.is_some() || !a.arx_data.is_empty();
    let mut arx_selection = None;
    if want_arx {
        let fit_on = if a.arx_data.is_empty() {
            seqs.clone()
        } else {
            load_sequences(&a.arx_data, &arx_inputs, &outputs, current, resample)?.0
        };
        let arx_val = if a.arx_val.is_empty() {
            vec![]
        } else {
            load_sequences(&a.arx_val, &arx_inputs, &outputs, current, resample)?.0
        };
        let (arx, sel) = Arx::select(&fit_on, &arx_val, &Norm::from_data(&fit_on), a.arx_orders);
        arx_selection = Some(sel);
        let ap: Vec<Vec<Vec<f64>>> = seqs.iter().map(|s| arx.simulate(&s.x, &s.y[0])).collect();
        let horizon = a
            .horizons
            .iter()
            .map(|&h| {
                horizon_metrics(&seqs, n_out, h, dt, |i, k0, end| {
                    arx.predict(&seqs[i].x, &seqs[i].y, k0, end)
                })
            })
            .collect();
        evals.push(ModelEval {
            label: "ARX".into(),
            kind: "arx".into(),
            file: None,
            params: arx.theta.iter().map(|t| t.len()).sum(),
            free: metrics(&seqs, &ap, n_out),
            horizon,
            stability: None,
        });
    }
    let mut figures = vec![];
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow!("cannot create plot directory {}: {e}", dir.display()))?;
        let preds0: Vec<(String, &[Vec<f64>])> = evals
            .iter()
            .zip(&all_preds)
            .map(|(e, p)| (e.label.clone(), p[0].as_slice()))
            .collect();
        figures = draw_figures(dir, &a.data[0], &seqs[0], &preds0, &models[0], a)?;
    }
    let ev = Evaluation {
        units: models[0].output_units.clone(),
        outputs,
        horizons: a.horizons.clone(),
        burn_in: a.burn_in,
        models: evals,
        figures,
        arx: arx_selection,
        network_start: a.start,
    };
    if let Some(report) = &a.report {
        write_report(report, a, &models, &ev)?;
    }
    Ok(ev)
}

fn draw_figures(
    dir: &Path,
    file: &Path,
    seq: &Sequence,
    preds: &[(String, &[Vec<f64>])],
    model: &LoadedModel,
    a: &EvalArgs,
) -> Result<Vec<PathBuf>> {
    let table = read_table(file)?;
    let col = |name: &str| table.col(name).map(|i| table.column(i));
    let t = col("t").unwrap_or_default();
    let rel = model.current == CurrentMode::Relative;
    let mut out = vec![];
    // Fig. 8: the control vector, every input of the model that is a data
    // column, with the model file's units.
    let taus: Vec<(String, String, Vec<f64>)> = model
        .inputs
        .iter()
        .zip(&model.input_units)
        .filter_map(|(n, u)| col(n).map(|v| (n.clone(), u.clone(), v)))
        .collect();
    let panels: Vec<crate::figures::Panel> = taus
        .iter()
        .map(|(n, u, v)| crate::figures::Panel {
            label: format!(
                "{} {}",
                if n.starts_with("tau_") {
                    n.replace("tau_", "τ_").to_uppercase().replace("Τ", "τ")
                } else {
                    n.clone()
                },
                crate::signals::unit_label(u)
            )
            .trim_end()
            .to_string(),
            measured: v,
            models: vec![],
        })
        .collect();
    if !panels.is_empty() {
        out.extend(crate::figures::time_panels(
            &dir.join("fig8_control"),
            "Fig. 8 — control vector",
            &t,
            &panels,
        )?);
    }
    // Fig. 9 and 10: velocities, measured vs the models (free run).
    type Series = (String, String, Vec<f64>, Vec<(String, Vec<f64>)>);
    let series: Vec<Series> = model
        .outputs
        .iter()
        .enumerate()
        .map(|(i, n)| {
            (
                n.clone(),
                model.output_units[i].clone(),
                seq.y.iter().map(|r| r[i]).collect(),
                preds
                    .iter()
                    .map(|(l, p)| (l.clone(), p.iter().map(|r| r[i]).collect()))
                    .collect(),
            )
        })
        .collect();
    for (fig, names, title) in [
        (
            "fig9_linear_velocities",
            ["u", "v", "w"],
            "Fig. 9 — linear velocities (free run)",
        ),
        (
            "fig10_angular_velocities",
            ["p", "q", "r"],
            "Fig. 10 — angular velocities (free run)",
        ),
    ] {
        let panels: Vec<crate::figures::Panel> = series
            .iter()
            .filter(|(n, ..)| names.contains(&n.as_str()))
            .map(|(n, u, m, p)| crate::figures::Panel {
                label: if rel && ["u", "v", "w"].contains(&n.as_str()) {
                    format!("{n} − {n}_c {}", crate::signals::unit_label(u))
                } else {
                    format!("{n} {}", crate::signals::unit_label(u))
                }
                .trim_end()
                .to_string(),
                measured: m,
                models: p.iter().map(|(l, v)| (l.clone(), v.as_slice())).collect(),
            })
            .collect();
        if !panels.is_empty() {
            out.extend(crate::figures::time_panels(
                &dir.join(fig),
                title,
                &t,
                &panels,
            )?);
        }
    }
    // Fig. 7: trajectory, dead-reckoned from each model's velocities with
    // the measured attitude (and the measured current for ν_r models).
    let idx = |n: &str| model.outputs.iter().position(|o| o == n);
    if let (
        Some(iu),
        Some(iv),
        Some(iw),
        Some(x),
        Some(y),
        Some(z),
        Some(phi),
        Some(th),
        Some(psi),
    ) = (
        idx("u"),
        idx("v"),
        idx("w"),
        col("x"),
        col("y"),
        col("z"),
        col("phi"),
        col("theta"),
        col("psi"),
    ) {
        let att: Vec<[f64; 3]> = (0..t.len()).map(|k| [phi[k], th[k], psi[k]]).collect();
        let cur = match (col("current_n"), col("current_e"), col("current_d")) {
            (Some(n), Some(e), Some(d)) if rel => Some((n, e, d)),
            _ => None,
        };
        let measured: Vec<[f64; 3]> = (0..t.len()).map(|k| [x[k], y[k], z[k]]).collect();
        let tracks: Vec<(String, Vec<[f64; 3]>)> = preds
            .iter()
            .map(|(label, pred)| {
                let v: Vec<[f64; 3]> = (0..t.len())
                    .map(|k| {
                        let mut b = [pred[k][iu], pred[k][iv], pred[k][iw]];
                        if let Some((n, e, d)) = &cur {
                            let c = dynamics::kinematics::ned_to_body(
                                att[k][0],
                                att[k][1],
                                att[k][2],
                                &[n[k], e[k], d[k]],
                            );
                            for i in 0..3 {
                                b[i] += c[i];
                            }
                        }
                        b
                    })
                    .collect();
                (label.clone(), dead_reckon(&t, measured[0], &att, &v))
            })
            .collect();
        out.extend(crate::figures::trajectory(
            &dir.join("fig7_trajectory"),
            &measured,
            &tracks,
        )?);
    }
    // Fig. 11: training history of each model.
    for (i, mpath) in a.model.iter().enumerate() {
        let tr = match (&a.train_report, i) {
            (Some(p), 0) => p.clone(),
            _ => mpath.with_extension("json"),
        };
        let Ok(bytes) = std::fs::read(&tr) else {
            continue;
        };
        let Ok(j) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
            continue;
        };
        let get = |k: &str| -> Vec<f64> {
            j["training"][k]
                .as_array()
                .map(|v| v.iter().filter_map(|x| x.as_f64()).collect())
                .unwrap_or_default()
        };
        let (c, v) = (get("cost"), get("val_cost"));
        if !c.is_empty() {
            let stem = if i == 0 {
                "fig11_mse".to_string()
            } else {
                format!(
                    "fig11_mse_{}",
                    preds
                        .get(i)
                        .map(|p| p.0.replace(':', "_"))
                        .unwrap_or_default()
                )
            };
            out.extend(crate::figures::mse(&dir.join(stem), &c, &v)?);
        }
    }
    Ok(out)
}

/// The metrics as markdown: FIT % of the free run and of each horizon per
/// model, then the free-run RMSE.
pub fn table(ev: &Evaluation) -> String {
    let mut cols: Vec<String> = vec![];
    for m in &ev.models {
        cols.push(format!("{} free", m.label));
        for h in &m.horizon {
            cols.push(format!("{} {} s", m.label, h.seconds));
        }
    }
    let mut s = format!(
        "FIT % (free run; horizon-H windows)\n\n| output | {} |\n|---|{}\n",
        cols.join(" | "),
        "---|".repeat(cols.len())
    );
    for (i, n) in ev.outputs.iter().enumerate() {
        let mut cells = vec![];
        for m in &ev.models {
            cells.push(format!("{:.1}", m.free.fit[i]));
            for h in &m.horizon {
                cells.push(format!("{:.1}", h.metrics.fit[i]));
            }
        }
        s += &format!("| {n} | {} |\n", cells.join(" | "));
    }
    s += &format!(
        "\nRMSE (free run)\n\n| output | {} |\n|---|{}\n",
        ev.models
            .iter()
            .map(|m| m.label.as_str())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(ev.models.len())
    );
    for (i, n) in ev.outputs.iter().enumerate() {
        let cells: Vec<String> = ev
            .models
            .iter()
            .map(|m| {
                format!(
                    "{:.4} {}",
                    m.free.rmse[i],
                    ev.units.get(i).map_or("", |u| u)
                )
            })
            .collect();
        s += &format!("| {n} | {} |\n", cells.join(" | "));
    }
    s += "\n| model | parameters | 30-min hold at 0 / full± input |\n|---|---|---|\n";
    for m in &ev.models {
        let st = match &m.stability {
            Some(st) => stability_text(st, &ev.outputs, &ev.units),
            None => "—".into(),
        };
        s += &format!("| {} | {} | {st} |\n", m.label, m.params);
    }
    // Mean FIT over outputs, free run.
    s += &format!(
        "\nmean free-run FIT: {}\n",
        ev.models
            .iter()
            .map(|m| format!(
                "{} {:.1} %",
                m.label,
                m.free.fit.iter().sum::<f64>() / m.free.fit.len().max(1) as f64
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(sel) = &ev.arx {
        s += &format!("baseline: {}\n", sel.describe());
    }
    s += &format!(
        "the paper's network started from {}\n",
        match ev.network_start {
            Start::Measured =>
                "the measured state (least-squares steady state of the first measured outputs)",
            Start::Rest => "rest (steady state of the first input)",
        }
    );
    s
}

/// One line: bounded or not, and the largest excursion relative to its bound.
pub fn stability_text(st: &Stability, outputs: &[String], units: &[String]) -> String {
    let worst = st
        .cases
        .iter()
        .flat_map(|c| {
            c.max_abs
                .iter()
                .zip(&st.bound)
                .enumerate()
                .map(move |(i, (m, b))| (m / b, i, c.case.as_str()))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match worst {
        Some((r, i, case)) => format!(
            "{} (largest: {} at {case} = {:.0} % of its bound {:.3} {})",
            if st.bounded { "bounded" } else { "NOT bounded" },
            outputs[i],
            100.0 * r,
            st.bound[i],
            units.get(i).map_or("", |u| u)
        ),
        None => "—".into(),
    }
}

fn rel_path(from_dir: &Path, file: &Path) -> String {
    let f = std::fs::canonicalize(file).unwrap_or(file.to_path_buf());
    let d = std::fs::canonicalize(from_dir).unwrap_or(from_dir.to_path_buf());
    f.strip_prefix(&d)
        .map(|p| p.display().to_string())
        .unwrap_or(f.display().to_string())
}

fn describe(model: &LoadedModel) -> String {
    match &model.kind {
        Kind::Network(net) => format!(
            "paper's dynamic network: {} inputs → {}",
            model.inputs.len(),
            net.shapes()
                .iter()
                .map(|s| format!("{} × order {} {:?}", s.width, s.order, s.activation))
                .collect::<Vec<_>>()
                .join(" → ")
        ),
        Kind::StateSpace(m, names) => {
            let dynnet::StateSpaceShape { nx, nu, h, h2, .. } = m.shape();
            let hidden = match h2 {
                0 => format!("{h} tanh hidden"),
                h2 => format!("{h} + {h2} tanh hidden (two layers)"),
            };
            format!(
                "state-space model: {nx} states ({}), {nu} inputs, {hidden}",
                names.join(" ")
            )
        }
    }
}

/// Markdown table → HTML table (the report shows the same numbers).
fn md_table_to_html(md: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    for line in md.lines() {
        if line.starts_with("|---") {
            continue;
        }
        if let Some(body) = line.strip_prefix('|') {
            if !in_table {
                out += "<table>\n";
                in_table = true;
            }
            let cells: Vec<&str> = body
                .trim_end_matches('|')
                .split('|')
                .map(str::trim)
                .collect();
            out += "<tr>";
            for c in cells {
                out += &format!("<td>{c}</td>");
            }
            out += "</tr>\n";
        } else {
            if in_table {
                out += "</table>\n";
                in_table = false;
            }
            if !line.trim().is_empty() {
                out += &format!("<h3>{line}</h3>\n");
            }
        }
    }
    if in_table {
        out += "</table>\n";
    }
    out
}

fn write_report(path: &Path, a: &EvalArgs, models: &[LoadedModel], ev: &Evaluation) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let pngs: Vec<String> = ev
        .figures
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .map(|f| rel_path(dir, f))
        .collect();
    let data: Vec<String> = a.data.iter().map(|p| p.display().to_string()).collect();
    let first = &models[0];
    let model_lines: Vec<String> = models
        .iter()
        .zip(&ev.models)
        .zip(&a.model)
        .map(|((m, e), p)| {
            format!(
                "{} (<code>{}</code>): {}, {} parameters",
                e.label,
                p.display(),
                describe(m),
                m.params
            )
        })
        .collect();
    let method = format!(
        "Free run: the paper's network from rest, the state-space model from the first measured state, ARX from the first measured output; none sees measured states afterwards. \
         Horizon H: each file is cut into windows of H s, each predicted from its start — the state-space model from the measured state there, ARX from the measured past outputs, \
         the paper's network from rest after a burn-in on the preceding {} s of inputs (its filter states have no physical meaning and cannot be set from a measurement). \
         Boundedness: 30 minutes of free run from rest at zero, full positive and full negative input (each input at the training data's extreme), bounded when every output stays finite and within 3× the largest |output| of the training data. \
         FIT = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖). Sample time {} s; current: {:?}.",
        a.burn_in, first.sample_time, first.current
    );
    let html = path.extension().is_some_and(|e| e == "html" || e == "htm");
    let tab = table(ev);
    let body = if html {
        let figs: String = pngs.iter().map(|p| format!("<figure><img src=\"{p}\" width=\"900\"><figcaption>{p}</figcaption></figure>\n")).collect();
        format!(
            "<!doctype html><html><head><meta charset=\"utf-8\"><title>rovnet report</title>\
             <style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:4px 10px;text-align:right}}</style></head><body>\n\
             <h1>rovnet evaluation</h1>\n<ul>{}</ul>\n<p>Outputs {}; data: {}</p>\n{}\n<p>{method}</p>\n<p>Measured in black; models in blue, orange, green (in the order above).</p>\n{figs}</body></html>\n",
            model_lines.iter().map(|l| format!("<li>{l}</li>")).collect::<String>(),
            first.outputs.join(", "),
            data.join(", "),
            md_table_to_html(&tab),
        )
    } else {
        let figs: String = pngs.iter().map(|p| format!("![{p}]({p})\n\n")).collect();
        format!(
            "# rovnet evaluation\n\n{}\n\nOutputs {}; data: {}\n\n{tab}\n{method}\n\n{figs}",
            model_lines
                .iter()
                .map(|l| format!("- {}", l.replace("<code>", "`").replace("</code>", "`")))
                .collect::<Vec<_>>()
                .join("\n"),
            first.outputs.join(", "),
            data.join(", "),
        )
    };
    Ok(crate::atomic::write_bytes(path, body.as_bytes())?)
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
            println!("figure: {}", f.display());
        }
        if let Some(r) = &a.report {
            println!("report: {}", r.display());
        }
    }
    Ok(())
}
