//! Puts memory.x on the linker path and links with cortex-m-rt's link.x, so
//! the image builds from any directory (`cargo build -p mcu --target
//! thumbv7em-none-eabihf`).
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").unwrap());
    let memory = env::var("MCU_MEMORY_X")
        .map(PathBuf::from)
        .unwrap_or_else(|_| PathBuf::from("memory.x"));
    fs::copy(&memory, out.join("memory.x")).unwrap();
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-env-changed=MCU_MEMORY_X");
    println!("cargo:rerun-if-env-changed=MCU_MODEL");
    // The model baked into the image: MCU_MODEL=path/to/model.rvnt, default
    // the model `rovnet demo` trains (firmware-sim/models/zak110.rvnt).
    let manifest = PathBuf::from(env::var_os("CARGO_MANIFEST_DIR").unwrap());
    let model = env::var("MCU_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join("../../firmware-sim/models/zak110.rvnt"));
    let model = fs::canonicalize(&model).unwrap_or(model);
    println!("cargo:rustc-env=MCU_MODEL_PATH={}", model.display());
    println!("cargo:rerun-if-changed={}", model.display());
    // The state-space model (MCU_SS_MODEL, default the demo's).
    println!("cargo:rerun-if-env-changed=MCU_SS_MODEL");
    let ss = env::var("MCU_SS_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|_| manifest.join("../../firmware-sim/models/zak110_ss.rvnt"));
    let ss = fs::canonicalize(&ss).unwrap_or(ss);
    println!("cargo:rustc-env=MCU_SS_MODEL_PATH={}", ss.display());
    println!("cargo:rerun-if-changed={}", ss.display());
    if env::var("TARGET")
        .map(|t| t.starts_with("thumb"))
        .unwrap_or(false)
    {
        println!("cargo:rustc-link-arg-bins=-Tlink.x");
    }
}
