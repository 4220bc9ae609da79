//! One log read and turned into rows on a grid (the core of `rovnet
//! import`, also what `--data LOG` on train and evaluate reads): the
//! reader for its format, the thruster layout and motor directions, the
//! rows.

use crate::error::{bail, err, Result};
use crate::import::open;
use crate::import::rows::{rows, Inputs, RowOptions, Rows, Span};
use crate::import::{ardupilot, bag, dataflash, tlog, LogFormat, Messages, Recording, SourceKind};
use dynamics::thrusters::{Frame, ThrusterLayout};
use std::path::{Path, PathBuf};

/// An import's settings.
#[derive(Debug, Clone)]
pub struct ImportConfig {
    /// The vehicle logs to import, each into its own rows.
    pub logs: Vec<PathBuf>,
    /// The CSV (one log) or a directory (several).
    pub out: PathBuf,
    /// Sample time of the rows, s.
    pub dt: f64,
    /// What the τ columns hold.
    pub inputs: Inputs,
    /// A vehicle preset or file with a `[thrusters]` section.
    pub vehicle: Option<String>,
    /// The frame, for a log that does not record `FRAME_CONFIG`.
    pub frame: Option<Frame>,
    /// Battery voltage for the T200 table, overriding the log's, V.
    pub battery: Option<f64>,
    /// `MOT_n_DIRECTION` of M1…, overriding the log's.
    pub mot_direction: Option<Vec<i8>>,
    /// The velocity source (`None`: the best measured one).
    pub velocity: Option<SourceKind>,
    /// Which part of each log.
    pub span: Span,
    /// Also write each message type used as DIR/NAME.csv.
    pub dump: Option<PathBuf>,
}

impl ImportConfig {
    /// The defaults `rovnet train --data LOG` imports a log with.
    pub fn defaults(log: &Path) -> ImportConfig {
        ImportConfig {
            logs: vec![log.to_path_buf()],
            out: PathBuf::new(),
            dt: 0.1,
            inputs: Inputs::Thrust,
            vehicle: None,
            frame: None,
            battery: None,
            mot_direction: None,
            velocity: None,
            span: Span::Armed,
            dump: None,
        }
    }
}

/// A log read and turned into rows, with everything said about it.
#[derive(Debug)]
pub struct Imported {
    /// What the reader found.
    pub recording: Recording,
    /// The message tables (for `--dump`).
    pub messages: Messages,
    /// The rows of the CSV and what was chosen to make them.
    pub rows: Rows,
    /// Notes on choices made for the user.
    pub notes: Vec<String>,
}

/// Reads one log whole (at most [`open::MAX_LOG_BYTES`]).
pub fn read_log(path: &Path) -> Result<(Recording, Messages)> {
    let (file, format, bytes) = open::read(path).map_err(|e| err!("{e}"))?;
    from_bytes(&bytes, format, &file).map_err(|e| err!("{}: {e}", file.display()))
}

/// A log in memory as a recording (`path` names an sqlite3 bag, which is
/// read from its file), time stamps that go back dropped and counted.
pub fn from_bytes(bytes: &[u8], format: LogFormat, path: &Path) -> Result<(Recording, Messages)> {
    let what = "not a DataFlash .BIN, MAVLink .tlog or ROS 2 bag (MCAP, sqlite3)";
    let mut problems = crate::import::Problems::default();
    let (mut rec, messages) = match format {
        LogFormat::DataFlash => {
            let m = dataflash::read(bytes, &mut problems);
            if m.tables.is_empty() {
                bail!("no DataFlash records (no FMT record describes the data): {what}");
            }
            (ardupilot::bin_recording(&m), m)
        }
        LogFormat::Tlog => {
            let (m, counts) = tlog::read(bytes, &mut problems);
            if counts.is_empty() {
                bail!("no MAVLink frame decodes: {what}");
            }
            (tlog::recording(&m, counts), m)
        }
        LogFormat::Mcap | LogFormat::Sqlite => {
            let r = bag::read(path, bytes, format, &mut problems).map_err(|e| err!("{e}"))?;
            (r, Messages::default())
        }
    };
    problems.notes.append(&mut rec.problems.notes);
    rec.problems = problems;
    rec.drop_backwards();
    Ok((rec, messages))
}

fn layout(rec: &Recording, c: &ImportConfig) -> Result<(ThrusterLayout, Vec<String>)> {
    let mut notes = vec![];
    let logged = match rec.params.get("FRAME_CONFIG") {
        Some(v) => Some(Frame::from_frame_config(*v as i64).ok_or_else(|| {
            err!("FRAME_CONFIG {v} is a frame rovnet does not know (it knows 1 VECTORED and 2 VECTORED_6DOF)")
        })?),
        None => None,
    };
    if let (Some(l), Some(f)) = (logged, c.frame) {
        if l != f {
            bail!(
                "--frame {} but the log's FRAME_CONFIG is {} ({})",
                f.name(),
                l.frame_config(),
                l.name()
            );
        }
    }
    let frame = logged.or(c.frame);
    if let Some(v) = &c.vehicle {
        let vehicle = crate::vehicle::load(v)?;
        let Some(t) = vehicle.params().thrusters else {
            bail!("vehicle {v}: no [thrusters] section (see vehicles/bluerov2-heavy.toml)");
        };
        if let Some(f) = frame {
            if f != t.frame {
                bail!(
                    "vehicle {v} has a {} frame but the log flies {} (FRAME_CONFIG {})",
                    t.frame.name(),
                    f.name(),
                    f.frame_config()
                );
            }
        }
        return Ok((t, notes));
    }
    let frame = match frame {
        Some(f) => f,
        None if c.inputs == Inputs::Commands => Frame::Vectored6Dof,
        None => bail!("the log does not record FRAME_CONFIG: give --frame vectored|vectored-6dof or --vehicle FILE"),
    };
    if c.inputs == Inputs::Thrust {
        notes.push(format!(
            "thruster geometry: the standard BlueROV2 {} layout (docs/ardusub.md); --vehicle FILE gives your own",
            frame.name()
        ));
    }
    Ok((
        match frame {
            Frame::Vectored => dynamics::VECTORED_THRUSTERS,
            Frame::Vectored6Dof => dynamics::HEAVY_THRUSTERS,
        },
        notes,
    ))
}

/// Reads a log and makes its rows.
pub fn import_one(path: &Path, c: &ImportConfig) -> Result<Imported> {
    let (recording, messages) = read_log(path)?;
    let ctx = |e: crate::error::Error| err!("{}: {e}", path.display());
    let (layout, mut notes) = layout(&recording, c).map_err(ctx)?;
    let mut reverse = [1i8; 8];
    match &c.mot_direction {
        Some(d) => reverse[..d.len().min(8)].copy_from_slice(&d[..d.len().min(8)]),
        None => {
            let mut missing = false;
            for (i, r) in reverse.iter_mut().enumerate().take(layout.frame.motors()) {
                match recording.params.get(&format!("MOT_{}_DIRECTION", i + 1)) {
                    Some(v) if *v < 0.0 => *r = -1,
                    Some(_) => {}
                    None => missing = true,
                }
            }
            if missing && c.inputs == Inputs::Thrust {
                notes.push("the log does not record MOT_n_DIRECTION: every motor taken as normal (--mot-direction sets them)".into());
            }
        }
    }
    let o = RowOptions {
        dt: c.dt,
        inputs: c.inputs,
        layout,
        battery: c.battery,
        reverse,
        velocity: c.velocity,
        span: c.span,
    };
    let rows = rows(&recording, &o).map_err(ctx)?;
    Ok(Imported {
        recording,
        messages,
        rows,
        notes,
    })
}
