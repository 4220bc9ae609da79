//! Helpers shared by the end-to-end test binaries.

use std::process::Command;

/// Sends SIGINT to `child` once its stderr shows a training iteration,
/// then waits for it.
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
