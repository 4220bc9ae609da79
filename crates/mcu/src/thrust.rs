//! The BlueROV2 Heavy's thrusters (vectored-6DOF frame) as the link's
//! thrust map.

/// The Heavy's map.
pub fn heavy() -> onboard::link::thrusters::Thrusters {
    onboard::link::thrusters::Thrusters::bluerov2_heavy()
}
