//! The state-space objective's gradient against finite differences, its
//! segmented and AVX2 forms against the plain one, and the contraction the
//! parametrisation promises, for random parameters.

use super::*;
use rand::Rng;

/// Two sequences of a 3-state system with 2 inputs: a lag, a coupled
/// decay and a slow drift.
fn data(rng: &mut ChaCha8Rng) -> Vec<StateSequence> {
    (0..2)
        .map(|q| {
            let n = 90;
            let u: Vec<Vec<f64>> = (0..n)
                .map(|k| {
                    vec![
                        100.0 * ((k / 15 + q) % 3) as f64 - 100.0,
                        20.0 * rng.random_range(-1.0..1.0),
                    ]
                })
                .collect();
            let mut x = vec![vec![0.0, 0.0, 0.1]];
            for k in 1..n {
                let p = &x[k - 1];
                x.push(vec![
                    0.9 * p[0] + 0.001 * u[k - 1][0],
                    0.95 * p[1] + 0.3 * p[0] * p[2],
                    p[2] + 0.01 * p[0],
                ]);
            }
            StateSequence { u, x }
        })
        .collect()
}

fn spec(window: Window, act: dynnet::Activation, latent: usize, integ: &[usize]) -> Spec {
    Spec {
        hidden: 5,
        n_out: 2,
        latent,
        past: 4,
        rest: vec![0.0, 0.0, 0.1],
        integrating: integ.to_vec(),
        shared_scale: vec![],
        activation: act,
        schedule: vec![window],
    }
}

#[test]
fn gradient_matches_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let seqs = data(&mut rng);
    use dynnet::Activation::{FastTanh, Tanh};
    use Window::{Seconds, Whole};
    // (window, activation, latent states, integrating states)
    for (window, act, latent, integ) in [
        (Seconds(1.0), Tanh, 0, &[][..]),
        (Seconds(3.5), Tanh, 0, &[2][..]),
        (Whole, Tanh, 0, &[][..]),
        (Seconds(3.5), FastTanh, 0, &[][..]),
        (Whole, FastTanh, 1, &[2][..]),
        (Seconds(1.0), Tanh, 2, &[][..]),
        (Whole, Tanh, 2, &[2][..]),
    ] {
        let sp = spec(window, act, latent, integ);
        let pr = StateProblem::new(seqs.clone(), &sp, 0.1);
        let mut theta = pr.init(3);
        for t in theta.iter_mut() {
            *t += rng.random_range(-0.2..0.2);
        }
        assert_eq!(theta.len(), pr.n_params());
        if latent > 0 {
            // The encoder's weights are in θ and the latent states start
            // from them: the cost depends on them.
            let n = pr.encoder().unwrap().n_weights();
            assert_eq!(n, latent * 4 * (3 + 2));
            let mut t2 = theta.clone();
            let last = t2.len() - 1;
            t2[last] += 0.5;
            assert_ne!(pr.cost(&t2), pr.cost(&theta), "the encoder does nothing");
        }
        let (c, g) = pr.cost_grad(&theta);
        assert!(c.is_finite() && c > 0.0, "{c}");
        assert_eq!(
            c.to_bits(),
            pr.cost(&theta).to_bits(),
            "cost without gradient"
        );
        // The AVX2 kernel (where the CPU has it) and the plain one: the
        // same bits.
        let mut other = StateProblem::new(seqs.clone(), &sp, 0.1);
        other.set_wide(!pr.wide);
        let (c_other, g_other) = other.cost_grad(&theta);
        assert_eq!(c_other.to_bits(), c.to_bits(), "AVX2 vs plain cost");
        assert!(
            g_other
                .iter()
                .zip(&g)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "AVX2 vs plain gradient"
        );
        // Segmented back-propagation: the same bits for any segment.
        for seg in [1, 2, 7, 40] {
            let mut p2 = StateProblem::new(seqs.clone(), &sp, 0.1);
            p2.set_segment(seg);
            let (c2, g2) = p2.cost_grad(&theta);
            assert_eq!(c2.to_bits(), c.to_bits(), "segment {seg}: cost");
            assert!(
                g2.iter().zip(&g).all(|(a, b)| a.to_bits() == b.to_bits()),
                "segment {seg}: gradient"
            );
        }
        // Central differences on every parameter, relative to the larger
        // of the two and a thousandth of the gradient's norm.
        let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut worst: f64 = 0.0;
        for i in 0..theta.len() {
            // 1e-5: the truncation error (∝ h²) and the rounding (∝ 1/h)
            // both below 1e-6 of the gradient here.
            let hstep = 1e-5 * (1.0 + theta[i].abs());
            let mut tp = theta.clone();
            let mut tm = theta.clone();
            tp[i] += hstep;
            tm[i] -= hstep;
            let fd = (pr.cost(&tp) - pr.cost(&tm)) / (2.0 * hstep);
            worst = worst.max((fd - g[i]).abs() / g[i].abs().max(fd.abs()).max(1e-3 * gn));
        }
        println!("{window:?} {act:?} latent {latent} integ {integ:?}: worst {worst:e}");
        assert!(
            worst <= 1e-5,
            "{window:?} {act:?} latent {latent} integ {integ:?}: worst relative error {worst:e}"
        );
    }
}

/// Random parameters, far from any trained model: two free runs from
/// different starts under the same random input come together
/// (contraction), and every state stays finite and bounded.
#[test]
fn every_parameter_vector_is_a_bounded_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let seqs = data(&mut rng);
    for (trial, scale) in [0.3, 1.0, 3.0, 10.0].into_iter().enumerate() {
        let sp = spec(Window::Whole, dynnet::Activation::Tanh, 2, &[]);
        let pr = StateProblem::new(seqs.clone(), &sp, 0.1);
        let theta: Vec<f64> = (0..pr.n_params())
            .map(|_| scale * crate::identify::normal(&mut rng))
            .collect();
        let Some(model) = pr.model(&theta) else {
            panic!("θ of scale {scale} has no model");
        };
        let (mut a, mut b) = (model.clone(), model);
        let nx = pr.shape().nx;
        let xa: Vec<f64> = (0..nx).map(|i| i as f64 * 0.3).collect();
        let xb: Vec<f64> = (0..nx).map(|i| -(i as f64) * 0.2 - 1.0).collect();
        a.set_state(&xa).unwrap();
        b.set_state(&xb).unwrap();
        let mut y = [0.0; 2];
        let dist = |a: &HostStateSpace, b: &HostStateSpace| {
            a.state()
                .iter()
                .zip(b.state())
                .map(|(p, q)| (p - q).powi(2))
                .sum::<f64>()
                .sqrt()
        };
        let d0 = dist(&a, &b);
        for k in 0..20_000 {
            let u = [
                200.0 * ((k / 37 + trial) % 3) as f64 - 200.0,
                40.0 * rng.random_range(-1.0..1.0),
            ];
            a.step(&u, &mut y).unwrap();
            b.step(&u, &mut y).unwrap();
            assert!(a.state().iter().all(|v| v.is_finite()));
        }
        let d1 = dist(&a, &b);
        assert!(d1 < 1e-6 * d0.max(1.0), "scale {scale}: {d0} → {d1}");
    }
}
