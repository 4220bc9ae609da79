//! The scores: FIT and RMSE per output, in free run and over horizon windows.

use crate::data::sequences::Sequence;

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
    /// The prediction horizon H, s.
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
    /// Scores of the free run over the whole file (no measured state fed
    /// back after the start).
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

/// Running sums of one output's scores, one sample at a time: the count,
/// the mean and the sum of squared deviations of the measured values
/// (Welford's update, exact to rounding however large the mean), and the
/// sum of squared errors. An evaluation holds a few of these per file and
/// output, not the predictions.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Acc {
    n: f64,
    mean: f64,
    m2: f64,
    sse: f64,
}

impl Acc {
    /// Adds a measured value and its prediction.
    pub(crate) fn add(&mut self, y: f64, p: f64) {
        self.n += 1.0;
        let d = y - self.mean;
        self.mean += d / self.n;
        self.m2 += d * (y - self.mean);
        self.sse += (y - p) * (y - p);
    }

    /// The sums of both sets of samples (Chan et al.'s merge).
    pub(crate) fn merge(&self, o: &Acc) -> Acc {
        let n = self.n + o.n;
        if n == 0.0 {
            return Acc::default();
        }
        let d = o.mean - self.mean;
        Acc {
            n,
            mean: self.mean + d * o.n / n,
            m2: self.m2 + o.m2 + d * d * self.n * o.n / n,
            sse: self.sse + o.sse,
        }
    }

    /// FIT % and RMSE ([`fit`]'s rules: NaN FIT for a constant output or
    /// no sample, −∞ for a prediction that is not finite).
    pub(crate) fn scores(&self) -> (f64, f64) {
        let den = self.m2.max(0.0).sqrt();
        let num = self.sse.sqrt();
        let fit = if !(den > 0.0) {
            f64::NAN
        } else if num.is_nan() {
            f64::NEG_INFINITY
        } else {
            100.0 * (1.0 - num / den)
        };
        (fit, (self.sse / self.n).sqrt())
    }
}

/// Scores accumulated per file and output ([`Acc`]): the pooled scores
/// and each file's, from one pass over the predictions.
#[derive(Clone, Debug)]
pub(crate) struct Tally {
    files: Vec<Vec<Acc>>,
}

impl Tally {
    /// No sample yet, of `n_files` files and `n_out` outputs.
    pub(crate) fn new(n_files: usize, n_out: usize) -> Tally {
        Tally {
            files: vec![vec![Acc::default(); n_out]; n_files],
        }
    }

    /// Adds the measured outputs `y` (the first `n_out` values of a row)
    /// and their prediction `p` of file `i`.
    pub(crate) fn add(&mut self, i: usize, y: &[f64], p: &[f64]) {
        for (o, a) in self.files[i].iter_mut().enumerate() {
            a.add(y[o], p[o]);
        }
    }

    fn metrics(accs: &[Acc]) -> Metrics {
        let (fit, rmse) = accs.iter().map(Acc::scores).unzip();
        Metrics { fit, rmse }
    }

    /// The scores of file `i`.
    pub(crate) fn file(&self, i: usize) -> Metrics {
        Tally::metrics(&self.files[i])
    }

    /// The scores over every file.
    pub(crate) fn pooled(&self) -> Metrics {
        let n_out = self.files.first().map_or(0, Vec::len);
        let all: Vec<Acc> = (0..n_out)
            .map(|o| {
                self.files
                    .iter()
                    .fold(Acc::default(), |a, f| a.merge(&f[o]))
            })
            .collect();
        Tally::metrics(&all)
    }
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

/// Horizon-H predictions over all windows of all sequences, scored as
/// they are made (the predicted samples only: a window's start sample,
/// which a model may copy from the measurement, is left out), so that the
/// pooled, per-file and per-window scores come from one run and no
/// prediction is held.
pub(crate) struct HorizonRun {
    seconds: f64,
    tally: Tally,
    windows: Vec<WindowScore>,
}

impl HorizonRun {
    /// The prediction horizon H, s.
    pub(crate) fn seconds(&self) -> f64 {
        self.seconds
    }

    /// Runs `predict(i, k0, end)` (samples `k0..end` of sequence `i`,
    /// predicted from `k0`) over every window of horizon `h_s`, keeping
    /// each window's RMSE if `keep_windows`. The targets are the first
    /// `n_out` values of each `y` row.
    pub(crate) fn new(
        seqs: &[Sequence],
        n_out: usize,
        h_s: f64,
        dt: f64,
        keep_windows: bool,
        mut predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
    ) -> HorizonRun {
        let hs = ((h_s / dt).round() as usize).max(1);
        let mut tally = Tally::new(seqs.len(), n_out);
        let mut windows = vec![];
        for (i, s) in seqs.iter().enumerate() {
            for (k0, end) in window_starts(s.y.len(), hs) {
                let w = predict(i, k0, end);
                let (wy, wp) = (&s.y[k0 + 1..end], w.get(1..).unwrap_or_default());
                let mut acc = vec![Acc::default(); n_out];
                for (y, p) in wy.iter().zip(wp) {
                    for (o, a) in acc.iter_mut().enumerate() {
                        a.add(y[o], p[o]);
                    }
                    tally.add(i, y, p);
                }
                if keep_windows {
                    windows.push(WindowScore {
                        file: i,
                        start_s: k0 as f64 * dt,
                        rmse: acc
                            .iter()
                            .map(|a| if a.n > 0.0 { a.scores().1 } else { 0.0 })
                            .collect(),
                    });
                }
            }
        }
        HorizonRun {
            seconds: h_s,
            tally,
            windows,
        }
    }

    /// Scores over all windows of all sequences, with each window's.
    pub(crate) fn pooled(&self) -> HorizonMetrics {
        HorizonMetrics {
            seconds: self.seconds,
            metrics: self.tally.pooled(),
            windows: self.windows.clone(),
        }
    }

    /// Scores over the windows of sequence `i`.
    pub(crate) fn of_file(&self, i: usize) -> HorizonMetrics {
        HorizonMetrics {
            seconds: self.seconds,
            metrics: self.tally.file(i),
            windows: vec![],
        }
    }

    /// The curve's point: the pooled mean FIT.
    pub(crate) fn point(&self) -> CurvePoint {
        let m = self.tally.pooled();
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
    HorizonRun::new(seqs, n_out, h_s, dt, true, predict).pooled()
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
        let run = HorizonRun::new(&seqs, 1, 0.5, 0.1, true, |i, k0, end| {
            seqs[i].y[k0..end]
                .iter()
                .map(|r| vec![r[0] + i as f64])
                .collect()
        });
        assert_eq!(run.of_file(0).metrics.rmse[0], 0.0);
        assert!((run.of_file(1).metrics.rmse[0] - 1.0).abs() < 1e-12);
        let pooled = run.pooled().metrics.rmse[0];
        assert!((pooled - 0.5f64.sqrt()).abs() < 1e-12, "{pooled}");
        assert!(run
            .pooled()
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

    #[test]
    fn running_sums_score_as_the_two_pass_formula_and_merge_across_files() {
        let y: Vec<Vec<f64>> = (0..200)
            .map(|k| vec![50.0 + (k as f64 * 0.1).sin()])
            .collect();
        let p: Vec<Vec<f64>> = y.iter().map(|r| vec![r[0] + 0.05]).collect();
        let (f2, r2) = (fit(&y, &p, 0), rmse(&y, &p, 0));
        let mut t = Tally::new(2, 1);
        for (k, (a, b)) in y.iter().zip(&p).enumerate() {
            t.add(usize::from(k >= 120), a, b);
        }
        let m = t.pooled();
        assert!((m.fit[0] - f2).abs() < 1e-9, "{} {f2}", m.fit[0]);
        assert!((m.rmse[0] - r2).abs() < 1e-12);
        assert!((t.file(0).fit[0] - fit(&y[..120], &p[..120], 0)).abs() < 1e-9);
        // A constant output: not computable, not −∞.
        let mut c = Tally::new(1, 1);
        c.add(0, &[1.0], &[2.0]);
        c.add(0, &[1.0], &[0.5]);
        assert!(c.pooled().fit[0].is_nan());
        assert!((c.pooled().rmse[0] - (1.25f64 / 2.0).sqrt()).abs() < 1e-12);
    }
}
