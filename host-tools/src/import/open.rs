//! A log's file found and read with a size limit: the bag file of a ROS 2
//! bag directory, the format sniffed from the first bytes before the rest
//! is read (a device of zeros is refused at once), and no more than
//! [`MAX_LOG_BYTES`] held (a larger regular file is refused before it is
//! read, a stream stops at the limit).

use super::{sniff, LogFormat};
use std::io::Read;
use std::path::{Path, PathBuf};

/// The largest log read, bytes (4 GiB). The readers hold a log whole in
/// memory, and a ROS 2 bag's messages once more beside it: a log of this
/// size takes up to about twice as much memory. A DataFlash log of a long
/// dive at ArduSub's default rates, a day of telemetry, or a bag without
/// camera topics is well under it.
pub const MAX_LOG_BYTES: u64 = 4 << 30;

/// What stops a log from being read.
fn refused(path: &Path, size: Option<u64>) -> String {
    let size = size.map_or_else(
        || "a stream of more than 4 GiB".to_string(),
        |n| format!("{:.1} GiB", n as f64 / (1u64 << 30) as f64),
    );
    format!(
        "{}: {size}, larger than the 4 GiB a log may be (rovnet import holds a log in memory whole): split it — a DataFlash log per dive, `ros2 bag convert` for a bag without its camera topics — and import the parts",
        path.display()
    )
}

/// The bag file of a ROS 2 bag directory (its first `.mcap` or `.db3`).
pub fn bag_file(dir: &Path) -> Result<PathBuf, String> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "mcap" || x == "db3"))
        .collect();
    files.sort();
    files.into_iter().next().ok_or_else(|| {
        format!(
            "{}: a directory without a .mcap or .db3 bag file",
            dir.display()
        )
    })
}

/// The file a log argument names: itself, or a bag directory's bag file.
pub fn log_file(path: &Path) -> Result<PathBuf, String> {
    if path.is_dir() {
        bag_file(path)
    } else {
        Ok(path.to_path_buf())
    }
}

/// A log's file (see [`log_file`]), its format and its bytes: all of
/// them, except for an sqlite3 bag (which sqlite reads from the file)
/// only its first 64.
pub fn read(path: &Path) -> Result<(PathBuf, LogFormat, Vec<u8>), String> {
    let path = log_file(path)?;
    let io = |e: std::io::Error| format!("cannot read the log {}: {e}", path.display());
    let mut f = std::fs::File::open(&path).map_err(io)?;
    let regular = f.metadata().ok().filter(|m| m.is_file()).map(|m| m.len());
    if let Some(n) = regular.filter(|n| *n > MAX_LOG_BYTES) {
        return Err(refused(&path, Some(n)));
    }
    let mut bytes = Vec::with_capacity(regular.unwrap_or(0) as usize);
    (&mut f).take(64).read_to_end(&mut bytes).map_err(io)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    let Some(format) = sniff(&bytes, &name) else {
        return Err(format!(
            "{}: not a DataFlash .BIN, MAVLink .tlog or ROS 2 bag (MCAP, sqlite3)",
            path.display()
        ));
    };
    if format != LogFormat::Sqlite {
        f.take(MAX_LOG_BYTES + 1 - bytes.len() as u64)
            .read_to_end(&mut bytes)
            .map_err(io)?;
        if bytes.len() as u64 > MAX_LOG_BYTES {
            return Err(refused(&path, regular));
        }
    }
    Ok((path, format, bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_over_the_limit_is_refused_before_it_is_read_and_zeros_at_their_first_bytes() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("huge.tlog");
        // Sparse: no disk space and no bytes read.
        let f = std::fs::File::create(&p).unwrap();
        f.set_len(MAX_LOG_BYTES + 1).unwrap();
        let e = read(&p).unwrap_err();
        assert!(
            e.contains("huge.tlog: 4.0 GiB, larger than the 4 GiB a log may be"),
            "{e}"
        );
        drop(f);
        #[cfg(unix)]
        {
            let e = read(Path::new("/dev/zero")).unwrap_err();
            assert!(e.contains("/dev/zero: not a DataFlash"), "{e}");
        }
        let e = read(&d.path().join("none.BIN")).unwrap_err();
        assert!(e.starts_with("cannot read the log"), "{e}");
        let e = read(d.path()).unwrap_err();
        assert!(e.contains("a directory without a .mcap or .db3"), "{e}");
    }
}
