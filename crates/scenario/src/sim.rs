//! The loop: plant at 100 Hz, `onboard::Controller::tick` at the control
//! rate, sensors, naive estimators, log and summary.

use crate::error::{err, Result};
use crate::scenario::Scenario;
use dynamics::{current_ned, GaussMarkov, GaussMarkovParams, Plant};
use onboard::{body_to_ned, Ahrs, Config, Controller, Sensors, Sticks};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::time::{Duration, Instant};

/// Control period, s.
pub const DT: f64 = 0.1;
/// Plant sub-steps per control period (100 Hz).
pub const SUBSTEPS: usize = 10;

/// Columns of the log: the true state in the names of
/// [`rovnet_io::columns`] (ν then η), the sensors, the estimator's state,
/// the commanded τ (the vehicle's three actuated axes) and the flags.
pub const LOG_COLUMNS: &[&str] = &[
    "t",
    "u",
    "v",
    "w",
    "p",
    "q",
    "r",
    "x",
    "y",
    "z",
    "phi",
    "theta",
    "psi",
    "dvl_valid",
    "dvl_u",
    "dvl_v",
    "dvl_w",
    "depth_meas",
    "est_u",
    "est_v",
    "est_w",
    "est_p",
    "est_q",
    "est_r",
    "est_x",
    "est_y",
    "est_z",
    "est_current_n",
    "est_current_e",
    "tau_x",
    "tau_z",
    "tau_n",
    "flags",
    "hold_x",
    "hold_y",
    "zero_x",
    "zero_y",
];

/// Errors at the end of one dropout, horizontal, m.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct DropoutResult {
    /// The dropout's start and end time, s.
    pub window: [f64; 2],
    /// The network-aided estimator's error at the dropout's end, m.
    pub network: f64,
    /// Hold the last DVL velocity.
    pub hold: f64,
    /// Assume zero velocity.
    pub zero: f64,
}

/// The run's summary.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    /// How many controller ticks the run executed.
    pub ticks: usize,
    /// The model the estimator flies: `network`, `statespace` or `none`.
    pub model: &'static str,
    /// Velocity RMSE (u v w, all ticks) for network / hold / zero, m/s.
    pub vel_rmse: [f64; 3],
    /// Velocity RMSE during dropouts for network / hold / zero, m/s.
    pub vel_rmse_dropout: [f64; 3],
    /// Per dropout: horizontal position error at its end.
    pub dropouts: Vec<DropoutResult>,
    /// Horizontal position error at the end of the run.
    pub final_error: [f64; 3],
    /// Mean and max wall time of one `tick()`, µs.
    pub tick_us: (f64, f64),
    /// Simulated seconds per wall-clock second.
    pub speedup: f64,
    /// Ticks with each flag bit set (bit i → count).
    pub flag_counts: [usize; 16],
}

/// Where the sticks come from.
pub trait StickSource {
    /// Deflections at time `t`.
    fn sticks(&mut self, t: f64) -> [f64; 3];
}

/// The scenario's keyframes.
#[derive(Debug)]
pub struct Scripted<'a>(pub &'a Scenario);
impl StickSource for Scripted<'_> {
    fn sticks(&mut self, t: f64) -> [f64; 3] {
        self.0.sticks(t)
    }
}

/// Options of a run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Pace to the wall clock.
    pub realtime: bool,
    /// Sensor faults to inject: (start, end, kind) with kind "nan", "inf", "absurd".
    pub faults: Vec<(f64, f64, String)>,
}

/// Runs a scenario with the given model bytes; returns the log rows and
/// the summary.
pub fn run(
    sc: &Scenario,
    model: &[u8],
    sticks: &mut dyn StickSource,
    opts: &RunOptions,
) -> Result<(Vec<Vec<f64>>, Summary)> {
    let vehicle = sc.vehicle()?;
    let tmax = vehicle.params().actuation.tau_max;
    let mut cfg = Config::ZAK110;
    cfg.dt = DT as f32;
    cfg.tau_max = [tmax[0] as f32, tmax[2] as f32, tmax[5] as f32];
    let mut storage = Box::new(onboard::ModelStorage::placeholder());
    let mut ctl = Controller::new(cfg, &mut storage, model);
    let model_kind = match ctl.model_kind() {
        onboard::ModelKind::Network => "network",
        onboard::ModelKind::StateSpace => "statespace",
        onboard::ModelKind::Physics => "physics",
        onboard::ModelKind::Hybrid => "hybrid",
        onboard::ModelKind::None => "none",
    };
    let mut plant = Plant::new(vehicle);
    plant.state.eta[2] = sc.initial_depth;
    ctl.set_position([0.0, 0.0, sc.initial_depth as f32]);
    let mut rng = ChaCha8Rng::seed_from_u64(sc.seed);
    let mut rng_cur = ChaCha8Rng::seed_from_u64(sc.seed ^ 0xC0FF_EE00_0000_0001);
    let mut gm =
        (sc.current.sigma_speed > 0.0 || sc.current.sigma_direction_deg > 0.0).then(|| {
            GaussMarkov::new(GaussMarkovParams {
                mean_speed: sc.current.speed,
                sigma_speed: sc.current.sigma_speed,
                mean_direction: sc.current.direction_deg.to_radians(),
                sigma_direction: sc.current.sigma_direction_deg.to_radians(),
                time_constant: sc.current.time_constant,
                max_speed: 2.0 * sc.current.speed + 3.0 * sc.current.sigma_speed,
            })
        });
    let constant = current_ned(sc.current.speed, sc.current.direction_deg.to_radians(), 0.0);
    let n = (sc.duration / DT).round() as usize;
    let dvl_every = ((1.0 / sc.dvl.rate_hz) / DT).round().max(1.0) as usize;
    let normal = |s: f64, r: &mut ChaCha8Rng| -> f64 {
        if s > 0.0 {
            let z: f64 = StandardNormal.sample(r);
            s * z
        } else {
            0.0
        }
    };
    let mut rows = Vec::with_capacity(n + 1);
    let p0 = [0.0, 0.0, sc.initial_depth];
    let (mut hold_v, mut hold_p, mut zero_p) = ([0.0f64; 3], p0, p0);
    let mut sq = [[0.0f64; 2]; 3]; // [estimator][all, dropout] sum of squares
    let mut cnt = [0usize; 2];
    let mut dropouts = vec![];
    let mut tick_total = Duration::ZERO;
    let mut tick_max = Duration::ZERO;
    let mut flag_counts = [0usize; 16];
    let wall = Instant::now();
    let mut was_out = false;
    let mut last_fix = f64::NEG_INFINITY;
    let mut out_start = 0.0;
    let horiz = |a: &[f64; 3], s: &dynamics::State| {
        ((a[0] - s.eta[0]).powi(2) + (a[1] - s.eta[1]).powi(2)).sqrt()
    };
    for k in 0..=n {
        let t = k as f64 * DT;
        let s = plant.state;
        // Sensors.
        let in_drop = sc.in_dropout(t);
        let fault = opts
            .faults
            .iter()
            .find(|f| t >= f.0 && t < f.1)
            .map(|f| f.2.as_str());
        let dvl = (k % dvl_every == 0 && !in_drop).then(|| {
            let mut v = [0.0f32; 3];
            for i in 0..3 {
                v[i] = (s.nu[i] + normal(sc.dvl.noise, &mut rng)) as f32;
            }
            v
        });
        let an = sc.ahrs.noise_deg.to_radians();
        let mut ahrs = Ahrs {
            attitude: [0.0; 3],
            rates: [0.0; 3],
        };
        for i in 0..3 {
            ahrs.attitude[i] = (s.eta[3 + i] + normal(an, &mut rng)) as f32;
            ahrs.rates[i] = (s.nu[3 + i] + normal(sc.ahrs.rate_noise, &mut rng)) as f32;
        }
        ahrs.attitude[2] = onboard::wrap_pi(ahrs.attitude[2]);
        let mut depth = (s.eta[2] + normal(sc.depth.noise, &mut rng)) as f32;
        let mut dvl_in = dvl;
        if let Some(kind) = fault {
            let bad = match kind {
                "nan" => f32::NAN,
                "inf" => f32::INFINITY,
                _ => 1e6,
            };
            dvl_in = Some([bad, 0.0, bad]);
            ahrs.attitude[0] = bad;
            depth = if kind == "inf" {
                f32::NEG_INFINITY
            } else {
                bad
            };
        }
        let d = sticks.sticks(t);
        let st = Sticks {
            surge: d[0] as f32,
            heave: d[1] as f32,
            yaw: d[2] as f32,
        };
        let sensors = Sensors {
            dvl: dvl_in,
            ahrs: Some(ahrs),
            depth: Some(depth),
        };
        let t0 = Instant::now();
        let out = ctl.tick(&st, &sensors);
        let el = t0.elapsed();
        tick_total += el;
        tick_max = tick_max.max(el);
        for b in 0..16 {
            if out.flags & (1 << b) != 0 {
                flag_counts[b] += 1;
            }
        }
        // Naive estimators, same attitude and depth handling.
        let att = [ahrs.attitude[0], ahrs.attitude[1], ahrs.attitude[2]];
        let att_ok = att.iter().all(|a| a.is_finite() && a.abs() < 10.0);
        if let Some(v) = dvl {
            if fault.is_none() {
                hold_v = [v[0] as f64, v[1] as f64, v[2] as f64];
                last_fix = t;
            }
        }
        // "Zero velocity" uses the DVL while it is fresh (as the onboard
        // estimator does between 5 Hz fixes) and 0 once it is stale.
        let zero_v = if t - last_fix <= cfg.dvl_timeout as f64 + 1e-9 {
            hold_v
        } else {
            [0.0; 3]
        };
        if k > 0 && att_ok {
            let vh = body_to_ned(
                &att,
                &[hold_v[0] as f32, hold_v[1] as f32, hold_v[2] as f32],
            );
            let vz = body_to_ned(
                &att,
                &[zero_v[0] as f32, zero_v[1] as f32, zero_v[2] as f32],
            );
            for i in 0..3 {
                hold_p[i] += DT * vh[i] as f64;
                zero_p[i] += DT * vz[i] as f64;
            }
        }
        let est_v = [
            out.estimate.nu[0] as f64,
            out.estimate.nu[1] as f64,
            out.estimate.nu[2] as f64,
        ];
        for (e, v) in [est_v, hold_v, zero_v].iter().enumerate() {
            let err: f64 = (0..3).map(|i| (v[i] - s.nu[i]).powi(2)).sum();
            sq[e][0] += err;
            if in_drop {
                sq[e][1] += err;
            }
        }
        cnt[0] += 1;
        if in_drop {
            cnt[1] += 1;
        }
        let est_p = [
            out.estimate.position[0] as f64,
            out.estimate.position[1] as f64,
            out.estimate.position[2] as f64,
        ];
        if in_drop && !was_out {
            out_start = t;
        }
        if was_out && !in_drop {
            dropouts.push(DropoutResult {
                window: [out_start, t],
                network: horiz(&est_p, &s),
                hold: horiz(&hold_p, &s),
                zero: horiz(&zero_p, &s),
            });
        }
        was_out = in_drop;
        let e = &out.estimate;
        let mut row = vec![t];
        row.extend_from_slice(&s.nu);
        row.extend_from_slice(&s.eta);
        let dv = dvl
            .map(|v| [1.0, v[0] as f64, v[1] as f64, v[2] as f64])
            .unwrap_or([0.0; 4]);
        row.extend_from_slice(&dv);
        row.push(depth as f64);
        row.extend(e.nu.iter().map(|v| *v as f64));
        row.extend(e.position.iter().map(|v| *v as f64));
        row.extend([e.current[0] as f64, e.current[1] as f64]);
        row.extend(out.tau.iter().map(|v| *v as f64));
        row.push(out.flags as f64);
        row.extend([hold_p[0], hold_p[1], zero_p[0], zero_p[1]]);
        rows.push(row);
        if k == n {
            if in_drop {
                dropouts.push(DropoutResult {
                    window: [out_start, t],
                    network: horiz(&est_p, &s),
                    hold: horiz(&hold_p, &s),
                    zero: horiz(&zero_p, &s),
                });
            }
            break;
        }
        // Plant over the control period.
        let vc = match gm.as_mut() {
            Some(g) => {
                let a: f64 = StandardNormal.sample(&mut rng_cur);
                let b: f64 = StandardNormal.sample(&mut rng_cur);
                g.step(DT, a, b);
                g.velocity_ned()
            }
            None => constant,
        };
        let tau = [
            out.tau[0] as f64,
            0.0,
            out.tau[1] as f64,
            0.0,
            0.0,
            out.tau[2] as f64,
        ];
        for _ in 0..SUBSTEPS {
            plant
                .step(&tau, &vc, &[0.0; 3], DT / SUBSTEPS as f64)
                .map_err(|e| err!("plant at t = {t:.1} s: {e}"))?;
        }
        if opts.realtime {
            let target = Duration::from_secs_f64((k + 1) as f64 * DT);
            if let Some(wait) = target.checked_sub(wall.elapsed()) {
                std::thread::sleep(wait);
            }
        }
    }
    let final_s = plant.state;
    let last = rows.last().cloned().unwrap_or_default();
    let ticks = cnt[0];
    let rm = |e: usize, w: usize| {
        if cnt[w] > 0 {
            (sq[e][w] / cnt[w] as f64).sqrt()
        } else {
            f64::NAN
        }
    };
    let summary = Summary {
        ticks,
        model: model_kind,
        vel_rmse: [rm(0, 0), rm(1, 0), rm(2, 0)],
        vel_rmse_dropout: [rm(0, 1), rm(1, 1), rm(2, 1)],
        dropouts,
        final_error: [
            horiz(&[last[24], last[25], 0.0], &final_s),
            horiz(&[last[33], last[34], 0.0], &final_s),
            horiz(&[last[35], last[36], 0.0], &final_s),
        ],
        tick_us: (
            tick_total.as_secs_f64() * 1e6 / ticks.max(1) as f64,
            tick_max.as_secs_f64() * 1e6,
        ),
        speedup: sc.duration / wall.elapsed().as_secs_f64().max(1e-9),
        flag_counts,
    };
    Ok((rows, summary))
}

/// The summary as text.
pub fn format_summary(name: &str, s: &Summary) -> String {
    let mut o = format!(
        "scenario {name}: {} ticks; model-aided estimator: {}\n",
        s.ticks, s.model
    );
    o += &format!(
        "velocity RMSE (u,v,w) all ticks:   model {:.4}  hold-last {:.4}  zero {:.4} m/s\n",
        s.vel_rmse[0], s.vel_rmse[1], s.vel_rmse[2]
    );
    if s.dropouts.is_empty() {
        o += "no DVL dropout\n";
    } else {
        o += &format!(
            "velocity RMSE during dropouts:     model {:.4}  hold-last {:.4}  zero {:.4} m/s\n",
            s.vel_rmse_dropout[0], s.vel_rmse_dropout[1], s.vel_rmse_dropout[2]
        );
    }
    for d in &s.dropouts {
        o += &format!(
            "dropout {:.0}–{:.0} s: horizontal position error at its end: model {:.2} m, hold-last {:.2} m, zero {:.2} m (hold/model = {:.1}×)\n",
            d.window[0],
            d.window[1],
            d.network,
            d.hold,
            d.zero,
            d.hold / d.network.max(1e-9)
        );
    }
    o += &format!(
        "position error at the end: model {:.2} m, hold-last {:.2} m, zero {:.2} m\n",
        s.final_error[0], s.final_error[1], s.final_error[2]
    );
    o += &format!(
        "tick(): mean {:.2} µs, max {:.1} µs; {:.0}× faster than real time\n",
        s.tick_us.0, s.tick_us.1, s.speedup
    );
    o
}

/// Writes the log CSV atomically (never replacing a device, FIFO or
/// symlink).
pub fn write_log(path: &std::path::Path, rows: &[Vec<f64>]) -> Result<()> {
    Ok(rovnet_io::atomic::write_csv(path, LOG_COLUMNS, rows)?)
}

#[cfg(test)]
mod tests {
    use super::LOG_COLUMNS;
    use rovnet_io::columns::{ETA, NU, TAU};

    #[test]
    fn the_log_names_the_state_and_commands_as_every_other_rovnet_log() {
        // A firmware-in-the-loop log is training data for `rovnet train`
        // as it is: its state and τ columns are the shared names.
        assert_eq!(LOG_COLUMNS[0], "t");
        assert_eq!(&LOG_COLUMNS[1..7], &NU);
        assert_eq!(&LOG_COLUMNS[7..13], &ETA);
        let taus: Vec<&str> = LOG_COLUMNS
            .iter()
            .copied()
            .filter(|c| c.starts_with("tau_"))
            .collect();
        assert_eq!(taus, ["tau_x", "tau_z", "tau_n"]);
        assert!(taus.iter().all(|t| TAU.contains(t)));
    }
}
