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

/// The model of `c`'s recipe trained through the one fit path
/// ([`fit`]), written to `model` (the physics model's vehicle file to the
/// staged `--vehicle-out`): the JSON report, the scores on the validation
/// files and the text printed, which the families share but for what only
/// one of them has (the network's ARX scores from its training, the
/// physics model's coefficients, the hybrid's mask).
pub(super) fn train_model(
    c: &TrainConfig,
    inputs: &[String],
    signals: &Signals,
    model: &Path,
    d: &Declared,
) -> Result<Trained> {
    use crate::identify::recipe::ModelFamily;
    let family = c.recipe.family;
    let loaded = match family {
        ModelFamily::Network => Some(network_data(c, inputs)?),
        _ => None,
    };
    let vehicle = d.vehicle.map(|v| d.outs.path(v).to_path_buf());
    let physics = match family {
        ModelFamily::Physics | ModelFamily::Hybrid => {
            Some(physics_options(c, vehicle.as_deref().unwrap_or(model))?)
        }
        _ => None,
    };
    let metadata = match family {
        ModelFamily::Network => serde_json::json!({
            "data": data_meta(&c.data),
            "current": c.current,
            "hidden": c.recipe.hidden, "order": c.recipe.order, "output_order": c.recipe.output_order,
        }),
        _ => serde_json::json!({ "data": data_meta(&c.data) }),
    };
    let net_dt = loaded.as_ref().map(|l| l.dt);
    let f = fit(Job {
        recipe: &c.recipe,
        inputs,
        outputs: &c.outputs,
        current: c.current,
        resample: c.sampling,
        train: &c.data,
        val: &c.val,
        loaded,
        out: model,
        signals,
        metadata,
        attitude: c.attitude,
        windows: &c.windows,
        physics: physics.as_ref(),
        residual: None,
    })?;
    let mut json = serde_json::json!({ "training": f.training });
    let mut text: Vec<String> = vec![];
    if let Some(o) = &f.scores {
        // The network and ARX, scored on the validation files in training.
        json["validation"] = serde_json::json!({
            "fit": crate::evaluate::fits_json(&o.fit_net),
            "rmse": o.rmse_net,
            "arx_fit": crate::evaluate::fits_json(&o.fit_arx),
            "arx_rmse": o.rmse_arx,
            "outputs": c.outputs,
        });
        let head = if c.val.is_empty() {
            "(no --val given: the scores below are on the training data)"
        } else {
            "validation data, free run from rest:"
        };
        text.push(format!("{head}\n{}", table(&c.outputs, o)));
    }
    let shown = f
        .physics
        .as_ref()
        .and_then(|rep| rep.vehicle_file.as_ref())
        .map(|_| c.physics.vehicle_out.clone());
    if let Some(rep) = &f.physics {
        json["physics"] = physics_json(rep, shown.as_deref());
        let truth = physics
            .as_ref()
            .and_then(|o| o.true_vehicle.as_ref())
            .map(|(n, _)| n.as_str());
        text.push(
            crate::report::coefficient_table(
                &rep.coefficients,
                &c.out.display().to_string(),
                truth,
            )
            .markdown(),
        );
    }
    if let Some(hy) = &f.hybrid {
        json["hybrid"] = serde_json::to_value(hy)?;
        text.push(hybrid_table(&c.outputs, hy));
    }
    if f.scores.is_none() {
        // The other families, scored by the evaluator.
        text.push(match validation(c, model, &mut json)? {
            Some(t) => format!("validation data:\n{t}"),
            None => "(no --val given: no validation scores)".to_string(),
        });
    }
    if let Some(v) = &shown {
        text.push(format!("the identified vehicle: {}", v.display()));
    }
    let dt = match net_dt {
        Some(dt) => dt,
        None => crate::evaluate::load_model(model)?.sample_time,
    };
    // ARX on the full data was scored on the validation files.
    let arx = f.scores.map(|o| o.fit_arx);
    Ok((json, f.training, dt, text.join("\n"), arx))
}

/// The network's sequences of `c`'s training and validation files, each
/// long enough for the recipe's burn-in and for the ARX baseline.
fn network_data(c: &TrainConfig, inputs: &[String]) -> Result<Loaded> {
    let outputs = &c.outputs;
    let (train, dt) = load_sequences(&c.data, inputs, outputs, c.current, c.sampling)?;
    let (val, dtv) = if c.val.is_empty() {
        (vec![], dt)
    } else {
        load_sequences(&c.val, inputs, outputs, c.current, c.sampling)?
    };
    if (dtv - dt).abs() > 1e-6 * dt {
        bail!("validation sample time {dtv} s differs from training {dt} s");
    }
    crate::identify::arx::require_samples(&train, "the training data")?;
    if let Some(s) = train.iter().find(|s| s.x.len() <= c.recipe.burn_in) {
        bail!(
            "--burn-in {} samples is not shorter than {} ({} samples): no sample would be scored",
            c.recipe.burn_in,
            s.name,
            s.x.len()
        );
    }
    Ok(Loaded { train, val, dt })
}

/// After a training stopped by Ctrl-C: what it kept.
pub(super) fn interrupted_text(report: &TrainReport, model: &Path) -> String {
    format!(
        "training stopped after {} iterations; {} holds the best parameters so far",
        report.iterations,
        model.display()
    )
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
        provenance: None,
    })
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
