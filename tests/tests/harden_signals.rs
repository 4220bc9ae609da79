//! Hardening rules: a stop (Ctrl-C) in any phase keeps what is complete,
//! says so and exits with 130; a closed pipe is a quiet end. One test per
//! rule (`rowNN_…`, NN the rule's number).

use rovnet_tests::{
    interrupt_when, interrupt_when_training, rovnet, rovnet_sim, simulated, workspace,
};
use std::path::Path;
use std::process::{Command, Stdio};

fn spawn(mut c: Command) -> std::process::Child {
    c.stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A stopped demo, at the stage whose first line contains `stage`: exit
/// 130, no report (the earlier one, if any, as it was), the stop said.
fn stopped_demo(stage: &str) {
    let t = tempfile::tempdir().unwrap();
    let out = t.path().join("demo");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("report.html"), "the earlier report").unwrap();
    let mut c = rovnet();
    c.args(["demo", "--quick", "--out"]).arg(&out);
    let (status, text) = interrupt_when(spawn(c), stage);
    assert_eq!(status.code(), Some(130), "{stage}: {text}");
    assert!(
        text.contains("the demo stopped") && text.contains("no report"),
        "{stage}: {text}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("report.html")).unwrap(),
        "the earlier report",
        "{stage}: a report was written"
    );
    assert!(!out.join("report.json").exists(), "{stage}");
    // What was complete is kept: the trained network.
    assert!(out.join("model.rvnt").exists(), "{stage}: {text}");
}

#[test]
fn row08_a_demo_stopped_after_training_writes_no_report() {
    stopped_demo("evaluating the four models");
    stopped_demo("data sufficiency:");
}

#[test]
fn row09_a_stopped_sufficiency_run_writes_no_figure_and_exits_130() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 120, 1);
    let v = simulated(d, "v.csv", 60, 2);
    let m = d.join("m.rvnt");
    let mut c = rovnet();
    c.args(["train", "--iters", "20", "--hidden", "4", "--sufficiency"])
        .arg("--data")
        .arg(&a)
        .arg("--val")
        .arg(&v)
        .arg("--out")
        .arg(&m);
    let (status, text) = interrupt_when(spawn(c), "data sufficiency: the same recipe");
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(
        text.contains("data-sufficiency runs were stopped"),
        "{text}"
    );
    assert!(
        !d.join("m_data_sufficiency.png").exists(),
        "a figure of stopped runs"
    );
    assert!(!d.join("m_data_sufficiency.svg").exists());
    // The training itself was complete: kept, with its report.
    assert!(dynnet::HostModel::load(&std::fs::read(&m).unwrap()).is_ok());
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("m.json")).unwrap()).unwrap();
    assert!(
        r["sufficiency"].get("stopped").is_some(),
        "{}",
        r["sufficiency"]
    );
    assert!(
        r["sufficiency"].as_array().is_none(),
        "curves of stopped runs"
    );
}

#[test]
fn row10_a_stopped_state_space_training_writes_the_best_model_so_far_and_exits_130() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 60, 1);
    let v = simulated(d, "v.csv", 30, 2);
    let m = d.join("s.rvnt");
    let mut c = rovnet();
    c.args(["train", "--model", "statespace", "--hidden", "8"])
        .args(["--iters", "100000", "--patience", "100000"])
        .arg("--data")
        .arg(&a)
        .arg("--val")
        .arg(&v)
        .arg("--out")
        .arg(&m);
    let (status, text) = interrupt_when_training(spawn(c));
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(
        text.contains("interrupted (Ctrl-C)") && text.contains("holds the best"),
        "{text}"
    );
    let bytes = std::fs::read(&m).unwrap_or_else(|e| panic!("no model: {e}\n{text}"));
    assert!(dynnet::HostModel::load(&bytes).is_ok());
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("s.json")).unwrap()).unwrap();
    assert_eq!(r["training"]["interrupted"], true);
}

/// Runs `c` with its standard output a pipe whose reader has gone: a
/// quiet end (exit 141, as a process killed by SIGPIPE), never a panic.
fn closed_pipe(mut c: Command, what: &str) {
    let mut child = c
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let o = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(
        !e.contains("panicked") && !e.contains("Broken pipe"),
        "{what}: {e}"
    );
    assert_eq!(o.status.code(), Some(141), "{what}: {e}");
}

#[test]
fn row11_a_closed_pipe_ends_train_evaluate_and_the_simulator_quietly() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 30, 1);
    let m = d.join("m.rvnt");
    let mut c = rovnet();
    c.args(["train", "--iters", "2", "--hidden", "2", "--data"])
        .arg(&a)
        .arg("--out")
        .arg(&m);
    closed_pipe(c, "train");
    assert!(
        m.exists() && d.join("m.json").exists(),
        "committed before it printed"
    );
    let mut c = rovnet();
    c.arg("evaluate")
        .arg("--model")
        .arg(workspace().join("firmware-sim/models/zak110.rvnt"))
        .arg("--data")
        .arg(&a);
    closed_pipe(c, "evaluate");
    let mut c = rovnet_sim();
    c.arg(workspace().join("firmware-sim/scenarios/descent.toml"));
    closed_pipe(c, "rovnet-sim");
    let mut c = rovnet();
    c.args(["simulate", "--duration", "30", "--out", "-"]);
    closed_pipe(c, "simulate --out -");
    assert!(!Path::new("-").exists());
}
