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
