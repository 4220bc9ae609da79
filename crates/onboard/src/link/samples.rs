//! Each decoded message into the tick's samples: the time-stamp checks,
//! the units, the DVL's validity, and the autopilot's clock.

use super::*;

impl<T: ThrustMap> Link<T> {
    /// Whether time stamp `t` comes after `last` (`None`: the first).
    fn after<U: Into<u64> + Copy>(last: Option<U>, t: U) -> bool {
        last.is_none_or(|l| t.into() > l.into())
    }

    pub(super) fn handle(&mut self, m: Message) {
        match m {
            Message::Attitude {
                time_ms,
                attitude,
                rates,
            } => self.attitude_sample(time_ms, Ahrs { attitude, rates }),
            Message::Imu { id, time_us, gyro } => {
                let k = (id == messages::SCALED_IMU2) as usize;
                if self.accept(Self::after(self.t_imu[k], time_us)) {
                    self.t_imu[k] = Some(time_us);
                    self.gyro = Some(gyro);
                    self.age[IMU] = 0;
                }
            }
            Message::Pressure { time_ms, hpa } => {
                if self.accept(Self::after(self.t_press, time_ms)) {
                    self.t_press = Some(time_ms);
                    let c = &self.cfg;
                    self.depth =
                        Some((hpa - c.surface_hpa) * 100.0 / (c.water_density * c.gravity));
                    self.age[PRESS] = 0;
                }
            }
            Message::Servo { time_us, pwm, port } => {
                // u32 µs wraps after 71 min: compare by difference.
                let newer = self
                    .t_servo
                    .is_none_or(|l| (time_us.wrapping_sub(l) as i32) > 0);
                if port == 0 && self.accept(newer) {
                    self.t_servo = Some(time_us);
                    if let Some(w) = self.map.wrench(&pwm) {
                        self.tau = [w[0], w[2], w[5]];
                        self.age[SERVO] = 0;
                    }
                }
            }
            Message::PositionDelta {
                time_us,
                dt_us,
                delta,
                confidence,
            } => {
                if self.accept(Self::after(self.t_delta, time_us)) {
                    self.t_delta = Some(time_us);
                    let c = &self.cfg;
                    if confidence >= c.dvl_min_confidence
                        && dt_us > 0
                        && dt_us <= c.dvl_max_interval_us
                    {
                        let s = 1e6 / dt_us as f32;
                        self.dvl_sample([delta[0] * s, delta[1] * s, delta[2] * s]);
                    } else {
                        self.drops.dvl_invalid = self.drops.dvl_invalid.saturating_add(1);
                    }
                }
            }
            Message::SpeedEstimate {
                time_us,
                velocity,
                variance,
            } => {
                if self.accept(Self::after(self.t_speed, time_us)) {
                    self.t_speed = Some(time_us);
                    let max = self.cfg.dvl_max_variance;
                    if variance[0].is_nan() || variance.iter().all(|v| *v <= max) {
                        self.dvl_sample(crate::ned_to_body(&self.attitude, &velocity));
                    } else {
                        self.drops.dvl_invalid = self.drops.dvl_invalid.saturating_add(1);
                    }
                }
            }
            Message::Other => {}
        }
    }

    /// `ok`, counting a sample out of order when it is not.
    fn accept(&mut self, ok: bool) -> bool {
        if !ok {
            self.drops.old = self.drops.old.saturating_add(1);
        }
        ok
    }

    fn dvl_sample(&mut self, v: [f32; 3]) {
        self.dvl = Some(v);
        self.age[DVL] = 0;
    }

    pub(super) fn apply_attitude(&mut self, a: Ahrs) {
        self.attitude = a.attitude;
        self.ahrs = Some(a);
        self.age[ATT] = 0;
    }

    fn attitude_sample(&mut self, t: u32, a: Ahrs) {
        if let Some(last) = self.t_att {
            let d = t.wrapping_sub(last) as i32;
            // Far back, and after the previous far-back one: a clock that
            // started again, once [`REBOOT_AFTER`] such in a row say so
            // (a single replayed frame does not).
            if d < -REBOOT_MS {
                let n = match self.reboot {
                    Some((p, n)) if (t.wrapping_sub(p) as i32) > 0 => n + 1,
                    _ => 1,
                };
                self.reboot = Some((t, n));
                if n < REBOOT_AFTER {
                    self.drops.old = self.drops.old.saturating_add(1);
                    return;
                }
                // The autopilot restarted: its clock starts again.
                self.drops.clock_jumps = self.drops.clock_jumps.saturating_add(1);
                self.t_imu = [None; 2];
                self.t_press = None;
                self.t_servo = None;
                self.next_ms = None;
            } else if d <= 0 {
                self.drops.old = self.drops.old.saturating_add(1);
                return;
            }
        }
        self.reboot = None;
        self.t_att = Some(t);
        if self.cfg.clock == Clock::External {
            return self.apply_attitude(a);
        }
        let tick = self.cfg.tick_ms.max(1);
        match self.next_ms {
            None => {
                self.next_ms = Some(t.wrapping_add(tick));
                self.apply_attitude(a);
            }
            Some(next) if (t.wrapping_sub(next) as i32) < 0 => self.apply_attitude(a),
            Some(next) => {
                let behind = t.wrapping_sub(next) / tick + 1;
                if behind > MAX_CATCHUP {
                    self.drops.clock_jumps = self.drops.clock_jumps.saturating_add(1);
                    self.next_ms = Some(t);
                    self.due = 1;
                } else {
                    self.due = behind;
                }
                self.pending = Some(a);
            }
        }
    }
}
