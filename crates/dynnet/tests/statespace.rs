//! The state-space model kind: step semantics, f32 vs f64, boundedness,
//! model file round trip and rejections.

mod common;
use common::*;
use dynnet::model::write::{state_space_to_bytes, to_bytes, ModelInfo};
use dynnet::{load, load_state_space, LoadError, NetError, StateSpace, StateSpaceShape, StepError};

const NX: usize = 8;
const NU: usize = 3;
const H: usize = 24;

/// A "trained-like" model: each state feeds back on itself through its own
/// hidden neuron with a negative gain (a contraction), plus small random
/// couplings and input gains.
fn params(rng: &mut Lcg, h: usize) -> Vec<f64> {
    let (nx, nu) = (NX, NU);
    let mut p = vec![];
    for _ in 0..nx {
        p.push(0.1 * rng.sym());
    }
    for _ in 0..nx {
        p.push(0.2 + 0.3 * rng.uniform());
    }
    p.extend([0.0, 0.0, 0.0]);
    p.extend([200.0, 150.0, 60.0]);
    for _ in 0..nx {
        p.push(2.0 + rng.uniform()); // S
    }
    for j in 0..h {
        for i in 0..nx {
            p.push(if i == j { 1.0 } else { 0.05 * rng.sym() });
        }
        for _ in 0..nu {
            p.push(0.5 * rng.sym());
        }
    }
    for _ in 0..h {
        p.push(0.05 * rng.sym());
    }
    for i in 0..nx {
        for j in 0..h {
            p.push(if i == j { -1.0 } else { 0.1 * rng.sym() });
        }
    }
    for _ in 0..nx {
        p.push(0.01 * rng.sym());
    }
    assert_eq!(p.len(), sh(nx, nu, h, 0, 6).param_count());
    p
}

/// A state-space shape.
fn sh(nx: usize, nu: usize, h: usize, h2: usize, n_out: usize) -> StateSpaceShape {
    StateSpaceShape {
        nx,
        nu,
        h,
        h2,
        n_out,
        activation: dynnet::Activation::Tanh,
        linear: false,
    }
}

/// Names for a model of `NX` states, the six velocities first.
fn info() -> ModelInfo {
    ModelInfo {
        states: ["u", "v", "w", "p", "q", "r", "phi", "theta"][..NX]
            .iter()
            .map(|s| s.to_string())
            .collect(),
        ..model_info("{}")
    }
}

#[test]
fn one_step_by_hand() {
    // nx = 1, nu = 1, h = 1: x' = x + dt·S·(w2·tanh(w1x·x̂ + w1u·û + b1) + b2)
    let p = [0.5, 2.0, 1.0, 4.0, 3.0, 0.7, -0.4, 0.1, 1.5, -0.2];
    let mut m = StateSpace::<f64, 2, 2, 2>::from_flat(sh(1, 1, 1, 0, 1), 0.1, &p).unwrap();
    m.set_state(&[1.5]).unwrap();
    let mut y = [0.0];
    m.step(&[5.0], &mut y).unwrap();
    assert_eq!(y[0], 1.5, "y(k) is x(k)");
    let (xn, un): (f64, f64) = ((1.5 - 0.5) / 2.0, (5.0 - 1.0) / 4.0);
    let want = 1.5 + 0.1 * 3.0 * (1.5 * (0.7 * xn - 0.4 * un + 0.1).tanh() - 0.2);
    assert!(
        (m.state()[0] - want).abs() < 1e-15,
        "{} vs {want}",
        m.state()[0]
    );
}

#[test]
fn f32_agrees_with_f64_and_non_finite_inputs_are_rejected() {
    let mut rng = Lcg(11);
    let p = params(&mut rng, H);
    let p32: Vec<f32> = p.iter().map(|v| *v as f32).collect();
    let p64: Vec<f64> = p32.iter().map(|v| *v as f64).collect();
    let mut a = StateSpace::<f32, NX, NU, H>::from_flat(sh(NX, NU, H, 0, 6), 0.1, &p32).unwrap();
    let mut b = StateSpace::<f64, NX, NU, H>::from_flat(sh(NX, NU, H, 0, 6), 0.1, &p64).unwrap();
    let input = operator_input(&mut rng, 10_000, [460.0, 300.0, 120.0]);
    let mut y32 = [0.0f32; 6];
    let r = f32_vs_f64(&mut a, &mut b, &input, |k, a| {
        if k % 997 == 5 {
            let before = a.state().to_vec();
            assert_eq!(
                a.step(&[f32::NAN, 0.0, 0.0], &mut y32),
                Err(StepError::NonFiniteInput)
            );
            assert_eq!(a.state(), &before[..], "a rejected sample leaves the state");
        }
    });
    for (i, (range, worst)) in r.iter().enumerate() {
        assert!(*range > 1e-3, "state {i} should move");
        assert!(
            *worst <= 1e-4 * range,
            "state {i}: {} of range",
            worst / range
        );
    }
}

/// Runs the two models side by side over `input` (`before(k, f32 model)`
/// runs before step k); per output, the f64 run's range and the largest
/// |f32 − f64|.
fn f32_vs_f64<const X: usize, const U: usize, const H: usize, const H2: usize>(
    a: &mut StateSpace<f32, X, U, H, H2>,
    b: &mut StateSpace<f64, X, U, H, H2>,
    input: &[[f64; 3]],
    mut before: impl FnMut(usize, &mut StateSpace<f32, X, U, H, H2>),
) -> [(f64, f64); 6] {
    let (mut y32, mut y64) = ([0.0f32; 6], [0.0f64; 6]);
    let (mut lo, mut hi, mut worst) = ([f64::MAX; 6], [f64::MIN; 6], [0.0f64; 6]);
    for (k, x) in input.iter().enumerate() {
        before(k, a);
        a.step(&[x[0] as f32, x[1] as f32, x[2] as f32], &mut y32)
            .unwrap();
        b.step(x, &mut y64).unwrap();
        for i in 0..6 {
            lo[i] = lo[i].min(y64[i]);
            hi[i] = hi[i].max(y64[i]);
            worst[i] = worst[i].max((y32[i] as f64 - y64[i]).abs());
        }
    }
    core::array::from_fn(|i| (hi[i] - lo[i], worst[i]))
}

#[test]
fn any_loadable_model_stays_bounded() {
    let mut rng = Lcg(3);
    for _ in 0..10 {
        let p: Vec<f64> = params(&mut rng, 8)
            .iter()
            .enumerate()
            .map(|(i, v)| {
                if i >= 3 * NX + 2 * NU {
                    1e6 * rng.sym()
                } else {
                    *v
                }
            })
            .collect();
        let mut m = StateSpace::<f64, NX, NU, 8>::from_flat(sh(NX, NU, 8, 0, 6), 0.1, &p).unwrap();
        let mut y = [0.0; 6];
        for k in 0..100_000 {
            let s = if k % 200 < 100 { 1.0 } else { -1.0 };
            m.step(&[460.0 * s, 300.0, -120.0 * s], &mut y).unwrap();
        }
        assert!(m
            .state()
            .iter()
            .all(|v| v.is_finite() && v.abs() <= 1.0 + 100.0 * 0.5));
    }
}

#[test]
fn set_velocities_keeps_the_attitude_states() {
    let mut rng = Lcg(5);
    let p = params(&mut rng, H);
    let mut m = StateSpace::<f64, NX, NU, H>::from_flat(sh(NX, NU, H, 0, 6), 0.1, &p).unwrap();
    m.set_state(&[0.1, 0.2, 0.3, 0.0, 0.0, 0.1, 0.05, -0.02])
        .unwrap();
    m.set_velocities(&[1.0, 0.0, 0.5, 0.0, 0.0, 0.2]).unwrap();
    assert_eq!(m.state(), &[1.0, 0.0, 0.5, 0.0, 0.0, 0.2, 0.05, -0.02]);
    assert_eq!(m.set_state(&[f64::NAN; 8]), Err(StepError::NonFiniteInput));
    m.set_states(6, &[0.1, 0.2]).unwrap();
    assert_eq!(&m.state()[5..], &[0.2, 0.1, 0.2]);
    assert_eq!(m.set_states(7, &[0.0, 0.0]), Err(StepError::Shape));
    assert_eq!(m.state()[0], 1.0);
}

#[test]
fn two_hidden_layers_one_step_by_hand() {
    // nx = nu = 1, h = 2, h2 = 1:
    // z1 = tanh(W1·[x̂; û] + b1), z2 = tanh(W12·z1 + b12), x' = x + dt·S·(w2·z2 + b2)
    let p = [
        0.5, 2.0, 1.0, 4.0, 3.0, // μx σx μu σu S
        0.7, -0.4, 0.3, 0.9, // W1 (2 rows of [x̂ û])
        0.1, -0.2, // b1
        1.1, -0.6, // W12 (1 row of 2)
        0.05, // b12
        1.5,  // W2
        -0.2, // b2
    ];
    assert_eq!(p.len(), sh(1, 1, 2, 1, 1).param_count());
    let mut m = StateSpace::<f64, 2, 2, 2, 2>::from_flat(sh(1, 1, 2, 1, 1), 0.1, &p).unwrap();
    assert_eq!(m.shape().h2, 1);
    m.set_state(&[1.5]).unwrap();
    let mut y = [0.0];
    m.step(&[5.0], &mut y).unwrap();
    let (xn, un): (f64, f64) = ((1.5 - 0.5) / 2.0, (5.0 - 1.0) / 4.0);
    let z1 = [
        (0.7 * xn - 0.4 * un + 0.1).tanh(),
        (0.3 * xn + 0.9 * un - 0.2).tanh(),
    ];
    let z2 = (1.1 * z1[0] - 0.6 * z1[1] + 0.05).tanh();
    let want = 1.5 + 0.1 * 3.0 * (1.5 * z2 - 0.2);
    assert!(
        (m.state()[0] - want).abs() < 1e-15,
        "{} vs {want}",
        m.state()[0]
    );
    // The file round trip keeps the second layer; a loader without room
    // for it says so.
    let one = ModelInfo {
        states: vec!["u".into()],
        ..ModelInfo::named(0.1, &["tau_x"], &["u"])
    };
    let bytes = state_space_to_bytes(sh(1, 1, 2, 1, 1), &p, &one).unwrap();
    let back = load_state_space::<2, 2, 2, 2>(&bytes).unwrap().model;
    assert_eq!(back.shape().h2, 1);
    let mut flat = vec![0.0f32; p.len()];
    assert_eq!(back.to_flat(&mut flat), Some(p.len()));
    assert!(flat
        .iter()
        .zip(&p)
        .all(|(a, b)| a.to_bits() == (*b as f32).to_bits()));
    assert!(matches!(
        load_state_space::<2, 2, 2, 0>(&bytes)
            .map(|_| ())
            .unwrap_err(),
        LoadError::Network(NetError::LayerWidth {
            got: 1,
            capacity: 0,
            ..
        })
    ));
    // A truncated parameter block is rejected, not read past.
    let short = state_space_to_bytes(sh(1, 1, 2, 1, 1), &p[..p.len() - 1], &one).unwrap();
    assert_eq!(
        load_state_space::<2, 2, 2, 2>(&short)
            .map(|_| ())
            .unwrap_err(),
        LoadError::ParamBytes
    );
}

#[test]
fn model_file_round_trip_and_rejections() {
    let mut rng = Lcg(7);
    let p = params(&mut rng, H);
    let bytes = state_space_to_bytes(sh(NX, NU, H, 0, 6), &p, &info()).unwrap();
    let m = load_state_space::<NX, NU, H, 0>(&bytes).unwrap();
    assert_eq!(m.model.shape(), sh(NX, NU, H, 0, 6));
    assert_eq!(m.meta.states.len(), NX);
    let mut flat = vec![0.0f32; p.len()];
    assert_eq!(m.model.to_flat(&mut flat), Some(p.len()));
    for (a, b) in flat.iter().zip(&p) {
        assert_eq!(a.to_bits(), (*b as f32).to_bits());
    }
    let again = state_space_to_bytes(
        sh(NX, NU, H, 0, 6),
        &flat.iter().map(|v| *v as f64).collect::<Vec<_>>(),
        &info(),
    )
    .unwrap();
    assert_eq!(again, bytes);
    // The other loader refuses it by kind, and vice versa.
    assert_eq!(
        load::<2, 16, 160, 1>(&bytes).map(|_| ()).unwrap_err(),
        LoadError::WrongKind {
            found: 1,
            expected: 0
        }
    );
    let ff = to_bytes(
        3,
        &reference_shape(),
        &random_params(&mut rng, 3, &reference_shape(), 1.0, true),
        &model_info("{}"),
    )
    .unwrap();
    assert_eq!(
        load_state_space::<NX, NU, H, 0>(&ff)
            .map(|_| ())
            .unwrap_err(),
        LoadError::WrongKind {
            found: 0,
            expected: 1
        }
    );
    // Corruption, capacity, NaN.
    let mut b = bytes.clone();
    b[bytes.len() / 2] ^= 4;
    assert_eq!(
        load_state_space::<NX, NU, H, 0>(&b)
            .map(|_| ())
            .unwrap_err(),
        LoadError::BadCrc
    );
    assert!(matches!(
        load_state_space::<NX, NU, 16, 0>(&bytes)
            .map(|_| ())
            .unwrap_err(),
        LoadError::Network(NetError::LayerWidth {
            got: 24,
            capacity: 16,
            ..
        })
    ));
    let mut pn = p.clone();
    pn[40] = f64::NAN;
    assert_eq!(
        load_state_space::<NX, NU, H, 0>(
            &state_space_to_bytes(sh(NX, NU, H, 0, 6), &pn, &info()).unwrap()
        )
        .map(|_| ())
        .unwrap_err(),
        LoadError::Network(NetError::NonFinite { index: 40 })
    );
}

/// The state-space model `rovnet demo` trains on zak110 (the firmware's
/// fixture; a test in host-tools checks it is exactly the demo's).
const TRAINED: &[u8] = include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt");

fn trained_f64(m: &StateSpace<f32, 9, 4, 32, 32>) -> StateSpace<f64, 9, 4, 32, 32> {
    let mut flat = vec![0.0f32; m.param_count()];
    m.to_flat(&mut flat).unwrap();
    let p: Vec<f64> = flat.iter().map(|v| *v as f64).collect();
    StateSpace::from_flat(m.shape(), m.dt() as f64, &p).unwrap()
}

#[test]
fn trained_model_f32_agrees_with_f64_over_10000_steps() {
    let mut a = load_state_space::<9, 4, 32, 32>(TRAINED).unwrap().model;
    let mut b = trained_f64(&a);
    // The demo trains it with the fast rational tanh (what the MCU flies)
    // and the linear part of the class that is stable by construction.
    let shape = StateSpaceShape {
        activation: dynnet::Activation::FastTanh,
        linear: true,
        ..sh(8, 3, 32, 0, 6)
    };
    assert_eq!(a.shape(), shape);
    a.set_state(&[0.0; 8]).unwrap();
    b.set_state(&[0.0; 8]).unwrap();
    let mut rng = Lcg(21);
    let input = operator_input(&mut rng, 10_000, [460.0, 300.0, 120.0]);
    let r = f32_vs_f64(&mut a, &mut b, &input, |_, _| {});
    for (i, (range, worst)) in r.iter().enumerate() {
        println!(
            "output {i}: range {range:.4}, worst |f32 − f64| {worst:.2e} ({:.1e} of range)",
            worst / range
        );
        assert!(*range > 1e-2, "output {i} should move (range {range})");
        assert!(
            *worst <= 1e-4 * range,
            "output {i}: {} of range",
            worst / range
        );
    }
}

#[test]
fn trained_model_stays_bounded_for_30_minutes_at_zero_and_full_thrust() {
    let mut m = load_state_space::<9, 4, 32, 32>(TRAINED).unwrap().model;
    let tau_max = [460.0f32, 300.0, 120.0];
    // zak110 at full thrust: about 1.2 m/s surge; physically plausible
    // bounds with a wide margin (the runtime clamp is at μ ± 100σ, far out).
    let bound = [2.5f32, 2.5, 2.5, 2.0, 2.0, 2.0, 1.2, 1.2];
    for (case, sign) in [("zero", 0.0f32), ("full+", 1.0), ("full-", -1.0)] {
        m.set_state(&[0.0; 8]).unwrap();
        let u = tau_max.map(|t| t * sign);
        let mut y = [0.0f32; 6];
        let steps = 18_000; // 30 min at 10 Hz
        let mut tail_lo = [f32::MAX; 8];
        let mut tail_hi = [f32::MIN; 8];
        for k in 0..steps {
            m.step(&u, &mut y).unwrap();
            for (i, v) in m.state().iter().enumerate() {
                assert!(
                    v.is_finite() && v.abs() <= bound[i],
                    "{case}: state {i} = {v} at step {k}"
                );
                if k >= steps - 600 {
                    tail_lo[i] = tail_lo[i].min(*v);
                    tail_hi[i] = tail_hi[i].max(*v);
                }
            }
        }
        println!("{case}: final state {:?}", m.state());
        // It settles: the last minute moves little (no growing oscillation).
        for i in 0..8 {
            assert!(
                tail_hi[i] - tail_lo[i] <= 0.05 * bound[i],
                "{case}: state {i} still moves by {} in the last minute",
                tail_hi[i] - tail_lo[i]
            );
        }
    }
}

/// The fast rational tanh against libm's at every pre-activation the
/// trained model visits over 10,000 steps of operator-style input at the
/// training thrusts: the approximation error that the model flies with.
#[test]
fn trained_model_fast_tanh_is_within_1e_4_of_tanh_where_it_runs() {
    let m = load_state_space::<9, 4, 32, 32>(TRAINED).unwrap().model;
    let mut b = trained_f64(&m);
    let s = b.shape();
    let (nx, nu, h) = (s.nx, s.nu, s.h);
    let mut p = vec![0.0f64; b.param_count()];
    b.to_flat(&mut p).unwrap();
    // μ_x σ_x μ_u σ_u S, then W₁ (h rows of nx + nu), b₁.
    let (xm, xs) = (&p[..nx], &p[nx..2 * nx]);
    let (um, us) = (&p[2 * nx..2 * nx + nu], &p[2 * nx + nu..2 * nx + 2 * nu]);
    let w1 = &p[3 * nx + 2 * nu..3 * nx + 2 * nu + h * (nx + nu)];
    let b1 = &p[3 * nx + 2 * nu + h * (nx + nu)..][..h];
    b.set_state(&[0.0; 8]).unwrap();
    let mut rng = Lcg(7);
    let input = operator_input(&mut rng, 10_000, [460.0, 300.0, 120.0]);
    let (mut worst, mut widest) = (0.0f64, 0.0f64);
    let mut y = [0.0f64; 6];
    for u in &input {
        let x = b.state().to_vec();
        for j in 0..h {
            let row = &w1[j * (nx + nu)..(j + 1) * (nx + nu)];
            let mut a = b1[j];
            for q in 0..nx {
                a += row[q] * (x[q] - xm[q]) / xs[q];
            }
            for q in 0..nu {
                a += row[nx + q] * ((u[q] - um[q]) / us[q]).clamp(-1e3, 1e3);
            }
            widest = widest.max(a.abs());
            worst = worst.max((dynnet::fast_tanh(a) - a.tanh()).abs());
        }
        b.step(u, &mut y).unwrap();
    }
    println!("pre-activations within ±{widest:.2}; fast tanh − tanh ≤ {worst:.1e}");
    assert!(widest > 0.5, "the layer should be driven (|a| ≤ {widest})");
    assert!(worst <= 1e-4, "{worst:e}");
}
