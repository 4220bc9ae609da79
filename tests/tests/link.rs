//! The MAVLink link on the host: malformed input changes no estimate;
//! `rovnet-sim --mavlink` over UDP and `rovnet-sim --replay` send, byte
//! for byte, what the link and controller compute here; the scripted
//! stream's frames read back as pymavlink decoded them (a fixture).

use rovnet_tests::link::{
    bursts, decode_output, malformed, pressure_stops, reference, reference_ticks, stream,
};
use rovnet_tests::{binary, workspace};
use std::net::UdpSocket;
use std::process::{Command, Stdio};
use std::time::Duration;

fn model(name: &str) -> Vec<u8> {
    std::fs::read(workspace().join("firmware-sim/models").join(name)).unwrap()
}

#[test]
fn malformed_input_changes_no_estimate_and_the_health_line_says_what_was_dropped() {
    let ticks = 300;
    let base = stream(ticks, |k, id| {
        (100..150).contains(&k) && id == onboard::link::ids::SCALED_PRESSURE2
    });
    let m = model("zak110_ss.rvnt");
    let (vc, _) = decode_output(&reference(&base, &m));
    for seed in [1u32, 0x5EED, 77] {
        let bad = malformed(&base, seed);
        let (vh, th) = decode_output(&reference(&bad, &m));
        assert_eq!(vh.len(), ticks);
        let first = vh.iter().zip(&vc).position(|(a, b)| a != b);
        assert!(
            first.is_none(),
            "seed {seed}: the estimate of tick {first:?} changed; health {th:?}"
        );
        assert!(
            th.iter().any(|t| t.contains("crc") && t.contains("junk")),
            "{th:?}"
        );
        assert!(th.iter().any(|t| t.contains("old")), "{th:?}");
        assert!(th.iter().any(|t| t.contains("stale:baro")), "{th:?}");
    }
}

#[test]
fn rovnet_sim_over_udp_sends_the_hosts_frames_bit_for_bit() {
    let ticks = onboard::link::script::TICKS;
    let pieces = bursts(ticks, pressure_stops);
    let want = reference_ticks(&pieces.concat(), &model("bluerov2_heavy_ss.rvnt"));
    // A free port for rovnet-sim to listen on.
    let port = UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let mut sim = Command::new(binary("firmware-sim", "rovnet-sim"))
        .args(["--mavlink", &format!("udpin:127.0.0.1:{port}")])
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(Duration::from_secs(10)))
        .unwrap();
    let to = format!("127.0.0.1:{port}");
    let mut got = vec![];
    let mut buf = vec![0u8; 65536];
    // Burst by burst, in step: burst k + 1 closes tick k, whose frames
    // (and, first, the heartbeat) come back before the next burst goes.
    let mut expected = 0usize;
    for (k, piece) in pieces.iter().enumerate() {
        let sent = std::time::Instant::now();
        loop {
            sock.send_to(piece, &to).unwrap();
            // rovnet-sim may not listen yet: the first burst is sent again
            // until its heartbeat answers.
            if k > 0
                || sock
                    .recv_from(&mut buf)
                    .map(|(n, _)| got.extend_from_slice(&buf[..n]))
                    .is_ok()
            {
                break;
            }
            assert!(
                sent.elapsed() < Duration::from_secs(20),
                "rovnet-sim does not answer"
            );
        }
        expected += want[k.min(want.len() - 1)].len() * (k > 0) as usize;
        let total: usize = want[..=k.min(want.len() - 1)].iter().map(Vec::len).sum();
        while got.len() < total {
            let (n, _) = sock.recv_from(&mut buf).expect("the tick's frames");
            got.extend_from_slice(&buf[..n]);
        }
    }
    let _ = expected;
    let _ = sim.kill();
    let _ = sim.wait();
    let want = want.concat();
    assert_eq!(got.len(), want.len());
    assert!(got == want, "rovnet-sim's frames differ from the host's");
    let (v, t) = decode_output(&got);
    assert_eq!(v.len(), ticks);
    assert!(t.iter().any(|l| l.contains("stale:baro")), "{t:?}");
}

/// The scripted stream's first 40 ticks as a `.tlog` (every frame of
/// bursts 0..=40, each stamped 1 ms after the one before it).
fn fixture_tlog() -> Vec<u8> {
    let mut seq = 0u8;
    let mut out = vec![];
    let mut t = onboard::link::script::DVL_EPOCH_US;
    for k in 0..=40 {
        let mut b = heapless::Vec::<u8, { onboard::link::script::BURST_CAP }>::new();
        onboard::link::script::burst(k, &mut seq, &mut b);
        for f in rovnet_tests::link::frames(&b) {
            out.extend_from_slice(&t.to_be_bytes());
            out.extend_from_slice(&f);
            t += 1000;
        }
    }
    out
}

/// A field of a pymavlink message as `f64` (`None`: absent).
fn field(m: &serde_json::Value, name: &str) -> f64 {
    m["fields"][name]
        .as_f64()
        .unwrap_or_else(|| panic!("no field {name} in {m}"))
}

#[test]
fn the_scripted_stream_and_the_estimate_read_as_pymavlink_read_them() {
    let dir = workspace().join("tests/fixtures/link");
    let script = fixture_tlog();
    let sim = || {
        let out = tempfile::tempdir().unwrap();
        let est = out.path().join("estimate.tlog");
        let input = out.path().join("script.tlog");
        std::fs::write(&input, &script).unwrap();
        let st = Command::new(binary("firmware-sim", "rovnet-sim"))
            .arg("--replay")
            .arg(&input)
            .arg("--out")
            .arg(&est)
            .output()
            .unwrap();
        assert!(
            st.status.success(),
            "{}",
            String::from_utf8_lossy(&st.stderr)
        );
        let text = String::from_utf8_lossy(&st.stdout).to_string();
        (std::fs::read(&est).unwrap(), text)
    };
    let (estimate, text) = sim();
    if std::env::var_os("ROVNET_WRITE_FIXTURES").is_some() {
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("script.tlog"), &script).unwrap();
        std::fs::write(dir.join("estimate.tlog"), &estimate).unwrap();
        eprintln!("wrote the fixtures; now: python3 scripts/link_fixture_pymavlink.py tests/fixtures/link");
        return;
    }
    assert!(text.contains("40 ticks"), "{text}");
    // The script and the estimator make the fixtures' bytes.
    assert!(script == std::fs::read(dir.join("script.tlog")).unwrap(), "the scripted stream changed: ROVNET_WRITE_FIXTURES=1 and scripts/link_fixture_pymavlink.py");
    assert!(
        estimate == std::fs::read(dir.join("estimate.tlog")).unwrap(),
        "the replay's frames changed"
    );
    // The replay is the host's reference, less the tlog records' stamps.
    let frames: Vec<u8> = std::fs::read(dir.join("script.tlog")).unwrap();
    let raw = strip(&frames);
    let want = reference(&raw, &model("bluerov2_heavy_ss.rvnt"));
    assert!(
        strip(&estimate) == want,
        "the replay differs from the host's link"
    );
    // pymavlink's decoding of the stream: every frame, no bad one, and
    // the fields the link reads equal to the link's decoding.
    let py: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("script.pymavlink.json")).unwrap())
            .unwrap();
    assert_eq!(py["bad_frames"], 0);
    let msgs = py["messages"].as_array().unwrap();
    let ours = rovnet_tests::link::frames(&raw);
    assert_eq!(
        msgs.len(),
        ours.len(),
        "pymavlink read another number of frames"
    );
    let mut checked = std::collections::BTreeMap::<String, usize>::new();
    for (m, f) in msgs.iter().zip(&ours) {
        let id = rovnet_tests::link::msgid(f);
        assert_eq!(m["id"].as_u64().unwrap() as u32, id);
        let Some(p) = decoded(f) else { continue };
        use onboard::link::Message as M;
        match p {
            M::Attitude {
                time_ms,
                attitude,
                rates,
            } => {
                assert_eq!(field(m, "time_boot_ms") as u32, time_ms);
                for (k, n) in ["roll", "pitch", "yaw"].iter().enumerate() {
                    assert_eq!(field(m, n) as f32, attitude[k], "{m}");
                }
                for (k, n) in ["rollspeed", "pitchspeed", "yawspeed"].iter().enumerate() {
                    assert_eq!(field(m, n) as f32, rates[k], "{m}");
                }
            }
            M::Imu { time_us, gyro, id } => {
                let t = if id == onboard::link::ids::RAW_IMU {
                    field(m, "time_usec") as u64
                } else {
                    field(m, "time_boot_ms") as u64 * 1000
                };
                assert_eq!(t, time_us);
                for (k, n) in ["xgyro", "ygyro", "zgyro"].iter().enumerate() {
                    assert_eq!(field(m, n) as f32 * 1e-3, gyro[k], "{m}");
                }
            }
            M::Pressure { time_ms, hpa } => {
                assert_eq!(field(m, "time_boot_ms") as u32, time_ms);
                assert_eq!(field(m, "press_abs") as f32, hpa);
            }
            M::Servo { time_us, pwm, port } => {
                assert_eq!(field(m, "time_usec") as u32, time_us);
                assert_eq!(field(m, "port") as u8, port);
                for k in 0..16 {
                    assert_eq!(
                        field(m, &format!("servo{}_raw", k + 1)) as u16,
                        pwm[k],
                        "{m}"
                    );
                }
            }
            M::PositionDelta {
                time_us,
                dt_us,
                delta,
                confidence,
            } => {
                assert_eq!(field(m, "time_usec") as u64, time_us);
                assert_eq!(field(m, "time_delta_usec") as u64, dt_us);
                assert_eq!(field(m, "confidence") as f32, confidence);
                let d = m["fields"]["position_delta"].as_array().unwrap();
                for k in 0..3 {
                    assert_eq!(d[k].as_f64().unwrap() as f32, delta[k]);
                }
            }
            _ => {}
        }
        *checked
            .entry(m["type"].as_str().unwrap().to_string())
            .or_default() += 1;
    }
    for t in [
        "ATTITUDE",
        "RAW_IMU",
        "SCALED_IMU2",
        "SCALED_PRESSURE2",
        "SERVO_OUTPUT_RAW",
        "VISION_POSITION_DELTA",
    ] {
        assert!(
            checked.get(t).copied().unwrap_or(0) >= 20,
            "{t}: {checked:?}"
        );
    }
    // pymavlink's decoding of the estimator's frames.
    let py: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("estimate.pymavlink.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(py["bad_frames"], 0);
    let vse: Vec<&serde_json::Value> = py["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["type"] == "VISION_SPEED_ESTIMATE")
        .collect();
    let (ours, texts) = decode_output(&want);
    assert_eq!(vse.len(), ours.len());
    for (m, p) in vse.iter().zip(&ours) {
        let f = |i: usize| f32::from_le_bytes(p[i..i + 4].try_into().unwrap());
        assert_eq!(
            field(m, "usec") as u64,
            u64::from_le_bytes(p[..8].try_into().unwrap())
        );
        for (k, n) in ["x", "y", "z"].iter().enumerate() {
            assert_eq!(field(m, n) as f32, f(8 + 4 * k), "{m}");
        }
        let cov = m["fields"]["covariance"].as_array().unwrap();
        for k in 0..9 {
            assert_eq!(cov[k].as_f64().unwrap() as f32, f(20 + 4 * k));
        }
        assert_eq!(field(m, "reset_counter") as u8, p[56]);
    }
    let st: Vec<&str> = py["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| m["type"] == "STATUSTEXT")
        .map(|m| m["fields"]["text"].as_str().unwrap())
        .collect();
    assert_eq!(st, texts);
}

/// The frames of a `.tlog`, without the records' stamps.
fn strip(tlog: &[u8]) -> Vec<u8> {
    let mut out = vec![];
    let mut i = 0;
    while i + 10 <= tlog.len() {
        let f = &tlog[i + 8..];
        let len = if f[0] == 0xFD { 12 } else { 8 } + f[1] as usize;
        out.extend_from_slice(&f[..len]);
        i += 8 + len;
    }
    out
}

/// A frame the link decodes, decoded by the link.
fn decoded(f: &[u8]) -> Option<onboard::link::Message> {
    let mut p = onboard::link::Parser::new();
    let mut d = onboard::link::Drops::default();
    // A frame and a start byte after it (an undecoded one needs it).
    let mut b = f.to_vec();
    b.push(0xFD);
    p.push(&b, &mut d);
    let fr = p.next_frame(&mut d)?;
    Some(onboard::link::decode(fr.msgid, &fr.padded()))
}
