//! The model loaders (every kind) never panic, and whatever they accept
//! is a valid model whose steps stay finite (the network's filters are
//! stable; the state-space model's state is bounded; the physics model and
//! the hybrid give finite outputs, or refuse a step that would leave the
//! finite range and keep their state). Each input is tried as is and with its
//! trailing CRC-32 recomputed, so that mutations reach the decoder and the
//! shape/finiteness/stability checks behind the CRC.
#![no_main]
use libfuzzer_sys::fuzz_target;

static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// The controller's state-space capacity (`dynnet::McuModel`'s).
const NX: usize = dynnet::MCU_STATES;

/// Samples a physics model or hybrid is stepped: fewer than the networks'
/// 64, as each of its samples may take up to `dynnet::physics::ADAPTIVE_MAX` RK4 steps at
/// full input (at 64 samples the target ran at ~1,300 executions per second).
const PHYS_SAMPLES: usize = 16;

fn check(data: &[u8]) {
    // The one loader agrees with the kind-specific ones.
    let any = dynnet::McuModel::load(data);
    let net = dynnet::load::<2, 16, 160, 1>(data);
    let ss = dynnet::load_state_space::<NX, 4, 32, 32>(data);
    let phys = dynnet::load_physics(data);
    let hyb = dynnet::load_hybrid::<NX, 4, 32, 32>(data);
    assert_eq!(
        any.is_ok(),
        net.is_ok() || ss.is_ok() || phys.is_ok() || hyb.is_ok()
    );
    if let Ok(m) = net {
        let mut net = m.network;
        let n_in = net.n_inputs();
        let n_out = net.n_outputs();
        let x = [1.0f32; 16];
        let mut y = [0.0f32; 16];
        net.reset_to_rest(&x[..n_in], &mut y[..n_out]).unwrap();
        for _ in 0..64 {
            net.step(&x[..n_in], &mut y[..n_out]).unwrap();
            assert!(y[..n_out].iter().all(|v| v.is_finite()));
        }
    }
    if let Ok(m) = ss {
        let mut ss = m.model;
        let dynnet::StateSpaceShape { nx, nu, n_out, .. } = ss.shape();
        let mut y = [0.0f32; 8];
        let mut fused = [0.5f32; NX];
        let u = [100.0f32, -50.0, 20.0, 1.0];
        for k in 0..64 {
            if k == 10 {
                let _ = ss.set_state(&[1e30f32; NX][..nx]);
            }
            ss.step(&u[..nu], &mut y[..n_out]).unwrap();
            assert!(y[..n_out].iter().all(|v| v.is_finite()));
            ss.step_state(&mut fused, &u[..nu], &mut y[..n_out])
                .unwrap();
            assert!(fused[..nx].iter().all(|v| v.is_finite()));
        }
    }
    // Full stick on every input the physics model takes, from a moving
    // and tilted state.
    let u = [1e3f32, -1e3, 1e3, -1e2, 1e2, -1e2];
    if let Ok(m) = phys {
        let p = m.model;
        let n_in = p.n_inputs();
        let mut s = p.start(&[0.5f32; 8], &u[..n_in]).unwrap();
        let mut y = [0.0f32; 6];
        for _ in 0..PHYS_SAMPLES {
            let before = s;
            let r = p.step_state(&mut s, &u[..n_in], &mut y);
            documented(r, before == s, &y);
        }
    }
    if let Ok(m) = hyb {
        let n_in = m.physics.n_inputs();
        let mut ps = m.physics.start(&[0.5f32; 8], &u[..n_in]).unwrap();
        let mut rs = dynnet::hybrid::residual_start::<f32, NX>();
        let mut y = [0.0f32; 6];
        for _ in 0..PHYS_SAMPLES {
            let before = (ps, rs);
            let r = dynnet::hybrid::step(
                &m.physics,
                &m.residual,
                m.mask,
                &mut ps,
                &mut rs,
                &u[..n_in],
                &mut y,
            );
            documented(r, before == (ps, rs), &y);
        }
    }
}

/// A physics (or hybrid) step's documented outcomes: finite outputs, or
/// `NonFiniteState` (RK4 would leave the finite range: with coefficients
/// the loader accepts, e.g. an input gain of 10⁸ N at full stick, that
/// happens within a few samples) with the state kept as it was.
fn documented(r: Result<(), dynnet::StepError>, kept: bool, y: &[f32]) {
    match r {
        Ok(()) => assert!(y.iter().all(|v| v.is_finite())),
        Err(dynnet::StepError::NonFiniteState) => assert!(kept),
        Err(e) => panic!("{e:?}"),
    }
}

fuzz_target!(|data: &[u8]| {
    check(data);
    if data.len() >= 8 {
        let mut fixed = data.to_vec();
        let n = fixed.len() - 4;
        let c = CRC.checksum(&fixed[..n]).to_le_bytes();
        fixed[n..].copy_from_slice(&c);
        check(&fixed);
    }
});
