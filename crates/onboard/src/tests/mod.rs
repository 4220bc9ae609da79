//! The controller's behaviour: shaping, the estimator with each model
//! kind, rejection of bad readings, flags.

use super::*;

mod physics;

const MODEL: &[u8] = include_bytes!("../../../dynnet/tests/fixtures/reference.rvnt");
const HYB_MODEL: &[u8] = include_bytes!("../../../../firmware-sim/models/zak110_hybrid.rvnt");
const PHYS_MODEL: &[u8] = include_bytes!("../../../../firmware-sim/models/zak110_physics.rvnt");

/// A configuration with negative or NaN limits is odd but neither a
/// panic (`f32::clamp` would panic on it) nor a non-finite estimate.
#[test]
fn odd_limits_in_the_configuration_do_not_panic() {
    let ss_file: &[u8] = include_bytes!("../../../../firmware-sim/models/zak110_ss.rvnt");
    for file in [MODEL, ss_file, PHYS_MODEL, HYB_MODEL] {
        for bad in [-1.0f32, f32::NAN] {
            let mut config = Config::ZAK110;
            config.max_speed = bad;
            config.max_rate = bad;
            config.tau_max = [bad; 3];
            let mut storage = ModelStorage::placeholder();
            let mut c = Controller::new(config, &mut storage, file);
            for k in 0..100 {
                let (sticks, sensors) = selftest::inputs(k);
                let o = c.tick(&sticks, &sensors);
                assert!(
                    o.estimate.nu.iter().all(|v| v.is_finite()),
                    "tick {k}: {:?}",
                    o.estimate.nu
                );
            }
        }
    }
}

/// Weights built from their parts (as the MCU's build script does)
/// fly exactly as the model file they came from, for both kinds; a
/// non-finite or unstable weight, or other names, is refused.
#[test]
fn weights_kept_elsewhere_fly_bit_for_bit_as_the_loaded_file() {
    let ss_file: &[u8] = include_bytes!("../../../../firmware-sim/models/zak110_ss.rvnt");
    for file in [MODEL, ss_file, PHYS_MODEL, HYB_MODEL] {
        let mut storage = ModelStorage::placeholder();
        let mut loaded = Controller::new(Config::ZAK110, &mut storage, file);
        assert!(loaded.has_model());
        // Copies built from their parts, as a build script would.
        let weights = match loaded.weights().unwrap() {
            WeightsRef::Network(w) => WeightsRef::Network(std::boxed::Box::leak(
                std::boxed::Box::new(NetWeights::from_parts(w.parts()).unwrap()),
            )),
            WeightsRef::StateSpace(m) => WeightsRef::StateSpace(std::boxed::Box::leak(
                std::boxed::Box::new(SsNet::from_parts(m.parts()).unwrap()),
            )),
            WeightsRef::Physics(m) => WeightsRef::Physics(std::boxed::Box::leak(
                std::boxed::Box::new(PhysNet::from_parts(m.parts())),
            )),
            WeightsRef::Hybrid(m, r, mask) => WeightsRef::Hybrid(
                std::boxed::Box::leak(std::boxed::Box::new(PhysNet::from_parts(m.parts()))),
                std::boxed::Box::leak(std::boxed::Box::new(SsNet::from_parts(r.parts()).unwrap())),
                mask,
            ),
        };
        let model = ModelRef {
            weights,
            inputs: &MODEL_INPUTS,
            outputs: &MODEL_OUTPUTS,
            states: &[],
        };
        let mut flown = Controller::with_weights(Config::ZAK110, model);
        assert_eq!(flown.model_kind(), loaded.model_kind());
        for k in 0..selftest::TICKS {
            let (sticks, sensors) = selftest::inputs(k);
            let (a, b) = (
                loaded.tick(&sticks, &sensors),
                flown.tick(&sticks, &sensors),
            );
            assert_eq!(selftest::record(&a), selftest::record(&b), "tick {k}");
        }
        let other = ModelRef {
            outputs: &["u", "v", "w", "p", "q", "yaw"],
            ..model
        };
        assert!(!Controller::with_weights(Config::ZAK110, other).has_model());
    }
    // A NaN weight, an unstable filter, a NaN state-space weight.
    let mut storage = ModelStorage::placeholder();
    let _ = Controller::new(Config::ZAK110, &mut storage, MODEL);
    let mut p = storage.network.weights().parts();
    p.w[3] = f32::NAN;
    let nan = NetWeights::from_parts(p).unwrap();
    let mut p = storage.network.weights().parts();
    p.sec[0][2][0].a = [-1.99, 0.999];
    let unstable = NetWeights::from_parts(p).unwrap();
    let _ = Controller::new(
        Config::ZAK110,
        &mut storage,
        include_bytes!("../../../../firmware-sim/models/zak110_ss.rvnt"),
    );
    let mut p = storage.state_space.parts();
    p.w1x[1][4] = f32::INFINITY;
    let bad_ss = SsNet::from_parts(p).unwrap();
    // A physics model with a negative damping, and one whose M⁻¹ is not
    // its mass matrix's inverse.
    let _ = Controller::new(Config::ZAK110, &mut storage, PHYS_MODEL);
    let phys = storage.physics.unwrap();
    let mut p = phys.parts();
    p.linear[2] = -1.0;
    let neg = PhysNet::from_parts(p);
    let mut p = phys.parts();
    p.m_inv[0][0] *= 2.0;
    let wrong_inv = PhysNet::from_parts(p);
    for weights in [
        WeightsRef::Network(&nan),
        WeightsRef::Network(&unstable),
        WeightsRef::StateSpace(&bad_ss),
        WeightsRef::Physics(&neg),
        WeightsRef::Physics(&wrong_inv),
    ] {
        let mut c = Controller::with_weights(
            Config::ZAK110,
            ModelRef {
                weights,
                inputs: &MODEL_INPUTS,
                outputs: &MODEL_OUTPUTS,
                states: &[],
            },
        );
        assert!(!c.has_model());
        let (sticks, sensors) = selftest::inputs(0);
        assert!(c.tick(&sticks, &sensors).flags & flags::MODEL_INVALID != 0);
    }
    // A shape beyond the capacity cannot even be built.
    let mut p = storage.network.weights().parts();
    p.n_layers = 3;
    assert!(NetWeights::from_parts(p).is_err());
}

#[test]
fn stick_shaping_deadband_expo_saturation_and_rate_limit() {
    let mut cfg = Config::ZAK110;
    cfg.rate_limit = 100.0; // effectively off
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(cfg, &mut st, MODEL);
    let s = |x: f32| Sticks {
        surge: x,
        heave: -x,
        yaw: 0.03,
    };
    let o = c.tick(&s(0.04), &Sensors::default());
    assert_eq!(o.tau, [0.0, 0.0, 0.0], "inside the deadband");
    let o = c.tick(&s(1.0), &Sensors::default());
    assert_eq!(o.tau[0], 460.0);
    assert_eq!(o.tau[1], -300.0);
    let o = c.tick(&s(7.0), &Sensors::default());
    assert_eq!(o.tau[0], 460.0, "saturated to the limit");
    let o = c.tick(
        &Sticks {
            surge: f32::NAN,
            heave: 0.0,
            yaw: 0.0,
        },
        &Sensors::default(),
    );
    assert_eq!(o.tau[0], 0.0);
    assert!(o.flags & flags::STICK_REJECTED != 0);
    // Rate limit: 2 full-scale/s at 10 Hz → 92 N per tick for τ_X.
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(Config::ZAK110, &mut st, MODEL);
    let o = c.tick(&s(1.0), &Sensors::default());
    assert!((o.tau[0] - 92.0).abs() < 1e-3 && o.flags & flags::TAU_LIMITED != 0);
    // Expo: half stick gives less than half thrust.
    let mut cfg = Config::ZAK110;
    cfg.expo = 1.0;
    cfg.deadband = 0.0;
    cfg.rate_limit = 100.0;
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(cfg, &mut st, MODEL);
    let o = c.tick(&s(0.5), &Sensors::default());
    assert!((o.tau[0] - 0.125 * 460.0).abs() < 1e-3);
}

#[test]
fn sincos_accuracy() {
    let mut worst: f64 = 0.0;
    for i in -700_000..=700_000 {
        let x = i as f32 * 9e-6;
        let (s, c) = sincosf(x);
        let xd = x as f64;
        worst = worst
            .max((s as f64 - xd.sin()).abs())
            .max((c as f64 - xd.cos()).abs());
    }
    std::println!("sincosf max abs error {worst:e}");
    assert!(worst < 3e-7, "{worst}");
    assert!(sincosf(f32::NAN).0.is_nan());
}

const SS_MODEL: &[u8] = include_bytes!("../../../../firmware-sim/models/zak110_ss.rvnt");

pub(super) fn sensors(dvl: Option<[f32; 3]>) -> Sensors {
    Sensors {
        dvl,
        ahrs: Some(Ahrs {
            attitude: [0.0, 0.0, 0.3],
            rates: [0.0, 0.0, 0.0],
        }),
        depth: Some(5.0),
    }
}

#[test]
fn state_space_model_is_reset_at_each_fix_and_propagated_between_fixes() {
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(Config::ZAK110, &mut st, SS_MODEL);
    assert_eq!(c.model_kind(), ModelKind::StateSpace);
    assert!(matches!(c.weights(), Some(WeightsRef::StateSpace(_))));
    let full = Sticks {
        surge: 1.0,
        heave: 0.0,
        yaw: 0.0,
    };
    // Accelerate under DVL for 20 s: the estimate is the DVL.
    let fix = [0.8f32, 0.0, 0.02];
    let mut o = c.tick(&full, &sensors(Some(fix)));
    for _ in 0..200 {
        o = c.tick(&full, &sensors(Some(fix)));
    }
    assert_eq!(&o.estimate.nu[..3], &fix[..]);
    // A fix, then no DVL: the first estimate starts from the fix (the
    // state was reset to it) and moves with the model's dynamics
    // (full thrust: faster), not held.
    let fix2 = [0.5f32, 0.0, 0.0];
    let att = [0.0f32, 0.0, 0.3];
    let c_before = c.est.current;
    let o = c.tick(&full, &sensors(Some(fix2)));
    let c_after = c.est.current;
    let a = c.tick(&full, &sensors(None)).estimate.nu;
    // By hand: the corrected state was reset to the fix minus the
    // current (in the body frame), then stepped once with this tick's τ.
    let mut m = dynnet::load_state_space::<9, 4, 32, 32>(SS_MODEL)
        .unwrap()
        .model;
    let cb = ned_to_body(&att, &c_before);
    m.set_state(&[
        fix2[0] - cb[0],
        fix2[1] - cb[1],
        fix2[2] - cb[2],
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    ])
    .unwrap();
    let mut y = [0.0f32; 6];
    m.step(&o.tau, &mut y).unwrap();
    m.step(&o.tau, &mut y).unwrap();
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
    assert!(b.iter().all(|v| v.is_finite()));
    // Bad readings are rejected and never reach the state.
    let o = c.tick(&full, &sensors(Some([f32::NAN, 0.0, 0.0])));
    assert!(o.flags & flags::DVL_REJECTED != 0);
    assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
    // A blend instead of a reset: the state moves only part way.
    let mut cfg = Config::ZAK110;
    cfg.fix_gain = 0.25;
    let mut st2 = ModelStorage::placeholder();
    let mut c2 = Controller::new(cfg, &mut st2, SS_MODEL);
    let _ = c2.tick(&Sticks::default(), &sensors(Some([1.0, 0.0, 0.0])));
    let u = c2.tick(&Sticks::default(), &sensors(None)).estimate.nu[0];
    assert!((0.15..0.35).contains(&u), "blend 0.25 of a 1 m/s fix: {u}");
}

#[test]
fn corrupted_model_flags_and_sticks_still_work() {
    let mut bad = MODEL.to_vec();
    bad[100] ^= 0x55;
    let mut cfg = Config::ZAK110;
    cfg.rate_limit = 100.0;
    let mut st = ModelStorage::placeholder();
    let mut c = Controller::new(cfg, &mut st, &bad);
    assert!(!c.has_model());
    let o = c.tick(
        &Sticks {
            surge: 1.0,
            heave: 0.0,
            yaw: 0.0,
        },
        &Sensors::default(),
    );
    assert!(o.flags & flags::MODEL_INVALID != 0);
    assert_eq!(o.tau[0], 460.0);
    assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
    let mut st2 = ModelStorage::placeholder();
    let c = Controller::new(cfg, &mut st2, &[]);
    assert!(!c.has_model());
}

#[test]
fn which_states_are_measured_and_which_latent() {
    let v = ["u", "v", "w", "p", "q", "r"];
    let with = |extra: &[&'static str]| -> std::vec::Vec<&'static str> {
        v.iter().chain(extra).copied().collect()
    };
    let of = |names: &[&str]| Measured::of(names.len(), names.iter().copied());
    assert_eq!(of(&with(&[])), Some((Measured::Velocities, 0)));
    assert_eq!(of(&with(&["phi", "theta"])), Some((Measured::Euler, 0)));
    assert_eq!(
        of(&with(&["phi", "theta", "latent1", "latent2"])),
        Some((Measured::Euler, 2))
    );
    assert_eq!(
        of(&with(&["g_x", "g_y", "g_z", "latent1"])),
        Some((Measured::Gravity, 1))
    );
    assert_eq!(of(&with(&["latent1"])), Some((Measured::Velocities, 1)));
    // A state no sensor fills and no encoder starts: not flown.
    assert_eq!(of(&with(&["phi", "theta", "depth"])), None);
    assert_eq!(of(&["u", "v", "w", "p", "r", "q"]), None);
    // More states than the controller holds, or a count the names miss.
    let many = with(&["phi", "theta", "latent1", "latent2", "latent3"]);
    assert_eq!(of(&many), None);
    assert_eq!(Measured::of(9, with(&["phi", "theta"]).into_iter()), None);
    // Format-1 files carry no names: by count.
    assert_eq!(
        Measured::of(9, core::iter::empty()),
        Some((Measured::Gravity, 0))
    );
    assert_eq!(Measured::of(10, core::iter::empty()), None);
    assert_eq!(Measured::Gravity.rest()[8], 1.0);
    assert!(Measured::Euler.rest().iter().all(|v| *v == 0.0));
}

/// The demo's state-space model with `latent` latent states appended:
/// their columns of `W₁` zero when `feed_back` is false (the latent
/// states then move but do not act on the measured ones), small otherwise.
fn with_latent(latent: usize, feed_back: bool, last_name: &str) -> std::vec::Vec<u8> {
    use std::vec::Vec;
    let m: SsNet = dynnet::load_state_space(SS_MODEL).unwrap().model;
    let sh = m.shape();
    let mut p = std::vec![0.0f32; m.param_count()];
    m.to_flat(&mut p);
    let p: Vec<f64> = p.iter().map(|v| *v as f64).collect();
    let (nx, nu, h) = (sh.nx, sh.nu, sh.h);
    assert_eq!(sh.h2, 0);
    let n = nx + latent;
    let mut q = Vec::new();
    let block = |k: usize| &p[k * nx..(k + 1) * nx];
    for k in 0..2 {
        q.extend(block(k));
        q.extend(std::iter::repeat_n(if k == 0 { 0.0 } else { 1.0 }, latent));
    }
    q.extend(&p[2 * nx..2 * nx + 2 * nu]);
    q.extend(&p[2 * nx + 2 * nu..3 * nx + 2 * nu]);
    q.extend(std::iter::repeat_n(0.5, latent));
    let mut k = 3 * nx + 2 * nu;
    for j in 0..h {
        q.extend(&p[k..k + nx]);
        for l in 0..latent {
            q.push(if feed_back {
                0.05 * ((j + l) % 3) as f64 - 0.05
            } else {
                0.0
            });
        }
        q.extend(&p[k + nx..k + nx + nu]);
        k += nx + nu;
    }
    q.extend(&p[k..k + h]);
    k += h;
    q.extend(&p[k..k + nx * h]);
    for l in 0..latent {
        for j in 0..h {
            q.push(0.2 * (((j * 7 + l) % 5) as f64 - 2.0) / h as f64);
        }
    }
    k += nx * h;
    q.extend(&p[k..k + nx]);
    q.extend(std::iter::repeat_n(0.0, latent));
    k += nx;
    // The linear part, row by row (`L_x` then `L_u`): the latent states
    // neither act through it nor are acted on.
    if sh.linear {
        for i in 0..n {
            if i < nx {
                q.extend(&p[k..k + nx]);
                q.extend(std::iter::repeat_n(0.0, latent));
                q.extend(&p[k + nx..k + nx + nu]);
                k += nx + nu;
            } else {
                q.extend(std::iter::repeat_n(0.0, n + nu));
            }
        }
    }
    assert_eq!(k, p.len());
    let shape = dynnet::StateSpaceShape { nx: n, ..sh };
    assert_eq!(q.len(), shape.param_count());
    let mut states: Vec<std::string::String> = ["u", "v", "w", "p", "q", "r", "phi", "theta"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for l in 1..=latent {
        states.push(if l == latent {
            last_name.into()
        } else {
            std::format!("latent{l}")
        });
    }
    let meta = dynnet::load_state_space::<12, 4, 32, 32>(SS_MODEL)
        .unwrap()
        .meta;
    let chans = |c: &dynnet::model::Channels<'_>| {
        c.iter()
            .map(|c| dynnet::model::write::ChannelInfo::named(c.name))
            .collect()
    };
    let info = dynnet::model::write::ModelInfo {
        sample_time: meta.sample_time,
        inputs: chans(&meta.inputs),
        outputs: chans(&meta.outputs),
        states,
        current: meta.current,
        notes: "{}".into(),
    };
    dynnet::model::write::state_space_to_bytes(shape, &q, &info).unwrap()
}

#[test]
fn a_model_with_latent_states_flies_and_its_latent_states_are_its_own() {
    let run = |file: &[u8]| -> (ModelKind, std::vec::Vec<[u32; 12]>) {
        let mut storage = std::boxed::Box::new(ModelStorage::placeholder());
        let mut c = Controller::new(Config::ZAK110, &mut storage, file);
        let kind = c.model_kind();
        let rec = (0..selftest::TICKS)
            .map(|k| {
                let (sticks, sensors) = selftest::inputs(k);
                selftest::record(&c.tick(&sticks, &sensors))
            })
            .collect();
        (kind, rec)
    };
    let (kind, plain) = run(SS_MODEL);
    assert_eq!(kind, ModelKind::StateSpace);
    // Two latent states that move but do not act: the same bits as the
    // model without them (the controller neither reads them as
    // measurements nor writes measurements into them).
    let (kind, quiet) = run(&with_latent(2, false, "latent2"));
    assert_eq!(kind, ModelKind::StateSpace);
    assert_eq!(quiet, plain);
    // Acting on the measured states, they change the estimate.
    let (kind, acting) = run(&with_latent(2, true, "latent2"));
    assert_eq!(kind, ModelKind::StateSpace);
    assert_ne!(acting, plain);
    // A state that is neither measured nor latent: not flown.
    let (kind, _) = run(&with_latent(2, false, "depth"));
    assert_eq!(kind, ModelKind::None);
}
