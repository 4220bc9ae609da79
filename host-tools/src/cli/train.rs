//! `rovnet train`: its arguments, their checks, and the command.

pub use crate::cli::net::*;
use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::error::{bail, Result};
use crate::identify::fit::*;
use crate::identify::trainer::TrainReport;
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
    if let Some(dt) = a.dt {
        if !(dt > 0.0) || !dt.is_finite() {
            bail!("--dt must be > 0 s (got {dt})");
        }
        return Ok(Some(Resample::rows(dt)));
    }
    Ok(match a.resample {
        Some(dt) if !(dt > 0.0) || !dt.is_finite() => bail!("--resample must be > 0 s (got {dt})"),
        Some(dt) => Some(Resample {
            dt,
            max_gap: a.max_gap.unwrap_or(5.0 * dt),
            rows_are_samples: false,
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
            crate::error::bail!(
                "--activation logistic: the state-space model takes tanh or fast-tanh"
            );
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
        return Err(crate::error::Error::Context {
            context: format!(
                "the report could not be written, so {} was removed",
                model.display()
            ),
            source: Box::new(e.into()),
        });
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
        // ARX on the full data was scored on the validation files above.
        let arx = Some(o.fit_arx.clone());
        json["sufficiency"] =
            sufficiency_or_note(sufficiency(a, &inputs, &outputs, &signals, dt, arx));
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
        json["sufficiency"] =
            sufficiency_or_note(sufficiency(a, inputs, outputs, signals, dt, None));
    }
    if !a.val.is_empty() {
        let ev = crate::evaluate::evaluate(&crate::cli::evaluate::EvalArgs {
            json: true,
            dt: a.dt,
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

/// The data-sufficiency result for the JSON report; a failure (e.g. a
/// quarter of a short file is too short to train on) is said, and the
/// model already written and its report are kept.
fn sufficiency_or_note(r: Result<Vec<crate::identify::sufficiency::Curve>>) -> serde_json::Value {
    match r.and_then(|c| Ok(serde_json::to_value(c)?)) {
        Ok(v) => v,
        Err(e) => {
            eprintln!("note: the data sufficiency could not be measured: {e:#}");
            serde_json::json!({ "error": format!("{e:#}") })
        }
    }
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
    arx_full: Option<Vec<f64>>,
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
    // ARX on the full data: the caller's when it has it (the network's
    // training scores it), else fitted here.
    let arx_full = match arx_full {
        Some(f) => f,
        None => {
            let train = load_sequences(&a.data, inputs, outputs, a.current, resample)?.0;
            arx_val_fit(&train, &val_seqs, a.net.arx_orders)
        }
    };
    let full = vec![
        (label.clone(), val_fit(&a.out, &a.val, a.current, resample)?),
        ("ARX".to_string(), arx_full),
    ];
    let curves = measure(&a.data, dt, full, |files, scratch| {
        let (part, dt) = load_sequences(files, inputs, outputs, a.current, resample)?;
        let arx = arx_val_fit(&part, &val_seqs, a.net.arx_orders);
        match a.model {
            ModelFamily::Network => {
                fit_and_score(
                    &net,
                    inputs,
                    outputs,
                    part,
                    val_seqs.clone(),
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
