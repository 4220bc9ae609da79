//! ROS 2 bags.

use super::{LogFormat, Problems, Recording};

/// Reads a ROS 2 bag.
pub fn read(
    _path: &std::path::Path,
    _bytes: &[u8],
    _format: LogFormat,
    _problems: &mut Problems,
) -> Result<Recording, String> {
    Err("ROS 2 bags are not read yet".into())
}
