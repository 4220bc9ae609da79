//! Ocean current in NED: constant, or first-order Gauss–Markov speed and
//! direction.
//!
//! The current is given as the velocity of the water over ground in NED (the
//! direction the water flows *towards*). Speed `V` and horizontal direction
//! `β` (from north towards east) give `v_c^n = V·[cos β, sin β, 0]`; an
//! optional vertical angle `α` tilts it: `V·[cos α cos β, cos α sin β, sin α]`.

use crate::linalg::V3;

/// NED current velocity from speed (m/s), direction β and vertical angle α
/// (rad).
pub fn current_ned(speed: f64, direction: f64, vertical: f64) -> V3 {
    let (sb, cb) = libm::sincos(direction);
    let (sa, ca) = libm::sincos(vertical);
    [speed * ca * cb, speed * ca * sb, speed * sa]
}

/// Parameters of a first-order Gauss–Markov current: each of speed and
/// direction follows `ẋ = −(x − x̄)/T + σ·√(2/T)·w` (stationary standard
/// deviation σ), discretised exactly; speed is clamped to `[0, max_speed]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GaussMarkovParams {
    /// Mean speed, m/s.
    pub mean_speed: f64,
    /// Stationary standard deviation of the speed, m/s.
    pub sigma_speed: f64,
    /// Mean direction β, rad.
    pub mean_direction: f64,
    /// Stationary standard deviation of the direction, rad.
    pub sigma_direction: f64,
    /// Correlation time T, s (> 0).
    pub time_constant: f64,
    /// Upper clamp on the speed, m/s.
    pub max_speed: f64,
}

/// A Gauss–Markov current process. It draws no random numbers itself: the
/// caller passes standard-normal samples, so the process is reproducible
/// with whatever seeded generator the caller uses.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct GaussMarkov {
    /// Means, spreads, correlation time and speed clamp of the process.
    pub params: GaussMarkovParams,
    /// Current speed, m/s.
    pub speed: f64,
    /// Current direction, rad.
    pub direction: f64,
}

impl GaussMarkov {
    /// Starts at the mean.
    pub fn new(params: GaussMarkovParams) -> Self {
        GaussMarkov {
            params,
            speed: params.mean_speed,
            direction: params.mean_direction,
        }
    }

    /// Advances by `dt` seconds given two standard-normal samples.
    pub fn step(&mut self, dt: f64, n_speed: f64, n_direction: f64) {
        let p = &self.params;
        let t = if p.time_constant > 0.0 {
            p.time_constant
        } else {
            1.0
        };
        let a = libm::exp(-dt / t);
        let k = libm::sqrt((1.0 - a * a).max(0.0));
        self.speed = p.mean_speed + a * (self.speed - p.mean_speed) + p.sigma_speed * k * n_speed;
        self.speed = self.speed.clamp(0.0, p.max_speed.max(0.0));
        self.direction = p.mean_direction
            + a * (self.direction - p.mean_direction)
            + p.sigma_direction * k * n_direction;
    }

    /// The current velocity in NED now.
    pub fn velocity_ned(&self) -> V3 {
        current_ned(self.speed, self.direction, 0.0)
    }
}
