//! The figures of an evaluation, each with the caption the report shows:
//! the paper's Fig. 7–10 once per data file (titled with the file),
//! Fig. 11 (each model's training curve), and beyond the paper Fig. 12
//! (FIT against the prediction horizon) and Fig. 13 (FIT against the
//! amount of training data).

use super::figures::{self, LineChart, Panel};
use super::ticks::{self, Ticks};
use crate::data::read_table;
use crate::data::sequences::{CurrentMode, Sequence};
use crate::error::{err, Result};
use crate::evaluate::EvalConfig;
pub use crate::evaluate::FigureFile;
use crate::evaluate::*;
use crate::identify::sufficiency::Curve;
use std::path::{Path, PathBuf};

fn figure(paths: Vec<PathBuf>, caption: String) -> Option<FigureFile> {
    let png = paths
        .iter()
        .find(|p| p.extension().is_some_and(|e| e == "png"))?;
    let svg = paths
        .iter()
        .find(|p| p.extension().is_some_and(|e| e == "svg"))?;
    Some(FigureFile {
        png: png.clone(),
        svg: svg.clone(),
        caption,
    })
}

/// "measured in black; network in blue, …" for the models in order.
fn colours(labels: &[String]) -> String {
    let names = ["blue", "orange", "green", "purple"];
    let models: Vec<String> = labels
        .iter()
        .enumerate()
        .map(|(k, l)| format!("{} {}", display_name(l), names[k % names.len()]))
        .collect();
    format!("measured in black; {}", models.join(", "))
}

/// The user-facing name of a model label.
pub fn display_name(label: &str) -> String {
    match label {
        "network" => "the paper's network".into(),
        "statespace" => "the state-space model".into(),
        "physics" => "the physics model".into(),
        l => l.to_string(),
    }
}

/// Figures 7–11 for every data file of an evaluation: `preds` holds each
/// model's free-run predictions of every sequence of `seqs`. One data
/// file: its figures in `dir`; several: one folder per file.
pub(crate) fn draw_figures(
    dir: &Path,
    seqs: &[Sequence],
    preds: &[(String, &[Vec<Vec<f64>>])],
    model: &LoadedModel,
    a: &EvalConfig,
    train_reports: &[Option<serde_json::Value>],
) -> Result<Vec<FigureFile>> {
    let mut out = vec![];
    let mut stems: Vec<String> = vec![];
    for file in &a.data {
        let name = file.display().to_string();
        let Some(j) = seqs.iter().position(|s| s.name == name) else {
            // A file split at gaps (--resample) has no single sequence.
            continue;
        };
        let sub = if a.data.len() == 1 {
            dir.to_path_buf()
        } else {
            let mut stem = file
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "data".into());
            if stems.contains(&stem) {
                stem = format!("{stem}_{}", stems.len());
            }
            stems.push(stem.clone());
            dir.join(stem)
        };
        std::fs::create_dir_all(&sub)
            .map_err(|e| err!("cannot create plot directory {}: {e}", sub.display()))?;
        let p: Vec<(String, &[Vec<f64>])> = preds
            .iter()
            .map(|(l, v)| (l.clone(), v[j].as_slice()))
            .collect();
        out.extend(file_figures(&sub, file, &seqs[j], &p, model)?);
    }
    out.extend(training_figures(dir, preds, train_reports)?);
    Ok(out)
}

/// Fig. 7–10 of one data file.
fn file_figures(
    dir: &Path,
    file: &Path,
    seq: &Sequence,
    preds: &[(String, &[Vec<f64>])],
    model: &LoadedModel,
) -> Result<Vec<FigureFile>> {
    let fname = file
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.display().to_string());
    let labels: Vec<String> = preds.iter().map(|p| p.0.clone()).collect();
    let table = read_table(file)?;
    let col = |name: &str| table.col(name).map(|i| table.column(i));
    // Files without a time column (`--dt`): sample k at k·Δt.
    let t = col("t").unwrap_or_else(|| {
        (0..seq.y.len())
            .map(|k| k as f64 * model.sample_time)
            .collect()
    });
    let rel = model.current == CurrentMode::Relative;
    let mut out = vec![];
    // Fig. 8: the control vector, every input of the model that is a data
    // column, with the model file's units.
    let taus: Vec<(String, String, Vec<f64>)> = model
        .inputs
        .iter()
        .zip(&model.input_units)
        .filter_map(|(n, u)| col(n).map(|v| (n.clone(), u.clone(), v)))
        .collect();
    let panels: Vec<Panel> = taus
        .iter()
        .map(|(n, u, v)| Panel {
            label: format!(
                "{} {}",
                if n.starts_with("tau_") {
                    n.replace("tau_", "τ_").to_uppercase().replace("Τ", "τ")
                } else {
                    n.clone()
                },
                crate::data::signals::unit_label(u)
            )
            .trim_end()
            .to_string(),
            measured: v,
            models: vec![],
        })
        .collect();
    if !panels.is_empty() {
        let unitless = model.input_units.iter().any(|u| u == "1");
        out.extend(figure(
            figures::time_panels(
                &dir.join("fig8_control"),
                &format!("Fig. 8 — control vector — {fname}"),
                &t,
                &panels,
            )?,
            format!(
                "Fig. 8 — the control vector on {fname}: every input of the model{}.",
                if unitless {
                    ", unitless stick commands marked so"
                } else {
                    ", in the model file's units"
                }
            ),
        ));
    }
    // Fig. 9 and 10: velocities, measured vs the models (free run); for
    // other outputs (not a vehicle's velocities), one figure of them all.
    let rov = ["u", "v", "w", "p", "q", "r"];
    let generic: Vec<&str> = if model.outputs.iter().any(|o| rov.contains(&o.as_str())) {
        vec![]
    } else {
        model.outputs.iter().take(6).map(String::as_str).collect()
    };
    for (fig, names, what) in [
        (
            "fig9_linear_velocities",
            &["u", "v", "w"][..],
            "linear velocities",
        ),
        (
            "fig10_angular_velocities",
            &["p", "q", "r"][..],
            "angular velocities",
        ),
        ("fig9_outputs", &generic[..], "outputs"),
    ] {
        if names.is_empty() {
            continue;
        }
        // Each panel's series, owned here (panels borrow them).
        let data: Vec<(usize, Vec<f64>, Vec<Vec<f64>>)> = model
            .outputs
            .iter()
            .enumerate()
            .filter(|(_, n)| names.contains(&n.as_str()))
            .map(|(i, _)| {
                (
                    i,
                    seq.y.iter().map(|r| r[i]).collect(),
                    preds
                        .iter()
                        .map(|(_, p)| p.iter().map(|r| r[i]).collect())
                        .collect(),
                )
            })
            .collect();
        let panels: Vec<Panel> = data
            .iter()
            .map(|(i, m, ps)| {
                let n = &model.outputs[*i];
                let u = crate::data::signals::unit_label(&model.output_units[*i]);
                Panel {
                    label: if rel && ["u", "v", "w"].contains(&n.as_str()) {
                        format!("{n} − {n}_c {u}")
                    } else {
                        format!("{n} {u}")
                    }
                    .trim_end()
                    .to_string(),
                    measured: m,
                    models: labels
                        .iter()
                        .cloned()
                        .zip(ps.iter().map(Vec::as_slice))
                        .collect(),
                }
            })
            .collect();
        if !panels.is_empty() {
            out.extend(figure(
                figures::time_panels(
                    &dir.join(fig),
                    &format!("Fig. {} — {what}, free run — {fname}", &fig[3..5].trim_end_matches('_')),
                    &t,
                    &panels,
                )?,
                format!(
                    "Fig. {} — {what}{} on {fname} in free run ({}); a model that leaves the plot is drawn at its edge.",
                    fig[3..5].trim_end_matches('_'),
                    if rel && fig.contains("linear") {
                        " relative to the water"
                    } else {
                        ""
                    },
                    colours(&labels)
                ),
            ));
        }
    }
    // Fig. 7: trajectory, dead-reckoned from each model's velocities with
    // the measured attitude (and the measured current for ν_r models).
    let idx = |n: &str| model.outputs.iter().position(|o| o == n);
    if let (
        Some(iu),
        Some(iv),
        Some(iw),
        Some(x),
        Some(y),
        Some(z),
        Some(phi),
        Some(th),
        Some(psi),
    ) = (
        idx("u"),
        idx("v"),
        idx("w"),
        col("x"),
        col("y"),
        col("z"),
        col("phi"),
        col("theta"),
        col("psi"),
    ) {
        let att: Vec<[f64; 3]> = (0..t.len()).map(|k| [phi[k], th[k], psi[k]]).collect();
        let cur = match (col("current_n"), col("current_e"), col("current_d")) {
            (Some(n), Some(e), Some(d)) if rel => Some((n, e, d)),
            _ => None,
        };
        let measured: Vec<[f64; 3]> = (0..t.len()).map(|k| [x[k], y[k], z[k]]).collect();
        let tracks: Vec<(String, Vec<[f64; 3]>)> = preds
            .iter()
            .map(|(label, pred)| {
                let v: Vec<[f64; 3]> = (0..t.len().min(pred.len()))
                    .map(|k| {
                        let mut b = [pred[k][iu], pred[k][iv], pred[k][iw]];
                        if let Some((n, e, d)) = &cur {
                            let c = dynamics::kinematics::ned_to_body(
                                att[k][0],
                                att[k][1],
                                att[k][2],
                                &[n[k], e[k], d[k]],
                            );
                            for i in 0..3 {
                                b[i] += c[i];
                            }
                        }
                        b
                    })
                    .collect();
                (label.clone(), dead_reckon(&t, measured[0], &att, &v))
            })
            .collect();
        out.extend(figure(
            figures::trajectory(
                &dir.join("fig7_trajectory"),
                &format!("Fig. 7 — trajectory, measured and dead-reckoned — {fname}"),
                &t,
                &measured,
                &tracks,
            )?,
            format!(
                "Fig. 7 — the path on {fname}: plan view (north up, one scale both ways) and depth over time, measured and dead-reckoned from each model's free-run velocities with the measured attitude ({}).",
                colours(&labels)
            ),
        ));
    }
    Ok(out)
}

/// Fig. 11: the training history of each model (from its training
/// report, checked by [`crate::evaluate::train_report`]), with the
/// state-space model's window stages marked.
fn training_figures(
    dir: &Path,
    preds: &[(String, &[Vec<Vec<f64>>])],
    train_reports: &[Option<serde_json::Value>],
) -> Result<Vec<FigureFile>> {
    let mut out = vec![];
    for (i, j) in train_reports.iter().enumerate() {
        let Some(j) = j else {
            continue;
        };
        let get = |k: &str| -> Vec<f64> {
            j["training"][k]
                .as_array()
                .map(|v| v.iter().filter_map(|x| x.as_f64()).collect())
                .unwrap_or_default()
        };
        let (c, v) = (get("cost"), get("val_cost"));
        if c.is_empty() {
            continue;
        }
        let label = preds.get(i).map(|p| p.0.clone()).unwrap_or_default();
        let stem = if i == 0 {
            "fig11_mse".to_string()
        } else {
            format!("fig11_mse_{}", label.replace(':', "_"))
        };
        let stages: Vec<usize> = j["training"]["stage_starts"]
            .as_array()
            .map(|v| {
                v.iter()
                    .filter_map(|x| x.as_u64())
                    .map(|x| x as usize)
                    .collect()
            })
            .unwrap_or_default();
        out.extend(figure(
            figures::mse(
                &dir.join(stem),
                &format!("Fig. 11 — training cost over the BFGS iterations — {}", display_name(&label)),
                &c,
                &v,
                &stages,
            )?,
            format!(
                "Fig. 11 — {}: the training cost J on the training data (black) and the validation data (blue) over the BFGS iterations, log scale{}.",
                display_name(&label),
                if stages.is_empty() {
                    String::new()
                } else {
                    " (orange lines: a new stage of the window schedule begins, so the cost is of a longer window there)".to_string()
                }
            ),
        ));
    }
    Ok(out)
}

/// The bottom of a FIT axis: 5 points under the lowest finite FIT,
/// rounded down to 10, but never under −50 (lower values are drawn at the
/// bottom).
fn fit_floor(series: &[(String, Vec<(f64, f64)>)]) -> f64 {
    let lowest = series
        .iter()
        .flat_map(|s| s.1.iter().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(100.0f64, f64::min);
    ((lowest.max(-50.0) - 5.0) / 10.0).floor() * 10.0
}

/// The horizon tick labels: seconds, and "free run" at the right.
fn horizon_ticks(hs: &[f64], free_x: f64) -> Ticks {
    let mut values: Vec<f64> = hs.iter().map(|h| h.log10()).collect();
    let mut labels: Vec<String> = hs.iter().map(|h| ticks::label(*h, 0)).collect();
    values.push(free_x);
    labels.push("free run".into());
    Ticks { values, labels }
}

/// Fig. 12: each model's mean FIT against the horizon, 1 s up to the free
/// run, on a log axis; `about` names the data.
pub(crate) fn horizon_figure(
    dir: &Path,
    ev: &Evaluation,
    about: &str,
) -> Result<Option<FigureFile>> {
    let hs: Vec<f64> = ev
        .models
        .iter()
        .flat_map(|m| m.curve.iter().filter_map(|p| p.seconds))
        .fold(vec![], |mut v: Vec<f64>, h| {
            if !v.contains(&h) {
                v.push(h);
            }
            v
        });
    if hs.is_empty() {
        return Ok(None);
    }
    let mut hs = hs;
    hs.sort_by(f64::total_cmp);
    let free_x = hs.last().unwrap().log10() + 0.45;
    let series: Vec<(String, Vec<(f64, f64)>)> = ev
        .models
        .iter()
        .map(|m| {
            let pts = m
                .curve
                .iter()
                .map(|p| (p.seconds.map_or(free_x, |h| h.log10()), p.mean_fit))
                .collect();
            (display_name(&m.label), pts)
        })
        .collect();
    let y0 = fit_floor(&series);
    let chart = LineChart {
        title: &format!("Fig. 12 — FIT against the prediction horizon — {about}"),
        x_desc:
            "horizon H [s], log scale (each window predicted from the measured state at its start)",
        y_desc: "mean FIT over the outputs [%]",
        x: (hs[0].log10() - 0.15, free_x + 0.15),
        x_ticks: horizon_ticks(&hs, free_x),
        y: (y0.min(90.0), 100.0),
        series,
    };
    Ok(figure(
        figures::line_chart(&dir.join("fig12_horizons"), &chart)?,
        format!(
            "Fig. 12 — how long each model can be trusted on {about}: mean FIT over the outputs of predictions H seconds ahead, each window started from the measured state, up to the free run (right); values below {y0:.0} % drawn at the bottom."
        ),
    ))
}

/// Fig. 13 (`stem.png`/`.svg`): each model's mean validation FIT against
/// the minutes of training data (25 %, 50 %, 100 %), log₂ axis; `about`
/// names the validation data.
pub(crate) fn sufficiency_figure(
    stem: &Path,
    curves: &[Curve],
    about: &str,
) -> Result<Option<FigureFile>> {
    let Some(first) = curves.first() else {
        return Ok(None);
    };
    let values: Vec<f64> = first.points.iter().map(|p| p.fraction.log2()).collect();
    let labels: Vec<String> = first
        .points
        .iter()
        .map(|p| format!("{:.0} % ({:.0} min)", 100.0 * p.fraction, p.minutes))
        .collect();
    let series: Vec<(String, Vec<(f64, f64)>)> = curves
        .iter()
        .map(|c| {
            (
                display_name(&c.label),
                c.points
                    .iter()
                    .map(|p| (p.fraction.log2(), p.mean_fit))
                    .collect(),
            )
        })
        .collect();
    let y0 = fit_floor(&series);
    let (x0, x1) = (values[0] - 0.3, values[values.len() - 1] + 0.3);
    let chart = LineChart {
        title: &format!("Fig. 13 — validation FIT against the training data — {about}"),
        x_desc: "training data used (the first part of each file), log scale",
        y_desc: "mean validation FIT, free run [%]",
        x: (x0, x1),
        x_ticks: Ticks { values, labels },
        y: (y0.min(90.0), 100.0),
        series,
    };
    Ok(figure(
        figures::line_chart(stem, &chart)?,
        format!(
            "Fig. 13 — is the training data enough? Each model trained again with the same recipe on the first 25 % and 50 % of each training file, scored in free run on {about}; a curve still rising at the right says more data would help."
        ),
    ))
}
