//! `rovnet train` on bad input: messages in the user's terms, naming the
//! file, line and column.

use std::process::Command;

mod common;

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

#[test]
fn messages_say_what_is_wrong_in_the_users_terms() {
    let d = tempfile::tempdir().unwrap();
    let data = common::demo_data();
    let out = d.path().join("m.rvnt");
    let run = |args: &[&str]| {
        let o = rovnet().args(args).output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    let train = data.join("train_operator.csv");
    let (t, o) = (train.to_str().unwrap(), out.to_str().unwrap());
    // A semicolon-separated file is named as such.
    let semi = d.path().join("semi.csv");
    std::fs::write(&semi, "t;u;v\n0;1;2\n").unwrap();
    let (ok, err) = run(&["train", "--data", semi.to_str().unwrap(), "--out", o]);
    assert!(!ok && err.contains("semicolon-separated"), "{err}");
    // Windows that do not grow, a duplicated input.
    let (ok, err) = run(&[
        "train",
        "--model",
        "statespace",
        "--windows",
        "30,6",
        "--data",
        t,
        "--out",
        o,
    ]);
    assert!(!ok && err.contains("must grow"), "{err}");
    let (ok, err) = run(&["train", "--inputs", "tau_x,tau_x", "--data", t, "--out", o]);
    assert!(!ok && err.contains("named twice"), "{err}");
    // An option of the other family is named, not silently ignored; the
    // parameter count says what it counts; the stop reason is plain words.
    let (ok, err) = run(&[
        "train",
        "--model",
        "statespace",
        "--order",
        "3",
        "--iters",
        "2",
        "--windows",
        "6",
        "--allow-unbounded",
        "--data",
        t,
        "--out",
        o,
    ]);
    assert!(ok, "{err}");
    assert!(
        err.contains("--order/--output-order") && err.contains("ignored"),
        "{err}"
    );
    assert!(
        err.contains("parameters (") && err.contains(" in the model file)"),
        "{err}"
    );
    // Without --val the last 20 % of each file validates, and says so.
    assert!(
        err.contains("no --val: the last 20 % of each training file validates"),
        "{err}"
    );
    assert!(!err.contains("Observer"), "{err}");
    let (ok, err) = run(&[
        "train",
        "--windows",
        "3,9",
        "--iters",
        "2",
        "--data",
        t,
        "--out",
        o,
    ]);
    assert!(
        ok && err.contains("--windows") && err.contains("ignored"),
        "{err}"
    );
    // evaluate prints the sample time as the file has it.
    let (_, err) = run(&[
        "evaluate",
        "--model",
        o,
        "--data",
        data.join("val_operator.csv").to_str().unwrap(),
        "--report",
        d.path().join("r.md").to_str().unwrap(),
    ]);
    let report = std::fs::read_to_string(d.path().join("r.md")).unwrap_or(err);
    assert!(
        report.contains("Sample time 0.1 s") && !report.contains("0.10000000149"),
        "{report}"
    );
    assert!(
        report.contains("fast rational tanh") || report.contains("× order 2 tanh"),
        "{report}"
    );
}

#[test]
fn a_one_row_file_and_a_millisecond_time_column_are_named() {
    let d = tempfile::tempdir().unwrap();
    let one = d.path().join("one.csv");
    std::fs::write(&one, "t,tau_x,u,v,w,p,q,r\n0,1,0,0,0,0,0,0\n").unwrap();
    let out = d.path().join("m.rvnt");
    let o = rovnet()
        .args(["train", "--inputs", "tau_x", "--data"])
        .arg(&one)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success() && err.contains("one data row"), "{err}");
    assert!(!err.contains("BFGS") && !out.exists(), "{err}");
    // Time in milliseconds: a warning names the likely unit.
    let data = common::demo_data();
    let text = std::fs::read_to_string(data.join("train_operator.csv")).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let mut ms = format!("{header}\n");
    for l in lines.take(600) {
        let (t, rest) = l.split_once(',').unwrap();
        ms += &format!("{},{rest}\n", t.parse::<f64>().unwrap() * 1000.0);
    }
    let msf = d.path().join("ms.csv");
    std::fs::write(&msf, ms).unwrap();
    let o = rovnet()
        .args(["train", "--iters", "2", "--data"])
        .arg(&msf)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("milliseconds"), "{err}");
}
