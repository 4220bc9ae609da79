//! The hybrid model's file (kind 3): round trip, its step, and a damaged
//! or inconsistent file refused with its own reason.

use dynnet::model::write::{hybrid_to_bytes, ModelInfo};
use dynnet::physics::{Layout, PhysError};
use dynnet::{load_hybrid, load_physics, load_state_space, HostModel, LoadError, McuModel};

const SS_FILE: &[u8] = include_bytes!("../../../firmware-sim/models/zak110_ss.rvnt");

/// A zak110-like physics model on forces tau_x, tau_z, tau_n (`n_in`
/// inputs: the first of those).
fn coefficients(n_in: usize) -> Vec<f64> {
    let l = Layout::of(n_in);
    let mut p = vec![0.0; l.count()];
    p[..6].copy_from_slice(&[150.4, 205.6, 205.6, 16.2, 37.9, 37.9]);
    p[Layout::LINEAR..Layout::LINEAR + 6].copy_from_slice(&[24.9, 40.0, 242.0, 6.3, 26.8, 28.6]);
    p[Layout::QUADRATIC..Layout::QUADRATIC + 6]
        .copy_from_slice(&[250.4, 570.3, 605.0, 15.5, 67.1, 63.5]);
    p[Layout::RESTORING..Layout::RESTORING + 4].copy_from_slice(&[-21.5, 0.0, 0.0, 109.0]);
    for (j, dof) in [0usize, 2, 5].iter().enumerate().take(n_in) {
        p[Layout::GAIN + dof * n_in + j] = 1.0;
    }
    p
}

fn info() -> ModelInfo {
    ModelInfo {
        notes: "{\"kind\":\"hybrid\"}".into(),
        ..ModelInfo::named(
            0.1,
            &["tau_x", "tau_z", "tau_n"],
            &["u", "v", "w", "p", "q", "r"],
        )
    }
}

/// The residual: a state-space model file's parameters, shape and states.
fn residual() -> (dynnet::StateSpaceShape, Vec<f64>, Vec<String>) {
    let m = load_state_space::<12, 8, 64, 64>(SS_FILE).unwrap();
    let mut flat = vec![0.0f32; m.model.param_count()];
    m.model.to_flat(&mut flat);
    let states = m
        .meta
        .states
        .iter()
        .map(|s| format!("residual_{s}"))
        .collect();
    (
        m.model.shape(),
        flat.iter().map(|v| *v as f64).collect(),
        states,
    )
}

fn hybrid(mask: u8) -> Vec<u8> {
    let (shape, res, states) = residual();
    hybrid_to_bytes(3, 1, &coefficients(3), shape, &res, &states, mask, &info()).unwrap()
}

#[test]
fn round_trip_is_f32_exact_and_the_step_adds_the_masked_residual() {
    let bytes = hybrid(0b100101);
    let m = load_hybrid::<12, 8, 64, 64>(&bytes).unwrap();
    assert_eq!(m.mask, 0b100101);
    let mut flat = vec![0.0f32; m.physics.param_count()];
    m.physics.to_flat(&mut flat);
    let want: Vec<f32> = coefficients(3).iter().map(|v| *v as f32).collect();
    assert_eq!(flat, want);
    let (shape, res, states) = residual();
    assert_eq!(m.residual.shape(), shape);
    let mut flat = vec![0.0f32; m.residual.param_count()];
    m.residual.to_flat(&mut flat);
    assert_eq!(flat, res.iter().map(|v| *v as f32).collect::<Vec<_>>());
    assert_eq!(m.meta.states.len(), 8 + states.len());
    for any in [
        HostModel::load(&bytes).unwrap().kind_name(),
        McuModel::load(&bytes).unwrap().kind_name(),
    ] {
        assert_eq!(any, "hybrid");
    }
    assert!(matches!(
        load_physics(&bytes).map(|_| ()),
        Err(LoadError::WrongKind {
            found: 3,
            expected: 2
        })
    ));
    // The step: the physics model's outputs, the residual's added to
    // outputs 0, 2 and 5 only, bit for bit.
    let mut ps = m.physics.start(&[0.0; 8], &[0.0; 3]).unwrap();
    let mut rs = dynnet::hybrid::residual_start::<f32, 12>();
    let (mut ps2, mut rs2) = (ps, rs);
    let u = [300.0f32, -50.0, 20.0];
    for _ in 0..50 {
        let mut y = [0.0f32; 6];
        dynnet::hybrid::step(
            &m.physics,
            &m.residual,
            m.mask,
            &mut ps,
            &mut rs,
            &u,
            &mut y,
        )
        .unwrap();
        let (mut yp, mut yr) = ([0.0f32; 6], [0.0f32; 6]);
        m.physics.step_state(&mut ps2, &u, &mut yp).unwrap();
        m.residual.step_state(&mut rs2, &u, &mut yr).unwrap();
        for i in 0..6 {
            let want = if [0, 2, 5].contains(&i) {
                yp[i] + yr[i]
            } else {
                yp[i]
            };
            assert_eq!(y[i].to_bits(), want.to_bits(), "output {i}");
        }
    }
    // A non-finite input is refused.
    let mut y = [0.0f32; 6];
    let u = [f32::NAN, 0.0, 0.0];
    assert!(dynnet::hybrid::step(
        &m.physics,
        &m.residual,
        m.mask,
        &mut ps,
        &mut rs,
        &u,
        &mut y
    )
    .is_err());
}

#[test]
fn a_damaged_or_inconsistent_hybrid_file_is_refused_with_its_reason() {
    let bytes = hybrid(0b111111);
    let load = |b: &[u8]| load_hybrid::<12, 8, 64, 64>(b).map(|_| ()).unwrap_err();
    // Cut short: the CRC (the last 4 bytes) no longer matches; a header
    // alone is too short to be a file.
    assert_eq!(load(&bytes[..bytes.len() - 9]), LoadError::BadCrc);
    assert_eq!(load(&bytes[..6]), LoadError::Truncated);
    // One bit flipped in the residual's parameters.
    let mut bad = bytes.clone();
    let k = bytes.len() - 40;
    bad[k] ^= 0x10;
    assert_eq!(load(&bad), LoadError::BadCrc);
    // No output corrected, or one past the six.
    for mask in [0u8, 0x40] {
        assert_eq!(load(&hybrid(mask)), LoadError::HybridMask { mask });
    }
    // A residual of other inputs than the physics model's.
    let (shape, res, states) = residual();
    let mut two = info();
    two.inputs.truncate(2);
    let b = hybrid_to_bytes(2, 1, &coefficients(2), shape, &res, &states, 1, &two).unwrap();
    assert_eq!(load(&b), LoadError::HybridShape);
    // A non-finite residual weight, a negative physics damping: each
    // part's own check.
    let mut nan = res.clone();
    nan[3 * shape.nx + 2 * shape.nu + 1] = f64::NAN;
    let b = hybrid_to_bytes(3, 1, &coefficients(3), shape, &nan, &states, 1, &info()).unwrap();
    assert!(matches!(load(&b), LoadError::Network(_)));
    let mut neg = coefficients(3);
    neg[Layout::LINEAR] = -1.0;
    let b = hybrid_to_bytes(3, 1, &neg, shape, &res, &states, 1, &info()).unwrap();
    assert_eq!(
        load(&b),
        LoadError::Physics(PhysError::OutOfRange {
            index: Layout::LINEAR
        })
    );
    // The residual's state names missing.
    let b = hybrid_to_bytes(
        3,
        1,
        &coefficients(3),
        shape,
        &res,
        &states[1..],
        1,
        &info(),
    )
    .unwrap();
    assert_eq!(load(&b), LoadError::Physics(PhysError::States));
}
