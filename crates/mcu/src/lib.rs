//! What the firmware images share: the three models whose weights the
//! build script put into flash as `static`s, with the exact-shape kernels
//! that fly them; the MAVLink link's serving loop and its instruction
//! benchmark; the marker functions `crates/mcu/tools/qemu-insn` counts
//! between; and the stack high-water mark. The images are `src/main.rs`
//! (QEMU mps2-an386) and `src/bin/stm32.rs` (STM32F405).
//!
//! On the host this library is empty, so that `cargo clippy --workspace`
//! works.
#![cfg_attr(target_os = "none", no_std)]

#[cfg(target_os = "none")]
pub mod bench;
#[cfg(target_os = "none")]
pub mod cmsdk;
#[cfg(target_os = "none")]
pub mod models;
#[cfg(all(target_os = "none", not(feature = "hw")))]
pub mod semi;
#[cfg(target_os = "none")]
pub mod serve;
#[cfg(target_os = "none")]
pub mod stack;
#[cfg(target_os = "none")]
pub mod thrust;
