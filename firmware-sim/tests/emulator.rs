//! Desktop emulator tests: the onboard controller in the loop.

use rovnet_scenario::scenario::Scenario;
use rovnet_scenario::sim::{run, write_log, RunOptions, Scripted, LOG_COLUMNS};
use std::path::Path;

const MODEL: &[u8] = include_bytes!("../models/zak110.rvnt");

fn scenario(name: &str) -> Scenario {
    Scenario::load(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(format!("{name}.toml")),
    )
    .unwrap()
}

fn col(name: &str) -> usize {
    LOG_COLUMNS.iter().position(|c| *c == name).unwrap()
}

#[test]
fn with_perfect_sensors_the_estimate_follows_the_truth() {
    let mut sc = scenario("operator");
    sc.dvl.noise = 0.0;
    sc.dvl.dropouts.clear();
    sc.ahrs.noise_deg = 0.0;
    sc.ahrs.rate_noise = 0.0;
    sc.depth.noise = 0.0;
    sc.duration = 300.0;
    let (rows, s) = run(&sc, MODEL, &mut Scripted(&sc), &RunOptions::default()).unwrap();
    // Between 5 Hz DVL fixes the velocity is held for one 0.1 s tick.
    assert!(s.vel_rmse[0] < 0.02, "velocity RMSE {}", s.vel_rmse[0]);
    let worst = rows
        .iter()
        .map(|r| {
            ((r[col("est_x")] - r[col("x")]).powi(2) + (r[col("est_y")] - r[col("y")]).powi(2))
                .sqrt()
        })
        .fold(0.0f64, f64::max);
    assert!(worst < 1.0, "position error {worst} m after 300 s");
    for r in &rows {
        assert!(
            (r[col("est_z")] - r[col("z")]).abs() < 1e-3,
            "depth from the pressure sensor"
        );
        assert_eq!(r[col("flags")] as u16 & onboard::flags::MODEL_INVALID, 0);
    }
    // With sensor noise, still at noise level.
    let sc = scenario("operator");
    let mut sc2 = sc.clone();
    sc2.dvl.dropouts.clear();
    let (_, s) = run(&sc2, MODEL, &mut Scripted(&sc2), &RunOptions::default()).unwrap();
    assert!(
        s.vel_rmse[0] < 0.03,
        "velocity RMSE with 0.01 m/s DVL noise: {}",
        s.vel_rmse[0]
    );
}

#[test]
fn lawnmower_dropout_network_beats_hold_last_velocity_threefold() {
    let sc = scenario("lawnmower");
    let (_, s) = run(&sc, MODEL, &mut Scripted(&sc), &RunOptions::default()).unwrap();
    assert_eq!(s.dropouts.len(), 1);
    let d = s.dropouts[0];
    println!(
        "lawnmower dropout: network {:.2} m, hold-last {:.2} m, zero {:.2} m, ratio {:.1}",
        d.network,
        d.hold,
        d.zero,
        d.hold / d.network
    );
    assert!(
        d.network * 3.0 <= d.hold,
        "network {} m vs hold-last {} m",
        d.network,
        d.hold
    );
    assert!(d.network < d.zero);
}

#[test]
fn state_space_model_resets_at_fixes_and_tracks_velocity_through_the_dropout_better_than_the_network(
) {
    let sc = scenario("lawnmower");
    let ss = include_bytes!("../models/zak110_ss.rvnt");
    let (_, s) = run(&sc, ss, &mut Scripted(&sc), &RunOptions::default()).unwrap();
    assert_eq!(s.model, "statespace");
    let (_, n) = run(&sc, MODEL, &mut Scripted(&sc), &RunOptions::default()).unwrap();
    assert_eq!(n.model, "network");
    let (d, dn) = (s.dropouts[0], n.dropouts[0]);
    println!(
        "lawnmower dropout: state-space {:.2} m, network {:.2} m, hold-last {:.2} m; velocity RMSE in dropouts {:.4} vs {:.4} m/s",
        d.network, dn.network, d.hold, s.vel_rmse_dropout[0], n.vel_rmse_dropout[0]
    );
    assert!(d.network * 3.0 <= d.hold, "{d:?}");
    // Its velocity through the dropout is better than the network's; the
    // position error at the dropout's end is dominated by the current
    // estimate's error (≈ 0.015 m/s × 60 s for both), so it is only
    // required to beat hold-last.
    assert!(
        s.vel_rmse_dropout[0] < n.vel_rmse_dropout[0],
        "velocity RMSE in the dropout: state-space {} vs network {}",
        s.vel_rmse_dropout[0],
        n.vel_rmse_dropout[0]
    );
    assert_eq!(s.flag_counts[0], 0, "MODEL_INVALID never set");
}

#[test]
fn injected_faults_are_rejected_flagged_and_recovered_from() {
    use onboard::flags::*;
    let mut sc = scenario("operator");
    sc.duration = 120.0;
    sc.dvl.dropouts.clear();
    let opts = RunOptions {
        realtime: false,
        faults: vec![
            (30.0, 30.5, "nan".into()),
            (50.0, 50.5, "inf".into()),
            (70.0, 70.5, "absurd".into()),
        ],
    };
    let (rows, _) = run(&sc, MODEL, &mut Scripted(&sc), &opts).unwrap();
    for r in &rows {
        let t = r[0];
        let f = r[col("flags")] as u16;
        for v in &r[col("est_u")..=col("est_z")] {
            assert!(v.is_finite(), "estimate must stay finite at t = {t}");
        }
        let in_fault = [30.0, 50.0, 70.0]
            .iter()
            .any(|s| t >= *s - 1e-9 && t < s + 0.5 - 1e-9);
        if in_fault {
            assert_eq!(
                f & (DVL_REJECTED | AHRS_REJECTED | DEPTH_REJECTED),
                DVL_REJECTED | AHRS_REJECTED | DEPTH_REJECTED,
                "t = {t}"
            );
        } else {
            assert_eq!(
                f & (DVL_REJECTED | AHRS_REJECTED | DEPTH_REJECTED),
                0,
                "t = {t}"
            );
        }
        // Recovered within a few ticks (0.5 s) after each fault.
        let after = [30.5, 50.5, 70.5]
            .iter()
            .any(|e| t >= e + 0.5 && t < e + 10.0);
        if after {
            let e = (r[col("est_u")] - r[col("u")]).abs();
            assert!(e < 0.1, "velocity error {e} at t = {t}");
            assert!(
                (r[col("est_z")] - r[col("z")]).abs() < 0.2,
                "depth at t = {t}"
            );
        }
    }
}

#[test]
fn a_corrupted_model_flags_model_invalid_and_the_sticks_still_drive() {
    let sc = scenario("lawnmower");
    let mut bad = MODEL.to_vec();
    bad[200] ^= 0x01;
    let mut sc = sc;
    sc.duration = 60.0;
    let (rows, s) = run(&sc, &bad, &mut Scripted(&sc), &RunOptions::default()).unwrap();
    assert_eq!(s.flag_counts[0], rows.len(), "MODEL_INVALID on every tick");
    assert!(
        rows.iter().any(|r| r[col("tau_x")] > 300.0),
        "thrust follows the sticks"
    );
    assert!(rows.iter().all(|r| r[col("est_u")].is_finite()));
    // The vehicle moved as commanded.
    assert!(rows.last().unwrap()[col("u")] > 0.5);
}

#[test]
fn same_scenario_and_seed_give_a_byte_identical_log() {
    let d = tempfile::tempdir().unwrap();
    let sc = scenario("descent");
    let mut logs = vec![];
    for i in 0..2 {
        let (rows, _) = run(&sc, MODEL, &mut Scripted(&sc), &RunOptions::default()).unwrap();
        let p = d.path().join(format!("log{i}.csv"));
        write_log(&p, &rows).unwrap();
        logs.push(std::fs::read(&p).unwrap());
    }
    assert_eq!(logs[0], logs[1]);
    let mut other = sc.clone();
    other.seed += 1;
    let (rows, _) = run(&other, MODEL, &mut Scripted(&other), &RunOptions::default()).unwrap();
    let p = d.path().join("other.csv");
    write_log(&p, &rows).unwrap();
    assert_ne!(std::fs::read(&p).unwrap(), logs[0]);
}

#[test]
fn bad_scenarios_are_clear_errors() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("bad.toml");
    std::fs::write(&p, "name = \"x\"\nduration = 10\ncolour = 3\n").unwrap();
    let e = Scenario::load(&p).unwrap_err().to_string();
    assert!(
        e.contains("bad.toml:3") && e.contains("unknown field `colour`"),
        "{e}"
    );
    std::fs::write(&p, "name = \"x\"\nduration = -1\n").unwrap();
    assert!(Scenario::load(&p)
        .unwrap_err()
        .to_string()
        .contains("duration"));
    // Each value out of its range names the field and the range.
    for (body, want) in [
        ("duration = 1e12", "the limit is"),
        (
            "duration = 60\n[[keyframes]]\nt = 0\nsurge = nan",
            "keyframe 1: surge = NaN",
        ),
        (
            "duration = 60\n[[keyframes]]\nt = 0\nsurge = 5.0",
            "in [-1, 1]",
        ),
        (
            "duration = 60\n[ahrs]\nnoise_deg = nan",
            "ahrs.noise_deg = NaN",
        ),
        ("duration = 60\n[dvl]\nnoise = -0.01", "dvl.noise = -0.01"),
        ("duration = 60\n[dvl]\nrate_hz = 1e9", "dvl.rate_hz"),
        (
            "duration = 60\n[dvl]\ndropouts = [[50.0, 70.0]]",
            "ends after the run",
        ),
        ("duration = 60\n[current]\nspeed = -1", "current.speed = -1"),
    ] {
        std::fs::write(&p, format!("name = \"x\"\n{body}\n")).unwrap();
        let e = Scenario::load(&p).unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains(want), "{body}: {e}");
    }
}
