//! Loading sequences: columns, current modes, resampling and gaps.

use super::*;

#[test]
fn resampling_holds_inputs_interpolates_states_and_splits_gaps() {
    // columns: t, tau, u
    let rows = vec![
        vec![0.0, 1.0, 0.0],
        vec![0.07, 2.0, 0.7],
        vec![0.21, 3.0, 2.1],
        vec![0.30, 4.0, 3.0],
        vec![5.0, 5.0, 0.0], // after a 4.7 s gap
        vec![5.25, 6.0, 1.0],
    ];
    let segs = resample_rows(
        &rows,
        0,
        &[1],
        &[],
        Resample {
            rows_are_samples: false,
            dt: 0.1,
            max_gap: 1.0,
        },
    );
    assert_eq!(segs.len(), 2);
    let a = &segs[0];
    assert_eq!(a.len(), 4); // 0, 0.1, 0.2, 0.3
    assert_eq!(a[1][1], 2.0); // held from t = 0.07
    assert!((a[1][2] - 1.0).abs() < 1e-12); // u interpolated
    assert!((a[2][2] - 2.0).abs() < 1e-12);
    assert_eq!(a[2][1], 2.0);
    assert_eq!(a[3][1], 4.0);
    let b = &segs[1];
    assert_eq!(b.len(), 3); // 5.0, 5.1, 5.2
    assert!((b[2][2] - 0.8).abs() < 1e-12);
}

#[test]
fn resampling_interpolates_angles_the_short_way_round() {
    // columns: t, phi; φ goes from 3.1 to −3.1 (0.083 rad the short way).
    let rows = vec![vec![0.0, 3.1], vec![0.2, -3.1]];
    let r = Resample {
        rows_are_samples: false,
        dt: 0.1,
        max_gap: 1.0,
    };
    let segs = resample_rows(&rows, 0, &[], &[1], r);
    let mid = segs[0][1][1];
    assert!(
        mid.abs() > 3.1 && mid.abs() <= std::f64::consts::PI,
        "{mid}"
    );
    // Linear interpolation would have gone through 0.
    let lin = resample_rows(&rows, 0, &[], &[], r);
    assert!(lin[0][1][1].abs() < 1e-12);
}
