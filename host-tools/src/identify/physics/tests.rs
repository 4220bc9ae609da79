use super::deriv::{derivative, force, linearise, Coefs};
use super::params::Spec;
use super::sim::{window, Info, Seq, Setup};
use super::*;
use crate::identify::window::Window;
use dynnet::physics::Layout;

/// zak110's coefficients in the model's layout (forces on tau_x, tau_z,
/// tau_n), with a small sway coupling, a bias-free map and an alignment.
fn zak_coefficients(spec: &Spec) -> Vec<f64> {
    let v = dynamics::ZAK110;
    let t = vehicle::truth(&v, &spec.inputs, spec.forces);
    let mut c: Vec<f64> = t.iter().map(|x| x.unwrap_or(0.0)).collect();
    c[6] = 0.8; // m·x_g, so that every coupling is exercised
    c[7] = -0.6;
    c[spec.layout().align()] = 0.3;
    c
}

fn spec(forces: bool) -> Spec {
    Spec {
        inputs: ["tau_x", "tau_z", "tau_n"].map(String::from).to_vec(),
        forces,
        own_gain: Some(vec![1.0; 3]),
        substeps: 1,
    }
}

/// A seeded sequence simulated by dynnet's f64 step with coefficients
/// `c` (inputs piecewise constant).
fn simulate(c: &[f64], n_in: usize, n: usize, seed: u64, amp: &[f64]) -> Seq {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let m = dynnet::Physics::<f64>::from_flat(n_in, 1, 0.1, c).unwrap();
    let mut u = vec![];
    let mut level = vec![0.0; n_in];
    for k in 0..n {
        if k % 20 == 0 {
            level = (0..n_in)
                .map(|j| amp[j] * rng.random_range(-1.0..1.0))
                .collect();
        }
        u.push(level.clone());
    }
    let mut s = m
        .start(&[0.1, 0.0, 0.05, 0.0, 0.0, 0.0, 0.02, -0.01], &u[0])
        .unwrap();
    let mut x = vec![];
    let mut y = [0.0; 6];
    for uk in &u {
        x.push(s.x);
        m.step_state(&mut s, uk, &mut y).unwrap();
    }
    Seq { u, x }
}

fn problem(spec: Spec, c: &[f64], seqs: Vec<Seq>) -> PhysProblem {
    let typ = vec![1.0; c.len()];
    let free = spec.free(c, &typ);
    PhysProblem {
        setup: Setup {
            dt: 0.1,
            substeps: 1,
            sigma: [0.3, 0.1, 0.1, 0.05, 0.05, 0.1, 0.05, 0.05],
        },
        spec,
        seqs,
        base: c.to_vec(),
        free,
        window: Window::Seconds(6.0),
        schedule: vec![],
        precond: None,
        holds: vec![],
    }
}

#[test]
fn the_derivative_is_dynnets_step_and_the_dynamics_crates_vehicle() {
    let sp = spec(true);
    let c = zak_coefficients(&sp);
    let co = Coefs::new(3, &c).unwrap();
    let x = [0.8, -0.2, 0.3, 0.1, -0.15, 0.25, 0.2, -0.1];
    let tau = [300.0, 0.0, -100.0, 0.0, 0.0, 40.0];
    let f = derivative(&co, &x, &tau);
    // dynamics: the vehicle file of these coefficients, no current.
    let p = vehicle::vehicle_params(&c, Some(110.0), dynamics::ZAK110.environment, [1e4; 6], "t")
        .unwrap();
    let v = dynamics::Vehicle::new(p).unwrap();
    let eta = [0.0, 0.0, 0.0, x[6], x[7], 0.4];
    let (e_dot, nu_dot) = v
        .derivative(
            &eta,
            &x[..6].try_into().unwrap(),
            &tau,
            &[0.0; 3],
            &[0.0; 3],
        )
        .unwrap();
    for i in 0..6 {
        assert!(
            (f[i] - nu_dot[i]).abs() < 1e-12 * (1.0 + nu_dot[i].abs()),
            "{i}: {} {}",
            f[i],
            nu_dot[i]
        );
    }
    assert!((f[6] - e_dot[3]).abs() < 1e-12 && (f[7] - e_dot[4]).abs() < 1e-12);
    // dynnet's f64 step is the same RK4 of the same derivative.
    let m = dynnet::Physics::<f64>::from_flat(3, 1, 0.1, &c).unwrap();
    let mut xm = x;
    m.advance(&mut xm, &tau).unwrap();
    let setup = Setup {
        dt: 0.1,
        substeps: 1,
        sigma: [1.0; 8],
    };
    let seq = Seq {
        u: vec![vec![300.0, -100.0, 40.0]; 2],
        x: vec![x, xm],
    };
    // A window of one step whose target is dynnet's result: no error.
    let mut co0 = co.clone();
    co0.align = 0.0;
    assert!(window(&co0, &setup, &seq, 0, 2, None, None) < 1e-20);
}

#[test]
fn the_jacobians_are_the_derivatives() {
    let sp = spec(false);
    let mut c = zak_coefficients(&sp);
    let l = sp.layout();
    c[l.quad()] = 0.3;
    // Dead bands above zero (at zero the map switches it off: a one-sided
    // derivative there).
    for j in 0..3 {
        c[l.dead_band() + j] = 0.05 * (j + 1) as f64;
    }
    c[Layout::GAIN + 5 * 3] = 7.0;
    let co = Coefs::new(3, &c).unwrap();
    let x = [0.8, -0.2, 0.3, 0.1, -0.15, 0.25, 0.2, -0.1];
    let tau = [300.0, 10.0, -100.0, 5.0, -3.0, 40.0];
    let pt = linearise(&co, &x, &tau);
    let h = 1e-6;
    for j in 0..8 {
        let (mut a, mut b) = (x, x);
        a[j] += h;
        b[j] -= h;
        let (fa, fb) = (derivative(&co, &a, &tau), derivative(&co, &b, &tau));
        for i in 0..8 {
            let num = (fa[i] - fb[i]) / (2.0 * h);
            let ana = if i < 6 {
                (0..6).map(|k| co.m_inv[i][k] * pt.a[k][j]).sum::<f64>()
            } else {
                pt.ang[i - 6][j]
            };
            assert!(
                (num - ana).abs() < 1e-6 * (1.0 + num.abs()),
                "x {j} → {i}: {num} {ana}"
            );
        }
    }
    for k in 0..Layout::GAIN {
        let (mut a, mut b) = (c.clone(), c.clone());
        let hk = 1e-6 * (1.0 + c[k].abs());
        a[k] += hk;
        b[k] -= hk;
        let fa = derivative(&Coefs::new(3, &a).unwrap(), &x, &tau);
        let fb = derivative(&Coefs::new(3, &b).unwrap(), &x, &tau);
        for i in 0..6 {
            let num = (fa[i] - fb[i]) / (2.0 * hk);
            let ana: f64 = (0..6).map(|r| co.m_inv[i][r] * pt.r[k][r]).sum();
            assert!(
                (num - ana).abs() < 1e-6 * (1.0 + num.abs()),
                "c {k} → {i}: {num} {ana}"
            );
        }
    }
    // The reverse-mode product is the matrices' product.
    let g = [0.3, -1.2, 0.7, 2.0, -0.4, 0.9, 1.5, -0.8];
    let mut gc = vec![0.0; c.len()];
    let mut gt = [0.0; 6];
    let vx = super::deriv::vjp(&co, &x, &tau, &g, &mut gc, &mut gt);
    let gn: [f64; 6] = core::array::from_fn(|i| g[i]);
    let mu: [f64; 6] = core::array::from_fn(|i| (0..6).map(|j| co.m_inv[i][j] * gn[j]).sum());
    for j in 0..8 {
        let want: f64 = (0..6).map(|i| mu[i] * pt.a[i][j]).sum::<f64>()
            + g[6] * pt.ang[0][j]
            + g[7] * pt.ang[1][j];
        assert!(
            (vx[j] - want).abs() < 1e-9 * (1.0 + want.abs()),
            "vjp x {j}: {} {want}",
            vx[j]
        );
    }
    for k in 0..Layout::GAIN {
        let want: f64 = (0..6).map(|i| mu[i] * pt.r[k][i]).sum();
        assert!(
            (gc[k] - want).abs() < 1e-9 * (1.0 + want.abs()),
            "vjp c {k}: {} {want}",
            gc[k]
        );
    }
    assert_eq!(gt, mu);
    let u = [0.4, -0.02, 0.7];
    let mut jac = vec![];
    force(&co, &u, Some(&mut jac));
    for (k, d) in jac {
        let (mut a, mut b) = (c.clone(), c.clone());
        let hk = 1e-6;
        a[k] += hk;
        b[k] -= hk;
        let fa = force(&Coefs::new(3, &a).unwrap(), &u, None);
        let fb = force(&Coefs::new(3, &b).unwrap(), &u, None);
        for i in 0..6 {
            let num = (fa[i] - fb[i]) / (2.0 * hk);
            assert!(
                (num - d[i]).abs() < 1e-5 * (1.0 + num.abs()),
                "map {k} → {i}: {num} {}",
                d[i]
            );
        }
    }
}

#[test]
fn the_gradient_is_the_central_difference_of_the_cost() {
    // Unitless commands: every kind of coefficient is free, the input map
    // with its dead band and quadratic term, the alignment; the free runs
    // cross samples with more RK4 steps than one (the stiff rule).
    let sp = spec(false);
    let mut c = zak_coefficients(&sp);
    let l = sp.layout();
    for j in 0..3 {
        c[l.quad() + j] = 0.2;
        c[l.dead_band() + j] = 0.04;
    }
    c[l.bias() + 3] = 2.0;
    let truth = c.clone();
    let seqs = vec![simulate(&truth, 3, 150, 1, &[1.0, 1.0, 1.0])];
    // Gains of the commands; then a start off the truth.
    let mut c0 = c.clone();
    for (i, v) in c0.iter_mut().enumerate() {
        if i != 0 {
            *v *= 1.0 + 0.05 * ((i * 7 % 11) as f64 - 5.0) / 5.0;
        }
    }
    let mut pr = problem(sp, &c0, seqs);
    // With the repair's hold runs, their hinge active.
    pr.add_holds(&[0.1, 0.02, 0.02, 0.01, 0.01, 0.02], 10.0, 0.8);
    let theta = pr.start();
    let (f0, g) = pr.cost_grad(&theta);
    assert!(f0 > 0.0 && f0.is_finite());
    let mut no_holds = pr.clone();
    no_holds.holds.clear();
    assert!(f0 > no_holds.cost(&theta) * 1.01, "the hinge is active");
    let mut worst = 0.0f64;
    for i in 0..theta.len() {
        let h = 1e-5;
        let (mut a, mut b) = (theta.clone(), theta.clone());
        a[i] += h;
        b[i] -= h;
        let num = (pr.cost(&a) - pr.cost(&b)) / (2.0 * h);
        let err = (num - g[i]).abs() / (num.abs().max(g[i].abs()).max(1e-3 * f0));
        worst = worst.max(err);
        assert!(
            err < 1e-4,
            "θ {i} ({}): numeric {num}, exact {}",
            pr.spec.names()[pr.free[i].index],
            g[i]
        );
    }
    eprintln!(
        "largest relative gradient error {worst:.2e} over {} coefficients",
        theta.len()
    );
}

#[test]
fn forward_sensitivities_give_the_adjoint_gradient() {
    let sp = spec(true);
    let c = zak_coefficients(&sp);
    let seqs = vec![simulate(&c, 3, 120, 2, &[460.0, 300.0, 120.0])];
    let mut c0 = c.clone();
    c0[Layout::LINEAR] *= 1.2;
    c0[1] *= 0.9;
    let pr = problem(sp, &c0, seqs);
    let co = Coefs::new(3, &c0).unwrap();
    let mut g = vec![0.0; c0.len()];
    window(&co, &pr.setup, &pr.seqs[0], 0, 120, None, Some(&mut g));
    let cols: Vec<usize> = pr.free.iter().map(|f| f.index).collect();
    let mut info = Info::default();
    sim::sensitivities(&co, &pr.setup, &pr.seqs[0], 0, 120, &cols, 1000, &mut info);
    for (p, &c) in cols.iter().enumerate() {
        // The sensitivities' Σ Jᵀe is half the gradient of the sse.
        let half: f64 = info.blocks.iter().map(|b| b[p]).sum();
        assert!(
            (2.0 * half - g[c]).abs() < 1e-7 * g[c].abs().max(1e-6),
            "{c}: {} {}",
            2.0 * half,
            g[c]
        );
    }
    assert!(info.h[0][0] > 0.0);
}

#[test]
fn least_squares_recovers_a_model_from_its_own_noise_free_runs() {
    let sp = spec(true);
    let mut c = zak_coefficients(&sp);
    c[sp.layout().align()] = 0.0;
    c[6] = 0.0;
    c[7] = 0.0;
    let seqs: Vec<Seq> = (0..3)
        .map(|s| simulate(&c, 3, 3000, 10 + s, &[460.0, 300.0, 120.0]))
        .collect();
    let st = ls::start(&sp, &seqs, 0.1, &[], None).unwrap();
    // Surge, heave and yaw: the driven axes, within 10 % from the
    // trapezoidal equation error alone (a start: the trapezoid over a
    // 0.1-s sample is not the RK4 step).
    for i in [
        0usize,
        2,
        5,
        Layout::LINEAR,
        Layout::QUADRATIC,
        Layout::QUADRATIC + 2,
    ] {
        let e = (st.coefficients[i] - c[i]).abs() / c[i];
        assert!(
            e < 0.10,
            "{}: {} against {} ({:.1} %)",
            sp.names()[i],
            st.coefficients[i],
            c[i],
            100.0 * e
        );
    }
}
