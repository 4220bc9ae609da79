//! `rovnet train --model physics`, from data to files: the sequences
//! read, the least-squares start, the simulation-error refinement through
//! the one trainer over growing windows, the intervals, the boundedness
//! check, and the model file and vehicle file written.

use super::intervals::{interval, standard_errors, Interval};
use super::params::{dof_of, Spec};
use super::sim::{Seq, Setup};
use super::{ls, PhysProblem};
use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::error::{bail, err, Result};
use crate::identify::fit::{require_bounded, stability_of, Signals};
use crate::identify::recipe::Recipe;
use crate::identify::trainer::{train, TrainReport};
use crate::progress::Progress;
use dynnet::physics::{Layout, PHYS_STATE_NAMES};
use std::path::{Path, PathBuf};

/// A stage ends when the cost changes by less than this (relative) over
/// five iterations.
pub const COST_TOL: f64 = 1e-7;

/// What the physics model's training needs besides the recipe.
#[derive(Clone, Debug)]
pub struct PhysicsOptions {
    /// Training windows, s, growing (0: the whole sequence).
    pub windows: Vec<f64>,
    /// RK4 steps per sample (at least; more where the damping is stiff).
    pub substeps: usize,
    /// The vehicle's rigid-body mass, kg, for the vehicle file (`None`:
    /// the known vehicle's, else the smallest linear total mass).
    pub mass: Option<f64>,
    /// The vehicle the data came from, when known (simulated logs): its
    /// name and parameters, for the truth column, the vehicle file's
    /// rigid-body mass and environment, and the scale of unitless
    /// commands.
    pub true_vehicle: Option<(String, dynamics::VehicleParams)>,
    /// The vehicle file to write.
    pub vehicle_out: PathBuf,
}

/// What the training produced, for its report.
#[derive(Debug, serde::Serialize)]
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

/// The states a physics model runs on.
pub fn states() -> Vec<String> {
    PHYS_STATE_NAMES.iter().map(|s| s.to_string()).collect()
}

fn to_seqs(seqs: &[crate::identify::network::Sequence]) -> Vec<Seq> {
    seqs.iter()
        .map(|s| Seq {
            u: s.x.clone(),
            x: s.y.iter().map(|r| core::array::from_fn(|i| r[i])).collect(),
        })
        .collect()
}

/// Per state, the standard deviation of the training data (the error
/// scale), at least 1e-3.
fn sigmas(seqs: &[Seq]) -> [f64; 8] {
    let mut s = [0.0; 8];
    let mut s2 = [0.0; 8];
    let mut n = 0.0;
    for q in seqs {
        for x in &q.x {
            for i in 0..8 {
                s[i] += x[i];
                s2[i] += x[i] * x[i];
            }
            n += 1.0;
        }
    }
    core::array::from_fn(|i| ((s2[i] / n - (s[i] / n).powi(2)).max(0.0)).sqrt().max(1e-3))
}

/// A typical magnitude per coefficient of the start `c` (the floor of
/// its θ scale, and what "near zero" means for identifiability).
fn typical(spec: &Spec, c: &[f64], seqs: &[Seq]) -> Vec<f64> {
    let l = spec.layout();
    let lin = c[..3].iter().cloned().fold(0.0f64, f64::max);
    let rot = c[3..6].iter().cloned().fold(0.0f64, f64::max);
    let mut t = vec![1.0; l.count()];
    for i in 0..6 {
        let m = if i < 3 { lin } else { rot };
        t[i] = m;
        t[Layout::LINEAR + i] = 0.05 * c[i];
        t[Layout::QUADRATIC + i] = 0.05 * c[i];
    }
    for i in 6..9 {
        t[i] = 0.01 * (lin * rot).sqrt();
    }
    t[Layout::RESTORING] = 0.01 * lin * 9.81;
    for i in 1..4 {
        t[Layout::RESTORING + i] = 0.01 * rot * 9.81;
    }
    let n = spec.n_in();
    for r in 0..6 {
        let row = (0..n)
            .map(|j| c[Layout::GAIN + r * n + j].abs())
            .fold(0.0f64, f64::max);
        for j in 0..n {
            t[Layout::GAIN + r * n + j] = (0.05 * row).max(1e-6);
        }
        t[l.bias() + r] = (0.05 * row).max(1e-6);
    }
    for j in 0..n {
        let amp = seqs
            .iter()
            .flat_map(|s| s.u.iter().map(move |u| u[j].abs()))
            .fold(0.0f64, f64::max);
        t[l.quad() + j] = 1.0 / amp.max(1e-9);
        t[l.dead_band() + j] = 0.05 * amp.max(1e-9);
    }
    t[l.align()] = 1.0;
    t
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

/// The coefficient table as Markdown (with the truth beside it when known).
pub fn table(rows: &[Interval], file: &str, truth: Option<&str>) -> String {
    crate::report::coefficient_table(rows, file, truth).markdown()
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
    if current == CurrentMode::Input {
        bail!(
            "--model physics learns the water-relative velocity: use --current relative or ignore"
        );
    }
    if outputs != &PHYS_STATE_NAMES[..6] {
        bail!(
            "--model physics has the outputs u,v,w,p,q,r (got --outputs {})",
            outputs.join(",")
        );
    }
    if let Some(bad) = inputs.iter().find(|i| dof_of(i).is_none()) {
        bail!(
            "--model physics: input {bad} is not a tau_* column (the model's inputs drive the degrees of freedom: tau_x tau_y tau_z tau_k tau_m tau_n)"
        );
    }
    if inputs.is_empty() || inputs.len() > dynnet::physics::PHYS_MAX_INPUTS {
        bail!("--model physics takes 1 to 6 inputs (got {})", inputs.len());
    }
    if !(1..=dynnet::physics::PHYS_MAX_SUBSTEPS).contains(&o.substeps) {
        bail!(
            "--substeps {}: 1 to {} RK4 steps per sample",
            o.substeps,
            dynnet::physics::PHYS_MAX_SUBSTEPS
        );
    }
    if o.windows.is_empty() || o.windows.iter().any(|w| !w.is_finite() || *w < 0.0) {
        bail!("--windows must be seconds ≥ 0 (0 = the whole sequence), e.g. 6,30,0");
    }
    let st = states();
    let (train_raw, dt) = load_sequences(train_files, inputs, &st, current, resample)?;
    let val_raw = if val_files.is_empty() {
        vec![]
    } else {
        let (v, dtv) = load_sequences(val_files, inputs, &st, current, resample)?;
        if (dtv - dt).abs() > 1e-6 * dt {
            bail!("validation sample time {dtv} s differs from training {dt} s");
        }
        v
    };
    let ranges = crate::data::signals::Ranges::of(&train_raw);
    let in_channels = crate::data::signals::channels(inputs, &ranges.inputs, &signals.units);
    let forces = in_channels.iter().all(|c| c.unit == "N" || c.unit == "N·m");
    let truth_v = o.true_vehicle.as_ref().map(|(_, v)| *v);
    // Unitless commands: each input's gain on its own degree of freedom
    // fixed, at the true vehicle's thrust limit (the convention of
    // real-style logs, τ = d·τ_max) or at 1.
    let own_gain: Vec<f64> = inputs
        .iter()
        .map(|n| match (&truth_v, dof_of(n)) {
            (Some(v), Some(d)) if v.actuation.tau_max[d] > 0.0 => v.actuation.tau_max[d],
            _ => 1.0,
        })
        .collect();
    if !forces {
        eprintln!(
            "the inputs are unitless commands: identifying the input map (cross-couplings, quadratic terms, dead bands, biases, alignment) with each command's gain on its own degree of freedom fixed at {} (commands say nothing about force: each degree of freedom's equation is known up to a factor, which this sets)",
            match &o.true_vehicle {
                Some((n, _)) => format!("{n}'s thrust limit ({})", own_gain.iter().map(|g| g.to_string()).collect::<Vec<_>>().join(", ")),
                None => "1 (forces in units of the full command; --true-vehicle sets them)".into(),
            }
        );
    }
    let spec = Spec {
        inputs: inputs.to_vec(),
        forces,
        own_gain: own_gain.clone(),
        substeps: o.substeps,
    };
    let seqs = to_seqs(&train_raw);
    let t0 = std::time::Instant::now();
    let start = ls::start(&spec, &seqs, dt)?;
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
    let setup = Setup {
        dt,
        substeps: o.substeps,
        sigma: sigmas(&seqs),
    };
    let windows: Vec<f64> = o
        .windows
        .iter()
        .map(|w| if *w <= 0.0 { 1e9 } else { *w })
        .collect();
    let mut pr = PhysProblem {
        spec: spec.clone(),
        setup: setup.clone(),
        seqs,
        base: start.coefficients.clone(),
        free,
        window: usize::MAX / 4,
        schedule: windows.clone(),
        precond: None,
        holds: vec![],
    };
    let t1 = std::time::Instant::now();
    pr.precondition(&pr.start());
    eprintln!(
        "Gauss–Newton preconditioner at the start in {:.2} s",
        t1.elapsed().as_secs_f64()
    );
    let val_pr = (!val_raw.is_empty()).then(|| PhysProblem {
        seqs: to_seqs(&val_raw),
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
            "physics inputs {inputs:?} forces {forces} substeps {} windows {windows:?} dt {dt} gains {own_gain:?}",
            o.substeps
        ),
        train_raw.iter().chain(&val_raw),
        pr.free.len(),
    );
    // From the least-squares start, preconditioned, the iterates close in
    // on the optimum in tens of iterations; a relative change of the cost
    // under COST_TOL over five iterations ends a stage.
    opts.settings.cost_tol = COST_TOL;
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
    meta["input_levels"] = serde_json::json!(crate::evaluate::input_levels(
        train_raw.iter().flat_map(|s| s.x.clone())
    ));
    if let Some((n, _)) = &o.true_vehicle {
        meta["true_vehicle"] = n.as_str().into();
    }
    let bounded =
        |c: &[f64], meta: &serde_json::Value| -> Result<(crate::evaluate::Stability, String)> {
            stability_of(
                &encode(c, meta)?,
                out,
                train_raw.iter().flat_map(|s| &s.x),
                train_raw.iter().flat_map(|s| s.y.iter().map(|r| &r[..6])),
            )
        };
    let (mut stab, mut text) = bounded(&pr.coefficients(&pr.theta(&x)), &meta)?;
    // Repair: the model is passive, but a damping the data leave small
    // can let a velocity under inputs held at their extremes for 30
    // minutes pass the check's bound. Training continues on the whole
    // sequences with a hinge penalty on free runs from rest at zero, full
    // ± and random input wherever a velocity passes 80 % of the bound, the
    // runs growing from 2 minutes to the check's 30, until it passes.
    if !stab.bounded && !recipe.allow_unbounded && !report.interrupted {
        let bound: [f64; 6] = core::array::from_fn(|i| stab.bound[i]);
        let repair = crate::identify::trainer::TrainOptions {
            restarts: 1,
            checkpoint: None,
            resume: false,
            fingerprint: format!("{}-repair", opts.fingerprint),
            ..opts.clone()
        };
        let schedule = pr.schedule.clone();
        pr.schedule = vec![1e9];
        for hold_s in [120.0, 600.0, stab.seconds] {
            if stab.bounded || repair.interrupted() {
                break;
            }
            eprintln!(
                "the model is {text}: training on with a penalty on {hold_s:.0}-s free runs at zero, full ± and random input"
            );
            pr.add_holds(&bound, hold_s, 0.8);
            let (x2, r2) =
                train::<_, PhysProblem>(&mut pr, None, &repair, Some(&x), &mut progress)?;
            eprintln!(
                "repair: {} iterations in {:.1} s, final penalised cost {:.6}",
                r2.iterations,
                r2.seconds,
                r2.cost.last().copied().unwrap_or(f64::NAN)
            );
            if r2.iterations == 0 {
                continue;
            }
            x = x2;
            report.append(&r2);
            meta["repaired"] = true.into();
            (stab, text) = bounded(&pr.coefficients(&pr.theta(&x)), &meta)?;
        }
        pr.holds.clear();
        pr.schedule = schedule;
    }
    require_bounded(&stab, &text, recipe.allow_unbounded)?;
    let c = pr.coefficients(&pr.theta(&x));
    // Intervals from whole-sequence runs of the training data.
    let mut whole = pr.clone();
    whole.window = usize::MAX / 4;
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
    let tau_max = force_limits(&c, &spec, &train_raw);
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
                "Identified by rovnet train --model physics from {}.\nTotal masses M = m + added mass; the rigid-body mass {} kg is {}.{}",
                train_files
                    .iter()
                    .map(|p| p.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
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

/// Per degree of freedom, the largest |force| the input map gives over
/// the training inputs (the vehicle file's `tau_max`; 0 where none).
fn force_limits(c: &[f64], spec: &Spec, seqs: &[crate::identify::network::Sequence]) -> [f64; 6] {
    let Some(co) = super::deriv::Coefs::new(spec.n_in(), c) else {
        return [0.0; 6];
    };
    let mut m = [0.0f64; 6];
    for s in seqs {
        for u in &s.x {
            let f = super::deriv::force(&co, u, None);
            for i in 0..6 {
                m[i] = m[i].max(f[i].abs());
            }
        }
    }
    m
}
