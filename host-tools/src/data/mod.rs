//! The data CSV format (`docs/formats.md` §1): one row per sample, a header of
//! fixed names, SI units, angles in rad.
//!
//! Readers accept any subset of the columns and report bad input with the
//! file, the line and the column: short rows, fields that are not finite
//! numbers, time that does not increase.

pub mod bench;
pub mod sequences;
pub mod signals;

use crate::error::Result;
use std::path::{Path, PathBuf};

/// Every column the tools write, in order (the vehicle log of
/// [`rovnet_io::columns`]).
pub const ALL_COLUMNS: [&str; 22] = rovnet_io::columns::VEHICLE_LOG;
/// The six force/moment columns.
pub const TAU_COLUMNS: [&str; 6] = rovnet_io::columns::TAU;
/// The six body-velocity columns.
pub const NU_COLUMNS: [&str; 6] = rovnet_io::columns::NU;
/// The six position/attitude columns.
pub const ETA_COLUMNS: [&str; 6] = rovnet_io::columns::ETA;
/// The optional NED current columns.
pub const CURRENT_COLUMNS: [&str; 3] = rovnet_io::columns::CURRENT;

pub use crate::error::DataError;

/// A parsed CSV file: its header and its rows, all finite numbers.
#[derive(Clone, Debug)]
pub struct Table {
    /// Where it came from.
    pub path: PathBuf,
    /// The column names of the header, in file order.
    pub columns: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<f64>>,
    /// The 1-based line of each row in the file.
    pub lines: Vec<u64>,
}

impl Table {
    /// Index of a column.
    pub fn col(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }

    /// Indices of the named columns, or an error listing the missing ones.
    pub fn require(&self, names: &[&str]) -> Result<Vec<usize>, DataError> {
        let missing: Vec<&str> = names
            .iter()
            .copied()
            .filter(|n| self.col(n).is_none())
            .collect();
        if !missing.is_empty() {
            return Err(DataError::MissingColumns {
                path: self.path.clone(),
                missing: missing.join(", "),
                have: self.columns.join(", "),
            });
        }
        Ok(names.iter().map(|n| self.col(n).unwrap_or(0)).collect())
    }

    /// One column as a vector.
    pub fn column(&self, idx: usize) -> Vec<f64> {
        self.rows.iter().map(|r| r[idx]).collect()
    }

    /// Adds a time column `t = k·dt` to a table that has none (`--dt`).
    pub fn add_time(&mut self, dt: f64) {
        if self.col("t").is_some() {
            return;
        }
        self.columns.push("t".into());
        for (k, r) in self.rows.iter_mut().enumerate() {
            r.push(k as f64 * dt);
        }
    }

    /// Checks that column `t` exists and strictly increases.
    pub fn check_time(&self) -> Result<usize, DataError> {
        let t = self.require(&["t"])?[0];
        for k in 1..self.rows.len() {
            let (a, b) = (self.rows[k - 1][t], self.rows[k][t]);
            if !(b > a) {
                return Err(DataError::At {
                    path: self.path.clone(),
                    line: self.lines[k],
                    column: Some("t".into()),
                    msg: format!(" time {b} does not increase (previous row: {a})"),
                });
            }
        }
        Ok(t)
    }
}

/// The CSV reader of a data file (header row, `#` comments, trimmed).
fn reader(path: &Path) -> Result<csv::Reader<std::io::BufReader<std::fs::File>>, DataError> {
    let file = std::fs::File::open(path).map_err(|source| DataError::Io {
        path: path.to_owned(),
        source,
    })?;
    Ok(csv_reader(std::io::BufReader::new(file)))
}

fn csv_reader<R: std::io::Read>(r: R) -> csv::Reader<R> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(r)
}

/// The files a `--data`/`--val` argument reads, to declare as inputs: the
/// path itself and, for a ROS 2 bag directory, the bag file inside it (so
/// that no output may replace that file either).
pub fn read_paths(paths: &[std::path::PathBuf]) -> Vec<std::path::PathBuf> {
    let mut v = Vec::with_capacity(paths.len());
    for p in paths {
        v.push(p.clone());
        if p.is_dir() {
            if let Ok(f) = crate::import::open::log_file(p) {
                v.push(f);
            }
        }
    }
    v
}

/// Whether `path` is a vehicle log (`.BIN`, `.tlog`, ROS 2 bag) rather
/// than a CSV: `--data LOG` imports it with `rovnet import`'s defaults.
pub fn is_log(path: &Path) -> bool {
    if path.is_dir() {
        return true;
    }
    let mut head = [0u8; 64];
    let n = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read(&mut f, &mut head))
        .unwrap_or(0);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    crate::import::sniff(&head[..n], &name).is_some()
}

/// A log as a data table with the default import (`--data LOG` on train
/// and evaluate). Each log is imported once per process (its summary
/// printed once), however often a command reads it.
fn log_table(path: &Path) -> Result<Table, DataError> {
    use crate::import::pipeline::{import_one, ImportConfig};
    static CACHE: std::sync::Mutex<Vec<Table>> = std::sync::Mutex::new(Vec::new());
    if let Some(t) = CACHE
        .lock()
        .ok()
        .and_then(|c| c.iter().find(|t| t.path == path).cloned())
    {
        return Ok(t);
    }
    let c = ImportConfig::defaults(path);
    let imp = import_one(path, &c).map_err(|e| DataError::Log {
        path: path.to_owned(),
        msg: e.to_string(),
    })?;
    for line in crate::import::summary::summary(
        &path.display().to_string(),
        &imp.recording,
        Some(&imp.rows),
        c.dt,
    ) {
        eprintln!("{line}");
    }
    let t = Table {
        path: path.to_path_buf(),
        columns: imp.rows.columns.iter().map(|s| s.to_string()).collect(),
        lines: (0..imp.rows.rows.len() as u64).map(|k| k + 1).collect(),
        rows: imp.rows.rows,
    };
    if let Ok(mut c) = CACHE.lock() {
        c.push(t.clone());
    }
    Ok(t)
}

/// The column names of a CSV data file, without reading its rows.
pub fn read_header(path: &Path) -> Result<Vec<String>, DataError> {
    if is_log(path) {
        return Ok(log_table(path)?.columns);
    }
    check_header_length(path)?;
    let mut rdr = reader(path)?;
    let h = rdr.headers().map_err(|e| DataError::At {
        path: path.to_owned(),
        line: 1,
        column: None,
        msg: format!(" cannot read the header: {e}"),
    })?;
    Ok(h.iter().map(String::from).collect())
}

/// Longest header line a data file may have (about 500k columns of short
/// names): a longer one is an error before it is read into memory.
pub const MAX_HEADER_BYTES: u64 = 4 << 20;

/// An error when the file's first line is longer than
/// [`MAX_HEADER_BYTES`].
fn check_header_length(path: &Path) -> Result<(), DataError> {
    use std::io::{BufRead, Read};
    let file = std::fs::File::open(path).map_err(|source| DataError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut head = Vec::new();
    std::io::BufReader::new(file)
        .take(MAX_HEADER_BYTES + 1)
        .read_until(b'\n', &mut head)
        .map_err(|source| DataError::Io {
            path: path.to_owned(),
            source,
        })?;
    if head.len() as u64 > MAX_HEADER_BYTES {
        return Err(DataError::At {
            path: path.to_owned(),
            line: 1,
            column: None,
            msg: format!(
                " the header line is longer than {} MiB: not a rovnet data file (or not line-separated)",
                MAX_HEADER_BYTES >> 20
            ),
        });
    }
    Ok(())
}

/// Reads a CSV file with a header row into a [`Table`] (a vehicle log
/// through `rovnet import`'s defaults).
pub fn read_table(path: &Path) -> Result<Table, DataError> {
    if is_log(path) {
        return log_table(path);
    }
    check_header_length(path)?;
    parse_table(path, reader(path)?)
}

/// [`read_table`] from any reader (`path` names it in errors).
pub fn read_table_from<R: std::io::Read>(path: &Path, r: R) -> Result<Table, DataError> {
    parse_table(path, csv_reader(r))
}

fn parse_table<R: std::io::Read>(path: &Path, mut rdr: csv::Reader<R>) -> Result<Table, DataError> {
    let at = |line: u64, column: Option<String>, msg: String| DataError::At {
        path: path.to_owned(),
        line,
        column,
        msg,
    };
    let headers = rdr
        .headers()
        .map_err(|e| at(1, None, format!(" cannot read the header: {e}")))?
        .clone();
    let columns: Vec<String> = headers.iter().map(|s| s.to_string()).collect();
    if columns.is_empty() || columns.iter().all(|c| c.is_empty()) {
        return Err(at(1, None, " the file has no header row".into()));
    }
    if let [only] = columns.as_slice() {
        if let Some(sep) = [';', '\t', ' '].into_iter().find(|c| only.contains(*c)) {
            return Err(at(
                1,
                None,
                format!(
                    " the header is one column `{}`: the file looks {}-separated; rovnet reads comma-separated CSV",
                    only.chars().take(60).collect::<String>(),
                    match sep {
                        ';' => "semicolon",
                        '\t' => "tab",
                        _ => "space",
                    }
                ),
            ));
        }
    }
    let mut seen = std::collections::HashSet::with_capacity(columns.len());
    for c in &columns {
        if !seen.insert(c.as_str()) {
            return Err(at(
                1,
                Some(c.clone()),
                " the column appears twice in the header".into(),
            ));
        }
    }
    let mut rows = Vec::new();
    let mut lines = Vec::new();
    let mut rec = csv::StringRecord::new();
    loop {
        match rdr.read_record(&mut rec) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => {
                let line = e.position().map(|p| p.line()).unwrap_or(0);
                return Err(at(line, None, format!(" {e}")));
            }
        }
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        if rec.len() != columns.len() {
            let column = columns.get(rec.len()).cloned();
            let what = if rec.len() < columns.len() {
                "missing"
            } else {
                "extra field"
            };
            return Err(at(
                line,
                column.or_else(|| Some(format!("#{}", rec.len()))),
                format!(
                    " {what}: expected {} fields as in the header, found {}",
                    columns.len(),
                    rec.len()
                ),
            ));
        }
        let mut row = Vec::with_capacity(columns.len());
        for (j, field) in rec.iter().enumerate() {
            let v: f64 = field.parse().map_err(|_| {
                at(
                    line,
                    Some(columns[j].clone()),
                    format!(" not a number: {field:?}"),
                )
            })?;
            if !v.is_finite() {
                return Err(at(
                    line,
                    Some(columns[j].clone()),
                    format!(" not a finite number: {field:?}"),
                ));
            }
            row.push(v);
        }
        rows.push(row);
        lines.push(line);
    }
    if rows.is_empty() {
        return Err(at(
            1,
            None,
            " the file has a header but no data rows".into(),
        ));
    }
    Ok(Table {
        path: path.to_owned(),
        columns,
        rows,
        lines,
    })
}

/// Writes rows under a header, atomically, in the shortest form that reads
/// back to the same `f64`.
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    Ok(crate::atomic::write_csv(path, header, rows)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_of_300k_distinct_columns_reads_and_a_duplicate_is_named() {
        // The duplicate check is linear: 300k columns compared pairwise
        // would take minutes.
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("wide.csv");
        let n = 300_000;
        let mut header: Vec<String> = (0..n).map(|i| format!("c{i}")).collect();
        let row = vec!["0"; n].join(",");
        std::fs::write(&p, format!("{}\n{row}\n", header.join(","))).unwrap();
        let t = read_table(&p).unwrap();
        assert_eq!(t.columns.len(), n);
        header[n - 1] = "c7".into();
        std::fs::write(&p, format!("{}\n{row}\n", header.join(","))).unwrap();
        let e = read_table(&p).unwrap_err().to_string();
        assert!(e.contains("c7") && e.contains("twice"), "{e}");
        // A 5 MiB header line is refused before it is parsed.
        std::fs::write(&p, format!("{}\n0\n", "x".repeat(5 << 20))).unwrap();
        let e = read_table(&p).unwrap_err().to_string();
        assert!(
            e.contains("wide.csv:1") && e.contains("longer than 4 MiB"),
            "{e}"
        );
    }
}
