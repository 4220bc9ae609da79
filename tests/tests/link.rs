//! The MAVLink link on the host: malformed input changes no estimate.

use rovnet_tests::link::{decode_output, malformed, reference, stream};
use rovnet_tests::workspace;

#[test]
fn malformed_input_changes_no_estimate_and_the_health_line_says_what_was_dropped() {
    let ticks = 300;
    let base = stream(ticks, |k, id| {
        (100..150).contains(&k) && id == onboard::link::ids::SCALED_PRESSURE2
    });
    let model = std::fs::read(workspace().join("firmware-sim/models/zak110_ss.rvnt")).unwrap();
    let (vc, _) = decode_output(&reference(&base, &model));
    for seed in [1u32, 0x5EED, 77] {
        let bad = malformed(&base, seed);
        let (vh, th) = decode_output(&reference(&bad, &model));
        assert_eq!(vh.len(), ticks);
        let first = vh.iter().zip(&vc).position(|(a, b)| a != b);
        assert!(
            first.is_none(),
            "seed {seed}: the estimate of tick {first:?} changed; health {th:?}"
        );
        assert!(
            th.iter().any(|t| t.contains("crc") && t.contains("junk")),
            "{th:?}"
        );
        assert!(th.iter().any(|t| t.contains("stale:baro")), "{th:?}");
    }
}
