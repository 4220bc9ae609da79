//! The demo's report page: the evaluation's page with the held-out
//! comparison, the data-sufficiency check and the firmware-in-the-loop
//! summaries added.

use crate::error::Result;
use crate::evaluate::Evaluation;
use crate::identify::sufficiency::Curve;
use crate::report::page::{page_dir, Figure, Page, Section, Table};
use std::path::Path;

/// Each model's free-run FIT per output on the in-family test files and
/// on the held-out file, side by side.
pub(super) fn in_family_vs_held_out(ev: &Evaluation, ho: &Evaluation) -> Table {
    let mut header = vec!["output".to_string()];
    for m in &ev.models {
        header.push(format!("{} in-family", m.label));
        header.push(format!("{} held-out", m.label));
    }
    let rows = ev
        .outputs
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let mut r = vec![n.clone()];
            for (m, h) in ev.models.iter().zip(&ho.models) {
                r.push(crate::evaluate::fit_text(m.free.fit[i]));
                r.push(crate::evaluate::fit_text(h.free.fit[i]));
            }
            r
        })
        .collect();
    Table {
        heading: "FIT % in free run: in-family test and held-out manoeuvres".into(),
        caption: "In-family: test_operator.csv and test_multisine.csv, new files of the training families (operator, multisine) in horizontal Gauss–Markov currents. Held-out: heldout_survey.csv, the sticks of a survey (legs at cruise surge, turns, depth changes, flown open loop), a family no training file has, in a 3-D Gauss–Markov current (vertical too).".into(),
        header,
        rows,
    }
}

/// The demo's report page.
#[allow(clippy::too_many_arguments)]
pub(super) fn demo_page(
    path: &Path,
    eval_args: &crate::evaluate::EvalConfig,
    models: &[crate::evaluate::LoadedModel],
    ev: &Evaluation,
    ho: &Evaluation,
    curves: &[Curve],
    suff_fig: Option<&crate::report::FigureFile>,
    scenario: &str,
    sim_text: &str,
) -> Result<Page> {
    let mut page = crate::report::evaluation_page(
        path,
        eval_args,
        models,
        ev,
        "the in-family test manoeuvres (test_operator.csv and test_multisine.csv)",
    );
    let dir = page_dir(path);
    page.title = "rovnet demo: zak110 identified from simulated logs".into();
    page.intro.insert(
        0,
        "The demo simulates the paper's vehicle (zak110) driven by an operator, multisine and PRBS inputs in Gauss–Markov currents, trains the paper's dynamic network, the recurrent state-space model, the physics model (Fossen's equations with identified coefficients) and the hybrid (the physics model plus a state-space residual trained on what it leaves, kept per output only where it improves validation) on those logs, and scores them against a least-squares ARX model on new manoeuvres of the same families and on a held-out family in a held-out current. Figures are in figures/ (PNG and SVG).".into(),
    );
    let mut held = Section {
        heading: "Held-out manoeuvres: a survey pattern in a 3-D current".into(),
        text: vec![
            "How each model generalises beyond the manoeuvres and currents it was trained on."
                .into(),
        ],
        tables: vec![in_family_vs_held_out(ev, ho)],
        ..Default::default()
    };
    held.tables.extend(
        crate::report::score_tables(ho, "heldout_survey.csv")
            .into_iter()
            .take(1),
    );
    // The held-out figures (its Fig. 11 repeats the in-family one).
    held.figures = ho
        .figures
        .iter()
        .filter(|f| !f.png.to_string_lossy().contains("fig11"))
        .map(|f| Figure::of(f, &dir))
        .collect();
    let suff = Section {
        heading: "Is the training data enough?".into(),
        text: curves.iter().map(|c| c.sentence.clone()).collect(),
        tables: vec![sufficiency_table(curves)],
        figures: suff_fig.iter().map(|f| Figure::of(f, &dir)).collect(),
        ..Default::default()
    };
    let sim = Section {
        heading: format!("Firmware in the loop (rovnet-sim, {scenario} scenario, each model)"),
        pre: Some(sim_text.to_string()),
        ..Default::default()
    };
    // After the scores: held-out, sufficiency; the firmware before the method.
    let method = page.sections.pop();
    page.sections.insert(1, held);
    page.sections.insert(2, suff);
    page.sections.push(sim);
    page.sections.extend(method);
    Ok(page)
}

/// The data-sufficiency points as a table.
fn sufficiency_table(curves: &[Curve]) -> Table {
    let mut header = vec!["training data".to_string()];
    header.extend(curves.iter().map(|c| c.label.clone()));
    let rows = curves
        .first()
        .map(|c| {
            c.points
                .iter()
                .enumerate()
                .map(|(k, p)| {
                    let mut r = vec![format!(
                        "{:.0} % ({:.0} min)",
                        100.0 * p.fraction,
                        p.minutes
                    )];
                    r.extend(curves.iter().map(|c| {
                        c.points
                            .get(k)
                            .map_or("—".into(), |q| crate::evaluate::fit_text(q.mean_fit))
                    }));
                    r
                })
                .collect()
        })
        .unwrap_or_default();
    Table {
        heading: "Mean validation FIT % against the training data used".into(),
        caption: "Each recipe trained on the first part of each training file, scored in free run on val_operator.csv.".into(),
        header,
        rows,
    }
}
