//! The scores: FIT and RMSE per output, in free run and over horizon windows.

use crate::identify::network::Sequence;

/// Metrics of one model on a set of sequences.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Metrics {
    /// FIT % per output.
    pub fit: Vec<f64>,
    /// RMSE per output, physical units.
    pub rmse: Vec<f64>,
}

/// Metrics of horizon-H predictions.
#[derive(Debug, Clone, serde::Serialize)]
pub struct HorizonMetrics {
    /// H, s.
    pub seconds: f64,
    /// FIT and RMSE per output over all windows.
    #[serde(flatten)]
    pub metrics: Metrics,
}

pub(crate) fn metrics_of(seqs: &[Sequence], preds: &[Vec<Vec<f64>>], n: usize) -> Metrics {
    let (fit, rmse) = crate::evaluate::metrics::scores(seqs, preds, n);
    Metrics { fit, rmse }
}

/// Window starts `0, hs, 2·hs, …` of a sequence of length `n`.
pub(crate) fn window_starts(n: usize, hs: usize) -> impl Iterator<Item = (usize, usize)> {
    (0..n)
        .step_by(hs.max(1))
        .map(move |k| (k, (k + hs.max(1)).min(n)))
}

/// Horizon-H predictions of `predict(k0, end)` over all windows of all
/// sequences, scored against the targets.
pub(crate) fn horizon_metrics(
    seqs: &[Sequence],
    n_out: usize,
    h_s: f64,
    dt: f64,
    mut predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
) -> HorizonMetrics {
    let hs = ((h_s / dt).round() as usize).max(1);
    let preds: Vec<Vec<Vec<f64>>> = seqs
        .iter()
        .enumerate()
        .map(|(i, s)| {
            window_starts(s.x.len(), hs)
                .flat_map(|(k0, end)| predict(i, k0, end))
                .collect()
        })
        .collect();
    HorizonMetrics {
        seconds: h_s,
        metrics: metrics_of(seqs, &preds, n_out),
    }
}

/// FIT % = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) per output.
pub fn fit(y: &[Vec<f64>], yhat: &[Vec<f64>], out: usize) -> f64 {
    let n = y.len() as f64;
    let mean = y.iter().map(|r| r[out]).sum::<f64>() / n;
    let num: f64 = y
        .iter()
        .zip(yhat)
        .map(|(a, b)| (a[out] - b[out]).powi(2))
        .sum::<f64>()
        .sqrt();
    let den: f64 = y
        .iter()
        .map(|a| (a[out] - mean).powi(2))
        .sum::<f64>()
        .sqrt();
    if den <= 0.0 {
        return if num <= 0.0 { 100.0 } else { f64::NEG_INFINITY };
    }
    100.0 * (1.0 - num / den)
}

/// RMSE per output, physical units.
pub fn rmse(y: &[Vec<f64>], yhat: &[Vec<f64>], out: usize) -> f64 {
    (y.iter()
        .zip(yhat)
        .map(|(a, b)| (a[out] - b[out]).powi(2))
        .sum::<f64>()
        / y.len() as f64)
        .sqrt()
}

/// FIT and RMSE per output over a set of sequences (concatenated).
pub fn scores(seqs: &[Sequence], preds: &[Vec<Vec<f64>>], n_out: usize) -> (Vec<f64>, Vec<f64>) {
    let y: Vec<Vec<f64>> = seqs.iter().flat_map(|s| s.y.clone()).collect();
    let yh: Vec<Vec<f64>> = preds.iter().flat_map(|p| p.clone()).collect();
    (
        (0..n_out).map(|o| fit(&y, &yh, o)).collect(),
        (0..n_out).map(|o| rmse(&y, &yh, o)).collect(),
    )
}
