//! Latent states: states of the state-space model that no column
//! measures (thruster spin-up, a tether, a sensor's lag, or all but the
//! output of an input-output benchmark), started by a linear encoder from
//! a past window of the measured states and the inputs (after SUBNET:
//! Beintema, Schoukens and Tóth, 2023).
//!
//! ```text
//! p(a) = [(x(a−K+1) − x_rest)/σ_x, …, (x(a) − x_rest)/σ_x,
//!         u(a−K)/σ_u, …, u(a−1)/σ_u]          (samples before 0: sample 0)
//! x_latent(a) = E · p(a)
//! ```
//!
//! No bias, so a vehicle at rest (measured states at rest, zero input)
//! starts its latent states at zero: what the controller does onboard,
//! where it starts the model from rest. `E` is trained jointly with the
//! model through the same back-propagation (`∂J/∂E = λ_latent(a)·p(a)ᵀ`).

use serde_json::{json, Value};

/// The encoder of `latent` states from `past` samples of `n_meas`
/// measured states and `nu` inputs.
#[derive(Clone, Debug, PartialEq)]
pub struct Encoder {
    /// Latent states (the last `latent` states of the model).
    pub latent: usize,
    /// Past samples the encoder reads.
    pub past: usize,
    /// Measured states (the first `n_meas` states of the model).
    pub n_meas: usize,
    /// The number of inputs the encoder reads per past sample.
    pub nu: usize,
    /// The measured states' rest values.
    pub rest: Vec<f64>,
    /// `1/σ_x` of the measured states.
    pub inv_xs: Vec<f64>,
    /// `1/σ_u` of the inputs.
    pub inv_us: Vec<f64>,
}

impl Encoder {
    /// Length of `p`: `past · (n_meas + nu)`.
    pub fn features(&self) -> usize {
        self.past * (self.n_meas + self.nu)
    }

    /// Weights of `E`: `latent · features`.
    pub fn n_weights(&self) -> usize {
        self.latent * self.features()
    }

    /// `p(a)` from measured states `x` and inputs `u` (rows per sample)
    /// into `p` (cleared first); samples before the first repeat it.
    pub fn features_at(&self, x: &[Vec<f64>], u: &[Vec<f64>], a: usize, p: &mut Vec<f64>) {
        p.clear();
        let k = self.past;
        for j in 0..k {
            // x(a − k + 1 + j)
            let i = (a + 1 + j).saturating_sub(k).min(x.len().saturating_sub(1));
            let row = &x[i];
            for q in 0..self.n_meas {
                p.push((row[q] - self.rest[q]) * self.inv_xs[q]);
            }
        }
        for j in 0..k {
            // u(a − k + j)
            let i = (a + j).saturating_sub(k).min(u.len().saturating_sub(1));
            let row = &u[i];
            for q in 0..self.nu {
                p.push(row[q] * self.inv_us[q]);
            }
        }
    }

    /// The latent states at sample `a` of measured states `x` and inputs
    /// `u` (`E·p(a)`) into `out`, `p(a)` built in `p` (kept for the
    /// gradient).
    pub fn start(
        &self,
        e: &[f64],
        x: &[Vec<f64>],
        u: &[Vec<f64>],
        a: usize,
        p: &mut Vec<f64>,
        out: &mut [f64],
    ) {
        self.features_at(x, u, a, p);
        self.apply(e, p, out);
    }

    /// `E·p` into `out` (`latent` values).
    pub fn apply(&self, e: &[f64], p: &[f64], out: &mut [f64]) {
        let f = self.features();
        for (l, o) in out.iter_mut().enumerate().take(self.latent) {
            *o = e[l * f..(l + 1) * f]
                .iter()
                .zip(p)
                .map(|(w, v)| w * v)
                .sum();
        }
    }

    /// Adds `∂J/∂E = λ·pᵀ` for the latent states' adjoint `lam` to `g`.
    pub fn add_gradient(&self, lam: &[f64], p: &[f64], g: &mut [f64]) {
        let f = self.features();
        for (l, &lv) in lam.iter().enumerate().take(self.latent) {
            for (gv, pv) in g[l * f..(l + 1) * f].iter_mut().zip(p) {
                *gv += lv * pv;
            }
        }
    }

    /// The model file's record of the encoder (in its metadata): what
    /// `rovnet evaluate` needs to start the latent states.
    pub fn to_json(&self, e: &[f64]) -> Value {
        json!({
            "latent": self.latent,
            "past": self.past,
            "weights": e,
        })
    }

    /// The encoder recorded in a model file's metadata (`meta["encoder"]`)
    /// of a model with `nx` states, `nu` inputs and the measured states'
    /// normalisation `x_std` (the first `nx − latent` of it), `u_std` and
    /// rest values; `Ok(None)` when there is none (no latent states).
    pub fn from_json(
        meta: &Value,
        nx: usize,
        x_std: &[f64],
        u_std: &[f64],
        rest: &[f64],
    ) -> Result<Option<(Encoder, Vec<f64>)>, String> {
        let Some(v) = meta.get("encoder") else {
            return Ok(None);
        };
        let get = |k: &str| {
            v.get(k)
                .and_then(Value::as_u64)
                .map(|n| n as usize)
                .ok_or_else(|| format!("the encoder record lacks `{k}`"))
        };
        let (latent, past) = (get("latent")?, get("past")?);
        if latent == 0 || latent >= nx || past == 0 {
            return Err(format!(
                "the encoder record has {latent} latent states and {past} past samples for a model of {nx} states"
            ));
        }
        let n_meas = nx - latent;
        let enc = Encoder {
            latent,
            past,
            n_meas,
            nu: u_std.len(),
            rest: rest[..n_meas].to_vec(),
            inv_xs: x_std[..n_meas].iter().map(|s| 1.0 / s).collect(),
            inv_us: u_std.iter().map(|s| 1.0 / s).collect(),
        };
        let w: Vec<f64> = v
            .get("weights")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
            .unwrap_or_default();
        if w.len() != enc.n_weights() || w.iter().any(|x| !x.is_finite()) {
            return Err(format!(
                "the encoder record has {} finite weights, not {}",
                w.len(),
                enc.n_weights()
            ));
        }
        Ok(Some((enc, w)))
    }
}

/// The names of `n` latent states.
pub fn latent_names(n: usize) -> Vec<String> {
    (1..=n).map(|i| format!("latent{i}")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc() -> Encoder {
        Encoder {
            latent: 2,
            past: 2,
            n_meas: 1,
            nu: 1,
            rest: vec![1.0],
            inv_xs: vec![0.5],
            inv_us: vec![0.1],
        }
    }

    #[test]
    fn features_pad_with_the_first_sample_and_rest_gives_zero() {
        let e = enc();
        let x = vec![vec![3.0], vec![5.0], vec![7.0]];
        let u = vec![vec![10.0], vec![20.0], vec![30.0]];
        let mut p = vec![];
        e.features_at(&x, &u, 2, &mut p);
        assert_eq!(p, vec![2.0, 3.0, 1.0, 2.0]); // x(1), x(2); u(0), u(1)
        e.features_at(&x, &u, 0, &mut p);
        assert_eq!(p, vec![1.0, 1.0, 1.0, 1.0]); // x(0) twice; u(0) twice
        let rest = vec![vec![1.0]; 3];
        let zero = vec![vec![0.0]; 3];
        e.features_at(&rest, &zero, 1, &mut p);
        let mut out = [9.0; 2];
        e.apply(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0], &p, &mut out);
        assert_eq!(out, [0.0, 0.0], "at rest the latent states start at zero");
    }

    #[test]
    fn json_round_trip_and_bad_records() {
        let e = enc();
        let w: Vec<f64> = (0..e.n_weights()).map(|i| i as f64 * 0.5).collect();
        let meta = json!({ "encoder": e.to_json(&w) });
        let (back, wb) = Encoder::from_json(&meta, 3, &[2.0, 1.0, 1.0], &[10.0], &[1.0, 0.0, 0.0])
            .unwrap()
            .unwrap();
        assert_eq!(back, e);
        assert_eq!(wb, w);
        assert!(
            Encoder::from_json(&json!({}), 3, &[2.0; 3], &[10.0], &[0.0; 3])
                .unwrap()
                .is_none()
        );
        let short = json!({ "encoder": { "latent": 2, "past": 2, "weights": [1.0] } });
        let err = Encoder::from_json(&short, 3, &[2.0; 3], &[10.0], &[0.0; 3]).unwrap_err();
        assert!(err.contains("not 8"), "{err}");
    }
}
