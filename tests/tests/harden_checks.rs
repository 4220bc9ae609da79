//! Hardening rules: the simulator's rate check, the benchmark reader's
//! cells and splits, scores that cannot be computed, and the minor items.
//! One test per rule (`rowNN_…`, NN the rule's number).

mod harden_common;
use harden_common::{err, refused, zak110};
use rovnet_tests::{rovnet, rovnet_sim, simulated, workspace};
use std::path::{Path, PathBuf};

#[test]
fn row16_a_step_too_small_or_a_time_jump_is_refused_before_any_step() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let out = d.join("x.csv");
    for dt in ["1e-9", "1e-300"] {
        let mut c = rovnet();
        c.args(["simulate", "--duration", "600", "--dt", dt, "--out"])
            .arg(&out);
        refused(&mut c, 30, &["RK4 steps", "the limit is"]);
    }
    let jump = d.join("jump.csv");
    std::fs::write(&jump, "t,tau_x\n0,1\n1,1\n1000001,0\n1000002,0\n").unwrap();
    let mut c = rovnet();
    c.args(["simulate", "--inputs"])
        .arg(&jump)
        .arg("--out")
        .arg(&out);
    refused(&mut c, 30, &["t = 1 s to 1000001 s", "RK4 steps"]);
    assert!(!out.exists());
}

/// zak110.rvnt with its sample time set to `st` (the CRC made again).
fn with_sample_time(dir: &Path, st: f32) -> PathBuf {
    let mut b = std::fs::read(zak110()).unwrap();
    // magic (4), version 2 (one varint byte), kind (1), then the f32.
    assert_eq!(&b[..4], b"RVNT");
    b[6..10].copy_from_slice(&st.to_le_bytes());
    let n = b.len() - 4;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
    let p = dir.join(format!("dt{st}.rvnt"));
    std::fs::write(&p, b).unwrap();
    p
}

#[test]
fn row17_the_simulator_refuses_a_model_of_another_sample_time() {
    let t = tempfile::tempdir().unwrap();
    let scenario = workspace().join("firmware-sim/scenarios/descent.toml");
    // A model trained at 0.5 s: a valid file, at another rate than the
    // 0.1-s tick. One of 1e30 s is no valid model file.
    let half = with_sample_time(t.path(), 0.5);
    let bytes = std::fs::read(&half).unwrap();
    assert_eq!(
        dynnet::HostModel::load(&bytes).unwrap().meta().sample_time,
        0.5
    );
    for (st, want) in [(0.5f32, "0.1 s"), (1e30, "sample time must be")] {
        let m = with_sample_time(t.path(), st);
        let mut c = rovnet_sim();
        c.arg(&scenario).arg("--model").arg(&m);
        refused(&mut c, 60, &["sample time", want, "--allow-no-model"]);
        let o = rovnet_sim()
            .arg(&scenario)
            .arg("--model")
            .arg(&m)
            .arg("--allow-no-model")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", err(&o));
        assert!(err(&o).contains("without model aiding"), "{}", err(&o));
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("none"),
            "no model flies"
        );
    }
}

#[test]
fn row18_a_benchmark_row_with_a_missing_or_extra_cell_or_a_split_too_short_is_an_error() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let fixture = std::fs::read_to_string(
        workspace().join("host-tools/tests/fixtures/cascaded_tanks_excerpt.csv"),
    )
    .unwrap();
    let lines: Vec<&str> = fixture.lines().collect();
    let convert = |name: &str, text: String| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let mut c = rovnet();
        c.args(["bench-data", "cascaded-tanks", "--from"])
            .arg(&p)
            .arg("--out")
            .arg(d.join(format!("out_{name}")));
        c
    };
    // Line 10: one empty cell (uVal), one short row, one extra cell.
    let edit = |f: &dyn Fn(&str) -> String| {
        let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        v[9] = f(lines[9]);
        v.join("\n") + "\n"
    };
    let empty = edit(&|l| {
        let mut c: Vec<&str> = l.split(',').collect();
        c[1] = "";
        c.join(",")
    });
    refused(
        &mut convert("empty.csv", empty),
        30,
        &["empty.csv:10", "uVal", "empty cell"],
    );
    let short = edit(&|l| l.rsplit_once(',').unwrap().0.to_string());
    refused(
        &mut convert("short.csv", short),
        30,
        &["short.csv:10", "missing"],
    );
    let extra = edit(&|l| format!("{l},9"));
    refused(
        &mut convert("extra.csv", extra),
        30,
        &["extra.csv:10", "extra"],
    );
    // Two rows (the audit's): no validation at all; twelve rows: ten to
    // train on, two to validate on.
    let two = lines[..3].join("\n") + "\n";
    refused(
        &mut convert("two.csv", two),
        30,
        &["too short", "would hold"],
    );
    assert!(!d.join("out_two.csv").join("val.csv").exists());
    // Twelve rows.
    let twelve = lines[..13].join("\n") + "\n";
    refused(
        &mut convert("twelve.csv", twelve),
        30,
        &["too short", "val.csv would hold 2"],
    );
    assert!(!d.join("out_twelve.csv").join("train.csv").exists());
}

#[test]
fn row20_a_constant_output_is_scored_not_applicable_with_the_reason() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    // zak110 driven in surge only: sway, roll and yaw stay exactly zero.
    let surge = d.join("surge.csv");
    let rows: String = (0..301)
        .map(|k| format!("{},{}\n", k as f64 * 0.1, 50.0 * (k as f64 * 0.05).sin()))
        .collect();
    std::fs::write(&surge, format!("t,tau_x\n{rows}")).unwrap();
    let b = d.join("b.csv");
    let o = rovnet()
        .args(["simulate", "--inputs"])
        .arg(&surge)
        .arg("--out")
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    let o = rovnet()
        .args(["evaluate", "--model"])
        .arg(zak110())
        .arg("--data")
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("| v | n/a (constant output) |"), "{table}");
    assert!(!table.contains("inf") && !table.contains("NaN"), "{table}");
    assert!(table.contains("measured v, p, r do not vary"), "{table}");
    let o = rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(zak110())
        .arg("--data")
        .arg(&b)
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fits = j["models"][0]["free"]["fit"].as_array().unwrap();
    assert_eq!(fits[1], "n/a (constant output)", "{fits:?}");
    assert!(fits.iter().all(|f| !f.is_null()), "{fits:?}");
    assert!(j["models"][0]["curve"]
        .as_array()
        .unwrap()
        .iter()
        .all(|p| !p["mean_fit"].is_null()));
}

#[test]
fn row23_minor_items() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 60, 1);
    let v1 = simulated(d, "v1.csv", 30, 2);
    let v2 = simulated(d, "v2.csv", 30, 5);
    let m = d.join("m.rvnt");
    let ck = d.join("ck.json");
    let train = |val: &Path, extra: &[&str]| {
        let mut c = rovnet();
        c.args(["train", "--iters", "4", "--hidden", "2", "--data"])
            .arg(&a)
            .arg("--val")
            .arg(val)
            .arg("--out")
            .arg(&m)
            .args(extra);
        c
    };
    // --resume with another --val: another problem.
    let c = ck.to_str().unwrap();
    let o = train(&v1, &["--checkpoint", c, "--checkpoint-every", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    refused(
        &mut train(&v2, &["--checkpoint", c, "--resume"]),
        60,
        &["another problem"],
    );
    // An invalid --train-report is an error, not ignored.
    let bad = d.join("bad.json");
    std::fs::write(&bad, "{\"not\": \"a report\"}").unwrap();
    let mut c = rovnet();
    c.args(["evaluate", "--model"])
        .arg(&m)
        .arg("--data")
        .arg(&v1)
        .arg("--train-report")
        .arg(&bad);
    refused(
        &mut c,
        60,
        &["--train-report", "bad.json", "not a training report"],
    );
    // State-space flags given to the network, even at their defaults.
    for flag in [
        ["--states", "0"],
        ["--windows", "6,30,0"],
        ["--attitude", "gravity"],
    ] {
        let o = train(&v1, &flag).output().unwrap();
        assert!(o.status.success(), "{}", err(&o));
        assert!(
            err(&o).contains("does not apply to --model network"),
            "{flag:?}: {}",
            err(&o)
        );
    }
    // ARX from two samples.
    let two = d.join("two.csv");
    let text = std::fs::read_to_string(&a).unwrap();
    std::fs::write(
        &two,
        text.lines().take(3).collect::<Vec<_>>().join("\n") + "\n",
    )
    .unwrap();
    let mut c = rovnet();
    c.args(["evaluate", "--model"])
        .arg(zak110())
        .arg("--data")
        .arg(&v1)
        .arg("--arx-data")
        .arg(&two);
    refused(&mut c, 60, &["--arx-data", "2 samples", "too few"]);
    // A sufficiency figure path that is a directory, found before training.
    std::fs::create_dir(d.join("m_data_sufficiency.png")).unwrap();
    let e = refused(
        &mut train(&v1, &["--sufficiency"]),
        60,
        &["m_data_sufficiency.png"],
    );
    assert!(!e.contains("BFGS"), "it trained first: {e}");
    // Negative numbers reach the command's own check.
    for (cmd, flag) in [
        ("train", "--resample"),
        ("train", "--dt"),
        ("train", "--windows"),
        ("train", "--burn-in"),
        ("evaluate", "--dt"),
        ("evaluate", "--resample"),
        ("simulate", "--dt"),
    ] {
        let mut c = rovnet();
        c.args([cmd, flag, "-1"]);
        match cmd {
            "train" => c.arg("--data").arg(&a).arg("--out").arg(d.join("n.rvnt")),
            "evaluate" => c.arg("--model").arg(zak110()).arg("--data").arg(&a),
            _ => c.arg("--out").arg(d.join("n.csv")),
        };
        if flag == "--windows" {
            c.args(["--model", "statespace"]);
        }
        let o = c.output().unwrap();
        let e = err(&o);
        assert!(!o.status.success(), "{cmd} {flag} -1 ran");
        assert!(!e.contains("unexpected argument"), "{cmd} {flag}: {e}");
        assert!(e.contains(flag) && e.contains("-1"), "{cmd} {flag}: {e}");
    }
    let mut c = rovnet();
    c.args(["train", "--resample", "0.1", "--max-gap", "-1", "--data"])
        .arg(&a)
        .arg("--out")
        .arg(d.join("n.rvnt"));
    refused(&mut c, 30, &["--max-gap", "-1"]);
}
