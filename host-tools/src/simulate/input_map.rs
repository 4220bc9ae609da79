//! `rovnet simulate --input-map MODEL`: the physics model's input map in
//! front of the plant, so that a log of unitless commands replays through
//! the identified vehicle file (which, like every vehicle file, takes
//! forces in N and N·m).

use crate::error::{bail, err, Result};
use crate::simulate::InputRow;
use std::path::Path;

/// The physics model of `path` (its input map and alignment), as f64.
pub fn load(path: &Path) -> Result<(dynnet::Physics<f64>, Vec<String>)> {
    let bytes = std::fs::read(path).map_err(|e| err!("cannot read {}: {e}", path.display()))?;
    let any = dynnet::HostModel::load(&bytes)
        .map_err(|e| err!("{}: invalid model file: {e}", path.display()))?;
    // A hybrid's input map is its physics part's.
    let (phys, meta) = match &any {
        dynnet::AnyModel::Physics(m) => (&m.model, &m.meta),
        dynnet::AnyModel::Hybrid(m) => (&m.physics, &m.meta),
        _ => bail!(
            "{}: --input-map takes a physics or hybrid model (rovnet train --model physics), not a {} model",
            path.display(),
            any.kind_name()
        ),
    };
    let mut flat = vec![0.0f32; phys.param_count()];
    phys.to_flat(&mut flat);
    let flat: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    let model = dynnet::Physics::<f64>::from_flat(
        phys.n_inputs(),
        phys.substeps(),
        meta.sample_time as f64,
        &flat,
    )
    .map_err(|e| err!("{}: {e}", path.display()))?;
    let names = meta.inputs.iter().map(|c| c.name.to_string()).collect();
    Ok((model, names))
}

/// The rows' commands (their `tau_*` columns named by the model's inputs)
/// turned into forces by the model's input map, with its alignment: over
/// the interval after row k, `(1 − a)·F(c_k) + a·F(c_{k−1})` where `a` is
/// the alignment in samples of the model's sample time over the
/// interval's length (at most 1).
pub fn apply(model: &dynnet::Physics<f64>, names: &[String], rows: &mut [InputRow]) -> Result<()> {
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            crate::data::signals::dof_of(n)
                .ok_or_else(|| err!("the input map's input {n} is not a tau_* column"))
        })
        .collect::<Result<_>>()?;
    let mut flat = vec![0.0; model.param_count()];
    model.to_flat(&mut flat);
    let align = flat[dynnet::physics::Layout::of(names.len()).align()];
    let force = |r: &InputRow| -> Result<[f64; 6]> {
        let u: Vec<f64> = idx.iter().map(|&i| r.tau[i]).collect();
        model
            .force(&u)
            .map_err(|e| err!("t = {} s: the commands cannot be mapped: {e}", r.t))
    };
    let forces: Vec<[f64; 6]> = rows.iter().map(force).collect::<Result<_>>()?;
    for k in 0..rows.len() {
        let span = rows.get(k + 1).map_or(model.dt(), |n| n.t - rows[k].t);
        let a = if span > 0.0 {
            (align * model.dt() / span).min(1.0)
        } else {
            0.0
        };
        let prev = forces[k.saturating_sub(1)];
        rows[k].tau = core::array::from_fn(|i| (1.0 - a) * forces[k][i] + a * prev[i]);
    }
    Ok(())
}
