//! `rovnet train` and `rovnet demo`.

use crate::arx::Arx;
use crate::bfgs::Method;
use crate::bfgs::Settings;
use crate::data::{write_csv, ALL_COLUMNS};
use crate::excitation::{generate, Excitation};
use crate::pipeline::{load_sequences, model_bytes, scores, CurrentMode, Resample};
use crate::progress::Progress;
use crate::simulate::{run, CurrentSpec, InputRow, SimConfig};
use crate::train::{Arch, Norm, Problem, Sequence};
use crate::trainer::{train, TrainOptions, TrainReport};
use anyhow::{bail, Context, Result};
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
    #[arg(long, value_parser = ["network", "statespace"], default_value = "network")]
    pub model: String,
    /// How the state-space model carries the attitude (when the data has
    /// phi and theta): `gravity`, the gravity direction in body axes
    /// g_x g_y g_z (continuous through φ = ±π, no tan θ singularity), or
    /// `euler`, raw roll and pitch (vehicles that stay near level).
    #[arg(long, value_enum, default_value = "gravity")]
    pub attitude: Attitude,
    /// State-space training windows in seconds, growing (0 = whole sequence).
    #[arg(long, value_delimiter = ',', default_value = "6,30,0")]
    pub windows: Vec<f64>,
    /// Architecture and solver.
    #[command(flatten)]
    pub net: NetArgs,
}

/// How the state-space model carries the attitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Attitude {
    /// The gravity direction in body axes, g = Rᵀ·e₃.
    Gravity,
    /// Roll and pitch angles.
    Euler,
}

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
    /// Hidden activation.
    #[arg(long, value_enum, default_value = "tanh")]
    pub activation: Act,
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
    #[arg(long, value_name = "NA,NB,NK", value_parser = crate::arx::parse_orders)]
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

    fn arch(&self, n_inputs: usize, n_outputs: usize) -> Result<Arch> {
        let act = match self.activation {
            Act::Tanh => Activation::Tanh,
            Act::Logistic => Activation::Logistic,
            Act::FastTanh => Activation::FastTanh,
        };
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

    fn settings(&self) -> Settings {
        Settings {
            max_iters: self.iters(),
            time_limit: self.time_limit(),
            scaled_start: self.scaled_start,
            ..Default::default()
        }
    }

    fn options(&self, arch: &Arch, seqs: &[Sequence]) -> TrainOptions {
        self.options_for(&format!("{arch:?}"), seqs)
    }

    /// Options with a fingerprint of the data, `model` (a description of
    /// the architecture) and the options that change the iterates.
    fn options_for(&self, model: &str, seqs: &[Sequence]) -> TrainOptions {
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
            self.seed, self.lbfgs, self.scaled_start, self.burn_in, self.restarts
        )
        .as_bytes());
        TrainOptions {
            settings: self.settings(),
            method: self.lbfgs.map(Method::Lbfgs).unwrap_or(Method::Bfgs),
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
fn stop_flag() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    rovnet_io::signals::stop_flag()
}

/// The trained network and ARX, evaluated.
struct Outcome {
    fit_net: Vec<f64>,
    rmse_net: Vec<f64>,
    fit_arx: Vec<f64>,
    rmse_arx: Vec<f64>,
    report: TrainReport,
}

fn fit_and_score(
    net: &NetArgs,
    inputs: &[String],
    outputs: &[String],
    train_seqs: Vec<Sequence>,
    val_seqs: Vec<Sequence>,
    test_seqs: &[Sequence],
    dt: f64,
    model_path: &Path,
    signals: &Signals,
    metadata: serde_json::Value,
) -> Result<Outcome> {
    let n_in = train_seqs[0].x[0].len();
    let arch = net.arch(n_in, outputs.len())?;
    let ranges = crate::signals::Ranges::of(&train_seqs);
    let norm = Norm::from_data(&train_seqs);
    let (arx, arx_sel) = Arx::select(&train_seqs, &val_seqs, &norm, net.arx_orders);
    eprintln!("baseline: {}", arx_sel.describe());
    let mut pr = Problem {
        arch: arch.clone(),
        norm: norm.clone(),
        seqs: train_seqs,
        burn_in: net.burn_in,
    };
    let val = if val_seqs.is_empty() {
        None
    } else {
        Some(Problem {
            arch,
            norm,
            seqs: val_seqs,
            burn_in: net.burn_in,
        })
    };
    eprintln!(
        "training {} parameters on {} sequences ({} samples)",
        pr.n_params(),
        pr.seqs.len(),
        pr.seqs.iter().map(|s| s.x.len()).sum::<usize>()
    );
    let mut progress = Progress::new((net.iters() * net.restarts.max(1)) as u64, "train");
    let opts = net.options(&pr.arch, &pr.seqs);
    let (theta, report) = train(&mut pr, val.as_ref(), &opts, None, &mut progress)?;
    eprintln!("{}", report.summary());
    let p = pr.runtime(&theta);
    let preds: Vec<Vec<Vec<f64>>> = test_seqs.iter().map(|s| pr.simulate(&p, &s.x)).collect();
    let (fit_net, rmse_net) = scores(test_seqs, &preds, outputs.len());
    let arx_preds: Vec<Vec<Vec<f64>>> = test_seqs
        .iter()
        .map(|s| arx.simulate(&s.x, &s.y[0]))
        .collect();
    let (fit_arx, rmse_arx) = scores(test_seqs, &arx_preds, outputs.len());
    let mut meta = metadata;
    meta["bfgs_iterations"] = report.iterations.into();
    meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
    meta["seed"] = net.seed.into();
    let mut in_names = inputs.to_vec();
    if n_in > inputs.len() {
        in_names.extend(["current_bx", "current_by", "current_bz"].map(String::from));
    }
    let info = dynnet::model::write::ModelInfo {
        sample_time: dt as f32,
        inputs: crate::signals::channels(&in_names, &ranges.inputs, &signals.units),
        outputs: crate::signals::channels(outputs, &ranges.targets, &signals.units),
        states: vec![],
        current: signals.current,
        notes: meta.to_string(),
    };
    let bytes = model_bytes(&pr, &theta, &info)?;
    check_bounded(
        &bytes,
        model_path,
        pr.seqs.iter().flat_map(|s| &s.x),
        pr.seqs.iter().flat_map(|s| s.y.iter().map(Vec::as_slice)),
        net.allow_unbounded,
    )?;
    crate::atomic::write_bytes(model_path, &bytes)?;
    Ok(Outcome {
        fit_net,
        rmse_net,
        fit_arx,
        rmse_arx,
        report,
    })
}

fn table(outputs: &[String], o: &Outcome) -> String {
    let mut s = String::from(
        "| output | network FIT % | network RMSE | ARX FIT % | ARX RMSE |\n|---|---|---|---|---|\n",
    );
    for (i, name) in outputs.iter().enumerate() {
        s += &format!(
            "| {name} | {:.1} | {:.4} | {:.1} | {:.4} |\n",
            o.fit_net[i], o.rmse_net[i], o.fit_arx[i], o.rmse_arx[i]
        );
    }
    s
}

fn hash_file(path: &Path) -> String {
    // FNV-1a 64: a content fingerprint for the metadata, not security.
    let bytes = std::fs::read(path).unwrap_or_default();
    let mut h: u64 = 0xcbf29ce484222325;
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// Fails early, before any training, if an output of `rovnet train`
/// (model, report, checkpoint) cannot be written.
fn check_outputs(a: &TrainArgs) -> Result<()> {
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
fn data_meta(paths: &[PathBuf]) -> Vec<serde_json::Value> {
    paths
        .iter()
        .map(|p| serde_json::json!({"file": p.display().to_string(), "fnv64": hash_file(p)}))
        .collect()
}

fn resample_of(a: &TrainArgs) -> Result<Option<Resample>> {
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
fn resolve_inputs(a: &TrainArgs) -> Result<(Vec<String>, crate::signals::UnitOverrides)> {
    if !a.inputs.is_empty() {
        return crate::signals::split_units(&a.inputs, "--inputs");
    }
    let (live, constant) = crate::pipeline::default_inputs(&a.data)?;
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

/// The 30-minute boundedness check of a model file's bytes, holding the
/// inputs (rows of training inputs) at their extremes and bounding the
/// outputs (rows of training outputs) by their largest magnitudes; with
/// its one-line description.
fn stability_of<'a>(
    bytes: &[u8],
    out: &Path,
    inputs: impl Iterator<Item = &'a Vec<f64>>,
    outputs: impl Iterator<Item = &'a [f64]>,
) -> Result<(crate::eval::Stability, String)> {
    let mut m = crate::eval::load_model_bytes(out, bytes)?;
    let (range, _) = crate::eval::ranges(inputs.cloned());
    let (_, absmax) = crate::eval::ranges(outputs.map(<[f64]>::to_vec));
    let st = crate::eval::stability(&mut m, &range, &absmax, 1800.0);
    let text = crate::eval::stability_text(&st, &m.outputs, &m.output_units);
    Ok((st, text))
}

/// [`stability_of`], and an error (no model written) when the model fails
/// the check, unless `allow`.
fn check_bounded<'a>(
    bytes: &[u8],
    out: &Path,
    inputs: impl Iterator<Item = &'a Vec<f64>>,
    outputs: impl Iterator<Item = &'a [f64]>,
    allow: bool,
) -> Result<crate::eval::Stability> {
    let (st, text) = stability_of(bytes, out, inputs, outputs)?;
    require_bounded(&st, &text, allow)?;
    Ok(st)
}

/// [`stability_of`] a state-space model against its training data (the
/// outputs are the leading `n_out` states).
fn ss_stability(
    bytes: &[u8],
    out: &Path,
    pr: &crate::ss_train::StateProblem,
    n_out: usize,
) -> Result<(crate::eval::Stability, String)> {
    stability_of(
        bytes,
        out,
        pr.seqs.iter().flat_map(|s| &s.u),
        pr.seqs
            .iter()
            .flat_map(|s| s.x.iter().map(move |r| &r[..n_out])),
    )
}

/// An error when `st` failed the boundedness check, unless `allow`.
fn require_bounded(st: &crate::eval::Stability, text: &str, allow: bool) -> Result<()> {
    if !st.bounded {
        if allow {
            eprintln!("warning: the model is {text}; written anyway (--allow-unbounded)");
        } else {
            bail!(
                "the trained model is {text} in the 30-minute check at zero and full ± input: not written (--allow-unbounded writes it anyway; more data, --restarts or a smaller --hidden usually help)"
            );
        }
    }
    Ok(())
}

/// What the model file records about the signals besides their names:
/// the units the user gave and how the current entered training.
#[derive(Clone, Debug)]
pub struct Signals {
    /// `name:unit` given on the command line.
    pub units: crate::signals::UnitOverrides,
    /// The current mode as trained.
    pub current: dynnet::CurrentUse,
}

/// Runs `rovnet train`.
pub fn train_cmd(a: &TrainArgs) -> Result<()> {
    // Every option and output path before minutes of training.
    a.net.check()?;
    check_outputs(a)?;
    let (inputs, mut units) = resolve_inputs(a)?;
    let (outputs, out_units) = crate::signals::split_units(&a.outputs, "--outputs")?;
    units.extend(out_units);
    let signals = Signals {
        units,
        current: crate::signals::current_use(a.current, &a.data)?,
    };
    if a.model == "statespace" {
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
    let test: Vec<Sequence> = if val_seqs.is_empty() {
        train_seqs.clone()
    } else {
        val_seqs.clone()
    };
    let meta = serde_json::json!({
        "data": data_meta(&a.data),
        "current": a.current,
        "hidden": a.net.hidden(), "order": a.net.order, "output_order": a.net.output_order,
    });
    let o = fit_and_score(
        &a.net, &inputs, &outputs, train_seqs, val_seqs, &test, dt, &a.out, &signals, meta,
    )?;
    let report = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    let json = serde_json::json!({
        "training": o.report,
        "validation": { "fit": o.fit_net, "rmse": o.rmse_net, "arx_fit": o.fit_arx, "arx_rmse": o.rmse_arx, "outputs": outputs },
    });
    crate::atomic::write_bytes(&report, serde_json::to_string_pretty(&json)?.as_bytes())?;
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
fn interrupted_error(report: &TrainReport, model: &Path) -> Result<()> {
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

/// Run the whole job on the built-in vehicle: simulate zak110 in a current,
/// train the dynamic network with BFGS, evaluate it on unseen maneuvers
/// against ARX, and write the model and a report.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output directory.
    #[arg(long, default_value = "rovnet-demo")]
    pub out: PathBuf,
    /// A short run (small data, few iterations) for tests and a first look.
    #[arg(long)]
    pub quick: bool,
}

struct DataSpec {
    name: &'static str,
    kind: Excitation,
    seconds: f64,
    seed: u64,
}

fn simulate_to(dir: &Path, d: &DataSpec, current: CurrentSpec) -> Result<PathBuf> {
    let vehicle = dynamics::Vehicle::new(dynamics::ZAK110).map_err(|e| anyhow::anyhow!("{e}"))?;
    let n = (d.seconds / 0.1).round() as usize + 1;
    let taus = generate(d.kind, &vehicle.params().actuation.tau_max, n, 0.1, d.seed);
    let inputs: Vec<InputRow> = taus
        .into_iter()
        .enumerate()
        .map(|(k, tau)| InputRow {
            t: k as f64 * 0.1,
            tau,
            current: None,
        })
        .collect();
    let cfg = SimConfig {
        dt: 0.01,
        current,
        noise: 0.0,
        seed: d.seed,
        initial: Default::default(),
    };
    let out = run(&vehicle, &inputs, &cfg, &mut Progress::hidden())?;
    let path = dir.join(format!("{}.csv", d.name));
    write_csv(&path, &ALL_COLUMNS, &out.rows)?;
    Ok(path)
}

/// Runs `rovnet demo`.
pub fn demo(a: &DemoArgs) -> Result<()> {
    let start = std::time::Instant::now();
    let data_dir = a.out.join("data");
    std::fs::create_dir_all(&data_dir)
        .with_context(|| format!("cannot create {}", data_dir.display()))?;
    let scale = if a.quick { 0.2 } else { 1.0 };
    use Excitation::*;
    let specs = [
        (
            "train",
            DataSpec {
                name: "train_operator",
                kind: Operator,
                seconds: 900.0 * scale,
                seed: 11,
            },
            0.1,
        ),
        (
            "train",
            DataSpec {
                name: "train_multisine",
                kind: Multisine,
                seconds: 600.0 * scale,
                seed: 12,
            },
            0.25,
        ),
        (
            "train",
            DataSpec {
                name: "train_prbs",
                kind: Prbs,
                seconds: 300.0 * scale,
                seed: 13,
            },
            0.0,
        ),
        (
            "val",
            DataSpec {
                name: "val_operator",
                kind: Operator,
                seconds: 300.0 * scale,
                seed: 21,
            },
            0.15,
        ),
        (
            "test",
            DataSpec {
                name: "test_operator",
                kind: Operator,
                seconds: 600.0 * scale,
                seed: 31,
            },
            0.2,
        ),
        (
            "test",
            DataSpec {
                name: "test_multisine",
                kind: Multisine,
                seconds: 300.0 * scale,
                seed: 32,
            },
            0.3,
        ),
    ];
    let (mut tr, mut va, mut te) = (vec![], vec![], vec![]);
    for (role, spec, speed) in &specs {
        let gm = dynamics::GaussMarkovParams {
            mean_speed: *speed,
            sigma_speed: 0.03,
            mean_direction: (spec.seed as f64 * 47.0).to_radians(),
            sigma_direction: 15f64.to_radians(),
            time_constant: 120.0,
            max_speed: 0.35,
        };
        let path = simulate_to(&data_dir, spec, CurrentSpec::GaussMarkov(gm))?;
        eprintln!(
            "[{:5.1} s] simulated {} ({:.0} s of {:?}, current ≈ {speed} m/s) -> {}",
            start.elapsed().as_secs_f64(),
            spec.name,
            spec.seconds,
            spec.kind,
            path.display()
        );
        match *role {
            "train" => tr.push(path),
            "val" => va.push(path),
            _ => te.push(path),
        }
    }
    let inputs: Vec<String> = ["tau_x", "tau_z", "tau_n"].map(String::from).to_vec();
    let outputs: Vec<String> = ["u", "v", "w", "p", "q", "r"].map(String::from).to_vec();
    let mode = CurrentMode::Relative;
    let (train_seqs, dt) = load_sequences(&tr, &inputs, &outputs, mode, None)?;
    let (val_seqs, _) = load_sequences(&va, &inputs, &outputs, mode, None)?;
    let (test_seqs, _) = load_sequences(&te, &inputs, &outputs, mode, None)?;
    let net = NetArgs {
        hidden: vec![16],
        order: 2,
        output_order: 2,
        activation: Act::FastTanh,
        no_bias: false,
        burn_in: 0,
        iters: Some(if a.quick { 15 } else { 400 }),
        time_limit: None,
        scaled_start: false,
        seed: 1,
        patience: Some(60),
        lbfgs: None,
        restarts: 1,
        checkpoint: None,
        checkpoint_every: 10,
        resume: false,
        arx_orders: None,
        allow_unbounded: false,
        state_space: false,
    };
    let model = a.out.join("model.rvnt");
    let meta = serde_json::json!({"demo": true, "vehicle": "zak110", "current": "relative", "quick": a.quick});
    let signals = Signals {
        units: vec![],
        current: dynnet::CurrentUse::Relative,
    };
    let o = fit_and_score(
        &net, &inputs, &outputs, train_seqs, val_seqs, &test_seqs, dt, &model, &signals, meta,
    )?;
    if o.report.interrupted {
        return Err(Interrupted(format!(
            "the demo stopped while training the network ({} holds the best so far); no report was written",
            model.display()
        ))
        .into());
    }
    let training = serde_json::json!({"training": o.report});
    let train_json = a.out.join("training.json");
    crate::atomic::write_bytes(
        &train_json,
        serde_json::to_string_pretty(&training)?.as_bytes(),
    )?;
    // The second model family: the recurrent state-space model.
    eprintln!(
        "[{:5.1} s] training the state-space model",
        start.elapsed().as_secs_f64()
    );
    let ss_net = NetArgs {
        hidden: vec![32],
        iters: Some(if a.quick { 8 } else { 800 }),
        time_limit: None,
        patience: Some(100),
        activation: Act::Tanh,
        state_space: true,
        ..net.clone()
    };
    let ss_model = a.out.join("ss_model.rvnt");
    let ss_report = fit_state_space(
        &ss_net,
        Attitude::Euler,
        &[6.0, 30.0, 0.0],
        &inputs,
        &outputs,
        mode,
        None,
        &tr,
        &va,
        &ss_model,
        &signals,
        serde_json::json!({"demo": true, "vehicle": "zak110", "quick": a.quick}),
    )?;
    crate::atomic::write_bytes(
        &ss_model.with_extension("json"),
        serde_json::to_string_pretty(&serde_json::json!({"training": ss_report}))?.as_bytes(),
    )?;
    if ss_report.interrupted {
        return Err(Interrupted(format!(
            "the demo stopped while training the state-space model ({} holds the best so far); no report was written",
            ss_model.display()
        ))
        .into());
    }
    eprintln!(
        "[{:5.1} s] evaluating both models and ARX on the test maneuvers (free run, 10 s and 60 s horizons, 30-min boundedness), drawing figures",
        start.elapsed().as_secs_f64()
    );
    let eval_args = crate::eval::EvalArgs {
        baseline: Some("arx".into()),
        arx_data: tr.clone(),
        arx_val: va.clone(),
        plots: Some(a.out.join("figures")),
        report: Some(a.out.join("report.html")),
        train_report: Some(train_json.clone()),
        ..crate::eval::EvalArgs::new(vec![model.clone(), ss_model.clone()], te.clone())
    };
    let ev = crate::eval::evaluate(&eval_args)?;
    // The firmware in the loop: the lawn-mower scenario with each model.
    eprintln!(
        "[{:5.1} s] running the onboard controller in the loop (firmware-sim, lawnmower scenario)",
        start.elapsed().as_secs_f64()
    );
    let sc_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware-sim/scenarios/lawnmower.toml");
    let mut sc = firmware_sim::scenario::Scenario::parse(
        include_str!("../../firmware-sim/scenarios/lawnmower.toml"),
        &sc_path,
    )?;
    if a.quick {
        sc.duration = sc.duration.min(240.0);
    }
    // Both models fly the same scenario; the logs are sim_lawnmower.csv
    // (network) and sim_lawnmower_ss.csv (state-space).
    let mut sims = vec![];
    let mut sim_text = String::new();
    for (path, log) in [
        (&model, "sim_lawnmower.csv"),
        (&ss_model, "sim_lawnmower_ss.csv"),
    ] {
        let bytes = std::fs::read(path)?;
        let (rows, sim) = firmware_sim::sim::run(
            &sc,
            &bytes,
            &mut firmware_sim::sim::Scripted(&sc),
            &Default::default(),
        )?;
        firmware_sim::sim::write_log(&a.out.join(log), &rows)?;
        sim_text += &firmware_sim::sim::format_summary(&sc.name, &sim);
        sim_text += &format!("log: {log}\n\n");
        sims.push(sim);
    }
    let report_path = a.out.join("report.html");
    let html = std::fs::read_to_string(&report_path)?;
    let section = format!(
        "<h2>Firmware in the loop (rovnet-sim, {} scenario, each model)</h2>\n<pre>{}</pre>\n</body>",
        sc.name, sim_text
    );
    crate::atomic::write_bytes(&report_path, html.replace("</body>", &section).as_bytes())?;
    let json = serde_json::json!({
        "training": {"network": o.report, "statespace": ss_report},
        "test": ev,
        "firmware_sim": sims,
    });
    crate::atomic::write_bytes(
        &a.out.join("report.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    println!("\n{}", crate::eval::table(&ev));
    print!("{sim_text}");
    println!(
        "models:  {} (paper's network), {} (state-space)\nreport:  {}\nfigures: {}\ndata:    {}\ntotal {:.1} s",
        model.display(),
        ss_model.display(),
        a.out.join("report.html").display(),
        a.out.join("figures").display(),
        data_dir.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The states of a state-space model: the outputs, then — when the data
/// has the attitude (`phi` and `theta`) — the gravity direction in body
/// axes `g_x g_y g_z` (it drives the restoring moments; unlike raw angles
/// it is continuous through φ = ±π and bounded).
fn state_names(outputs: &[String], data: &[PathBuf], attitude: Attitude) -> Result<Vec<String>> {
    let mut states = outputs.to_vec();
    let first = data
        .first()
        .ok_or_else(|| anyhow::anyhow!("no training data given"))?;
    let columns = crate::data::read_header(first)?;
    let has_attitude = ["phi", "theta"]
        .iter()
        .all(|c| columns.iter().any(|h| h == c));
    if has_attitude {
        let extras: &[&str] = match attitude {
            Attitude::Gravity => &crate::pipeline::GRAVITY_COLUMNS,
            Attitude::Euler => &["phi", "theta"],
        };
        for &extra in extras {
            if !states.iter().any(|s| s == extra) {
                states.push(extra.to_string());
            }
        }
    }
    Ok(states)
}

/// Trains a state-space model on `train` (selected on `val`) and writes it
/// to `out`; returns the training report.
fn fit_state_space(
    net: &NetArgs,
    attitude: Attitude,
    windows_s: &[f64],
    inputs: &[String],
    outputs: &[String],
    current: CurrentMode,
    resample: Option<Resample>,
    train: &[PathBuf],
    val: &[PathBuf],
    out: &Path,
    signals: &Signals,
    metadata: serde_json::Value,
) -> Result<TrainReport> {
    use crate::ss_train::{StateProblem, StateSequence};
    if current == CurrentMode::Input {
        bail!("--model statespace learns the water-relative velocity: use --current relative or ignore");
    }
    let states = state_names(outputs, train, attitude)?;
    if states.len() > crate::ss_train::MAX_STATES || inputs.len() > 8 {
        bail!(
            "the state-space model holds at most 12 states and 8 inputs (got {} states: {}, and {} inputs)",
            states.len(),
            states.join(","),
            inputs.len()
        );
    }
    let hidden = net.hidden();
    if hidden.is_empty() || hidden.len() > 2 || hidden.iter().any(|w| *w == 0 || *w > 64) {
        bail!(
            "--hidden for the state-space model is one or two widths in 1..=64, e.g. 32 or 32,32 (got {:?})",
            hidden
        );
    }
    let h = hidden[0] as usize;
    let h2 = hidden.get(1).copied().unwrap_or(0) as usize;
    if h2 > h {
        bail!("--hidden {h},{h2}: the second layer may not be wider than the first");
    }
    if windows_s.is_empty() || windows_s.iter().any(|w| !w.is_finite() || *w < 0.0) {
        bail!("--windows must be seconds ≥ 0 (0 = the whole sequence), e.g. 6,30,0");
    }
    let to_ss = |s: &[Sequence]| {
        s.iter()
            .map(|q| StateSequence {
                u: q.x.clone(),
                x: q.y.clone(),
            })
            .collect::<Vec<_>>()
    };
    let (train_seqs, dt) = load_sequences(train, inputs, &states, current, resample)?;
    let val_seqs = if val.is_empty() {
        vec![]
    } else {
        let (v, dtv) = load_sequences(val, inputs, &states, current, resample)?;
        if (dtv - dt).abs() > 1e-6 * dt {
            bail!("validation sample time {dtv} s differs from training {dt} s");
        }
        v
    };
    let ranges = crate::signals::Ranges::of(&train_seqs);
    let mut pr = StateProblem::new(to_ss(&train_seqs), h, outputs.len(), dt, 60);
    pr.h2 = h2;
    let g_idx: Vec<usize> = crate::pipeline::GRAVITY_COLUMNS
        .iter()
        .filter_map(|g| states.iter().position(|s| s == g))
        .collect();
    if g_idx.len() == 3 {
        pr.share_scale(&g_idx);
    }
    let val_pr = (!val_seqs.is_empty()).then(|| {
        let mut v = StateProblem::new(to_ss(&val_seqs), h, outputs.len(), dt, usize::MAX / 4);
        v.h2 = h2;
        v.fixed = pr.fixed.clone(); // the training normalisation
        v
    });
    let windows: Vec<f64> = windows_s
        .iter()
        .map(|w| if *w <= 0.0 { 1e9 } else { *w })
        .collect();
    eprintln!(
        "training a state-space model: {} states ({}), hidden {}, {} parameters, windows {} s, on {} sequences ({} samples)",
        states.len(),
        states.join(" "),
        hidden.iter().map(|w| w.to_string()).collect::<Vec<_>>().join("+"),
        pr.n_params(),
        windows_s
            .iter()
            .map(|w| if *w <= 0.0 { "whole".to_string() } else { w.to_string() })
            .collect::<Vec<_>>()
            .join(" → "),
        train_seqs.len(),
        train_seqs.iter().map(|s| s.x.len()).sum::<usize>()
    );
    let opts = net.options_for(
        &format!("statespace h{h} h2 {h2} states {states:?} windows {windows:?} dt {dt}"),
        &[train_seqs, val_seqs].concat(),
    );
    let mut progress = Progress::new(
        (net.iters() * windows.len() * net.restarts.max(1)) as u64,
        "train",
    );
    pr.schedule = windows.clone();
    let (mut theta, mut report) =
        crate::trainer::train(&mut pr, val_pr.as_ref(), &opts, None, &mut progress)?;
    eprintln!("{}", report.summary());
    let mut meta = metadata;
    let n_out = outputs.len();
    let shape = dynnet::StateSpaceShape {
        nx: states.len(),
        nu: inputs.len(),
        h,
        h2,
        n_out,
    };
    let build = |runtime: &[f64], report: &TrainReport, meta: &mut serde_json::Value| {
        meta["seed"] = report.seed.into();
        meta["bfgs_iterations"] = report.iterations.into();
        meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
        let info = dynnet::model::write::ModelInfo {
            sample_time: dt as f32,
            inputs: crate::signals::channels(inputs, &ranges.inputs, &signals.units),
            outputs: crate::signals::channels(outputs, &ranges.targets, &signals.units),
            states: states.clone(),
            current: signals.current,
            notes: meta.to_string(),
        };
        dynnet::model::write::state_space_to_bytes(shape, runtime, &info)
            .map_err(|e| anyhow::anyhow!("cannot encode the model: {e}"))
    };
    meta["kind"] = "statespace".into();
    meta["hidden"] = serde_json::json!(hidden);
    meta["windows"] = serde_json::json!(windows_s);
    let mut bytes = build(&pr.runtime(&theta), &report, &mut meta)?;
    let (mut st, mut text) = ss_stability(&bytes, out, &pr, n_out)?;
    // Repair: continue the last stage from this model with a hinge penalty
    // on free runs at zero and full ± input, beyond 80 % of the check's
    // bound, selected on the penalised training cost (the validation cost
    // knows nothing of boundedness). The runs grow from 2 minutes to the
    // check's 30: over 30 minutes of an unstable run the gradient explodes
    // and no step is accepted, while a model bounded over a shorter run
    // has a tame gradient over the longer one.
    let repair = TrainOptions {
        restarts: 1,
        checkpoint: None,
        resume: false,
        fingerprint: format!("{}-repair", opts.fingerprint),
        settings: crate::bfgs::Settings {
            first_step: Some(0.01),
            ..opts.settings.clone()
        },
        ..opts.clone()
    };
    let last = [*windows.last().unwrap_or(&1e9)];
    for hold_s in [120.0, 600.0, st.seconds] {
        if st.bounded || opts.interrupted() {
            break;
        }
        eprintln!(
            "the model is {text}: continuing the last stage with a penalty on {hold_s:.0}-s free runs at zero and full ± input"
        );
        pr.add_holds(&crate::eval::rest_state(&states), hold_s, 0.8);
        let (t2, r2) = {
            pr.schedule = last.to_vec();
            crate::trainer::train::<_, crate::ss_train::StateProblem>(
                &mut pr,
                None,
                &repair,
                Some(&theta),
                &mut progress,
            )?
        };
        eprintln!(
            "repair: {} iterations in {:.1} s, final penalised cost {:.6}",
            r2.iterations,
            r2.seconds,
            r2.cost.last().copied().unwrap_or(f64::NAN)
        );
        if r2.iterations == 0 {
            continue;
        }
        theta = t2;
        report.iterations += r2.iterations;
        report.seconds += r2.seconds;
        report.stop = r2.stop;
        report.interrupted |= r2.interrupted;
        report.stage_starts.push(report.cost.len());
        report.cost.extend(&r2.cost);
        meta["repaired"] = true.into();
        bytes = build(&pr.runtime(&theta), &report, &mut meta)?;
        (st, text) = ss_stability(&bytes, out, &pr, n_out)?;
    }
    // Never write what the controller could not load.
    dynnet::HostModel::load(&bytes)
        .map_err(|e| anyhow::anyhow!("internal error: the model does not validate: {e}"))?;
    require_bounded(&st, &text, net.allow_unbounded)?;
    crate::atomic::write_bytes(out, &bytes)?;
    Ok(report)
}

/// `rovnet train --model statespace`.
fn train_state_space(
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
    if !a.val.is_empty() {
        let ev = crate::eval::evaluate(&crate::eval::EvalArgs {
            json: true,
            resample: a.resample,
            ..crate::eval::EvalArgs::new(vec![a.out.clone()], a.val.clone())
        })?;
        println!("validation data:\n{}", crate::eval::table(&ev));
        json["validation"] = serde_json::to_value(&ev)?;
    } else {
        println!("(no --val given: no validation scores)");
    }
    let rp = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    crate::atomic::write_bytes(&rp, serde_json::to_string_pretty(&json)?.as_bytes())?;
    println!("wrote {} and {}", a.out.display(), rp.display());
    interrupted_error(&report, &a.out)
}
