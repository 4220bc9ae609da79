//! The round trip: a simulated BlueROV2 Heavy run exported as the `.tlog`
//! and `.BIN` its autopilot would record (`rovnet simulate --tlog/--bin`)
//! and imported back gives the simulated τ (which the simulation took from
//! the same whole-µs PWM) and the velocities, rates and attitude to within
//! the messages' number formats; and a model trained on the imported log
//! scores within 1 FIT point of one trained on the original.

use std::path::Path;
use std::process::Command;

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn ok(c: &mut Command) -> String {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success() && !err.contains("panicked"), "{err}");
    format!("{}{err}", String::from_utf8_lossy(&o.stdout))
}

fn table(p: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(p)
        .unwrap();
    let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    (h, rows)
}

fn col(t: &(Vec<String>, Vec<Vec<f64>>), name: &str) -> Vec<f64> {
    let j =
        t.0.iter()
            .position(|c| c == name)
            .unwrap_or_else(|| panic!("no column {name} in {:?}", t.0));
    t.1.iter().map(|r| r[j]).collect()
}

fn simulate(dir: &Path, name: &str, seed: &str, seconds: &str, export: bool) -> String {
    let mut c = rovnet();
    c.args([
        "simulate",
        "--vehicle",
        "bluerov2-heavy",
        "--excitation",
        "operator",
    ])
    .args(["--duration", seconds, "--seed", seed])
    .arg("--out")
    .arg(dir.join(format!("{name}.csv")));
    if export {
        c.arg("--tlog").arg(dir.join(format!("{name}.tlog")));
        c.arg("--bin").arg(dir.join(format!("{name}.BIN")));
    }
    ok(&mut c)
}

#[test]
fn a_simulated_run_comes_back_through_its_tlog_and_bin() {
    let d = tempfile::tempdir().unwrap();
    let said = simulate(d.path(), "run", "3", "120", true);
    assert!(
        said.contains("commands asked for more than the T200s give"),
        "{said}"
    );
    let orig = table(&d.path().join("run.csv"));
    for log in ["run.tlog", "run.BIN"] {
        let out = d.path().join(format!("{log}.csv"));
        let said = ok(rovnet()
            .arg("import")
            .arg(d.path().join(log))
            .arg("--out")
            .arg(&out));
        assert!(said.contains("u v w from"), "{said}");
        let imp = table(&out);
        let (t0, t1) = (col(&orig, "t"), col(&imp, "t"));
        assert_eq!(t1.len(), t0.len(), "{log}: one row per simulated row");
        for (a, b) in t0.iter().zip(&t1) {
            assert!((a - b).abs() < 1e-6, "{log}: t {a} vs {b}");
        }
        // The same PWM through the same table: the same τ.
        for name in ["tau_x", "tau_y", "tau_z", "tau_k", "tau_m", "tau_n"] {
            let (a, b) = (col(&orig, name), col(&imp, name));
            for (x, y) in a.iter().zip(&b) {
                assert!(
                    (x - y).abs() <= 1e-9 * x.abs().max(1.0),
                    "{log} {name}: {x} vs {y}"
                );
            }
            assert!(
                a.iter().any(|x| x.abs() > 1.0),
                "{log} {name}: the run used it"
            );
        }
        for name in ["u", "v", "w", "p", "q", "r"] {
            for (a, b) in col(&orig, name).iter().zip(col(&imp, name)) {
                // 32-bit floats: a position change v·Δt and Δt, or a rate.
                assert!(
                    (a - b).abs() <= 1e-6 * a.abs().max(1.0),
                    "{log} {name}: {a} vs {b}"
                );
            }
        }
        // Attitude: 32-bit radians in the tlog, centidegrees in the BIN.
        let tol = if log.ends_with("BIN") {
            0.005f64.to_radians() + 1e-9
        } else {
            1e-6
        };
        for name in ["phi", "theta", "psi"] {
            for (a, b) in col(&orig, name).iter().zip(col(&imp, name)) {
                let e = (a - b + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI;
                assert!(e.abs() <= tol, "{log} {name}: {a} vs {b}");
            }
        }
        for (a, b) in col(&orig, "z").iter().zip(col(&imp, "z")) {
            assert!(
                (a - b).abs() <= 1e-5 * a.abs().max(1.0),
                "{log} z: {a} vs {b}"
            );
        }
    }
}

fn mean_fit(model: &Path, test: &Path) -> f64 {
    let o = rovnet()
        .arg("evaluate")
        .arg("--model")
        .arg(model)
        .arg("--data")
        .arg(test)
        .args(["--horizons", "10", "--json"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fit: Vec<f64> = j["models"][0]["free"]["fit"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    fit.iter().sum::<f64>() / fit.len() as f64
}

#[test]
fn a_model_trained_on_the_imported_log_scores_as_one_trained_on_the_original() {
    let d = tempfile::tempdir().unwrap();
    simulate(d.path(), "train", "11", "200", true);
    simulate(d.path(), "val", "12", "60", false);
    simulate(d.path(), "test", "13", "60", false);
    let imported = d.path().join("imported.csv");
    ok(rovnet()
        .arg("import")
        .arg(d.path().join("train.tlog"))
        .arg("--out")
        .arg(&imported));
    let mut fits = vec![];
    for (data, model) in [
        (d.path().join("train.csv"), "orig.rvnt"),
        (imported, "imp.rvnt"),
    ] {
        let m = d.path().join(model);
        ok(rovnet()
            .arg("train")
            .arg("--data")
            .arg(&data)
            .arg("--val")
            .arg(d.path().join("val.csv"))
            .args([
                "--inputs",
                "tau_x,tau_y,tau_z,tau_k,tau_m,tau_n",
                "--outputs",
                "u,v,w,p,q,r",
            ])
            .args([
                "--hidden",
                "8",
                "--order",
                "2",
                "--iters",
                "150",
                "--seed",
                "1",
                "--allow-unbounded",
            ])
            .arg("--out")
            .arg(&m));
        fits.push(mean_fit(&m, &d.path().join("test.csv")));
    }
    eprintln!(
        "mean free-run FIT on the test log, trained on the original / the imported tlog: {fits:?}"
    );
    assert!(
        fits[0] > 20.0,
        "the original's model learned something: {fits:?}"
    );
    assert!(
        (fits[0] - fits[1]).abs() <= 1.0,
        "mean free-run FIT, original vs imported: {fits:?}"
    );
}
