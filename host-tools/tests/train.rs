//! `rovnet train`: identification quality on zak110, determinism,
//! checkpoint/resume after SIGKILL.

use std::path::Path;
use std::process::Command;

mod common;
use common::interrupt_when_training;

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn train_args_with(data: &Path, out: &Path, iters: &str, extra: &[&str]) -> Command {
    let mut c = rovnet();
    c.args(extra);
    c.args([
        "--iters",
        iters,
        "--hidden",
        "8",
        "--patience",
        "1000",
        "--data",
    ])
    .arg(data.join("train_operator.csv"))
    .arg("--data")
    .arg(data.join("train_multisine.csv"))
    .arg("--val")
    .arg(data.join("val_operator.csv"))
    .arg("--out")
    .arg(out);
    c
}

#[test]
fn same_seed_gives_a_byte_identical_model_whatever_the_thread_count() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    for family in [NETWORK, STATE_SPACE] {
        same_seed(d.path(), data, family);
    }
}

/// Extra arguments of each model family (the trainer's first argument).
const NETWORK: &[&str] = &["train"];
/// (Few iterations: the models need not pass the boundedness check.)
const STATE_SPACE: &[&str] = &[
    "train",
    "--model",
    "statespace",
    "--windows",
    "6,0",
    "--allow-unbounded",
];

fn same_seed(dir: &Path, data: &Path, family: &[&str]) {
    let mut models = vec![];
    for (i, threads) in ["2", "2", "1"].iter().enumerate() {
        let m = dir.join(format!("m{i}.rvnt"));
        let o = train_args_with(data, &m, "15", family)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        models.push(std::fs::read(&m).unwrap());
    }
    assert_eq!(models[0], models[1], "same seed, same threads");
    assert_eq!(models[0], models[2], "1 vs 2 threads");
}

#[test]
fn resume_after_sigkill_ends_at_the_uninterrupted_model() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    resume(d.path(), data, STATE_SPACE, "40");
    resume(d.path(), data, NETWORK, "80");
}

fn resume(dir: &Path, data: &Path, family: &[&str], iters: &str) {
    let full = dir.join("full.rvnt");
    let o = train_args_with(data, &full, iters, family)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let ck = dir.join("ck.json");
    let _ = std::fs::remove_file(&ck);
    let part = dir.join("part.rvnt");
    let mut child = train_args_with(data, &part, iters, family)
        .args(["--checkpoint-every", "3", "--checkpoint"])
        .arg(&ck)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !ck.exists() && start.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert!(ck.exists(), "no checkpoint was written");
    let killed_early = !status.success();
    assert!(killed_early, "the run finished before it could be killed");
    let o = train_args_with(data, &part, iters, family)
        .args(["--resume", "--checkpoint"])
        .arg(&ck)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stderr).contains("resuming from"));
    assert_eq!(
        std::fs::read(&full).unwrap(),
        std::fs::read(&part).unwrap(),
        "{family:?}: resumed run must end at the same model"
    );
    if family != NETWORK {
        return;
    }

    // A checkpoint of another problem is refused.
    let o = rovnet()
        .args([
            "train",
            "--iters",
            "5",
            "--hidden",
            "4",
            "--resume",
            "--checkpoint",
        ])
        .arg(&ck)
        .arg("--data")
        .arg(data.join("train_operator.csv"))
        .arg("--out")
        .arg(dir.join("other.rvnt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("another problem"));
}

#[test]
fn irregular_logs_are_an_error_unless_resampled() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    // Drop every 7th row and cut a 10 s gap: an irregular log.
    let text = std::fs::read_to_string(data.join("train_operator.csv")).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    let header = lines.remove(0);
    let kept: Vec<&str> = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| i % 7 != 3 && !(300..400).contains(i))
        .map(|(_, l)| *l)
        .collect();
    let irregular = d.path().join("irregular.csv");
    std::fs::write(&irregular, format!("{header}\n{}\n", kept.join("\n"))).unwrap();
    let out = d.path().join("m.rvnt");
    let o = rovnet()
        .args(["train", "--iters", "3", "--hidden", "4", "--data"])
        .arg(&irregular)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("irregular.csv:")
            && err.contains("irregular sampling")
            && err.contains("--resample"),
        "{err}"
    );
    assert!(!out.exists());
    let o = rovnet()
        .args([
            "train",
            "--iters",
            "3",
            "--hidden",
            "4",
            "--resample",
            "0.1",
            "--max-gap",
            "2",
            "--data",
        ])
        .arg(&irregular)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Two sequences: the gap split the log.
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.with_extension("json")).unwrap()).unwrap();
    assert!(json["training"]["n_params"].as_u64().unwrap() > 0);
    assert!(String::from_utf8_lossy(&o.stderr).contains("on 2 sequences"));
}

#[test]
fn state_space_model_trains_writes_a_kind_1_file_and_evaluates() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    let out = d.path().join("ss.rvnt");
    let o = rovnet()
        .args([
            "train",
            "--model",
            "statespace",
            "--hidden",
            "8",
            "--iters",
            "60",
            "--windows",
            "6,0",
            "--data",
        ])
        .arg(data.join("train_operator.csv"))
        .arg("--data")
        .arg(data.join("train_multisine.csv"))
        .arg("--val")
        .arg(data.join("val_operator.csv"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = std::fs::read(&out).unwrap();
    let m = dynnet::load_state_space::<12, 8, 64, 64>(&bytes).expect("a state-space model file");
    assert!(m.model.shape().linear, "the model has its linear part");
    let sh = m.model.shape();
    assert_eq!((sh.nx, sh.nu, sh.h, sh.n_out), (9, 3, 8, 6));
    let states: Vec<&str> = m.meta.states.iter().collect();
    assert_eq!(states, ["u", "v", "w", "p", "q", "r", "g_x", "g_y", "g_z"]);
    assert!(matches!(
        dynnet::load::<2, 16, 160, 1>(&bytes),
        Err(dynnet::LoadError::WrongKind {
            found: 1,
            expected: 0
        })
    ));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.with_extension("json")).unwrap()).unwrap();
    let cost = json["training"]["cost"].as_array().unwrap();
    assert!(
        cost.last().unwrap().as_f64().unwrap() < 0.5 * cost[0].as_f64().unwrap(),
        "training must reduce the cost"
    );
    let o = rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(&out)
        .arg("--data")
        .arg(data.join("test_operator.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fits: Vec<f64> = ev["models"][0]["free"]["fit"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(fits.len(), 6);
    assert!(fits[0] > 50.0, "surge FIT {fits:?}");

    // One hidden layer: two or three are a clear error, and nothing is
    // written.
    for hidden in ["8,6", "8,8,8"] {
        let bad = d.path().join("ss2.rvnt");
        let o = rovnet()
            .args(["train", "--model", "statespace", "--hidden", hidden])
            .args(["--iters", "10", "--windows", "6,0", "--data"])
            .arg(data.join("train_operator.csv"))
            .arg("--out")
            .arg(&bad)
            .output()
            .unwrap();
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains("one width in 1..=64"), "{err}");
        assert!(!bad.exists());
    }
}

/// A state-space fit stopped after a few iterations, far from trained, is
/// bounded all the same: its class cannot run away, so it passes the
/// boundedness check with no repair and no flag.
#[test]
fn a_barely_trained_state_space_model_is_bounded() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    let out = d.path().join("ss.rvnt");
    let o = rovnet()
        .args(["train", "--model", "statespace", "--hidden", "8"])
        .args(["--iters", "5", "--windows", "6,0", "--data"])
        .arg(data.join("train_operator.csv"))
        .arg("--data")
        .arg(data.join("train_multisine.csv"))
        .arg("--val")
        .arg(data.join("val_operator.csv"))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{err}");
    assert!(!err.contains("NOT bounded"), "{err}");
    let o = rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(&out)
        .arg("--data")
        .arg(data.join("test_operator.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(ev["models"][0]["stability"]["bounded"], true);
}

#[test]
fn ctrl_c_keeps_the_best_model_and_exits_130() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    for kind in ["network", "statespace"] {
        let out = d.path().join(format!("{kind}.rvnt"));
        let mut c = rovnet();
        c.args([
            "train", "--model", kind, "--hidden", "32", "--iters", "100000",
        ])
        .args([
            "--time-limit",
            "600",
            "--patience",
            "100000",
            "--allow-unbounded",
        ])
        .arg("--data")
        .arg(data.join("train_operator.csv"))
        .arg("--val")
        .arg(data.join("val_operator.csv"))
        .arg("--out")
        .arg(&out);
        let child = c
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let (status, err) = interrupt_when_training(child);
        assert_eq!(status.code(), Some(130), "{kind}: {err}");
        assert!(err.contains("interrupted (Ctrl-C)"), "{kind}: {err}");
        let bytes = std::fs::read(&out).unwrap_or_else(|e| panic!("{kind}: no model: {e}\n{err}"));
        assert!(dynnet::HostModel::load(&bytes).is_ok());
        let report: serde_json::Value =
            serde_json::from_slice(&std::fs::read(out.with_extension("json")).unwrap()).unwrap();
        assert_eq!(report["training"]["interrupted"], true, "{kind}");
        assert_eq!(report["training"]["stop"], "interrupted", "{kind}");
    }
}

#[test]
fn an_unwritable_output_is_found_before_training_and_nothing_is_written() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    let out = d.path().join("m.rvnt");
    for bad in [
        vec![
            "--report".to_string(),
            d.path().join("nodir/r.json").display().to_string(),
        ],
        vec!["--checkpoint".to_string(), "/proc/ck.json".to_string()],
    ] {
        let t0 = std::time::Instant::now();
        let o = train_args_with(data, &out, "100000", &["train"])
            .args(&bad)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("cannot write") && err.contains(&bad[1]),
            "{err}"
        );
        assert!(!err.contains("BFGS"), "it trained first: {err}");
        assert!(t0.elapsed().as_secs() < 10);
        assert!(!out.exists(), "a model was written");
    }
}

#[test]
fn training_that_cannot_run_is_an_error_with_the_reason_and_no_model() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    let out = d.path().join("m.rvnt");
    for (args, want) in [
        (&["--iters", "0"][..], "--iters 0"),
        (&["--time-limit", "0"], "--time-limit 0"),
        (&["--time-limit", "-1"], "--time-limit -1"),
        (&["--restarts", "0"], "--restarts 0"),
        (&["--burn-in", "100000"], "--burn-in 100000"),
        (&["--hidden", "100000"], "1..=64"),
    ] {
        for kind in ["network", "statespace"] {
            let mut c = rovnet();
            c.args(["train", "--model", kind])
                .args(args)
                .arg("--data")
                .arg(data.join("train_operator.csv"))
                .arg("--out")
                .arg(&out);
            if kind == "statespace" && args[0] == "--burn-in" {
                continue; // the state-space model has no burn-in
            }
            let o = c.output().unwrap();
            let err = String::from_utf8_lossy(&o.stderr);
            assert!(!o.status.success(), "{kind} {args:?} ran");
            assert!(err.contains(want), "{kind} {args:?}: {err}");
            assert!(!err.contains("BFGS"), "{kind} {args:?} trained: {err}");
            assert!(!out.exists(), "{kind} {args:?} wrote a model");
        }
    }
}
