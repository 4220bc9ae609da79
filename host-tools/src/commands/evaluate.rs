//! `rovnet evaluate`: the evaluation run, its figures and report committed
//! together, its result printed.

use crate::error::Result;
use crate::evaluate::{EvalConfig, Evaluation};
use crate::report::table;
use rovnet_io::outln;
use rovnet_io::outputs::Outputs;

/// Runs an evaluation: scores it ([`crate::evaluate::evaluate`]) and
/// hands the scores to the report ([`crate::report::write_evaluation`]),
/// which stages the figures and the page in `outs` (the caller commits
/// them).
pub fn run(c: &EvalConfig, outs: &mut Outputs) -> Result<Evaluation> {
    let scored = crate::evaluate::evaluate(c, outs)?;
    crate::report::write_evaluation(scored, c, outs)
}

/// Runs an evaluation and prints it: the score table, the figures and the
/// report written, or with `json` the metrics as JSON. The figures and
/// the report are committed together once the whole evaluation has
/// succeeded: a failure leaves the earlier ones as they were.
pub fn evaluate(c: &EvalConfig, json: bool) -> Result<()> {
    let mut outs = Outputs::new();
    let ev = run(c, &mut outs)?;
    outs.commit()?;
    if json {
        outln!("{}", serde_json::to_string_pretty(&ev)?);
        return Ok(());
    }
    if c.arx.as_ref().is_some_and(|b| b.data.is_empty()) {
        outln!("(ARX fitted on the evaluated data itself: an optimistic baseline; give --arx-data for a fair one)");
    }
    outln!("{}", table(&ev));
    for f in &ev.figures {
        outln!("figure: {} (and .svg)", f.png.display());
    }
    if let Some(r) = &c.report {
        outln!("report: {}", r.display());
    }
    Ok(())
}
