//! A scripted MAVLink stream: what ArduSub and a DVL send a companion
//! computer during a 90-s dive, tick by tick, with a 60-s loss of bottom
//! lock. The tests drive the link with it (through each MCU image's UART
//! and through `rovnet-sim --mavlink`) and the MCU image times the
//! parsing of one tick's burst with it. Pure `f32` arithmetic and
//! onboard's own `sincosf`: the same bytes on every target.
//!
//! Each tick's burst, 10 frames: `ATTITUDE` (first: it closes the
//! previous tick), `SCALED_IMU2`, `RAW_IMU`, `SCALED_PRESSURE2` (MAVLink
//! 1 on odd ticks), `SERVO_OUTPUT_RAW` (a vectored-6DOF mix of a surge,
//! yaw and heave command), `VISION_POSITION_DELTA` (every second tick),
//! `HEARTBEAT` (every tenth), and `SYS_STATUS`, `VFR_HUD`,
//! `LOCAL_POSITION_NED`, which the link does not decode.

use super::frame::{encode_v1, encode_v2};
use super::messages as m;

/// Ticks in the stream (90 s at 10 Hz).
pub const TICKS: usize = 900;
/// The DVL has no bottom lock in ticks `[start, end)` (60 s):
/// low-confidence deltas in the first half, none in the second.
pub const DROPOUT: (usize, usize) = (150, 750);
/// The autopilot's `time_boot_ms` at tick 0.
pub const BOOT_MS: u32 = 20_000;
/// The DVL's clock (Unix time, µs) at tick 0.
pub const DVL_EPOCH_US: u64 = 1_700_000_000_000_000;
/// The autopilot's system id in the stream.
pub const AUTOPILOT: (u8, u8) = (1, 1);
/// The DVL's system and component id.
pub const DVL: (u8, u8) = (1, 191);
/// Room for one tick's frames.
pub const BURST_CAP: usize = 640;

fn sin(x: f32) -> f32 {
    crate::sincosf(x).0
}
fn cos(x: f32) -> f32 {
    crate::sincosf(x).1
}

/// The pilot's command at time `t`: forward, yaw, throttle (up +), each in
/// [−1, 1].
pub fn command(t: f32) -> [f32; 3] {
    [
        0.5 * sin(0.07 * t) + 0.2,
        0.3 * sin(0.11 * t),
        0.2 * cos(0.05 * t),
    ]
}

/// ArduSub's VECTORED_6DOF factors of the yaw, throttle and forward
/// commands for motors 1..8 (`AP_Motors6DOF`; roll, pitch and lateral are
/// zero here).
const FACTORS: [[f32; 3]; 8] = [
    [1.0, 0.0, -1.0],
    [-1.0, 0.0, -1.0],
    [-1.0, 0.0, 1.0],
    [1.0, 0.0, 1.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
    [0.0, -1.0, 0.0],
];

/// The motor outputs of the command at `t`, µs: `1500 + 400·out`.
pub fn pwm(t: f32) -> [u16; 8] {
    let [f, y, z] = command(t);
    let mut p = [1500u16; 8];
    for (i, k) in FACTORS.iter().enumerate() {
        let o = (k[0] * y + k[1] * z + k[2] * f).clamp(-1.0, 1.0);
        p[i] = (1500.0 + 400.0 * o) as u16;
    }
    p
}

/// The vehicle's attitude (roll pitch yaw, rad) at `t`.
pub fn attitude(t: f32) -> [f32; 3] {
    let yaw = 0.6 * sin(0.02 * t) + 0.3;
    [0.03 * sin(0.3 * t), -0.04 * cos(0.2 * t), yaw]
}

/// The body velocity over ground u v w (m/s) the DVL measures at `t`.
pub fn velocity(t: f32) -> [f32; 3] {
    [
        0.6 * sin(0.04 * t) + 0.2,
        0.1 * sin(0.13 * t),
        0.05 * cos(0.07 * t),
    ]
}

/// Depth, m, at `t`.
pub fn depth(t: f32) -> f32 {
    5.0 + 2.0 * sin(0.01 * t)
}

fn put(p: &mut [u8], i: usize, v: &[u8]) {
    p[i..i + v.len()].copy_from_slice(v);
}

/// The payloads the stream sends, written by hand from the definitions
/// (the link's decoder reads them back; pymavlink checks both).
pub mod payload {
    use super::put;

    /// The 28-byte `ATTITUDE` payload: boot time, ms; roll, pitch, yaw, rad; their rates, rad/s.
    pub fn attitude(time_ms: u32, att: [f32; 3], rates: [f32; 3]) -> [u8; 28] {
        let mut p = [0u8; 28];
        put(&mut p, 0, &time_ms.to_le_bytes());
        for k in 0..3 {
            put(&mut p, 4 + 4 * k, &att[k].to_le_bytes());
            put(&mut p, 16 + 4 * k, &rates[k].to_le_bytes());
        }
        p
    }

    /// `SCALED_IMU2` with the gyro in mrad/s (acc 1 g down, no mag).
    pub fn scaled_imu2(time_ms: u32, gyro_mrad: [i16; 3]) -> [u8; 24] {
        let mut p = [0u8; 24];
        put(&mut p, 0, &time_ms.to_le_bytes());
        put(&mut p, 8, &(-1000i16).to_le_bytes());
        for k in 0..3 {
            put(&mut p, 10 + 2 * k, &gyro_mrad[k].to_le_bytes());
        }
        put(&mut p, 22, &2150i16.to_le_bytes());
        p
    }

    /// `RAW_IMU` with the gyro in mrad/s.
    pub fn raw_imu(time_us: u64, gyro_mrad: [i16; 3]) -> [u8; 29] {
        let mut p = [0u8; 29];
        put(&mut p, 0, &time_us.to_le_bytes());
        put(&mut p, 12, &(-1000i16).to_le_bytes());
        for k in 0..3 {
            put(&mut p, 14 + 2 * k, &gyro_mrad[k].to_le_bytes());
        }
        p
    }

    /// The 16-byte `SCALED_PRESSURE2` payload: boot time, ms; absolute
    /// pressure, hPa (differential 0, temperature 18.50 °C).
    pub fn scaled_pressure2(time_ms: u32, hpa: f32) -> [u8; 16] {
        let mut p = [0u8; 16];
        put(&mut p, 0, &time_ms.to_le_bytes());
        put(&mut p, 4, &hpa.to_le_bytes());
        put(&mut p, 12, &1850i16.to_le_bytes());
        p
    }

    /// `SERVO_OUTPUT_RAW` of outputs 1..8, port 0.
    pub fn servo_output_raw(time_us: u32, pwm: [u16; 8]) -> [u8; 37] {
        let mut p = [0u8; 37];
        put(&mut p, 0, &time_us.to_le_bytes());
        for k in 0..8 {
            put(&mut p, 4 + 2 * k, &pwm[k].to_le_bytes());
        }
        p
    }

    /// The 44-byte `VISION_POSITION_DELTA` payload: time stamp and interval,
    /// µs; position change, m; confidence, % (angle change 0).
    pub fn vision_position_delta(
        time_us: u64,
        dt_us: u64,
        delta: [f32; 3],
        confidence: f32,
    ) -> [u8; 44] {
        let mut p = [0u8; 44];
        put(&mut p, 0, &time_us.to_le_bytes());
        put(&mut p, 8, &dt_us.to_le_bytes());
        for k in 0..3 {
            put(&mut p, 28 + 4 * k, &delta[k].to_le_bytes());
        }
        put(&mut p, 40, &confidence.to_le_bytes());
        p
    }

    /// `HEARTBEAT` of an ArduSub vehicle (type 12, autopilot 3, armed).
    pub fn heartbeat() -> [u8; 9] {
        [19, 0, 0, 0, 12, 3, 0x81 | 0x10, 4, 3]
    }
}

/// Messages the link does not decode: id, `CRC_EXTRA`, payload length.
pub const UNDECODED: [(u32, u8, usize); 3] = [(1, 124, 31), (74, 20, 20), (32, 185, 28)];

/// Appends tick `k`'s burst to `out`, numbering the frames from `*seq`.
pub fn burst<const N: usize>(k: usize, seq: &mut u8, out: &mut heapless::Vec<u8, N>) {
    let t = k as f32 * 0.1;
    let ms = BOOT_MS + 100 * k as u32;
    let (sys, comp) = AUTOPILOT;
    let v2 =
        |out: &mut heapless::Vec<u8, N>, seq: &mut u8, sys: u8, comp: u8, id: u32, p: &[u8]| {
            let extra = m::spec(id).map_or_else(
                || UNDECODED.iter().find(|u| u.0 == id).map_or(0, |u| u.1),
                |s| s.crc_extra,
            );
            encode_v2(out, *seq, sys, comp, id, extra, p);
            *seq = seq.wrapping_add(1);
        };
    let att = attitude(t);
    // The rates as the attitude's derivative, near enough for a test.
    let a1 = attitude(t + 0.01);
    let rates = [
        (a1[0] - att[0]) * 100.0,
        (a1[1] - att[1]) * 100.0,
        (a1[2] - att[2]) * 100.0,
    ];
    let mrad = rates.map(|r| (r * 1000.0) as i16);
    v2(
        out,
        seq,
        sys,
        comp,
        m::ATTITUDE,
        &payload::attitude(ms, att, rates),
    );
    v2(
        out,
        seq,
        sys,
        comp,
        m::SCALED_IMU2,
        &payload::scaled_imu2(ms + 2, mrad),
    );
    let imu_us = (ms as u64 + 3) * 1000;
    v2(
        out,
        seq,
        sys,
        comp,
        m::RAW_IMU,
        &payload::raw_imu(imu_us, mrad),
    );
    let hpa = 1013.25 + depth(t) * 1000.0 * 9.80665 / 100.0;
    let press = payload::scaled_pressure2(ms + 5, hpa);
    if !k.is_multiple_of(2) {
        encode_v1(out, *seq, sys, comp, m::SCALED_PRESSURE2, 195, &press[..14]);
        *seq = seq.wrapping_add(1);
    } else {
        v2(out, seq, sys, comp, m::SCALED_PRESSURE2, &press);
    }
    let servo = payload::servo_output_raw((ms + 7).wrapping_mul(1000), pwm(t));
    v2(out, seq, sys, comp, m::SERVO_OUTPUT_RAW, &servo);
    let in_drop = (DROPOUT.0..DROPOUT.1).contains(&k);
    let silent = in_drop && k >= (DROPOUT.0 + DROPOUT.1) / 2;
    if k.is_multiple_of(2) && !silent {
        let v = velocity(t);
        let dt = 0.2f32;
        let conf = if in_drop { 0.0 } else { 97.0 };
        let d = [v[0] * dt, v[1] * dt, v[2] * dt];
        let us = DVL_EPOCH_US + 100_000 * k as u64;
        let p = payload::vision_position_delta(us, 200_000, d, conf);
        v2(out, seq, DVL.0, DVL.1, m::VISION_POSITION_DELTA, &p);
    }
    if k.is_multiple_of(10) {
        v2(out, seq, sys, comp, m::HEARTBEAT, &payload::heartbeat());
    }
    for (i, (id, _, len)) in UNDECODED.iter().enumerate() {
        let mut p = [0u8; 32];
        for (j, b) in p.iter_mut().enumerate().take(*len) {
            *b = (k as u8).wrapping_mul(31).wrapping_add((i * 7 + j) as u8);
        }
        v2(out, seq, sys, comp, *id, &p[..*len]);
    }
}
