//! The command line: the arguments of each command (clap derive) and
//! their conversion into the plain configs the library runs
//! ([`crate::commands`]). Nothing here reads data or trains.

pub mod bench_data;
pub mod demo;
pub mod evaluate;
pub mod import;
pub mod net;
pub mod simulate;
pub mod train;

use crate::data::sequences::Resample;
use crate::error::{bail, Result};

/// The sampling `--dt`, `--resample` and `--max-gap` ask for: rows `dt`
/// apart, resampling to `resample` (gaps over `max_gap`, default 5·DT,
/// split the log), or `None`, the files' own regular time column.
pub fn sampling(
    dt: Option<f64>,
    resample: Option<f64>,
    max_gap: Option<f64>,
) -> Result<Option<Resample>> {
    if let Some(dt) = dt {
        if !(dt > 0.0) || !dt.is_finite() {
            bail!("--dt must be > 0 s (got {dt})");
        }
        return Ok(Some(Resample::rows(dt)));
    }
    Ok(match resample {
        Some(dt) if !(dt > 0.0) || !dt.is_finite() => bail!("--resample must be > 0 s (got {dt})"),
        Some(dt) => {
            let max_gap = max_gap.unwrap_or(5.0 * dt);
            if !(max_gap > 0.0) {
                bail!("--max-gap must be > 0 s (got {max_gap})");
            }
            Some(Resample {
                dt,
                max_gap,
                rows_are_samples: false,
            })
        }
        None => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sampling_flags_become_one_resample_or_an_error_naming_the_flag() {
        assert!(sampling(None, None, None).unwrap().is_none());
        let r = sampling(Some(0.5), None, None).unwrap().unwrap();
        assert!(r.rows_are_samples && r.dt == 0.5);
        let r = sampling(None, Some(0.1), None).unwrap().unwrap();
        assert!(!r.rows_are_samples && (r.max_gap - 0.5).abs() < 1e-12);
        let r = sampling(None, Some(0.1), Some(2.0)).unwrap().unwrap();
        assert_eq!(r.max_gap, 2.0);
        for (dt, rs, gap, flag) in [
            (Some(-1.0), None, None, "--dt"),
            (Some(f64::NAN), None, None, "--dt"),
            (None, Some(0.0), None, "--resample"),
            (None, Some(0.1), Some(0.0), "--max-gap"),
        ] {
            let e = sampling(dt, rs, gap).unwrap_err().to_string();
            assert!(e.contains(flag), "{e}");
        }
    }
}
