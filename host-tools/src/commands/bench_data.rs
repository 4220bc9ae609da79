//! `rovnet bench-data`: a public benchmark's published file(s) as rovnet
//! CSV, split as the benchmark's papers split it.

use crate::data::bench::{convert, Benchmark};
use crate::error::Result;
use rovnet_io::outln;
use rovnet_io::outputs::Outputs;
use std::path::{Path, PathBuf};

/// Converts `benchmark`'s published files `from` into rovnet CSV in
/// `out` (train, val, test; committed together, none replacing an input)
/// and prints what it wrote and how to train.
pub fn bench_data(benchmark: Benchmark, from: &[PathBuf], out: &Path) -> Result<()> {
    let mut outs = Outputs::new();
    outs.inputs("--from", from);
    let dir = outs.dir("--out", out)?;
    let c = convert(benchmark, from, outs.path(dir))?;
    let files: Vec<PathBuf> = c.files.iter().map(|f| outs.shown(f)).collect();
    outs.commit()?;
    for (f, n) in files.iter().zip(c.samples) {
        outln!(
            "wrote {} ({n} samples, {} s apart)",
            f.display(),
            crate::data::sequences::short(c.dt)
        );
    }
    outln!(
        "train with: rovnet train {} --data {} --val {} --out model.rvnt",
        c.columns,
        files[0].display(),
        files[1].display()
    );
    Ok(())
}
