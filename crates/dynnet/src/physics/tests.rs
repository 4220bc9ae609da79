use super::*;
use crate::network::StepError;
extern crate std;
use std::vec::Vec;

/// A zak110-like model with 3 inputs (forces on surge, heave, yaw), a
/// centre of gravity below the origin and a 0.3-sample alignment.
fn coefficients(n_in: usize) -> Vec<f64> {
    let l = Layout::of(n_in);
    let mut p = std::vec![0.0; l.count()];
    p[..6].copy_from_slice(&[150.4, 205.6, 205.6, 16.2, 37.9, 37.9]);
    p[Layout::COUPLING..Layout::COUPLING + 3].copy_from_slice(&[0.0, 0.0, 5.5]);
    p[Layout::LINEAR..Layout::LINEAR + 6].copy_from_slice(&[24.9, 40.0, 242.0, 6.3, 26.8, 28.6]);
    p[Layout::QUADRATIC..Layout::QUADRATIC + 6]
        .copy_from_slice(&[250.4, 570.3, 605.0, 15.5, 67.1, 63.5]);
    p[Layout::RESTORING..Layout::RESTORING + 4].copy_from_slice(&[-21.5, 0.0, 0.0, 109.0]);
    for (j, dof) in [0usize, 2, 5].iter().enumerate().take(n_in) {
        p[Layout::GAIN + dof * n_in + j] = 1.0;
    }
    p[l.align()] = 0.3;
    p
}

fn model(n_in: usize) -> Physics<f64> {
    Physics::from_flat(n_in, 1, 0.1, &coefficients(n_in)).unwrap()
}

#[test]
fn bad_coefficients_are_refused_with_their_index() {
    let l = Layout::of(3);
    let good = coefficients(3);
    let with = |i: usize, v: f64| {
        let mut p = good.clone();
        p[i] = v;
        Physics::<f64>::from_flat(3, 1, 0.1, &p).unwrap_err()
    };
    assert_eq!(with(1, 0.0), PhysError::OutOfRange { index: 1 });
    assert_eq!(
        with(Layout::LINEAR + 2, -1.0),
        PhysError::OutOfRange { index: 11 }
    );
    assert_eq!(
        with(l.dead_band(), -0.1),
        PhysError::OutOfRange {
            index: l.dead_band()
        }
    );
    assert_eq!(
        with(l.align(), 1.5),
        PhysError::OutOfRange { index: l.align() }
    );
    assert_eq!(with(4, f64::NAN), PhysError::NonFinite { index: 4 });
    // m·z_g so large that M is not positive definite.
    assert_eq!(
        with(Layout::COUPLING + 2, 200.0),
        PhysError::NotPositiveDefinite
    );
    assert_eq!(
        Physics::<f64>::from_flat(3, 1, 0.1, &good[1..]).unwrap_err(),
        PhysError::ParamCount
    );
    assert_eq!(
        Physics::<f64>::from_flat(3, 0, 0.1, &good).unwrap_err(),
        PhysError::Substeps
    );
    assert_eq!(
        Physics::<f64>::from_flat(3, 1, -0.1, &good).unwrap_err(),
        PhysError::SampleTime
    );
    assert_eq!(
        Physics::<f64>::from_flat(7, 1, 0.1, &good).unwrap_err(),
        PhysError::InputCount
    );
}

#[test]
fn the_flat_vector_round_trips_and_the_parts_validate() {
    let m = model(3);
    let mut flat = [0.0; 64];
    let n = m.to_flat(&mut flat);
    assert_eq!(&flat[..n], &coefficients(3)[..]);
    let again = Physics::from_parts(m.parts());
    assert!(again.validate().is_ok());
    let mut parts = m.parts();
    parts.m_inv[0][0] *= 1.0 + 1e-12;
    assert!(Physics::from_parts(parts).validate().is_err());
    let mut parts = m.parts();
    parts.linear[0] = -1.0;
    assert!(Physics::from_parts(parts).validate().is_err());
}

#[test]
fn the_mass_inverse_is_the_inverse() {
    let m = model(3).parts();
    let full = mass_matrix(&m.mass, &m.coupling);
    for i in 0..6 {
        for j in 0..6 {
            let s: f64 = (0..6).map(|k| full[i][k] * m.m_inv[k][j]).sum();
            assert!((s - (i == j) as u8 as f64).abs() < 1e-12, "{i} {j} {s}");
        }
    }
}

#[test]
fn the_input_map_has_its_dead_band_quadratic_term_bias_and_alignment() {
    let l = Layout::of(1);
    let mut p = coefficients(1);
    p[Layout::GAIN] = 10.0; // input → surge
    p[Layout::GAIN + 5] = -2.0; // and a cross-coupling into yaw
    p[l.quad()] = 0.5;
    p[l.dead_band()] = 0.1;
    p[l.bias() + 3] = 0.7;
    p[l.align()] = 0.25;
    let m = Physics::<f64>::from_flat(1, 1, 0.1, &p).unwrap();
    let c = 0.6f64;
    let z = c - 0.1 * c / (c * c + 0.01).sqrt();
    let s = z + 0.5 * z * z.abs();
    let f = m.force(&[c]).unwrap();
    assert!((f[0] - 10.0 * s).abs() < 1e-12);
    assert!((f[5] + 2.0 * s).abs() < 1e-12);
    assert_eq!(f[3], 0.7);
    assert_eq!(f[1], 0.0);
    // The dead band: a small command gives almost no force.
    assert!(m.force(&[0.01]).unwrap()[0].abs() < 0.01 * 10.0 * 0.01);
    let prev = m.force(&[0.0]).unwrap();
    let a = m.applied(&f, &prev);
    assert!((a[0] - 0.75 * f[0] - 0.25 * prev[0]).abs() < 1e-12);
    assert_eq!(m.force(&[f64::NAN]), Err(StepError::NonFiniteInput));
    assert_eq!(m.force(&[1.0, 2.0]), Err(StepError::Shape));
}

#[test]
fn without_input_the_energy_only_falls_and_extreme_input_stays_bounded() {
    // Passive: kinetic plus restoring energy falls at zero force, from any
    // start; a full force for 30 minutes stays bounded.
    // Neutrally buoyant (W − B does work on the depth, which has no
    // state here).
    let mut c = coefficients(3);
    c[Layout::RESTORING] = 0.0;
    let m = Physics::from_flat(3, 1, 0.1, &c).unwrap();
    let p = m.parts();
    let full = mass_matrix(&p.mass, &p.coupling);
    let energy = |x: &[f64; 8]| {
        let nu = &x[..6];
        let kin: f64 = (0..6)
            .map(|i| (0..6).map(|j| nu[i] * full[i][j] * nu[j]).sum::<f64>())
            .sum::<f64>()
            * 0.5;
        // The potential of the restoring moment z_m.
        kin + p.restoring[3] * (1.0 - x[6].cos() * x[7].cos())
    };
    let mut s = m
        .start(&[1.0, -0.5, 0.3, 0.4, -0.2, 0.6, 0.5, -0.3], &[0.0; 3])
        .unwrap();
    let mut y = [0.0; 6];
    let mut last = energy(&s.x);
    for _ in 0..600 {
        m.step_state(&mut s, &[0.0; 3], &mut y).unwrap();
        let e = energy(&s.x);
        assert!(e <= last + 1e-6 * last.max(1.0), "{e} > {last}");
        last = e;
    }
    assert!(last < 0.01, "{last}");
    let m32 = Physics::<f32>::from_flat(
        3,
        1,
        0.1,
        &coefficients(3)
            .iter()
            .map(|v| *v as f32)
            .collect::<Vec<_>>(),
    )
    .unwrap();
    let mut s = m32.start(&[0.0; 8], &[0.0; 3]).unwrap();
    let mut y = [0.0f32; 6];
    for k in 0..18_000 {
        let u = if (k / 300) % 2 == 0 { 1e4 } else { -1e4 };
        m32.step_state(&mut s, &[u, -u, u], &mut y).unwrap();
        // The terminal speeds of 10⁴ N and N·m against the quadratic
        // damping (yaw: √(10⁴/63.5) = 12.5 rad/s), and the roll wrapped.
        assert!(s.x[..6].iter().all(|v| v.abs() < 20.0), "{:?}", s.x);
        assert!(s.x[6].abs() <= core::f32::consts::PI && s.x[7].is_finite(), "{:?}", s.x);
    }
}

#[test]
fn f32_follows_f64_and_a_pair_has_the_bits_of_two_steps() {
    let m64 = model(3);
    let c32: Vec<f32> = coefficients(3).iter().map(|v| *v as f32).collect();
    let m32 = Physics::<f32>::from_flat(3, 2, 0.1, &c32).unwrap();
    let m64 = Physics::from_flat(3, 2, 0.1, &coefficients(3)).unwrap_or(m64);
    let mut a = m64.start(&[0.0; 8], &[0.0; 3]).unwrap();
    let mut b = m32.start(&[0.0; 8], &[0.0; 3]).unwrap();
    let (mut ya, mut yb) = ([0.0; 6], [0.0f32; 6]);
    let mut open = [0.2f32, 0.0, 0.0, 0.0, 0.0, 0.0, 0.1, 0.0];
    let mut fused = b.x;
    let mut prev = b.prev;
    for k in 0..3000 {
        let t = k as f64 * 0.1;
        let u = [
            460.0 * (0.05 * t).sin(),
            300.0 * (0.11 * t).cos(),
            120.0 * (0.03 * t).sin(),
        ];
        let uf = u.map(|v| v as f32);
        m64.step_state(&mut a, &u, &mut ya).unwrap();
        let mut yo = [0.0f32; 6];
        let mut yf = [0.0f32; 6];
        let (mut o1, mut p1) = (open, prev);
        let mut s1 = PhysState { x: o1, prev: p1 };
        m32.step_state(&mut s1, &uf, &mut yo).unwrap();
        m32.step_pair(&mut fused, &mut open, &mut prev, &uf, &mut yf, &mut yb)
            .unwrap();
        (o1, p1) = (s1.x, s1.prev);
        assert_eq!(o1.map(f32::to_bits), open.map(f32::to_bits));
        assert_eq!(p1.map(f32::to_bits), prev.map(f32::to_bits));
        m32.step_state(&mut b, &uf, &mut yb).unwrap();
        for i in 0..6 {
            assert!(
                (ya[i] - yb[i] as f64).abs() < 1e-3,
                "{k} {i}: {} {}",
                ya[i],
                yb[i]
            );
        }
        assert_eq!(b.x.map(f32::to_bits), fused.map(f32::to_bits));
    }
    assert!(a.x[0] > 0.5, "moving: {:?}", a.x);
}

#[test]
fn a_nearly_level_pitch_of_ninety_degrees_stays_finite() {
    let m = model(3);
    let mut s = m
        .start(
            &[
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                0.5,
                0.0,
                core::f64::consts::FRAC_PI_2,
            ],
            &[0.0; 3],
        )
        .unwrap();
    let mut y = [0.0; 6];
    for _ in 0..100 {
        let _ = m.step_state(&mut s, &[0.0; 3], &mut y);
        assert!(s.x.iter().all(|v| v.is_finite()));
    }
    assert_eq!(
        m.start(&[f64::NAN; 8], &[0.0; 3]).unwrap_err(),
        StepError::NonFiniteInput
    );
}
