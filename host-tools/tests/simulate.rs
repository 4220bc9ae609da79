//! `rovnet simulate` end to end: round trip, errors, no partial output.

use std::path::{Path, PathBuf};
use std::process::Command;

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn read(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

#[test]
fn replaying_a_generated_run_reproduces_its_states() {
    let d = tmp();
    let gen = d.path().join("gen.csv");
    let st = rovnet()
        .args([
            "simulate",
            "--excitation",
            "operator",
            "--duration",
            "120",
            "--seed",
            "3",
        ])
        .args(["--current-gm", "0.2,45,0.05,20,60", "--out"])
        .arg(&gen)
        .status()
        .unwrap();
    assert!(st.success());
    let rep = d.path().join("rep.csv");
    let st = rovnet()
        .args(["simulate", "--inputs"])
        .arg(&gen)
        .arg("--out")
        .arg(&rep)
        .status()
        .unwrap();
    assert!(st.success());
    let (h1, a) = read(&gen);
    let (h2, b) = read(&rep);
    assert_eq!(h1, h2);
    assert_eq!(a.len(), 1201);
    assert_eq!(a, b, "replay must give the same states");
    // The vehicle actually moved and the current varied.
    let u = h1.iter().position(|c| c == "u").unwrap();
    assert!(a.iter().any(|r| r[u].abs() > 0.3));
    let cn = h1.iter().position(|c| c == "current_n").unwrap();
    assert!(a.iter().any(|r| (r[cn] - a[0][cn]).abs() > 1e-3));
}

#[test]
fn same_seed_same_bytes_and_noise_only_touches_states() {
    let d = tmp();
    let run = |name: &str, extra: &[&str]| -> PathBuf {
        let p = d.path().join(name);
        let st = rovnet()
            .args([
                "simulate",
                "--excitation",
                "multisine",
                "--duration",
                "30",
                "--seed",
                "9",
                "--current",
                "0.3,90",
            ])
            .args(extra)
            .arg("--out")
            .arg(&p)
            .status()
            .unwrap();
        assert!(st.success());
        p
    };
    let a = run("a.csv", &[]);
    let b = run("b.csv", &[]);
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let n = run("n.csv", &["--noise", "1"]);
    let (_, ra) = read(&a);
    let (_, rn) = read(&n);
    for (x, y) in ra.iter().zip(&rn) {
        assert_eq!(x[..7], y[..7], "t and tau untouched");
        assert_eq!(x[19..], y[19..], "current untouched");
    }
    assert!(ra.iter().zip(&rn).any(|(x, y)| x[7] != y[7]));
}

fn expect_failure(args: &[&str], out: &Path, want: &[&str]) {
    let o = rovnet().args(args).arg("--out").arg(out).output().unwrap();
    assert!(!o.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "one-line error, got: {err}");
    for w in want {
        assert!(err.contains(w), "error {err:?} should contain {w:?}");
    }
    assert!(!out.exists(), "no output file on error");
    // No stray temporary file either.
    let dir = out.parent().unwrap();
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().into_string().unwrap();
        assert!(!name.ends_with(".tmp"), "left {name}");
    }
}

#[test]
fn bad_vehicle_files_are_one_line_errors_naming_file_line_and_field() {
    let d = tmp();
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../vehicles/zak110.toml"
    ))
    .unwrap();
    let cases: [(&str, String, &[&str]); 4] = [
        (
            "missing.toml",
            good.replace("volume = 0.10946", ""),
            &["missing field `volume`"],
        ),
        (
            "unknown.toml",
            good.replace("g = 9.81", "g = 9.81\ndepth = 3"),
            &["unknown field `depth`", ":10:"],
        ),
        (
            "negative.toml",
            good.replace(
                "quadratic_damping = [250.381",
                "quadratic_damping = [-250.381",
            ),
            &["hydrodynamics.quadratic_damping[0]", ">= 0", ":22:"],
        ),
        (
            "nan.toml",
            good.replace("mass = 110.0", "mass = nan"),
            &["rigid_body.mass", "finite", ":12:"],
        ),
    ];
    for (name, text, want) in cases {
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        let mut w = vec![name];
        w.extend_from_slice(want);
        let out = d.path().join(format!("{name}.csv"));
        expect_failure(
            &[
                "simulate",
                "--vehicle",
                p.to_str().unwrap(),
                "--duration",
                "5",
            ],
            &out,
            &w,
        );
    }
}

#[test]
fn bad_input_csvs_are_one_line_errors_naming_file_line_and_column() {
    let d = tmp();
    let header = "t,tau_x,tau_y,tau_z,tau_k,tau_m,tau_n\n";
    let good = "0,0,0,0,0,0,0\n0.1,100,0,0,0,0,0\n";
    let cases: [(&str, String, &[&str]); 4] = [
        (
            "short.csv",
            format!("{header}{good}0.2,100,0\n"),
            &[":4:", "column `tau_z`", "missing"],
        ),
        (
            "nan.csv",
            format!("{header}{good}0.2,100,0,NaN,0,0,0\n"),
            &[":4:", "column `tau_z`", "finite"],
        ),
        (
            "time.csv",
            format!("{header}{good}0.05,100,0,0,0,0,0\n"),
            &[":4:", "column `t`", "does not increase"],
        ),
        (
            "text.csv",
            format!("{header}{good}0.2,fast,0,0,0,0,0\n"),
            &[":4:", "column `tau_x`", "not a number"],
        ),
    ];
    for (name, text, want) in cases {
        let p = d.path().join(name);
        std::fs::write(&p, text).unwrap();
        let mut w = vec![name];
        w.extend_from_slice(want);
        let out = d.path().join(format!("{name}.out.csv"));
        expect_failure(&["simulate", "--inputs", p.to_str().unwrap()], &out, &w);
    }
}

#[test]
fn replay_sub_steps_irregular_intervals() {
    // Intervals of 0.1 s and 0.25 s with --dt 0.01 → 10 and 25 RK4 steps;
    // the state at each row must match a direct run with the same steps.
    let d = tmp();
    let p = d.path().join("in.csv");
    std::fs::write(
        &p,
        "t,tau_x,tau_z,tau_n\n0,460,0,0\n0.1,460,100,0\n0.35,0,100,50\n1.0,0,0,0\n",
    )
    .unwrap();
    let out = d.path().join("out.csv");
    assert!(rovnet()
        .args(["simulate", "--inputs"])
        .arg(&p)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap()
        .success());
    let (h, rows) = read(&out);
    let v = dynamics::Vehicle::new(dynamics::ZAK110).unwrap();
    let mut s = dynamics::State::default();
    let segs = [
        ([460.0, 0.0, 0.0, 0.0, 0.0, 0.0], 0.1, 10),
        ([460.0, 0.0, 100.0, 0.0, 0.0, 0.0], 0.25, 25),
        ([0.0, 0.0, 100.0, 0.0, 0.0, 50.0], 0.65, 65),
    ];
    let ui = h.iter().position(|c| c == "u").unwrap();
    for (k, (tau, span, n)) in segs.iter().enumerate() {
        for _ in 0..*n {
            s = dynamics::rk4_step(&v, &s, tau, &[0.0; 3], &[0.0; 3], span / *n as f64).unwrap();
        }
        for j in 0..6 {
            assert!((rows[k + 1][ui + j] - s.nu[j]).abs() < 1e-12);
        }
    }
}

/// `rovnet simulate --out PATH` for `PATH` that is not a regular file.
#[cfg(unix)]
#[test]
fn an_output_that_is_a_fifo_or_symlink_is_written_through_never_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let d = tmp();
    let sim = |out: &Path| {
        rovnet()
            .args(["simulate", "--duration", "5", "--out"])
            .arg(out)
            .output()
            .unwrap()
    };
    // A FIFO (as a device would be): written through to its reader.
    let fifo = d.path().join("pipe");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap())
    };
    let o = sim(&fifo);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got = reader.join().unwrap();
    assert!(got.starts_with(b"t,"), "the reader got the CSV");
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    // A symlink: the link stays, its target gets the file.
    let target = d.path().join("target.csv");
    std::fs::write(&target, "old").unwrap();
    let link = d.path().join("link.csv");
    std::os::unix::fs::symlink(&target, &link).unwrap();
    let o = sim(&link);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(&target).unwrap().starts_with("t,"));
    // A directory is an error that says so; nothing is left behind.
    let o = sim(d.path());
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("is a directory"));
    for e in std::fs::read_dir(d.path()).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!n.ends_with(".tmp"), "left behind: {n}");
    }
}

/// SIGTERM in the middle of writing a large output leaves no temporary
/// file behind.
#[cfg(unix)]
#[test]
fn sigterm_leaves_no_temporary_file() {
    let d = tmp();
    let out = d.path().join("big.csv");
    let mut child = rovnet()
        .args(["simulate", "--duration", "100000", "--out"])
        .arg(&out)
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the temporary file exists (the simulation is done and the
    // write has begun), then terminate.
    let t0 = std::time::Instant::now();
    let tmp_exists = || {
        std::fs::read_dir(d.path())
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    };
    while !tmp_exists() && t0.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(tmp_exists(), "the write never began");
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130));
    assert!(!tmp_exists(), "a temporary file was left behind");
    assert!(!out.exists(), "no partial output");
}

#[test]
fn negative_numbers_need_no_equals_sign_and_huge_runs_are_refused_up_front() {
    let d = tmp();
    let out = d.path().join("x.csv");
    // A negative value reaches the validation (not clap's "unexpected argument").
    let o = rovnet()
        .args(["simulate", "--dt", "-1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--dt must be"), "{err}");
    let o = rovnet()
        .args([
            "simulate",
            "--duration",
            "5",
            "--initial",
            "-1,0,0,0,0,0,0,0,0,0,0,0",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // 1e12 s would need 1e13 rows: an error naming the limit, at once.
    let t0 = std::time::Instant::now();
    let o = rovnet()
        .args(["simulate", "--duration", "1e12", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("the limit is 2e7 rows"), "{err}");
    assert!(t0.elapsed().as_secs() < 5);
    let o = rovnet()
        .args(["simulate", "--duration", "10", "--log-dt", "1e9", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&o.stderr).contains("one row"));
}
