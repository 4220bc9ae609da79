//! The MAVLink link on a byte port: bytes in, one controller tick per due
//! tick, the tick's frames out. What both images run on their UART, and
//! what the benchmark runs on the scripted stream.

use crate::bench;
use crate::models::Exact;
use onboard::link::{script, Link, ThrustMap};
use onboard::Controller;

/// A byte stream: the UART.
pub trait Port {
    /// A received byte, if one waits.
    fn read(&mut self) -> Option<u8>;
    /// Sends `bytes` (waiting while the transmitter is full).
    fn write_all(&mut self, bytes: &[u8]);
    /// Sleeps until a byte may have arrived (`wfi` on the receive
    /// interrupt: the core idles, and under QEMU the emulator's I/O
    /// thread gets to deliver the next byte instead of contending with
    /// a polling core).
    fn wait(&mut self) {}
}

/// Room for one tick's frames (an estimate, a health line, a heartbeat).
pub type Frames = heapless::Vec<u8, 192>;

/// One tick: the link's inputs, the estimate, its frames into `out`
/// (one copy of the controller's tick in flash for both callers).
#[inline(never)]
fn tick<T: ThrustMap>(ctl: &mut Controller<'_, Exact>, link: &mut Link<T>, out: &mut Frames) {
    let i = link.inputs();
    let o = ctl.estimate(i.tau, &i.sensors);
    link.emit(&i, &o, out);
}

/// Feeds `byte` to the link, running (between the `bench_link_*`
/// markers) and sending every tick that falls due; how many.
#[inline(never)]
fn feed<P: Port, T: ThrustMap>(
    port: &mut P,
    ctl: &mut Controller<'_, Exact>,
    link: &mut Link<T>,
    byte: u8,
    out: &mut Frames,
) -> u32 {
    let mut ticks = 0;
    let mut rest: &[u8] = &[byte];
    loop {
        let n = link.feed(rest);
        rest = &rest[n..];
        // Without a tick due, `feed` took the byte and parsed all it could.
        if !link.tick_due() {
            return ticks;
        }
        while link.tick_due() {
            out.clear();
            bench::bench_link_begin();
            tick(ctl, link, out);
            bench::bench_link_end();
            port.write_all(out);
            ticks += 1;
        }
    }
}

/// Serves the link on `port`: a heartbeat, then the received bytes
/// through the link and the ticks' frames back, forever, or until `ticks`
/// ticks have run (a test under QEMU), and then returns.
pub fn serve<P: Port, T: ThrustMap>(
    port: &mut P,
    ctl: &mut Controller<'_, Exact>,
    link: &mut Link<T>,
    ticks: Option<u32>,
) {
    let mut out = Frames::new();
    link.heartbeat(&mut out);
    port.write_all(&out);
    let mut n = 0u32;
    loop {
        match port.read() {
            Some(b) => {
                n += feed(port, ctl, link, b, &mut out);
                if ticks.is_some_and(|t| n >= t) {
                    return;
                }
            }
            None => port.wait(),
        }
    }
}

/// The scripted stream's first ticks, as a port that sends nothing back.
struct Script {
    k: usize,
    end: usize,
    seq: u8,
    burst: heapless::Vec<u8, { script::BURST_CAP }>,
    at: usize,
}

impl Port for Script {
    fn read(&mut self) -> Option<u8> {
        while self.at == self.burst.len() {
            if self.k == self.end {
                return None;
            }
            self.burst.clear();
            script::burst(self.k, &mut self.seq, &mut self.burst);
            self.k += 1;
            self.at = 0;
        }
        self.at += 1;
        Some(self.burst[self.at - 1])
    }
    fn write_all(&mut self, bytes: &[u8]) {
        core::hint::black_box(bytes);
    }
}

/// Ticks of the scripted stream the benchmark runs (health lines at ticks
/// 10, 20, …).
pub const BENCH_TICKS: usize = 40;

/// The link's benchmark: the parsing of one tick's burst of 10 frames
/// (the script's tick 0, with the next frame's first byte, which closes
/// its last frame) between the `bench_burst_*` markers, on a fresh link;
/// then [`BENCH_TICKS`] ticks of the script through `link` and `ctl`,
/// each between the `bench_link_*` markers.
pub fn bench<T: ThrustMap>(
    ctl: &mut Controller<'_, Exact>,
    link: &mut Link<T>,
    fresh: &mut Link<T>,
) {
    let mut b = heapless::Vec::<u8, { script::BURST_CAP }>::new();
    let mut seq = 0;
    script::burst(0, &mut seq, &mut b);
    let _ = b.push(onboard::link::STX_V2);
    let b = core::hint::black_box(&b[..]);
    bench::bench_burst_begin();
    let n = fresh.feed(b);
    bench::bench_burst_end();
    core::hint::black_box(n);
    let mut port = Script {
        k: 0,
        end: BENCH_TICKS + 1,
        seq: 0,
        burst: heapless::Vec::new(),
        at: 0,
    };
    let mut out = Frames::new();
    while let Some(byte) = port.read() {
        feed(&mut port, ctl, link, byte, &mut out);
    }
}
