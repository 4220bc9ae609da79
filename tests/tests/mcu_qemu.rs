//! The Cortex-M4F image under QEMU computes exactly what `onboard` computes
//! on the host: every tick's τ, velocity, position, current estimate and
//! flags are compared bit for bit.
//!
//! Needs `qemu-system-arm` and the thumbv7em-none-eabihf target, so the
//! tests are `#[ignore]`d in a plain `cargo test`; `.ci/run` installs both
//! and runs them with `--ignored`, where a missing tool is a failure, not
//! a skip.

#[path = "mcu_qemu/link.rs"]
mod link;

use onboard::{selftest, Config, Controller};
use rovnet_tests::workspace;
use std::path::PathBuf;
use std::process::Command;

/// Why the MCU tests cannot run here, if they cannot.
fn missing_tools() -> Option<&'static str> {
    if Command::new("qemu-system-arm")
        .arg("--version")
        .output()
        .is_err()
    {
        return Some("qemu-system-arm is not installed (apt-get install qemu-system-arm)");
    }
    let sysroot = Command::new("rustc")
        .args(["--print", "sysroot"])
        .output()
        .ok()?;
    let root = PathBuf::from(String::from_utf8_lossy(&sysroot.stdout).trim());
    if !root.join("lib/rustlib/thumbv7em-none-eabihf").exists() {
        return Some("the thumbv7em-none-eabihf target is not installed (rustup target add thumbv7em-none-eabihf)");
    }
    None
}

/// Fails with the reason when a tool is missing (these tests only run
/// when asked for with `--ignored`).
fn require_tools() {
    if let Some(why) = missing_tools() {
        panic!("cannot run the MCU test: {why}");
    }
}

/// Builds the image with `cargo build -p mcu --profile mcu --target
/// thumbv7em-none-eabihf` and the given environment.
fn build_image(ws: &std::path::Path, env: &[(&str, &std::ffi::OsStr)]) -> std::process::ExitStatus {
    image_build(ws, env).status().expect("cargo")
}

/// The `cargo build` of [`build_image`], to run as the caller needs.
fn image_build(ws: &std::path::Path, env: &[(&str, &std::ffi::OsStr)]) -> Command {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let mut c = Command::new(cargo);
    c.current_dir(ws).args([
        "build",
        "-q",
        "-p",
        "mcu",
        "--profile",
        "mcu",
        "--target",
        "thumbv7em-none-eabihf",
    ]);
    for (k, v) in env {
        c.env(k, v);
    }
    c
}

/// Boots an image under QEMU's mps2-an386 with semihosting, inside `timeout`.
fn run_qemu(elf: &std::path::Path, seconds: u32) -> std::process::Output {
    Command::new("timeout")
        .arg(seconds.to_string())
        .args([
            "qemu-system-arm",
            "-machine",
            "mps2-an386",
            "-cpu",
            "cortex-m4",
            "-nographic",
        ])
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(elf)
        .output()
        .expect("qemu")
}

#[test]
#[ignore = "needs qemu-system-arm and the thumbv7em-none-eabihf target; .ci/run runs it with --ignored"]
fn mcu_image_matches_the_host_bit_for_bit() {
    matches_the_host(
        &[],
        &[
            ("T ", "zak110.rvnt"),
            ("S ", "zak110_ss.rvnt"),
            ("P ", "zak110_physics.rvnt"),
        ],
    );
}

/// The state-space model with two latent states (the demo's recipe with
/// `--states 2`, 10 states: what the MCU's hand-written kernels were
/// sized for) flies with the host's bits too.
#[test]
#[ignore = "needs qemu-system-arm and the thumbv7em-none-eabihf target; .ci/run runs it with --ignored"]
fn mcu_image_with_latent_states_matches_the_host_bit_for_bit() {
    let ws = workspace();
    let latent = ws.join("firmware-sim/models/zak110_ss_latent.rvnt");
    let dir = ws.join("target/mcu-latent");
    matches_the_host(
        &[
            ("MCU_SS_MODEL", latent.as_os_str()),
            ("CARGO_TARGET_DIR", dir.as_os_str()),
        ],
        &[("S ", "zak110_ss_latent.rvnt")],
    );
}

/// The hybrid's image (the physics model plus its residual, built with
/// `MCU_HYBRID_MODEL`) flies with the host's bits too.
#[test]
#[ignore = "needs qemu-system-arm and the thumbv7em-none-eabihf target; .ci/run runs it with --ignored"]
fn mcu_hybrid_image_matches_the_host_bit_for_bit() {
    let ws = workspace();
    let hybrid = ws.join("firmware-sim/models/zak110_hybrid.rvnt");
    let dir = ws.join("target/mcu-hybrid");
    matches_the_host(
        &[
            ("MCU_HYBRID_MODEL", hybrid.as_os_str()),
            ("CARGO_TARGET_DIR", dir.as_os_str()),
        ],
        &[("H ", "zak110_hybrid.rvnt")],
    );
}

/// Builds the image with `env`, runs it, and checks each `(tag, model)`'s
/// 600 ticks against the host's controller flying the same file.
fn matches_the_host(env: &[(&str, &std::ffi::OsStr)], models: &[(&str, &str)]) {
    require_tools();
    let ws = workspace();
    let st = build_image(&ws, env);
    assert!(
        st.success(),
        "building the MCU image failed (is the thumbv7em-none-eabihf target installed?)"
    );
    let target = env
        .iter()
        .find(|(k, _)| *k == "CARGO_TARGET_DIR")
        .map(|(_, v)| std::path::PathBuf::from(v))
        .unwrap_or_else(|| ws.join("target"));
    let elf = target.join("thumbv7em-none-eabihf/mcu/mcu");
    let out = run_qemu(&elf, 120);
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "the image did not exit with 0: {:?}\n{text}",
        out.status
    );
    assert!(text.contains("DONE"), "{text}");
    for &(tag, file) in models {
        let mcu: Vec<Vec<u32>> = text
            .lines()
            .filter_map(|l| l.strip_prefix(tag))
            .map(|l| {
                l.split_whitespace()
                    .skip(1)
                    .map(|h| u32::from_str_radix(h, 16).unwrap())
                    .collect()
            })
            .collect();
        assert_eq!(mcu.len(), selftest::TICKS, "{file}");
        let model = std::fs::read(ws.join("firmware-sim/models").join(file)).unwrap();
        let mut storage = Box::new(onboard::ModelStorage::placeholder());
        let mut ctl = Controller::new(Config::ZAK110, &mut storage, &model);
        assert!(ctl.has_model(), "{file}");
        let mut stale = 0;
        for (k, m) in mcu.iter().enumerate() {
            let (s, sensors) = selftest::inputs(k);
            let o = ctl.tick(&s, &sensors);
            let host = selftest::record(&o);
            assert_eq!(&host[..], &m[..], "{file}, tick {k}: host and MCU differ");
            if o.flags & onboard::flags::DVL_STALE != 0 {
                stale += 1;
            }
        }
        assert!(
            stale > 100,
            "the sequence has a DVL dropout ({stale} stale ticks)"
        );
    }
    let stack: usize = text
        .lines()
        .find_map(|l| l.strip_prefix("STACK "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    println!(
        "mcu: {} ticks of each model identical to the host; stack high-water {stack} B",
        selftest::TICKS
    );
    assert!(stack < 32 * 1024);
}

#[test]
#[ignore = "needs qemu-system-arm and the thumbv7em-none-eabihf target; .ci/run runs it with --ignored"]
fn mcu_image_refuses_a_corrupted_model_at_build_and_an_unsuitable_one_at_boot() {
    require_tools();
    let ws = workspace();
    let good = std::fs::read(ws.join("firmware-sim/models/zak110.rvnt")).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let target = ws.join("target/mcu-corrupt-model");
    // A corrupted file: the build script's loader refuses it, naming the
    // file and the reason, and no image is made.
    let mut bytes = good.clone();
    let n = bytes.len();
    bytes[n / 2] ^= 0x20;
    let bad = dir.path().join("bad.rvnt");
    std::fs::write(&bad, &bytes).unwrap();
    let out = image_build(
        &ws,
        &[
            ("MCU_MODEL", bad.as_os_str()),
            ("CARGO_TARGET_DIR", target.as_os_str()),
        ],
    )
    .output()
    .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "a corrupted model built an image");
    assert!(
        err.contains("bad.rvnt (MCU_MODEL)") && err.contains("CRC mismatch"),
        "{err}"
    );
    // A valid network for other signals: it builds, and the image refuses
    // to fly it at boot (exit status 1).
    let m = dynnet::load::<2, 16, 160, 1>(&good).unwrap();
    let mut p = vec![0.0f32; m.network.param_count()];
    m.network.to_flat(&mut p).unwrap();
    let p: Vec<f64> = p.iter().map(|v| *v as f64).collect();
    let info = dynnet::model::write::ModelInfo::named(
        0.1,
        &["tau_x", "tau_y", "tau_n"],
        &["u", "v", "w", "p", "q", "r"],
    );
    let other = dynnet::model::write::to_bytes(3, m.network.shapes(), &p, &info).unwrap();
    let other_path = dir.path().join("other.rvnt");
    std::fs::write(&other_path, other).unwrap();
    let st = build_image(
        &ws,
        &[
            ("MCU_MODEL", other_path.as_os_str()),
            ("CARGO_TARGET_DIR", target.as_os_str()),
        ],
    );
    assert!(st.success());
    let out = run_qemu(&target.join("thumbv7em-none-eabihf/mcu/mcu"), 60);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("MODEL INVALID for the controller"), "{text}");
}

#[test]
#[ignore = "needs qemu-system-arm, the thumbv7em-none-eabihf target and defmt-print; .ci/run runs it with --ignored"]
fn defmt_image_logs_the_models_and_health_lines_the_host_computes() {
    require_tools();
    if Command::new("defmt-print")
        .arg("--version")
        .output()
        .is_err()
    {
        panic!("cannot run the defmt MCU test: defmt-print is not installed (cargo install defmt-print --locked)");
    }
    let ws = workspace();
    let target = ws.join("target/mcu-defmt");
    let st = image_build(&ws, &[("CARGO_TARGET_DIR", target.as_os_str())])
        .args(["--features", "defmt"])
        .env_remove("DEFMT_LOG")
        .status()
        .unwrap();
    assert!(st.success());
    let elf = target.join("thumbv7em-none-eabihf/mcu/mcu");
    let out = run_qemu(&elf, 120);
    assert!(out.status.success(), "{:?}", out.status);
    let mut dec = Command::new("defmt-print")
        .arg("-e")
        .arg(&elf)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write as _;
    dec.stdin.take().unwrap().write_all(&out.stdout).unwrap();
    let text = String::from_utf8(dec.wait_with_output().unwrap().stdout).unwrap();
    assert!(text.contains("boot: network v3, 316 params"), "{text}");
    assert!(
        text.contains("inputs [tau_x, tau_z, tau_n] in [N, N, N·m]"),
        "{text}"
    );
    assert!(text.lines().any(|l| l.ends_with("DONE")), "{text}");
    // Every health line's velocity is the host's, to the bit (defmt prints
    // the shortest decimal that reads back as the same f32).
    for (tag, file) in [
        ("network", "zak110.rvnt"),
        ("state-space", "zak110_ss.rvnt"),
        ("physics", "zak110_physics.rvnt"),
    ] {
        let model = std::fs::read(ws.join("firmware-sim/models").join(file)).unwrap();
        let mut storage = Box::new(onboard::ModelStorage::placeholder());
        let mut ctl = Controller::new(Config::ZAK110, &mut storage, &model);
        let mut lines = 0;
        for k in 0..selftest::TICKS {
            let (s, sensors) = selftest::inputs(k);
            let o = ctl.tick(&s, &sensors);
            if (k + 1) % 100 != 0 {
                continue;
            }
            let head = format!("health {tag} tick {}:", k + 1);
            let line = text
                .lines()
                .find(|l| l.contains(&head))
                .unwrap_or_else(|| panic!("no {head}\n{text}"));
            let uvw: Vec<f32> = line
                .split("u v w ")
                .nth(1)
                .unwrap()
                .split(" m/s")
                .next()
                .unwrap()
                .split_whitespace()
                .map(|v| v.parse().unwrap())
                .collect();
            assert_eq!(
                uvw.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
                o.estimate.nu[..3]
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>(),
                "{line}"
            );
            lines += 1;
        }
        assert_eq!(lines, 6);
    }
}

#[test]
#[ignore = "needs qemu-system-arm, gcc and the thumbv7em-none-eabihf target; .ci/run runs it with --ignored"]
fn the_link_on_the_mps2_uart_matches_the_host_bit_for_bit() {
    require_tools();
    let ws = workspace();
    let target = ws.join("target/mcu-link");
    let st = image_build(&ws, &[("CARGO_TARGET_DIR", target.as_os_str())])
        .args(["--features", "link"])
        .status()
        .unwrap();
    assert!(st.success(), "building the link image failed");
    link::link_matches_the_host(
        &target.join("thumbv7em-none-eabihf/mcu/mcu"),
        "mps2-an386",
        &ws.join("firmware-sim/models/zak110_ss.rvnt"),
        "mps2-an386",
    );
}

#[test]
#[ignore = "needs qemu-system-arm, gcc and the thumbv7em-none-eabihf target; .ci/run runs it with --ignored"]
fn the_link_on_the_stm32f405_usart_matches_the_host_bit_for_bit() {
    require_tools();
    let ws = workspace();
    let elf = link::stm32_image(&ws);
    link::link_matches_the_host(
        &elf,
        "netduinoplus2",
        &ws.join("firmware-sim/models/bluerov2_heavy_ss.rvnt"),
        "stm32f405",
    );
}
