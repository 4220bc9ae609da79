//! Fitting a state-space model: its states from the data's columns, a
//! validation hold-out when none is given, the window schedule, the
//! trainer, and the model file with its encoder and metadata.

use super::bounded::ss_stability;
use super::{require_bounded, Signals};
use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::error::{bail, Result};
use crate::identify::network::Sequence;
use crate::identify::recipe::{Attitude, Recipe};
use crate::identify::trainer::TrainReport;
use crate::progress::Progress;
use std::path::{Path, PathBuf};

/// The states of a state-space model: the outputs, then — when the data
/// has the attitude (`phi` and `theta`) — the gravity direction in body
/// axes `g_x g_y g_z` (it drives the restoring moments; unlike raw angles
/// it is continuous through φ = ±π and bounded).
pub(crate) fn state_names(
    outputs: &[String],
    data: &[PathBuf],
    attitude: Attitude,
) -> Result<Vec<String>> {
    let first = data
        .first()
        .ok_or_else(|| crate::error::err!("no training data given"))?;
    let columns = crate::data::read_header(first)?;
    Ok(states_of(outputs, &columns, attitude))
}

/// [`state_names`] of data with the columns `columns`.
pub(crate) fn states_of(outputs: &[String], columns: &[String], attitude: Attitude) -> Vec<String> {
    let mut states = outputs.to_vec();
    let has_attitude = ["phi", "theta"]
        .iter()
        .all(|c| columns.iter().any(|h| h == c));
    if has_attitude {
        let extras: &[&str] = match attitude {
            Attitude::Gravity => &crate::data::sequences::GRAVITY_COLUMNS,
            Attitude::Euler => &["phi", "theta"],
        };
        for &extra in extras {
            if !states.iter().any(|s| s == extra) {
                states.push(extra.to_string());
            }
        }
    }
    states
}

/// Share of each training sequence held out for validation when no
/// validation data is given.
const HOLDOUT: f64 = 0.2;

/// Without validation data: the last [`HOLDOUT`] of each training sequence
/// long enough to spare it (at least 50 samples left either side) as the
/// validation data, cut off the training data. Training selects on data it
/// was not fitted to: a state-space model has enough parameters to learn
/// a few minutes of log by heart, and the training cost alone then picks
/// the iterate that does so best.
fn holdout(train: &mut [Sequence]) -> Vec<Sequence> {
    let mut val = vec![];
    for s in train.iter_mut() {
        let n = s.x.len();
        let cut = n - (HOLDOUT * n as f64).round() as usize;
        if cut >= 50 && n - cut >= 50 {
            val.push(Sequence {
                name: format!("{} (last {:.0} %)", s.name, 100.0 * HOLDOUT),
                x: s.x.split_off(cut),
                y: s.y.split_off(cut),
            });
        }
    }
    if !val.is_empty() {
        eprintln!(
            "no --val: the last {:.0} % of each training file validates ({} files; training selects on it)",
            100.0 * HOLDOUT,
            val.len()
        );
    }
    val
}

/// Trains a state-space model on the files `train` (selected on `val`)
/// and writes it to `out`; returns the training report. The phases:
/// [`check`] the recipe against the model's states and inputs, load the
/// data once, then [`fit_on`] the sequences.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_state_space(
    recipe: &Recipe,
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
    if current == CurrentMode::Input {
        bail!("--model statespace learns the water-relative velocity: use --current relative or ignore");
    }
    let states = state_names(outputs, train, attitude)?;
    let setup = check(recipe, states, inputs, windows_s)?;
    let (train_seqs, dt) = load_sequences(train, inputs, &setup.states, current, resample)?;
    let val_seqs = if val.is_empty() {
        vec![]
    } else {
        let (v, dtv) = load_sequences(val, inputs, &setup.states, current, resample)?;
        if (dtv - dt).abs() > 1e-6 * dt {
            bail!("validation sample time {dtv} s differs from training {dt} s");
        }
        v
    };
    let data = Data {
        train: train_seqs,
        val: val_seqs,
        dt,
    };
    fit_on(
        recipe, &setup, inputs, outputs, data, out, signals, metadata,
    )
}

/// A state-space fit's shape, checked against the recipe before any data
/// is read.
pub(crate) struct Setup<'a> {
    /// The model's measured states (the outputs first).
    pub states: Vec<String>,
    /// Hidden width.
    pub hidden: usize,
    /// Indices into `states` of the integrating outputs.
    pub integrating: Vec<usize>,
    /// The training schedule as given, s (0: the whole sequence).
    pub windows_s: &'a [f64],
}

/// Checks `recipe` for a model of `states` and `inputs` trained over the
/// windows `windows_s`: the capacity, the hidden width, the windows and
/// the integrating outputs.
pub(crate) fn check<'a>(
    recipe: &Recipe,
    states: Vec<String>,
    inputs: &[String],
    windows_s: &'a [f64],
) -> Result<Setup<'a>> {
    let latent = recipe.latent;
    if states.len() + latent > crate::identify::state_space::MAX_STATES
        || inputs.len() > crate::identify::state_space::MAX_INPUTS
    {
        bail!(
            "the state-space model holds at most 12 states and 8 inputs (got {} measured states: {}, {latent} latent, and {} inputs)",
            states.len(),
            states.join(","),
            inputs.len()
        );
    }
    let hidden = &recipe.hidden;
    if hidden.len() != 1 || hidden[0] == 0 || hidden[0] > 64 {
        bail!(
            "--hidden for the state-space model is one width in 1..=64, e.g. 32 (got {})",
            hidden
                .iter()
                .map(|w| w.to_string())
                .collect::<Vec<_>>()
                .join(",")
        );
    }
    if windows_s.is_empty() || windows_s.iter().any(|w| !w.is_finite() || *w < 0.0) {
        bail!("--windows must be seconds ≥ 0 (0 = the whole sequence), e.g. 6,30,0");
    }
    let integrating: Vec<usize> = recipe
        .integrate
        .iter()
        .map(|name| {
            states.iter().position(|s| s == name).ok_or_else(|| {
                crate::error::err!(
                    "--integrate {name}: not a state of the model (its states: {})",
                    states.join(",")
                )
            })
        })
        .collect::<Result<_>>()?;
    Ok(Setup {
        states,
        hidden: hidden[0] as usize,
        integrating,
        windows_s,
    })
}

/// The sequences a state-space model trains on: inputs `x` and the
/// measured states `y` (in [`Setup::states`]' order) per sample.
pub(crate) struct Data {
    /// Training sequences.
    pub train: Vec<Sequence>,
    /// Validation sequences (empty: the last [`HOLDOUT`] of each training
    /// sequence validates).
    pub val: Vec<Sequence>,
    /// Sample time, s.
    pub dt: f64,
}

/// Trains the model of `setup` on `data` and writes it to `out`: the
/// hold-out when there is no validation data, the trainer over the window
/// schedule, the model file with its metadata, and its boundedness.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_on(
    recipe: &Recipe,
    setup: &Setup<'_>,
    inputs: &[String],
    outputs: &[String],
    data: Data,
    out: &Path,
    signals: &Signals,
    metadata: serde_json::Value,
) -> Result<TrainReport> {
    use crate::identify::state_space::{Spec, StateProblem, StateSequence, Window};
    let Data {
        train: mut train_seqs,
        val: mut val_seqs,
        dt,
    } = data;
    if val_seqs.is_empty() {
        val_seqs = holdout(&mut train_seqs);
    }
    let states = &setup.states;
    let (h, latent, windows_s) = (setup.hidden, recipe.latent, setup.windows_s);
    let integrating = setup.integrating.clone();
    let hidden = &recipe.hidden;
    let to_ss = |s: &[Sequence]| {
        s.iter()
            .map(|q| StateSequence {
                u: q.x.clone(),
                x: q.y.clone(),
            })
            .collect::<Vec<_>>()
    };
    let ranges = crate::data::signals::Ranges::of(&train_seqs);
    let rest = crate::identify::model::rest_state(states);
    let shared_scale: Vec<usize> = crate::data::sequences::GRAVITY_COLUMNS
        .iter()
        .filter_map(|g| states.iter().position(|s| s == g))
        .collect();
    let windows: Vec<Window> = windows_s.iter().map(|w| Window::from_seconds(*w)).collect();
    let spec = Spec {
        hidden: h,
        n_out: outputs.len(),
        latent,
        past: recipe.past,
        rest: rest.clone(),
        integrating: integrating.clone(),
        shared_scale: if shared_scale.len() == 3 {
            shared_scale
        } else {
            vec![]
        },
        activation: recipe.activation,
        schedule: windows.clone(),
    };
    let levels =
        crate::identify::stability::input_levels(train_seqs.iter().flat_map(|s| s.x.clone()));
    let mut pr = StateProblem::new(to_ss(&train_seqs), &spec, dt);
    let val_pr = (!val_seqs.is_empty()).then(|| pr.on(to_ss(&val_seqs)));
    let all_states: Vec<String> = states
        .iter()
        .cloned()
        .chain(crate::identify::state_space::encoder::latent_names(latent))
        .collect();
    eprintln!(
        "training a state-space model: {} states ({}), {h} hidden, {} parameters ({} in the model file), windows {} s, on {} sequences ({} samples)",
        all_states.len(),
        all_states.join(" "),
        pr.n_params(),
        pr.shape().param_count(),
        windows_s
            .iter()
            .map(|w| if *w <= 0.0 { "whole".to_string() } else { w.to_string() })
            .collect::<Vec<_>>()
            .join(" → "),
        train_seqs.len(),
        train_seqs.iter().map(|s| s.x.len()).sum::<usize>()
    );
    let opts = recipe.options_for(
        &format!(
            "statespace-contracting h{h} {:?} states {states:?} latent {latent} past {} integrate {integrating:?} windows {windows:?} dt {dt}",
            recipe.activation, recipe.past
        ),
        train_seqs.iter().chain(&val_seqs),
        pr.n_params(),
    );
    let mut progress = Progress::new(
        (recipe.iters * windows.len() * recipe.restarts.max(1)) as u64,
        "train",
    );
    let (theta, report) =
        crate::identify::trainer::train(&mut pr, val_pr.as_ref(), &opts, None, &mut progress)?;
    eprintln!("{}", report.summary());
    let mut meta = metadata;
    meta["kind"] = "statespace".into();
    meta["input_levels"] = serde_json::json!(levels);
    meta["hidden"] = serde_json::json!(hidden);
    meta["windows"] = serde_json::json!(windows_s);
    meta["parametrisation"] = "contracting".into();
    if !recipe.integrate.is_empty() {
        // An integrating output's boundedness is its rate's: the largest
        // |rate| of the training data bounds it.
        let rates: Vec<f64> = (0..outputs.len())
            .map(|q| {
                if !integrating.contains(&q) {
                    return f64::NAN;
                }
                train_seqs
                    .iter()
                    .flat_map(|s| {
                        s.y.windows(2)
                            .map(move |w| ((w[1][q] - w[0][q]) / dt).abs())
                    })
                    .fold(0.0, f64::max)
            })
            .collect();
        meta["integrate"] = serde_json::json!(recipe.integrate);
        meta["rate_absmax"] = serde_json::json!(rates);
    }
    if let Some(e) = pr.encoder() {
        meta["latent"] = latent.into();
        meta["past"] = recipe.past.into();
        meta["encoder"] = e.to_json(pr.encoder_weights(&theta));
    }
    meta["seed"] = report.seed.into();
    meta["bfgs_iterations"] = report.iterations.into();
    meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
    let runtime = pr.runtime(&theta).ok_or_else(|| {
        crate::error::err!("internal error: the trained model has no runtime form")
    })?;
    let info = dynnet::model::write::ModelInfo {
        sample_time: dt as f32,
        inputs: crate::data::signals::channels(inputs, &ranges.inputs, &signals.units),
        outputs: crate::data::signals::channels(outputs, &ranges.targets, &signals.units),
        states: all_states,
        current: signals.current,
        notes: meta.to_string(),
    };
    let bytes = dynnet::model::write::state_space_to_bytes(pr.shape(), &runtime, &info)
        .map_err(|e| crate::error::err!("cannot encode the model: {e}"))?;
    // Never write what the controller could not load.
    dynnet::HostModel::load(&bytes)
        .map_err(|e| crate::error::err!("internal error: the model does not validate: {e}"))?;
    let (st, text) = ss_stability(&bytes, out, &pr, outputs.len())?;
    require_bounded(&st, &text, recipe.allow_unbounded || report.interrupted)?;
    crate::atomic::write_bytes(out, &bytes)?;
    Ok(report)
}
