//! The MAVLink link's test streams and the host's reference: the scripted
//! stream (`onboard::link::script`), a malformed copy of it, and what the
//! link and controller on the host send back for a stream, byte for byte.

use onboard::link::{script, thrusters::Thrusters, Link, LinkConfig, STX_V2};
use onboard::{Config, Controller, ModelStorage};

/// Bursts `0..ticks`, and the next burst's `ATTITUDE`, which closes the
/// last tick: `ticks` ticks in all, one piece per burst. `drop` says which
/// (tick, message id) frames to leave out (a sensor that stops).
pub fn bursts(ticks: usize, drop: impl Fn(usize, u32) -> bool) -> Vec<Vec<u8>> {
    let mut seq = 0u8;
    let mut all = vec![];
    for k in 0..=ticks {
        let mut b = heapless::Vec::<u8, { script::BURST_CAP }>::new();
        script::burst(k, &mut seq, &mut b);
        let mut piece = vec![];
        for f in frames(&b) {
            if k == ticks {
                piece.extend_from_slice(&f);
                break;
            }
            if !drop(k, msgid(&f)) {
                piece.extend_from_slice(&f);
            }
        }
        all.push(piece);
    }
    all
}

/// [`bursts`] as one stream.
pub fn stream(ticks: usize, drop: impl Fn(usize, u32) -> bool) -> Vec<u8> {
    bursts(ticks, drop).concat()
}

/// The pressure sensor stops for 20 s in the tests' streams.
pub fn pressure_stops(k: usize, id: u32) -> bool {
    (400..600).contains(&k) && id == onboard::link::ids::SCALED_PRESSURE2
}

/// [`pressure_stops`], and no frames of messages the link does not
/// decode: the stream the MCU tests send through a UART, which QEMU
/// delivers a byte at a time (a few kB/s).
pub fn uart_stream(k: usize, id: u32) -> bool {
    pressure_stops(k, id) || script::UNDECODED.iter().any(|u| u.0 == id)
}

/// A stream's frames (one without junk).
pub fn frames(bytes: &[u8]) -> Vec<Vec<u8>> {
    let mut v = vec![];
    let mut i = 0;
    while i + 1 < bytes.len() {
        let len = if bytes[i] == STX_V2 { 12 } else { 8 } + bytes[i + 1] as usize;
        v.push(bytes[i..(i + len).min(bytes.len())].to_vec());
        i += len;
    }
    v
}

/// A frame's message id.
pub fn msgid(f: &[u8]) -> u32 {
    if f[0] == STX_V2 {
        u32::from_le_bytes([f[7], f[8], f[9], 0])
    } else {
        f[5] as u32
    }
}

/// `clean` with bad input between its frames (seeded): noise, cut and
/// corrupt copies of frames, frames of a valid checksum and a wrong
/// length, every frame of one tick in 50 sent ten times (a flood at ten times
/// the rate, the copies' time stamps repeated), and `ATTITUDE`s of earlier
/// ticks sent again (out of order). None of it may change what the link
/// decodes.
pub fn malformed(clean: &[u8], seed: u32) -> Vec<u8> {
    let mut x = seed | 1;
    let mut rnd = move || {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        x
    };
    let mut out = vec![];
    let mut old_attitude: Option<Vec<u8>> = None;
    let fr = frames(clean);
    let mut tick = 0usize;
    for (i, f) in fr.iter().enumerate() {
        let id = msgid(f);
        if id == onboard::link::ids::ATTITUDE {
            tick += 1;
        }
        match rnd() % 23 {
            0 => {
                for _ in 0..rnd() % 32 {
                    out.push(rnd() as u8);
                }
            }
            1 => out.extend_from_slice(&f[..f.len() / 2]),
            2 => {
                let mut g = f.clone();
                let j = 6 + (rnd() as usize) % (g.len() - 8);
                g[j] ^= 1 << (rnd() % 8);
                out.extend_from_slice(&g);
            }
            3 => {
                let mut p = [0u8; 80];
                p[0] = 1;
                let mut g = heapless::Vec::<u8, 128>::new();
                onboard::link::encode_v2(&mut g, 7, 1, 1, id, spec_extra(id), &p);
                out.extend_from_slice(&g);
            }
            4 => {
                if let Some(a) = &old_attitude {
                    out.extend_from_slice(a);
                }
            }
            _ => {}
        }
        // A flood: every frame of one tick in 50 sent ten times.
        let copies = if tick % 50 == 7 { 10 } else { 1 };
        for _ in 0..copies {
            out.extend_from_slice(f);
        }
        if id == onboard::link::ids::ATTITUDE && i % 3 == 0 {
            old_attitude = Some(f.clone());
        }
    }
    // Idle line at the end (zeros, no start marker): a frame cut short
    // just before the last one is then resolved, and the last one read.
    out.extend_from_slice(&[0u8; 300]);
    out
}

fn spec_extra(id: u32) -> u8 {
    onboard::link::SPECS
        .iter()
        .find(|s| s.id == id)
        .map_or(0, |s| s.crc_extra)
}

/// What the link on the host sends for `stream`, flying `model` (a model
/// file) with the generic kernels: a heartbeat, then each tick's frames.
pub fn reference(stream: &[u8], model: &[u8]) -> Vec<u8> {
    reference_ticks(stream, model).concat()
}

/// [`reference`], one piece for the heartbeat and one per tick.
pub fn reference_ticks(stream: &[u8], model: &[u8]) -> Vec<Vec<u8>> {
    let mut storage = Box::new(ModelStorage::placeholder());
    let mut ctl = Controller::new(Config::ZAK110, &mut storage, model);
    assert!(ctl.has_model(), "the model does not fly");
    let mut link = Link::new(
        LinkConfig::DEFAULT,
        Thrusters::of(&dynamics::HEAVY_THRUSTERS),
    );
    let mut out = vec![];
    let mut frames = heapless::Vec::<u8, 192>::new();
    link.heartbeat(&mut frames);
    out.push(frames.to_vec());
    let mut rest = stream;
    loop {
        let n = link.feed(rest);
        rest = &rest[n..];
        // Without a tick due, `feed` took everything and parsed it all.
        if !link.tick_due() {
            break;
        }
        while link.tick_due() {
            let i = link.inputs();
            let o = ctl.estimate(i.tau, &i.sensors);
            frames.clear();
            link.emit(&i, &o, &mut frames);
            out.push(frames.to_vec());
        }
    }
    out
}

/// The `VISION_SPEED_ESTIMATE` payloads (zero-padded to 57 bytes) and the
/// `STATUSTEXT` texts in a stream of frames.
pub fn decode_output(bytes: &[u8]) -> (Vec<Vec<u8>>, Vec<String>) {
    let mut p = onboard::link::Parser::new();
    let mut d = onboard::link::Drops::default();
    let (mut v, mut t) = (vec![], vec![]);
    let mut rest = bytes;
    while !rest.is_empty() {
        let n = p.push(rest, &mut d);
        rest = &rest[n..];
        while let Some(f) = p.next_frame(&mut d) {
            let q = f.padded();
            match f.msgid {
                onboard::link::ids::VISION_SPEED_ESTIMATE => v.push(q[..57].to_vec()),
                onboard::link::ids::STATUSTEXT => {
                    let end = q[1..51].iter().position(|b| *b == 0).unwrap_or(50);
                    t.push(String::from_utf8_lossy(&q[1..1 + end]).into_owned());
                }
                _ => {}
            }
        }
    }
    (v, t)
}
