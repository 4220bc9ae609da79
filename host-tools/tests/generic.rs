//! Any system, not only an ROV: columns of any name (with units), files
//! without a time column (`--dt`), both model kinds, and the evaluation's
//! figures and report labelled with the given names.

use std::path::Path;
use std::process::Command;

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

/// A Duffing oscillator `x'' + 0.5x' + x + 2x³ = u` under random steps,
/// sampled every 0.05 s, as a CSV of `V1` (input) and `V2` (output)
/// without a time column.
fn duffing(path: &Path, n: usize, seed: u64) {
    let mut s = String::from("V1,V2\n");
    let (mut x, mut v, mut u) = (0.0f64, 0.0f64, 0.0f64);
    let mut r = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    for k in 0..n {
        if k % 20 == 0 {
            r = r
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            u = ((r >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0;
        }
        for _ in 0..10 {
            let h = 0.005;
            let a = u - 0.5 * v - x - 2.0 * x * x * x;
            v += h * a;
            x += h * v;
        }
        s += &format!("{u:.6},{x:.6}\n");
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn any_columns_and_files_without_time_train_and_evaluate() {
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n);
    duffing(&p("train.csv"), 3000, 1);
    duffing(&p("val.csv"), 800, 2);
    duffing(&p("test.csv"), 600, 3);
    // Without --dt, a file without time is an error naming the column.
    let o = rovnet()
        .args(["train", "--inputs", "V1", "--outputs", "V2:V", "--data"])
        .arg(p("train.csv"))
        .arg("--out")
        .arg(p("x.rvnt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing column(s) t"));
    for (model, extra) in [
        ("net.rvnt", vec!["--iters", "40"]),
        ("ss.rvnt", vec!["--model", "statespace", "--iters", "10"]),
    ] {
        let o = rovnet()
            .args([
                "train",
                "--dt",
                "0.05",
                "--inputs",
                "V1",
                "--outputs",
                "V2:V",
            ])
            .args(&extra)
            .arg("--data")
            .arg(p("train.csv"))
            .arg("--val")
            .arg(p("val.csv"))
            .arg("--out")
            .arg(p(model))
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{model}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let bytes = std::fs::read(p("net.rvnt")).unwrap();
    let m = dynnet::load::<2, 16, 160, 1>(&bytes).unwrap();
    assert!(m.meta.inputs_are(&["V1"]) && m.meta.outputs_are(&["V2"]));
    assert_eq!(m.meta.outputs.get(0).unwrap().unit, "V");
    assert!((m.meta.sample_time - 0.05).abs() < 1e-6);
    // The test file is 30 s: the 60 s default horizon is left out, with a
    // note; the figures and the report use the given names and units.
    let o = rovnet()
        .args(["evaluate", "--dt", "0.05", "--model"])
        .arg(p("net.rvnt"))
        .arg("--model")
        .arg(p("ss.rvnt"))
        .arg("--data")
        .arg(p("test.csv"))
        .arg("--arx-data")
        .arg(p("train.csv"))
        .arg("--plots")
        .arg(p("figs"))
        .arg("--report")
        .arg(p("report.html"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("only the default horizons shorter"), "{err}");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("| V2 |") && stdout.contains("network 10 s"),
        "{stdout}"
    );
    assert!(!stdout.contains("60 s"), "{stdout}");
    let svg = std::fs::read_to_string(p("figs/fig9_outputs.svg")).unwrap();
    assert!(svg.contains("V2 [V]") && svg.contains("test.csv"));
    assert!(p("figs/fig12_horizons.png").exists());
    let report = std::fs::read_to_string(p("report.html")).unwrap();
    assert!(report.contains("<td>V2</td>"));
}

/// Latent states: the Duffing oscillator's output alone is not a state
/// (its velocity is not measured), so the state-space model with one
/// latent state, started by the encoder, does far better in free run than
/// the one without; the model file records the encoder, evaluation
/// starts the latent state from it, and impossible settings are errors.
#[test]
fn a_latent_state_carries_what_the_output_alone_cannot() {
    let d = tempfile::tempdir().unwrap();
    let p = |n: &str| d.path().join(n);
    duffing(&p("train.csv"), 3000, 1);
    duffing(&p("val.csv"), 800, 2);
    duffing(&p("test.csv"), 1200, 3);
    let train = |out: &str, states: &str| {
        let o = rovnet()
            .args(["train", "--model", "statespace", "--dt", "0.05"])
            .args(["--inputs", "V1", "--outputs", "V2:V", "--hidden", "16"])
            .args(["--windows", "3,0", "--iters", "60", "--states", states])
            .arg("--data")
            .arg(p("train.csv"))
            .arg("--val")
            .arg(p("val.csv"))
            .arg("--out")
            .arg(p(out))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(o.status.success(), "{err}");
        err
    };
    let fit = |model: &str| -> f64 {
        let o = rovnet()
            .args(["evaluate", "--dt", "0.05", "--json", "--model"])
            .arg(p(model))
            .arg("--data")
            .arg(p("test.csv"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        ev["models"][0]["free"]["fit"][0].as_f64().unwrap()
    };
    train("plain.rvnt", "0");
    let log = train("latent.rvnt", "1");
    assert!(log.contains("2 states (V2 latent1)"), "{log}");
    let bytes = std::fs::read(p("latent.rvnt")).unwrap();
    let m = dynnet::HostModel::load(&bytes).unwrap();
    let states: Vec<&str> = m.meta().states.iter().collect();
    assert_eq!(states, ["V2", "latent1"]);
    let notes: serde_json::Value = serde_json::from_str(m.meta().notes).unwrap();
    let enc = &notes["encoder"];
    assert_eq!(enc["latent"], 1);
    assert_eq!(enc["weights"].as_array().unwrap().len(), 10 * 2);
    let (f0, f1) = (fit("plain.rvnt"), fit("latent.rvnt"));
    println!("Duffing free-run FIT: no latent state {f0:.1} %, one latent state {f1:.1} %");
    assert!(f1 > f0 + 10.0, "latent {f1:.1} vs {f0:.1}");
    // More states than the model holds; integrating a state the model does
    // not have: errors naming the flag. (Then latent states on the
    // network.)
    let refused = |flags: &[&str]| {
        let o = rovnet()
            .args(["train", "--model", "statespace", "--dt", "0.05"])
            .args(flags)
            .args(["--inputs", "V1", "--outputs", "V2", "--data"])
            .arg(p("train.csv"))
            .arg("--out")
            .arg(p("x.rvnt"))
            .output()
            .unwrap();
        assert!(!o.status.success());
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    let err = refused(&["--states", "12"]);
    assert!(
        err.contains("at most 12 states") && err.contains("12 latent"),
        "{err}"
    );
    let err = refused(&["--states", "1", "--integrate", "V3"]);
    assert!(
        err.contains("--integrate V3: not a state of the model (its states: V2)"),
        "{err}"
    );
    let o = rovnet()
        .args(["train", "--dt", "0.05", "--states", "2", "--iters", "2"])
        .args(["--inputs", "V1", "--outputs", "V2", "--data"])
        .arg(p("train.csv"))
        .arg("--out")
        .arg(p("n.rvnt"))
        .output()
        .unwrap();
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("--states/--past"));
}

/// A tiny excerpt of a published benchmark file (160 samples of the
/// cascaded tanks, Apache-2.0, see `tests/fixtures/README.md`) through
/// `bench-data`, `train` and `evaluate`, as a user would run them.
#[test]
fn a_published_benchmark_excerpt_converts_trains_and_evaluates() {
    let d = tempfile::tempdir().unwrap();
    let src =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/cascaded_tanks_excerpt.csv");
    let out = d.path().join("ct");
    let o = rovnet()
        .args(["bench-data", "cascaded-tanks", "--from"])
        .arg(&src)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // The suggested command gives the tanks' units, not the ROV meanings
    // of `u` and `y`.
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        said.contains("rovnet train --inputs u:V --outputs y:V --data"),
        "{said}"
    );
    let rows = |f: &str| -> Vec<Vec<String>> {
        std::fs::read_to_string(out.join(f))
            .unwrap()
            .lines()
            .map(|l| l.split(',').map(str::to_string).collect())
            .collect()
    };
    let (train, val, test) = (rows("train.csv"), rows("val.csv"), rows("test.csv"));
    assert_eq!(train[0], ["t", "u", "y"]);
    // The estimation record: its last 20 % validation; the validation
    // record: the test.
    assert_eq!(
        (train.len() - 1, val.len() - 1, test.len() - 1),
        (128, 32, 160)
    );
    let num = |s: &str| s.parse::<f64>().unwrap();
    assert_eq!((num(&train[1][1]), num(&train[1][2])), (3.2567, 5.205));
    assert_eq!((num(&test[1][1]), num(&test[1][2])), (0.97619, 4.9728));
    assert_eq!(num(&train[2][0]) - num(&train[1][0]), 4.0, "Ts = 4 s");
    let model = d.path().join("net.rvnt");
    let o = rovnet()
        .args([
            "train",
            "--model",
            "network",
            "--inputs",
            "u:V",
            "--outputs",
            "y:V",
            "--iters",
            "20",
        ])
        .arg("--data")
        .arg(out.join("train.csv"))
        .arg("--val")
        .arg(out.join("val.csv"))
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(out.join("test.csv"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fit = e["models"][0]["free"]["fit"][0].as_f64().unwrap();
    assert!(fit.is_finite() && fit <= 100.0, "FIT {fit}");
}
