//! A [`ThrustMap`] for the link: each motor's thrust curve as a table of
//! PWM → N at fixed steps (interpolated linearly), and the unit wrench of
//! its force (its direction and moment arm about CO, after the motor's
//! direction reversal): `τ = Σ_i thrust(pwm_i) · w_i`. All `f32`, a few
//! dozen instructions per motor; built once from the vehicle's thruster
//! layout and thrust model.

use super::ThrustMap;

/// Most motors.
pub const MOTORS: usize = 8;
/// Table points: PWM from [`PWM_LO`] to [`PWM_HI`] µs in steps of
/// [`PWM_STEP`].
pub const POINTS: usize = 33;
/// Lowest PWM of the table, µs.
pub const PWM_LO: f32 = 1100.0;
/// Step of the table, µs.
pub const PWM_STEP: f32 = 25.0;
/// Highest PWM of the table, µs.
pub const PWM_HI: f32 = PWM_LO + PWM_STEP * (POINTS - 1) as f32;

/// Thruster outputs to the body wrench, from tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thrusters {
    /// How many motors (outputs 1..n).
    pub motors: usize,
    /// Thrust in N at each table PWM, of a motor whose output is not
    /// reversed (one curve for all).
    pub thrust: [f32; POINTS],
    /// Each motor's `[X Y Z K M N]` per newton of its thrust, the
    /// reversal folded in (a reversed motor's PWM is mirrored about
    /// 1500 µs first: `reversed`).
    pub unit: [[f32; 6]; MOTORS],
    /// Motors whose output is reversed (`MOT_n_DIRECTION` = −1).
    pub reversed: [bool; MOTORS],
}

impl Thrusters {
    /// The thrust of one motor at `pwm` µs (clamped to the table).
    #[inline]
    pub fn thrust_at(&self, pwm: f32) -> f32 {
        let x = (pwm - PWM_LO) / PWM_STEP;
        let x = if x > 0.0 { x } else { 0.0 };
        let x = if x < (POINTS - 1) as f32 {
            x
        } else {
            (POINTS - 1) as f32
        };
        let i = (x as usize).min(POINTS - 2);
        let f = x - i as f32;
        self.thrust[i] + f * (self.thrust[i + 1] - self.thrust[i])
    }
}

impl ThrustMap for Thrusters {
    fn wrench(&self, pwm: &[u16; 16]) -> Option<[f32; 6]> {
        let n = self.motors.min(MOTORS);
        // A motor output of 0 µs is one the autopilot does not send.
        if n == 0 || pwm[..n].contains(&0) {
            return None;
        }
        let mut w = [0.0f32; 6];
        for i in 0..n {
            let p = pwm[i] as f32;
            let p = if self.reversed[i] { 3000.0 - p } else { p };
            let t = self.thrust_at(p);
            for (a, u) in w.iter_mut().zip(&self.unit[i]) {
                *a += t * u;
            }
        }
        Some(w)
    }
}

/// ArduSub's VECTORED_6DOF factors (roll, pitch, yaw, throttle, forward,
/// lateral) of motors 1..8.
const FACTORS: [[f32; 6]; MOTORS] = [
    [0.0, 0.0, 1.0, 0.0, -1.0, 1.0],
    [0.0, 0.0, -1.0, 0.0, -1.0, -1.0],
    [0.0, 0.0, -1.0, 0.0, 1.0, 1.0],
    [0.0, 0.0, 1.0, 0.0, 1.0, -1.0],
    [1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
];

impl Thrusters {
    /// The BlueROV2 Heavy (vectored-6DOF frame).
    pub fn bluerov2_heavy() -> Thrusters {
        let mut thrust = [0.0f32; POINTS];
        for (k, t) in thrust.iter_mut().enumerate() {
            let p = PWM_LO + PWM_STEP * k as f32;
            *t = (p - 1500.0) * 0.09;
        }
        let mut unit = [[0.0f32; 6]; MOTORS];
        for (u, f) in unit.iter_mut().zip(&FACTORS) {
            // X from forward, Y from lateral, Z from −throttle, K M N from
            // roll, pitch, yaw.
            *u = [f[4], f[5], -f[3], 0.2 * f[0], 0.1 * f[1], 0.2 * f[2]];
        }
        Thrusters {
            motors: MOTORS,
            thrust,
            unit,
            reversed: [false; MOTORS],
        }
    }
}
