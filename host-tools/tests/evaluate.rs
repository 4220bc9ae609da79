//! `rovnet evaluate`: known answers, figures' kinematics, bad input.

use dynnet::{Activation, LayerShape};
use host_tools::data::write_csv;
use host_tools::evaluate::{dead_reckon, load_model};
use std::path::Path;
use std::process::Command;

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

const OUT: [&str; 6] = ["u", "v", "w", "p", "q", "r"];

fn shapes() -> Vec<LayerShape> {
    vec![
        LayerShape {
            width: 8,
            order: 2,
            activation: Activation::Tanh,
        },
        LayerShape {
            width: 6,
            order: 2,
            activation: Activation::Linear,
        },
    ]
}

fn write_model(path: &Path, p: &[f64]) {
    let info = dynnet::model::write::ModelInfo::named(0.1, &["tau_x", "tau_z", "tau_n"], &OUT);
    std::fs::write(
        path,
        dynnet::model::write::to_bytes(3, &shapes(), p, &info).unwrap(),
    )
    .unwrap();
}

fn teacher_params() -> Vec<f64> {
    let pr = host_tools::identify::network::Problem {
        arch: host_tools::identify::network::Arch {
            n_inputs: 3,
            shapes: shapes(),
            bias: true,
        },
        norm: host_tools::identify::network::Norm {
            in_mean: vec![0.0; 3],
            in_std: vec![200.0, 150.0, 60.0],
            out_mean: vec![0.1; 6],
            out_std: vec![0.5; 6],
        },
        seqs: vec![],
        burn_in: 0,
    };
    pr.runtime(&pr.init(4))
}

fn inputs(n: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|k| {
            let t = k as f64 * 0.1;
            vec![
                300.0 * (0.05 * t).sin().signum(),
                200.0 * (0.031 * t).sin(),
                80.0 * (0.07 * t).cos().signum(),
            ]
        })
        .collect()
}

fn write_data(path: &Path, x: &[Vec<f64>], y: &[Vec<f64>]) {
    let mut header = vec!["t", "tau_x", "tau_z", "tau_n"];
    header.extend(OUT);
    let rows: Vec<Vec<f64>> = x
        .iter()
        .zip(y)
        .enumerate()
        .map(|(k, (a, b))| {
            let mut r = vec![k as f64 * 0.1];
            r.extend(a);
            r.extend(b);
            r
        })
        .collect();
    write_csv(path, &header, &rows).unwrap();
}

fn json_of(args: &[&str]) -> serde_json::Value {
    let o = rovnet().args(args).arg("--json").output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn a_model_that_is_the_teacher_scores_100_and_a_constant_scores_0() {
    let d = tempfile::tempdir().unwrap();
    let model = d.path().join("teacher.rvnt");
    write_model(&model, &teacher_params());
    let mut m = load_model(&model).unwrap();
    let x = inputs(1500);
    let y = m.run(&x, &[]);
    let data = d.path().join("data.csv");
    write_data(&data, &x, &y);
    let j = json_of(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ]);
    for i in 0..6 {
        assert_eq!(
            j["models"][0]["free"]["fit"][i].as_f64().unwrap(),
            100.0,
            "{j}"
        );
        assert_eq!(j["models"][0]["free"]["rmse"][i].as_f64().unwrap(), 0.0);
    }
    // Constant predictor: output layer silenced, output mean = data mean.
    let mut p = teacher_params();
    let n_hidden = 8;
    let out_layer = 18 + (8 * 3 + 2 * 8 + 5 * 8);
    for k in out_layer..out_layer + 6 * n_hidden + 6 {
        p[k] = 0.0; // weights and biases
    }
    for i in 0..6 {
        p[6 + i] = y.iter().map(|r| r[i]).sum::<f64>() / y.len() as f64;
    }
    let constant = d.path().join("constant.rvnt");
    write_model(&constant, &p);
    let j = json_of(&[
        "evaluate",
        "--model",
        constant.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
        "--baseline",
        "arx",
    ]);
    for i in 0..6 {
        let f = j["models"][0]["free"]["fit"][i].as_f64().unwrap();
        assert!(f.abs() < 1e-4, "constant predictor FIT {f}");
    }
    assert!(j["models"][1]["free"]["fit"][0].as_f64().is_some());
}

#[test]
fn dead_reckoning_from_measured_velocities_reproduces_measured_positions() {
    let d = tempfile::tempdir().unwrap();
    let csv = d.path().join("run.csv");
    let st = rovnet()
        .args([
            "simulate",
            "--duration",
            "300",
            "--seed",
            "4",
            "--current",
            "0.2,30",
            "--out",
        ])
        .arg(&csv)
        .status()
        .unwrap();
    assert!(st.success());
    let t = host_tools::data::read_table(&csv).unwrap();
    let c = |n: &str| t.column(t.col(n).unwrap());
    let (time, u, v, w, phi, th, psi, x, y, z) = (
        c("t"),
        c("u"),
        c("v"),
        c("w"),
        c("phi"),
        c("theta"),
        c("psi"),
        c("x"),
        c("y"),
        c("z"),
    );
    let att: Vec<[f64; 3]> = (0..time.len()).map(|k| [phi[k], th[k], psi[k]]).collect();
    let vel: Vec<[f64; 3]> = (0..time.len()).map(|k| [u[k], v[k], w[k]]).collect();
    let p = dead_reckon(&time, [x[0], y[0], z[0]], &att, &vel);
    let mut path = 0.0;
    let mut worst: f64 = 0.0;
    for k in 1..time.len() {
        path += ((x[k] - x[k - 1]).powi(2) + (y[k] - y[k - 1]).powi(2) + (z[k] - z[k - 1]).powi(2))
            .sqrt();
        let e =
            ((p[k][0] - x[k]).powi(2) + (p[k][1] - y[k]).powi(2) + (p[k][2] - z[k]).powi(2)).sqrt();
        worst = worst.max(e);
    }
    assert!(path > 50.0, "the vehicle should travel ({path} m)");
    assert!(
        worst < 0.005 * path,
        "dead-reckoning error {worst} m over a {path} m path"
    );
}

#[test]
fn bad_inputs_give_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let model = d.path().join("m.rvnt");
    write_model(&model, &teacher_params());
    let mut m = load_model(&model).unwrap();
    let x = inputs(100);
    let y = m.run(&x, &[]);
    let data = d.path().join("data.csv");
    write_data(&data, &x, &y);
    let run = |args: &[&str]| {
        let o = rovnet().args(args).output().unwrap();
        assert!(!o.status.success(), "{args:?} should fail");
        String::from_utf8_lossy(&o.stderr).to_string()
    };
    // A corrupted model.
    let mut bytes = std::fs::read(&model).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 0xff;
    let bad = d.path().join("bad.rvnt");
    std::fs::write(&bad, &bytes).unwrap();
    let e = run(&[
        "evaluate",
        "--model",
        bad.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
    ]);
    assert!(
        e.contains("bad.rvnt: invalid model file: CRC mismatch"),
        "{e}"
    );
    // Data without the model's columns.
    let short = d.path().join("short.csv");
    std::fs::write(&short, "t,tau_x,u\n0,1,2\n0.1,1,2\n").unwrap();
    let e = run(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        short.to_str().unwrap(),
    ]);
    assert!(
        e.contains("short.csv: missing column(s) tau_z, tau_n, v, w, p, q, r"),
        "{e}"
    );
    // Another sample time.
    let slow = d.path().join("slow.csv");
    let text = std::fs::read_to_string(&data).unwrap();
    let mut lines = text.lines();
    let mut out = format!("{}\n", lines.next().unwrap());
    for (k, l) in lines.enumerate() {
        let rest = l.split_once(',').unwrap().1;
        out += &format!("{},{rest}\n", k as f64 * 0.2);
    }
    std::fs::write(&slow, out).unwrap();
    let e = run(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        slow.to_str().unwrap(),
    ]);
    assert!(
        e.contains("sample time 0.2") && e.contains("model's 0.1"),
        "{e}"
    );
    // A plot directory that cannot be created (a file is in the way).
    let blocker = d.path().join("file");
    std::fs::write(&blocker, "x").unwrap();
    let plots = blocker.join("figs");
    let e = run(&[
        "evaluate",
        "--model",
        model.to_str().unwrap(),
        "--data",
        data.to_str().unwrap(),
        "--plots",
        plots.to_str().unwrap(),
    ]);
    assert!(
        e.contains("--plots") && e.contains("figs") && e.contains("cannot create the directory"),
        "{e}"
    );
}
