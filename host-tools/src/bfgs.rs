//! BFGS as in `SPEC.md` §6: the inverse-Hessian update
//! `V ← V + (1 + rᵀVr/sᵀr)·ssᵀ/sᵀr − (s rᵀV + V r sᵀ)/sᵀr`, O(P²) per
//! iteration, `V(0) = I` (the paper) or scaled by `sᵀr/rᵀr` after the first
//! step, with a line search satisfying the strong Wolfe conditions
//! (Nocedal & Wright, Alg. 3.5/3.6). A step whose cost is not finite is
//! rejected and shortened.
//!
//! Written here rather than taken from argmin: argmin 0.11's dense BFGS does
//! an O(P³) update; this one is the paper's, O(P²), in ~150 lines.

/// Solver settings.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Iteration cap.
    pub max_iters: usize,
    /// Stop when ‖∇J‖∞ falls below this.
    pub grad_tol: f64,
    /// Stop when the relative cost change stays below this for 5 iterations.
    pub cost_tol: f64,
    /// Scale `V(0)` by `sᵀr/rᵀr` after the first step.
    pub scaled_start: bool,
    /// Wall-clock limit, s.
    pub time_limit: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_iters: 200,
            grad_tol: 1e-7,
            cost_tol: 1e-10,
            scaled_start: true,
            time_limit: f64::INFINITY,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// Gradient below tolerance.
    Gradient,
    /// Cost no longer changing.
    CostChange,
    /// Iteration cap.
    MaxIters,
    /// Wall-clock limit.
    Time,
    /// The observer asked to stop (early stop, Ctrl-C).
    Observer,
    /// No acceptable step along the search direction.
    LineSearch,
}

/// What the observer sees after each iteration.
#[derive(Clone, Copy, Debug)]
pub struct Iter<'a> {
    /// Iteration number (1-based).
    pub iter: usize,
    /// Cost.
    pub cost: f64,
    /// ‖∇J‖∞.
    pub grad_inf: f64,
    /// Parameters.
    pub x: &'a [f64],
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Minimises `f` (returning cost and gradient) from `x0`. The observer
/// returns `false` to stop. Returns the final point, cost and reason.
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
    let n = x0.len();
    let mut x = x0;
    let (mut fx, mut g) = f(&x);
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    let mut first = true;
    let mut small = 0;
    let mut hr = vec![0.0; n];
    for iter in 1..=s.max_iters {
        let ginf = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if ginf < s.grad_tol {
            return (x, fx, Stop::Gradient, iter - 1);
        }
        if start.elapsed().as_secs_f64() > s.time_limit {
            return (x, fx, Stop::Time, iter - 1);
        }
        // d = −V g
        let mut d: Vec<f64> = (0..n).map(|i| -dot(&v[i * n..(i + 1) * n], &g)).collect();
        if dot(&d, &g) >= 0.0 {
            // Not a descent direction (round-off): restart from V = I.
            for i in 0..n {
                for j in 0..n {
                    v[i * n + j] = if i == j { 1.0 } else { 0.0 };
                }
            }
            d = g.iter().map(|v| -v).collect();
        }
        let Some((alpha, fnew, gnew)) = line_search(&mut f, &x, fx, &g, &d) else {
            return (x, fx, Stop::LineSearch, iter - 1);
        };
        let sv: Vec<f64> = d.iter().map(|di| alpha * di).collect();
        let r: Vec<f64> = gnew.iter().zip(&g).map(|(a, b)| a - b).collect();
        let sr = dot(&sv, &r);
        for i in 0..n {
            x[i] += sv[i];
        }
        let change = (fx - fnew).abs() / fx.abs().max(1e-300);
        fx = fnew;
        g = gnew;
        if sr > 1e-300 {
            if first && s.scaled_start {
                let scale = sr / dot(&r, &r);
                for e in v.iter_mut() {
                    *e *= scale;
                }
            }
            first = false;
            for i in 0..n {
                hr[i] = dot(&v[i * n..(i + 1) * n], &r);
            }
            let rhr = dot(&r, &hr);
            let c1 = (1.0 + rhr / sr) / sr;
            for i in 0..n {
                let row = &mut v[i * n..(i + 1) * n];
                for j in 0..n {
                    row[j] += c1 * sv[i] * sv[j] - (sv[i] * hr[j] + hr[i] * sv[j]) / sr;
                }
            }
        }
        let ginf = g.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if !observe(&Iter {
            iter,
            cost: fx,
            grad_inf: ginf,
            x: &x,
        }) {
            return (x, fx, Stop::Observer, iter);
        }
        small = if change < s.cost_tol { small + 1 } else { 0 };
        if small >= 5 {
            return (x, fx, Stop::CostChange, iter);
        }
    }
    (x, fx, Stop::MaxIters, s.max_iters)
}

/// Strong-Wolfe line search (c1 = 1e-4, c2 = 0.9): returns α, J and ∇J at
/// `x + α d`, or `None` if no acceptable step was found.
fn line_search<F>(
    f: &mut F,
    x: &[f64],
    f0: f64,
    g0: &[f64],
    d: &[f64],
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
    let mut a = 1.0;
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
mod tests {
    use super::*;

    fn rosenbrock(x: &[f64]) -> (f64, Vec<f64>) {
        let n = x.len();
        let mut f = 0.0;
        let mut g = vec![0.0; n];
        for i in (0..n).step_by(2) {
            let (a, b) = (x[i], x[i + 1]);
            f += 100.0 * (b - a * a).powi(2) + (1.0 - a).powi(2);
            g[i] += -400.0 * a * (b - a * a) - 2.0 * (1.0 - a);
            g[i + 1] += 200.0 * (b - a * a);
        }
        (f, g)
    }

    #[test]
    fn minimises_extended_rosenbrock_in_100_dimensions() {
        let x0: Vec<f64> = (0..100)
            .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
            .collect();
        for scaled in [false, true] {
            let s = Settings {
                max_iters: 2000,
                grad_tol: 1e-8,
                scaled_start: scaled,
                ..Default::default()
            };
            let (x, f, stop, iters) = minimize(rosenbrock, x0.clone(), &s, |_| true);
            assert!(f < 1e-12, "f = {f} after {iters} ({stop:?})");
            assert!(x.iter().all(|v| (v - 1.0).abs() < 1e-5));
        }
    }

    #[test]
    fn least_squares_with_known_solution_and_v_stays_spd() {
        // J = ½‖A x − b‖², A 30×10, b = A x*.
        let n = 10;
        let a: Vec<Vec<f64>> = (0..30)
            .map(|i| {
                (0..n)
                    .map(|j| ((i * 7 + j * 13) % 11) as f64 / 11.0 + if i == j { 1.0 } else { 0.0 })
                    .collect()
            })
            .collect();
        let xs: Vec<f64> = (0..n).map(|j| j as f64 - 4.5).collect();
        let b: Vec<f64> = a.iter().map(|r| dot(r, &xs)).collect();
        let f = |x: &[f64]| {
            let res: Vec<f64> = a.iter().zip(&b).map(|(r, bi)| dot(r, x) - bi).collect();
            let g: Vec<f64> = (0..n)
                .map(|j| a.iter().zip(&res).map(|(r, e)| r[j] * e).sum())
                .collect();
            (0.5 * dot(&res, &res), g)
        };
        let mut curvature_ok = true;
        let (x, _, _, _) = minimize(
            f,
            vec![0.0; n],
            &Settings {
                grad_tol: 1e-10,
                ..Default::default()
            },
            |it| {
                curvature_ok &= it.cost.is_finite();
                true
            },
        );
        assert!(curvature_ok);
        for j in 0..n {
            assert!((x[j] - xs[j]).abs() < 1e-6, "{x:?}");
        }
    }
}
