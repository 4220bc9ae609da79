//! Input generators (`docs/model.md` §4): how an operator, or an identification
//! experiment, drives the vehicle. Each produces stick deflections
//! d ∈ [−1, 1] per actuated DOF at the control rate; τ = d·τ_max.
//! All are seeded ([`rand_chacha::ChaCha8Rng`]) and reproducible.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The pattern of commands a simulation drives the vehicle with.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Excitation {
    /// Holds of random length (2–20 s) at random levels, moved at a hand's
    /// rate, with idle periods: how a person flies an ROV.
    Operator,
    /// A sum of sines, 0.005–0.3 Hz, random phases, peak-normalised.
    Multisine,
    /// Random binary levels (±0.8) with a 1 s minimum hold, mean hold 4 s.
    Prbs,
    /// Steps 0 → +a → 0 → −a, 10 s each, one DOF after another.
    Steps,
    /// The sticks of a survey, the DOFs together: legs of 30–60 s at
    /// cruise surge with small heading and sway trims, turns of alternating
    /// sign at the ends with the surge eased off, and now and then a depth
    /// change at the start of a leg. Flown open loop (no heading hold), so
    /// on a vehicle that is directionally unstable at speed the legs curve.
    Survey,
}

/// Stick speed of a hand, full deflection per second.
pub const STICK_RATE: f64 = 1.5;

/// Generates `n` samples at spacing `dt` for the DOFs with `tau_max > 0`,
/// returning τ per sample.
pub fn generate(
    kind: Excitation,
    tau_max: &[f64; 6],
    n: usize,
    dt: f64,
    seed: u64,
) -> Vec<[f64; 6]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![[0.0; 6]; n];
    let dofs: Vec<usize> = (0..6).filter(|&i| tau_max[i] > 0.0).collect();
    if kind == Excitation::Survey {
        let d = survey(&mut rng, n, dt);
        for &i in &dofs {
            for k in 0..n {
                out[k][i] = d[i][k].clamp(-1.0, 1.0) * tau_max[i];
            }
        }
        return out;
    }
    for (slot, &i) in dofs.iter().enumerate() {
        let d = match kind {
            Excitation::Operator => operator(&mut rng, n, dt),
            Excitation::Multisine => multisine(&mut rng, n, dt, slot),
            Excitation::Prbs => prbs(&mut rng, n, dt),
            Excitation::Steps => steps(&mut rng, n, dt, slot, dofs.len()),
            Excitation::Survey => unreachable!("handled above"),
        };
        for k in 0..n {
            out[k][i] = d[k].clamp(-1.0, 1.0) * tau_max[i];
        }
    }
    out
}

/// A hand moving a stick towards `target`, starting centred, at most
/// [`STICK_RATE`] per second.
pub(crate) fn rate_limit(target: &[f64], dt: f64) -> Vec<f64> {
    let step = STICK_RATE * dt;
    let mut x = 0.0;
    target
        .iter()
        .map(|&t| {
            x += (t - x).clamp(-step, step);
            x
        })
        .collect()
}

fn operator(rng: &mut ChaCha8Rng, n: usize, dt: f64) -> Vec<f64> {
    let mut target = Vec::with_capacity(n);
    while target.len() < n {
        let hold = rng.random_range(2.0..20.0);
        let level = if rng.random_bool(0.3) {
            0.0 // idle: hand off the stick
        } else {
            let mag: f64 = rng.random_range(0.15..1.0);
            if rng.random_bool(0.5) {
                mag
            } else {
                -mag
            }
        };
        let len = ((hold / dt).round() as usize).max(1);
        target.extend(std::iter::repeat_n(level, len));
    }
    target.truncate(n);
    rate_limit(&target, dt)
}

fn multisine(rng: &mut ChaCha8Rng, n: usize, dt: f64, slot: usize) -> Vec<f64> {
    const K: usize = 12;
    let (f0, f1) = (0.005f64, 0.3f64);
    // Interleave the DOFs' frequency grids so their inputs are uncorrelated.
    let offset = (slot as f64 + 1.0) / 4.0;
    let freqs: Vec<f64> = (0..K)
        .map(|j| f0 * (f1 / f0).powf((j as f64 + offset) / K as f64))
        .collect();
    let phases: Vec<f64> = (0..K)
        .map(|_| rng.random_range(0.0..std::f64::consts::TAU))
        .collect();
    let raw: Vec<f64> = (0..n)
        .map(|k| {
            let t = k as f64 * dt;
            freqs
                .iter()
                .zip(&phases)
                .map(|(f, p)| (std::f64::consts::TAU * f * t + p).sin())
                .sum()
        })
        .collect();
    let peak = raw.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12);
    raw.iter().map(|x| 0.9 * x / peak).collect()
}

fn prbs(rng: &mut ChaCha8Rng, n: usize, dt: f64) -> Vec<f64> {
    let min_hold = (1.0 / dt).round() as usize;
    let p_switch = dt / 3.0; // mean hold = 1 s + 3 s
    let mut level = if rng.random_bool(0.5) { 0.8 } else { -0.8 };
    let mut held = 0;
    (0..n)
        .map(|_| {
            held += 1;
            if held > min_hold && rng.random_bool(p_switch.min(1.0)) {
                level = -level;
                held = 0;
            }
            level
        })
        .collect()
}

fn steps(rng: &mut ChaCha8Rng, n: usize, dt: f64, slot: usize, ndofs: usize) -> Vec<f64> {
    let hold = (10.0 / dt).round() as usize;
    let mut out = vec![0.0; n];
    let mut k = slot * 4 * hold;
    while k < n {
        let a: f64 = rng.random_range(0.3..1.0);
        for (j, level) in [a, 0.0, -a, 0.0].iter().enumerate() {
            for s in 0..hold {
                if let Some(x) = out.get_mut(k + j * hold + s) {
                    *x = *level;
                }
            }
        }
        k += 4 * hold * ndofs.max(1);
    }
    out
}

/// The stick deflections of [`Excitation::Survey`], per DOF (surge, sway,
/// heave, roll, pitch, yaw), each moved at a hand's rate.
fn survey(rng: &mut ChaCha8Rng, n: usize, dt: f64) -> [Vec<f64>; 6] {
    let mut target: [Vec<f64>; 6] = Default::default();
    let mut turn = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let push = |target: &mut [Vec<f64>; 6], secs: f64, level: [f64; 6]| {
        let len = ((secs / dt).round() as usize).max(1);
        for (t, l) in target.iter_mut().zip(level) {
            t.extend(std::iter::repeat_n(l, len));
        }
    };
    while target[0].len() < n {
        let cruise: f64 = rng.random_range(0.5..0.9);
        if rng.random_bool(0.35) {
            // A depth change: heave with the surge eased, 5-10 s.
            let h = if rng.random_bool(0.5) { 0.6 } else { -0.6 };
            push(
                &mut target,
                rng.random_range(5.0..10.0),
                [0.3 * cruise, 0.0, h, 0.0, 0.0, 0.0],
            );
        }
        // The leg, in pieces of 10-20 s with small trims.
        let mut leg = rng.random_range(30.0..60.0);
        while leg > 0.0 {
            let piece = rng.random_range(10.0f64..20.0).min(leg);
            push(
                &mut target,
                piece,
                [
                    cruise,
                    rng.random_range(-0.1..0.1),
                    rng.random_range(-0.05..0.05),
                    0.0,
                    0.0,
                    // Open loop, a yaw trim is a steady turn: only a touch.
                    rng.random_range(-0.02..0.02),
                ],
            );
            leg -= piece;
        }
        // The turn at the end, then the next leg the other way.
        push(
            &mut target,
            rng.random_range(4.0..8.0),
            [
                0.3 * cruise,
                0.0,
                0.0,
                0.0,
                0.0,
                turn * rng.random_range(0.6..0.9),
            ],
        );
        turn = -turn;
    }
    target.map(|mut t| {
        t.truncate(n);
        rate_limit(&t, dt)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generators_are_seeded_bounded_and_use_only_actuated_dofs() {
        let tmax = dynamics::ZAK110.actuation.tau_max;
        for kind in [
            Excitation::Operator,
            Excitation::Multisine,
            Excitation::Prbs,
            Excitation::Steps,
            Excitation::Survey,
        ] {
            let a = generate(kind, &tmax, 3000, 0.1, 5);
            let b = generate(kind, &tmax, 3000, 0.1, 5);
            let c = generate(kind, &tmax, 3000, 0.1, 6);
            assert_eq!(a, b);
            if kind != Excitation::Steps {
                assert_ne!(a, c);
            }
            for row in &a {
                for i in 0..6 {
                    assert!(row[i].abs() <= tmax[i] + 1e-12);
                }
            }
            // Every actuated DOF moves.
            for i in [0, 2, 5] {
                assert!(
                    a.iter().any(|r| r[i].abs() > 0.1 * tmax[i]),
                    "{kind:?} dof {i}"
                );
            }
        }
    }

    #[test]
    fn operator_is_rate_limited_and_has_idle_periods() {
        let tmax = dynamics::ZAK110.actuation.tau_max;
        let a = generate(Excitation::Operator, &tmax, 6000, 0.1, 1);
        for k in 1..a.len() {
            assert!((a[k][0] - a[k - 1][0]).abs() <= STICK_RATE * 0.1 * tmax[0] + 1e-9);
        }
        assert!(a.windows(20).any(|w| w.iter().all(|r| r[0] == 0.0)));
    }

    #[test]
    fn survey_legs_hold_a_cruise_surge_and_turn_both_ways() {
        let tmax = dynamics::ZAK110.actuation.tau_max;
        let a = generate(Excitation::Survey, &tmax, 6000, 0.1, 3);
        // Mostly forward at cruise, never astern.
        let ahead = a.iter().filter(|r| r[0] >= 0.45 * tmax[0]).count();
        assert!(ahead > a.len() / 2, "{ahead}");
        assert!(a.iter().all(|r| r[0] >= 0.0));
        // Turns of both signs.
        assert!(a.iter().any(|r| r[5] > 0.5 * tmax[5]));
        assert!(a.iter().any(|r| r[5] < -0.5 * tmax[5]));
    }
}
