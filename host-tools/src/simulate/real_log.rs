//! Logs that look like a real vehicle's, from the simulator: the properties
//! of pool logs of a small commercial ROV that real users bring, reproduced
//! on any vehicle (the tests use `bluerov2-heavy`), because real logs cannot
//! be committed.
//!
//! What makes such a log hard, and what this generator reproduces:
//! - **irregular sampling**: a motion-capture stream at about 6 Hz, the
//!   intervals bimodal at 0.1 and 0.2 s, with a few milliseconds of jitter,
//!   and time stamps in Unix-epoch seconds;
//! - **unitless commands**: the six `tau_*` columns are the pilot's stick
//!   deflections in [−1, 1] (τ = d·τ_max inside the plant), on every
//!   channel the vehicle actuates, small on roll and pitch as a pilot
//!   trims them; or ([`Commands::Keyboard`]) a keyboard pilot's steps of
//!   ±0.25, ±0.5 and ±0.75 (never ±1), held and released at once;
//! - **sensor noise** (the `--noise 1` levels) and a fixed **roll offset**
//!   of the attitude sensor;
//! - a **start in mid-command**: the log begins at the first non-neutral
//!   command while the vehicle is still at rest;
//! - optionally a **roll through ±π** (a pilot rolling the vehicle over),
//!   angles wrapped to (−π, π];
//! - **no current columns**.

use crate::data::sequences::wrap_angle;
use crate::error::Result;
use crate::simulate::excitation::rate_limit;
use dynamics::Vehicle;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The columns of a real-style log: no current.
pub const COLUMNS: [&str; 19] = [
    "t", "tau_x", "tau_y", "tau_z", "tau_k", "tau_m", "tau_n", "u", "v", "w", "p", "q", "r", "x",
    "y", "z", "phi", "theta", "psi",
];

/// Largest stick deflection per channel: most of the range on surge and
/// sway, less on heave and yaw, trim-sized on roll and pitch — how a pilot
/// flies a vehicle this weakly self-righting (larger heave-with-surge or
/// pitch commands flip it through θ = ±90° by the Munk moment).
pub const STICK_SCALE: [f64; 6] = [0.8, 0.8, 0.5, 0.04, 0.04, 0.3];

/// The autopilot's pilot gain under keyboard commands: the thrust a
/// logged translation or yaw command asks for, per unit of full thrust
/// (ArduSub scales the pilot's input by its gain setting). A roll or pitch
/// command is an attitude setpoint instead ([`KEYBOARD_ATTITUDE`]).
pub const KEYBOARD_GAIN: [f64; 6] = [0.3, 0.3, 0.25, 0.0, 0.0, 0.12];

/// Under keyboard commands, the roll and pitch setpoints of a full roll or
/// pitch command, rad (the stabiliser tracks them).
pub const KEYBOARD_ATTITUDE: f64 = 0.5;

/// Attitude-sensor roll offset added to every logged φ, rad.
pub const ROLL_OFFSET: f64 = 0.03;

/// How the pilot commands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Commands {
    /// Joystick sticks: levels anywhere in the channel's range, moved at a
    /// hand's rate.
    #[default]
    Sticks,
    /// A keyboard: steps of ±0.25, ±0.5 or ±0.75 of full scale (never ±1),
    /// at once.
    Keyboard,
}

/// What to generate.
#[derive(Clone, Copy, Debug)]
pub struct RealLogSpec {
    /// Simulated time of the log, s.
    pub duration: f64,
    /// Seed of the commands, the sampling and the noise.
    pub seed: u64,
    /// Whether the pilot rolls the vehicle over once (a roll through ±π).
    pub roll_over: bool,
    /// Time stamp of the first row (Unix-epoch seconds).
    pub t0: f64,
    /// How the pilot commands.
    pub commands: Commands,
    /// Log a row every this many seconds (a multiple of the control rate,
    /// 0.1 s) with a few ms of jitter; `None`: the bimodal 0.1/0.2 s of a
    /// motion-capture stream at about 6 Hz.
    pub log_dt: Option<f64>,
}

/// Control rate of the pilot's commands and of the plant's input, s.
const CONTROL_DT: f64 = 0.1;

/// One channel of operator-like commands in [−1, 1]: holds of 2–12 s at
/// random levels, about half of them idle, moved at a hand's rate (a
/// keyboard's: at once, to a quarter step). With `start` the first hold is
/// non-neutral.
fn channel(rng: &mut ChaCha8Rng, n: usize, start: bool, commands: Commands) -> Vec<f64> {
    let mut target = Vec::with_capacity(n);
    let mut first = true;
    while target.len() < n {
        let hold = rng.random_range(2.0..12.0);
        let idle = !(first && start) && rng.random_bool(0.55);
        let level = if idle {
            0.0
        } else {
            let mag: f64 = match commands {
                Commands::Sticks => rng.random_range(0.2..1.0),
                Commands::Keyboard => 0.25 * rng.random_range(1..=3) as f64,
            };
            if rng.random_bool(0.5) {
                mag
            } else {
                -mag
            }
        };
        first = false;
        let len = ((hold / CONTROL_DT).round() as usize).max(1);
        target.extend(std::iter::repeat_n(level, len));
    }
    target.truncate(n);
    match commands {
        // Rate-limited from centre: a non-neutral first hold is non-zero
        // at once.
        Commands::Sticks => rate_limit(&target, CONTROL_DT),
        Commands::Keyboard => target,
    }
}

/// Roll and pitch stabiliser of the pilot's autopilot (as ArduSub's
/// stabilise mode): stick units per rad and per rad/s.
const STABILISE: [(f64, f64); 2] = [(0.15, 0.07), (0.22, 0.10)];

/// Generates one real-style log of `vehicle`: rows in [`COLUMNS`] order.
///
/// The pilot flies in a stabilised mode: the logged roll and pitch commands
/// are the pilot's trim plus a PD stabiliser on the measured attitude (as
/// the commands of a real log are), so the vehicle stays upright except
/// when the pilot rolls it over (`roll_over`: the roll stabiliser is off
/// for 4.5 s of a firm roll command, then rights the vehicle the short way,
/// completing the roll through ±π).
pub fn generate(vehicle: &Vehicle, spec: &RealLogSpec) -> Result<Vec<Vec<f64>>> {
    if !(spec.duration.is_finite() && spec.duration >= 1.0 && spec.duration <= 1e6) {
        crate::error::bail!(
            "a real-style log lasts 1 s to 1e6 s (got {})",
            spec.duration
        );
    }
    // The logging interval in control steps (regular sampling).
    let every = match spec.log_dt {
        None => None,
        Some(dt) => {
            let k = (dt / CONTROL_DT).round();
            if !((1.0..=1e4).contains(&k) && (k * CONTROL_DT - dt).abs() < 1e-9 * dt.max(1.0)) {
                crate::error::bail!(
                    "--real-dt {dt}: a real-style log is sampled every multiple of the control step {CONTROL_DT} s, up to 1000 s"
                );
            }
            Some(k as usize)
        }
    };
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x5EA1_0000_0000_0017);
    let n = (spec.duration / CONTROL_DT).round() as usize + 1;
    let tau_max = vehicle.params().actuation.tau_max;
    // The pilot's sticks per actuated channel; surge starts the log in
    // mid-command.
    let mut sticks = vec![[0.0f64; 6]; n];
    for i in (0..6).filter(|&i| tau_max[i] > 0.0) {
        let d = channel(&mut rng, n, i == 0, spec.commands);
        let scale = match spec.commands {
            Commands::Sticks => STICK_SCALE[i],
            Commands::Keyboard => 1.0,
        };
        for k in 0..n {
            sticks[k][i] = d[k] * scale;
        }
    }
    let mut manual = vec![false; n];
    if spec.roll_over && tau_max[3] > 0.0 {
        let k0 = rng.random_range(n / 4..n / 2);
        // Other sticks centred from 3 s before: the pilot does one thing.
        for row in sticks.iter_mut().take((k0 + 45).min(n)).skip(k0 - 30) {
            for (i, v) in row.iter_mut().enumerate() {
                if i != 3 {
                    *v = 0.0;
                }
            }
        }
        for j in k0..(k0 + 45).min(n) {
            sticks[j][3] = (0.3f64).min(0.05 + 0.05 * (j - k0) as f64);
            manual[j] = true;
        }
    }
    let mut plant = dynamics::Plant::new(vehicle.clone());
    let mut rng_noise = ChaCha8Rng::seed_from_u64(spec.seed ^ 0x0000_5E45_0000_0002);
    let sub = (CONTROL_DT / dynamics::DEFAULT_DT).round().max(1.0) as usize;
    let h = CONTROL_DT / sub as f64;
    let mut rows = vec![];
    let mut next_logged = 0;
    for k in 0..n {
        // What the sensors see: the state plus noise and the roll offset.
        let s = plant.state;
        let mut meas = [0.0f64; 12];
        meas[..6].copy_from_slice(&s.nu);
        meas[6..].copy_from_slice(&s.eta);
        for (j, m) in meas.iter_mut().enumerate() {
            let z: f64 =
                rand_distr::Distribution::sample(&rand_distr::StandardNormal, &mut rng_noise);
            *m += crate::simulate::NOISE_STD[j] * z;
        }
        meas[9] = wrap_angle(meas[9] + ROLL_OFFSET);
        meas[11] = wrap_angle(meas[11]);
        // The command and the thrust it asks for. Sticks: the stick plus
        // the stabiliser on roll and pitch, logged as flown. Keyboard: the
        // pilot's keys as logged; the thrust their gain, and on roll and
        // pitch the stabiliser tracking the keys' attitude setpoints.
        let mut d = sticks[k];
        let mut tau = [0.0f64; 6];
        for (a, (kp, kd)) in STABILISE.iter().enumerate() {
            let angle = wrap_angle(meas[9 + a] - if a == 0 { ROLL_OFFSET } else { 0.0 });
            let manual_roll = manual[k] && a == 0;
            match spec.commands {
                Commands::Sticks if !manual_roll => d[3 + a] -= kp * angle + kd * meas[3 + a],
                Commands::Sticks => {}
                Commands::Keyboard if manual_roll => tau[3 + a] = d[3 + a],
                Commands::Keyboard => {
                    let target = KEYBOARD_ATTITUDE * d[3 + a];
                    tau[3 + a] = kp * wrap_angle(target - angle) - kd * meas[3 + a];
                }
            }
        }
        for (i, v) in d.iter_mut().enumerate() {
            *v = if tau_max[i] > 0.0 {
                v.clamp(-1.0, 1.0)
            } else {
                0.0
            };
        }
        for i in 0..6 {
            tau[i] = match spec.commands {
                Commands::Sticks => d[i],
                Commands::Keyboard if i == 3 || i == 4 => tau[i].clamp(-1.0, 1.0),
                Commands::Keyboard => d[i] * KEYBOARD_GAIN[i],
            } * tau_max[i];
        }
        if k == next_logged {
            let jitter = if k == 0 {
                0.0
            } else {
                rng.random_range(-0.003..0.003)
            };
            let mut row = Vec::with_capacity(COLUMNS.len());
            row.push(spec.t0 + k as f64 * CONTROL_DT + jitter);
            row.extend_from_slice(&d);
            row.extend_from_slice(&meas);
            rows.push(row);
            // Bimodal sampling: the next row 0.1 or 0.2 s later (or the
            // regular interval).
            next_logged += match every {
                Some(k) => k,
                None if rng.random_bool(0.35) => 1,
                None => 2,
            };
        }

        for _ in 0..sub {
            plant.step(&tau, &[0.0; 3], &[0.0; 3], h).map_err(|e| {
                crate::error::err!("real-style log at t = {:.1} s: {e}", k as f64 * CONTROL_DT)
            })?;
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn real_style_log_has_the_properties_of_a_real_one() {
        let v = Vehicle::new(dynamics::BLUEROV2_HEAVY).unwrap();
        let spec = RealLogSpec {
            duration: 120.0,
            seed: 3,
            roll_over: true,
            t0: 1.7e9,
            commands: Commands::Sticks,
            log_dt: None,
        };
        let rows = generate(&v, &spec).unwrap();
        assert_eq!(rows, generate(&v, &spec).unwrap(), "seeded");
        // Bimodal 0.1 / 0.2 s intervals with jitter, epoch stamps.
        let dts: Vec<f64> = rows.windows(2).map(|w| w[1][0] - w[0][0]).collect();
        let short = dts.iter().filter(|d| (**d - 0.1).abs() < 0.01).count();
        let long = dts.iter().filter(|d| (**d - 0.2).abs() < 0.01).count();
        assert_eq!(short + long, dts.len());
        assert!(short > dts.len() / 5 && long > dts.len() / 5);
        assert!(rows[0][0] >= 1.7e9);
        // Unitless commands on all six channels, a non-neutral start at rest.
        for i in 1..=6 {
            assert!(rows.iter().all(|r| r[i].abs() <= 1.0));
            assert!(rows.iter().any(|r| r[i] != 0.0), "channel {i}");
        }
        assert!(rows[0][1] != 0.0);
        assert!(rows[0][7..13].iter().all(|v| v.abs() < 0.05));
        // A roll through ±π: φ jumps by about 2π between two rows.
        assert!(rows.windows(2).any(|w| (w[1][16] - w[0][16]).abs() > 5.0));
        assert!(rows.iter().all(|r| r[16].abs() <= std::f64::consts::PI));
    }
}
