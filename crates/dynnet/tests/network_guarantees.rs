//! What the network promises for any parameters and input: stable and
//! bounded, rest a fixed point, non-finite input rejected, f32 agreeing
//! with f64, shapes over capacity refused, weights from parts validated
//! like the loader's, exact-shape kernels with the general step's bits.

mod common;
use common::*;
use dynnet::filter::{stable_pair, stable_single};
use dynnet::{
    Activation, HostNetwork, LayerShape, NetError, Network, RefNetwork, StepError, POLE_RADIUS,
};

type Net64 = HostNetwork<f64>;

fn max_pole_radius(a1: f64, a2: f64) -> f64 {
    let disc = a1 * a1 - 4.0 * a2;
    if disc >= 0.0 {
        let s = disc.sqrt();
        ((-a1 + s) / 2.0).abs().max(((-a1 - s) / 2.0).abs())
    } else {
        a2.sqrt()
    }
}

#[test]
fn rest_is_a_fixed_point_for_constant_input() {
    let mut rng = Lcg(5);
    let shapes = reference_shape();
    let p = random_params(&mut rng, 3, &shapes, 1.5, true);
    let mut net = Net64::from_flat(3, &shapes, &p).unwrap();
    let x = [100.0, -30.0, 12.0];
    let mut y0 = [0.0; 6];
    net.reset_to_rest(&x, &mut y0).unwrap();
    for _ in 0..50 {
        let mut y = [0.0; 6];
        net.step(&x, &mut y).unwrap();
        for i in 0..6 {
            assert!((y[i] - y0[i]).abs() < 1e-9);
        }
    }
}

#[test]
fn non_finite_inputs_are_rejected_without_touching_state() {
    let mut rng = Lcg(9);
    let shapes = reference_shape();
    let p = random_params(&mut rng, 3, &shapes, 1.0, true);
    let mut a =
        RefNetwork::<f32>::from_flat(3, &shapes, &p.iter().map(|v| *v as f32).collect::<Vec<_>>())
            .unwrap();
    let mut b = a.clone();
    let mut ya = [0.0f32; 6];
    let mut yb = [0.0f32; 6];
    for k in 0..300 {
        let x = [(k as f32 * 0.1).sin() * 100.0, 0.0, 20.0];
        a.step(&x, &mut ya).unwrap();
        if k % 7 == 3 {
            let prev = yb;
            for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
                assert_eq!(
                    b.step(&[bad, 0.0, 1.0], &mut yb),
                    Err(StepError::NonFiniteInput)
                );
                assert_eq!(yb, prev, "holds the last output");
            }
        }
        b.step(&x, &mut yb).unwrap();
        assert_eq!(ya, yb, "rejected samples leave no trace");
    }
    // Absurd but finite inputs are clamped: outputs stay finite.
    for _ in 0..1000 {
        a.step(&[3e38, -3e38, 1e30], &mut ya).unwrap();
        assert!(ya.iter().all(|v| v.is_finite()));
    }
    assert_eq!(a.step(&[1.0, 2.0], &mut ya), Err(StepError::Shape));
}

#[test]
fn random_parameters_even_huge_give_stable_bounded_networks() {
    let mut rng = Lcg(77);
    let shapes = [
        LayerShape {
            width: 6,
            order: 3,
            activation: Activation::Tanh,
        },
        LayerShape {
            width: 3,
            order: 4,
            activation: Activation::Linear,
        },
    ];
    for trial in 0..20 {
        let raw = [1.0, 10.0, 1e3, 1e6][trial % 4];
        let p = random_params(&mut rng, 3, &shapes, raw, true);
        // Every filter's poles strictly inside the unit circle.
        let net = Net64::from_flat(3, &shapes, &p).unwrap();
        for (l, s) in shapes.iter().enumerate() {
            for j in 0..s.width as usize {
                for sec in net.sections(l, j) {
                    let r = max_pole_radius(sec.a[0], sec.a[1]);
                    assert!(r <= POLE_RADIUS + 1e-9, "radius {r}");
                }
            }
        }
        // Extreme raw values directly.
        for &v in &[-1e6, 1e6, 0.0] {
            let (a, _) = stable_pair(v, -v);
            assert!(max_pole_radius(a[0], a[1]) < 1.0);
            let (a1, _) = stable_single(v);
            assert!(a1.abs() < 1.0);
        }
        // BIBO bound: hidden tanh outputs are within ±1; the linear output
        // layer's |φ| ≤ Σ|w| + |c|, |γ| ≤ ‖h‖₁·max|φ| with ‖h‖₁ of the
        // cascade ≤ Π of the sections' impulse-response l1 norms.
        let n_out = 3;
        let k0 = 2 * 3 + 2 * n_out + (6 * 3 + 2 * 6 + 5 * 6 * 2);
        let mut bound = [0.0f64; 3];
        for j in 0..n_out {
            let w = &p[k0 + j * 6..k0 + (j + 1) * 6];
            let c = p[k0 + 18 + j];
            let g = p[k0 + 18 + 3 + j];
            let mut h1 = 1.0;
            for sec in net.sections(1, j) {
                let mut st = dynnet::SectionState::default();
                let mut sum = 0.0;
                for k in 0..200_000 {
                    sum += sec.step(&mut st, if k == 0 { 1.0 } else { 0.0 }).abs();
                }
                h1 *= sum;
            }
            let phi = w.iter().map(|v| v.abs()).sum::<f64>() + c.abs();
            let (mean, sd) = (p[6 + j], p[6 + n_out + j]);
            bound[j] = mean.abs() + sd * g.abs() * h1 * phi * (1.0 + 1e-9);
        }
        let mut net = net;
        let mut y = [0.0; 3];
        let input = operator_input(&mut rng, 100_000, [200.0, 100.0, 50.0]);
        for x in &input {
            net.step(x, &mut y).unwrap();
            for j in 0..n_out {
                assert!(
                    y[j].is_finite() && y[j].abs() <= bound[j],
                    "|y{j}| = {} > bound {}",
                    y[j],
                    bound[j]
                );
            }
        }
    }
}

#[test]
fn f32_agrees_with_f64_on_the_reference_network() {
    let shapes = reference_shape();
    let mut rng = Lcg(2024);
    let p = random_params(&mut rng, 3, &shapes, 2.0, true);
    let p32: Vec<f32> = p.iter().map(|v| *v as f32).collect();
    // Both run the f32-rounded parameters, so the difference is arithmetic.
    let p64: Vec<f64> = p32.iter().map(|v| *v as f64).collect();
    let mut n32 = RefNetwork::<f32>::from_flat(3, &shapes, &p32).unwrap();
    let mut n64 = RefNetwork::<f64>::from_flat(3, &shapes, &p64).unwrap();
    let input = operator_input(&mut rng, 10_000, [460.0, 300.0, 120.0]);
    let mut y32 = [0.0f32; 6];
    let mut y64 = [0.0f64; 6];
    n32.reset_to_rest(&[0.0; 3], &mut y32).unwrap();
    n64.reset_to_rest(&[0.0; 3], &mut y64).unwrap();
    let mut lo = [f64::MAX; 6];
    let mut hi = [f64::MIN; 6];
    let mut worst = [0.0f64; 6];
    for x in &input {
        let x32 = [x[0] as f32, x[1] as f32, x[2] as f32];
        n32.step(&x32, &mut y32).unwrap();
        n64.step(x, &mut y64).unwrap();
        for i in 0..6 {
            lo[i] = lo[i].min(y64[i]);
            hi[i] = hi[i].max(y64[i]);
            worst[i] = worst[i].max((y32[i] as f64 - y64[i]).abs());
        }
    }
    for i in 0..6 {
        let range = hi[i] - lo[i];
        assert!(range > 1e-3, "output {i} should move");
        assert!(
            worst[i] <= 1e-4 * range,
            "output {i}: {} of range {range}",
            worst[i] / range
        );
    }
}

#[test]
fn shapes_over_capacity_are_errors() {
    let p = vec![0.0; 10];
    let wide = [LayerShape {
        width: 17,
        order: 2,
        activation: Activation::Tanh,
    }];
    assert!(matches!(
        RefNetwork::<f32>::check_shape(3, &wide),
        Err(dynnet::NetError::LayerWidth { got: 17, .. })
    ));
    let deep = [LayerShape {
        width: 2,
        order: 3,
        activation: Activation::Tanh,
    }];
    assert!(matches!(
        RefNetwork::<f32>::check_shape(3, &deep),
        Err(dynnet::NetError::FilterOrder { got: 3, .. })
    ));
    assert!(matches!(
        Network::<f32, 2, 16, 160, 1>::from_flat(3, &[], &p),
        Err(dynnet::NetError::LayerCount { .. })
    ));
}

/// Weights rebuilt from their parts (what the MCU's build script does)
/// are the loaded ones; `validate` makes the loader's checks on them.
#[test]
fn weights_from_parts_validate_like_the_loader() {
    let bytes = include_bytes!("fixtures/reference.rvnt");
    let net: dynnet::RefNetwork<f32> = dynnet::load(bytes).unwrap().network;
    let w = net.weights();
    let rebuilt = dynnet::NetWeights::from_parts(w.parts()).unwrap();
    assert_eq!(rebuilt.validate(), Ok(()));
    let mut a = vec![0.0f32; w.param_count()];
    w.to_flat(&mut a).unwrap();
    assert_eq!(a, rebuilt.flat().collect::<Vec<_>>());
    let mut p = w.parts();
    p.bias[1][2] = 1e7;
    let far = dynnet::NetWeights::from_parts(p).unwrap();
    assert!(matches!(far.validate(), Err(NetError::OutOfRange { .. })));
    let mut p = w.parts();
    p.in_inv_std[0] *= 1.5;
    let odd = dynnet::NetWeights::from_parts(p).unwrap();
    assert_eq!(odd.validate(), Err(NetError::BadScale { index: 3 }));
    let mut p = w.parts();
    p.shapes[0].width = 17;
    assert!(matches!(
        dynnet::NetWeights::from_parts(p),
        Err(NetError::LayerWidth { .. })
    ));
}

/// The exact-shape kernels compute the general step's bits; another
/// shape is an error, not a wrong answer.
#[test]
fn exact_shape_kernels_match_the_general_step_bit_for_bit() {
    let net: RefNetwork<f32> = dynnet::load(include_bytes!("fixtures/reference.rvnt"))
        .unwrap()
        .network;
    let w = net.weights();
    assert!(w.is_shape(3, &[16, 6]) && !w.is_shape(3, &[16, 5]));
    let (mut a, mut b) = (w.zero_state(), w.zero_state());
    let (mut ya, mut yb) = ([0.0f32; 6], [0.0f32; 6]);
    let mut rng = Lcg(11);
    for _ in 0..2000 {
        let x = [
            460.0 * (2.0 * rng.uniform() - 1.0) as f32,
            300.0 * (2.0 * rng.uniform() - 1.0) as f32,
            120.0 * (2.0 * rng.uniform() - 1.0) as f32,
        ];
        w.step(&mut a, &x, &mut ya).unwrap();
        w.step_exact::<3, 16, 6>(&mut b, &x, &mut yb).unwrap();
        assert_eq!(ya.map(f32::to_bits), yb.map(f32::to_bits));
    }
    assert_eq!(
        w.step_exact::<3, 8, 6>(&mut b, &[0.0; 3], &mut yb),
        Err(StepError::Shape)
    );
    let ss: dynnet::McuStateSpace<f32> = dynnet::load_state_space(include_bytes!(
        "../../../firmware-sim/models/zak110_ss.rvnt"
    ))
    .unwrap()
    .model;
    let dims = [8, 3, 32, 0];
    assert!(ss.is_shape(dims));
    let (mut xa, mut xb) = ([0.0f32; 10], [0.0f32; 10]);
    for _ in 0..2000 {
        let u = [
            460.0 * (2.0 * rng.uniform() - 1.0) as f32,
            300.0 * (2.0 * rng.uniform() - 1.0) as f32,
            120.0 * (2.0 * rng.uniform() - 1.0) as f32,
        ];
        ss.step_state(&mut xa, &u, &mut ya).unwrap();
        ss.step_state_exact::<8, 3, 32, 0>(&mut xb, &u, &mut yb)
            .unwrap();
        assert_eq!(xa.map(f32::to_bits), xb.map(f32::to_bits));
    }
    assert_eq!(
        ss.step_state_exact::<9, 3, 32, 0>(&mut xb, &[0.0; 3], &mut yb),
        Err(StepError::Shape)
    );
    // Two states in one pass (general and exact kernels): each the bits
    // of its own single step, from different states, one of them
    // corrupted now and then (sanitised as a single step sanitises it).
    let (mut s1, mut s2) = ([0.0f32; 10], [0.0f32; 10]);
    let (mut p1, mut p2, mut q1, mut q2) = (s1, s2, s1, s2);
    let mut yy = [[0.0f32; 6]; 6];
    for k in 0..2000 {
        let u = [
            460.0 * (2.0 * rng.uniform() - 1.0) as f32,
            300.0 * (2.0 * rng.uniform() - 1.0) as f32,
            120.0 * (2.0 * rng.uniform() - 1.0) as f32,
        ];
        if k % 50 == 7 {
            s2[0] += 0.3;
            s2[1] = if k % 100 == 7 { f32::NAN } else { 1e30 };
            (p2, q2) = (s2, s2);
        }
        let [ya1, ya2, yb1, yb2, yc1, yc2] = &mut yy;
        ss.step_state(&mut s1, &u, ya1).unwrap();
        ss.step_state(&mut s2, &u, ya2).unwrap();
        ss.step_pair(&mut p1, &mut p2, &u, yb1, yb2).unwrap();
        ss.step_pair_exact::<8, 3, 32, 0>(&mut q1, &mut q2, &u, yc1, yc2)
            .unwrap();
        for (a, b) in [(s1, p1), (s2, p2), (s1, q1), (s2, q2)] {
            assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits), "step {k}");
        }
        assert_eq!(yy[0].map(f32::to_bits), yy[2].map(f32::to_bits));
        assert_eq!(yy[1].map(f32::to_bits), yy[5].map(f32::to_bits));
    }
    let [ya, yb, ..] = &mut yy;
    assert_eq!(
        ss.step_pair_exact::<9, 3, 32, 0>(&mut q1, &mut q2, &[0.0; 3], ya, yb),
        Err(StepError::Shape)
    );
    assert_eq!(
        ss.step_pair(&mut q1, &mut q2, &[f32::NAN, 0.0, 0.0], ya, yb),
        Err(StepError::NonFiniteInput)
    );
}
