//! The log readers of `rovnet import` never panic and never hang on any
//! bytes: each of the DataFlash, MAVLink telemetry and MCAP readers
//! returns a recording or an error, and a recording's rows (on the
//! default grid, every channel it has) are finite numbers under their
//! header, or an error.
#![no_main]
use host_tools::commands::import::from_bytes;
use host_tools::import::rows::{rows, Inputs, RowOptions, Span};
use host_tools::import::{summary, LogFormat};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    for format in [LogFormat::DataFlash, LogFormat::Tlog, LogFormat::Mcap] {
        let Ok((rec, _)) = from_bytes(data, format, Path::new("fuzz.log")) else {
            continue;
        };
        let _ = summary::summary("fuzz.log", &rec, None, 0.1);
        // A coarse grid of at most ~4,000 rows: a fuzzed time stamp may
        // span millennia, and a grid of `import::rows::MAX_ROWS` rows per
        // input is legitimate work that would take the fuzzer's time.
        let (lo, hi) = rec.span;
        let dt = ((hi - lo) / 4096.0).max(1e4);
        let dt = if dt.is_finite() { dt } else { 1e4 };
        for inputs in [Inputs::Thrust, Inputs::Commands] {
            let o = RowOptions {
                dt,
                inputs,
                layout: dynamics::HEAVY_THRUSTERS,
                battery: None,
                reverse: [1, -1, 1, -1, 1, -1, 1, -1],
                velocity: None,
                span: Span::All,
            };
            if let Ok(r) = rows(&rec, &o) {
                for row in &r.rows {
                    assert_eq!(row.len(), r.columns.len());
                    assert!(row.iter().all(|v| v.is_finite()), "{:?} {row:?}", r.columns);
                }
            }
        }
    }
});
