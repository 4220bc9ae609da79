//! The full `rovnet demo`: identification quality on zak110 against ARX,
//! in-family and held-out, and the determinism that the firmware's model
//! fixtures rely on.

use rovnet_tests::{rovnet, workspace};

#[test]
fn zak110_identification_beats_arx_and_meets_the_fit_targets() {
    // The full demo: 30 min of training data (operator + multisine + PRBS,
    // Gauss–Markov currents), test maneuvers with other seeds, free run.
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let o = rovnet().args(["demo", "--out"]).arg(&out).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let models = json["test"]["models"].as_array().unwrap();
    let get = |label: &str| {
        models
            .iter()
            .find(|m| m["label"] == label)
            .unwrap_or_else(|| panic!("no {label} in {models:?}"))
    };
    let fits = |m: &serde_json::Value, which: &str| -> Vec<f64> {
        let v = if which == "free" {
            &m["free"]["fit"]
        } else {
            &m["horizon"]
                .as_array()
                .unwrap()
                .iter()
                .find(|h| h["seconds"].as_f64() == Some(60.0))
                .unwrap()["fit"]
        };
        v.as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (net, ss, arx) = (get("network"), get("statespace"), get("ARX"));
    let fit = fits(net, "free");
    let arx_fit = fits(arx, "free");
    println!("network FIT {fit:?}\nARX FIT {arx_fit:?}");
    // The paper's network. u v w p q r
    let min = [85.0, 45.0, 85.0, f64::NEG_INFINITY, 45.0, 60.0];
    for i in 0..6 {
        assert!(fit[i] >= min[i], "output {i}: FIT {} < {}", fit[i], min[i]);
        assert!(
            fit[i] > arx_fit[i],
            "output {i}: network {} does not beat ARX {}",
            fit[i],
            arx_fit[i]
        );
    }
    // The state-space model beats both on every output, in free run
    // and at the 60 s horizon, and meets its own targets.
    for which in ["free", "60"] {
        let (s, n, a) = (fits(ss, which), fits(net, which), fits(arx, which));
        println!("{which}: statespace {s:?}\n  network {n:?}\n  ARX {a:?}");
        for i in 0..6 {
            assert!(
                s[i] > n[i] && s[i] > a[i],
                "{which}, output {i}: state-space {} vs network {} / ARX {}",
                s[i],
                n[i],
                a[i]
            );
        }
    }
    let s = fits(ss, "free");
    let min = [90.0, 60.0, 90.0, f64::NEG_INFINITY, 60.0, 75.0];
    for i in 0..6 {
        assert!(
            s[i] >= min[i],
            "state-space output {i}: FIT {} < {}",
            s[i],
            min[i]
        );
    }
    // On the held-out manoeuvres (another stick family, a 3-D current) the
    // state-space model still beats both others on the mean free-run FIT.
    let mean_ho = |label: &str| {
        let m = json["heldout"]["models"]
            .as_array()
            .unwrap()
            .iter()
            .find(|m| m["label"] == label)
            .unwrap();
        let f: Vec<f64> = m["free"]["fit"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        f.iter().sum::<f64>() / f.len() as f64
    };
    let (hs, hn, ha) = (mean_ho("statespace"), mean_ho("network"), mean_ho("ARX"));
    println!("held-out mean FIT: statespace {hs:.1}, network {hn:.1}, ARX {ha:.1}");
    assert!(hs > hn && hs > ha, "held-out: {hs} vs {hn} / {ha}");
    // The demo is deterministic: the models the firmware tests and the MCU
    // image fly are exactly what it trains.
    let ws = workspace();
    for (made, fixture) in [
        ("model.rvnt", "firmware-sim/models/zak110.rvnt"),
        ("ss_model.rvnt", "firmware-sim/models/zak110_ss.rvnt"),
        (
            "physics_model.rvnt",
            "firmware-sim/models/zak110_physics.rvnt",
        ),
        (
            "hybrid_model.rvnt",
            "firmware-sim/models/zak110_hybrid.rvnt",
        ),
    ] {
        assert!(
            std::fs::read(out.join(made)).unwrap() == std::fs::read(ws.join(fixture)).unwrap(),
            "{fixture} is not what `rovnet demo` trains: copy {made} from a demo run"
        );
    }
    // The physics model: free-run mean FIT at least 95 in-family and 93
    // on the held-out survey; zak110's masses and damping of the driven
    // axes (surge, heave, yaw) within 3 %, the others within 10 % or not
    // identifiable, every interval covering the truth.
    let phys = get("physics");
    let pf = fits(phys, "free");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ph = mean_ho("physics");
    println!(
        "physics in-family {:.2} ({pf:?}), held-out {ph:.2}",
        mean(&pf)
    );
    assert!(mean(&pf) >= 95.0 && ph >= 93.0, "{} / {ph}", mean(&pf));
    let rep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("physics_model.json")).unwrap()).unwrap();
    for r in rep["physics"]["coefficients"].as_array().unwrap() {
        let i = r["index"].as_u64().unwrap() as usize;
        let dof = match i {
            0..6 => i,
            9..21 => (i - 9) % 6,
            _ => continue,
        };
        let (c, t) = (r["value"].as_f64().unwrap(), r["truth"].as_f64().unwrap());
        let limit = if [0, 2, 5].contains(&dof) { 0.03 } else { 0.10 };
        if r["identifiable"] == true {
            assert!((c - t).abs() <= limit * t, "{}: {c} against {t}", r["name"]);
            let (lo, hi) = (r["lo"].as_f64().unwrap(), r["hi"].as_f64().unwrap());
            assert!(lo <= t && t <= hi, "{}: [{lo}, {hi}] misses {t}", r["name"]);
        } else {
            assert!(limit > 0.03, "{}: a driven axis not identified", r["name"]);
        }
    }
    // The hybrid: the physics model's targets, and no worse than the
    // physics model on any output, in-family and held out (its residual
    // is kept only where it raised the validation FIT; on other data it
    // may cost a trace).
    let hyb = get("hybrid");
    let hf = fits(hyb, "free");
    let hho = |i: usize| -> (f64, f64) {
        let f = |label: &str| {
            json["heldout"]["models"]
                .as_array()
                .unwrap()
                .iter()
                .find(|m| m["label"] == label)
                .unwrap()["free"]["fit"][i]
                .as_f64()
                .unwrap()
        };
        (f("hybrid"), f("physics"))
    };
    println!(
        "hybrid in-family {:.2} ({hf:?}), held-out {:.2}",
        mean(&hf),
        mean_ho("hybrid")
    );
    assert!(mean(&hf) >= 95.0 && mean_ho("hybrid") >= 93.0);
    for i in 0..6 {
        let (h, p) = hho(i);
        assert!(
            hf[i] >= pf[i] - 0.05,
            "in-family output {i}: hybrid {} vs physics {}",
            hf[i],
            pf[i]
        );
        assert!(
            h >= p - 0.05,
            "held-out output {i}: hybrid {h} vs physics {p}"
        );
    }
    // Every trained model stays bounded for 30 min at zero and full ±
    // thrust, and under three random inputs.
    for m in [net, ss, phys, hyb] {
        let st = &m["stability"];
        assert_eq!(st["seconds"].as_f64(), Some(1800.0));
        let cases: Vec<&str> = st["cases"]
            .as_array()
            .unwrap()
            .iter()
            .map(|c| c["case"].as_str().unwrap())
            .collect();
        assert_eq!(
            cases,
            ["zero", "full+", "full-", "random 1", "random 2", "random 3"]
        );
        assert_eq!(st["bounded"], true, "{}: {st}", m["label"]);
    }
}
