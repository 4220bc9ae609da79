//! ArduSub's thruster mixing (`AP_Motors6DOF`, ArduSub 4.1): the factor
//! table of each supported `FRAME_CONFIG`, the mixer that turns the pilot's
//! six normalised commands into motor outputs, and the output → PWM map.
//! `docs/ardusub.md` gives the tables and the source.

/// Most motors of a supported frame.
pub const MAX_MOTORS: usize = 8;

/// A motor's factors, in ArduSub's order: roll, pitch, yaw, throttle,
/// forward, lateral.
pub type Factors = [f64; 6];

/// A supported ArduSub frame (`FRAME_CONFIG`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Frame {
    /// `FRAME_CONFIG` 1, the standard BlueROV2: four vectored horizontal
    /// thrusters, two vertical.
    #[serde(rename = "vectored")]
    Vectored,
    /// `FRAME_CONFIG` 2, the BlueROV2 Heavy: four vectored horizontal
    /// thrusters, four vertical.
    #[serde(rename = "vectored-6dof")]
    Vectored6Dof,
}

const HORIZONTAL: [Factors; 4] = [
    [0.0, 0.0, 1.0, 0.0, -1.0, 1.0],
    [0.0, 0.0, -1.0, 0.0, -1.0, -1.0],
    [0.0, 0.0, -1.0, 0.0, 1.0, 1.0],
    [0.0, 0.0, 1.0, 0.0, 1.0, -1.0],
];

const VECTORED: [Factors; 6] = [
    HORIZONTAL[0],
    HORIZONTAL[1],
    HORIZONTAL[2],
    HORIZONTAL[3],
    [1.0, 0.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, 0.0, 0.0, -1.0, 0.0, 0.0],
];

const VECTORED_6DOF: [Factors; 8] = [
    HORIZONTAL[0],
    HORIZONTAL[1],
    HORIZONTAL[2],
    HORIZONTAL[3],
    [1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, -1.0, 0.0, -1.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
    [-1.0, 1.0, 0.0, -1.0, 0.0, 0.0],
];

/// ArduSub's names of the factors, in [`Factors`] order.
pub const FACTOR_NAMES: [&str; 6] = ["roll", "pitch", "yaw", "throttle", "forward", "lateral"];

impl Frame {
    /// The frame of a `FRAME_CONFIG` value; `None` for the frames rovnet
    /// does not know (0 BLUEROV1, 3 VECTORED_6DOF_90DEG, 4–6 SIMPLEROV,
    /// 7 CUSTOM).
    pub fn from_frame_config(value: i64) -> Option<Frame> {
        match value {
            1 => Some(Frame::Vectored),
            2 => Some(Frame::Vectored6Dof),
            _ => None,
        }
    }

    /// Its `FRAME_CONFIG` value.
    pub fn frame_config(self) -> u8 {
        match self {
            Frame::Vectored => 1,
            Frame::Vectored6Dof => 2,
        }
    }

    /// ArduSub's name of the frame.
    pub fn name(self) -> &'static str {
        match self {
            Frame::Vectored => "VECTORED",
            Frame::Vectored6Dof => "VECTORED_6DOF",
        }
    }

    /// How many motors it mixes.
    pub fn motors(self) -> usize {
        self.factors().len()
    }

    /// The factors of motors M1, M2, … in order.
    pub fn factors(self) -> &'static [Factors] {
        match self {
            Frame::Vectored => &VECTORED,
            Frame::Vectored6Dof => &VECTORED_6DOF,
        }
    }
}

/// The pilot's (or the attitude controller's) six commands, each in
/// [-1, 1]: roll right, pitch up (nose up), yaw right (clockwise seen from
/// above), throttle up (ascend), forward, lateral right — ArduSub's signs.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Command {
    /// Roll, + rolls to starboard.
    pub roll: f64,
    /// Pitch, + raises the nose.
    pub pitch: f64,
    /// Yaw, + turns clockwise seen from above.
    pub yaw: f64,
    /// Throttle, + ascends.
    pub throttle: f64,
    /// Forward, + surges ahead.
    pub forward: f64,
    /// Lateral, + moves to starboard.
    pub lateral: f64,
}

fn unit(x: f64) -> f64 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(-1.0, 1.0)
    }
}

/// ArduSub's mixer for one frame: `MOT_n_DIRECTION` and `MOT_FV_CPLNG_K`.
///
/// ```
/// use dynamics::thrusters::{Command, Frame, Mixer};
/// let m = Mixer::new(Frame::Vectored6Dof);
/// let out = m.outputs(&Command { forward: 0.5, ..Command::default() });
/// assert_eq!(&out[..4], &[-0.5, -0.5, 0.5, 0.5]);
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Mixer {
    /// The frame class whose motor layout and mixing factors the mixer
    /// uses.
    pub frame: Frame,
    /// `MOT_n_DIRECTION` of M1…: a negative value reverses the motor.
    pub reverse: [i8; MAX_MOTORS],
    /// `MOT_FV_CPLNG_K` (VECTORED only; ArduSub's default 1.0): how much
    /// throttle limits the rear vectored thrusters' forward output.
    pub fv_coupling: f64,
}

impl Mixer {
    /// The frame's mixer with every motor normal and ArduSub's default
    /// coupling factor.
    pub fn new(frame: Frame) -> Mixer {
        Mixer {
            frame,
            reverse: [1; MAX_MOTORS],
            fv_coupling: 1.0,
        }
    }

    fn sign(&self, i: usize) -> f64 {
        if self.reverse[i] < 0 {
            -1.0
        } else {
            1.0
        }
    }

    /// Motor outputs in [-1, 1] for M1… (entries past the frame's motors
    /// are 0), as `output_armed_stabilizing_vectored[_6dof]` computes them;
    /// commands are clamped to [-1, 1], a command that is not a number is 0.
    pub fn outputs(&self, c: &Command) -> [f64; MAX_MOTORS] {
        let (roll, pitch, yaw) = (unit(c.roll), unit(c.pitch), unit(c.yaw));
        let (throttle, forward, lateral) = (unit(c.throttle), unit(c.forward), unit(c.lateral));
        let factors = self.frame.factors();
        let mut out = [0.0; MAX_MOTORS];
        match self.frame {
            Frame::Vectored => {
                let k = if self.fv_coupling.is_finite() {
                    self.fv_coupling
                } else {
                    1.0
                };
                let limit = (1.0 - k * throttle.abs()).max(0.0);
                // The rear thrusters for the direction of travel: M1, M2
                // when backing, M3, M4 when going ahead.
                const COUPLING: [f64; MAX_MOTORS] = [-1.0, -1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 0.0];
                for (i, f) in factors.iter().enumerate() {
                    let rpy = roll * f[0] + pitch * f[1] + yaw * f[2];
                    let d = COUPLING[i];
                    let fwd = if forward != 0.0 && d != 0.0 && (forward < 0.0) == (d < 0.0) {
                        forward.clamp(-limit, limit)
                    } else {
                        forward
                    };
                    let linear = throttle * f[3] + fwd * f[4] + lateral * f[5];
                    out[i] = (self.sign(i) * (rpy + linear)).clamp(-1.0, 1.0);
                }
            }
            Frame::Vectored6Dof => {
                let rpt = |f: &Factors| roll * f[0] + pitch * f[1] + throttle * f[3];
                let yfl = |f: &Factors| yaw * f[2] + forward * f[4] + lateral * f[5];
                let mut rpt_max = 1.0f64;
                let mut yfl_max = 1.0f64;
                for f in factors {
                    rpt_max = rpt_max.max(rpt(f).abs());
                    yfl_max = yfl_max.max(yfl(f).abs());
                }
                for (i, f) in factors.iter().enumerate() {
                    let v = rpt(f) / rpt_max + yfl(f) / yfl_max;
                    out[i] = (self.sign(i) * v).clamp(-1.0, 1.0);
                }
            }
        }
        out
    }
}

/// The PWM ArduSub writes for a motor output: `1500 + 400·output`, cut
/// down to a whole µs as the firmware's float-to-integer conversion does,
/// within 1100–1900 µs (`MOT_PWM_MIN`/`MAX`'s defaults). An output that is
/// not a number is neutral.
pub fn output_pwm(output: f64) -> u16 {
    if output.is_nan() {
        return 1500;
    }
    libm::floor(1500.0 + 400.0 * output.clamp(-1.0, 1.0)) as u16
}
