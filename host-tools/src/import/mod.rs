//! `rovnet import`: what a vehicle records, as the data CSV the rest of
//! rovnet reads.
//!
//! Each reader turns one format into a [`Recording`] — time series of the
//! motor PWM, attitude, gyro, velocity and position sources, depth,
//! battery voltage, pilot commands, arm state and parameters, with what it
//! counted and skipped:
//!
//! * [`dataflash`] — ArduPilot DataFlash (`.BIN`), through [`ardupilot`]
//!   (which DataFlash messages mean what);
//! * [`tlog`] — MAVLink telemetry logs (`.tlog`);
//! * [`bag`] — ROS 2 bags (MCAP, and sqlite3 `.db3`), CDR payloads decoded
//!   by [`cdr`].
//!
//! [`rows`] puts a recording on a regular grid: τ from the PWM through
//! the thruster map of `dynamics::thrusters` (T200 at the battery voltage,
//! `MOT_n_DIRECTION`, the frame's geometry), body velocities from the
//! best source, p q r from the gyro, φ θ ψ from the attitude; [`summary`]
//! says what the log holds and what is missing. [`export`] writes the
//! synthetic `.tlog` and `.BIN` of a simulated run (the round trip's other
//! half). [`open`] finds a log's file and reads it with a size limit.
//! `docs/import.md` documents every message and field used.

pub mod ardupilot;
pub mod bag;
pub mod cdr;
pub mod dataflash;
pub mod export;
pub mod open;
pub mod pipeline;
pub mod rows;
pub mod summary;
pub mod tlog;

use std::collections::{BTreeMap, HashMap};

/// The messages of a DataFlash log, one table per message name.
#[derive(Clone, Debug, Default)]
pub struct Messages {
    /// Tables by name.
    pub tables: HashMap<String, MsgTable>,
    /// Names in order of first appearance.
    pub order: Vec<String>,
    /// DataFlash type ids and their message names (FMT records).
    pub types: Vec<(u8, String)>,
}

/// One message type's records: numeric fields (NaN for text fields) and
/// the text fields of each record in column order.
#[derive(Clone, Debug, Default)]
pub struct MsgTable {
    /// The message type's field names, one per column of `rows`.
    pub columns: Vec<String>,
    /// One row per record.
    pub rows: Vec<Vec<f64>>,
    /// Each record's text fields, in column order.
    pub text: Vec<Vec<String>>,
}

impl MsgTable {
    /// Index of a field.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// What a reader counted and skipped.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Problems {
    /// Corrupt stretches or frames skipped.
    pub corrupt: usize,
    /// Bytes skipped inside them.
    pub skipped_bytes: usize,
    /// Bytes of an incomplete last record.
    pub truncated_bytes: usize,
    /// Format records that could not be used.
    pub bad_formats: usize,
    /// Frames of message ids the reader does not know.
    pub unknown: usize,
    /// Other things the reader met, each a sentence.
    pub notes: Vec<String>,
    /// Samples dropped because their time went back, per channel.
    pub backwards: BTreeMap<String, usize>,
    /// Samples dropped because they repeat the time of the one before,
    /// per channel.
    pub repeated: BTreeMap<String, usize>,
}

/// A time series of `N` values, times in s on the recording's clock.
#[derive(Clone, Debug, Default)]
pub struct Series<const N: usize> {
    /// Sample times, s.
    pub t: Vec<f64>,
    /// The values, one array per sample time in `t`.
    pub v: Vec<[f64; N]>,
}

impl<const N: usize> Series<N> {
    /// Appends a sample.
    pub fn push(&mut self, t: f64, v: [f64; N]) {
        self.t.push(t);
        self.v.push(v);
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// Sorts out samples whose time does not increase (kept: the first of
    /// equal times, in file order) and returns how many went back and how
    /// many repeated the time before.
    pub fn drop_backwards(&mut self) -> (usize, usize) {
        let mut keep_t = Vec::with_capacity(self.t.len());
        let mut keep_v = Vec::with_capacity(self.v.len());
        let mut repeated = 0;
        for (t, v) in self.t.iter().zip(&self.v) {
            match keep_t.last() {
                Some(l) if *t == *l => repeated += 1,
                Some(l) if !(*t > *l) => {}
                _ if !t.is_finite() => {}
                _ => {
                    keep_t.push(*t);
                    keep_v.push(*v);
                }
            }
        }
        let dropped = self.t.len() - keep_t.len();
        self.t = keep_t;
        self.v = keep_v;
        (dropped - repeated, repeated)
    }
}

/// The frame a velocity is given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VelFrame {
    /// Body axes (x forward, y starboard, z down).
    Body,
    /// North-east-down axes (the earth frame).
    Ned,
}

/// What a velocity or position source is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, clap::ValueEnum)]
pub enum SourceKind {
    /// A Doppler velocity log (or any vision-odometry velocity).
    Dvl,
    /// Motion capture or odometry twist.
    Twist,
    /// Differentiated measured positions (motion capture, vision).
    Position,
    /// The autopilot's own estimate (EKF): not a measurement.
    Ekf,
}

/// A velocity source: which, what it was made from, its frame, its values.
#[derive(Clone, Debug)]
pub struct Velocity {
    /// What the velocity is measured by (or whether it is an estimate).
    pub kind: SourceKind,
    /// The messages or topic it came from.
    pub label: String,
    /// Frame of the values.
    pub frame: VelFrame,
    /// The velocities, m/s, in `frame`.
    pub series: Series<3>,
}

/// A position source (NED, m).
#[derive(Clone, Debug)]
pub struct Position {
    /// [`SourceKind::Position`] (measured) or [`SourceKind::Ekf`].
    pub kind: SourceKind,
    /// The messages or topic it came from.
    pub label: String,
    /// x y z NED, m.
    pub series: Series<3>,
}

/// Everything a reader found, on one clock.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// The format's name (`DataFlash`, `MAVLink telemetry`, `ROS 2 bag`).
    pub format: &'static str,
    /// Unix time of t = 0, s, when the log has wall-clock stamps.
    pub epoch: Option<f64>,
    /// Motor PWM of M1–M8, µs (NaN: not given), with the message name.
    pub pwm: Series<8>,
    /// Where the PWM came from.
    pub pwm_label: String,
    /// Roll, pitch, yaw, rad.
    pub attitude: Series<3>,
    /// Where the attitude came from.
    pub attitude_label: String,
    /// p q r, rad/s.
    pub gyro: Series<3>,
    /// Where the rates came from.
    pub gyro_label: String,
    /// Every velocity source the log holds, measured or estimated.
    pub velocities: Vec<Velocity>,
    /// Every position source the log holds, measured or estimated.
    pub positions: Vec<Position>,
    /// Depth, m (down positive), with its source.
    pub depth: Series<1>,
    /// Where the depth came from.
    pub depth_label: String,
    /// Battery voltage, V.
    pub voltage: Series<1>,
    /// Where the voltage came from.
    pub voltage_label: String,
    /// Pilot commands in [-1, 1]: roll, pitch, yaw, throttle (up),
    /// forward, lateral.
    pub commands: Series<6>,
    /// Where the commands came from.
    pub commands_label: String,
    /// Arm state changes (time, armed).
    pub armed: Vec<(f64, bool)>,
    /// Where the arm state came from; empty when the log has none.
    pub armed_label: String,
    /// Autopilot parameters by name (PARM, PARAM_VALUE).
    pub params: HashMap<String, f64>,
    /// Records or frames per message type (or topic).
    pub counts: BTreeMap<String, usize>,
    /// What was counted and skipped.
    pub problems: Problems,
    /// First and last time stamp of the whole log, s.
    pub span: (f64, f64),
}

impl Recording {
    /// Drops samples whose time does not increase in every series,
    /// counting them per channel.
    pub fn drop_backwards(&mut self) {
        let mut note = |name: &str, (back, rep): (usize, usize)| {
            if back > 0 {
                *self.problems.backwards.entry(name.to_string()).or_default() += back;
            }
            if rep > 0 {
                *self.problems.repeated.entry(name.to_string()).or_default() += rep;
            }
        };
        note(&self.pwm_label.clone(), self.pwm.drop_backwards());
        note(&self.attitude_label.clone(), self.attitude.drop_backwards());
        note(&self.gyro_label.clone(), self.gyro.drop_backwards());
        note(&self.depth_label.clone(), self.depth.drop_backwards());
        note(&self.voltage_label.clone(), self.voltage.drop_backwards());
        note(&self.commands_label.clone(), self.commands.drop_backwards());
        for v in &mut self.velocities {
            let n = v.series.drop_backwards();
            note(&v.label.clone(), n);
        }
        for p in &mut self.positions {
            let n = p.series.drop_backwards();
            note(&p.label.clone(), n);
        }
    }

    /// The armed intervals, from the arm state changes; a log whose first
    /// change is a disarm was armed from its start.
    pub fn armed_intervals(&self) -> Vec<(f64, f64)> {
        let mut out = vec![];
        let mut start = match self.armed.first() {
            Some((_, false)) => Some(self.span.0),
            _ => None,
        };
        for &(t, a) in &self.armed {
            match (a, start) {
                (true, None) => start = Some(t),
                (false, Some(s)) => {
                    out.push((s, t));
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            out.push((s, self.span.1));
        }
        out
    }
}

/// The formats `rovnet import` reads.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LogFormat {
    /// ArduPilot DataFlash `.BIN`.
    DataFlash,
    /// MAVLink telemetry `.tlog`.
    Tlog,
    /// ROS 2 bag in MCAP.
    Mcap,
    /// ROS 2 bag in sqlite3.
    Sqlite,
}

/// The format of a log from its first bytes (and its name for a `.tlog`,
/// which has no magic number).
pub fn sniff(head: &[u8], name: &str) -> Option<LogFormat> {
    if head.starts_with(&[0xA3, 0x95, 0x80]) {
        return Some(LogFormat::DataFlash);
    }
    if head.starts_with(b"\x89MCAP0\r\n") {
        return Some(LogFormat::Mcap);
    }
    if head.starts_with(b"SQLite format 3\0") {
        return Some(LogFormat::Sqlite);
    }
    let lower = name.to_ascii_lowercase();
    if lower.ends_with(".tlog") || (head.len() > 8 && matches!(head[8], 0xFD | 0xFE)) {
        return Some(LogFormat::Tlog);
    }
    if lower.ends_with(".bin") {
        return Some(LogFormat::DataFlash);
    }
    None
}
