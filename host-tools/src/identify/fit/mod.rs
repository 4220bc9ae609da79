//! Fitting a model to data and writing its file. `fit` (`job`) is the
//! one fit path over the families, which `rovnet train`, the demo and the
//! data-sufficiency runs call; the network and its ARX baseline are
//! trained and scored here, the state-space model in `state_space`, the
//! physics model and the hybrid in their modules; every fit runs the
//! boundedness check of `bounded` before it writes its model file with its
//! typed metadata.

use crate::error::Result;
use crate::identify::arx::Arx;
use crate::identify::metrics::scores;
use crate::identify::network::{Norm, Problem, Sequence};
use crate::identify::recipe::Recipe;
use crate::identify::trainer::{train, TrainReport};
use crate::progress::Progress;
use std::path::Path;

mod bounded;
pub(crate) mod job;
pub(crate) mod state_space;
pub(crate) use bounded::{check_bounded, require_bounded, stability_of};
pub(crate) use job::{fit, Job, Loaded};
pub(crate) use state_space::fit_state_space;

/// The trained network and ARX, evaluated.
#[derive(Clone)]
pub(crate) struct Outcome {
    pub(crate) fit_net: Vec<f64>,
    pub(crate) rmse_net: Vec<f64>,
    pub(crate) fit_arx: Vec<f64>,
    pub(crate) rmse_arx: Vec<f64>,
    pub(crate) report: TrainReport,
}

/// Trains the network of `recipe` on `train_seqs` (selected on
/// `val_seqs`) and the ARX baseline, scores both on the test data (else the
/// validation, else the training data), and writes the network's model
/// file to `model_path` if it passes the boundedness check.
pub(crate) fn fit_and_score(
    recipe: &Recipe,
    inputs: &[String],
    outputs: &[String],
    train_seqs: Vec<Sequence>,
    val_seqs: Vec<Sequence>,
    test_seqs: Option<&[Sequence]>,
    dt: f64,
    model_path: &Path,
    signals: &Signals,
    metadata: serde_json::Value,
) -> Result<Outcome> {
    let n_in = train_seqs[0].x[0].len();
    let arch = recipe.arch(n_in, outputs.len())?;
    let ranges = crate::data::signals::Ranges::of(&train_seqs);
    let norm = Norm::from_data(&train_seqs);
    let (arx, arx_sel) = Arx::select(&train_seqs, &val_seqs, &norm, recipe.arx_orders);
    eprintln!("baseline: {}", arx_sel.describe());
    let mut pr = Problem {
        arch: arch.clone(),
        norm: norm.clone(),
        seqs: train_seqs,
        burn_in: recipe.burn_in,
    };
    let val = if val_seqs.is_empty() {
        None
    } else {
        Some(Problem {
            arch,
            norm,
            seqs: val_seqs,
            burn_in: recipe.burn_in,
        })
    };
    eprintln!(
        "training {} parameters ({} in the model file with the fixed normalisation) on {} sequences ({} samples)",
        pr.n_params(),
        dynnet::param_count(pr.arch.n_inputs, &pr.arch.shapes),
        pr.seqs.len(),
        pr.seqs.iter().map(|s| s.x.len()).sum::<usize>()
    );
    let mut progress = Progress::new((recipe.iters * recipe.restarts.max(1)) as u64, "train");
    let opts = recipe.options(
        &pr.arch,
        pr.seqs.iter().chain(val.iter().flat_map(|v| &v.seqs)),
        pr.n_params(),
    );
    let (theta, report) = train(&mut pr, val.as_ref(), &opts, None, &mut progress)?;
    eprintln!("{}", report.summary());
    let p = pr.runtime(&theta);
    // Scored on the test data, else the validation data, else the
    // training data (borrowed, not copied).
    let test_seqs: &[Sequence] = match (test_seqs, &val) {
        (Some(t), _) => t,
        (None, Some(v)) => &v.seqs,
        (None, None) => &pr.seqs,
    };
    let preds: Vec<Vec<Vec<f64>>> = test_seqs.iter().map(|s| pr.simulate(&p, &s.x)).collect();
    let (fit_net, rmse_net) = scores(test_seqs, &preds, outputs.len());
    drop(preds); // one model's predictions in memory at a time
    let arx_preds: Vec<Vec<Vec<f64>>> = test_seqs
        .iter()
        .map(|s| arx.simulate(&s.x, &s.y[0]))
        .collect();
    let (fit_arx, rmse_arx) = scores(test_seqs, &arx_preds, outputs.len());
    let mut meta = metadata;
    meta["bfgs_iterations"] = report.iterations.into();
    meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
    meta["seed"] = recipe.seed.into();
    meta["input_levels"] = input_levels_json(pr.seqs.iter().flat_map(|s| &s.x), inputs.len());
    let mut in_names = inputs.to_vec();
    if n_in > inputs.len() {
        in_names.extend(["current_bx", "current_by", "current_bz"].map(String::from));
    }
    let info = dynnet::model::write::ModelInfo {
        sample_time: dt as f32,
        inputs: crate::data::signals::channels(&in_names, &ranges.inputs, &signals.units),
        outputs: crate::data::signals::channels(outputs, &ranges.targets, &signals.units),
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
        recipe.allow_unbounded || report.interrupted,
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

/// The scores of an [`Outcome`] per output, as a Markdown table.
pub(crate) fn table(outputs: &[String], o: &Outcome) -> String {
    let mut s = String::from(
        "| output | network FIT % | network RMSE | ARX FIT % | ARX RMSE |\n|---|---|---|---|---|\n",
    );
    for (i, name) in outputs.iter().enumerate() {
        s += &format!(
            "| {name} | {} | {:.4} | {} | {:.4} |\n",
            crate::identify::metrics::fit_text(o.fit_net[i]),
            o.rmse_net[i],
            crate::identify::metrics::fit_text(o.fit_arx[i]),
            o.rmse_arx[i]
        );
    }
    s
}

/// The quantiles of the first `n` columns of the training inputs
/// ([`crate::identify::stability::input_levels`]) as the model file's metadata
/// records them (`input_levels`): the boundedness check draws its
/// random-input runs from them, in training and in `rovnet evaluate`.
fn input_levels_json<'a>(rows: impl Iterator<Item = &'a Vec<f64>>, n: usize) -> serde_json::Value {
    let mut levels = crate::identify::stability::input_levels(rows.cloned());
    levels.truncate(n);
    serde_json::json!(levels)
}

/// What the model file records about the signals besides their names:
/// the units the user gave and how the current entered training.
#[derive(Clone, Debug)]
pub struct Signals {
    /// `name:unit` given on the command line.
    pub units: crate::data::signals::UnitOverrides,
    /// The current mode as trained.
    pub current: dynnet::CurrentUse,
}

/// The model file's bytes, validated as the controller would load them.
pub fn model_bytes(
    problem: &Problem,
    theta: &[f64],
    info: &dynnet::model::write::ModelInfo,
) -> Result<Vec<u8>> {
    let p = problem.runtime(theta);
    let bytes =
        dynnet::model::write::to_bytes(problem.arch.n_inputs, &problem.arch.shapes, &p, info)
            .map_err(|e| crate::error::err!("cannot encode the model: {e}"))?;
    // Never write what the controller could not load.
    dynnet::HostModel::load(&bytes)
        .map_err(|e| crate::error::err!("internal error: the model does not validate: {e}"))?;
    Ok(bytes)
}
