//! `rovnet train`: its arguments, their checks, and the command.

use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::identify::bfgs::Method;
use crate::identify::bfgs::Settings;
use crate::identify::fit::*;
use crate::identify::network::{Arch, Sequence};
use crate::identify::trainer::{TrainOptions, TrainReport};
use anyhow::{bail, Result};
use dynnet::{Activation, LayerShape};
use std::path::{Path, PathBuf};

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
    #[arg(long, value_name = "DT")]
    pub resample: Option<f64>,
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

/// The two model families `rovnet train` fits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ModelFamily {
    /// The paper's dynamic feedforward network.
    Network,
    /// The recurrent neural state-space model.
    Statespace,
}

impl std::fmt::Display for ModelFamily {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ModelFamily::Network => "network",
            ModelFamily::Statespace => "statespace",
        })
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
            anyhow::anyhow!(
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

/// A command stopped by Ctrl-C: what it kept. `rovnet` exits with 130
/// (128 + SIGINT) for it, so a script can tell an interrupted run from a
/// finished one.
#[derive(Debug)]
pub struct Interrupted(pub String);

impl std::fmt::Display for Interrupted {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "interrupted (Ctrl-C): {}", self.0)
    }
}

impl std::error::Error for Interrupted {}

/// A flag set by Ctrl-C (SIGINT) or SIGTERM: training stops after the
/// current iteration and still writes the best model so far.
pub(crate) fn stop_flag() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    rovnet_io::signals::stop_flag()
}

pub(crate) fn hash_file(path: &Path) -> String {
    // FNV-1a 64: a content fingerprint for the metadata, not security.
    // Read in chunks: a log of many hours is not held in memory.
    use std::io::Read as _;
    let mut h: u64 = 0xcbf29ce484222325;
    if let Ok(mut f) = std::fs::File::open(path) {
        let mut buf = vec![0u8; 1 << 16];
        while let Ok(n) = f.read(&mut buf) {
            if n == 0 {
                break;
            }
            for &b in &buf[..n] {
                h ^= b as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        }
    }
    format!("{h:016x}")
}

/// Fails early, before any training, if an output of `rovnet train`
/// (model, report, checkpoint) cannot be written.
pub(crate) fn check_outputs(a: &TrainArgs) -> Result<()> {
    let report = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    for p in [Some(&a.out), Some(&report), a.net.checkpoint.as_ref()]
        .into_iter()
        .flatten()
    {
        crate::atomic::check_writable(p)?;
    }
    Ok(())
}

/// The data files and their content hashes, for a model's metadata.
pub(crate) fn data_meta(paths: &[PathBuf]) -> Vec<serde_json::Value> {
    paths
        .iter()
        .map(|p| serde_json::json!({"file": p.display().to_string(), "fnv64": hash_file(p)}))
        .collect()
}

pub(crate) fn resample_of(a: &TrainArgs) -> Result<Option<Resample>> {
    Ok(match a.resample {
        Some(dt) if !(dt > 0.0) || !dt.is_finite() => bail!("--resample must be > 0 s (got {dt})"),
        Some(dt) => Some(Resample {
            dt,
            max_gap: a.max_gap.unwrap_or(5.0 * dt),
        }),
        None => None,
    })
}

/// The inputs of `rovnet train`: `--inputs`, or every `tau_*` column of
/// the training data that varies.
pub(crate) fn resolve_inputs(
    a: &TrainArgs,
) -> Result<(Vec<String>, crate::data::signals::UnitOverrides)> {
    if !a.inputs.is_empty() {
        return crate::data::signals::split_units(&a.inputs, "--inputs");
    }
    let (live, constant) = crate::data::sequences::default_inputs(&a.data)?;
    eprintln!(
        "inputs: {} (every tau_* column of the training data that varies; --inputs to choose)",
        live.join(",")
    );
    if !constant.is_empty() {
        eprintln!(
            "note: {} constant in the training data, not used as input{}",
            constant.join(", "),
            if constant.len() > 1 { "s" } else { "" }
        );
    }
    Ok((live, vec![]))
}

/// Warnings for options of the other model family (they would be
/// ignored without a word), and an error for a window schedule that does
/// not grow.
fn check_family(a: &TrainArgs) -> Result<()> {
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
        if matches!(n.activation, Some(Act::Logistic)) {
            anyhow::bail!("--activation logistic: the state-space model takes tanh or fast-tanh");
        }
    } else {
        if a.windows != [6.0, 30.0, 0.0] {
            ignored.push("--windows (state-space training windows)");
        }
        if a.attitude != Attitude::Gravity {
            ignored.push("--attitude (state-space states)");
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

/// Writes the training report; if that fails, removes the model just
/// written, so a failed command leaves none of its outputs behind.
fn write_or_withdraw(report: &Path, json: &str, model: &Path) -> Result<()> {
    if let Err(e) = crate::atomic::write_bytes(report, json.as_bytes()) {
        if std::fs::symlink_metadata(model).is_ok_and(|m| m.is_file()) {
            std::fs::remove_file(model).ok();
        }
        return Err(anyhow::Error::new(e).context(format!(
            "the report could not be written, so {} was removed",
            model.display()
        )));
    }
    Ok(())
}

/// Runs `rovnet train`.
pub fn train_cmd(a: &TrainArgs) -> Result<()> {
    check_family(a)?;
    // Every option and output path before minutes of training.
    a.net.check()?;
    check_outputs(a)?;
    let (inputs, mut units) = resolve_inputs(a)?;
    let (outputs, out_units) = crate::data::signals::split_units(&a.outputs, "--outputs")?;
    units.extend(out_units);
    let signals = Signals {
        units,
        current: crate::data::signals::current_use(a.current, &a.data)?,
    };
    if a.model == ModelFamily::Statespace {
        return train_state_space(a, &inputs, &outputs, &signals);
    }
    let resample = resample_of(a)?;
    let (train_seqs, dt) = load_sequences(&a.data, &inputs, &outputs, a.current, resample)?;
    let (val_seqs, dtv) = if a.val.is_empty() {
        (vec![], dt)
    } else {
        load_sequences(&a.val, &inputs, &outputs, a.current, resample)?
    };
    if (dtv - dt).abs() > 1e-6 * dt {
        bail!("validation sample time {dtv} s differs from training {dt} s");
    }
    if let Some(s) = train_seqs.iter().find(|s| s.x.len() <= a.net.burn_in) {
        bail!(
            "--burn-in {} samples is not shorter than {} ({} samples): no sample would be scored",
            a.net.burn_in,
            s.name,
            s.x.len()
        );
    }
    let meta = serde_json::json!({
        "data": data_meta(&a.data),
        "current": a.current,
        "hidden": a.net.hidden(), "order": a.net.order, "output_order": a.net.output_order,
    });
    let o = fit_and_score(
        &a.net, &inputs, &outputs, train_seqs, val_seqs, None, dt, &a.out, &signals, meta,
    )?;
    let report = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    let mut json = serde_json::json!({
        "training": o.report,
        "validation": { "fit": o.fit_net, "rmse": o.rmse_net, "arx_fit": o.fit_arx, "arx_rmse": o.rmse_arx, "outputs": outputs },
    });
    if a.sufficiency && !o.report.interrupted {
        json["sufficiency"] =
            serde_json::to_value(sufficiency(a, &inputs, &outputs, &signals, dt)?)?;
    }
    write_or_withdraw(&report, &serde_json::to_string_pretty(&json)?, &a.out)?;
    if a.val.is_empty() {
        println!("(no --val given: the scores below are on the training data)");
    } else {
        println!("validation data, free run from rest:");
    }
    println!("{}", table(&outputs, &o));
    println!("wrote {} and {}", a.out.display(), report.display());
    interrupted_error(&o.report, &a.out)
}

/// After a training stopped by Ctrl-C: an [`Interrupted`] error (exit
/// 130) naming the model that holds the best parameters so far.
pub(crate) fn interrupted_error(report: &TrainReport, model: &Path) -> Result<()> {
    if report.interrupted {
        return Err(Interrupted(format!(
            "training stopped after {} iterations; {} holds the best parameters so far",
            report.iterations,
            model.display()
        ))
        .into());
    }
    Ok(())
}

/// `rovnet train --model statespace`.
pub(crate) fn train_state_space(
    a: &TrainArgs,
    inputs: &[String],
    outputs: &[String],
    signals: &Signals,
) -> Result<()> {
    let mut net = a.net.clone();
    net.state_space = true;
    let resample = resample_of(a)?;
    let meta = serde_json::json!({ "data": data_meta(&a.data) });
    let report = fit_state_space(
        &net, a.attitude, &a.windows, inputs, outputs, a.current, resample, &a.data, &a.val,
        &a.out, signals, meta,
    )?;
    let mut json = serde_json::json!({ "training": report });
    if a.sufficiency && !report.interrupted {
        let dt = crate::evaluate::load_model(&a.out)?.sample_time;
        json["sufficiency"] = serde_json::to_value(sufficiency(a, inputs, outputs, signals, dt)?)?;
    }
    if !a.val.is_empty() {
        let ev = crate::evaluate::evaluate(&crate::cli::evaluate::EvalArgs {
            json: true,
            resample: a.resample,
            ..crate::cli::evaluate::EvalArgs::new(vec![a.out.clone()], a.val.clone())
        })?;
        println!("validation data:\n{}", crate::report::table(&ev));
        json["validation"] = serde_json::to_value(&ev)?;
    } else {
        println!("(no --val given: no validation scores)");
    }
    let rp = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    write_or_withdraw(&rp, &serde_json::to_string_pretty(&json)?, &a.out)?;
    println!("wrote {} and {}", a.out.display(), rp.display());
    interrupted_error(&report, &a.out)
}

/// `--sufficiency`: the recipe of `a` again on 25 % and 50 % of each
/// training file; every model (and ARX) scored in free run on the
/// validation files; the sentences printed and the figure written beside
/// the model.
fn sufficiency(
    a: &TrainArgs,
    inputs: &[String],
    outputs: &[String],
    signals: &Signals,
    dt: f64,
) -> Result<Vec<crate::identify::sufficiency::Curve>> {
    use crate::identify::sufficiency::{arx_val_fit, measure, val_fit};
    let resample = resample_of(a)?;
    let (val_seqs, _) = load_sequences(&a.val, inputs, outputs, a.current, resample)?;
    let label = a.model.to_string();
    let net = NetArgs {
        allow_unbounded: true,
        checkpoint: None,
        resume: false,
        state_space: a.model == ModelFamily::Statespace,
        ..a.net.clone()
    };
    let full_train = load_sequences(&a.data, inputs, outputs, a.current, resample)?.0;
    let full = vec![
        (label.clone(), val_fit(&a.out, &a.val, a.current, resample)?),
        (
            "ARX".to_string(),
            arx_val_fit(&full_train, &val_seqs, a.net.arx_orders),
        ),
    ];
    drop(full_train);
    let curves = measure(&a.data, dt, full, |files, scratch| {
        let (part, dt) = load_sequences(files, inputs, outputs, a.current, resample)?;
        let arx = arx_val_fit(&part, &val_seqs, a.net.arx_orders);
        match a.model {
            ModelFamily::Network => {
                let (val, _) = load_sequences(&a.val, inputs, outputs, a.current, resample)?;
                fit_and_score(
                    &net,
                    inputs,
                    outputs,
                    part,
                    val,
                    None,
                    dt,
                    scratch,
                    signals,
                    serde_json::json!({}),
                )?;
            }
            ModelFamily::Statespace => {
                fit_state_space(
                    &net,
                    a.attitude,
                    &a.windows,
                    inputs,
                    outputs,
                    a.current,
                    resample,
                    files,
                    &a.val,
                    scratch,
                    signals,
                    serde_json::json!({}),
                )?;
            }
        }
        Ok(vec![
            (
                label.clone(),
                val_fit(scratch, &a.val, a.current, resample)?,
            ),
            ("ARX".to_string(), arx),
        ])
    })?;
    for c in &curves {
        println!("{}", c.sentence);
    }
    let stem = a.out.with_file_name(format!(
        "{}_data_sufficiency",
        a.out.file_stem().unwrap_or_default().to_string_lossy()
    ));
    if let Some(f) =
        crate::report::sufficiency_figure(&stem, &curves, &crate::evaluate::data_about(&a.val))?
    {
        println!("figure: {} (and .svg)", f.png.display());
    }
    Ok(curves)
}

#[cfg(test)]
mod tests {
    use super::*;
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
