//! The model loader never panics, and whatever it accepts is a valid,
//! stable network whose steps stay finite.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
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
});
