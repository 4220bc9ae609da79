//! A [`Recording`] on a regular grid: the rows of the data CSV.
//!
//! Inputs (PWM, pilot commands) are held from their last sample, as the
//! thrusters hold a PWM until the next; states are interpolated linearly,
//! angles the short way round and wrapped to (−π, π]. τ is the thruster
//! layout's wrench of the held PWM (`dynamics::thrusters`): T200 at the
//! battery voltage of that moment, `MOT_n_DIRECTION`, `SERVOn_FUNCTION`
//! already applied by the reader. A velocity in NED (VISV,
//! VISION_SPEED_ESTIMATE, an EKF) is turned into body axes with the
//! attitude of the same moment.

use super::{Recording, Series, SourceKind, VelFrame};
use crate::angle::wrap_angle;
use crate::error::{bail, Result};
use dynamics::kinematics::ned_to_body;
use dynamics::thrusters::{ThrusterLayout, T200};

/// Most rows an import makes (about 3 GB in memory).
pub const MAX_ROWS: f64 = 2e7;

/// What the τ columns hold.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Inputs {
    /// Body forces and moments from the motor PWM, N and N·m.
    Thrust,
    /// The pilot's unitless commands in [-1, 1] (MANUAL_CONTROL, RCIN).
    Commands,
}

/// Which part of the log becomes rows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Span {
    /// From the first arming to the last disarming.
    Armed,
    /// The whole log.
    All,
}

/// How to turn a recording into rows.
#[derive(Clone, Debug)]
pub struct RowOptions {
    /// Sample time, s.
    pub dt: f64,
    /// What the τ columns hold.
    pub inputs: Inputs,
    /// The thrusters (frame, geometry, default voltage).
    pub layout: ThrusterLayout,
    /// Battery voltage that overrides the log's, V.
    pub battery: Option<f64>,
    /// `MOT_n_DIRECTION` of M1… (the log's parameters, or a flag).
    pub reverse: [i8; 8],
    /// The velocity source: `None` for the best measured one.
    pub velocity: Option<SourceKind>,
    /// Which part of the log.
    pub span: Span,
}

/// The rows and what was chosen to make them.
#[derive(Clone, Debug, Default)]
pub struct Rows {
    /// Column names (a subset of the data CSV's, in its order).
    pub columns: Vec<&'static str>,
    /// One row per grid time.
    pub rows: Vec<Vec<f64>>,
    /// The velocity source used, if any.
    pub velocity: Option<String>,
    /// The position source used, if any.
    pub position: Option<String>,
    /// The battery voltage range used, V.
    pub volts: (f64, f64),
    /// Where the voltage came from.
    pub volts_from: String,
    /// Grid times left out because a value there is not a finite number
    /// (corrupt records: a velocity or position so large that its
    /// interpolation or rotation overflows).
    pub dropped: usize,
}

/// A sampler of one series at increasing times.
struct Cursor<'a, const N: usize> {
    s: &'a Series<N>,
    j: usize,
}

impl<'a, const N: usize> Cursor<'a, N> {
    fn new(s: &'a Series<N>) -> Self {
        Cursor { s, j: 0 }
    }

    /// Moves to the last sample at or before `t`; a sample less than half
    /// a µs after `t` counts as at `t` (logs stamp in whole µs).
    fn seek(&mut self, t: f64) {
        while self.j + 1 < self.s.t.len() && self.s.t[self.j + 1] <= t + 5e-7 {
            self.j += 1;
        }
    }

    /// The last sample at or before `t` (the first before the series).
    fn held(&mut self, t: f64) -> [f64; N] {
        self.seek(t);
        self.s.v[self.j]
    }

    /// Linear between the samples around `t`, held beyond the ends;
    /// `angles` marks values interpolated the short way round.
    fn lerp(&mut self, t: f64, angles: [bool; N]) -> [f64; N] {
        self.seek(t);
        let a = self.s.v[self.j];
        if self.j + 1 >= self.s.t.len() || t <= self.s.t[self.j] {
            return a;
        }
        let b = self.s.v[self.j + 1];
        let w = (t - self.s.t[self.j]) / (self.s.t[self.j + 1] - self.s.t[self.j]);
        core::array::from_fn(|k| {
            if angles[k] {
                wrap_angle(a[k] + w * wrap_angle(b[k] - a[k]))
            } else {
                a[k] + w * (b[k] - a[k])
            }
        })
    }
}

/// Central differences of a position series (one-sided at the ends).
fn differentiate(p: &Series<3>) -> Series<3> {
    let n = p.t.len();
    let mut out = Series::default();
    if n < 2 {
        return out;
    }
    for i in 0..n {
        let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
        let dt = p.t[b] - p.t[a];
        out.push(
            p.t[i],
            core::array::from_fn(|k| (p.v[b][k] - p.v[a][k]) / dt),
        );
    }
    out
}

fn covers<const N: usize>(s: &Series<N>) -> Option<(f64, f64)> {
    Some((*s.t.first()?, *s.t.last()?))
}

/// The rows of `rec` on a grid of `o.dt`.
pub fn rows(rec: &Recording, o: &RowOptions) -> Result<Rows> {
    let mut out = Rows::default();
    let (lo, hi) = match o.span {
        Span::All => rec.span,
        Span::Armed => {
            let armed = rec.armed_intervals();
            if rec.armed_label.is_empty() {
                rec.span
            } else if armed.is_empty() {
                bail!(
                    "the vehicle is never armed in this log ({} has no armed time): pass --span all to import it disarmed",
                    rec.armed_label
                );
            } else {
                (armed[0].0, armed[armed.len() - 1].1)
            }
        }
    };
    let (input, input_name) = match o.inputs {
        Inputs::Thrust => (
            covers(&rec.pwm),
            "motor outputs (RCOU, SERVO_OUTPUT_RAW or /mavros/rc/out)",
        ),
        Inputs::Commands => (
            covers(&rec.commands),
            "pilot commands (MANUAL_CONTROL or RCIN)",
        ),
    };
    let Some(input) = input else {
        bail!("the log has no {input_name}: nothing to use as the inputs");
    };
    let velocity = match o.velocity {
        Some(k) => {
            let v = rec
                .velocities
                .iter()
                .find(|v| v.kind == k && !v.series.is_empty());
            let p = rec
                .positions
                .iter()
                .find(|p| p.kind == SourceKind::Position && !p.series.is_empty());
            match (k, v, p) {
                (SourceKind::Position, _, Some(p)) => Some((
                    differentiate(&p.series),
                    VelFrame::Ned,
                    format!("{} (derived: differentiated positions)", p.label),
                )),
                (_, Some(v), _) => Some((v.series.clone(), v.frame, v.label.clone())),
                _ => bail!(
                    "--velocity {}: the log has no such source",
                    format!("{k:?}").to_lowercase()
                ),
            }
        }
        None => {
            let measured = rec
                .velocities
                .iter()
                .filter(|v| v.kind != SourceKind::Ekf && !v.series.is_empty())
                .min_by_key(|v| (v.kind, v.frame == VelFrame::Ned));
            match measured {
                Some(v) => Some((v.series.clone(), v.frame, v.label.clone())),
                None => rec
                    .positions
                    .iter()
                    .find(|p| p.kind == SourceKind::Position && p.series.t.len() > 1)
                    .map(|p| {
                        (
                            differentiate(&p.series),
                            VelFrame::Ned,
                            format!("{} (derived: differentiated positions)", p.label),
                        )
                    }),
            }
        }
    };
    let position = rec
        .positions
        .iter()
        .filter(|p| !p.series.is_empty())
        .find(|p| p.kind == SourceKind::Position || o.velocity == Some(SourceKind::Ekf));
    let have_att = !rec.attitude.is_empty();
    if velocity.as_ref().is_some_and(|v| v.1 == VelFrame::Ned) && !have_att {
        bail!(
            "the velocity source is in NED but the log has no attitude to turn it into body axes"
        );
    }
    if rec.gyro.is_empty() && !have_att && velocity.is_none() {
        bail!("the log has no attitude, rates or velocities: nothing to identify");
    }
    let mut start = lo.max(input.0);
    let mut end = hi.min(input.1);
    let mut clip = |c: Option<(f64, f64)>| {
        if let Some((a, b)) = c {
            start = start.max(a);
            end = end.min(b);
        }
    };
    clip(covers(&rec.gyro));
    clip(covers(&rec.attitude));
    if let Some(v) = &velocity {
        clip(covers(&v.0));
    }
    if !(end > start + o.dt) {
        bail!(
            "the channels do not overlap for more than one --dt ({} s) in {:.1}–{:.1} s",
            o.dt,
            lo,
            hi
        );
    }
    let n = (end - start) / o.dt + 1e-9;
    if n > MAX_ROWS {
        bail!(
            "{start:.1}–{end:.1} s at --dt {} s would be {n:.3e} rows (the limit is {MAX_ROWS:.0e}): a larger --dt, or a log whose time stamps are broken",
            o.dt
        );
    }
    let n = n.floor() as usize + 1;
    out.columns = rovnet_io::columns::TAU.to_vec();
    out.columns.insert(0, "t");
    if velocity.is_some() {
        out.columns.extend(["u", "v", "w"]);
    }
    if !rec.gyro.is_empty() {
        out.columns.extend(["p", "q", "r"]);
    }
    if position.is_some() {
        out.columns.extend(["x", "y", "z"]);
    } else if !rec.depth.is_empty() {
        out.columns.push("z");
    }
    if have_att {
        out.columns.extend(["phi", "theta", "psi"]);
    }
    let (mut pwm, mut cmd) = (Cursor::new(&rec.pwm), Cursor::new(&rec.commands));
    let mut volt = (!rec.voltage.is_empty()).then(|| Cursor::new(&rec.voltage));
    let (mut att, mut gyro) = (Cursor::new(&rec.attitude), Cursor::new(&rec.gyro));
    let mut vel = velocity.as_ref().map(|v| Cursor::new(&v.0));
    let mut pos = position.map(|p| Cursor::new(&p.series));
    let mut depth = Cursor::new(&rec.depth);
    out.volts = (f64::INFINITY, f64::NEG_INFINITY);
    out.volts_from = match (o.battery, &volt) {
        (Some(v), _) => format!("--battery {v} V"),
        (None, Some(_)) => rec.voltage_label.clone(),
        (None, None) => format!(
            "the vehicle file's {} V (the log records no battery voltage)",
            o.layout.voltage
        ),
    };
    for k in 0..n {
        let t = start + k as f64 * o.dt;
        let mut row = Vec::with_capacity(out.columns.len());
        row.push(t);
        let e = if have_att {
            att.lerp(t, [true, false, true])
        } else {
            [0.0; 3]
        };
        match o.inputs {
            Inputs::Thrust => {
                let v = o.battery.unwrap_or_else(|| {
                    volt.as_mut()
                        .map(|c| c.lerp(t, [false])[0])
                        .unwrap_or(o.layout.voltage)
                });
                out.volts = (out.volts.0.min(v), out.volts.1.max(v));
                let p = pwm.held(t).map(|x| if x.is_finite() { x } else { 1500.0 });
                row.extend(o.layout.wrench_from_pwm(&p, &o.reverse, &T200::at(v)));
            }
            Inputs::Commands => {
                let c = cmd.held(t);
                row.extend([c[4], c[5], -c[3], c[0], c[1], c[2]]);
            }
        }
        if let (Some(v), Some((_, frame, _))) = (vel.as_mut(), &velocity) {
            let x = v.lerp(t, [false; 3]);
            row.extend(match frame {
                VelFrame::Body => x,
                VelFrame::Ned => ned_to_body(e[0], e[1], e[2], &x),
            });
        }
        if !rec.gyro.is_empty() {
            row.extend(gyro.lerp(t, [false; 3]));
        }
        if let Some(p) = pos.as_mut() {
            row.extend(p.lerp(t, [false; 3]));
        } else if !rec.depth.is_empty() {
            row.push(depth.lerp(t, [false])[0]);
        }
        if have_att {
            row.extend(e);
        }
        if row.iter().all(|v| v.is_finite()) {
            out.rows.push(row);
        } else {
            out.dropped += 1;
        }
    }
    out.velocity = velocity.map(|v| v.2);
    out.position = position.map(|p| p.label.clone());
    Ok(out)
}
