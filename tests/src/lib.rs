//! Helpers of the end-to-end tests (`tests/tests/*.rs`): the workspace's
//! binaries, built here if they are missing or older than a source (a
//! nested `cargo build` of the same profile), the workspace root, and a
//! quick demo's data shared by the tests of one binary.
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

/// The newest modification time of what the workspace's binaries are
/// built from: every file under the package directories (`crates`,
/// `host-tools`, `firmware-sim`) but their `target` and `fuzz`
/// directories, and the workspace's `Cargo.toml` and `Cargo.lock`.
fn newest_source(root: &Path) -> Option<std::time::SystemTime> {
    fn walk(dir: &Path, newest: &mut Option<std::time::SystemTime>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            let path = e.path();
            let Ok(meta) = e.metadata() else { continue };
            if meta.is_dir() {
                if !matches!(e.file_name().to_str(), Some("target" | "fuzz" | ".git")) {
                    walk(&path, newest);
                }
            } else if let Ok(t) = meta.modified() {
                *newest = Some(newest.map_or(t, |n| n.max(t)));
            }
        }
    }
    let mut newest = None;
    for d in ["crates", "host-tools", "firmware-sim"] {
        walk(&root.join(d), &mut newest);
    }
    for f in ["Cargo.toml", "Cargo.lock"] {
        if let Ok(t) = std::fs::metadata(root.join(f)).and_then(|m| m.modified()) {
            newest = Some(newest.map_or(t, |n: std::time::SystemTime| n.max(t)));
        }
    }
    newest
}

/// The binary `name` of package `package` with the profile of the running
/// tests: as `cargo test --workspace` built it when it is newer than
/// every source ([`newest_source`]), else built here (once per test
/// binary). A nested `cargo build -p` resolves the features of one
/// package, not the workspace's, so it would build the binary again
/// (about 25 s for `rovnet-sim`) even when `cargo test` just built it.
pub fn binary(package: &str, name: &str) -> PathBuf {
    static BUILT: OnceLock<std::sync::Mutex<Vec<String>>> = OnceLock::new();
    let dir = profile_dir();
    let path = dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    let fresh = || {
        let built = std::fs::metadata(&path).and_then(|m| m.modified()).ok();
        matches!((built, newest_source(&workspace())), (Some(b), Some(s)) if b > s)
    };
    let built = BUILT.get_or_init(Default::default);
    let mut done = built.lock().unwrap_or_else(|e| e.into_inner());
    if !done.iter().any(|n| n == name) {
        if !fresh() {
            build(package, name, &dir);
        }
        done.push(name.to_string());
    }
    path
}

/// `cargo build` of the binary `name` of `package` into `dir`'s profile.
fn build(package: &str, name: &str, dir: &Path) {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut c = Command::new(cargo);
    c.args(["build", "-q", "-p", package, "--bin", name])
        .current_dir(workspace());
    if dir.ends_with("release") {
        c.arg("--release");
    }
    let st = c.status().expect("cargo");
    assert!(st.success(), "building {name} failed");
}

/// `rovnet`, ready to take arguments (no backtraces in its errors).
pub fn rovnet() -> Command {
    let mut c = Command::new(binary("host-tools", "rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Sends SIGINT to `child` once its stderr shows a training iteration,
/// then waits for it.
pub fn interrupt_when_training(child: std::process::Child) -> (std::process::ExitStatus, String) {
    interrupt_when(child, " iter ")
}

/// Sends SIGINT to `child` once a line of its stderr contains `pattern`,
/// then waits for it; its status and stderr.
pub fn interrupt_when(
    mut child: std::process::Child,
    pattern: &str,
) -> (std::process::ExitStatus, String) {
    use std::io::BufRead;
    let err = child.stderr.take().expect("a piped stderr");
    let pid = child.id().to_string();
    let mut text = String::new();
    let mut sent = false;
    for line in std::io::BufReader::new(err).lines() {
        let line = line.expect("utf-8 stderr");
        if !sent && line.contains(pattern) {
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
    assert!(sent, "no line with {pattern:?}:\n{text}");
    (child.wait().expect("the child"), text)
}

/// `rovnet-sim`, ready to take arguments (no backtraces in its errors).
pub fn rovnet_sim() -> Command {
    let mut c = Command::new(binary("firmware-sim", "rovnet-sim"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Runs `c` and returns its output, killing it after `seconds` (a
/// command that should have been refused up front must not run for
/// minutes): `None` if it had to be killed.
pub fn output_within(c: &mut Command, seconds: u64) -> Option<std::process::Output> {
    use std::io::Read;
    let mut child = c
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let start = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            let (mut out, mut err) = (vec![], vec![]);
            if let Some(mut o) = child.stdout.take() {
                let _ = o.read_to_end(&mut out);
            }
            if let Some(mut e) = child.stderr.take() {
                let _ = e.read_to_end(&mut err);
            }
            return Some(std::process::Output {
                status,
                stdout: out,
                stderr: err,
            });
        }
        if start.elapsed().as_secs() >= seconds {
            let _ = child.kill();
            let _ = child.wait();
            return None;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// A simulated log of zak110 driven like an operator drives it: `seconds`
/// long, seeded, written to `dir/name` by `rovnet simulate`.
pub fn simulated(dir: &Path, name: &str, seconds: u32, seed: u32) -> PathBuf {
    let p = dir.join(name);
    let o = rovnet()
        .args(["simulate", "--duration", &seconds.to_string()])
        .args(["--seed", &seed.to_string(), "--out"])
        .arg(&p)
        .output()
        .expect("rovnet simulate");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    p
}
