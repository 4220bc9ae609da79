//! The link's output (the estimate's covariance, when it is sent, the
//! health line), its thrust tables, and the controller's estimate.

use super::tests::Lin;
use super::*;

/// The controller's output of a tick, with the DVL flags the link reads.
pub(super) fn out(flags: u16) -> Output {
    Output {
        flags,
        ..Default::default()
    }
}

fn vision(frames: &[u8]) -> Vec<(u64, [f32; 9], u8)> {
    let mut p = Parser::new();
    let mut d = Drops::default();
    let mut v = vec![];
    let mut rest = frames;
    while !rest.is_empty() {
        let n = p.push(rest, &mut d);
        rest = &rest[n..];
        while let Some(f) = p.next_frame(&mut d) {
            if f.msgid == ids::VISION_SPEED_ESTIMATE {
                let q = f.padded();
                let g = |i: usize| f32::from_le_bytes([q[i], q[i + 1], q[i + 2], q[i + 3]]);
                let mut c = [0f32; 9];
                for (k, x) in c.iter_mut().enumerate() {
                    *x = g(20 + 4 * k);
                }
                let t = u64::from_le_bytes(q[..8].try_into().unwrap());
                v.push((t, c, q[56]));
            }
        }
    }
    v
}

#[test]
fn the_covariance_grows_through_a_dropout_and_resets_at_a_fix() {
    let cfg = LinkConfig {
        clock: Clock::External,
        health_every: 0,
        ..LinkConfig::DEFAULT
    };
    let mut link = Link::new(cfg, Lin);
    let mut sent = heapless::Vec::<u8, 4096>::new();
    let fix = Inputs {
        sensors: Sensors {
            dvl: Some([0.1, 0.0, 0.0]),
            ..Default::default()
        },
        ..Default::default()
    };
    // A fix, 10 ticks without (the last 5 stale), a fix.
    link.had_fix = true;
    link.emit(&fix, &out(0), &mut sent);
    for k in 0..10 {
        let i = link.inputs();
        link.emit(
            &i,
            &out(if k >= 5 { flags::DVL_STALE } else { 0 }),
            &mut sent,
        );
    }
    link.had_fix = true;
    link.emit(&fix, &out(0), &mut sent);
    let v = vision(&sent);
    assert_eq!(v.len(), 12);
    let var: Vec<f32> = v.iter().map(|x| x.1[0]).collect();
    assert_eq!(var[0], cfg.fix_variance);
    for k in 1..11 {
        assert!(var[k] > var[k - 1], "{var:?}");
        assert_eq!(v[k].1[4], var[k]);
        assert_eq!(v[k].1[1], 0.0);
    }
    let want = cfg.fix_variance + cfg.variance_growth * 1.0;
    assert!((var[10] - want).abs() < 1e-6, "{} {want}", var[10]);
    assert_eq!(var[11], cfg.fix_variance);
    // The fix that ends the stale stretch counts a reset.
    assert_eq!(v[10].2, 0);
    assert_eq!(v[11].2, 1);
}

#[test]
fn during_dropout_only_sends_while_stale() {
    let cfg = LinkConfig {
        emit: Emit::DuringDropout,
        clock: Clock::External,
        health_every: 3,
        ..LinkConfig::DEFAULT
    };
    let mut link = Link::new(cfg, Lin);
    let mut sent = heapless::Vec::<u8, 4096>::new();
    for k in 0..6 {
        let i = link.inputs();
        link.emit(
            &i,
            &out(if k >= 4 { flags::DVL_STALE } else { 0 }),
            &mut sent,
        );
    }
    assert_eq!(vision(&sent).len(), 2);
    let mut p = Parser::new();
    let mut d = Drops::default();
    p.push(&sent, &mut d);
    let mut texts = vec![];
    while let Some(f) = p.next_frame(&mut d) {
        if f.msgid == ids::STATUSTEXT {
            let q = f.padded();
            let end = q[1..51].iter().position(|b| *b == 0).unwrap_or(50);
            texts.push((q[0], String::from_utf8(q[1..1 + end].to_vec()).unwrap()));
        }
    }
    // Nothing was received at all: every sensor is stale, a warning.
    assert_eq!(texts.len(), 2, "{texts:?}");
    assert_eq!(texts[0].0, 4);
    assert_eq!(texts[0].1, "RN 0f stale:att,baro,servo,dvl,imu");
}

#[test]
fn the_health_line_names_what_was_dropped() {
    let d = Drops {
        frames: 95,
        crc: 2,
        junk: 40,
        old: 3,
        ..Default::default()
    };
    let l = health::line(&d, stale::DVL | stale::SERVO);
    assert_eq!(&l.0[..], b"RN 95f crc2 junk40 old3 stale:servo,dvl");
    let all = Drops {
        frames: u32::MAX,
        junk: u32::MAX,
        crc: u32::MAX,
        size: u32::MAX,
        unknown: u32::MAX,
        old: u32::MAX,
        own: u32::MAX,
        dvl_invalid: u32::MAX,
        overflow: u32::MAX,
        clock_jumps: u32::MAX,
    };
    // Cut at 50 characters, never a panic.
    assert_eq!(health::line(&all, 0xFF).0.len(), 50);
}

#[test]
fn the_thruster_tables_give_dynamics_wrench() {
    use dynamics::thrusters::{Command, Mixer, T200};
    let layout = dynamics::HEAVY_THRUSTERS;
    let map = thrusters::Thrusters::of(&layout);
    let mixer = Mixer::new(layout.frame);
    let t200 = T200::at(layout.voltage);
    for c in [
        Command {
            forward: 0.6,
            ..Default::default()
        },
        Command {
            yaw: -0.4,
            ..Default::default()
        },
        Command {
            throttle: 0.5,
            forward: -0.2,
            lateral: 0.3,
            ..Default::default()
        },
    ] {
        let out = mixer.outputs(&c);
        let mut pwm = [0u16; 16];
        for i in 0..8 {
            pwm[i] = dynamics::thrusters::output_pwm(out[i]);
        }
        let p64: Vec<f64> = pwm[..8].iter().map(|p| *p as f64).collect();
        let want = layout.wrench_from_pwm(&p64, &mixer.reverse, &t200);
        let got = map.wrench(&pwm).unwrap();
        for k in 0..6 {
            assert!(
                (got[k] as f64 - want[k]).abs() < 0.02 + 1e-3 * want[k].abs(),
                "{c:?} axis {k}: {} vs {}",
                got[k],
                want[k]
            );
        }
    }
    // Pure surge: X only.
    let out = mixer.outputs(&Command {
        forward: 1.0,
        ..Default::default()
    });
    let mut pwm = [0u16; 16];
    for i in 0..8 {
        pwm[i] = dynamics::thrusters::output_pwm(out[i]);
    }
    let w = map.wrench(&pwm).unwrap();
    assert!(
        w[0] > 100.0 && w[1].abs() < 1e-3 && w[5].abs() < 1e-3,
        "{w:?}"
    );
    // An output not sent: no wrench.
    pwm[3] = 0;
    assert!(map.wrench(&pwm).is_none());
}

#[test]
fn estimate_with_the_ticks_thrust_computes_what_the_tick_computes() {
    let model = include_bytes!("../../../../firmware-sim/models/zak110_ss.rvnt");
    let mut sa = crate::ModelStorage::placeholder();
    let mut sb = crate::ModelStorage::placeholder();
    let mut a = crate::Controller::new(crate::Config::ZAK110, &mut sa, model);
    let mut b = crate::Controller::new(crate::Config::ZAK110, &mut sb, model);
    assert!(a.has_model() && b.has_model());
    for k in 0..crate::selftest::TICKS {
        let (sticks, sensors) = crate::selftest::inputs(k);
        let oa = a.tick(&sticks, &sensors);
        let ob = b.estimate(oa.tau, &sensors);
        assert_eq!(
            crate::selftest::record(&oa)[..11],
            crate::selftest::record(&ob)[..11],
            "tick {k}"
        );
        // The tick's own flags about the sticks and the thrust limit aside.
        let f = flags::TAU_LIMITED | flags::STICK_REJECTED;
        assert_eq!(oa.flags & !f, ob.flags & !f, "tick {k}");
    }
    // A thrust that is not finite is rejected as zero, and flagged.
    let o = b.estimate([f32::NAN, 1.0, 0.0], &Sensors::default());
    assert!(o.flags & flags::THRUST_REJECTED != 0);
    assert_eq!(o.tau, [0.0; 3]);
    assert!(o.estimate.nu.iter().all(|v| v.is_finite()));
}
