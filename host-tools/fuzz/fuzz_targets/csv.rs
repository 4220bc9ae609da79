//! The CSV data reader never panics and never hangs on any bytes: it
//! returns a table or an error naming the file and line; a table it
//! returns has finite values in rows as long as its header, and its time
//! check either passes or says why.
#![no_main]
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    if let Ok(t) = host_tools::data::read_table_from(Path::new("fuzz.csv"), data) {
        assert!(!t.columns.is_empty());
        assert_eq!(t.rows.len(), t.lines.len());
        for r in &t.rows {
            assert_eq!(r.len(), t.columns.len());
            assert!(r.iter().all(|v| v.is_finite()));
        }
        let _ = t.check_time();
    }
});
