//! The one fit path over the model families: [`fit`] trains the family
//! of a [`Job`]'s recipe on its data, runs that family's phases after the
//! training (the boundedness check every family runs before it writes;
//! the hybrid's residual and its per-output mask) and writes the model
//! file. `rovnet train`, the demo and the data-sufficiency runs all fit
//! through it.

use super::{fit_and_score, fit_state_space, Outcome, Signals};
use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::error::{bail, err, Result};
use crate::identify::hybrid::fit::{fit_hybrid, residual_recipe, HybridReport};
use crate::identify::network::Sequence;
use crate::identify::physics::fit::{fit_physics, PhysReport, PhysicsOptions};
use crate::identify::recipe::{Attitude, ModelFamily, Recipe};
use crate::identify::trainer::TrainReport;
use std::path::{Path, PathBuf};

/// Sequences of the training and validation files with the job's outputs
/// as targets (what the network trains on), parsed by the caller already:
/// the fit borrows them instead of reading the files again.
pub(crate) struct Loaded {
    /// Of the training files.
    pub train: Vec<Sequence>,
    /// Of the validation files (empty: none).
    pub val: Vec<Sequence>,
    /// Their sample time, s.
    pub dt: f64,
}

/// One fit: the recipe (its family picks the model), the data and its
/// channels, the model file written, and the options of the families that
/// have them.
pub(crate) struct Job<'a> {
    /// The recipe; [`Recipe::family`] is the family fitted.
    pub recipe: &'a Recipe,
    /// Input columns.
    pub inputs: &'a [String],
    /// Output columns.
    pub outputs: &'a [String],
    /// How current columns are used.
    pub current: CurrentMode,
    /// The data's sampling.
    pub resample: Option<Resample>,
    /// Training files.
    pub train: &'a [PathBuf],
    /// Validation files (empty: a hold-out or none, as the family does).
    pub val: &'a [PathBuf],
    /// The network's sequences of `train` and `val`, when the caller has
    /// them (`None`: parsed here).
    pub loaded: Option<Loaded>,
    /// The model file written.
    pub out: &'a Path,
    /// Units and the current's use, for the model file.
    pub signals: &'a Signals,
    /// The training record the model file's notes start from.
    pub metadata: serde_json::Value,
    /// The state-space model's attitude states.
    pub attitude: Attitude,
    /// The training windows of the state-space, physics and hybrid
    /// models, s (0: the whole sequence).
    pub windows: &'a [f64],
    /// The physics model's options (the physics model and the hybrid).
    pub physics: Option<&'a PhysicsOptions>,
    /// The hybrid's residual recipe (`None`: [`residual_recipe`]).
    pub residual: Option<&'a Recipe>,
}

/// What a fit produced besides the model file.
pub(crate) struct Fitted {
    /// The training's report (the hybrid's: its physics part's).
    pub training: TrainReport,
    /// The network's and ARX's scores (the network only).
    pub scores: Option<Outcome>,
    /// The physics model's coefficients, start and vehicle file (the
    /// physics model and the hybrid).
    pub physics: Option<PhysReport>,
    /// The residual's training, scores and mask (the hybrid only).
    pub hybrid: Option<HybridReport>,
}

/// Fits the family of `job.recipe` and writes its model file.
pub(crate) fn fit(job: Job<'_>) -> Result<Fitted> {
    let fitted = |training: TrainReport| Fitted {
        training,
        scores: None,
        physics: None,
        hybrid: None,
    };
    let physics_options = || {
        job.physics
            .ok_or_else(|| err!("internal error: a physics fit without its options"))
    };
    match job.recipe.family {
        ModelFamily::Network => {
            let l = match job.loaded {
                Some(l) => l,
                None => network_sequences(&job)?,
            };
            let o = fit_and_score(
                job.recipe,
                job.inputs,
                job.outputs,
                l.train,
                l.val,
                None,
                l.dt,
                job.out,
                job.signals,
                job.metadata,
            )?;
            Ok(Fitted {
                scores: Some(o.clone()),
                ..fitted(o.report)
            })
        }
        ModelFamily::Statespace => Ok(fitted(fit_state_space(
            job.recipe,
            job.attitude,
            job.windows,
            job.inputs,
            job.outputs,
            job.current,
            job.resample,
            job.train,
            job.val,
            job.out,
            job.signals,
            job.metadata,
        )?)),
        ModelFamily::Physics => {
            let rep = fit_physics(
                job.recipe,
                physics_options()?,
                job.inputs,
                job.outputs,
                job.current,
                job.resample,
                job.train,
                job.val,
                job.out,
                job.signals,
                job.metadata,
            )?;
            Ok(Fitted {
                physics: Some(rep.clone()),
                ..fitted(rep.training)
            })
        }
        ModelFamily::Hybrid => {
            let residual = job
                .residual
                .cloned()
                .unwrap_or_else(|| residual_recipe(job.recipe));
            let (rep, hy) = fit_hybrid(
                job.recipe,
                &residual,
                physics_options()?,
                job.inputs,
                job.outputs,
                job.current,
                job.resample,
                job.train,
                job.val,
                job.out,
                job.signals,
                job.metadata,
            )?;
            Ok(Fitted {
                physics: Some(rep.clone()),
                hybrid: Some(hy),
                ..fitted(rep.training)
            })
        }
    }
}

/// The network's sequences of the job's files.
fn network_sequences(job: &Job<'_>) -> Result<Loaded> {
    let (train, dt) = load_sequences(
        job.train,
        job.inputs,
        job.outputs,
        job.current,
        job.resample,
    )?;
    let val = if job.val.is_empty() {
        vec![]
    } else {
        let (v, dtv) = load_sequences(job.val, job.inputs, job.outputs, job.current, job.resample)?;
        if (dtv - dt).abs() > 1e-6 * dt {
            bail!("validation sample time {dtv} s differs from training {dt} s");
        }
        v
    };
    Ok(Loaded { train, val, dt })
}
