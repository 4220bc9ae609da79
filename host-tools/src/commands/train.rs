//! `rovnet train`: a [`TrainConfig`] run end to end: output paths
//! checked, the data read, the model fitted ([`crate::identify::fit`])
//! and written with its report, the validation scores printed.

use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::data::signals::UnitOverrides;
use crate::error::{bail, Interrupted, Result};
use crate::evaluate::EvalConfig;
use crate::identify::fit::*;
use crate::identify::recipe::{Attitude, ModelFamily, Recipe};
use crate::identify::trainer::TrainReport;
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
    /// JSON training report to write.
    pub report: PathBuf,
    /// Input columns; `None`: every `tau_*` column of the training data
    /// that varies.
    pub inputs: Option<Vec<String>>,
    /// Output columns.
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

/// The physics model's settings (`--model physics`).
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

/// Fails early, before any training, if an output of `rovnet train`
/// (model, report, checkpoint) cannot be written.
fn check_outputs(c: &TrainConfig) -> Result<()> {
    let vehicle = (c.recipe.family == ModelFamily::Physics).then_some(&c.physics.vehicle_out);
    for p in [
        Some(&c.out),
        Some(&c.report),
        c.recipe.checkpoint.as_ref(),
        vehicle,
    ]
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

/// Runs a training: checks every output path, reads the data, trains
/// (and with `sufficiency` measures whether the data suffice), writes the
/// model and its report, and prints the validation scores.
pub fn train(c: &TrainConfig) -> Result<()> {
    // Every output path before minutes of training.
    check_outputs(c)?;
    let inputs = resolve_inputs(c)?;
    let outputs = &c.outputs;
    let signals = Signals {
        units: c.units.clone(),
        current: crate::data::signals::current_use(c.current, &c.data)?,
    };
    if c.recipe.family == ModelFamily::Statespace {
        return train_state_space(c, &inputs, &signals);
    }
    if c.recipe.family == ModelFamily::Physics {
        return train_physics(c, &inputs, &signals);
    }
    let (train_seqs, dt) = load_sequences(&c.data, &inputs, outputs, c.current, c.sampling)?;
    let (val_seqs, dtv) = if c.val.is_empty() {
        (vec![], dt)
    } else {
        load_sequences(&c.val, &inputs, outputs, c.current, c.sampling)?
    };
    if (dtv - dt).abs() > 1e-6 * dt {
        bail!("validation sample time {dtv} s differs from training {dt} s");
    }
    if let Some(s) = train_seqs.iter().find(|s| s.x.len() <= c.recipe.burn_in) {
        bail!(
            "--burn-in {} samples is not shorter than {} ({} samples): no sample would be scored",
            c.recipe.burn_in,
            s.name,
            s.x.len()
        );
    }
    let meta = serde_json::json!({
        "data": data_meta(&c.data),
        "current": c.current,
        "hidden": c.recipe.hidden, "order": c.recipe.order, "output_order": c.recipe.output_order,
    });
    let o = fit_and_score(
        &c.recipe, &inputs, outputs, train_seqs, val_seqs, None, dt, &c.out, &signals, meta,
    )?;
    let report = &c.report;
    let mut json = serde_json::json!({
        "training": o.report,
        "validation": { "fit": o.fit_net, "rmse": o.rmse_net, "arx_fit": o.fit_arx, "arx_rmse": o.rmse_arx, "outputs": outputs },
    });
    if c.sufficiency && !o.report.interrupted {
        // ARX on the full data was scored on the validation files above.
        let arx = Some(o.fit_arx.clone());
        json["sufficiency"] = sufficiency_or_note(sufficiency(c, &inputs, &signals, dt, arx));
    }
    write_or_withdraw(report, &serde_json::to_string_pretty(&json)?, &c.out)?;
    if c.val.is_empty() {
        println!("(no --val given: the scores below are on the training data)");
    } else {
        println!("validation data, free run from rest:");
    }
    println!("{}", table(outputs, &o));
    println!("wrote {} and {}", c.out.display(), report.display());
    interrupted_error(&o.report, &c.out)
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

/// A training of the state-space model.
fn train_state_space(c: &TrainConfig, inputs: &[String], signals: &Signals) -> Result<()> {
    let meta = serde_json::json!({ "data": data_meta(&c.data) });
    let report = fit_state_space(
        &c.recipe, c.attitude, &c.windows, inputs, &c.outputs, c.current, c.sampling, &c.data,
        &c.val, &c.out, signals, meta,
    )?;
    let mut json = serde_json::json!({ "training": report });
    if c.sufficiency && !report.interrupted {
        let dt = crate::evaluate::load_model(&c.out)?.sample_time;
        json["sufficiency"] = sufficiency_or_note(sufficiency(c, inputs, signals, dt, None));
    }
    if !c.val.is_empty() {
        let ev = crate::evaluate::evaluate(&EvalConfig {
            sampling: c.sampling,
            ..EvalConfig::new(vec![c.out.clone()], c.val.clone())
        })?;
        println!("validation data:\n{}", crate::report::table(&ev));
        json["validation"] = serde_json::to_value(&ev)?;
    } else {
        println!("(no --val given: no validation scores)");
    }
    write_or_withdraw(&c.report, &serde_json::to_string_pretty(&json)?, &c.out)?;
    println!("wrote {} and {}", c.out.display(), c.report.display());
    interrupted_error(&report, &c.out)
}

/// The physics model's options of a training.
fn physics_options(c: &TrainConfig) -> Result<crate::identify::physics::fit::PhysicsOptions> {
    let true_vehicle = match &c.physics.true_vehicle {
        Some(v) => Some((
            v.clone(),
            *crate::simulate::vehicle::load(v)
                .map_err(|e| crate::error::err!("--true-vehicle: {e}"))?
                .params(),
        )),
        None => None,
    };
    if let Some(m) = c.physics.mass {
        if !(m > 0.0) || !m.is_finite() {
            bail!("--mass must be a number of kg > 0 (got {m})");
        }
    }
    Ok(crate::identify::physics::fit::PhysicsOptions {
        windows: c.windows.clone(),
        substeps: c.physics.substeps,
        mass: c.physics.mass,
        true_vehicle,
        vehicle_out: c.physics.vehicle_out.clone(),
    })
}

/// A training of the physics model.
fn train_physics(c: &TrainConfig, inputs: &[String], signals: &Signals) -> Result<()> {
    let o = physics_options(c)?;
    let meta = serde_json::json!({ "data": data_meta(&c.data) });
    let rep = crate::identify::physics::fit::fit_physics(
        &c.recipe, &o, inputs, &c.outputs, c.current, c.sampling, &c.data, &c.val, &c.out, signals,
        meta,
    )?;
    let mut json = serde_json::json!({ "training": rep.training, "physics": {
        "start": rep.start, "coefficients": rep.coefficients, "warnings": rep.warnings,
        "vehicle_file": rep.vehicle_file, "vehicle_note": rep.vehicle_note,
    }});
    let truth = o.true_vehicle.as_ref().map(|(n, _)| n.as_str());
    println!(
        "{}",
        crate::identify::physics::fit::table(
            &rep.coefficients,
            &c.out.display().to_string(),
            truth
        )
    );
    if c.sufficiency && !rep.training.interrupted {
        let dt = crate::evaluate::load_model(&c.out)?.sample_time;
        json["sufficiency"] = sufficiency_or_note(sufficiency(c, inputs, signals, dt, None));
    }
    if !c.val.is_empty() {
        let ev = crate::evaluate::evaluate(&EvalConfig {
            sampling: c.sampling,
            ..EvalConfig::new(vec![c.out.clone()], c.val.clone())
        })?;
        println!("validation data:\n{}", crate::report::table(&ev));
        json["validation"] = serde_json::to_value(&ev)?;
    } else {
        println!("(no --val given: no validation scores)");
    }
    write_or_withdraw(&c.report, &serde_json::to_string_pretty(&json)?, &c.out)?;
    match &rep.vehicle_file {
        Some(v) => println!(
            "wrote {}, {} and the identified vehicle {}",
            c.out.display(),
            c.report.display(),
            v.display()
        ),
        None => println!("wrote {} and {}", c.out.display(), c.report.display()),
    }
    interrupted_error(&rep.training, &c.out)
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

/// `sufficiency`: the recipe of `c` again on 25 % and 50 % of each
/// training file; every model (and ARX) scored in free run on the
/// validation files; the sentences printed and the figure written beside
/// the model.
fn sufficiency(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    dt: f64,
    arx_full: Option<Vec<f64>>,
) -> Result<Vec<crate::identify::sufficiency::Curve>> {
    use crate::identify::sufficiency::{arx_val_fit, measure, val_fit};
    let outputs = &c.outputs;
    let (val_seqs, _) = load_sequences(&c.val, inputs, outputs, c.current, c.sampling)?;
    let label = c.recipe.family.to_string();
    let recipe = Recipe {
        allow_unbounded: true,
        checkpoint: None,
        resume: false,
        ..c.recipe.clone()
    };
    // ARX on the full data: the caller's when it has it (the network's
    // training scores it), else fitted here.
    let arx_full = match arx_full {
        Some(f) => f,
        None => {
            let train = load_sequences(&c.data, inputs, outputs, c.current, c.sampling)?.0;
            arx_val_fit(&train, &val_seqs, c.recipe.arx_orders)
        }
    };
    let full = vec![
        (
            label.clone(),
            val_fit(&c.out, &c.val, c.current, c.sampling)?,
        ),
        ("ARX".to_string(), arx_full),
    ];
    let curves = measure(&c.data, dt, full, |files, scratch| {
        let (part, dt) = load_sequences(files, inputs, outputs, c.current, c.sampling)?;
        let arx = arx_val_fit(&part, &val_seqs, c.recipe.arx_orders);
        match c.recipe.family {
            ModelFamily::Network => {
                fit_and_score(
                    &recipe,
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
            ModelFamily::Physics => {
                let o = crate::identify::physics::fit::PhysicsOptions {
                    vehicle_out: scratch.with_extension("toml"),
                    ..physics_options(c)?
                };
                crate::identify::physics::fit::fit_physics(
                    &recipe,
                    &o,
                    inputs,
                    outputs,
                    c.current,
                    c.sampling,
                    files,
                    &c.val,
                    scratch,
                    signals,
                    serde_json::json!({}),
                )?;
            }
            ModelFamily::Statespace => {
                fit_state_space(
                    &recipe,
                    c.attitude,
                    &c.windows,
                    inputs,
                    outputs,
                    c.current,
                    c.sampling,
                    files,
                    &c.val,
                    scratch,
                    signals,
                    serde_json::json!({}),
                )?;
            }
        }
        Ok(vec![
            (
                label.clone(),
                val_fit(scratch, &c.val, c.current, c.sampling)?,
            ),
            ("ARX".to_string(), arx),
        ])
    })?;
    for curve in &curves {
        println!("{}", curve.sentence);
    }
    let stem = c.out.with_file_name(format!(
        "{}_data_sufficiency",
        c.out.file_stem().unwrap_or_default().to_string_lossy()
    ));
    if let Some(f) =
        crate::report::sufficiency_figure(&stem, &curves, &crate::evaluate::data_about(&c.val))?
    {
        println!("figure: {} (and .svg)", f.png.display());
    }
    Ok(curves)
}
