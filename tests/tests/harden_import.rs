//! The hardening rules for `rovnet import`: the logs are inputs
//! that no output may be under any name, `--out` and `--dump` are
//! committed together once every log is imported (a failure leaves the
//! earlier files as they were, a `--dump` directory keeps what else it
//! holds), `--out -` is standard output, and a log larger than the limit
//! is refused before it is read.

use rovnet_tests::{rovnet, workspace};
use std::path::{Path, PathBuf};
use std::process::Output;

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The public telemetry log's excerpt, copied into `dir` as `name`.
fn tlog(dir: &Path, name: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::copy(
        workspace().join("host-tools/tests/fixtures/ardusub/small_excerpt.tlog"),
        &p,
    )
    .unwrap();
    p
}

/// Its first 60,000 bytes, which end before the vehicle is armed: an
/// import that fails after the log is read.
fn disarmed(dir: &Path) -> PathBuf {
    let p = dir.join("disarmed.tlog");
    std::fs::write(&p, &read(&tlog(dir, "whole.tlog"))[..60_000]).unwrap();
    p
}

fn import(args: &[&Path]) -> Output {
    let mut c = rovnet();
    c.arg("import");
    for a in args {
        c.arg(a);
    }
    c.output().unwrap()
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

#[test]
fn an_output_that_is_the_log_under_any_name_is_refused_naming_both_and_the_log_kept() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let x = tlog(d, "x.tlog");
    let link = d.join("link.tlog");
    std::os::unix::fs::symlink("x.tlog", &link).unwrap();
    let hard = d.join("hard.tlog");
    std::fs::hard_link(&x, &hard).unwrap();
    std::fs::create_dir(d.join("sub")).unwrap();
    let dotted = d.join("sub/../x.tlog");
    let x0 = read(&x);
    let before = names(d);
    for out in [&x, &link, &hard, &dotted] {
        let o = import(&[&x, Path::new("--out"), out]);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{}: {e}", out.display());
        assert!(
            e.contains("--out") && e.contains("LOG") && e.contains("same file"),
            "{}: {e}",
            out.display()
        );
        assert!(!e.contains("armed"), "it read the log first: {e}");
        assert_eq!(read(&x), x0, "{}: the log was replaced", out.display());
        assert_eq!(names(d), before);
    }
    // A bag directory's file, and the directory as --dump.
    let bag = d.join("bag");
    std::fs::create_dir(&bag).unwrap();
    std::fs::copy(
        workspace().join("host-tools/tests/fixtures/bags/tank_mcap/tank_mcap.mcap"),
        bag.join("tank.mcap"),
    )
    .unwrap();
    let b0 = read(&bag.join("tank.mcap"));
    let csv = d.join("bag.csv");
    for args in [
        vec![bag.as_path(), Path::new("--out"), &bag.join("tank.mcap")],
        vec![
            bag.as_path(),
            Path::new("--out"),
            &csv,
            Path::new("--dump"),
            &bag,
        ],
    ] {
        let o = import(&args);
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(e.contains("LOG") && e.contains("same file"), "{e}");
        assert_eq!(read(&bag.join("tank.mcap")), b0);
        assert_eq!(names(&bag), ["tank.mcap"]);
        assert!(!csv.exists());
    }
    // --out and --dump the same path.
    let o = import(&[&x, Path::new("--out"), &csv, Path::new("--dump"), &csv]);
    let e = err(&o);
    assert!(
        o.status.code() == Some(1) && e.contains("--out") && e.contains("--dump"),
        "{e}"
    );
    assert!(!csv.exists());
}

/// `train --data BAGDIR` and `evaluate --data BAGDIR` read the bag file
/// inside the directory: an output naming that file is refused before any
/// work, naming both flags, and the bag is kept.
#[test]
fn an_output_that_is_the_bag_file_of_a_data_directory_is_refused() {
    let t = tempfile::tempdir().unwrap();
    let bag = t.path().join("bag");
    std::fs::create_dir(&bag).unwrap();
    let file = bag.join("tank.mcap");
    std::fs::copy(
        workspace().join("host-tools/tests/fixtures/bags/tank_mcap/tank_mcap.mcap"),
        &file,
    )
    .unwrap();
    let b0 = read(&file);
    let model = t.path().join("m.rvnt");
    let runs: [(&str, Vec<&std::ffi::OsStr>); 3] = [
        (
            "--out",
            vec![
                "train".as_ref(),
                "--data".as_ref(),
                bag.as_os_str(),
                "--out".as_ref(),
                file.as_os_str(),
            ],
        ),
        (
            "--report",
            vec![
                "train".as_ref(),
                "--data".as_ref(),
                bag.as_os_str(),
                "--out".as_ref(),
                model.as_os_str(),
                "--report".as_ref(),
                file.as_os_str(),
            ],
        ),
        (
            "--report",
            vec![
                "evaluate".as_ref(),
                "--model".as_ref(),
                model.as_os_str(),
                "--data".as_ref(),
                bag.as_os_str(),
                "--report".as_ref(),
                file.as_os_str(),
            ],
        ),
    ];
    for (flag, args) in runs {
        let o = rovnet().args(&args).output().unwrap();
        let e = err(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {e}");
        assert!(
            e.contains(flag) && e.contains("--data") && e.contains("same file"),
            "{args:?}: {e}"
        );
        assert_eq!(read(&file), b0, "{args:?}: the bag was replaced");
        assert_eq!(names(&bag), ["tank.mcap"], "{args:?}");
        assert!(!model.exists());
    }
}

#[test]
fn a_failed_import_keeps_the_earlier_csv_and_dump() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let x = tlog(d, "x.tlog");
    let bad = disarmed(d);
    let (out, dump) = (d.join("x.csv"), d.join("dump"));
    let o = import(&[&x, Path::new("--out"), &out, Path::new("--dump"), &dump]);
    assert!(o.status.success(), "{}", err(&o));
    let (c0, att) = (read(&out), read(&dump.join("ATTITUDE.csv")));
    let tables = names(&dump);
    // One log that fails after it is read.
    let o = import(&[&bad, Path::new("--out"), &out, Path::new("--dump"), &dump]);
    let e = err(&o);
    assert!(
        o.status.code() == Some(1) && e.contains("never armed"),
        "{e}"
    );
    assert_eq!(read(&out), c0, "the earlier CSV was changed");
    assert_eq!(read(&dump.join("ATTITUDE.csv")), att);
    assert_eq!(names(&dump), tables);
    // Several logs, the last failing: the first one's CSV is not replaced
    // either.
    let dir = d.join("csvs");
    let y = tlog(d, "y.tlog");
    let o = import(&[&x, &y, Path::new("--out"), &dir]);
    assert!(o.status.success(), "{}", err(&o));
    let x0 = read(&dir.join("x.csv"));
    std::fs::remove_file(dir.join("y.csv")).unwrap();
    let o = import(&[&x, &bad, Path::new("--out"), &dir]);
    assert_eq!(o.status.code(), Some(1), "{}", err(&o));
    assert_eq!(read(&dir.join("x.csv")), x0);
    assert_eq!(names(&dir), ["x.csv"]);
    assert_eq!(
        names(d),
        [
            "csvs",
            "disarmed.tlog",
            "dump",
            "whole.tlog",
            "x.csv",
            "x.tlog",
            "y.tlog"
        ]
    );
}

#[test]
fn a_dump_into_an_existing_directory_keeps_its_other_files() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let x = tlog(d, "x.tlog");
    let dump = d.join("dump");
    std::fs::create_dir(&dump).unwrap();
    std::fs::write(dump.join("notes.txt"), "mine\n").unwrap();
    std::fs::write(dump.join("ATTITUDE.csv"), "old\n").unwrap();
    let out = d.join("x.csv");
    let o = import(&[&x, Path::new("--out"), &out, Path::new("--dump"), &dump]);
    assert!(o.status.success(), "{}", err(&o));
    assert_eq!(read(&dump.join("notes.txt")), b"mine\n");
    let att = String::from_utf8(read(&dump.join("ATTITUDE.csv"))).unwrap();
    assert!(
        att.starts_with("time_usec") || att.contains("roll"),
        "{att}"
    );
    let n = names(&dump);
    assert!(
        n.len() > 3 && n.iter().all(|f| !f.starts_with(".rovnet")),
        "{n:?}"
    );
}

#[test]
fn out_dash_is_standard_output() {
    let t = tempfile::tempdir().unwrap();
    let x = tlog(t.path(), "x.tlog");
    let o = import(&[&x, Path::new("--out"), Path::new("-")]);
    assert!(o.status.success(), "{}", err(&o));
    let text = String::from_utf8(o.stdout.clone()).unwrap();
    let mut lines = text.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("# rovnet import of x.tlog"));
    assert!(lines.next().unwrap().starts_with("t,tau_x"));
    assert!(lines.count() > 100);
    assert!(err(&o).contains("rows to standard output"), "{}", err(&o));
    assert_eq!(names(t.path()), ["x.tlog"]);
}

#[test]
fn a_log_larger_than_the_limit_is_refused_before_it_is_read() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let p = d.join("huge.BIN");
    // Sparse: it takes no disk space, and reading it would take minutes.
    std::fs::File::create(&p)
        .unwrap()
        .set_len((4 << 30) + 1)
        .unwrap();
    let out = d.join("huge.csv");
    let start = std::time::Instant::now();
    let o = import(&[&p, Path::new("--out"), &out]);
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(e.contains("larger than the 4 GiB a log may be"), "{e}");
    assert!(start.elapsed().as_secs() < 10, "{:?}", start.elapsed());
    assert!(!out.exists());
    let o = import(&[Path::new("/dev/zero"), Path::new("--out"), &out]);
    let e = err(&o);
    assert!(
        o.status.code() == Some(1) && e.contains("not a DataFlash"),
        "{e}"
    );
    assert_eq!(names(d), ["huge.BIN"]);
}
