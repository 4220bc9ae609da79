//! The CDR encoding of ROS 2 messages (OMG XCDR1, as rosbag2 stores
//! them): a 4-byte encapsulation header (`00 01` little-endian, `00 00`
//! big-endian), then the fields in order, each primitive aligned to its
//! size from the start of the data after the header, strings and sequences
//! as a u32 length and their elements. A cursor over those few rules reads
//! the handful of message types rovnet uses (`docs/import.md`); a general
//! CDR crate would need a serde struct per message type for the same.

/// A message whose bytes end before its fields do, or are not CDR.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Short;

/// A reading position in one CDR message.
#[derive(Debug)]
pub struct Cdr<'a> {
    b: &'a [u8],
    at: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    /// A cursor after the encapsulation header.
    pub fn new(b: &'a [u8]) -> Result<Cdr<'a>, Short> {
        let little = match b.get(..2) {
            Some([0, 1]) | Some([0, 3]) => true,
            Some([0, 0]) | Some([0, 2]) => false,
            _ => return Err(Short),
        };
        if b.len() < 4 {
            return Err(Short);
        }
        Ok(Cdr {
            b: &b[4..],
            at: 0,
            little,
        })
    }

    fn take(&mut self, n: usize) -> Result<&'a [u8], Short> {
        let pad = (n - self.at % n) % n;
        let start = self.at + pad;
        let s = self.b.get(start..start + n).ok_or(Short)?;
        self.at = start + n;
        Ok(s)
    }

    /// A `u8` or `bool`.
    pub fn u8(&mut self) -> Result<u8, Short> {
        Ok(self.take(1)?[0])
    }

    /// Reads a `u16`, aligned to 2 bytes, in the message's byte order.
    pub fn u16(&mut self) -> Result<u16, Short> {
        let s: [u8; 2] = self.take(2)?.try_into().map_err(|_| Short)?;
        Ok(if self.little {
            u16::from_le_bytes(s)
        } else {
            u16::from_be_bytes(s)
        })
    }

    /// Reads a `u32`, aligned to 4 bytes, in the message's byte order.
    pub fn u32(&mut self) -> Result<u32, Short> {
        let s: [u8; 4] = self.take(4)?.try_into().map_err(|_| Short)?;
        Ok(if self.little {
            u32::from_le_bytes(s)
        } else {
            u32::from_be_bytes(s)
        })
    }

    /// Reads an `f32`, aligned to 4 bytes, in the message's byte order.
    pub fn f32(&mut self) -> Result<f32, Short> {
        Ok(f32::from_bits(self.u32()?))
    }

    /// Reads an `f64`, aligned to 8 bytes, in the message's byte order.
    pub fn f64(&mut self) -> Result<f64, Short> {
        let s: [u8; 8] = self.take(8)?.try_into().map_err(|_| Short)?;
        Ok(f64::from_bits(if self.little {
            u64::from_le_bytes(s)
        } else {
            u64::from_be_bytes(s)
        }))
    }

    /// `N` consecutive `f64`.
    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], Short> {
        let mut out = [0.0; N];
        for x in &mut out {
            *x = self.f64()?;
        }
        Ok(out)
    }

    /// A string (length with its terminating NUL, then the bytes).
    pub fn string(&mut self) -> Result<String, Short> {
        let n = self.u32()? as usize;
        let s = self.b.get(self.at..self.at + n).ok_or(Short)?;
        self.at += n;
        Ok(String::from_utf8_lossy(s)
            .trim_end_matches('\0')
            .to_string())
    }

    /// A `std_msgs/Header`: the stamp in s and the frame id.
    pub fn header(&mut self) -> Result<(f64, String), Short> {
        let sec = self.u32()? as i32 as f64;
        let nsec = self.u32()? as f64;
        Ok((sec + nsec * 1e-9, self.string()?))
    }

    /// Reads a `uint16[]`: a `u32` length, then that many `u16`.
    pub fn u16_seq(&mut self) -> Result<Vec<u16>, Short> {
        let n = self.u32()? as usize;
        if n > self.b.len() {
            return Err(Short);
        }
        (0..n).map(|_| self.u16()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_aligned_from_the_data_start() {
        // Header{stamp 5 s 6 ns, frame "ab"} ends at byte 15 of the data:
        // one byte of padding aligns the f64 to 16.
        let mut b = vec![0, 1, 0, 0];
        b.extend(5u32.to_le_bytes());
        b.extend(6u32.to_le_bytes());
        b.extend(3u32.to_le_bytes());
        b.extend(b"ab\0");
        b.push(0);
        b.extend(2.5f64.to_le_bytes());
        let mut c = Cdr::new(&b).unwrap();
        let (t, f) = c.header().unwrap();
        assert!((t - 5.000_000_006).abs() < 1e-12 && f == "ab");
        assert_eq!(c.f64().unwrap(), 2.5);
        assert_eq!(c.f64(), Err(Short));
        assert_eq!(Cdr::new(&[1, 2]).unwrap_err(), Short);
        let mut c = Cdr::new(&[0, 1, 0, 0, 255, 255, 255, 255]).unwrap();
        assert_eq!(c.u16_seq(), Err(Short));
    }
}
