//! The controller application that flies on the vehicle — and runs
//! unchanged in `firmware-sim` and the MCU image.
//!
//! One [`Controller::tick`] per control period (default 0.1 s) takes the
//! operator's stick deflections and the sensor readings of this tick (plain
//! data, [`Sticks`] and [`Sensors`]) and returns the thrust command and the
//! state estimate ([`Output`]). No allocation, no panics, `f32`.
//!
//! # Estimator
//!
//! The dynnet network predicts the **water-relative** body velocity
//! `ν̂_r` from the thrust command (the trainer's default `--current
//! relative`). A slowly varying ocean current `ĉ` (NED) is tracked as the
//! low-passed difference between the DVL's ground velocity and the network,
//! so that
//!
//! * with a valid DVL fix, the linear velocity estimate is the DVL's and `ĉ`
//!   is updated: `ĉ ← ĉ + (dt/T_c)·(R·(v_dvl − ν̂_r) − ĉ)`;
//! * when the DVL is stale (dropout), the estimate is `ν̂_r + Rᵀ·ĉ`.
//!
//! Angular rates and attitude come from the AHRS (the network's rates when
//! the AHRS is missing), depth from the pressure sensor. The NED position is
//! dead-reckoned, `p ← p + dt·R(Θ)·v̂`, with `z` reset to the measured
//! depth. Values that are non-finite or out of range are rejected (never
//! propagated) and flagged.
#![cfg_attr(not(test), no_std)]
#![deny(unsafe_code)]
#![warn(missing_docs)]

use dynnet::RefNetwork;

/// Stick deflections, each in [−1, 1].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sticks {
    /// Surge (forward +).
    pub surge: f32,
    /// Heave (down +).
    pub heave: f32,
    /// Yaw (starboard +).
    pub yaw: f32,
}

/// AHRS reading: attitude and body rates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Ahrs {
    /// Roll, pitch, yaw (ZYX Euler), rad.
    pub attitude: [f32; 3],
    /// p, q, r, rad/s.
    pub rates: [f32; 3],
}

/// The sensor readings available this tick (`None` = no new reading).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Sensors {
    /// DVL body velocity over ground u, v, w, m/s.
    pub dvl: Option<[f32; 3]>,
    /// AHRS.
    pub ahrs: Option<Ahrs>,
    /// Depth from the pressure sensor, m (down +).
    pub depth: Option<f32>,
}

/// The state estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Estimate {
    /// Body velocities over ground u v w p q r.
    pub nu: [f32; 6],
    /// NED position, m.
    pub position: [f32; 3],
    /// Attitude φ θ ψ, rad.
    pub attitude: [f32; 3],
    /// Estimated ocean current, NED, m/s.
    pub current: [f32; 3],
}

/// Health flags (bits of [`Output::flags`]).
pub mod flags {
    /// The model blob is missing or invalid: no network aiding.
    pub const MODEL_INVALID: u16 = 1 << 0;
    /// No DVL fix within the timeout: the network carries the velocity.
    pub const DVL_STALE: u16 = 1 << 1;
    /// A DVL reading was rejected this tick (non-finite or out of range).
    pub const DVL_REJECTED: u16 = 1 << 2;
    /// An AHRS reading was rejected this tick.
    pub const AHRS_REJECTED: u16 = 1 << 3;
    /// A depth reading was rejected this tick.
    pub const DEPTH_REJECTED: u16 = 1 << 4;
    /// A stick value was non-finite (treated as 0).
    pub const STICK_REJECTED: u16 = 1 << 5;
    /// The network's output was outside the plausible range (clamped).
    pub const ESTIMATOR_SATURATED: u16 = 1 << 6;
    /// The thrust command hit its limit or rate limit.
    pub const TAU_LIMITED: u16 = 1 << 7;
    /// No AHRS reading within the timeout: attitude is held.
    pub const AHRS_STALE: u16 = 1 << 8;
}

/// What a tick returns.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Output {
    /// Thrust command τ_X, τ_Z, τ_N (N, N, N·m).
    pub tau: [f32; 3],
    /// State estimate.
    pub estimate: Estimate,
    /// [`flags`] bits.
    pub flags: u16,
}

/// Controller settings.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Config {
    /// Control period, s.
    pub dt: f32,
    /// Thrust limits τ_X, τ_Z, τ_N.
    pub tau_max: [f32; 3],
    /// Stick deadband (fraction of full deflection).
    pub deadband: f32,
    /// Expo: 0 = linear, 1 = cubic.
    pub expo: f32,
    /// Thrust rate limit, full scale per second.
    pub rate_limit: f32,
    /// A DVL older than this is stale, s.
    pub dvl_timeout: f32,
    /// An AHRS older than this is stale, s.
    pub ahrs_timeout: f32,
    /// Time constant of the current estimate, s.
    pub current_time_constant: f32,
    /// Plausible |linear velocity|, m/s (beyond: rejected / clamped).
    pub max_speed: f32,
    /// Plausible |angular rate|, rad/s.
    pub max_rate: f32,
    /// Plausible depth range, m.
    pub max_depth: f32,
    /// Heading hold: with the yaw stick centred, τ_N holds the heading the
    /// vehicle had when the stick was released (ROV hulls are yaw-unstable
    /// in a cross current: the Munk moment turns them).
    pub heading_hold: bool,
    /// Heading-hold proportional gain, N·m/rad.
    pub heading_kp: f32,
    /// Heading-hold rate gain, N·m/(rad/s).
    pub heading_kd: f32,
}

impl Config {
    /// zak110 (`SPEC.md` §3.1) at 10 Hz.
    pub const ZAK110: Config = Config {
        dt: 0.1,
        tau_max: [460.0, 300.0, 120.0],
        deadband: 0.05,
        expo: 0.0,
        rate_limit: 2.0,
        dvl_timeout: 0.5,
        ahrs_timeout: 0.5,
        current_time_constant: 20.0,
        max_speed: 5.0,
        max_rate: 5.0,
        max_depth: 6000.0,
        heading_hold: true,
        heading_kp: 150.0,
        heading_kd: 150.0,
    };
}

/// The network type the controller runs (capacity of the reference
/// network: 3 → 16 → 6, order ≤ 2).
pub type Net = RefNetwork<f32>;

/// The controller state.
#[derive(Clone, Debug)]
pub struct Controller {
    config: Config,
    net: Option<Net>,
    tau: [f32; 3],
    est: Estimate,
    dvl_age: f32,
    ahrs_age: f32,
    started: bool,
    heading_ref: Option<f32>,
    dvl_offset: [f32; 3],
}

/// An angle wrapped to [−π, π).
pub fn wrap_pi(a: f32) -> f32 {
    let two_pi = 2.0 * core::f32::consts::PI;
    let w = a - two_pi * libm::floorf((a + core::f32::consts::PI) / two_pi);
    if w.is_finite() {
        w
    } else {
        0.0
    }
}

fn finite3(v: &[f32; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// `R(φ,θ,ψ)·v` (body → NED).
pub fn body_to_ned(att: &[f32; 3], v: &[f32; 3]) -> [f32; 3] {
    let (sf, cf) = (libm::sinf(att[0]), libm::cosf(att[0]));
    let (st, ct) = (libm::sinf(att[1]), libm::cosf(att[1]));
    let (sp, cp) = (libm::sinf(att[2]), libm::cosf(att[2]));
    let r = [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ];
    [
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    ]
}

/// `Rᵀ·v` (NED → body).
pub fn ned_to_body(att: &[f32; 3], v: &[f32; 3]) -> [f32; 3] {
    let (sf, cf) = (libm::sinf(att[0]), libm::cosf(att[0]));
    let (st, ct) = (libm::sinf(att[1]), libm::cosf(att[1]));
    let (sp, cp) = (libm::sinf(att[2]), libm::cosf(att[2]));
    let r = [
        [cp * ct, -sp * cf + cp * st * sf, sp * sf + cp * cf * st],
        [sp * ct, cp * cf + sf * st * sp, -cp * sf + st * sp * cf],
        [-st, ct * sf, ct * cf],
    ];
    [
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    ]
}

impl Controller {
    /// A controller with the model file `model` (e.g. `include_bytes!`).
    /// An invalid or unsuitable model is not an error: the controller runs
    /// without network aiding and reports [`flags::MODEL_INVALID`].
    pub fn new(config: Config, model: &[u8]) -> Controller {
        let net = match dynnet::load::<2, 16, 160, 1>(model) {
            Ok(m) if m.network.n_inputs() == 3 && m.network.n_outputs() == 6 => Some(m.network),
            _ => None,
        };
        Controller {
            config,
            net,
            tau: [0.0; 3],
            est: Estimate::default(),
            dvl_age: f32::INFINITY,
            ahrs_age: f32::INFINITY,
            started: false,
            heading_ref: None,
            dvl_offset: [0.0; 3],
        }
    }

    /// Whether a valid model is loaded.
    pub fn has_model(&self) -> bool {
        self.net.is_some()
    }

    /// Sets the dead-reckoned position (e.g. from a USBL or GPS fix).
    pub fn set_position(&mut self, p: [f32; 3]) {
        if finite3(&p) {
            self.est.position = p;
        }
    }

    /// Stick deflection → τ: clamp, deadband, expo, scale, rate limit.
    fn shape(&mut self, s: &Sticks, flags: &mut u16) -> [f32; 3] {
        let c = &self.config;
        let d = [s.surge, s.heave, s.yaw];
        let mut out = [0.0; 3];
        for i in 0..3 {
            let mut x = d[i];
            if !x.is_finite() {
                *flags |= flags::STICK_REJECTED;
                x = 0.0;
            }
            x = x.clamp(-1.0, 1.0);
            let a = libm::fabsf(x);
            let db = c.deadband.clamp(0.0, 0.99);
            let y = if a <= db { 0.0 } else { (a - db) / (1.0 - db) };
            let e = c.expo.clamp(0.0, 1.0);
            let y = ((1.0 - e) * y + e * y * y * y) * if x < 0.0 { -1.0 } else { 1.0 };
            let mut target = y * c.tau_max[i];
            if i == 2 && c.heading_hold && self.ahrs_age <= c.ahrs_timeout {
                let psi = self.est.attitude[2];
                if y == 0.0 {
                    let r = *self.heading_ref.get_or_insert(psi);
                    let e = wrap_pi(r - psi);
                    target = (c.heading_kp * e - c.heading_kd * self.est.nu[5])
                        .clamp(-c.tau_max[2], c.tau_max[2]);
                } else {
                    self.heading_ref = None;
                }
            }
            let step = c.rate_limit * c.tau_max[i] * c.dt;
            let delta = target - self.tau[i];
            out[i] = if delta > step {
                *flags |= flags::TAU_LIMITED;
                self.tau[i] + step
            } else if delta < -step {
                *flags |= flags::TAU_LIMITED;
                self.tau[i] - step
            } else {
                target
            };
        }
        self.tau = out;
        out
    }

    /// One control period.
    pub fn tick(&mut self, sticks: &Sticks, sensors: &Sensors) -> Output {
        let c = self.config;
        let mut fl = 0u16;
        // Sensor validation: reject, never propagate.
        let dvl = match sensors.dvl {
            Some(v) if finite3(&v) && v.iter().all(|x| libm::fabsf(*x) <= c.max_speed) => Some(v),
            Some(_) => {
                fl |= flags::DVL_REJECTED;
                None
            }
            None => None,
        };
        let ahrs = match sensors.ahrs {
            Some(a)
                if finite3(&a.attitude)
                    && finite3(&a.rates)
                    && libm::fabsf(a.attitude[0]) <= core::f32::consts::PI
                    && libm::fabsf(a.attitude[1]) < 1.5
                    && a.rates.iter().all(|x| libm::fabsf(*x) <= c.max_rate) =>
            {
                Some(a)
            }
            Some(_) => {
                fl |= flags::AHRS_REJECTED;
                None
            }
            None => None,
        };
        let depth = match sensors.depth {
            Some(z) if z.is_finite() && (-10.0..=c.max_depth).contains(&z) => Some(z),
            Some(_) => {
                fl |= flags::DEPTH_REJECTED;
                None
            }
            None => None,
        };
        self.dvl_age = if dvl.is_some() {
            0.0
        } else {
            self.dvl_age + c.dt
        };
        self.ahrs_age = if ahrs.is_some() {
            0.0
        } else {
            self.ahrs_age + c.dt
        };
        if let Some(a) = ahrs {
            self.est.attitude = [a.attitude[0], a.attitude[1], wrap_pi(a.attitude[2])];
            self.est.nu[3..6].copy_from_slice(&a.rates);
        }
        let att = self.est.attitude;
        let tau = self.shape(sticks, &mut fl);
        // The network's water-relative prediction.
        let mut net_nu = [0.0f32; 6];
        let mut have_net = false;
        if let Some(net) = self.net.as_mut() {
            if !self.started {
                let _ = net.reset_to_rest(&tau, &mut net_nu);
            }
            if net.step(&tau, &mut net_nu).is_ok() {
                have_net = true;
                for i in 0..6 {
                    let lim = if i < 3 { c.max_speed } else { c.max_rate };
                    if !(libm::fabsf(net_nu[i]) <= lim) {
                        fl |= flags::ESTIMATOR_SATURATED;
                        net_nu[i] = if net_nu[i].is_finite() {
                            net_nu[i].clamp(-lim, lim)
                        } else {
                            0.0
                        };
                    }
                }
            }
        } else {
            fl |= flags::MODEL_INVALID;
        }
        self.started = true;
        // Linear velocity.
        let cur_b = ned_to_body(&att, &self.est.current);
        let lin = match dvl {
            Some(v) => {
                if have_net {
                    // Track the current as the low-passed DVL − network
                    // difference, in NED so that it survives turns.
                    let diff = body_to_ned(
                        &att,
                        &[v[0] - net_nu[0], v[1] - net_nu[1], v[2] - net_nu[2]],
                    );
                    let k = (c.dt / c.current_time_constant.max(c.dt)).clamp(0.0, 1.0);
                    for i in 0..3 {
                        self.est.current[i] += k * (diff[i] - self.est.current[i]);
                        self.dvl_offset[i] = v[i] - (net_nu[i] + cur_b[i]);
                    }
                }
                v
            }
            // Between fixes: the last fix carried forward by the network's
            // predicted change.
            None if self.dvl_age <= c.dvl_timeout && have_net => [
                net_nu[0] + cur_b[0] + self.dvl_offset[0],
                net_nu[1] + cur_b[1] + self.dvl_offset[1],
                net_nu[2] + cur_b[2] + self.dvl_offset[2],
            ],
            None if self.dvl_age <= c.dvl_timeout => {
                [self.est.nu[0], self.est.nu[1], self.est.nu[2]]
            }
            None if have_net => [
                net_nu[0] + cur_b[0],
                net_nu[1] + cur_b[1],
                net_nu[2] + cur_b[2],
            ],
            None => [self.est.nu[0], self.est.nu[1], self.est.nu[2]],
        };
        if self.dvl_age > c.dvl_timeout {
            fl |= flags::DVL_STALE;
        }
        if self.ahrs_age > c.ahrs_timeout {
            fl |= flags::AHRS_STALE;
        }
        let rates = match ahrs {
            Some(a) => a.rates,
            None if have_net => [net_nu[3], net_nu[4], net_nu[5]],
            None => [self.est.nu[3], self.est.nu[4], self.est.nu[5]],
        };
        self.est.nu = [lin[0], lin[1], lin[2], rates[0], rates[1], rates[2]];
        // Dead reckoning.
        let v_ned = body_to_ned(&att, &lin);
        for i in 0..3 {
            self.est.position[i] += c.dt * v_ned[i];
        }
        if let Some(z) = depth {
            self.est.position[2] = z;
        }
        Output {
            tau,
            estimate: self.est,
            flags: fl,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: &[u8] = include_bytes!("../../dynnet/tests/fixtures/reference.rvnt");

    #[test]
    fn stick_shaping_deadband_expo_saturation_and_rate_limit() {
        let mut cfg = Config::ZAK110;
        cfg.rate_limit = 100.0; // effectively off
        let mut c = Controller::new(cfg, MODEL);
        let s = |x: f32| Sticks {
            surge: x,
            heave: -x,
            yaw: 0.03,
        };
        let o = c.tick(&s(0.04), &Sensors::default());
        assert_eq!(o.tau, [0.0, 0.0, 0.0], "inside the deadband");
        let o = c.tick(&s(1.0), &Sensors::default());
        assert_eq!(o.tau[0], 460.0);
        assert_eq!(o.tau[1], -300.0);
        let o = c.tick(&s(7.0), &Sensors::default());
        assert_eq!(o.tau[0], 460.0, "saturated to the limit");
        let o = c.tick(
            &Sticks {
                surge: f32::NAN,
                heave: 0.0,
                yaw: 0.0,
            },
            &Sensors::default(),
        );
        assert_eq!(o.tau[0], 0.0);
        assert!(o.flags & flags::STICK_REJECTED != 0);
        // Rate limit: 2 full-scale/s at 10 Hz → 92 N per tick for τ_X.
        let mut c = Controller::new(Config::ZAK110, MODEL);
        let o = c.tick(&s(1.0), &Sensors::default());
        assert!((o.tau[0] - 92.0).abs() < 1e-3 && o.flags & flags::TAU_LIMITED != 0);
        // Expo: half stick gives less than half thrust.
        let mut cfg = Config::ZAK110;
        cfg.expo = 1.0;
        cfg.deadband = 0.0;
        cfg.rate_limit = 100.0;
        let mut c = Controller::new(cfg, MODEL);
        let o = c.tick(&s(0.5), &Sensors::default());
        assert!((o.tau[0] - 0.125 * 460.0).abs() < 1e-3);
    }

    #[test]
    fn corrupted_model_flags_and_sticks_still_work() {
        let mut bad = MODEL.to_vec();
        bad[100] ^= 0x55;
        let mut cfg = Config::ZAK110;
        cfg.rate_limit = 100.0;
        let mut c = Controller::new(cfg, &bad);
        assert!(!c.has_model());
        let o = c.tick(
            &Sticks {
                surge: 1.0,
                heave: 0.0,
                yaw: 0.0,
            },
            &Sensors::default(),
        );
        assert!(o.flags & flags::MODEL_INVALID != 0);
        assert_eq!(o.tau[0], 460.0);
        assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
        let c = Controller::new(cfg, &[]);
        assert!(!c.has_model());
    }
}
