//! Hardening rules: memory and work bounded up front — files that are devices
//! or larger than any model are refused at their size limit before they are
//! read, restarts are capped and stop at the time limit, evaluate holds no
//! prediction per row. One test per rule (`rowNN_…`, NN the rule's
//! number).

mod harden_common;
use harden_common::{err, refused, zak110};
use rovnet_tests::{binary, output_within, rovnet, simulated, workspace};
use std::path::Path;
use std::process::{Command, Output};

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

/// `s` as an `OsStr`, for argument lists that mix paths and text.
fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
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
    // 600 s of data: one restart takes ~11 ms here (91 of 1000 in 1 s), so
    // all 1000 inside the 1-s limit would need a machine ten times faster;
    // on 30 s of data a fast CI machine finished all 1000 in under 1 s.
    let a = simulated(d, "a.csv", 600, 1);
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
