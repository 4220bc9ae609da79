//! The model loaders (both kinds) never panic, and whatever they accept
//! is a valid model whose steps stay finite (the network's filters are
//! stable; the state-space model's state is bounded). Each input is tried as is and
//! with its trailing CRC-32 recomputed, so that mutations reach the decoder
//! and the shape/finiteness/stability checks behind the CRC.
#![no_main]
use libfuzzer_sys::fuzz_target;

static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn check(data: &[u8]) {
    // The one loader agrees with the kind-specific ones.
    let any = dynnet::McuModel::load(data);
    let net = dynnet::load::<2, 16, 160, 1>(data);
    let ss = dynnet::load_state_space::<9, 4, 32, 32>(data);
    assert_eq!(any.is_ok(), net.is_ok() || ss.is_ok());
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
        let mut fused = [0.5f32; 9];
        let u = [100.0f32, -50.0, 20.0, 1.0];
        for k in 0..64 {
            if k == 10 {
                let _ = ss.set_state(&[1e30f32; 9][..nx]);
            }
            ss.step(&u[..nu], &mut y[..n_out]).unwrap();
            assert!(y[..n_out].iter().all(|v| v.is_finite()));
            ss.step_state(&mut fused, &u[..nu], &mut y[..n_out]).unwrap();
            assert!(fused[..nx].iter().all(|v| v.is_finite()));
        }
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
