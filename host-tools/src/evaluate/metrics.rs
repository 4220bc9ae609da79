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

/// Horizon windows of `hs` predicted samples in a sequence of length `n`:
/// `(k0, end)` with the prediction starting at `k0` and scored on
/// `k0 + 1 .. end`; the next window starts where this one's last scored
/// sample is, so every sample after the first is scored exactly once.
pub(crate) fn window_starts(n: usize, hs: usize) -> impl Iterator<Item = (usize, usize)> {
    let hs = hs.max(1);
    (0..n.saturating_sub(1))
        .step_by(hs)
        .map(move |k| (k, (k + hs + 1).min(n)))
}

/// Horizon-H predictions of `predict(i, k0, end)` (samples `k0..end` of
/// sequence `i`, predicted from `k0`) over all windows of all sequences,
/// scored on the predicted samples only: a window's start sample, which
/// a model may copy from the measurement, is not scored.
pub(crate) fn horizon_metrics(
    seqs: &[Sequence],
    n_out: usize,
    h_s: f64,
    dt: f64,
    mut predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
) -> HorizonMetrics {
    let hs = ((h_s / dt).round() as usize).max(1);
    let mut targets = Vec::with_capacity(seqs.len());
    let mut preds = Vec::with_capacity(seqs.len());
    for (i, s) in seqs.iter().enumerate() {
        let (mut y, mut p) = (vec![], vec![]);
        for (k0, end) in window_starts(s.y.len(), hs) {
            let w = predict(i, k0, end);
            y.extend_from_slice(&s.y[k0 + 1..end]);
            p.extend(w.into_iter().skip(1));
        }
        targets.push(Sequence {
            name: s.name.clone(),
            x: vec![],
            y,
        });
        preds.push(p);
    }
    HorizonMetrics {
        seconds: h_s,
        metrics: metrics_of(&targets, &preds, n_out),
    }
}

/// FIT % = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) per output.
pub fn fit(y: &[Vec<f64>], yhat: &[Vec<f64>], out: usize) -> f64 {
    fit_rmse(|| y.iter().zip(yhat), out).0
}

/// RMSE per output, physical units.
pub fn rmse(y: &[Vec<f64>], yhat: &[Vec<f64>], out: usize) -> f64 {
    fit_rmse(|| y.iter().zip(yhat), out).1
}

/// FIT and RMSE per output over a set of sequences (concatenated), in
/// place: the sums of [`fit`] and [`rmse`] over the concatenation, in the
/// same order, without copying it.
pub fn scores(seqs: &[Sequence], preds: &[Vec<Vec<f64>>], n_out: usize) -> (Vec<f64>, Vec<f64>) {
    let pairs = || {
        seqs.iter()
            .zip(preds)
            .flat_map(|(s, p)| s.y.iter().zip(p.iter()))
    };
    (0..n_out).map(|o| fit_rmse(pairs, o)).unzip()
}

/// FIT % and RMSE of output `o` over the (measured, predicted) pairs that
/// `pairs` yields (called once for the mean, once for the sums).
fn fit_rmse<'a, I>(pairs: impl Fn() -> I, o: usize) -> (f64, f64)
where
    I: Iterator<Item = (&'a Vec<f64>, &'a Vec<f64>)>,
{
    let n = pairs().count() as f64;
    let mean = pairs().map(|(a, _)| a[o]).sum::<f64>() / n;
    let sse = pairs().map(|(a, b)| (a[o] - b[o]).powi(2)).sum::<f64>();
    let den = pairs()
        .map(|(a, _)| (a[o] - mean).powi(2))
        .sum::<f64>()
        .sqrt();
    let num = sse.sqrt();
    let fit = if den <= 0.0 {
        if num <= 0.0 {
            100.0
        } else {
            f64::NEG_INFINITY
        }
    } else {
        100.0 * (1.0 - num / den)
    };
    (fit, (sse / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizon_windows_score_each_sample_after_the_first_once_and_never_a_start() {
        for (n, hs) in [(10, 3), (10, 1), (7, 10), (2, 5), (11, 5)] {
            let w: Vec<_> = window_starts(n, hs).collect();
            let scored: Vec<usize> = w.iter().flat_map(|&(k0, end)| k0 + 1..end).collect();
            assert_eq!(scored, (1..n).collect::<Vec<_>>(), "n {n} hs {hs}: {w:?}");
            assert!(w.iter().all(|&(k0, end)| end - k0 - 1 <= hs));
        }
        assert_eq!(window_starts(1, 3).count(), 0);
    }

    #[test]
    fn a_model_that_copies_the_start_and_then_holds_it_is_not_scored_perfect() {
        // y = k: a "model" that copies y[k0] and holds it is perfect on the
        // start sample only; scored on predicted samples it is not.
        let y: Vec<Vec<f64>> = (0..50).map(|k| vec![k as f64]).collect();
        let s = Sequence {
            name: "s".into(),
            x: vec![vec![0.0]; 50],
            y: y.clone(),
        };
        let hold = |_: usize, k0: usize, end: usize| vec![y[k0].clone(); end - k0];
        let m = horizon_metrics(std::slice::from_ref(&s), 1, 0.2, 0.1, hold);
        assert!(m.metrics.fit[0] < 99.0, "{:?}", m.metrics.fit);
        let exact = |_: usize, k0: usize, end: usize| y[k0..end].to_vec();
        let m = horizon_metrics(&[s], 1, 0.2, 0.1, exact);
        assert!((m.metrics.fit[0] - 100.0).abs() < 1e-9);
    }
}
