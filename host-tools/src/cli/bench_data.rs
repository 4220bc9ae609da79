//! `rovnet bench-data`: its arguments (already plain: the command takes
//! them as they are).

use crate::data::bench::Benchmark;
use std::path::PathBuf;

/// Convert a public nonlinear benchmark into train.csv, val.csv and test.csv.
///
/// rovnet ships none of the data: download the benchmark's published files
/// (nonlinearbenchmark.org, or the copies in the repositories of the
/// papers that use them) and point --from at them. Silverbox:
/// SNLS80mV.csv. Cascaded tanks: dataBenchmark.csv. EMPS:
/// DATA_EMPS_SC.csv then DATA_EMPS_PULSES_SC.csv. Bouc-Wen: its HDF5
/// records (train.h5, test.h5) made CSV by scripts/bouc_wen_h5_to_csv.py,
/// bw_train.csv then bw_test.csv.
///
/// Example:
///
///   rovnet bench-data silverbox --from SNLS80mV.csv --out silverbox
#[derive(Debug, Clone, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct BenchDataArgs {
    /// The benchmark whose published file(s) `--from` names.
    #[arg(value_enum)]
    pub benchmark: Benchmark,
    /// The published file(s).
    #[arg(long, required = true)]
    pub from: Vec<PathBuf>,
    /// The directory to write train.csv, val.csv and test.csv into.
    #[arg(long)]
    pub out: PathBuf,
}
