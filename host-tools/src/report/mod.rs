//! The report: the paper's figures ([`figures`]) for a file, the score
//! tables in markdown, and the HTML page.

pub mod figures;

use crate::cli::evaluate::EvalArgs;
use crate::data::read_table;
use crate::data::sequences::CurrentMode;
use crate::evaluate::*;
use crate::identify::network::Sequence;
use anyhow::Result;
use std::path::{Path, PathBuf};

pub(crate) fn draw_figures(
    dir: &Path,
    file: &Path,
    seq: &Sequence,
    preds: &[(String, &[Vec<f64>])],
    model: &LoadedModel,
    a: &EvalArgs,
) -> Result<Vec<PathBuf>> {
    let table = read_table(file)?;
    let col = |name: &str| table.col(name).map(|i| table.column(i));
    let t = col("t").unwrap_or_default();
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
    let panels: Vec<crate::report::figures::Panel> = taus
        .iter()
        .map(|(n, u, v)| crate::report::figures::Panel {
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
        out.extend(crate::report::figures::time_panels(
            &dir.join("fig8_control"),
            "Fig. 8 — control vector",
            &t,
            &panels,
        )?);
    }
    // Fig. 9 and 10: velocities, measured vs the models (free run).
    type Series = (String, String, Vec<f64>, Vec<(String, Vec<f64>)>);
    let series: Vec<Series> = model
        .outputs
        .iter()
        .enumerate()
        .map(|(i, n)| {
            (
                n.clone(),
                model.output_units[i].clone(),
                seq.y.iter().map(|r| r[i]).collect(),
                preds
                    .iter()
                    .map(|(l, p)| (l.clone(), p.iter().map(|r| r[i]).collect()))
                    .collect(),
            )
        })
        .collect();
    for (fig, names, title) in [
        (
            "fig9_linear_velocities",
            ["u", "v", "w"],
            "Fig. 9 — linear velocities (free run)",
        ),
        (
            "fig10_angular_velocities",
            ["p", "q", "r"],
            "Fig. 10 — angular velocities (free run)",
        ),
    ] {
        let panels: Vec<crate::report::figures::Panel> = series
            .iter()
            .filter(|(n, ..)| names.contains(&n.as_str()))
            .map(|(n, u, m, p)| crate::report::figures::Panel {
                label: if rel && ["u", "v", "w"].contains(&n.as_str()) {
                    format!("{n} − {n}_c {}", crate::data::signals::unit_label(u))
                } else {
                    format!("{n} {}", crate::data::signals::unit_label(u))
                }
                .trim_end()
                .to_string(),
                measured: m,
                models: p.iter().map(|(l, v)| (l.clone(), v.as_slice())).collect(),
            })
            .collect();
        if !panels.is_empty() {
            out.extend(crate::report::figures::time_panels(
                &dir.join(fig),
                title,
                &t,
                &panels,
            )?);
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
                let v: Vec<[f64; 3]> = (0..t.len())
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
        out.extend(crate::report::figures::trajectory(
            &dir.join("fig7_trajectory"),
            &t,
            &measured,
            &tracks,
        )?);
    }
    // Fig. 11: training history of each model.
    for (i, mpath) in a.model.iter().enumerate() {
        let tr = match (&a.train_report, i) {
            (Some(p), 0) => p.clone(),
            _ => mpath.with_extension("json"),
        };
        let Ok(bytes) = std::fs::read(&tr) else {
            continue;
        };
        let Ok(j) = serde_json::from_slice::<serde_json::Value>(&bytes) else {
            continue;
        };
        let get = |k: &str| -> Vec<f64> {
            j["training"][k]
                .as_array()
                .map(|v| v.iter().filter_map(|x| x.as_f64()).collect())
                .unwrap_or_default()
        };
        let (c, v) = (get("cost"), get("val_cost"));
        if !c.is_empty() {
            let stem = if i == 0 {
                "fig11_mse".to_string()
            } else {
                format!(
                    "fig11_mse_{}",
                    preds
                        .get(i)
                        .map(|p| p.0.replace(':', "_"))
                        .unwrap_or_default()
                )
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
            out.extend(crate::report::figures::mse(
                &dir.join(stem),
                &c,
                &v,
                &stages,
            )?);
        }
    }
    Ok(out)
}

/// The metrics as markdown: FIT % of the free run and of each horizon per
/// model, then the free-run RMSE.
pub fn table(ev: &Evaluation) -> String {
    let mut cols: Vec<String> = vec![];
    for m in &ev.models {
        cols.push(format!("{} free", m.label));
        for h in &m.horizon {
            cols.push(format!("{} {} s", m.label, h.seconds));
        }
    }
    let mut s = format!(
        "FIT % (free run; horizon-H windows)\n\n| output | {} |\n|---|{}\n",
        cols.join(" | "),
        "---|".repeat(cols.len())
    );
    for (i, n) in ev.outputs.iter().enumerate() {
        let mut cells = vec![];
        for m in &ev.models {
            cells.push(format!("{:.1}", m.free.fit[i]));
            for h in &m.horizon {
                cells.push(format!("{:.1}", h.metrics.fit[i]));
            }
        }
        s += &format!("| {n} | {} |\n", cells.join(" | "));
    }
    s += &format!(
        "\nRMSE (free run)\n\n| output | {} |\n|---|{}\n",
        ev.models
            .iter()
            .map(|m| m.label.as_str())
            .collect::<Vec<_>>()
            .join(" | "),
        "---|".repeat(ev.models.len())
    );
    for (i, n) in ev.outputs.iter().enumerate() {
        let cells: Vec<String> = ev
            .models
            .iter()
            .map(|m| {
                format!(
                    "{:.4} {}",
                    m.free.rmse[i],
                    ev.units.get(i).map_or("", |u| u)
                )
            })
            .collect();
        s += &format!("| {n} | {} |\n", cells.join(" | "));
    }
    s += "\n| model | parameters in the file | 30-min hold at 0 / full± input |\n|---|---|---|\n";
    for m in &ev.models {
        let st = match &m.stability {
            Some(st) => stability_text(st, &ev.outputs, &ev.units),
            None => "—".into(),
        };
        s += &format!("| {} | {} | {st} |\n", m.label, m.params);
    }
    // Mean FIT over outputs, free run.
    s += &format!(
        "\nmean free-run FIT: {}\n",
        ev.models
            .iter()
            .map(|m| format!(
                "{} {:.1} %",
                m.label,
                m.free.fit.iter().sum::<f64>() / m.free.fit.len().max(1) as f64
            ))
            .collect::<Vec<_>>()
            .join(", ")
    );
    if let Some(sel) = &ev.arx {
        s += &format!("baseline: {}\n", sel.describe());
    }
    s += &format!(
        "the paper's network started from {}\n",
        match ev.network_start {
            Start::Measured =>
                "the measured state (least-squares steady state of the first measured outputs)",
            Start::Rest => "rest (steady state of the first input)",
        }
    );
    s
}

pub(crate) fn rel_path(from_dir: &Path, file: &Path) -> String {
    let f = std::fs::canonicalize(file).unwrap_or(file.to_path_buf());
    let d = std::fs::canonicalize(from_dir).unwrap_or(from_dir.to_path_buf());
    f.strip_prefix(&d)
        .map(|p| p.display().to_string())
        .unwrap_or(f.display().to_string())
}

pub(crate) fn describe(model: &LoadedModel) -> String {
    match &model.kind {
        Kind::Network(net) => format!(
            "paper's dynamic network: {} inputs → {}",
            model.inputs.len(),
            net.shapes()
                .iter()
                .map(|s| format!("{} × order {} {}", s.width, s.order, s.activation))
                .collect::<Vec<_>>()
                .join(" → ")
        ),
        Kind::StateSpace(m, names) => {
            let dynnet::StateSpaceShape { nx, nu, h, h2, .. } = m.shape();
            let hidden = match h2 {
                0 => format!("{h} tanh hidden"),
                h2 => format!("{h} + {h2} tanh hidden (two layers)"),
            };
            format!(
                "state-space model: {nx} states ({}), {nu} inputs, {hidden}",
                names.join(" ")
            )
        }
    }
}

/// Markdown table → HTML table (the report shows the same numbers).
pub(crate) fn md_table_to_html(md: &str) -> String {
    let mut out = String::new();
    let mut in_table = false;
    for line in md.lines() {
        if line.starts_with("|---") {
            continue;
        }
        if let Some(body) = line.strip_prefix('|') {
            if !in_table {
                out += "<table>\n";
                in_table = true;
            }
            let cells: Vec<&str> = body
                .trim_end_matches('|')
                .split('|')
                .map(str::trim)
                .collect();
            out += "<tr>";
            for c in cells {
                out += &format!("<td>{c}</td>");
            }
            out += "</tr>\n";
        } else {
            if in_table {
                out += "</table>\n";
                in_table = false;
            }
            if !line.trim().is_empty() {
                out += &format!("<h3>{line}</h3>\n");
            }
        }
    }
    if in_table {
        out += "</table>\n";
    }
    out
}

pub(crate) fn write_report(
    path: &Path,
    a: &EvalArgs,
    models: &[LoadedModel],
    ev: &Evaluation,
) -> Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let pngs: Vec<String> = ev
        .figures
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .map(|f| rel_path(dir, f))
        .collect();
    let data: Vec<String> = a.data.iter().map(|p| p.display().to_string()).collect();
    let first = &models[0];
    let model_lines: Vec<String> = models
        .iter()
        .zip(&ev.models)
        .zip(&a.model)
        .map(|((m, e), p)| {
            format!(
                "{} (<code>{}</code>): {}, {} parameters",
                e.label,
                p.display(),
                describe(m),
                m.params
            )
        })
        .collect();
    let method = format!(
        "Free run: the state-space model from the first measured state, ARX from the first measured output, the paper's network from the measured state (the least-squares steady state of the first measured outputs; with --start rest, from rest); none sees measured states afterwards. \
         Horizon H: each file is cut into windows of H s, each predicted from its start — the state-space model from the measured state there, ARX from the measured past outputs, \
         the paper's network from the measured state there (with --start rest: from rest after a burn-in on the preceding {} s of inputs). \
         Boundedness: 30 minutes of free run from rest at zero, full positive and full negative input (each input at the training data's extreme), bounded when every output stays finite and within 3× the largest |output| of the training data. \
         FIT = 100·(1 − ‖y − ŷ‖/‖y − ȳ‖). Sample time {} s; current: {}.",
        a.burn_in, first.sample_time as f32, first.current
    );
    let html = path.extension().is_some_and(|e| e == "html" || e == "htm");
    let tab = table(ev);
    let body = if html {
        let figs: String = pngs.iter().map(|p| format!("<figure><img src=\"{p}\" width=\"900\"><figcaption>{p}</figcaption></figure>\n")).collect();
        format!(
            "<!doctype html><html><head><meta charset=\"utf-8\"><title>rovnet report</title>\
             <style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:4px 10px;text-align:right}}</style></head><body>\n\
             <h1>rovnet evaluation</h1>\n<ul>{}</ul>\n<p>Outputs {}; data: {}</p>\n{}\n<p>{method}</p>\n<p>Measured in black; models in blue, orange, green (in the order above).</p>\n{figs}</body></html>\n",
            model_lines.iter().map(|l| format!("<li>{l}</li>")).collect::<String>(),
            first.outputs.join(", "),
            data.join(", "),
            md_table_to_html(&tab),
        )
    } else {
        let figs: String = pngs.iter().map(|p| format!("![{p}]({p})\n\n")).collect();
        format!(
            "# rovnet evaluation\n\n{}\n\nOutputs {}; data: {}\n\n{tab}\n{method}\n\n{figs}",
            model_lines
                .iter()
                .map(|l| format!("- {}", l.replace("<code>", "`").replace("</code>", "`")))
                .collect::<Vec<_>>()
                .join("\n"),
            first.outputs.join(", "),
            data.join(", "),
        )
    };
    Ok(crate::atomic::write_bytes(path, body.as_bytes())?)
}
