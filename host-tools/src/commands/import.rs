//! `rovnet import`: vehicle logs (`.BIN`, `.tlog`, ROS 2 bags) into data
//! CSVs, with a summary of what each log holds and lacks.

use crate::error::{bail, err, Result};
use crate::import::open;
use crate::import::rows::{rows, Inputs, RowOptions, Rows, Span};
use crate::import::{
    ardupilot, bag, dataflash, summary, tlog, LogFormat, Messages, Recording, SourceKind,
};
use dynamics::thrusters::{Frame, ThrusterLayout};
use rovnet_io::outputs::Outputs;
use std::path::{Path, PathBuf};

/// An import's settings.
#[derive(Debug, Clone)]
pub struct ImportConfig {
    /// The logs.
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
    /// The rows.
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
        let vehicle = crate::simulate::vehicle::load(v)?;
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

/// The `# …` line above the header: where the rows came from and, for a
/// log with wall-clock stamps, the Unix time of t = 0.
fn provenance(path: &Path, imp: &Imported) -> String {
    let epoch = match imp.recording.epoch {
        Some(e) => format!("; t = 0 s is Unix time {e:.0} s"),
        None => "; t is the autopilot's time since boot".into(),
    };
    let units = match imp.rows.columns.get(1) {
        Some(_) if imp.rows.volts.0.is_finite() => "tau_* in N and N·m from the motor PWM",
        _ => "tau_* are the pilot's unitless commands",
    };
    format!(
        "# rovnet import of {} ({}){epoch}; {units}",
        path.file_name()
            .map(|n| n.to_string_lossy())
            .unwrap_or_default(),
        imp.recording.format
    )
}

/// Writes the rows as a data CSV at `out` (a staged output).
pub fn write_rows(out: &Path, path: &Path, imp: &Imported) -> Result<()> {
    let head = provenance(path, imp);
    crate::atomic::write_with(out, |w| {
        writeln!(w, "{head}")?;
        writeln!(w, "{}", imp.rows.columns.join(","))?;
        let mut buf = ryu::Buffer::new();
        let mut line = String::new();
        for row in &imp.rows.rows {
            line.clear();
            for (j, v) in row.iter().enumerate() {
                if j > 0 {
                    line.push(',');
                }
                line.push_str(buf.format(*v));
            }
            line.push('\n');
            w.write_all(line.as_bytes())?;
        }
        Ok(())
    })?;
    Ok(())
}

/// Writes each message table as `dir/NAME.csv` (`dir`: staged).
fn dump(dir: &Path, m: &Messages) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| err!("--dump {}: {e}", dir.display()))?;
    for name in &m.order {
        let t = &m.tables[name];
        let p = dir.join(format!("{name}.csv"));
        crate::atomic::write_with(&p, |w| {
            let mut c = csv::Writer::from_writer(w);
            c.write_record(&t.columns).map_err(std::io::Error::other)?;
            let mut buf = ryu::Buffer::new();
            for (row, text) in t.rows.iter().zip(&t.text) {
                let mut text = text.iter();
                let rec: Vec<String> = row
                    .iter()
                    .map(|v| {
                        if v.is_nan() {
                            text.next().cloned().unwrap_or_default()
                        } else {
                            buf.format(*v).to_string()
                        }
                    })
                    .collect();
                c.write_record(&rec).map_err(std::io::Error::other)?;
            }
            c.flush()
        })?;
    }
    Ok(())
}

/// The CSV name of `log` in a directory of several logs' CSVs.
fn stem(log: &Path) -> String {
    log.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// Runs an import: the logs and bag files declared as inputs and `--out`
/// and `--dump` as outputs before any work, each log read, its rows
/// written (staged), its summary printed; everything committed together
/// once every log is imported, so a failure or a stop leaves the user's
/// earlier files as they were.
pub fn import(c: &ImportConfig) -> Result<()> {
    if !(c.dt > 0.0) || !c.dt.is_finite() {
        bail!("--dt must be > 0 s (got {})", c.dt);
    }
    let mut outs = Outputs::new();
    for l in &c.logs {
        outs.inputs("LOG", [l]);
        if let Ok(f) = open::log_file(l) {
            outs.inputs("LOG", [f]);
        }
    }
    let many = c.logs.len() > 1;
    if many {
        if c.out == Path::new("-") {
            bail!("--out -: with several logs --out is a directory (one LOG_NAME.csv per log), not standard output");
        }
        let mut seen = std::collections::BTreeMap::new();
        for l in &c.logs {
            if let Some(other) = seen.insert(stem(l), l) {
                bail!(
                    "{} and {} would both be {}.csv in --out {}: import them apart",
                    other.display(),
                    l.display(),
                    stem(l),
                    c.out.display()
                );
            }
        }
    }
    let out = if many {
        outs.dir("--out", &c.out)?
    } else {
        outs.csv("--out", &c.out)?
    };
    let dump_dir = c.dump.as_ref().map(|d| outs.dir("--dump", d)).transpose()?;
    let mut wrote = vec![];
    for log in &c.logs {
        let imp = import_one(log, c)?;
        let name = log.display().to_string();
        for line in summary::summary(&name, &imp.recording, Some(&imp.rows), c.dt) {
            eprintln!("{line}");
        }
        for n in &imp.notes {
            eprintln!("  note: {n}");
        }
        let csv = if many {
            outs.path(out).join(format!("{}.csv", stem(log)))
        } else {
            outs.path(out).to_path_buf()
        };
        write_rows(&csv, log, &imp)?;
        if let Some(d) = dump_dir {
            let d = if many {
                outs.path(d).join(stem(log))
            } else {
                outs.path(d).to_path_buf()
            };
            dump(&d, &imp.messages)?;
        }
        let shown = if c.out == Path::new("-") {
            PathBuf::from("standard output")
        } else {
            outs.shown(&csv)
        };
        wrote.push((imp.rows.rows.len(), shown));
    }
    outs.commit()?;
    for (n, p) in wrote {
        eprintln!("wrote {n} rows to {}", p.display());
    }
    Ok(())
}

/// A log as a data table with the default import (`--data LOG` on train
/// and evaluate). Each log is imported once per process (its summary
/// printed once), however often a command reads it.
pub fn table(path: &Path) -> Result<crate::data::Table> {
    static CACHE: std::sync::Mutex<Vec<(PathBuf, crate::data::Table)>> =
        std::sync::Mutex::new(Vec::new());
    if let Some((_, t)) = CACHE
        .lock()
        .ok()
        .and_then(|c| c.iter().find(|(p, _)| p == path).cloned())
    {
        return Ok(t);
    }
    let c = ImportConfig::defaults(path);
    let imp = import_one(path, &c)?;
    for line in summary::summary(
        &path.display().to_string(),
        &imp.recording,
        Some(&imp.rows),
        c.dt,
    ) {
        eprintln!("{line}");
    }
    let t = crate::data::Table {
        path: path.to_path_buf(),
        columns: imp.rows.columns.iter().map(|s| s.to_string()).collect(),
        lines: (0..imp.rows.rows.len() as u64).map(|k| k + 1).collect(),
        rows: imp.rows.rows,
    };
    if let Ok(mut c) = CACHE.lock() {
        c.push((path.to_path_buf(), t.clone()));
    }
    Ok(t)
}
