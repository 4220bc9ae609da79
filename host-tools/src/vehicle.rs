//! Loading a vehicle: a preset name or a TOML file in the schema of
//! `docs/formats.md` §2. Errors are one line that names the file, the line and
//! column, and the field.

use crate::error::{err, Result};
use dynamics::{Vehicle, VehicleParams};
use std::path::Path;

/// Line and column (1-based) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.len() - before.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
    (line, col)
}

/// Where `table.key` is assigned in a TOML text, as (line, column); for an
/// array of tables (`[[thrusters.motors]]`) with an index, the header of
/// that entry.
fn locate(text: &str, dotted: &str, index: Option<u8>) -> Option<(usize, usize)> {
    let header = format!("[[{dotted}]]");
    let mut entry = 0;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.replace(' ', "") == header {
            if entry == index.unwrap_or(0) as usize {
                return Some((i + 1, raw.find('[').unwrap_or(0) + 1));
            }
            entry += 1;
        }
    }
    let (table, key) = dotted.rsplit_once('.').unwrap_or(("", dotted));
    let mut current = String::new();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.starts_with('[') && line.ends_with(']') {
            current = line
                .trim_matches(|c| c == '[' || c == ']')
                .trim()
                .to_string();
        } else if current == table {
            if let Some((k, _)) = line.split_once('=') {
                if k.trim() == key {
                    let col = raw.find(key).unwrap_or(0) + 1;
                    return Some((i + 1, col));
                }
            }
        }
    }
    None
}

/// Parses and validates a vehicle TOML text.
pub fn parse(text: &str, origin: &str) -> Result<Vehicle> {
    let params: VehicleParams = toml::from_str(text).map_err(|e| {
        let msg = e.message().replace('\n', " ");
        match e.span() {
            Some(span) => {
                let (l, c) = line_col(text, span.start);
                err!("{origin}:{l}:{c}: {msg}")
            }
            None => err!("{origin}: {msg}"),
        }
    })?;
    Vehicle::new(params).map_err(|e| match locate(text, e.field, e.index) {
        Some((l, c)) => err!("{origin}:{l}:{c}: {e}"),
        None => err!("{origin}: {e}"),
    })
}

/// A preset (`zak110`, `bluerov2-heavy`) or a path to a TOML file.
pub fn load(spec: &str) -> Result<Vehicle> {
    if let Some(p) = dynamics::preset(spec) {
        return Vehicle::new(p).map_err(|e| err!("preset {spec}: {e}"));
    }
    let path = Path::new(spec);
    if !path.exists() {
        return Err(err!(
            "vehicle {spec:?}: not a preset ({}) and no such file",
            dynamics::PRESET_NAMES.join(", ")
        ));
    }
    let text = rovnet_io::read::read_text_limited(
        path,
        rovnet_io::read::MAX_CONFIG_BYTES,
        "vehicle file",
    )?;
    parse(&text, &path.display().to_string())
}

/// The TOML text of a parameter set (the presets ship as such files).
pub fn to_toml(p: &VehicleParams) -> String {
    toml::to_string(p).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = include_str!("../../vehicles/zak110.toml");

    #[test]
    fn shipped_file_equals_the_preset() {
        let v = parse(GOOD, "zak110.toml").unwrap();
        assert_eq!(*v.params(), dynamics::ZAK110);
        let b = parse(include_str!("../../vehicles/bluerov2-heavy.toml"), "b.toml").unwrap();
        assert_eq!(*b.params(), dynamics::BLUEROV2_HEAVY);
    }

    #[test]
    fn bad_files_name_the_field_and_line() {
        let cases = [
            (GOOD.replace("mass = 110.0\n", ""), "missing field `mass`"),
            (
                GOOD.replace("mass = 110.0", "mass = 110.0\ncolour = 3"),
                "unknown field `colour`",
            ),
            (
                GOOD.replace("linear_damping = [24.867", "linear_damping = [-24.867"),
                "hydrodynamics.linear_damping[0]: must be >= 0",
            ),
            (
                GOOD.replace("rho = 1025.0", "rho = nan"),
                "environment.rho: must be a finite number",
            ),
        ];
        for (text, want) in cases {
            let e = parse(&text, "v.toml").unwrap_err().to_string();
            assert!(e.contains(want), "{e}");
            assert!(e.starts_with("v.toml:"), "{e}");
            assert!(!e.contains('\n'), "one line: {e}");
        }
        let e = parse(
            &GOOD.replace("linear_damping = [24.867", "linear_damping = [-24.867"),
            "v.toml",
        )
        .unwrap_err()
        .to_string();
        let line = GOOD
            .lines()
            .position(|l| l.starts_with("linear_damping"))
            .unwrap()
            + 1;
        assert!(e.starts_with(&format!("v.toml:{line}:")), "{e}");
    }

    #[test]
    fn thruster_errors_name_the_motor_and_its_line() {
        let good = include_str!("../../vehicles/bluerov2-heavy.toml");
        // M3 turned to push like M2: its yaw moment has the wrong sign.
        let m3 = "position = [-0.15, 0.092, 0.0]\ndirection = [0.7071067811865476, 0.7071067811865476, 0.0]";
        assert!(good.contains(m3));
        let text = good.replace(
            m3,
            "position = [-0.15, 0.092, 0.0]\ndirection = [-0.7071067811865476, -0.7071067811865476, 0.0]",
        );
        let e = parse(&text, "b.toml").unwrap_err().to_string();
        let line = good
            .lines()
            .enumerate()
            .filter(|(_, l)| l.starts_with("[[thrusters.motors]]"))
            .nth(2)
            .unwrap()
            .0
            + 1;
        assert!(
            e.starts_with(&format!(
                "b.toml:{line}:1: thrusters.motors[2]: its yaw factor"
            )),
            "{e}"
        );
        let text = good.replace("frame = \"vectored-6dof\"", "frame = \"vectored\"");
        let e = parse(&text, "b.toml").unwrap_err().to_string();
        assert!(
            e.contains("thrusters.motors: the frame mixes 6 motors (got 8)"),
            "{e}"
        );
        let text = good.replace("frame = \"vectored-6dof\"", "frame = \"octo\"");
        let e = parse(&text, "b.toml").unwrap_err().to_string();
        assert!(e.contains("unknown variant `octo`"), "{e}");
        // The TOML the preset writes reads back as the preset.
        let v = parse(&to_toml(&dynamics::BLUEROV2_HEAVY), "w.toml").unwrap();
        assert_eq!(*v.params(), dynamics::BLUEROV2_HEAVY);
    }
}
