//! BFGS as in `docs/model.md` §6: the inverse-Hessian update
//! `V ← V + (1 + rᵀVr/sᵀr)·ssᵀ/sᵀr − (s rᵀV + V r sᵀ)/sᵀr`, O(P²) per
//! iteration, `V(0) = I` (the paper) or scaled by `sᵀr/rᵀr` after the first
//! step, with a line search satisfying the strong Wolfe conditions
//! (Nocedal & Wright, Alg. 3.5/3.6). A step whose cost is not finite is
//! rejected and shortened.
//!
//! Written here rather than taken from argmin: argmin 0.11's dense BFGS does
//! an O(P³) update; this one is the paper's, O(P²), in ~150 lines.

/// When the solver stops, and how it takes its first step.
#[derive(Clone, Debug)]
pub struct Settings {
    /// The most iterations the solver takes.
    pub max_iters: usize,
    /// Stop when ‖∇J‖∞ falls below this.
    pub grad_tol: f64,
    /// Stop when the relative cost change stays below this for 5 iterations.
    pub cost_tol: f64,
    /// Scale `V(0)` by `sᵀr/rᵀr` after the first step.
    pub scaled_start: bool,
    /// Wall-clock limit, s.
    pub time_limit: f64,
    /// The first trial step of a fresh solver moves no parameter by more
    /// than this (`None`: the full step α = 1 along −∇J). For a start
    /// where the gradient is huge, e.g. a penalty over a long unstable run.
    pub first_step: Option<f64>,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iters: 200,
            grad_tol: 1e-7,
            cost_tol: 1e-10,
            scaled_start: true,
            time_limit: f64::INFINITY,
            first_step: None,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// Gradient below tolerance.
    Gradient,
    /// Cost no longer changing.
    CostChange,
    /// Reached [`Settings::max_iters`] iterations.
    MaxIters,
    /// The wall-clock time allowed for the run ran out (see
    /// [`Settings::time_limit`]).
    Time,
    /// The observer asked to stop.
    Observer,
    /// No acceptable step along the search direction.
    LineSearch,
    /// No better validation cost for `patience` iterations.
    Patience,
    /// The stop flag was set (Ctrl-C).
    Interrupted,
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stop::Gradient => "gradient below tolerance",
            Stop::CostChange => "cost no longer changing",
            Stop::MaxIters => "iteration limit",
            Stop::Time => "time limit",
            Stop::Observer => "stopped by the caller",
            Stop::LineSearch => "no acceptable step along the search direction",
            Stop::Patience => "early stop on validation (patience)",
            Stop::Interrupted => "interrupted (Ctrl-C)",
        })
    }
}

/// What the observer sees after each iteration.
#[derive(Clone, Copy, Debug)]
pub struct Iter<'a> {
    /// Iteration number (1-based).
    pub iter: usize,
    /// The cost at `x`.
    pub cost: f64,
    /// The largest absolute gradient component `‖∇J‖∞` at `x`.
    pub grad_inf: f64,
    /// The current parameters.
    pub x: &'a [f64],
}

use rayon::prelude::*;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The quasi-Newton method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Method {
    /// Dense inverse-Hessian BFGS (the paper), O(P²) memory and time.
    Bfgs,
    /// Limited-memory BFGS with this many (s, r) pairs, O(m·P).
    Lbfgs(usize),
}

/// Everything the solver needs to continue: a checkpoint resumes from it
/// exactly (same iterates, bit for bit).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct State {
    /// The method the solver runs: dense BFGS or L-BFGS with its memory.
    pub method: Method,
    /// The parameters the solver is at.
    pub x: Vec<f64>,
    /// Cost at `x`.
    pub f: f64,
    /// Gradient at `x`.
    pub g: Vec<f64>,
    /// Dense inverse Hessian (row-major), BFGS only.
    v: Vec<f64>,
    /// L-BFGS pairs (s, r), oldest first.
    pairs: Vec<(Vec<f64>, Vec<f64>)>,
    /// Iterations completed so far.
    pub iter: usize,
    first: bool,
    small: usize,
}

impl State {
    /// Evaluates `f` at `x0` and sets `V(0) = I`.
    pub fn new<F: FnMut(&[f64]) -> (f64, Vec<f64>)>(
        f: &mut F,
        x0: Vec<f64>,
        method: Method,
    ) -> State {
        let n = x0.len();
        let (fx, g) = f(&x0);
        let mut v = Vec::new();
        if method == Method::Bfgs {
            v = vec![0.0; n * n];
            for i in 0..n {
                v[i * n + i] = 1.0;
            }
        }
        State {
            method,
            x: x0,
            f: fx,
            g,
            v,
            pairs: Vec::new(),
            iter: 0,
            first: true,
            small: 0,
        }
    }

    /// Frees the inverse Hessian and the L-BFGS pairs of a finished run
    /// (its point, cost and gradient stay).
    pub fn release(&mut self) {
        self.v = Vec::new();
        self.pairs = Vec::new();
    }

    /// ‖∇J‖∞ at the current point.
    pub fn grad_inf(&self) -> f64 {
        self.g.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    fn direction(&self) -> Vec<f64> {
        let n = self.x.len();
        match self.method {
            // Rows in parallel: each is the same dot product as alone, so
            // the bits do not depend on the number of threads.
            Method::Bfgs => self
                .v
                .par_chunks(n.max(1))
                .map(|row| -dot(row, &self.g))
                .collect(),
            Method::Lbfgs(_) => {
                // Two-loop recursion, H0 = (sᵀr/rᵀr)·I from the newest pair.
                let mut q = self.g.clone();
                let mut alphas = Vec::with_capacity(self.pairs.len());
                for (s, r) in self.pairs.iter().rev() {
                    let rho = 1.0 / dot(s, r);
                    let a = rho * dot(s, &q);
                    for i in 0..n {
                        q[i] -= a * r[i];
                    }
                    alphas.push((a, rho));
                }
                if let Some((s, r)) = self.pairs.last() {
                    let gamma = dot(s, r) / dot(r, r);
                    for e in q.iter_mut() {
                        *e *= gamma;
                    }
                }
                for ((s, r), (a, rho)) in self.pairs.iter().zip(alphas.iter().rev()) {
                    let b = rho * dot(r, &q);
                    for i in 0..n {
                        q[i] += s[i] * (a - b);
                    }
                }
                q.iter().map(|v| -v).collect()
            }
        }
    }

    fn reset(&mut self) {
        let n = self.x.len();
        if self.method == Method::Bfgs {
            for i in 0..n {
                for j in 0..n {
                    self.v[i * n + j] = if i == j { 1.0 } else { 0.0 };
                }
            }
        }
        self.pairs.clear();
    }

    /// One iteration: direction, line search, update. Returns why the solver
    /// stops, if it does.
    pub fn step<F: FnMut(&[f64]) -> (f64, Vec<f64>)>(
        &mut self,
        f: &mut F,
        s: &Settings,
    ) -> Option<Stop> {
        let n = self.x.len();
        if self.grad_inf() < s.grad_tol {
            return Some(Stop::Gradient);
        }
        if self.iter >= s.max_iters {
            return Some(Stop::MaxIters);
        }
        let mut d = self.direction();
        if dot(&d, &self.g) >= 0.0 {
            // Not a descent direction (round-off): restart from V = I.
            self.reset();
            d = self.g.iter().map(|v| -v).collect();
        }
        let a0 = match s.first_step {
            Some(m) if self.first => {
                let d_inf = d.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                if d_inf > m {
                    m / d_inf
                } else {
                    1.0
                }
            }
            _ => 1.0,
        };
        let Some((alpha, fnew, gnew)) = line_search(f, &self.x, self.f, &self.g, &d, a0) else {
            return Some(Stop::LineSearch);
        };
        let sv: Vec<f64> = d.iter().map(|di| alpha * di).collect();
        let r: Vec<f64> = gnew.iter().zip(&self.g).map(|(a, b)| a - b).collect();
        let sr = dot(&sv, &r);
        for i in 0..n {
            self.x[i] += sv[i];
        }
        let change = (self.f - fnew).abs() / self.f.abs().max(1e-300);
        self.f = fnew;
        self.g = gnew;
        self.iter += 1;
        if sr > 1e-300 {
            match self.method {
                Method::Bfgs => {
                    let v = &mut self.v;
                    if self.first && s.scaled_start {
                        let scale = sr / dot(&r, &r);
                        for e in v.iter_mut() {
                            *e *= scale;
                        }
                    }
                    // Rows in parallel, each computed as alone (the bits
                    // do not depend on the number of threads).
                    let hr: Vec<f64> = v.par_chunks(n.max(1)).map(|row| dot(row, &r)).collect();
                    let rhr = dot(&r, &hr);
                    let c1 = (1.0 + rhr / sr) / sr;
                    v.par_chunks_mut(n.max(1)).enumerate().for_each(|(i, row)| {
                        let (si, hi) = (sv[i], hr[i]);
                        for j in 0..n {
                            row[j] += c1 * si * sv[j] - (si * hr[j] + hi * sv[j]) / sr;
                        }
                    });
                }
                Method::Lbfgs(m) => {
                    if self.pairs.len() == m.max(1) {
                        self.pairs.remove(0);
                    }
                    self.pairs.push((sv, r));
                }
            }
            self.first = false;
        }
        self.small = if change < s.cost_tol {
            self.small + 1
        } else {
            0
        };
        if self.small >= 5 {
            return Some(Stop::CostChange);
        }
        None
    }
}

/// Minimises `f` (returning cost and gradient) from `x0` with dense BFGS.
/// The observer returns `false` to stop. Returns the final point, cost,
/// reason and iterations.
pub fn minimize<F, O>(
    mut f: F,
    x0: Vec<f64>,
    s: &Settings,
    mut observe: O,
) -> (Vec<f64>, f64, Stop, usize)
where
    F: FnMut(&[f64]) -> (f64, Vec<f64>),
    O: FnMut(&Iter) -> bool,
{
    let start = std::time::Instant::now();
    let mut st = State::new(&mut f, x0, Method::Bfgs);
    loop {
        if start.elapsed().as_secs_f64() > s.time_limit {
            return (st.x, st.f, Stop::Time, st.iter);
        }
        if let Some(stop) = st.step(&mut f, s) {
            return (st.x, st.f, stop, st.iter);
        }
        if !observe(&Iter {
            iter: st.iter,
            cost: st.f,
            grad_inf: st.grad_inf(),
            x: &st.x,
        }) {
            return (st.x, st.f, Stop::Observer, st.iter);
        }
    }
}

/// Strong-Wolfe line search (c1 = 1e-4, c2 = 0.9): returns α, J and ∇J at
/// `x + α d`, or `None` if no acceptable step was found.
fn line_search<F>(
    f: &mut F,
    x: &[f64],
    f0: f64,
    g0: &[f64],
    d: &[f64],
    a0: f64,
) -> Option<(f64, f64, Vec<f64>)>
where
    F: FnMut(&[f64]) -> (f64, Vec<f64>),
{
    const C1: f64 = 1e-4;
    const C2: f64 = 0.9;
    let dg0 = dot(g0, d);
    let mut eval = |a: f64| {
        let xa: Vec<f64> = x.iter().zip(d).map(|(xi, di)| xi + a * di).collect();
        let (fa, ga) = f(&xa);
        let dga = dot(&ga, d);
        (fa, dga, ga)
    };
    let (mut a_prev, mut f_prev, mut dg_prev) = (0.0, f0, dg0);
    let mut a = a0;
    for i in 0..30 {
        let (fa, dga, ga) = eval(a);
        if !fa.is_finite() || !dga.is_finite() {
            a = 0.5 * (a_prev + a); // reject non-finite costs: shorten
            continue;
        }
        if fa > f0 + C1 * a * dg0 || (i > 0 && fa >= f_prev) {
            return zoom(&mut eval, f0, dg0, (a_prev, f_prev, dg_prev), (a, fa, dga));
        }
        if dga.abs() <= -C2 * dg0 {
            return Some((a, fa, ga));
        }
        if dga >= 0.0 {
            return zoom(&mut eval, f0, dg0, (a, fa, dga), (a_prev, f_prev, dg_prev));
        }
        a_prev = a;
        f_prev = fa;
        dg_prev = dga;
        a *= 2.0;
    }
    None
}

type Point = (f64, f64, f64);

fn zoom<E>(
    eval: &mut E,
    f0: f64,
    dg0: f64,
    mut lo: Point,
    mut hi: Point,
) -> Option<(f64, f64, Vec<f64>)>
where
    E: FnMut(f64) -> (f64, f64, Vec<f64>),
{
    const C1: f64 = 1e-4;
    const C2: f64 = 0.9;
    for _ in 0..40 {
        // Cubic interpolation between lo and hi, safeguarded by bisection.
        let (a0, f0_, d0) = lo;
        let (a1, f1, d1) = hi;
        let d1_ = d0 + d1 - 3.0 * (f0_ - f1) / (a0 - a1);
        let disc = d1_ * d1_ - d0 * d1;
        let mut a = if disc >= 0.0 {
            let d2 = (a1 - a0).signum() * disc.sqrt();
            a1 - (a1 - a0) * (d1 + d2 - d1_) / (d1 - d0 + 2.0 * d2)
        } else {
            0.5 * (a0 + a1)
        };
        let (lo_a, hi_a) = (a0.min(a1), a0.max(a1));
        let margin = 0.1 * (hi_a - lo_a);
        if !a.is_finite() || a < lo_a + margin || a > hi_a - margin {
            a = 0.5 * (a0 + a1);
        }
        let (fa, dga, ga) = eval(a);
        if !fa.is_finite() {
            hi = (a, f64::INFINITY, 0.0);
            continue;
        }
        if fa > f0 + C1 * a * dg0 || fa >= lo.1 {
            hi = (a, fa, dga);
        } else {
            if dga.abs() <= -C2 * dg0 {
                return Some((a, fa, ga));
            }
            if dga * (hi.0 - lo.0) >= 0.0 {
                hi = lo;
            }
            lo = (a, fa, dga);
        }
        if (hi.0 - lo.0).abs() < 1e-14 * lo.0.abs().max(1e-10) {
            break;
        }
    }
    // Accept the best sufficient-decrease point found, if any.
    if lo.0 > 0.0 && lo.1 < f0 {
        let (fa, _, ga) = eval(lo.0);
        return Some((lo.0, fa, ga));
    }
    None
}

#[cfg(test)]
mod tests;
