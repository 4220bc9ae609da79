//! Thrusters: motor PWM → thrust → body forces and moments, and back.
//!
//! Three pieces, each usable alone, all `no_std` and allocation-free:
//!
//! * [`T200`] — the Blue Robotics T200's published thrust table at a
//!   battery voltage (PWM → N with its dead band, and the inverse).
//! * [`Frame`], [`Mixer`], [`output_pwm`] — ArduSub's `AP_Motors6DOF`
//!   mixing for `FRAME_CONFIG` VECTORED (standard BlueROV2) and
//!   VECTORED_6DOF (Heavy): six pilot commands → motor outputs → PWM.
//! * [`ThrusterLayout`] — where each motor sits and which way it pushes
//!   (the vehicle file's optional `[thrusters]` section): thrusts → body
//!   τ = `[X Y Z K M N]` about CO ([`ThrusterLayout::wrench`]), PWM → τ
//!   ([`ThrusterLayout::wrench_from_pwm`]), and τ → the least-norm thrusts
//!   that give it ([`ThrusterLayout::allocate`]) and their PWM
//!   ([`ThrusterLayout::pwm_for`]).
//!
//! Conventions: body axes x forward, y starboard, z down (SNAME, as the
//! rest of the crate). A motor's `direction` is the unit vector of the
//! force it puts on the vehicle at a positive output — after
//! `MOT_n_DIRECTION`, which corrects the wiring and propeller handedness
//! so that a positive output is the thruster's forward (stronger) side.
//! The force of motor `i` at PWM `p` is therefore
//! `T200(1500 + d_i·(p − 1500))·direction_i` with `d_i = MOT_n_DIRECTION`.
//! [`ThrusterLayout::validate`] checks that every motor pushes the way the
//! frame's factor table expects, so a layout that ArduSub would fly wrongly
//! is a file error. The facts and their sources: `docs/ardusub.md`.
//!
//! ```
//! use dynamics::thrusters::{Command, Mixer, output_pwm, T200};
//! use dynamics::BLUEROV2_HEAVY;
//! let layout = BLUEROV2_HEAVY.thrusters.unwrap();
//! let mixer = Mixer::new(layout.frame);
//! let out = mixer.outputs(&Command { forward: 1.0, ..Command::default() });
//! let pwm = out.map(|o| output_pwm(o) as f64);
//! let tau = layout.wrench_from_pwm(&pwm, &mixer.reverse, &T200::at(layout.voltage));
//! assert!(tau[0] > 100.0 && tau[1].abs() < 1e-9 && tau[5].abs() < 1e-9);
//! ```

mod ardusub;
mod t200;

pub use ardusub::{output_pwm, Command, Factors, Frame, Mixer, FACTOR_NAMES, MAX_MOTORS};
pub use t200::{N_PER_KGF, PWM_MAX, PWM_MIN, PWM_NEUTRAL, T200, TABLE_VOLTS};

use crate::linalg::{cross, V3, V6};
use crate::params::{ParamError, Problem};
use serde::{Deserialize, Serialize};

/// One motor of a layout.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Thruster {
    /// Where it acts, from CO in body axes, m.
    pub position: V3,
    /// Unit vector of its force on the vehicle at a positive output.
    pub direction: V3,
}

const IDLE: Thruster = Thruster {
    position: [0.0; 3],
    direction: [0.0; 3],
};

/// Up to [`MAX_MOTORS`] thrusters, M1 first: a list of fixed capacity
/// (the `[[thrusters.motors]]` tables of the vehicle file).
#[derive(Clone, Copy, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Motors {
    len: u8,
    items: [Thruster; MAX_MOTORS],
}

impl Motors {
    /// A list of the given thrusters; `None` when there are more than
    /// [`MAX_MOTORS`].
    pub const fn new(list: &[Thruster]) -> Option<Motors> {
        if list.len() > MAX_MOTORS {
            return None;
        }
        let mut items = [IDLE; MAX_MOTORS];
        let mut i = 0;
        while i < list.len() {
            items[i] = list[i];
            i += 1;
        }
        Some(Motors {
            len: list.len() as u8,
            items,
        })
    }

    /// The thrusters, M1 first.
    pub fn as_slice(&self) -> &[Thruster] {
        &self.items[..(self.len as usize).min(MAX_MOTORS)]
    }
}

impl core::fmt::Debug for Motors {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
    }
}

impl Serialize for Motors {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeSeq;
        let mut seq = s.serialize_seq(Some(self.as_slice().len()))?;
        for t in self.as_slice() {
            seq.serialize_element(t)?;
        }
        seq.end()
    }
}

impl<'de> Deserialize<'de> for Motors {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Motors;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "a list of at most {MAX_MOTORS} thrusters")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Motors, A::Error> {
                let mut m = Motors {
                    len: 0,
                    items: [IDLE; MAX_MOTORS],
                };
                while let Some(t) = seq.next_element::<Thruster>()? {
                    let i = m.len as usize;
                    if i == MAX_MOTORS {
                        return Err(serde::de::Error::invalid_length(i + 1, &self));
                    }
                    m.items[i] = t;
                    m.len += 1;
                }
                Ok(m)
            }
        }
        d.deserialize_seq(V)
    }
}

/// `[thrusters]`: the frame ArduSub mixes for, the battery voltage of the
/// thrust table, and the motors M1… in ArduSub's order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ThrusterLayout {
    /// `vectored` or `vectored-6dof` (ArduSub's `FRAME_CONFIG` 1 or 2).
    pub frame: Frame,
    /// Battery voltage for the T200 table when a log does not record one, V
    /// (10–20, the table's range).
    pub voltage: f64,
    /// The motors, M1 first; as many as the frame mixes.
    pub motors: Motors,
}

/// The body wrench of a unit force along `t`'s direction at its position.
fn unit_wrench(t: &Thruster) -> V6 {
    let m = cross(&t.position, &t.direction);
    [
        t.direction[0],
        t.direction[1],
        t.direction[2],
        m[0],
        m[1],
        m[2],
    ]
}

/// Which wrench component and sign each of ArduSub's factors drives:
/// roll K, pitch M, yaw N, throttle −Z (up), forward X, lateral Y.
const FACTOR_AXIS: [(usize, f64); 6] =
    [(3, 1.0), (4, 1.0), (5, 1.0), (2, -1.0), (0, 1.0), (1, 1.0)];

fn signed(d: i8) -> f64 {
    if d < 0 {
        -1.0
    } else {
        1.0
    }
}

impl ThrusterLayout {
    /// Checks the section: finite numbers, a voltage within the table,
    /// as many motors as the frame mixes, unit directions (within 1e-3),
    /// and each motor pushing the way the frame's factors expect (every
    /// non-zero factor has the sign of the motor's force or moment on that
    /// axis). Errors name the field, e.g. `thrusters.motors[2]`.
    pub fn validate(&self) -> Result<(), ParamError> {
        let err = |field, index: Option<usize>, value, problem| ParamError {
            field,
            index: index.map(|i| i as u8),
            value,
            problem,
        };
        if !self.voltage.is_finite() {
            return Err(err(
                "thrusters.voltage",
                None,
                self.voltage,
                Problem::NonFinite,
            ));
        }
        let (lo, hi) = (TABLE_VOLTS[0], TABLE_VOLTS[TABLE_VOLTS.len() - 1]);
        if !(self.voltage >= lo && self.voltage <= hi) {
            let p = Problem::OutOfRange { min: lo, max: hi };
            return Err(err("thrusters.voltage", None, self.voltage, p));
        }
        let motors = self.motors.as_slice();
        let expected = self.frame.motors();
        if motors.len() != expected {
            let p = Problem::MotorCount {
                expected: expected as u8,
            };
            return Err(err("thrusters.motors", None, motors.len() as f64, p));
        }
        for (i, t) in motors.iter().enumerate() {
            for v in t.position.iter().chain(t.direction.iter()) {
                if !v.is_finite() {
                    return Err(err("thrusters.motors", Some(i), *v, Problem::NonFinite));
                }
            }
            let d = &t.direction;
            let norm = libm::sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
            if (norm - 1.0).abs() > 1e-3 {
                return Err(err("thrusters.motors", Some(i), norm, Problem::NotUnit));
            }
            let w = unit_wrench(t);
            for (k, f) in self.frame.factors()[i].iter().enumerate() {
                let (axis, sign) = FACTOR_AXIS[k];
                if *f != 0.0 && !(w[axis] * sign * f > 0.0) {
                    let p = Problem::FrameMismatch { factor: k as u8 };
                    return Err(err("thrusters.motors", Some(i), *f, p));
                }
            }
        }
        Ok(())
    }

    /// τ = Σ thrust_i·[direction_i; position_i × direction_i] (N, N·m)
    /// for the thrusts of M1… in N; missing entries are 0, extra ones are
    /// ignored, a thrust that is not finite counts as 0.
    pub fn wrench(&self, thrusts: &[f64]) -> V6 {
        let mut tau = [0.0; 6];
        for (t, &f) in self.motors.as_slice().iter().zip(thrusts) {
            if !f.is_finite() {
                continue;
            }
            let w = unit_wrench(t);
            for k in 0..6 {
                tau[k] += f * w[k];
            }
        }
        tau
    }

    /// τ from the PWM of M1… (µs; as [`T200::thrust`] reads them) with
    /// `MOT_n_DIRECTION` `reverse` (missing entries: normal) at the
    /// thruster map `t200`; a motor without a PWM entry is stopped.
    pub fn wrench_from_pwm(&self, pwm: &[f64], reverse: &[i8], t200: &T200) -> V6 {
        let mut thrusts = [0.0; MAX_MOTORS];
        for (i, &p) in pwm.iter().enumerate().take(MAX_MOTORS) {
            let d = signed(reverse.get(i).copied().unwrap_or(1));
            thrusts[i] = t200.thrust(PWM_NEUTRAL + d * (p - PWM_NEUTRAL));
        }
        self.wrench(&thrusts)
    }

    /// The least-norm thrusts of M1… (N) whose [`ThrusterLayout::wrench`]
    /// is closest to `tau` (least squares where the layout cannot give
    /// every τ, e.g. pitch on the standard frame): `B⁺·τ` for the 6×n
    /// matrix `B` of the motors' unit wrenches, by an eigen-decomposition
    /// of `B·Bᵀ` with directions of no authority dropped. A τ entry that is
    /// not finite counts as 0. Thrust limits are not applied here.
    pub fn allocate(&self, tau: &V6) -> [f64; MAX_MOTORS] {
        let motors = self.motors.as_slice();
        let b: [V6; MAX_MOTORS] =
            core::array::from_fn(|i| motors.get(i).map(unit_wrench).unwrap_or([0.0; 6]));
        let tau: V6 = core::array::from_fn(|k| if tau[k].is_finite() { tau[k] } else { 0.0 });
        let mut g = [[0.0; 6]; 6];
        for w in &b {
            for r in 0..6 {
                for c in 0..6 {
                    g[r][c] += w[r] * w[c];
                }
            }
        }
        let (vals, vecs) = jacobi_eigen(g);
        let largest = vals.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        // λ = B·Bᵀ's pseudo-inverse applied to τ: Σ_k v_k (v_kᵀτ)/λ_k.
        let mut lambda = [0.0; 6];
        for k in 0..6 {
            if vals[k] > 1e-9 * largest && vals[k] > 0.0 {
                let proj: f64 = (0..6).map(|r| vecs[r][k] * tau[r]).sum::<f64>() / vals[k];
                for r in 0..6 {
                    lambda[r] += vecs[r][k] * proj;
                }
            }
        }
        core::array::from_fn(|i| {
            if i < motors.len() {
                (0..6).map(|r| b[i][r] * lambda[r]).sum()
            } else {
                0.0
            }
        })
    }

    /// The PWM of M1… (µs, not rounded) that gives `tau` at `t200`: the
    /// thrusts of [`ThrusterLayout::allocate`] through the inverse map
    /// [`T200::pwm`] and `MOT_n_DIRECTION` `reverse`. Also returns whether
    /// any motor needed more thrust than the table reaches (its PWM is then
    /// the table's strongest). Entries past the frame's motors are 1500.
    pub fn pwm_for(&self, tau: &V6, reverse: &[i8], t200: &T200) -> ([f64; MAX_MOTORS], bool) {
        let thrusts = self.allocate(tau);
        let (min, max) = t200.range();
        let mut saturated = false;
        let mut pwm = [PWM_NEUTRAL; MAX_MOTORS];
        for i in 0..self.motors.as_slice().len().min(MAX_MOTORS) {
            let f = thrusts[i];
            saturated |= f < min || f > max;
            let d = signed(reverse.get(i).copied().unwrap_or(1));
            pwm[i] = PWM_NEUTRAL + d * (t200.pwm(f) - PWM_NEUTRAL);
        }
        (pwm, saturated)
    }
}

/// Eigenvalues and eigenvectors (columns) of a symmetric 6×6 matrix by
/// cyclic Jacobi rotations (at most 50 sweeps; a 6×6 converges in under
/// ten).
fn jacobi_eigen(mut a: [[f64; 6]; 6]) -> ([f64; 6], [[f64; 6]; 6]) {
    let mut v = [[0.0; 6]; 6];
    for i in 0..6 {
        v[i][i] = 1.0;
    }
    for _ in 0..50 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for p in 0..6 {
            diag += a[p][p] * a[p][p];
            for q in p + 1..6 {
                off += a[p][q] * a[p][q];
            }
        }
        if !(off > 1e-30 * diag) {
            break;
        }
        for p in 0..6 {
            for q in p + 1..6 {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = if theta >= 0.0 { 1.0 } else { -1.0 }
                    / (theta.abs() + libm::sqrt(theta * theta + 1.0));
                let c = 1.0 / libm::sqrt(t * t + 1.0);
                let s = t * c;
                for k in 0..6 {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..6 {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for k in 0..6 {
                    let (vkp, vkq) = (v[k][p], v[k][q]);
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
        }
    }
    (core::array::from_fn(|i| a[i][i]), v)
}

#[cfg(test)]
mod tests;
