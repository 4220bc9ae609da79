//! The CSV readers never panic and never hang on any bytes: the data
//! reader returns a table or an error naming the file and line (a table it
//! returns has finite values in rows as long as its header, and its time
//! check either passes or says why); the reader of the public benchmarks'
//! published files (`rovnet bench-data`) returns the columns asked for,
//! all as long as each other and finite, or an error naming the line.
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
    // The benchmark reader, on the columns the header names (the first
    // two, or one), as bench-data asks for a benchmark's.
    if let Ok(text) = std::str::from_utf8(data) {
        let header: Vec<String> = text
            .lines()
            .next()
            .unwrap_or_default()
            .split(',')
            .map(|h| h.trim().trim_matches('"').to_string())
            .filter(|h| !h.is_empty())
            .take(2)
            .collect();
        let names: Vec<&str> = header.iter().map(String::as_str).collect();
        let path = Path::new("bench.csv");
        if let Ok(cols) = host_tools::data::bench::columns_of(path, text, &names) {
            assert_eq!(cols.len(), names.len());
            assert!(cols.windows(2).all(|w| w[0].len() == w[1].len()));
            assert!(cols.iter().flatten().all(|v| v.is_finite()));
        }
    }
});
