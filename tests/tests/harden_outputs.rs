//! Hardening rules, "never lose the user's files": no output is an input or
//! another output, a failed run leaves the earlier outputs as they were,
//! descriptors are written through, concurrent runs never mix their
//! files. One test per rule (`rowNN_…`, NN the rule's number).

use rovnet_tests::{output_within, rovnet, rovnet_sim, simulated, workspace};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A tiny, fast training of the paper's network on `data`.
fn train(data: &Path, out: &Path) -> Command {
    let mut c = rovnet();
    c.args(["train", "--iters", "2", "--hidden", "2", "--data"])
        .arg(data)
        .arg("--out")
        .arg(out);
    c
}

/// The names in `dir`, sorted (a staged file left behind would show).
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Every file under `dir` with its bytes.
fn tree(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut v = vec![];
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            v.extend(tree(&p));
        } else {
            v.push((p.clone(), read(&p)));
        }
    }
    v.sort();
    v
}

fn zak110(dir: &Path) -> PathBuf {
    let m = dir.join("m.rvnt");
    std::fs::copy(workspace().join("firmware-sim/models/zak110.rvnt"), &m).unwrap();
    m
}

#[test]
fn row01_an_output_that_is_a_training_input_under_any_name_is_refused_before_training() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 60, 1);
    let v = simulated(d, "v.csv", 30, 2);
    let link = d.join("link.csv");
    std::os::unix::fs::symlink("a.csv", &link).unwrap();
    let hard = d.join("hard.csv");
    std::fs::hard_link(&v, &hard).unwrap();
    std::fs::create_dir(d.join("sub")).unwrap();
    let dotted = d.join("sub/../a.csv");
    let (a0, v0) = (read(&a), read(&v));
    for (flag, path, input) in [
        ("--out", &a, "--data"),
        ("--report", &a, "--data"),
        ("--checkpoint", &a, "--data"),
        ("--out", &v, "--val"),
        ("--report", &link, "--data"),
        ("--checkpoint", &hard, "--val"),
        ("--out", &dotted, "--data"),
    ] {
        let mut c = rovnet();
        c.args(["train", "--iters", "2", "--hidden", "2", "--data"])
            .arg(&a)
            .arg("--val")
            .arg(&v);
        if flag == "--out" {
            c.arg("--out").arg(path);
        } else {
            c.arg("--out").arg(d.join("m.rvnt")).arg(flag).arg(path);
        }
        let o = c.output().unwrap();
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{flag} {}: {e}", path.display());
        assert!(
            e.contains(flag) && e.contains(input) && e.contains("same file"),
            "{flag} {}: {e}",
            path.display()
        );
        assert!(!e.contains("BFGS"), "it trained first: {e}");
        assert_eq!(read(&a), a0, "{flag}: the training data was replaced");
        assert_eq!(read(&v), v0, "{flag}: the validation data was replaced");
        assert!(!d.join("m.rvnt").exists());
    }
}

#[test]
fn row02_the_model_and_its_report_may_not_be_the_same_file() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 60, 1);
    let x = d.join("x.rvnt");
    let o = train(&a, &x).arg("--report").arg(&x).output().unwrap();
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("--out") && e.contains("--report"), "{e}");
    assert!(!x.exists(), "something was written to x.rvnt");
    // An earlier model and a hard link to it as the report.
    assert!(train(&a, &x).output().unwrap().status.success());
    let x0 = read(&x);
    let h = d.join("h.json");
    std::fs::hard_link(&x, &h).unwrap();
    let o = train(&a, &x).arg("--report").arg(&h).output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert_eq!(read(&x), x0);
}

#[test]
fn row03_an_evaluation_report_may_not_replace_its_data_or_model() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let m = zak110(d);
    let b = simulated(d, "b.csv", 30, 3);
    let (m0, b0) = (read(&m), read(&b));
    for (report, input) in [(&b, "--data"), (&m, "--model")] {
        let o = rovnet()
            .args(["evaluate", "--model"])
            .arg(&m)
            .arg("--data")
            .arg(&b)
            .arg("--report")
            .arg(report)
            .output()
            .unwrap();
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("--report") && e.contains(input), "{e}");
        assert_eq!(read(&b), b0);
        assert_eq!(read(&m), m0);
    }
}

#[test]
fn row04_the_simulators_log_may_not_replace_its_scenario_or_model() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let m = zak110(d);
    let s = d.join("s.toml");
    std::fs::copy(workspace().join("firmware-sim/scenarios/descent.toml"), &s).unwrap();
    let (m0, s0) = (read(&m), read(&s));
    for (log, input) in [(&s, "scenario"), (&m, "--model")] {
        let o = rovnet_sim()
            .arg(&s)
            .arg("--model")
            .arg(&m)
            .arg("--log")
            .arg(log)
            .output()
            .unwrap();
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("--log") && e.contains(input), "{e}");
        assert_eq!(read(&s), s0);
        assert_eq!(read(&m), m0);
    }
}

#[test]
fn row05_dev_stdout_is_written_through_the_descriptor_appending_after_redirection() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let app = d.join("app.txt");
    std::fs::write(&app, "KEEP\n").unwrap();
    for name in ["/dev/stdout", "/dev/fd/1", "-"] {
        let f = std::fs::OpenOptions::new().append(true).open(&app).unwrap();
        let o = rovnet()
            .args(["simulate", "--duration", "5", "--out", name])
            .stdout(f)
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", err(&o));
    }
    let text = String::from_utf8(read(&app)).unwrap();
    assert!(
        text.starts_with("KEEP\nt,tau_x"),
        "{}",
        &text[..40.min(text.len())]
    );
    assert_eq!(text.matches("t,tau_x").count(), 3, "three logs appended");
    assert_eq!(names(d), ["app.txt"]);
    // Standard output a pipe.
    let o = rovnet()
        .args(["simulate", "--duration", "5", "--out", "/dev/stdout"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("t,tau_x"));
}

#[test]
fn row06_a_failed_training_keeps_the_earlier_model_also_through_a_symlink() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 60, 1);
    let keep = d.join("keep.rvnt");
    assert!(train(&a, &keep).output().unwrap().status.success());
    let (k0, j0) = (read(&keep), read(&d.join("keep.json")));
    let link = d.join("link.rvnt");
    std::os::unix::fs::symlink("keep.rvnt", &link).unwrap();
    for out in [&keep, &link] {
        let o = train(&a, out)
            .args(["--seed", "7", "--report", "/dev/full"])
            .output()
            .unwrap();
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains("/dev/full"), "{e}");
        assert!(!e.contains("removed"), "{e}");
        assert_eq!(
            read(&keep),
            k0,
            "{}: the earlier model was changed",
            out.display()
        );
        assert_eq!(read(&d.join("keep.json")), j0);
    }
    assert!(std::fs::symlink_metadata(&link)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(names(d), ["a.csv", "keep.json", "keep.rvnt", "link.rvnt"]);
}

#[test]
fn row07_a_failed_evaluation_keeps_the_earlier_figures() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let m = zak110(d);
    let b = simulated(d, "b.csv", 30, 3);
    let c = simulated(d, "c.csv", 40, 4);
    let figs = d.join("figs");
    let eval = |data: &Path, report: &str| {
        rovnet()
            .args(["evaluate", "--model"])
            .arg(&m)
            .arg("--data")
            .arg(data)
            .arg("--plots")
            .arg(&figs)
            .args(["--report", report])
            .output()
            .unwrap()
    };
    let r = d.join("r.html");
    let o = eval(&b, r.to_str().unwrap());
    assert!(o.status.success(), "{}", err(&o));
    let before = tree(&figs);
    assert!(before.len() >= 8, "{} figures", before.len());
    let o = eval(&c, "/dev/full");
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert_eq!(tree(&figs), before, "the earlier figures were changed");
    assert!(r.exists());
}

#[test]
fn row19_two_trainings_at_once_never_leave_a_model_and_a_report_of_different_runs() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 30, 1);
    let m = d.join("m.rvnt");
    for k in 0..30 {
        let kids: Vec<_> = ["1", "2"]
            .iter()
            .map(|seed| {
                train(&a, &m)
                    .args(["--seed", seed])
                    .stdout(std::process::Stdio::null())
                    .stderr(std::process::Stdio::null())
                    .spawn()
                    .unwrap()
            })
            .collect();
        for mut c in kids {
            assert!(c.wait().unwrap().success());
        }
        let bytes = read(&m);
        let report: serde_json::Value = serde_json::from_slice(&read(&d.join("m.json"))).unwrap();
        let notes: serde_json::Value =
            serde_json::from_str(dynnet::HostModel::load(&bytes).unwrap().meta().notes).unwrap();
        assert_eq!(
            notes["seed"], report["training"]["seed"],
            "try {k}: the model of one run, the report of the other"
        );
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&bytes);
        assert_eq!(report["model"]["crc32"], format!("{crc:08x}"), "try {k}");
    }
    assert_eq!(names(d), ["a.csv", "m.json", "m.rvnt"]);
}

#[test]
fn row21_a_model_written_to_a_device_makes_no_report_file_beside_it() {
    let t = tempfile::tempdir().unwrap();
    let a = simulated(t.path(), "a.csv", 30, 1);
    let stray = Path::new("/dev/null.json");
    let existed = stray.exists();
    let o = output_within(&mut train(&a, Path::new("/dev/null")), 120).unwrap();
    let created = !existed && stray.exists();
    if created {
        std::fs::remove_file(stray).ok();
    }
    let e = err(&o);
    assert!(o.status.success(), "{e}");
    assert!(!created, "a regular file /dev/null.json was created");
    assert!(e.contains("no training report"), "{e}");
}

#[test]
fn row22_figure_links_of_names_that_are_not_utf8_point_at_the_figures() {
    use std::os::unix::ffi::OsStrExt;
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let m = zak110(d);
    let b = simulated(d, "b.csv", 30, 3);
    let figs = d.join(std::ffi::OsStr::from_bytes(b"p\xffd"));
    let report = d.join(std::ffi::OsStr::from_bytes(b"r\xff.html"));
    let o = rovnet()
        .args(["evaluate", "--model"])
        .arg(&m)
        .arg("--data")
        .arg(&b)
        .arg("--plots")
        .arg(&figs)
        .arg("--report")
        .arg(&report)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    let html = String::from_utf8(read(&report)).unwrap();
    let links: Vec<&str> = html
        .split("src=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    assert!(links.len() >= 4, "{links:?}");
    for l in links {
        // Percent-decoded to bytes, relative to the report's folder.
        let mut bytes = vec![];
        let raw = l.as_bytes();
        let mut i = 0;
        while i < raw.len() {
            if raw[i] == b'%' {
                bytes.push(u8::from_str_radix(&l[i + 1..i + 3], 16).unwrap());
                i += 3;
            } else {
                bytes.push(raw[i]);
                i += 1;
            }
        }
        let p = d.join(std::ffi::OsStr::from_bytes(&bytes));
        assert!(p.is_file(), "{l} does not lead to a figure");
    }
}
