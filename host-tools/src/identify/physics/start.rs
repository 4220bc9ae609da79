//! What the physics model's training starts from: the sequences as the
//! simulation takes them, the error scales, each coefficient's typical
//! magnitude, the least-squares start that fits the free runs best, and
//! the thrust limits of the vehicle file.

use super::params::Spec;
use super::sim::{Seq, Setup};
use super::{ls, PhysProblem};
use crate::error::{bail, Result};
use crate::identify::window::Window;
use dynnet::physics::Layout;

pub(super) fn to_seqs(seqs: &[crate::identify::network::Sequence]) -> Vec<Seq> {
    seqs.iter()
        .map(|s| Seq {
            u: s.x.clone(),
            x: s.y.iter().map(|r| core::array::from_fn(|i| r[i])).collect(),
        })
        .collect()
}

/// Per state, the standard deviation of the training data (the error
/// scale), at least 1e-3.
pub(super) fn sigmas(seqs: &[Seq]) -> [f64; 8] {
    let mut s = [0.0; 8];
    let mut s2 = [0.0; 8];
    let mut n = 0.0;
    for q in seqs {
        for x in &q.x {
            for i in 0..8 {
                s[i] += x[i];
                s2[i] += x[i] * x[i];
            }
            n += 1.0;
        }
    }
    core::array::from_fn(|i| ((s2[i] / n - (s[i] / n).powi(2)).max(0.0)).sqrt().max(1e-3))
}

/// A typical magnitude per coefficient of the start `c` (the floor of
/// its θ scale, and what "near zero" means for identifiability).
pub(super) fn typical(spec: &Spec, c: &[f64], seqs: &[Seq]) -> Vec<f64> {
    let l = spec.layout();
    let lin = c[..3].iter().cloned().fold(0.0f64, f64::max);
    let rot = c[3..6].iter().cloned().fold(0.0f64, f64::max);
    let mut t = vec![1.0; l.count()];
    for i in 0..6 {
        let m = if i < 3 { lin } else { rot };
        t[i] = m;
        t[Layout::LINEAR + i] = 0.05 * c[i];
        t[Layout::QUADRATIC + i] = 0.05 * c[i];
    }
    for i in 6..9 {
        t[i] = 0.01 * (lin * rot).sqrt();
    }
    t[Layout::RESTORING] = 0.01 * lin * 9.81;
    for i in 1..4 {
        t[Layout::RESTORING + i] = 0.01 * rot * 9.81;
    }
    let n = spec.n_in();
    for r in 0..6 {
        let row = (0..n)
            .map(|j| c[Layout::GAIN + r * n + j].abs())
            .fold(0.0f64, f64::max);
        for j in 0..n {
            t[Layout::GAIN + r * n + j] = (0.05 * row).max(1e-6);
        }
        t[l.bias() + r] = (0.05 * row).max(1e-6);
    }
    for j in 0..n {
        let amp = seqs
            .iter()
            .flat_map(|s| s.u.iter().map(move |u| u[j].abs()))
            .fold(0.0f64, f64::max);
        t[l.quad() + j] = 1.0 / amp.max(1e-9);
        t[l.dead_band() + j] = 0.05 * amp.max(1e-9);
    }
    t[l.align()] = 1.0;
    t
}

/// The least-squares start whose free runs fit better: the plain one or
/// the self-righting one ([`ls::self_righting`]), by the simulation error
/// over 30-s windows of the training data (an error if neither stays
/// finite).
pub(super) fn best_start(spec: &Spec, setup: &Setup, seqs: &[Seq]) -> Result<ls::Start> {
    let cost = |s: &ls::Start| {
        let pr = PhysProblem {
            spec: spec.clone(),
            setup: setup.clone(),
            seqs: seqs.to_vec(),
            base: s.coefficients.clone(),
            free: vec![],
            window: Window::Seconds(30.0),
            schedule: vec![],
            precond: None,
            holds: vec![],
        };
        pr.cost(&[])
    };
    // Unitless commands without known gains: the masses fixed, the linear
    // ones at 1 (the scale) and the rotational ones on a grid (their
    // ratio to the linear ones sets the Coriolis terms and how the roll
    // and pitch equations share their restoring).
    let grids: Vec<Option<[f64; 6]>> = if spec.forces || spec.own_gain.is_some() {
        vec![None]
    } else {
        ROTATIONAL_MASSES
            .iter()
            .map(|&r| Some([1.0, 1.0, 1.0, r, r, r]))
            .collect()
    };
    let mut best: Option<(f64, ls::Start, &str)> = None;
    for masses in grids {
        let plain = ls::start(spec, seqs, setup.dt, &[], masses)?;
        let righting = ls::start(
            spec,
            seqs,
            setup.dt,
            &ls::self_righting(spec, &plain),
            masses,
        )?;
        for (s, what) in [(plain, "plain"), (righting, "self-righting")] {
            let c = cost(&s);
            if c.is_finite() && best.as_ref().is_none_or(|b| c < b.0) {
                best = Some((c, s, what));
            }
        }
    }
    let Some((c, s, what)) = best else {
        bail!(
            "the least-squares start's free runs do not stay finite (with and without the self-righting bounds): the data do not determine a vehicle"
        );
    };
    eprintln!(
        "least-squares start: the {what} one{} (free runs over 30-s windows: cost {c:.6})",
        if spec.forces || spec.own_gain.is_some() {
            String::new()
        } else {
            format!(
                ", rotational masses {:.4} per unit of surge mass",
                s.coefficients[3]
            )
        }
    );
    Ok(s)
}

/// The rotational masses per unit of surge mass the unitless start tries
/// (kg·m² per kg: radii of gyration of 7 to 55 cm).
const ROTATIONAL_MASSES: [f64; 4] = [0.005, 0.02, 0.08, 0.3];

/// Per degree of freedom, the vehicle file's thrust limit: with forces,
/// the largest |τ| of the training data; with unitless commands, the
/// largest |force| the input map gives over the box of the training
/// commands' ranges (each command at its smallest or largest value, the
/// gains' signs taken as they come). 0 where there is none.
pub(super) fn force_limits(
    c: &[f64],
    spec: &Spec,
    seqs: &[crate::identify::network::Sequence],
) -> [f64; 6] {
    let Some(co) = super::deriv::Coefs::new(spec.n_in(), c) else {
        return [0.0; 6];
    };
    let n = spec.n_in();
    let (mut lo, mut hi) = (vec![f64::INFINITY; n], vec![f64::NEG_INFINITY; n]);
    for s in seqs {
        for u in &s.x {
            for j in 0..n {
                lo[j] = lo[j].min(u[j]);
                hi[j] = hi[j].max(u[j]);
            }
        }
    }
    let mut m = [0.0f64; 6];
    for i in 0..6 {
        m[i] = co.bias[i].abs();
        for j in 0..n {
            let s = |v: f64| {
                let mut u = vec![0.0; n];
                u[j] = v;
                super::deriv::force(&co, &u, None)[i] - co.bias[i]
            };
            m[i] += s(lo[j]).abs().max(s(hi[j]).abs());
        }
    }
    m
}
