//! `rovnet train --model hybrid` end to end on simulated zak110 logs: the
//! physics model and a residual on what it leaves, the residual kept per
//! output only where it improves validation, the model file bounded and
//! flown by the evaluator and the controller.

mod common;

use common::{ok, rovnet, run};
use std::path::{Path, PathBuf};

/// A training log and a validation log of zak110 in currents.
fn logs(d: &Path) -> [PathBuf; 2] {
    let specs = [
        ("a.csv", "operator", "240", "1", "0.2,45"),
        ("v.csv", "operator", "120", "3", "0.15,90"),
    ];
    specs.map(|(name, exc, secs, seed, current)| {
        let p = d.join(name);
        ok(rovnet()
            .args(["simulate", "--excitation", exc, "--duration", secs])
            .args([
                "--seed",
                seed,
                "--current",
                current,
                "--noise",
                "1",
                "--out",
            ])
            .arg(&p));
        p
    })
}

fn floats(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Trains a hybrid on `a` (validated on `val`, or the hold-out) and
/// checks the masking rule against the model file written.
fn train_and_check(d: &Path, a: &Path, val: Option<&Path>, tag: &str) {
    let model = d.join(format!("{tag}.rvnt"));
    let mut c = rovnet();
    c.args([
        "train",
        "--model",
        "hybrid",
        "--inputs",
        "tau_x,tau_z,tau_n",
    ])
    .args([
        "--true-vehicle",
        "zak110",
        "--windows",
        "30,0",
        "--iters",
        "20",
    ])
    .arg("--data")
    .arg(a)
    .arg("--out")
    .arg(&model)
    .arg("--vehicle-out")
    .arg(d.join(format!("{tag}.toml")));
    if let Some(v) = val {
        c.arg("--val").arg(v);
    }
    let stdout = ok(&mut c);
    assert!(
        stdout.contains("| output | physics | hybrid | residual kept |"),
        "{stdout}"
    );
    assert!(d.join(format!("{tag}.toml")).exists(), "the vehicle file");
    let rep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(model.with_extension("json")).unwrap()).unwrap();
    let h = &rep["hybrid"];
    let (pf, hf) = (floats(&h["physics_fit"]), floats(&h["hybrid_fit"]));
    let mask: Vec<bool> = h["mask"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b.as_bool().unwrap())
        .collect();
    assert_eq!((pf.len(), hf.len(), mask.len()), (6, 6, 6));
    println!(
        "{tag}: physics {pf:.2?}, hybrid {hf:.2?}, mask {mask:?}, on {}",
        h["scored_on"]
    );
    // The masking rule: an output keeps the correction exactly where it
    // raises the validation FIT.
    for i in 0..6 {
        assert_eq!(mask[i], hf[i] > pf[i], "output {i}: {} vs {}", hf[i], pf[i]);
    }
    let bytes = std::fs::read(&model).unwrap();
    let kind = dynnet::model::kind_of(&bytes).unwrap();
    if mask.iter().any(|k| *k) {
        assert_eq!(h["kept"], true);
        assert_eq!(kind, dynnet::model::KIND_HYBRID);
        let m = dynnet::load_hybrid::<12, 8, 64, 64>(&bytes).unwrap();
        let bits = (0..6).filter(|i| mask[*i]).fold(0u8, |b, i| b | 1 << i);
        assert_eq!(m.mask, bits);
        assert_eq!(
            dynnet::McuModel::load(&bytes).unwrap().kind_name(),
            "hybrid"
        );
    } else {
        assert_eq!(h["kept"], false);
        assert_eq!(kind, dynnet::model::KIND_PHYSICS);
        assert!(stdout.contains("the physics model alone"), "{stdout}");
    }
    // `evaluate` scores it, bounded, and with the validation files its
    // free-run FIT is the hybrid's on every output (the physics model's
    // where the correction is off).
    let data = val.unwrap_or(a);
    let o = run(rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(data));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let ev: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let m = &ev["models"][0];
    assert_eq!(m["stability"]["bounded"], true, "{}", m["stability"]);
    if val.is_some() {
        let f = floats(&m["free"]["fit"]);
        for i in 0..6 {
            let want = if mask[i] { hf[i] } else { pf[i] };
            assert!(
                f[i] >= pf[i] - 0.05,
                "output {i}: {} below physics {}",
                f[i],
                pf[i]
            );
            assert!((f[i] - want).abs() < 0.05, "output {i}: {} vs {want}", f[i]);
        }
    }
}

#[test]
fn the_hybrid_keeps_the_residual_only_where_it_improves_validation() {
    let d = tempfile::tempdir().unwrap();
    let [a, v] = logs(d.path());
    train_and_check(d.path(), &a, Some(&v), "val");
    // Without --val: scored on the hold-out of the training file.
    train_and_check(d.path(), &a, None, "holdout");
}
