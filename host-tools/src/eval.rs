//! `rovnet evaluate`: any model on any log, run freely from rest, scored per
//! output (RMSE, FIT %), against ARX; the paper's figures and a report.

use crate::arx::Arx;
use crate::data::read_table;
use crate::pipeline::{load_sequences, CurrentMode};
use crate::train::{Norm, Sequence};
use anyhow::{anyhow, bail, Context, Result};
use dynnet::HostNetwork;
use std::path::{Path, PathBuf};

/// Evaluate a model file on CSV logs.
///
/// Runs the network freely from rest over each file (never fed measured
/// states) and prints RMSE and FIT % per output, with an ARX baseline.
///
/// Example:
///
///   rovnet evaluate --model model.rvnt --data test.csv --arx-data train.csv --plots figs --report report.html
#[derive(Debug, Clone, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct EvalArgs {
    /// Model file written by `rovnet train`.
    #[arg(long)]
    pub model: PathBuf,
    /// Data files to evaluate on.
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Fit an ARX baseline: on --arx-data if given, else on the evaluated
    /// data itself (an optimistic baseline).
    #[arg(long, value_parser = ["arx"])]
    pub baseline: Option<String>,
    /// Training data for the ARX baseline (implies --baseline arx).
    #[arg(long)]
    pub arx_data: Vec<PathBuf>,
    /// Write the paper's figures (PNG and SVG) into this directory.
    #[arg(long)]
    pub plots: Option<PathBuf>,
    /// Write a report (.html, or markdown otherwise) referencing the figures.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Training report (JSON from `rovnet train`) for Fig. 11; default:
    /// the model path with .json, if it exists.
    #[arg(long)]
    pub train_report: Option<PathBuf>,
    /// Print the metrics as JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// A model file loaded for evaluation (in f64).
#[derive(Debug)]
pub struct LoadedModel {
    /// The network (paper) or the state-space model.
    pub kind: Kind,
    /// Sample time, s.
    pub sample_time: f64,
    /// Input names.
    pub inputs: Vec<String>,
    /// Output names.
    pub outputs: Vec<String>,
    /// Training metadata.
    pub metadata: serde_json::Value,
    /// How the current was used in training.
    pub current: CurrentMode,
}

/// The two model families.
#[derive(Debug)]
pub enum Kind {
    /// The paper's dynamic feedforward network, run from rest.
    Network(Box<HostNetwork<f64>>),
    /// The recurrent state-space model, started from the measured state;
    /// the names of all its states (outputs first).
    StateSpace(Box<crate::ss_train::HostStateSpace>, Vec<String>),
}

impl LoadedModel {
    /// Names of the columns the model needs as targets / initial state.
    pub fn state_names(&self) -> Vec<String> {
        match &self.kind {
            Kind::Network(_) => self.outputs.clone(),
            Kind::StateSpace(_, names) => names.clone(),
        }
    }

    /// Free run over a sequence (inputs `x`, measured states `y`, columns as
    /// [`LoadedModel::state_names`]): the network from rest, the
    /// state-space model from the first measured state. Returns the outputs.
    pub fn run(&mut self, x: &[Vec<f64>], y: &[Vec<f64>]) -> Vec<Vec<f64>> {
        match &mut self.kind {
            Kind::Network(net) => run_free(net, x),
            Kind::StateSpace(m, _) => {
                let n_out = m.shape().3;
                let _ = m.set_state(&y[0]);
                let mut out = vec![0.0; n_out];
                x.iter()
                    .map(|u| {
                        let _ = m.step(u, &mut out);
                        out.clone()
                    })
                    .collect()
            }
        }
    }
}

/// Loads and validates a model file.
pub fn load_model(path: &Path) -> Result<LoadedModel> {
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read model {}", path.display()))?;
    let m = match dynnet::load::<4, 64, 8192, 2>(&bytes) {
        Err(dynnet::LoadError::WrongKind { found: 1, .. }) => {
            return load_state_space(path, &bytes)
        }
        r => r.map_err(|e| anyhow!("{}: invalid model file: {e}", path.display()))?,
    };
    let mut flat = vec![0.0f32; m.network.param_count()];
    m.network.to_flat(&mut flat);
    let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    let net = Box::new(
        HostNetwork::<f64>::from_flat(m.network.n_inputs(), m.network.shapes(), &flat64)
            .map_err(|e| anyhow!("{}: {e}", path.display()))?,
    );
    let metadata: serde_json::Value =
        serde_json::from_str(m.metadata).unwrap_or(serde_json::Value::Null);
    let inputs: Vec<String> = m.input_names.split(',').map(String::from).collect();
    let current = current_mode(&inputs, &metadata);
    Ok(LoadedModel {
        kind: Kind::Network(net),
        sample_time: m.sample_time as f64,
        inputs,
        outputs: m.output_names.split(',').map(String::from).collect(),
        metadata,
        current,
    })
}

fn current_mode(inputs: &[String], metadata: &serde_json::Value) -> CurrentMode {
    if inputs.iter().any(|n| n == "current_bx") {
        CurrentMode::Input
    } else if metadata["current"] == "relative" {
        CurrentMode::Relative
    } else {
        CurrentMode::Ignore
    }
}

fn load_state_space(path: &Path, bytes: &[u8]) -> Result<LoadedModel> {
    let m = dynnet::load_state_space::<8, 8, 64>(bytes)
        .map_err(|e| anyhow!("{}: invalid model file: {e}", path.display()))?;
    let (nx, nu, h, n_out) = m.model.shape();
    let mut flat = vec![0.0f32; dynnet::state_space_param_count(nx, nu, h)];
    m.model.to_flat(&mut flat);
    let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    let model =
        crate::ss_train::HostStateSpace::from_flat(nx, nu, h, n_out, m.sample_time as f64, &flat64)
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let metadata: serde_json::Value =
        serde_json::from_str(m.metadata).unwrap_or(serde_json::Value::Null);
    let inputs: Vec<String> = m.input_names.split(',').map(String::from).collect();
    let outputs: Vec<String> = m.output_names.split(',').map(String::from).collect();
    let states: Vec<String> = metadata["states"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .filter(|v: &Vec<String>| v.len() == nx)
        .ok_or_else(|| {
            anyhow!(
                "{}: the metadata lacks the {nx} state names",
                path.display()
            )
        })?;
    Ok(LoadedModel {
        kind: Kind::StateSpace(Box::new(model), states),
        sample_time: m.sample_time as f64,
        current: current_mode(&inputs, &metadata),
        inputs,
        outputs,
        metadata,
    })
}

pub use crate::train::run_free;

/// Dead reckoning: NED positions from body linear velocities and attitude
/// (trapezoidal rule on `ṗ = R(Θ)·v`), starting at `p0`.
pub fn dead_reckon(
    t: &[f64],
    p0: [f64; 3],
    attitude: &[[f64; 3]],
    v_body: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    let mut p = p0;
    let mut out = Vec::with_capacity(t.len());
    let ned = |k: usize| {
        dynamics::kinematics::body_to_ned(
            attitude[k][0],
            attitude[k][1],
            attitude[k][2],
            &v_body[k],
        )
    };
    for k in 0..t.len() {
        if k > 0 {
            let (a, b) = (ned(k - 1), ned(k));
            let dt = t[k] - t[k - 1];
            for i in 0..3 {
                p[i] += 0.5 * dt * (a[i] + b[i]);
            }
        }
        out.push(p);
    }
    out
}

/// Metrics of one model on a set of sequences.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Metrics {
    /// FIT % per output.
    pub fit: Vec<f64>,
    /// RMSE per output, physical units.
    pub rmse: Vec<f64>,
}

/// What an evaluation produced.
#[derive(Debug, serde::Serialize)]
pub struct Evaluation {
    /// Output names.
    pub outputs: Vec<String>,
    /// The network.
    pub network: Metrics,
    /// The ARX baseline, if asked for.
    pub arx: Option<Metrics>,
    /// Figure files written.
    pub figures: Vec<PathBuf>,
}

fn metrics(seqs: &[Sequence], preds: &[Vec<Vec<f64>>], n: usize) -> Metrics {
    let (fit, rmse) = crate::pipeline::scores(seqs, preds, n);
    Metrics { fit, rmse }
}

fn unit(name: &str) -> &'static str {
    match name {
        "u" | "v" | "w" => "m/s",
        "p" | "q" | "r" => "rad/s",
        "tau_x" | "tau_y" | "tau_z" => "N",
        "tau_k" | "tau_m" | "tau_n" => "N·m",
        _ => "",
    }
}

/// Runs an evaluation.
pub fn evaluate(a: &EvalArgs) -> Result<Evaluation> {
    let mut model = load_model(&a.model)?;
    let plain_inputs: Vec<String> = model
        .inputs
        .iter()
        .filter(|n| !n.starts_with("current_b"))
        .cloned()
        .collect();
    let (full, dt) = load_sequences(
        &a.data,
        &plain_inputs,
        &model.state_names(),
        model.current,
        None,
    )?;
    let n_out = model.outputs.len();
    // Targets are the outputs (the leading states).
    let seqs: Vec<Sequence> = full
        .iter()
        .map(|s| Sequence {
            name: s.name.clone(),
            x: s.x.clone(),
            y: s.y.iter().map(|r| r[..n_out].to_vec()).collect(),
        })
        .collect();
    if (dt - model.sample_time).abs() > 1e-4 * model.sample_time {
        bail!(
            "the data's sample time {dt} s differs from the model's {} s (resample the data, or train a model at this rate)",
            model.sample_time
        );
    }
    let n_out = model.outputs.len();
    let preds: Vec<Vec<Vec<f64>>> = full.iter().map(|s| model.run(&s.x, &s.y)).collect();
    let network = metrics(&seqs, &preds, n_out);
    let want_arx = a.baseline.is_some() || !a.arx_data.is_empty();
    let arx = if want_arx {
        let fit_on = if a.arx_data.is_empty() {
            seqs.clone()
        } else {
            load_sequences(
                &a.arx_data,
                &plain_inputs,
                &model.outputs,
                model.current,
                None,
            )?
            .0
        };
        let arx = Arx::fit(&fit_on, &Norm::from_data(&fit_on), 2, 2);
        let ap: Vec<Vec<Vec<f64>>> = seqs.iter().map(|s| arx.simulate(&s.x, &s.y[0])).collect();
        Some(metrics(&seqs, &ap, n_out))
    } else {
        None
    };
    let mut figures = vec![];
    if let Some(dir) = &a.plots {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow!("cannot create plot directory {}: {e}", dir.display()))?;
        figures = draw_figures(dir, &a.data[0], &seqs[0], &preds[0], &model, a)?;
    }
    let ev = Evaluation {
        outputs: model.outputs.clone(),
        network,
        arx,
        figures,
    };
    if let Some(report) = &a.report {
        write_report(report, a, &model, &ev)?;
    }
    Ok(ev)
}

fn draw_figures(
    dir: &Path,
    file: &Path,
    seq: &Sequence,
    pred: &[Vec<f64>],
    model: &LoadedModel,
    a: &EvalArgs,
) -> Result<Vec<PathBuf>> {
    let table = read_table(file)?;
    let col = |name: &str| table.col(name).map(|i| table.column(i));
    let t = col("t").unwrap_or_default();
    let rel = model.current == CurrentMode::Relative;
    let mut out = vec![];
    // Fig. 8: control vector.
    let taus: Vec<(String, Vec<f64>)> = ["tau_x", "tau_z", "tau_n"]
        .iter()
        .filter_map(|n| col(n).map(|v| (n.to_string(), v)))
        .collect();
    let panels: Vec<crate::figures::Panel> = taus
        .iter()
        .map(|(n, v)| crate::figures::Panel {
            label: format!(
                "{} [{}]",
                n.replace("tau_", "τ_").to_uppercase().replace("Τ", "τ"),
                unit(n)
            ),
            measured: v,
            model: None,
        })
        .collect();
    if !panels.is_empty() {
        out.extend(crate::figures::time_panels(
            &dir.join("fig8_control"),
            "Fig. 8 — control vector",
            &t,
            &panels,
        )?);
    }
    // Fig. 9 and 10: velocities, measured vs network.
    let series: Vec<(String, Vec<f64>, Vec<f64>)> = model
        .outputs
        .iter()
        .enumerate()
        .map(|(i, n)| {
            (
                n.clone(),
                seq.y.iter().map(|r| r[i]).collect(),
                pred.iter().map(|r| r[i]).collect(),
            )
        })
        .collect();
    for (fig, names, title) in [
        (
            "fig9_linear_velocities",
            ["u", "v", "w"],
            "Fig. 9 — linear velocities",
        ),
        (
            "fig10_angular_velocities",
            ["p", "q", "r"],
            "Fig. 10 — angular velocities",
        ),
    ] {
        let panels: Vec<crate::figures::Panel> = series
            .iter()
            .filter(|(n, _, _)| names.contains(&n.as_str()))
            .map(|(n, m, p)| crate::figures::Panel {
                label: if rel && ["u", "v", "w"].contains(&n.as_str()) {
                    format!("{n} − {n}_c [{}]", unit(n))
                } else {
                    format!("{n} [{}]", unit(n))
                },
                measured: m,
                model: Some(p),
            })
            .collect();
        if !panels.is_empty() {
            out.extend(crate::figures::time_panels(
                &dir.join(fig),
                title,
                &t,
                &panels,
            )?);
        }
    }
    // Fig. 7: trajectory, dead-reckoned from the network's velocities with
    // the measured attitude (and the measured current for ν_r models).
    let idx = |n: &str| model.outputs.iter().position(|o| o == n);
    if let (
        Some(iu),
        Some(iv),
        Some(iw),
        Some(x),
        Some(y),
        Some(z),
        Some(phi),
        Some(th),
        Some(psi),
    ) = (
        idx("u"),
        idx("v"),
        idx("w"),
        col("x"),
        col("y"),
        col("z"),
        col("phi"),
        col("theta"),
        col("psi"),
    ) {
        let att: Vec<[f64; 3]> = (0..t.len()).map(|k| [phi[k], th[k], psi[k]]).collect();
        let cur = match (col("current_n"), col("current_e"), col("current_d")) {
            (Some(n), Some(e), Some(d)) if rel => Some((n, e, d)),
            _ => None,
        };
        let v: Vec<[f64; 3]> = (0..t.len())
            .map(|k| {
                let mut b = [pred[k][iu], pred[k][iv], pred[k][iw]];
                if let Some((n, e, d)) = &cur {
                    let c = dynamics::kinematics::ned_to_body(
                        att[k][0],
                        att[k][1],
                        att[k][2],
                        &[n[k], e[k], d[k]],
                    );
                    for i in 0..3 {
                        b[i] += c[i];
                    }
                }
                b
            })
            .collect();
        let measured: Vec<[f64; 3]> = (0..t.len()).map(|k| [x[k], y[k], z[k]]).collect();
        let dr = dead_reckon(&t, measured[0], &att, &v);
        out.extend(crate::figures::trajectory(
            &dir.join("fig7_trajectory"),
            &measured,
            &dr,
        )?);
    }
    // Fig. 11: training history.
    let tr = a
        .train_report
        .clone()
        .unwrap_or_else(|| a.model.with_extension("json"));
    if let Ok(bytes) = std::fs::read(&tr) {
        if let Ok(j) = serde_json::from_slice::<serde_json::Value>(&bytes) {
            let get = |k: &str| -> Vec<f64> {
                j["training"][k]
                    .as_array()
                    .map(|v| v.iter().filter_map(|x| x.as_f64()).collect())
                    .unwrap_or_default()
            };
            let (c, v) = (get("cost"), get("val_cost"));
            if !c.is_empty() {
                out.extend(crate::figures::mse(&dir.join("fig11_mse"), &c, &v)?);
            }
        }
    }
    Ok(out)
}

/// The metrics as a markdown table.
pub fn table(ev: &Evaluation) -> String {
    let mut s = String::from("| output | network RMSE | network FIT % |");
    if ev.arx.is_some() {
        s += " ARX RMSE | ARX FIT % |";
    }
    s += "\n|---|---|---|";
    if ev.arx.is_some() {
        s += "---|---|";
    }
    s += "\n";
    for (i, n) in ev.outputs.iter().enumerate() {
        s += &format!(
            "| {n} | {:.4} {} | {:.1} |",
            ev.network.rmse[i],
            unit(n),
            ev.network.fit[i]
        );
        if let Some(a) = &ev.arx {
            s += &format!(" {:.4} {} | {:.1} |", a.rmse[i], unit(n), a.fit[i]);
        }
        s += "\n";
    }
    s
}

fn rel_path(from_dir: &Path, file: &Path) -> String {
    let f = std::fs::canonicalize(file).unwrap_or(file.to_path_buf());
    let d = std::fs::canonicalize(from_dir).unwrap_or(from_dir.to_path_buf());
    f.strip_prefix(&d)
        .map(|p| p.display().to_string())
        .unwrap_or(f.display().to_string())
}

fn write_report(path: &Path, a: &EvalArgs, model: &LoadedModel, ev: &Evaluation) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let shapes: Vec<String> = match &model.kind {
        Kind::Network(net) => net
            .shapes()
            .iter()
            .map(|s| format!("{} × order {} {:?}", s.width, s.order, s.activation))
            .collect(),
        Kind::StateSpace(m, names) => {
            let (nx, _, h, _) = m.shape();
            vec![format!(
                "state-space model: {nx} states ({}), {h} tanh hidden",
                names.join(" ")
            )]
        }
    };
    let pngs: Vec<String> = ev
        .figures
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .map(|f| rel_path(dir, f))
        .collect();
    let data: Vec<String> = a.data.iter().map(|p| p.display().to_string()).collect();
    let html = path.extension().is_some_and(|e| e == "html" || e == "htm");
    let body = if html {
        let mut rows = String::new();
        for (i, n) in ev.outputs.iter().enumerate() {
            rows += &format!(
                "<tr><td>{n}</td><td>{:.4} {}</td><td>{:.1}</td>",
                ev.network.rmse[i],
                unit(n),
                ev.network.fit[i]
            );
            if let Some(x) = &ev.arx {
                rows += &format!(
                    "<td>{:.4} {}</td><td>{:.1}</td>",
                    x.rmse[i],
                    unit(n),
                    x.fit[i]
                );
            }
            rows += "</tr>\n";
        }
        let arx_head = if ev.arx.is_some() {
            "<th>ARX RMSE</th><th>ARX FIT %</th>"
        } else {
            ""
        };
        let figs: String = pngs.iter().map(|p| format!("<figure><img src=\"{p}\" width=\"900\"><figcaption>{p}</figcaption></figure>\n")).collect();
        format!(
            "<!doctype html><html><head><meta charset=\"utf-8\"><title>rovnet report</title>\
             <style>body{{font-family:sans-serif;max-width:1000px;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:4px 10px;text-align:right}}</style></head><body>\n\
             <h1>rovnet evaluation</h1>\n<p>Model <code>{}</code>: {} inputs ({}) → {} → outputs {}; sample time {} s; current: {:?}.</p>\n\
             <p>Data (free run from rest): {}</p>\n<table><tr><th>output</th><th>network RMSE</th><th>network FIT %</th>{arx_head}</tr>\n{rows}</table>\n\
             <p>FIT = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖). Measured in black, network in blue.</p>\n{figs}</body></html>\n",
            a.model.display(),
            model.inputs.len(),
            model.inputs.join(", "),
            shapes.join(" → "),
            model.outputs.join(", "),
            model.sample_time,
            model.current,
            data.join(", "),
        )
    } else {
        let figs: String = pngs.iter().map(|p| format!("![{p}]({p})\n\n")).collect();
        format!(
            "# rovnet evaluation\n\nModel `{}`: {} → outputs {}; sample time {} s; current: {:?}.\n\nData (free run from rest): {}\n\n{}\nFIT = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖). Measured in black, network in blue.\n\n{figs}",
            a.model.display(),
            shapes.join(" → "),
            model.outputs.join(", "),
            model.sample_time,
            model.current,
            data.join(", "),
            table(ev)
        )
    };
    crate::atomic::write_bytes(path, body.as_bytes())
}

/// Runs `rovnet evaluate` and prints the result.
pub fn evaluate_cmd(a: &EvalArgs) -> Result<()> {
    let ev = evaluate(a)?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&ev)?);
    } else {
        if ev.arx.is_some() && a.arx_data.is_empty() {
            println!("(ARX fitted on the evaluated data itself: an optimistic baseline; give --arx-data for a fair one)");
        }
        println!("{}", table(&ev));
        for f in &ev.figures {
            println!("figure: {}", f.display());
        }
        if let Some(r) = &a.report {
            println!("report: {}", r.display());
        }
    }
    Ok(())
}
