//! What a log holds and what it lacks for identification, in a few lines.

use super::rows::Rows;
use super::{Recording, Series, SourceKind};

/// Rate (Hz) and the longest gap (s, with when) of a series.
fn rate<const N: usize>(s: &Series<N>) -> Option<(f64, f64, f64)> {
    let (a, b) = (*s.t.first()?, *s.t.last()?);
    if s.t.len() < 2 || b <= a {
        return None;
    }
    let (mut gap, mut at) = (0.0, a);
    for w in s.t.windows(2) {
        if w[1] - w[0] > gap {
            gap = w[1] - w[0];
            at = w[0];
        }
    }
    Some(((s.t.len() - 1) as f64 / (b - a), gap, at))
}

fn channel<const N: usize>(lines: &mut Vec<String>, what: &str, label: &str, s: &Series<N>) {
    match rate(s) {
        Some((hz, gap, at)) => {
            let gap = if gap > 5.0 / hz.max(1e-9) && gap > 0.5 {
                format!("; longest gap {gap:.1} s at {at:.1} s")
            } else {
                String::new()
            };
            lines.push(format!(
                "  {what}: {label}, {} samples at {hz:.1} Hz{gap}",
                s.t.len()
            ));
        }
        None if !s.is_empty() => lines.push(format!("  {what}: {label}, {} sample", s.t.len())),
        None => {}
    }
}

/// The summary of a recording and the rows made from it.
pub fn summary(name: &str, rec: &Recording, rows: Option<&Rows>, dt: f64) -> Vec<String> {
    let mut l = vec![];
    let (a, b) = rec.span;
    l.push(format!(
        "{name}: {} log, {:.1} s ({a:.1}–{b:.1} s on its clock)",
        rec.format,
        b - a
    ));
    let armed = rec.armed_intervals();
    if rec.armed_label.is_empty() {
        l.push("  armed: the log does not say (no arm state): all of it is taken".into());
    } else {
        let total: f64 = armed.iter().map(|(a, b)| b - a).sum();
        let list: Vec<String> = armed
            .iter()
            .take(4)
            .map(|(a, b)| format!("{a:.1}–{b:.1} s"))
            .collect();
        let more = if armed.len() > 4 {
            format!(" and {} more", armed.len() - 4)
        } else {
            String::new()
        };
        l.push(format!(
            "  armed ({}): {total:.1} s{}{}{more}",
            rec.armed_label,
            if list.is_empty() { "" } else { " in " },
            list.join(", ")
        ));
    }
    channel(&mut l, "motor PWM", &rec.pwm_label, &rec.pwm);
    channel(&mut l, "attitude", &rec.attitude_label, &rec.attitude);
    channel(&mut l, "rates", &rec.gyro_label, &rec.gyro);
    for v in &rec.velocities {
        channel(&mut l, "velocity", &v.label, &v.series);
    }
    for p in &rec.positions {
        channel(&mut l, "position", &p.label, &p.series);
    }
    channel(&mut l, "depth", &rec.depth_label, &rec.depth);
    channel(&mut l, "battery", &rec.voltage_label, &rec.voltage);
    channel(&mut l, "pilot commands", &rec.commands_label, &rec.commands);
    let p = &rec.problems;
    if p.corrupt + p.unknown + p.truncated_bytes + p.bad_formats > 0
        || !p.backwards.is_empty()
        || !p.repeated.is_empty()
        || !p.notes.is_empty()
    {
        let mut s = vec![];
        if p.corrupt > 0 {
            s.push(format!(
                "{} corrupt stretch(es) or frame(s) skipped ({} bytes searched through)",
                p.corrupt, p.skipped_bytes
            ));
        }
        if p.unknown > 0 {
            s.push(format!(
                "{} frame(s) of unknown message ids skipped",
                p.unknown
            ));
        }
        if p.truncated_bytes > 0 {
            s.push(format!(
                "the last record is truncated ({} bytes dropped)",
                p.truncated_bytes
            ));
        }
        if p.bad_formats > 0 {
            s.push(format!("{} format record(s) unusable", p.bad_formats));
        }
        for (ch, n) in &p.backwards {
            s.push(format!(
                "{n} sample(s) of {ch} dropped: their time stamp goes back"
            ));
        }
        s.extend(p.notes.iter().cloned());
        for (ch, n) in &p.repeated {
            s.push(format!(
                "{n} sample(s) of {ch} repeat the time stamp before them (the first kept)"
            ));
        }
        l.push(format!("  problems: {}", s.join("; ")));
    }
    let mut missing = vec![];
    let measured = rec
        .velocities
        .iter()
        .any(|v| v.kind != SourceKind::Ekf && !v.series.is_empty())
        || rec
            .positions
            .iter()
            .any(|p| p.kind == SourceKind::Position && p.series.t.len() > 1);
    if !measured {
        let ekf = if rec
            .velocities
            .iter()
            .any(|v| v.kind == SourceKind::Ekf && !v.series.is_empty())
        {
            " (--velocity ekf takes the autopilot's EKF estimate, which is not a measurement)"
        } else {
            ""
        };
        missing.push(format!("no DVL or position source: velocities cannot be measured; use a motion-capture bag or a DVL{ekf}"));
    }
    if rec.pwm.is_empty() {
        missing.push(
            "no motor outputs: τ cannot be computed (--inputs commands uses the pilot's commands)"
                .into(),
        );
    }
    if rec.gyro.is_empty() {
        missing.push("no gyro: p q r missing".into());
    }
    if rec.attitude.is_empty() {
        missing.push("no attitude: φ θ ψ missing".into());
    }
    if rec.voltage.is_empty() {
        missing.push(
            "no battery voltage: the T200 table is read at the vehicle file's voltage or --battery"
                .into(),
        );
    }
    for m in missing {
        l.push(format!("  missing: {m}"));
    }
    if let Some(r) = rows {
        if let (Some(first), Some(last)) = (r.rows.first(), r.rows.last()) {
            l.push(format!(
                "  imported {:.1}–{:.1} s at {dt} s: {} rows, columns {}",
                first[0],
                last[0],
                r.rows.len(),
                r.columns.join(",")
            ));
        }
        if r.dropped > 0 {
            l.push(format!(
                "  {} grid times left out: a value there is not a finite number (corrupt records)",
                r.dropped
            ));
        }
        if let Some(v) = &r.velocity {
            l.push(format!("  u v w from {v}"));
        }
        if let Some(p) = &r.position {
            l.push(format!("  x y z from {p}"));
        }
        if r.volts.0.is_finite() {
            l.push(format!(
                "  T200 table at {:.2}–{:.2} V ({})",
                r.volts.0, r.volts.1, r.volts_from
            ));
        }
    }
    l
}
