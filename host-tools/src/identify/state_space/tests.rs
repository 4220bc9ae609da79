//! The state-space objective's gradient against finite differences, and
//! its segmented form against one segment.

use super::*;
use rand::Rng;

#[test]
fn gradient_matches_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let seqs: Vec<StateSequence> = (0..2)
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
                    0.1 + 0.05 * (k as f64 * 0.1).sin(),
                ]);
            }
            StateSequence { u, x }
        })
        .collect();
    use dynnet::Activation::{FastTanh, Tanh};
    // (window, second layer, activation, latent states)
    for (window, h2, act, latent) in [
        (10, 0, Tanh, 0),
        (35, 0, Tanh, 0),
        (1000, 0, Tanh, 0),
        (35, 4, Tanh, 0),
        (1000, 3, Tanh, 0),
        (35, 0, FastTanh, 0),
        (1000, 3, FastTanh, 0),
        (10, 0, Tanh, 2),
        (35, 3, FastTanh, 1),
        (1000, 0, Tanh, 2),
    ] {
        let mut pr = StateProblem::new(seqs.clone(), 5, 2, 0.1, window);
        pr.h2 = h2;
        pr.activation = act;
        pr.set_latent(latent, 4, &[0.0, 0.0, 0.1]);
        if latent > 0 {
            // The training with latent states weighs the measured states'
            // errors (`fit_state_space`): the gradient follows the weights.
            pr.weights = (0..pr.n_meas).map(|q| 0.5 + q as f64).collect();
        }
        if h2 > 0 {
            // Hold runs with tight bounds, so the hinge is active.
            pr.add_holds(&[0.0, 0.0, 0.1], 3.0, 0.1, true);
        }
        let mut theta = pr.init(3);
        for t in theta.iter_mut() {
            *t += rng.random_range(-0.2..0.2);
        }
        assert_eq!(theta.len(), pr.n_params());
        if latent > 0 {
            // The pull towards the model without latent states
            // (`fit_state_space`): on the model's weights, not the
            // encoder's.
            let n = pr.n_model_params();
            let theta0: Vec<f64> = theta[..n].iter().map(|t| t + 0.3).collect();
            let without = pr.cost(&theta);
            pr.anchor = Some(Anchor { theta0, k: 0.01 });
            let expected = without + 0.01 * 0.09 * n as f64;
            assert!(
                (pr.cost(&theta) - expected).abs() <= 1e-9 * expected,
                "the anchor's penalty"
            );
        }
        if latent > 0 {
            // The encoder's weights are in θ and the latent states start
            // from them: the cost depends on them.
            let n = pr.encoder.as_ref().unwrap().n_weights();
            assert_eq!(n, latent * 4 * (3 + 2));
            let mut t2 = theta.clone();
            let last = t2.len() - 1;
            t2[last] += 0.5;
            assert_ne!(pr.cost(&t2), pr.cost(&theta), "the encoder does nothing");
        }
        if !pr.holds.is_empty() {
            // The hinge must be active for this to test it.
            let holds = std::mem::take(&mut pr.holds);
            let without = pr.cost(&theta);
            pr.holds = holds;
            assert!(pr.cost(&theta) > without, "hold penalty inactive");
        }
        let (c, g) = pr.cost_grad(&theta);
        // The AVX2 kernel (where the CPU has it) and the plain one: the
        // same bits.
        pr.wide = !pr.wide;
        let (c_other, g_other) = pr.cost_grad(&theta);
        pr.wide = !pr.wide;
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
            let mut p2 = StateProblem::new(seqs.clone(), 5, 2, 0.1, window);
            p2.h2 = pr.h2;
            p2.activation = pr.activation;
            p2.set_latent(latent, 4, &[0.0, 0.0, 0.1]);
            p2.holds = pr.holds.clone();
            p2.bounds = pr.bounds.clone();
            p2.hold_scale = pr.hold_scale.clone();
            p2.weights = pr.weights.clone();
            p2.anchor = pr.anchor.clone();
            p2.segment = seg;
            let (c2, g2) = p2.cost_grad(&theta);
            assert_eq!(c2.to_bits(), c.to_bits(), "segment {seg}");
            assert!(
                g2.iter().zip(&g).all(|(a, b)| a.to_bits() == b.to_bits()),
                "segment {seg}"
            );
        }
        let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        let mut worst: f64 = 0.0;
        for i in 0..theta.len() {
            let hstep = 1e-6 * (1.0 + theta[i].abs());
            let mut tp = theta.clone();
            tp[i] += hstep;
            let mut tm = theta.clone();
            tm[i] -= hstep;
            let fd = (pr.cost(&tp) - pr.cost(&tm)) / (2.0 * hstep);
            worst = worst.max((fd - g[i]).abs() / g[i].abs().max(fd.abs()).max(1e-3 * gn));
        }
        assert!(
            worst <= 1e-6,
            "window {window}, h2 {h2}, latent {latent}: worst relative error {worst:e}"
        );
    }
}

#[test]
fn the_avx2_kernel_has_the_plain_kernels_bits_at_the_demos_size() {
    // 8 states, 3 inputs, 32 fast-tanh neurons (the demo's model), 6 s
    // and whole-sequence windows: every blocked loop at full width.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let n = 400;
    let u: Vec<Vec<f64>> = (0..n)
        .map(|k| {
            (0..3)
                .map(|i| 100.0 * (((k / 25 + i) % 3) as f64 - 1.0))
                .collect()
        })
        .collect();
    let mut x = vec![vec![0.0; 8]];
    for k in 1..n {
        let p = &x[k - 1];
        x.push(
            (0..8)
                .map(|i| 0.95 * p[i] + 0.001 * u[k - 1][i % 3] + 0.01 * rng.random_range(-1.0..1.0))
                .collect(),
        );
    }
    // On a CPU without AVX2 both runs take the plain kernel; CI (which
    // sets CI) must have it, so that this compares two kernels there.
    if std::env::var_os("CI").is_some() {
        assert!(
            wide_available(),
            "CI: no AVX2, the kernels would not be compared"
        );
    }
    for window in [60, 1000] {
        let mut pr = StateProblem::new(
            vec![StateSequence {
                u: u.clone(),
                x: x.clone(),
            }],
            32,
            6,
            0.1,
            window,
        );
        pr.activation = dynnet::Activation::FastTanh;
        let theta = pr.init(1);
        pr.wide = false;
        let (c, g) = pr.cost_grad(&theta);
        pr.wide = true;
        let (c2, g2) = pr.cost_grad(&theta);
        assert_eq!(c.to_bits(), c2.to_bits(), "window {window}");
        assert!(
            g.iter().zip(&g2).all(|(a, b)| a.to_bits() == b.to_bits()),
            "window {window}"
        );
    }
}

#[test]
fn per_state_costs_add_up_and_the_guard_refuses_a_worse_state() {
    let n = 120;
    let u: Vec<Vec<f64>> = (0..n)
        .map(|k| vec![100.0 * ((k / 20) % 3) as f64 - 100.0])
        .collect();
    let mut x = vec![vec![0.0, 0.2]];
    for k in 1..n {
        let p = &x[k - 1];
        x.push(vec![0.9 * p[0] + 0.001 * u[k - 1][0], 0.95 * p[1] + 0.01]);
    }
    let mut pr = StateProblem::new(vec![StateSequence { u, x }], 4, 2, 0.1, 1000);
    pr.set_latent(1, 3, &[0.0, 0.0]);
    let theta = pr.init(4);
    let (c, per) = (pr.cost(&theta), pr.state_costs(&theta));
    assert_eq!(per.len(), 2);
    assert!(per.iter().all(|v| *v > 0.0));
    assert!(
        (per.iter().sum::<f64>() - c).abs() <= 1e-12 * c,
        "{per:?} vs {c}"
    );
    pr.guard = Some(per.clone());
    assert_eq!(pr.cost(&theta), c, "at its own limits: allowed");
    pr.guard = Some(vec![per[0], per[1] * 0.99]);
    assert_eq!(pr.cost(&theta), f64::INFINITY, "one state over: refused");
    // Weights scale each state's part of the cost, not the per-state costs.
    pr.guard = None;
    pr.weights = vec![2.0, 0.25];
    let cw = pr.cost(&theta);
    let want = 2.0 * per[0] + 0.25 * per[1];
    assert!((cw - want).abs() <= 1e-12 * want, "{cw} vs {want}");
    assert_eq!(pr.state_costs(&theta), per, "per-state costs unweighted");
}

/// 400 samples of a damped cubic oscillator under a noisy square wave:
/// inputs, and per sample the position and the velocity.
fn toy_oscillator(rng: &mut ChaCha8Rng) -> (Vec<Vec<f64>>, Vec<[f64; 2]>) {
    let n = 400;
    let u: Vec<Vec<f64>> = (0..n)
        .map(|k| vec![((k / 25) % 2) as f64 * 2.0 - 1.0 + 0.1 * rng.random_range(-1.0..1.0)])
        .collect();
    let (mut x, mut v) = (vec![[0.0, 0.0]], 0.0);
    for k in 1..n {
        let p = x[k - 1][0];
        v = 0.9 * v + 0.05 * u[k - 1][0] - 0.05 * p - 0.02 * p * p * p;
        x.push([p + v, v]);
    }
    (u, x)
}

#[test]
fn a_warm_start_with_latent_states_costs_what_the_model_without_them_costs() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (u, x) = toy_oscillator(&mut rng);
    let x = x.iter().map(|r| vec![r[0]]).collect();
    let seqs = vec![StateSequence { u, x }];
    for window in [10, 60, 1000] {
        let mut pr = StateProblem::new(seqs.clone(), 6, 1, 0.1, window);
        let mut theta = pr.init(1);
        for t in theta.iter_mut() {
            *t += rng.random_range(-0.1..0.1);
        }
        let c0 = pr.cost(&theta);
        pr.set_latent(2, 4, &[0.0]);
        let start = pr.warm_start(&theta, 3);
        let c1 = pr.cost(&start);
        assert!(
            (c1 - c0).abs() <= 1e-9 * c0,
            "window {window}: {c1} vs {c0}"
        );
    }
}

#[test]
fn a_model_that_drifts_away_under_random_input_runs_away_and_a_still_one_does_not() {
    let n = 200;
    let u: Vec<Vec<f64>> = (0..n).map(|k| vec![((k / 20) % 3) as f64 - 1.0]).collect();
    let mut x = vec![vec![0.0]];
    for k in 1..n {
        let p = x[k - 1][0];
        x.push(vec![0.9 * p + 0.1 * u[k - 1][0]]);
    }
    let mut pr = StateProblem::new(vec![StateSequence { u: u.clone(), x }], 4, 1, 0.1, 1000);
    let theta = pr.init(1);
    assert!(!pr.runs_away(&theta), "without a test nothing runs away");
    pr.run_away = Some(RunAway {
        levels: crate::evaluate::input_levels(u.into_iter()),
        bound: vec![10.0],
        rest: vec![0.0],
        seconds: 60.0,
    });
    // W₂ = 0 and b₂ = 0: the state never moves from rest.
    let mut still = theta.clone();
    let nb2 = pr.n_params() - 1;
    let w2 = nb2 - pr.h;
    still[w2..].fill(0.0);
    assert!(!pr.runs_away(&still));
    use crate::identify::trainer::Objective;
    assert!(pr.acceptable(&still));
    // b₂ > 0: a constant drift of S·b₂ per second, out of the bound
    // within the minute.
    let mut drift = still.clone();
    drift[nb2] = 5.0;
    assert!(pr.runs_away(&drift));
    assert!(!pr.acceptable(&drift));
}

#[test]
fn a_warm_start_runs_free_exactly_as_the_model_without_latent_states() {
    // Its latent states move (their W₂ rows are seeded) but never act: a
    // 30-minute hold from rest gives the same bits.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (u, x) = toy_oscillator(&mut rng);
    let x = x.iter().map(|r| r.to_vec()).collect();
    let mut pr = StateProblem::new(vec![StateSequence { u, x }], 6, 2, 0.1, 60);
    let mut theta = pr.init(1);
    for t in theta.iter_mut() {
        *t += rng.random_range(-0.5..0.5);
    }
    let mut base = pr.model(&theta).unwrap();
    pr.set_latent(2, 4, &[0.0, 0.0]);
    let mut lat = pr.model(&pr.warm_start(&theta, 3)).unwrap();
    base.set_state(&[0.0, 0.0]).unwrap();
    lat.set_state(&[0.0; 4]).unwrap();
    let (mut y1, mut y2) = (vec![0.0; 2], vec![0.0; 2]);
    for k in 0..18_000 {
        base.step(&[-1.0], &mut y1).unwrap();
        lat.step(&[-1.0], &mut y2).unwrap();
        assert_eq!(y1, y2, "step {k}");
    }
    assert!(
        lat.state()[2..].iter().any(|v| *v != 0.0),
        "latent states moved"
    );
}
