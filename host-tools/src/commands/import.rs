//! `rovnet import`: vehicle logs (`.BIN`, `.tlog`, ROS 2 bags) into data
//! CSVs, with a summary of what each log holds and lacks.

use crate::error::{bail, err, Result};
pub use crate::import::pipeline::{from_bytes, import_one, read_log, ImportConfig, Imported};
use crate::import::{open, summary, Messages};
use rovnet_io::outputs::Outputs;
use std::path::{Path, PathBuf};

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
