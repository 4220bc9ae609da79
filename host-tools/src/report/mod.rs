//! The report: axis ticks ([`ticks`]), the figure drawing
//! ([`figures`]), an evaluation's figures with their captions
//! ([`paper`]), the page from a template ([`page`]), and the score tables
//! (here), which the terminal prints as markdown and the page as tables.

pub mod figures;
pub mod page;
pub mod paper;
pub mod ticks;

use crate::error::Result;
use crate::evaluate::EvalConfig;
use crate::evaluate::*;
use page::{Figure, ModelLine, Page, Section, Table};
pub use paper::{display_name, FigureFile};
use rovnet_io::outputs::Outputs;
use std::path::Path;

pub(crate) use paper::{draw_figures, horizon_figure, sufficiency_figure};

/// The score tables of an evaluation on `about` (the data, in words):
/// FIT of the free run and of each horizon, the free-run RMSE, and each
/// model's parameters and boundedness.
pub fn score_tables(ev: &Evaluation, about: &str) -> Vec<Table> {
    let mut header = vec!["output".to_string()];
    for m in &ev.models {
        header.push(format!("{} free", m.label));
        for h in &m.horizon {
            header.push(format!("{} {} s", m.label, h.seconds));
        }
    }
    let fit_rows = ev
        .outputs
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let mut r = vec![n.clone()];
            for m in &ev.models {
                r.push(fit_text(m.free.fit[i]));
                r.extend(m.horizon.iter().map(|h| fit_text(h.metrics.fit[i])));
            }
            r
        })
        .collect();
    let rmse_rows = ev
        .outputs
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let mut r = vec![n.clone()];
            r.extend(ev.models.iter().map(|m| {
                format!(
                    "{:.4} {}",
                    m.free.rmse[i],
                    // "1" is a unitless value: no unit after the number.
                    ev.units
                        .get(i)
                        .map_or("", |u| if u == "1" { "" } else { u })
                )
                .trim_end()
                .to_string()
            }));
            r
        })
        .collect();
    let model_rows = ev
        .models
        .iter()
        .map(|m| {
            vec![
                m.label.clone(),
                m.params.to_string(),
                match &m.stability {
                    Some(st) => stability_text(st, &ev.outputs, &ev.units),
                    None => "—".into(),
                },
            ]
        })
        .collect();
    vec![
        Table {
            heading: "FIT % (free run; horizon-H windows)".into(),
            caption: format!(
                "FIT = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖) per output on {about}, in free run and over windows of H s each predicted from the measured state at its start (the start sample not scored)."
            ),
            header,
            rows: fit_rows,
        },
        Table {
            heading: "RMSE (free run)".into(),
            caption: format!("Root-mean-square error of the free run on {about}, in the outputs' units."),
            header: std::iter::once("output".to_string())
                .chain(ev.models.iter().map(|m| m.label.clone()))
                .collect(),
            rows: rmse_rows,
        },
        Table {
            heading: "Models: size and boundedness".into(),
            caption: "Parameters in each model file, and the 30-minute free runs from rest at zero, at full ± input and under three random inputs drawn as the training data's (bounded: every output finite and within 10× the training data's largest |output|; an integrating output's rate within 10× its largest rate).".into(),
            header: vec![
                "model".into(),
                "parameters in the file".into(),
                "30-min runs at 0 / full± / random input".into(),
            ],
            rows: model_rows,
        },
    ]
}

/// The lines under the tables: each model's mean free-run FIT, the
/// baseline's orders, how the paper's network started.
pub fn summary_lines(ev: &Evaluation) -> Vec<String> {
    let mut v = vec![format!(
        "mean free-run FIT: {}",
        ev.models
            .iter()
            .map(|m| {
                let f = mean(&m.free.fit);
                format!(
                    "{} {}{}",
                    m.label,
                    fit_text(f),
                    if f.is_nan() { "" } else { " %" }
                )
            })
            .collect::<Vec<_>>()
            .join(", ")
    )];
    let constant: Vec<&str> = ev
        .outputs
        .iter()
        .enumerate()
        .filter(|(i, _)| ev.models.iter().any(|m| m.free.fit[*i].is_nan()))
        .map(|(_, n)| n.as_str())
        .collect();
    if !constant.is_empty() {
        v.push(format!(
            "{FIT_NA}: the measured {} {} not vary in the data, so FIT (relative to that variation) is undefined there; the RMSE still scores it, and the mean FIT is over the other outputs",
            constant.join(", "),
            if constant.len() == 1 { "does" } else { "do" }
        ));
    }
    if let Some(sel) = &ev.arx {
        v.push(format!("baseline: {}", sel.describe()));
    }
    v.push(format!(
        "the paper's network started from {}",
        match ev.network_start {
            Start::Measured =>
                "the measured state (least-squares steady state of the first measured outputs)",
            Start::Rest => "rest (steady state of the first input)",
        }
    ));
    v
}

/// The per-file scores: each model's mean free-run FIT on each file.
pub fn per_file_table(ev: &Evaluation) -> Table {
    let files: Vec<String> = ev
        .models
        .first()
        .map(|m| m.per_file.iter().map(|f| f.file.clone()).collect())
        .unwrap_or_default();
    Table {
        heading: "Per file: mean free-run FIT %".into(),
        caption: "Each model's free-run FIT averaged over the outputs, on each data file alone (the JSON has every output, horizon and window).".into(),
        header: std::iter::once("file".to_string())
            .chain(ev.models.iter().map(|m| m.label.clone()))
            .collect(),
        rows: files
            .iter()
            .enumerate()
            .map(|(i, f)| {
                std::iter::once(
                    Path::new(f)
                        .file_name()
                        .map_or(f.clone(), |n| n.to_string_lossy().into_owned()),
                )
                .chain(
                    ev.models
                        .iter()
                        .map(|m| m.per_file.get(i).map_or("—".into(), |s| fit_text(mean(&s.free.fit)))),
                )
                .collect()
            })
            .collect(),
    }
}

/// The metrics as markdown (what the terminal prints): the score tables,
/// then the summary lines.
pub fn table(ev: &Evaluation) -> String {
    let mut s: String = score_tables(ev, "the data")
        .iter()
        .map(|t| t.markdown() + "\n")
        .collect();
    for l in summary_lines(ev) {
        s += &l;
        s += "\n";
    }
    s
}

pub(crate) fn describe(model: &LoadedModel) -> String {
    model
        .runtime
        .describe(model.inputs.len(), &model.outputs, &model.metadata)
}

/// The identified coefficients of each physics model among `models`,
/// with their 95 % intervals (and the true values, when the training data
/// came from a known vehicle), from the model file's training record.
pub fn coefficient_tables(models: &[LoadedModel], files: &[std::path::PathBuf]) -> Vec<Table> {
    models
        .iter()
        .zip(files)
        .filter(|(m, _)| m.family() == crate::identify::recipe::ModelFamily::Physics)
        .filter_map(|(m, f)| {
            let rows: Vec<crate::identify::physics::intervals::Interval> =
                serde_json::from_value(m.metadata["coefficients"].clone()).ok()?;
            Some(coefficient_table(
                &rows,
                &f.display().to_string(),
                m.metadata["true_vehicle"].as_str(),
            ))
        })
        .collect()
}

/// One physics model's coefficient table.
pub fn coefficient_table(
    rows: &[crate::identify::physics::intervals::Interval],
    file: &str,
    truth: Option<&str>,
) -> Table {
    let with_truth = rows.iter().any(|r| r.truth.is_some());
    let mut header: Vec<String> = ["coefficient", "unit", "identified", "95 % interval"]
        .map(String::from)
        .to_vec();
    if with_truth {
        header.extend(["true".to_string(), "error %".to_string()]);
    }
    let f = |v: f64| format!("{v:.4}");
    Table {
        heading: format!("Identified coefficients ({file})"),
        caption: format!(
            "Fossen's equations as identified: total masses M = m + added mass, couplings m·r_g, damping magnitudes (SNAME derivatives are their negatives), restoring, the input map and the alignment; 95 % intervals from the Gauss–Newton Hessian of the simulation error (block sandwich); \"fixed\": not identified (forces given in N, or the scale mass of unitless commands); \"not identifiable\": the data do not determine it{}.",
            truth.map_or(String::new(), |t| format!(", beside the true values of {t}"))
        ),
        header,
        rows: rows
            .iter()
            .map(|r| {
                let iv = match (r.fixed, r.lo.zip(r.hi), r.identifiable) {
                    (true, _, _) => "fixed".to_string(),
                    (false, None, _) => "not identifiable".to_string(),
                    (false, Some((lo, hi)), true) => format!("[{}, {}]", f(lo), f(hi)),
                    (false, Some((lo, hi)), false) => {
                        format!("[{}, {}] not identifiable", f(lo), f(hi))
                    }
                };
                let mut row = vec![r.name.clone(), r.unit.clone(), f(r.value), iv];
                if with_truth {
                    match r.truth {
                        Some(t) => {
                            row.push(f(t));
                            row.push(if t != 0.0 {
                                format!("{:+.1}", 100.0 * (r.value - t) / t.abs())
                            } else {
                                "—".into()
                            });
                        }
                        None => row.extend(["—".to_string(), "—".to_string()]),
                    }
                }
                row
            })
            .collect(),
    }
}

/// The method, in words (how each model was run and scored).
fn method(a: &EvalConfig, first: &LoadedModel) -> String {
    format!(
        "Free run: the state-space and physics models from the first measured state, ARX from the first measured output, the paper's network from the measured state (the least-squares steady state of the first measured outputs; with --start rest, from rest); none sees measured states afterwards. \
         Horizon H: each file is cut into windows of H s, each predicted from its start — the state-space and physics models from the measured state there, ARX from the measured past outputs, \
         the paper's network from the measured state there (with --start rest: from rest after a burn-in on the preceding {} s of inputs); the start sample is not scored. \
         Boundedness: 30 minutes of free run from rest at zero, full positive and full negative input (each input at the training data's extreme), bounded when every output stays finite and within 10× the largest |output| of the training data (an integrating output: its rate). \
         FIT = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖). Sample time {} s; current: {}.",
        a.burn_in,
        crate::data::sequences::short(first.sample_time),
        first.current
    )
}

/// The page of an evaluation written to `path`: models, score tables,
/// per-file scores, the figures with their captions (or a note why there
/// are none), and the method. `about` names the data in words.
pub fn evaluation_page(
    path: &Path,
    a: &EvalConfig,
    models: &[LoadedModel],
    ev: &Evaluation,
    about: &str,
) -> Page {
    let dir = page::page_dir(path);
    let first = &models[0];
    let data: Vec<String> = a.data.iter().map(|p| p.display().to_string()).collect();
    let lines = models
        .iter()
        .zip(&ev.models)
        .zip(&a.models)
        .map(|((m, e), p)| ModelLine {
            name: format!("{} ({})", display_name(&e.label), e.label),
            file: p.display().to_string(),
            description: describe(m),
            params: m.params,
        })
        .collect();
    let mut scores = Section {
        heading: format!("Scores on {about}"),
        tables: score_tables(ev, about),
        text: summary_lines(ev),
        ..Default::default()
    };
    scores.tables.push(per_file_table(ev));
    scores.tables.extend(coefficient_tables(models, &a.models));
    let mut figs = Section {
        heading: "Figures".into(),
        figures: ev.figures.iter().map(|f| Figure::of(f, &dir)).collect(),
        ..Default::default()
    };
    if a.plots.is_none() {
        figs.notes.push("No figures were drawn: pass --plots DIR to draw them (PNG and SVG) and show them here.".into());
    } else if figs.figures.is_empty() {
        figs.notes
            .push("No figures could be drawn for these files.".into());
    }
    Page {
        title: "rovnet evaluation".into(),
        intro: vec![format!(
            "Outputs {}; data: {}.",
            first.outputs.join(", "),
            data.join(", ")
        )],
        models: lines,
        sections: vec![
            scores,
            figs,
            Section {
                heading: "Method".into(),
                text: vec![method(a, first)],
                ..Default::default()
            },
        ],
    }
}

/// Draws a scored evaluation's figures into its `--plots` directory and
/// its `--report` page, staged in `outs` (the caller commits them);
/// returns the evaluation with the figures' paths where the commit puts
/// them.
pub fn write_evaluation(s: Evaluated, a: &EvalConfig, outs: &mut Outputs) -> Result<Evaluation> {
    let Evaluated {
        mut ev,
        seqs,
        preds: all_preds,
        models,
        train_reports,
        plots,
        report,
    } = s;
    if let Some(p) = plots {
        let dir = outs.path(p).to_path_buf();
        let preds: Vec<(String, &[Vec<Vec<f64>>])> = ev
            .models
            .iter()
            .zip(&all_preds)
            .map(|(e, p)| (e.label.clone(), p.as_slice()))
            .collect();
        let mut figures = draw_figures(&dir, &seqs, &preds, &models[0], a, &train_reports)?;
        figures.extend(horizon_figure(&dir, &ev, &data_about(&a.data))?);
        for f in &mut figures {
            f.png = outs.shown(&f.png);
            f.svg = outs.shown(&f.svg);
        }
        ev.figures = figures;
    }
    if let (Some(r), Some(path)) = (report, &a.report) {
        let page = evaluation_page(path, a, &models, &ev, "the test data");
        page.write(outs.path(r))?;
    }
    Ok(ev)
}
