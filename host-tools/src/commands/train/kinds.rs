//! Each model family's training within `rovnet train`: the model fitted
//! and written, its validation scores (one helper for every family that
//! the evaluator scores) and the text printed.

use super::{data_meta, Declared, TrainConfig};
use crate::data::sequences::load_sequences;
use crate::error::{bail, Result};
use crate::evaluate::EvalConfig;
use crate::identify::fit::*;
use crate::identify::trainer::TrainReport;
use rovnet_io::outputs::Outputs;
use std::path::Path;

/// What a training produced: its JSON report so far, the training
/// report, the sample time, the score table to print, and (the network)
/// ARX's validation FIT on all the data.
pub(super) type Trained = (
    serde_json::Value,
    TrainReport,
    f64,
    String,
    Option<Vec<f64>>,
);

/// The paper's network trained on `c`, its model written to `model`.
pub(super) fn train_network(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    model: &Path,
) -> Result<Trained> {
    let outputs = &c.outputs;
    let (train_seqs, dt) = load_sequences(&c.data, inputs, outputs, c.current, c.sampling)?;
    let (val_seqs, dtv) = if c.val.is_empty() {
        (vec![], dt)
    } else {
        load_sequences(&c.val, inputs, outputs, c.current, c.sampling)?
    };
    if (dtv - dt).abs() > 1e-6 * dt {
        bail!("validation sample time {dtv} s differs from training {dt} s");
    }
    crate::identify::arx::require_samples(&train_seqs, "the training data")?;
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
        &c.recipe, inputs, outputs, train_seqs, val_seqs, None, dt, model, signals, meta,
    )?;
    let json = serde_json::json!({
        "training": o.report,
        "validation": {
            "fit": crate::evaluate::fits_json(&o.fit_net),
            "rmse": o.rmse_net,
            "arx_fit": crate::evaluate::fits_json(&o.fit_arx),
            "arx_rmse": o.rmse_arx,
            "outputs": outputs,
        },
    });
    let head = if c.val.is_empty() {
        "(no --val given: the scores below are on the training data)"
    } else {
        "validation data, free run from rest:"
    };
    let text = format!("{head}\n{}", table(outputs, &o));
    // ARX on the full data was scored on the validation files.
    let arx = Some(o.fit_arx.clone());
    Ok((json, o.report, dt, text, arx))
}

/// After a training stopped by Ctrl-C: what it kept.
pub(super) fn interrupted_text(report: &TrainReport, model: &Path) -> String {
    format!(
        "training stopped after {} iterations; {} holds the best parameters so far",
        report.iterations,
        model.display()
    )
}

/// A training of the state-space model, written to `model`, scored on
/// the validation files.
pub(super) fn train_state_space(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    model: &Path,
) -> Result<Trained> {
    let meta = serde_json::json!({ "data": data_meta(&c.data) });
    let report = fit_state_space(
        &c.recipe, c.attitude, &c.windows, inputs, &c.outputs, c.current, c.sampling, &c.data,
        &c.val, model, signals, meta,
    )?;
    let dt = crate::evaluate::load_model(model)?.sample_time;
    let mut json = serde_json::json!({ "training": report });
    let text = match validation(c, model, &mut json)? {
        Some(t) => format!("validation data:\n{t}"),
        None => "(no --val given: no validation scores)".to_string(),
    };
    Ok((json, report, dt, text, None))
}

/// The model `model` scored by the evaluator on the validation files
/// (`json["validation"]` set) and its table, or `None` without `--val`.
fn validation(
    c: &TrainConfig,
    model: &Path,
    json: &mut serde_json::Value,
) -> Result<Option<String>> {
    if c.val.is_empty() {
        return Ok(None);
    }
    let mut ev = crate::evaluate::evaluate(
        &EvalConfig {
            sampling: c.sampling,
            ..EvalConfig::new(vec![model.to_path_buf()], c.val.clone())
        },
        &mut Outputs::new(),
    )?
    .ev;
    for m in &mut ev.models {
        m.file = Some(c.out.clone());
    }
    json["validation"] = serde_json::to_value(&ev)?;
    Ok(Some(crate::report::table(&ev)))
}

/// The physics model's options of a training (its vehicle file written
/// to `vehicle_out`).
pub(crate) fn physics_options(
    c: &TrainConfig,
    vehicle_out: &Path,
) -> Result<crate::identify::physics::fit::PhysicsOptions> {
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
        vehicle_out: vehicle_out.to_path_buf(),
    })
}

/// A training of the physics model, its model written to `model` and its
/// vehicle file to the staged `--vehicle-out`.
pub(super) fn train_physics(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    model: &Path,
    d: &Declared,
) -> Result<Trained> {
    let vehicle = d.vehicle.map(|v| d.outs.path(v).to_path_buf());
    let o = physics_options(c, vehicle.as_deref().unwrap_or(model))?;
    let meta = serde_json::json!({ "data": data_meta(&c.data) });
    let rep = crate::identify::physics::fit::fit_physics(
        &c.recipe, &o, inputs, &c.outputs, c.current, c.sampling, &c.data, &c.val, model, signals,
        meta,
    )?;
    let shown = rep
        .vehicle_file
        .as_ref()
        .map(|_| c.physics.vehicle_out.clone());
    let mut json = serde_json::json!({ "training": rep.training, "physics": physics_json(&rep, shown.as_deref()) });
    let truth = o.true_vehicle.as_ref().map(|(n, _)| n.as_str());
    let mut text =
        crate::report::coefficient_table(&rep.coefficients, &c.out.display().to_string(), truth)
            .markdown();
    let dt = crate::evaluate::load_model(model)?.sample_time;
    match validation(c, model, &mut json)? {
        Some(t) => text.push_str(&format!("\nvalidation data:\n{t}")),
        None => text.push_str("\n(no --val given: no validation scores)"),
    }
    if let Some(v) = &shown {
        text.push_str(&format!("\nthe identified vehicle: {}", v.display()));
    }
    Ok((json, rep.training, dt, text, None))
}

/// What a training report records of the physics model besides its
/// training: the start, the coefficients, the warnings, the vehicle file.
pub(crate) fn physics_json(
    rep: &crate::identify::physics::fit::PhysReport,
    vehicle: Option<&Path>,
) -> serde_json::Value {
    serde_json::json!({
        "start": rep.start, "coefficients": rep.coefficients, "warnings": rep.warnings,
        "vehicle_file": vehicle, "vehicle_note": rep.vehicle_note,
    })
}

/// A training of the hybrid model (the physics model as
/// [`train_physics`] trains it, then the residual), written to `model`,
/// its physics part's vehicle file to the staged `--vehicle-out`.
pub(super) fn train_hybrid(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    model: &Path,
    d: &Declared,
) -> Result<Trained> {
    use crate::identify::hybrid::fit::{fit_hybrid, residual_recipe};
    let vehicle = d.vehicle.map(|v| d.outs.path(v).to_path_buf());
    let o = physics_options(c, vehicle.as_deref().unwrap_or(model))?;
    let meta = serde_json::json!({ "data": data_meta(&c.data) });
    let (rep, hy) = fit_hybrid(
        &c.recipe,
        &residual_recipe(&c.recipe),
        &o,
        inputs,
        &c.outputs,
        c.current,
        c.sampling,
        &c.data,
        &c.val,
        model,
        signals,
        meta,
    )?;
    let shown = rep
        .vehicle_file
        .as_ref()
        .map(|_| c.physics.vehicle_out.clone());
    let mut json = serde_json::json!({
        "training": rep.training,
        "physics": physics_json(&rep, shown.as_deref()),
        "hybrid": hy,
    });
    let truth = o.true_vehicle.as_ref().map(|(n, _)| n.as_str());
    let mut text =
        crate::report::coefficient_table(&rep.coefficients, &c.out.display().to_string(), truth)
            .markdown();
    text.push_str(&format!("\n{}", hybrid_table(&c.outputs, &hy)));
    let dt = crate::evaluate::load_model(model)?.sample_time;
    match validation(c, model, &mut json)? {
        Some(t) => text.push_str(&format!("\nvalidation data:\n{t}")),
        None => text.push_str("\n(no --val given: no validation scores)"),
    }
    if let Some(v) = &shown {
        text.push_str(&format!("\nthe identified vehicle: {}", v.display()));
    }
    Ok((json, rep.training, dt, text, None))
}

/// The hybrid's scores per output: the physics model's, the hybrid's with
/// every output corrected, and whether the correction is kept.
fn hybrid_table(outputs: &[String], hy: &crate::identify::hybrid::fit::HybridReport) -> String {
    let mut t = format!(
        "free-run FIT on {}:\n| output | physics | hybrid | residual kept |\n|---|---|---|---|\n",
        hy.scored_on
    );
    for (i, n) in outputs.iter().enumerate() {
        let cell = |v: &[f64]| v.get(i).map_or("-".to_string(), |f| format!("{f:.1}"));
        t.push_str(&format!(
            "| {n} | {} | {} | {} |\n",
            cell(&hy.physics_fit),
            cell(&hy.hybrid_fit),
            if hy.mask.get(i).copied().unwrap_or(false) {
                "yes"
            } else {
                "no"
            }
        ));
    }
    t.push_str(&hy.verdict);
    t
}
