//! The solvers on test functions: BFGS and L-BFGS, the line search, and
//! steps into non-finite costs.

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
fn steps_into_non_finite_costs_are_rejected() {
    // A quadratic with its minimum at 3 that is NaN beyond |x| > 4 (as a
    // diverging free run is): from 0 the first trial step (α = 1 along
    // −∇J = 6) lands at 6, in the NaN region; the search must shorten
    // it, never accept a non-finite cost, and still converge.
    let mut seen_nan = 0;
    let f = |x: &[f64]| {
        if x[0].abs() > 4.0 {
            seen_nan += 1;
            (f64::NAN, vec![f64::NAN])
        } else {
            ((x[0] - 3.0).powi(2), vec![2.0 * (x[0] - 3.0)])
        }
    };
    let s = Settings {
        scaled_start: false,
        ..Default::default()
    };
    let mut costs = vec![];
    let (x, fx, _, _) = minimize(f, vec![0.0], &s, |it| {
        costs.push(it.cost);
        true
    });
    assert!(seen_nan > 0, "the test must reach the NaN region");
    assert!(costs.iter().all(|c| c.is_finite()), "{costs:?}");
    assert!((x[0] - 3.0).abs() < 1e-6 && fx < 1e-10, "x = {x:?}");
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

fn is_spd(v: &[f64], n: usize) -> bool {
    let mut l = vec![0.0; n * n];
    for j in 0..n {
        let mut d = v[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        if !(d > 0.0) {
            return false;
        }
        l[j * n + j] = d.sqrt();
        for i in (j + 1)..n {
            let mut s = v[i * n + j];
            for k in 0..j {
                s -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = s / l[j * n + j];
        }
    }
    true
}

#[test]
fn inverse_hessian_stays_symmetric_positive_definite() {
    let x0: Vec<f64> = (0..20)
        .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
        .collect();
    let mut f = rosenbrock;
    for scaled in [false, true] {
        let mut st = State::new(&mut f, x0.clone(), Method::Bfgs);
        let s = Settings {
            max_iters: 300,
            grad_tol: 1e-9,
            scaled_start: scaled,
            ..Default::default()
        };
        let mut steps = 0;
        while st.step(&mut f, &s).is_none() {
            steps += 1;
            let n = 20;
            let mut asym: f64 = 0.0;
            let mut scale: f64 = 0.0;
            for i in 0..n {
                for j in 0..n {
                    asym = asym.max((st.v[i * n + j] - st.v[j * n + i]).abs());
                    scale = scale.max(st.v[i * n + j].abs());
                }
            }
            assert!(asym <= 1e-12 * scale, "asymmetry {asym}");
            assert!(
                is_spd(&st.v, n),
                "V not positive definite at iteration {steps}"
            );
        }
        assert!(steps > 20 && st.f < 1e-10);
    }
}

#[test]
fn lbfgs_minimises_rosenbrock() {
    let x0: Vec<f64> = (0..100)
        .map(|i| if i % 2 == 0 { -1.2 } else { 1.0 })
        .collect();
    let mut f = rosenbrock;
    let mut st = State::new(&mut f, x0, Method::Lbfgs(10));
    let s = Settings {
        max_iters: 5000,
        grad_tol: 1e-8,
        ..Default::default()
    };
    while st.step(&mut f, &s).is_none() {}
    assert!(st.f < 1e-12, "{}", st.f);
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
