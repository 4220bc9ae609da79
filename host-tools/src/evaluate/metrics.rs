//! The scores: FIT and RMSE per output, in free run and over horizon windows.

use crate::identify::network::Sequence;

/// What the tables and the JSON say for a FIT that cannot be computed: a
/// measured output that does not vary (or no sample scored) has no
/// variation for FIT to be relative to. In memory such a FIT is NaN.
pub const FIT_NA: &str = "n/a (constant output)";

/// A FIT % for a table: one decimal, or [`FIT_NA`].
pub fn fit_text(v: f64) -> String {
    if v.is_nan() {
        FIT_NA.to_string()
    } else {
        format!("{v:.1}")
    }
}

/// A FIT % for the JSON: the number, or [`FIT_NA`] (not `null`).
pub fn fit_json(v: f64) -> serde_json::Value {
    if v.is_nan() {
        FIT_NA.into()
    } else {
        v.into()
    }
}

/// FITs per output for the JSON ([`fit_json`]).
pub fn fits_json(v: &[f64]) -> serde_json::Value {
    v.iter().map(|f| fit_json(*f)).collect()
}

/// Serialises a FIT as [`fit_json`] says.
pub fn ser_fit<S: serde::Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&fit_json(*v), s)
}

/// Serialises FITs per output as [`fit_json`] says.
pub fn ser_fits<S: serde::Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    serde::Serialize::serialize(&fits_json(v), s)
}

/// Metrics of one model on a set of sequences.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Metrics {
    /// FIT % per output (NaN: [`FIT_NA`]).
    #[serde(serialize_with = "ser_fits")]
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
    /// Each window's RMSE (empty for the points of the horizon curve).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub windows: Vec<WindowScore>,
}

/// One horizon window's score.
#[derive(Debug, Clone, serde::Serialize)]
pub struct WindowScore {
    /// The file (its index in the evaluation's data).
    pub file: usize,
    /// Where the window starts, s from the file's first sample.
    pub start_s: f64,
    /// RMSE per output over the window's predicted samples.
    pub rmse: Vec<f64>,
}

/// One model's scores on one file.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FileScores {
    /// The data file.
    pub file: String,
    /// Free run.
    pub free: Metrics,
    /// Horizon-H predictions, per H (the evaluation's horizons).
    pub horizon: Vec<HorizonMetrics>,
}

/// A point of the horizon curve: the mean FIT over the outputs of
/// horizon-H predictions, or of the free run (`seconds` none).
#[derive(Debug, Clone, serde::Serialize)]
pub struct CurvePoint {
    /// H, s (none: the free run).
    pub seconds: Option<f64>,
    /// Mean FIT %, over the outputs that have one.
    #[serde(serialize_with = "ser_fit")]
    pub mean_fit: f64,
    /// FIT % per output.
    #[serde(serialize_with = "ser_fits")]
    pub fit: Vec<f64>,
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

/// Horizon-H predictions over all windows of all sequences, kept per
/// sequence (the predicted samples only: a window's start sample, which a
/// model may copy from the measurement, is left out), so that the pooled,
/// per-file and per-window scores come from one run.
pub(crate) struct HorizonRun {
    seconds: f64,
    targets: Vec<Sequence>,
    preds: Vec<Vec<Vec<f64>>>,
    windows: Vec<WindowScore>,
}

impl HorizonRun {
    /// H, s.
    pub(crate) fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Runs `predict(i, k0, end)` (samples `k0..end` of sequence `i`,
    /// predicted from `k0`) over every window of horizon `h_s`.
    pub(crate) fn new(
        seqs: &[Sequence],
        n_out: usize,
        h_s: f64,
        dt: f64,
        mut predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
    ) -> HorizonRun {
        let hs = ((h_s / dt).round() as usize).max(1);
        let mut targets = Vec::with_capacity(seqs.len());
        let mut preds = Vec::with_capacity(seqs.len());
        let mut windows = vec![];
        for (i, s) in seqs.iter().enumerate() {
            let (mut y, mut p) = (vec![], vec![]);
            for (k0, end) in window_starts(s.y.len(), hs) {
                let w = predict(i, k0, end);
                let (wy, wp) = (&s.y[k0 + 1..end], w.get(1..).unwrap_or_default());
                let rmse = (0..n_out)
                    .map(|o| {
                        let sse: f64 = wy.iter().zip(wp).map(|(a, b)| (a[o] - b[o]).powi(2)).sum();
                        (sse / wy.len().max(1) as f64).sqrt()
                    })
                    .collect();
                windows.push(WindowScore {
                    file: i,
                    start_s: k0 as f64 * dt,
                    rmse,
                });
                y.extend_from_slice(wy);
                p.extend(w.into_iter().skip(1));
            }
            targets.push(Sequence {
                name: s.name.clone(),
                x: vec![],
                y,
            });
            preds.push(p);
        }
        HorizonRun {
            seconds: h_s,
            targets,
            preds,
            windows,
        }
    }

    /// Scores over all windows of all sequences, with each window's.
    pub(crate) fn pooled(&self, n_out: usize) -> HorizonMetrics {
        HorizonMetrics {
            seconds: self.seconds,
            metrics: metrics_of(&self.targets, &self.preds, n_out),
            windows: self.windows.clone(),
        }
    }

    /// Scores over the windows of sequence `i`.
    pub(crate) fn of_file(&self, i: usize, n_out: usize) -> HorizonMetrics {
        HorizonMetrics {
            seconds: self.seconds,
            metrics: metrics_of(&self.targets[i..i + 1], &self.preds[i..i + 1], n_out),
            windows: vec![],
        }
    }

    /// The curve's point: the pooled mean FIT.
    pub(crate) fn point(&self, n_out: usize) -> CurvePoint {
        let m = metrics_of(&self.targets, &self.preds, n_out);
        CurvePoint {
            seconds: Some(self.seconds),
            mean_fit: mean(&m.fit),
            fit: m.fit,
        }
    }
}

/// The mean of the FITs that could be computed (NaN for none).
pub(crate) fn mean(v: &[f64]) -> f64 {
    let (sum, n) = v
        .iter()
        .filter(|x| !x.is_nan())
        .fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    sum / n as f64
}

/// The horizons of the horizon curve that fit data whose longest file is
/// `longest` samples at `dt`: 1 s to 10 min, at least two samples, shorter
/// than the file.
pub(crate) fn curve_horizons(dt: f64, longest: usize) -> Vec<f64> {
    [1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0]
        .into_iter()
        .filter(|h| {
            let n = (h / dt).round() as usize;
            n >= 2 && n < longest
        })
        .collect()
}

/// Horizon-H predictions scored over all windows of all sequences (see
/// [`HorizonRun`]).
#[cfg(test)]
pub(crate) fn horizon_metrics(
    seqs: &[Sequence],
    n_out: usize,
    h_s: f64,
    dt: f64,
    predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
) -> HorizonMetrics {
    HorizonRun::new(seqs, n_out, h_s, dt, predict).pooled(n_out)
}

/// FIT % = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) per output (NaN, [`FIT_NA`], when
/// the measured output is constant).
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
    let fit = if !(den > 0.0) {
        // No variation to be relative to (or no sample): not computable.
        f64::NAN
    } else if num.is_nan() {
        // A prediction that is not finite: infinitely bad.
        f64::NEG_INFINITY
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
        let m = horizon_metrics(std::slice::from_ref(&s), 1, 0.2, 0.1, exact);
        assert!((m.metrics.fit[0] - 100.0).abs() < 1e-9);
        // Two-sample windows over 49 predicted samples: 25 windows, each
        // scored alone; the exact model's are all 0.
        assert_eq!(m.windows.len(), 25);
        assert!(m.windows.iter().all(|w| w.rmse[0] == 0.0));
        assert_eq!(m.windows[1].start_s, 0.2);
    }

    #[test]
    fn per_file_and_pooled_scores_come_from_the_same_windows() {
        // Two files, a model off by 1 on the second only.
        let seq = |name: &str| Sequence {
            name: name.into(),
            x: vec![vec![0.0]; 30],
            y: (0..30).map(|k| vec![(k as f64 * 0.3).sin()]).collect(),
        };
        let seqs = [seq("a"), seq("b")];
        let run = HorizonRun::new(&seqs, 1, 0.5, 0.1, |i, k0, end| {
            seqs[i].y[k0..end]
                .iter()
                .map(|r| vec![r[0] + i as f64])
                .collect()
        });
        assert_eq!(run.of_file(0, 1).metrics.rmse[0], 0.0);
        assert!((run.of_file(1, 1).metrics.rmse[0] - 1.0).abs() < 1e-12);
        let pooled = run.pooled(1).metrics.rmse[0];
        assert!((pooled - 0.5f64.sqrt()).abs() < 1e-12, "{pooled}");
        assert!(run
            .pooled(1)
            .windows
            .iter()
            .filter(|w| w.file == 1)
            .all(|w| (w.rmse[0] - 1.0).abs() < 1e-12));
    }

    #[test]
    fn the_curve_keeps_horizons_of_two_samples_up_to_the_file_length() {
        assert_eq!(curve_horizons(0.1, 100), vec![1.0, 2.0, 5.0]);
        assert_eq!(
            curve_horizons(1.0, 1000),
            vec![2.0, 5.0, 10.0, 20.0, 30.0, 60.0, 120.0, 300.0, 600.0]
        );
        assert!(curve_horizons(0.1, 5).is_empty());
    }
}
