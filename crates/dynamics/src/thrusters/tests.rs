//! The thrust table against the published values, the mixer and the
//! allocation against hand-computed forces and moments, the inverse maps,
//! the layout's validation, and no panic on any input.

use super::*;
use crate::{BLUEROV2_HEAVY, HEAVY_THRUSTERS, VECTORED_THRUSTERS};
use proptest::prelude::*;

const H: f64 = core::f64::consts::FRAC_1_SQRT_2;

fn close(a: f64, b: f64, rel: f64) -> bool {
    (a - b).abs() <= rel * b.abs().max(1e-12)
}

/// Values copied from the published spreadsheet (kgf), `docs/ardusub.md`.
#[test]
fn thrust_matches_the_published_table_to_one_percent() {
    let cases = [
        (12.0, 1100.0, -2.903_744_8),
        (12.0, 1300.0, -1.020_582),
        (12.0, 1700.0, 1.279_129_4),
        (12.0, 1900.0, 3.714_162_5),
        (16.0, 1100.0, -4.069_476_2),
        (16.0, 1300.0, -1.437_886_6),
        (16.0, 1700.0, 1.823_439_8),
        (16.0, 1900.0, 5.245_035_5),
        (16.0, 1532.0, 0.040_823_3),
    ];
    for (v, pwm, kgf) in cases {
        let got = T200::at(v).thrust(pwm) / N_PER_KGF;
        assert!(
            close(got, kgf, 0.01),
            "{v} V {pwm} µs: {got} kgf, table {kgf}"
        );
    }
    // Between tables: 15 V is the mean of 14 V (4.5238) and 16 V (5.2450).
    let got = T200::at(15.0).thrust(1900.0) / N_PER_KGF;
    assert!(close(got, 4.884_43, 0.001), "{got}");
    // Between PWM points: 1700 µs lies between 1696 (1.75994) and 1704
    // (1.87787) at 16 V, and 1698 halfway between 1696 and 1700.
    let got = T200::at(16.0).thrust(1698.0) / N_PER_KGF;
    assert!(close(got, (1.759_937 + 1.823_440) / 2.0, 0.001), "{got}");
}

#[test]
fn dead_band_and_range_are_the_tables() {
    assert_eq!(T200::at(12.0).dead_band(), (1464.0, 1536.0));
    assert_eq!(T200::at(16.0).dead_band(), (1472.0, 1528.0));
    assert_eq!(T200::at(10.0).dead_band(), (1460.0, 1540.0));
    let t = T200::at(12.0);
    for p in [1464.0, 1480.0, 1500.0, 1520.0, 1536.0] {
        assert_eq!(t.thrust(p), 0.0, "{p}");
    }
    assert!(t.thrust(1537.0) > 0.0 && t.thrust(1463.0) < 0.0);
    let (lo, hi) = t.range();
    // The 12 V table's extremes: -2.9166 kgf at 1104 µs, +3.7142 at 1900.
    assert!(close(lo / N_PER_KGF, -2.9166, 0.001), "{lo}");
    assert!(close(hi / N_PER_KGF, 3.7142, 0.001), "{hi}");
}

#[test]
fn voltage_is_clamped_and_nan_reads_as_the_weakest_table() {
    assert_eq!(T200::at(8.0), T200::at(10.0));
    assert_eq!(T200::at(25.0).thrust(1900.0), T200::at(20.0).thrust(1900.0));
    assert_eq!(T200::at(f64::NAN), T200::at(10.0));
    assert_eq!(T200::at(f64::INFINITY).volts(), 20.0);
    assert_eq!(T200::at(12.0).thrust(f64::NAN), 0.0);
    assert_eq!(T200::at(12.0).thrust(2500.0), T200::at(12.0).thrust(1900.0));
}

#[test]
fn the_inverse_map_inverts() {
    for v in [10.0, 12.0, 13.3, 16.0, 18.0, 20.0] {
        let t = T200::at(v);
        let (lo, hi) = t.range();
        for k in 1..200 {
            let f = lo + (hi - lo) * k as f64 / 200.0;
            let p = t.pwm(f);
            assert!((1100.0..=1900.0).contains(&p));
            assert!(
                (t.thrust(p) - f).abs() < 1e-9,
                "{v} V {f} N: pwm {p} gives {}",
                t.thrust(p)
            );
        }
        assert_eq!(t.pwm(0.0), 1500.0);
        // Beyond reach: the strongest PWM on that side.
        assert_eq!(t.thrust(t.pwm(hi * 2.0)), hi);
        assert_eq!(t.thrust(t.pwm(lo * 2.0)), lo);
        // Outside the dead band and away from the ends the table is
        // strictly monotonic, so PWM → thrust → PWM is the identity.
        for p in [1150.0, 1300.0, 1421.5, 1600.0, 1777.0, 1850.0] {
            assert!((t.pwm(t.thrust(p)) - p).abs() < 1e-9, "{v} V {p} µs");
        }
    }
}

fn wrench(layout: &ThrusterLayout, mixer: &Mixer, c: Command, volts: f64) -> V6 {
    let pwm = mixer.outputs(&c).map(|o| output_pwm(o) as f64);
    layout.wrench_from_pwm(&pwm, &mixer.reverse, &T200::at(volts))
}

fn assert_v6(got: V6, want: V6, what: &str) {
    for k in 0..6 {
        assert!(
            (got[k] - want[k]).abs() <= 1e-9 + 1e-9 * want[k].abs(),
            "{what}: τ[{k}] = {} (want {}); τ = {got:?}",
            got[k],
            want[k]
        );
    }
}

/// Pure surge, yaw and heave at half stick on both frames, at 16 V, by
/// hand: half stick is ±0.5 output, 1500 ± 200 µs, whose thrusts are the
/// table's a = T(1300) < 0 and b = T(1700) > 0.
#[test]
fn pure_commands_give_the_hand_computed_wrench() {
    let a = -1.437_886_6 * N_PER_KGF;
    let b = 1.823_439_8 * N_PER_KGF;
    assert!((T200::at(16.0).thrust(1300.0) - a).abs() < 1e-3);
    assert!((T200::at(16.0).thrust(1700.0) - b).abs() < 1e-3);
    let (a, b) = (T200::at(16.0).thrust(1300.0), T200::at(16.0).thrust(1700.0));
    for layout in [HEAVY_THRUSTERS, VECTORED_THRUSTERS] {
        let m = Mixer::new(layout.frame);
        let name = layout.frame.name();
        // Surge: M1, M2 at 1300 µs push (−a)(H, ∓H); M3, M4 at 1700 push
        // b(H, ±H): X = 2H(b − a), Y = 0, and the yaw moments cancel pair
        // by pair (0.232·H·a each way at the front, 0.242·H·b at the back).
        let surge = Command {
            forward: 0.5,
            ..Command::default()
        };
        let want = [2.0 * H * (b - a), 0.0, 0.0, 0.0, 0.0, 0.0];
        assert_v6(
            wrench(&layout, &m, surge, 16.0),
            want,
            &format!("{name} surge"),
        );
        // Yaw: M1, M4 at 1700, M2, M3 at 1300: the forces cancel and
        // N = (0.14 + 0.092)·H·(b − a) + (0.15 + 0.092)·H·(b − a).
        let yaw = Command {
            yaw: 0.5,
            ..Command::default()
        };
        let want = [0.0, 0.0, 0.0, 0.0, 0.0, 0.474 * H * (b - a)];
        assert_v6(wrench(&layout, &m, yaw, 16.0), want, &format!("{name} yaw"));
        // Heave up: every vertical motor at 1300 µs pushes a < 0 along +z
        // (up), and their roll and pitch moments cancel.
        let heave = Command {
            throttle: 0.5,
            ..Command::default()
        };
        let vertical = (layout.frame.motors() - 4) as f64;
        let want = [0.0, 0.0, vertical * a, 0.0, 0.0, 0.0];
        assert_v6(
            wrench(&layout, &m, heave, 16.0),
            want,
            &format!("{name} heave"),
        );
    }
    // Roll on the Heavy: M5, M7 (starboard) at 1700 push down, M6, M8 at
    // 1300 push up: K = 2·0.215·(b − a), and the T200's asymmetry leaves
    // Z = 2(a + b); pitch: the front pair M5, M6 at 1300 push up.
    let m = Mixer::new(Frame::Vectored6Dof);
    let roll = Command {
        roll: 0.5,
        ..Command::default()
    };
    let want = [0.0, 0.0, 2.0 * (a + b), 2.0 * 0.215 * (b - a), 0.0, 0.0];
    assert_v6(wrench(&HEAVY_THRUSTERS, &m, roll, 16.0), want, "roll");
    let pitch = Command {
        pitch: 0.5,
        ..Command::default()
    };
    let want = [0.0, 0.0, 2.0 * (a + b), 0.0, 2.0 * 0.118 * (b - a), 0.0];
    assert_v6(wrench(&HEAVY_THRUSTERS, &m, pitch, 16.0), want, "pitch");
}

#[test]
fn the_mixer_follows_ardusub() {
    let m6 = Mixer::new(Frame::Vectored6Dof);
    // Full forward and full yaw: M2 and M4 would need ±2, so the group
    // {yaw, forward, lateral} is scaled by 1/2.
    let c = Command {
        forward: 1.0,
        yaw: 1.0,
        ..Command::default()
    };
    assert_eq!(m6.outputs(&c), [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    // Roll and throttle share the vertical group's normalisation.
    let c = Command {
        roll: 1.0,
        throttle: 1.0,
        ..Command::default()
    };
    assert_eq!(m6.outputs(&c), [0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, -1.0]);
    // VECTORED: with throttle 0.8 and MOT_FV_CPLNG_K 1 the rear thrusters
    // (M3, M4 going ahead) are limited to 1 − 0.8 = 0.2.
    let m = Mixer::new(Frame::Vectored);
    let c = Command {
        forward: 0.5,
        throttle: 0.8,
        ..Command::default()
    };
    let out = m.outputs(&c);
    for (i, want) in [-0.5, -0.5, 0.2, 0.2, -0.8, -0.8].iter().enumerate() {
        assert!(
            (out[i] - want).abs() < 1e-12,
            "M{}: {} want {want}",
            i + 1,
            out[i]
        );
    }
    // MOT_n_DIRECTION reverses the output, and the force stays the same.
    let mut rev = Mixer::new(Frame::Vectored6Dof);
    rev.reverse = [-1, 1, -1, 1, 1, -1, -1, 1];
    let c = Command {
        forward: 0.3,
        lateral: -0.2,
        yaw: 0.1,
        throttle: 0.4,
        roll: -0.1,
        pitch: 0.2,
    };
    let (o, r) = (m6.outputs(&c), rev.outputs(&c));
    for i in 0..8 {
        assert_eq!(r[i], o[i] * rev.reverse[i] as f64);
    }
    let plain = wrench(&HEAVY_THRUSTERS, &m6, c, 14.0);
    let reversed = wrench(&HEAVY_THRUSTERS, &rev, c, 14.0);
    assert_v6(reversed, plain, "reversed motors");
    assert_eq!(Frame::from_frame_config(2), Some(Frame::Vectored6Dof));
    assert_eq!(Frame::from_frame_config(3), None);
}

#[test]
fn output_pwm_is_ardusubs() {
    assert_eq!(output_pwm(0.0), 1500);
    assert_eq!(output_pwm(1.0), 1900);
    assert_eq!(output_pwm(-1.0), 1100);
    assert_eq!(output_pwm(0.5), 1700);
    assert_eq!(output_pwm(-0.001), 1499);
    assert_eq!(output_pwm(0.0024), 1500);
    assert_eq!(output_pwm(3.0), 1900);
    assert_eq!(output_pwm(f64::NAN), 1500);
}

#[test]
fn allocation_gives_back_the_wrench() {
    let mut seed = 7u64;
    let mut next = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..50 {
        let tau: V6 = [
            80.0 * next(),
            80.0 * next(),
            100.0 * next(),
            20.0 * next(),
            10.0 * next(),
            20.0 * next(),
        ];
        // The Heavy reaches every τ.
        let f = HEAVY_THRUSTERS.allocate(&tau);
        assert_v6(HEAVY_THRUSTERS.wrench(&f), tau, "heavy");
        // The standard frame has no pitch authority (its vertical pair sits
        // on the y axis, the horizontal ones at z = 0): everything else.
        let f = VECTORED_THRUSTERS.allocate(&tau);
        let mut want = tau;
        want[4] = 0.0;
        assert_v6(VECTORED_THRUSTERS.wrench(&f), want, "vectored");
        assert_eq!(&f[6..], &[0.0, 0.0]);
        // And the PWM for it gives it back through the table.
        let t = T200::at(15.0);
        let rev = [1, -1, 1, -1, -1, 1, 1, -1];
        let (pwm, sat) = HEAVY_THRUSTERS.pwm_for(&tau, &rev, &t);
        if !sat {
            assert_v6(
                HEAVY_THRUSTERS.wrench_from_pwm(&pwm, &rev, &t),
                tau,
                "pwm_for",
            );
        }
    }
    // Pure surge needs 4 × 30.4 N at 45° for 86 N (the preset's limit).
    let f = HEAVY_THRUSTERS.allocate(&[86.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    for (i, s) in [-1.0, -1.0, 1.0, 1.0].iter().enumerate() {
        assert!((f[i] - s * 86.0 / (4.0 * H)).abs() < 1e-9, "{f:?}");
    }
    assert!(f[4..].iter().all(|x| x.abs() < 1e-9));
}

#[test]
fn layouts_are_validated() {
    HEAVY_THRUSTERS.validate().unwrap();
    VECTORED_THRUSTERS.validate().unwrap();
    BLUEROV2_HEAVY.validate_fields().unwrap();
    let mut bad = HEAVY_THRUSTERS;
    let mut list = [IDLE; MAX_MOTORS];
    list.copy_from_slice(bad.motors.as_slice());
    list[2].direction = [-H, -H, 0.0];
    bad.motors = Motors::new(&list).unwrap();
    let e = bad.validate().unwrap_err();
    assert_eq!((e.field, e.index), ("thrusters.motors", Some(2)));
    assert_eq!(e.problem, Problem::FrameMismatch { factor: 2 });
    let text = format!("{e}");
    assert!(
        text.starts_with("thrusters.motors[2]: its yaw factor"),
        "{text}"
    );
    list[2].direction = [0.5, 0.5, 0.0];
    bad.motors = Motors::new(&list).unwrap();
    assert_eq!(bad.validate().unwrap_err().problem, Problem::NotUnit);
    bad.motors = Motors::new(&list[..7]).unwrap();
    let e = bad.validate().unwrap_err();
    assert_eq!(e.problem, Problem::MotorCount { expected: 8 });
    assert!(format!("{e}").contains("mixes 8 motors (got 7)"), "{e}");
    let mut v = HEAVY_THRUSTERS;
    v.voltage = 24.0;
    let e = v.validate().unwrap_err();
    assert_eq!(e.field, "thrusters.voltage");
    assert!(format!("{e}").contains("within 10..20 (got 24)"), "{e}");
    assert!(Motors::new(&[IDLE; 9]).is_none());
}

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        -3000.0..3000.0f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    #[test]
    fn no_panic_on_any_input(
        v in any_f64(),
        p in any_f64(),
        f in any_f64(),
        c in proptest::array::uniform6(any_f64()),
        pwm in proptest::collection::vec(any_f64(), 0..10),
        rev in proptest::collection::vec(any::<i8>(), 0..10),
        pos in proptest::array::uniform3(any_f64()),
    ) {
        let t = T200::at(v);
        let thrust = t.thrust(p);
        prop_assert!(thrust.is_finite());
        let q = t.pwm(f);
        prop_assert!((1100.0..=1900.0).contains(&q));
        let _ = t.dead_band();
        let cmd = Command { roll: c[0], pitch: c[1], yaw: c[2], throttle: c[3], forward: c[4], lateral: c[5] };
        for frame in [Frame::Vectored, Frame::Vectored6Dof] {
            let mut m = Mixer::new(frame);
            m.fv_coupling = p;
            let out = m.outputs(&cmd);
            prop_assert!(out.iter().all(|o| (-1.0..=1.0).contains(o)));
            let w = output_pwm(out[0]);
            prop_assert!((1100..=1900).contains(&w));
        }
        let mut layout = HEAVY_THRUSTERS;
        let mut list = [IDLE; MAX_MOTORS];
        list.copy_from_slice(layout.motors.as_slice());
        list[0].position = pos;
        list[1].direction = [c[0], c[1], c[2]];
        layout.motors = Motors::new(&list[..(rev.len() % 9)]).unwrap();
        let _ = layout.validate();
        let _ = layout.wrench_from_pwm(&pwm, &rev, &t);
        let _ = layout.allocate(&c);
        let _ = layout.pwm_for(&c, &rev, &t);
    }
}
