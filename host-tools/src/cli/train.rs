//! `rovnet train`: its arguments and their conversion into a
//! [`TrainConfig`].

pub use crate::cli::net::*;
pub use crate::commands::train::TrainConfig;
use crate::data::sequences::CurrentMode;
use crate::error::{bail, Result};
pub use crate::identify::recipe::Attitude;
use std::path::PathBuf;

/// Identify a dynamic neural network from CSV logs with BFGS.
///
/// The network is run freely from rest over each whole sequence (simulation
/// error, not one-step prediction) and its exact gradient is computed by
/// back-propagation through time. Writes the model (postcard, for the
/// controller) and a JSON report with the cost per iteration.
///
/// Example:
///
///   rovnet train --data run1.csv --data run2.csv --val val.csv --out model.rvnt
#[derive(Debug, clap::Args)]
#[command(verbatim_doc_comment)]
pub struct TrainArgs {
    /// Training CSV files (one sequence each, regular sampling).
    #[arg(long, required = true)]
    pub data: Vec<PathBuf>,
    /// Validation CSV files (early stop and model selection).
    #[arg(long)]
    pub val: Vec<PathBuf>,
    /// Model file to write.
    #[arg(long, short)]
    pub out: PathBuf,
    /// JSON report (default: the model path with .json).
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Input columns (default: every tau_* column of the training data that
    /// is not constant; the constant ones are named in a note).
    #[arg(long, value_delimiter = ',')]
    pub inputs: Vec<String>,
    /// Output columns to predict.
    #[arg(long, value_delimiter = ',', default_value = "u,v,w,p,q,r")]
    pub outputs: Vec<String>,
    /// How current columns are used.
    #[arg(long, value_enum, default_value = "relative")]
    pub current: CurrentMode,
    /// Resample irregular logs to this sample time, s (inputs held, states
    /// interpolated). Without it, irregular sampling is an error.
    #[arg(long, value_name = "DT", conflicts_with = "dt")]
    pub resample: Option<f64>,
    /// Files without a time column: their rows are samples DT seconds
    /// apart (a file with a `t` column must be sampled at DT).
    #[arg(long, value_name = "DT")]
    pub dt: Option<f64>,
    /// With --resample: a gap longer than this (s) splits the log into
    /// separate sequences (default 5·DT).
    #[arg(long, value_name = "S", requires = "resample")]
    pub max_gap: Option<f64>,
    /// Model family: `network` (the paper's dynamic network),
    /// `statespace` (recurrent state-space model x(k+1) = x(k) + Δt·S⊙MLP;
    /// its state is the outputs plus roll and pitch; one or two --hidden
    /// widths, --iters per --windows stage) or `physics` (Fossen's 6-DOF
    /// equations with identified masses, couplings, damping, restoring
    /// and input map; states u v w p q r φ θ; a least-squares start, then
    /// --iters per --windows stage; also writes the identified vehicle
    /// file, --vehicle-out) or `hybrid` (the physics model, then a small
    /// state-space residual, --iters per stage, trained on what it leaves
    /// and kept per output only where it improves the validation FIT;
    /// the physics model's flags apply).
    #[arg(long, value_enum, default_value = "network")]
    pub model: ModelFamily,
    /// How the state-space model carries the attitude (when the data has
    /// phi and theta): `gravity`, the gravity direction in body axes
    /// g_x g_y g_z (continuous through φ = ±π, no tan θ singularity), or
    /// `euler`, raw roll and pitch (vehicles that stay near level)
    /// [default: gravity].
    #[arg(long, value_enum)]
    pub attitude: Option<Attitude>,
    /// State-space training windows in seconds, growing (0 = whole
    /// sequence) [default: 6,30,0].
    #[arg(long, value_delimiter = ',')]
    pub windows: Option<Vec<f64>>,
    /// Latent states of the state-space model: N states no column
    /// measures (thruster spin-up, a tether, a sensor's lag; all but the
    /// outputs of input-output data), after the measured ones, started at
    /// each window by a linear encoder from --past samples of the measured
    /// states and inputs, and trained with the model (0: none) [default: 0].
    #[arg(long = "states", value_name = "N", value_parser = crate::cli::whole::<usize>)]
    pub latent: Option<usize>,
    /// Past samples the latent states' encoder reads [default: 10].
    #[arg(long, value_name = "K", value_parser = crate::cli::whole::<usize>)]
    pub past: Option<usize>,
    /// States of the state-space model that integrate (e.g. a position
    /// whose velocity the latent states carry, as EMPS's axis): their
    /// increment is a read-out of the other states and the inputs, and
    /// they never feed back, so the rest of the model stays contracting.
    /// Their boundedness is checked on that increment.
    #[arg(long, value_delimiter = ',', value_name = "STATE,...")]
    pub integrate: Vec<String>,
    /// Also check whether the data suffice: train the same recipe again on
    /// the first 25 % and 50 % of each training file, score every model
    /// (and ARX) in free run on --val, and report the FIT against the
    /// amount of data: a sentence per model, "sufficiency" in the JSON
    /// report, and a figure beside the model (`<out>_data_sufficiency.png`
    /// and `.svg`). Takes about 1.75× the training time.
    #[arg(long, requires = "val")]
    pub sufficiency: bool,
    /// Physics model (and the hybrid's): RK4 steps per sample (at least; more where the
    /// quadratic damping makes the equations stiff).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub substeps: usize,
    /// Physics model: the vehicle's rigid-body mass, kg. The data (without
    /// a current, or as water-relative velocities) determine only the
    /// total masses M = m + added mass; the vehicle file needs m to split
    /// them and to place the centres of gravity and buoyancy (default: the
    /// true vehicle's, else the smallest linear total mass).
    #[arg(long, value_name = "KG")]
    pub mass: Option<f64>,
    /// Physics model: the vehicle the data came from, when known (a
    /// preset or a vehicle file; simulated logs): the report shows its
    /// coefficients beside the identified ones, the vehicle file takes its
    /// rigid-body mass and water, and with unitless commands its thrust
    /// limits are each command's gain on its own degree of freedom
    /// (commands say nothing about force; default 1).
    #[arg(long, value_name = "VEHICLE")]
    pub true_vehicle: Option<String>,
    /// Physics model: the identified vehicle file to write (default: the
    /// model path with .toml), in the schema `rovnet simulate --vehicle`
    /// and `rovnet-sim` read.
    #[arg(long, value_name = "FILE")]
    pub vehicle_out: Option<PathBuf>,
    /// Architecture and solver.
    #[command(flatten)]
    pub net: NetArgs,
}

impl TrainArgs {
    /// The training these flags ask for: the recipe with the family's
    /// defaults, `name:unit` split off the column names, the sampling;
    /// notes for flags of the other family, errors for flags training
    /// cannot run with. The data is not read here.
    pub fn config(&self) -> Result<TrainConfig> {
        self.check_family()?;
        let mut recipe = self.net.recipe(self.model)?;
        recipe.latent = self.latent.unwrap_or(recipe.latent);
        recipe.past = self.past.unwrap_or(recipe.past);
        recipe.integrate = self.integrate.clone();
        recipe.check()?;
        let (inputs, mut units) = if self.inputs.is_empty() {
            (None, vec![])
        } else {
            let (i, u) = crate::data::signals::split_units(&self.inputs, "--inputs")?;
            (Some(i), u)
        };
        let (outputs, out_units) = crate::data::signals::split_units(&self.outputs, "--outputs")?;
        units.extend(out_units);
        Ok(TrainConfig {
            data: self.data.clone(),
            val: self.val.clone(),
            out: self.out.clone(),
            report: self.report.clone(),
            inputs,
            outputs,
            units,
            current: self.current,
            sampling: crate::cli::sampling(self.dt, self.resample, self.max_gap)?,
            attitude: self.attitude.unwrap_or(Attitude::Gravity),
            windows: self.windows.clone().unwrap_or_else(|| vec![6.0, 30.0, 0.0]),
            sufficiency: self.sufficiency,
            physics: crate::commands::train::PhysicsConfig {
                substeps: self.substeps,
                mass: self.mass,
                true_vehicle: self.true_vehicle.clone(),
                vehicle_out: self
                    .vehicle_out
                    .clone()
                    .unwrap_or_else(|| self.out.with_extension("toml")),
            },
            recipe,
        })
    }

    /// Notes for options of the other model family given (they would be
    /// ignored without a word), and an error for a window schedule that does
    /// not grow.
    fn check_family(&self) -> Result<()> {
        let a = self;
        let ss = a.model == ModelFamily::Statespace;
        let phys = matches!(a.model, ModelFamily::Physics | ModelFamily::Hybrid);
        let n = &a.net;
        let mut ignored = vec![];
        let physics_flags = a.substeps != 1
            || a.mass.is_some()
            || a.true_vehicle.is_some()
            || a.vehicle_out.is_some();
        if !phys && physics_flags {
            ignored.push("--substeps/--mass/--true-vehicle/--vehicle-out (the physics model)");
        }
        if phys {
            if !n.hidden.is_empty() || n.activation.is_some() || n.no_bias {
                ignored.push("--hidden/--activation/--no-bias (neural layers)");
            }
            if n.order.is_some() || n.output_order.is_some() || n.burn_in.is_some() {
                ignored.push("--order/--output-order/--burn-in (the paper's network)");
            }
            if a.attitude.is_some() {
                ignored.push("--attitude (the physics model's attitude is roll and pitch)");
            }
            if a.latent.is_some() || a.past.is_some() || !a.integrate.is_empty() {
                ignored.push("--states/--past/--integrate (the state-space model's states)");
            }
        } else if ss {
            if n.order.is_some() || n.output_order.is_some() {
                ignored.push("--order/--output-order (filter orders of the paper's network)");
            }
            if n.burn_in.is_some() {
                ignored.push("--burn-in");
            }
        } else {
            if a.windows.is_some() {
                ignored.push("--windows (state-space training windows)");
            }
            if a.attitude.is_some() {
                ignored.push("--attitude (state-space states)");
            }
            if a.latent.is_some() || a.past.is_some() || !a.integrate.is_empty() {
                ignored.push("--states/--past/--integrate (the state-space model's states)");
            }
        }
        for o in ignored {
            eprintln!("note: {o} does not apply to --model {}: ignored", a.model);
        }
        if let (true, Some(windows)) = (ss || phys, &a.windows) {
            let text = || {
                windows
                    .iter()
                    .map(|v| crate::data::sequences::short(*v))
                    .collect::<Vec<_>>()
                    .join(",")
            };
            if windows.iter().any(|w| !w.is_finite() || *w < 0.0) {
                bail!(
                    "--windows {}: window lengths are seconds ≥ 0 (0 = the whole sequence), e.g. 6,30,0",
                    text()
                );
            }
            let w: Vec<f64> = windows
                .iter()
                .map(|w| if *w <= 0.0 { f64::INFINITY } else { *w })
                .collect();
            if w.windows(2).any(|p| p[1] <= p[0]) {
                bail!(
                    "--windows {}: the window lengths must grow (e.g. 6,30,0; 0 = the whole sequence, last)",
                    text()
                );
            }
        }
        Ok(())
    }
}
