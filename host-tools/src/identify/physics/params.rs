//! The physics model's coefficients as the trainer sees them: their names
//! and units, which are free, and the transforms from the trainable θ
//! that keep masses positive and damping non-negative.
//!
//! The coefficients `c` are the model file's flat vector
//! ([`dynnet::physics::Layout`]); θ holds one value per free coefficient,
//! `c = S·exp(θ)` (masses), `c = S·softplus(θ)` (damping, dead bands),
//! `c = σ(θ)` (the alignment) or `c = S·θ` (the rest), with `S` the start's
//! magnitude, so that every θ starts near 1 or 0 and moves on one scale.

use dynnet::physics::Layout;

/// How a free coefficient follows from its θ.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum Transform {
    /// `c = S·exp(θ)`: > 0.
    Log,
    /// `c = S·ln(1 + exp(θ))`: > 0, approaching 0.
    Softplus,
    /// `c = 1/(1 + exp(−θ))`: in (0, 1).
    Logistic,
    /// `c = S·θ`.
    Linear,
}

/// One free coefficient.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Free {
    /// Index into the flat coefficient vector.
    pub index: usize,
    /// How the coefficient follows from its θ, the trainer's variable.
    pub transform: Transform,
    /// Its scale `S`.
    pub scale: f64,
    /// A floor the coefficient stays above (`c = floor + …`; 0 but for a
    /// quadratic damping the repair raised).
    pub floor: f64,
}

fn softplus(t: f64) -> f64 {
    if t > 30.0 {
        t
    } else {
        t.exp().ln_1p()
    }
}

fn logistic(t: f64) -> f64 {
    1.0 / (1.0 + (-t).exp())
}

impl Free {
    /// The coefficient at θ.
    pub fn value(&self, t: f64) -> f64 {
        match self.transform {
            Transform::Log => self.scale * t.exp(),
            Transform::Softplus => self.floor + self.scale * softplus(t),
            Transform::Logistic => logistic(t),
            Transform::Linear => self.scale * t,
        }
    }

    /// `dc/dθ` at θ.
    pub fn slope(&self, t: f64) -> f64 {
        match self.transform {
            Transform::Log => self.scale * t.exp(),
            Transform::Softplus => self.scale * logistic(t),
            Transform::Logistic => {
                let s = logistic(t);
                s * (1.0 - s)
            }
            Transform::Linear => self.scale,
        }
    }

    /// θ for the coefficient `c` (clamped inside the transform's range:
    /// a non-positive mass or damping starts just above zero).
    pub fn theta(&self, c: f64) -> f64 {
        match self.transform {
            Transform::Log => (c.max(1e-9 * self.scale) / self.scale).ln(),
            Transform::Softplus => {
                let y = ((c - self.floor) / self.scale).max(1e-3);
                if y > 30.0 {
                    y
                } else {
                    y.exp_m1().ln()
                }
            }
            Transform::Logistic => {
                let p = c.clamp(0.02, 0.98);
                (p / (1.0 - p)).ln()
            }
            Transform::Linear => c / self.scale,
        }
    }
}

pub use crate::data::signals::dof_of;

/// What the model is built for: its inputs and which coefficients the
/// data identifies.
#[derive(Clone, Debug, PartialEq)]
pub struct Spec {
    /// Input names (`tau_*`).
    pub inputs: Vec<String>,
    /// The inputs are forces and moments (N, N·m): the input map is fixed
    /// (each input on its own degree of freedom, gain 1) but for the
    /// alignment. Otherwise they are unitless commands, and the map's
    /// gains, cross-couplings, quadratic terms, dead bands and biases are
    /// identified.
    pub forces: bool,
    /// With unitless commands, which say nothing about force (each degree
    /// of freedom's equation is known up to a factor): each input's gain on
    /// its own degree of freedom, fixed (a known vehicle's thrust limits);
    /// `None`: the surge mass `M₁₁` is fixed at 1 instead (one common
    /// factor; the gains identified in its units).
    pub own_gain: Option<Vec<f64>>,
    /// RK4 steps per sample.
    pub substeps: usize,
}

impl Spec {
    /// How many inputs the model takes.
    pub fn n_in(&self) -> usize {
        self.inputs.len()
    }

    /// The flat layout.
    pub fn layout(&self) -> Layout {
        Layout::of(self.n_in())
    }

    /// Whether flat coefficient `i` is a gain of an input on its own
    /// degree of freedom (`tau_x` on X …).
    pub fn is_own_gain(&self, i: usize) -> bool {
        let n = self.n_in();
        i >= Layout::GAIN
            && i < self.layout().quad()
            && dof_of(&self.inputs[(i - Layout::GAIN) % n]) == Some((i - Layout::GAIN) / n)
    }

    /// Whether coefficient `i` of the flat vector is identified (else it
    /// keeps its start value: the fixed map of forces; with unitless
    /// commands, the known own gains or the surge mass, which set the
    /// scale).
    pub fn is_free(&self, i: usize) -> bool {
        let l = self.layout();
        if i == Layout::MASS {
            return self.forces || self.own_gain.is_some();
        }
        if i < Layout::GAIN || i == l.align() {
            return true;
        }
        let known_own = self.is_own_gain(i) && self.own_gain.is_some();
        !(self.forces || known_own)
    }

    /// The transform of coefficient `i`.
    pub fn transform(&self, i: usize) -> Transform {
        let l = self.layout();
        match i {
            0..6 => Transform::Log,
            _ if self.is_own_gain(i) => Transform::Log,
            9..21 => Transform::Softplus,
            _ if i >= l.dead_band() && i < l.bias() => Transform::Softplus,
            _ if i == l.align() => Transform::Logistic,
            _ => Transform::Linear,
        }
    }

    /// The coefficients' names, in the flat order (SNAME, magnitudes for
    /// the damping: X_u is −X_u in SNAME's sign).
    pub fn names(&self) -> Vec<String> {
        let l = self.layout();
        let dof = ["X", "Y", "Z", "K", "M", "N"];
        let vel = ["u", "v", "w", "p", "q", "r"];
        let mut n: Vec<String> = (1..=6).map(|i| format!("M{i}{i}")).collect();
        n.extend(["m·x_g", "m·y_g", "m·z_g"].map(String::from));
        n.extend((0..6).map(|i| format!("{}_{}", dof[i], vel[i])));
        n.extend((0..6).map(|i| format!("{}_{}|{}|", dof[i], vel[i], vel[i])));
        n.extend(["W−B", "x_g·W−x_b·B", "y_g·W−y_b·B", "z_g·W−z_b·B"].map(String::from));
        for i in 0..6 {
            for j in 0..self.n_in() {
                n.push(format!("gain {}→{}", self.inputs[j], dof[i]));
            }
        }
        n.extend(self.inputs.iter().map(|s| format!("quadratic {s}")));
        n.extend(self.inputs.iter().map(|s| format!("dead band {s}")));
        n.extend(dof.iter().map(|d| format!("bias {d}")));
        n.push("alignment".into());
        debug_assert_eq!(n.len(), l.count());
        n
    }

    /// The coefficients' units, in the flat order (`in` is the unit of
    /// the commands).
    pub fn units(&self) -> Vec<String> {
        let f = |i: usize| if i < 3 { "N" } else { "N·m" };
        let mut u: Vec<String> = (0..6)
            .map(|i| if i < 3 { "kg" } else { "kg·m²" }.to_string())
            .collect();
        u.extend(["kg·m"; 3].map(String::from));
        u.extend((0..6).map(|i| format!("{}·s/{}", f(i), if i < 3 { "m" } else { "rad" })));
        u.extend((0..6).map(|i| format!("{}·s²/{}", f(i), if i < 3 { "m²" } else { "rad²" })));
        u.extend(["N", "N·m", "N·m", "N·m"].map(String::from));
        for i in 0..6 {
            for _ in 0..self.n_in() {
                u.push(format!("{} per unit", f(i)));
            }
        }
        u.extend(self.inputs.iter().map(|_| "1".to_string()));
        u.extend(self.inputs.iter().map(|_| "1".to_string()));
        u.extend((0..6).map(|i| f(i).to_string()));
        u.push("sample".into());
        u
    }

    /// The free coefficients, with scales from the start `c0` (at least
    /// `floor[i]`, a magnitude typical of coefficient `i`).
    pub fn free(&self, c0: &[f64], floor: &[f64]) -> Vec<Free> {
        (0..c0.len())
            .filter(|&i| self.is_free(i))
            .map(|i| Free {
                index: i,
                transform: self.transform(i),
                scale: c0[i].abs().max(floor[i]).max(1e-12),
                floor: 0.0,
            })
            .collect()
    }
}

/// The coefficients at θ: `base` with the free ones replaced.
pub fn coefficients(base: &[f64], free: &[Free], theta: &[f64]) -> Vec<f64> {
    let mut c = base.to_vec();
    for (f, t) in free.iter().zip(theta) {
        c[f.index] = f.value(*t);
    }
    c
}

/// θ of the coefficients `c`.
pub fn thetas(c: &[f64], free: &[Free]) -> Vec<f64> {
    free.iter().map(|f| f.theta(c[f.index])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transforms_invert_and_their_slopes_are_the_derivatives() {
        for tr in [
            Transform::Log,
            Transform::Softplus,
            Transform::Logistic,
            Transform::Linear,
        ] {
            let f = Free {
                index: 0,
                transform: tr,
                scale: 3.0,
                floor: if tr == Transform::Softplus { 0.1 } else { 0.0 },
            };
            let cs: &[f64] = if tr == Transform::Logistic {
                &[0.1, 0.3, 0.7]
            } else {
                &[0.3, 0.7, 2.0]
            };
            for &c in cs {
                let t = f.theta(c);
                assert!((f.value(t) - c).abs() < 1e-12, "{tr:?} {c}");
                let h = 1e-6;
                let num = (f.value(t + h) - f.value(t - h)) / (2.0 * h);
                assert!(
                    (num - f.slope(t)).abs() < 1e-7 * num.abs().max(1.0),
                    "{tr:?}"
                );
            }
        }
    }

    #[test]
    fn names_and_units_cover_the_layout() {
        let s = Spec {
            inputs: vec!["tau_x".into(), "tau_z".into()],
            forces: false,
            own_gain: None,
            substeps: 1,
        };
        assert_eq!(s.names().len(), s.layout().count());
        assert_eq!(s.units().len(), s.layout().count());
        assert!(!s.is_free(0), "the surge mass: the scale");
        assert!(s.is_free(1) && s.is_free(Layout::GAIN));
        let known = Spec {
            own_gain: Some(vec![86.0, 122.0]),
            ..s.clone()
        };
        assert!(known.is_free(0));
        assert!(!known.is_free(Layout::GAIN), "tau_x on X: known");
        assert!(known.is_free(Layout::GAIN + 1), "tau_z on X");
        let f = Spec { forces: true, ..s };
        assert!(f.is_free(0) && !f.is_free(Layout::GAIN) && f.is_free(f.layout().align()));
        assert_eq!(dof_of("tau_n"), Some(5));
    }
}
