//! `rovnet train --model physics`, from data to files: the sequences
//! read, the least-squares start, the simulation-error refinement through
//! the one trainer over growing windows, the intervals, the boundedness
//! check, and the model file and vehicle file written.

pub(crate) use super::data::{check, load, Data};
pub use super::data::{states, PhysicsOptions};
use super::intervals::{interval, standard_errors, Interval};
use super::params::{dof_of, Spec};
use super::sim::Setup;
use super::start::{best_start, force_limits, sigmas, to_seqs, typical};
use super::{ls, PhysProblem};
use crate::data::sequences::{CurrentMode, Resample};
use crate::error::{err, Result};
use crate::identify::fit::{require_bounded, stability_of, Signals};
use crate::identify::recipe::Recipe;
use crate::identify::trainer::{train, TrainReport};
use crate::identify::window::Window;
use crate::progress::Progress;
use std::path::{Path, PathBuf};

/// A stage ends when the cost changes by less than this (relative) over
/// five iterations.
pub const COST_TOL: f64 = 1e-7;

/// What the training produced, for its report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PhysReport {
    /// The trainer's report.
    pub training: TrainReport,
    /// The least-squares start.
    pub start: ls::Start,
    /// Every coefficient with its interval (and the truth, when known).
    pub coefficients: Vec<Interval>,
    /// The coefficients the data do not identify, in words.
    pub warnings: Vec<String>,
    /// The vehicle file written.
    pub vehicle_file: Option<PathBuf>,
    /// Why no vehicle file was written, if none was.
    pub vehicle_note: Option<String>,
}

/// The intervals of the coefficients `c` (free ones from the
/// sensitivities of whole-sequence free runs of `pr`'s data).
fn intervals_of(
    pr: &PhysProblem,
    c: &[f64],
    typ: &[f64],
    truth: Option<&[Option<f64>]>,
) -> Result<(Vec<Interval>, Vec<String>)> {
    let info = pr
        .information_at(c)
        .ok_or_else(|| err!("internal error: the trained coefficients are not valid"))?;
    let cols: Vec<usize> = pr.free.iter().map(|f| f.index).collect();
    let se = standard_errors(&info);
    let (names, units) = (pr.spec.names(), pr.spec.units());
    let mut out = vec![];
    let mut warn = vec![];
    for i in 0..c.len() {
        let f = cols.iter().position(|&k| k == i);
        let (se_i, iv, ok, fixed) = match f {
            Some(k) => {
                let (iv, ok) = interval(c[i], se[k], typ[i]);
                (se[k], iv, ok, false)
            }
            None => (Some(0.0), Some((c[i], c[i])), true, true),
        };
        if !ok {
            warn.push(match iv {
                Some((lo, hi)) => format!(
                    "{} = {:.4} {} is not identifiable from the data: its 95 % interval [{:.4}, {:.4}] is wider than ±{:.0} % of it",
                    names[i],
                    c[i],
                    units[i],
                    lo,
                    hi,
                    100.0 * super::intervals::IDENTIFIABLE
                ),
                None => format!(
                    "{} is not identifiable from the data: the data does not move it (e.g. a degree of freedom never excited); it keeps its start value {:.4} {}",
                    names[i], c[i], units[i]
                ),
            });
        }
        out.push(Interval {
            index: i,
            name: names[i].clone(),
            unit: units[i].clone(),
            value: c[i],
            se: se_i,
            lo: iv.map(|v| v.0),
            hi: iv.map(|v| v.1),
            identifiable: ok,
            fixed,
            truth: truth.and_then(|t| t[i]),
        });
    }
    Ok((out, warn))
}

/// Trains a physics model on `train` (selected on `val`) and writes the
/// model file `out` and the vehicle file; returns what it found.
pub fn fit_physics(
    recipe: &Recipe,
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
) -> Result<PhysReport> {
    check(o, inputs, outputs, current)?;
    let data = load(inputs, current, resample, train_files, val_files)?;
    fit_physics_on(recipe, o, inputs, outputs, &data, out, signals, metadata)
}

/// [`fit_physics`] on sequences loaded already (`load`), borrowed, its options
/// and channels checked ([`check`]).
#[allow(clippy::too_many_arguments)]
pub(crate) fn fit_physics_on(
    recipe: &Recipe,
    o: &PhysicsOptions,
    inputs: &[String],
    outputs: &[String],
    data: &Data<'_>,
    out: &Path,
    signals: &Signals,
    metadata: serde_json::Value,
) -> Result<PhysReport> {
    let Data {
        train: train_raw,
        val: val_raw,
        dt,
        files: train_files,
    } = data;
    let dt = *dt;
    let st = states();
    let ranges = crate::data::signals::Ranges::of(train_raw);
    let in_channels = crate::data::signals::channels(inputs, &ranges.inputs, &signals.units);
    let forces = in_channels.iter().all(|c| c.unit == "N" || c.unit == "N·m");
    let truth_v = o.true_vehicle.as_ref().map(|(_, v)| *v);
    // Unitless commands: each input's gain on its own degree of freedom
    // fixed at the true vehicle's thrust limit (the convention of
    // real-style logs, τ = d·τ_max); without a known vehicle, the surge
    // mass fixed at 1 and every gain identified.
    let own_gain: Option<Vec<f64>> = truth_v.map(|v| {
        inputs
            .iter()
            .map(|n| match dof_of(n) {
                Some(d) if v.actuation.tau_max[d] > 0.0 => v.actuation.tau_max[d],
                _ => 1.0,
            })
            .collect()
    });
    if !forces {
        eprintln!(
            "the inputs are unitless commands: identifying the input map (gains, cross-couplings, quadratic terms, dead bands, biases, alignment) with {} (commands say nothing about force: the coefficients are known up to one common factor, which this sets)",
            match (&o.true_vehicle, &own_gain) {
                (Some((n, _)), Some(g)) => format!(
                    "each command's gain on its own degree of freedom fixed at {n}'s thrust limit ({})",
                    g.iter().map(|g| g.to_string()).collect::<Vec<_>>().join(", ")
                ),
                _ => "the surge mass M11 fixed at 1 (forces per unit of surge mass; --true-vehicle gives them in N)".into(),
            }
        );
    }
    let spec = Spec {
        inputs: inputs.to_vec(),
        forces,
        own_gain: own_gain.clone(),
        substeps: o.substeps,
    };
    let seqs = to_seqs(train_raw);
    let setup = Setup {
        dt,
        substeps: o.substeps,
        sigma: sigmas(&seqs),
    };
    let t0 = std::time::Instant::now();
    let start = best_start(&spec, &setup, &seqs)?;
    let names = spec.names();
    eprintln!(
        "least-squares start on the equation error in {:.2} s: RMS {} (N, N·m){}",
        t0.elapsed().as_secs_f64(),
        start
            .rms
            .iter()
            .map(|v| format!("{v:.3}"))
            .collect::<Vec<_>>()
            .join(" "),
        if start.clipped.is_empty() {
            String::new()
        } else {
            format!(
                "; moved into bounds: {}",
                start
                    .clipped
                    .iter()
                    .map(|i| names[*i].as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    );
    let typ = typical(&spec, &start.coefficients, &seqs);
    let free = spec.free(&start.coefficients, &typ);
    let windows: Vec<Window> = o.windows.iter().map(|w| Window::from_seconds(*w)).collect();
    let mut pr = PhysProblem {
        spec: spec.clone(),
        setup: setup.clone(),
        seqs,
        base: start.coefficients.clone(),
        free,
        window: Window::Whole,
        schedule: windows.clone(),
        precond: None,
        holds: vec![],
    };
    let t1 = std::time::Instant::now();
    // The preconditioner from the first stage's windows: over long free
    // runs from a poor start, the sensitivities of a run that tumbles say
    // nothing of the stage the training begins with.
    pr.window = windows[0];
    pr.precondition(&pr.start());
    eprintln!(
        "{} in {:.2} s",
        if pr.precond.is_some() {
            "Gauss–Newton preconditioner at the start"
        } else {
            "no Gauss–Newton preconditioner (the start's sensitivities do not stay finite)"
        },
        t1.elapsed().as_secs_f64()
    );
    let val_pr = (!val_raw.is_empty()).then(|| PhysProblem {
        seqs: to_seqs(val_raw),
        schedule: vec![],
        ..pr.clone()
    });
    eprintln!(
        "training a physics model: {} of {} coefficients free ({}), windows {} s, on {} sequences ({} samples)",
        pr.free.len(),
        spec.layout().count(),
        if forces {
            "forces as given: the input map fixed but for the alignment"
        } else {
            "unitless commands: the input map identified"
        },
        o.windows
            .iter()
            .map(|w| if *w <= 0.0 { "whole".to_string() } else { w.to_string() })
            .collect::<Vec<_>>()
            .join(" → "),
        train_raw.len(),
        train_raw.iter().map(|s| s.x.len()).sum::<usize>()
    );
    let mut opts = recipe.options_for(
        &format!(
            "physics inputs {inputs:?} forces {forces} substeps {} windows {:?} dt {dt} gains {own_gain:?}",
            o.substeps, o.windows
        ),
        train_raw.iter().chain(val_raw),
        pr.free.len(),
    );
    // From the least-squares start, preconditioned, the iterates close in
    // on the optimum in tens of iterations; a relative change of the cost
    // under COST_TOL over five iterations ends a stage.
    opts.settings.cost_tol = COST_TOL;
    // In the preconditioned variables a unit step changes the cost by
    // about half its curvature's worth: the first trial step moves no
    // variable further (directions the data hardly see have a floored
    // curvature, and a full step along them leaves the valid region).
    opts.settings.first_step = Some(1.0);
    let mut progress = Progress::new(
        (recipe.iters * windows.len() * recipe.restarts.max(1)) as u64,
        "train",
    );
    let val_pr = val_pr.map(|v| PhysProblem {
        precond: pr.precond.clone(),
        ..v
    });
    let start_x = pr.start_x();
    let (x, report) = train(
        &mut pr,
        val_pr.as_ref(),
        &opts,
        Some(&start_x),
        &mut progress,
    )?;
    eprintln!("{}", report.summary());
    let mut report = report;
    let mut x = x;
    // The model file of the coefficients `c` with the record `meta`.
    let out_channels = crate::data::signals::channels(outputs, &ranges.targets, &signals.units);
    let encode = |c: &[f64], meta: &serde_json::Value| -> Result<Vec<u8>> {
        let info = dynnet::model::write::ModelInfo {
            sample_time: dt as f32,
            inputs: in_channels.clone(),
            outputs: out_channels.clone(),
            states: st.clone(),
            current: signals.current,
            notes: meta.to_string(),
        };
        let bytes = dynnet::model::write::physics_to_bytes(inputs.len(), o.substeps, c, &info)
            .map_err(|e| err!("cannot encode the model: {e}"))?;
        dynnet::HostModel::load(&bytes)
            .map_err(|e| err!("internal error: the model does not validate: {e}"))?;
        Ok(bytes)
    };
    let mut meta = metadata;
    meta["kind"] = "physics".into();
    meta["windows"] = serde_json::json!(o.windows);
    meta["substeps"] = o.substeps.into();
    meta["forces"] = forces.into();
    meta["seed"] = recipe.seed.into();
    meta["input_levels"] = serde_json::json!(crate::identify::stability::input_levels(
        train_raw.iter().flat_map(|s| s.x.clone())
    ));
    if let Some((n, _)) = &o.true_vehicle {
        meta["true_vehicle"] = n.as_str().into();
    }
    let bounded = |c: &[f64],
                   meta: &serde_json::Value|
     -> Result<(crate::identify::stability::Stability, String)> {
        stability_of(
            &encode(c, meta)?,
            out,
            train_raw.iter().flat_map(|s| &s.x),
            train_raw.iter().flat_map(|s| s.y.iter().map(|r| &r[..6])),
        )
    };
    let (mut stab, mut text) = bounded(&pr.coefficients(&pr.theta(&x)), &meta)?;
    if !stab.bounded && !recipe.allow_unbounded && !report.interrupted {
        let mut r = super::repair::Repair {
            pr: &mut pr,
            val: val_pr.as_ref(),
            opts: &opts,
            progress: &mut progress,
            x: &mut x,
            report: &mut report,
        };
        r.floors(&stab, &text, train_raw)?;
        (stab, text) = bounded(&r.coefficients(), &meta)?;
        if !stab.bounded {
            meta["damping_floors"] = true.into();
            (stab, text) = r.hinge(&stab, &text, &|c: &[f64]| bounded(c, &meta))?;
            meta["repaired"] = true.into();
        } else {
            meta["damping_floors"] = true.into();
        }
    }
    require_bounded(&stab, &text, recipe.allow_unbounded)?;
    let c = pr.coefficients(&pr.theta(&x));
    // Intervals from whole-sequence runs of the training data.
    let mut whole = pr.clone();
    whole.window = Window::Whole;
    let truth = o
        .true_vehicle
        .as_ref()
        .map(|(_, v)| super::vehicle::truth(v, inputs, forces));
    let (coefficients, warnings) = intervals_of(&whole, &c, &typ, truth.as_deref())?;
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    meta["bfgs_iterations"] = report.iterations.into();
    meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
    meta["coefficients"] = serde_json::to_value(&coefficients)?;
    let bytes = encode(&c, &meta)?;
    // The vehicle file: forces in N and N·m from the input map's largest
    // force over the training commands.
    let tau_max = force_limits(&c, &spec, train_raw);
    let (env, mass) = match (&truth_v, o.mass) {
        (_, Some(m)) => (
            truth_v.map_or(super::vehicle::ENVIRONMENT, |v| v.environment),
            Some(m),
        ),
        (Some(v), None) => (v.environment, Some(v.rigid_body.mass)),
        (None, None) => (super::vehicle::ENVIRONMENT, None),
    };
    let stem = out
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .to_string();
    let vehicle = super::vehicle::vehicle_params(&c, mass, env, tau_max, &stem);
    crate::atomic::write_bytes(out, &bytes)?;
    let (vehicle_file, vehicle_note) = match vehicle {
        Ok(v) => {
            let header = format!(
                "Identified by {}.\nTotal masses M = m + added mass; the rigid-body mass {} kg is {}.{}",
                o.provenance.clone().unwrap_or_else(|| format!(
                    "rovnet train --model physics from {}",
                    train_files
                        .iter()
                        .map(|p| p.display().to_string())
                        .collect::<Vec<_>>()
                        .join(", ")
                )),
                v.rigid_body.mass,
                if mass.is_some() { "given" } else { "the smallest linear M (no --mass)" },
                if forces {
                    String::new()
                } else {
                    format!("\nThe inputs were unitless commands: replay them with --input-map {}", out.display())
                }
            );
            crate::atomic::write_bytes(
                &o.vehicle_out,
                super::vehicle::toml_text(&v, &header).as_bytes(),
            )?;
            (Some(o.vehicle_out.clone()), None)
        }
        Err(e) => {
            eprintln!("warning: no vehicle file written: {e}");
            (None, Some(e.to_string()))
        }
    };
    Ok(PhysReport {
        training: report,
        start,
        coefficients,
        warnings,
        vehicle_file,
        vehicle_note,
    })
}
