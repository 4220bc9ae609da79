//! The signals a model connects: column names, their units and training
//! ranges, and how they go into the model file's typed metadata.

use crate::data::sequences::CurrentMode;
use crate::data::sequences::Sequence;
use crate::error::{bail, Result};
use dynnet::model::write::ChannelInfo;
use dynnet::CurrentUse;
use std::path::PathBuf;

/// The SI unit of a column rovnet knows by name (`""` when unknown).
pub fn unit_of(name: &str) -> &'static str {
    match name {
        "u" | "v" | "w" | "current_bx" | "current_by" | "current_bz" => "m/s",
        "p" | "q" | "r" => "rad/s",
        "phi" | "theta" | "psi" => "rad",
        "g_x" | "g_y" | "g_z" => "1",
        "n" | "e" | "d" | "x" | "y" | "z" => "m",
        "tau_x" | "tau_y" | "tau_z" => "N",
        "tau_k" | "tau_m" | "tau_n" => "N·m",
        _ => "",
    }
}

/// A unit as a figure or table shows it: `[m/s]`, `(unitless)`, or
/// nothing when unknown.
pub fn unit_label(unit: &str) -> String {
    match unit {
        "" => String::new(),
        "1" => "(unitless)".into(),
        u => format!("[{u}]"),
    }
}

/// Units the user gave on the command line, as `name:unit`.
pub type UnitOverrides = Vec<(String, String)>;

/// Splits `name[:unit]` items into the names and the units given.
pub fn split_units(list: &[String], option: &str) -> Result<(Vec<String>, UnitOverrides)> {
    let mut names = Vec::with_capacity(list.len());
    let mut units = vec![];
    for item in list {
        let (name, unit) = match item.split_once(':') {
            Some((n, u)) => (n.trim(), Some(u.trim())),
            None => (item.trim(), None),
        };
        if name.is_empty() {
            bail!("{option}: an empty column name in {:?}", list.join(","));
        }
        if names.iter().any(|n| n == name) {
            bail!("{option}: column {name} is named twice");
        }
        if let Some(u) = unit {
            units.push((name.to_string(), u.to_string()));
        }
        names.push(name.to_string());
    }
    Ok((names, units))
}

/// Each input's and each target's (min, max) over the training data.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Ranges {
    /// Per input column.
    pub inputs: Vec<[f64; 2]>,
    /// Per target column (outputs, then any further states).
    pub targets: Vec<[f64; 2]>,
}

impl Ranges {
    /// The ranges of `seqs`' inputs `x` and targets `y`.
    pub fn of(seqs: &[Sequence]) -> Ranges {
        let fold = |rows: &mut dyn Iterator<Item = &Vec<f64>>| {
            let mut out: Vec<[f64; 2]> = vec![];
            for r in rows {
                if out.is_empty() {
                    out = vec![[f64::INFINITY, f64::NEG_INFINITY]; r.len()];
                }
                for (o, v) in out.iter_mut().zip(r) {
                    o[0] = o[0].min(*v);
                    o[1] = o[1].max(*v);
                }
            }
            out
        };
        Ranges {
            inputs: fold(&mut seqs.iter().flat_map(|s| &s.x)),
            targets: fold(&mut seqs.iter().flat_map(|s| &s.y)),
        }
    }

    /// Each target's largest magnitude.
    pub fn target_absmax(&self) -> Vec<f64> {
        self.targets
            .iter()
            .map(|[lo, hi]| lo.abs().max(hi.abs()))
            .collect()
    }
}

/// The model file's channels for `names`: the unit the user gave, else
/// the unit known by name — except that a `tau_*` column whose training
/// values all lie in [-1, 1] is taken as a unitless stick command (a note
/// says so); the range from the data.
pub fn channels(names: &[String], ranges: &[[f64; 2]], units: &UnitOverrides) -> Vec<ChannelInfo> {
    let mut unitless = vec![];
    let out = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let range = ranges.get(i).copied().filter(|[lo, hi]| lo <= hi);
            let given = units
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, u)| u.clone());
            let unit = given.unwrap_or_else(|| {
                let command = name.starts_with("tau_")
                    && range.is_some_and(|[lo, hi]| lo >= -1.0 && hi <= 1.0);
                if command {
                    unitless.push(name.as_str());
                    "1".into()
                } else {
                    unit_of(name).into()
                }
            });
            ChannelInfo {
                name: name.clone(),
                unit,
                range: range.map(|[lo, hi]| [lo as f32, hi as f32]),
            }
        })
        .collect();
    if !unitless.is_empty() {
        eprintln!(
            "note: {} stay within [-1, 1] in the training data: recorded as unitless commands (give a unit as e.g. --inputs {}:N to say otherwise)",
            unitless.join(", "),
            unitless[0]
        );
    }
    out
}

/// How the current entered training, as the model file records it: the
/// water-relative mode only when every training file has current columns.
pub fn current_use(mode: CurrentMode, train: &[PathBuf]) -> Result<CurrentUse> {
    Ok(match mode {
        CurrentMode::Input => CurrentUse::Input,
        CurrentMode::Ignore => CurrentUse::Ignored,
        CurrentMode::Relative => {
            let mut all = !train.is_empty();
            for p in train {
                let header = crate::data::read_header(p)?;
                all &= crate::data::CURRENT_COLUMNS
                    .iter()
                    .all(|c| header.iter().any(|h| h == c));
            }
            if all {
                CurrentUse::Relative
            } else {
                CurrentUse::Ignored
            }
        }
    })
}

/// The degree of freedom an input named `tau_*` drives (surge 0 … yaw 5).
pub fn dof_of(name: &str) -> Option<usize> {
    crate::data::TAU_COLUMNS.iter().position(|c| *c == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_from_the_command_line_win_and_names_are_checked() {
        let list: Vec<String> = ["tau_x:1", "y : V", "tau_n"].map(String::from).to_vec();
        let (names, units) = split_units(&list, "--inputs").unwrap();
        assert_eq!(names, ["tau_x", "y", "tau_n"]);
        assert_eq!(
            units,
            [("tau_x".into(), "1".into()), ("y".into(), "V".into())]
        );
        let twice: Vec<String> = ["a", "a:V"].map(String::from).to_vec();
        assert!(split_units(&twice, "--outputs")
            .unwrap_err()
            .to_string()
            .contains("named twice"));
        assert!(split_units(&[":V".into()], "--outputs").is_err());
    }

    #[test]
    fn sticks_in_unit_range_are_unitless_and_thrusts_keep_newtons() {
        let names: Vec<String> = ["tau_x", "tau_z", "u", "volts"].map(String::from).to_vec();
        let ranges = [[-1.0, 1.0], [-80.0, 60.0], [-0.5, 1.2], [0.0, 3.3]];
        let c = channels(&names, &ranges, &vec![("volts".into(), "V".into())]);
        let units: Vec<&str> = c.iter().map(|c| c.unit.as_str()).collect();
        assert_eq!(units, ["1", "N", "m/s", "V"]);
        assert_eq!(c[1].range, Some([-80.0, 60.0]));
        assert_eq!(unit_label("1"), "(unitless)");
        assert_eq!(unit_label("N·m"), "[N·m]");
        assert_eq!(unit_label(""), "");
    }

    #[test]
    fn ranges_cover_every_sample() {
        let s = Sequence {
            name: "s".into(),
            x: vec![vec![1.0], vec![-2.0]],
            y: vec![vec![0.5, 3.0], vec![-4.0, 1.0]],
        };
        let r = Ranges::of(&[s]);
        assert_eq!(r.inputs, [[-2.0, 1.0]]);
        assert_eq!(r.targets, [[-4.0, 0.5], [1.0, 3.0]]);
        assert_eq!(r.target_absmax(), [4.0, 3.0]);
    }
}
