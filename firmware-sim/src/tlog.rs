//! MAVLink telemetry logs (`.tlog`, as QGroundControl, MAVProxy and
//! BlueOS write them): records of a big-endian `u64` time stamp (µs since
//! the Unix epoch) followed by one MAVLink frame, whose length its first
//! bytes give (`0xFD`: 12 + payload, + 13 when signed; `0xFE`: 8 +
//! payload).

use anyhow::{bail, Result};

/// One `.tlog` record: a time stamp and the MAVLink frame after it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Record<'a> {
    /// Time stamp, µs.
    pub time_us: u64,
    /// The MAVLink frame, whole (header, payload, checksum, signature
    /// if signed).
    pub frame: &'a [u8],
}

/// The records of `bytes`; a record cut short or one that does not start
/// a frame is an error naming its offset.
pub fn records(bytes: &[u8]) -> Result<Vec<Record<'_>>> {
    let mut out = vec![];
    let mut i = 0;
    while i < bytes.len() {
        if bytes.len() - i < 10 {
            bail!("record at byte {i}: cut short ({} bytes)", bytes.len() - i);
        }
        let t = u64::from_be_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
        let f = &bytes[i + 8..];
        let len = match f[0] {
            0xFD if f.len() >= 3 => 12 + f[1] as usize + if f[2] & 1 != 0 { 13 } else { 0 },
            0xFE => 8 + f[1] as usize,
            b => bail!("record at byte {i}: the frame starts with {b:#04x}, not 0xFD or 0xFE"),
        };
        if f.len() < len {
            bail!(
                "record at byte {i}: the frame is cut short ({} of {len} bytes)",
                f.len()
            );
        }
        out.push(Record {
            time_us: t,
            frame: &f[..len],
        });
        i += 8 + len;
    }
    Ok(out)
}

/// Appends the frames in `frames` (whole ones, as the link writes them)
/// as records stamped `time_us`.
pub fn append(out: &mut Vec<u8>, time_us: u64, frames: &[u8]) {
    let mut i = 0;
    while i + 1 < frames.len() {
        let len = if frames[i] == 0xFD { 12 } else { 8 } + frames[i + 1] as usize;
        let end = (i + len).min(frames.len());
        out.extend_from_slice(&time_us.to_be_bytes());
        out.extend_from_slice(&frames[i..end]);
        i = end;
    }
}
