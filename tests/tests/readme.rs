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
    let start = readme
        .find("## Walk-through")
        .expect("README has a Walk-through");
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

#[test]
fn the_walkthrough_parser_joins_continued_lines() {
    let md = "x\n## Walk-through\n\n```sh\na b \\\n    c\nd\n```\ntext\n```sh\ne\n```\n## Next\n```sh\nf\n```\n";
    assert_eq!(walkthrough_commands(md), ["a b c", "d", "e"]);
}
