//! Vehicle parameters: the serde struct behind the vehicle TOML file
//! (`docs/formats.md` §2), its validation, and the two presets.
//!
//! All hydrodynamic quantities are stored as **magnitudes ≥ 0**; the SNAME
//! derivatives (X_u, X_u|u|, X_u̇, …) are their negatives.

use crate::thrusters::{Frame, Motors, Thruster, ThrusterLayout};
use serde::{Deserialize, Serialize};

/// A short vehicle name stored inline (no allocation), at most
/// [`Name::CAPACITY`] bytes of UTF-8.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct Name {
    len: u8,
    bytes: [u8; Name::CAPACITY],
}

impl Name {
    /// Maximum length in bytes.
    pub const CAPACITY: usize = 32;

    /// A name from a string; `None` when it is longer than the capacity.
    pub const fn new(s: &str) -> Option<Name> {
        let b = s.as_bytes();
        if b.len() > Self::CAPACITY {
            return None;
        }
        let mut bytes = [0u8; Self::CAPACITY];
        let mut i = 0;
        while i < b.len() {
            bytes[i] = b[i];
            i += 1;
        }
        Some(Name {
            len: b.len() as u8,
            bytes,
        })
    }

    /// The name as a string slice.
    pub fn as_str(&self) -> &str {
        // Always valid: built only from a `&str` cut at its full length.
        core::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
}

impl core::fmt::Debug for Name {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        core::fmt::Debug::fmt(self.as_str(), f)
    }
}

impl core::fmt::Display for Name {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl Serialize for Name {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for Name {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Name;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                write!(f, "a string of at most {} bytes", Name::CAPACITY)
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<Name, E> {
                Name::new(v).ok_or_else(|| E::invalid_length(v.len(), &self))
            }
        }
        d.deserialize_str(V)
    }
}

/// `[environment]`: the water.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    /// Water density ρ, kg/m³.
    pub rho: f64,
    /// Gravity g, m/s².
    pub g: f64,
}

/// `[rigid_body]`: mass properties about the origin CO.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidBody {
    /// Mass m, kg.
    pub mass: f64,
    /// Displaced volume ∇, m³ (buoyancy B = ρ·g·∇).
    pub volume: f64,
    /// Centre of gravity from CO, body axes, m.
    pub r_g: [f64; 3],
    /// Centre of buoyancy from CO, body axes, m.
    pub r_b: [f64; 3],
    /// Principal moments Ix, Iy, Iz about CO, kg·m².
    pub inertia: [f64; 3],
    /// Products Ixy, Ixz, Iyz; `I = [[Ix,−Ixy,−Ixz],[−Ixy,Iy,−Iyz],[−Ixz,−Iyz,Iz]]`.
    pub products_of_inertia: [f64; 3],
}

/// `[hydrodynamics]`: added mass and damping magnitudes, SNAME order.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hydrodynamics {
    /// Diagonal added mass (u v w p q r), kg or kg·m².
    pub added_mass: [f64; 6],
    /// Linear damping magnitudes.
    pub linear_damping: [f64; 6],
    /// Quadratic damping magnitudes.
    pub quadratic_damping: [f64; 6],
}

/// `[actuation]`: what the thrusters can deliver.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuation {
    /// Largest |τ| per DOF (N, N·m); 0 means the DOF is not actuated.
    pub tau_max: [f64; 6],
}

/// A whole vehicle file.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleParams {
    /// The vehicle's name (at most [`Name::CAPACITY`] bytes), e.g. `zak110`.
    pub name: Name,
    /// `[environment]`: water density and gravity.
    pub environment: Environment,
    /// `[rigid_body]`: mass, volume, centres of gravity and buoyancy,
    /// inertia.
    pub rigid_body: RigidBody,
    /// Added mass and damping.
    pub hydrodynamics: Hydrodynamics,
    /// `[actuation]`: the largest generalised force per DOF.
    pub actuation: Actuation,
    /// Where the thrusters sit and how ArduSub mixes them (optional; what
    /// `rovnet import` turns motor PWM into τ with).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub thrusters: Option<ThrusterLayout>,
}

/// What is wrong with a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Problem {
    /// NaN or infinite.
    NonFinite,
    /// A magnitude below zero.
    Negative,
    /// Must be strictly positive.
    NotPositive,
    /// `M_RB + M_A` (or `M_RB` alone) is not symmetric positive definite.
    NotPositiveDefinite,
    /// Outside the range the value is defined for.
    OutOfRange {
        /// Lowest value the field may take (inclusive).
        min: f64,
        /// Highest value the field may take (inclusive).
        max: f64,
    },
    /// A thruster list of the wrong length for its frame (the value is the
    /// length given).
    MotorCount {
        /// How many motors the frame mixes.
        expected: u8,
    },
    /// A thruster direction that is not a unit vector (the value is its
    /// length).
    NotUnit,
    /// A thruster pushes against the frame's factor table: its force or
    /// moment on this factor's axis has the other sign, or none (the value
    /// is the factor).
    FrameMismatch {
        /// Which factor, in ArduSub's order (see
        /// [`crate::thrusters::FACTOR_NAMES`]).
        factor: u8,
    },
}

/// A parameter failed validation: which field (TOML path), which element,
/// the value, and why.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct ParamError {
    /// Dotted TOML path, e.g. `"hydrodynamics.linear_damping"`.
    pub field: &'static str,
    /// Index into an array field, if any.
    pub index: Option<u8>,
    /// The offending value (NaN for matrix-level problems).
    pub value: f64,
    /// What is wrong.
    pub problem: Problem,
}

impl core::fmt::Display for ParamError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.field)?;
        if let Some(i) = self.index {
            write!(f, "[{i}]")?;
        }
        match self.problem {
            Problem::NonFinite => write!(f, ": must be a finite number (got {})", self.value),
            Problem::Negative => write!(f, ": must be >= 0 (got {})", self.value),
            Problem::NotPositive => write!(f, ": must be > 0 (got {})", self.value),
            Problem::NotPositiveDefinite => {
                write!(f, ": the mass matrix is not symmetric positive definite")
            }
            Problem::OutOfRange { min, max } => {
                write!(f, ": must be within {min}..{max} (got {})", self.value)
            }
            Problem::MotorCount { expected } => write!(
                f,
                ": the frame mixes {expected} motors (got {})",
                self.value
            ),
            Problem::NotUnit => write!(
                f,
                ": direction must be a unit vector (its length is {})",
                self.value
            ),
            Problem::FrameMismatch { factor } => {
                let name = crate::thrusters::FACTOR_NAMES
                    .get(factor as usize)
                    .copied()
                    .unwrap_or("?");
                write!(
                    f,
                    ": its {name} factor in the frame is {:+} but its position and direction push {name} the other way or not at all",
                    self.value
                )
            }
        }
    }
}

fn check(
    field: &'static str,
    index: Option<u8>,
    value: f64,
    min: Option<Problem>,
) -> Result<(), ParamError> {
    let err = |problem| ParamError {
        field,
        index,
        value,
        problem,
    };
    if !value.is_finite() {
        return Err(err(Problem::NonFinite));
    }
    match min {
        Some(Problem::Negative) if value < 0.0 => Err(err(Problem::Negative)),
        Some(Problem::NotPositive) if value <= 0.0 => Err(err(Problem::NotPositive)),
        _ => Ok(()),
    }
}

fn check_all(field: &'static str, values: &[f64], min: Option<Problem>) -> Result<(), ParamError> {
    for (i, &v) in values.iter().enumerate() {
        check(field, Some(i as u8), v, min)?;
    }
    Ok(())
}

impl VehicleParams {
    /// Checks every number: finite, magnitudes ≥ 0, ρ, g, m > 0. (The mass
    /// matrix is checked by [`crate::Vehicle::new`], which builds it.)
    pub fn validate_fields(&self) -> Result<(), ParamError> {
        use Problem::*;
        check(
            "environment.rho",
            None,
            self.environment.rho,
            Some(NotPositive),
        )?;
        check("environment.g", None, self.environment.g, Some(NotPositive))?;
        let rb = &self.rigid_body;
        check("rigid_body.mass", None, rb.mass, Some(NotPositive))?;
        check("rigid_body.volume", None, rb.volume, Some(Negative))?;
        check_all("rigid_body.r_g", &rb.r_g, None)?;
        check_all("rigid_body.r_b", &rb.r_b, None)?;
        check_all("rigid_body.inertia", &rb.inertia, Some(Negative))?;
        check_all(
            "rigid_body.products_of_inertia",
            &rb.products_of_inertia,
            None,
        )?;
        let h = &self.hydrodynamics;
        check_all("hydrodynamics.added_mass", &h.added_mass, Some(Negative))?;
        check_all(
            "hydrodynamics.linear_damping",
            &h.linear_damping,
            Some(Negative),
        )?;
        check_all(
            "hydrodynamics.quadratic_damping",
            &h.quadratic_damping,
            Some(Negative),
        )?;
        check_all("actuation.tau_max", &self.actuation.tau_max, Some(Negative))?;
        if let Some(t) = &self.thrusters {
            t.validate()?;
        }
        Ok(())
    }

    /// Weight W = m·g, N.
    pub fn weight(&self) -> f64 {
        self.rigid_body.mass * self.environment.g
    }

    /// Buoyancy B = ρ·g·∇, N.
    pub fn buoyancy(&self) -> f64 {
        self.environment.rho * self.environment.g * self.rigid_body.volume
    }

    /// The same vehicle made exactly neutrally buoyant (∇ = m/ρ): handy in
    /// tests that need a vehicle which neither rises nor sinks.
    pub fn neutrally_buoyant(mut self) -> Self {
        self.rigid_body.volume = self.rigid_body.mass / self.environment.rho;
        self
    }
}

const fn name(s: &str) -> Name {
    match Name::new(s) {
        Some(n) => n,
        None => panic!("preset name too long"),
    }
}

/// The paper's vehicle (`docs/model.md` §3.1): m = 110 kg, 1.5 × 0.75 × 0.75 m,
/// actuated in surge, heave and yaw.
pub const ZAK110: VehicleParams = VehicleParams {
    name: name("zak110"),
    environment: Environment {
        rho: 1025.0,
        g: 9.81,
    },
    rigid_body: RigidBody {
        mass: 110.0,
        volume: 0.10946,
        r_g: [0.0, 0.0, 0.05],
        r_b: [0.0, 0.0, -0.05],
        inertia: [7.219, 18.047, 18.047],
        products_of_inertia: [0.0, 0.0, 0.0],
    },
    hydrodynamics: Hydrodynamics {
        added_mass: [40.392, 95.601, 95.601, 8.963, 19.819, 19.819],
        linear_damping: [24.867, 40.039, 241.997, 6.272, 26.753, 28.553],
        quadratic_damping: [250.381, 570.312, 604.992, 15.495, 67.109, 63.451],
    },
    actuation: Actuation {
        tau_max: [460.0, 0.0, 300.0, 0.0, 0.0, 120.0],
    },
    thrusters: None,
};

/// BlueROV2 Heavy (von Benzon et al., JMSE 10(12):1898, 2022, Table A1),
/// pure-axis thrust limits from eight T200 thrusters (±30.4 N each): four
/// vectored horizontal ones at 45° (X, Y, N) and four vertical ones (Z, and
/// K and M through their lever arms of about 0.22 m and 0.12 m).
pub const BLUEROV2_HEAVY: VehicleParams = VehicleParams {
    name: name("bluerov2-heavy"),
    environment: Environment {
        rho: 1000.0,
        g: 9.82,
    },
    rigid_body: RigidBody {
        mass: 13.5,
        volume: 0.0134,
        r_g: [0.0, 0.0, 0.0],
        r_b: [0.0, 0.0, -0.01],
        inertia: [0.26, 0.23, 0.37],
        products_of_inertia: [0.0, 0.0, 0.0],
    },
    hydrodynamics: Hydrodynamics {
        added_mass: [6.36, 7.12, 18.68, 0.189, 0.135, 0.222],
        linear_damping: [13.7, 0.0, 33.0, 0.0, 0.8, 0.0],
        quadratic_damping: [141.0, 217.0, 190.0, 1.19, 0.47, 1.5],
    },
    actuation: Actuation {
        tau_max: [86.0, 86.0, 122.0, 26.5, 14.6, 23.0],
    },
    thrusters: Some(HEAVY_THRUSTERS),
};

const H: f64 = core::f64::consts::FRAC_1_SQRT_2;

const fn thruster(position: [f64; 3], direction: [f64; 3]) -> Thruster {
    Thruster {
        position,
        direction,
    }
}

const fn motors(list: &[Thruster]) -> Motors {
    match Motors::new(list) {
        Some(m) => m,
        None => panic!("too many thrusters"),
    }
}

/// The BlueROV2 Heavy's eight T200s (`FRAME_CONFIG` 2, VECTORED_6DOF) in
/// body axes (x forward, y starboard, z down) from the geometry of
/// `clydemcqueen/bluerov2_gz`'s Gazebo model (`docs/ardusub.md`): M1–M4
/// horizontal at 45° at the corners, M5–M8 vertical pushing down at a
/// positive output; 16 V, a charged 4S battery.
pub const HEAVY_THRUSTERS: ThrusterLayout = ThrusterLayout {
    frame: Frame::Vectored6Dof,
    voltage: 16.0,
    motors: motors(&[
        thruster([0.14, 0.092, 0.0], [-H, H, 0.0]),
        thruster([0.14, -0.092, 0.0], [-H, -H, 0.0]),
        thruster([-0.15, 0.092, 0.0], [H, H, 0.0]),
        thruster([-0.15, -0.092, 0.0], [H, -H, 0.0]),
        thruster([0.118, 0.215, -0.064], [0.0, 0.0, 1.0]),
        thruster([0.118, -0.215, -0.064], [0.0, 0.0, 1.0]),
        thruster([-0.118, 0.215, -0.064], [0.0, 0.0, 1.0]),
        thruster([-0.118, -0.215, -0.064], [0.0, 0.0, 1.0]),
    ]),
};

/// The standard BlueROV2's six T200s (`FRAME_CONFIG` 1, VECTORED), from
/// the same model: M1–M4 as on the Heavy, M5 and M6 vertical on either
/// side; 16 V.
pub const VECTORED_THRUSTERS: ThrusterLayout = ThrusterLayout {
    frame: Frame::Vectored,
    voltage: 16.0,
    motors: motors(&[
        thruster([0.14, 0.092, 0.0], [-H, H, 0.0]),
        thruster([0.14, -0.092, 0.0], [-H, -H, 0.0]),
        thruster([-0.15, 0.092, 0.0], [H, H, 0.0]),
        thruster([-0.15, -0.092, 0.0], [H, -H, 0.0]),
        thruster([0.0, 0.109, -0.077], [0.0, 0.0, 1.0]),
        thruster([0.0, -0.109, -0.077], [0.0, 0.0, 1.0]),
    ]),
};

/// The presets by name: `"zak110"`, `"bluerov2-heavy"`.
pub fn preset(name: &str) -> Option<VehicleParams> {
    match name {
        "zak110" => Some(ZAK110),
        "bluerov2-heavy" => Some(BLUEROV2_HEAVY),
        _ => None,
    }
}

/// Names accepted by [`preset`].
pub const PRESET_NAMES: [&str; 2] = ["zak110", "bluerov2-heavy"];

impl core::error::Error for ParamError {}
