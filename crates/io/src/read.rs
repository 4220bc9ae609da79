//! Reading an input with a size limit checked before its bytes are held:
//! a file of the wrong kind (a device, a huge file of zeros) is an error
//! naming it, not an allocation that grows without bound.

use std::io::Read;
use std::path::{Path, PathBuf};

/// Largest scenario or vehicle file (TOML of a few KiB).
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Why an input could not be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read {what} {}: {source}", .path.display())]
    Io {
        /// What it was to be (`model`, `scenario`).
        what: &'static str,
        /// The path of the file, as given.
        path: PathBuf,
        /// The system's reason.
        source: std::io::Error,
    },
    /// The file is larger than any file of its kind.
    #[error("{}: more than {} bytes, larger than any {what} ({} at most): not a {what}, or not this file", .path.display(), .limit, human(*.limit))]
    TooLarge {
        /// What it was to be.
        what: &'static str,
        /// The path of the file, as given.
        path: PathBuf,
        /// The limit, bytes.
        limit: u64,
    },
    /// A text file that is not UTF-8.
    #[error("{}: not a {what}: not UTF-8 text", .path.display())]
    NotText {
        /// What it was to be.
        what: &'static str,
        /// The path of the file, as given.
        path: PathBuf,
    },
}

/// `n` bytes in words: `4 MiB`.
fn human(n: u64) -> String {
    match n {
        n if n >= 1 << 30 && n % (1 << 30) == 0 => format!("{} GiB", n >> 30),
        n if n >= 1 << 20 && n % (1 << 20) == 0 => format!("{} MiB", n >> 20),
        n if n >= 1 << 10 && n % (1 << 10) == 0 => format!("{} KiB", n >> 10),
        n => format!("{n} bytes"),
    }
}

/// The bytes of `path` (a `what`: named in errors), at most `limit` of
/// them: a regular file's size is checked before it is read, anything else
/// (a device, a FIFO) is read up to the limit and no further.
pub fn read_limited(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>, ReadError> {
    let io = |source| ReadError::Io {
        what,
        path: path.to_path_buf(),
        source,
    };
    let too_large = || ReadError::TooLarge {
        what,
        path: path.to_path_buf(),
        limit,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    if f.metadata().is_ok_and(|m| m.is_file() && m.len() > limit) {
        return Err(too_large());
    }
    let mut bytes = Vec::new();
    f.take(limit + 1).read_to_end(&mut bytes).map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(too_large());
    }
    Ok(bytes)
}

/// [`read_limited`] of a UTF-8 text file.
pub fn read_text_limited(path: &Path, limit: u64, what: &'static str) -> Result<String, ReadError> {
    String::from_utf8(read_limited(path, limit, what)?).map_err(|_| ReadError::NotText {
        what,
        path: path.to_path_buf(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_over_the_limit_is_refused_before_it_is_read_and_a_device_stops_at_it() {
        let d = tempfile::tempdir().unwrap();
        let f = d.path().join("m.rvnt");
        std::fs::write(&f, vec![0u8; 100]).unwrap();
        assert_eq!(read_limited(&f, 100, "model").unwrap().len(), 100);
        let e = read_limited(&f, 99, "model").unwrap_err().to_string();
        assert!(e.contains("m.rvnt") && e.contains("not a model"), "{e}");
        #[cfg(unix)]
        {
            let e = read_limited(Path::new("/dev/zero"), 1 << 20, "model").unwrap_err();
            assert!(matches!(e, ReadError::TooLarge { .. }), "{e}");
            assert!(e.to_string().contains("1 MiB"), "{e}");
        }
        let e = read_limited(&d.path().join("none"), 10, "model").unwrap_err();
        assert!(e.to_string().starts_with("cannot read model"), "{e}");
    }
}
