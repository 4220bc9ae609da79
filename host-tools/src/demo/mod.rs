//! `rovnet demo`: the whole job on the built-in vehicle, end to end:
//! simulated logs, the three model kinds trained, scored on test manoeuvres of
//! the training families and on a held-out family in a held-out current,
//! a data-sufficiency check, the firmware in the loop, and the report
//! (assembled in its `page` module).

mod page;

use crate::data::sequences::{load_sequences, CurrentMode};
use crate::data::{write_csv, ALL_COLUMNS};
use crate::error::Interrupted;
use crate::error::{Context, Result};
use crate::evaluate::{ArxBaseline, EvalConfig};
use crate::identify::fit::*;
use crate::identify::recipe::{Attitude, Recipe};
use crate::identify::sufficiency::{arx_val_fit, val_fit};
use crate::progress::Progress;
use crate::simulate::excitation::{generate, Excitation};
use crate::simulate::{run, CurrentSpec, InputRow, SimConfig};
use page::{demo_page, in_family_vs_held_out};
use std::path::{Path, PathBuf};

/// What `rovnet demo` is asked for.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// Output directory.
    pub out: PathBuf,
    /// A short run (small data, few iterations) for tests and a first look.
    pub quick: bool,
}

pub(crate) struct DataSpec {
    name: &'static str,
    kind: Excitation,
    seconds: f64,
    seed: u64,
}

/// What each simulated file is for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Train,
    Val,
    /// Test manoeuvres of the training families.
    Test,
    /// A family and a current regime no training file has.
    HeldOut,
}

pub(crate) fn simulate_to(dir: &Path, d: &DataSpec, current: CurrentSpec) -> Result<PathBuf> {
    let vehicle =
        dynamics::Vehicle::new(dynamics::ZAK110).map_err(|e| crate::error::err!("{e}"))?;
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
pub fn demo(a: &DemoConfig) -> Result<()> {
    let start = std::time::Instant::now();
    let data_dir = a.out.join("data");
    std::fs::create_dir_all(&data_dir)
        .with_context(|| format!("cannot create {}", data_dir.display()))?;
    let scale = if a.quick { 0.2 } else { 1.0 };
    use Excitation::*;
    let specs = [
        (
            Role::Train,
            DataSpec {
                name: "train_operator",
                kind: Operator,
                seconds: 900.0 * scale,
                seed: 11,
            },
            0.1,
        ),
        (
            Role::Train,
            DataSpec {
                name: "train_multisine",
                kind: Multisine,
                seconds: 600.0 * scale,
                seed: 12,
            },
            0.25,
        ),
        (
            Role::Train,
            DataSpec {
                name: "train_prbs",
                kind: Prbs,
                seconds: 300.0 * scale,
                seed: 13,
            },
            0.0,
        ),
        (
            Role::Val,
            DataSpec {
                name: "val_operator",
                kind: Operator,
                seconds: 300.0 * scale,
                seed: 21,
            },
            0.15,
        ),
        (
            Role::Test,
            DataSpec {
                name: "test_operator",
                kind: Operator,
                seconds: 600.0 * scale,
                seed: 31,
            },
            0.2,
        ),
        (
            Role::Test,
            DataSpec {
                name: "test_multisine",
                kind: Multisine,
                seconds: 300.0 * scale,
                seed: 32,
            },
            0.3,
        ),
        (
            Role::HeldOut,
            DataSpec {
                name: "heldout_survey",
                kind: Survey,
                seconds: 600.0 * scale,
                seed: 41,
            },
            0.25,
        ),
    ];
    let (mut tr, mut va, mut te, mut ho) = (vec![], vec![], vec![], vec![]);
    for (role, spec, speed) in &specs {
        let gm = dynamics::GaussMarkovParams {
            mean_speed: *speed,
            sigma_speed: 0.03,
            mean_direction: (spec.seed as f64 * 47.0).to_radians(),
            sigma_direction: 15f64.to_radians(),
            time_constant: 120.0,
            max_speed: 0.35,
        };
        // The held-out file's current also moves vertically (σ 0.05 m/s),
        // which no training file's does.
        let current = if *role == Role::HeldOut {
            CurrentSpec::GaussMarkov3D(gm, 0.05)
        } else {
            CurrentSpec::GaussMarkov(gm)
        };
        let path = simulate_to(&data_dir, spec, current)?;
        eprintln!(
            "[{:5.1} s] simulated {} ({:.0} s of {:?}, current ≈ {speed} m/s{}) -> {}",
            start.elapsed().as_secs_f64(),
            spec.name,
            spec.seconds,
            spec.kind,
            if *role == Role::HeldOut { ", 3-D" } else { "" },
            path.display()
        );
        match *role {
            Role::Train => tr.push(path),
            Role::Val => va.push(path),
            Role::Test => te.push(path),
            Role::HeldOut => ho.push(path),
        }
    }
    let inputs: Vec<String> = ["tau_x", "tau_z", "tau_n"].map(String::from).to_vec();
    let outputs: Vec<String> = ["u", "v", "w", "p", "q", "r"].map(String::from).to_vec();
    let mode = CurrentMode::Relative;
    let (train_seqs, dt) = load_sequences(&tr, &inputs, &outputs, mode, None)?;
    let (val_seqs, _) = load_sequences(&va, &inputs, &outputs, mode, None)?;
    let (test_seqs, _) = load_sequences(&te, &inputs, &outputs, mode, None)?;
    let net = Recipe {
        iters: if a.quick { 15 } else { 400 },
        patience: 60,
        ..Recipe::network()
    };
    let model = a.out.join("model.rvnt");
    let meta = serde_json::json!({"demo": true, "vehicle": "zak110", "current": "relative", "quick": a.quick});
    let signals = Signals {
        units: vec![],
        current: dynnet::CurrentUse::Relative,
    };
    // ARX on all the training data, for the data-sufficiency curve below
    // (before the network's training takes the sequences).
    let arx_full = arx_val_fit(&train_seqs, &val_seqs, None);
    let o = fit_and_score(
        &net,
        &inputs,
        &outputs,
        train_seqs,
        val_seqs.clone(),
        Some(&test_seqs),
        dt,
        &model,
        &signals,
        meta,
    )?;
    if o.report.interrupted {
        return Err(Interrupted(format!(
            "the demo stopped while training the network ({} holds the best so far); no report was written",
            model.display()
        ))
        .into());
    }
    let training = serde_json::json!({"training": o.report});
    let train_json = a.out.join("training.json");
    crate::atomic::write_bytes(
        &train_json,
        serde_json::to_string_pretty(&training)?.as_bytes(),
    )?;
    // The second model family: the recurrent state-space model.
    eprintln!(
        "[{:5.1} s] training the state-space model",
        start.elapsed().as_secs_f64()
    );
    let ss_net = Recipe {
        iters: if a.quick { 8 } else { 800 },
        activation: dynnet::Activation::FastTanh,
        ..Recipe::state_space()
    };
    let ss_model = a.out.join("ss_model.rvnt");
    // The state-space recipe: Euler angles (zak110 stays near level), the
    // 6 s → 30 s → whole-sequence window schedule.
    let fit_ss = |net: &Recipe, train: &[PathBuf], out: &Path, meta: serde_json::Value| {
        fit_state_space(
            net,
            Attitude::Euler,
            &[6.0, 30.0, 0.0],
            &inputs,
            &outputs,
            mode,
            None,
            train,
            &va,
            out,
            &signals,
            meta,
        )
    };
    let ss_report = fit_ss(
        &ss_net,
        &tr,
        &ss_model,
        serde_json::json!({"demo": true, "vehicle": "zak110", "quick": a.quick}),
    )?;
    crate::atomic::write_bytes(
        &ss_model.with_extension("json"),
        serde_json::to_string_pretty(&serde_json::json!({"training": ss_report}))?.as_bytes(),
    )?;
    if ss_report.interrupted {
        return Err(Interrupted(format!(
            "the demo stopped while training the state-space model ({} holds the best so far); no report was written",
            ss_model.display()
        ))
        .into());
    }
    // The third model: Fossen's equations with identified coefficients.
    eprintln!(
        "[{:5.1} s] training the physics model",
        start.elapsed().as_secs_f64()
    );
    let ph_net = Recipe {
        iters: if a.quick { 10 } else { 200 },
        ..Recipe::physics()
    };
    let ph_model = a.out.join("physics_model.rvnt");
    let ph_opts = crate::identify::physics::fit::PhysicsOptions {
        windows: vec![6.0, 30.0, 0.0],
        substeps: 1,
        mass: None,
        true_vehicle: Some(("zak110".into(), dynamics::ZAK110)),
        vehicle_out: a.out.join("physics_vehicle.toml"),
    };
    let fit_ph = |net: &Recipe, train: &[PathBuf], out: &Path, vehicle: PathBuf, meta| {
        let o = crate::identify::physics::fit::PhysicsOptions {
            vehicle_out: vehicle,
            ..ph_opts.clone()
        };
        crate::identify::physics::fit::fit_physics(
            net, &o, &inputs, &outputs, mode, None, train, &va, out, &signals, meta,
        )
    };
    let ph = fit_ph(
        &ph_net,
        &tr,
        &ph_model,
        ph_opts.vehicle_out.clone(),
        serde_json::json!({"demo": true, "vehicle": "zak110", "quick": a.quick}),
    )?;
    let ph_json = serde_json::json!({"training": ph.training, "physics": {
        "start": ph.start, "coefficients": ph.coefficients, "warnings": ph.warnings,
        "vehicle_file": ph.vehicle_file, "vehicle_note": ph.vehicle_note,
    }});
    crate::atomic::write_bytes(
        &ph_model.with_extension("json"),
        serde_json::to_string_pretty(&ph_json)?.as_bytes(),
    )?;
    if ph.training.interrupted {
        return Err(Interrupted(format!(
            "the demo stopped while training the physics model ({} holds the best so far); no report was written",
            ph_model.display()
        ))
        .into());
    }
    eprintln!(
        "[{:5.1} s] evaluating the three models and ARX on the test manoeuvres (free run, 10 s and 60 s horizons, the horizon curve, 30-min boundedness), drawing figures",
        start.elapsed().as_secs_f64()
    );
    let figures = a.out.join("figures");
    let eval_args = EvalConfig {
        arx: Some(ArxBaseline {
            data: tr.clone(),
            val: va.clone(),
            orders: None,
        }),
        plots: Some(figures.clone()),
        train_report: Some(train_json.clone()),
        ..EvalConfig::new(
            vec![model.clone(), ss_model.clone(), ph_model.clone()],
            te.clone(),
        )
    };
    let ev = crate::evaluate::evaluate(&eval_args)?;
    eprintln!(
        "[{:5.1} s] evaluating on the held-out manoeuvres (a survey pattern in a 3-D current)",
        start.elapsed().as_secs_f64()
    );
    let ho_args = EvalConfig {
        data: ho.clone(),
        plots: Some(figures.join("heldout")),
        ..eval_args.clone()
    };
    let ev_ho = crate::evaluate::evaluate(&ho_args)?;
    // How much data the models need: the same recipes on 25 % and 50 % of
    // each training file, scored on the validation file.
    eprintln!(
        "[{:5.1} s] data sufficiency: the three recipes again on 25 % and 50 % of the training data",
        start.elapsed().as_secs_f64()
    );
    let quiet = |n: &Recipe| Recipe {
        allow_unbounded: true,
        checkpoint: None,
        ..n.clone()
    };
    let (net_q, ss_q, ph_q) = (quiet(&net), quiet(&ss_net), quiet(&ph_net));
    let full = vec![
        ("network".to_string(), val_fit(&model, &va, mode, None)?),
        (
            "statespace".to_string(),
            val_fit(&ss_model, &va, mode, None)?,
        ),
        ("physics".to_string(), val_fit(&ph_model, &va, mode, None)?),
        ("ARX".to_string(), arx_full),
    ];
    let curves = crate::identify::sufficiency::measure(&tr, dt, full, |files, scratch| {
        let (part, dt) = load_sequences(files, &inputs, &outputs, mode, None)?;
        let arx = arx_val_fit(&part, &val_seqs, None);
        fit_and_score(
            &net_q,
            &inputs,
            &outputs,
            part,
            val_seqs.clone(),
            None,
            dt,
            scratch,
            &signals,
            serde_json::json!({}),
        )?;
        let net_fit = val_fit(scratch, &va, mode, None)?;
        fit_ss(&ss_q, files, scratch, serde_json::json!({}))?;
        let ss_fit = val_fit(scratch, &va, mode, None)?;
        fit_ph(
            &ph_q,
            files,
            scratch,
            scratch.with_extension("toml"),
            serde_json::json!({}),
        )?;
        let ph_fit = val_fit(scratch, &va, mode, None)?;
        Ok(vec![
            ("network".to_string(), net_fit),
            ("statespace".to_string(), ss_fit),
            ("physics".to_string(), ph_fit),
            ("ARX".to_string(), arx),
        ])
    })?;
    let suff_fig = crate::report::sufficiency_figure(
        &figures.join("fig13_data_sufficiency"),
        &curves,
        "val_operator.csv",
    )?;
    // The firmware in the loop: the lawn-mower scenario with each model.
    eprintln!(
        "[{:5.1} s] running the onboard controller in the loop (firmware-sim, lawnmower scenario)",
        start.elapsed().as_secs_f64()
    );
    let sc_path =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware-sim/scenarios/lawnmower.toml");
    let mut sc = rovnet_scenario::scenario::Scenario::parse(
        include_str!("../../../firmware-sim/scenarios/lawnmower.toml"),
        &sc_path,
    )?;
    if a.quick {
        sc.duration = sc.duration.min(240.0);
    }
    // Every model flies the same scenario; the logs are
    // sim_lawnmower.csv (network), sim_lawnmower_ss.csv (state-space) and
    // sim_lawnmower_physics.csv (physics).
    let mut sims = vec![];
    let mut sim_text = String::new();
    for (path, log) in [
        (&model, "sim_lawnmower.csv"),
        (&ss_model, "sim_lawnmower_ss.csv"),
        (&ph_model, "sim_lawnmower_physics.csv"),
    ] {
        let bytes = std::fs::read(path)?;
        let (rows, sim) = rovnet_scenario::sim::run(
            &sc,
            &bytes,
            &mut rovnet_scenario::sim::Scripted(&sc),
            &Default::default(),
        )?;
        rovnet_scenario::sim::write_log(&a.out.join(log), &rows)?;
        sim_text += &rovnet_scenario::sim::format_summary(&sc.name, &sim);
        sim_text += &format!("log: {log}\n\n");
        sims.push(sim);
    }
    let report_path = a.out.join("report.html");
    let page = demo_page(
        &report_path,
        &eval_args,
        &ev,
        &ev_ho,
        &curves,
        suff_fig.as_ref(),
        &sc.name,
        &sim_text,
    )?;
    page.write(&report_path)?;
    let json = serde_json::json!({
        "training": {"network": o.report, "statespace": ss_report, "physics": ph_json},
        "test": ev,
        "heldout": ev_ho,
        "sufficiency": curves,
        "firmware_sim": sims,
    });
    crate::atomic::write_bytes(
        &a.out.join("report.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    println!("\n{}", crate::report::table(&ev));
    println!("{}", in_family_vs_held_out(&ev, &ev_ho).markdown());
    for c in &curves {
        println!("{}", c.sentence);
    }
    println!();
    print!("{sim_text}");
    println!(
        "{}",
        crate::identify::physics::fit::table(
            &ph.coefficients,
            &ph_model.display().to_string(),
            Some("zak110")
        )
    );
    println!(
        "models:  {} (paper's network), {} (state-space), {} (physics; its vehicle file {})\nreport:  {}\nfigures: {}\ndata:    {}\ntotal {:.1} s",
        model.display(),
        ss_model.display(),
        ph_model.display(),
        ph_opts.vehicle_out.display(),
        report_path.display(),
        figures.display(),
        data_dir.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
