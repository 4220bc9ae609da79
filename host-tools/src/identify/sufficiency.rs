//! Is the log long enough? The same recipe trained again on the first
//! 25 % and 50 % of each training file, each model scored in free run on
//! the validation files: FIT against the amount of training data, and a
//! sentence on what more data would likely gain.

use crate::data::sequences::{load_sequences, CurrentMode, Resample};
use crate::error::{Context, Interrupted, Result};
use crate::identify::fit::{fit, Job, Loaded, Signals};
use crate::identify::metrics::{mean, scores};
use crate::identify::model::load_model;
use crate::identify::recipe::{Attitude, ModelFamily, Recipe};
use std::path::{Path, PathBuf};

/// The shares of the training data the curve is measured at (the full
/// data is the model trained anyway).
pub const FRACTIONS: [f64; 2] = [0.25, 0.5];

/// One point: a model trained on a share of the data.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Point {
    /// Share of each training file used (its first part).
    pub fraction: f64,
    /// Minutes of training data.
    pub minutes: f64,
    /// Validation FIT % per output, free run.
    #[serde(serialize_with = "crate::identify::metrics::ser_fits")]
    pub fit: Vec<f64>,
    /// The mean of `fit` over the outputs, %.
    #[serde(serialize_with = "crate::identify::metrics::ser_fit")]
    pub mean_fit: f64,
}

/// One model's curve.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Curve {
    /// `network`, `statespace` or `ARX`.
    pub label: String,
    /// Ascending in the data used, the full data last.
    pub points: Vec<Point>,
    /// What the curve says, in a sentence.
    pub sentence: String,
}

impl Curve {
    /// A curve from its points (ascending), with the sentence.
    pub fn new(label: &str, points: Vec<Point>) -> Curve {
        let sentence = sentence(label, &points);
        Curve {
            label: label.into(),
            points,
            sentence,
        }
    }
}

/// What the last doubling of the data gained, and so what the next would
/// likely gain (a learning curve flattens: at most about as much).
fn sentence(label: &str, p: &[Point]) -> String {
    let [.., a, b] = p else {
        return format!("{label}: not enough points for a data-sufficiency estimate.");
    };
    let gain = b.mean_fit - a.mean_fit;
    let (fa, fb) = (a.mean_fit, b.mean_fit);
    let (ma, mb) = (a.minutes, b.minutes);
    if !gain.is_finite() {
        format!("{label}: the validation FIT is not finite at {ma:.0} or {mb:.0} min of data, so no estimate.")
    } else if gain > 1.0 {
        format!(
            "{label}: doubling the training data from {ma:.0} to {mb:.0} min raised the mean validation FIT by {gain:.1} points ({fa:.1} → {fb:.1} %); doubling it again would likely gain up to about {gain:.1} more: log more data."
        )
    } else if gain >= -1.0 {
        format!(
            "{label}: doubling the training data from {ma:.0} to {mb:.0} min changed the mean validation FIT by {gain:+.1} points ({fa:.1} → {fb:.1} %); more data of the same kind would likely gain under a point: the model or the kind of data, not its amount, limits the FIT."
        )
    } else {
        format!(
            "{label}: the model trained on {ma:.0} min scored {:.1} points higher on validation than on {mb:.0} min ({fa:.1} against {fb:.1} %): the FIT is not limited by the amount of data (training varies by this much from run to run).",
            -gain
        )
    }
}

/// Truncated copies of the training files, one set per share in
/// [`FRACTIONS`], and the rows each set and the whole data hold.
#[derive(Debug)]
pub struct Parts {
    /// Per share, the copies (the first part of each file's data rows).
    pub files: Vec<Vec<PathBuf>>,
    /// Per share, the rows of its copies.
    pub rows: Vec<usize>,
    /// The rows of the files themselves.
    pub total: usize,
}

/// The rows kept of `n` for the share `fraction` (at least two).
fn kept(n: usize, fraction: f64) -> usize {
    ((n as f64 * fraction).round() as usize).clamp(2, n)
}

/// Copies of `files` for every share in [`FRACTIONS`] in `dir`, each file
/// read once (and one in memory at a time).
pub fn truncated_copies(files: &[PathBuf], dir: &Path) -> Result<Parts> {
    let mut parts = Parts {
        files: vec![vec![]; FRACTIONS.len()],
        rows: vec![0; FRACTIONS.len()],
        total: 0,
    };
    for (k, _) in FRACTIONS.iter().enumerate() {
        let d = dir.join(format!("part{k}"));
        std::fs::create_dir_all(&d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    for (i, f) in files.iter().enumerate() {
        let t = crate::data::read_table(f)?;
        let name = f
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| format!("data{i}.csv"));
        let header: Vec<&str> = t.columns.iter().map(String::as_str).collect();
        parts.total += t.rows.len();
        for (k, &fr) in FRACTIONS.iter().enumerate() {
            let n = kept(t.rows.len(), fr);
            let out = dir.join(format!("part{k}")).join(format!("{i}_{name}"));
            crate::data::write_csv(&out, &header, &t.rows[..n])?;
            parts.files[k].push(out);
            parts.rows[k] += n;
        }
    }
    Ok(parts)
}

/// The free-run validation FIT per output of a model file on `val`.
pub fn val_fit(
    model: &Path,
    val: &[PathBuf],
    current: CurrentMode,
    resample: Option<Resample>,
) -> Result<Vec<f64>> {
    let mut m = load_model(model)?;
    let inputs: Vec<String> = m
        .inputs
        .iter()
        .filter(|n| !n.starts_with("current_b"))
        .cloned()
        .collect();
    let (seqs, _) = load_sequences(val, &inputs, &m.state_names(), current, resample)?;
    let n_out = m.outputs.len();
    let preds: Vec<Vec<Vec<f64>>> = seqs.iter().map(|s| m.run(&s.x, &s.y)).collect();
    let targets: Vec<crate::identify::network::Sequence> = seqs
        .into_iter()
        .map(|s| crate::identify::network::Sequence {
            y: s.y.into_iter().map(|r| r[..n_out].to_vec()).collect(),
            ..s
        })
        .collect();
    Ok(scores(&targets, &preds, n_out).0)
}

/// Measures the curves: `fit_on(files, model)` trains the recipe on
/// truncated copies `files` of the training files `train` (writing its
/// model to `model`, a scratch path) and returns each model's validation
/// FIT per output, by label; `full` is the same for the full data, `dt`
/// the sample time. The copies are removed afterwards.
pub fn measure(
    train: &[PathBuf],
    dt: f64,
    full: Vec<(String, Vec<f64>)>,
    mut fit_on: impl FnMut(&[PathBuf], &Path) -> Result<Vec<(String, Vec<f64>)>>,
) -> Result<Vec<Curve>> {
    let tmp = tempfile::Builder::new()
        .prefix(".rovnet-sufficiency")
        .tempdir()
        .context("cannot create a scratch directory for the data-sufficiency runs")?;
    let mut pts: Vec<(String, Vec<Point>)> =
        full.iter().map(|(l, _)| (l.clone(), vec![])).collect();
    let parts = truncated_copies(train, tmp.path())?;
    let minutes = |rows: usize| rows as f64 * dt / 60.0;
    for (k, &f) in FRACTIONS.iter().enumerate() {
        eprintln!(
            "data sufficiency: the same recipe on the first {:.0} % of each training file",
            100.0 * f
        );
        let fits = fit_on(&parts.files[k], &tmp.path().join(format!("part{k}.rvnt")))?;
        for (label, fit) in fits {
            if let Some((_, v)) = pts.iter_mut().find(|(l, _)| *l == label) {
                v.push(point(f, minutes(parts.rows[k]), fit));
            }
        }
    }
    let m = minutes(parts.total);
    Ok(pts
        .into_iter()
        .zip(full)
        .map(|((label, mut v), (_, fit))| {
            v.push(point(1.0, m, fit));
            Curve::new(&label, v)
        })
        .collect())
}

/// What a data-sufficiency run trains on and how: the data, the signals,
/// and the state-space recipe's windows and attitude. `rovnet train
/// --sufficiency` and the demo both measure through [`Run::measure`].
#[derive(Debug)]
pub(crate) struct Run<'a> {
    /// The training files (each cut to its first 25 % and 50 %).
    pub train: &'a [PathBuf],
    /// The validation files every model is scored on.
    pub val: &'a [PathBuf],
    /// The input column names every model is trained on.
    pub inputs: &'a [String],
    /// The output column names every model predicts and is scored on.
    pub outputs: &'a [String],
    /// How current columns are used.
    pub current: CurrentMode,
    /// The data's sampling.
    pub sampling: Option<Resample>,
    /// The state-space recipe's attitude.
    pub attitude: Attitude,
    /// The state-space recipe's windows, s.
    pub windows: &'a [f64],
    /// Units and the current's use, for the model files.
    pub signals: &'a Signals,
    /// The sample time, s.
    pub dt: f64,
    /// The ARX baseline's fixed orders, if any.
    pub arx_orders: Option<(usize, usize, usize)>,
    /// The physics model's options (its vehicle file goes beside the
    /// scratch model), when a recipe is the physics model's.
    pub physics: Option<&'a crate::identify::physics::fit::PhysicsOptions>,
}

impl Run<'_> {
    /// The curves of `models` (each recipe with its model's validation
    /// FIT per output on all the data) and of ARX (`arx_full`: its FIT on
    /// all the data, fitted here if `None`): each recipe trained again on
    /// 25 % and 50 % of each training file (written, unchecked for
    /// boundedness, to a scratch file) and scored in free run on the
    /// validation files. A stop (Ctrl-C) is an [`Interrupted`] error: a
    /// curve of models whose training was cut short would advise on
    /// nothing.
    pub(crate) fn measure(
        &self,
        models: &[(Recipe, Vec<f64>)],
        arx_full: Option<Vec<f64>>,
    ) -> Result<Vec<Curve>> {
        let stopped = || {
            Err::<(), crate::error::Error>(
                Interrupted("the data-sufficiency runs were stopped before they finished".into())
                    .into(),
            )
        };
        let load = |files: &[PathBuf]| {
            load_sequences(
                files,
                self.inputs,
                self.outputs,
                self.current,
                self.sampling,
            )
        };
        let val_seqs = load(self.val)?.0;
        let arx_full = match arx_full {
            Some(f) => f,
            None => arx_val_fit(&load(self.train)?.0, &val_seqs, self.arx_orders),
        };
        let mut full: Vec<(String, Vec<f64>)> = models
            .iter()
            .map(|(r, fit)| (r.family.to_string(), fit.clone()))
            .collect();
        full.push(("ARX".into(), arx_full));
        measure(self.train, self.dt, full, |files, scratch| {
            if rovnet_io::signals::stopped() {
                stopped()?;
            }
            let (part, dt) = load(files)?;
            let arx = arx_val_fit(&part, &val_seqs, self.arx_orders);
            let mut fits = vec![];
            for (recipe, _) in models {
                let quiet = Recipe {
                    allow_unbounded: true,
                    checkpoint: None,
                    resume: false,
                    ..recipe.clone()
                };
                // The hybrid's sufficiency is its physics part's.
                let family = match recipe.family {
                    ModelFamily::Hybrid => ModelFamily::Physics,
                    f => f,
                };
                let physics = self
                    .physics
                    .map(|p| crate::identify::physics::fit::PhysicsOptions {
                        vehicle_out: scratch.with_extension("toml"),
                        true_vehicle: None,
                        ..p.clone()
                    });
                let report = fit(Job {
                    recipe: &Recipe { family, ..quiet },
                    inputs: self.inputs,
                    outputs: self.outputs,
                    current: self.current,
                    resample: self.sampling,
                    train: files,
                    val: self.val,
                    loaded: (family == ModelFamily::Network).then(|| Loaded {
                        train: part.clone(),
                        val: val_seqs.clone(),
                        dt,
                    }),
                    out: scratch,
                    signals: self.signals,
                    metadata: serde_json::json!({}),
                    attitude: self.attitude,
                    windows: self.windows,
                    physics: physics.as_ref(),
                    residual: None,
                })?
                .training;
                if report.interrupted || rovnet_io::signals::stopped() {
                    stopped()?;
                }
                fits.push((
                    recipe.family.to_string(),
                    val_fit(scratch, self.val, self.current, self.sampling)?,
                ));
            }
            fits.push(("ARX".to_string(), arx));
            Ok(fits)
        })
    }
}

/// The free-run validation FIT per output of the ARX baseline fitted on
/// `train` (orders chosen on `val`, as `rovnet train` chooses them).
pub fn arx_val_fit(
    train: &[crate::identify::network::Sequence],
    val: &[crate::identify::network::Sequence],
    orders: Option<(usize, usize, usize)>,
) -> Vec<f64> {
    let norm = crate::identify::network::Norm::from_data(train);
    let (arx, _) = crate::identify::arx::Arx::select(train, val, &norm, orders);
    let preds: Vec<Vec<Vec<f64>>> = val.iter().map(|s| arx.simulate(&s.x, &s.y[0])).collect();
    let n = val.first().map_or(0, |s| s.y[0].len());
    scores(val, &preds, n).0
}

/// A point from validation FIT per output.
pub fn point(fraction: f64, minutes: f64, fit: Vec<f64>) -> Point {
    Point {
        fraction,
        minutes,
        mean_fit: mean(&fit),
        fit,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(f: f64, fit: f64) -> Point {
        point(f, 40.0 * f, vec![fit])
    }

    #[test]
    fn the_sentence_reads_the_last_doubling() {
        let c = Curve::new("network", vec![p(0.25, 60.0), p(0.5, 70.0), p(1.0, 76.0)]);
        assert!(
            c.sentence.contains("by 6.0 points") && c.sentence.contains("log more data"),
            "{}",
            c.sentence
        );
        let c = Curve::new("ARX", vec![p(0.25, 60.0), p(0.5, 70.0), p(1.0, 70.4)]);
        assert!(
            c.sentence.contains("+0.4") && c.sentence.contains("not its amount"),
            "{}",
            c.sentence
        );
        let c = Curve::new("statespace", vec![p(0.5, 90.0), p(1.0, 85.0)]);
        assert!(
            c.sentence.contains("not limited by the amount"),
            "{}",
            c.sentence
        );
        let c = Curve::new("x", vec![p(1.0, 85.0)]);
        assert!(c.sentence.contains("not enough points"));
    }

    #[test]
    fn truncated_copies_keep_the_header_and_the_first_rows() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("a.csv");
        let rows: Vec<Vec<f64>> = (0..40).map(|k| vec![k as f64 * 0.1, 1.0]).collect();
        crate::data::write_csv(&f, &["t", "tau_x"], &rows).unwrap();
        let parts = truncated_copies(std::slice::from_ref(&f), &d.path().join("q")).unwrap();
        let t = crate::data::read_table(&parts.files[0][0]).unwrap();
        assert_eq!(t.columns, ["t", "tau_x"]);
        assert_eq!(t.rows, rows[..10].to_vec());
        assert_eq!(parts.rows, [10, 20]);
        assert_eq!(parts.total, 40);
    }
}
