//! What the link dropped and which sensors went quiet, and the short
//! `STATUSTEXT` line that says so.

/// What the link passed over, counted since the last health line (each
/// saturates at `u32::MAX`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Drops {
    /// Good frames (checksum and length right) from other components, decoded.
    pub frames: u32,
    /// Bytes that start no frame (noise, or the first byte of a frame
    /// with unknown flags).
    pub junk: u32,
    /// Frames with a bad checksum: corrupt or truncated.
    pub crc: u32,
    /// Frames whose payload length their message cannot have.
    pub size: u32,
    /// Frames of messages the link does not decode (passed over whole).
    pub unknown: u32,
    /// Samples whose time stamp is not after the previous one of their
    /// kind (out of order or repeated).
    pub old: u32,
    /// Frames from the link's own system and component id (an echo).
    pub own: u32,
    /// DVL samples without bottom lock (confidence or variance out of
    /// bounds, or an implausible interval).
    pub dvl_invalid: u32,
    /// Bytes lost before the parser saw them (a receive queue that
    /// overflowed, counted by whoever owns it: [`super::Link::lost`]).
    pub overflow: u32,
    /// Forward jumps of the autopilot's clock too long to catch up tick
    /// by tick (the link re-anchors its ticks), and reboots.
    pub clock_jumps: u32,
}

/// Which sensors have been quiet past their timeout (bits of
/// [`super::Health::stale`]).
pub mod stale {
    /// No `ATTITUDE` within the stale timeout.
    pub const ATTITUDE: u8 = 1 << 0;
    /// No `SCALED_PRESSURE2` within the stale timeout (no depth).
    pub const PRESSURE: u8 = 1 << 1;
    /// No `SERVO_OUTPUT_RAW` (the thrust is held).
    pub const SERVO: u8 = 1 << 2;
    /// No valid DVL velocity.
    pub const DVL: u8 = 1 << 3;
    /// No gyro (`SCALED_IMU2` / `RAW_IMU`): the rates come from
    /// `ATTITUDE`.
    pub const IMU: u8 = 1 << 4;
}

/// A fixed-capacity line of ASCII text.
pub(crate) struct Line(pub heapless::Vec<u8, 50>);

impl Line {
    fn push(&mut self, s: &str) {
        for &c in s.as_bytes() {
            if self.0.push(c).is_err() {
                return;
            }
        }
    }

    /// `n` in decimal (no `core::fmt`: a few instructions, no formatting
    /// machinery in flash).
    fn num(&mut self, mut n: u32) {
        let mut d = [0u8; 10];
        let mut k = d.len();
        loop {
            k -= 1;
            d[k] = b'0' + (n % 10) as u8;
            n /= 10;
            if n == 0 {
                break;
            }
        }
        for &c in &d[k..] {
            if self.0.push(c).is_err() {
                return;
            }
        }
    }
}

/// The health line: frames decoded, every non-zero drop count, and the
/// quiet sensors, e.g. `RN 95f crc2 junk40 old3 stale:dvl` (at most 50
/// characters: what does not fit is cut).
pub(crate) fn line(d: &Drops, stale_bits: u8) -> Line {
    let mut l = Line(heapless::Vec::new());
    l.push("RN ");
    l.num(d.frames);
    l.push("f");
    for (name, v) in [
        (" crc", d.crc),
        (" len", d.size),
        (" junk", d.junk),
        (" old", d.old),
        (" unk", d.unknown),
        (" own", d.own),
        (" nolock", d.dvl_invalid),
        (" ovf", d.overflow),
        (" jump", d.clock_jumps),
    ] {
        if v > 0 {
            l.push(name);
            l.num(v);
        }
    }
    if stale_bits != 0 {
        l.push(" stale:");
        let mut first = true;
        for (bit, name) in [
            (stale::ATTITUDE, "att"),
            (stale::PRESSURE, "baro"),
            (stale::SERVO, "servo"),
            (stale::DVL, "dvl"),
            (stale::IMU, "imu"),
        ] {
            if stale_bits & bit != 0 {
                if !first {
                    l.push(",");
                }
                l.push(name);
                first = false;
            }
        }
    }
    l
}

/// Whether anything was dropped (the line is then a warning).
pub(crate) fn any(d: &Drops) -> bool {
    d.junk | d.crc | d.size | d.old | d.own | d.overflow | d.clock_jumps != 0
}
