//! `rovnet-sim`: run the onboard controller against the simulated vehicle,
//! or its estimator beside an autopilot over MAVLink.

mod mavlink;
mod tlog;

use anyhow::{Context, Result};
use clap::Parser;
use rovnet_io::outputs::Outputs;
use rovnet_io::{out, outln};
use rovnet_scenario::scenario::Scenario;
use rovnet_scenario::sim::{format_summary, run, write_log, RunOptions, Scripted, StickSource};
use std::path::PathBuf;

/// rovnet-sim — the firmware's control loop on a desktop: `onboard::tick()`
/// at 10 Hz against the 6-DOF plant at 100 Hz, with DVL/AHRS/depth sensor
/// models and scripted DVL dropouts. Prints velocity and position errors of
/// the network-aided estimator against "hold the last DVL velocity" and
/// "assume zero velocity", and the time per tick.
///
/// With --mavlink and no scenario, the estimator runs beside an autopilot
/// (ArduSub) instead: the sensors and thruster outputs come from the link,
/// and the model-aided velocity goes back as VISION_SPEED_ESTIMATE (with a
/// covariance that grows through a DVL dropout), with a STATUSTEXT health
/// line every second. --replay feeds a .tlog through the same code.
///
/// Examples:
///
///   rovnet-sim firmware-sim/scenarios/lawnmower.toml --log run.csv
///
///   rovnet-sim --mavlink udpin:0.0.0.0:14551
///
///   rovnet-sim --replay dive.tlog --out estimate.tlog
#[derive(Debug, Parser)]
#[command(name = "rovnet-sim", version, verbatim_doc_comment)]
struct Cli {
    /// Scenario TOML (see firmware-sim/scenarios/); not with --mavlink or
    /// --replay.
    #[arg(required_unless_present_any = ["mavlink", "replay"], conflicts_with_all = ["mavlink", "replay"])]
    scenario: Option<PathBuf>,
    /// Model file (overrides the scenario's `model`; with --mavlink or
    /// --replay the default is the shipped BlueROV2 Heavy state-space
    /// model, firmware-sim/models/bluerov2_heavy_ss.rvnt).
    #[arg(long)]
    model: Option<PathBuf>,
    /// The MAVLink link, as MAVProxy names it: udpin:HOST:PORT (listen,
    /// answer the last sender), udpout:HOST:PORT (send there), or a serial
    /// port DEVICE:BAUD, e.g. /dev/ttyUSB0:57600.
    #[arg(long, value_name = "ADDRESS")]
    mavlink: Option<mavlink::Address>,
    /// Feed the frames of this MAVLink telemetry log (.tlog) through the
    /// estimator, as fast as it goes, instead of a live link.
    #[arg(long, value_name = "FILE.tlog", conflicts_with = "mavlink")]
    replay: Option<PathBuf>,
    /// With --replay: write the estimator's frames (VISION_SPEED_ESTIMATE,
    /// STATUSTEXT, HEARTBEAT) to this .tlog.
    #[arg(long, requires = "replay")]
    out: Option<PathBuf>,
    /// The vehicle's thruster frame (ArduSub FRAME_CONFIG), for turning
    /// SERVO_OUTPUT_RAW into forces.
    #[arg(long, value_enum, default_value = "vectored-6dof")]
    frame: mavlink::FrameKind,
    /// The estimator's MAVLink system id (a companion shares the
    /// autopilot's).
    #[arg(long, default_value_t = 1)]
    sysid: u8,
    /// Its component id (197: MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY).
    #[arg(long, default_value_t = 197)]
    compid: u8,
    /// Send the estimate only while the DVL is stale (default: every tick).
    #[arg(long)]
    dropout_only: bool,
    /// Write the per-tick log (truth, sensors, estimate, τ, flags) as CSV
    /// (`-`: standard output; the summary then goes to stderr).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Pace the loop to the wall clock (default: as fast as possible).
    #[arg(long)]
    realtime: bool,
    /// Read the sticks from a gamepad (build with --features joystick;
    /// needs libudev-dev): left stick = surge/yaw, right stick = heave.
    #[arg(long)]
    joystick: bool,
    /// Override the scenario's seed.
    #[arg(long, allow_negative_numbers = true, value_parser = whole)]
    seed: Option<u64>,
    /// Run without model aiding when the model file does not load or does
    /// not fit the controller (default: that is an error, exit 1).
    #[arg(long)]
    allow_no_model: bool,
}

#[cfg(feature = "joystick")]
struct Pad(gilrs::Gilrs);
#[cfg(feature = "joystick")]
impl StickSource for Pad {
    fn sticks(&mut self, _t: f64) -> [f64; 3] {
        while self.0.next_event().is_some() {}
        let Some((_, g)) = self.0.gamepads().next() else {
            return [0.0; 3];
        };
        let a = |ax| g.axis_data(ax).map(|d| d.value() as f64).unwrap_or(0.0);
        [
            a(gilrs::Axis::LeftStickY),
            -a(gilrs::Axis::RightStickY),
            a(gilrs::Axis::LeftStickX),
        ]
    }
}

/// The shipped model `--mavlink` and `--replay` fly by default.
const HEAVY_MODEL: &[u8] = include_bytes!("../models/bluerov2_heavy_ss.rvnt");

fn link_(cli: &Cli) -> Result<()> {
    let model = match &cli.model {
        Some(p) => rovnet_io::read::read_limited(p, dynnet::model::MAX_FILE_BYTES as u64, "model")?,
        None => HEAVY_MODEL.to_vec(),
    };
    let o = mavlink::Options {
        model,
        frame: cli.frame,
        config: mavlink::Options::config(cli.sysid, cli.compid, cli.dropout_only),
    };
    if let Some(path) = &cli.replay {
        // The output replaces neither the log it replays nor the model.
        let mut outs = Outputs::new();
        outs.inputs("--replay", [path]);
        outs.inputs("--model", &cli.model);
        let written = cli.out.as_ref().map(|p| outs.file("--out", p)).transpose()?;
        let r = mavlink::replay(&mavlink::read_tlog(path)?, &o)
            .with_context(|| format!("{}", path.display()))?;
        if let Some(w) = written {
            std::fs::write(outs.path(w), &r.tlog)
                .with_context(|| format!("cannot write {}", outs.given(w).display()))?;
            let shown = outs.given(w).to_path_buf();
            outs.commit()?;
            outln!("wrote {} ({} bytes)", shown.display(), r.tlog.len());
        }
        out!("{}", mavlink::summary(&r));
        return Ok(());
    }
    let addr = cli.mavlink.as_ref().expect("--mavlink or --replay");
    mavlink::serve(addr, &o)
}

/// `--seed`'s value: a whole number, with a message that says so.
fn whole(s: &str) -> std::result::Result<u64, String> {
    s.trim()
        .parse()
        .map_err(|_| format!("must be a whole number ≥ 0 (got {s})"))
}

/// The controller's tick against a model's sample time, as `rovnet
/// evaluate` compares data and model: within 1e-4 of each other.
fn rate_mismatch(sample_time: f32) -> Option<String> {
    let dt = rovnet_scenario::sim::DT;
    let st = sample_time as f64;
    ((st - dt).abs() > 1e-4 * dt).then(|| {
        format!(
            "the model's sample time is {sample_time} s, the controller ticks every {dt} s: it would predict at the wrong rate (train it on data sampled at {dt} s)"
        )
    })
}

fn main_() -> Result<()> {
    let cli = Cli::parse();
    rovnet_io::signals::install();
    if cli.mavlink.is_some() || cli.replay.is_some() {
        return link_(&cli);
    }
    let scenario = cli.scenario.as_ref().expect("clap requires a scenario");
    // Every input and output before the run: the log replaces none of
    // them, and is written only when the run has finished.
    let mut outs = Outputs::new();
    outs.inputs("the scenario", [scenario]);
    outs.inputs("--model", &cli.model);
    let mut sc = Scenario::load(scenario)?;
    if let Some(s) = cli.seed {
        sc.seed = s;
    }
    let model_path = cli
        .model
        .clone()
        .or_else(|| sc.model.as_ref().map(|m| sc.base.join(m)));
    outs.inputs("the scenario's model", &model_path);
    outs.inputs("the scenario's vehicle", sc.vehicle_file());
    let log = cli.log.as_ref().map(|l| outs.csv("--log", l)).transpose()?;
    let mut model = match &model_path {
        Some(p) => rovnet_io::read::read_limited(p, dynnet::model::MAX_FILE_BYTES as u64, "model")?,
        None => vec![],
    };
    if let Some(p) = &model_path {
        let check = match dynnet::McuModel::load(&model) {
            Err(e) => Err(e.to_string()),
            Ok(m) if rate_mismatch(m.meta().sample_time).is_some() => {
                Err(rate_mismatch(m.meta().sample_time).unwrap_or_default())
            }
            Ok(m)
                if !(m.meta().inputs_are(&onboard::MODEL_INPUTS)
                    && m.meta().outputs_are(&onboard::MODEL_OUTPUTS)) =>
            {
                let names = |c: &dynnet::model::Channels<'_>| {
                    c.iter().map(|c| c.name).collect::<Vec<_>>().join(",")
                };
                Err(format!(
                    "the model maps {} to {}; the controller needs {} to {}",
                    names(&m.meta().inputs),
                    names(&m.meta().outputs),
                    onboard::MODEL_INPUTS.join(","),
                    onboard::MODEL_OUTPUTS.join(",")
                ))
            }
            Ok(_) => Ok(()),
        };
        if let Err(e) = check {
            if !cli.allow_no_model {
                anyhow::bail!(
                    "{}: {e} (--allow-no-model runs without model aiding)",
                    p.display()
                );
            }
            eprintln!(
                "warning: {}: {e}; the controller runs without model aiding (flag MODEL_INVALID)",
                p.display()
            );
            // Never a model at the wrong rate.
            model.clear();
        }
    }
    let mut scripted = Scripted(&sc);
    #[cfg(feature = "joystick")]
    let mut pad;
    let sticks: &mut dyn StickSource = if cli.joystick {
        #[cfg(feature = "joystick")]
        {
            pad = Pad(gilrs::Gilrs::new().map_err(|e| anyhow::anyhow!("gamepad: {e}"))?);
            &mut pad
        }
        #[cfg(not(feature = "joystick"))]
        anyhow::bail!("this rovnet-sim was built without gamepad support: cargo build --release -p firmware-sim --features joystick (needs libudev-dev)");
    } else {
        &mut scripted
    };
    let opts = RunOptions {
        realtime: cli.realtime || cli.joystick,
        faults: vec![],
    };
    let (rows, summary) = run(&sc, &model, sticks, &opts)?;
    let summary = format_summary(&sc.name, &summary);
    match log {
        Some(l) => {
            write_log(outs.path(l), &rows)?;
            let shown = outs.given(l).to_path_buf();
            // A log to standard output sends what follows to stderr.
            outs.commit()?;
            outln!("log: {} ({} rows)", shown.display(), rows.len());
            out!("{summary}");
        }
        None => out!("{summary}"),
    }
    Ok(())
}

fn main() {
    // A print to a closed pipe ends the process quietly, not in a panic.
    rovnet_io::pipe::install();
    if let Err(e) = main_() {
        let broken = |c: &(dyn std::error::Error + 'static)| {
            c.downcast_ref::<rovnet_io::atomic::WriteError>()
                .is_some_and(|w| w.is_broken_pipe())
                || c.downcast_ref::<std::io::Error>()
                    .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
        };
        if e.chain().any(broken) {
            rovnet_io::pipe::broken();
        }
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
