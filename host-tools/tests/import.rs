//! `rovnet import` on real ArduSub logs: excerpts of the public logs of
//! clydemcqueen/ardusub_log_tools (MIT, `fixtures/ardusub/LICENSE`), whose
//! decoded messages must equal what pymavlink reads from the same bytes
//! (`fixtures/ardusub/expected_*`, made by `scripts/ardusub_fixtures.py`),
//! every message used and every field; and bad input: each a clear error
//! or a counted skip, never a panic, never a CSV at the output path.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rovnet() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rovnet"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn run(c: &mut Command) -> (Output, String) {
    let o = c.output().unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(!err.contains("panicked"), "panic: {err}");
    (o, err)
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/ardusub")
        .join(name)
}

fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_path(p)
        .unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

/// Every table pymavlink read equals the dump of `rovnet import`: the same
/// fields, the same records, numbers within the 9 digits the expected
/// tables keep.
fn compare(expected: &Path, dump: &Path) -> usize {
    let mut compared = 0;
    for e in std::fs::read_dir(expected).unwrap() {
        let e = e.unwrap().path();
        if e.extension().is_none_or(|x| x != "csv") {
            continue;
        }
        let name = e.file_name().unwrap();
        let (eh, er) = read_csv(&e);
        let (gh, gr) = read_csv(&dump.join(name));
        for (j, col) in eh.iter().enumerate() {
            let g = gh
                .iter()
                .position(|c| c == col)
                .unwrap_or_else(|| panic!("{name:?}: no field {col} in {gh:?}"));
            assert_eq!(er.len(), gr.len(), "{name:?}: record count");
            for (k, (a, b)) in er.iter().zip(&gr).enumerate() {
                let (a, b) = (&a[j], &b[g]);
                match (a.parse::<f64>(), b.parse::<f64>()) {
                    (Ok(x), Ok(y)) => assert!(
                        (x - y).abs() <= 1e-8 * x.abs().max(1.0),
                        "{name:?} record {k} {col}: pymavlink {a}, rovnet {b}"
                    ),
                    _ => assert_eq!(a, b, "{name:?} record {k} {col}"),
                }
                compared += 1;
            }
        }
    }
    compared
}

#[test]
fn the_public_logs_decode_as_pymavlink_decodes_them() {
    let d = tempfile::tempdir().unwrap();
    for (log, expected, min_fields) in [
        ("small_excerpt.BIN", "expected_bin", 10_000),
        ("small_excerpt.tlog", "expected_tlog", 10_000),
    ] {
        let dump = d.path().join(expected);
        let out = d.path().join(format!("{log}.csv"));
        let (o, err) = run(rovnet()
            .arg("import")
            .arg(fixture(log))
            .arg("--out")
            .arg(&out)
            .arg("--dump")
            .arg(&dump));
        assert!(o.status.success(), "{err}");
        let n = compare(&fixture(expected), &dump);
        assert!(n > min_fields, "{log}: only {n} fields compared");
        let (h, rows) = read_csv(&out);
        assert_eq!(
            &h[..7],
            ["t", "tau_x", "tau_y", "tau_z", "tau_k", "tau_m", "tau_n"]
        );
        assert!(
            h.contains(&"phi".to_string()) && h.contains(&"p".to_string()),
            "{h:?}"
        );
        assert!(
            !h.contains(&"u".to_string()),
            "no velocity source in these logs: {h:?}"
        );
        assert!(err.contains("missing: no DVL or position source"), "{err}");
        if log.ends_with("tlog") {
            // pymavlink's BAD_DATA count: the four camera frames whose CRC fails.
            let bad = std::fs::read_to_string(fixture("expected_tlog/BAD_DATA.txt")).unwrap();
            assert!(err.contains(&format!("{} corrupt", bad.trim())), "{err}");
            // Armed 206.7–222.7 s: the rows cover that at 0.1 s.
            assert!(err.contains("armed (HEARTBEAT): 16.0 s"), "{err}");
            assert!((155..=162).contains(&rows.len()), "{}", rows.len());
            // The pilot drove it: some thrust, up to the T200's range.
            let x: Vec<f64> = rows.iter().map(|r| r[1].parse().unwrap()).collect();
            assert!(
                x.iter().any(|v| *v > 20.0) && x.iter().all(|v| v.abs() < 200.0),
                "{x:?}"
            );
        } else {
            assert!(err.contains("armed (ARM): 8.8 s"), "{err}");
            assert!(err.contains("VECTORED"), "{err}");
        }
    }
}

#[test]
fn bad_input_is_a_clear_error_or_a_counted_skip_and_never_a_partial_csv() {
    let d = tempfile::tempdir().unwrap();
    let bin = std::fs::read(fixture("small_excerpt.BIN")).unwrap();
    let tlog = std::fs::read(fixture("small_excerpt.tlog")).unwrap();
    let import = |bytes: &[u8], name: &str, extra: &[&str]| {
        let p = d.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        let out = d.path().join(format!("{name}.csv"));
        let _ = std::fs::remove_file(&out);
        let (o, err) = run(rovnet()
            .arg("import")
            .arg(&p)
            .arg("--out")
            .arg(&out)
            .args(extra));
        (o.status.success(), err, out.exists())
    };
    // Truncated in the middle of a record: the rest is read, the cut said.
    let (ok, err, _) = import(&bin[..bin.len() - 7], "cut.BIN", &[]);
    assert!(ok && err.contains("last record is truncated"), "{err}");
    let (ok, err, _) = import(&tlog[..tlog.len() - 5], "cut.tlog", &[]);
    assert!(ok && err.contains("last record is truncated"), "{err}");
    // Corrupt bytes in the middle: counted and skipped.
    let mut bad = bin.clone();
    for b in &mut bad[60_000..60_100] {
        *b = 0x55;
    }
    let (ok, err, _) = import(&bad, "corrupt.BIN", &[]);
    assert!(ok && err.contains("1 corrupt"), "{err}");
    let mut bad = tlog.clone();
    for b in &mut bad[50_000..50_040] {
        *b ^= 0xA5;
    }
    let (ok, err, _) = import(&bad, "corrupt.tlog", &[]);
    assert!(ok && err.contains("corrupt"), "{err}");
    // Never armed: an error naming the way out, and no CSV.
    let (ok, err, exists) = import(&tlog[..60_000], "disarmed.tlog", &[]);
    assert!(
        !ok && err.contains("never armed") && err.contains("--span all"),
        "{err}"
    );
    assert!(!exists);
    let (ok, err, exists) = import(&tlog[..60_000], "disarmed2.tlog", &["--span", "all"]);
    assert!(ok && exists, "{err}");
    // Not a log at all, an empty file, the wrong frame for the vehicle.
    let (ok, err, exists) = import(b"t,u\n0,1\n", "notalog.csv", &[]);
    assert!(!ok && err.contains("not a DataFlash") && !exists, "{err}");
    let (ok, err, exists) = import(b"", "empty.BIN", &[]);
    assert!(!ok && !exists && err.starts_with("error: "), "{err}");
    let (ok, err, exists) = import(&bin, "frame.BIN", &["--vehicle", "bluerov2-heavy"]);
    assert!(
        !ok && !exists && err.contains("VECTORED_6DOF frame but the log flies VECTORED"),
        "{err}"
    );
    // No velocity source: asking for one names what is missing.
    let (ok, err, _) = import(&bin, "vel.BIN", &["--velocity", "dvl"]);
    assert!(
        !ok && err.contains("--velocity dvl: the log has no such source"),
        "{err}"
    );
    // Backwards time stamps: every 50th record stamped 5 s earlier.
    let mut back = tlog.clone();
    let mut i = 0;
    let mut k = 0;
    while i + 10 <= back.len() {
        let n = if back[i + 8] == 0xFD {
            12 + back[i + 9] as usize + if back[i + 10] & 1 != 0 { 13 } else { 0 }
        } else {
            8 + back[i + 9] as usize
        };
        if k % 50 == 49 {
            let t = u64::from_be_bytes(back[i..i + 8].try_into().unwrap()) - 5_000_000;
            back[i..i + 8].copy_from_slice(&t.to_be_bytes());
        }
        i += 8 + n;
        k += 1;
    }
    let (ok, err, _) = import(&back, "back.tlog", &[]);
    assert!(
        ok && err.contains("dropped: their time stamp goes back"),
        "{err}"
    );
    // An existing CSV survives a failed import.
    let out = d.path().join("keep.csv");
    std::fs::write(&out, "t\n0\n").unwrap();
    let p = d.path().join("notalog.csv");
    let (o, _) = run(rovnet().arg("import").arg(&p).arg("--out").arg(&out));
    assert!(!o.status.success());
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "t\n0\n");
}

/// A ROS 2 bag written by another implementation (the `rosbags` package,
/// `scripts/bag_fixtures.py`) in MCAP and in sqlite3, in ROS's axes (ENU
/// world, FLU body): every value comes back in rovnet's (NED, FRD), and τ
/// is the thruster map's of the published PWM at the published voltage.
#[test]
fn ros2_bags_in_mcap_and_sqlite3_read_as_written() {
    let d = tempfile::tempdir().unwrap();
    let bags = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/bags");
    let (eh, er) = read_csv(&bags.join("expected.csv"));
    let ecol = |name: &str| eh.iter().position(|c| c == name).unwrap();
    for bag in ["tank_mcap", "tank_db3", "tank_db3/tank_db3.db3"] {
        let out = d.path().join("bag.csv");
        let (o, err) = run(rovnet()
            .arg("import")
            .arg(bags.join(bag))
            .args(["--frame", "vectored-6dof", "--out"])
            .arg(&out));
        assert!(o.status.success(), "{err}");
        assert!(
            err.contains("armed (/mavros/state): 7.0 s in 1.0–8.0 s"),
            "{err}"
        );
        assert!(err.contains("u v w from /mocap/rov/twist"), "{err}");
        let (h, rows) = read_csv(&out);
        assert_eq!(rows.len(), 71, "1.0–8.0 s at 0.1 s");
        let g = |r: &Vec<String>, name: &str| {
            r[h.iter().position(|c| c == name).unwrap()]
                .parse::<f64>()
                .unwrap()
        };
        for r in &rows {
            let t = g(r, "t");
            let k = (t * 10.0).round() as usize;
            let e = |name: &str| er[k][ecol(name)].parse::<f64>().unwrap();
            assert!((e("t") - t).abs() < 1e-6, "{bag}: t {t}");
            for name in [
                "u", "v", "w", "p", "q", "r", "x", "y", "z", "phi", "theta", "psi",
            ] {
                assert!(
                    (g(r, name) - e(name)).abs() < 1e-6,
                    "{bag} t = {t} {name}: {} vs {}",
                    g(r, name),
                    e(name)
                );
            }
            let pwm: Vec<f64> = (1..=8).map(|i| e(&format!("pwm{i}"))).collect();
            let t200 = dynamics::thrusters::T200::at(e("volts"));
            let tau = dynamics::HEAVY_THRUSTERS.wrench_from_pwm(&pwm, &[1; 8], &t200);
            for (i, name) in ["tau_x", "tau_y", "tau_z", "tau_k", "tau_m", "tau_n"]
                .iter()
                .enumerate()
            {
                assert!(
                    (g(r, name) - tau[i]).abs() < 1e-3,
                    "{bag} t = {t} {name}: {} vs {}",
                    g(r, name),
                    tau[i]
                );
            }
        }
    }
    // A bag without motor outputs says what is missing.
    let bag = std::fs::read(bags.join("tank_mcap/tank_mcap.mcap")).unwrap();
    let p = d.path().join("cut.mcap");
    std::fs::write(&p, &bag[..bag.len() / 3]).unwrap();
    let (o, err) = run(rovnet()
        .arg("import")
        .arg(&p)
        .args(["--frame", "vectored-6dof", "--span", "all", "--out"])
        .arg(d.path().join("cut.csv")));
    assert!(
        o.status.success() && err.contains("stops being readable after"),
        "{err}"
    );
    let (o, err) = run(rovnet()
        .arg("import")
        .arg(bags.join("tank_mcap"))
        .args(["--out"])
        .arg(d.path().join("x.csv")));
    assert!(
        !o.status.success() && err.contains("does not record FRAME_CONFIG: give --frame"),
        "{err}"
    );
}

#[test]
fn help_explains_every_flag() {
    let (o, _) = run(rovnet().args(["import", "--help"]));
    let help = String::from_utf8_lossy(&o.stdout).to_string();
    for flag in [
        "--out",
        "--dt",
        "--inputs",
        "--vehicle",
        "--frame",
        "--battery",
        "--mot-direction",
        "--velocity",
        "--span",
        "--dump",
    ] {
        let at = help
            .lines()
            .scan(0, |pos, l| {
                let at = *pos;
                *pos += l.len() + 1;
                Some((at, l))
            })
            .find(|(_, l)| l.trim_start().starts_with('-') && l.contains(&format!("{flag} ")))
            .map(|(at, _)| at)
            .unwrap_or_else(|| panic!("{flag} missing from --help:\n{help}"));
        // Each flag is followed by a sentence of its own.
        let text: String = help[at..].lines().skip(1).take(2).collect();
        assert!(text.trim().len() > 20, "{flag} has no explanation:\n{help}");
    }
    for word in [
        "DataFlash",
        "tlog",
        "MCAP",
        "T200",
        "MOT_n_DIRECTION",
        "FRAME_CONFIG",
    ] {
        assert!(help.contains(word), "{word}");
    }
    let (o, _) = run(rovnet().args(["simulate", "--help"]));
    let help = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        help.contains("--tlog") && help.contains("--bin") && help.contains("[thrusters]"),
        "{help}"
    );
}

/// What the import fuzz target found: an MCAP chunk whose declared size is
/// smaller than its records (mcap 0.26 overflows on it under debug
/// assertions). The import gives an answer, never a panic.
#[test]
fn a_malformed_mcap_chunk_is_not_a_crash() {
    let d = tempfile::tempdir().unwrap();
    // Inputs the import fuzz target found: a chunk smaller than its records,
    // and a record whose length runs past its chunk (mcap 0.26 panics on
    // both).
    for name in ["mcap_chunk_overflow.mcap", "mcap_slice_index.mcap"] {
        let bag = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/bags")
            .join(name);
        let (o, err) = run(rovnet()
            .arg("import")
            .arg(&bag)
            .args(["--frame", "vectored-6dof", "--span", "all", "--out"])
            .arg(d.path().join("x.csv")));
        assert!(
            o.status.success() || err.starts_with("error: "),
            "{name}: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
    }
}

/// What the import fuzz target found next: DataFlash logs whose velocity
/// records are so large that interpolating or rotating them overflows.
/// Such grid times are left out (and counted in the summary); every row
/// written is finite.
#[test]
fn overflowing_velocity_records_leave_only_finite_rows() {
    use host_tools::import::pipeline::from_bytes;
    use host_tools::import::rows::{rows, Inputs, RowOptions, Span};
    for name in [
        "fuzz_nonfinite_velocity.BIN",
        "fuzz_nonfinite_velocity2.BIN",
    ] {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("tests/fixtures/ardusub")
            .join(name);
        let bytes = std::fs::read(&path).unwrap();
        let (rec, _) = from_bytes(&bytes, host_tools::import::LogFormat::DataFlash, &path)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut left_out = 0;
        for inputs in [Inputs::Thrust, Inputs::Commands] {
            let o = RowOptions {
                dt: 1e4,
                inputs,
                layout: dynamics::HEAVY_THRUSTERS,
                battery: None,
                reverse: [1, -1, 1, -1, 1, -1, 1, -1],
                velocity: None,
                span: Span::All,
            };
            if let Ok(r) = rows(&rec, &o) {
                left_out += r.dropped;
                for row in &r.rows {
                    assert_eq!(row.len(), r.columns.len());
                    assert!(row.iter().all(|v| v.is_finite()), "{name}: {row:?}");
                }
            }
        }
        assert!(left_out > 0, "{name}: no grid time was left out");
    }
}
