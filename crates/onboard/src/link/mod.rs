//! The MAVLink link: the estimator beside an autopilot (ArduSub) that
//! flies the vehicle. It reads the autopilot's telemetry and the DVL from
//! a byte stream (a UART, a UDP socket), turns them into one tick's
//! [`Sensors`] and thrust for [`Controller::estimate`](crate::Controller::estimate),
//! and writes the model-aided velocity back as `VISION_SPEED_ESTIMATE`,
//! with a covariance that grows through a DVL dropout, and a low-rate
//! `STATUSTEXT` health line.
//!
//! | message | becomes |
//! |---|---|
//! | `ATTITUDE` | the AHRS attitude and rates; its `time_boot_ms` is the link's clock |
//! | `SCALED_IMU2`, `RAW_IMU` | the rates (gyro, mrad/s), when one arrived in the tick |
//! | `SCALED_PRESSURE2` | depth, `(p − p_surface) / (ρ g)` |
//! | `SERVO_OUTPUT_RAW` | τ_X τ_Z τ_N through a [`ThrustMap`] (held between messages) |
//! | `VISION_POSITION_DELTA` | DVL body velocity `Δp / Δt`, valid above a confidence |
//! | `VISION_SPEED_ESTIMATE` (another sender's) | DVL velocity, NED → body, valid below a variance |
//!
//! MAVLink 1 and 2 are parsed with their checksums checked; messages of
//! other ids are passed over. Everything is in fixed buffers (`heapless`
//! for the outgoing frames and the health text): no allocation, no panic
//! on any input.
//!
//! # Why a parser of its own
//! The `mavlink` crate (0.21, `default-features = false`, features
//! `dialect-ardupilotmega` and `embedded`) does not fit the image's
//! budget: a Cortex-M4F probe that reads frames with its
//! `MavlinkReader::read_any_message::<ardupilotmega::MavMessage>` links
//! 107,700 B of code (a probe without it: 3,284 B), because parsing into
//! the dialect's message enum pulls in every message's decoder; reading
//! raw frames and decoding one message (`read_any_raw_message` and
//! `ATTITUDE_DATA::deser`) still links 9,668 B, for a reader that blocks
//! on its byte source, and the crate needs Rust 1.88 where the workspace
//! promises 1.85 (the probe and its command: `docs/link.md`). The link's
//! frame parser, nine message definitions and encoder are a few hundred
//! lines; `.ci/mcu-report` prints the images' sizes with them.
//!
//! # Ticks
//! With [`Clock::Stream`] (the default) a tick closes when an `ATTITUDE`
//! arrives whose time is past the tick's end: the ticks follow the
//! autopilot's clock, so that the same byte stream gives the same ticks,
//! and the same estimates to the bit, on any machine and at any speed
//! (the tests rely on it). A gap in `ATTITUDE` of up to
//! [`MAX_CATCHUP`] ticks is caught up tick by tick; a longer one (or an
//! autopilot reboot) re-anchors the ticks and is counted. With
//! [`Clock::External`] the caller ticks on its own timer.

mod config;
mod frame;
mod health;
mod messages;
mod samples;
pub mod script;
#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_output;
pub mod thrusters;

pub use config::{Clock, Emit, LinkConfig};

pub use frame::{crc, encode_v1, encode_v2, Frame, Parser, MAX_FRAME, STX_V1, STX_V2};
pub use health::{stale, Drops};
pub use messages::{decode, Message, Spec, SPECS};
/// Message ids and payload builders.
pub mod ids {
    pub use super::messages::{
        statustext, vision_speed_estimate, ATTITUDE, HEARTBEAT, RAW_IMU, SCALED_IMU2,
        SCALED_PRESSURE2, SERVO_OUTPUT_RAW, STATUSTEXT, VISION_POSITION_DELTA,
        VISION_SPEED_ESTIMATE,
    };
}

use crate::{flags, Ahrs, Output, Sensors};

/// Thruster outputs to the body wrench.
pub trait ThrustMap {
    /// The wrench `[X Y Z K M N]` (N, N·m, body FRD) of these outputs
    /// (µs; outputs 1..16, 0 = not sent), or `None` when they give none.
    fn wrench(&self, pwm: &[u16; 16]) -> Option<[f32; 6]>;
}

/// Longest `ATTITUDE` gap caught up tick by tick.
pub const MAX_CATCHUP: u32 = 10;
/// `ATTITUDE`s this much older than the last (ms), [`REBOOT_AFTER`] in a
/// row and in order, are an autopilot reboot, not samples out of order.
const REBOOT_MS: i32 = 5000;
/// How many such `ATTITUDE`s in a row make a reboot.
const REBOOT_AFTER: u8 = 3;

/// One tick's inputs for [`Controller::estimate`](crate::Controller::estimate).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Inputs {
    /// τ_X τ_Z τ_N, N and N·m.
    pub tau: [f32; 3],
    /// The readings of this tick.
    pub sensors: Sensors,
    /// The tick's time, µs (the autopilot's clock with [`Clock::Stream`]).
    pub time_us: u64,
}

/// The link's health now.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Health {
    /// Drops since the last health line.
    pub drops: Drops,
    /// Sensors quiet past their timeout, as [`stale`] bits.
    pub stale: u8,
}

/// Sensors, for their ages.
const ATT: usize = 0;
const PRESS: usize = 1;
const SERVO: usize = 2;
const DVL: usize = 3;
const IMU: usize = 4;

/// The link's state: the parser, this tick's samples, the clock and what
/// it sends. About 0.5 KiB.
#[derive(Debug)]
pub struct Link<T: ThrustMap> {
    cfg: LinkConfig,
    map: T,
    parser: Parser,
    drops: Drops,
    ahrs: Option<Ahrs>,
    gyro: Option<[f32; 3]>,
    depth: Option<f32>,
    dvl: Option<[f32; 3]>,
    tau: [f32; 3],
    attitude: [f32; 3],
    t_att: Option<u32>,
    /// The last of the far-back `ATTITUDE`s in a row, and how many.
    reboot: Option<(u32, u8)>,
    t_imu: [Option<u64>; 2],
    t_press: Option<u32>,
    t_servo: Option<u32>,
    t_delta: Option<u64>,
    t_speed: Option<u64>,
    age: [u32; 5],
    next_ms: Option<u32>,
    due: u32,
    pending: Option<Ahrs>,
    ticks: u32,
    had_fix: bool,
    since_fix: f32,
    was_stale: bool,
    reset_counter: u8,
    seq: u8,
}

impl<T: ThrustMap> Link<T> {
    /// A link with no samples yet (zero thrust until the first
    /// `SERVO_OUTPUT_RAW`).
    pub fn new(cfg: LinkConfig, map: T) -> Link<T> {
        Link {
            cfg,
            map,
            parser: Parser::new(),
            drops: Drops::default(),
            ahrs: None,
            gyro: None,
            depth: None,
            dvl: None,
            tau: [0.0; 3],
            attitude: [0.0; 3],
            t_att: None,
            reboot: None,
            t_imu: [None; 2],
            t_press: None,
            t_servo: None,
            t_delta: None,
            t_speed: None,
            age: [u32::MAX; 5],
            next_ms: None,
            due: 0,
            pending: None,
            ticks: 0,
            had_fix: false,
            since_fix: f32::INFINITY,
            was_stale: false,
            reset_counter: 0,
            seq: 0,
        }
    }

    /// Parses `input` and returns how many bytes it took. Without a tick
    /// due afterwards it took all of them and parsed every whole frame;
    /// with one ([`Link::tick_due`]), run the due ticks, then feed the
    /// rest (even none: frames may wait in the buffer), until no tick is
    /// due.
    pub fn feed(&mut self, input: &[u8]) -> usize {
        let mut used = 0;
        loop {
            while self.due == 0 {
                let Some(f) = self.parser.next_frame(&mut self.drops) else {
                    break;
                };
                let own = f.sysid == self.cfg.sysid && f.compid == self.cfg.compid;
                let (id, p) = (f.msgid, f.padded());
                if own {
                    self.drops.own = self.drops.own.saturating_add(1);
                } else {
                    self.drops.frames = self.drops.frames.saturating_add(1);
                    self.handle(decode(id, &p));
                }
            }
            if self.due > 0 || used == input.len() {
                return used;
            }
            used += self.parser.push(&input[used..], &mut self.drops);
        }
    }

    /// Whether a tick is due ([`Clock::Stream`]).
    pub fn tick_due(&self) -> bool {
        self.due > 0
    }

    /// Counts `n` bytes lost before they reached [`Link::feed`] (a receive
    /// queue that overflowed).
    pub fn lost(&mut self, n: u32) {
        self.drops.overflow = self.drops.overflow.saturating_add(n);
    }

    /// The health now.
    pub fn health(&self) -> Health {
        Health {
            drops: self.drops,
            stale: self.stale_bits(),
        }
    }

    fn stale_bits(&self) -> u8 {
        let quiet = |k: usize| {
            (self.age[k] as u64).saturating_mul(self.cfg.tick_ms as u64) > self.cfg.stale_ms as u64
        };
        let mut b = 0;
        for (k, bit) in [
            (ATT, stale::ATTITUDE),
            (PRESS, stale::PRESSURE),
            (SERVO, stale::SERVO),
            (DVL, stale::DVL),
            (IMU, stale::IMU),
        ] {
            if quiet(k) {
                b |= bit;
            }
        }
        b
    }

    /// Takes this tick's inputs: the readings since the last tick (the
    /// latest of each), the held thrust, and the tick's time. With
    /// [`Clock::Stream`], call it once per due tick.
    pub fn inputs(&mut self) -> Inputs {
        let tick = self.cfg.tick_ms.max(1);
        let time_ms = match (self.cfg.clock, self.next_ms) {
            (Clock::Stream, Some(next)) => next,
            _ => self.ticks.wrapping_mul(tick),
        };
        let gyro = self.gyro.take();
        let ahrs = self.ahrs.take().map(|mut a| {
            if let Some(g) = gyro {
                a.rates = g;
            }
            a
        });
        let sensors = Sensors {
            dvl: self.dvl.take(),
            ahrs,
            depth: self.depth.take(),
        };
        self.had_fix = sensors.dvl.is_some();
        for a in self.age.iter_mut() {
            *a = a.saturating_add(1);
        }
        if self.due > 0 {
            self.due -= 1;
            self.next_ms = self.next_ms.map(|n| n.wrapping_add(tick));
            if self.due == 0 {
                if let Some(a) = self.pending.take() {
                    self.apply_attitude(a);
                }
            }
        }
        Inputs {
            tau: self.tau,
            sensors,
            time_us: time_ms as u64 * 1000,
        }
    }

    /// Appends this tick's frames to `out`: the estimate as
    /// `VISION_SPEED_ESTIMATE` (NED velocity, diagonal covariance from
    /// the time since the last DVL fix; `reset_counter` counts the fixes
    /// that end a dropout), and every [`LinkConfig::health_every`] ticks
    /// the health line and a heartbeat. `inputs` are the ones `o` was computed from.
    pub fn emit<const N: usize>(
        &mut self,
        inputs: &Inputs,
        o: &Output,
        out: &mut heapless::Vec<u8, N>,
    ) {
        let c = self.cfg;
        let dt = c.tick_ms as f32 * 1e-3;
        let stale = o.flags & flags::DVL_STALE != 0;
        let fix = self.had_fix && o.flags & flags::DVL_REJECTED == 0;
        if fix {
            if self.was_stale {
                self.reset_counter = self.reset_counter.wrapping_add(1);
            }
            self.since_fix = 0.0;
        } else {
            self.since_fix += dt;
        }
        self.was_stale = stale;
        if c.emit == Emit::Always || stale {
            let var = c.fix_variance + c.variance_growth * self.since_fix;
            let var = if var < c.max_variance {
                var
            } else {
                c.max_variance
            };
            let e = &o.estimate;
            let v = crate::body_to_ned(&e.attitude, &[e.nu[0], e.nu[1], e.nu[2]]);
            let cov = [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var];
            let p = messages::vision_speed_estimate(inputs.time_us, v, &cov, self.reset_counter);
            self.send(out, messages::VISION_SPEED_ESTIMATE, 208, &p);
        }
        self.ticks = self.ticks.wrapping_add(1);
        if c.health_every > 0 && self.ticks.is_multiple_of(c.health_every as u32) {
            let st = self.stale_bits();
            let l = health::line(&self.drops, st);
            // MAV_SEVERITY_WARNING when something was dropped or went
            // quiet, MAV_SEVERITY_INFO otherwise.
            let sev = if health::any(&self.drops) || st != 0 {
                4
            } else {
                6
            };
            let p = messages::statustext(sev, &l.0);
            self.send(out, messages::STATUSTEXT, 83, &p);
            self.heartbeat(out);
            self.drops = Drops::default();
        }
    }

    /// Appends a `HEARTBEAT` of an onboard controller (`MAV_TYPE` 18,
    /// `MAV_AUTOPILOT_INVALID`, active) to `out`: sent at start and with
    /// each health line, so that routers learn the link's address.
    pub fn heartbeat<const N: usize>(&mut self, out: &mut heapless::Vec<u8, N>) {
        self.send(out, messages::HEARTBEAT, 50, &[0, 0, 0, 0, 18, 8, 0, 4, 3]);
    }

    fn send<const N: usize>(
        &mut self,
        out: &mut heapless::Vec<u8, N>,
        id: u32,
        extra: u8,
        p: &[u8],
    ) {
        if encode_v2(out, self.seq, self.cfg.sysid, self.cfg.compid, id, extra, p) {
            self.seq = self.seq.wrapping_add(1);
        }
    }
}
