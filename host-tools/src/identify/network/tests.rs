//! The network objective's gradient against finite differences and its
//! segmented form against one segment.

use super::*;
use dynnet::Activation;

fn problem(order_h: u8, order_o: u8, bias: bool, seed: u64) -> Problem {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let seqs: Vec<Sequence> = (0..3)
        .map(|q| {
            let x: Vec<Vec<f64>> = (0..80)
                .map(|k| {
                    vec![
                        (k as f64 * 0.1 + q as f64).sin() * 100.0 + 20.0,
                        rng.random_range(-1.0..1.0),
                        if k > 30 { 5.0 } else { -2.0 },
                    ]
                })
                .collect();
            let y = x
                .iter()
                .map(|r| vec![0.01 * r[0] + rng.random_range(-0.1..0.1), r[1] * r[2]])
                .collect();
            Sequence {
                name: format!("s{q}"),
                x,
                y,
            }
        })
        .collect();
    let norm = Norm::from_data(&seqs);
    Problem {
        arch: Arch {
            n_inputs: 3,
            shapes: vec![
                LayerShape {
                    width: 4,
                    order: order_h,
                    activation: Activation::Tanh,
                },
                LayerShape {
                    width: 2,
                    order: order_o,
                    activation: Activation::Linear,
                },
            ],
            bias,
        },
        norm,
        seqs,
        burn_in: 3,
    }
}

/// The segmented back-propagation is the whole-sequence one (one
/// segment, no carries) to rounding, for any segment length,
/// boundaries included.
#[test]
fn segmented_gradient_equals_the_whole_sequence_gradient() {
    for (oh, oo, bias) in [(2, 2, true), (3, 1, false), (1, 2, true)] {
        let pr = problem(oh, oo, bias, 5);
        let theta = pr.init(3);
        let p = pr.runtime(&theta);
        let total = pr.total_samples();
        for s in &pr.seqs {
            let (c0, g0) = pr.seq_grad_in(&p, s, total, s.x.len());
            let gn = g0.iter().map(|v| v * v).sum::<f64>().sqrt();
            for seg in [1, 2, 3, 7, 79, 80, 1024] {
                let (c, g) = pr.seq_grad_in(&p, s, total, seg);
                assert!((c - c0).abs() <= 1e-12 * c0.abs(), "cost, segment {seg}");
                let worst = g
                    .iter()
                    .zip(&g0)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                assert!(
                    worst <= 1e-12 * gn,
                    "orders ({oh},{oo}), segment {seg}: {worst:e} of {gn:e}"
                );
            }
        }
    }
}

#[test]
fn gradient_matches_central_differences() {
    for (oh, oo, bias) in [
        (1, 1, true),
        (2, 1, false),
        (3, 2, true),
        (2, 3, true),
        (1, 2, false),
    ] {
        let pr = problem(oh, oo, bias, oh as u64 * 10 + oo as u64);
        let mut theta = pr.init(7);
        // Move away from the symmetric initialisation.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for t in theta.iter_mut() {
            *t += rng.random_range(-0.3..0.3);
        }
        let (_, g) = pr.cost_grad(&theta);
        assert_eq!(g.len(), pr.n_params());
        let mut worst: f64 = 0.0;
        let gnorm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        for i in 0..theta.len() {
            let h = 1e-6 * (1.0 + theta[i].abs());
            let mut tp = theta.clone();
            tp[i] += h;
            let mut tm = theta.clone();
            tm[i] -= h;
            let fd = (pr.cost(&tp) - pr.cost(&tm)) / (2.0 * h);
            let rel = (fd - g[i]).abs() / (g[i].abs().max(fd.abs()).max(1e-3 * gnorm));
            worst = worst.max(rel);
        }
        assert!(
            worst <= 1e-6,
            "orders {oh}/{oo} bias {bias}: worst relative error {worst:e}"
        );
    }
}
