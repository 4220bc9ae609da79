//! Shared helpers: a deterministic generator and random networks.
#![allow(dead_code)]

use dynnet::filter::{stable_pair, stable_single};
use dynnet::model::write::ModelInfo;
use dynnet::{Activation, LayerShape};

pub struct Lcg(pub u64);
impl Lcg {
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [-1, 1).
    pub fn sym(&mut self) -> f64 {
        2.0 * self.uniform() - 1.0
    }
    pub fn normal(&mut self) -> f64 {
        let (a, b) = (self.uniform().max(1e-300), self.uniform());
        (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
    }
}

/// Random runtime parameters for a shape. Filters come from raw values of
/// scale `raw` through the stable parametrisation; weights ~ N(0, 1/m).
pub fn random_params(
    rng: &mut Lcg,
    n_inputs: usize,
    shapes: &[LayerShape],
    raw: f64,
    norm: bool,
) -> Vec<f64> {
    let n_out = shapes.last().unwrap().width as usize;
    let mut p = Vec::new();
    for _ in 0..n_inputs {
        p.push(if norm { 10.0 * rng.sym() } else { 0.0 });
    }
    for _ in 0..n_inputs {
        p.push(if norm {
            50.0 + 100.0 * rng.uniform()
        } else {
            1.0
        });
    }
    for _ in 0..n_out {
        p.push(if norm { rng.sym() } else { 0.0 });
    }
    for _ in 0..n_out {
        p.push(if norm { 0.1 + rng.uniform() } else { 1.0 });
    }
    let mut m = n_inputs;
    for s in shapes {
        let n = s.width as usize;
        for _ in 0..n * m {
            p.push(rng.normal() / (m as f64).sqrt());
        }
        for _ in 0..n {
            p.push(0.3 * rng.sym());
        }
        for _ in 0..n {
            p.push(0.5 + rng.uniform());
        }
        let ns = s.sections();
        for _ in 0..n {
            for q in 0..ns {
                let single = s.order % 2 == 1 && q == ns - 1;
                let b0 = if q == 0 {
                    0.2 + 0.5 * rng.uniform()
                } else {
                    1.0
                };
                if single {
                    let (a1, _) = stable_single(raw * rng.sym());
                    p.extend_from_slice(&[b0, 0.5 * rng.sym(), 0.0, a1, 0.0]);
                } else {
                    let (a, _) = stable_pair(raw * rng.sym(), raw * rng.sym());
                    p.extend_from_slice(&[b0, 0.5 * rng.sym(), 0.3 * rng.sym(), a[0], a[1]]);
                }
            }
        }
        m = n;
    }
    p
}

pub fn reference_shape() -> [LayerShape; 2] {
    [
        LayerShape {
            width: 16,
            order: 2,
            activation: Activation::Tanh,
        },
        LayerShape {
            width: 6,
            order: 2,
            activation: Activation::Linear,
        },
    ]
}

/// Operator-like input: holds of random length at random levels, ramped.
pub fn operator_input(rng: &mut Lcg, n: usize, scale: [f64; 3]) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(n);
    let mut level = [0.0; 3];
    let mut target = [0.0; 3];
    let mut hold = [0usize; 3];
    for _ in 0..n {
        for i in 0..3 {
            if hold[i] == 0 {
                hold[i] = 20 + (rng.uniform() * 180.0) as usize;
                target[i] = if rng.uniform() < 0.3 {
                    0.0
                } else {
                    scale[i] * rng.sym()
                };
            }
            hold[i] -= 1;
            let step = 0.15 * scale[i];
            level[i] += (target[i] - level[i]).clamp(-step, step);
        }
        out.push(level);
    }
    out
}

/// The names and sample time of a zak110 model (3 thrust inputs, 6
/// velocities, 10 Hz) with the given metadata.
pub fn model_info(metadata: &str) -> ModelInfo {
    ModelInfo {
        notes: metadata.into(),
        ..ModelInfo::named(
            0.1,
            &["tau_x", "tau_z", "tau_n"],
            &["u", "v", "w", "p", "q", "r"],
        )
    }
}
