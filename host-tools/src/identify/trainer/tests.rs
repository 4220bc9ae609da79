//! The trainer on quadratic bowls: stages in order, the stop flag, the
//! best validation iterate kept.

use super::*;

/// A quadratic bowl `Σ (θᵢ − cᵢ)²` with a two-stage schedule whose
/// first stage minimises towards another centre.
struct Bowl {
    centres: [Vec<f64>; 2],
    stage: usize,
    stages: usize,
}

impl Objective for Bowl {
    fn n_params(&self) -> usize {
        self.centres[0].len()
    }
    fn init(&self, seed: u64) -> Vec<f64> {
        vec![seed as f64; self.n_params()]
    }
    fn cost(&self, t: &[f64]) -> f64 {
        t.iter()
            .zip(&self.centres[self.stage])
            .map(|(a, c)| (a - c) * (a - c))
            .sum()
    }
    fn cost_grad(&self, t: &[f64]) -> (f64, Vec<f64>) {
        let g = t
            .iter()
            .zip(&self.centres[self.stage])
            .map(|(a, c)| 2.0 * (a - c))
            .collect();
        (self.cost(t), g)
    }
    fn stages(&self) -> usize {
        self.stages
    }
    fn set_stage(&mut self, s: usize) {
        self.stage = s.min(1);
    }
}

fn options(restarts: usize) -> TrainOptions {
    TrainOptions {
        settings: Settings {
            max_iters: 50,
            time_limit: 1e9,
            ..Settings::default()
        },
        method: Method::Bfgs,
        seed: 1,
        patience: 1000,
        restarts,
        checkpoint: None,
        checkpoint_every: 10,
        resume: false,
        fingerprint: "bowl".into(),
        stop_flag: None,
    }
}

#[test]
fn stages_run_in_order_and_the_last_one_decides() {
    let mut b = Bowl {
        centres: [vec![5.0, 5.0], vec![-1.0, 2.0]],
        stage: 0,
        stages: 2,
    };
    let (theta, rep) =
        train::<_, Bowl>(&mut b, None, &options(2), None, &mut Progress::hidden()).unwrap();
    assert!(
        (theta[0] + 1.0).abs() < 1e-6 && (theta[1] - 2.0).abs() < 1e-6,
        "{theta:?}"
    );
    assert_eq!(rep.stage_starts.len(), 1);
    assert!(rep.stage_starts[0] > 0 && rep.stage_starts[0] < rep.iterations);
    assert!(rep.val_cost.is_empty());
    assert_eq!(rep.restart_val_costs.len(), 2);
    assert!(!rep.interrupted);
}

#[test]
fn a_set_stop_flag_stops_after_one_iteration_and_says_so() {
    let mut b = Bowl {
        centres: [vec![3.0; 4], vec![3.0; 4]],
        stage: 0,
        stages: 1,
    };
    let mut o = options(3);
    o.stop_flag = Some(Arc::new(AtomicBool::new(true)));
    let (_, rep) = train::<_, Bowl>(&mut b, None, &o, None, &mut Progress::hidden()).unwrap();
    assert!(rep.interrupted);
    assert_eq!(rep.stop, Stop::Interrupted);
    assert_eq!(rep.iterations, 1);
    assert_eq!(rep.restart_val_costs.len(), 1, "no further restarts");
}

#[test]
fn the_best_validation_iterate_is_kept_not_the_last() {
    let mut b = Bowl {
        centres: [vec![0.0; 3], vec![0.0; 3]],
        stage: 0,
        stages: 1,
    };
    // The validation optimum is elsewhere: the best validation iterate
    // is kept, not the last one.
    let v = Bowl {
        centres: [vec![1.0; 3], vec![1.0; 3]],
        stage: 0,
        stages: 1,
    };
    let mut o = options(1);
    o.seed = 3;
    o.patience = 3;
    let (theta, rep) = train(&mut b, Some(&v), &o, None, &mut Progress::hidden()).unwrap();
    assert_eq!(rep.val_cost.len(), rep.iterations);
    let best = rep.val_cost.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!((v.cost(&theta) - best).abs() < 1e-12);
    assert!(v.cost(&theta) < v.cost(&b.init(3)));
}
