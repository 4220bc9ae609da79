//! From CSV logs to the sequences a model trains and is scored on: the
//! input and output columns chosen, the current's mode, resampling of
//! irregular logs and splitting at gaps, and derived columns (the gravity
//! direction).

use crate::data::{read_table, CURRENT_COLUMNS};
use crate::error::{bail, Result};

/// One training sequence in physical units: inputs and target outputs per
/// sample.
#[derive(Clone, Debug)]
pub struct Sequence {
    /// Name for messages.
    pub name: String,
    /// `T × n_inputs`.
    pub x: Vec<Vec<f64>>,
    /// `T × n_outputs`.
    pub y: Vec<Vec<f64>>,
}

/// How the ocean current enters the identification.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CurrentMode {
    /// Learn the water-relative velocity ν_r = ν − ν_c, whose dynamics do
    /// not depend on the current (default when the data has currents).
    Relative,
    /// The paper's way: the current in the body frame (Rᵀ·v_c) as three
    /// extra network inputs, ground velocity as the target.
    Input,
    /// Ignore the current columns.
    Ignore,
}

impl std::fmt::Display for CurrentMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            CurrentMode::Relative => "water-relative velocities (ν − ν_c)",
            CurrentMode::Input => "current in body axes as three inputs",
            CurrentMode::Ignore => "not used",
        })
    }
}

/// Resampling of irregular logs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resample {
    /// New sample time, s.
    pub dt: f64,
    /// A gap longer than this splits the log into separate sequences, s.
    pub max_gap: f64,
    /// The rows are the samples, `dt` apart (`--dt`, for files without a
    /// `t` column): nothing is resampled; a file that has a `t` column
    /// must be sampled at `dt`.
    pub rows_are_samples: bool,
}

impl Resample {
    /// `--dt DT`: rows `DT` apart.
    pub fn rows(dt: f64) -> Resample {
        Resample {
            dt,
            max_gap: f64::INFINITY,
            rows_are_samples: true,
        }
    }
}

/// Columns that hold angles in (−π, π]: resampling interpolates them the
/// short way round and wraps the result.
pub const ANGLE_COLUMNS: [&str; 2] = ["phi", "psi"];

/// The gravity direction in body axes, `g = Rᵀ·e₃ = [−sθ, cθ·sφ, cθ·cφ]`:
/// columns derived from `phi` and `theta` when a file lacks them. The
/// state-space model carries the attitude this way (continuous through
/// φ = ±π, free of the tan θ singularity, bounded).
pub const GRAVITY_COLUMNS: [&str; 3] = ["g_x", "g_y", "g_z"];

/// The gravity direction `[−sθ, cθ·sφ, cθ·cφ]` of roll φ and pitch θ.
pub fn gravity_direction(phi: f64, theta: f64) -> [f64; 3] {
    let (sp, cp) = phi.sin_cos();
    let (st, ct) = theta.sin_cos();
    [-st, ct * sp, ct * cp]
}

/// Largest |value| a model can be trained on: the normalisation of a model
/// file holds means and deviations up to dynnet's `SCALE_LIMIT`.
pub const VALUE_LIMIT: f64 = dynnet::network::SCALE_LIMIT;

pub use crate::angle::wrap_angle;

/// Rows on a regular grid of `r.dt`: input columns held from the last
/// sample at or before each grid time, all other columns interpolated
/// linearly (`angles` the short way round, wrapped); split where two
/// samples are more than `r.max_gap` apart.
pub(crate) fn resample_rows(
    rows: &[Vec<f64>],
    ti: usize,
    held: &[usize],
    angles: &[usize],
    r: Resample,
) -> Vec<Vec<Vec<f64>>> {
    let mut segments = vec![];
    let mut start = 0;
    for k in 1..=rows.len() {
        if k == rows.len() || rows[k][ti] - rows[k - 1][ti] > r.max_gap {
            let seg = &rows[start..k];
            let (t0, t1) = (seg[0][ti], seg[seg.len() - 1][ti]);
            let n = ((t1 - t0) / r.dt + 1e-9).floor() as usize + 1;
            let mut out = Vec::with_capacity(n);
            let mut j = 0;
            for g in 0..n {
                let t = t0 + g as f64 * r.dt;
                while j + 1 < seg.len() && seg[j + 1][ti] <= t {
                    j += 1;
                }
                let a = &seg[j];
                let mut row: Vec<f64> = if j + 1 < seg.len() {
                    let b = &seg[j + 1];
                    let w = (t - a[ti]) / (b[ti] - a[ti]);
                    (0..a.len())
                        .map(|c| {
                            if held.contains(&c) {
                                a[c]
                            } else if angles.contains(&c) {
                                wrap_angle(a[c] + w * wrap_angle(b[c] - a[c]))
                            } else {
                                a[c] + w * (b[c] - a[c])
                            }
                        })
                        .collect()
                } else {
                    a.clone()
                };
                row[ti] = t;
                out.push(row);
            }
            if out.len() >= 2 {
                segments.push(out);
            }
            start = k;
        }
    }
    segments
}

/// The sample time of a regularly sampled time column, or an error naming
/// the first interval that is not regular. The tolerance is relative to
/// the sample time (0.1 %) plus the rounding of the time stamps themselves
/// (a few ulps of |t|, so Unix-epoch stamps pass).
pub(crate) fn regular_sample_time(t: &crate::data::Table, ti: usize) -> Result<f64> {
    let times = t.column(ti);
    let n = times.len();
    if n < 2 {
        bail!(
            "{}: one data row: a sequence needs at least two samples",
            t.path.display()
        );
    }
    let d: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let mut sorted = d.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    let big = times[0].abs().max(times[n - 1].abs());
    let tol = 1e-3 * median + 8.0 * f64::EPSILON * big;
    for (k, dk) in d.iter().enumerate() {
        if (dk - median).abs() > tol {
            bail!(
                "{}:{}: column `t`: irregular sampling: {} s after the previous row (line {}), where the file's usual interval is {} s; use --resample DT",
                t.path.display(),
                t.lines[k + 1],
                short(*dk),
                t.lines[k],
                short(median)
            );
        }
    }
    Ok((times[n - 1] - times[0]) / (n - 1) as f64)
}

/// A time in seconds at the precision a reader wants (6 significant
/// digits: 0.1, not 0.10000000149011612).
pub fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s.is_empty() || s == "-" {
        "0".into()
    } else {
        s.to_string()
    }
}

/// Adds the [`GRAVITY_COLUMNS`] to a table that lacks them, from its
/// `phi` and `theta`.
pub(crate) fn add_gravity_columns(t: &mut crate::data::Table) -> Result<()> {
    if GRAVITY_COLUMNS.iter().all(|c| t.col(c).is_some()) {
        return Ok(());
    }
    let idx = t.require(&["phi", "theta"]).map_err(|e| {
        crate::error::err!("{e} (the state-space model's gravity-direction states g_x g_y g_z are derived from phi and theta)")
    })?;
    for row in t.rows.iter_mut() {
        row.extend_from_slice(&gravity_direction(row[idx[0]], row[idx[1]]));
    }
    t.columns.extend(GRAVITY_COLUMNS.map(String::from));
    Ok(())
}

/// The default inputs of a set of logs: every `tau_*` column present in
/// all of them that is not constant; the constant ones are returned
/// second, for a note.
pub fn default_inputs(paths: &[std::path::PathBuf]) -> Result<(Vec<String>, Vec<String>)> {
    let mut present: Vec<&str> = crate::data::TAU_COLUMNS.to_vec();
    let mut lo = [f64::INFINITY; 6];
    let mut hi = [f64::NEG_INFINITY; 6];
    for path in paths {
        let t = read_table(path)?;
        present.retain(|c| t.col(c).is_some());
        for (i, c) in crate::data::TAU_COLUMNS.iter().enumerate() {
            if let Some(j) = t.col(c) {
                for r in &t.rows {
                    lo[i] = lo[i].min(r[j]);
                    hi[i] = hi[i].max(r[j]);
                }
            }
        }
    }
    let (mut live, mut constant) = (vec![], vec![]);
    for (i, c) in crate::data::TAU_COLUMNS.iter().enumerate() {
        if present.contains(c) {
            if hi[i] > lo[i] {
                live.push(c.to_string());
            } else {
                constant.push(c.to_string());
            }
        }
    }
    if live.is_empty() {
        bail!(
            "{}: no tau_* column that varies (constant: {}); name the inputs with --inputs",
            paths
                .first()
                .map(|p| p.display().to_string())
                .unwrap_or_default(),
            if constant.is_empty() {
                "none present".to_string()
            } else {
                constant.join(", ")
            }
        );
    }
    Ok((live, constant))
}

/// Loads the sequences of CSV files with the named inputs and outputs: one
/// per file, or — with `resample` — one per gap-free stretch on a regular
/// grid. Without `resample`, irregular or mismatched sample times are errors.
/// Outputs named `g_x g_y g_z` are derived from `phi`, `theta` when the file
/// lacks them. A value beyond [`VALUE_LIMIT`] is an error naming its cell.
pub fn load_sequences(
    paths: &[std::path::PathBuf],
    inputs: &[String],
    outputs: &[String],
    mode: CurrentMode,
    resample: Option<Resample>,
) -> Result<(Vec<Sequence>, f64)> {
    let mut seqs = Vec::new();
    let mut dt_all: Option<f64> = resample.map(|r| r.dt);
    for path in paths {
        let mut t = read_table(path)?;
        if let Some(r) = resample.filter(|r| r.rows_are_samples) {
            t.add_time(r.dt);
        }
        let ti = t.check_time()?;
        let names: Vec<&str> = inputs.iter().chain(outputs).map(|s| s.as_str()).collect();
        for &c in &names {
            if let Some(j) = t.col(c) {
                if let Some(k) = t.rows.iter().position(|r| !(r[j].abs() <= VALUE_LIMIT)) {
                    bail!(
                        "{}:{}: column `{c}`: {:e} is beyond the largest magnitude a model can hold ({:e}); check the column's unit",
                        path.display(),
                        t.lines[k],
                        t.rows[k][j],
                        VALUE_LIMIT
                    );
                }
            }
        }
        if names.iter().any(|n| GRAVITY_COLUMNS.contains(n)) {
            add_gravity_columns(&mut t)?;
        }
        let idx = t.require(&names)?;
        let (ii, oi) = idx.split_at(inputs.len());
        let segments = match resample.filter(|r| !r.rows_are_samples) {
            Some(r) => {
                let angles: Vec<usize> = ANGLE_COLUMNS.iter().filter_map(|c| t.col(c)).collect();
                resample_rows(&t.rows, ti, ii, &angles, r)
            }
            None => {
                let dt = regular_sample_time(&t, ti)?;
                if let Some(d0) = dt_all {
                    if (d0 - dt).abs() > 1e-3 * d0 {
                        bail!(
                            "{}: sample time {} s differs from the other files' {} s; use --resample DT",
                            path.display(),
                            short(dt),
                            short(d0)
                        );
                    }
                }
                dt_all = Some(dt);
                vec![std::mem::take(&mut t.rows)]
            }
        };
        let has_current = CURRENT_COLUMNS.iter().all(|c| t.col(c).is_some());
        let cur = if has_current && mode != CurrentMode::Ignore {
            Some(t.require(&["current_n", "current_e", "current_d", "phi", "theta", "psi"])?)
        } else {
            None
        };
        if mode == CurrentMode::Input && cur.is_none() {
            bail!(
                "{}: --current input needs the columns current_n, current_e, current_d",
                path.display()
            );
        }
        let n_segments = segments.len();
        // Consume the table's rows as the sequences are built: each row is
        // freed once used, so a long log is not held twice.
        for (si, rows) in segments.into_iter().enumerate() {
            let mut x = Vec::with_capacity(rows.len());
            let mut y = Vec::with_capacity(rows.len());
            for r in rows {
                let mut xr: Vec<f64> = ii.iter().map(|&i| r[i]).collect();
                let mut yr: Vec<f64> = oi.iter().map(|&i| r[i]).collect();
                if let Some(c) = &cur {
                    let vb = dynamics::kinematics::ned_to_body(
                        r[c[3]],
                        r[c[4]],
                        r[c[5]],
                        &[r[c[0]], r[c[1]], r[c[2]]],
                    );
                    match mode {
                        CurrentMode::Input => xr.extend_from_slice(&vb),
                        CurrentMode::Relative => {
                            for (o, name) in outputs.iter().enumerate() {
                                match name.as_str() {
                                    "u" => yr[o] -= vb[0],
                                    "v" => yr[o] -= vb[1],
                                    "w" => yr[o] -= vb[2],
                                    _ => {}
                                }
                            }
                        }
                        CurrentMode::Ignore => {}
                    }
                }
                x.push(xr);
                y.push(yr);
            }
            let name = if n_segments > 1 {
                format!("{}#{}", path.display(), si + 1)
            } else {
                path.display().to_string()
            };
            seqs.push(Sequence { name, x, y });
        }
    }
    if seqs.is_empty() {
        bail!("no usable sequence in the data");
    }
    if let Some(s) = seqs.iter().find(|s| s.x.len() < 2) {
        bail!(
            "{}: {} row{}: a sequence needs at least 2 samples to identify anything",
            s.name,
            s.x.len(),
            if s.x.len() == 1 { "" } else { "s" }
        );
    }
    let dt = dt_all.unwrap_or(0.1);
    if dt > 10.0 {
        eprintln!(
            "warning: a sample time of {} s is long for a vehicle log; if the t column is in milliseconds, convert it to seconds",
            short(dt)
        );
    }
    Ok((seqs, dt))
}

#[cfg(test)]
mod tests;
