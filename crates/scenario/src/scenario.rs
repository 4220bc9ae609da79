//! The scenario file (TOML).
//!
//! ```toml
//! name = "lawnmower"
//! vehicle = "zak110"                # preset or a vehicle TOML (relative to this file)
//! model = "../models/zak110.rvnt"   # model file (relative to this file)
//! duration = 400.0                  # s
//! seed = 1
//! initial_depth = 50.0             # m
//!
//! [current]                         # constant ...
//! speed = 0.2                       # m/s
//! direction_deg = 90.0              # towards, from north
//! # ... or Gauss–Markov: mean_speed, direction_deg, sigma_speed, sigma_direction_deg, time_constant
//!
//! [[keyframes]]                     # stick deflections, interpolated linearly
//! t = 0.0
//! surge = 0.8
//! heave = 0.0
//! yaw = 0.0
//!
//! [dvl]
//! rate_hz = 5.0
//! noise = 0.01                      # m/s (1σ)
//! dropouts = [[120.0, 180.0]]       # [start, end] s
//!
//! [ahrs]
//! noise_deg = 0.2
//! rate_noise = 0.002                # rad/s
//!
//! [depth]
//! noise = 0.02                      # m
//! ```

use crate::error::{bail, err, Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Longest scenario, s: at 10 Hz one log row per tick, 2e7 rows (about
/// 5 GB in memory).
pub const MAX_DURATION: f64 = 2e6;

/// Constant or Gauss–Markov current.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct CurrentSpec {
    /// Speed, m/s (constant), or mean speed (Gauss–Markov).
    #[serde(default, alias = "mean_speed")]
    pub speed: f64,
    /// Direction the water flows towards, degrees from north.
    #[serde(default)]
    pub direction_deg: f64,
    /// Gauss–Markov: speed standard deviation, m/s (0 = constant current).
    #[serde(default)]
    pub sigma_speed: f64,
    /// Gauss–Markov: direction standard deviation, degrees.
    #[serde(default)]
    pub sigma_direction_deg: f64,
    /// Gauss–Markov: correlation time, s.
    #[serde(default = "default_tc")]
    pub time_constant: f64,
}

fn default_tc() -> f64 {
    120.0
}

/// A stick keyframe.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Time of the keyframe, s from the start (finite, and no earlier
    /// than the previous keyframe's).
    pub t: f64,
    /// Surge stick deflection in [-1, 1] (0 when left out).
    #[serde(default)]
    pub surge: f64,
    /// Heave stick deflection in [-1, 1] (0 when left out).
    #[serde(default)]
    pub heave: f64,
    /// Yaw stick deflection in [-1, 1] (0 when left out).
    #[serde(default)]
    pub yaw: f64,
}

/// `[dvl]`: when the simulated DVL reports and how noisy it is.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Dvl {
    /// Update rate, Hz.
    #[serde(default = "default_dvl_rate")]
    pub rate_hz: f64,
    /// Noise, m/s (1σ).
    #[serde(default)]
    pub noise: f64,
    /// Dropout windows `[start, end]`, s.
    #[serde(default)]
    pub dropouts: Vec<[f64; 2]>,
}

fn default_dvl_rate() -> f64 {
    5.0
}

impl Default for Dvl {
    fn default() -> Self {
        Dvl {
            rate_hz: 5.0,
            noise: 0.0,
            dropouts: vec![],
        }
    }
}

/// `[ahrs]`: the noise of the simulated attitude and rate sensor.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Ahrs {
    /// Attitude noise, degrees (1σ).
    #[serde(default)]
    pub noise_deg: f64,
    /// Rate noise, rad/s (1σ).
    #[serde(default)]
    pub rate_noise: f64,
}

/// Pressure (depth) sensor model.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Depth {
    /// Noise, m (1σ).
    #[serde(default)]
    pub noise: f64,
}

/// A whole scenario.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// The scenario's name, shown in the run's summary.
    pub name: String,
    /// Preset or vehicle TOML path.
    #[serde(default = "default_vehicle")]
    pub vehicle: String,
    /// Model file path.
    pub model: Option<PathBuf>,
    /// Simulated time, s (finite, > 0, at most [`MAX_DURATION`]).
    pub duration: f64,
    /// Seed of all noise and the current.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Starting depth, m (the plant has no free surface: start deep enough).
    #[serde(default = "default_depth")]
    pub initial_depth: f64,
    /// `[current]`: the water current, constant or Gauss–Markov (still water
    /// when left out).
    #[serde(default)]
    pub current: CurrentSpec,
    /// `[[keyframes]]`: the pilot's stick deflections over time,
    /// interpolated linearly.
    #[serde(default)]
    pub keyframes: Vec<Keyframe>,
    /// The DVL: rate, noise and scripted dropouts.
    #[serde(default)]
    pub dvl: Dvl,
    /// The AHRS: attitude and rate noise.
    #[serde(default)]
    pub ahrs: Ahrs,
    /// `[depth]`: the noise of the simulated pressure (depth) sensor.
    #[serde(default)]
    pub depth: Depth,
    /// Directory of the scenario file (paths are relative to it).
    #[serde(skip)]
    pub base: PathBuf,
}

fn default_vehicle() -> String {
    "zak110".into()
}
fn default_seed() -> u64 {
    1
}
fn default_depth() -> f64 {
    50.0
}

impl Scenario {
    /// Reads and checks a scenario file.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = rovnet_io::read::read_text_limited(
            path,
            rovnet_io::read::MAX_CONFIG_BYTES,
            "scenario",
        )?;
        Scenario::parse(&text, path)
    }

    /// Parses a scenario text; `path` names it in errors and anchors its
    /// relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Scenario> {
        let mut s: Scenario = toml::from_str(text).map_err(|e| {
            let msg = e.message().replace('\n', " ");
            match e.span() {
                Some(sp) => {
                    let line = text[..sp.start.min(text.len())].matches('\n').count() + 1;
                    err!("{}:{line}: {msg}", path.display())
                }
                None => err!("{}: {msg}", path.display()),
            }
        })?;
        s.base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        s.check().map_err(|e| err!("{}: {e}", path.display()))?;
        Ok(s)
    }

    /// Every value against its allowed range; the error names the field.
    fn check(&mut self) -> Result<()> {
        let non_negative = |field: &str, v: f64| {
            if !(v >= 0.0) || !v.is_finite() {
                bail!("{field} = {v}: must be a finite number ≥ 0");
            }
            Ok(())
        };
        let finite = |field: &str, v: f64| {
            if !v.is_finite() {
                bail!("{field} = {v}: must be a finite number");
            }
            Ok(())
        };
        if !(self.duration > 0.0) || !self.duration.is_finite() {
            bail!(
                "duration = {}: must be a finite number of seconds > 0",
                self.duration
            );
        }
        if self.duration > MAX_DURATION {
            bail!(
                "duration = {} s: the limit is {MAX_DURATION:.0e} s ({:.0e} controller ticks at 10 Hz, one log row each)",
                self.duration,
                MAX_DURATION * 10.0
            );
        }
        finite("initial_depth", self.initial_depth)?;
        let c = &self.current;
        non_negative("current.speed", c.speed)?;
        finite("current.direction_deg", c.direction_deg)?;
        non_negative("current.sigma_speed", c.sigma_speed)?;
        non_negative("current.sigma_direction_deg", c.sigma_direction_deg)?;
        let gauss_markov = c.sigma_speed > 0.0 || c.sigma_direction_deg > 0.0;
        if gauss_markov && (!(c.time_constant > 0.0) || !c.time_constant.is_finite()) {
            bail!(
                "current.time_constant = {}: must be a finite number of seconds > 0",
                c.time_constant
            );
        }
        for (i, k) in self.keyframes.iter().enumerate() {
            let n = i + 1;
            if !k.t.is_finite() || (i > 0 && k.t < self.keyframes[i - 1].t) {
                bail!(
                    "keyframe {n}: t = {}: keyframes must have finite, non-decreasing t",
                    k.t
                );
            }
            for (name, v) in [("surge", k.surge), ("heave", k.heave), ("yaw", k.yaw)] {
                if !(-1.0..=1.0).contains(&v) {
                    bail!("keyframe {n}: {name} = {v}: a stick deflection is in [-1, 1]");
                }
            }
        }
        if !(self.dvl.rate_hz > 0.0 && self.dvl.rate_hz <= 100.0) {
            bail!(
                "dvl.rate_hz = {}: must be in (0, 100] Hz (the plant runs at 100 Hz)",
                self.dvl.rate_hz
            );
        }
        non_negative("dvl.noise", self.dvl.noise)?;
        non_negative("ahrs.noise_deg", self.ahrs.noise_deg)?;
        non_negative("ahrs.rate_noise", self.ahrs.rate_noise)?;
        non_negative("depth.noise", self.depth.noise)?;
        for (i, d) in self.dvl.dropouts.iter().enumerate() {
            if !(d[1] > d[0]) || !(d[0] >= 0.0) || !d[1].is_finite() {
                bail!(
                    "dvl.dropouts[{i}] = [{}, {}]: each window is [start, end] with 0 ≤ start < end",
                    d[0],
                    d[1]
                );
            }
            if d[1] > self.duration {
                bail!(
                    "dvl.dropouts[{i}] = [{}, {}]: ends after the run (duration = {} s)",
                    d[0],
                    d[1],
                    self.duration
                );
            }
        }
        Ok(())
    }

    /// The vehicle's file, when the scenario names one rather than a
    /// preset.
    pub fn vehicle_file(&self) -> Option<PathBuf> {
        dynamics::preset(&self.vehicle)
            .is_none()
            .then(|| self.base.join(&self.vehicle))
    }

    /// Builds the vehicle: the preset of that name, or else the vehicle
    /// TOML at that path relative to the scenario file.
    pub fn vehicle(&self) -> Result<dynamics::Vehicle> {
        let params = match dynamics::preset(&self.vehicle) {
            Some(p) => p,
            None => {
                let p = self.base.join(&self.vehicle);
                if !p.exists() {
                    return Err(Error::Read {
                        what: format!("vehicle {}: not a preset and not readable", p.display()),
                        source: std::io::ErrorKind::NotFound.into(),
                    });
                }
                let text = rovnet_io::read::read_text_limited(
                    &p,
                    rovnet_io::read::MAX_CONFIG_BYTES,
                    "vehicle file",
                )?;
                toml::from_str(&text).map_err(|e| err!("{}: {}", p.display(), e.message()))?
            }
        };
        dynamics::Vehicle::new(params).map_err(|e| err!("vehicle {}: {e}", self.vehicle))
    }

    /// Stick deflections at time `t` (linear between keyframes).
    pub fn sticks(&self, t: f64) -> [f64; 3] {
        let k = &self.keyframes;
        if k.is_empty() {
            return [0.0; 3];
        }
        let v = |f: &Keyframe| [f.surge, f.heave, f.yaw];
        if t <= k[0].t {
            return v(&k[0]);
        }
        for w in k.windows(2) {
            if t < w[1].t {
                let a = (t - w[0].t) / (w[1].t - w[0].t).max(1e-12);
                let (p, q) = (v(&w[0]), v(&w[1]));
                return [
                    p[0] + a * (q[0] - p[0]),
                    p[1] + a * (q[1] - p[1]),
                    p[2] + a * (q[2] - p[2]),
                ];
            }
        }
        v(&k[k.len() - 1])
    }

    /// Whether the DVL is in a scripted dropout at `t`.
    pub fn in_dropout(&self, t: f64) -> bool {
        self.dvl.dropouts.iter().any(|d| t >= d[0] && t < d[1])
    }
}
