//! `rovnet-sim` as a user runs it: a model that cannot fly is an error
//! unless the user asks to run without model aiding.

use std::path::Path;
use std::process::Command;

fn sim() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet-sim"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn scenario() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/descent.toml")
}

#[test]
fn a_corrupt_or_empty_model_is_an_error_unless_allowed() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    let good =
        std::fs::read(Path::new(env!("CARGO_MANIFEST_DIR")).join("models/zak110.rvnt")).unwrap();
    let mut bad = good.clone();
    bad[200] ^= 1;
    for (name, bytes) in [("corrupt.rvnt", bad), ("empty.rvnt", vec![])] {
        let p = d.join(name);
        std::fs::write(&p, &bytes).unwrap();
        let o = sim()
            .arg(scenario())
            .arg("--model")
            .arg(&p)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{name}: {err}");
        assert!(
            err.contains(name) && err.contains("--allow-no-model"),
            "{name}: {err}"
        );
        let o = sim()
            .arg(scenario())
            .arg("--model")
            .arg(&p)
            .arg("--allow-no-model")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{name}: {err}");
        assert!(err.contains("without model aiding"), "{err}");
    }
    // A valid model file for other signals is refused by name.
    let info = dynnet::model::write::ModelInfo::named(0.1, &["tau_y"], &["v"]);
    let shape = dynnet::StateSpaceShape {
        nx: 1,
        nu: 1,
        h: 1,
        h2: 0,
        n_out: 1,
        activation: dynnet::Activation::Tanh,
        linear: false,
    };
    let other = dynnet::model::write::state_space_to_bytes(
        shape,
        &vec![0.5; shape.param_count()],
        &dynnet::model::write::ModelInfo {
            states: vec!["v".into()],
            ..info
        },
    )
    .unwrap();
    let p = d.join("other.rvnt");
    std::fs::write(&p, other).unwrap();
    let o = sim()
        .arg(scenario())
        .arg("--model")
        .arg(&p)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("maps tau_y to v"), "{err}");
}
