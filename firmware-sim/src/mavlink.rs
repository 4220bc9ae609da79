//! `rovnet-sim --mavlink` and `--replay`: the onboard controller's
//! estimator beside an autopilot, on a companion computer. The same
//! `onboard::link` the firmware images run: bytes from the link in, one
//! `Controller::estimate` per tick (the ticks follow the autopilot's
//! `ATTITUDE` clock), each tick's frames (`VISION_SPEED_ESTIMATE`, and a
//! `STATUSTEXT` health line with a heartbeat every second) back out.

use crate::tlog;
use anyhow::{bail, Context, Result};
use onboard::link::{thrusters::Thrusters, Emit, Link, LinkConfig};
use onboard::{Config, Controller, ModelStorage};
use std::io::{Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

/// Where the link is, named as MAVProxy and mavlink-router name it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Address {
    /// `udpin:HOST:PORT`: listen there, answer the last sender.
    UdpIn(String),
    /// `udpout:HOST:PORT`: send there (and read what comes back).
    UdpOut(String),
    /// `DEVICE:BAUD`, e.g. `/dev/ttyUSB0:57600`: a serial port.
    Serial(String, u32),
}

impl std::str::FromStr for Address {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Address, String> {
        if let Some(a) = s.strip_prefix("udpin:") {
            return Ok(Address::UdpIn(a.to_string()));
        }
        if let Some(a) = s.strip_prefix("udpout:") {
            return Ok(Address::UdpOut(a.to_string()));
        }
        if let Some((dev, baud)) = s.rsplit_once(':') {
            if dev.starts_with('/') {
                let b = baud
                    .parse::<u32>()
                    .map_err(|_| format!("{s:?}: the baud rate {baud:?} is not a number"))?;
                return Ok(Address::Serial(dev.to_string(), b));
            }
        }
        Err(format!(
            "{s:?}: expected udpin:HOST:PORT, udpout:HOST:PORT or /dev/DEVICE:BAUD"
        ))
    }
}

/// The vehicle's thruster frame (ArduSub's `FRAME_CONFIG`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FrameKind {
    /// VECTORED (1): the standard BlueROV2, six thrusters.
    Vectored,
    /// VECTORED_6DOF (2): the BlueROV2 Heavy, eight thrusters.
    #[value(name = "vectored-6dof")]
    Vectored6Dof,
}

impl FrameKind {
    /// The thruster map of the frame's BlueROV2 layout.
    pub fn thrusters(self) -> Thrusters {
        match self {
            FrameKind::Vectored => Thrusters::of(&dynamics::VECTORED_THRUSTERS),
            FrameKind::Vectored6Dof => Thrusters::of(&dynamics::HEAVY_THRUSTERS),
        }
    }
}

/// What the link does besides the address.
#[derive(Clone, Debug)]
pub struct Options {
    /// The model file's bytes.
    pub model: Vec<u8>,
    /// The vehicle's thruster frame, whose thruster map turns the motor
    /// PWM of `SERVO_OUTPUT_RAW` into forces.
    pub frame: FrameKind,
    /// The link's settings.
    pub config: LinkConfig,
}

impl Options {
    /// The link settings for these command-line choices.
    pub fn config(sysid: u8, compid: u8, dropout_only: bool) -> LinkConfig {
        LinkConfig {
            sysid,
            compid,
            emit: if dropout_only {
                Emit::DuringDropout
            } else {
                Emit::Always
            },
            ..LinkConfig::DEFAULT
        }
    }
}

/// The estimator: the link and the controller, fed bytes.
struct Estimator<'a> {
    ctl: Controller<'a>,
    link: Link<Thrusters>,
    ticks: u64,
    stale: u64,
}

impl<'a> Estimator<'a> {
    fn new(o: &Options, storage: &'a mut ModelStorage) -> Result<Estimator<'a>> {
        let ctl = Controller::new(Config::ZAK110, storage, &o.model);
        if !ctl.has_model() {
            bail!("the model does not fly in the controller (it needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)");
        }
        Ok(Estimator {
            ctl,
            link: Link::new(o.config, o.frame.thrusters()),
            ticks: 0,
            stale: 0,
        })
    }

    /// Feeds `bytes`, calling `send` with each tick's frames.
    fn feed(&mut self, bytes: &[u8], mut send: impl FnMut(&[u8]) -> Result<()>) -> Result<()> {
        let mut rest = bytes;
        let mut out = heapless::Vec::<u8, 192>::new();
        loop {
            let n = self.link.feed(rest);
            rest = &rest[n..];
            // Without a tick due, `feed` took everything and parsed it all.
            if !self.link.tick_due() {
                return Ok(());
            }
            while self.link.tick_due() {
                let i = self.link.inputs();
                let o = self.ctl.estimate(i.tau, &i.sensors);
                out.clear();
                self.link.emit(&i, &o, &mut out);
                self.ticks += 1;
                if o.flags & onboard::flags::DVL_STALE != 0 {
                    self.stale += 1;
                }
                send(&out)?;
            }
        }
    }

    fn heartbeat(&mut self) -> heapless::Vec<u8, 32> {
        let mut out = heapless::Vec::new();
        self.link.heartbeat(&mut out);
        out
    }
}

fn resolve(a: &str) -> Result<SocketAddr> {
    a.to_socket_addrs()
        .with_context(|| format!("cannot resolve {a:?} (HOST:PORT)"))?
        .next()
        .with_context(|| format!("{a:?} names no address"))
}

/// Serves the link at `addr` until a signal stops it.
pub fn serve(addr: &Address, o: &Options) -> Result<()> {
    let mut storage = Box::new(ModelStorage::placeholder());
    let mut est = Estimator::new(o, &mut storage)?;
    match addr {
        Address::UdpIn(a) | Address::UdpOut(a) => {
            let out = matches!(addr, Address::UdpOut(_));
            let target = resolve(a)?;
            let sock = if out {
                UdpSocket::bind(if target.is_ipv4() {
                    "0.0.0.0:0"
                } else {
                    "[::]:0"
                })
            } else {
                UdpSocket::bind(target)
            }
            .with_context(|| format!("cannot open a UDP socket for {a}"))?;
            let mut peer = out.then_some(target);
            if let Some(p) = peer {
                sock.send_to(&est.heartbeat(), p)?;
            }
            eprintln!(
                "mavlink: {} {}; the estimate goes back as VISION_SPEED_ESTIMATE (Ctrl-C stops)",
                if out { "sending to" } else { "listening on" },
                a
            );
            let mut buf = vec![0u8; 65536];
            loop {
                let (n, from) = sock.recv_from(&mut buf).context("reading the UDP socket")?;
                if !out && peer != Some(from) {
                    // A new sender: the link answers it, starting with a
                    // heartbeat.
                    peer = Some(from);
                    sock.send_to(&est.heartbeat(), from)?;
                }
                let p = peer.expect("a peer");
                est.feed(&buf[..n], |f| {
                    sock.send_to(f, p).context("sending on the UDP socket")?;
                    Ok(())
                })?;
            }
        }
        Address::Serial(dev, baud) => {
            let mut port = serialport::new(dev, *baud)
                .timeout(Duration::from_millis(100))
                .open()
                .with_context(|| format!("cannot open the serial port {dev} at {baud} Bd"))?;
            let mut w = port.try_clone().context("the serial port")?;
            w.write_all(&est.heartbeat())?;
            eprintln!("mavlink: on {dev} at {baud} Bd (Ctrl-C stops)");
            let mut buf = [0u8; 4096];
            loop {
                match port.read(&mut buf) {
                    Ok(0) => bail!("{dev}: the port closed"),
                    Ok(n) => est.feed(&buf[..n], |f| {
                        w.write_all(f).with_context(|| format!("writing to {dev}"))
                    })?,
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                    Err(e) => return Err(e).with_context(|| format!("reading {dev}")),
                }
            }
        }
    }
}

/// What a replay gave.
#[derive(Debug)]
pub struct Replay {
    /// Controller ticks the replay ran.
    pub ticks: u64,
    /// Of them, with the DVL stale.
    pub stale: u64,
    /// `.tlog` records read from the input, each one MAVLink frame.
    pub records: usize,
    /// The link's frames: a heartbeat, then each tick's, as `.tlog`
    /// records stamped with the time of the record that closed the tick.
    pub tlog: Vec<u8>,
}

/// Feeds the frames of the `.tlog` `bytes` through the estimator.
pub fn replay(bytes: &[u8], o: &Options) -> Result<Replay> {
    let recs = tlog::records(bytes)?;
    let mut storage = Box::new(ModelStorage::placeholder());
    let mut est = Estimator::new(o, &mut storage)?;
    let mut out = vec![];
    let t0 = recs.first().map_or(0, |r| r.time_us);
    tlog::append(&mut out, t0, &est.heartbeat());
    for r in &recs {
        est.feed(r.frame, |f| {
            tlog::append(&mut out, r.time_us, f);
            Ok(())
        })?;
    }
    Ok(Replay {
        ticks: est.ticks,
        stale: est.stale,
        records: recs.len(),
        tlog: out,
    })
}

/// The health lines (`STATUSTEXT`) and estimates (`VISION_SPEED_ESTIMATE`)
/// in the frames of a replay's log: counts, for the summary.
pub fn summary(r: &Replay) -> String {
    format!(
        "replayed {} records: {} ticks, {} with the DVL stale (the estimate carried by the model)\n",
        r.records, r.ticks, r.stale
    )
}

/// The largest `.tlog` `--replay` reads (a day of telemetry is a few
/// hundred MB; a device or an endless pipe stops here).
pub const MAX_TLOG_BYTES: u64 = 4 << 30;

/// Reads the `.tlog` at `path` (an error names it).
pub fn read_tlog(path: &std::path::Path) -> Result<Vec<u8>> {
    Ok(rovnet_io::read::read_limited(
        path,
        MAX_TLOG_BYTES,
        "telemetry log",
    )?)
}
