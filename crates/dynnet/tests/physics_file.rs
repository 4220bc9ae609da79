//! The physics model's file (kind 2): round trip, its own checks, one
//! loader for every kind.

use dynnet::model::write::{physics_to_bytes, ModelInfo};
use dynnet::physics::{Layout, PhysError, PHYS_STATE_NAMES};
use dynnet::{load, load_physics, load_state_space, HostModel, LoadError, McuModel};

/// A zak110-like model on forces tau_x, tau_z, tau_n.
fn coefficients() -> Vec<f64> {
    let l = Layout::of(3);
    let mut p = vec![0.0; l.count()];
    p[..6].copy_from_slice(&[150.4, 205.6, 205.6, 16.2, 37.9, 37.9]);
    p[Layout::COUPLING + 2] = 5.5;
    p[Layout::LINEAR..Layout::LINEAR + 6].copy_from_slice(&[24.9, 40.0, 242.0, 6.3, 26.8, 28.6]);
    p[Layout::QUADRATIC..Layout::QUADRATIC + 6]
        .copy_from_slice(&[250.4, 570.3, 605.0, 15.5, 67.1, 63.5]);
    p[Layout::RESTORING..Layout::RESTORING + 4].copy_from_slice(&[-21.5, 0.0, 0.0, 109.0]);
    for (j, dof) in [0usize, 2, 5].iter().enumerate() {
        p[Layout::GAIN + dof * 3 + j] = 1.0;
    }
    p
}

fn info() -> ModelInfo {
    ModelInfo {
        notes: "{\"kind\":\"physics\"}".into(),
        ..ModelInfo::named(
            0.1,
            &["tau_x", "tau_z", "tau_n"],
            &["u", "v", "w", "p", "q", "r"],
        )
    }
}

#[test]
fn round_trip_is_f32_exact_and_every_loader_knows_the_kind() {
    let c = coefficients();
    let bytes = physics_to_bytes(3, 2, &c, &info()).unwrap();
    let m = load_physics(&bytes).unwrap();
    assert_eq!(m.model.n_inputs(), 3);
    assert_eq!(m.model.substeps(), 2);
    let mut flat = vec![0.0f32; m.model.param_count()];
    m.model.to_flat(&mut flat);
    let want: Vec<f32> = c.iter().map(|v| *v as f32).collect();
    assert_eq!(flat, want);
    assert!(m.meta.states.iter().eq(PHYS_STATE_NAMES));
    assert!(m.model.validate().is_ok());
    for any in [
        HostModel::load(&bytes).unwrap().kind_name(),
        McuModel::load(&bytes).unwrap().kind_name(),
    ] {
        assert_eq!(any, "physics");
    }
    // The other kinds' loaders name the kind they found.
    assert_eq!(
        load::<2, 16, 160, 1>(&bytes).map(|_| ()).unwrap_err(),
        LoadError::WrongKind {
            found: 2,
            expected: 0
        }
    );
    assert!(matches!(
        load_state_space::<12, 8, 64, 64>(&bytes).map(|_| ()),
        Err(LoadError::WrongKind { found: 2, .. })
    ));
}

#[test]
fn bad_coefficients_and_names_are_refused_with_their_reason() {
    let mut c = coefficients();
    c[Layout::LINEAR + 1] = -3.0;
    let bytes = physics_to_bytes(3, 1, &c, &info()).unwrap();
    assert_eq!(
        load_physics(&bytes).map(|_| ()).unwrap_err(),
        LoadError::Physics(PhysError::OutOfRange {
            index: Layout::LINEAR + 1
        })
    );
    // Outputs other than u v w p q r.
    let mut other = info();
    other.outputs[5].name = "yaw".into();
    let bytes = physics_to_bytes(3, 1, &coefficients(), &other).unwrap();
    assert_eq!(
        load_physics(&bytes).map(|_| ()).unwrap_err(),
        LoadError::Physics(PhysError::States)
    );
    // A parameter block of the wrong length.
    let bytes = physics_to_bytes(3, 1, &coefficients()[1..], &info()).unwrap();
    assert_eq!(
        load_physics(&bytes).map(|_| ()).unwrap_err(),
        LoadError::ParamBytes
    );
    // Too many sub-steps.
    let bytes = physics_to_bytes(3, 17, &coefficients(), &info()).unwrap();
    assert_eq!(
        load_physics(&bytes).map(|_| ()).unwrap_err(),
        LoadError::Physics(PhysError::Substeps)
    );
    // A corrupted byte is a CRC error, as for every kind.
    let mut bytes = physics_to_bytes(3, 1, &coefficients(), &info()).unwrap();
    let n = bytes.len();
    bytes[n / 2] ^= 1;
    assert_eq!(
        load_physics(&bytes).map(|_| ()).unwrap_err(),
        LoadError::BadCrc
    );
}

/// A model the loader accepts whose input map gives 3.7·10⁸ N at full stick
/// (as the load fuzz target found in a mutated hybrid): within a few
/// samples its RK4 step would leave the finite range. The step refuses
/// it (`NonFiniteState`) and keeps the state, outputs stay finite, and the
/// model steps on from the kept state.
#[test]
fn a_step_that_would_leave_the_finite_range_is_refused_and_the_state_kept() {
    let mut c = coefficients();
    // tau_z's gain on heave.
    c[Layout::GAIN + 2 * 3 + 1] = 3.7e5;
    let bytes = physics_to_bytes(3, 1, &c, &info()).unwrap();
    let p = load_physics(&bytes).unwrap().model;
    let u = [1e3f32, 1e3, 1e3];
    let mut s = p.start(&[0.5f32; 8], &u).unwrap();
    let mut y = [0.0f32; 6];
    let mut refused = 0;
    for _ in 0..16 {
        let before = s;
        match p.step_state(&mut s, &u, &mut y) {
            Ok(()) => {}
            Err(dynnet::StepError::NonFiniteState) => {
                refused += 1;
                assert_eq!(s, before);
            }
            Err(e) => panic!("{e:?}"),
        }
        assert!(y.iter().all(|v| v.is_finite()), "{y:?}");
        assert!(s.x.iter().all(|v| v.is_finite()), "{:?}", s.x);
    }
    assert!(refused > 0, "the step never left the finite range");
}
