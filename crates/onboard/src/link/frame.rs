//! MAVLink framing: an incremental parser of MAVLink 1 and 2 frames from a
//! byte stream that arrives in pieces of any size, and the MAVLink 2
//! encoder.
//!
//! Wire format (both versions little-endian; the checksum is CRC-16/MCRF4XX
//! over every byte after the start marker, then the message's `CRC_EXTRA`):
//!
//! | | start | len | incompat | compat | seq | sysid | compid | msgid | payload | crc | signature |
//! |---|---|---|---|---|---|---|---|---|---|---|---|
//! | v1 | `0xFE` | 1 | — | — | 1 | 1 | 1 | 1 | len | 2 | — |
//! | v2 | `0xFD` | 1 | 1 | 1 | 1 | 1 | 1 | 3 | len | 2 | 13 if incompat bit 0 |
//!
//! A MAVLink 2 sender drops the payload's trailing zero bytes; the receiver
//! pads them back. The parser keeps one candidate frame in a fixed buffer:
//! a candidate whose checksum or length is wrong is dropped from its start
//! byte only, and the bytes after it are searched again, so that a real
//! frame that starts inside a corrupt or truncated one is not lost. A
//! frame of a message the link does not know (whose checksum it cannot
//! check) is passed over whole when it comes from a sender the parser has
//! seen checked frames from and another frame starts right after it, and
//! searched like a corrupt one otherwise.

use super::messages::{self, Spec};
use super::Drops;

/// Start marker of a MAVLink 1 frame.
pub const STX_V1: u8 = 0xFE;
/// Start marker of a MAVLink 2 frame.
pub const STX_V2: u8 = 0xFD;
/// Longest MAVLink 2 frame: 10 header, 255 payload, 2 checksum, 13 signature.
pub const MAX_FRAME: usize = 280;
/// The parser's buffer: the longest frame and the byte after it.
const BUF: usize = MAX_FRAME + 1;
/// Most payload bytes of a message this link decodes.
pub const MAX_PAYLOAD: usize = 64;
/// MAVLink 2 incompatibility flag: the frame is signed.
const SIGNED: u8 = 0x01;

/// CRC-16/MCRF4XX (the "X.25" checksum of MAVLink), one byte at a time.
#[inline(always)]
pub fn crc_accumulate(crc: u16, b: u8) -> u16 {
    let mut t = b ^ (crc as u8);
    t ^= t << 4;
    let t = t as u16;
    (crc >> 8) ^ (t << 8) ^ (t << 3) ^ (t >> 4)
}

/// The checksum of `bytes` followed by `extra`.
pub fn crc(bytes: &[u8], extra: u8) -> u16 {
    let c = bytes.iter().fold(0xFFFF, |c, b| crc_accumulate(c, *b));
    crc_accumulate(c, extra)
}

/// A frame with a valid checksum, of a message in [`messages::SPECS`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<'a> {
    /// 1 or 2.
    pub version: u8,
    /// The sender's frame counter, 0..255, wrapping.
    pub seq: u8,
    /// Sender's system id.
    pub sysid: u8,
    /// Sender's component id.
    pub compid: u8,
    /// The MAVLink message id (24 bits in MAVLink 2, 8 in MAVLink 1).
    pub msgid: u32,
    /// The payload as received (a MAVLink 2 sender may have cut trailing
    /// zeros; [`Frame::padded`] restores them).
    pub payload: &'a [u8],
}

impl Frame<'_> {
    /// The payload with its cut trailing zeros restored.
    pub fn padded(&self) -> [u8; MAX_PAYLOAD] {
        let mut p = [0u8; MAX_PAYLOAD];
        let n = self.payload.len().min(MAX_PAYLOAD);
        p[..n].copy_from_slice(&self.payload[..n]);
        p
    }
}

/// The incremental frame parser: push bytes in with [`Parser::push`], take
/// frames out with [`Parser::next_frame`]. It never allocates; its buffer
/// holds one frame of the longest kind.
#[derive(Debug)]
pub struct Parser {
    buf: [u8; BUF],
    start: usize,
    end: usize,
    /// Senders (system, component) of frames with a valid checksum.
    senders: heapless::Vec<(u8, u8), SENDERS>,
}

/// Most senders the parser remembers.
const SENDERS: usize = 8;

impl Default for Parser {
    fn default() -> Self {
        Self::new()
    }
}

/// What the parser found at the start of its buffer.
enum Candidate {
    /// Not enough bytes yet.
    Partial,
    /// A frame of `len` bytes; its message, if the link decodes it.
    Complete(usize, Option<&'static Spec>),
    /// Not a frame that starts here.
    Reject,
}

impl Parser {
    /// An empty parser.
    pub const fn new() -> Parser {
        Parser {
            buf: [0; BUF],
            start: 0,
            end: 0,
            senders: heapless::Vec::new(),
        }
    }

    /// Takes bytes from `input` into the buffer and returns how many it
    /// took (at least one unless the buffer holds a whole frame already:
    /// call [`Parser::next_frame`] until it returns `None`, then push
    /// again).
    pub fn push(&mut self, input: &[u8], drops: &mut Drops) -> usize {
        if self.start > 0 && self.end == BUF {
            // A byte loop, not `copy_within`: that links `memmove` (1.5 KB
            // of flash) for a copy that only follows a rejected candidate.
            let n = self.end - self.start;
            for i in 0..n {
                let b = self.buf[self.start + i];
                self.buf[i] = core::hint::black_box(b);
            }
            self.end = n;
            self.start = 0;
        }
        // Outside a frame, bytes up to a start marker are dropped as they
        // come instead of being buffered.
        let mut i = 0;
        if self.start == self.end {
            self.start = 0;
            self.end = 0;
            while i < input.len() && input[i] != STX_V1 && input[i] != STX_V2 {
                i += 1;
            }
            drops.junk = drops.junk.saturating_add(i as u32);
        }
        let n = (BUF - self.end).min(input.len() - i);
        self.buf[self.end..self.end + n].copy_from_slice(&input[i..i + n]);
        self.end += n;
        i + n
    }

    /// The next valid frame in the buffer, if a whole one is there. Bytes
    /// that cannot start a frame, frames with a bad checksum or a length
    /// their message cannot have, and frames of messages the link does
    /// not decode are counted in `drops` and passed over.
    pub fn next_frame(&mut self, drops: &mut Drops) -> Option<Frame<'_>> {
        loop {
            // Seek a start marker.
            let mut s = self.start;
            while s < self.end && self.buf[s] != STX_V1 && self.buf[s] != STX_V2 {
                s += 1;
            }
            drops.junk = drops.junk.saturating_add((s - self.start) as u32);
            self.start = s;
            if s == self.end {
                self.start = 0;
                self.end = 0;
                return None;
            }
            match self.candidate() {
                Candidate::Partial => return None,
                Candidate::Reject => {
                    drops.junk = drops.junk.saturating_add(1);
                    self.start += 1;
                }
                Candidate::Complete(len, None) => {
                    drops.unknown = drops.unknown.saturating_add(1);
                    self.start += len;
                }
                Candidate::Complete(len, Some(spec)) => {
                    let s = self.start;
                    let f = &self.buf[s..s + len];
                    let v2 = f[0] == STX_V2;
                    let (hdr, plen) = (if v2 { 10 } else { 6 }, f[1] as usize);
                    let got = u16::from_le_bytes([f[hdr + plen], f[hdr + plen + 1]]);
                    if crc(&f[1..hdr + plen], spec.crc_extra) != got {
                        // A corrupt or truncated frame: drop its start
                        // byte and search the rest again.
                        drops.crc = drops.crc.saturating_add(1);
                        self.start += 1;
                        continue;
                    }
                    self.start += len;
                    let from = if v2 { (f[5], f[6]) } else { (f[3], f[4]) };
                    if !self.senders.contains(&from) {
                        // Full: the first ones stay.
                        let _ = self.senders.push(from);
                    }
                    // A length the message cannot have, under a valid
                    // checksum: a sender of another definition.
                    let short = plen < spec.min_len as usize;
                    if plen > spec.max_len as usize || (!v2 && short) || plen == 0 {
                        drops.size = drops.size.saturating_add(1);
                        continue;
                    }
                    let f = &self.buf[s..s + len];
                    return Some(if v2 {
                        Frame {
                            version: 2,
                            seq: f[4],
                            sysid: f[5],
                            compid: f[6],
                            msgid: u32::from_le_bytes([f[7], f[8], f[9], 0]),
                            payload: &f[10..10 + plen],
                        }
                    } else {
                        Frame {
                            version: 1,
                            seq: f[2],
                            sysid: f[3],
                            compid: f[4],
                            msgid: f[5] as u32,
                            payload: &f[6..6 + plen],
                        }
                    });
                }
            }
        }
    }

    /// Examines the candidate at `start` (a start marker).
    fn candidate(&mut self) -> Candidate {
        let b = &self.buf[self.start..self.end];
        let v2 = b[0] == STX_V2;
        let hdr = if v2 { 10 } else { 6 };
        if b.len() < if v2 { 3 } else { 2 } {
            return Candidate::Partial;
        }
        let plen = b[1] as usize;
        let sig = if v2 {
            if b[2] & !SIGNED != 0 {
                return Candidate::Reject;
            }
            if b[2] & SIGNED != 0 {
                13
            } else {
                0
            }
        } else {
            0
        };
        let len = hdr + plen + 2 + sig;
        if b.len() < hdr {
            return Candidate::Partial;
        }
        let msgid = if v2 {
            u32::from_le_bytes([b[7], b[8], b[9], 0])
        } else {
            b[5] as u32
        };
        let spec = messages::spec(msgid);
        if spec.is_none() {
            // An unknown message cannot be checked: it is taken for a
            // frame, and passed over, when it comes from a sender whose
            // checked frames the parser has seen and the next frame starts
            // right after it (a start marker in noise seldom has either).
            let from = if v2 { (b[5], b[6]) } else { (b[3], b[4]) };
            if !self.senders.contains(&from) {
                return Candidate::Reject;
            }
            return match b.get(len) {
                None => Candidate::Partial,
                Some(&n) if n == STX_V1 || n == STX_V2 => Candidate::Complete(len, None),
                Some(_) => Candidate::Reject,
            };
        }
        if b.len() < len {
            return Candidate::Partial;
        }
        Candidate::Complete(len, spec)
    }
}

/// Appends a MAVLink 2 frame of `payload` (trailing zeros cut, at least
/// one byte kept) to `out`; `false` if it does not fit.
pub fn encode_v2<const N: usize>(
    out: &mut heapless::Vec<u8, N>,
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    crc_extra: u8,
    payload: &[u8],
) -> bool {
    let mut n = payload.len();
    while n > 1 && payload[n - 1] == 0 {
        n -= 1;
    }
    let id = msgid.to_le_bytes();
    let head = [
        STX_V2, n as u8, 0, 0, seq, sysid, compid, id[0], id[1], id[2],
    ];
    if out.len() + head.len() + n + 2 > N {
        return false;
    }
    let at = out.len();
    // Cannot fail: the room was checked above.
    let _ = out.extend_from_slice(&head);
    let _ = out.extend_from_slice(&payload[..n]);
    let c = crc(&out[at + 1..], crc_extra).to_le_bytes();
    let _ = out.extend_from_slice(&c);
    true
}

/// Appends a MAVLink 1 frame of `payload` (sent whole) to `out`; `false`
/// if it does not fit or the id does not fit in one byte.
pub fn encode_v1<const N: usize>(
    out: &mut heapless::Vec<u8, N>,
    seq: u8,
    sysid: u8,
    compid: u8,
    msgid: u32,
    crc_extra: u8,
    payload: &[u8],
) -> bool {
    let n = payload.len();
    if msgid > 255 || n > 255 || out.len() + 8 + n > N {
        return false;
    }
    let at = out.len();
    let _ = out.extend_from_slice(&[STX_V1, n as u8, seq, sysid, compid, msgid as u8]);
    let _ = out.extend_from_slice(payload);
    let c = crc(&out[at + 1..], crc_extra).to_le_bytes();
    let _ = out.extend_from_slice(&c);
    true
}
