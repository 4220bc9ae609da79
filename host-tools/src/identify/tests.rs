//! Training end to end on synthetic data: the objectives never panic at
//! extreme parameters and data, and training recovers a known teacher.

use crate::data::sequences::Sequence;
use crate::identify::bfgs::{Method, Settings};
use crate::identify::metrics::scores;
use crate::identify::network::Problem;
use crate::identify::network::{Arch, Norm};
use crate::progress::Progress;

#[test]
fn cost_and_gradient_never_panic_at_extreme_parameters_and_data() {
    use crate::identify::state_space::{StateProblem, StateSequence};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let extremes = [0.0, 1e-300, 1e20, -1e20, 1e300, f64::NAN, f64::INFINITY];
    for dt in [1e-9, 0.1, 1e6] {
        // Data with huge and tiny values.
        let n = 40;
        let big = [1.0, 1e-12, 1e8][rng.random_range(0..3)];
        let u: Vec<Vec<f64>> = (0..n)
            .map(|_| vec![big * rng.random_range(-1.0..1.0)])
            .collect();
        let x: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                vec![
                    big * rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ]
            })
            .collect();
        let spec = crate::identify::state_space::Spec {
            hidden: 3,
            n_out: 1,
            latent: 1,
            past: 3,
            rest: vec![0.0, 1.0],
            integrating: vec![1],
            shared_scale: vec![],
            activation: Activation::Tanh,
            schedule: vec![crate::identify::state_space::Window::Seconds(10.0 * dt)],
        };
        let pr = StateProblem::new(
            vec![StateSequence {
                u: u.clone(),
                x: x.clone(),
            }],
            &spec,
            dt,
        );
        let seqs = vec![Sequence {
            name: "s".into(),
            x: u.clone(),
            y: x.iter().map(|r| vec![r[0]]).collect(),
        }];
        let net = Problem {
            arch: Arch {
                n_inputs: 1,
                shapes: vec![
                    LayerShape {
                        width: 3,
                        order: 2,
                        activation: Activation::Tanh,
                    },
                    LayerShape {
                        width: 1,
                        order: 1,
                        activation: Activation::Linear,
                    },
                ],
                bias: true,
            },
            norm: Norm::from_data(&seqs),
            seqs,
            burn_in: 0,
        };
        for trial in 0..60 {
            let mut t_ss = pr.init(trial);
            let mut t_net = net.init(trial);
            for t in t_ss.iter_mut().chain(t_net.iter_mut()) {
                *t = match rng.random_range(0..4) {
                    0 => extremes[rng.random_range(0..extremes.len())],
                    1 => rng.random_range(-1e3..1e3),
                    _ => *t,
                };
            }
            for (c, g, len) in [
                {
                    let (c, g) = pr.cost_grad(&t_ss);
                    (c, g, t_ss.len())
                },
                {
                    let (c, g) = net.cost_grad(&t_net);
                    (c, g, t_net.len())
                },
            ] {
                assert!(!c.is_nan(), "cost NaN at dt {dt}, trial {trial}");
                assert!(c >= 0.0);
                assert_eq!(g.len(), len);
                if c.is_finite() {
                    assert!(g.iter().all(|v| v.is_finite()), "dt {dt} trial {trial}");
                }
            }
        }
    }
}

use dynnet::{Activation, LayerShape};
use rand::{Rng, SeedableRng};

fn inputs(rng: &mut rand_chacha::ChaCha8Rng, n: usize) -> Vec<Vec<f64>> {
    let mut level = [0.0; 2];
    (0..n)
        .map(|k| {
            if k % 25 == 0 {
                level = [rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0)];
            }
            vec![100.0 * level[0], 30.0 * level[1] + 5.0]
        })
        .collect()
}

#[test]
fn training_recovers_a_known_teacher_network() {
    let arch = Arch {
        n_inputs: 2,
        shapes: vec![
            LayerShape {
                width: 4,
                order: 2,
                activation: Activation::Tanh,
            },
            LayerShape {
                width: 2,
                order: 1,
                activation: Activation::Linear,
            },
        ],
        bias: true,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let xs: Vec<Vec<Vec<f64>>> = (0..4).map(|_| inputs(&mut rng, 400)).collect();
    // The teacher: a random network of the same shape.
    let norm0 = Norm {
        in_mean: vec![0.0, 5.0],
        in_std: vec![60.0, 18.0],
        out_mean: vec![0.0; 2],
        out_std: vec![1.0; 2],
    };
    let teacher = Problem {
        arch: arch.clone(),
        norm: norm0,
        seqs: vec![],
        burn_in: 0,
    };
    let mut theta_t = teacher.init(99);
    for t in theta_t.iter_mut() {
        *t += rng.random_range(-0.5..0.5);
    }
    let pt = teacher.runtime(&theta_t);
    let seqs: Vec<Sequence> = xs
        .iter()
        .enumerate()
        .map(|(i, x)| Sequence {
            name: format!("teacher{i}"),
            x: x.clone(),
            y: teacher.simulate(&pt, x),
        })
        .collect();
    let (train_s, test_s) = seqs.split_at(3);
    // The student normalises like the teacher so the two are comparable.
    let mut norm = Norm::from_data(train_s);
    norm.in_mean = teacher.norm.in_mean.clone();
    norm.in_std = teacher.norm.in_std.clone();
    let mut pr = Problem {
        arch,
        norm,
        seqs: train_s.to_vec(),
        burn_in: 0,
    };
    let o = crate::identify::trainer::TrainOptions {
        settings: Settings {
            max_iters: 1500,
            grad_tol: 1e-10,
            cost_tol: 1e-14,
            ..Default::default()
        },
        method: Method::Bfgs,
        seed: 1,
        patience: usize::MAX,
        restarts: 3,
        checkpoint: None,
        checkpoint_every: 10,
        resume: false,
        fingerprint: String::new(),
        stop_flag: None,
    };
    let (theta, report) = crate::identify::trainer::train::<_, Problem>(
        &mut pr,
        None,
        &o,
        None,
        &mut Progress::hidden(),
    )
    .unwrap();
    let p = pr.runtime(&theta);
    let preds: Vec<Vec<Vec<f64>>> = test_s.iter().map(|s| pr.simulate(&p, &s.x)).collect();
    let (fit, _) = scores(test_s, &preds, 2);
    println!(
        "teacher recovery: FIT {fit:?}, {} iterations, cost {:e}",
        report.iterations,
        report.cost.last().unwrap()
    );
    assert!(fit.iter().all(|f| *f >= 99.9), "held-out FIT {fit:?}");
}
