//! The MAVLink link through each image's UART under QEMU (mps2-an386's
//! UART0, the STM32F405's USART1 on netduinoplus2, both on a TCP socket):
//! the scripted 90-s stream with its 60-s DVL dropout, made malformed
//! (noise, cut and corrupt frames, wrong lengths, a 10× flood, repeated
//! and out-of-order time stamps) and with the pressure sensor stopping for
//! 20 s, gives byte for byte the frames the host's link sends for it, and
//! the estimates of the clean stream. Every link tick is counted by the
//! repository's QEMU plugin: the largest is printed and held to a budget.

use rovnet_tests::link::{decode_output, malformed, reference, stream, uart_stream};
use rovnet_tests::workspace;
use std::io::{Read, Write};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Instructions one link tick (its inputs, the controller's estimate, its
/// frames) may take at most: the controller's tick budget (5,000) twice
/// over. The parsing happens between ticks, byte by byte as bytes arrive,
/// so no input, however malformed or dense, adds to a tick; a tick with a
/// health line costs the most.
const LINK_TICK_BUDGET: u64 = 10_000;

/// What a run through an image gave.
struct Run {
    out: Vec<u8>,
    ticks: Vec<u64>,
    qemu: String,
}

/// Runs `elf` on `machine` with the link on its first serial port (a TCP
/// socket here), sends `input` once the image's heartbeat arrived, and
/// collects `want` bytes of its frames and every tick's instruction count.
fn run_link(elf: &Path, machine: &str, input: &[u8], ticks: usize, want: usize) -> Run {
    let ws = workspace();
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let qemu_out = tempfile::NamedTempFile::new().unwrap();
    let child = Command::new("bash")
        .arg(ws.join("crates/mcu/tools/qemu-insn/count.sh"))
        .arg(elf)
        .args(["bench_link_begin", "bench_link_end", machine, "--"])
        .args(["-serial", &format!("tcp:127.0.0.1:{port}")])
        .args([
            "-semihosting-config",
            &format!("enable=on,target=native,arg=mcu,arg=link,arg=ticks={ticks}"),
        ])
        .env("QEMU_STDOUT", qemu_out.path())
        .env("QEMU_TIMEOUT", "300")
        .stdout(Stdio::piped())
        .spawn()
        .expect("bash");
    listener.set_nonblocking(false).unwrap();
    let (mut sock, _) = listener
        .accept()
        .expect("QEMU connects to the serial socket");
    sock.set_read_timeout(Some(Duration::from_secs(60)))
        .unwrap();
    // The image's heartbeat first: its UART is up.
    let mut out = vec![0u8; 21];
    sock.read_exact(&mut out).expect("the image's heartbeat");
    let mut writer = sock.try_clone().unwrap();
    let input = input.to_vec();
    let feeder = std::thread::spawn(move || {
        for chunk in input.chunks(4096) {
            if writer.write_all(chunk).is_err() {
                break;
            }
        }
    });
    let start = Instant::now();
    let mut buf = [0u8; 4096];
    while out.len() < want && start.elapsed() < Duration::from_secs(280) {
        match sock.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(e) => panic!("reading the image's frames: {e} after {} B", out.len()),
        }
    }
    let text = child.wait_with_output().unwrap();
    let _ = feeder.join();
    let counts = String::from_utf8_lossy(&text.stdout).to_string();
    assert!(text.status.success(), "count.sh failed: {counts}");
    let ticks: Vec<u64> = counts
        .lines()
        .filter_map(|l| l.strip_prefix("insn_count #"))
        .map(|l| l.split_whitespace().nth(1).unwrap().parse().unwrap())
        .collect();
    Run {
        out,
        ticks,
        qemu: std::fs::read_to_string(qemu_out.path()).unwrap(),
    }
}

/// The link test on one image.
pub fn link_matches_the_host(elf: &Path, machine: &str, model: &Path, tag: &str) {
    let ticks = onboard::link::script::TICKS;
    let base = stream(ticks, uart_stream);
    let bad = malformed(&base, 0x5EED);
    let model = std::fs::read(model).unwrap();
    let host = reference(&bad, &model);
    let clean = reference(&base, &model);
    let (vh, th) = decode_output(&host);
    let (vc, _) = decode_output(&clean);
    assert_eq!(vh.len(), ticks);
    assert_eq!(vc.len(), ticks);
    let first = vh.iter().zip(&vc).position(|(a, b)| a != b);
    assert!(
        first.is_none(),
        "{tag}: the malformed stream changed the estimate of tick {first:?}"
    );
    assert!(
        th.iter().any(|t| t.contains("crc") && t.contains("junk")),
        "{th:?}"
    );
    assert!(th.iter().any(|t| t.contains("stale:baro")), "{th:?}");
    let r = run_link(elf, machine, &bad, ticks, host.len());
    assert_eq!(r.out.len(), host.len(), "{tag}: {}", r.qemu);
    assert!(
        r.out == host,
        "{tag}: the image's frames differ from the host's"
    );
    assert_eq!(r.ticks.len(), ticks, "{tag}: ticks counted");
    let max = *r.ticks.iter().max().unwrap();
    let mut sorted = r.ticks.clone();
    sorted.sort_unstable();
    let stack: usize = r
        .qemu
        .lines()
        .find_map(|l| l.strip_prefix("STACK "))
        .unwrap_or_else(|| panic!("no STACK line: {}", r.qemu))
        .trim()
        .parse()
        .unwrap();
    println!(
        "mcu-link {tag}: {ticks} ticks identical to the host; link tick insns median {} max {max}; stack {stack} B; {} B in, {} B out",
        sorted[sorted.len() / 2],
        bad.len(),
        host.len()
    );
    assert!(
        max <= LINK_TICK_BUDGET,
        "{tag}: a link tick took {max} instructions"
    );
}

/// The images' paths: mps2-an386's (built by the caller) and the
/// STM32F405's, built here into its own target directory.
pub fn stm32_image(ws: &Path) -> PathBuf {
    let target = ws.join("target/mcu-stm32");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let st = Command::new(cargo)
        .current_dir(ws)
        .args([
            "build",
            "-q",
            "-p",
            "mcu",
            "--profile",
            "mcu",
            "--target",
            "thumbv7em-none-eabihf",
            "--features",
            "stm32f405",
            "--bin",
            "mcu-stm32",
        ])
        .env("CARGO_TARGET_DIR", &target)
        .status()
        .unwrap();
    assert!(st.success(), "building the STM32F405 image failed");
    target.join("thumbv7em-none-eabihf/mcu/mcu-stm32")
}
