//! The simulator: the plant driven by replayed or generated inputs
//! (what `rovnet simulate` and the demo run).
//!
//! One engine serves both: a table of input rows `(t_k, τ_k, current_k)`;
//! τ and the current are held from row k to row k+1, the interval is
//! sub-stepped with `ceil(Δt/dt)` equal RK4 steps, and output row k is the
//! state at `t_k`. A generated run builds that table at the control rate and
//! runs the same engine, so replaying its CSV gives the same states.

pub mod excitation;
pub mod input_map;
pub mod real_log;
pub use crate::vehicle;

use crate::data::ALL_COLUMNS;
use crate::error::{bail, flag_bail, Result};
use crate::progress::Progress;
use dynamics::{GaussMarkov, GaussMarkovParams, Plant, State, Vehicle};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// One input sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InputRow {
    /// Time of the sample, s from the start.
    pub t: f64,
    /// Commanded τ (saturated by the plant).
    pub tau: [f64; 6],
    /// NED current over the following interval, if the input gives it.
    pub current: Option<[f64; 3]>,
}

/// Where the current comes from when the inputs do not give it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CurrentSpec {
    /// Still water: no current.
    None,
    /// Constant NED velocity.
    Constant([f64; 3]),
    /// Gauss–Markov speed and direction (seeded).
    GaussMarkov(GaussMarkovParams),
    /// Gauss–Markov speed and direction with a vertical component: a
    /// zero-mean first-order Gauss–Markov process of this standard
    /// deviation, m/s, with the same time constant (a 3-D current).
    GaussMarkov3D(GaussMarkovParams, f64),
}

/// Standard deviations of the sensor noise added to the logged states at
/// `--noise 1` (the dynamics never see it): DVL-class velocity, gyro rates,
/// USBL-class position, pressure depth, AHRS angles.
pub const NOISE_STD: [f64; 12] = [
    0.01, 0.01, 0.01, 0.002, 0.002, 0.002, // u v w p q r
    0.05, 0.05, 0.02, 0.003, 0.003, 0.005, // x y z φ θ ψ
];

/// How to run.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// RK4 step, s.
    pub dt: f64,
    /// Current when the inputs have none.
    pub current: CurrentSpec,
    /// Noise scale (0 = exact states).
    pub noise: f64,
    /// Seed for the current and the noise.
    pub seed: u64,
    /// The plant's state at time 0 (position, attitude, velocities).
    pub initial: State,
}

/// What a run produced.
#[derive(Clone, Debug)]
pub struct SimOutput {
    /// One row per input row, columns [`ALL_COLUMNS`].
    pub rows: Vec<Vec<f64>>,
    /// RK4 steps taken.
    pub steps: u64,
    /// Steps whose commanded τ was saturated.
    pub saturated_steps: u64,
}

/// Most RK4 steps of one run: the longest generated log (2·10⁷ rows) at
/// the default step, 10 per row (minutes of work).
pub const MAX_STEPS: f64 = 2e8;
/// Most RK4 steps between two input rows (10,000 s at the default step):
/// a longer time jump in a replayed log is an error, not hours of holding
/// one command.
pub const MAX_INTERVAL_STEPS: f64 = 1e6;

/// The RK4 steps the interval from `a` to `b` takes at `dt`.
fn interval_steps(a: f64, b: f64, dt: f64) -> f64 {
    ((b - a) / dt - 1e-9).ceil().max(1.0)
}

/// An error, before any step, when the run at `dt` would take more than
/// [`MAX_STEPS`] steps or an interval more than [`MAX_INTERVAL_STEPS`].
fn check_steps(inputs: &[InputRow], dt: f64) -> Result<()> {
    let mut total = 0.0;
    for w in inputs.windows(2) {
        let n = interval_steps(w[0].t, w[1].t, dt);
        if n > MAX_INTERVAL_STEPS {
            bail!(
                "the input interval from t = {} s to {} s is {n:.3e} RK4 steps at --dt {} s; the limit is {MAX_INTERVAL_STEPS:.0e} steps between two rows (a time jump in the inputs, or a --dt too small)",
                w[0].t,
                w[1].t,
                crate::data::sequences::short(dt)
            );
        }
        total += n;
    }
    if total > MAX_STEPS {
        bail!(
            "the run is {total:.3e} RK4 steps at --dt {} s; the limit is {MAX_STEPS:.0e} steps (a larger --dt, or a shorter run)",
            crate::data::sequences::short(dt)
        );
    }
    Ok(())
}

/// Runs the plant over the input rows.
pub fn run(
    vehicle: &Vehicle,
    inputs: &[InputRow],
    cfg: &SimConfig,
    progress: &mut Progress,
) -> Result<SimOutput> {
    if !(cfg.dt > 0.0) || !cfg.dt.is_finite() {
        flag_bail!(
            "--dt",
            "must be a positive number of seconds (got {})",
            cfg.dt
        );
    }
    check_steps(inputs, cfg.dt)?;
    let mut plant = Plant::new(vehicle.clone());
    plant.state = cfg.initial;
    let mut rng_current = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0xC0FF_EE00_0000_0001);
    let mut rng_noise = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x0000_5E45_0000_0002);
    let mut gm = match cfg.current {
        CurrentSpec::GaussMarkov(p) | CurrentSpec::GaussMarkov3D(p, _) => Some(GaussMarkov::new(p)),
        _ => None,
    };
    let mut vertical = 0.0f64;
    let mut rows = Vec::with_capacity(inputs.len());
    let n = inputs.len();
    for k in 0..n {
        let row = &inputs[k];
        let current = match (row.current, &mut gm, cfg.current) {
            (Some(c), _, _) => c,
            (None, Some(g), _) => {
                if k > 0 {
                    let dtk = row.t - inputs[k - 1].t;
                    let a: f64 = StandardNormal.sample(&mut rng_current);
                    let b: f64 = StandardNormal.sample(&mut rng_current);
                    g.step(dtk, a, b);
                    if let CurrentSpec::GaussMarkov3D(p, sigma) = cfg.current {
                        let c: f64 = StandardNormal.sample(&mut rng_current);
                        let t = p.time_constant.max(1e-9);
                        let f = (-dtk / t).exp();
                        vertical = f * vertical + sigma * (1.0 - f * f).max(0.0).sqrt() * c;
                        vertical = vertical.clamp(-3.0 * sigma, 3.0 * sigma);
                    }
                }
                let mut c = g.velocity_ned();
                c[2] = vertical;
                c
            }
            (None, None, CurrentSpec::Constant(c)) => c,
            _ => [0.0; 3],
        };
        let (tau, _) = vehicle.saturate(&row.tau);
        let mut out = Vec::with_capacity(ALL_COLUMNS.len());
        out.push(row.t);
        out.extend_from_slice(&tau);
        let s = plant.state;
        out.extend_from_slice(&s.nu);
        out.extend_from_slice(&s.eta);
        out.extend_from_slice(&current);
        if cfg.noise > 0.0 {
            for j in 0..12 {
                let z: f64 = StandardNormal.sample(&mut rng_noise);
                out[7 + j] += cfg.noise * NOISE_STD[j] * z;
            }
        }
        rows.push(out);
        if k + 1 < n {
            let span = inputs[k + 1].t - row.t;
            let steps = interval_steps(row.t, inputs[k + 1].t, cfg.dt) as u64;
            let h = span / steps as f64;
            for _ in 0..steps {
                plant.step(&row.tau, &current, &[0.0; 3], h).map_err(|e| {
                    crate::error::err!("in the interval starting at t = {} s: {e}", row.t)
                })?;
            }
        }
        if k % 256 == 0 || k + 1 == n {
            progress.set(k as u64 + 1, &format!("t = {:.0} s", row.t));
        }
    }
    progress.finish();
    Ok(SimOutput {
        rows,
        steps: plant.steps,
        saturated_steps: plant.saturated_steps,
    })
}

/// Input rows from a CSV table: `t` and any of `tau_*` (absent ones are 0),
/// optionally all three current columns.
pub fn inputs_from_table(t: &crate::data::Table) -> Result<Vec<InputRow>> {
    let ti = t.check_time()?;
    let taus: Vec<Option<usize>> = crate::data::TAU_COLUMNS.iter().map(|c| t.col(c)).collect();
    if taus.iter().all(|c| c.is_none()) {
        bail!(
            "{}: no tau_* column (expected some of {})",
            t.path.display(),
            crate::data::TAU_COLUMNS.join(", ")
        );
    }
    let cur: Vec<Option<usize>> = crate::data::CURRENT_COLUMNS
        .iter()
        .map(|c| t.col(c))
        .collect();
    let has_current = match cur.iter().filter(|c| c.is_some()).count() {
        0 => false,
        3 => true,
        _ => bail!(
            "{}: give all of {} or none",
            t.path.display(),
            crate::data::CURRENT_COLUMNS.join(", ")
        ),
    };
    Ok(t.rows
        .iter()
        .map(|r| InputRow {
            t: r[ti],
            tau: core::array::from_fn(|i| taus[i].map(|c| r[c]).unwrap_or(0.0)),
            current: has_current.then(|| core::array::from_fn(|i| r[cur[i].unwrap_or(0)])),
        })
        .collect())
}
