use super::script::{self, burst, BURST_CAP};
use super::*;

/// A thrust map for the tests: X from output 1, Z from 2, N from 3,
/// 0.1 N per µs from neutral.
#[derive(Debug)]
pub(super) struct Lin;
impl ThrustMap for Lin {
    fn wrench(&self, pwm: &[u16; 16]) -> Option<[f32; 6]> {
        let f = |i: usize| (pwm[i] as f32 - 1500.0) * 0.1;
        Some([f(0), 0.0, f(1), 0.0, 0.0, f(2)])
    }
}

fn stream(ticks: core::ops::Range<usize>) -> Vec<u8> {
    let mut seq = 0u8;
    let mut all = vec![];
    for k in ticks {
        let mut b = heapless::Vec::<u8, BURST_CAP>::new();
        burst(k, &mut seq, &mut b);
        assert!(
            b.len() < BURST_CAP - 64,
            "burst {k} nearly full: {}",
            b.len()
        );
        all.extend_from_slice(&b);
    }
    all
}

/// Feeds `bytes` in pieces of `chunk` and returns every tick's inputs.
fn run(link: &mut Link<Lin>, bytes: &[u8], chunk: usize) -> Vec<Inputs> {
    let mut out = vec![];
    for piece in bytes.chunks(chunk.max(1)) {
        let mut rest = piece;
        loop {
            let n = link.feed(rest);
            rest = &rest[n..];
            if !link.tick_due() {
                break;
            }
            while link.tick_due() {
                out.push(link.inputs());
            }
        }
        assert!(rest.is_empty());
    }
    out
}

fn bits(i: &[Inputs]) -> Vec<Vec<u32>> {
    i.iter()
        .map(|x| {
            let s = &x.sensors;
            let mut v: Vec<u32> = x.tau.iter().map(|f| f.to_bits()).collect();
            v.push(x.time_us as u32);
            for o in [s.dvl, s.ahrs.map(|a| a.attitude), s.ahrs.map(|a| a.rates)] {
                v.extend(o.map_or([u32::MAX; 3], |a| a.map(f32::to_bits)));
            }
            v.push(s.depth.map_or(u32::MAX, f32::to_bits));
            v
        })
        .collect()
}

#[test]
fn checksum_is_mcrf4xx() {
    // The check value of CRC-16/MCRF4XX.
    let c = b"123456789"
        .iter()
        .fold(0xFFFF, |c, b| frame::crc_accumulate(c, *b));
    assert_eq!(c, 0x6F91);
}

#[test]
fn the_script_decodes_to_what_it_encodes() {
    let bytes = stream(0..41);
    let mut link = Link::new(LinkConfig::DEFAULT, Lin);
    let ins = run(&mut link, &bytes, 4096);
    // 41 bursts: the 41st ATTITUDE closes the 40th tick.
    assert_eq!(ins.len(), 40);
    let h = link.health();
    assert_eq!(
        h.drops.crc + h.drops.size + h.drops.junk + h.drops.old,
        0,
        "{h:?}"
    );
    // The last (undecoded) frame waits for the byte after it.
    assert_eq!(h.drops.unknown, 41 * 3 - 1);
    for (k, i) in ins.iter().enumerate() {
        let t = k as f32 * 0.1;
        let a = i.sensors.ahrs.expect("attitude every tick");
        assert_eq!(a.attitude, script::attitude(t));
        assert_eq!(
            i.time_us,
            (script::BOOT_MS as u64 + 100 * (k as u64 + 1)) * 1000
        );
        let d = i.sensors.depth.unwrap();
        assert!((d - script::depth(t)).abs() < 1e-3, "{d}");
        let p = script::pwm(t);
        let want = [(p[0] as f32 - 1500.0) * 0.1, (p[1] as f32 - 1500.0) * 0.1];
        assert_eq!(&i.tau[..2], &want[..]);
        match i.sensors.dvl {
            Some(v) => {
                assert_eq!(k % 2, 0);
                let w = script::velocity(t);
                for j in 0..3 {
                    assert!((v[j] - w[j]).abs() < 1e-5, "tick {k}: {v:?} {w:?}");
                }
            }
            None => assert_eq!(k % 2, 1),
        }
    }
}

#[test]
fn any_chunking_gives_the_same_ticks() {
    let bytes = stream(0..30);
    let whole = run(
        &mut Link::new(LinkConfig::DEFAULT, Lin),
        &bytes,
        bytes.len(),
    );
    for chunk in [1, 2, 7, 63, 280, 281] {
        let got = run(&mut Link::new(LinkConfig::DEFAULT, Lin), &bytes, chunk);
        assert_eq!(bits(&got), bits(&whole), "chunks of {chunk}");
    }
}

/// Splits a stream into its frames (it has no junk).
fn frames(bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut v = vec![];
    let mut i = 0;
    while i < bytes.len() {
        let len = if bytes[i] == STX_V2 { 12 } else { 8 } + bytes[i + 1] as usize;
        v.push(bytes[i..i + len].to_vec());
        i += len;
    }
    v
}

#[test]
fn bad_input_between_frames_changes_nothing_and_is_counted() {
    let clean = stream(0..60);
    let want = run(&mut Link::new(LinkConfig::DEFAULT, Lin), &clean, 97);
    let fr = frames(&clean);
    let mut bad = vec![];
    let mut x = 12345u32;
    let mut rnd = || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    let (mut junk, mut crcs, mut sizes, mut olds) = (0u32, 0u32, 0u32, 0u32);
    for (i, f) in fr.iter().enumerate() {
        let id = if f[0] == STX_V2 {
            u32::from_le_bytes([f[7], f[8], f[9], 0])
        } else {
            f[5] as u32
        };
        // A corrupt copy of a frame the link does not decode cannot be
        // told from a real one: it is passed over, uncounted as corrupt.
        let known = messages::spec(id).is_some() as u32;
        match i % 7 {
            // Noise without start markers.
            0 => {
                for _ in 0..(rnd() % 40) {
                    bad.push((rnd() % 0xFC) as u8);
                    junk += 1;
                }
            }
            // A truncated copy, then the frame.
            1 if f.len() > 14 => {
                bad.extend_from_slice(&f[..f.len() / 2]);
                crcs += known;
            }
            // A copy with a flipped payload bit.
            2 => {
                let mut g = f.clone();
                let j = g.len() - 3;
                g[j] ^= 0x10;
                bad.extend_from_slice(&g);
                crcs += known;
            }
            // A repeat (a flood of duplicates), dropped by its time stamp.
            3 if id == ids::ATTITUDE => {
                for _ in 0..9 {
                    bad.extend_from_slice(f);
                    olds += 1;
                }
            }
            // A valid checksum over a payload too long for its message.
            4 => {
                let mut p = [0x55u8; 70];
                p[0] = 1;
                let mut g = heapless::Vec::<u8, 96>::new();
                encode_v2(&mut g, 0, 1, 1, ids::ATTITUDE, 39, &p);
                bad.extend_from_slice(&g);
                sizes += 1;
            }
            _ => {}
        }
        bad.extend_from_slice(f);
    }
    let mut link = Link::new(LinkConfig::DEFAULT, Lin);
    let got = run(&mut link, &bad, 61);
    assert_eq!(bits(&got), bits(&want));
    let d = link.health().drops;
    // Every corrupt or cut frame, and the odd start marker in a payload
    // that, searched again, looks like the start of a known frame.
    assert!(d.crc >= crcs && d.crc <= crcs + crcs / 10, "{d:?} {crcs}");
    assert_eq!(d.size, sizes, "{d:?}");
    assert_eq!(d.old, olds, "{d:?}");
    // Junk: the noise, and the bytes of each truncated or corrupt
    // candidate after its start byte that start no frame.
    assert!(d.junk >= junk, "{d:?} {junk}");
}

#[test]
fn unknown_flags_and_signed_frames() {
    let mut p = heapless::Vec::<u8, 128>::new();
    let pay = script::payload::attitude(script::BOOT_MS, [0.1, 0.2, 0.3], [0.0; 3]);
    encode_v2(&mut p, 0, 1, 1, ids::ATTITUDE, 39, &pay);
    // Signed: set the flag, recompute the checksum, add 13 signature bytes.
    let mut signed = p.to_vec();
    signed[2] = 0x01;
    let n = signed.len();
    let c = crc(&signed[1..n - 2], 39).to_le_bytes();
    signed[n - 2..].copy_from_slice(&c);
    signed.extend_from_slice(&[0xAB; 13]);
    let mut link = Link::new(LinkConfig::DEFAULT, Lin);
    assert_eq!(link.feed(&signed), signed.len());
    assert_eq!(link.health().drops.frames, 1);
    // An unknown incompatibility flag: not a frame.
    let mut other = p.to_vec();
    other[2] = 0x04;
    link.feed(&other);
    let d = link.health().drops;
    assert_eq!(d.frames, 1, "{d:?}");
    assert!(d.junk >= 1);
}

#[test]
fn attitude_out_of_order_gaps_and_reboots() {
    let att = |ms: u32| {
        let mut b = heapless::Vec::<u8, 64>::new();
        let p = script::payload::attitude(ms, [0.0; 3], [0.0; 3]);
        encode_v2(&mut b, 0, 1, 1, ids::ATTITUDE, 39, &p);
        b.to_vec()
    };
    let mut link = Link::new(LinkConfig::DEFAULT, Lin);
    let ticks = |link: &mut Link<Lin>, ms: u32| run(link, &att(ms), 1000).len();
    assert_eq!(ticks(&mut link, 1000), 0);
    assert_eq!(ticks(&mut link, 1050), 0);
    assert_eq!(ticks(&mut link, 1100), 1);
    // Older, or repeated: dropped.
    assert_eq!(ticks(&mut link, 1090), 0);
    assert_eq!(ticks(&mut link, 1100), 0);
    assert_eq!(link.health().drops.old, 2);
    // A 0.5-s gap: caught up tick by tick.
    assert_eq!(ticks(&mut link, 1600), 5);
    // A 60-s gap: one tick, re-anchored, counted.
    assert_eq!(ticks(&mut link, 61_600), 1);
    assert_eq!(ticks(&mut link, 61_700), 1);
    assert_eq!(link.health().drops.clock_jumps, 1);
    // One frame from long ago (a replay): dropped.
    assert_eq!(ticks(&mut link, 500), 0);
    assert_eq!(link.health().drops.old, 3);
    // A reboot: three in a row, in order, and the clock starts again.
    assert_eq!(ticks(&mut link, 100), 0);
    assert_eq!(ticks(&mut link, 200), 0);
    assert_eq!(ticks(&mut link, 300), 0);
    assert_eq!(ticks(&mut link, 400), 1);
    assert_eq!(link.health().drops.clock_jumps, 2);
    assert_eq!(link.health().drops.old, 5);
}

#[test]
fn own_frames_are_an_echo() {
    let mut b = heapless::Vec::<u8, 64>::new();
    let p = script::payload::attitude(100, [0.0; 3], [0.0; 3]);
    let c = LinkConfig::DEFAULT;
    encode_v2(&mut b, 0, c.sysid, c.compid, ids::ATTITUDE, 39, &p);
    let mut link = Link::new(c, Lin);
    link.feed(&b);
    assert_eq!(link.health().drops.own, 1);
    assert_eq!(link.health().drops.frames, 0);
}

#[test]
fn random_bytes_never_panic() {
    let mut x = 0x9E37_79B9u32;
    let mut link = Link::new(LinkConfig::DEFAULT, Lin);
    let mut buf = [0u8; 4096];
    for round in 0..200 {
        for b in buf.iter_mut() {
            x ^= x << 13;
            x ^= x >> 17;
            x ^= x << 5;
            // Many start markers, to reach every state.
            *b = if x.is_multiple_of(5) {
                STX_V2
            } else if x.is_multiple_of(7) {
                STX_V1
            } else {
                x as u8
            };
        }
        let n = (round * 37) % 4096 + 1;
        let mut rest = &buf[..n];
        while !rest.is_empty() {
            let k = link.feed(rest);
            rest = &rest[k..];
            while link.tick_due() {
                let i = link.inputs();
                let mut o = heapless::Vec::<u8, 256>::new();
                link.emit(&i, &super::tests_output::out(0), &mut o);
            }
        }
    }
}
