//! The BlueROV2 Heavy's thrusters (vectored-6DOF frame) as the link's
//! thrust map, in flash (tables made by build.rs).

include!(concat!(env!("OUT_DIR"), "/thrusters.rs"));

/// The Heavy's map.
pub fn heavy() -> &'static onboard::link::thrusters::Thrusters {
    &HEAVY
}
