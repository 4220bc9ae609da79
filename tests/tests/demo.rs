//! `rovnet demo --quick` end to end, and `rovnet train` on its data.

use rovnet_tests::{interrupt_when_training, rovnet, workspace};

#[test]
fn demo_quick_produces_model_report_and_data() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let o = rovnet()
        .args(["demo", "--quick", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("| u |") && stdout.contains("model.rvnt"),
        "{stdout}"
    );
    // The model file is one the controller loads.
    let bytes = std::fs::read(out.join("model.rvnt")).unwrap();
    let m = dynnet::load::<2, 16, 160, 1>(&bytes).expect("reference-capacity model");
    assert!(m.meta.outputs_are(&["u", "v", "w", "p", "q", "r"]));
    assert!(m.meta.inputs_are(&["tau_x", "tau_z", "tau_n"]));
    // Typed metadata: units by name, training ranges, the current mode.
    let units: Vec<&str> = m.meta.inputs.iter().map(|c| c.unit).collect();
    assert_eq!(units, ["N", "N", "N·m"]);
    assert_eq!(m.meta.outputs.get(0).unwrap().unit, "m/s");
    assert_eq!(m.meta.outputs.get(5).unwrap().unit, "rad/s");
    assert!(m
        .meta
        .inputs
        .iter()
        .all(|c| c.range.is_some_and(|[lo, hi]| lo < hi)));
    assert_eq!(m.meta.current, dynnet::CurrentUse::Relative);
    let ss_bytes = std::fs::read(out.join("ss_model.rvnt")).unwrap();
    let ss = dynnet::McuModel::load(&ss_bytes).expect("the state-space model loads on the MCU");
    let states: Vec<&str> = ss.meta().states.iter().collect();
    assert_eq!(states, ["u", "v", "w", "p", "q", "r", "phi", "theta"]);
    let report = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(report.contains("<td>r</td>"));
    assert!(
        report.contains("Firmware in the loop") && report.contains("hold-last"),
        "sim summary in the report"
    );
    assert!(out.join("sim_lawnmower.csv").exists() && out.join("sim_lawnmower_ss.csv").exists());
    // The physics model: its model file, the vehicle file it identified,
    // the coefficient table beside zak110's, its flight in the loop.
    let phys = std::fs::read(out.join("physics_model.rvnt")).unwrap();
    assert_eq!(
        dynnet::McuModel::load(&phys).unwrap().kind_name(),
        "physics"
    );
    assert!(
        out.join("physics_vehicle.toml").exists() && out.join("sim_lawnmower_physics.csv").exists()
    );
    // Its header names the data where the demo left it, not the staging
    // directory the run wrote into before committing.
    for v in ["physics_vehicle.toml", "hybrid_vehicle.toml"] {
        let text = std::fs::read_to_string(out.join(v)).unwrap();
        let first = text.lines().next().unwrap_or_default();
        let data = out.join("data").join("train_operator.csv");
        assert!(
            first.starts_with("# Identified by rovnet demo from ")
                && first.contains(&data.display().to_string())
                && !first.contains(".rovnet-"),
            "{v}: {first}"
        );
    }
    assert!(
        report.contains("Identified coefficients") && report.contains("<td>M11</td>"),
        "the coefficient table"
    );
    // The hybrid: its model file (the hybrid, or the physics model alone
    // when the residual improves no output), its training report with both
    // parts' scores and the mask, its flight in the loop.
    let hyb = std::fs::read(out.join("hybrid_model.rvnt")).unwrap();
    let rep: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("hybrid_model.json")).unwrap()).unwrap();
    let h = &rep["hybrid"];
    let kind = dynnet::McuModel::load(&hyb).unwrap().kind_name();
    assert_eq!(kind == "hybrid", h["kept"] == true, "{kind}: {h}");
    assert_eq!(h["mask"].as_array().unwrap().len(), 6);
    assert_eq!(h["physics_fit"].as_array().unwrap().len(), 6);
    assert!(out.join("sim_lawnmower_hybrid.csv").exists());
    // Every figure exists, is a valid, non-trivial PNG/SVG, and the report
    // shows each PNG: the paper's figures once per test file (and for the
    // held-out file), the training curve, the horizon curve and the
    // data-sufficiency curve once.
    let mut figs = vec![];
    for dir in ["test_operator/", "test_multisine/", "heldout/"] {
        for fig in [
            "fig7_trajectory",
            "fig8_control",
            "fig9_linear_velocities",
            "fig10_angular_velocities",
        ] {
            figs.push(format!("{dir}{fig}"));
        }
    }
    figs.extend(
        [
            "fig11_mse",
            "fig12_horizons",
            "fig13_data_sufficiency",
            "heldout/fig12_horizons",
        ]
        .map(String::from),
    );
    for fig in &figs {
        let png = std::fs::read(out.join("figures").join(format!("{fig}.png"))).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{fig}.png signature");
        let (w, h) = (
            u32::from_be_bytes(png[16..20].try_into().unwrap()),
            u32::from_be_bytes(png[20..24].try_into().unwrap()),
        );
        assert_eq!((w, h), (1000, 750));
        assert!(
            png.len() > 20_000,
            "{fig}.png looks empty ({} bytes)",
            png.len()
        );
        let svg = std::fs::read_to_string(out.join("figures").join(format!("{fig}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<polyline"),
            "{fig}.svg has no series"
        );
        assert!(
            report.contains(&format!("figures/{fig}.png")),
            "report misses {fig}"
        );
    }
    let svg9 =
        std::fs::read_to_string(out.join("figures/test_operator/fig9_linear_velocities.svg"))
            .unwrap();
    assert!(svg9.contains("test_operator.csv"), "titled with its file");
    assert!(svg9.contains("network") && svg9.contains("measured"));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("report.json")).unwrap()).unwrap();
    let models = json["test"]["models"].as_array().unwrap();
    let labels: Vec<&str> = models
        .iter()
        .map(|m| m["label"].as_str().unwrap())
        .collect();
    assert_eq!(
        labels,
        ["network", "statespace", "physics", "hybrid", "ARX"]
    );
    let fits = models[0]["free"]["fit"].as_array().unwrap();
    assert_eq!(fits.len(), 6);
    for m in models {
        let h: Vec<f64> = m["horizon"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h["seconds"].as_f64().unwrap())
            .collect();
        assert_eq!(h, [10.0, 60.0]);
    }
    assert!(svg9.contains("statespace"), "both models in Fig. 9");
    assert!(out.join("ss_model.rvnt").exists() && out.join("ss_model.json").exists());
    assert!(report.contains("statespace 60 s") && report.contains("30-min runs at 0"));
    // The held-out column, the data-sufficiency check and the horizon
    // curve, with header cells and captions.
    assert!(
        report.contains("<th>network held-out</th>"),
        "held-out column"
    );
    assert!(report.contains("Is the training data enough?") && report.contains("Fig. 13"));
    assert!(report.contains("Fig. 12") && report.contains("<caption>"));
    // Links relative to the report's folder (it can be moved whole).
    assert!(!report.contains("src=\"/") && report.contains("src=\"figures/test_operator/"));
    let ho = json["heldout"]["models"].as_array().unwrap();
    assert_eq!(ho.len(), 5);
    assert_eq!(
        json["heldout"]["models"][0]["per_file"]
            .as_array()
            .unwrap()
            .len(),
        1
    );
    assert_eq!(
        json["test"]["models"][0]["per_file"]
            .as_array()
            .unwrap()
            .len(),
        2
    );
    let curve = json["test"]["models"][1]["curve"].as_array().unwrap();
    assert!(
        curve.len() >= 3 && curve.last().unwrap()["seconds"].is_null(),
        "{curve:?}"
    );
    assert!(
        json["test"]["models"][0]["horizon"][0]["windows"]
            .as_array()
            .unwrap()
            .len()
            > 10
    );
    let suff = json["sufficiency"].as_array().unwrap();
    assert_eq!(suff.len(), 4);
    for c in suff {
        assert_eq!(c["points"].as_array().unwrap().len(), 3);
        assert!(c["sentence"].as_str().unwrap().len() > 40);
    }
    // Even the quick run learns surge: the cost fell.
    let cost = json["training"]["network"]["cost"].as_array().unwrap();
    assert!(cost.last().unwrap().as_f64().unwrap() < 0.8 * cost[0].as_f64().unwrap());
    assert!(fits[0].as_f64().unwrap() > 30.0, "surge FIT {fits:?}");

    // `rovnet train` on the demo's data, and its errors.
    let model = d.path().join("m.rvnt");
    let o = rovnet()
        .args(["train", "--iters", "5", "--hidden", "4", "--data"])
        .arg(out.join("data/train_operator.csv"))
        .arg("--val")
        .arg(out.join("data/val_operator.csv"))
        .arg("--out")
        .arg(&model)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dynnet::load::<2, 16, 160, 1>(&std::fs::read(&model).unwrap()).is_ok());
    assert!(model.with_extension("json").exists());

    let bad = d.path().join("bad.csv");
    std::fs::write(&bad, "t,tau_x,tau_z,u\n0,1,2,3\n0.1,1,2,3\n").unwrap();
    let o = rovnet()
        .args(["train", "--inputs", "tau_x,tau_z,tau_n", "--data"])
        .arg(&bad)
        .arg("--out")
        .arg(d.path().join("x.rvnt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("bad.csv") && err.contains("missing column(s) tau_n, v, w, p, q, r"),
        "{err}"
    );
    assert!(!d.path().join("x.rvnt").exists());

    let o = rovnet()
        .args(["train", "--hidden", "200", "--data"])
        .arg(out.join("data/val_operator.csv"))
        .arg("--out")
        .arg(d.path().join("y.rvnt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("200 is not in 1..=64"));

    let o = rovnet()
        .args(["train", "--data"])
        .arg(out.join("data/val_operator.csv"))
        .arg("--out")
        .arg(d.path().join("no/such/dir/z.rvnt"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("does not exist"));
}

/// SIGINT to the demo once its stderr shows a training iteration.
#[test]
fn a_stopped_demo_says_so_exits_130_and_writes_no_report() {
    let d = tempfile::tempdir().unwrap();
    let out = d.path().join("demo");
    let child = rovnet()
        .args(["demo", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (status, text) = interrupt_when_training(child);
    assert_eq!(status.code(), Some(130), "{text}");
    assert!(
        text.contains("the demo stopped") && text.contains("no report"),
        "{text}"
    );
    assert!(
        !out.join("report.html").exists(),
        "a report claims a result"
    );
}

#[test]
fn evaluate_checks_its_outputs_before_any_work() {
    let d = tempfile::tempdir().unwrap();
    let model = workspace().join("firmware-sim/models/zak110.rvnt");
    let data = d.path().join("x.csv");
    let o = rovnet()
        .args(["simulate", "--duration", "30", "--out"])
        .arg(&data)
        .output()
        .unwrap();
    assert!(o.status.success());
    let figs = d.path().join("figs");
    let o = rovnet()
        .args(["evaluate", "--model"])
        .arg(&model)
        .arg("--data")
        .arg(&data)
        .arg("--plots")
        .arg(&figs)
        .args(["--report", "/proc/r.html"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("cannot write /proc/r.html"), "{err}");
    let drawn = std::fs::read_dir(&figs).map(|r| r.count()).unwrap_or(0);
    assert_eq!(
        drawn, 0,
        "figures were drawn before the report path was checked"
    );
}
