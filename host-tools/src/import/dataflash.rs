//! ArduPilot DataFlash logs (`.BIN`, written on the flight controller).
//!
//! A small parser driven by the file's own FMT records rather than a crate:
//! the format is a header `0xA3 0x95 type` and a payload laid out by the
//! FMT record of that type (itself type 128), so a reader is a table of
//! layouts and a loop. The DataFlash crates on the registry either parse
//! into a fixed set of message structs (any message of another firmware
//! version is an error) or stop at the first corrupt byte; this one counts
//! and skips corrupt bytes and a truncated last record, and keeps every
//! message type the file describes. Field types and scales follow
//! ArduPilot's `LogStructure.h` format characters as pymavlink's `DFReader`
//! decodes them (`c`/`C`/`e`/`E` × 0.01, `L` × 1e-7); `docs/import.md`
//! lists the messages rovnet uses.

use super::{Messages, MsgTable, Problems};
use std::collections::HashMap;

const HEAD: [u8; 2] = [0xA3, 0x95];
const FMT_TYPE: u8 = 128;
/// FMT's own layout: type, length, name, format, columns.
const FMT_LEN: usize = 3 + 1 + 1 + 4 + 16 + 64;

/// One message layout from an FMT record.
#[derive(Clone, Debug)]
struct Layout {
    name: String,
    /// Record length including the 3-byte header.
    len: usize,
    format: Vec<u8>,
    columns: Vec<String>,
}

/// Size in bytes of a format character's field, or `None` if unknown.
fn field_size(c: u8) -> Option<usize> {
    Some(match c {
        b'b' | b'B' | b'M' => 1,
        b'h' | b'H' | b'c' | b'C' | b'g' => 2,
        b'i' | b'I' | b'f' | b'e' | b'E' | b'L' | b'n' => 4,
        b'd' | b'q' | b'Q' => 8,
        b'N' => 16,
        b'Z' | b'a' => 64,
        _ => return None,
    })
}

fn text(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).trim().to_string()
}

/// A numeric field's value (strings are NaN here and kept as text).
fn number(c: u8, b: &[u8]) -> f64 {
    let le2 = || [b[0], b[1]];
    let le4 = || [b[0], b[1], b[2], b[3]];
    let le8 = || [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
    match c {
        b'b' => b[0] as i8 as f64,
        b'B' | b'M' => b[0] as f64,
        b'h' => i16::from_le_bytes(le2()) as f64,
        b'H' => u16::from_le_bytes(le2()) as f64,
        b'c' => i16::from_le_bytes(le2()) as f64 * 0.01,
        b'C' => u16::from_le_bytes(le2()) as f64 * 0.01,
        b'g' => half(u16::from_le_bytes(le2())),
        b'i' => i32::from_le_bytes(le4()) as f64,
        b'I' => u32::from_le_bytes(le4()) as f64,
        b'e' => i32::from_le_bytes(le4()) as f64 * 0.01,
        b'E' => u32::from_le_bytes(le4()) as f64 * 0.01,
        b'L' => i32::from_le_bytes(le4()) as f64 * 1e-7,
        b'f' => f32::from_le_bytes(le4()) as f64,
        b'd' => f64::from_le_bytes(le8()),
        b'q' => i64::from_le_bytes(le8()) as f64,
        b'Q' => u64::from_le_bytes(le8()) as f64,
        _ => f64::NAN,
    }
}

/// IEEE 754 half precision.
fn half(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let exp = ((h >> 10) & 0x1f) as i32;
    let frac = (h & 0x3ff) as f64;
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        e => (1.0 + frac / 1024.0) * 2f64.powi(e - 15),
    }
}

fn is_text(c: u8) -> bool {
    matches!(c, b'n' | b'N' | b'Z' | b'a')
}

/// Parses an FMT payload (after the 3-byte header).
fn parse_fmt(p: &[u8]) -> Option<(u8, Layout)> {
    let ty = p[0];
    let len = p[1] as usize;
    let name = text(&p[2..6]);
    let format: Vec<u8> = p[6..22].iter().copied().take_while(|&c| c != 0).collect();
    let columns: Vec<String> = text(&p[22..86])
        .split(',')
        .filter(|s| !s.is_empty())
        .map(String::from)
        .collect();
    let size: Option<usize> = format.iter().map(|&c| field_size(c)).sum();
    // A layout whose fields do not fill its length, or whose names do not
    // match its fields, cannot be decoded: skip such messages.
    if name.is_empty() || size? + 3 != len || columns.len() != format.len() {
        return None;
    }
    Some((
        ty,
        Layout {
            name,
            len,
            format,
            columns,
        },
    ))
}

/// Reads a whole DataFlash log. Corrupt stretches (bytes that do not start
/// a record of a known layout) are skipped up to the next record header
/// and counted in `problems`; so is a truncated last record.
pub fn read(bytes: &[u8], problems: &mut Problems) -> Messages {
    let mut layouts: HashMap<u8, Layout> = HashMap::new();
    let mut tables: HashMap<String, MsgTable> = HashMap::new();
    let mut order: Vec<String> = vec![];
    let mut types = vec![];
    let mut i = 0;
    let mut in_junk = false;
    while i + 3 <= bytes.len() {
        if bytes[i..i + 2] != HEAD {
            if !in_junk {
                problems.corrupt += 1;
                in_junk = true;
            }
            problems.skipped_bytes += 1;
            i += 1;
            continue;
        }
        let ty = bytes[i + 2];
        let len = if ty == FMT_TYPE {
            FMT_LEN
        } else {
            match layouts.get(&ty) {
                Some(l) => l.len,
                None => {
                    // A header of a type no FMT described: not a record.
                    if !in_junk {
                        problems.corrupt += 1;
                        in_junk = true;
                    }
                    problems.skipped_bytes += 1;
                    i += 1;
                    continue;
                }
            }
        };
        if i + len > bytes.len() {
            problems.truncated_bytes = bytes.len() - i;
            break;
        }
        // Found while skipping junk, a record must be followed by the next
        // header (or the end): otherwise this "header" is two bytes of data
        // that happen to look like one.
        let next = i + len;
        if in_junk && next + 2 <= bytes.len() && bytes[next..next + 2] != HEAD {
            if !in_junk {
                problems.corrupt += 1;
                in_junk = true;
            }
            problems.skipped_bytes += 1;
            i += 1;
            continue;
        }
        in_junk = false;
        let payload = &bytes[i + 3..next];
        if ty == FMT_TYPE {
            if let Some((t, l)) = parse_fmt(payload) {
                types.push((t, l.name.clone()));
                layouts.insert(t, l);
            } else {
                problems.bad_formats += 1;
            }
            i = next;
            continue;
        }
        let Some(layout) = layouts.get(&ty) else {
            i = next;
            continue;
        };
        let table = tables.entry(layout.name.clone()).or_insert_with(|| {
            order.push(layout.name.clone());
            MsgTable {
                columns: layout.columns.clone(),
                rows: vec![],
                text: vec![],
            }
        });
        if table.columns != layout.columns {
            // The same name redefined with other fields mid-log.
            problems.bad_formats += 1;
            i = next;
            continue;
        }
        let mut row = Vec::with_capacity(layout.format.len());
        let mut strings = vec![];
        let mut at = 0;
        for &c in &layout.format {
            let n = field_size(c).unwrap_or(0);
            let b = &payload[at..at + n];
            if is_text(c) {
                row.push(f64::NAN);
                strings.push(text(b));
            } else {
                row.push(number(c, b));
            }
            at += n;
        }
        table.rows.push(row);
        table.text.push(strings);
        i = next;
    }
    if i < bytes.len() && problems.truncated_bytes == 0 && bytes.len() - i < 3 {
        problems.truncated_bytes = bytes.len() - i;
    }
    Messages {
        tables,
        order,
        types,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt_record(ty: u8, name: &str, format: &str, columns: &str) -> Vec<u8> {
        let len: usize = 3 + format
            .bytes()
            .map(|c| field_size(c).unwrap())
            .sum::<usize>();
        let mut r = vec![0xA3, 0x95, FMT_TYPE, ty, len as u8];
        let mut pad = |s: &str, n: usize| {
            let mut b = s.as_bytes().to_vec();
            b.resize(n, 0);
            r.extend_from_slice(&b);
        };
        pad(name, 4);
        pad(format, 16);
        pad(columns, 64);
        r
    }

    #[test]
    fn records_decode_and_corruption_is_counted_and_skipped() {
        let mut log = fmt_record(129, "TEST", "Qcf", "TimeUS,Ang,V");
        let rec = |t: u64, ang: i16, v: f32| {
            let mut r = vec![0xA3, 0x95, 129];
            r.extend_from_slice(&t.to_le_bytes());
            r.extend_from_slice(&ang.to_le_bytes());
            r.extend_from_slice(&v.to_le_bytes());
            r
        };
        log.extend(rec(1_000, -1234, 1.5));
        log.extend([0x00, 0x11, 0xA3, 0x95, 0x42, 0x00]);
        log.extend(rec(2_000, 4500, -2.25));
        log.extend(&rec(3_000, 1, 0.0)[..7]);
        let mut p = Problems::default();
        let m = read(&log, &mut p);
        let t = &m.tables["TEST"];
        assert_eq!(t.columns, ["TimeUS", "Ang", "V"]);
        assert_eq!(
            t.rows,
            vec![vec![1000.0, -12.34, 1.5], vec![2000.0, 45.0, -2.25]]
        );
        assert_eq!((p.corrupt, p.skipped_bytes, p.truncated_bytes), (1, 6, 7));
    }

    #[test]
    fn half_floats() {
        assert_eq!(half(0x3c00), 1.0);
        assert_eq!(half(0xc000), -2.0);
        assert_eq!(half(0x7bff), 65504.0);
        assert!(half(0x7e00).is_nan());
    }
}
