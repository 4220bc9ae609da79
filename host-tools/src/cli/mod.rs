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
use crate::error::{flag_bail, Result};

/// `cmd` with every option that takes a value (and every subcommand's)
/// taking a value that starts with `-` followed by a digit as a number:
/// `--dt -1` reaches the command's own check ("--dt must be > 0 s (got
/// -1)") instead of clap's "unexpected argument '-1'".
pub fn negative_numbers(cmd: clap::Command) -> clap::Command {
    cmd.mut_args(|a| {
        if a.get_action().takes_values() {
            a.allow_negative_numbers(true)
        } else {
            a
        }
    })
    .mut_subcommands(negative_numbers)
}

/// The value of a whole-number flag (a count, a seed): the message says
/// what is wrong with a negative or fractional number, where clap would
/// say "invalid digit found in string".
pub fn whole<T: TryFrom<u64>>(s: &str) -> std::result::Result<T, String> {
    let t = s.trim();
    match t.parse::<u64>() {
        Ok(v) => T::try_from(v).map_err(|_| format!("{t} is too large")),
        Err(_) => Err(format!("must be a whole number ≥ 0 (got {t})")),
    }
}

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
            flag_bail!("--dt", "must be > 0 s (got {dt})");
        }
        return Ok(Some(Resample::rows(dt)));
    }
    Ok(match resample {
        Some(dt) if !(dt > 0.0) || !dt.is_finite() => {
            flag_bail!("--resample", "must be > 0 s (got {dt})")
        }
        Some(dt) => {
            let max_gap = max_gap.unwrap_or(5.0 * dt);
            if !(max_gap > 0.0) {
                flag_bail!("--max-gap", "must be > 0 s (got {max_gap})");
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
    fn a_whole_number_flag_says_what_is_wrong_with_its_value() {
        assert_eq!(whole::<usize>("12"), Ok(12));
        assert_eq!(whole::<u8>("300"), Err("300 is too large".into()));
        let e = whole::<usize>("-1").unwrap_err();
        assert!(e.contains("whole number ≥ 0") && e.contains("-1"), "{e}");
        assert!(whole::<u64>("2.5").is_err());
    }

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
