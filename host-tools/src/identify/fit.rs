//! Fitting a model to data and writing its file: the objective built from
//! the data, the trainer, the boundedness check and repair, the model
//! file with its typed metadata.

use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::error::{bail, Result};
use crate::evaluate::metrics::scores;
use crate::identify::arx::Arx;
use crate::identify::network::{Norm, Problem, Sequence};
use crate::identify::recipe::{Attitude, Recipe};
use crate::identify::trainer::{train, TrainOptions, TrainReport};
use crate::progress::Progress;
use std::path::{Path, PathBuf};

/// The trained network and ARX, evaluated.
pub(crate) struct Outcome {
    pub(crate) fit_net: Vec<f64>,
    pub(crate) rmse_net: Vec<f64>,
    pub(crate) fit_arx: Vec<f64>,
    pub(crate) rmse_arx: Vec<f64>,
    pub(crate) report: TrainReport,
}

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

pub(crate) fn table(outputs: &[String], o: &Outcome) -> String {
    let mut s = String::from(
        "| output | network FIT % | network RMSE | ARX FIT % | ARX RMSE |\n|---|---|---|---|---|\n",
    );
    for (i, name) in outputs.iter().enumerate() {
        s += &format!(
            "| {name} | {} | {:.4} | {} | {:.4} |\n",
            crate::evaluate::fit_text(o.fit_net[i]),
            o.rmse_net[i],
            crate::evaluate::fit_text(o.fit_arx[i]),
            o.rmse_arx[i]
        );
    }
    s
}

/// The 30-minute boundedness check of a model file's bytes, holding the
/// inputs (rows of training inputs) at their extremes and bounding the
/// outputs (rows of training outputs) by their largest magnitudes; with
/// its one-line description.
pub(crate) fn stability_of<'a>(
    bytes: &[u8],
    out: &Path,
    inputs: impl Iterator<Item = &'a Vec<f64>> + Clone,
    outputs: impl Iterator<Item = &'a [f64]>,
) -> Result<(crate::evaluate::Stability, String)> {
    let mut m = crate::evaluate::load_model_bytes(out, bytes)?;
    let (range, _) = crate::evaluate::ranges(inputs.clone().cloned());
    let levels = m
        .input_levels
        .clone()
        .unwrap_or_else(|| crate::evaluate::input_levels(inputs.cloned()));
    let (_, absmax) = crate::evaluate::ranges(outputs.map(<[f64]>::to_vec));
    let st = crate::evaluate::stability(&mut m, &range, &levels, &absmax, 1800.0);
    let text = crate::evaluate::stability_text(&st, &m.outputs, &m.output_units);
    Ok((st, text))
}

/// The quantiles of the first `n` columns of the training inputs
/// ([`crate::evaluate::input_levels`]) as the model file's metadata
/// records them (`input_levels`): the boundedness check draws its
/// random-input runs from them, in training and in `rovnet evaluate`.
fn input_levels_json<'a>(rows: impl Iterator<Item = &'a Vec<f64>>, n: usize) -> serde_json::Value {
    let mut levels = crate::evaluate::input_levels(rows.cloned());
    levels.truncate(n);
    serde_json::json!(levels)
}

/// [`stability_of`], and an error (no model written) when the model fails
/// the check, unless `allow`.
pub(crate) fn check_bounded<'a>(
    bytes: &[u8],
    out: &Path,
    inputs: impl Iterator<Item = &'a Vec<f64>> + Clone,
    outputs: impl Iterator<Item = &'a [f64]>,
    allow: bool,
) -> Result<crate::evaluate::Stability> {
    let (st, text) = stability_of(bytes, out, inputs, outputs)?;
    require_bounded(&st, &text, allow)?;
    Ok(st)
}

/// [`stability_of`] a state-space model against its training data (the
/// outputs are the leading `n_out` states).
pub(crate) fn ss_stability(
    bytes: &[u8],
    out: &Path,
    pr: &crate::identify::state_space::StateProblem,
    n_out: usize,
) -> Result<(crate::evaluate::Stability, String)> {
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
pub(crate) fn require_bounded(
    st: &crate::evaluate::Stability,
    text: &str,
    allow: bool,
) -> Result<()> {
    if !st.bounded {
        if allow {
            // Also a training stopped by Ctrl-C: the best model so far is
            // written, unchecked, for the user to train on.
            eprintln!("warning: the model is {text}; written anyway (--allow-unbounded, or the training was stopped)");
        } else {
            bail!(
                "the trained model is {text} in the 30-minute check at zero, full ± and random input: not written (--allow-unbounded writes it anyway; more data, --restarts or a smaller --hidden usually help)"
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
    pub units: crate::data::signals::UnitOverrides,
    /// The current mode as trained.
    pub current: dynnet::CurrentUse,
}

/// The states of a state-space model: the outputs, then — when the data
/// has the attitude (`phi` and `theta`) — the gravity direction in body
/// axes `g_x g_y g_z` (it drives the restoring moments; unlike raw angles
/// it is continuous through φ = ±π and bounded).
pub(crate) fn state_names(
    outputs: &[String],
    data: &[PathBuf],
    attitude: Attitude,
) -> Result<Vec<String>> {
    let mut states = outputs.to_vec();
    let first = data
        .first()
        .ok_or_else(|| crate::error::err!("no training data given"))?;
    let columns = crate::data::read_header(first)?;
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
    Ok(states)
}

/// How much better on validation a model with latent states trained
/// without the pull towards the model without them (`--anchor`) must be
/// than the pulled one to be kept instead: its cost under this share of the
/// pulled one's. Measured: on the demo's held-out survey the pulled model
/// (seed 1) was better on every output (v +54, p +31 FIT points over the
/// model without latent states), the free one worse on w and q, at a
/// validation cost 0.88, 1.12 and 0.91× the pulled one's (seeds 1–3; the
/// real log, seed 1: 0.83); where the measured states are not a full state
/// the pull keeps the latent states from acting, and the free model's cost
/// is 0.125× the pulled one's (the cascaded tanks' one level), 0.004×
/// (Silverbox), 0.0003× (Bouc–Wen).
const ANCHOR_MARGIN: f64 = 0.5;

/// Trains a state-space model on `train` (selected on `val`) and writes it
/// to `out`; returns the training report.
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
    use crate::identify::state_space::{StateProblem, StateSequence};
    if current == CurrentMode::Input {
        bail!("--model statespace learns the water-relative velocity: use --current relative or ignore");
    }
    let states = state_names(outputs, train, attitude)?;
    let latent = recipe.latent;
    if states.len() + latent > crate::identify::state_space::MAX_STATES || inputs.len() > 8 {
        bail!(
            "the state-space model holds at most 12 states and 8 inputs (got {} measured states: {}, {latent} latent, and {} inputs)",
            states.len(),
            states.join(","),
            inputs.len()
        );
    }
    let hidden = recipe.hidden.clone();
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
    let ranges = crate::data::signals::Ranges::of(&train_seqs);
    let mut pr = StateProblem::new(to_ss(&train_seqs), h, outputs.len(), dt, 60);
    pr.h2 = h2;
    pr.activation = recipe.activation;
    let rest = crate::evaluate::rest_state(&states);
    let g_idx: Vec<usize> = crate::data::sequences::GRAVITY_COLUMNS
        .iter()
        .filter_map(|g| states.iter().position(|s| s == g))
        .collect();
    if g_idx.len() == 3 {
        pr.share_scale(&g_idx);
    }
    // The trainer keeps the best validation iterate that does not run
    // away under random input (the boundedness check's random runs, of
    // other seeds); not with --allow-unbounded, which says that the system
    // itself does not stay bounded (an integrator, as EMPS's position of
    // its force): there every faithful iterate "runs away", and the test
    // would walk back to an untrained one.
    let (_, absmax) = crate::evaluate::ranges(
        train_seqs
            .iter()
            .flat_map(|s| s.y.iter().map(|r| r[..outputs.len()].to_vec())),
    );
    // The training inputs' quantiles: the model file records them for the
    // boundedness check, and the run-away test draws from them.
    let levels = crate::evaluate::input_levels(train_seqs.iter().flat_map(|s| s.x.clone()));
    pr.run_away = (!recipe.allow_unbounded).then(|| crate::identify::state_space::RunAway {
        levels: levels.clone(),
        bound: absmax
            .iter()
            .map(|a| crate::evaluate::RANDOM_BOUND * a.max(1e-3))
            .collect(),
        rest: rest.clone(),
        seconds: 1800.0,
    });
    let val_pr = (!val_seqs.is_empty()).then(|| {
        let mut v = StateProblem::new(to_ss(&val_seqs), h, outputs.len(), dt, usize::MAX / 4);
        v.h2 = h2;
        v.activation = pr.activation;
        v.set_fixed(pr.fixed.clone()); // the training normalisation
        v.run_away = pr.run_away.clone();
        v
    });
    let windows: Vec<f64> = windows_s
        .iter()
        .map(|w| if *w <= 0.0 { 1e9 } else { *w })
        .collect();
    let all_states: Vec<String> = states
        .iter()
        .cloned()
        .chain(crate::identify::state_space::encoder::latent_names(latent))
        .collect();
    eprintln!(
        "training a state-space model: {} states ({}), hidden {}, {} parameters ({} in the model file with the fixed normalisation and scales), windows {} s, on {} sequences ({} samples)",
        all_states.len(),
        all_states.join(" "),
        hidden.iter().map(|w| w.to_string()).collect::<Vec<_>>().join("+"),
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
            "statespace h{h} h2 {h2} {:?} states {states:?} latent {latent} past {} windows {windows:?} dt {dt}",
            pr.activation,
            recipe.past
        ),
        train_seqs.iter().chain(&val_seqs),
        pr.n_params(),
    );
    let phases = match (latent > 0, recipe.anchor > 0.0) {
        (false, _) => 1,
        (true, false) => 3,
        (true, true) => 4,
    };
    let mut progress = Progress::new(
        (recipe.iters * windows.len() * recipe.restarts.max(1) * phases) as u64,
        "train",
    );
    pr.schedule = windows.clone();
    let (mut theta, mut report) =
        crate::identify::trainer::train(&mut pr, val_pr.as_ref(), &opts, None, &mut progress)?;
    eprintln!("{}", report.summary());
    let mut val_pr = val_pr;
    let n_out = outputs.len();
    let mut meta = metadata;
    let build =
        |pr: &StateProblem, theta: &[f64], report: &TrainReport, meta: &mut serde_json::Value| {
            let runtime = pr.runtime(theta);
            if let Some(e) = &pr.encoder {
                meta["encoder"] = e.to_json(pr.encoder_weights(theta));
            }
            meta["seed"] = report.seed.into();
            meta["bfgs_iterations"] = report.iterations.into();
            meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
            let info = dynnet::model::write::ModelInfo {
                sample_time: dt as f32,
                inputs: crate::data::signals::channels(inputs, &ranges.inputs, &signals.units),
                outputs: crate::data::signals::channels(outputs, &ranges.targets, &signals.units),
                states: states
                    .iter()
                    .cloned()
                    .chain(crate::identify::state_space::encoder::latent_names(
                        pr.nx - states.len(),
                    ))
                    .collect(),
                current: signals.current,
                notes: meta.to_string(),
            };
            dynnet::model::write::state_space_to_bytes(pr.shape(), &runtime, &info)
                .map_err(|e| crate::error::err!("cannot encode the model: {e}"))
        };
    meta["kind"] = "statespace".into();
    meta["input_levels"] = serde_json::json!(levels);
    meta["hidden"] = serde_json::json!(hidden);
    meta["windows"] = serde_json::json!(windows_s);
    if latent > 0 {
        meta["latent"] = latent.into();
        meta["past"] = recipe.past.into();
        meta["anchor"] = recipe.anchor.into();
    }
    // Repair: continue the last stage from this model with a hinge penalty
    // on free runs at zero, full ± and random input, beyond 80 % of the
    // check's bound, selected on the penalised training cost (the
    // validation cost knows nothing of boundedness). The runs grow from 2
    // minutes to the check's 30: over 30 minutes of an unstable run the
    // gradient explodes and no step is accepted, while a model bounded over
    // a shorter run has a tame gradient over the longer one.
    let repair = TrainOptions {
        restarts: 1,
        checkpoint: None,
        resume: false,
        fingerprint: format!("{}-repair", opts.fingerprint),
        settings: crate::identify::bfgs::Settings {
            first_step: Some(0.01),
            ..opts.settings.clone()
        },
        ..opts.clone()
    };
    let last = [*windows.last().unwrap_or(&1e9)];
    // The model file for θ and its boundedness check, repaired until it
    // passes (or the repair gives up): the problem's schedule is restored
    // and its hold runs dropped afterwards.
    let bound = |pr: &mut StateProblem,
                 theta: &mut Vec<f64>,
                 report: &mut TrainReport,
                 meta: &mut serde_json::Value,
                 progress: &mut Progress|
     -> Result<(Vec<u8>, crate::evaluate::Stability, String)> {
        let mut bytes = build(pr, theta, report, meta)?;
        let (mut st, mut text) = ss_stability(&bytes, out, pr, n_out)?;
        let schedule = pr.schedule.clone();
        // With --allow-unbounded (the system itself need not stay bounded,
        // as EMPS's position, which integrates its force) the repair holds
        // only constant inputs, as the run-away selection is off, and stops
        // once they are bounded: the 30-minute random runs, at the data's
        // rate (EMPS 1 kHz: 1.8 M steps each), had cost over 1,000 s in a
        // single stage, for a bound the flag says the truth need not have.
        let random = !recipe.allow_unbounded;
        for hold_s in [120.0, 600.0, st.seconds] {
            if st.bounded || opts.interrupted() {
                break;
            }
            if !random && st.constant_bounded() {
                eprintln!(
                    "the model is {text}, bounded at zero and full ± input: no repair under random input (--allow-unbounded)"
                );
                break;
            }
            eprintln!(
                "the model is {text}: continuing the last stage with a penalty on {hold_s:.0}-s free runs at zero, full ±{} input",
                if random { " and random" } else { "" }
            );
            pr.add_holds(&rest, hold_s, 0.8, random);
            pr.schedule = last.to_vec();
            let (t2, r2) = crate::identify::trainer::train::<_, StateProblem>(
                pr,
                None,
                &repair,
                Some(theta),
                progress,
            )?;
            pr.schedule = schedule.clone();
            eprintln!(
                "repair: {} iterations in {:.1} s, final penalised cost {:.6}",
                r2.iterations,
                r2.seconds,
                r2.cost.last().copied().unwrap_or(f64::NAN)
            );
            if r2.iterations == 0 {
                continue;
            }
            *theta = t2;
            report.append(&r2);
            meta["repaired"] = true.into();
            bytes = build(pr, theta, report, meta)?;
            (st, text) = ss_stability(&bytes, out, pr, n_out)?;
        }
        pr.holds.clear();
        Ok((bytes, st, text))
    };
    // With latent states and validation data: the model without them
    // (its latent states inert), to fall back on.
    let mut fallback: Option<Vec<f64>> = None;
    if latent > 0 && !report.interrupted {
        // The model without latent states, bounded first: the latent
        // states start from it, and it is what a fallback writes (the
        // model `--states 0` writes, its latent states inert).
        bound(&mut pr, &mut theta, &mut report, &mut meta, &mut progress)?;
        // Latent states: from the model just trained without them (the
        // latent states not yet feeding back), the whole schedule again
        // with them: training starts where the model without latent
        // states ends, and keeps the best validation iterate.
        pr.set_latent(latent, recipe.past, &rest);
        let start = pr.warm_start(&theta, recipe.seed);
        // The cost of the training with latent states weighs each measured
        // state's error by the inverse of that state's cost without them
        // (over the mean): it minimises the outputs' relative errors, so
        // that an output the model already fits well counts as much as
        // one it fits badly, and is not traded away for it.
        let base = pr.state_costs(&start);
        let mean = base.iter().sum::<f64>() / base.len().max(1) as f64;
        pr.weights = base
            .iter()
            .map(|c| if *c > 0.0 { mean / c } else { 1.0 })
            .collect();
        // The pull towards the start (the model without latent states):
        // relative to its cost and the size of its weights, so that the
        // same --anchor means the same on any data. The encoder is not
        // pulled (it only starts the latent states).
        if recipe.anchor > 0.0 {
            let n = pr.n_model_params();
            let c0 = {
                use crate::identify::trainer::Objective;
                pr.set_stage(pr.stages() - 1);
                Objective::cost(&pr, &start)
            };
            let norm = start[..n].iter().map(|t| t * t).sum::<f64>();
            if c0.is_finite() && c0 > 0.0 && norm > 0.0 {
                pr.anchor = Some(crate::identify::state_space::Anchor {
                    theta0: start[..n].to_vec(),
                    k: recipe.anchor * c0 / norm,
                });
            }
        }
        if let Some(v) = val_pr.as_mut() {
            v.set_latent(latent, recipe.past, &rest);
            v.set_fixed(pr.fixed.clone());
            // No output worse on validation than without latent states:
            // an iterate that makes any measured state's validation cost
            // exceed the start's is not a candidate.
            v.guard = Some(v.state_costs(&start));
            fallback = Some(start.clone());
        }
        eprintln!(
            "adding {latent} latent states (encoder of {} past samples, {} parameters in all): training on from the model without them",
            recipe.past,
            pr.n_params()
        );
        // One candidate: one run over the whole schedule from `from` (a
        // fresh start if none), selected on validation; `tag` keeps each
        // candidate's checkpoint apart.
        let candidate =
            |pr: &mut StateProblem, progress: &mut Progress, tag: &str, from: Option<&[f64]>| {
                let o = TrainOptions {
                    restarts: 1,
                    fingerprint: format!("{}-{tag}", opts.fingerprint),
                    ..opts.clone()
                };
                crate::identify::trainer::train(pr, val_pr.as_ref(), &o, from, progress)
            };
        let tag = format!("latent-anchor{}", recipe.anchor);
        let (t2, r2) = candidate(&mut pr, &mut progress, &tag, Some(&start))?;
        let pulled = pr.anchor.take().is_some();
        eprintln!(
            "with latent states{}: {}",
            if pulled {
                " (pulled towards the model without them)"
            } else {
                ""
            },
            r2.summary()
        );
        // The other candidates, trained without the pull: from the warm
        // start (when the first was pulled), and from a fresh start over
        // the whole schedule (as SUBNET trains it). The warm start can
        // stall where the measured states alone are not a full state: its
        // latent states' W₁ columns are zero, so their encoder and W₂ rows
        // get no first-order gradient, and a model trained on whole
        // sequences is far worse on the short windows the schedule
        // restarts on (Bouc–Wen: 1.9 on 0.08-s windows, 98 on 0.8-s ones,
        // against 0.36 on the whole sequence).
        report.n_params = r2.n_params;
        if r2.interrupted {
            theta = t2;
            report.append(&r2);
        } else {
            let mut free = vec![];
            if pulled {
                let (t, r) = candidate(&mut pr, &mut progress, "latent", Some(&start))?;
                eprintln!("with latent states, not pulled: {}", r.summary());
                free.push(("the warm start's model without the pull", t, r));
            }
            if !free.iter().any(|c| c.2.interrupted) {
                let (t, r) = candidate(&mut pr, &mut progress, "latent-fresh", None)?;
                eprintln!("with latent states, from a fresh start: {}", r.summary());
                free.push(("the fresh start's model", t, r));
            }
            // On validation (under the guard); without validation data,
            // the last stage's training cost.
            let score = |pr: &mut StateProblem, t: &[f64]| match val_pr.as_ref() {
                Some(v) => v.cost(t),
                None => {
                    use crate::identify::trainer::Objective;
                    pr.set_stage(pr.stages() - 1);
                    pr.cost(t)
                }
            };
            let s2 = score(&mut pr, &t2);
            let scored: Vec<f64> = free.iter().map(|c| score(&mut pr, &c.1)).collect();
            let best = (0..free.len()).min_by(|&i, &j| scored[i].total_cmp(&scored[j]));
            // The candidates without the pull beat the first one only
            // by ANCHOR_MARGIN if it was pulled (a model that departs
            // freely from the one without latent states must earn it:
            // on manoeuvres unlike the validation data's it flies worse),
            // by anything if it was not.
            let need = if pulled { ANCHOR_MARGIN } else { 1.0 };
            match best {
                Some(i) if scored[i] < need * s2 => {
                    let (what, t, r) = free.swap_remove(i);
                    eprintln!(
                        "kept {what} (validation cost {:.6} against {s2:.6} from the {})",
                        scored[i],
                        if pulled {
                            "pulled warm start: under the half it must beat"
                        } else {
                            "warm start"
                        }
                    );
                    theta = t;
                    report.append(&r);
                }
                _ => {
                    if let (true, Some(i)) = (pulled, best) {
                        eprintln!(
                            "kept the pulled warm start's model (validation cost {s2:.6}; the best without the pull, {:.6}, is not under half of it)",
                            scored[i]
                        );
                    }
                    theta = t2;
                    report.append(&r2);
                }
            }
        }
    }
    let (mut bytes, mut st, mut text) =
        bound(&mut pr, &mut theta, &mut report, &mut meta, &mut progress)?;
    // Latent states that, once bounded, make an output worse on validation
    // or on the training data (the last stage's windows) than the model
    // without them: that model instead (already bounded; its latent states
    // inert, starting at zero and never acting). The validation guard alone
    // had let through a model whose w was better on the 300-s validation
    // file and worse on two of the three training files, on both test files
    // and on the held-out survey (the demo, seed 3).
    if let (Some(start), Some(v)) = (fallback, val_pr.as_ref()) {
        let names = |q: Vec<usize>| q.into_iter().map(|q| states[q].clone()).collect::<Vec<_>>();
        let worse = names(v.over_guard(&v.state_costs(&theta)));
        let worse_train = {
            use crate::identify::trainer::Objective;
            pr.set_stage(pr.stages() - 1);
            names(crate::identify::state_space::worse_than(
                &pr.state_costs(&theta),
                &pr.state_costs(&start),
            ))
        };
        let unbounded = !st.bounded && !recipe.allow_unbounded;
        if unbounded || !worse.is_empty() || !worse_train.is_empty() {
            eprintln!(
                "the latent states {}: kept the model without them (its latent states inert, starting at zero and never acting)",
                if unbounded {
                    format!("left the model {text}")
                } else if !worse.is_empty() {
                    format!("made {} worse on validation", worse.join(", "))
                } else {
                    format!("made {} worse on the training data", worse_train.join(", "))
                }
            );
            theta = start;
            meta["latent_inert"] = true.into();
            bytes = build(&pr, &theta, &report, &mut meta)?;
            (st, text) = ss_stability(&bytes, out, &pr, n_out)?;
        }
    }
    // Never write what the controller could not load.
    dynnet::HostModel::load(&bytes)
        .map_err(|e| crate::error::err!("internal error: the model does not validate: {e}"))?;
    require_bounded(&st, &text, recipe.allow_unbounded || report.interrupted)?;
    crate::atomic::write_bytes(out, &bytes)?;
    Ok(report)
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
