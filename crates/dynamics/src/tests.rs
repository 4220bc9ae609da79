//! Physics tests of the plant: the structure of M and C, energy, steady speeds, roll and pitch periods, currents, RK4 order, saturation.

use crate::linalg::{asymmetry, cholesky, mat6_vec, V3, V6};
use crate::*;

/// Small deterministic generator so the tests need no RNG crate.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
    fn v6(&mut self, scale: f64) -> V6 {
        core::array::from_fn(|_| scale * self.next())
    }
}

fn zak() -> Vehicle {
    Vehicle::new(ZAK110).unwrap()
}

fn run(v: &Vehicle, s0: State, tau: V6, vc: V3, h: f64, t_end: f64) -> State {
    let n = (t_end / h).round() as usize;
    let mut s = s0;
    for _ in 0..n {
        s = rk4_step(v, &s, &tau, &vc, &[0.0; 3], h).unwrap();
    }
    s
}

#[test]
fn coriolis_is_skew_symmetric_in_quadratic_form() {
    let mut rng = Lcg(1);
    for params in [ZAK110, BLUEROV2_HEAVY] {
        let v = Vehicle::new(params).unwrap();
        for _ in 0..1000 {
            let nu = rng.v6(3.0);
            for m in [v.m_rb(), v.m_a()] {
                let c = coriolis_matrix(m, &nu);
                let cnu = mat6_vec(&c, &nu);
                let q: f64 = (0..6).map(|i| nu[i] * cnu[i]).sum();
                let scale: f64 = (0..6).map(|i| (nu[i] * cnu[i]).abs()).sum::<f64>() + 1e-300;
                assert!(q.abs() <= 1e-12 * scale.max(1.0), "nu^T C nu = {q}");
                // The matrix-free product equals the matrix.
                let fast = coriolis_times(m, &nu, &nu);
                for i in 0..6 {
                    assert!((fast[i] - cnu[i]).abs() <= 1e-12 * (1.0 + cnu[i].abs()));
                }
            }
        }
    }
}

#[test]
fn mass_matrices_are_symmetric_positive_definite() {
    for params in [ZAK110, BLUEROV2_HEAVY] {
        let v = Vehicle::new(params).unwrap();
        for m in [*v.m_rb(), v.mass_matrix()] {
            assert_eq!(asymmetry(&m), 0.0);
            assert!(cholesky(&m).is_some());
        }
    }
}

#[test]
fn kinetic_energy_is_conserved_without_damping_and_restoring() {
    let mut p = ZAK110.neutrally_buoyant();
    p.hydrodynamics.linear_damping = [0.0; 6];
    p.hydrodynamics.quadratic_damping = [0.0; 6];
    p.rigid_body.r_b = p.rigid_body.r_g; // g(η) = 0
    let v = Vehicle::new(p).unwrap();
    let s0 = State {
        eta: [0.0; 6],
        nu: [0.5, 0.2, -0.1, 0.1, 0.2, -0.3],
    };
    let e0 = v.kinetic_energy(&s0.nu);
    let mut s = s0;
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        s = rk4_step(&v, &s, &[0.0; 6], &[0.0; 3], &[0.0; 3], 0.01).unwrap();
        worst = worst.max(((v.kinetic_energy(&s.nu) - e0) / e0).abs());
    }
    assert!(worst <= 1e-8, "relative energy drift {worst:e}");
}

#[test]
fn steady_surge_matches_damping_root() {
    // Neutrally buoyant, so that pure surge is an equilibrium (otherwise the
    // vehicle rises and the Munk moment pitches it); otherwise zak110 as is.
    // The pitch–heave mode the start-up transient excites is lightly damped
    // (Munk moment against BG restoring), hence the long run.
    let v = Vehicle::new(ZAK110.neutrally_buoyant()).unwrap();
    let h = &ZAK110.hydrodynamics;
    for tau_x in [460.0, 200.0, -300.0] {
        let s = run(
            &v,
            State::default(),
            [tau_x, 0.0, 0.0, 0.0, 0.0, 0.0],
            [0.0; 3],
            0.01,
            600.0,
        );
        let (a, b) = (h.quadratic_damping[0], h.linear_damping[0]);
        let mag = (-b + (b * b + 4.0 * a * f64::abs(tau_x)).sqrt()) / (2.0 * a);
        let want = mag * f64::signum(tau_x);
        assert!(
            ((s.nu[0] - want) / want).abs() <= 1e-6,
            "u = {} want {want}",
            s.nu[0]
        );
        if tau_x == 460.0 {
            assert!((want - 1.3067).abs() < 1e-3, "zak110 top speed {want}");
        }
    }
}

fn oscillation_period(v: &Vehicle, s0: State, idx: usize) -> f64 {
    let h = 0.001;
    let mut s = s0;
    let mut crossings = [0.0f64; 8];
    let mut n = 0;
    let mut prev = s.eta[idx];
    let mut t = 0.0;
    while n < crossings.len() && t < 60.0 {
        s = rk4_step(v, &s, &[0.0; 6], &[0.0; 3], &[0.0; 3], h).unwrap();
        t += h;
        let x = s.eta[idx];
        if prev < 0.0 && x >= 0.0 {
            // Linear interpolation of the upward zero crossing.
            crossings[n] = t - h * x / (x - prev);
            n += 1;
        }
        prev = x;
    }
    assert!(n >= 3, "too few oscillations");
    (crossings[n - 1] - crossings[0]) / (n - 1) as f64
}

#[test]
fn small_roll_and_pitch_periods_match_theory() {
    // Undamped, zak110's net buoyancy would accelerate it upwards without
    // limit; neutral buoyancy keeps the oscillation small. W and B enter the
    // formula separately, so the restoring term is the formula's.
    let mut p = ZAK110.neutrally_buoyant();
    p.hydrodynamics.linear_damping = [0.0; 6];
    p.hydrodynamics.quadratic_damping = [0.0; 6];
    let v = Vehicle::new(p).unwrap();
    let bg = p.rigid_body.r_g[2] * p.weight() - p.rigid_body.r_b[2] * p.buoyancy();
    for (idx, i) in [(3usize, 0usize), (4, 1)] {
        let inertia = p.rigid_body.inertia[i] + p.hydrodynamics.added_mass[3 + i];
        let want = 2.0 * core::f64::consts::PI * (inertia / bg).sqrt();
        let mut s0 = State::default();
        s0.eta[idx] = 0.02;
        let got = oscillation_period(&v, s0, idx);
        assert!(
            ((got - want) / want).abs() < 0.02,
            "dof {idx}: period {got} want {want}"
        );
        // And zak110's own periods, with its own W and B: 2.42 s in roll,
        // 3.70 s in pitch.
        let bg0 = ZAK110.rigid_body.r_g[2] * ZAK110.weight()
            - ZAK110.rigid_body.r_b[2] * ZAK110.buoyancy();
        let zak = 2.0 * core::f64::consts::PI * (inertia / bg0).sqrt();
        let expect = if idx == 3 { 2.42 } else { 3.70 };
        assert!((zak - expect).abs() < 0.01, "{zak}");
        assert!(
            ((got - zak) / zak).abs() < 0.02,
            "dof {idx}: period {got} vs zak110 {zak}"
        );
    }
}

#[test]
fn vehicle_drifts_with_a_constant_current() {
    let v = Vehicle::new(ZAK110.neutrally_buoyant()).unwrap();
    let vc = [0.15, -0.2, 0.05];
    let mut s = State::default();
    s.eta[5] = 0.7; // heading NE-ish, so body and NED differ
    let s = run(&v, s, [0.0; 6], vc, 0.01, 400.0);
    let ground =
        kinematics::body_to_ned(s.eta[3], s.eta[4], s.eta[5], &[s.nu[0], s.nu[1], s.nu[2]]);
    for i in 0..3 {
        assert!(
            (ground[i] - vc[i]).abs() < 1e-4,
            "ground {ground:?} vs current {vc:?}"
        );
    }
    for i in 3..6 {
        assert!(s.nu[i].abs() < 1e-4);
    }
}

#[test]
fn both_forms_of_the_current_equation_agree_and_dropping_nu_c_dot_is_caught() {
    let v = zak();
    let mut rng = Lcg(7);
    let mut worst_drop: f64 = 0.0;
    for _ in 0..500 {
        let mut eta = rng.v6(0.4);
        eta[5] *= 8.0;
        let mut nu = rng.v6(0.6);
        nu[5] = 0.4 + 0.4 * rng.next().abs(); // turning
        let tau = [
            300.0 * rng.next(),
            0.0,
            200.0 * rng.next(),
            0.0,
            0.0,
            80.0 * rng.next(),
        ];
        let vc = [0.3 * rng.next(), 0.3 * rng.next(), 0.1 * rng.next()];
        let a = v.acceleration(&eta, &nu, &tau, &vc, &[0.0; 3]);
        let b = v.acceleration_relative_form(&eta, &nu, &tau, &vc);
        let norm = a.iter().map(|x| x * x).sum::<f64>().sqrt();
        for i in 0..6 {
            assert!(
                (a[i] - b[i]).abs() <= 1e-12 * (1.0 + norm),
                "forms differ: {a:?} vs {b:?}"
            );
        }
        let r = kinematics::rotation(eta[3], eta[4], eta[5]);
        let c = v.current_in_body(&r, &nu, &vc, &[0.0; 3]);
        let wrong = v.acceleration_with(&eta, &nu, &tau, &c, false);
        let diff = (0..6)
            .map(|i| (wrong[i] - a[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        worst_drop = worst_drop.max(diff / norm.max(1e-9));
        assert!(diff > 1e-6, "dropping nu_c_dot must change the result");
    }
    assert!(
        worst_drop > 0.05,
        "dropping nu_c_dot should matter in turns: {worst_drop}"
    );
}

#[test]
fn rk4_is_fourth_order() {
    // Smooth right-hand side: linear damping only (|ν| is not smooth at 0).
    let mut p = ZAK110;
    p.hydrodynamics.quadratic_damping = [0.0; 6];
    let v = Vehicle::new(p).unwrap();
    let s0 = State {
        eta: [0.0, 0.0, 0.0, 0.05, -0.03, 0.2],
        nu: [0.5, 0.1, 0.1, 0.05, 0.0, 0.2],
    };
    let tau = [300.0, 0.0, 100.0, 0.0, 0.0, 60.0];
    let vc = [0.2, 0.1, 0.0];
    let reference = run(&v, s0, tau, vc, 0.003125, 5.0);
    let err = |h: f64| {
        let s = run(&v, s0, tau, vc, h, 5.0);
        (0..6)
            .map(|i| (s.nu[i] - reference.nu[i]).powi(2) + (s.eta[i] - reference.eta[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    };
    let (e1, e2, e3) = (err(0.1), err(0.05), err(0.025));
    let (r1, r2) = (e1 / e2, e2 / e3);
    assert!(
        (12.0..20.0).contains(&r1) && (12.0..20.0).contains(&r2),
        "ratios {r1} {r2}"
    );
}

#[test]
fn saturation_is_applied_and_counted() {
    let mut plant = Plant::new(zak());
    let tau = plant
        .step(
            &[1000.0, 50.0, -400.0, 0.0, 0.0, 10.0],
            &[0.0; 3],
            &[0.0; 3],
            0.01,
        )
        .unwrap();
    assert_eq!(tau, [460.0, 0.0, -300.0, 0.0, 0.0, 10.0]);
    plant
        .step(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0], &[0.0; 3], &[0.0; 3], 0.01)
        .unwrap();
    let tau = plant
        .step(
            &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0],
            &[0.0; 3],
            &[0.0; 3],
            0.01,
        )
        .unwrap();
    assert_eq!(tau[0], 0.0);
    assert_eq!((plant.steps, plant.saturated_steps), (3, 2));
}

#[test]
fn bad_parameters_name_their_field() {
    let mut p = ZAK110;
    p.hydrodynamics.linear_damping[2] = -1.0;
    let e = Vehicle::new(p).unwrap_err();
    assert_eq!(
        (e.field, e.index, e.problem),
        ("hydrodynamics.linear_damping", Some(2), Problem::Negative)
    );
    let mut p = ZAK110;
    p.rigid_body.mass = f64::INFINITY;
    assert_eq!(Vehicle::new(p).unwrap_err().problem, Problem::NonFinite);
    let mut p = ZAK110;
    p.rigid_body.products_of_inertia = [30.0, 0.0, 0.0];
    let e = Vehicle::new(p).unwrap_err();
    assert_eq!(e.problem, Problem::NotPositiveDefinite);
    assert!(std::format!("{e}").contains("rigid_body"));
}

#[test]
fn gimbal_lock_is_an_error_in_a_step() {
    let v = zak();
    let s = State {
        eta: [0.0, 0.0, 0.0, 0.0, core::f64::consts::FRAC_PI_2, 0.0],
        nu: [0.0; 6],
    };
    let e = rk4_step(&v, &s, &[0.0; 6], &[0.0; 3], &[0.0; 3], 0.01).unwrap_err();
    assert!(matches!(
        e,
        StepError::Kinematics(KinematicsError::GimbalLock { .. })
    ));
}
