//! `rovnet train --model hybrid`: the physics model trained as
//! `--model physics` trains it, then a state-space residual (the stable
//! class, its trainer and recipe) on what the physics model leaves — the
//! measured outputs minus its free run on each training file — driven by
//! the model inputs alone; the residual's correction kept, per output,
//! only where it improves validation.

use crate::data::sequences::{CurrentMode, Resample, Sequence};
use crate::error::{err, Context, Result};
use crate::identify::fit::{state_space, Signals};
use crate::identify::model::{load_model, LoadedModel};
use crate::identify::physics::fit::{fit_physics_on, PhysReport, PhysicsOptions};
use crate::identify::recipe::{Attitude, ModelFamily, Recipe};
use crate::identify::trainer::TrainReport;
use std::path::{Path, PathBuf};

/// Share of each training sequence that validates when no validation
/// data is given (the state-space trainer's hold-out).
const HOLDOUT: f64 = 0.2;

/// The residual's recipe: the state-space model's defaults, smaller (a
/// residual corrects a model that is mostly right; the MCU flies it beside
/// the physics model within one tick), with the physics recipe's
/// iterations per stage, seed, clock and boundedness settings.
pub fn residual_recipe(physics: &Recipe) -> Recipe {
    Recipe {
        hidden: vec![8],
        activation: dynnet::Activation::FastTanh,
        iters: physics.iters,
        seed: physics.seed,
        time_limit: physics.time_limit,
        allow_unbounded: physics.allow_unbounded,
        ..Recipe::state_space()
    }
}

/// What the hybrid's training found, for its report.
#[derive(Debug, serde::Serialize)]
pub struct HybridReport {
    /// The residual's training report (`None`: no residual was trained,
    /// e.g. a stopped physics training).
    pub residual: Option<TrainReport>,
    /// Where the two were scored (`"validation files"` or the hold-out).
    pub scored_on: String,
    /// The physics model's free-run FIT per output there.
    pub physics_fit: Vec<f64>,
    /// The hybrid's (every output corrected) free-run FIT per output there.
    pub hybrid_fit: Vec<f64>,
    /// Per output, whether the residual's correction is kept.
    pub mask: Vec<bool>,
    /// Whether the written model is the hybrid (`false`: the physics
    /// model alone, the residual improving no output).
    pub kept: bool,
    /// The sentence that says what was written.
    pub verdict: String,
}

/// Trains the hybrid on `train_files` (the residual selected on
/// `val_files`, or without them on the last `HOLDOUT` of each training
/// sequence) and writes the model file `out` (the hybrid, or the physics
/// model alone when the residual improves no output) and the physics
/// model's vehicle file. `residual` is the residual's recipe
/// ([`residual_recipe`]).
#[allow(clippy::too_many_arguments)]
pub fn fit_hybrid(
    recipe: &Recipe,
    residual: &Recipe,
    o: &PhysicsOptions,
    inputs: &[String],
    outputs: &[String],
    current: CurrentMode,
    resample: Option<Resample>,
    train_files: &[PathBuf],
    val_files: &[PathBuf],
    out: &Path,
    signals: &Signals,
    metadata: serde_json::Value,
) -> Result<(PhysReport, HybridReport)> {
    let tmp = tempfile::Builder::new()
        .prefix(".rovnet-hybrid")
        .tempdir()
        .context("cannot create a scratch directory for the hybrid's training")?;
    let phys_path = tmp.path().join("physics.rvnt");
    let phys_recipe = Recipe {
        family: ModelFamily::Physics,
        ..recipe.clone()
    };
    let mut meta = metadata.clone();
    meta["hybrid_part"] = "physics".into();
    // The data read once: the physics model trains on it, the residual on
    // what the physics model leaves of it.
    crate::identify::physics::fit::check(o, inputs, outputs, current)?;
    let data =
        crate::identify::physics::fit::load(inputs, current, resample, train_files, val_files)?;
    let (train, val) = (&data.train, &data.val);
    let rep = fit_physics_on(
        &phys_recipe,
        o,
        inputs,
        outputs,
        &data,
        &phys_path,
        signals,
        meta,
    )?;
    let phys_bytes = std::fs::read(&phys_path)?;
    if rep.training.interrupted || rovnet_io::signals::stopped() {
        // Stopped: the physics model so far, no residual.
        crate::atomic::write_bytes(out, &phys_bytes)?;
        let verdict = "the training was stopped before the residual: the model written is the physics model alone".to_string();
        let hr = HybridReport {
            residual: None,
            scored_on: String::new(),
            physics_fit: vec![],
            hybrid_fit: vec![],
            mask: vec![false; outputs.len()],
            kept: false,
            verdict,
        };
        return Ok((rep, hr));
    }
    let mut phys = load_model(&phys_path)?;
    // The residual's data: the inputs, and the outputs less the physics
    // model's free run (0 where that is not finite).
    let residual_of = |seqs: &[Sequence], phys: &mut LoadedModel| -> Vec<Sequence> {
        seqs.iter()
            .map(|s| {
                let pred = phys.run(&s.x, &s.y);
                let y =
                    s.y.iter()
                        .zip(&pred)
                        .map(|(y, p)| {
                            (0..outputs.len())
                                .map(|q| {
                                    let r = y[q] - p[q];
                                    if r.is_finite() {
                                        r
                                    } else {
                                        0.0
                                    }
                                })
                                .collect()
                        })
                        .collect();
                Sequence {
                    name: format!("{} (residual)", s.name),
                    x: s.x.clone(),
                    y,
                }
            })
            .collect()
    };
    let columns: Vec<String> = inputs.iter().chain(outputs).cloned().collect();
    let setup = state_space::check(
        residual,
        state_space::states_of(outputs, &columns, Attitude::Euler),
        inputs,
        &o.windows,
    )?;
    let data = state_space::Data {
        train: residual_of(train, &mut phys),
        val: residual_of(val, &mut phys),
        dt: data.dt,
    };
    let res_path = tmp.path().join("residual.rvnt");
    eprintln!("training the residual: a state-space model of what the physics model leaves");
    let res_signals = Signals {
        units: signals.units.clone(),
        current: dynnet::CurrentUse::Ignored,
    };
    let mut meta = metadata.clone();
    meta["hybrid_part"] = "residual".into();
    let res_report = state_space::fit_on(
        residual,
        &setup,
        inputs,
        outputs,
        data,
        &res_path,
        &res_signals,
        meta,
    )?;
    let res_bytes = std::fs::read(&res_path)?;
    let res_any = dynnet::HostModel::load(&res_bytes)
        .map_err(|e| err!("internal error: the residual does not load: {e}"))?;
    let dynnet::AnyModel::StateSpace(res_model) = &res_any else {
        return Err(err!(
            "internal error: the residual is not a state-space model"
        ));
    };
    let phys_any = dynnet::HostModel::load(&phys_bytes)
        .map_err(|e| err!("internal error: the physics model does not load: {e}"))?;
    let dynnet::AnyModel::Physics(phys_model) = &phys_any else {
        return Err(err!(
            "internal error: the physics part is not a physics model"
        ));
    };
    // Score both on the validation data: the hybrid with every output
    // corrected, the physics model alone.
    let (scored_on, score_seqs, k0s) = if val.is_empty() {
        let k0s: Vec<usize> = train
            .iter()
            .map(|s| s.x.len() - (HOLDOUT * s.x.len() as f64).round() as usize)
            .collect();
        (
            format!(
                "the last {:.0} % of each training sequence",
                100.0 * HOLDOUT
            ),
            train,
            k0s,
        )
    } else {
        ("the validation files".to_string(), val, vec![0; val.len()])
    };
    let full = hybrid_bytes(phys_model, res_model, 0x3f, metadata.clone())?;
    let mut hyb = crate::identify::model::load_model_bytes(out, &full)?;
    let physics_fit = free_run_fit(&mut phys, score_seqs, &k0s, outputs.len());
    let hybrid_fit = free_run_fit(&mut hyb, score_seqs, &k0s, outputs.len());
    let mask: Vec<bool> = physics_fit
        .iter()
        .zip(&hybrid_fit)
        .map(|(p, h)| h > p)
        .collect();
    let bits = mask
        .iter()
        .enumerate()
        .fold(0u8, |m, (i, k)| if *k { m | 1 << i } else { m });
    let names = |keep: bool| {
        outputs
            .iter()
            .zip(&mask)
            .filter(|(_, k)| **k == keep)
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(",")
    };
    let (bytes, kept, verdict) = if bits == 0 {
        (
            phys_bytes.clone(),
            false,
            format!("the residual improves no output on {scored_on}: the model written is the physics model alone"),
        )
    } else {
        let mut meta = metadata;
        meta["hybrid"] = serde_json::json!({
            "mask": mask, "scored_on": scored_on,
            "physics_fit": physics_fit, "hybrid_fit": hybrid_fit,
        });
        let bytes = hybrid_bytes(phys_model, res_model, bits, meta)?;
        let rest = names(false);
        (
            bytes,
            true,
            format!(
                "the hybrid: the residual corrects {} (it improves them on {scored_on}){}",
                names(true),
                if rest.is_empty() {
                    String::new()
                } else {
                    format!("; {rest} from the physics model alone")
                }
            ),
        )
    };
    if kept {
        // Both parts are bounded by construction, and so is their sum;
        // the check says so on the file written.
        let (st, text) = crate::identify::fit::stability_of(
            &bytes,
            out,
            train.iter().flat_map(|s| &s.x),
            train.iter().flat_map(|s| s.y.iter().map(|r| &r[..6])),
        )?;
        crate::identify::fit::require_bounded(&st, &text, recipe.allow_unbounded)?;
    }
    crate::atomic::write_bytes(out, &bytes)?;
    eprintln!("{verdict}");
    Ok((
        rep,
        HybridReport {
            residual: Some(res_report),
            scored_on,
            physics_fit,
            hybrid_fit,
            mask,
            kept,
            verdict,
        },
    ))
}

/// Each output's free-run FIT of `m` over `seqs`, each run from sample
/// `k0s[i]` (the measured state there) to its end, all runs pooled.
fn free_run_fit(m: &mut LoadedModel, seqs: &[Sequence], k0s: &[usize], n_out: usize) -> Vec<f64> {
    let (mut ys, mut ps) = (vec![], vec![]);
    for (s, &k0) in seqs.iter().zip(k0s) {
        if k0 >= s.x.len() {
            continue;
        }
        let p = m.predict(&s.x, &s.y, k0, s.x.len(), 0);
        ys.extend(s.y[k0..].iter().map(|r| r[..n_out].to_vec()));
        ps.extend(p);
    }
    (0..n_out)
        .map(|q| crate::identify::metrics::fit(&ys, &ps, q))
        .collect()
}

/// The hybrid file of a physics model and a residual with the output mask
/// `mask`, the channels and sample time of the physics model's file.
fn hybrid_bytes<const NX: usize, const NU: usize, const H: usize, const H2: usize>(
    phys: &dynnet::PhysicsModel<'_>,
    res: &dynnet::StateSpaceModel<'_, NX, NU, H, H2>,
    mask: u8,
    meta: serde_json::Value,
) -> Result<Vec<u8>> {
    let widen = |v: Vec<f32>| v.into_iter().map(f64::from).collect::<Vec<f64>>();
    let mut pc = vec![0.0f32; phys.model.param_count()];
    phys.model.to_flat(&mut pc);
    let mut rc = vec![0.0f32; res.model.param_count()];
    res.model.to_flat(&mut rc);
    let channels = |c: &dynnet::model::Channels<'_>| {
        c.iter()
            .map(|c| dynnet::model::write::ChannelInfo {
                name: c.name.into(),
                unit: c.unit.into(),
                range: c.range,
            })
            .collect()
    };
    let mut notes: serde_json::Value =
        serde_json::from_str(phys.meta.notes).unwrap_or(serde_json::json!({}));
    notes["kind"] = "hybrid".into();
    notes["residual_notes"] =
        serde_json::from_str(res.meta.notes).unwrap_or(serde_json::Value::Null);
    if let Some(h) = meta.get("hybrid") {
        notes["hybrid"] = h.clone();
    }
    let info = dynnet::model::write::ModelInfo {
        sample_time: phys.meta.sample_time,
        inputs: channels(&phys.meta.inputs),
        outputs: channels(&phys.meta.outputs),
        states: vec![],
        current: phys.meta.current,
        notes: notes.to_string(),
    };
    let res_states: Vec<String> = res
        .meta
        .states
        .iter()
        .map(|s| format!("residual_{s}"))
        .collect();
    let bytes = dynnet::model::write::hybrid_to_bytes(
        phys.model.n_inputs(),
        phys.model.substeps(),
        &widen(pc),
        res.model.shape(),
        &widen(rc),
        &res_states,
        mask,
        &info,
    )
    .map_err(|e| err!("cannot encode the hybrid model: {e}"))?;
    // Never write what the controller could not load.
    dynnet::HostModel::load(&bytes)
        .map_err(|e| err!("internal error: the hybrid model does not validate: {e}"))?;
    Ok(bytes)
}

/// Whether a loaded model is a hybrid.
pub fn is_hybrid(m: &LoadedModel) -> bool {
    m.family() == ModelFamily::Hybrid
}
