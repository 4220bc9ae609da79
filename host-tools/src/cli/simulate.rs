//! Arguments and driver of `rovnet simulate`.

use crate::data::{read_table, write_csv, ALL_COLUMNS};
use crate::error::{bail, Result};
use crate::progress::Progress;
use crate::simulate::excitation::{generate, Excitation};
use crate::simulate::{inputs_from_table, run, CurrentSpec, InputRow, SimConfig};
use dynamics::{current_ned, GaussMarkovParams, State};
use std::path::PathBuf;

/// Simulate a vehicle and write its states as CSV.
///
/// Drive it with inputs replayed from a CSV (`--inputs`) or generated
/// (`--excitation`). The plant runs RK4 at `--dt` (100 Hz); states are
/// written at the input rows (replay) or at the control rate `--log-dt`
/// (generated, 10 Hz).
///
/// Examples:
///
///   rovnet simulate --excitation operator --duration 600 --current 0.2,45 --out run.csv
///
///   rovnet simulate --vehicle my_rov.toml --inputs thrust_log.csv --out replay.csv
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct SimulateArgs {
    /// Vehicle: a preset (zak110, bluerov2-heavy) or a TOML file in the
    /// schema of vehicles/zak110.toml.
    #[arg(long, default_value = "zak110")]
    pub vehicle: String,
    /// Replay τ from this CSV: columns t and tau_x..tau_n (absent ones are
    /// 0), optionally current_n,current_e,current_d. τ is held from each row
    /// to the next; output row k is the state at t_k.
    #[arg(long, conflicts_with_all = ["excitation", "duration"])]
    pub inputs: Option<PathBuf>,
    /// Generate τ: operator (joystick-like holds), multisine, prbs or steps.
    #[arg(long, value_enum, default_value = "operator")]
    pub excitation: Excitation,
    /// Length of a generated run, s.
    #[arg(long, default_value_t = 600.0, allow_negative_numbers = true)]
    pub duration: f64,
    /// Seed for the excitation, the current and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// RK4 step, s. Each input interval is cut into ceil(Δt/dt) equal steps.
    #[arg(long, default_value_t = dynamics::DEFAULT_DT, allow_negative_numbers = true)]
    pub dt: f64,
    /// Output interval of a generated run (the control rate), s.
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub log_dt: f64,
    /// Constant current SPEED,DIRECTION_DEG: m/s, and the compass direction
    /// the water flows towards (0 = north, 90 = east).
    #[arg(
        long,
        value_name = "SPEED,DIR_DEG",
        conflicts_with = "current_gm",
        allow_hyphen_values = true
    )]
    pub current: Option<String>,
    /// Gauss–Markov current MEAN_SPEED,MEAN_DIR_DEG,SIGMA_SPEED,SIGMA_DIR_DEG,TIME_CONSTANT_S
    /// (e.g. 0.2,45,0.05,20,120); speed clamped to [0, 2·mean+3σ]. A sixth
    /// value SIGMA_VERTICAL (m/s) adds a zero-mean vertical component with
    /// the same time constant (a 3-D current).
    #[arg(
        long,
        value_name = "MEAN,DIR,SD,SD_DIR,T[,SD_VERT]",
        allow_hyphen_values = true
    )]
    pub current_gm: Option<String>,
    /// Sensor noise on the logged states (not on the dynamics): 0 = none,
    /// 1 = typical DVL/gyro/USBL/AHRS levels, 2 = twice that, ...
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub noise: f64,
    /// Initial state x,y,z,phi,theta,psi,u,v,w,p,q,r (SI, rad); default rest
    /// at the origin.
    #[arg(long, value_name = "ETA,NU", allow_hyphen_values = true)]
    pub initial: Option<String>,
    /// `sim` (every column at the control rate) or `real`: a log with the
    /// properties of a real vehicle's (bimodal 0.1/0.2 s sampling with
    /// jitter, epoch time stamps, unitless six-channel stick commands in
    /// [-1, 1], sensor noise, a roll offset, a start in mid-command at rest,
    /// no current columns). `real` generates its own commands: use it with
    /// --duration, --seed and optionally --roll-over, e.g. on
    /// --vehicle bluerov2-heavy.
    #[arg(long, value_enum, default_value = "sim")]
    pub log_style: LogStyle,
    /// With --log-style real: the pilot rolls the vehicle over once (a roll
    /// through ±π).
    #[arg(long)]
    pub roll_over: bool,
    /// Output CSV (written atomically).
    #[arg(long, short)]
    pub out: PathBuf,
}

/// Layout of the simulated log.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LogStyle {
    /// Every column at the control rate (`--log-dt`), τ in N and N·m.
    Sim,
    /// The properties of a real vehicle's log (see `--log-style`).
    Real,
}

fn numbers(s: &str, what: &str, n: usize) -> Result<Vec<f64>> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| {
            crate::error::err!("{what}: expected {n} comma-separated numbers, got {s:?}")
        })?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        bail!("{what}: expected {n} finite comma-separated numbers, got {s:?}");
    }
    Ok(v)
}

impl SimulateArgs {
    /// The current the arguments ask for.
    pub fn current_spec(&self) -> Result<CurrentSpec> {
        if let Some(c) = &self.current {
            let v = numbers(c, "--current", 2)?;
            if v[0] < 0.0 {
                bail!("--current: speed must be >= 0 (got {})", v[0]);
            }
            return Ok(CurrentSpec::Constant(current_ned(
                v[0],
                v[1].to_radians(),
                0.0,
            )));
        }
        if let Some(c) = &self.current_gm {
            let six = c.split(',').count() == 6;
            let v = numbers(c, "--current-gm", if six { 6 } else { 5 })?;
            if v.iter().enumerate().any(|(i, x)| i != 1 && *x < 0.0) || v[4] <= 0.0 {
                bail!("--current-gm: speeds and deviations must be >= 0 and the time constant > 0 (got {c:?})");
            }
            let p = GaussMarkovParams {
                mean_speed: v[0],
                mean_direction: v[1].to_radians(),
                sigma_speed: v[2],
                sigma_direction: v[3].to_radians(),
                time_constant: v[4],
                max_speed: 2.0 * v[0] + 3.0 * v[2],
            };
            return Ok(if six {
                CurrentSpec::GaussMarkov3D(p, v[5])
            } else {
                CurrentSpec::GaussMarkov(p)
            });
        }
        Ok(CurrentSpec::None)
    }
}

/// Most rows a simulated log may have (about 5 GB in memory): a longer
/// run is an error before anything is allocated.
pub const MAX_ROWS: f64 = 2e7;

/// An error unless `duration` at one row per `dt` fits in [`MAX_ROWS`].
fn check_rows(duration: f64, dt: f64) -> Result<()> {
    let rows = duration / dt;
    if rows > MAX_ROWS {
        bail!(
            "--duration {} s at one row per {} s is {:.3e} rows; the limit is {:.0e} rows (about 5 GB): simulate shorter runs or a larger --log-dt",
            crate::data::sequences::short(duration),
            crate::data::sequences::short(dt),
            rows,
            MAX_ROWS
        );
    }
    Ok(())
}

/// Runs `rovnet simulate`.
pub fn simulate(a: &SimulateArgs) -> Result<()> {
    crate::atomic::check_writable(&a.out)?;
    let vehicle = crate::simulate::vehicle::load(&a.vehicle)?;
    if a.log_style == LogStyle::Real {
        if a.inputs.is_some() || a.current.is_some() || a.current_gm.is_some() {
            bail!("--log-style real generates its own commands in still water: drop --inputs, --current and --current-gm");
        }
        if !(a.duration > 0.0) || !a.duration.is_finite() {
            bail!("--duration must be > 0 s (got {})", a.duration);
        }
        check_rows(a.duration, 0.1)?;
        let spec = crate::simulate::real_log::RealLogSpec {
            duration: a.duration,
            seed: a.seed,
            roll_over: a.roll_over,
            t0: 1.7e9 + 1000.0 * a.seed as f64,
        };
        let rows = crate::simulate::real_log::generate(&vehicle, &spec)?;
        write_csv(&a.out, &crate::simulate::real_log::COLUMNS, &rows)?;
        eprintln!(
            "simulated a real-style log of {} for {:.1} s: {} rows to {}",
            vehicle.params().name,
            a.duration,
            rows.len(),
            a.out.display()
        );
        return Ok(());
    }
    if a.roll_over {
        bail!("--roll-over needs --log-style real");
    }
    let current = a.current_spec()?;
    let initial = match &a.initial {
        None => State::default(),
        Some(s) => {
            let v = numbers(s, "--initial", 12)?;
            State {
                eta: core::array::from_fn(|i| v[i]),
                nu: core::array::from_fn(|i| v[6 + i]),
            }
        }
    };
    if !(a.noise >= 0.0) || !a.noise.is_finite() {
        bail!("--noise must be >= 0 (got {})", a.noise);
    }
    let inputs: Vec<InputRow> = match &a.inputs {
        Some(path) => {
            let t = read_table(path)?;
            let rows = inputs_from_table(&t)?;
            if rows.iter().any(|r| r.current.is_some()) && !matches!(current, CurrentSpec::None) {
                bail!(
                    "{}: the file has current columns; drop --current/--current-gm",
                    path.display()
                );
            }
            rows
        }
        None => {
            if !(a.duration > 0.0) || !a.duration.is_finite() {
                bail!("--duration must be > 0 s (got {})", a.duration);
            }
            if !(a.log_dt > 0.0) || !a.log_dt.is_finite() {
                bail!("--log-dt must be > 0 s (got {})", a.log_dt);
            }
            check_rows(a.duration, a.log_dt)?;
            if a.log_dt > a.duration {
                bail!(
                    "--log-dt {} s is longer than --duration {} s: the log would have one row",
                    a.log_dt,
                    a.duration
                );
            }
            let n = (a.duration / a.log_dt).round() as usize + 1;
            let tau_max = vehicle.params().actuation.tau_max;
            generate(a.excitation, &tau_max, n, a.log_dt, a.seed)
                .into_iter()
                .enumerate()
                .map(|(k, tau)| InputRow {
                    t: k as f64 * a.log_dt,
                    tau,
                    current: None,
                })
                .collect()
        }
    };
    let cfg = SimConfig {
        dt: a.dt,
        current,
        noise: a.noise,
        seed: a.seed,
        initial,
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
