//! `rovnet simulate`: a [`SimulateConfig`] run, the vehicle driven by
//! replayed or generated commands, its log written.

use crate::data::{read_table, write_csv, ALL_COLUMNS};
use crate::error::{bail, Result};
use crate::progress::Progress;
use crate::simulate::excitation::{generate, Excitation};
use crate::simulate::{inputs_from_table, run, CurrentSpec, InputRow, SimConfig};
use dynamics::State;
use rovnet_io::outputs::{Out, Outputs};
use std::path::PathBuf;

/// A simulation's settings.
#[derive(Debug, Clone)]
pub struct SimulateConfig {
    /// A vehicle preset (zak110, bluerov2-heavy) or a TOML file.
    pub vehicle: String,
    /// What drives the vehicle.
    pub drive: Drive,
    /// Seed of the excitation, the current and the noise.
    pub seed: u64,
    /// RK4 step, s.
    pub dt: f64,
    /// The ocean current.
    pub current: CurrentSpec,
    /// Sensor noise level on the logged states (0 = none, 1 = typical).
    pub noise: f64,
    /// The vehicle's state at time 0.
    pub initial: State,
    /// With a replay: the physics model whose input map turns the
    /// commands into forces.
    pub input_map: Option<PathBuf>,
    /// Path of the CSV file the run's log is written to.
    pub out: PathBuf,
    /// Also a synthetic MAVLink telemetry log of the run.
    pub tlog: Option<PathBuf>,
    /// Also a synthetic DataFlash log of the run.
    pub bin: Option<PathBuf>,
}

/// What drives a simulated vehicle.
#[derive(Debug, Clone)]
pub enum Drive {
    /// τ replayed from a CSV file.
    Replay(PathBuf),
    /// τ generated for `duration` s, logged every `log_dt` s.
    Generate {
        /// The kind of commands.
        excitation: Excitation,
        /// How long the generated run lasts, s.
        duration: f64,
        /// Log interval (the control rate), s.
        log_dt: f64,
    },
    /// A log with a real vehicle's properties (its own stick commands).
    RealStyle {
        /// How long the generated run lasts, s.
        duration: f64,
        /// The pilot rolls the vehicle over once.
        roll_over: bool,
        /// How the pilot commands.
        commands: crate::simulate::real_log::Commands,
        /// Regular logging interval, s (`None`: bimodal 0.1/0.2 s).
        log_dt: Option<f64>,
    },
}

/// Writes the synthetic `.tlog` and `.BIN` of a run's rows, flown with the
/// motor PWM `pwm` (one per row).
fn export_logs(
    outs: &Outputs,
    logs: [Option<Out>; 2],
    rows: &[Vec<f64>],
    pwm: &[[u16; 8]],
    layout: &dynamics::thrusters::ThrusterLayout,
) -> Result<()> {
    use crate::import::export;
    let sim: Vec<export::SimRow> = rows
        .iter()
        .zip(pwm)
        .map(|(r, p)| export::SimRow {
            t: r[0],
            pwm: *p,
            nu: core::array::from_fn(|i| r[7 + i]),
            eta: core::array::from_fn(|i| r[13 + i]),
        })
        .collect();
    if let Some(o) = logs[0] {
        export::write(outs.path(o), &export::tlog(&sim, layout)?)?;
        let p = outs.given(o);
        eprintln!(
            "wrote the synthetic telemetry log {} ({} rows)",
            p.display(),
            sim.len()
        );
    }
    if let Some(o) = logs[1] {
        export::write(outs.path(o), &export::bin(&sim, layout)?)?;
        let p = outs.given(o);
        eprintln!(
            "wrote the synthetic DataFlash log {} ({} rows)",
            p.display(),
            sim.len()
        );
    }
    Ok(())
}

/// Runs a simulation and writes its log (committed once it is complete:
/// a failure or a stop leaves an earlier file as it was).
pub fn simulate(a: &SimulateConfig) -> Result<()> {
    let mut outs = Outputs::new();
    if let Drive::Replay(p) = &a.drive {
        outs.inputs("--inputs", [p]);
    }
    outs.inputs("--vehicle", [&a.vehicle]);
    let log = outs.csv("--out", &a.out)?;
    let tlog = a
        .tlog
        .as_ref()
        .map(|p| outs.file("--tlog", p))
        .transpose()?;
    let bin = a.bin.as_ref().map(|p| outs.file("--bin", p)).transpose()?;
    let shown = outs.given(log).to_path_buf();
    let vehicle = crate::simulate::vehicle::load(&a.vehicle)?;
    let layout = match (&a.tlog, &a.bin, vehicle.params().thrusters) {
        (None, None, _) => None,
        (_, _, Some(l)) => Some(l),
        _ => bail!(
            "--tlog/--bin: vehicle {} has no [thrusters] section to turn τ into motor PWM (see vehicles/bluerov2-heavy.toml)",
            a.vehicle
        ),
    };
    if layout.is_some() && matches!(a.drive, Drive::RealStyle { .. }) {
        bail!("--tlog/--bin export a run of τ in N and N·m: not with --log-style real (unitless commands)");
    }
    let inputs: Vec<InputRow> = match &a.drive {
        Drive::RealStyle {
            duration,
            roll_over,
            commands,
            log_dt,
        } => {
            let spec = crate::simulate::real_log::RealLogSpec {
                duration: *duration,
                seed: a.seed,
                roll_over: *roll_over,
                t0: 1.7e9 + 1000.0 * a.seed as f64,
                commands: *commands,
                log_dt: *log_dt,
            };
            let rows = crate::simulate::real_log::generate(&vehicle, &spec)?;
            write_csv(outs.path(log), &crate::simulate::real_log::COLUMNS, &rows)?;
            outs.commit()?;
            eprintln!(
                "simulated a real-style log of {} for {:.1} s: {} rows to {}",
                vehicle.params().name,
                duration,
                rows.len(),
                shown.display()
            );
            return Ok(());
        }
        Drive::Replay(path) => {
            let t = read_table(path)?;
            let mut rows = inputs_from_table(&t)?;
            if let Some(m) = &a.input_map {
                let (model, names) = crate::simulate::input_map::load(m)?;
                crate::simulate::input_map::apply(&model, &names, &mut rows)?;
            }
            if rows.iter().any(|r| r.current.is_some()) && !matches!(a.current, CurrentSpec::None) {
                bail!(
                    "{}: the file has current columns; drop --current/--current-gm",
                    path.display()
                );
            }
            rows
        }
        Drive::Generate {
            excitation,
            duration,
            log_dt,
        } => {
            let n = (duration / log_dt).round() as usize + 1;
            let tau_max = vehicle.params().actuation.tau_max;
            generate(*excitation, &tau_max, n, *log_dt, a.seed)
                .into_iter()
                .enumerate()
                .map(|(k, tau)| InputRow {
                    t: k as f64 * log_dt,
                    tau,
                    current: None,
                })
                .collect()
        }
    };
    // With a synthetic log to write, the vehicle flies what its thrusters
    // deliver for each commanded τ.
    let mut inputs = inputs;
    let mut pwm = vec![];
    if let Some(layout) = &layout {
        let tau_max = vehicle.params().actuation.tau_max;
        let mut scaled = 0;
        for row in &mut inputs {
            let (tau, _) = vehicle.saturate(&row.tau);
            let (p, got, s) = crate::import::export::realise(&tau, layout, &tau_max);
            row.tau = got;
            pwm.push(p);
            scaled += s as usize;
        }
        eprintln!(
            "flying the τ the thrusters deliver at {} V (whole-µs PWM); {scaled} of {} commands asked for more than the T200s give and were scaled down",
            layout.voltage,
            inputs.len()
        );
    }
    let cfg = SimConfig {
        dt: a.dt,
        current: a.current,
        noise: a.noise,
        seed: a.seed,
        initial: a.initial,
    };
    let start = std::time::Instant::now();
    let mut progress = Progress::new(inputs.len() as u64, "simulate");
    let out = run(&vehicle, &inputs, &cfg, &mut progress)?;
    let sim_time = start.elapsed();
    let (rows, steps, saturated) = (out.rows.len(), out.steps, out.saturated_steps);
    write_csv(outs.path(log), &ALL_COLUMNS, &out.rows)?;
    if let Some(layout) = layout {
        export_logs(&outs, [tlog, bin], &out.rows, &pwm, &layout)?;
    }
    drop(out);
    outs.commit()?;
    let span =
        inputs.last().map(|r| r.t).unwrap_or(0.0) - inputs.first().map(|r| r.t).unwrap_or(0.0);
    eprintln!(
        "simulated {} for {span:.1} s: {} RK4 steps in {:.3} s ({:.2} M steps/s), {} saturated; wrote {} rows to {} ({:.3} s total)",
        vehicle.params().name,
        steps,
        sim_time.as_secs_f64(),
        steps as f64 / sim_time.as_secs_f64().max(1e-9) / 1e6,
        saturated,
        rows,
        shown.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
