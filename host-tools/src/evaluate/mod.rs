//! Judging models on logs: each model file loaded in f64 ([`model`];
//! the paper's network started as [`start`] says), run
//! in free run and over horizon windows and scored ([`metrics`]), held at
//! zero, full ± and random input ([`mod@stability`]), beside an ARX baseline;
//! the figures and the report are drawn by [`crate::report`] from what
//! [`evaluate`] returns. The model loading, the scores and the
//! boundedness check live in [`crate::identify`] (its fit runs them too)
//! and are re-exported here.

pub mod config;
pub mod dead_reckoning;
pub mod train_report;

pub use crate::identify::{metrics, model, stability, start};
pub use config::*;
pub use dead_reckoning::*;
pub use metrics::*;
pub use model::*;
pub use stability::*;
pub use start::*;
use train_report::train_reports;
pub use train_report::{file_crc, train_report};

use crate::data::sequences::load_sequences;
use crate::data::sequences::Sequence;
use crate::error::{bail, Result};
use crate::identify::arx::Arx;
use crate::identify::network::Norm;
use rovnet_io::outputs::{Out, Outputs};
use std::path::PathBuf;

/// A figure written as PNG and SVG, with its caption.
#[derive(Debug, Clone, serde::Serialize)]
pub struct FigureFile {
    /// Path of the figure's PNG file.
    pub png: PathBuf,
    /// Path of the figure's SVG file.
    pub svg: PathBuf,
    /// What it shows, on which data.
    pub caption: String,
}

/// One model's scores.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ModelEval {
    /// `network`, `statespace` or `ARX` (with the file stem when two
    /// models share a kind).
    pub label: String,
    /// `network`, `statespace` or `arx`.
    pub kind: String,
    /// Model file (none for ARX).
    pub file: Option<PathBuf>,
    /// Parameters in the model file.
    pub params: usize,
    /// Free run of each whole sequence.
    pub free: Metrics,
    /// Horizon-H predictions, per H (with each window's RMSE).
    pub horizon: Vec<HorizonMetrics>,
    /// The same scores per data file.
    pub per_file: Vec<FileScores>,
    /// Mean FIT against the horizon, 1 s up to the free run (the last
    /// point): how long the model can be trusted.
    pub curve: Vec<CurvePoint>,
    /// Boundedness check (trained models only).
    pub stability: Option<Stability>,
}

/// What an evaluation produced.
#[derive(Debug, serde::Serialize)]
pub struct Evaluation {
    /// The outputs scored, in the models' column order.
    pub outputs: Vec<String>,
    /// Output units, from the (first) model file (`"1"` unitless, `""`
    /// unknown).
    pub units: Vec<String>,
    /// The prediction horizons scored, s.
    pub horizons: Vec<f64>,
    /// Burn-in of the paper's network before each horizon window, s.
    pub burn_in: f64,
    /// The models (ARX last, if asked for).
    pub models: Vec<ModelEval>,
    /// Figures written, with their captions.
    pub figures: Vec<FigureFile>,
    /// The ARX baseline's orders and how they were chosen.
    pub arx: Option<crate::identify::arx::OrderSelection>,
    /// How the paper's network started each run.
    pub network_start: Start,
}

impl Evaluation {
    /// Every path it holds (the model files, the data files scored, the
    /// figures) through `f`: where a commit puts staged files.
    pub fn map_paths(&mut self, f: impl Fn(&std::path::Path) -> PathBuf) {
        for m in &mut self.models {
            m.file = m.file.as_deref().map(&f);
            for s in &mut m.per_file {
                s.file = f(std::path::Path::new(&s.file)).display().to_string();
            }
        }
        for g in &mut self.figures {
            g.png = f(&g.png);
            g.svg = f(&g.svg);
        }
    }
}

/// The horizons scored when `--horizons` is not given (those that fit the
/// data), s.
pub const DEFAULT_HORIZONS: [f64; 2] = [10.0, 60.0];

/// An evaluation's scores with what its figures and report are drawn
/// from ([`crate::report::write_evaluation`] draws them).
#[derive(Debug)]
pub struct Evaluated {
    /// The scores per model, output and horizon.
    pub ev: Evaluation,
    /// The first model's data, its outputs only (empty unless ARX or the
    /// figures need it).
    pub seqs: Vec<Sequence>,
    /// Each model's free-run predictions per sequence (ARX last).
    pub preds: Vec<Vec<Vec<Vec<f64>>>>,
    /// The models, loaded.
    pub models: Vec<LoadedModel>,
    /// Each model's training report, for its Fig. 11.
    pub train_reports: Vec<Option<serde_json::Value>>,
    /// The `--plots` directory declared in the outputs.
    pub plots: Option<Out>,
    /// The `--report` page declared in the outputs.
    pub report: Option<Out>,
}

/// Scores an evaluation: its inputs and outputs (`--plots`, then the
/// `--report` that links the figures) declared in `outs` before any work;
/// the figures and the report are [`crate::report::write_evaluation`]'s.
pub fn evaluate(a: &EvalConfig, outs: &mut Outputs) -> Result<Evaluated> {
    if a.models.is_empty() {
        bail!("no --model given");
    }
    // Every input and output before the work.
    outs.inputs("--model", &a.models);
    outs.inputs("--data", crate::data::read_paths(&a.data));
    if let Some(b) = &a.arx {
        outs.inputs("--arx-data", crate::data::read_paths(&b.data));
        outs.inputs("--arx-val", crate::data::read_paths(&b.val));
    }
    outs.inputs("--train-report", &a.train_report);
    let plots = a
        .plots
        .as_ref()
        .map(|d| outs.dir("--plots", d))
        .transpose()?;
    let report = a
        .report
        .as_ref()
        .map(|r| outs.file("--report", r))
        .transpose()?;
    let train_reports = train_reports(a)?;
    if let Some(hs) = &a.horizons {
        if hs.iter().any(|h| !(*h > 0.0) || !h.is_finite()) {
            bail!("--horizons must be seconds > 0 (got {hs:?})");
        }
    }
    // The horizons asked for, or the defaults that fit the data (decided
    // at the first model, whose data and rate set them).
    let mut horizons: Option<Vec<f64>> = a.horizons.clone();
    if !(a.burn_in >= 0.0) || !a.burn_in.is_finite() {
        bail!("--burn-in must be seconds ≥ 0 (got {})", a.burn_in);
    }
    let resample = a.sampling;
    let mut models: Vec<LoadedModel> = a
        .models
        .iter()
        .map(|p| load_model(p))
        .collect::<Result<_>>()?;
    for m in models.iter_mut() {
        m.start = a.start;
    }
    let first = &models[0];
    for (m, p) in models.iter().zip(&a.models).skip(1) {
        if m.outputs != first.outputs || m.sample_time != first.sample_time {
            bail!(
                "{}: outputs {} at {} s differ from {}'s {} at {} s: only models of the same outputs and rate compare",
                p.display(),
                m.outputs.join(","),
                m.sample_time as f32,
                a.models[0].display(),
                first.outputs.join(","),
                first.sample_time as f32
            );
        }
    }
    let outputs = first.outputs.clone();
    let n_out = outputs.len();
    let mut evals = vec![];
    let mut all_preds = vec![];
    let mut target_seqs: Option<Vec<Sequence>> = None;
    let mut dt = first.sample_time;
    let plain = |m: &LoadedModel| -> Vec<String> {
        m.inputs
            .iter()
            .filter(|n| !n.starts_with("current_b"))
            .cloned()
            .collect()
    };
    // ARX and the figures use the first model's inputs and targets.
    let (arx_inputs, current) = (plain(first), first.current);
    // A kind that appears twice is labelled with the file stems.
    let kinds: Vec<&'static str> = models.iter().map(|m| m.kind_name()).collect();
    for (mi, model) in models.iter_mut().enumerate() {
        let plain_inputs = plain(model);
        let (full, d) = load_sequences(
            &a.data,
            &plain_inputs,
            &model.state_names(),
            model.current,
            resample,
        )?;
        dt = d;
        if (dt - model.sample_time).abs() > 1e-4 * model.sample_time {
            bail!(
                "the data's sample time {} s differs from the model's {} s (--resample {} reads the data at the model's rate)",
                crate::data::sequences::short(dt),
                model.sample_time as f32,
                model.sample_time as f32
            );
        }
        // A horizon must predict at least two samples and fit in the data.
        let longest = full.iter().map(|s| s.x.len()).max().unwrap_or(0);
        let horizons = horizons.get_or_insert_with(|| {
            let fit: Vec<f64> = DEFAULT_HORIZONS
                .into_iter()
                .filter(|h| {
                    let n = (h / dt).round() as usize;
                    n >= 2 && n < longest
                })
                .collect();
            if fit.len() < DEFAULT_HORIZONS.len() {
                eprintln!(
                    "note: the data's longest file is {} s, so only the default horizons shorter than that are scored ({:?} s); --horizons chooses",
                    crate::data::sequences::short(longest as f64 * dt),
                    fit
                );
            }
            fit
        });
        for &h in horizons.iter() {
            let samples = (h / dt).round() as usize;
            if samples < 2 {
                bail!(
                    "--horizons {} s is under two samples at the sample time {} s",
                    crate::data::sequences::short(h),
                    crate::data::sequences::short(dt)
                );
            }
            if samples >= longest {
                bail!(
                    "--horizons {} s is not shorter than the longest file ({} s): that is the free run",
                    crate::data::sequences::short(h),
                    crate::data::sequences::short(longest as f64 * dt)
                );
            }
        }
        // The free run, scored as it goes (the targets are the outputs,
        // the leading states); the predictions kept only for the figures.
        let mut free = Tally::new(full.len(), n_out);
        let mut preds: Vec<Vec<Vec<f64>>> = Vec::with_capacity(full.len());
        for (i, s) in full.iter().enumerate() {
            let (mut k, mut kept) = (0, vec![]);
            model.predict_each(&s.x, &s.y, 0, s.x.len(), 0, &mut |p| {
                free.add(i, &s.y[k], p);
                k += 1;
                if plots.is_some() {
                    kept.push(p.to_vec());
                }
            });
            preds.push(kept);
        }
        let burn = (a.burn_in / dt).round() as usize;
        let scored = score(&full, &free, n_out, dt, horizons, |i, k0, end| {
            model.predict(&full[i].x, &full[i].y, k0, end, burn)
        });
        // Boundedness: the training data's ranges when the file has them.
        let meta_range: Option<Vec<(f64, f64)>> = model
            .input_range
            .as_ref()
            .map(|v| v.iter().map(|[a, b]| (*a, *b)).collect());
        let meta_abs = model.output_absmax.clone();
        let (data_range, _) = ranges(full.iter().flat_map(|s| s.x.clone()));
        let (_, data_abs) = ranges(
            full.iter()
                .flat_map(|s| s.y.iter().map(|r| r[..n_out].to_vec())),
        );
        let range = meta_range
            .filter(|r| r.len() == plain_inputs.len())
            .unwrap_or(data_range);
        let absmax = meta_abs.filter(|v| v.len() == n_out).unwrap_or(data_abs);
        let levels = model
            .input_levels
            .clone()
            .filter(|l| l.len() == plain_inputs.len())
            .unwrap_or_else(|| input_levels(full.iter().flat_map(|s| s.x.clone())));
        let stab = stability(model, &range, &levels, &absmax, 1800.0);
        let kind = kinds[mi];
        let label = if kinds.iter().filter(|k| **k == kind).count() > 1 {
            format!(
                "{kind}:{}",
                a.models[mi]
                    .file_stem()
                    .unwrap_or_default()
                    .to_string_lossy()
            )
        } else {
            kind.to_string()
        };
        evals.push(ModelEval {
            label,
            kind: kind.to_string(),
            file: Some(a.models[mi].clone()),
            params: model.params,
            free: scored.free,
            horizon: scored.horizon,
            per_file: scored.per_file,
            curve: scored.curve,
            stability: Some(stab),
        });
        all_preds.push(preds);
        // The first model's data, its outputs only, for ARX and the
        // figures (not copied when its states are its outputs).
        if target_seqs.is_none() && (a.arx.is_some() || plots.is_some()) {
            target_seqs = Some(
                if full
                    .iter()
                    .all(|s| s.y.first().is_none_or(|r| r.len() == n_out))
                {
                    full
                } else {
                    full.into_iter()
                        .map(|s| Sequence {
                            name: s.name,
                            x: s.x,
                            y: s.y.into_iter().map(|r| r[..n_out].to_vec()).collect(),
                        })
                        .collect()
                },
            );
        }
    }
    let horizons = horizons.unwrap_or_default();
    let seqs = target_seqs.unwrap_or_default();
    let mut arx_selection = None;
    if let Some(b) = &a.arx {
        let loaded;
        let fit_on: &[Sequence] = if b.data.is_empty() {
            &seqs
        } else {
            loaded = load_sequences(&b.data, &arx_inputs, &outputs, current, resample)?.0;
            &loaded
        };
        let arx_val = if b.val.is_empty() {
            vec![]
        } else {
            load_sequences(&b.val, &arx_inputs, &outputs, current, resample)?.0
        };
        crate::identify::arx::require_samples(
            fit_on,
            if b.data.is_empty() {
                "the evaluated data (the ARX baseline's, without --arx-data)"
            } else {
                "--arx-data"
            },
        )?;
        let (arx, sel) = Arx::select(fit_on, &arx_val, &Norm::from_data(fit_on), b.orders);
        arx_selection = Some(sel);
        let mut free = Tally::new(seqs.len(), n_out);
        let mut ap: Vec<Vec<Vec<f64>>> = Vec::with_capacity(seqs.len());
        for (i, s) in seqs.iter().enumerate() {
            let p = arx.simulate(&s.x, &s.y[0]);
            for (y, q) in s.y.iter().zip(&p) {
                free.add(i, y, q);
            }
            ap.push(if plots.is_some() { p } else { vec![] });
        }
        let scored = score(&seqs, &free, n_out, dt, &horizons, |i, k0, end| {
            arx.predict(&seqs[i].x, &seqs[i].y, k0, end)
        });
        evals.push(ModelEval {
            label: "ARX".into(),
            kind: "arx".into(),
            file: None,
            params: arx.theta.iter().map(|t| t.len()).sum(),
            free: scored.free,
            horizon: scored.horizon,
            per_file: scored.per_file,
            curve: scored.curve,
            stability: None,
        });
        all_preds.push(ap);
    }
    let ev = Evaluation {
        units: models[0].output_units.clone(),
        outputs,
        horizons: horizons.clone(),
        burn_in: a.burn_in,
        models: evals,
        figures: vec![],
        arx: arx_selection,
        network_start: a.start,
    };
    Ok(Evaluated {
        ev,
        seqs,
        preds: all_preds,
        models,
        train_reports,
        plots,
        report,
    })
}

/// A model's scores: free run, the horizons asked for and the horizon
/// curve, pooled and per file.
struct Scored {
    free: Metrics,
    horizon: Vec<HorizonMetrics>,
    per_file: Vec<FileScores>,
    curve: Vec<CurvePoint>,
}

/// The scores of a model: its free run (`free`, accumulated over `seqs`)
/// and its horizon predictions `predict(i, k0, end)` (each horizon run
/// once, for the pooled, per-file, per-window and curve scores alike),
/// the targets the first `n_out` values of each `y` row.
fn score(
    seqs: &[Sequence],
    free: &Tally,
    n_out: usize,
    dt: f64,
    horizons: &[f64],
    mut predict: impl FnMut(usize, usize, usize) -> Vec<Vec<f64>>,
) -> Scored {
    let longest = seqs.iter().map(|s| s.y.len()).max().unwrap_or(0);
    let curve_hs = curve_horizons(dt, longest);
    let mut runs: Vec<HorizonRun> = vec![];
    let mut run_of = |h: f64, keep: bool, runs: &mut Vec<HorizonRun>| -> usize {
        if let Some(i) = runs.iter().position(|r| r.seconds() == h) {
            return i;
        }
        runs.push(HorizonRun::new(seqs, n_out, h, dt, keep, &mut predict));
        runs.len() - 1
    };
    let asked: Vec<usize> = horizons
        .iter()
        .map(|&h| run_of(h, true, &mut runs))
        .collect();
    let on_curve: Vec<usize> = curve_hs
        .iter()
        .map(|&h| run_of(h, false, &mut runs))
        .collect();
    let pooled = free.pooled();
    let per_file = (0..seqs.len())
        .map(|i| FileScores {
            file: seqs[i].name.clone(),
            free: free.file(i),
            horizon: asked.iter().map(|&r| runs[r].of_file(i)).collect(),
        })
        .collect();
    let mut curve: Vec<CurvePoint> = on_curve.iter().map(|&r| runs[r].point()).collect();
    curve.push(CurvePoint {
        seconds: None,
        mean_fit: mean(&pooled.fit),
        fit: pooled.fit.clone(),
    });
    Scored {
        horizon: asked.iter().map(|&r| runs[r].pooled()).collect(),
        free: pooled,
        per_file,
        curve,
    }
}

/// The data files in words: "test.csv", "a.csv and b.csv", "4 files".
pub fn data_about(files: &[PathBuf]) -> String {
    let names: Vec<String> = files
        .iter()
        .map(|f| {
            f.file_name().map_or(f.display().to_string(), |n| {
                n.to_string_lossy().into_owned()
            })
        })
        .collect();
    match names.as_slice() {
        [] => "no data".into(),
        [a] => a.clone(),
        [a, b] => format!("{a} and {b}"),
        [a, b, c] => format!("{a}, {b} and {c}"),
        v => format!("{} files", v.len()),
    }
}
