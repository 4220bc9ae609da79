//! Issue #31: memory and work bounded up front, the simulator's rate
//! check, the benchmark reader's cells and splits, scores that cannot be
//! computed, and the minor items. One test per row of the table
//! (`rowNN_…`).

use rovnet_tests::{binary, output_within, rovnet, rovnet_sim, simulated, workspace};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn err(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `bin` with `args` under an address-space limit of `mib` MiB (a
/// reader without a size limit fails there instead of eating the machine).
fn limited(mib: u64, bin: &Path, args: &[&std::ffi::OsStr]) -> Command {
    let mut c = Command::new("sh");
    c.arg("-c")
        .arg(format!("ulimit -v {}; exec \"$@\"", mib * 1024))
        .arg("sh")
        .arg(bin)
        .args(args)
        .env_remove("RUST_BACKTRACE");
    c
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

/// A command refused with exit 1 within `seconds`, its message containing
/// every one of `want`.
fn refused(c: &mut Command, seconds: u64, want: &[&str]) -> String {
    let o = output_within(c, seconds)
        .unwrap_or_else(|| panic!("still running after {seconds} s: not refused up front"));
    let e = err(&o);
    assert_eq!(o.status.code(), Some(1), "{e}");
    for w in want {
        assert!(e.contains(w), "{w:?} not in: {e}");
    }
    e
}

fn zak110() -> PathBuf {
    workspace().join("firmware-sim/models/zak110.rvnt")
}

#[test]
fn row12_a_training_report_or_benchmark_file_that_is_a_device_is_refused_at_its_size_limit() {
    let t = tempfile::tempdir().unwrap();
    let b = simulated(t.path(), "b.csv", 30, 3);
    let rovnet = binary("host-tools", "rovnet");
    let m = zak110();
    let args = [
        os("evaluate"),
        os("--model"),
        m.as_os_str(),
        os("--data"),
        b.as_os_str(),
        os("--train-report"),
        os("/dev/zero"),
    ];
    refused(
        &mut limited(1024, &rovnet, &args),
        60,
        &["/dev/zero", "training report"],
    );
    let out = t.path().join("tanks");
    let args = [
        os("bench-data"),
        os("cascaded-tanks"),
        os("--from"),
        os("/dev/zero"),
        os("--out"),
        out.as_os_str(),
    ];
    refused(
        &mut limited(1024, &rovnet, &args),
        60,
        &["/dev/zero", "benchmark file"],
    );
}

#[test]
fn row13_a_model_or_scenario_larger_than_any_is_refused_before_it_is_read() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let b = simulated(d, "b.csv", 30, 3);
    // A gigabyte of zeros, sparse: no disk, and no gigabyte in memory.
    let zeros = d.join("zeros.rvnt");
    std::fs::File::create(&zeros)
        .unwrap()
        .set_len(1 << 30)
        .unwrap();
    let (rovnet, sim) = (
        binary("host-tools", "rovnet"),
        binary("firmware-sim", "rovnet-sim"),
    );
    let scenario = workspace().join("firmware-sim/scenarios/descent.toml");
    for model in [os("/dev/zero"), zeros.as_os_str()] {
        let args = [
            os("evaluate"),
            os("--model"),
            model,
            os("--data"),
            b.as_os_str(),
        ];
        refused(
            &mut limited(512, &rovnet, &args),
            30,
            &["larger than any model"],
        );
        let args = [scenario.as_os_str(), os("--model"), model];
        refused(
            &mut limited(512, &sim, &args),
            30,
            &["larger than any model"],
        );
    }
    refused(
        &mut limited(512, &sim, &[os("/dev/zero")]),
        30,
        &["larger than any scenario"],
    );
}

#[test]
fn row15_restarts_are_capped_and_stop_at_the_time_limit() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 30, 1);
    let m = d.join("m.rvnt");
    let train = |restarts: &str| {
        let mut c = rovnet();
        c.args([
            "train",
            "--iters",
            "1",
            "--hidden",
            "2",
            "--restarts",
            restarts,
        ])
        .args(["--time-limit", "1", "--data"])
        .arg(&a)
        .arg("--out")
        .arg(&m);
        c
    };
    refused(
        &mut train("1000000000"),
        30,
        &["--restarts", "at most 1000"],
    );
    refused(&mut train("10000"), 30, &["--restarts", "at most 1000"]);
    let t0 = std::time::Instant::now();
    let o = output_within(&mut train("1000"), 60).expect("the time limit was not honoured");
    assert!(o.status.success(), "{}", err(&o));
    let r: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("m.json")).unwrap()).unwrap();
    let done = r["training"]["restart_val_costs"].as_array().unwrap().len();
    assert!(done < 1000, "all {done} restarts ran past --time-limit 1");
    assert!(err(&o).contains("time limit reached after"), "{}", err(&o));
    assert!(t0.elapsed().as_secs() < 30);
}

#[test]
fn row16_a_step_too_small_or_a_time_jump_is_refused_before_any_step() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let out = d.join("x.csv");
    for dt in ["1e-9", "1e-300"] {
        let mut c = rovnet();
        c.args(["simulate", "--duration", "600", "--dt", dt, "--out"])
            .arg(&out);
        refused(&mut c, 30, &["RK4 steps", "the limit is"]);
    }
    let jump = d.join("jump.csv");
    std::fs::write(&jump, "t,tau_x\n0,1\n1,1\n1000001,0\n1000002,0\n").unwrap();
    let mut c = rovnet();
    c.args(["simulate", "--inputs"])
        .arg(&jump)
        .arg("--out")
        .arg(&out);
    refused(&mut c, 30, &["t = 1 s to 1000001 s", "RK4 steps"]);
    assert!(!out.exists());
}

/// zak110.rvnt with its sample time set to `st` (the CRC made again).
fn with_sample_time(dir: &Path, st: f32) -> PathBuf {
    let mut b = std::fs::read(zak110()).unwrap();
    // magic (4), version 2 (one varint byte), kind (1), then the f32.
    assert_eq!(&b[..4], b"RVNT");
    b[6..10].copy_from_slice(&st.to_le_bytes());
    let n = b.len() - 4;
    let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(&b[..n]);
    b[n..].copy_from_slice(&crc.to_le_bytes());
    let p = dir.join(format!("dt{st}.rvnt"));
    std::fs::write(&p, b).unwrap();
    p
}

#[test]
fn row17_the_simulator_refuses_a_model_of_another_sample_time() {
    let t = tempfile::tempdir().unwrap();
    let scenario = workspace().join("firmware-sim/scenarios/descent.toml");
    // A model trained at 0.5 s: a valid file, at another rate than the
    // 0.1-s tick. One of 1e30 s is no valid model file.
    let half = with_sample_time(t.path(), 0.5);
    let bytes = std::fs::read(&half).unwrap();
    assert_eq!(
        dynnet::HostModel::load(&bytes).unwrap().meta().sample_time,
        0.5
    );
    for (st, want) in [(0.5f32, "0.1 s"), (1e30, "sample time must be")] {
        let m = with_sample_time(t.path(), st);
        let mut c = rovnet_sim();
        c.arg(&scenario).arg("--model").arg(&m);
        refused(&mut c, 60, &["sample time", want, "--allow-no-model"]);
        let o = rovnet_sim()
            .arg(&scenario)
            .arg("--model")
            .arg(&m)
            .arg("--allow-no-model")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", err(&o));
        assert!(err(&o).contains("without model aiding"), "{}", err(&o));
        assert!(
            String::from_utf8_lossy(&o.stdout).contains("none"),
            "no model flies"
        );
    }
}

#[test]
fn row18_a_benchmark_row_with_a_missing_or_extra_cell_or_a_split_too_short_is_an_error() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let fixture = std::fs::read_to_string(
        workspace().join("host-tools/tests/fixtures/cascaded_tanks_excerpt.csv"),
    )
    .unwrap();
    let lines: Vec<&str> = fixture.lines().collect();
    let convert = |name: &str, text: String| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let mut c = rovnet();
        c.args(["bench-data", "cascaded-tanks", "--from"])
            .arg(&p)
            .arg("--out")
            .arg(d.join(format!("out_{name}")));
        c
    };
    // Line 10: one empty cell (uVal), one short row, one extra cell.
    let edit = |f: &dyn Fn(&str) -> String| {
        let mut v: Vec<String> = lines.iter().map(|l| l.to_string()).collect();
        v[9] = f(lines[9]);
        v.join("\n") + "\n"
    };
    let empty = edit(&|l| {
        let mut c: Vec<&str> = l.split(',').collect();
        c[1] = "";
        c.join(",")
    });
    refused(
        &mut convert("empty.csv", empty),
        30,
        &["empty.csv:10", "uVal", "empty cell"],
    );
    let short = edit(&|l| l.rsplit_once(',').unwrap().0.to_string());
    refused(
        &mut convert("short.csv", short),
        30,
        &["short.csv:10", "missing"],
    );
    let extra = edit(&|l| format!("{l},9"));
    refused(
        &mut convert("extra.csv", extra),
        30,
        &["extra.csv:10", "extra"],
    );
    // Two rows (the audit's): no validation at all; twelve rows: ten to
    // train on, two to validate on.
    let two = lines[..3].join("\n") + "\n";
    refused(
        &mut convert("two.csv", two),
        30,
        &["too short", "would hold"],
    );
    assert!(!d.join("out_two.csv").join("val.csv").exists());
    // Twelve rows.
    let twelve = lines[..13].join("\n") + "\n";
    refused(
        &mut convert("twelve.csv", twelve),
        30,
        &["too short", "val.csv would hold 2"],
    );
    assert!(!d.join("out_twelve.csv").join("train.csv").exists());
}

#[test]
fn row20_a_constant_output_is_scored_not_applicable_with_the_reason() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    // zak110 driven in surge only: sway, roll and yaw stay exactly zero.
    let surge = d.join("surge.csv");
    let rows: String = (0..301)
        .map(|k| format!("{},{}\n", k as f64 * 0.1, 50.0 * (k as f64 * 0.05).sin()))
        .collect();
    std::fs::write(&surge, format!("t,tau_x\n{rows}")).unwrap();
    let b = d.join("b.csv");
    let o = rovnet()
        .args(["simulate", "--inputs"])
        .arg(&surge)
        .arg("--out")
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    let o = rovnet()
        .args(["evaluate", "--model"])
        .arg(zak110())
        .arg("--data")
        .arg(&b)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert!(table.contains("| v | n/a (constant output) |"), "{table}");
    assert!(!table.contains("inf") && !table.contains("NaN"), "{table}");
    assert!(table.contains("measured v, p, r do not vary"), "{table}");
    let o = rovnet()
        .args(["evaluate", "--json", "--model"])
        .arg(zak110())
        .arg("--data")
        .arg(&b)
        .output()
        .unwrap();
    let j: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let fits = j["models"][0]["free"]["fit"].as_array().unwrap();
    assert_eq!(fits[1], "n/a (constant output)", "{fits:?}");
    assert!(fits.iter().all(|f| !f.is_null()), "{fits:?}");
    assert!(j["models"][0]["curve"]
        .as_array()
        .unwrap()
        .iter()
        .all(|p| !p["mean_fit"].is_null()));
}

#[test]
fn row23_minor_items() {
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let a = simulated(d, "a.csv", 60, 1);
    let v1 = simulated(d, "v1.csv", 30, 2);
    let v2 = simulated(d, "v2.csv", 30, 5);
    let m = d.join("m.rvnt");
    let ck = d.join("ck.json");
    let train = |val: &Path, extra: &[&str]| {
        let mut c = rovnet();
        c.args(["train", "--iters", "4", "--hidden", "2", "--data"])
            .arg(&a)
            .arg("--val")
            .arg(val)
            .arg("--out")
            .arg(&m)
            .args(extra);
        c
    };
    // --resume with another --val: another problem.
    let c = ck.to_str().unwrap();
    let o = train(&v1, &["--checkpoint", c, "--checkpoint-every", "1"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    refused(
        &mut train(&v2, &["--checkpoint", c, "--resume"]),
        60,
        &["another problem"],
    );
    // An invalid --train-report is an error, not ignored.
    let bad = d.join("bad.json");
    std::fs::write(&bad, "{\"not\": \"a report\"}").unwrap();
    let mut c = rovnet();
    c.args(["evaluate", "--model"])
        .arg(&m)
        .arg("--data")
        .arg(&v1)
        .arg("--train-report")
        .arg(&bad);
    refused(
        &mut c,
        60,
        &["--train-report", "bad.json", "not a training report"],
    );
    // State-space flags given to the network, even at their defaults.
    for flag in [
        ["--states", "0"],
        ["--windows", "6,30,0"],
        ["--attitude", "gravity"],
    ] {
        let o = train(&v1, &flag).output().unwrap();
        assert!(o.status.success(), "{}", err(&o));
        assert!(
            err(&o).contains("does not apply to --model network"),
            "{flag:?}: {}",
            err(&o)
        );
    }
    // ARX from two samples.
    let two = d.join("two.csv");
    let text = std::fs::read_to_string(&a).unwrap();
    std::fs::write(
        &two,
        text.lines().take(3).collect::<Vec<_>>().join("\n") + "\n",
    )
    .unwrap();
    let mut c = rovnet();
    c.args(["evaluate", "--model"])
        .arg(zak110())
        .arg("--data")
        .arg(&v1)
        .arg("--arx-data")
        .arg(&two);
    refused(&mut c, 60, &["--arx-data", "2 samples", "too few"]);
    // A sufficiency figure path that is a directory, found before training.
    std::fs::create_dir(d.join("m_data_sufficiency.png")).unwrap();
    let e = refused(
        &mut train(&v1, &["--sufficiency"]),
        60,
        &["m_data_sufficiency.png"],
    );
    assert!(!e.contains("BFGS"), "it trained first: {e}");
    // Negative numbers reach the command's own check.
    for (cmd, flag) in [
        ("train", "--resample"),
        ("train", "--dt"),
        ("train", "--windows"),
        ("train", "--burn-in"),
        ("evaluate", "--dt"),
        ("evaluate", "--resample"),
        ("simulate", "--dt"),
    ] {
        let mut c = rovnet();
        c.args([cmd, flag, "-1"]);
        match cmd {
            "train" => c.arg("--data").arg(&a).arg("--out").arg(d.join("n.rvnt")),
            "evaluate" => c.arg("--model").arg(zak110()).arg("--data").arg(&a),
            _ => c.arg("--out").arg(d.join("n.csv")),
        };
        if flag == "--windows" {
            c.args(["--model", "statespace"]);
        }
        let o = c.output().unwrap();
        let e = err(&o);
        assert!(!o.status.success(), "{cmd} {flag} -1 ran");
        assert!(!e.contains("unexpected argument"), "{cmd} {flag}: {e}");
        assert!(e.contains(flag) && e.contains("-1"), "{cmd} {flag}: {e}");
    }
    let mut c = rovnet();
    c.args(["train", "--resample", "0.1", "--max-gap", "-1", "--data"])
        .arg(&a)
        .arg("--out")
        .arg(d.join("n.rvnt"));
    refused(&mut c, 30, &["--max-gap", "-1"]);
}

/// The peak resident memory of `c` (its `VmHWM`, polled until it exits),
/// bytes, and its output.
fn peak_rss(c: &mut Command) -> (u64, Output) {
    use std::io::Read;
    let mut child = c
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let status_file = format!("/proc/{}/status", child.id());
    let mut out = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut v = vec![];
        out.read_to_end(&mut v).unwrap();
        v
    });
    let mut peak = 0u64;
    loop {
        if let Ok(s) = std::fs::read_to_string(&status_file) {
            if let Some(kb) = s
                .lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<u64>().ok())
            {
                peak = peak.max(kb * 1024);
            }
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let mut err = vec![];
    child.stderr.take().unwrap().read_to_end(&mut err).unwrap();
    let status = child.wait().unwrap();
    let stdout = reader.join().unwrap();
    (
        peak,
        Output {
            status,
            stdout,
            stderr: err,
        },
    )
}

#[test]
fn row14_evaluate_holds_no_prediction_or_target_per_row() {
    // One input, one output at 0.1 s; the memory a row costs is the
    // difference of two evaluations' peaks over their difference in rows
    // (what the binary itself takes cancels).
    let t = tempfile::tempdir().unwrap();
    let d = t.path();
    let write = |name: &str, n: usize| {
        use std::io::Write;
        let p = d.join(name);
        let mut f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
        writeln!(f, "t,u,y").unwrap();
        let (mut u, mut y) = (0.0f64, 0.0f64);
        for k in 0..n {
            if k % 50 == 0 {
                u = ((k / 50) as f64 * 0.7).sin();
            }
            y = 0.9 * y + 0.1 * u;
            writeln!(f, "{:.1},{u:.6},{y:.6}", k as f64 * 0.1).unwrap();
        }
        p
    };
    let train = write("train.csv", 3000);
    let m = d.join("m.rvnt");
    let o = rovnet()
        .args([
            "train",
            "--inputs",
            "u",
            "--outputs",
            "y",
            "--iters",
            "3",
            "--hidden",
            "2",
        ])
        .arg("--data")
        .arg(&train)
        .arg("--out")
        .arg(&m)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", err(&o));
    let peak = |rows: usize| {
        let data = write(&format!("d{rows}.csv"), rows);
        let mut c = rovnet();
        c.args(["evaluate", "--horizons", "10", "--model"])
            .arg(&m)
            .arg("--data")
            .arg(&data);
        let (peak, o) = peak_rss(&mut c);
        assert!(o.status.success(), "{}", err(&o));
        peak as f64
    };
    let (small, large) = (50_000, 250_000);
    let per_row = (peak(large) - peak(small)) / (large - small) as f64;
    // No prediction or target is held per row: what remains is the data
    // itself (BENCHMARKS.md has the figures).
    assert!(per_row < 300.0, "{per_row:.0} B per row");
}
