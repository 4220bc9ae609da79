//! Synthetic vehicle logs of a simulated run: what an ArduSub vehicle
//! flying the simulated τ would record, as a MAVLink `.tlog` and a
//! DataFlash `.BIN` (`rovnet simulate --tlog/--bin`), so that `rovnet
//! import` can be checked end to end against a known truth.
//!
//! The run flies the τ its thrusters deliver ([`realise`]): the commanded
//! τ's least-norm thrusts, scaled down together until every one is within
//! the T200's reach (as ArduSub scales its motor outputs), through the
//! inverse T200 map at the battery voltage and `MOT_n_DIRECTION`, rounded
//! to a whole µs — and τ is what those PWM give. Each row then becomes, at
//! its time: that PWM, the attitude, the gyro rates, the DVL's body-axis
//! position change over the last row interval (`v·Δt`, so that `Δp/Δt` is
//! the row's velocity) and the depth. The parameters `FRAME_CONFIG`, `MOT_n_DIRECTION` and
//! `SERVOn_FUNCTION` come first; the vehicle is armed from the first row
//! to the last.

use crate::angle::wrap_angle;
use crate::error::{bail, Result};
use dynamics::thrusters::{ThrusterLayout, T200};
use mavlink::dialects::ardupilotmega as mav;

/// `MOT_n_DIRECTION` the synthetic logs record: those of the public Heavy
/// log (`docs/ardusub.md`), so that the import's reversal is exercised.
pub const REVERSE: [i8; 8] = [-1, -1, 1, 1, -1, 1, 1, -1];

/// Unix time of the first row of a synthetic tlog, s.
pub const EPOCH: u64 = 1_700_000_000;

/// One row of a simulated run, as the export needs it.
#[derive(Clone, Copy, Debug)]
pub struct SimRow {
    /// Time, s (from 0).
    pub t: f64,
    /// Motor PWM of M1–M8, µs ([`realise`]).
    pub pwm: [u16; 8],
    /// u v w p q r.
    pub nu: [f64; 6],
    /// x y z φ θ ψ.
    pub eta: [f64; 6],
}

/// The motor PWM for a commanded τ and the τ they deliver, and whether the
/// thrusts had to be scaled down to fit the T200's reach. `tau_max` bounds
/// the result too (the plant's own limits): the scale shrinks until the
/// delivered τ is within them.
pub fn realise(
    tau: &[f64; 6],
    layout: &ThrusterLayout,
    tau_max: &[f64; 6],
) -> ([u16; 8], [f64; 6], bool) {
    let t200 = T200::at(layout.voltage);
    let (lo, hi) = t200.range();
    let f = layout.allocate(tau);
    let mut scale = 1.0f64;
    for x in f {
        scale = scale.max(if x > 0.0 { x / hi } else { x / lo });
    }
    let scaled = scale > 1.0;
    loop {
        let mut pwm = [1500u16; 8];
        let mut thrust = [0.0; 8];
        for i in 0..layout.motors.as_slice().len().min(8) {
            let d = REVERSE[i] as f64;
            let p = (t200.pwm(f[i] / scale)).round().clamp(1100.0, 1900.0);
            thrust[i] = t200.thrust(p);
            pwm[i] = (1500.0 + d * (p - 1500.0)) as u16;
        }
        let got = layout.wrench(&thrust);
        if got.iter().zip(tau_max).all(|(g, m)| g.abs() <= *m) || scale > 1e3 {
            return (pwm, got, scaled);
        }
        scale *= 1.01;
    }
}

fn params(layout: &ThrusterLayout) -> Vec<(String, f32)> {
    let mut p = vec![(
        "FRAME_CONFIG".to_string(),
        layout.frame.frame_config() as f32,
    )];
    for i in 0..layout.frame.motors() {
        p.push((format!("MOT_{}_DIRECTION", i + 1), REVERSE[i] as f32));
    }
    for i in 0..layout.frame.motors() {
        p.push((format!("SERVO{}_FUNCTION", i + 1), 33.0 + i as f32));
    }
    p
}

fn interval(rows: &[SimRow], k: usize) -> f64 {
    match (k.checked_sub(1), rows.get(k + 1)) {
        (Some(j), _) => rows[k].t - rows[j].t,
        (None, Some(n)) => n.t - rows[k].t,
        _ => 0.1,
    }
}

/// The synthetic `.tlog` of a run.
pub fn tlog(rows: &[SimRow], layout: &ThrusterLayout) -> Result<Vec<u8>> {
    if rows.is_empty() {
        bail!("nothing to export: the run has no rows");
    }
    let mut out = Vec::new();
    let mut seq = 0u8;
    let mut put = |out: &mut Vec<u8>, t: f64, m: mav::MavMessage| -> Result<()> {
        let us = EPOCH * 1_000_000 + (t * 1e6).round().max(0.0) as u64;
        out.extend_from_slice(&us.to_be_bytes());
        let h = mavlink::MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: seq,
        };
        seq = seq.wrapping_add(1);
        mavlink::write_v2_msg(out, h, &m)
            .map_err(|e| crate::error::err!("writing a MAVLink frame: {e}"))?;
        Ok(())
    };
    let heartbeat = |armed: bool| {
        let mut mode = mav::MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED;
        if armed {
            mode |= mav::MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED;
        }
        mav::MavMessage::HEARTBEAT(mav::HEARTBEAT_DATA {
            custom_mode: 19,
            mavtype: mav::MavType::MAV_TYPE_SUBMARINE,
            autopilot: mav::MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: mode,
            system_status: mav::MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    };
    let t0 = rows[0].t;
    put(&mut out, t0, heartbeat(true))?;
    let ps = params(layout);
    for (i, (name, value)) in ps.iter().enumerate() {
        let m = mav::MavMessage::PARAM_VALUE(mav::PARAM_VALUE_DATA {
            param_value: *value,
            param_count: ps.len() as u16,
            param_index: i as u16,
            param_id: name.as_str().into(),
            param_type: mav::MavParamType::MAV_PARAM_TYPE_REAL32,
        });
        put(&mut out, t0, m)?;
    }
    let mut next_slow = t0;
    for (k, r) in rows.iter().enumerate() {
        let boot_ms = (r.t * 1e3).round() as u32;
        if r.t >= next_slow {
            put(&mut out, r.t, heartbeat(true))?;
            let v = (layout.voltage * 1000.0).round() as u16;
            let m = mav::MavMessage::SYS_STATUS(mav::SYS_STATUS_DATA {
                voltage_battery: v,
                battery_remaining: -1,
                ..Default::default()
            });
            put(&mut out, r.t, m)?;
            next_slow += 1.0;
        }
        let p = r.pwm;
        let m = mav::MavMessage::SERVO_OUTPUT_RAW(mav::SERVO_OUTPUT_RAW_DATA {
            time_usec: (r.t * 1e6).round() as u32,
            servo1_raw: p[0],
            servo2_raw: p[1],
            servo3_raw: p[2],
            servo4_raw: p[3],
            servo5_raw: p[4],
            servo6_raw: p[5],
            servo7_raw: p[6],
            servo8_raw: p[7],
            port: 0,
        });
        put(&mut out, r.t, m)?;
        let m = mav::MavMessage::ATTITUDE(mav::ATTITUDE_DATA {
            time_boot_ms: boot_ms,
            roll: wrap_angle(r.eta[3]) as f32,
            pitch: r.eta[4] as f32,
            yaw: wrap_angle(r.eta[5]) as f32,
            rollspeed: r.nu[3] as f32,
            pitchspeed: r.nu[4] as f32,
            yawspeed: r.nu[5] as f32,
        });
        put(&mut out, r.t, m)?;
        let dt = interval(rows, k);
        let m = mav::MavMessage::VISION_POSITION_DELTA(mav::VISION_POSITION_DELTA_DATA {
            time_usec: (r.t * 1e6).round() as u64,
            time_delta_usec: (dt * 1e6).round() as u64,
            angle_delta: [0.0; 3],
            position_delta: [
                (r.nu[0] * dt) as f32,
                (r.nu[1] * dt) as f32,
                (r.nu[2] * dt) as f32,
            ],
            confidence: 100.0,
        });
        put(&mut out, r.t, m)?;
        let m = mav::MavMessage::VFR_HUD(mav::VFR_HUD_DATA {
            alt: -r.eta[2] as f32,
            ..Default::default()
        });
        put(&mut out, r.t, m)?;
    }
    let end = rows[rows.len() - 1].t;
    put(&mut out, end, heartbeat(false))?;
    Ok(out)
}

/// A DataFlash writer: FMT records first, then records of those types.
struct Bin {
    out: Vec<u8>,
}

/// The message types of a synthetic `.BIN`: type, name, format, columns.
const BIN_TYPES: [(u8, &str, &str, &str); 7] = [
    (64, "PARM", "QNf", "TimeUS,Name,Value"),
    (
        65,
        "RCOU",
        "QHHHHHHHHHHHHHH",
        "TimeUS,C1,C2,C3,C4,C5,C6,C7,C8,C9,C10,C11,C12,C13,C14",
    ),
    (
        66,
        "ATT",
        "QccccCCCC",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw",
    ),
    (
        67,
        "IMU",
        "QBffffff",
        "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ",
    ),
    (
        68,
        "VISO",
        "Qffffffff",
        "TimeUS,dt,AngDX,AngDY,AngDZ,PosDX,PosDY,PosDZ,conf",
    ),
    (69, "BARO", "QBfff", "TimeUS,I,Alt,Press,Temp"),
    (
        70,
        "ARM",
        "QBIBB",
        "TimeUS,ArmState,ArmChecks,Forced,Method",
    ),
];

fn padded(s: &str, n: usize) -> Vec<u8> {
    let mut b = s.as_bytes().to_vec();
    b.resize(n, 0);
    b
}

impl Bin {
    fn new() -> Bin {
        let mut b = Bin { out: vec![] };
        b.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", 89);
        for (ty, name, format, columns) in BIN_TYPES {
            let len = 3 + format
                .bytes()
                .map(|c| match c {
                    b'B' => 1,
                    b'H' | b'c' | b'C' => 2,
                    b'f' | b'I' => 4,
                    b'Q' => 8,
                    b'N' => 16,
                    _ => 0,
                })
                .sum::<usize>();
            b.fmt(ty, name, format, columns, len as u8);
        }
        b
    }

    fn fmt(&mut self, ty: u8, name: &str, format: &str, columns: &str, len: u8) {
        self.out.extend_from_slice(&[0xA3, 0x95, 128, ty, len]);
        self.out.extend(padded(name, 4));
        self.out.extend(padded(format, 16));
        self.out.extend(padded(columns, 64));
    }

    fn record(&mut self, ty: u8, t: f64, body: &[u8]) {
        self.out.extend_from_slice(&[0xA3, 0x95, ty]);
        self.out
            .extend_from_slice(&((t * 1e6).round().max(0.0) as u64).to_le_bytes());
        self.out.extend_from_slice(body);
    }
}

fn f32s(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| (*x as f32).to_le_bytes()).collect()
}

fn centi(deg: f64) -> [u8; 2] {
    ((deg * 100.0)
        .round()
        .clamp(i16::MIN as f64, i16::MAX as f64) as i16)
        .to_le_bytes()
}

/// The synthetic `.BIN` of a run (TimeUS = the run's t).
pub fn bin(rows: &[SimRow], layout: &ThrusterLayout) -> Result<Vec<u8>> {
    if rows.is_empty() {
        bail!("nothing to export: the run has no rows");
    }
    let mut b = Bin::new();
    let t0 = rows[0].t;
    for (name, value) in params(layout) {
        let mut body = padded(&name, 16);
        body.extend_from_slice(&value.to_le_bytes());
        b.record(64, t0, &body);
    }
    b.record(70, t0, &[1, 0, 0, 0, 0, 0, 0]);
    for (k, r) in rows.iter().enumerate() {
        let mut body: Vec<u8> = r.pwm.iter().flat_map(|p| p.to_le_bytes()).collect();
        body.resize(28, 0);
        b.record(65, r.t, &body);
        let (roll, pitch) = (wrap_angle(r.eta[3]).to_degrees(), r.eta[4].to_degrees());
        let yaw = r.eta[5].to_degrees().rem_euclid(360.0);
        let yaw_c = ((yaw * 100.0).round() as u32 % 36000) as u16;
        let mut body = vec![];
        for a in [roll, roll, pitch, pitch] {
            body.extend_from_slice(&centi(a));
        }
        body.extend_from_slice(&yaw_c.to_le_bytes());
        body.extend_from_slice(&yaw_c.to_le_bytes());
        body.extend_from_slice(&[0; 4]);
        b.record(66, r.t, &body);
        let mut body = vec![0u8];
        body.extend(f32s(&[r.nu[3], r.nu[4], r.nu[5], 0.0, 0.0, -9.81]));
        b.record(67, r.t, &body);
        let dt = interval(rows, k);
        let mut body = f32s(&[dt, 0.0, 0.0, 0.0]);
        body.extend(f32s(&[r.nu[0] * dt, r.nu[1] * dt, r.nu[2] * dt, 100.0]));
        b.record(68, r.t, &body);
        let mut body = vec![0u8];
        body.extend(f32s(&[-r.eta[2], 101_325.0 + 9_810.0 * r.eta[2], 15.0]));
        b.record(69, r.t, &body);
    }
    b.record(70, rows[rows.len() - 1].t, &[0, 0, 0, 0, 0, 0, 0]);
    Ok(b.out)
}

/// Writes a synthetic log atomically.
pub fn write(path: &std::path::Path, bytes: &[u8]) -> Result<()> {
    crate::atomic::write_bytes(path, bytes)?;
    Ok(())
}
