//! `rovnet bench-data`: a public benchmark's published file(s) as rovnet
//! CSV, split as the benchmark's papers split it.

use crate::data::bench::{convert, Benchmark};
use crate::error::Result;
use std::path::PathBuf;

/// Convert a public nonlinear benchmark into train.csv, val.csv and test.csv.
///
/// rovnet ships none of the data: download the benchmark's published files
/// (nonlinearbenchmark.org, or the copies in the repositories of the
/// papers that use them) and point --from at them. Silverbox:
/// SNLS80mV.csv. Cascaded tanks: dataBenchmark.csv. EMPS:
/// DATA_EMPS_SC.csv then DATA_EMPS_PULSES_SC.csv.
///
/// Example:
///
///   rovnet bench-data silverbox --from SNLS80mV.csv --out silverbox
#[derive(Debug, Clone, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct BenchDataArgs {
    /// Which benchmark.
    #[arg(value_enum)]
    pub benchmark: Benchmark,
    /// The published file(s).
    #[arg(long, required = true)]
    pub from: Vec<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `rovnet bench-data`.
pub fn bench_data(a: &BenchDataArgs) -> Result<()> {
    let c = convert(a.benchmark, &a.from, &a.out)?;
    for (f, n) in c.files.iter().zip(c.samples) {
        println!(
            "wrote {} ({n} samples, {} s apart)",
            f.display(),
            crate::data::sequences::short(c.dt)
        );
    }
    println!(
        "train with: rovnet train {} --data {} --val {} --out model.rvnt",
        c.columns,
        c.files[0].display(),
        c.files[1].display()
    );
    Ok(())
}
