//! A model file loaded for evaluation in f64: its runs from rest or from the
//! measured state, and its holds for the boundedness check.

use crate::data::sequences::CurrentMode;
use crate::error::{bail, err, Result};
use crate::identify::recipe::ModelFamily;
use crate::identify::runtime::{PhysicsRun, Runtime, Span, StateSpaceRun};
use crate::identify::start::Start;
use dynnet::HostNetwork;
use std::path::Path;

/// A model file loaded for evaluation (in f64).
#[derive(Debug)]
pub struct LoadedModel {
    /// The model of its family, with its run's state.
    pub runtime: Box<dyn Runtime>,
    /// Parameters in the file.
    pub params: usize,
    /// Sample time, s.
    pub sample_time: f64,
    /// The model's input column names, in the order it reads them.
    pub inputs: Vec<String>,
    /// Input units (`"1"` unitless, `""` unknown).
    pub input_units: Vec<String>,
    /// The model's output column names, in the order it predicts them.
    pub outputs: Vec<String>,
    /// The outputs' units (`"1"` unitless, `""` unknown).
    pub output_units: Vec<String>,
    /// Each input's training range, when the file records it.
    pub input_range: Option<Vec<[f64; 2]>>,
    /// Each output's largest training magnitude, when the file records it.
    pub output_absmax: Option<Vec<f64>>,
    /// Per output, whether it integrates (a state-space model's
    /// `--integrate`): its boundedness is that of its rate.
    pub integrating: Vec<bool>,
    /// Per integrating output, the largest |rate| (per second) of the
    /// training data (`rate_absmax` in the metadata), which bounds its
    /// rate in the boundedness check.
    pub rate_absmax: Option<Vec<f64>>,
    /// The training inputs' quantiles (`input_levels` in the metadata;
    /// [`crate::identify::stability::input_levels`]), for the boundedness check's
    /// random-input runs.
    pub input_levels: Option<Vec<Vec<f64>>>,
    /// The model file's format version.
    pub version: u16,
    /// Training record (the file's notes, JSON by convention).
    pub metadata: serde_json::Value,
    /// How the current was used in training.
    pub current: CurrentMode,
    /// How the paper's network starts a run (the state-space model always
    /// starts from the measured state).
    pub start: Start,
}

impl LoadedModel {
    /// Names of the columns the model needs as targets / initial state.
    pub fn state_names(&self) -> Vec<String> {
        self.runtime.state_names(&self.outputs)
    }

    /// The model's family.
    pub fn family(&self) -> ModelFamily {
        self.runtime.family()
    }

    /// `"network"`, `"statespace"`, `"physics"` or `"hybrid"`.
    pub fn kind_name(&self) -> &'static str {
        self.family().name()
    }

    /// Free run over a sequence (inputs `x`, measured states `y`, columns as
    /// [`LoadedModel::state_names`]): the network from rest, the
    /// state-space model from the first measured state. Returns the outputs.
    pub fn run(&mut self, x: &[Vec<f64>], y: &[Vec<f64>]) -> Vec<Vec<f64>> {
        self.predict(x, y, 0, x.len(), 0)
    }

    /// Outputs over samples `k0..end`, predicted from `k0`: the state-space
    /// model from the measured state `y[k0]`; the network from rest after
    /// running on the `burn_in` inputs before `k0` (fewer at the start).
    pub fn predict(
        &mut self,
        x: &[Vec<f64>],
        y: &[Vec<f64>],
        k0: usize,
        end: usize,
        burn_in: usize,
    ) -> Vec<Vec<f64>> {
        let mut out = Vec::with_capacity(end.saturating_sub(k0));
        self.predict_each(x, y, k0, end, burn_in, &mut |p| out.push(p.to_vec()));
        out
    }

    /// [`LoadedModel::predict`], each output handed to `sink` in turn
    /// instead of collected (a free run over a long log holds no
    /// predictions). A sample the model rejects is NaN.
    pub fn predict_each(
        &mut self,
        x: &[Vec<f64>],
        y: &[Vec<f64>],
        k0: usize,
        end: usize,
        burn_in: usize,
        sink: &mut dyn FnMut(&[f64]),
    ) {
        let run = Span {
            x,
            y,
            k0,
            end,
            burn_in,
            start: self.start,
        };
        self.runtime.free_run(&run, sink);
    }

    /// Output after `steps` steps of the constant input `u` from rest
    /// (velocities zero; the state-space model's other states zero too),
    /// every output's largest magnitude, and the spread of the last 10 %.
    pub fn hold(&mut self, u: &[f64], steps: usize) -> (Vec<f64>, Vec<f64>) {
        self.drive_with(steps, |_| u)
    }

    /// [`LoadedModel::hold`] under the input `u[k]` at step `k`.
    pub fn drive(&mut self, u: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>) {
        self.drive_with(u.len(), |k| &u[k])
    }

    fn drive_with<'u>(
        &mut self,
        steps: usize,
        input: impl Fn(usize) -> &'u [f64],
    ) -> (Vec<f64>, Vec<f64>) {
        let n_out = self.outputs.len();
        let mut y = vec![0.0; n_out];
        let mut max_abs = vec![0.0f64; n_out];
        let (mut lo, mut hi) = (vec![f64::INFINITY; n_out], vec![f64::NEG_INFINITY; n_out]);
        let tail = steps - steps / 10;
        let zero = vec![0.0; self.inputs.len()];
        let dt = self.sample_time;
        let mut prev = vec![f64::NAN; n_out];
        let started = self.runtime.start_rest(&zero, &mut y);
        for k in 0..steps {
            let u = input(k);
            let ok = started && self.runtime.step(u, &mut y);
            for i in 0..n_out {
                let v = if ok && y[i].is_finite() {
                    y[i]
                } else {
                    f64::INFINITY
                };
                // An integrating output is bounded through its rate.
                let v = if self.integrating.get(i).copied().unwrap_or(false) {
                    let r = if k == 0 { 0.0 } else { (v - prev[i]) / dt };
                    prev[i] = v;
                    if r.is_finite() {
                        r
                    } else {
                        f64::INFINITY
                    }
                } else {
                    v
                };
                max_abs[i] = max_abs[i].max(v.abs());
                if k >= tail {
                    lo[i] = lo[i].min(v);
                    hi[i] = hi[i].max(v);
                }
            }
        }
        let spread = (0..n_out).map(|i| hi[i] - lo[i]).collect();
        (max_abs, spread)
    }
}

/// The rest state of a state-space model with these states: zero
/// velocities and level attitude (the gravity direction `g_z = 1`).
pub fn rest_state(names: &[String]) -> Vec<f64> {
    names
        .iter()
        .map(|n| if n == "g_z" { 1.0 } else { 0.0 })
        .collect()
}

/// Loads and validates a model file.
pub fn load_model(path: &Path) -> Result<LoadedModel> {
    let bytes = read_model_file(path)?;
    load_model_bytes(path, &bytes)
}

/// The bytes of a model file, refused before they are read when there are
/// more than any model file holds ([`dynnet::model::MAX_FILE_BYTES`]).
pub fn read_model_file(path: &Path) -> Result<Vec<u8>> {
    Ok(rovnet_io::read::read_limited(
        path,
        dynnet::model::MAX_FILE_BYTES as u64,
        "model",
    )?)
}

/// Loads and validates a model file's bytes (`path` names it in errors).
pub fn load_model_bytes(path: &Path, bytes: &[u8]) -> Result<LoadedModel> {
    let any = dynnet::HostModel::load(bytes)
        .map_err(|e| err!("{}: invalid model file: {e}", path.display()))?;
    let meta = any.meta().clone();
    // Version 1 kept these in its free-text JSON; version 2 has typed
    // fields, and its notes are the training record.
    let notes: serde_json::Value = if meta.notes.is_empty() {
        serde_json::Value::Null
    } else {
        serde_json::from_str(meta.notes).map_err(|e| {
            err!(
                "{}: the model's training notes are not valid JSON: {e}",
                path.display()
            )
        })?
    };
    let names = |c: &dynnet::model::Channels<'_>| c.iter().map(|c| c.name.to_string()).collect();
    let units = |c: &dynnet::model::Channels<'_>| {
        c.iter()
            .map(|c| {
                if meta.version >= 2 {
                    c.unit.to_string()
                } else {
                    crate::data::signals::unit_of(c.name).to_string()
                }
            })
            .collect()
    };
    let inputs: Vec<String> = names(&meta.inputs);
    let (input_range, output_absmax) = if meta.version >= 2 {
        let plain: Vec<[f64; 2]> = meta
            .inputs
            .iter()
            .filter(|c| !c.name.starts_with("current_b"))
            .filter_map(|c| c.range.map(|[a, b]| [a as f64, b as f64]))
            .collect();
        let abs: Vec<f64> = meta
            .outputs
            .iter()
            .filter_map(|c| c.range.map(|[a, b]| (a as f64).abs().max((b as f64).abs())))
            .collect();
        (
            Some(plain).filter(|v| !v.is_empty()),
            Some(abs).filter(|v| v.len() == meta.outputs.len()),
        )
    } else {
        let range = notes["input_range"].as_array().map(|v| {
            v.iter()
                .filter_map(|r| Some([r[0].as_f64()?, r[1].as_f64()?]))
                .collect()
        });
        let abs = notes["output_absmax"]
            .as_array()
            .map(|v| v.iter().filter_map(|x| x.as_f64()).collect());
        (range, abs)
    };
    let out_names = names(&meta.outputs);
    let integrate: Vec<&str> = notes["integrate"]
        .as_array()
        .map(|v| v.iter().filter_map(|x| x.as_str()).collect())
        .unwrap_or_default();
    let integrating: Vec<bool> = out_names
        .iter()
        .map(|n| integrate.contains(&n.as_str()))
        .collect();
    let rate_absmax = notes["rate_absmax"]
        .as_array()
        .map(|v| {
            v.iter()
                .map(|x| x.as_f64().unwrap_or(f64::NAN))
                .collect::<Vec<f64>>()
        })
        .filter(|v| v.len() == out_names.len());
    let input_levels = notes["input_levels"].as_array().map(|v| {
        v.iter()
            .map(|q| {
                q.as_array()
                    .map(|q| q.iter().filter_map(|x| x.as_f64()).collect())
                    .unwrap_or_default()
            })
            .collect()
    });
    let current = match meta.current {
        dynnet::CurrentUse::Input => CurrentMode::Input,
        dynnet::CurrentUse::Relative => CurrentMode::Relative,
        dynnet::CurrentUse::Ignored if meta.version < 2 && notes["current"] == "relative" => {
            CurrentMode::Relative
        }
        dynnet::CurrentUse::Ignored => CurrentMode::Ignore,
    };
    let params = any.param_count();
    let runtime: Box<dyn Runtime> = match &any {
        dynnet::AnyModel::Network(m) => {
            let mut flat = vec![0.0f32; m.network.param_count()];
            m.network.to_flat(&mut flat);
            let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
            Box::new(
                HostNetwork::<f64>::from_flat(m.network.n_inputs(), m.network.shapes(), &flat64)
                    .map_err(|e| err!("{}: {e}", path.display()))?,
            )
        }
        dynnet::AnyModel::StateSpace(m) => {
            let shape = m.model.shape();
            let mut flat = vec![0.0f32; m.model.param_count()];
            m.model.to_flat(&mut flat);
            let flat64: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
            let model = crate::identify::state_space::HostStateSpace::from_flat(
                shape,
                meta.sample_time as f64,
                &flat64,
            )
            .map_err(|e| err!("{}: {e}", path.display()))?;
            let states: Vec<String> = if meta.version >= 2 {
                meta.states.iter().map(|s| s.to_string()).collect()
            } else {
                notes["states"]
                    .as_array()
                    .map(|a| {
                        a.iter()
                            .filter_map(|v| v.as_str().map(String::from))
                            .collect()
                    })
                    .unwrap_or_default()
            };
            if states.len() != shape.nx {
                bail!(
                    "{}: the model file lacks the names of its {} states",
                    path.display(),
                    shape.nx
                );
            }
            let (nx, nu) = (shape.nx, shape.nu);
            let x_std = &flat64[nx..2 * nx];
            let u_std = &flat64[2 * nx + nu..2 * nx + 2 * nu];
            let encoder = crate::identify::state_space::Encoder::from_json(
                &notes,
                nx,
                x_std,
                u_std,
                &rest_state(&states),
            )
            .map_err(|e| err!("{}: {e}", path.display()))?;
            Box::new(StateSpaceRun {
                model: Box::new(model),
                states,
                encoder,
            })
        }
        dynnet::AnyModel::Physics(m) => Box::new(PhysicsRun {
            model: Box::new(
                crate::identify::hybrid::physics_f64(&m.model)
                    .map_err(|e| err!("{}: {e}", path.display()))?,
            ),
            state: Default::default(),
        }),
        dynnet::AnyModel::Hybrid(m) => Box::new(
            crate::identify::hybrid::Hybrid::of(m).map_err(|e| err!("{}: {e}", path.display()))?,
        ),
    };
    Ok(LoadedModel {
        runtime,
        params,
        sample_time: meta.sample_time as f64,
        input_units: units(&meta.inputs),
        outputs: names(&meta.outputs),
        output_units: units(&meta.outputs),
        input_range,
        output_absmax,
        integrating,
        rate_absmax,
        input_levels,
        version: meta.version,
        inputs,
        metadata: notes,
        current,
        start: Start::Measured,
    })
}

pub use crate::identify::network::run_free;
