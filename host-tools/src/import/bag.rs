//! ROS 2 bags: MCAP (read by the `mcap` crate, Foxglove's) and the sqlite3
//! `.db3` of older distributions (read with `rusqlite`: tables `topics` and
//! `messages`), CDR payloads decoded by [`super::cdr`].
//!
//! Topics are found by message type: `mavros_msgs/msg/RCOut` (motor PWM),
//! `sensor_msgs/msg/Imu` (attitude and rates), `geometry_msgs/msg/PoseStamped`
//! and `nav_msgs/msg/Odometry` (motion-capture pose; an odometry's twist
//! too), `geometry_msgs/msg/TwistStamped` and `…/TwistWithCovarianceStamped`
//! (motion-capture or DVL twist), `sensor_msgs/msg/BatteryState` and
//! `mavros_msgs/msg/State` (armed). Of several topics of one type the one
//! with the most messages is taken. Times are the bag's receive stamps (one
//! clock for every topic). Frames follow ROS's REP 103 — world ENU, body
//! FLU — unless a frame id ends in `_ned` (world) or `_frd` (body); a
//! twist whose frame id is `world`, `map`, `odom` or ends in `_enu`/`_ned`
//! is in world axes, otherwise in body axes. Everything is turned into
//! rovnet's NED world and x-forward, y-starboard, z-down body axes.

use super::cdr::{Cdr, Short};
use super::{LogFormat, Position, Problems, Recording, Series, SourceKind, VelFrame, Velocity};
use crate::angle::wrap_angle;
use std::collections::BTreeMap;
use std::path::Path;

/// One message: topic index, receive time (ns), CDR bytes.
type Raw = (usize, u64, Vec<u8>);

/// A bag's topics (name, type) and messages.
type Contents = (Vec<(String, String)>, Vec<Raw>);

/// Topics (name, type) and messages of a bag file.
fn messages(
    path: &Path,
    bytes: &[u8],
    format: LogFormat,
    p: &mut Problems,
) -> Result<Contents, String> {
    let mut topics: Vec<(String, String)> = vec![];
    let mut out = vec![];
    match format {
        LogFormat::Mcap => {
            // mcap 0.26 can panic on malformed records (found by the import
            // fuzz target: an integer overflow under debug assertions on a
            // chunk whose declared size is smaller than its records, a slice
            // index out of range in its linear reader): such a file is an
            // error here, not a crash, and the panic's own message is not
            // printed (the hook is silent while the reader runs; the import
            // runs on this thread alone).
            let hook = std::panic::take_hook();
            std::panic::set_hook(Box::new(|_| {}));
            let read =
                std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| mcap_messages(bytes, p)));
            std::panic::set_hook(hook);
            match read {
                Ok(r) => (topics, out) = r?,
                Err(_) => {
                    return Err("a malformed MCAP record (the MCAP reader gave up on it)".into())
                }
            }
        }
        LogFormat::Sqlite => {
            let flags = rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY;
            let db = rusqlite::Connection::open_with_flags(path, flags)
                .map_err(|e| format!("not a readable sqlite3 bag: {e}"))?;
            let q = |e: rusqlite::Error| {
                format!("not a ROS 2 sqlite3 bag (tables topics, messages): {e}")
            };
            let mut st = db
                .prepare("SELECT id, name, type FROM topics ORDER BY id")
                .map_err(q)?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, String>(1)?,
                        r.get::<_, String>(2)?,
                    ))
                })
                .map_err(q)?;
            let mut index = BTreeMap::new();
            for r in rows {
                let (id, name, ty) = r.map_err(q)?;
                index.insert(id, topics.len());
                topics.push((name, ty));
            }
            let mut st = db
                .prepare("SELECT topic_id, timestamp, data FROM messages ORDER BY id")
                .map_err(q)?;
            let rows = st
                .query_map([], |r| {
                    Ok((
                        r.get::<_, i64>(0)?,
                        r.get::<_, i64>(1)?,
                        r.get::<_, Vec<u8>>(2)?,
                    ))
                })
                .map_err(q)?;
            for r in rows {
                match r {
                    Ok((id, t, data)) => match index.get(&id) {
                        Some(i) if t >= 0 => out.push((*i, t as u64, data)),
                        _ => p.corrupt += 1,
                    },
                    Err(_) => p.corrupt += 1,
                }
            }
        }
        _ => return Err("not a ROS 2 bag".into()),
    }
    Ok((topics, out))
}

/// The topics and messages of an MCAP file, as far as it reads.
fn mcap_messages(bytes: &[u8], p: &mut Problems) -> Result<Contents, String> {
    let mut topics: Vec<(String, String)> = vec![];
    let mut out = vec![];
    let opts = mcap::read::Options::IgnoreEndMagic.into();
    let stream = mcap::MessageStream::new_with_options(bytes, opts)
        .map_err(|e| format!("not a readable MCAP file: {e}"))?;
    let mut ids = BTreeMap::new();
    for m in stream {
        match m {
            Ok(m) => {
                let ty = m
                    .channel
                    .schema
                    .as_ref()
                    .map(|s| s.name.clone())
                    .unwrap_or_default();
                let key = (m.channel.topic.clone(), ty);
                let n = topics.len();
                let i = *ids.entry(key.clone()).or_insert(n);
                if i == n {
                    topics.push(key);
                }
                out.push((i, m.log_time, m.data.into_owned()));
            }
            Err(e) => {
                // The stream cannot go past a bad record.
                p.notes.push(format!(
                    "the MCAP file stops being readable after {} messages ({e}): the rest is lost",
                    out.len()
                ));
                break;
            }
        }
    }
    Ok((topics, out))
}

/// REP 103 world ENU → NED.
fn enu_to_ned(v: [f64; 3]) -> [f64; 3] {
    [v[1], v[0], -v[2]]
}

/// REP 103 body FLU → FRD.
fn flu_to_frd(v: [f64; 3]) -> [f64; 3] {
    [v[0], -v[1], -v[2]]
}

/// Roll, pitch, yaw (NED, FRD body) of a quaternion (x, y, z, w) that
/// rotates body into world axes, given the frames it is expressed in.
fn euler(q: [f64; 4], world_ned: bool, body_frd: bool) -> [f64; 3] {
    let n = (q.iter().map(|x| x * x).sum::<f64>()).sqrt();
    let [x, y, z, w] = q.map(|v| v / n);
    let r = [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - z * w),
            2.0 * (x * z + y * w),
        ],
        [
            2.0 * (x * y + z * w),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - x * w),
        ],
        [
            2.0 * (x * z - y * w),
            2.0 * (y * z + x * w),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ];
    // R_ned_frd = A·R·B with A: world → NED, B: FRD → body frame.
    let a = if world_ned {
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    } else {
        [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    };
    let b = if body_frd {
        [1.0, 1.0, 1.0]
    } else {
        [1.0, -1.0, -1.0]
    };
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * r[k][j] * b[j]).sum();
        }
    }
    let theta = (-m[2][0]).clamp(-1.0, 1.0).asin();
    [
        m[2][1].atan2(m[2][2]),
        theta,
        wrap_angle(m[1][0].atan2(m[0][0])),
    ]
}

fn world_frame(id: &str) -> bool {
    matches!(id, "world" | "map" | "odom") || id.ends_with("_enu") || id.ends_with("_ned")
}

/// What one topic gives, decoded.
#[derive(Default)]
struct Decoded {
    pwm: Series<8>,
    attitude: Series<3>,
    gyro: Series<3>,
    position: Series<3>,
    twist: Series<3>,
    twist_world: bool,
    voltage: Series<1>,
    armed: Vec<(f64, bool)>,
    bad: usize,
}

fn decode(ty: &str, msgs: &[(f64, &[u8])]) -> Decoded {
    let mut d = Decoded::default();
    for (t, b) in msgs {
        let r: Result<(), Short> = (|| {
            let mut c = Cdr::new(b)?;
            let (_, frame) = c.header()?;
            let ned = frame.ends_with("_ned");
            match ty {
                "mavros_msgs/msg/RCOut" => {
                    let ch = c.u16_seq()?;
                    let mut p = [f64::NAN; 8];
                    for (i, v) in ch.iter().take(8).enumerate() {
                        if *v > 0 {
                            p[i] = *v as f64;
                        }
                    }
                    d.pwm.push(*t, p);
                }
                "sensor_msgs/msg/Imu" => {
                    let q = c.f64s::<4>()?;
                    let _cov = c.f64s::<9>()?;
                    let w = c.f64s::<3>()?;
                    if q.iter().any(|x| *x != 0.0) {
                        d.attitude.push(*t, euler(q, ned, ned));
                    }
                    d.gyro.push(*t, if ned { w } else { flu_to_frd(w) });
                }
                "geometry_msgs/msg/PoseStamped" | "nav_msgs/msg/Odometry" => {
                    let child = if ty == "nav_msgs/msg/Odometry" {
                        c.string()?
                    } else {
                        String::new()
                    };
                    let pos = c.f64s::<3>()?;
                    let q = c.f64s::<4>()?;
                    d.position.push(*t, if ned { pos } else { enu_to_ned(pos) });
                    d.attitude
                        .push(*t, euler(q, ned, ned || child.ends_with("_frd")));
                    if ty == "nav_msgs/msg/Odometry" {
                        let _cov = c.f64s::<36>()?;
                        let v = c.f64s::<3>()?;
                        let frd = child.ends_with("_frd");
                        d.twist.push(*t, if frd { v } else { flu_to_frd(v) });
                    }
                }
                "geometry_msgs/msg/TwistStamped"
                | "geometry_msgs/msg/TwistWithCovarianceStamped" => {
                    let v = c.f64s::<3>()?;
                    d.twist_world = world_frame(&frame);
                    let v = match (d.twist_world, ned, frame.ends_with("_frd")) {
                        (true, true, _) | (false, _, true) => v,
                        (true, false, _) => enu_to_ned(v),
                        (false, _, false) => flu_to_frd(v),
                    };
                    d.twist.push(*t, v);
                }
                "sensor_msgs/msg/BatteryState" => d.voltage.push(*t, [c.f32()? as f64]),
                "mavros_msgs/msg/State" => {
                    let _connected = c.u8()?;
                    let armed = c.u8()? != 0;
                    if d.armed.last().is_none_or(|l| l.1 != armed) {
                        d.armed.push((*t, armed));
                    }
                }
                _ => {}
            }
            Ok(())
        })();
        if r.is_err() {
            d.bad += 1;
        }
    }
    d
}

/// Reads a ROS 2 bag (a `.mcap` or `.db3` file).
pub fn read(
    path: &Path,
    bytes: &[u8],
    format: LogFormat,
    p: &mut Problems,
) -> Result<Recording, String> {
    let (topics, raw) = messages(path, bytes, format, p)?;
    let mut rec = Recording {
        format: "ROS 2 bag",
        ..Recording::default()
    };
    let Some(first) = raw.iter().map(|r| r.1).min() else {
        return Err("the bag has no messages".into());
    };
    let last = raw.iter().map(|r| r.1).max().unwrap_or(first);
    let epoch_ns = first / 1_000_000_000 * 1_000_000_000;
    rec.epoch = Some((epoch_ns / 1_000_000_000) as f64);
    let time = |ns: u64| (ns - epoch_ns) as f64 * 1e-9;
    rec.span = (time(first), time(last));
    let mut by_topic: Vec<Vec<(f64, &[u8])>> = vec![vec![]; topics.len()];
    for (i, t, b) in &raw {
        by_topic[*i].push((time(*t), b.as_slice()));
    }
    // The busiest topic of each type.
    let mut best: BTreeMap<&str, usize> = BTreeMap::new();
    for (i, (name, ty)) in topics.iter().enumerate() {
        rec.counts
            .insert(format!("{name} ({ty})"), by_topic[i].len());
        let e = best.entry(ty.as_str()).or_insert(i);
        if by_topic[i].len() > by_topic[*e].len() {
            *e = i;
        }
    }
    let take = |ty: &str| {
        best.get(ty)
            .map(|&i| (topics[i].0.clone(), decode(ty, &by_topic[i])))
    };
    let mut bad = 0;
    if let Some((name, d)) = take("mavros_msgs/msg/RCOut") {
        rec.pwm = d.pwm;
        rec.pwm_label = name;
        bad += d.bad;
    }
    if let Some((name, d)) = take("sensor_msgs/msg/Imu") {
        rec.gyro = d.gyro;
        rec.gyro_label = name.clone();
        if !d.attitude.is_empty() {
            rec.attitude = d.attitude;
            rec.attitude_label = name;
        }
        bad += d.bad;
    }
    for ty in ["geometry_msgs/msg/PoseStamped", "nav_msgs/msg/Odometry"] {
        if let Some((name, d)) = take(ty) {
            if rec.attitude.is_empty() {
                rec.attitude = d.attitude;
                rec.attitude_label = name.clone();
            }
            rec.positions.push(Position {
                kind: SourceKind::Position,
                label: name.clone(),
                series: d.position,
            });
            if !d.twist.is_empty() {
                rec.velocities.push(Velocity {
                    kind: SourceKind::Twist,
                    label: format!("{name} (twist)"),
                    frame: VelFrame::Body,
                    series: d.twist,
                });
            }
            bad += d.bad;
        }
    }
    for ty in [
        "geometry_msgs/msg/TwistStamped",
        "geometry_msgs/msg/TwistWithCovarianceStamped",
    ] {
        if let Some((name, d)) = take(ty) {
            let frame = if d.twist_world {
                VelFrame::Ned
            } else {
                VelFrame::Body
            };
            rec.velocities.push(Velocity {
                kind: SourceKind::Twist,
                label: name,
                frame,
                series: d.twist,
            });
            bad += d.bad;
        }
    }
    if let Some((name, d)) = take("sensor_msgs/msg/BatteryState") {
        rec.voltage = d.voltage;
        rec.voltage_label = name;
        bad += d.bad;
    }
    if let Some((name, d)) = take("mavros_msgs/msg/State") {
        rec.armed = d.armed;
        rec.armed_label = name;
        if rec.armed.first().is_some_and(|a| !a.1) {
            rec.armed.remove(0);
        } else if let Some(a) = rec.armed.first_mut() {
            a.0 = rec.span.0;
        }
        bad += d.bad;
    }
    p.corrupt += bad;
    Ok(rec)
}
