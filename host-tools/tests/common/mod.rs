//! Helpers shared by the end-to-end test binaries.

use std::process::Command;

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
