//! `rovnet simulate`: a [`SimulateConfig`] run, the vehicle driven by
//! replayed or generated commands, its log written.

use crate::data::{read_table, write_csv, ALL_COLUMNS};
use crate::error::{bail, Result};
use crate::progress::Progress;
use crate::simulate::excitation::{generate, Excitation};
use crate::simulate::{inputs_from_table, run, CurrentSpec, InputRow, SimConfig};
use dynamics::State;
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
    /// Initial state.
    pub initial: State,
    /// Output CSV.
    pub out: PathBuf,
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
        /// Length, s.
        duration: f64,
        /// Log interval (the control rate), s.
        log_dt: f64,
    },
    /// A log with a real vehicle's properties (its own stick commands).
    RealStyle {
        /// Length, s.
        duration: f64,
        /// The pilot rolls the vehicle over once.
        roll_over: bool,
        /// How the pilot commands.
        commands: crate::simulate::real_log::Commands,
        /// Regular logging interval, s (`None`: bimodal 0.1/0.2 s).
        log_dt: Option<f64>,
    },
}

/// Runs a simulation and writes its log.
pub fn simulate(a: &SimulateConfig) -> Result<()> {
    crate::atomic::check_writable(&a.out)?;
    let vehicle = crate::simulate::vehicle::load(&a.vehicle)?;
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
            write_csv(&a.out, &crate::simulate::real_log::COLUMNS, &rows)?;
            eprintln!(
                "simulated a real-style log of {} for {:.1} s: {} rows to {}",
                vehicle.params().name,
                duration,
                rows.len(),
                a.out.display()
            );
            return Ok(());
        }
        Drive::Replay(path) => {
            let t = read_table(path)?;
            let rows = inputs_from_table(&t)?;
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
    write_csv(&a.out, &ALL_COLUMNS, &out.rows)?;
    let span =
        inputs.last().map(|r| r.t).unwrap_or(0.0) - inputs.first().map(|r| r.t).unwrap_or(0.0);
    eprintln!(
        "simulated {} for {span:.1} s: {} RK4 steps in {:.3} s ({:.2} M steps/s), {} saturated; wrote {} rows to {} ({:.3} s total)",
        vehicle.params().name,
        out.steps,
        sim_time.as_secs_f64(),
        out.steps as f64 / sim_time.as_secs_f64().max(1e-9) / 1e6,
        out.saturated_steps,
        out.rows.len(),
        a.out.display(),
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
