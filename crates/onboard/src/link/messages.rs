//! The messages the link reads and writes: ids, `CRC_EXTRA`, payload
//! lengths, and their fields (MAVLink's `common` and `ardupilotmega`
//! definitions; the fields on the wire ordered by size, largest first,
//! extensions last in their declared order). Cross-checked against
//! pymavlink's generated `ardupilotmega` dialect (see
//! `tests/tests/link_fixture.rs`).

use super::frame::MAX_PAYLOAD;

/// How to check a message's frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Spec {
    /// The MAVLink message id this spec checks.
    pub id: u32,
    /// The checksum's seed byte, from the message's definition.
    pub crc_extra: u8,
    /// Payload bytes without the MAVLink 2 extensions (a MAVLink 1 frame
    /// has exactly these, or more when the sender adds extensions).
    pub min_len: u8,
    /// Payload bytes with every extension.
    pub max_len: u8,
}

/// `HEARTBEAT` (read only to be checked; not used).
pub const HEARTBEAT: u32 = 0;
/// `RAW_IMU`: `time_usec` u64, acc / gyro / mag i16 ×3 each, ext. `id` u8,
/// `temperature` i16. ArduPilot sends the gyro in mrad/s.
pub const RAW_IMU: u32 = 27;
/// `ATTITUDE`: `time_boot_ms` u32, roll pitch yaw (rad), their rates
/// (rad/s), f32.
pub const ATTITUDE: u32 = 30;
/// `SERVO_OUTPUT_RAW`: `time_usec` u32, servo1..8 u16 (µs), `port` u8,
/// ext. servo9..16.
pub const SERVO_OUTPUT_RAW: u32 = 36;
/// `VISION_SPEED_ESTIMATE`: `usec` u64, x y z f32 (m/s, NED), ext.
/// `covariance` f32 ×9 (row-major; NaN first = unknown), `reset_counter`
/// u8.
pub const VISION_SPEED_ESTIMATE: u32 = 103;
/// `SCALED_IMU2`: `time_boot_ms` u32, acc (mG) / gyro (mrad/s) / mag
/// (mgauss) i16 ×3 each, ext. `temperature` i16.
pub const SCALED_IMU2: u32 = 116;
/// `SCALED_PRESSURE2`: `time_boot_ms` u32, `press_abs` f32 (hPa),
/// `press_diff` f32, `temperature` i16, ext. `temperature_press_diff` i16.
pub const SCALED_PRESSURE2: u32 = 137;
/// `STATUSTEXT`: `severity` u8, `text` `char[50]`, ext. `id` u16,
/// `chunk_seq` u8.
pub const STATUSTEXT: u32 = 253;
/// `VISION_POSITION_DELTA` (ardupilotmega): `time_usec` u64,
/// `time_delta_usec` u64, `angle_delta` f32 ×3, `position_delta` f32 ×3
/// (m, body FRD), `confidence` f32 (%).
pub const VISION_POSITION_DELTA: u32 = 11011;

/// Every message the link checks, by id.
pub const SPECS: [Spec; 9] = [
    Spec {
        id: HEARTBEAT,
        crc_extra: 50,
        min_len: 9,
        max_len: 9,
    },
    Spec {
        id: RAW_IMU,
        crc_extra: 144,
        min_len: 26,
        max_len: 29,
    },
    Spec {
        id: ATTITUDE,
        crc_extra: 39,
        min_len: 28,
        max_len: 28,
    },
    Spec {
        id: SERVO_OUTPUT_RAW,
        crc_extra: 222,
        min_len: 21,
        max_len: 37,
    },
    Spec {
        id: VISION_SPEED_ESTIMATE,
        crc_extra: 208,
        min_len: 20,
        max_len: 57,
    },
    Spec {
        id: SCALED_IMU2,
        crc_extra: 76,
        min_len: 22,
        max_len: 24,
    },
    Spec {
        id: SCALED_PRESSURE2,
        crc_extra: 195,
        min_len: 14,
        max_len: 16,
    },
    Spec {
        id: STATUSTEXT,
        crc_extra: 83,
        min_len: 51,
        max_len: 54,
    },
    Spec {
        id: VISION_POSITION_DELTA,
        crc_extra: 106,
        min_len: 44,
        max_len: 44,
    },
];

/// The spec of message `id`, if the link checks it.
#[inline]
pub fn spec(id: u32) -> Option<&'static Spec> {
    SPECS.iter().find(|s| s.id == id)
}

/// A decoded message.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Message {
    /// `ATTITUDE`: the autopilot's attitude and body rates.
    Attitude {
        /// Autopilot time since boot, ms.
        time_ms: u32,
        /// Roll, pitch, yaw, rad.
        attitude: [f32; 3],
        /// Roll, pitch, yaw rates, rad/s.
        rates: [f32; 3],
    },
    /// `RAW_IMU` or `SCALED_IMU2`: the gyro.
    Imu {
        /// Which: [`RAW_IMU`] or [`SCALED_IMU2`].
        id: u32,
        /// The message's time stamp, µs (`SCALED_IMU2`'s ms × 1000).
        time_us: u64,
        /// p q r, rad/s.
        gyro: [f32; 3],
    },
    /// `SCALED_PRESSURE2`: the second barometer's absolute pressure (the depth sensor).
    Pressure {
        /// Autopilot time since boot, ms.
        time_ms: u32,
        /// Absolute pressure, hPa.
        hpa: f32,
    },
    /// `SERVO_OUTPUT_RAW`: the PWM widths sent to the motor outputs.
    Servo {
        /// Autopilot time since boot, µs (wraps after 71 min).
        time_us: u32,
        /// Outputs 1..16, µs (0 = not sent).
        pwm: [u16; 16],
        /// Which group of outputs (0 = 1..16).
        port: u8,
    },
    /// `VISION_POSITION_DELTA`: the position change since the previous delta.
    PositionDelta {
        /// Time stamp, µs.
        time_us: u64,
        /// Time since the previous delta, µs.
        dt_us: u64,
        /// Position change, m, body FRD.
        delta: [f32; 3],
        /// The sender's confidence in the delta, % (0..100).
        confidence: f32,
    },
    /// `VISION_SPEED_ESTIMATE`: the velocity from the vision or DVL source.
    SpeedEstimate {
        /// Time stamp, µs.
        time_us: u64,
        /// Velocity, m/s, NED.
        velocity: [f32; 3],
        /// The covariance's diagonal (NaN: unknown).
        variance: [f32; 3],
    },
    /// A message checked but not used (`HEARTBEAT`, `STATUSTEXT`).
    Other,
}

fn f32_at(p: &[u8], i: usize) -> f32 {
    f32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]])
}
fn u32_at(p: &[u8], i: usize) -> u32 {
    u32::from_le_bytes([p[i], p[i + 1], p[i + 2], p[i + 3]])
}
fn u64_at(p: &[u8], i: usize) -> u64 {
    (u32_at(p, i) as u64) | ((u32_at(p, i + 4) as u64) << 32)
}
fn u16_at(p: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([p[i], p[i + 1]])
}
fn f32x3(p: &[u8], i: usize) -> [f32; 3] {
    [f32_at(p, i), f32_at(p, i + 4), f32_at(p, i + 8)]
}
/// Three i16 gyro values in mrad/s, as rad/s.
fn gyro(p: &[u8], i: usize) -> [f32; 3] {
    let g = |k: usize| u16_at(p, i + 2 * k) as i16 as f32 * 1e-3;
    [g(0), g(1), g(2)]
}

/// Decodes a zero-padded payload (of at least `MAX_PAYLOAD` bytes).
pub fn decode(msgid: u32, p: &[u8; MAX_PAYLOAD]) -> Message {
    match msgid {
        ATTITUDE => Message::Attitude {
            time_ms: u32_at(p, 0),
            attitude: f32x3(p, 4),
            rates: f32x3(p, 16),
        },
        // time_usec, then xacc yacc zacc (8..14), xgyro ygyro zgyro.
        RAW_IMU => Message::Imu {
            id: RAW_IMU,
            time_us: u64_at(p, 0),
            gyro: gyro(p, 14),
        },
        // time_boot_ms, then xacc yacc zacc (4..10), xgyro ygyro zgyro.
        SCALED_IMU2 => Message::Imu {
            id: SCALED_IMU2,
            time_us: u32_at(p, 0) as u64 * 1000,
            gyro: gyro(p, 10),
        },
        SCALED_PRESSURE2 => Message::Pressure {
            time_ms: u32_at(p, 0),
            hpa: f32_at(p, 4),
        },
        SERVO_OUTPUT_RAW => {
            let mut pwm = [0u16; 16];
            for (k, v) in pwm.iter_mut().enumerate().take(8) {
                *v = u16_at(p, 4 + 2 * k);
            }
            for k in 8..16 {
                pwm[k] = u16_at(p, 21 + 2 * (k - 8));
            }
            Message::Servo {
                time_us: u32_at(p, 0),
                pwm,
                port: p[20],
            }
        }
        VISION_POSITION_DELTA => Message::PositionDelta {
            time_us: u64_at(p, 0),
            dt_us: u64_at(p, 8),
            delta: f32x3(p, 28),
            confidence: f32_at(p, 40),
        },
        VISION_SPEED_ESTIMATE => Message::SpeedEstimate {
            time_us: u64_at(p, 0),
            velocity: f32x3(p, 8),
            variance: [f32_at(p, 20), f32_at(p, 36), f32_at(p, 52)],
        },
        _ => Message::Other,
    }
}

/// Writes `v` little-endian at `p[i..]`.
fn put(p: &mut [u8], i: usize, v: &[u8]) {
    p[i..i + v.len()].copy_from_slice(v);
}

/// The payload of a `VISION_SPEED_ESTIMATE` (57 bytes).
pub fn vision_speed_estimate(
    time_us: u64,
    v: [f32; 3],
    covariance: &[f32; 9],
    reset_counter: u8,
) -> [u8; 57] {
    let mut p = [0u8; 57];
    put(&mut p, 0, &time_us.to_le_bytes());
    for k in 0..3 {
        put(&mut p, 8 + 4 * k, &v[k].to_le_bytes());
    }
    for k in 0..9 {
        put(&mut p, 20 + 4 * k, &covariance[k].to_le_bytes());
    }
    p[56] = reset_counter;
    p
}

/// The payload of a `STATUSTEXT` (54 bytes): `text` cut to 50 bytes.
pub fn statustext(severity: u8, text: &[u8]) -> [u8; 54] {
    let mut p = [0u8; 54];
    p[0] = severity;
    let n = text.len().min(50);
    p[1..1 + n].copy_from_slice(&text[..n]);
    p
}
