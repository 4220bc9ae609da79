//! The scenario runner both std binaries use (`rovnet-sim` on the desk,
//! `rovnet demo` in its report): a scenario file ([`scenario`]: vehicle,
//! model, duration, current, stick keyframes, sensor models, seed) and the
//! closed loop ([`sim`]): the onboard controller (`crates/onboard`,
//! exactly the code the MCU runs) with the simulated vehicle
//! (`crates/dynamics`, RK4 at 100 Hz), sensors with noise and scripted DVL
//! dropouts, and two naive estimators to compare against (hold the last
//! DVL velocity; assume zero velocity), and the log it writes.
#![warn(missing_docs)]

pub mod error;
pub mod scenario;
pub mod sim;
