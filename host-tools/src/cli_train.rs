//! `rovnet train` and `rovnet demo`.

use crate::arx::Arx;
use crate::bfgs::Method;
use crate::bfgs::Settings;
use crate::data::{write_csv, ALL_COLUMNS};
use crate::excitation::{generate, Excitation};
use crate::pipeline::TrainOptions;
use crate::pipeline::{
    load_sequences, scores, train, write_model, CurrentMode, Resample, TrainReport,
};
use crate::progress::Progress;
use crate::simulate::{run, CurrentSpec, InputRow, SimConfig};
use crate::train::{Arch, Norm, Problem, Sequence};
use anyhow::{bail, Context, Result};
use dynnet::{Activation, LayerShape};
use std::path::{Path, PathBuf};

/// Identify a dynamic neural network from CSV logs with BFGS.
///
/// The network is run freely from rest over each whole sequence (simulation
/// error, not one-step prediction) and its exact gradient is computed by
/// back-propagation through time. Writes the model (postcard, for the
/// controller) and a JSON report with the cost per iteration.
///
/// Example:
///
///   rovnet train --data run1.csv --data run2.csv --val val.csv --out model.rvnt
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct TrainArgs {
    /// Training CSV files (one sequence each, regular sampling).
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Validation CSV files (early stop and model selection).
    #[arg(long)]
    pub val: Vec<PathBuf>,
    /// Model file to write.
    #[arg(long, short)]
    pub out: PathBuf,
    /// JSON report (default: the model path with .json).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Input columns.
    #[arg(long, value_delimiter = ',', default_value = "tau_x,tau_z,tau_n")]
    pub inputs: Vec<String>,
    /// Output columns.
    #[arg(long, value_delimiter = ',', default_value = "u,v,w,p,q,r")]
    pub outputs: Vec<String>,
    /// How current columns are used.
    #[arg(long, value_enum, default_value = "relative")]
    pub current: CurrentMode,
    /// Resample irregular logs to this sample time, s (inputs held, states
    /// interpolated). Without it, irregular sampling is an error.
    #[arg(long, value_name = "DT")]
    pub resample: Option<f64>,
    /// With --resample: a gap longer than this (s) splits the log into
    /// separate sequences (default 5·DT).
    #[arg(long, value_name = "S", requires = "resample")]
    pub max_gap: Option<f64>,
    /// Model family: `network` (the paper's dynamic network) or
    /// `statespace` (recurrent state-space model x(k+1) = x(k) + Δt·S⊙MLP;
    /// its state is the outputs plus roll and pitch; uses the first
    /// --hidden width, --iters split over the --windows stages).
    #[arg(long, value_parser = ["network", "statespace"], default_value = "network")]
    pub model: String,
    /// State-space training windows in seconds, growing (0 = whole sequence).
    #[arg(long, value_delimiter = ',', default_value = "6,30,0")]
    pub windows: Vec<f64>,
    /// Architecture and solver.
    #[command(flatten)]
    pub net: NetArgs,
}

/// Architecture and solver options.
#[derive(Debug, Clone, clap::Args)]
pub struct NetArgs {
    /// Hidden layer widths, e.g. 16 or 16,8.
    #[arg(long, value_delimiter = ',', default_value = "16")]
    pub hidden: Vec<u8>,
    /// Filter order of the hidden neurons.
    #[arg(long, default_value_t = 2)]
    pub order: u8,
    /// Filter order of the output neurons.
    #[arg(long, default_value_t = 2)]
    pub output_order: u8,
    /// Hidden activation.
    #[arg(long, value_enum, default_value = "tanh")]
    pub activation: Act,
    /// Neurons without bias.
    #[arg(long)]
    pub no_bias: bool,
    /// Samples at the start of each sequence excluded from the cost.
    #[arg(long, default_value_t = 0)]
    pub burn_in: usize,
    /// BFGS iteration cap.
    #[arg(long, default_value_t = 300)]
    pub iters: usize,
    /// Wall-clock limit, s.
    #[arg(long, default_value_t = 120.0)]
    pub time_limit: f64,
    /// Scale V(0) by sᵀr/rᵀr after the first step (the textbook start)
    /// instead of the paper's V(0) = I. On the zak110 demo data the paper's
    /// start reached the same cost in about half the iterations (3 seeds).
    #[arg(long)]
    pub scaled_start: bool,
    /// Seed of the initialisation.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Stop after this many iterations without a better validation cost.
    #[arg(long, default_value_t = 40)]
    pub patience: usize,
    /// Use L-BFGS with this many correction pairs instead of dense BFGS
    /// (for large networks: O(m·P) instead of O(P²) per iteration).
    #[arg(long, value_name = "M")]
    pub lbfgs: Option<usize>,
    /// Seeded random restarts (seed, seed+1, …); the best on validation is kept.
    #[arg(long, default_value_t = 1)]
    pub restarts: usize,
    /// Checkpoint file (written atomically every --checkpoint-every iterations).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    /// Iterations between checkpoints.
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: usize,
    /// Continue from --checkpoint (same data and options required).
    #[arg(long, requires = "checkpoint")]
    pub resume: bool,
}

/// Hidden activation choice.
#[derive(Debug, Clone, Copy, clap::ValueEnum)]
pub enum Act {
    /// tanh.
    Tanh,
    /// Logistic sigmoid.
    Logistic,
    /// Rational approximation of tanh (fast on the MCU).
    FastTanh,
}

impl NetArgs {
    fn arch(&self, n_inputs: usize, n_outputs: usize) -> Result<Arch> {
        let act = match self.activation {
            Act::Tanh => Activation::Tanh,
            Act::Logistic => Activation::Logistic,
            Act::FastTanh => Activation::FastTanh,
        };
        let mut shapes: Vec<LayerShape> = self
            .hidden
            .iter()
            .map(|&w| LayerShape {
                width: w,
                order: self.order,
                activation: act,
            })
            .collect();
        shapes.push(LayerShape {
            width: n_outputs as u8,
            order: self.output_order,
            activation: Activation::Linear,
        });
        dynnet::HostNetwork::<f64>::check_shape(n_inputs, &shapes)
            .map_err(|e| anyhow::anyhow!("network too large for dynnet: {e}"))?;
        Ok(Arch {
            n_inputs,
            shapes,
            bias: !self.no_bias,
        })
    }

    fn settings(&self) -> Settings {
        Settings {
            max_iters: self.iters,
            time_limit: self.time_limit,
            scaled_start: self.scaled_start,
            ..Default::default()
        }
    }

    fn options(&self, arch: &Arch, seqs: &[Sequence]) -> TrainOptions {
        // FNV-1a over the data bits, the architecture and the options that
        // change the iterates: a checkpoint only resumes the same problem.
        let mut h: u64 = 0xcbf29ce484222325;
        let mut eat = |b: &[u8]| {
            for &x in b {
                h ^= x as u64;
                h = h.wrapping_mul(0x100000001b3);
            }
        };
        for s in seqs {
            for row in s.x.iter().chain(&s.y) {
                for v in row {
                    eat(&v.to_bits().to_le_bytes());
                }
            }
        }
        eat(format!(
            "{arch:?}{}{:?}{}{}{}",
            self.seed, self.lbfgs, self.scaled_start, self.burn_in, self.restarts
        )
        .as_bytes());
        TrainOptions {
            settings: self.settings(),
            method: self.lbfgs.map(Method::Lbfgs).unwrap_or(Method::Bfgs),
            seed: self.seed,
            patience: self.patience,
            restarts: self.restarts.max(1),
            checkpoint: self.checkpoint.clone(),
            checkpoint_every: self.checkpoint_every,
            resume: self.resume,
            fingerprint: format!("{h:016x}"),
            stop_flag: Some(stop_flag()),
        }
    }
}

/// A flag set by Ctrl-C (SIGINT): training stops after the current
/// iteration and still writes the best model so far.
fn stop_flag() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    use std::sync::{atomic::AtomicBool, Arc, OnceLock};
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let f = Arc::new(AtomicBool::new(false));
        let g = f.clone();
        let _ = ctrlc::set_handler(move || {
            eprintln!(
                "\nCtrl-C: stopping after this iteration (the best model so far will be written)"
            );
            g.store(true, std::sync::atomic::Ordering::SeqCst);
        });
        f
    })
    .clone()
}

/// The trained network and ARX, evaluated.
struct Outcome {
    fit_net: Vec<f64>,
    rmse_net: Vec<f64>,
    fit_arx: Vec<f64>,
    rmse_arx: Vec<f64>,
    report: TrainReport,
}

fn fit_and_score(
    net: &NetArgs,
    inputs: &[String],
    outputs: &[String],
    train_seqs: Vec<Sequence>,
    val_seqs: Vec<Sequence>,
    test_seqs: &[Sequence],
    dt: f64,
    model_path: &Path,
    metadata: serde_json::Value,
) -> Result<Outcome> {
    let n_in = train_seqs[0].x[0].len();
    let arch = net.arch(n_in, outputs.len())?;
    let norm = Norm::from_data(&train_seqs);
    let arx = Arx::fit(&train_seqs, &norm, 2, 2);
    let pr = Problem {
        arch: arch.clone(),
        norm: norm.clone(),
        seqs: train_seqs,
        burn_in: net.burn_in,
    };
    let val = if val_seqs.is_empty() {
        None
    } else {
        Some(Problem {
            arch,
            norm,
            seqs: val_seqs,
            burn_in: net.burn_in,
        })
    };
    eprintln!(
        "training {} parameters on {} sequences ({} samples)",
        pr.n_params(),
        pr.seqs.len(),
        pr.seqs.iter().map(|s| s.x.len()).sum::<usize>()
    );
    let mut progress = Progress::new((net.iters * net.restarts.max(1)) as u64, "train");
    let opts = net.options(&pr.arch, &pr.seqs);
    let (theta, report) = train(&pr, val.as_ref(), &opts, &mut progress)?;
    eprintln!(
        "BFGS: {} iterations in {:.1} s, stopped on {:?}, final cost {:.6}",
        report.iterations,
        report.seconds,
        report.stop,
        report.cost.last().copied().unwrap_or(f64::NAN)
    );
    let p = pr.runtime(&theta);
    let preds: Vec<Vec<Vec<f64>>> = test_seqs.iter().map(|s| pr.simulate(&p, &s.x)).collect();
    let (fit_net, rmse_net) = scores(test_seqs, &preds, outputs.len());
    let arx_preds: Vec<Vec<Vec<f64>>> = test_seqs
        .iter()
        .map(|s| arx.simulate(&s.x, &s.y[0]))
        .collect();
    let (fit_arx, rmse_arx) = scores(test_seqs, &arx_preds, outputs.len());
    let mut meta = metadata;
    meta["bfgs_iterations"] = report.iterations.into();
    meta["final_cost"] = report.cost.last().copied().unwrap_or(f64::NAN).into();
    meta["seed"] = net.seed.into();
    let mut in_names = inputs.to_vec();
    if n_in > inputs.len() {
        in_names.extend(["current_bx", "current_by", "current_bz"].map(String::from));
    }
    write_model(
        model_path,
        &pr,
        &theta,
        dt,
        &in_names,
        outputs,
        meta.to_string(),
    )?;
    Ok(Outcome {
        fit_net,
        rmse_net,
        fit_arx,
        rmse_arx,
        report,
    })
}

fn table(outputs: &[String], o: &Outcome) -> String {
    let mut s = String::from(
        "| output | network FIT % | network RMSE | ARX FIT % | ARX RMSE |\n|---|---|---|---|---|\n",
    );
    for (i, name) in outputs.iter().enumerate() {
        s += &format!(
            "| {name} | {:.1} | {:.4} | {:.1} | {:.4} |\n",
            o.fit_net[i], o.rmse_net[i], o.fit_arx[i], o.rmse_arx[i]
        );
    }
    s
}

fn hash_file(path: &Path) -> String {
    // FNV-1a 64: a content fingerprint for the metadata, not security.
    let bytes = std::fs::read(path).unwrap_or_default();
    let mut h: u64 = 0xcbf29ce484222325;
    for b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    format!("{h:016x}")
}

/// Fails early if `out` cannot be written (its directory is missing).
fn check_out_dir(out: &Path) -> Result<()> {
    let dir = out
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        bail!(
            "cannot write {}: directory {} does not exist",
            out.display(),
            dir.display()
        );
    }
    Ok(())
}

/// The data files and their content hashes, for a model's metadata.
fn data_meta(paths: &[PathBuf]) -> Vec<serde_json::Value> {
    paths
        .iter()
        .map(|p| serde_json::json!({"file": p.display().to_string(), "fnv64": hash_file(p)}))
        .collect()
}

/// Runs `rovnet train`.
pub fn train_cmd(a: &TrainArgs) -> Result<()> {
    if a.model == "statespace" {
        return train_state_space(a);
    }
    let resample = match a.resample {
        Some(dt) if !(dt > 0.0) || !dt.is_finite() => bail!("--resample must be > 0 s (got {dt})"),
        Some(dt) => Some(Resample {
            dt,
            max_gap: a.max_gap.unwrap_or(5.0 * dt),
        }),
        None => None,
    };
    let (train_seqs, dt) = load_sequences(&a.data, &a.inputs, &a.outputs, a.current, resample)?;
    let (val_seqs, dtv) = if a.val.is_empty() {
        (vec![], dt)
    } else {
        load_sequences(&a.val, &a.inputs, &a.outputs, a.current, resample)?
    };
    if (dtv - dt).abs() > 1e-6 * dt {
        bail!("validation sample time {dtv} s differs from training {dt} s");
    }
    // Check the output path before spending minutes training.
    check_out_dir(&a.out)?;
    let test: Vec<Sequence> = if val_seqs.is_empty() {
        train_seqs.clone()
    } else {
        val_seqs.clone()
    };
    let meta = serde_json::json!({
        "data": data_meta(&a.data),
        "current": a.current,
        "hidden": a.net.hidden, "order": a.net.order, "output_order": a.net.output_order,
    });
    let o = fit_and_score(
        &a.net, &a.inputs, &a.outputs, train_seqs, val_seqs, &test, dt, &a.out, meta,
    )?;
    let report = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    let json = serde_json::json!({
        "training": o.report,
        "validation": { "fit": o.fit_net, "rmse": o.rmse_net, "arx_fit": o.fit_arx, "arx_rmse": o.rmse_arx, "outputs": a.outputs },
    });
    crate::atomic::write_bytes(&report, serde_json::to_string_pretty(&json)?.as_bytes())?;
    if a.val.is_empty() {
        println!("(no --val given: the scores below are on the training data)");
    } else {
        println!("validation data, free run from rest:");
    }
    println!("{}", table(&a.outputs, &o));
    println!("wrote {} and {}", a.out.display(), report.display());
    Ok(())
}

/// Run the whole job on the built-in vehicle: simulate zak110 in a current,
/// train the dynamic network with BFGS, evaluate it on unseen maneuvers
/// against ARX, and write the model and a report.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output directory.
    #[arg(long, default_value = "rovnet-demo")]
    pub out: PathBuf,
    /// A short run (small data, few iterations) for tests and a first look.
    #[arg(long)]
    pub quick: bool,
}

struct DataSpec {
    name: &'static str,
    kind: Excitation,
    seconds: f64,
    seed: u64,
}

fn simulate_to(dir: &Path, d: &DataSpec, current: CurrentSpec) -> Result<PathBuf> {
    let vehicle = dynamics::Vehicle::new(dynamics::ZAK110).map_err(|e| anyhow::anyhow!("{e}"))?;
    let n = (d.seconds / 0.1).round() as usize + 1;
    let taus = generate(d.kind, &vehicle.params().actuation.tau_max, n, 0.1, d.seed);
    let inputs: Vec<InputRow> = taus
        .into_iter()
        .enumerate()
        .map(|(k, tau)| InputRow {
            t: k as f64 * 0.1,
            tau,
            current: None,
        })
        .collect();
    let cfg = SimConfig {
        dt: 0.01,
        current,
        noise: 0.0,
        seed: d.seed,
        initial: Default::default(),
    };
    let out = run(&vehicle, &inputs, &cfg, &mut Progress::hidden())?;
    let path = dir.join(format!("{}.csv", d.name));
    write_csv(&path, &ALL_COLUMNS, &out.rows)?;
    Ok(path)
}

/// Runs `rovnet demo`.
pub fn demo(a: &DemoArgs) -> Result<()> {
    let start = std::time::Instant::now();
    let data_dir = a.out.join("data");
    std::fs::create_dir_all(&data_dir)
        .with_context(|| format!("cannot create {}", data_dir.display()))?;
    let scale = if a.quick { 0.2 } else { 1.0 };
    use Excitation::*;
    let specs = [
        (
            "train",
            DataSpec {
                name: "train_operator",
                kind: Operator,
                seconds: 900.0 * scale,
                seed: 11,
            },
            0.1,
        ),
        (
            "train",
            DataSpec {
                name: "train_multisine",
                kind: Multisine,
                seconds: 600.0 * scale,
                seed: 12,
            },
            0.25,
        ),
        (
            "train",
            DataSpec {
                name: "train_prbs",
                kind: Prbs,
                seconds: 300.0 * scale,
                seed: 13,
            },
            0.0,
        ),
        (
            "val",
            DataSpec {
                name: "val_operator",
                kind: Operator,
                seconds: 300.0 * scale,
                seed: 21,
            },
            0.15,
        ),
        (
            "test",
            DataSpec {
                name: "test_operator",
                kind: Operator,
                seconds: 600.0 * scale,
                seed: 31,
            },
            0.2,
        ),
        (
            "test",
            DataSpec {
                name: "test_multisine",
                kind: Multisine,
                seconds: 300.0 * scale,
                seed: 32,
            },
            0.3,
        ),
    ];
    let (mut tr, mut va, mut te) = (vec![], vec![], vec![]);
    for (role, spec, speed) in &specs {
        let gm = dynamics::GaussMarkovParams {
            mean_speed: *speed,
            sigma_speed: 0.03,
            mean_direction: (spec.seed as f64 * 47.0).to_radians(),
            sigma_direction: 15f64.to_radians(),
            time_constant: 120.0,
            max_speed: 0.35,
        };
        let path = simulate_to(&data_dir, spec, CurrentSpec::GaussMarkov(gm))?;
        eprintln!(
            "[{:5.1} s] simulated {} ({:.0} s of {:?}, current ≈ {speed} m/s) -> {}",
            start.elapsed().as_secs_f64(),
            spec.name,
            spec.seconds,
            spec.kind,
            path.display()
        );
        match *role {
            "train" => tr.push(path),
            "val" => va.push(path),
            _ => te.push(path),
        }
    }
    let inputs: Vec<String> = ["tau_x", "tau_z", "tau_n"].map(String::from).to_vec();
    let outputs: Vec<String> = ["u", "v", "w", "p", "q", "r"].map(String::from).to_vec();
    let mode = CurrentMode::Relative;
    let (train_seqs, dt) = load_sequences(&tr, &inputs, &outputs, mode, None)?;
    let (val_seqs, _) = load_sequences(&va, &inputs, &outputs, mode, None)?;
    let (test_seqs, _) = load_sequences(&te, &inputs, &outputs, mode, None)?;
    let net = NetArgs {
        hidden: vec![16],
        order: 2,
        output_order: 2,
        activation: Act::FastTanh,
        no_bias: false,
        burn_in: 0,
        iters: if a.quick { 15 } else { 400 },
        time_limit: if a.quick { 30.0 } else { 120.0 },
        scaled_start: false,
        seed: 1,
        patience: 60,
        lbfgs: None,
        restarts: 1,
        checkpoint: None,
        checkpoint_every: 10,
        resume: false,
    };
    let model = a.out.join("model.rvnt");
    let meta = serde_json::json!({"demo": true, "vehicle": "zak110", "current": "relative", "quick": a.quick});
    let o = fit_and_score(
        &net, &inputs, &outputs, train_seqs, val_seqs, &test_seqs, dt, &model, meta,
    )?;
    let training = serde_json::json!({"training": o.report});
    let train_json = a.out.join("training.json");
    crate::atomic::write_bytes(
        &train_json,
        serde_json::to_string_pretty(&training)?.as_bytes(),
    )?;
    eprintln!(
        "[{:5.1} s] evaluating on the test maneuvers, drawing figures",
        start.elapsed().as_secs_f64()
    );
    let eval_args = crate::eval::EvalArgs {
        model: model.clone(),
        data: te.clone(),
        baseline: Some("arx".into()),
        arx_data: tr.clone(),
        plots: Some(a.out.join("figures")),
        report: Some(a.out.join("report.html")),
        train_report: Some(train_json.clone()),
        json: false,
    };
    let ev = crate::eval::evaluate(&eval_args)?;
    // The firmware in the loop: the lawn-mower scenario with this model.
    eprintln!(
        "[{:5.1} s] running the onboard controller in the loop (firmware-sim, lawnmower scenario)",
        start.elapsed().as_secs_f64()
    );
    let sc_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware-sim/scenarios/lawnmower.toml");
    let mut sc = firmware_sim::scenario::Scenario::parse(
        include_str!("../../firmware-sim/scenarios/lawnmower.toml"),
        &sc_path,
    )?;
    if a.quick {
        sc.duration = sc.duration.min(240.0);
    }
    let model_bytes = std::fs::read(&model)?;
    let (rows, sim) = firmware_sim::sim::run(
        &sc,
        &model_bytes,
        &mut firmware_sim::sim::Scripted(&sc),
        &Default::default(),
    )?;
    let sim_log = a.out.join("sim_lawnmower.csv");
    firmware_sim::sim::write_log(&sim_log, &rows)?;
    let sim_text = firmware_sim::sim::format_summary(&sc.name, &sim);
    let report_path = a.out.join("report.html");
    let html = std::fs::read_to_string(&report_path)?;
    let section = format!(
        "<h2>Firmware in the loop (rovnet-sim, {} scenario)</h2>\n<pre>{}</pre>\n<p>Log: <code>sim_lawnmower.csv</code></p>\n</body>",
        sc.name, sim_text
    );
    crate::atomic::write_bytes(&report_path, html.replace("</body>", &section).as_bytes())?;
    let arx = ev.arx.clone().unwrap_or(crate::eval::Metrics {
        fit: vec![],
        rmse: vec![],
    });
    let json = serde_json::json!({
        "training": o.report,
        "test": {"outputs": ev.outputs, "fit": ev.network.fit, "rmse": ev.network.rmse, "arx_fit": arx.fit, "arx_rmse": arx.rmse},
        "figures": ev.figures,
    });
    crate::atomic::write_bytes(
        &a.out.join("report.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    println!("\n{}", crate::eval::table(&ev));
    print!("{sim_text}");
    println!(
        "model:   {}\nreport:  {}\nfigures: {}\ndata:    {}\ntotal {:.1} s",
        model.display(),
        a.out.join("report.html").display(),
        a.out.join("figures").display(),
        data_dir.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// `rovnet train --model statespace`.
fn train_state_space(a: &TrainArgs) -> Result<()> {
    use crate::ss_train::{StateProblem, StateSequence};
    if a.current == CurrentMode::Input {
        bail!("--model statespace learns the water-relative velocity: use --current relative or ignore");
    }
    check_out_dir(&a.out)?;
    let mut states = a.outputs.clone();
    for extra in ["phi", "theta"] {
        if !states.iter().any(|s| s == extra) {
            states.push(extra.to_string());
        }
    }
    if states.len() > 8 || a.inputs.len() > 8 {
        bail!("the state-space model holds at most 8 states and 8 inputs");
    }
    let h = a.net.hidden.first().copied().unwrap_or(32) as usize;
    if h == 0 || h > 64 {
        bail!("--hidden must be 1..=64 for the state-space model");
    }
    let to_ss = |s: Vec<Sequence>| {
        s.into_iter()
            .map(|q| StateSequence { u: q.x, x: q.y })
            .collect::<Vec<_>>()
    };
    let (train_seqs, dt) = load_sequences(&a.data, &a.inputs, &states, a.current, None)?;
    let val_seqs = if a.val.is_empty() {
        vec![]
    } else {
        load_sequences(&a.val, &a.inputs, &states, a.current, None)?.0
    };
    let mut pr = StateProblem::new(to_ss(train_seqs), h, a.outputs.len(), dt, 60);
    let windows: Vec<f64> = a
        .windows
        .iter()
        .map(|w| if *w <= 0.0 { 1e9 } else { *w })
        .collect();
    eprintln!(
        "training a state-space model: {} states, {} hidden, {} parameters, windows {:?} s",
        states.len(),
        h,
        pr.n_params(),
        a.windows
    );
    let start = std::time::Instant::now();
    let per_stage = (a.net.iters / windows.len().max(1)).max(1);
    let (theta, costs) =
        crate::ss_train::train(&mut pr, &windows, per_stage, a.net.seed, a.net.time_limit);
    eprintln!(
        "BFGS: {} iterations in {:.1} s, final cost {:.6}",
        costs.len(),
        start.elapsed().as_secs_f64(),
        costs.last().copied().unwrap_or(f64::NAN)
    );
    let meta = serde_json::json!({
        "kind": "statespace", "states": states, "current": a.current, "hidden": h, "windows": a.windows,
        "seed": a.net.seed, "bfgs_iterations": costs.len(), "final_cost": costs.last().copied().unwrap_or(f64::NAN),
        "data": data_meta(&a.data),
    });
    let info = dynnet::model::write::ModelInfo {
        sample_time: dt as f32,
        input_names: a.inputs.clone(),
        output_names: a.outputs.clone(),
        metadata: meta.to_string(),
    };
    let bytes = dynnet::model::write::state_space_to_bytes(
        states.len(),
        a.inputs.len(),
        h,
        a.outputs.len(),
        &pr.runtime(&theta),
        &info,
    );
    dynnet::load_state_space::<8, 8, 64>(&bytes)
        .map_err(|e| anyhow::anyhow!("internal error: the model does not validate: {e}"))?;
    crate::atomic::write_bytes(&a.out, &bytes)?;
    let mut report = serde_json::json!({"training": {"kind": "statespace", "n_params": pr.n_params(), "iterations": costs.len(), "cost": costs, "seconds": start.elapsed().as_secs_f64()}});
    if !val_seqs.is_empty() {
        let ev = crate::eval::evaluate(&crate::eval::EvalArgs {
            model: a.out.clone(),
            data: a.val.clone(),
            baseline: None,
            arx_data: vec![],
            plots: None,
            report: None,
            train_report: None,
            json: true,
        })?;
        println!(
            "validation data, free run from the first measured state:\n{}",
            crate::eval::table(&ev)
        );
        report["validation"] = serde_json::json!({"outputs": ev.outputs, "fit": ev.network.fit, "rmse": ev.network.rmse});
    }
    let rp = a
        .report
        .clone()
        .unwrap_or_else(|| a.out.with_extension("json"));
    crate::atomic::write_bytes(&rp, serde_json::to_string_pretty(&report)?.as_bytes())?;
    println!("wrote {} and {}", a.out.display(), rp.display());
    Ok(())
}
