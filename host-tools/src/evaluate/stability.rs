//! The boundedness check: 30-minute holds at zero and full ± input.

use super::*;

/// One case of the boundedness check.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HoldCase {
    /// `zero`, `full+` or `full-`.
    pub case: String,
    /// The constant input.
    pub input: Vec<f64>,
    /// Largest |output| over the run, per output.
    pub max_abs: Vec<f64>,
    /// max − min over the last 10 % of the run, per output.
    pub final_spread: Vec<f64>,
}

/// The boundedness check: 30 minutes of free run at zero, full positive
/// and full negative input; bounded when every output stays finite and
/// within `bound` (3× the largest |output| of the reference data).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Stability {
    /// Length of each run, s.
    pub seconds: f64,
    /// Per output.
    pub bound: Vec<f64>,
    /// The three runs.
    pub cases: Vec<HoldCase>,
    /// All runs bounded.
    pub bounded: bool,
}

/// The model's 30-minute runs at zero and full ± input. `range` gives each
/// input's (min, max) (inputs named `current_b*` are held at 0); `absmax`
/// each output's largest magnitude in the reference data.
pub fn stability(
    model: &mut LoadedModel,
    range: &[(f64, f64)],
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
    let bound: Vec<f64> = absmax.iter().map(|a| 3.0 * a.max(1e-3)).collect();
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
    let bounded = cases.iter().all(|c| {
        c.max_abs
            .iter()
            .zip(&bound)
            .all(|(m, b)| m.is_finite() && m <= b)
    });
    Stability {
        // steps·dt, to the millisecond (dt comes from an f32 field).
        seconds: (steps as f64 * model.sample_time * 1e3).round() / 1e3,
        bound,
        cases,
        bounded,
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
                .map(move |(i, (m, b))| (m / b, i, c.case.as_str()))
        })
        .max_by(|a, b| a.0.total_cmp(&b.0));
    match worst {
        Some((r, i, case)) => format!(
            "{} (largest: {} at {case} = {:.0} % of its bound {:.3} {})",
            if st.bounded { "bounded" } else { "NOT bounded" },
            outputs[i],
            100.0 * r,
            st.bound[i],
            units.get(i).map_or("", |u| u)
        ),
        None => "—".into(),
    }
}
