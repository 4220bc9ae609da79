//! Helpers of the hardening tests (`harden_limits`, `harden_checks`):
//! a command refused up front, and the model they run.

use rovnet_tests::{output_within, workspace};
use std::path::PathBuf;
use std::process::{Command, Output};

/// The standard error of `o`, as text.
pub fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A command refused with exit 1 within `seconds`, its message containing
/// every one of `want`.
pub fn refused(c: &mut Command, seconds: u64, want: &[&str]) -> String {
    let o = output_within(c, seconds)
        .unwrap_or_else(|| panic!("still running after {seconds} s: not refused up front"));
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    for w in want {
        assert!(e.contains(w), "{w:?} not in: {e}");
    }
    e
}

/// The simulator's model, the one the tests run.
pub fn zak110() -> PathBuf {
    workspace().join("firmware-sim/models/zak110.rvnt")
}
