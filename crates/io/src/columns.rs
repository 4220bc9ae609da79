//! The CSV column names of rovnet's logs, in SNAME notation: one list
//! that the simulator's log (`rovnet simulate`, the demo), the training
//! data reader and the firmware-in-the-loop log (`rovnet-sim`) all use.

/// Forces and moments τ, N and N·m (surge, sway, heave, roll, pitch, yaw).
pub const TAU: [&str; 6] = ["tau_x", "tau_y", "tau_z", "tau_k", "tau_m", "tau_n"];
/// Body velocities ν, m/s and rad/s.
pub const NU: [&str; 6] = ["u", "v", "w", "p", "q", "r"];
/// Position (north, east, down) and Euler angles η, m and rad.
pub const ETA: [&str; 6] = ["x", "y", "z", "phi", "theta", "psi"];
/// The ocean current's velocity in NED, m/s.
pub const CURRENT: [&str; 3] = ["current_n", "current_e", "current_d"];

/// Every column of a vehicle simulation's log, in order: `t`, τ, ν, η,
/// the current.
pub const VEHICLE_LOG: [&str; 22] = [
    "t", TAU[0], TAU[1], TAU[2], TAU[3], TAU[4], TAU[5], NU[0], NU[1], NU[2], NU[3], NU[4], NU[5],
    ETA[0], ETA[1], ETA[2], ETA[3], ETA[4], ETA[5], CURRENT[0], CURRENT[1], CURRENT[2],
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_vehicle_log_is_time_then_tau_nu_eta_current() {
        let joined: Vec<&str> = core::iter::once("t")
            .chain(TAU)
            .chain(NU)
            .chain(ETA)
            .chain(CURRENT)
            .collect();
        assert_eq!(joined, VEHICLE_LOG);
    }
}
