//! From CSV logs to a trained, evaluated, exported model: data selection,
//! metrics (`SPEC.md` §7), the training loop with progress, model export.

use crate::data::{read_table, CURRENT_COLUMNS};
use crate::identify::network::Sequence;
use anyhow::{bail, Result};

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

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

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
        anyhow::anyhow!("{e} (the state-space model's gravity-direction states g_x g_y g_z are derived from phi and theta)")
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
        let segments = match resample {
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
mod tests {
    use super::*;
    use crate::evaluate::metrics::scores;
    use crate::identify::bfgs::{Method, Settings};
    use crate::identify::network::Problem;
    use crate::identify::network::{Arch, Norm};
    use crate::progress::Progress;

    #[test]
    fn resampling_holds_inputs_interpolates_states_and_splits_gaps() {
        // columns: t, tau, u
        let rows = vec![
            vec![0.0, 1.0, 0.0],
            vec![0.07, 2.0, 0.7],
            vec![0.21, 3.0, 2.1],
            vec![0.30, 4.0, 3.0],
            vec![5.0, 5.0, 0.0], // after a 4.7 s gap
            vec![5.25, 6.0, 1.0],
        ];
        let segs = resample_rows(
            &rows,
            0,
            &[1],
            &[],
            Resample {
                dt: 0.1,
                max_gap: 1.0,
            },
        );
        assert_eq!(segs.len(), 2);
        let a = &segs[0];
        assert_eq!(a.len(), 4); // 0, 0.1, 0.2, 0.3
        assert_eq!(a[1][1], 2.0); // held from t = 0.07
        assert!((a[1][2] - 1.0).abs() < 1e-12); // u interpolated
        assert!((a[2][2] - 2.0).abs() < 1e-12);
        assert_eq!(a[2][1], 2.0);
        assert_eq!(a[3][1], 4.0);
        let b = &segs[1];
        assert_eq!(b.len(), 3); // 5.0, 5.1, 5.2
        assert!((b[2][2] - 0.8).abs() < 1e-12);
    }

    #[test]
    fn resampling_interpolates_angles_the_short_way_round() {
        // columns: t, phi; φ goes from 3.1 to −3.1 (0.083 rad the short way).
        let rows = vec![vec![0.0, 3.1], vec![0.2, -3.1]];
        let r = Resample {
            dt: 0.1,
            max_gap: 1.0,
        };
        let segs = resample_rows(&rows, 0, &[], &[1], r);
        let mid = segs[0][1][1];
        assert!(
            mid.abs() > 3.1 && mid.abs() <= std::f64::consts::PI,
            "{mid}"
        );
        // Linear interpolation would have gone through 0.
        let lin = resample_rows(&rows, 0, &[], &[], r);
        assert!(lin[0][1][1].abs() < 1e-12);
    }

    #[test]
    fn cost_and_gradient_never_panic_at_extreme_parameters_and_data() {
        use crate::identify::state_space::{StateProblem, StateSequence};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let extremes = [0.0, 1e-300, 1e20, -1e20, 1e300, f64::NAN, f64::INFINITY];
        for dt in [1e-9, 0.1, 1e6] {
            // Data with huge and tiny values.
            let n = 40;
            let big = [1.0, 1e-12, 1e8][rng.random_range(0..3)];
            let u: Vec<Vec<f64>> = (0..n)
                .map(|_| vec![big * rng.random_range(-1.0..1.0)])
                .collect();
            let x: Vec<Vec<f64>> = (0..n)
                .map(|_| {
                    vec![
                        big * rng.random_range(-1.0..1.0),
                        rng.random_range(-1.0..1.0),
                    ]
                })
                .collect();
            let mut pr = StateProblem::new(
                vec![StateSequence {
                    u: u.clone(),
                    x: x.clone(),
                }],
                3,
                1,
                dt,
                10,
            );
            pr.add_holds(&[0.0, 1.0], 3.0 * dt, 0.5);
            let seqs = vec![Sequence {
                name: "s".into(),
                x: u.clone(),
                y: x.iter().map(|r| vec![r[0]]).collect(),
            }];
            let net = Problem {
                arch: Arch {
                    n_inputs: 1,
                    shapes: vec![
                        LayerShape {
                            width: 3,
                            order: 2,
                            activation: Activation::Tanh,
                        },
                        LayerShape {
                            width: 1,
                            order: 1,
                            activation: Activation::Linear,
                        },
                    ],
                    bias: true,
                },
                norm: Norm::from_data(&seqs),
                seqs,
                burn_in: 0,
            };
            for trial in 0..60 {
                let mut t_ss = pr.init(trial);
                let mut t_net = net.init(trial);
                for t in t_ss.iter_mut().chain(t_net.iter_mut()) {
                    *t = match rng.random_range(0..4) {
                        0 => extremes[rng.random_range(0..extremes.len())],
                        1 => rng.random_range(-1e3..1e3),
                        _ => *t,
                    };
                }
                for (c, g, len) in [
                    {
                        let (c, g) = pr.cost_grad(&t_ss);
                        (c, g, t_ss.len())
                    },
                    {
                        let (c, g) = net.cost_grad(&t_net);
                        (c, g, t_net.len())
                    },
                ] {
                    assert!(!c.is_nan(), "cost NaN at dt {dt}, trial {trial}");
                    assert!(c >= 0.0);
                    assert_eq!(g.len(), len);
                    if c.is_finite() {
                        assert!(g.iter().all(|v| v.is_finite()), "dt {dt} trial {trial}");
                    }
                }
            }
        }
    }

    use dynnet::{Activation, LayerShape};
    use rand::{Rng, SeedableRng};

    fn inputs(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<Vec<f64>> {
        let mut level = [0.0; 2];
        (0..n)
            .map(|k| {
                if k % 25 == 0 {
                    level = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
                }
                vec![100.0 * level[0], 30.0 * level[1] + 5.0]
            })
            .collect()
    }

    #[test]
    fn training_recovers_a_known_teacher_network() {
        let arch = Arch {
            n_inputs: 2,
            shapes: vec![
                LayerShape {
                    width: 4,
                    order: 2,
                    activation: Activation::Tanh,
                },
                LayerShape {
                    width: 2,
                    order: 1,
                    activation: Activation::Linear,
                },
            ],
            bias: true,
        };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let xs: Vec<Vec<Vec<f64>>> = (0..4).map(|_| inputs(&mut rng, 400)).collect();
        // The teacher: a random network of the same shape.
        let norm0 = Norm {
            in_mean: vec![0.0, 5.0],
            in_std: vec![60.0, 18.0],
            out_mean: vec![0.0; 2],
            out_std: vec![1.0; 2],
        };
        let teacher = Problem {
            arch: arch.clone(),
            norm: norm0,
            seqs: vec![],
            burn_in: 0,
        };
        let mut theta_t = teacher.init(99);
        for t in theta_t.iter_mut() {
            *t += rng.random_range(-0.5..0.5);
        }
        let pt = teacher.runtime(&theta_t);
        let seqs: Vec<Sequence> = xs
            .iter()
            .enumerate()
            .map(|(i, x)| Sequence {
                name: format!("teacher{i}"),
                x: x.clone(),
                y: teacher.simulate(&pt, x),
            })
            .collect();
        let (train_s, test_s) = seqs.split_at(3);
        // The student normalises like the teacher so the two are comparable.
        let mut norm = Norm::from_data(train_s);
        norm.in_mean = teacher.norm.in_mean.clone();
        norm.in_std = teacher.norm.in_std.clone();
        let mut pr = Problem {
            arch,
            norm,
            seqs: train_s.to_vec(),
            burn_in: 0,
        };
        let o = crate::identify::trainer::TrainOptions {
            settings: Settings {
                max_iters: 1500,
                grad_tol: 1e-10,
                cost_tol: 1e-14,
                ..Default::default()
            },
            method: Method::Bfgs,
            seed: 1,
            patience: usize::MAX,
            restarts: 3,
            checkpoint: None,
            checkpoint_every: 10,
            resume: false,
            fingerprint: String::new(),
            stop_flag: None,
        };
        let (theta, report) = crate::identify::trainer::train::<_, Problem>(
            &mut pr,
            None,
            &o,
            None,
            &mut Progress::hidden(),
        )
        .unwrap();
        let p = pr.runtime(&theta);
        let preds: Vec<Vec<Vec<f64>>> = test_s.iter().map(|s| pr.simulate(&p, &s.x)).collect();
        let (fit, _) = scores(test_s, &preds, 2);
        println!(
            "teacher recovery: FIT {fit:?}, {} iterations, cost {:e}",
            report.iterations,
            report.cost.last().unwrap()
        );
        assert!(fit.iter().all(|f| *f >= 99.9), "held-out FIT {fit:?}");
    }
}
