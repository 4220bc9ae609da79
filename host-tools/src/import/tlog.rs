//! MAVLink telemetry logs (`.tlog`, written by QGroundControl or BlueOS):
//! each record is a big-endian u64 Unix time in µs and one MAVLink frame.
//!
//! Frames are checked (CRC with the message's CRC_EXTRA) and decoded by the
//! `mavlink` crate's ArduPilot dialect; the records themselves are cut
//! here, since the crate reads frames, not tlog records. A frame whose
//! CRC fails or that does not decode is counted as corrupt and skipped;
//! the reader then goes on after it if a record plausibly starts there,
//! or searches byte by byte for the next one. Frames of message ids the
//! dialect does not know are counted and skipped. The messages used and
//! their fields: `docs/import.md`.

use super::{
    Messages, MsgTable, Position, Problems, Recording, Series, SourceKind, VelFrame, Velocity,
};
use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{MavlinkVersion, Message};

/// A record's time must lie between 2000 and 2100 to be taken for one.
const PLAUSIBLE_US: std::ops::Range<u64> = 946_684_800_000_000..4_102_444_800_000_000;

/// The frame starting at `b[0]`: its length, or `None` if it is not one.
fn frame_len(b: &[u8]) -> Option<usize> {
    let len = *b.get(1)? as usize;
    let n = match b[0] {
        0xFD => 12 + len + if b.get(2)? & 1 != 0 { 13 } else { 0 },
        0xFE => 8 + len,
        _ => return None,
    };
    (n <= b.len()).then_some(n)
}

/// Whether a record could start at `b[0]` (a plausible time and a magic
/// byte after it).
fn plausible(b: &[u8]) -> bool {
    b.len() >= 10
        && PLAUSIBLE_US.contains(&u64::from_be_bytes(b[..8].try_into().unwrap_or([0; 8])))
        && matches!(b[8], 0xFD | 0xFE)
}

enum Frame {
    Message(Box<MavMessage>, u8, u8),
    Unknown,
    Corrupt,
}

fn decode(f: &[u8]) -> Frame {
    let (version, header, id) = match f[0] {
        0xFD => (
            MavlinkVersion::V2,
            10,
            u32::from_le_bytes([f[7], f[8], f[9], 0]),
        ),
        _ => (MavlinkVersion::V1, 6, f[5] as u32),
    };
    let len = f[1] as usize;
    let payload = &f[header..header + len];
    let crc = u16::from_le_bytes([f[header + len], f[header + len + 1]]);
    let (sys, comp) = match version {
        MavlinkVersion::V2 => (f[5], f[6]),
        MavlinkVersion::V1 => (f[3], f[4]),
    };
    if MavMessage::default_message_from_id(id).is_none() {
        return Frame::Unknown;
    }
    if mavlink::calculate_crc(&f[1..header + len], MavMessage::extra_crc(id)) != crc {
        return Frame::Corrupt;
    }
    match MavMessage::parse(version, id, payload) {
        Ok(m) => Frame::Message(Box::new(m), sys, comp),
        Err(_) => Frame::Corrupt,
    }
}

/// A message's name, its numeric fields and its text field, if any.
type Fields = (&'static str, Vec<(&'static str, f64)>, Option<String>);

/// The fields rovnet reads of a message, by name (`docs/import.md`).
fn fields(m: &MavMessage) -> Option<Fields> {
    use MavMessage as M;
    let f = |v: f32| v as f64;
    Some(match m {
        M::HEARTBEAT(d) => (
            "HEARTBEAT",
            vec![
                ("type", d.mavtype as u32 as f64),
                ("autopilot", d.autopilot as u32 as f64),
                ("base_mode", d.base_mode.bits() as f64),
                ("custom_mode", d.custom_mode as f64),
                ("system_status", d.system_status as u32 as f64),
            ],
            None,
        ),
        M::PARAM_VALUE(d) => (
            "PARAM_VALUE",
            vec![
                ("param_id", f64::NAN),
                ("param_value", f(d.param_value)),
                ("param_index", d.param_index as f64),
            ],
            Some(
                d.param_id
                    .to_str()
                    .unwrap_or("")
                    .trim_end_matches('\0')
                    .to_string(),
            ),
        ),
        M::SERVO_OUTPUT_RAW(d) => (
            "SERVO_OUTPUT_RAW",
            vec![
                ("time_usec", d.time_usec as f64),
                ("port", d.port as f64),
                ("servo1_raw", d.servo1_raw as f64),
                ("servo2_raw", d.servo2_raw as f64),
                ("servo3_raw", d.servo3_raw as f64),
                ("servo4_raw", d.servo4_raw as f64),
                ("servo5_raw", d.servo5_raw as f64),
                ("servo6_raw", d.servo6_raw as f64),
                ("servo7_raw", d.servo7_raw as f64),
                ("servo8_raw", d.servo8_raw as f64),
            ],
            None,
        ),
        M::ATTITUDE(d) => (
            "ATTITUDE",
            vec![
                ("time_boot_ms", d.time_boot_ms as f64),
                ("roll", f(d.roll)),
                ("pitch", f(d.pitch)),
                ("yaw", f(d.yaw)),
                ("rollspeed", f(d.rollspeed)),
                ("pitchspeed", f(d.pitchspeed)),
                ("yawspeed", f(d.yawspeed)),
            ],
            None,
        ),
        M::SYS_STATUS(d) => (
            "SYS_STATUS",
            vec![("voltage_battery", d.voltage_battery as f64)],
            None,
        ),
        M::VFR_HUD(d) => (
            "VFR_HUD",
            vec![("alt", f(d.alt)), ("climb", f(d.climb))],
            None,
        ),
        M::LOCAL_POSITION_NED(d) => (
            "LOCAL_POSITION_NED",
            vec![
                ("time_boot_ms", d.time_boot_ms as f64),
                ("x", f(d.x)),
                ("y", f(d.y)),
                ("z", f(d.z)),
                ("vx", f(d.vx)),
                ("vy", f(d.vy)),
                ("vz", f(d.vz)),
            ],
            None,
        ),
        M::VISION_POSITION_DELTA(d) => (
            "VISION_POSITION_DELTA",
            vec![
                ("time_usec", d.time_usec as f64),
                ("time_delta_usec", d.time_delta_usec as f64),
                ("position_delta_0", f(d.position_delta[0])),
                ("position_delta_1", f(d.position_delta[1])),
                ("position_delta_2", f(d.position_delta[2])),
                ("confidence", f(d.confidence)),
            ],
            None,
        ),
        M::VISION_SPEED_ESTIMATE(d) => (
            "VISION_SPEED_ESTIMATE",
            vec![
                ("usec", d.usec as f64),
                ("x", f(d.x)),
                ("y", f(d.y)),
                ("z", f(d.z)),
            ],
            None,
        ),
        M::VISION_POSITION_ESTIMATE(d) => (
            "VISION_POSITION_ESTIMATE",
            vec![
                ("usec", d.usec as f64),
                ("x", f(d.x)),
                ("y", f(d.y)),
                ("z", f(d.z)),
            ],
            None,
        ),
        M::MANUAL_CONTROL(d) => (
            "MANUAL_CONTROL",
            vec![
                ("x", d.x as f64),
                ("y", d.y as f64),
                ("z", d.z as f64),
                ("r", d.r as f64),
                ("buttons", d.buttons as f64),
            ],
            None,
        ),
        _ => return None,
    })
}

/// Reads a tlog into one table per message type rovnet uses (columns
/// `time_unix_us`, `sysid`, `compid`, then the fields), counting what it
/// skips.
pub fn read(
    b: &[u8],
    problems: &mut Problems,
) -> (Messages, std::collections::BTreeMap<String, usize>) {
    let mut out = Messages::default();
    let mut counts = std::collections::BTreeMap::new();
    let mut i = 0;
    let mut searching = false;
    while i + 8 < b.len() {
        let at = &b[i..];
        let whole = frame_len(&at[8..]);
        let Some(n) = whole.filter(|_| plausible(at)) else {
            if whole.is_none() && plausible(at) && !searching {
                // A record whose frame runs past the end of the file.
                problems.truncated_bytes = b.len() - i;
                break;
            }
            if !searching {
                problems.corrupt += 1;
                searching = true;
            }
            problems.skipped_bytes += 1;
            i += 1;
            continue;
        };
        let frame = &at[8..8 + n];
        let time = u64::from_be_bytes(at[..8].try_into().unwrap_or([0; 8]));
        let ok_after = 8 + n == at.len() || plausible(&at[8 + n..]);
        match decode(frame) {
            Frame::Message(m, sys, comp) => {
                searching = false;
                *counts.entry(m.message_name().to_string()).or_insert(0) += 1;
                if let Some((name, values, text)) = fields(&m) {
                    let table = out.tables.entry(name.to_string()).or_insert_with(|| {
                        out.order.push(name.to_string());
                        let mut columns: Vec<String> = ["time_unix_us", "sysid", "compid"]
                            .map(String::from)
                            .to_vec();
                        columns.extend(values.iter().map(|(k, _)| k.to_string()));
                        MsgTable {
                            columns,
                            rows: vec![],
                            text: vec![],
                        }
                    });
                    let mut row = vec![time as f64, sys as f64, comp as f64];
                    row.extend(values.iter().map(|(_, v)| *v));
                    table.rows.push(row);
                    table.text.push(text.into_iter().collect());
                }
                i += 8 + n;
            }
            Frame::Unknown if ok_after => {
                searching = false;
                problems.unknown += 1;
                i += 8 + n;
            }
            Frame::Corrupt if ok_after => {
                searching = false;
                problems.corrupt += 1;
                i += 8 + n;
            }
            _ => {
                if !searching {
                    problems.corrupt += 1;
                    searching = true;
                }
                problems.skipped_bytes += 1;
                i += 1;
            }
        }
    }
    if i < b.len() && i + 8 >= b.len() && problems.truncated_bytes == 0 {
        problems.truncated_bytes = b.len() - i;
    }
    (out, counts)
}

/// A tlog's tables as a recording, on a clock that starts at the first
/// record's whole second (`epoch`).
pub fn recording(m: &Messages, counts: std::collections::BTreeMap<String, usize>) -> Recording {
    let mut rec = Recording {
        format: "MAVLink telemetry",
        counts,
        ..Recording::default()
    };
    let first = m
        .tables
        .values()
        .filter_map(|t| t.rows.first().map(|r| r[0]))
        .fold(f64::INFINITY, f64::min);
    let last = m
        .tables
        .values()
        .filter_map(|t| t.rows.last().map(|r| r[0]))
        .fold(f64::NEG_INFINITY, f64::max);
    if !first.is_finite() {
        return rec;
    }
    let epoch_us = (first / 1e6).floor() * 1e6;
    rec.epoch = Some(epoch_us / 1e6);
    rec.span = ((first - epoch_us) * 1e-6, (last - epoch_us) * 1e-6);
    let time = |r: &Vec<f64>| (r[0] - epoch_us) * 1e-6;
    let get = |n: &str| m.tables.get(n);
    let col = |t: &MsgTable, n: &str| t.col(n).unwrap_or(0);
    if let Some(t) = get("PARAM_VALUE") {
        let v = col(t, "param_value");
        for (r, text) in t.rows.iter().zip(&t.text) {
            if let Some(name) = text.first() {
                rec.params.insert(name.clone(), r[v]);
            }
        }
    }
    // The vehicle's messages only: the autopilot's system and component.
    let vehicle = get("HEARTBEAT").and_then(|t| {
        let (ty, ap) = (col(t, "type"), col(t, "autopilot"));
        // MAV_TYPE_GCS = 6, MAV_AUTOPILOT_INVALID = 8.
        t.rows
            .iter()
            .find(|r| r[ty] != 6.0 && r[ap] != 8.0)
            .map(|r| (r[1], r[2]))
    });
    let from_vehicle = |r: &&Vec<f64>| vehicle.is_none_or(|(s, _)| r[1] == s);
    if let (Some(t), Some((s, c))) = (get("HEARTBEAT"), vehicle) {
        let bm = col(t, "base_mode");
        let mut last = None;
        for r in t.rows.iter().filter(|r| r[1] == s && r[2] == c) {
            // MAV_MODE_FLAG_SAFETY_ARMED = 128.
            let armed = (r[bm] as u32) & 128 != 0;
            if last != Some(armed) {
                rec.armed.push((time(r), armed));
                last = Some(armed);
            }
        }
        rec.armed_label = "HEARTBEAT".into();
        // The first heartbeat says the state from the start.
        if let Some(first) = rec.armed.first_mut() {
            if !first.1 {
                rec.armed.remove(0);
            } else {
                first.0 = rec.span.0;
            }
        }
    }
    if let Some(t) = get("SERVO_OUTPUT_RAW") {
        let motors = super::ardupilot::servo_motors(&rec.params, 8);
        let port = col(t, "port");
        let c0 = col(t, "servo1_raw");
        for r in t
            .rows
            .iter()
            .filter(from_vehicle)
            .filter(|r| r[port] == 0.0)
        {
            let mut pwm = [f64::NAN; 8];
            for (n, m) in motors.iter().enumerate() {
                if let Some(m) = m {
                    if r[c0 + n] > 0.0 {
                        pwm[*m] = r[c0 + n];
                    }
                }
            }
            rec.pwm.push(time(r), pwm);
        }
        rec.pwm_label = "SERVO_OUTPUT_RAW".into();
    }
    if let Some(t) = get("ATTITUDE") {
        let c = col(t, "roll");
        for r in t.rows.iter().filter(from_vehicle) {
            rec.attitude.push(time(r), [r[c], r[c + 1], r[c + 2]]);
            rec.gyro.push(time(r), [r[c + 3], r[c + 4], r[c + 5]]);
        }
        rec.attitude_label = "ATTITUDE".into();
        rec.gyro_label = "ATTITUDE (rollspeed, pitchspeed, yawspeed)".into();
    }
    if let Some(t) = get("VFR_HUD") {
        let c = col(t, "alt");
        for r in t.rows.iter().filter(from_vehicle) {
            rec.depth.push(time(r), [-r[c]]);
        }
        rec.depth_label = "VFR_HUD (−alt)".into();
    }
    if let Some(t) = get("SYS_STATUS") {
        let c = col(t, "voltage_battery");
        for r in t
            .rows
            .iter()
            .filter(from_vehicle)
            .filter(|r| r[c] > 0.0 && r[c] < 65535.0)
        {
            rec.voltage.push(time(r), [r[c] / 1000.0]);
        }
        rec.voltage_label = "SYS_STATUS (voltage_battery)".into();
    }
    if let Some(t) = get("VISION_POSITION_DELTA") {
        let (dt, p) = (col(t, "time_delta_usec"), col(t, "position_delta_0"));
        let mut s = Series::default();
        for r in t.rows.iter().filter(|r| r[dt] > 0.0) {
            let d = r[dt] * 1e-6;
            s.push(time(r), [r[p] / d, r[p + 1] / d, r[p + 2] / d]);
        }
        rec.velocities.push(Velocity {
            kind: SourceKind::Dvl,
            label: "VISION_POSITION_DELTA (position_delta / time_delta, body axes)".into(),
            frame: VelFrame::Body,
            series: s,
        });
    }
    let xyz = |t: &MsgTable, first: &str| {
        let c = col(t, first);
        let mut s = Series::default();
        for r in &t.rows {
            s.push(time(r), [r[c], r[c + 1], r[c + 2]]);
        }
        s
    };
    if let Some(t) = get("VISION_SPEED_ESTIMATE") {
        rec.velocities.push(Velocity {
            kind: SourceKind::Dvl,
            label: "VISION_SPEED_ESTIMATE (NED)".into(),
            frame: VelFrame::Ned,
            series: xyz(t, "x"),
        });
    }
    if let Some(t) = get("VISION_POSITION_ESTIMATE") {
        rec.positions.push(Position {
            kind: SourceKind::Position,
            label: "VISION_POSITION_ESTIMATE".into(),
            series: xyz(t, "x"),
        });
    }
    if let Some(t) = get("LOCAL_POSITION_NED") {
        rec.velocities.push(Velocity {
            kind: SourceKind::Ekf,
            label: "LOCAL_POSITION_NED (EKF, NED)".into(),
            frame: VelFrame::Ned,
            series: xyz(t, "vx"),
        });
        rec.positions.push(Position {
            kind: SourceKind::Ekf,
            label: "LOCAL_POSITION_NED (EKF)".into(),
            series: xyz(t, "x"),
        });
    }
    if let Some(t) = get("MANUAL_CONTROL") {
        // x forward, y lateral, r yaw in [-1000, 1000]; z throttle in
        // [0, 1000] with 500 neutral (ArduSub's joystick convention).
        let c = col(t, "x");
        for r in &t.rows {
            let u = |v: f64| (v / 1000.0).clamp(-1.0, 1.0);
            let throttle = ((r[c + 2] - 500.0) / 500.0).clamp(-1.0, 1.0);
            rec.commands.push(
                time(r),
                [0.0, 0.0, u(r[c + 3]), throttle, u(r[c]), u(r[c + 1])],
            );
        }
        rec.commands_label = "MANUAL_CONTROL".into();
    }
    rec
}
