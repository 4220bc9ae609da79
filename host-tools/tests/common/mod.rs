//! Helpers shared by the end-to-end test binaries.

use std::path::Path;
use std::process::{Command, Output};

/// The `rovnet` binary, without a backtrace setting of the caller's.
#[allow(dead_code)]
pub fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// Runs `c`; a panic is a failure whatever the exit status.
#[allow(dead_code)]
pub fn run(c: &mut Command) -> Output {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!err.contains("panicked"), "panic: {err}");
    o
}

/// Runs `c`, which must succeed; its stdout.
#[allow(dead_code)]
pub fn ok(c: &mut Command) -> String {
    let o = run(c);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Runs `c`, which must succeed; its stdout then its stderr.
#[allow(dead_code)]
pub fn ok_all(c: &mut Command) -> String {
    let o = run(c);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// FIT of `y` against `yh`, %.
#[allow(dead_code)]
pub fn fit(y: &[f64], yh: &[f64]) -> f64 {
    let m = y.iter().sum::<f64>() / y.len() as f64;
    let num: f64 = y.iter().zip(yh).map(|(a, b)| (a - b).powi(2)).sum();
    let den: f64 = y.iter().map(|a| (a - m).powi(2)).sum();
    100.0 * (1.0 - (num / den).sqrt())
}

/// A column of a CSV file.
#[allow(dead_code)]
pub fn column(path: &Path, name: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let i = lines
        .next()
        .unwrap()
        .split(',')
        .position(|c| c == name)
        .unwrap();
    lines
        .map(|l| l.split(',').nth(i).unwrap().parse().unwrap())
        .collect()
}

/// Sends SIGINT to `child` once its stderr shows a training iteration,
/// then waits for it.
#[allow(dead_code)]
pub fn interrupt_when_training(
    mut child: std::process::Child,
) -> (std::process::ExitStatus, String) {
    use std::io::BufRead;
    let err = child.stderr.take().unwrap();
    let pid = child.id().to_string();
    let mut text = String::new();
    let mut sent = false;
    for line in std::io::BufReader::new(err).lines() {
        let line = line.unwrap();
        if !sent && line.contains(" iter ") {
            let kill = Command::new("kill").args(["-INT", &pid]).status().unwrap();
            assert!(kill.success());
            sent = true;
        }
        text += &line;
        text.push('\n');
    }
    assert!(sent, "no iteration line:\n{text}");
    (child.wait().unwrap(), text)
}

/// The data of one `rovnet demo --quick`, run once per test binary (in a
/// directory that lives as long as the binary) and shared by its tests.
#[allow(dead_code)]
pub fn demo_data() -> &'static std::path::Path {
    static DATA: std::sync::OnceLock<(tempfile::TempDir, std::path::PathBuf)> =
        std::sync::OnceLock::new();
    let (_, data) = DATA.get_or_init(|| {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("demo");
        let o = Command::new(env!("CARGO_BIN_EXE_rovnet"))
            .env_remove("RUST_BACKTRACE")
            .args(["demo", "--quick", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        (d, out.join("data"))
    });
    data
}
