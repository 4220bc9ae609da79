//! The one training loop: BFGS (or L-BFGS) on any [`Objective`], with
//! seeded restarts, a stage schedule, selection on validation cost,
//! patience, iteration and time limits, a stop flag (Ctrl-C),
//! checkpoints and resume. Both model kinds train through it: the paper's
//! network ([`crate::identify::network::Problem`], one stage) and the state-space model
//! ([`crate::identify::state_space::StateProblem`], one stage per window length).

use crate::error::{err, Result};
use crate::identify::bfgs::{Method, Settings, State, Stop};
use crate::progress::Progress;
use checkpoint::{read_checkpoint, save_checkpoint, Checkpoint, CHECKPOINT_FORMAT};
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
}

/// What a training returns besides θ: the chosen run's iterations, costs
/// and why it stopped, and every restart's best validation cost.
#[derive(Clone, Debug, serde::Serialize)]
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
    /// Appends a further training from this one's result (e.g. a repair)
    /// as a new stage: iterations, time, costs, why it stopped.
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

/// How to train: the solver and its limits, the restarts and their seeds,
/// patience, checkpoints and the stop flag.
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
                    // An untrained model run free over a long log (a
                    // state-space model's whole-sequence windows) overflows
                    // its cost and gradient at every trial step: the note
                    // says so and how to avoid it.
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
                run.best_val = vc;
                run.best_theta = run.state.x.clone();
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
        run.seconds = elapsed();
        // A finished run is never stepped again: its solver's matrices go
        // (1,000 restarts of a dense BFGS would otherwise keep 1,000
        // inverse Hessians).
        run.state.release();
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

mod checkpoint;
#[cfg(test)]
mod tests;
