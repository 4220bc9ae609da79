//! The model loader never panics, and whatever it accepts is a valid,
//! stable network whose steps stay finite. Each input is tried as is and
//! with its trailing CRC-32 recomputed, so that mutations reach the decoder
//! and the shape/finiteness/stability checks behind the CRC.
#![no_main]
use libfuzzer_sys::fuzz_target;

static CRC: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

fn check(data: &[u8]) {
    if let Ok(m) = dynnet::load::<2, 16, 160, 1>(data) {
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
