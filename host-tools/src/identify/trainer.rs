//! The one training loop: BFGS (or L-BFGS) on any [`Objective`], with
//! seeded restarts, a stage schedule, selection on validation cost,
//! patience, iteration and time limits, a stop flag (Ctrl-C),
//! checkpoints and resume. Both model kinds train through it: the paper's
//! network ([`crate::identify::network::Problem`], one stage) and the state-space model
//! ([`crate::identify::state_space::StateProblem`], one stage per window length).

use crate::error::{bail, err, Result};
use crate::identify::bfgs::{Method, Settings, State, Stop};
use crate::progress::Progress;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// What the trainer minimises: a cost of the trainable parameters θ and its
/// gradient, over a schedule of stages (the state-space model's growing
/// windows; one stage for the network).
pub trait Objective {
    /// Number of trainable parameters (the length of θ).
    fn n_params(&self) -> usize;
    /// The seeded initial θ of a restart.
    fn init(&self, seed: u64) -> Vec<f64>;
    /// The cost at θ (+∞ where θ is outside what the model accepts).
    fn cost(&self, theta: &[f64]) -> f64;
    /// The cost and its gradient at θ.
    fn cost_grad(&self, theta: &[f64]) -> (f64, Vec<f64>);
    /// Number of stages of the schedule (≥ 1).
    fn stages(&self) -> usize {
        1
    }
    /// Switches to stage `stage` (0-based) of the schedule.
    fn set_stage(&mut self, _stage: usize) {}
    /// A short description of a stage for progress lines ("6 s windows").
    fn stage_label(&self, _stage: usize) -> String {
        String::new()
    }
    /// Whether costs of `stage` compare with the validation cost (without
    /// validation data, only the last stage's costs select the result).
    fn comparable(&self, stage: usize) -> bool {
        stage + 1 == self.stages()
    }
    /// Whether θ may be the result (of the validation objective, else the
    /// training one): the trainer keeps the best validation iterate that
    /// is, walking back through earlier best iterates when the best is not
    /// (the state-space model: one that runs away under random input).
    fn acceptable(&self, _theta: &[f64]) -> bool {
        true
    }
}

/// Earlier best iterates a run keeps for [`Objective::acceptable`]: the
/// first (a warm start, when there is one), the latest half as they came,
/// the older thinned to every other.
const HISTORY: usize = 32;

/// How far the walk-back may go: an earlier best is kept only if it keeps
/// at least this share of the run's improvement (from its first best to
/// its best). Further back, a run away is what the run has learned, not a
/// late accident: the best is kept, and the boundedness check and repair
/// deal with it (a walk-back had gone 30 bests back, to cost 0.35 from
/// 0.019, and undone a repair stage).
const WALK_BACK_KEEP: f64 = 0.5;

/// Records a new best iterate in `h`, thinning the older half (but the
/// first) when full.
fn remember(h: &mut Vec<(f64, Vec<f64>)>, val: f64, theta: &[f64]) {
    if h.len() >= HISTORY {
        let old = h.len() / 2;
        let mut i = 0;
        h.retain(|_| {
            i += 1;
            i == 1 || i > old || i % 2 == 1
        });
    }
    h.push((val, theta.to_vec()));
}

/// Training result.
#[derive(Debug, serde::Serialize)]
pub struct TrainReport {
    /// Trainable parameters (θ; the model file holds these plus the fixed
    /// normalisation).
    pub n_params: usize,
    /// BFGS iterations of the chosen run.
    pub iterations: usize,
    /// Why the chosen run stopped.
    pub stop: Stop,
    /// Whether training was stopped by the stop flag (Ctrl-C).
    pub interrupted: bool,
    /// Cost per iteration (training) of the chosen run.
    pub cost: Vec<f64>,
    /// Validation cost per iteration of the chosen run (empty without
    /// validation data).
    pub val_cost: Vec<f64>,
    /// Iteration at which each later stage began (empty with one stage).
    pub stage_starts: Vec<usize>,
    /// Wall time, s (all restarts).
    pub seconds: f64,
    /// Seed of the chosen run.
    pub seed: u64,
    /// Which restart was chosen (best validation cost).
    pub restart: usize,
    /// Best validation cost of each restart.
    pub restart_val_costs: Vec<f64>,
}

impl TrainReport {
    /// Appends a further training from this one's result (latent states,
    /// a repair) as a new stage: iterations, time, costs, why it stopped.
    pub fn append(&mut self, more: &TrainReport) {
        self.iterations += more.iterations;
        self.seconds += more.seconds;
        self.stop = more.stop;
        self.interrupted |= more.interrupted;
        self.stage_starts.push(self.cost.len());
        self.cost.extend(&more.cost);
        self.val_cost.extend(&more.val_cost);
    }

    /// One line: iterations, time, why it stopped, the final cost.
    pub fn summary(&self) -> String {
        match self.cost.last() {
            Some(c) => format!(
                "BFGS: {} iterations in {:.1} s, stopped on {}, final cost {c:.6}",
                self.iterations, self.seconds, self.stop
            ),
            None => format!(
                "BFGS: no iteration taken in {:.1} s, stopped on {}",
                self.seconds, self.stop
            ),
        }
    }
}

/// How to train.
#[derive(Clone, Debug)]
pub struct TrainOptions {
    /// Solver settings (iteration cap per stage, time limit for all
    /// restarts, tolerances).
    pub settings: Settings,
    /// BFGS or L-BFGS.
    pub method: Method,
    /// Seed of the first restart; restart r uses seed + r.
    pub seed: u64,
    /// Early stop after this many iterations of the last stage without a
    /// better validation cost.
    pub patience: usize,
    /// Number of seeded restarts (≥ 1).
    pub restarts: usize,
    /// Checkpoint file, written atomically every `checkpoint_every` iterations.
    pub checkpoint: Option<std::path::PathBuf>,
    /// Iterations between checkpoints.
    pub checkpoint_every: usize,
    /// Resume from the checkpoint file.
    pub resume: bool,
    /// Identifies data + architecture + options; a checkpoint of another
    /// problem is refused.
    pub fingerprint: String,
    /// Set (e.g. by Ctrl-C) to stop cleanly after the current iteration.
    pub stop_flag: Option<Arc<AtomicBool>>,
}

impl TrainOptions {
    /// Whether the stop flag is set.
    pub fn interrupted(&self) -> bool {
        self.stop_flag
            .as_ref()
            .is_some_and(|s| s.load(Ordering::SeqCst))
    }
}

/// One seeded run of the schedule (checkpointed as a whole).
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct Run {
    seed: u64,
    /// Index into the stage schedule.
    stage: usize,
    state: State,
    costs: Vec<f64>,
    vals: Vec<f64>,
    stage_starts: Vec<usize>,
    best_val: f64,
    best_theta: Vec<f64>,
    since_best: usize,
    stop: Option<Stop>,
    /// Seconds spent in this run before a resume.
    seconds: f64,
    /// Earlier best iterates ([`remember`]; not checkpointed: after a
    /// resume, those since).
    #[serde(skip)]
    history: Vec<(f64, Vec<f64>)>,
}

/// A checkpoint file: the finished runs and the current one.
#[derive(Debug, serde::Serialize, serde::Deserialize)]
struct Checkpoint {
    format: u32,
    fingerprint: String,
    finished: Vec<Run>,
    current: Option<Run>,
}

/// The checkpoint format this build writes and reads.
const CHECKPOINT_FORMAT: u32 = 2;

/// Largest checkpoint read: dense BFGS at its largest
/// ([`crate::identify::recipe::DENSE_BFGS_MAX`] parameters) writes about
/// 100 MB of JSON, its inverse Hessian.
const MAX_CHECKPOINT_BYTES: u64 = 256 << 20;

/// Reads `o.checkpoint` for `--resume`, refusing one of another problem
/// or format.
fn read_checkpoint(o: &TrainOptions) -> Result<(Checkpoint, &Path)> {
    let path = o
        .checkpoint
        .as_ref()
        .ok_or_else(|| err!("--resume needs --checkpoint FILE"))?;
    let bytes = rovnet_io::read::read_limited(path, MAX_CHECKPOINT_BYTES, "checkpoint")?;
    let format = serde_json::from_slice::<serde_json::Value>(&bytes)
        .ok()
        .and_then(|v| v["format"].as_u64());
    if let Some(f) = format.filter(|f| *f != CHECKPOINT_FORMAT as u64) {
        bail!(
            "{}: checkpoint format {f}, this rovnet reads format {CHECKPOINT_FORMAT} (start again without --resume)",
            path.display()
        );
    }
    let c: Checkpoint = serde_json::from_slice(&bytes)
        .map_err(|e| err!("{}: not a rovnet checkpoint: {e}", path.display()))?;
    if c.fingerprint != o.fingerprint {
        bail!(
            "{}: the checkpoint is of another problem (data, model or options differ)",
            path.display()
        );
    }
    Ok((c, path))
}

/// Writes the checkpoint to `o.checkpoint` (if set), atomically.
fn save_checkpoint(o: &TrainOptions, ck: &Checkpoint) -> Result<()> {
    if let Some(path) = &o.checkpoint {
        crate::atomic::write_bytes(path, &serde_json::to_vec(ck)?)?;
    }
    Ok(())
}

/// Trains `problem`: each restart runs the stage schedule, every stage
/// starting from the previous stage's result and running up to
/// `o.settings.max_iters` iterations or its share of the time limit. With
/// validation data the parameters of the best validation cost are kept
/// (without, the best cost of the last stage), and `o.patience` stops the
/// last stage early. The restart with the best validation cost is the
/// result. With `warm_start`, every restart begins there instead of at a
/// seeded initialisation.
pub fn train<P: Objective, V: Objective>(
    problem: &mut P,
    val: Option<&V>,
    o: &TrainOptions,
    warm_start: Option<&[f64]>,
    progress: &mut Progress,
) -> Result<(Vec<f64>, TrainReport)> {
    let start = std::time::Instant::now();
    let stages = problem.stages().max(1);
    let restarts = o.restarts.max(1);
    let mut ck = Checkpoint {
        format: CHECKPOINT_FORMAT,
        fingerprint: o.fingerprint.clone(),
        finished: vec![],
        current: None,
    };
    if o.resume {
        let (c, path) = read_checkpoint(o)?;
        progress.println(&format!(
            "resuming from {}: restart {}, stage {}, iteration {}",
            path.display(),
            c.finished.len() + 1,
            c.current.as_ref().map(|r| r.stage + 1).unwrap_or(1),
            c.current.as_ref().map(|r| r.state.iter).unwrap_or(0)
        ));
        ck = c;
    }
    let per_run = o.settings.time_limit / restarts as f64;
    let iters_total = (o.settings.max_iters * stages * restarts) as u64;
    let mut interrupted = false;
    while ck.finished.len() < restarts && !interrupted {
        if !ck.finished.is_empty() && start.elapsed().as_secs_f64() >= o.settings.time_limit {
            progress.println(&format!(
                "time limit reached after {} of {restarts} restarts",
                ck.finished.len()
            ));
            break;
        }
        let r = ck.finished.len();
        let mut run = match ck.current.take() {
            Some(run) => run,
            None => {
                let seed = o.seed + r as u64;
                problem.set_stage(0);
                let theta0 = warm_start
                    .map(<[f64]>::to_vec)
                    .unwrap_or_else(|| problem.init(seed));
                let state = State::new(
                    &mut |t: &[f64]| problem.cost_grad(t),
                    theta0.clone(),
                    o.method,
                );
                // A warm start is itself a candidate for the best
                // validation iterate (training on from a model never
                // returns one worse on validation than it).
                let best_val = match (warm_start, val) {
                    (Some(_), Some(v)) => v.cost(&theta0),
                    _ => f64::INFINITY,
                };
                Run {
                    seed,
                    stage: 0,
                    state,
                    costs: vec![],
                    vals: vec![],
                    stage_starts: vec![],
                    best_val,
                    best_theta: theta0,
                    since_best: 0,
                    stop: None,
                    seconds: 0.0,
                    history: vec![],
                }
            }
        };
        let run_start = std::time::Instant::now();
        let base = run.seconds;
        let elapsed = || base + run_start.elapsed().as_secs_f64();
        loop {
            problem.set_stage(run.stage);
            let last = run.stage + 1 == stages;
            let deadline = per_run * (run.stage + 1) as f64 / stages as f64;
            let stop = if elapsed() > deadline {
                Some(Stop::Time)
            } else {
                run.state
                    .step(&mut |t: &[f64]| problem.cost_grad(t), &o.settings)
            };
            if let Some(stop) = stop {
                if stop == Stop::LineSearch && run.state.iter == 0 {
                    // Seen when an untrained state-space model is run free
                    // over a long log: the gradient overflows at every trial
                    // step.
                    eprintln!(
                        "note: no step could be taken from the start of {}: the line search found no point along the descent direction that lowers the cost (over long free runs, an untrained model's cost and gradient typically overflow there); for a state-space model, train on shorter windows first, e.g. the default --windows 6,30,0",
                        if stages > 1 {
                            format!(
                                "stage {} ({})",
                                run.stage + 1,
                                problem.stage_label(run.stage)
                            )
                        } else {
                            "training".to_string()
                        }
                    );
                }
                if last {
                    run.stop = Some(stop);
                    break;
                }
                // Next stage, from this stage's result.
                run.stage += 1;
                run.stage_starts.push(run.costs.len());
                problem.set_stage(run.stage);
                let x = run.state.x.clone();
                run.state = State::new(&mut |t: &[f64]| problem.cost_grad(t), x, o.method);
                run.since_best = 0;
                continue;
            }
            run.costs.push(run.state.f);
            let vc = val.map(|v| v.cost(&run.state.x)).unwrap_or(run.state.f);
            run.vals.push(vc);
            let comparable = val.is_some() || problem.comparable(run.stage);
            if comparable && vc < run.best_val {
                if run.history.is_empty() && run.best_val.is_finite() {
                    // The warm start, a candidate too.
                    remember(&mut run.history, run.best_val, &run.best_theta);
                }
                run.best_val = vc;
                run.best_theta = run.state.x.clone();
                remember(&mut run.history, vc, &run.best_theta);
                run.since_best = 0;
            } else if last {
                run.since_best += 1;
            }
            let it = run.state.iter;
            let mut line = format!("restart {}/{restarts}", r + 1);
            if stages > 1 {
                line += &format!(
                    " stage {}/{stages} ({})",
                    run.stage + 1,
                    problem.stage_label(run.stage)
                );
            }
            line += &format!(" iter {it} cost {:.5}", run.state.f);
            if val.is_some() {
                line += &format!(" val {vc:.5}");
            }
            progress.set(
                ((r * stages + run.stage) * o.settings.max_iters + it) as u64,
                &line,
            );
            if last && run.since_best >= o.patience {
                run.stop = Some(Stop::Patience);
                break;
            }
            if o.interrupted() {
                run.stop = Some(Stop::Interrupted);
                interrupted = true;
                break;
            }
            if o.checkpoint.is_some() && it % o.checkpoint_every.max(1) == 0 {
                run.seconds = elapsed();
                ck.current = Some(run);
                save_checkpoint(o, &ck)?;
                run = ck.current.take().unwrap_or_else(|| unreachable!());
            }
        }
        if !run.best_val.is_finite() {
            // No comparable iterate (e.g. stopped in an early stage).
            run.best_theta = run.state.x.clone();
            run.best_val = val.map(|v| v.cost(&run.state.x)).unwrap_or(run.state.f);
        }
        let acceptable = |t: &[f64]| match val {
            Some(v) => v.acceptable(t),
            None => problem.acceptable(t),
        };
        if !interrupted && run.best_val.is_finite() && !acceptable(&run.best_theta) {
            // The latest earlier best that is acceptable, if any, within
            // WALK_BACK_KEEP of the run's improvement.
            let n = run.history.len();
            let first = run.history.first().map_or(run.best_val, |h| h.0);
            let worst = run.best_val + (1.0 - WALK_BACK_KEEP) * (first - run.best_val).max(0.0);
            let back = run
                .history
                .iter()
                .rev()
                .enumerate()
                .filter(|(_, (v, t))| *t != run.best_theta && *v <= worst)
                .find(|(_, (_, t))| acceptable(t));
            match back {
                Some((k, (v, t))) => {
                    progress.println(&format!(
                        "the best validation iterate (cost {:.6}) runs away under random input: kept the best before it that does not ({k} of {n} earlier bests back, validation cost {v:.6})",
                        run.best_val
                    ));
                    run.best_val = *v;
                    run.best_theta = t.clone();
                }
                None => progress.println(&format!(
                    "the best validation iterate (cost {:.6}) runs away under random input, and so do the earlier bests kept that are within half its improvement (cost up to {worst:.6}; {n} kept in all): kept it",
                    run.best_val
                )),
            }
        }
        run.seconds = elapsed();
        // A finished run is never stepped again: its solver's matrices and
        // earlier bests go (1,000 restarts of a dense BFGS would otherwise
        // keep 1,000 inverse Hessians).
        run.state.release();
        run.history = vec![];
        ck.finished.push(run);
        if !interrupted {
            save_checkpoint(o, &ck)?;
        }
    }
    progress.set(iters_total, "done");
    progress.finish();
    if interrupted {
        progress.println("interrupted: keeping the best parameters so far");
    }
    let (best_i, best) = ck
        .finished
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.best_val.total_cmp(&b.1.best_val))
        .ok_or_else(|| err!("no training run finished"))?;
    let report = TrainReport {
        n_params: problem.n_params(),
        iterations: best.costs.len(),
        stop: best.stop.unwrap_or(Stop::Patience),
        interrupted,
        cost: best.costs.clone(),
        val_cost: if val.is_some() {
            best.vals.clone()
        } else {
            vec![]
        },
        stage_starts: best.stage_starts.clone(),
        seconds: start.elapsed().as_secs_f64(),
        seed: best.seed,
        restart: best_i,
        restart_val_costs: ck.finished.iter().map(|r| r.best_val).collect(),
    };
    Ok((best.best_theta.clone(), report))
}

#[cfg(test)]
mod tests {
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

    /// [`Bowl`], but θ whose first component exceeds `limit` is not
    /// acceptable.
    struct Picky {
        bowl: Bowl,
        limit: f64,
    }

    impl Objective for Picky {
        fn n_params(&self) -> usize {
            self.bowl.n_params()
        }
        fn init(&self, seed: u64) -> Vec<f64> {
            self.bowl.init(seed)
        }
        fn cost(&self, t: &[f64]) -> f64 {
            self.bowl.cost(t)
        }
        fn cost_grad(&self, t: &[f64]) -> (f64, Vec<f64>) {
            self.bowl.cost_grad(t)
        }
        fn acceptable(&self, t: &[f64]) -> bool {
            t[0] <= self.limit
        }
    }

    /// `Σ (θᵢ − 1)⁴`: quasi-Newton steps close in on its optimum a
    /// fraction at a time, so a run has many best iterates.
    struct Quartic;

    impl Objective for Quartic {
        fn n_params(&self) -> usize {
            2
        }
        fn init(&self, seed: u64) -> Vec<f64> {
            vec![seed as f64; 2]
        }
        fn cost(&self, t: &[f64]) -> f64 {
            t.iter().map(|a| (a - 1.0).powi(4)).sum()
        }
        fn cost_grad(&self, t: &[f64]) -> (f64, Vec<f64>) {
            (
                self.cost(t),
                t.iter().map(|a| 4.0 * (a - 1.0).powi(3)).collect(),
            )
        }
    }

    /// Trains [`Quartic`] from θ = 0 towards its optimum at 1, validated on
    /// a bowl centred there of which only θ₀ ≤ `limit` is acceptable:
    /// the result, the report and the validation objective.
    fn picky_run(limit: f64) -> (Vec<f64>, TrainReport, Picky) {
        let v = Picky {
            bowl: Bowl {
                centres: [vec![1.0; 2], vec![1.0; 2]],
                stage: 0,
                stages: 1,
            },
            limit,
        };
        let mut o = options(1);
        o.seed = 0;
        o.patience = 5;
        o.method = Method::Lbfgs(1);
        o.settings.first_step = Some(0.05);
        let (theta, rep) =
            train(&mut Quartic, Some(&v), &o, None, &mut Progress::hidden()).unwrap();
        (theta, rep, v)
    }

    #[test]
    fn the_best_acceptable_iterate_is_kept_when_the_best_is_not() {
        // Validation prefers 1 too, but only θ₀ ≤ 0.9 is acceptable.
        let (theta, rep, v) = picky_run(0.9);
        assert!(theta[0] <= 0.9, "{theta:?}");
        let best = rep.val_cost.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(v.cost(&theta) > best, "not the best iterate");
        // The best acceptable one among those seen: no acceptable
        // iterate with a lower validation cost came before it.
        assert!(theta[0] > 0.0, "an iterate, not the start");
        // Everything acceptable: the best iterate, as before.
        let (theta, rep, v) = picky_run(f64::INFINITY);
        let best = rep.val_cost.iter().cloned().fold(f64::INFINITY, f64::min);
        assert_eq!(v.cost(&theta), best);
    }

    #[test]
    fn the_walk_back_gives_up_no_more_than_half_the_runs_improvement() {
        // Only θ₀ ≤ 0.2 is acceptable: such iterates keep less than half
        // of the improvement from θ = 0 (cost ≥ 1.28 of 2), so the best
        // is kept (for the check and repair), not one of them.
        let (theta, rep, v) = picky_run(0.2);
        let best = rep.val_cost.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(theta[0] > 0.2, "{theta:?}");
        assert_eq!(v.cost(&theta), best);
    }

    #[test]
    fn the_history_keeps_the_first_and_the_latest_bests() {
        let mut h = vec![];
        for k in 0..200 {
            remember(&mut h, k as f64, &[k as f64]);
            assert!(h.len() <= HISTORY);
        }
        let v: Vec<f64> = h.iter().map(|(v, _)| *v).collect();
        assert_eq!(v[0], 0.0, "the first (a warm start) stays: {v:?}");
        assert_eq!(*v.last().unwrap(), 199.0);
        assert!(v.windows(2).all(|w| w[0] < w[1]), "in order: {v:?}");
        // The latest ones as they came.
        assert!(
            v[v.len() - 8..].windows(2).all(|w| w[1] - w[0] == 1.0),
            "{v:?}"
        );
    }
}
