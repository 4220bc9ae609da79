//! README's walk-through, run as written: every command of its `sh`
//! blocks, in order, in an empty directory (so each file a command uses
//! must have been written by one before it), with `cargo run … --bin
//! rovnet --` and `cargo run … -p firmware-sim --` standing for the built
//! binaries. Prints each command's time (README quotes them).

use std::path::Path;
use std::process::Command;
use std::time::Instant;

/// The walk-through's commands, continuation lines joined.
fn walkthrough_commands(readme: &str) -> Vec<String> {
    section_commands(readme, "## Walk-through")
}

/// The commands of the `sh` blocks of one README section.
fn section_commands(readme: &str, title: &str) -> Vec<String> {
    let start = readme
        .find(title)
        .unwrap_or_else(|| panic!("README has a section {title}"));
    let end = readme[start..]
        .find("\n## ")
        .map_or(readme.len(), |e| start + e);
    let section = &readme[start..end];
    let mut cmds = vec![];
    for block in section.split("```sh\n").skip(1) {
        let body = block.split("```").next().unwrap();
        let mut cur = String::new();
        for line in body.lines() {
            let l = line.trim();
            if let Some(head) = l.strip_suffix('\\') {
                cur += head.trim_end();
                cur += " ";
            } else {
                cur += l;
                if !cur.trim().is_empty() {
                    cmds.push(cur.trim().to_string());
                }
                cur.clear();
            }
        }
    }
    cmds
}

/// Splits a command line into words (the README uses no quotes).
fn words(cmd: &str) -> Vec<String> {
    assert!(
        !cmd.contains(['"', '\'', '|', '>', '<', ';', '&']),
        "a plain command: {cmd}"
    );
    cmd.split_whitespace().map(String::from).collect()
}

#[test]
fn the_readme_walkthrough_runs_in_order_in_an_empty_directory() {
    let root = rovnet_tests::workspace();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let cmds = walkthrough_commands(&readme);
    assert!(cmds.len() >= 8, "{cmds:#?}");
    let rovnet = rovnet_tests::binary("host-tools", "rovnet");
    let sim = rovnet_tests::binary("firmware-sim", "rovnet-sim");
    let d = tempfile::tempdir().unwrap();
    // The scenarios are part of the repository the reader cloned.
    let sc = d.path().join("firmware-sim/scenarios");
    std::fs::create_dir_all(&sc).unwrap();
    for f in std::fs::read_dir(root.join("firmware-sim/scenarios")).unwrap() {
        let f = f.unwrap().path();
        std::fs::copy(&f, sc.join(f.file_name().unwrap())).unwrap();
    }
    let total = Instant::now();
    for cmd in &cmds {
        let w = words(cmd);
        let (exe, args): (&Path, &[String]) =
            if cmd.starts_with("cargo run --release --bin rovnet -- ") {
                (&rovnet, &w[6..])
            } else if cmd.starts_with("cargo run --release -p firmware-sim -- ") {
                (&sim, &w[6..])
            } else {
                panic!("README walk-through command of an unknown form: {cmd}");
            };
        let t = Instant::now();
        let o = Command::new(exe)
            .args(args)
            .current_dir(d.path())
            .env_remove("RUST_BACKTRACE")
            .output()
            .unwrap();
        eprintln!("[{:6.1} s] {cmd}", t.elapsed().as_secs_f64());
        assert!(
            o.status.success(),
            "README command failed: {cmd}\n{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    eprintln!(
        "walk-through: {:.1} s in all",
        total.elapsed().as_secs_f64()
    );
    // What the walk-through says it writes.
    for f in [
        "run1.csv",
        "run2.csv",
        "val.csv",
        "test.csv",
        "model.rvnt",
        "model.json",
        "model_data_sufficiency.png",
        "ss.rvnt",
        "report.html",
        "figs/fig9_linear_velocities.png",
        "figs/fig12_horizons.png",
        "sim.csv",
    ] {
        assert!(
            d.path().join(f).exists(),
            "the walk-through did not write {f}"
        );
    }
    let j: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.path().join("model.json")).unwrap()).unwrap();
    assert_eq!(
        j["sufficiency"].as_array().unwrap().len(),
        2,
        "network and ARX"
    );
    let report = std::fs::read_to_string(d.path().join("report.html")).unwrap();
    assert!(
        report.contains("src=\"figs/fig12_horizons.png\""),
        "relative links"
    );
}

/// README's "From your vehicle's logs", run as written in an empty
/// directory holding only the public log excerpts of the repository.
#[test]
fn the_readme_logs_section_runs_in_order() {
    let root = rovnet_tests::workspace();
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let cmds = section_commands(&readme, "## From your vehicle's logs");
    assert!(cmds.len() >= 5, "{cmds:#?}");
    let rovnet = rovnet_tests::binary("host-tools", "rovnet");
    let d = tempfile::tempdir().unwrap();
    let fx = "host-tools/tests/fixtures/ardusub";
    std::fs::create_dir_all(d.path().join(fx)).unwrap();
    for f in ["small_excerpt.tlog", "small_excerpt.BIN", "LICENSE"] {
        std::fs::copy(root.join(fx).join(f), d.path().join(fx).join(f)).unwrap();
    }
    let mut said = String::new();
    for cmd in &cmds {
        let w = words(cmd);
        assert!(
            cmd.starts_with("cargo run --release --bin rovnet -- "),
            "README command of an unknown form: {cmd}"
        );
        let t = Instant::now();
        let o = Command::new(&rovnet)
            .args(&w[6..])
            .current_dir(d.path())
            .env_remove("RUST_BACKTRACE")
            .output()
            .unwrap();
        eprintln!("[{:6.1} s] {cmd}", t.elapsed().as_secs_f64());
        said += &String::from_utf8_lossy(&o.stderr);
        assert!(
            o.status.success(),
            "README command failed: {cmd}\n{}\n{}",
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    // What the section says the commands print and write.
    for s in [
        "armed (HEARTBEAT): 16.0 s",
        "4 corrupt",
        "missing: no DVL or position source: velocities cannot be measured; use a motion-capture bag or a DVL",
    ] {
        assert!(said.contains(s), "the section quotes {s:?}; the commands said:\n{said}");
    }
    for f in [
        "heavy.csv",
        "heavy.tlog",
        "heavy.BIN",
        "heavy_val.tlog",
        "heavy_imported.csv",
        "small.csv",
        "small_messages/SERVO_OUTPUT_RAW.csv",
        "heavy.rvnt",
    ] {
        assert!(d.path().join(f).exists(), "the section did not write {f}");
    }
}

#[test]
fn the_walkthrough_parser_joins_continued_lines() {
    let md = "x\n## Walk-through\n\n```sh\na b \\\n    c\nd\n```\ntext\n```sh\ne\n```\n## Next\n```sh\nf\n```\n";
    assert_eq!(walkthrough_commands(md), ["a b c", "d", "e"]);
}
