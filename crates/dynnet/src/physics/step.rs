//! The physics model's step: the input map, the derivative of the
//! state, and classic RK4 over one sample.

use super::*;
use crate::network::StepError;

/// `|cos θ|` is kept at least this (the Euler-rate singularity at
/// θ = ±90°: the step stays finite, as the dynamics crate reports it as an
/// error instead).
const COS_MIN: f64 = 1e-6;

/// Most RK4 steps [`Physics::steps_for`] takes in one sample.
pub const ADAPTIVE_MAX: usize = 256;

impl<T: Real> Physics<T> {
    /// The input map's force `τ = K·s(c) + b` of the inputs `u` (one sample,
    /// before the alignment): per input the dead band
    /// `z = c − δ·c/√(c² + δ²)` and the quadratic term `s = z + Q·z·|z|`.
    /// A non-finite input is refused ([`StepError::NonFiniteInput`]).
    #[inline(never)]
    pub fn force(&self, u: &[T]) -> Result<[T; 6], StepError> {
        let p = &self.p;
        if u.len() != p.n_in {
            return Err(StepError::Shape);
        }
        if !crate::real::all_finite(u) {
            return Err(StepError::NonFiniteInput);
        }
        let mut tau = p.bias;
        for j in 0..p.n_in {
            let c = u[j];
            let d = p.dead_band[j];
            let z = if d > T::zero() {
                c - d * c / (c * c + d * d).sqrt()
            } else {
                c
            };
            let s = z + p.quad[j] * z * z.abs();
            for i in 0..6 {
                tau[i] = tau[i] + p.gain[j][i] * s;
            }
        }
        Ok(tau)
    }

    /// The force over a sample: `(1 − α)·now + α·prev`.
    #[inline(always)]
    pub fn applied(&self, now: &[T; 6], prev: &[T; 6]) -> [T; 6] {
        let a = self.p.align;
        let b = T::one() - a;
        core::array::from_fn(|i| b * now[i] + a * prev[i])
    }

    /// `ẋ` at `x` under the force `tau`. Not inlined: one copy serves the
    /// four stages of every RK4 step (inlined, each copy of a step in an
    /// MCU image's tick cost about a kilobyte of flash per stage).
    #[inline(never)]
    pub fn derivative(&self, x: &[T; PHYS_STATES], tau: &[T; 6]) -> [T; PHYS_STATES] {
        let p = &self.p;
        let (sf, cf) = x[6].sincos();
        let (st, ct) = x[7].sincos();
        let [u, v, w, pr, q, r] = [x[0], x[1], x[2], x[3], x[4], x[5]];
        let m = &p.mass;
        let [cx, cy, cz] = p.coupling;
        // p = M ν.
        let mv = [
            m[0] * u + cz * q - cy * r,
            m[1] * v - cz * pr + cx * r,
            m[2] * w + cy * pr - cx * q,
            m[3] * pr - cz * v + cy * w,
            m[4] * q + cz * u - cx * w,
            m[5] * r - cy * u + cx * v,
        ];
        // C(M)(ν)ν = [−p₁ × ω; −p₁ × v − p₂ × ω].
        let cross = |a: [T; 3], b: [T; 3]| {
            [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ]
        };
        let (p1, p2) = ([mv[0], mv[1], mv[2]], [mv[3], mv[4], mv[5]]);
        let (lin, ang) = ([u, v, w], [pr, q, r]);
        let a = cross(p1, ang);
        let b = cross(p1, lin);
        let c = cross(p2, ang);
        let cor = [a[0], a[1], a[2], b[0] + c[0], b[1] + c[1], b[2] + c[2]];
        let [wb, xm, ym, zm] = p.restoring;
        let g = [
            wb * st,
            -wb * ct * sf,
            -wb * ct * cf,
            -ym * ct * cf + zm * ct * sf,
            zm * st + xm * ct * cf,
            -xm * ct * sf - ym * st,
        ];
        let nu = [u, v, w, pr, q, r];
        let mut rhs = [T::zero(); 6];
        for i in 0..6 {
            let d = (p.linear[i] + p.quadratic[i] * nu[i].abs()) * nu[i];
            // C(M)(ν)ν = −cor.
            rhs[i] = tau[i] + cor[i] - d - g[i];
        }
        let mut out = [T::zero(); PHYS_STATES];
        for i in 0..6 {
            let mut s = T::zero();
            for j in 0..6 {
                s = s + p.m_inv[i][j] * rhs[j];
            }
            out[i] = s;
        }
        let cmin = T::of(COS_MIN);
        let ct = if ct.abs() < cmin {
            if ct < T::zero() {
                -cmin
            } else {
                cmin
            }
        } else {
            ct
        };
        out[6] = pr + (q * sf + r * cf) * (st / ct);
        out[7] = q * cf - r * sf;
        out
    }

    /// RK4 steps for the sample from `x`: at least `substeps`, and enough
    /// that `h·κ ≤ 2` for the damping's stiffness
    /// `κ = maxᵢ (D_l,i + 2·D_q,i·|νᵢ|)·(M⁻¹)ᵢᵢ` (the slope of the damping
    /// per unit of mass, which grows with the speed), at most
    /// [`ADAPTIVE_MAX`]. Explicit RK4 is stable for `h·κ` up to about 2.8:
    /// without this a large force drives a fixed step past it at high
    /// speed, and the discrete model runs away where the equations cannot.
    #[inline(always)]
    pub fn steps_for(&self, x: &[T; PHYS_STATES]) -> usize {
        let p = &self.p;
        let mut k = T::zero();
        for i in 0..6 {
            let s = (p.linear[i] + T::of(2.0) * p.quadratic[i] * x[i].abs()) * p.m_inv[i][i];
            if s > k {
                k = s;
            }
        }
        let need = p.dt * k * T::of(0.5);
        if !(need > p.steps) {
            p.substeps
        } else if need >= T::of(ADAPTIVE_MAX as f64) {
            ADAPTIVE_MAX
        } else {
            // `need` is in (base, ADAPTIVE_MAX): its ceiling.
            let n = num_traits::ToPrimitive::to_usize(&need).unwrap_or(ADAPTIVE_MAX);
            if count::<T>(n) < need {
                n + 1
            } else {
                n
            }
        }
    }

    /// One sample: [`Physics::steps_for`] RK4 steps with the force `tau`
    /// held. The roll angle is wrapped into (−π, π] and every state
    /// clamped within ±[`STATE_LIMIT`]; a step that does not stay finite
    /// leaves `x` unchanged ([`StepError::NonFiniteState`]).
    #[inline(never)]
    pub fn advance(&self, x: &mut [T; PHYS_STATES], tau: &[T; 6]) -> Result<(), StepError> {
        let p = &self.p;
        let n = self.steps_for(x);
        let h = if n == p.substeps {
            p.h
        } else {
            p.dt / count::<T>(n)
        };
        let half = h * T::of(0.5);
        let sixth = h / T::of(6.0);
        let two = T::of(2.0);
        let mut y = *x;
        for _ in 0..n {
            let k1 = self.derivative(&y, tau);
            let k2 = self.derivative(&core::array::from_fn(|i| y[i] + half * k1[i]), tau);
            let k3 = self.derivative(&core::array::from_fn(|i| y[i] + half * k2[i]), tau);
            let k4 = self.derivative(&core::array::from_fn(|i| y[i] + h * k3[i]), tau);
            for i in 0..PHYS_STATES {
                y[i] = y[i] + sixth * (k1[i] + two * (k2[i] + k3[i]) + k4[i]);
            }
            y[6] = wrap_pi(y[6]);
        }
        if !crate::real::all_finite(&y) {
            return Err(StepError::NonFiniteState);
        }
        let lim = T::of(STATE_LIMIT);
        for (a, b) in x.iter_mut().zip(&y) {
            *a = if *b > lim {
                lim
            } else if *b < -lim {
                -lim
            } else {
                *b
            };
        }
        Ok(())
    }

    /// Starts a state at `x0` (`u v w p q r φ θ`) with the previous
    /// sample's input `u_prev` (at the start of a log: its first input).
    pub fn start(&self, x0: &[T], u_prev: &[T]) -> Result<PhysState<T>, StepError> {
        if x0.len() != PHYS_STATES {
            return Err(StepError::Shape);
        }
        if !crate::real::all_finite(x0) {
            return Err(StepError::NonFiniteInput);
        }
        Ok(PhysState {
            x: core::array::from_fn(|i| x0[i]),
            prev: self.force(u_prev)?,
        })
    }

    /// One sample of `s` under the inputs `u`: `y` gets the velocities
    /// `u v w p q r` before the step (as the state-space model reports
    /// them), then the state advances. A non-finite input is refused and
    /// `s` is unchanged.
    #[inline(always)]
    pub fn step_state(&self, s: &mut PhysState<T>, u: &[T], y: &mut [T]) -> Result<(), StepError> {
        if y.len() != 6 {
            return Err(StepError::Shape);
        }
        y.copy_from_slice(&s.x[..6]);
        let now = self.force(u)?;
        let tau = self.applied(&now, &s.prev);
        self.advance(&mut s.x, &tau)?;
        s.prev = now;
        Ok(())
    }

    /// Two states under the same inputs (the controller's corrected and
    /// open-loop ones, which share the previous force `prev`): the bits of
    /// two [`Physics::step_state`]s, the input map evaluated once.
    #[inline(never)]
    pub fn step_pair(
        &self,
        a: &mut [T; PHYS_STATES],
        b: &mut [T; PHYS_STATES],
        prev: &mut [T; 6],
        u: &[T],
        ya: &mut [T],
        yb: &mut [T],
    ) -> Result<(), StepError> {
        if ya.len() != 6 || yb.len() != 6 {
            return Err(StepError::Shape);
        }
        ya.copy_from_slice(&a[..6]);
        yb.copy_from_slice(&b[..6]);
        let now = self.force(u)?;
        let tau = self.applied(&now, prev);
        let (mut na, mut nb) = (*a, *b);
        self.advance(&mut na, &tau)?;
        self.advance(&mut nb, &tau)?;
        *a = na;
        *b = nb;
        *prev = now;
        Ok(())
    }
}

/// `n` as a float (exactly, for the step counts used here).
#[inline(always)]
fn count<T: Real>(n: usize) -> T {
    <T as num_traits::NumCast>::from(n).unwrap_or(T::one())
}

/// `a` wrapped into [−π, π] (any number of turns: near θ = ±90° the
/// roll rate of the Euler angles is unbounded).
#[inline(always)]
fn wrap_pi<T: Real>(a: T) -> T {
    let pi = T::of(core::f64::consts::PI);
    if a >= -pi && a <= pi {
        return a;
    }
    let tau = T::of(core::f64::consts::TAU);
    let lim = T::of(STATE_LIMIT);
    let a = if a > lim {
        lim
    } else if a < -lim {
        -lim
    } else {
        a
    };
    // Turns to the nearest multiple of 2π (half away from zero, by a
    // truncating conversion).
    let t = a / tau;
    let half = T::of(0.5);
    let t = if t >= T::zero() { t + half } else { t - half };
    // Truncation of t ± ½: the nearest whole number of turns.
    let k = num_traits::ToPrimitive::to_i64(&t).unwrap_or(0);
    a - <T as num_traits::NumCast>::from(k).unwrap_or(T::zero()) * tau
}
