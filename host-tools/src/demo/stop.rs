//! A stopped demo: what is complete kept, the report's files not.

use crate::error::{Interrupted, Result};
use rovnet_io::outputs::Outputs;
use std::path::Path;

/// The files of the demo's report: removed from the staged run when the
/// demo is stopped, so that the earlier run's report and figures stay as
/// they were.
const REPORT_FILES: [&str; 7] = [
    "figures",
    "report.html",
    "report.json",
    "sim_lawnmower.csv",
    "sim_lawnmower_ss.csv",
    "sim_lawnmower_physics.csv",
    "sim_lawnmower_hybrid.csv",
];

/// Ends a stopped demo: what is complete (the data, the models trained so
/// far and their training reports) is committed, the report's files are
/// not, and the error says so.
pub(super) fn stopped(outs: Outputs, dir: &Path, out: &Path, stage: &str) -> Result<()> {
    for f in REPORT_FILES {
        let p = dir.join(f);
        if p.is_dir() {
            std::fs::remove_dir_all(&p).ok();
        } else {
            std::fs::remove_file(&p).ok();
        }
    }
    let kept: Vec<String> = [
        "data",
        "model.rvnt",
        "training.json",
        "ss_model.rvnt",
        "ss_model.json",
        "physics_model.rvnt",
        "physics_model.json",
        "hybrid_model.rvnt",
        "hybrid_model.json",
    ]
    .iter()
    .filter(|f| dir.join(f).exists())
    .map(|f| out.join(f).display().to_string())
    .collect();
    outs.commit()?;
    Err(Interrupted(format!(
        "the demo stopped {stage}; kept what was complete ({}); no report was written",
        if kept.is_empty() {
            "nothing".to_string()
        } else {
            kept.join(", ")
        }
    ))
    .into())
}
