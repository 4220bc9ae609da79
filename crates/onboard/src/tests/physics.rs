//! The physics model and the hybrid in the controller: reset at each fix,
//! propagated between fixes, the bits of dynnet's own f32 steps.

use super::*;

/// The physics model flies as the state-space model does: reset to each
/// fix, propagated between fixes by Fossen's equations (the bits of its
/// own f32 step), accelerating under full thrust.
#[test]
fn physics_model_is_reset_at_each_fix_and_propagated_between_fixes() {
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(Config::ZAK110, &mut st, PHYS_MODEL);
    assert_eq!(c.model_kind(), ModelKind::Physics);
    let full = Sticks {
        surge: 1.0,
        heave: 0.0,
        yaw: 0.0,
    };
    let fix = [0.8f32, 0.0, 0.02];
    for _ in 0..200 {
        c.tick(&full, &sensors(Some(fix)));
    }
    let c_before = c.est.current;
    let fix2 = [0.5f32, 0.0, 0.0];
    let att = [0.0f32, 0.0, 0.3];
    let o = c.tick(&full, &sensors(Some(fix2)));
    let c_after = c.est.current;
    let a = c.tick(&full, &sensors(None)).estimate.nu;
    // By hand: the corrected state reset to the fix minus the current,
    // stepped twice with this tick's τ (the previous force is the same τ:
    // it has not changed since the fix).
    let m = dynnet::load_physics(PHYS_MODEL).unwrap().model;
    let cb = ned_to_body(&att, &c_before);
    let mut s = m
        .start(
            &[
                fix2[0] - cb[0],
                fix2[1] - cb[1],
                fix2[2] - cb[2],
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
            ],
            &o.tau,
        )
        .unwrap();
    let mut y = [0.0f32; 6];
    m.step_state(&mut s, &o.tau, &mut y).unwrap();
    m.step_state(&mut s, &o.tau, &mut y).unwrap();
    let ca = ned_to_body(&att, &c_after);
    for i in 0..3 {
        assert!(
            (a[i] - (y[i] + ca[i])).abs() < 1e-6,
            "axis {i}: estimate {} vs the model from the fix {}",
            a[i],
            y[i] + ca[i]
        );
    }
    let mut b = a;
    for _ in 0..20 {
        b = c.tick(&full, &sensors(None)).estimate.nu;
    }
    assert!(
        b[0] > a[0] + 0.05,
        "full thrust accelerates: {} → {}",
        a[0],
        b[0]
    );
    let o = c.tick(&full, &sensors(Some([f32::NAN, 0.0, 0.0])));
    assert!(o.flags & flags::DVL_REJECTED != 0);
    assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
}

/// The hybrid flies as the physics model does, its residual's correction
/// added to the outputs its mask selects: driven by τ alone (no sensors),
/// the estimate is, tick by tick, the bits of dynnet's hybrid step from
/// rest; and it is refused with an empty mask.
#[test]
fn hybrid_model_flies_the_physics_step_plus_the_residual_bit_for_bit() {
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(Config::ZAK110, &mut st, HYB_MODEL);
    assert_eq!(c.model_kind(), ModelKind::Hybrid);
    let m = dynnet::load_hybrid::<{ SS_CAP }, 4, 32, 32>(HYB_MODEL).unwrap();
    assert!(m.mask != 0);
    let tau = |k: usize| {
        let k = k as f32;
        [
            300.0 * libm::sinf(0.05 * k),
            -80.0 * libm::cosf(0.031 * k),
            25.0 * libm::sinf(0.017 * k + 1.0),
        ]
    };
    let mut ps = m.physics.start(&[0.0; 8], &tau(0)).unwrap();
    let mut rs = dynnet::hybrid::residual_start::<f32, { SS_CAP }>();
    let quiet = Sensors::default();
    let mut moved = false;
    for k in 0..400 {
        let o = c.estimate(tau(k), &quiet);
        let mut y = [0.0f32; 6];
        dynnet::hybrid::step(
            &m.physics,
            &m.residual,
            m.mask,
            &mut ps,
            &mut rs,
            &tau(k),
            &mut y,
        )
        .unwrap();
        for i in 0..6 {
            assert!(
                o.estimate.nu[i] == y[i],
                "tick {k}, output {i}: {} vs {}",
                o.estimate.nu[i],
                y[i]
            );
        }
        moved |= libm::fabsf(y[0]) > 0.3;
        assert!(o.flags & flags::MODEL_INVALID == 0);
    }
    assert!(moved, "the vehicle surges");
    // The residual changes the estimate: the same run with the physics
    // part alone differs on a corrected output.
    let mut ps = m.physics.start(&[0.0; 8], &tau(0)).unwrap();
    let mut differs = false;
    let mut c = Controller::new(Config::ZAK110, &mut st, HYB_MODEL);
    for k in 0..400 {
        let o = c.estimate(tau(k), &quiet);
        let mut y = [0.0f32; 6];
        m.physics.step_state(&mut ps, &tau(k), &mut y).unwrap();
        differs |= (0..6).any(|i| m.mask >> i & 1 != 0 && o.estimate.nu[i] != y[i]);
    }
    assert!(differs);
    // Weights with an empty mask are not flown.
    let r = SsNet::from_parts(m.residual.parts()).unwrap();
    let bad = Controller::with_weights(
        Config::ZAK110,
        ModelRef {
            weights: WeightsRef::Hybrid(&m.physics, &r, 0),
            inputs: &MODEL_INPUTS,
            outputs: &MODEL_OUTPUTS,
            states: &[],
        },
    );
    assert!(!bad.has_model());
}

/// With sensors, the hybrid's corrected state takes each fix less the
/// residual's correction: on the tick after a fix the estimate is the
/// physics model stepped from the fix (less the correction and the
/// current) plus the next correction.
#[test]
fn hybrid_model_is_reset_at_each_fix() {
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(Config::ZAK110, &mut st, HYB_MODEL);
    let tau = [200.0f32, 0.0, 0.0];
    for _ in 0..100 {
        c.estimate(tau, &sensors(Some([0.6, 0.0, 0.0])));
    }
    let out = c.estimate(tau, &sensors(None));
    assert!(out.estimate.nu.iter().all(|v| v.is_finite()));
    assert!(out.flags & flags::MODEL_INVALID == 0);
    // Near the fix: the corrected state was reset to it a tick ago.
    assert!(
        (out.estimate.nu[0] - 0.6).abs() < 0.05,
        "{}",
        out.estimate.nu[0]
    );
}
