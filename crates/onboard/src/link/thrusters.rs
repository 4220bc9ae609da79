//! A [`ThrustMap`] for the link: `dynamics::thrusters` (the T200's thrust
//! table at a battery voltage, a vehicle's thruster layout, ArduSub's
//! `MOT_n_DIRECTION`) turned into `f32` tables: the thrust at each of the
//! T200 table's PWM points (interpolated linearly between them, as the
//! table is), and each motor's unit wrench (its direction and moment arm
//! about CO): `τ = Σ_i thrust(pwm_i) · w_i`, a few dozen instructions per
//! motor on a Cortex-M4F, where `dynamics`' `f64` arithmetic would be
//! emulated in software. [`Thrusters::from_layout`] builds them (on the
//! host, or in a build script that writes them into an image's flash).

use super::ThrustMap;

/// The most motors a thrust map drives (the rest of a layout is ignored).
pub const MOTORS: usize = 8;
/// Table points: PWM from [`PWM_LO`] to [`PWM_HI`] µs in steps of
/// [`PWM_STEP`] (the T200 table's).
pub const POINTS: usize = 201;
/// Lowest PWM of the table, µs.
pub const PWM_LO: f32 = 1100.0;
/// Step of the table, µs.
pub const PWM_STEP: f32 = 4.0;
/// The unit of [`Thrusters::thrust`], N.
pub const CENTI: f32 = 0.01;
/// Highest PWM of the table, µs.
pub const PWM_HI: f32 = PWM_LO + PWM_STEP * (POINTS - 1) as f32;

/// Thruster outputs to the body wrench, from tables.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thrusters {
    /// How many motors (outputs 1..n).
    pub motors: usize,
    /// Thrust at each table PWM in units of [`CENTI`] N, of a motor
    /// whose output is not reversed (one curve for all): the T200 table's
    /// precision (its kgf to three decimals), in half the flash.
    pub thrust: [i16; POINTS],
    /// Each motor's `[X Y Z K M N]` per newton of its thrust, the
    /// reversal folded in (a reversed motor's PWM is mirrored about
    /// 1500 µs first: `reversed`).
    pub unit: [[f32; 6]; MOTORS],
    /// Motors whose output is reversed (`MOT_n_DIRECTION` = −1).
    pub reversed: [bool; MOTORS],
}

impl Thrusters {
    /// The tables of `layout`'s motors with `MOT_n_DIRECTION` `reverse`
    /// (missing entries: normal) and the thrust map `t200`.
    pub fn from_layout(
        layout: &dynamics::thrusters::ThrusterLayout,
        reverse: &[i8],
        t200: &dynamics::thrusters::T200,
    ) -> Thrusters {
        let mut thrust = [0i16; POINTS];
        for (k, t) in thrust.iter_mut().enumerate() {
            let n = t200.thrust(PWM_LO as f64 + PWM_STEP as f64 * k as f64);
            *t = libm::round(n / CENTI as f64).clamp(i16::MIN as f64, i16::MAX as f64) as i16;
        }
        let n = layout.motors.as_slice().len().min(MOTORS);
        let mut unit = [[0.0f32; 6]; MOTORS];
        let mut reversed = [false; MOTORS];
        for i in 0..n {
            let mut one = [0.0f64; MOTORS];
            one[i] = 1.0;
            unit[i] = layout.wrench(&one).map(|w| w as f32);
            reversed[i] = reverse.get(i).is_some_and(|d| *d < 0);
        }
        Thrusters {
            motors: n,
            thrust,
            unit,
            reversed,
        }
    }

    /// `layout` as ArduSub flies it by default (every motor normal), at
    /// the layout's battery voltage.
    pub fn of(layout: &dynamics::thrusters::ThrusterLayout) -> Thrusters {
        let mixer = dynamics::thrusters::Mixer::new(layout.frame);
        let t200 = dynamics::thrusters::T200::at(layout.voltage);
        Self::from_layout(layout, &mixer.reverse, &t200)
    }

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
        let (a, b) = (self.thrust[i] as f32, self.thrust[i + 1] as f32);
        (a + f * (b - a)) * CENTI
    }
}

impl ThrustMap for &Thrusters {
    fn wrench(&self, pwm: &[u16; 16]) -> Option<[f32; 6]> {
        (**self).wrench(pwm)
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
