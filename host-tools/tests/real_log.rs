//! Real vehicle logs: both model kinds train and score on a log with the
//! properties of a real ROV's (`rovnet simulate --log-style real` on
//! `bluerov2-heavy`) without a panic, a silent drop or an unbounded model.

mod common;

use common::{column, fit, ok_all, rovnet, run};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The fixture's vehicle: the BlueROV2 Heavy carrying a payload.
const VEHICLE: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../vehicles/bluerov2-payload.toml"
);

/// A pool session's runs, s: 1–4 train (about 8.5 min), 5 validation, 6–7 test.
const POOL: [u32; 7] = [60, 120, 150, 180, 120, 150, 120];

/// Seven real-style logs of the BlueROV2 Heavy carrying a payload (another
/// vehicle than the presets the defaults were tuned on): 1–4 train, about
/// 8.5 min as a real pool session gives (2 rolls over), 5 validation, 6
/// test (rolls over), 7 test.
fn fixture(dir: &Path, seconds: &[u32; 7]) -> Vec<PathBuf> {
    seconds
        .iter()
        .enumerate()
        .map(|(k, seconds)| {
            let i = k + 1;
            let p = dir.join(format!("run{i}.csv"));
            let mut c = rovnet();
            c.args(["simulate", "--vehicle", VEHICLE, "--log-style", "real"])
                .args(["--duration", &seconds.to_string()])
                .args(["--seed", &(i + 20).to_string()])
                .arg("--out")
                .arg(&p);
            if i == 2 || i == 6 {
                c.arg("--roll-over");
            }
            ok_all(&mut c);
            p
        })
        .collect()
}

/// `rovnet train` on the training runs with default flags (no --val: the
/// last 20 % of each run validates).
fn train(files: &[PathBuf], out: &Path, extra: &[&str]) -> Command {
    let mut c = rovnet();
    c.arg("train").args(extra).args(["--resample", "0.1"]);
    for f in &files[..4] {
        c.arg("--data").arg(f);
    }
    c.arg("--out").arg(out);
    c
}

#[test]
fn a_cell_of_1e20_is_an_error_naming_the_cell_not_a_panic() {
    let d = tempfile::tempdir().unwrap();
    let files = fixture(d.path(), &[60; 7]);
    let text = std::fs::read_to_string(&files[0]).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[40].split(',').map(String::from).collect();
    cells[8] = "1e20".into(); // column v
    lines[40] = cells.join(",");
    std::fs::write(&files[0], lines.join("\n") + "\n").unwrap();
    for kind in ["network", "statespace"] {
        let o = run(&mut train(
            &files,
            &d.path().join("m.rvnt"),
            &["--model", kind, "--iters", "5"],
        ));
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains("run1.csv:41: column `v`") && err.contains("1e20"),
            "{err}"
        );
        assert!(!d.path().join("m.rvnt").exists());
    }
}

#[test]
fn an_irregular_log_without_resample_names_the_first_bad_interval() {
    let d = tempfile::tempdir().unwrap();
    let files = fixture(d.path(), &[30; 7]);
    let o = run(rovnet()
        .args(["train", "--iters", "2", "--data"])
        .arg(&files[0])
        .arg("--out")
        .arg(d.path().join("m.rvnt")));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    // The first interval that is not the usual one, with its line.
    let t: Vec<f64> = std::fs::read_to_string(&files[0])
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let mut dts: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    let first = dts.clone();
    dts.sort_by(f64::total_cmp);
    let median = dts[dts.len() / 2];
    let bad = first
        .iter()
        .position(|d| (d - median).abs() > 1e-3 * median)
        .unwrap();
    let line = bad + 3; // header is line 1, row k is line k + 2
    assert!(
        err.contains(&format!("run1.csv:{line}: column `t`: irregular sampling")),
        "{err}"
    );
}

#[test]
fn a_regular_log_with_epoch_time_stamps_loads() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("epoch.csv");
    let mut s = String::from("t,tau_x,tau_n,u,r\n");
    for k in 0..600 {
        let t = 1_765_800_000.0 + k as f64 * 0.1;
        let x = ((k / 30) % 3) as f64 - 1.0;
        s += &format!("{t},{x},{},{},{}\n", -x, 0.1 * x, -0.1 * x);
    }
    std::fs::write(&p, s).unwrap();
    ok_all(
        rovnet()
            .args(["train", "--iters", "3", "--outputs", "u,r", "--data"])
            .arg(&p)
            .arg("--out")
            .arg(d.path().join("m.rvnt")),
    );
}

/// The end-to-end check on the real-style fixture at a real pool
/// session's size: defaults take every thrust channel, both kinds train
/// with default flags without a panic, both are bounded, and both beat the
/// ARX baseline's mean free-run FIT on the held-out runs by 5 points.
#[test]
fn both_kinds_train_bounded_on_a_real_style_log_and_are_scored_against_a_fair_arx() {
    let d = tempfile::tempdir().unwrap();
    let files = fixture(d.path(), &POOL);
    let net = d.path().join("net.rvnt");
    let ss = d.path().join("ss.rvnt");
    let t0 = std::time::Instant::now();
    let text = ok_all(&mut train(&files, &net, &[]));
    let t_net = t0.elapsed().as_secs_f64();
    assert!(
        text.contains("inputs: tau_x,tau_y,tau_z,tau_k,tau_m,tau_n"),
        "{text}"
    );
    let t0 = std::time::Instant::now();
    ok_all(&mut train(&files, &ss, &["--model", "statespace"]));
    let t_ss = t0.elapsed().as_secs_f64();
    // The model files say what the data is: six unitless stick commands
    // (their training range within [-1, 1]), velocities in SI units, no
    // current.
    for path in [&net, &ss] {
        let bytes = std::fs::read(path).unwrap();
        let m = dynnet::HostModel::load(&bytes).unwrap();
        let meta = m.meta();
        assert_eq!(meta.inputs.len(), 6);
        for c in meta.inputs.iter() {
            assert_eq!(c.unit, "1", "{}: {c:?}", path.display());
            let [lo, hi] = c.range.unwrap();
            assert!(-1.0 <= lo && lo < hi && hi <= 1.0, "{c:?}");
        }
        assert_eq!(meta.outputs.get(0).unwrap().unit, "m/s");
        assert_eq!(meta.outputs.get(3).unwrap().unit, "rad/s");
        assert_eq!(meta.current, dynnet::CurrentUse::Ignored);
    }
    let mut c = rovnet();
    c.args([
        "evaluate",
        "--json",
        "--resample",
        "0.1",
        "--horizons",
        "10",
    ])
    .arg("--model")
    .arg(&net)
    .arg("--model")
    .arg(&ss);
    for f in &files[5..] {
        c.arg("--data").arg(f);
    }
    for f in &files[..4] {
        c.arg("--arx-data").arg(f);
    }
    let o = run(&mut c);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let models = ev["models"].as_array().unwrap();
    let fit = |i: usize| -> Vec<f64> {
        models[i]["free"]["fit"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (f_net, f_ss, f_arx) = (fit(0), fit(1), fit(2));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "real-style fixture, free-run FIT on runs 6-7 (u v w p q r, mean):\n network    {f_net:.1?} {:.1}\n statespace {f_ss:.1?} {:.1}\n ARX        {f_arx:.1?} {:.1} ({:?})\n training: network {t_net:.1} s, state-space {t_ss:.1} s",
        mean(&f_net),
        mean(&f_ss),
        mean(&f_arx),
        ev["arx"]["chosen"]
    );
    for m in &models[..2] {
        assert_eq!(m["stability"]["bounded"], true, "{m}");
    }
    assert_eq!(ev["network_start"], "measured");
    assert_eq!(ev["units"][0], "m/s");
    for (name, f) in [("network", &f_net), ("statespace", &f_ss)] {
        assert!(
            mean(f) >= mean(&f_arx) + 5.0,
            "{name}: mean FIT {:.1} vs ARX {:.1}",
            mean(f),
            mean(&f_arx)
        );
    }
}

/// The physics model on the real-style fixture (unitless commands through
/// a stabiliser, irregular sampling, noise): bounded, far ahead of ARX's
/// mean, and its vehicle file, replayed with the model's input map in
/// front, reproduces the test runs as well as the model does.
#[test]
fn the_physics_model_of_a_real_style_log_beats_arx_and_its_vehicle_file_replays_it() {
    let d = tempfile::tempdir().unwrap();
    let files = fixture(d.path(), &POOL);
    let model = d.path().join("phys.rvnt");
    let t0 = std::time::Instant::now();
    ok_all(&mut train(
        &files,
        &model,
        &["--model", "physics", "--true-vehicle", VEHICLE],
    ));
    let seconds = t0.elapsed().as_secs_f64();
    let mut c = rovnet();
    c.args([
        "evaluate",
        "--json",
        "--resample",
        "0.1",
        "--horizons",
        "10",
    ])
    .arg("--model")
    .arg(&model);
    for f in &files[5..] {
        c.arg("--data").arg(f);
    }
    for f in &files[..4] {
        c.arg("--arx-data").arg(f);
    }
    let o = run(&mut c);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fits = |m: &serde_json::Value| -> Vec<f64> {
        m["free"]["fit"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (phys, arx) = (fits(&ev["models"][0]), fits(&ev["models"][1]));
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert_eq!(ev["models"][0]["stability"]["bounded"], true);
    // The vehicle file and the input map replay runs 6 and 7 from rest at
    // their own (irregular) time stamps.
    let vehicle = model.with_extension("toml");
    let (mut y, mut yh) = (vec![vec![]; 6], vec![vec![]; 6]);
    for f in &files[5..] {
        let replay = d.path().join("replay.csv");
        ok_all(
            rovnet()
                .args(["simulate", "--vehicle"])
                .arg(&vehicle)
                .arg("--input-map")
                .arg(&model)
                .arg("--inputs")
                .arg(f)
                .arg("--out")
                .arg(&replay),
        );
        for (i, c) in ["u", "v", "w", "p", "q", "r"].iter().enumerate() {
            y[i].extend(column(f, c));
            yh[i].extend(column(&replay, c));
        }
    }
    let replayed: Vec<f64> = (0..6).map(|i| fit(&y[i], &yh[i])).collect();
    println!(
        "real-style fixture, free-run FIT on runs 6-7 (u v w p q r, mean):\n physics        {phys:.1?} {:.1}\n vehicle replay {replayed:.1?} {:.1}\n ARX            {arx:.1?} {:.1}\n training: physics {seconds:.1} s",
        mean(&phys),
        mean(&replayed),
        mean(&arx)
    );
    assert!(mean(&phys) > mean(&arx) + 5.0, "{phys:?} vs ARX {arx:?}");
    assert!(
        mean(&replayed) > mean(&phys) - 2.0,
        "the replay {replayed:?} against the model {phys:?}"
    );
}

/// The hybrid on the real-style fixture: the residual kept per output only
/// where it raises the hold-out FIT, the model bounded and, on the test
/// runs, far ahead of ARX's mean.
#[test]
fn the_hybrid_of_a_real_style_log_is_bounded_and_beats_arx() {
    let d = tempfile::tempdir().unwrap();
    let files = fixture(d.path(), &POOL);
    let model = d.path().join("hyb.rvnt");
    let t0 = std::time::Instant::now();
    ok_all(&mut train(
        &files,
        &model,
        &["--model", "hybrid", "--true-vehicle", VEHICLE],
    ));
    let seconds = t0.elapsed().as_secs_f64();
    let rep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.with_extension("json")).unwrap()).unwrap();
    let h = &rep["hybrid"];
    let floats = |v: &serde_json::Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let (pf, hf) = (floats(&h["physics_fit"]), floats(&h["hybrid_fit"]));
    for i in 0..6 {
        assert_eq!(h["mask"][i] == true, hf[i] > pf[i], "output {i}");
    }
    let mut c = rovnet();
    c.args([
        "evaluate",
        "--json",
        "--resample",
        "0.1",
        "--horizons",
        "10",
    ])
    .arg("--model")
    .arg(&model);
    for f in &files[5..] {
        c.arg("--data").arg(f);
    }
    for f in &files[..4] {
        c.arg("--arx-data").arg(f);
    }
    let o = run(&mut c);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let (hyb, arx) = (
        floats(&ev["models"][0]["free"]["fit"]),
        floats(&ev["models"][1]["free"]["fit"]),
    );
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    println!(
        "real-style fixture, free-run FIT on runs 6-7 (u v w p q r, mean):\n {}  {hyb:.1?} {:.1}\n ARX     {arx:.1?} {:.1}\n on the hold-out: physics {pf:.2?}, hybrid {hf:.2?}, mask {}\n training: hybrid {seconds:.1} s",
        ev["models"][0]["label"].as_str().unwrap(),
        mean(&hyb),
        mean(&arx),
        h["mask"]
    );
    assert_eq!(ev["models"][0]["stability"]["bounded"], true);
    assert!(mean(&hyb) > mean(&arx) + 5.0, "{hyb:?} vs ARX {arx:?}");
}
