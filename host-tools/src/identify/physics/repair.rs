//! What a physics model that fails the 30-minute boundedness check gets.
//! The model is passive, so its velocities under held inputs settle where
//! the damping balances the force; a damping the data leave small lets
//! that speed pass the check's bound (10× the training data's largest).
//!
//! * [`Repair::floors`]: each quadratic damping is kept at least at the
//!   value that holds its degree of freedom at [`FLOOR_SPEED`]× the
//!   training data's largest speed under its largest force, and the last
//!   stage trains on with those floors;
//! * [`Repair::hinge`], if that is not enough: training continues with a
//!   hinge penalty on free runs from rest at zero, full ± and random input
//!   wherever a velocity passes 80 % of the bound, the runs growing from 2
//!   minutes to the check's 30.

use super::params::Spec;
use super::PhysProblem;
use crate::error::Result;
use crate::identify::stability::Stability;
use crate::identify::trainer::{train, TrainOptions, TrainReport};
use crate::identify::window::Window;
use crate::progress::Progress;
use dynnet::physics::Layout;

/// The speed, in multiples of the training data's largest, at which the
/// damping floors hold a degree of freedom under its largest force (the
/// check's bound is 10×; the hinge's penalty starts at 80 % of that).
pub const FLOOR_SPEED: f64 = 2.4;

/// The boundedness check of coefficients: its result and its description.
pub type Check<'a> = dyn Fn(&[f64]) -> Result<(Stability, String)> + 'a;

/// A training to repair: the problem, its validation, the trainer's
/// options, and the iterate and report it updates.
pub struct Repair<'a> {
    /// The training problem (its schedule restored afterwards).
    pub pr: &'a mut PhysProblem,
    /// The validation problem, if any.
    pub val: Option<&'a PhysProblem>,
    /// The training's options.
    pub opts: &'a TrainOptions,
    /// The reporter the repair's training runs write their progress lines to.
    pub progress: &'a mut Progress,
    /// The trainer's variables, updated.
    pub x: &'a mut Vec<f64>,
    /// The report, with each repair appended as a stage.
    pub report: &'a mut TrainReport,
}

impl std::fmt::Debug for Repair<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Repair").finish_non_exhaustive()
    }
}

impl Repair<'_> {
    /// The coefficients at the current iterate.
    pub fn coefficients(&self) -> Vec<f64> {
        self.pr.coefficients(&self.pr.theta(self.x))
    }

    fn options(&self, tag: &str) -> TrainOptions {
        TrainOptions {
            restarts: 1,
            checkpoint: None,
            resume: false,
            fingerprint: format!("{}-{tag}", self.opts.fingerprint),
            ..self.opts.clone()
        }
    }

    /// The damping floors (see the module), from the model `st` and `text`
    /// describe, and the last stage trained on with them (whole sequences,
    /// selected on validation).
    pub fn floors(
        &mut self,
        st: &Stability,
        text: &str,
        data: &[crate::identify::network::Sequence],
    ) -> Result<()> {
        let spec: Spec = self.pr.spec.clone();
        let names = spec.names();
        let mut c = self.coefficients();
        let forces = super::start::force_limits(&c, &spec, data);
        let mut raised = vec![];
        for i in 0..6 {
            let v = st.bound[i] / crate::identify::stability::BOUND * FLOOR_SPEED;
            let floor = forces[i] / (v * v);
            let k = Layout::QUADRATIC + i;
            if let Some(f) = self.pr.free.iter_mut().find(|f| f.index == k) {
                if floor.is_finite() && floor > 0.0 {
                    f.floor = floor;
                    if c[k] < floor {
                        raised.push(format!("{} {:.4} → {floor:.4}", names[k], c[k]));
                        c[k] = floor * (1.0 + 1e-3);
                    }
                }
            }
        }
        eprintln!(
            "the model is {text}: the quadratic damping kept at least at what holds each degree of freedom at {FLOOR_SPEED}× its largest training speed under its largest force{}; training on",
            if raised.is_empty() {
                String::new()
            } else {
                format!(" (raised: {})", raised.join(", "))
            }
        );
        self.pr.base = c;
        let schedule = std::mem::replace(&mut self.pr.schedule, vec![Window::Whole]);
        self.pr.window = Window::Whole;
        let theta0 = self.pr.start();
        self.pr.precondition(&theta0);
        let val = self.val.map(|v| PhysProblem {
            free: self.pr.free.clone(),
            base: self.pr.base.clone(),
            precond: self.pr.precond.clone(),
            ..v.clone()
        });
        let x0 = self.pr.start_x();
        let o = self.options("floors");
        let (x, r) = train(&mut *self.pr, val.as_ref(), &o, Some(&x0), self.progress)?;
        eprintln!("with the damping floors: {}", r.summary());
        *self.x = x;
        self.report.append(&r);
        self.pr.schedule = schedule;
        Ok(())
    }

    /// The hinge penalty's training (see the module), until `bounded` of
    /// the coefficients passes; returns its last check.
    pub fn hinge(
        &mut self,
        st: &Stability,
        text: &str,
        bounded: &Check<'_>,
    ) -> Result<(Stability, String)> {
        let bound: [f64; 6] = core::array::from_fn(|i| st.bound[i]);
        let o = self.options("repair");
        let schedule = std::mem::replace(&mut self.pr.schedule, vec![Window::Whole]);
        let (mut st, mut text) = (st.clone(), text.to_string());
        for hold_s in [120.0, 600.0, st.seconds] {
            if st.bounded || o.interrupted() {
                break;
            }
            eprintln!(
                "the model is {text}: training on with a penalty on {hold_s:.0}-s free runs at zero, full ± and random input"
            );
            self.pr.add_holds(&bound, hold_s, 0.8);
            let (x, r) =
                train::<_, PhysProblem>(&mut *self.pr, None, &o, Some(self.x), self.progress)?;
            eprintln!(
                "repair: {} iterations in {:.1} s, final penalised cost {:.6}",
                r.iterations,
                r.seconds,
                r.cost.last().copied().unwrap_or(f64::NAN)
            );
            if r.iterations == 0 {
                continue;
            }
            *self.x = x;
            self.report.append(&r);
            (st, text) = bounded(&self.coefficients())?;
        }
        self.pr.holds.clear();
        self.pr.schedule = schedule;
        Ok((st, text))
    }
}
