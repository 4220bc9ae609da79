//! Helpers of the end-to-end tests (`tests/tests/*.rs`): the workspace's
//! binaries, built here if they are missing or stale (a nested
//! `cargo build` of the same profile, a no-op when `cargo test
//! --workspace` built them already), the workspace root, and a quick
//! demo's data shared by the tests of one binary.
#![warn(missing_docs)]

pub mod link;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The workspace root.
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is inside the workspace")
        .to_path_buf()
}

/// The profile directory the running test binary was built into
/// (`target/release` or `target/debug`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test binary's path");
    // target/<profile>/deps/<test>-<hash>
    exe.parent()
        .and_then(Path::parent)
        .expect("a test binary under target/<profile>/deps")
        .to_path_buf()
}

/// The binary `name` of package `package`, built (once per test binary)
/// with the profile of the running tests.
pub fn binary(package: &str, name: &str) -> PathBuf {
    static BUILT: OnceLock<std::sync::Mutex<Vec<String>>> = OnceLock::new();
    let dir = profile_dir();
    let built = BUILT.get_or_init(Default::default);
    let mut done = built.lock().unwrap_or_else(|e| e.into_inner());
    if !done.iter().any(|n| n == name) {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut c = Command::new(cargo);
        c.args(["build", "-q", "-p", package, "--bin", name])
            .current_dir(workspace());
        if dir.ends_with("release") {
            c.arg("--release");
        }
        let st = c.status().expect("cargo");
        assert!(st.success(), "building {name} failed");
        done.push(name.to_string());
    }
    dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX))
}

/// `rovnet`, ready to take arguments (no backtraces in its errors).
pub fn rovnet() -> Command {
    let mut c = Command::new(binary("host-tools", "rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Sends SIGINT to `child` once its stderr shows a training iteration,
/// then waits for it.
pub fn interrupt_when_training(
    mut child: std::process::Child,
) -> (std::process::ExitStatus, String) {
    use std::io::BufRead;
    let err = child.stderr.take().expect("a piped stderr");
    let pid = child.id().to_string();
    let mut text = String::new();
    let mut sent = false;
    for line in std::io::BufReader::new(err).lines() {
        let line = line.expect("utf-8 stderr");
        if !sent && line.contains(" iter ") {
            let kill = Command::new("kill")
                .args(["-INT", &pid])
                .status()
                .expect("kill");
            assert!(kill.success());
            sent = true;
        }
        text += &line;
        text.push('\n');
    }
    assert!(sent, "no iteration line:\n{text}");
    (child.wait().expect("the child"), text)
}
