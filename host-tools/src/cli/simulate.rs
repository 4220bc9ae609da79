//! `rovnet simulate`: its arguments and their conversion into a
//! [`SimulateConfig`].

pub use crate::commands::simulate::{Drive, SimulateConfig};
use crate::error::{bail, flag_bail, Result};
use crate::simulate::excitation::Excitation;
use crate::simulate::CurrentSpec;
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
    /// With --inputs: the tau_* columns are commands (e.g. unitless stick
    /// deflections), turned into forces by the input map (and alignment)
    /// of this physics model (rovnet train --model physics), as the
    /// identified vehicle file it wrote needs.
    #[arg(long, value_name = "MODEL", requires = "inputs")]
    pub input_map: Option<PathBuf>,
    /// Generate τ: operator (joystick-like holds), multisine, prbs or steps.
    #[arg(long, value_enum, default_value = "operator")]
    pub excitation: Excitation,
    /// Length of a generated run, s.
    #[arg(long, default_value_t = 600.0)]
    pub duration: f64,
    /// Seed for the excitation, the current and the noise.
    #[arg(long, default_value_t = 1, value_parser = crate::cli::whole::<u64>)]
    pub seed: u64,
    /// RK4 step, s. Each input interval is cut into ceil(Δt/dt) equal steps.
    #[arg(long, default_value_t = dynamics::DEFAULT_DT)]
    pub dt: f64,
    /// Output interval of a generated run (the control rate), s.
    #[arg(long, default_value_t = 0.1)]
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
    #[arg(long, default_value_t = 0.0)]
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
    /// With --log-style real: how the pilot commands: `sticks` (a
    /// joystick, any level, moved at a hand's rate) or `keyboard` (steps
    /// of ±0.25, ±0.5, ±0.75, at once).
    #[arg(long, value_enum, default_value = "sticks")]
    pub commands: crate::simulate::real_log::Commands,
    /// With --log-style real: log a row every DT s (a multiple of 0.1 s,
    /// with a few ms of jitter) instead of the bimodal 0.1/0.2 s of a
    /// motion-capture stream.
    #[arg(long, value_name = "DT", allow_negative_numbers = true)]
    pub real_dt: Option<f64>,
    /// Output CSV (written atomically; `-`: standard output).
    #[arg(long, short)]
    pub out: PathBuf,
    /// Also write the run as the MAVLink telemetry log (.tlog) an ArduSub
    /// vehicle flying it would record: motor PWM, attitude, gyro rates, DVL
    /// position deltas, depth, and the frame's parameters; `rovnet import`
    /// reads it back. The vehicle (it needs a `[thrusters]` section) then
    /// flies the τ its thrusters deliver: each command's least-norm
    /// thrusts, scaled down together where a T200 cannot give them,
    /// through the inverse T200 map at the file's voltage and
    /// MOT_n_DIRECTION, in whole µs; the CSV records that τ.
    #[arg(long, value_name = "FILE")]
    pub tlog: Option<PathBuf>,
    /// Also write the run as a DataFlash log (.BIN), with the same content
    /// as --tlog.
    #[arg(long, value_name = "FILE")]
    pub bin: Option<PathBuf>,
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

impl SimulateArgs {
    /// The simulation these flags ask for, checked (the vehicle and a
    /// replayed file are read by the command).
    pub fn config(&self) -> Result<SimulateConfig> {
        let a = self;
        let drive = if a.log_style == LogStyle::Real {
            if a.inputs.is_some() || a.current.is_some() || a.current_gm.is_some() {
                flag_bail!("--log-style", "real generates its own commands in still water: drop --inputs, --current and --current-gm");
            }
            if !(a.duration > 0.0) || !a.duration.is_finite() {
                flag_bail!("--duration", "must be > 0 s (got {})", a.duration);
            }
            check_rows(a.duration, 0.1)?;
            Drive::RealStyle {
                duration: a.duration,
                roll_over: a.roll_over,
                commands: a.commands,
                log_dt: a.real_dt,
            }
        } else if a.roll_over || a.real_dt.is_some() || a.commands != Default::default() {
            bail!("--roll-over, --commands and --real-dt need --log-style real");
        } else if let Some(path) = &a.inputs {
            Drive::Replay(path.clone())
        } else {
            if !(a.duration > 0.0) || !a.duration.is_finite() {
                flag_bail!("--duration", "must be > 0 s (got {})", a.duration);
            }
            if !(a.log_dt > 0.0) || !a.log_dt.is_finite() {
                flag_bail!("--log-dt", "must be > 0 s (got {})", a.log_dt);
            }
            check_rows(a.duration, a.log_dt)?;
            if a.log_dt > a.duration {
                bail!(
                    "--log-dt {} s is longer than --duration {} s: the log would have one row",
                    a.log_dt,
                    a.duration
                );
            }
            Drive::Generate {
                excitation: a.excitation,
                duration: a.duration,
                log_dt: a.log_dt,
            }
        };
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
            flag_bail!("--noise", "must be >= 0 (got {})", a.noise);
        }
        Ok(SimulateConfig {
            vehicle: a.vehicle.clone(),
            drive,
            seed: a.seed,
            dt: a.dt,
            current: a.current_spec()?,
            noise: a.noise,
            initial,
            input_map: a.input_map.clone(),
            out: a.out.clone(),
            tlog: a.tlog.clone(),
            bin: a.bin.clone(),
        })
    }
}
