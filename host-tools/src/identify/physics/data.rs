//! What a physics fit reads: its options ([`PhysicsOptions`]) and
//! channels checked before any data is read (`check`), and the training
//! and validation files loaded once into the sequences of the states it
//! runs on ([`states`], `load`), which the hybrid's residual then uses
//! too.

use super::params::dof_of;
use crate::data::sequences::{load_sequences, CurrentMode, Resample, Sequence};
use crate::error::{bail, Result};
use dynnet::physics::PHYS_STATE_NAMES;
use std::path::PathBuf;

/// What the physics model's training needs besides the recipe.
#[derive(Clone, Debug)]
pub struct PhysicsOptions {
    /// Training windows, s, growing (0: the whole sequence).
    pub windows: Vec<f64>,
    /// RK4 steps per sample (at least; more where the damping is stiff).
    pub substeps: usize,
    /// The vehicle's rigid-body mass, kg, for the vehicle file (`None`:
    /// the known vehicle's, else the smallest linear total mass).
    pub mass: Option<f64>,
    /// The vehicle the data came from, when known (simulated logs): its
    /// name and parameters, for the truth column, the vehicle file's
    /// rigid-body mass and environment, and the scale of unitless
    /// commands.
    pub true_vehicle: Option<(String, dynamics::VehicleParams)>,
    /// The vehicle file to write.
    pub vehicle_out: PathBuf,
    /// What the vehicle file's header says it was identified by and from
    /// (`None`: `rovnet train --model physics` from the training files as
    /// given).
    pub provenance: Option<String>,
}

/// The states a physics model runs on.
pub fn states() -> Vec<String> {
    PHYS_STATE_NAMES.iter().map(|s| s.to_string()).collect()
}

/// Checks a physics fit's options and channels before any data is read.
pub(crate) fn check(
    o: &PhysicsOptions,
    inputs: &[String],
    outputs: &[String],
    current: CurrentMode,
) -> Result<()> {
    if current == CurrentMode::Input {
        bail!(
            "--model physics learns the water-relative velocity: use --current relative or ignore"
        );
    }
    if outputs != &PHYS_STATE_NAMES[..6] {
        bail!(
            "--model physics has the outputs u,v,w,p,q,r (got --outputs {})",
            outputs.join(",")
        );
    }
    if let Some(bad) = inputs.iter().find(|i| dof_of(i).is_none()) {
        bail!(
            "--model physics: input {bad} is not a tau_* column (the model's inputs drive the degrees of freedom: tau_x tau_y tau_z tau_k tau_m tau_n)"
        );
    }
    if inputs.is_empty() || inputs.len() > dynnet::physics::PHYS_MAX_INPUTS {
        bail!("--model physics takes 1 to 6 inputs (got {})", inputs.len());
    }
    if !(1..=dynnet::physics::PHYS_MAX_SUBSTEPS).contains(&o.substeps) {
        bail!(
            "--substeps {}: 1 to {} RK4 steps per sample",
            o.substeps,
            dynnet::physics::PHYS_MAX_SUBSTEPS
        );
    }
    if o.windows.is_empty() || o.windows.iter().any(|w| !w.is_finite() || *w < 0.0) {
        bail!("--windows must be seconds ≥ 0 (0 = the whole sequence), e.g. 6,30,0");
    }
    Ok(())
}

/// The sequences a physics model trains on ([`load`]).
pub(crate) struct Data<'a> {
    /// The inputs and states [`states`] of each training sequence.
    pub train: Vec<Sequence>,
    /// Of each validation sequence.
    pub val: Vec<Sequence>,
    /// Their sample time, s.
    pub dt: f64,
    /// The training files (the vehicle file names them).
    pub files: &'a [PathBuf],
}

/// The sequences a physics model trains on: the inputs and the states
/// [`states`] of the training and validation files, and their sample time.
pub(crate) fn load<'a>(
    inputs: &[String],
    current: CurrentMode,
    resample: Option<Resample>,
    train_files: &'a [PathBuf],
    val_files: &[PathBuf],
) -> Result<Data<'a>> {
    let st = states();
    let (train, dt) = load_sequences(train_files, inputs, &st, current, resample)?;
    let val = if val_files.is_empty() {
        vec![]
    } else {
        let (v, dtv) = load_sequences(val_files, inputs, &st, current, resample)?;
        if (dtv - dt).abs() > 1e-6 * dt {
            bail!("validation sample time {dtv} s differs from training {dt} s");
        }
        v
    };
    Ok(Data {
        train,
        val,
        dt,
        files: train_files,
    })
}
