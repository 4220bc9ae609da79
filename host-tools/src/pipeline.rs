//! From CSV logs to a trained, evaluated, exported model: data selection,
//! metrics (`SPEC.md` §7), the training loop with progress, model export.

use crate::bfgs::{minimize, Settings, Stop};
use crate::data::{read_table, CURRENT_COLUMNS};
use crate::progress::Progress;
use crate::train::{Arch, Norm, Problem, Sequence};
use anyhow::{bail, Result};
use std::path::Path;

/// How the ocean current enters the identification.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CurrentMode {
    /// Learn the water-relative velocity ν_r = ν − ν_c, whose dynamics do
    /// not depend on the current (default when the data has currents).
    Relative,
    /// The paper's way: the current in the body frame (Rᵀ·v_c) as three
    /// extra network inputs, ground velocity as the target.
    Input,
    /// Ignore the current columns.
    Ignore,
}

/// Loads one sequence per file with the named inputs and outputs.
pub fn load_sequences(
    paths: &[std::path::PathBuf],
    inputs: &[String],
    outputs: &[String],
    mode: CurrentMode,
) -> Result<(Vec<Sequence>, f64)> {
    let mut seqs = Vec::new();
    let mut dt_all: Option<f64> = None;
    for path in paths {
        let t = read_table(path)?;
        let ti = t.check_time()?;
        let names: Vec<&str> = inputs.iter().chain(outputs).map(|s| s.as_str()).collect();
        let idx = t.require(&names)?;
        let (ii, oi) = idx.split_at(inputs.len());
        // Regular sampling.
        let times = t.column(ti);
        let dt = (times[times.len() - 1] - times[0]) / (times.len() - 1).max(1) as f64;
        for k in 1..times.len() {
            let d = times[k] - times[k - 1];
            if (d - dt).abs() > 1e-6 * dt.max(1e-9) + 1e-9 {
                bail!(
                    "{}:{}: column `t`: irregular sampling (interval {d} s, the file's mean is {dt} s); resample the log first",
                    path.display(),
                    t.lines[k]
                );
            }
        }
        if let Some(d0) = dt_all {
            if (d0 - dt).abs() > 1e-6 * d0 {
                bail!(
                    "{}: sample time {dt} s differs from the other files' {d0} s",
                    path.display()
                );
            }
        }
        dt_all = Some(dt);
        let has_current = CURRENT_COLUMNS.iter().all(|c| t.col(c).is_some());
        let cur = if has_current && mode != CurrentMode::Ignore {
            let c = t.require(&["current_n", "current_e", "current_d", "phi", "theta", "psi"])?;
            Some(c)
        } else {
            None
        };
        let mut x = Vec::with_capacity(t.rows.len());
        let mut y = Vec::with_capacity(t.rows.len());
        for r in &t.rows {
            let mut xr: Vec<f64> = ii.iter().map(|&i| r[i]).collect();
            let mut yr: Vec<f64> = oi.iter().map(|&i| r[i]).collect();
            if let Some(c) = &cur {
                let vb = dynamics::kinematics::ned_to_body(
                    r[c[3]],
                    r[c[4]],
                    r[c[5]],
                    &[r[c[0]], r[c[1]], r[c[2]]],
                );
                match mode {
                    CurrentMode::Input => xr.extend_from_slice(&vb),
                    CurrentMode::Relative => {
                        for (o, name) in outputs.iter().enumerate() {
                            match name.as_str() {
                                "u" => yr[o] -= vb[0],
                                "v" => yr[o] -= vb[1],
                                "w" => yr[o] -= vb[2],
                                _ => {}
                            }
                        }
                    }
                    CurrentMode::Ignore => {}
                }
            }
            x.push(xr);
            y.push(yr);
        }
        seqs.push(Sequence {
            name: path.display().to_string(),
            x,
            y,
        });
    }
    let n_in = seqs.first().map(|s| s.x[0].len()).unwrap_or(0);
    if seqs.iter().any(|s| s.x[0].len() != n_in) {
        bail!("--current input needs current columns in every file");
    }
    Ok((seqs, dt_all.unwrap_or(0.1)))
}

/// FIT % = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) per output.
pub fn fit(y: &[Vec<f64>], yhat: &[Vec<f64>], out: usize) -> f64 {
    let n = y.len() as f64;
    let mean = y.iter().map(|r| r[out]).sum::<f64>() / n;
    let num: f64 = y
        .iter()
        .zip(yhat)
        .map(|(a, b)| (a[out] - b[out]).powi(2))
        .sum::<f64>()
        .sqrt();
    let den: f64 = y
        .iter()
        .map(|a| (a[out] - mean).powi(2))
        .sum::<f64>()
        .sqrt();
    if den <= 0.0 {
        return if num <= 0.0 { 100.0 } else { f64::NEG_INFINITY };
    }
    100.0 * (1.0 - num / den)
}

/// RMSE per output, physical units.
pub fn rmse(y: &[Vec<f64>], yhat: &[Vec<f64>], out: usize) -> f64 {
    (y.iter()
        .zip(yhat)
        .map(|(a, b)| (a[out] - b[out]).powi(2))
        .sum::<f64>()
        / y.len() as f64)
        .sqrt()
}

/// FIT and RMSE per output over a set of sequences (concatenated).
pub fn scores(seqs: &[Sequence], preds: &[Vec<Vec<f64>>], n_out: usize) -> (Vec<f64>, Vec<f64>) {
    let y: Vec<Vec<f64>> = seqs.iter().flat_map(|s| s.y.clone()).collect();
    let yh: Vec<Vec<f64>> = preds.iter().flat_map(|p| p.clone()).collect();
    (
        (0..n_out).map(|o| fit(&y, &yh, o)).collect(),
        (0..n_out).map(|o| rmse(&y, &yh, o)).collect(),
    )
}

/// Training result.
#[derive(Debug, serde::Serialize)]
pub struct TrainReport {
    /// Trainable parameters.
    pub n_params: usize,
    /// BFGS iterations.
    pub iterations: usize,
    /// Why it stopped.
    pub stop: Stop,
    /// Cost per iteration (training).
    pub cost: Vec<f64>,
    /// Validation cost per iteration.
    pub val_cost: Vec<f64>,
    /// Wall time, s.
    pub seconds: f64,
    /// Seed.
    pub seed: u64,
}

/// Trains with BFGS, keeping the parameters of the best validation cost
/// (early stop after `patience` iterations without improvement).
pub fn train(
    problem: &Problem,
    val: Option<&Problem>,
    settings: &Settings,
    seed: u64,
    patience: usize,
    progress: &mut Progress,
) -> (Vec<f64>, TrainReport) {
    let start = std::time::Instant::now();
    let theta0 = problem.init(seed);
    let mut costs = Vec::new();
    let mut vals = Vec::new();
    let mut best = (f64::INFINITY, theta0.clone());
    let mut since_best = 0;
    let (theta, _f, stop, iters) = minimize(
        |t| problem.cost_grad(t),
        theta0,
        settings,
        |it| {
            costs.push(it.cost);
            let vc = val.map(|v| v.cost(it.x)).unwrap_or(it.cost);
            vals.push(vc);
            if vc < best.0 {
                best = (vc, it.x.to_vec());
                since_best = 0;
            } else {
                since_best += 1;
            }
            progress.set(
                it.iter as u64,
                &format!("iter {} cost {:.5} val {:.5}", it.iter, it.cost, vc),
            );
            since_best < patience
        },
    );
    progress.finish();
    let chosen = if best.0.is_finite() { best.1 } else { theta };
    let report = TrainReport {
        n_params: problem.n_params(),
        iterations: iters,
        stop,
        cost: costs,
        val_cost: vals,
        seconds: start.elapsed().as_secs_f64(),
        seed,
    };
    (chosen, report)
}

/// Writes the model file atomically.
pub fn write_model(
    path: &Path,
    problem: &Problem,
    theta: &[f64],
    dt: f64,
    inputs: &[String],
    outputs: &[String],
    metadata: String,
) -> Result<()> {
    let p = problem.runtime(theta);
    let info = dynnet::model::write::ModelInfo {
        sample_time: dt as f32,
        input_names: inputs.to_vec(),
        output_names: outputs.to_vec(),
        metadata,
    };
    let bytes =
        dynnet::model::write::to_bytes(problem.arch.n_inputs, &problem.arch.shapes, &p, &info);
    // Never write what the controller could not load.
    dynnet::load::<4, 64, 8192, 2>(&bytes)
        .map_err(|e| anyhow::anyhow!("internal error: the model does not validate: {e}"))?;
    crate::atomic::write_bytes(path, &bytes)
}

/// Builds the problem for an architecture.
pub fn problem(arch: Arch, norm: Norm, seqs: Vec<Sequence>, burn_in: usize) -> Problem {
    Problem {
        arch,
        norm,
        seqs,
        burn_in,
    }
}
