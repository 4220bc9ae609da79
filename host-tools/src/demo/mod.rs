//! `rovnet demo`: the whole job on the built-in vehicle, end to end:
//! simulated logs, the four model kinds trained (the hybrid last), scored on test manoeuvres of
//! the training families and on a held-out family in a held-out current,
//! a data-sufficiency check, the firmware in the loop, and the report
//! (the logs simulated in its `data` module, the page assembled in its
//! `page` module), all committed together into the output directory.

mod data;
mod page;
mod stop;

use crate::data::sequences::{load_sequences, CurrentMode};
use crate::error::{Context, Result};
use crate::evaluate::{ArxBaseline, EvalConfig};
use crate::identify::fit::*;
use crate::identify::recipe::{Attitude, Recipe};
use crate::identify::sufficiency::{arx_val_fit, val_fit};
use data::{simulate_all, Files};
use page::{demo_page, in_family_vs_held_out};
use rovnet_io::outputs::Outputs;
use rovnet_io::{out, outln};
use std::path::{Path, PathBuf};
use stop::stopped;

/// What `rovnet demo` is asked for.
#[derive(Debug, Clone)]
pub struct DemoConfig {
    /// The directory the demo writes its files and report into.
    pub out: PathBuf,
    /// A short run (small data, few iterations) for tests and a first look.
    pub quick: bool,
}

/// Runs `rovnet demo`: everything is staged in its output directory and
/// committed together at the end; Ctrl-C stops it at the end of the
/// current stage (training: after the current iteration), keeps what is
/// complete and writes no report.
pub fn demo(a: &DemoConfig) -> Result<()> {
    let start = std::time::Instant::now();
    let _stop = rovnet_io::signals::graceful(
        "stopping at the end of this stage: what is complete is kept, no report is written",
    );
    let mut outs = Outputs::new();
    let root = outs.dir("--out", &a.out)?;
    // Staged: the demo reads back what it wrote from here.
    let dir = outs.path(root).to_path_buf();
    let data_dir = dir.join("data");
    std::fs::create_dir_all(&data_dir)
        .with_context(|| format!("cannot create {}", data_dir.display()))?;
    let Files { tr, va, te, ho } = simulate_all(&data_dir, a.quick, |path, line| {
        eprintln!(
            "[{:5.1} s] {line} -> {}",
            start.elapsed().as_secs_f64(),
            outs.shown(path).display()
        )
    })?;
    let inputs: Vec<String> = ["tau_x", "tau_z", "tau_n"].map(String::from).to_vec();
    let outputs: Vec<String> = ["u", "v", "w", "p", "q", "r"].map(String::from).to_vec();
    let mode = CurrentMode::Relative;
    let (train_seqs, dt) = load_sequences(&tr, &inputs, &outputs, mode, None)?;
    let (val_seqs, _) = load_sequences(&va, &inputs, &outputs, mode, None)?;
    let net = Recipe {
        iters: if a.quick { 15 } else { 400 },
        patience: 60,
        ..Recipe::network()
    };
    if rovnet_io::signals::stopped() {
        return stopped(outs, &dir, &a.out, "after simulating the data");
    }
    let model = dir.join("model.rvnt");
    let meta = serde_json::json!({"demo": true, "vehicle": "zak110", "current": "relative", "quick": a.quick});
    let signals = Signals {
        units: vec![],
        current: dynnet::CurrentUse::Relative,
    };
    // ARX on all the training data, for the data-sufficiency curve below
    // (before the network's training takes the sequences).
    let arx_full = arx_val_fit(&train_seqs, &val_seqs, None);
    // Every model of the demo through the one fit path, on the same files.
    let job = |recipe: &'_ Recipe,
               out: &'_ Path,
               metadata: serde_json::Value,
               physics: Option<&'_ crate::identify::physics::fit::PhysicsOptions>,
               residual: Option<&'_ Recipe>,
               loaded: Option<Loaded>| {
        fit(Job {
            recipe,
            inputs: &inputs,
            outputs: &outputs,
            current: mode,
            resample: None,
            train: &tr,
            val: &va,
            loaded,
            out,
            signals: &signals,
            metadata,
            // The state-space recipe: Euler angles (zak110 stays near
            // level), the 6 s → 30 s → whole-sequence window schedule.
            attitude: Attitude::Euler,
            windows: &[6.0, 30.0, 0.0],
            physics,
            residual,
        })
    };
    let loaded = Loaded {
        train: train_seqs,
        val: val_seqs,
        dt,
    };
    let o = job(&net, &model, meta, None, None, Some(loaded))?;
    let record = |p: &Path| -> Result<serde_json::Value> {
        Ok(crate::commands::train::model_record(
            &outs.shown(p),
            &std::fs::read(p)?,
        ))
    };
    let training = serde_json::json!({"training": o.training, "model": record(&model)?});
    let train_json = dir.join("training.json");
    crate::atomic::write_bytes(
        &train_json,
        serde_json::to_string_pretty(&training)?.as_bytes(),
    )?;
    if o.training.interrupted || rovnet_io::signals::stopped() {
        return stopped(
            outs,
            &dir,
            &a.out,
            "while training the network (model.rvnt holds the best so far)",
        );
    }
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
    let ss_model = dir.join("ss_model.rvnt");
    let ss_report = job(
        &ss_net,
        &ss_model,
        serde_json::json!({"demo": true, "vehicle": "zak110", "quick": a.quick}),
        None,
        None,
        None,
    )?
    .training;
    crate::atomic::write_bytes(
        &ss_model.with_extension("json"),
        serde_json::to_string_pretty(
            &serde_json::json!({"training": ss_report, "model": record(&ss_model)?}),
        )?
        .as_bytes(),
    )?;
    if ss_report.interrupted || rovnet_io::signals::stopped() {
        return stopped(
            outs,
            &dir,
            &a.out,
            "while training the state-space model (ss_model.rvnt holds the best so far)",
        );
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
    let ph_model = dir.join("physics_model.rvnt");
    let ph_opts = crate::identify::physics::fit::PhysicsOptions {
        windows: vec![6.0, 30.0, 0.0],
        substeps: 1,
        mass: None,
        true_vehicle: Some(("zak110".into(), dynamics::ZAK110)),
        vehicle_out: dir.join("physics_vehicle.toml"),
        // The files where the demo leaves them, not where it stages them.
        provenance: Some(format!(
            "rovnet demo from {}",
            tr.iter()
                .map(|p| outs.shown(p).display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        )),
    };
    let ph = job(
        &ph_net,
        &ph_model,
        serde_json::json!({"demo": true, "vehicle": "zak110", "quick": a.quick}),
        Some(&ph_opts),
        None,
        None,
    )?
    .physics
    .ok_or_else(|| crate::error::err!("internal error: a physics fit without its report"))?;
    let ph_json = serde_json::json!({"training": ph.training, "physics": {
        "start": ph.start, "coefficients": ph.coefficients, "warnings": ph.warnings,
        "vehicle_file": ph.vehicle_file.as_ref().map(|_| a.out.join("physics_vehicle.toml")),
        "vehicle_note": ph.vehicle_note,
    }});
    crate::atomic::write_bytes(
        &ph_model.with_extension("json"),
        serde_json::to_string_pretty(&ph_json)?.as_bytes(),
    )?;
    if ph.training.interrupted || rovnet_io::signals::stopped() {
        return stopped(
            outs,
            &dir,
            &a.out,
            "while training the physics model (physics_model.rvnt holds the best so far)",
        );
    }
    // The fourth model: the physics model plus a state-space residual on
    // what it leaves (its physics part trained as above, again: the
    // hybrid's training is `rovnet train --model hybrid`'s).
    eprintln!(
        "[{:5.1} s] training the hybrid (physics model + state-space residual)",
        start.elapsed().as_secs_f64()
    );
    let hy_model = dir.join("hybrid_model.rvnt");
    let hy_res = Recipe {
        iters: if a.quick { 8 } else { 300 },
        ..crate::identify::hybrid::fit::residual_recipe(&ph_net)
    };
    let hy_opts = crate::identify::physics::fit::PhysicsOptions {
        vehicle_out: dir.join("hybrid_vehicle.toml"),
        ..ph_opts.clone()
    };
    let hy_fit = job(
        &Recipe {
            family: crate::identify::recipe::ModelFamily::Hybrid,
            ..ph_net.clone()
        },
        &hy_model,
        serde_json::json!({"demo": true, "vehicle": "zak110", "quick": a.quick}),
        Some(&hy_opts),
        Some(&hy_res),
        None,
    )?;
    let hy = hy_fit
        .hybrid
        .ok_or_else(|| crate::error::err!("internal error: a hybrid fit without its report"))?;
    let hy_ph = hy_fit.training;
    let hy_json = serde_json::json!({"training": hy_ph, "hybrid": hy});
    crate::atomic::write_bytes(
        &hy_model.with_extension("json"),
        serde_json::to_string_pretty(&hy_json)?.as_bytes(),
    )?;
    if hy_ph.interrupted || rovnet_io::signals::stopped() {
        return stopped(
            outs,
            &dir,
            &a.out,
            "while training the hybrid (hybrid_model.rvnt holds the best so far)",
        );
    }
    eprintln!(
        "[{:5.1} s] evaluating the four models and ARX on the test manoeuvres (free run, 10 s and 60 s horizons, the horizon curve, 30-min boundedness), drawing figures",
        start.elapsed().as_secs_f64()
    );
    let figures = dir.join("figures");
    let eval_args = EvalConfig {
        arx: Some(ArxBaseline {
            data: tr.clone(),
            val: va.clone(),
            orders: None,
        }),
        plots: Some(figures.clone()),
        train_report: Some(train_json.clone()),
        ..EvalConfig::new(
            vec![
                model.clone(),
                ss_model.clone(),
                ph_model.clone(),
                hy_model.clone(),
            ],
            te.clone(),
        )
    };
    // Each evaluation's figures are committed into the staged run.
    let evaluate = |args: &EvalConfig| -> Result<crate::evaluate::Evaluation> {
        let mut o = Outputs::new();
        let ev = crate::commands::evaluate::run(args, &mut o)?;
        o.commit()?;
        Ok(ev)
    };
    let ev = evaluate(&eval_args)?;
    if rovnet_io::signals::stopped() {
        return stopped(outs, &dir, &a.out, "while evaluating the models");
    }
    eprintln!(
        "[{:5.1} s] evaluating on the held-out manoeuvres (a survey pattern in a 3-D current)",
        start.elapsed().as_secs_f64()
    );
    let ho_args = EvalConfig {
        data: ho.clone(),
        plots: Some(figures.join("heldout")),
        ..eval_args.clone()
    };
    let ev_ho = evaluate(&ho_args)?;
    if rovnet_io::signals::stopped() {
        return stopped(outs, &dir, &a.out, "while evaluating the models");
    }
    // How much data the models need: the same recipes on 25 % and 50 % of
    // each training file, scored on the validation file.
    eprintln!(
        "[{:5.1} s] data sufficiency: the three recipes again on 25 % and 50 % of the training data",
        start.elapsed().as_secs_f64()
    );
    let run = crate::identify::sufficiency::Run {
        train: &tr,
        val: &va,
        inputs: &inputs,
        outputs: &outputs,
        current: mode,
        sampling: None,
        attitude: Attitude::Euler,
        windows: &[6.0, 30.0, 0.0],
        signals: &signals,
        dt,
        arx_orders: None,
        physics: Some(&ph_opts),
    };
    let models = [
        (net.clone(), val_fit(&model, &va, mode, None)?),
        (ss_net.clone(), val_fit(&ss_model, &va, mode, None)?),
        (ph_net.clone(), val_fit(&ph_model, &va, mode, None)?),
    ];
    // (The hybrid's sufficiency is its physics part's: not run again.)
    let curves = match run.measure(&models, Some(arx_full)) {
        Err(e) if e.interrupted().is_some() => {
            return stopped(outs, &dir, &a.out, "in the data-sufficiency runs")
        }
        r => r?,
    };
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
    // sim_lawnmower_physics.csv (physics), sim_lawnmower_hybrid.csv
    // (hybrid).
    let mut sims = vec![];
    let mut sim_text = String::new();
    for (path, log) in [
        (&model, "sim_lawnmower.csv"),
        (&ss_model, "sim_lawnmower_ss.csv"),
        (&ph_model, "sim_lawnmower_physics.csv"),
        (&hy_model, "sim_lawnmower_hybrid.csv"),
    ] {
        if rovnet_io::signals::stopped() {
            return stopped(outs, &dir, &a.out, "in the firmware-in-the-loop runs");
        }
        let bytes = crate::evaluate::read_model_file(path)?;
        let (rows, sim) = rovnet_scenario::sim::run(
            &sc,
            &bytes,
            &mut rovnet_scenario::sim::Scripted(&sc),
            &Default::default(),
        )?;
        rovnet_scenario::sim::write_log(&dir.join(log), &rows)?;
        sim_text += &rovnet_scenario::sim::format_summary(&sc.name, &sim);
        sim_text += &format!("log: {log}\n\n");
        sims.push(sim);
    }
    if rovnet_io::signals::stopped() {
        return stopped(outs, &dir, &a.out, "before writing the report");
    }
    // The report as the user will find it: paths where the commit puts them.
    let (mut ev, mut ev_ho) = (ev, ev_ho);
    ev.map_paths(|p| outs.shown(p));
    ev_ho.map_paths(|p| outs.shown(p));
    let suff_fig = suff_fig.map(|f| crate::report::FigureFile {
        png: outs.shown(&f.png),
        svg: outs.shown(&f.svg),
        ..f
    });
    let loaded: Vec<_> = eval_args
        .models
        .iter()
        .map(|p| crate::evaluate::load_model(p))
        .collect::<Result<_>>()?;
    let shown_args = EvalConfig {
        models: eval_args.models.iter().map(|p| outs.shown(p)).collect(),
        data: eval_args.data.iter().map(|p| outs.shown(p)).collect(),
        ..eval_args.clone()
    };
    let report_path = a.out.join("report.html");
    let page = demo_page(
        &report_path,
        &shown_args,
        &loaded,
        &ev,
        &ev_ho,
        &curves,
        suff_fig.as_ref(),
        &sc.name,
        &sim_text,
    )?;
    page.write(&dir.join("report.html"))?;
    let json = serde_json::json!({
        "training": {"network": o.training, "statespace": ss_report, "physics": ph_json, "hybrid": hy_json},
        "test": ev,
        "heldout": ev_ho,
        "sufficiency": curves,
        "firmware_sim": sims,
    });
    crate::atomic::write_bytes(
        &dir.join("report.json"),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    outs.commit()?;
    let (model, ss_model, ph_model, hy_model, ph_vehicle, figures, data_dir) = (
        a.out.join("model.rvnt"),
        a.out.join("ss_model.rvnt"),
        a.out.join("physics_model.rvnt"),
        a.out.join("hybrid_model.rvnt"),
        a.out.join("physics_vehicle.toml"),
        a.out.join("figures"),
        a.out.join("data"),
    );
    outln!("\n{}", crate::report::table(&ev));
    outln!("{}", in_family_vs_held_out(&ev, &ev_ho).markdown());
    for c in &curves {
        outln!("{}", c.sentence);
    }
    outln!();
    out!("{sim_text}");
    outln!(
        "{}",
        crate::report::coefficient_table(
            &ph.coefficients,
            &ph_model.display().to_string(),
            Some("zak110")
        )
        .markdown()
    );
    outln!(
        "models:  {} (paper's network), {} (state-space), {} (physics; its vehicle file {}), {} ({})\nreport:  {}\nfigures: {}\ndata:    {}\ntotal {:.1} s",
        model.display(),
        ss_model.display(),
        ph_model.display(),
        ph_vehicle.display(),
        hy_model.display(),
        hy.verdict,
        report_path.display(),
        figures.display(),
        data_dir.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
