//! The identified vehicle as a vehicle file (the TOML schema of
//! `vehicles/zak110.toml`, which `rovnet simulate --vehicle FILE` and
//! `rovnet-sim` read), and a known vehicle's coefficients in the model's
//! layout (the truth a simulated log's identification is compared with).
//!
//! Data without a current (or water-relative velocities) determine only
//! the total mass `M = M_RB + M_A`: the rigid-body mass `m` (which the
//! vehicle file needs to split each linear `Mᵢᵢ` into `m` and added mass,
//! and to place the centres of gravity and buoyancy) is the one given
//! (`--mass`, or the known vehicle's), else the smallest linear `Mᵢᵢ`. The
//! rotational masses go into the inertia, with no rotational added mass
//! (the split does not change the motion: the current acts on the linear
//! velocity only). Forces from unitless commands need the model's input
//! map in front (`rovnet simulate --input-map MODEL`).

use crate::error::{bail, Result};
use dynamics::params::{Actuation, Environment, Hydrodynamics, RigidBody};
use dynamics::{Name, VehicleParams};
use dynnet::physics::Layout;

/// Water and gravity of a vehicle file written without a known vehicle's.
pub const ENVIRONMENT: Environment = Environment {
    rho: 1025.0,
    g: 9.81,
};

/// The vehicle of the coefficients `c` (the physics part of the flat
/// layout), with rigid-body mass `mass` (`None`: the smallest linear
/// `Mᵢᵢ`), the environment `env` and thrust limits `tau_max`.
pub fn vehicle_params(
    c: &[f64],
    mass: Option<f64>,
    env: Environment,
    tau_max: [f64; 6],
    name: &str,
) -> Result<VehicleParams> {
    let m = mass.unwrap_or_else(|| c[0].min(c[1]).min(c[2]));
    if !(m > 0.0) || !m.is_finite() {
        bail!("the rigid-body mass must be a number > 0 (got {m})");
    }
    let mut added = [0.0; 6];
    for i in 0..3 {
        added[i] = c[i] - m;
        if added[i] < 0.0 {
            bail!(
                "the identified M{0}{0} = {1:.4} kg is below the rigid-body mass {m} kg: no vehicle file has a negative added mass (give --mass no larger than {2:.4})",
                i + 1,
                c[i],
                c[0].min(c[1]).min(c[2])
            );
        }
    }
    let r_g = [c[6] / m, c[7] / m, c[8] / m];
    let w = m * env.g;
    let b = w - c[Layout::RESTORING];
    if !(b > 0.0) {
        bail!(
            "the identified W − B = {:.4} N leaves no buoyancy for a mass of {m} kg (B = {b:.4} N): give the vehicle's --mass",
            c[Layout::RESTORING]
        );
    }
    let mom = [c[22], c[23], c[24]];
    let r_b: [f64; 3] = core::array::from_fn(|i| (r_g[i] * w - mom[i]) / b);
    let p = VehicleParams {
        name: Name::new(name).unwrap_or(Name::new("identified").unwrap_or_else(|| unreachable!())),
        environment: env,
        rigid_body: RigidBody {
            mass: m,
            volume: b / (env.rho * env.g),
            r_g,
            r_b,
            inertia: [c[3], c[4], c[5]],
            products_of_inertia: [0.0; 3],
        },
        hydrodynamics: Hydrodynamics {
            added_mass: added,
            linear_damping: core::array::from_fn(|i| c[Layout::LINEAR + i]),
            quadratic_damping: core::array::from_fn(|i| c[Layout::QUADRATIC + i]),
        },
        actuation: Actuation { tau_max },
        thrusters: None,
    };
    dynamics::Vehicle::new(p).map_err(|e| {
        crate::error::err!("the identified vehicle is not a valid vehicle file: {e} (the rigid-body mass {m} kg with the centre of gravity {r_g:?} m needs more inertia than identified; give a smaller --mass)")
    })?;
    Ok(p)
}

/// The vehicle file's text, with a header saying where it came from.
pub fn toml_text(p: &VehicleParams, header: &str) -> String {
    let mut s = String::new();
    for line in header.lines() {
        s += &format!("# {line}\n");
    }
    s + &crate::simulate::vehicle::to_toml(p)
}

/// A known vehicle's coefficients in the flat layout of `n_in` inputs
/// named `inputs` (`None` where the model has no such coefficient: a
/// vehicle with products of inertia has mass-matrix entries the model
/// lacks). The input map's truth: with forces, gain 1 on each input's own
/// degree of freedom; with unitless commands, `tau_max` there (the
/// convention of `rovnet simulate --log-style real`, `τ = d·τ_max`).
pub fn truth(v: &VehicleParams, inputs: &[String], forces: bool) -> Vec<Option<f64>> {
    let n_in = inputs.len();
    let l = Layout::of(n_in);
    let mut t = vec![None; l.count()];
    let rb = &v.rigid_body;
    let h = &v.hydrodynamics;
    let plain = rb.products_of_inertia.iter().all(|x| *x == 0.0);
    for i in 0..3 {
        t[i] = Some(rb.mass + h.added_mass[i]);
        if plain {
            t[3 + i] = Some(rb.inertia[i] + h.added_mass[3 + i]);
        }
        t[6 + i] = Some(rb.mass * rb.r_g[i]);
    }
    for i in 0..6 {
        t[Layout::LINEAR + i] = Some(h.linear_damping[i]);
        t[Layout::QUADRATIC + i] = Some(h.quadratic_damping[i]);
        t[l.bias() + i] = Some(0.0);
    }
    let (w, b) = (v.weight(), v.buoyancy());
    t[Layout::RESTORING] = Some(w - b);
    for i in 0..3 {
        t[Layout::RESTORING + 1 + i] = Some(rb.r_g[i] * w - rb.r_b[i] * b);
    }
    for (j, name) in inputs.iter().enumerate() {
        let own = super::params::dof_of(name);
        for i in 0..6 {
            let g = if own == Some(i) {
                if forces {
                    1.0
                } else {
                    v.actuation.tau_max[i]
                }
            } else {
                0.0
            };
            t[Layout::GAIN + i * n_in + j] = Some(g);
        }
        t[l.quad() + j] = Some(0.0);
        t[l.dead_band() + j] = Some(0.0);
    }
    t[l.align()] = Some(0.0);
    t
}
