//! The boundedness check: 30-minute free runs from rest at zero and full
//! ± input, and under random piecewise-constant input.

use super::model::LoadedModel;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Seeds of the check's random-input runs ([`random_inputs`]).
pub const CHECK_SEEDS: [u64; 3] = [1, 2, 3];

/// The bound of every run, in multiples of the largest |output| of the
/// reference data: inputs held or moved open-loop, as no log of a vehicle
/// flown in a stabilised mode holds them, take the vehicle itself well past
/// anything its logs show (it tumbles: a simulated BlueROV2 Heavy's pitch
/// rate goes to several times its logs' largest), so the bound catches a
/// model that runs away, not one that tumbles as the vehicle would.
pub const BOUND: f64 = 10.0;

/// Longest level of a [`random_inputs`] run, s.
pub const RANDOM_HOLD_MAX_S: f64 = 36.0;

/// Quantiles per input in [`input_levels`] (0 %, 12.5 %, …, 100 %).
pub const LEVELS: usize = 9;

/// The law the random-input runs draw each input's levels from: per
/// column, its [`LEVELS`] quantiles over `rows` (rounded to 4 significant
/// digits, as the model file records them), so that a run moves the
/// inputs as the reference data does: a channel that the data holds near
/// 0 (a stabiliser's trim) stays near 0, one it sweeps is swept.
pub fn input_levels(rows: impl Iterator<Item = Vec<f64>>) -> Vec<Vec<f64>> {
    let mut cols: Vec<Vec<f64>> = vec![];
    for row in rows {
        if cols.is_empty() {
            cols = vec![vec![]; row.len()];
        }
        for (c, v) in cols.iter_mut().zip(&row) {
            if v.is_finite() {
                c.push(*v);
            }
        }
    }
    cols.into_iter()
        .map(|mut c| {
            if c.is_empty() {
                return vec![];
            }
            c.sort_by(f64::total_cmp);
            (0..LEVELS)
                .map(|i| round4(c[(i * (c.len() - 1) + (LEVELS - 1) / 2) / (LEVELS - 1)]))
                .collect()
        })
        .collect()
}

/// `v` to 4 significant digits.
fn round4(v: f64) -> f64 {
    if v == 0.0 || !v.is_finite() {
        return v;
    }
    let e = 10f64.powi(3 - v.abs().log10().floor() as i32);
    (v * e).round() / e
}

/// A random piecewise-constant input of `steps` samples `dt` apart, as an
/// operator who moves every stick independently: each input holds a level
/// for a log-uniform 10 samples to [`RANDOM_HOLD_MAX_S`] (1 to 36 s at
/// 10 Hz), drawn from its quantiles `levels[i]` ([`input_levels`]; linear
/// between them); inputs with `zero[i]` or without levels stay at 0.
/// Seeded: the same `seed` gives the same bits everywhere.
pub fn random_inputs(
    levels: &[Vec<f64>],
    zero: &[bool],
    steps: usize,
    dt: f64,
    seed: u64,
) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n = levels.len();
    let short = 10.0f64;
    let long = (RANDOM_HOLD_MAX_S / dt).max(short);
    let mut level = vec![0.0; n];
    let mut until = vec![0usize; n];
    let mut out = Vec::with_capacity(steps);
    for k in 0..steps {
        for i in 0..n {
            if k >= until[i] {
                let len = rng.random_range(short.ln()..=long.ln()).exp();
                until[i] = k + (len as usize).max(1);
                let q = &levels[i];
                let pos = rng.random_range(0.0..=1.0) * q.len().saturating_sub(1) as f64;
                let j = (pos.floor() as usize).min(q.len().saturating_sub(2));
                level[i] = if zero.get(i).copied().unwrap_or(false) || q.is_empty() {
                    0.0
                } else if q.len() == 1 {
                    q[0]
                } else {
                    q[j] + (pos - j as f64).min(1.0) * (q[j + 1] - q[j])
                };
            }
        }
        out.push(level.clone());
    }
    out
}

/// One case of the boundedness check.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HoldCase {
    /// `zero`, `full+`, `full-`, or `random N` (the seed of
    /// [`random_inputs`]).
    pub case: String,
    /// The constant input (empty for a random-input run).
    pub input: Vec<f64>,
    /// Largest |output| over the run, per output.
    pub max_abs: Vec<f64>,
    /// max − min over the last 10 % of the run, per output.
    pub final_spread: Vec<f64>,
}

/// The boundedness check: 30 minutes of free run from rest at zero, full
/// positive and full negative input, and under three random
/// piecewise-constant inputs drawn as the reference data's
/// ([`random_inputs`] from `levels`, [`input_levels`], seeds
/// [`CHECK_SEEDS`]: a model can hold still at every constant input and
/// still run away to a spurious attractor when the inputs move); bounded
/// when every output stays finite and within `bound` ([`BOUND`]× the
/// largest |output| of the reference data; an integrating output's rate
/// within [`BOUND`]× the data's largest rate).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Stability {
    /// Length of each run, s.
    pub seconds: f64,
    /// Per output, the runs' bound.
    pub bound: Vec<f64>,
    /// The runs: zero, full±, then the random ones.
    pub cases: Vec<HoldCase>,
    /// Per output, whether its rate is what is bounded (an integrating
    /// output: a position, whose velocity the model carries).
    pub rates: Vec<bool>,
    /// All runs bounded.
    pub bounded: bool,
}

/// The model's 30-minute runs at zero, full ± and random input. `range`
/// gives each input's (min, max) (inputs named `current_b*` are held at
/// 0); `levels` each input's quantiles ([`input_levels`]); `absmax` each
/// output's largest magnitude in the reference data.
pub fn stability(
    model: &mut LoadedModel,
    range: &[(f64, f64)],
    levels: &[Vec<f64>],
    absmax: &[f64],
    seconds: f64,
) -> Stability {
    let steps = ((seconds / model.sample_time).round() as usize).max(10);
    let names = model.inputs.clone();
    let level = |f: &dyn Fn(f64, f64) -> f64| -> Vec<f64> {
        names
            .iter()
            .enumerate()
            .map(|(i, n)| {
                if n.starts_with("current_b") {
                    0.0
                } else {
                    range.get(i).map(|r| f(r.0, r.1)).unwrap_or(0.0)
                }
            })
            .collect()
    };
    // An integrating output's bound is on its rate.
    let absmax: Vec<f64> = absmax
        .iter()
        .enumerate()
        .map(
            |(i, a)| match (&model.rate_absmax, model.integrating.get(i)) {
                (Some(r), Some(true)) if r[i].is_finite() => r[i],
                _ => *a,
            },
        )
        .collect();
    let bound: Vec<f64> = absmax.iter().map(|a| BOUND * a.max(1e-3)).collect();
    let mut cases = vec![];
    for (name, u) in [
        ("zero", level(&|_, _| 0.0)),
        ("full+", level(&|_, hi| hi)),
        ("full-", level(&|lo, _| lo)),
    ] {
        let (max_abs, final_spread) = model.hold(&u, steps);
        cases.push(HoldCase {
            case: name.into(),
            input: u,
            max_abs,
            final_spread,
        });
    }
    let zero: Vec<bool> = names.iter().map(|n| n.starts_with("current_b")).collect();
    let levels: Vec<Vec<f64>> = (0..names.len())
        .map(|i| levels.get(i).cloned().unwrap_or_default())
        .collect();
    for seed in CHECK_SEEDS {
        let u = random_inputs(&levels, &zero, steps, model.sample_time, seed);
        let (max_abs, final_spread) = model.drive(&u);
        cases.push(HoldCase {
            case: format!("random {seed}"),
            input: vec![],
            max_abs,
            final_spread,
        });
    }
    let mut st = Stability {
        // steps·dt, to the millisecond (dt comes from an f32 field).
        seconds: (steps as f64 * model.sample_time * 1e3).round() / 1e3,
        bound,
        cases,
        rates: (0..absmax.len())
            .map(|i| model.integrating.get(i).copied().unwrap_or(false))
            .collect(),
        bounded: false,
    };
    st.bounded = st.cases.iter().all(|c| st.within(c));
    st
}

impl Stability {
    /// Whether every output of a case stays finite and within its bound.
    pub fn within(&self, case: &HoldCase) -> bool {
        case.max_abs
            .iter()
            .zip(&self.bound)
            .all(|(m, b)| m.is_finite() && m <= b)
    }
}

/// Per-column (min, max) and largest magnitude over sequences.
pub fn ranges(rows: impl Iterator<Item = Vec<f64>>) -> (Vec<(f64, f64)>, Vec<f64>) {
    let mut r: Vec<(f64, f64)> = vec![];
    for row in rows {
        if r.is_empty() {
            r = vec![(f64::INFINITY, f64::NEG_INFINITY); row.len()];
        }
        for (i, v) in row.iter().enumerate() {
            r[i] = (r[i].0.min(*v), r[i].1.max(*v));
        }
    }
    let absmax = r.iter().map(|(a, b)| a.abs().max(b.abs())).collect();
    (r, absmax)
}

/// One line: bounded or not, and the largest excursion relative to its bound.
pub fn stability_text(st: &Stability, outputs: &[String], units: &[String]) -> String {
    let worst = st
        .cases
        .iter()
        .flat_map(|c| {
            c.max_abs
                .iter()
                .zip(&st.bound)
                .enumerate()
                .map(move |(i, (m, b))| (m / b, i, c.case.as_str(), *b))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match worst {
        Some((r, i, case, b)) => {
            let rate = st.rates.get(i).copied().unwrap_or(false);
            format!(
                "{} (largest: {} at {case} = {:.0} % of its bound {:.3} {}{})",
                if st.bounded { "bounded" } else { "NOT bounded" },
                if rate {
                    format!("the rate of {}", outputs[i])
                } else {
                    outputs[i].clone()
                },
                100.0 * r,
                b,
                units.get(i).map_or("", |u| u),
                if rate { "/s" } else { "" }
            )
        }
        None => "—".into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_levels_are_each_columns_quantiles_rounded_to_four_digits() {
        // Column 0: 0..=16 (quantiles every 2); column 1: a NaN left out.
        let rows = (0..=16).map(|k| vec![k as f64, if k == 3 { f64::NAN } else { 1.234567 }]);
        let l = input_levels(rows);
        assert_eq!(l.len(), 2);
        assert_eq!(
            l[0],
            (0..LEVELS).map(|i| 2.0 * i as f64).collect::<Vec<_>>()
        );
        assert_eq!(l[1], vec![1.235; LEVELS]);
        assert!(input_levels(std::iter::empty()).is_empty());
    }

    #[test]
    fn random_inputs_are_seeded_held_and_drawn_from_the_levels() {
        let levels = vec![vec![-1.0, 0.0, 0.0, 0.5, 2.0], vec![3.0; 5], vec![]];
        let zero = [false, true, false];
        let dt = 0.1;
        let steps = 6000;
        let u = random_inputs(&levels, &zero, steps, dt, 7);
        assert_eq!(u.len(), steps);
        assert_eq!(u, random_inputs(&levels, &zero, steps, dt, 7), "seeded");
        assert_ne!(u, random_inputs(&levels, &zero, steps, dt, 8));
        // Within the levels; a zeroed input and one without levels stay 0.
        assert!(u
            .iter()
            .all(|r| (-1.0..=2.0).contains(&r[0]) && r[1] == 0.0 && r[2] == 0.0));
        // Held from 10 samples to 36 s, and the levels spread over the range.
        let mut runs = vec![];
        let mut len = 1;
        for k in 1..steps {
            if u[k][0] == u[k - 1][0] {
                len += 1;
            } else {
                runs.push(len);
                len = 1;
            }
        }
        assert!(runs.len() > 20, "{} changes", runs.len());
        assert!(runs.iter().all(|l| *l >= 10 && *l <= 360), "{runs:?}");
        let lo = u.iter().map(|r| r[0]).fold(f64::INFINITY, f64::min);
        let hi = u.iter().map(|r| r[0]).fold(f64::NEG_INFINITY, f64::max);
        assert!(lo < -0.5 && hi > 1.0, "{lo} {hi}");
    }
}
