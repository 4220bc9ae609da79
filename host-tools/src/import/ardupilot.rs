//! What ArduSub's DataFlash messages mean: a [`Messages`] log turned into a
//! [`Recording`]. The fields, their units and frames are listed in
//! `docs/import.md`.

use super::{Messages, MsgTable, Position, Recording, Series, SourceKind, VelFrame, Velocity};
use crate::angle::wrap_angle;

/// Motor outputs of an ArduSub vehicle: `SERVOn_FUNCTION` 33–40 drive
/// motors 1–8. Returns, for output channel n (0-based), the motor index it
/// drives; without the parameters, channel n drives motor n.
pub fn servo_motors(
    params: &std::collections::HashMap<String, f64>,
    channels: usize,
) -> Vec<Option<usize>> {
    let any = (1..=16).any(|n| params.contains_key(&format!("SERVO{n}_FUNCTION")));
    (0..channels)
        .map(|n| {
            if !any {
                return (n < 8).then_some(n);
            }
            let f = params.get(&format!("SERVO{}_FUNCTION", n + 1)).copied()?;
            let m = f.round() as i64 - 33;
            (0..8).contains(&m).then_some(m as usize)
        })
        .collect()
}

/// The rows of `table` whose instance column (`I`, `Instance` or `C`, if
/// any) is 0, with their time in s.
fn first_instance<'a>(table: &'a MsgTable) -> impl Iterator<Item = (f64, &'a Vec<f64>)> + 'a {
    let ti = table.col("TimeUS");
    let inst = ["I", "Instance", "C"].iter().find_map(|c| table.col(c));
    table.rows.iter().filter_map(move |r| {
        let t = r[ti?] * 1e-6;
        match inst {
            Some(i) if r[i] != 0.0 => None,
            _ => Some((t, r)),
        }
    })
}

fn cols<const N: usize>(table: &MsgTable, names: [&str; N]) -> Option<[usize; N]> {
    let mut out = [0; N];
    for (k, n) in names.iter().enumerate() {
        out[k] = table.col(n)?;
    }
    Some(out)
}

fn series<const N: usize>(
    table: &MsgTable,
    names: [&str; N],
    map: impl Fn([f64; N]) -> [f64; N],
) -> Series<N> {
    let mut s = Series::default();
    if let Some(c) = cols(table, names) {
        for (t, r) in first_instance(table) {
            s.push(t, map(c.map(|i| r[i])));
        }
    }
    s
}

/// The unit label of `msg.field` from the log's FMTU and UNIT records.
fn unit(m: &Messages, msg: &str, field: &str) -> Option<String> {
    let ty = m.types.iter().rev().find(|(_, n)| n == msg)?.0 as f64;
    let fmtu = m.tables.get("FMTU")?;
    let (ft, ids) = (fmtu.col("FmtType")?, fmtu.col("UnitIds")?);
    let text_at = fmtu.columns[..ids]
        .iter()
        .enumerate()
        .filter(|(i, _)| fmtu.rows.first().is_some_and(|r| r[*i].is_nan()))
        .count();
    let row = fmtu.rows.iter().position(|r| r[ft] == ty)?;
    let id = fmtu.text[row]
        .get(text_at)?
        .chars()
        .nth(m.tables.get(msg)?.col(field)?)?;
    let units = m.tables.get("UNIT")?;
    let uid = units.col("Id")?;
    units.col("Label")?;
    let r = units.rows.iter().position(|r| r[uid] == id as u32 as f64)?;
    units.text[r].first().cloned()
}

/// Checks the units of the fields rovnet reads against what the log's
/// FMTU records say (a log without them is taken as ArduSub 4.1 writes
/// it), converting a gyro logged in deg/s.
fn check_units(m: &Messages, rec: &mut Recording) {
    for (msg, field, want) in [
        ("IMU", "GyrX", "rad/s"),
        ("ATT", "Roll", "deg"),
        ("BARO", "Alt", "m"),
    ] {
        match unit(m, msg, field).as_deref() {
            None => {}
            Some(u) if u == want => {}
            Some("deg/s") if want == "rad/s" => {
                rec.problems.notes.push(format!(
                    "{msg}.{field}: the log's FMTU says deg/s: converted to rad/s"
                ));
                for v in &mut rec.gyro.v {
                    *v = v.map(|x| x.to_radians());
                }
            }
            Some(u) => rec.problems.notes.push(format!(
                "{msg}.{field}: the log's unit is {u}, rovnet reads it as {want}"
            )),
        }
    }
}

/// A DataFlash log as a recording.
pub fn bin_recording(m: &Messages) -> Recording {
    let mut rec = Recording {
        format: "DataFlash",
        ..Recording::default()
    };
    for name in &m.order {
        rec.counts.insert(name.clone(), m.tables[name].rows.len());
    }
    let get = |n: &str| m.tables.get(n);
    if let Some(p) = get("PARM") {
        if let (Some(n), Some(v)) = (p.col("Name"), p.col("Value")) {
            let text_index = p.columns[..n]
                .iter()
                .enumerate()
                .filter(|(i, _)| p.rows.first().is_some_and(|r| r[*i].is_nan()))
                .count();
            for (row, text) in p.rows.iter().zip(&p.text) {
                if let Some(name) = text.get(text_index) {
                    rec.params.insert(name.clone(), row[v]);
                }
            }
        }
    }
    if let Some(t) = get("RCOU") {
        let chans: Vec<Option<usize>> = (1..=14).map(|n| t.col(&format!("C{n}"))).collect();
        let motors = servo_motors(&rec.params, chans.len());
        for (time, r) in first_instance(t) {
            let mut pwm = [f64::NAN; 8];
            for (n, c) in chans.iter().enumerate() {
                if let (Some(c), Some(Some(m))) = (c, motors.get(n)) {
                    if r[*c] > 0.0 {
                        pwm[*m] = r[*c];
                    }
                }
            }
            rec.pwm.push(time, pwm);
        }
        rec.pwm_label = "RCOU".into();
    }
    if let Some(t) = get("ATT") {
        let deg = |v: [f64; 3]| v.map(|a| wrap_angle(a.to_radians()));
        rec.attitude = series(t, ["Roll", "Pitch", "Yaw"], deg);
        rec.attitude_label = "ATT".into();
    }
    if let Some(t) = get("IMU") {
        rec.gyro = series(t, ["GyrX", "GyrY", "GyrZ"], |v| v);
        rec.gyro_label = "IMU".into();
    }
    if let Some(t) = get("BARO") {
        rec.depth = series(t, ["Alt"], |v| [-v[0]]);
        rec.depth_label = "BARO (−Alt)".into();
    }
    if let Some(t) = get("BAT") {
        rec.voltage = series(t, ["Volt"], |v| v);
        rec.voltage_label = "BAT".into();
    }
    if let Some(t) = get("VISO") {
        // Position deltas in body axes over dt s: the DVL's velocity.
        let mut s = Series::default();
        if let Some(c) = cols(t, ["dt", "PosDX", "PosDY", "PosDZ"]) {
            for (time, r) in first_instance(t) {
                let dt = r[c[0]];
                if dt > 0.0 {
                    s.push(time, [r[c[1]] / dt, r[c[2]] / dt, r[c[3]] / dt]);
                }
            }
        }
        rec.velocities.push(Velocity {
            kind: SourceKind::Dvl,
            label: "VISO (position deltas / dt, body axes)".into(),
            frame: VelFrame::Body,
            series: s,
        });
    }
    if let Some(t) = get("VISV") {
        rec.velocities.push(Velocity {
            kind: SourceKind::Dvl,
            label: "VISV (NED)".into(),
            frame: VelFrame::Ned,
            series: series(t, ["VX", "VY", "VZ"], |v| v),
        });
    }
    if let Some(t) = get("VISP") {
        rec.positions.push(Position {
            kind: SourceKind::Position,
            label: "VISP".into(),
            series: series(t, ["PX", "PY", "PZ"], |v| v),
        });
    }
    if let Some(t) = get("XKF1") {
        rec.velocities.push(Velocity {
            kind: SourceKind::Ekf,
            label: "XKF1 (EKF, NED)".into(),
            frame: VelFrame::Ned,
            series: series(t, ["VN", "VE", "VD"], |v| v),
        });
        rec.positions.push(Position {
            kind: SourceKind::Ekf,
            label: "XKF1 (EKF)".into(),
            series: series(t, ["PN", "PE", "PD"], |v| v),
        });
    }
    if let Some(t) = get("RCIN") {
        // ArduSub's input channels: 1 pitch, 2 roll, 3 throttle, 4 yaw,
        // 5 forward, 6 lateral, 1100–1900 µs around 1500.
        let c = |p: f64| ((p - 1500.0) / 400.0).clamp(-1.0, 1.0);
        let s = series(t, ["C1", "C2", "C3", "C4", "C5", "C6"], |v| v);
        for (time, v) in s.t.iter().zip(&s.v) {
            rec.commands.push(
                *time,
                [c(v[1]), c(v[0]), c(v[3]), c(v[2]), c(v[4]), c(v[5])],
            );
        }
        rec.commands_label = "RCIN".into();
    }
    let mut events = vec![];
    if let Some(t) = get("ARM") {
        if let (Some(ti), Some(a)) = (t.col("TimeUS"), t.col("ArmState")) {
            events.extend(t.rows.iter().map(|r| (r[ti] * 1e-6, r[a] != 0.0)));
            rec.armed_label = "ARM".into();
        }
    } else if let Some(t) = get("EV") {
        // Event ids 10 ARMED, 11 DISARMED.
        if let (Some(ti), Some(id)) = (t.col("TimeUS"), t.col("Id")) {
            for r in &t.rows {
                match r[id] as i64 {
                    10 => events.push((r[ti] * 1e-6, true)),
                    11 => events.push((r[ti] * 1e-6, false)),
                    _ => {}
                }
            }
            rec.armed_label = "EV".into();
        }
    }
    events.sort_by(|a, b| a.0.total_cmp(&b.0));
    rec.armed = events;
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for t in m.tables.values() {
        if let Some(ti) = t.col("TimeUS") {
            for r in &t.rows {
                let s = r[ti] * 1e-6;
                if s > 0.0 && s.is_finite() {
                    lo = lo.min(s);
                    hi = hi.max(s);
                }
            }
        }
    }
    rec.span = if lo <= hi { (lo, hi) } else { (0.0, 0.0) };
    check_units(m, &mut rec);
    rec
}
