//! `rovnet train`: a [`TrainConfig`] run end to end: inputs and outputs
//! declared and checked, the data read, the model fitted
//! ([`crate::identify::fit`]), the model and its report committed
//! together, the validation scores printed.

use crate::data::sequences::{CurrentMode, Resample};
use crate::data::signals::UnitOverrides;
use crate::error::{Interrupted, Result};
use crate::identify::fit::*;
use crate::identify::recipe::{Attitude, ModelFamily, Recipe};
use kinds::*;
use rovnet_io::outputs::{Out, Outputs};

mod kinds;
use std::path::{Path, PathBuf};

/// A training's settings.
#[derive(Debug, Clone)]
pub struct TrainConfig {
    /// Training CSV files (one sequence each, or several split at gaps).
    pub data: Vec<PathBuf>,
    /// Validation CSV files (early stop and model selection); may be empty.
    pub val: Vec<PathBuf>,
    /// Model file to write.
    pub out: PathBuf,
    /// JSON training report to write (`None`: the model's path with
    /// `.json`, or none when the model goes to a device or descriptor).
    pub report: Option<PathBuf>,
    /// Input columns; `None`: every `tau_*` column of the training data
    /// that varies.
    pub inputs: Option<Vec<String>>,
    /// The output columns the model predicts.
    pub outputs: Vec<String>,
    /// Units given for columns (`name:unit`).
    pub units: UnitOverrides,
    /// How current columns are used.
    pub current: CurrentMode,
    /// Rows `dt` apart, resampling, or (`None`) the files' regular time.
    pub sampling: Option<Resample>,
    /// How the state-space model carries the attitude.
    pub attitude: Attitude,
    /// State-space training windows, s, growing (0 = the whole sequence).
    pub windows: Vec<f64>,
    /// Also measure whether the data suffice (25 % and 50 % of the data).
    pub sufficiency: bool,
    /// The physics model's settings.
    pub physics: PhysicsConfig,
    /// Model family, architecture and solver.
    pub recipe: Recipe,
}

/// The physics model's settings (`--model physics` and `--model hybrid`).
#[derive(Debug, Clone)]
pub struct PhysicsConfig {
    /// RK4 steps per sample (at least).
    pub substeps: usize,
    /// The rigid-body mass, kg, for the vehicle file.
    pub mass: Option<f64>,
    /// The vehicle the data came from (a preset or a file), when known.
    pub true_vehicle: Option<String>,
    /// The vehicle file to write.
    pub vehicle_out: PathBuf,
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

/// The data files and their content hashes, for a model's metadata.
pub(crate) fn data_meta(paths: &[PathBuf]) -> Vec<serde_json::Value> {
    paths
        .iter()
        .map(|p| serde_json::json!({"file": p.display().to_string(), "fnv64": hash_file(p)}))
        .collect()
}

/// The inputs of `rovnet train`: `--inputs`, or every `tau_*` column of
/// the training data that varies.
fn resolve_inputs(c: &TrainConfig) -> Result<Vec<String>> {
    if let Some(inputs) = &c.inputs {
        return Ok(inputs.clone());
    }
    let (live, constant) = crate::data::sequences::default_inputs(&c.data)?;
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
    Ok(live)
}

/// Where a training's outputs go, declared before any work: the model,
/// the sufficiency figure (PNG and SVG), the report last (the JSON records
/// the model's CRC: a pair one run wrote), the checkpoint written in place.
pub(crate) struct Declared {
    outs: Outputs,
    model: Out,
    /// The physics model's identified vehicle file.
    pub(crate) vehicle: Option<Out>,
    figure: Option<(Out, Out)>,
    report: Option<Out>,
}

/// Declares (and so checks) every input and output of `c` before any
/// work: no output is an input or another output, each can be written.
fn declare(c: &TrainConfig) -> Result<Declared> {
    let mut outs = Outputs::new();
    outs.inputs("--data", crate::data::read_paths(&c.data));
    outs.inputs("--val", crate::data::read_paths(&c.val));
    let model = outs.file("--out", &c.out)?;
    let file = outs.is_file(model);
    let report = match &c.report {
        Some(r) => Some(r.clone()),
        None if file => Some(c.out.with_extension("json")),
        None => {
            eprintln!(
                "note: --out {} is not a file: no training report is written (--report FILE writes one)",
                c.out.display()
            );
            None
        }
    };
    let figure = match (c.sufficiency, file) {
        (true, true) => {
            let stem = sufficiency_stem(&c.out);
            let flag = "--sufficiency (its figure)";
            Some((
                outs.file(
                    flag,
                    &crate::report::figures::with_extension_added(&stem, "png"),
                )?,
                outs.file(
                    flag,
                    &crate::report::figures::with_extension_added(&stem, "svg"),
                )?,
            ))
        }
        (true, false) => {
            eprintln!(
                "note: --out {} is not a file: the data-sufficiency figure, drawn beside the model, is not drawn",
                c.out.display()
            );
            None
        }
        _ => None,
    };
    let report = report.map(|r| outs.file("--report", &r)).transpose()?;
    let vehicle = match c.recipe.family {
        ModelFamily::Physics | ModelFamily::Hybrid => {
            Some(outs.file("--vehicle-out", &c.physics.vehicle_out)?)
        }
        _ => None,
    };
    if let Some(ck) = &c.recipe.checkpoint {
        if c.recipe.resume {
            outs.inputs("--checkpoint", [ck]);
        }
        outs.in_place("--checkpoint", ck)?;
    }
    Ok(Declared {
        outs,
        model,
        vehicle,
        figure,
        report,
    })
}

/// The figure of `--sufficiency` beside the model: `<out stem>_data_sufficiency`.
fn sufficiency_stem(out: &Path) -> PathBuf {
    out.with_file_name(format!(
        "{}_data_sufficiency",
        out.file_stem().unwrap_or_default().to_string_lossy()
    ))
}

/// What a training report records of its model: the file, its size and
/// its CRC-32, so that a reader can tell the report of another model (two
/// runs at once, a model replaced since).
pub(crate) fn model_record(shown: &Path, bytes: &[u8]) -> serde_json::Value {
    serde_json::json!({
        "file": shown.display().to_string(),
        "bytes": bytes.len(),
        "crc32": format!("{:08x}", crate::evaluate::file_crc(bytes)),
    })
}

/// Runs a training: declares and checks every output, reads the data,
/// trains (and with `sufficiency` measures whether the data suffice),
/// commits the model and its report together, and prints the validation
/// scores. Ctrl-C stops it cleanly: what is complete is kept and said.
pub fn train(c: &TrainConfig) -> Result<()> {
    let mut d = declare(c)?;
    let _stop = rovnet_io::signals::graceful(
        "stopping after this iteration: the best model so far will be written",
    );
    let inputs = resolve_inputs(c)?;
    let signals = Signals {
        units: c.units.clone(),
        current: crate::data::signals::current_use(c.current, &c.data)?,
    };
    let staged = d.outs.path(d.model).to_path_buf();
    let (mut json, training, dt, table, arx_full) = train_model(c, &inputs, &signals, &staged, &d)?;
    let bytes = std::fs::read(&staged)?;
    json["model"] = model_record(&c.out, &bytes);
    // The training is complete (or stopped: the best so far); the data
    // sufficiency only if it was not stopped.
    let mut stop = training
        .interrupted
        .then(|| interrupted_text(&training, &c.out));
    if stop.is_none() && rovnet_io::signals::stopped() {
        stop = Some(format!(
            "stopped after the training; {} holds the trained model",
            c.out.display()
        ));
    }
    let mut sentences = vec![];
    let mut figure_png = None;
    if c.sufficiency && stop.is_none() {
        match sufficiency(c, &inputs, &signals, dt, arx_full, &staged) {
            Ok(curves) => {
                sentences = curves.iter().map(|c| c.sentence.clone()).collect();
                if let Some((png, _)) = d.figure {
                    let stem = d.outs.path(png).with_extension("");
                    let drawn = crate::report::sufficiency_figure(
                        &stem,
                        &curves,
                        &crate::evaluate::data_about(&c.val),
                    )?;
                    figure_png = drawn.map(|_| d.outs.given(png).to_path_buf());
                }
                json["sufficiency"] = serde_json::to_value(&curves)?;
            }
            Err(e) if e.interrupted().is_some() => {
                json["sufficiency"] = serde_json::json!({ "stopped": e.to_string() });
                stop = Some(format!(
                    "the data-sufficiency runs were stopped: {} and its report hold the trained model, without the sufficiency (no figure written)",
                    c.out.display()
                ));
            }
            Err(e) => {
                eprintln!("note: the data sufficiency could not be measured: {e:#}");
                json["sufficiency"] = serde_json::json!({ "error": format!("{e:#}") });
            }
        }
    }
    if let Some((png, svg)) = d.figure.filter(|_| figure_png.is_none()) {
        d.outs.discard(png);
        d.outs.discard(svg);
    }
    if let Some(r) = d.report {
        d.outs
            .write(r, serde_json::to_string_pretty(&json)?.as_bytes())?;
    }
    let report = d.report.map(|r| d.outs.given(r).to_path_buf());
    d.outs.commit()?;
    rovnet_io::outln!("{table}");
    for s in &sentences {
        rovnet_io::outln!("{s}");
    }
    if let Some(f) = &figure_png {
        rovnet_io::outln!("figure: {} (and .svg)", f.display());
    }
    match &report {
        Some(r) => rovnet_io::outln!("wrote {} and {}", c.out.display(), r.display()),
        None => rovnet_io::outln!("wrote {}", c.out.display()),
    }
    match stop {
        Some(s) => Err(Interrupted(s).into()),
        None => Ok(()),
    }
}

/// `sufficiency`: the recipe of `c` again on 25 % and 50 % of each
/// training file, every model (and ARX) scored in free run on the
/// validation files ([`crate::identify::sufficiency::Run`]); `model` is the
/// one trained on all the data.
fn sufficiency(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    dt: f64,
    arx_full: Option<Vec<f64>>,
    model: &Path,
) -> Result<Vec<crate::identify::sufficiency::Curve>> {
    let physics = match c.recipe.family {
        ModelFamily::Physics | ModelFamily::Hybrid => Some(physics_options(c, model)?),
        _ => None,
    };
    let run = crate::identify::sufficiency::Run {
        train: &c.data,
        val: &c.val,
        inputs,
        outputs: &c.outputs,
        current: c.current,
        sampling: c.sampling,
        attitude: c.attitude,
        windows: &c.windows,
        signals,
        dt,
        arx_orders: c.recipe.arx_orders,
        physics: physics.as_ref(),
    };
    let full = crate::identify::sufficiency::val_fit(model, &c.val, c.current, c.sampling)?;
    let _stop = rovnet_io::signals::graceful(
        "stopping the data-sufficiency runs: the model and its report will be written, no sufficiency figure",
    );
    run.measure(&[(c.recipe.clone(), full)], arx_full)
}
