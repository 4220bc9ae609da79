//! The demo's simulated logs: zak110 in Gauss–Markov currents, three
//! training files of different excitations, a validation file, two test
//! files of the training families and a held-out survey in a 3-D current.

use crate::data::{write_csv, ALL_COLUMNS};
use crate::error::Result;
use crate::progress::Progress;
use crate::simulate::excitation::{generate, Excitation};
use crate::simulate::{run, CurrentSpec, InputRow, SimConfig};
use std::path::{Path, PathBuf};

struct DataSpec {
    name: &'static str,
    kind: Excitation,
    seconds: f64,
    seed: u64,
}

/// What each simulated file is for.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Role {
    Train,
    Val,
    /// Test manoeuvres of the training families.
    Test,
    /// A family and a current regime no training file has.
    HeldOut,
}

fn simulate_to(dir: &Path, d: &DataSpec, current: CurrentSpec) -> Result<PathBuf> {
    let vehicle =
        dynamics::Vehicle::new(dynamics::ZAK110).map_err(|e| crate::error::err!("{e}"))?;
    let n = (d.seconds / 0.1).round() as usize + 1;
    let taus = generate(d.kind, &vehicle.params().actuation.tau_max, n, 0.1, d.seed);
    let inputs: Vec<InputRow> = taus
        .into_iter()
        .enumerate()
        .map(|(k, tau)| InputRow {
            t: k as f64 * 0.1,
            tau,
            current: None,
        })
        .collect();
    let cfg = SimConfig {
        dt: 0.01,
        current,
        noise: 0.0,
        seed: d.seed,
        initial: Default::default(),
    };
    let out = run(&vehicle, &inputs, &cfg, &mut Progress::hidden())?;
    let path = dir.join(format!("{}.csv", d.name));
    write_csv(&path, &ALL_COLUMNS, &out.rows)?;
    Ok(path)
}

/// The demo's data files by role.
#[derive(Debug, Default)]
pub(super) struct Files {
    /// The files the demo's models are trained on.
    pub tr: Vec<PathBuf>,
    /// The validation files, held out of training.
    pub va: Vec<PathBuf>,
    /// Test manoeuvres of the training families.
    pub te: Vec<PathBuf>,
    /// The held-out family in a held-out current.
    pub ho: Vec<PathBuf>,
}

/// Simulates every file into `dir` (a fifth as long with `quick`),
/// saying each one with `said(path, what)`.
pub(super) fn simulate_all(dir: &Path, quick: bool, said: impl Fn(&Path, &str)) -> Result<Files> {
    let scale = if quick { 0.2 } else { 1.0 };
    use Excitation::*;
    let specs = [
        (
            Role::Train,
            DataSpec {
                name: "train_operator",
                kind: Operator,
                seconds: 900.0 * scale,
                seed: 11,
            },
            0.1,
        ),
        (
            Role::Train,
            DataSpec {
                name: "train_multisine",
                kind: Multisine,
                seconds: 600.0 * scale,
                seed: 12,
            },
            0.25,
        ),
        (
            Role::Train,
            DataSpec {
                name: "train_prbs",
                kind: Prbs,
                seconds: 300.0 * scale,
                seed: 13,
            },
            0.0,
        ),
        (
            Role::Val,
            DataSpec {
                name: "val_operator",
                kind: Operator,
                seconds: 300.0 * scale,
                seed: 21,
            },
            0.15,
        ),
        (
            Role::Test,
            DataSpec {
                name: "test_operator",
                kind: Operator,
                seconds: 600.0 * scale,
                seed: 31,
            },
            0.2,
        ),
        (
            Role::Test,
            DataSpec {
                name: "test_multisine",
                kind: Multisine,
                seconds: 300.0 * scale,
                seed: 32,
            },
            0.3,
        ),
        (
            Role::HeldOut,
            DataSpec {
                name: "heldout_survey",
                kind: Survey,
                seconds: 600.0 * scale,
                seed: 41,
            },
            0.25,
        ),
    ];
    let mut f = Files::default();
    for (role, spec, speed) in &specs {
        let gm = dynamics::GaussMarkovParams {
            mean_speed: *speed,
            sigma_speed: 0.03,
            mean_direction: (spec.seed as f64 * 47.0).to_radians(),
            sigma_direction: 15f64.to_radians(),
            time_constant: 120.0,
            max_speed: 0.35,
        };
        // The held-out file's current also moves vertically (σ 0.05 m/s),
        // which no training file's does.
        let current = if *role == Role::HeldOut {
            CurrentSpec::GaussMarkov3D(gm, 0.05)
        } else {
            CurrentSpec::GaussMarkov(gm)
        };
        let path = simulate_to(dir, spec, current)?;
        said(
            &path,
            &format!(
                "simulated {} ({:.0} s of {:?}, current ≈ {speed} m/s{})",
                spec.name,
                spec.seconds,
                spec.kind,
                if *role == Role::HeldOut { ", 3-D" } else { "" }
            ),
        );
        match *role {
            Role::Train => f.tr.push(path),
            Role::Val => f.va.push(path),
            Role::Test => f.te.push(path),
            Role::HeldOut => f.ho.push(path),
        }
    }
    Ok(f)
}
