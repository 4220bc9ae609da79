//! The trainer's checkpoint file: what it holds, and reading it back
//! for `--resume` only when it is of the same problem and format.

use super::{Run, TrainOptions};
use crate::error::{bail, err, Result};
use std::path::Path;

/// A checkpoint file: the finished runs and the current one.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
pub(super) struct Checkpoint {
    pub(super) format: u32,
    pub(super) fingerprint: String,
    pub(super) finished: Vec<Run>,
    pub(super) current: Option<Run>,
}

/// The checkpoint format this build writes and reads.
pub(super) const CHECKPOINT_FORMAT: u32 = 2;

/// Largest checkpoint read: dense BFGS at its largest
/// ([`crate::identify::recipe::DENSE_BFGS_MAX`] parameters) writes about
/// 100 MB of JSON, its inverse Hessian.
const MAX_CHECKPOINT_BYTES: u64 = 256 << 20;

/// Reads `o.checkpoint` for `--resume`, refusing one of another problem
/// or format.
pub(super) fn read_checkpoint(o: &TrainOptions) -> Result<(Checkpoint, &Path)> {
    let path = o
        .checkpoint
        .as_ref()
        .ok_or_else(|| err!("--resume needs --checkpoint FILE"))?;
    let bytes = rovnet_io::read::read_limited(path, MAX_CHECKPOINT_BYTES, "checkpoint")?;
    let format = serde_json::from_slice::<serde_json::Value>(&bytes)
        .ok()
        .and_then(|v| v["format"].as_u64());
    if let Some(f) = format.filter(|f| *f != CHECKPOINT_FORMAT as u64) {
        bail!(
            "{}: checkpoint format {f}, this rovnet reads format {CHECKPOINT_FORMAT} (start again without --resume)",
            path.display()
        );
    }
    let c: Checkpoint = serde_json::from_slice(&bytes)
        .map_err(|e| err!("{}: not a rovnet checkpoint: {e}", path.display()))?;
    if c.fingerprint != o.fingerprint {
        bail!(
            "{}: the checkpoint is of another problem (data, model or options differ)",
            path.display()
        );
    }
    Ok((c, path))
}

/// Writes the checkpoint to `o.checkpoint` (if set), atomically.
pub(super) fn save_checkpoint(o: &TrainOptions, ck: &Checkpoint) -> Result<()> {
    if let Some(path) = &o.checkpoint {
        crate::atomic::write_bytes(path, &serde_json::to_vec(ck)?)?;
    }
    Ok(())
}
