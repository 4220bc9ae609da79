//! `rovnet-sim`: the onboard controller (`crates/onboard`, exactly the code
//! the MCU runs) in the loop with the simulated vehicle (`crates/dynamics`,
//! RK4 at 100 Hz), sensors with noise and scripted DVL dropouts, and two
//! naive estimators to compare against (hold the last DVL velocity; assume
//! zero velocity).
#![warn(missing_docs)]

pub mod scenario;
pub mod sim;
