//! The training reports an evaluation reads for each model's Fig. 11:
//! found and checked against their model file's CRC.

use crate::error::{bail, err, Result};
use crate::evaluate::EvalConfig;

/// The training report (JSON from `rovnet train`) of each model for its
/// Fig. 11, checked before any work: `--train-report` (the first model's)
/// must be one, and of that model (it records the model's CRC); a
/// model's own `<model>.json` that is not (absent, another model's) is
/// skipped with a note.
pub(crate) fn train_reports(a: &EvalConfig) -> Result<Vec<Option<serde_json::Value>>> {
    a.models
        .iter()
        .enumerate()
        .map(|(i, m)| {
            let given = a.train_report.as_ref().filter(|_| i == 0);
            let path = given.cloned().unwrap_or_else(|| m.with_extension("json"));
            if given.is_none() && !path.exists() {
                return Ok(None);
            }
            match train_report(&path, m) {
                Ok(j) => Ok(Some(j)),
                Err(e) if given.is_some() => Err(crate::error::Error::Context {
                    context: format!("--train-report {}", path.display()),
                    source: Box::new(e),
                }),
                Err(e) => {
                    eprintln!("note: no Fig. 11 for {}: {}", m.display(), e.chain());
                    Ok(None)
                }
            }
        })
        .collect()
}

/// Largest training report read (its cost per iteration of every stage,
/// the validation scores per window): a larger file is no report.
pub const MAX_TRAIN_REPORT_BYTES: u64 = 64 << 20;

/// The CRC-32 (ISO-HDLC, zlib's) of a file's bytes, as a training report
/// records its model's.
pub fn file_crc(bytes: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)
}

/// The training report at `path` of the model file `model`: JSON with
/// the cost per iteration, and, when it records its model's CRC, that of
/// `model`.
pub fn train_report(path: &std::path::Path, model: &std::path::Path) -> Result<serde_json::Value> {
    let bytes = rovnet_io::read::read_limited(path, MAX_TRAIN_REPORT_BYTES, "training report")?;
    let j: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| err!("not a training report of rovnet train: not JSON ({e})"))?;
    if !j["training"]["cost"].is_array() {
        bail!("not a training report of rovnet train: it has no training.cost");
    }
    if let Some(crc) = j["model"]["crc32"].as_str() {
        let m =
            rovnet_io::read::read_limited(model, dynnet::model::MAX_FILE_BYTES as u64, "model")?;
        let have = format!("{:08x}", file_crc(&m));
        if crc != have {
            bail!(
                "the report of another model: it records a model of CRC {crc}, {} has {have} (trained again since, or by another run)",
                model.display()
            );
        }
    }
    Ok(j)
}
