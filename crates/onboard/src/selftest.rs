//! The self-test input sequence that the MCU image runs and that the host
//! test replays through the same code to compare outputs bit for bit:
//! operator-like sticks, DVL at 5 Hz with a dropout, AHRS, depth, and a few
//! injected bad readings. Pure `f32`/`libm` arithmetic, so it is the same on
//! every target.

use super::{Ahrs, Sensors, Sticks};

/// Ticks in the sequence (60 s at 10 Hz).
pub const TICKS: usize = 600;
/// DVL dropout, ticks `[start, end)`.
pub const DROPOUT: (usize, usize) = (250, 400);

/// The values of an [`Output`](super::Output) that the MCU prints and
/// the host compares: τ, u v w r, position, current north, flags — as
/// exact `f32` bit patterns.
pub fn record(o: &super::Output) -> [u32; 12] {
    let e = &o.estimate;
    [
        o.tau[0].to_bits(),
        o.tau[1].to_bits(),
        o.tau[2].to_bits(),
        e.nu[0].to_bits(),
        e.nu[1].to_bits(),
        e.nu[2].to_bits(),
        e.nu[5].to_bits(),
        e.position[0].to_bits(),
        e.position[1].to_bits(),
        e.position[2].to_bits(),
        e.current[0].to_bits(),
        o.flags as u32,
    ]
}

/// Inputs of tick `k`.
pub fn inputs(k: usize) -> (Sticks, Sensors) {
    let t = k as f32 * 0.1;
    let step = |period: usize, levels: &[f32]| levels[(k / period) % levels.len()];
    let sticks = Sticks {
        surge: step(53, &[0.0, 0.8, 0.8, 0.3, -0.4, 0.9]),
        heave: step(71, &[0.0, 0.5, -0.3, 0.0]),
        yaw: step(37, &[0.0, 0.0, 0.6, 0.0, -0.5, 0.0]),
    };
    // onboard's own sincosf, so that the image links no libm
    // trigonometry (arguments up to 18 rad: accurate enough for a
    // test signal, and the host computes the same bits).
    let sin = |x: f32| super::sincosf(x).0;
    let cos = |x: f32| super::sincosf(x).1;
    let u = 0.9 * sin(0.05 * t) + 0.2;
    let v = 0.1 * sin(0.13 * t);
    let w = 0.2 * cos(0.07 * t);
    let in_drop = k >= DROPOUT.0 && k < DROPOUT.1;
    let mut dvl = (k.is_multiple_of(2) && !in_drop).then_some([u, v, w]);
    if k == 120 {
        dvl = Some([f32::NAN, 0.0, 0.0]);
    }
    let mut ahrs = Ahrs {
        attitude: [0.02 * sin(0.3 * t), -0.03 * cos(0.2 * t), 0.01 * t],
        rates: [0.0, 0.0, 0.01],
    };
    if k == 121 {
        ahrs.attitude[0] = f32::INFINITY;
    }
    let mut depth = 20.0 + 0.05 * t;
    if k == 122 {
        depth = 1e9;
    }
    (
        sticks,
        Sensors {
            dvl,
            ahrs: Some(ahrs),
            depth: Some(depth),
        },
    )
}
