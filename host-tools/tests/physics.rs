//! `rovnet train --model physics` end to end on simulated zak110 logs:
//! the coefficients beside the truth, the model file `evaluate` scores,
//! the vehicle file `simulate` replays, and the errors.

mod common;

use common::{column, fit, ok, rovnet, run};
use std::path::{Path, PathBuf};

/// Two training logs and a validation log of zak110 in currents.
fn logs(d: &Path) -> [PathBuf; 3] {
    let specs = [
        ("a.csv", "operator", "300", "1", "--current", "0.2,45"),
        (
            "b.csv",
            "multisine",
            "200",
            "2",
            "--current-gm",
            "0.2,45,0.05,20,120",
        ),
        ("v.csv", "operator", "150", "3", "--current", "0.15,90"),
    ];
    specs.map(|(name, exc, secs, seed, flag, current)| {
        let p = d.join(name);
        ok(rovnet()
            .args(["simulate", "--excitation", exc, "--duration", secs])
            .args(["--seed", seed, flag, current, "--out"])
            .arg(&p));
        p
    })
}

#[test]
fn zak110_is_identified_and_its_vehicle_file_replays_the_log() {
    let d = tempfile::tempdir().unwrap();
    let [a, b, v] = logs(d.path());
    let model = d.path().join("p.rvnt");
    let t0 = std::time::Instant::now();
    let stdout = ok(rovnet()
        .args([
            "train",
            "--model",
            "physics",
            "--inputs",
            "tau_x,tau_z,tau_n",
        ])
        .args(["--true-vehicle", "zak110", "--windows", "30,0", "--data"])
        .arg(&a)
        .arg("--data")
        .arg(&b)
        .arg("--val")
        .arg(&v)
        .arg("--out")
        .arg(&model));
    println!("trained in {:.1} s", t0.elapsed().as_secs_f64());
    assert!(
        stdout.contains("| M11 | kg |") && stdout.contains("| physics |"),
        "{stdout}"
    );
    // The model file is kind 2, and the controller flies it.
    let bytes = std::fs::read(&model).unwrap();
    assert_eq!(
        dynnet::model::kind_of(&bytes).unwrap(),
        dynnet::model::KIND_PHYSICS
    );
    assert_eq!(
        dynnet::McuModel::load(&bytes).unwrap().kind_name(),
        "physics"
    );
    // The coefficients beside zak110's: the driven axes' masses and
    // quadratic damping within 3 %, their intervals covering the truth.
    let rep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.with_extension("json")).unwrap()).unwrap();
    let rows = rep["physics"]["coefficients"].as_array().unwrap();
    let get = |name: &str| rows.iter().find(|r| r["name"] == name).unwrap();
    for name in ["M11", "M33", "M66", "X_u|u|", "Z_w|w|", "N_r|r|"] {
        let r = get(name);
        let (c, t) = (r["value"].as_f64().unwrap(), r["truth"].as_f64().unwrap());
        assert!((c - t).abs() < 0.03 * t, "{name}: {c} against {t}");
        assert_eq!(r["identifiable"], true, "{r}");
        let (lo, hi) = (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap());
        assert!(lo <= t && t <= hi, "{name}: [{lo}, {hi}] misses {t}");
    }
    assert_eq!(get("gain tau_x→X")["fixed"], true, "forces as given");
    // `evaluate` scores it, bounded.
    let o = run(rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(&v));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let m = &ev["models"][0];
    assert_eq!(m["label"], "physics");
    assert_eq!(m["stability"]["bounded"], true);
    let f: Vec<f64> = m["free"]["fit"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert!(f[0] > 95.0 && f[2] > 95.0 && f[5] > 90.0, "{f:?}");
    // The vehicle file replays the validation log (its current columns
    // too) through the dynamics crate's plant.
    let toml = model.with_extension("toml");
    let replay = d.path().join("replay.csv");
    ok(rovnet()
        .args(["simulate", "--vehicle"])
        .arg(&toml)
        .arg("--inputs")
        .arg(&v)
        .arg("--out")
        .arg(&replay));
    for c in ["u", "w", "r"] {
        let r = fit(&column(&v, c), &column(&replay, c));
        assert!(r > 95.0, "replay FIT of {c}: {r:.1}");
    }
}

#[test]
fn physics_errors_name_the_flag() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("s.csv");
    ok(rovnet()
        .args(["simulate", "--duration", "20", "--out"])
        .arg(&p));
    let o = run(rovnet()
        .args(["train", "--model", "physics", "--outputs", "u,v", "--data"])
        .arg(&p)
        .arg("--out")
        .arg(d.path().join("m.rvnt")));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("outputs u,v,w,p,q,r"), "{err}");
    assert!(!d.path().join("m.rvnt").exists());
    // --input-map takes a physics model.
    let net = Path::new(env!("CARGO_MANIFEST_DIR")).join("../firmware-sim/models/zak110.rvnt");
    let o = run(rovnet()
        .args(["simulate", "--inputs"])
        .arg(&p)
        .arg("--input-map")
        .arg(&net)
        .arg("--out")
        .arg(d.path().join("r.csv")));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("takes a physics or hybrid model"), "{err}");
}
