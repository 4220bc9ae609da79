//! The Cortex-M4F image for QEMU's mps2-an386. It boots, validates the
//! models whose weights the build script put into flash as `static`s
//! (only their filter and model states are in RAM), and then:
//!
//! * the self-test image (default): runs `onboard::Controller::tick()`
//!   with each model, the paper's network, the state-space model and the
//!   physics model, over the self-test input sequence
//!   (`onboard::selftest`, with a DVL dropout and injected bad readings),
//!   prints every tick's outputs as exact `f32` bit patterns over
//!   semihosting (`T` lines for the network, `S` lines for the
//!   state-space model, `P` lines for the physics model) and the stack
//!   high-water mark,
//!   and exits through semihosting (status 0 on success, 1 on a model
//!   error);
//! * the hybrid image (built with `MCU_HYBRID_MODEL`, cfg `mcu_hybrid`):
//!   the same self-test with the hybrid alone (`H` lines);
//! * the link image (`--features link`): serves the MAVLink link on UART0
//!   with the state-space model (`mcu::serve`), each tick between the
//!   `bench_link_*` markers, forever or, with `ticks=N` on the
//!   semihosting command line, for N ticks, then prints the stack
//!   high-water mark and exits.
//!
//! Marker functions (`mcu::bench`) around one network step, one
//! state-space step, one physics step, one self-test tick with each, and
//! every link tick
//! let `crates/mcu/tools/qemu-insn/count.sh` count the instructions in
//! between.
//!
//! On the host this crate compiles to an empty program, so that
//! `cargo clippy --workspace` works; the image is built with
//! `cargo build -p mcu --profile mcu --target thumbv7em-none-eabihf`.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "mcu is a firmware image: cargo build -p mcu --release --target thumbv7em-none-eabihf"
    );
}

#[cfg(all(feature = "link", feature = "defmt"))]
compile_error!("the link image logs as text over semihosting: build it without `defmt`");

#[cfg(target_os = "none")]
mod image {
    #[cfg(not(feature = "defmt"))]
    use core::fmt::Write as _;
    use core::panic::PanicInfo;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::debug;
    #[cfg(not(feature = "defmt"))]
    use cortex_m_semihosting::hio;
    #[cfg(feature = "link")]
    use onboard::link::{Link, LinkConfig};
    #[cfg(not(feature = "link"))]
    use onboard::selftest;
    use onboard::{Config, Controller};
    #[cfg(not(any(feature = "link", mcu_hybrid)))]
    use onboard::{ModelRef, WeightsRef};

    #[cfg(not(any(feature = "link", feature = "defmt")))]
    use mcu::bench::*;
    #[cfg(not(any(feature = "link", mcu_hybrid)))]
    use mcu::models::NET;
    #[cfg(not(feature = "link"))]
    use mcu::models::PHYS;
    use mcu::models::{self, Exact, SS};
    use mcu::stack;

    fn exit(ok: bool) -> ! {
        debug::exit(if ok {
            debug::EXIT_SUCCESS
        } else {
            debug::EXIT_FAILURE
        });
        #[allow(clippy::empty_loop)]
        loop {}
    }

    /// The link image (`--features link`): the state-space model behind
    /// the MAVLink link on UART0.
    #[cfg(feature = "link")]
    #[entry]
    fn main() -> ! {
        stack::paint();
        let Ok(mut out) = hio::hstdout() else {
            exit(false)
        };
        if let Err(e) = SS.validate() {
            let _ = writeln!(out, "SS MODEL INVALID: {e}");
            exit(false);
        }
        let mut ctl = Controller::<Exact>::with_kernels(Config::ZAK110, models::state_space());
        if !ctl.has_model() {
            let _ = writeln!(
                out,
                "SS MODEL INVALID for the controller (needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)"
            );
            exit(false);
        }
        let mut link = Link::new(LinkConfig::DEFAULT, mcu::thrust::heavy());
        let ticks = mcu::semi::number("ticks");
        mcu::serve::serve(&mut mcu::cmsdk::Uart::new(), &mut ctl, &mut link, ticks);
        let _ = writeln!(out, "STACK {}", stack::used());
        let _ = writeln!(out, "DONE");
        exit(true)
    }

    #[cfg(all(mcu_hybrid, not(any(feature = "defmt", feature = "link"))))]
    #[entry]
    fn main() -> ! {
        stack::paint();
        let Ok(mut out) = hio::hstdout() else {
            exit(false)
        };
        if PHYS.validate().is_err() || SS.validate().is_err() {
            let _ = out.write_str("HYBRID MODEL INVALID\n");
            exit(false);
        }
        let mut ctl = Controller::<Exact>::with_kernels(Config::ZAK110, models::hybrid());
        if !ctl.has_model() {
            let _ = out.write_str(
                "HYBRID MODEL INVALID for the controller (needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)\n",
            );
            exit(false);
        }
        let _ = writeln!(out, "BOOT hybrid model {} bytes", models::PHYS_FILE_BYTES);
        // One residual step (the kernel the tick uses), on a state of
        // its own.
        let mut x = core::hint::black_box([0.0f32; onboard::SS_CAP]);
        let mut y = [0.0f32; 6];
        let u = core::hint::black_box([230.0f32, -60.0, 40.0]);
        bench_res_begin();
        let r =
            <Exact as onboard::Kernels>::ss_step(core::hint::black_box(&SS), &mut x, &u, &mut y);
        bench_res_end();
        step_line(&mut out, "RES", x[0], x[5], r.is_ok());
        run(
            &mut ctl,
            &mut out,
            "H",
            bench_hybtick_begin,
            bench_hybtick_end,
        );
        let _ = writeln!(out, "STACK {}", stack::used());
        let _ = writeln!(out, "DONE");
        exit(true)
    }

    #[cfg(not(any(feature = "defmt", feature = "link", mcu_hybrid)))]
    #[entry]
    fn main() -> ! {
        stack::paint();
        let Ok(mut out) = hio::hstdout() else {
            exit(false)
        };
        // The models are validated before they fly: the build script
        // loaded the files and failed on a bad one with its reason; this
        // checks the weights in flash and says which model, without the
        // reason (whose text would link the error types' `Display` and
        // the formatter into the image), as the STM32F405 image does.
        if NET.validate().is_err() {
            let _ = out.write_str("MODEL INVALID\n");
            exit(false);
        }
        if SS.validate().is_err() {
            let _ = out.write_str("SS MODEL INVALID\n");
            exit(false);
        }
        if PHYS.validate().is_err() {
            let _ = out.write_str("PHYSICS MODEL INVALID\n");
            exit(false);
        }
        {
            let mut ctl = Controller::<Exact>::with_kernels(
                Config::ZAK110,
                ModelRef {
                    weights: WeightsRef::Network(&NET),
                    inputs: &models::NET_INPUTS,
                    outputs: &models::NET_OUTPUTS,
                    states: &models::NET_STATES,
                },
            );
            if !ctl.has_model() {
                let _ = writeln!(
                    out,
                    "MODEL INVALID for the controller (needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)"
                );
                exit(false);
            }
            let _ = writeln!(
                out,
                "BOOT model {} bytes, {} params",
                models::NET_FILE_BYTES,
                models::NET_PARAMS
            );
            // One network step between markers, on a state of its own.
            let mut st = NET.zero_state();
            let mut y = [0.0f32; 6];
            if NET.reset_to_rest(&mut st, &[0.0; 3], &mut y).is_err() {
                let _ = out.write_str("NET REST FAILED\n");
                exit(false);
            }
            let x = core::hint::black_box([230.0f32, -60.0, 40.0]);
            bench_net_begin();
            let r = <Exact as onboard::Kernels>::net_step(&NET, &mut st, &x, &mut y);
            bench_net_end();
            step_line(&mut out, "NET", y[0], y[5], r.is_ok());
            run(&mut ctl, &mut out, "T", bench_tick_begin, bench_tick_end);
        }
        {
            let mut ctl = Controller::<Exact>::with_kernels(
                Config::ZAK110,
                ModelRef {
                    weights: WeightsRef::StateSpace(&SS),
                    inputs: &models::SS_INPUTS,
                    outputs: &models::SS_OUTPUTS,
                    states: &models::SS_STATES,
                },
            );
            if !ctl.has_model() {
                let _ = writeln!(
                    out,
                    "SS MODEL INVALID for the controller (needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)"
                );
                exit(false);
            }
            let _ = writeln!(out, "BOOT ss model {} bytes", models::SS_FILE_BYTES);
            // One step of the pair kernel the tick uses (the corrected and
            // the open-loop state through one pass over the weights); the
            // image carries no single-state kernel the tick never calls.
            let (mut y, mut yb) = ([0.0f32; 6], [0.0f32; 6]);
            let mut x = core::hint::black_box(models::SS_MEASURED.rest());
            let mut xb = core::hint::black_box(models::SS_MEASURED.rest());
            let u = core::hint::black_box([230.0f32, -60.0, 40.0]);
            bench_ss_begin();
            let r = <Exact as onboard::Kernels>::ss_step_pair(
                core::hint::black_box(&SS),
                &mut x,
                &mut xb,
                &u,
                &mut y,
                &mut yb,
            );
            bench_ss_end();
            step_line(&mut out, "SS", x[0], x[5], r.is_ok());
            run(
                &mut ctl,
                &mut out,
                "S",
                bench_sstick_begin,
                bench_sstick_end,
            );
        }
        let mut ctl = Controller::<Exact>::with_kernels(Config::ZAK110, models::physics());
        if !ctl.has_model() {
            let _ = writeln!(
                out,
                "PHYSICS MODEL INVALID for the controller (needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)"
            );
            exit(false);
        }
        let _ = writeln!(out, "BOOT physics model {} bytes", models::PHYS_FILE_BYTES);
        // One physics step (the input map and one state's RK4 sample).
        let mut y = [0.0f32; 6];
        let mut s = dynnet::PhysState {
            x: [0.0f32; 8],
            prev: [0.0; 6],
        };
        let u = core::hint::black_box([230.0f32, -60.0, 40.0]);
        bench_phys_begin();
        let r = core::hint::black_box(&PHYS).step_state(&mut s, &u, &mut y);
        bench_phys_end();
        step_line(&mut out, "PHYS", s.x[0], s.x[5], r.is_ok());
        run(
            &mut ctl,
            &mut out,
            "P",
            bench_phystick_begin,
            bench_phystick_end,
        );
        let _ = writeln!(out, "STACK {}", stack::used());
        let _ = writeln!(out, "DONE");
        exit(true)
    }

    /// A model step's line: `tag`, two outputs' bits, whether it stepped.
    /// Strings go out with `write_str`, not `{}`, which links the
    /// formatter's padding.
    #[cfg(not(any(feature = "defmt", feature = "link")))]
    fn step_line(out: &mut hio::HostStream, tag: &str, a: f32, b: f32, ok: bool) {
        let _ = out.write_str(tag);
        let _ = write!(out, " {:08x} {:08x} ", a.to_bits(), b.to_bits());
        let _ = out.write_str(if ok { "true\n" } else { "false\n" });
    }

    /// The self-test sequence through `ctl`, one `tag` line per tick; tick
    /// 10 between the markers.
    #[cfg(not(any(feature = "defmt", feature = "link")))]
    fn run(
        ctl: &mut Controller<Exact>,
        out: &mut hio::HostStream,
        tag: &str,
        begin: extern "C" fn(),
        end: extern "C" fn(),
    ) {
        for k in 0..selftest::TICKS {
            let (sticks, sensors) = selftest::inputs(k);
            let o = if k == 10 {
                begin();
                let o = ctl.tick(&sticks, &sensors);
                end();
                o
            } else {
                ctl.tick(&sticks, &sensors)
            };
            let r = selftest::record(&o);
            let _ = out.write_str(tag);
            let _ = write!(out, " {k}");
            for v in &r[..11] {
                let _ = write!(out, " {v:08x}");
            }
            let _ = writeln!(out, " {:04x}", r[11]);
        }
    }

    #[cfg(not(feature = "defmt"))]
    #[panic_handler]
    fn panic(info: &PanicInfo) -> ! {
        if let Ok(mut out) = hio::hstdout() {
            // The line as a number, not `Option`'s `Debug` (which links
            // the formatter's padding and escaping machinery).
            let _ = match info.location() {
                Some(l) => writeln!(out, "PANIC at line {}", l.line()),
                None => writeln!(out, "PANIC"),
            };
        }
        exit(false)
    }

    // The defmt image: the same models and self-test, logged as defmt
    // frames over semihosting (no text, which would corrupt the frames).
    #[cfg(feature = "defmt")]
    use defmt_semihosting as _;

    #[cfg(feature = "defmt")]
    #[entry]
    fn main() -> ! {
        stack::paint();
        if let Err(e) = NET.validate() {
            defmt::error!("network invalid: {}", e);
            exit(false);
        }
        if let Err(e) = SS.validate() {
            defmt::error!("state-space model invalid: {}", e);
            exit(false);
        }
        if let Err(e) = PHYS.validate() {
            defmt::error!("physics model invalid: {}", e);
            exit(false);
        }
        let s = SS.shape();
        defmt::info!(
            "boot: network v{=u16}, {=usize} params ({=usize} B file), {=usize} -> {=usize} -> {=usize}, sample time {=f32} s",
            models::NET_VERSION,
            models::NET_PARAMS,
            models::NET_FILE_BYTES,
            models::NET_I,
            models::NET_H,
            models::NET_O,
            models::NET_SAMPLE_TIME
        );
        defmt::info!(
            "boot: network inputs {=[?]} in {=[?]}, outputs {=[?]}",
            models::NET_INPUTS,
            models::NET_INPUT_UNITS,
            models::NET_OUTPUTS
        );
        defmt::info!(
            "boot: state-space v{=u16}, {=usize} params ({=usize} B file), shape {}, sample time {=f32} s",
            models::SS_VERSION,
            models::SS_PARAMS,
            models::SS_FILE_BYTES,
            s,
            models::SS_SAMPLE_TIME
        );
        defmt::info!(
            "boot: state-space inputs {=[?]} in {=[?]}, outputs {=[?]}",
            models::SS_INPUTS,
            models::SS_INPUT_UNITS,
            models::SS_OUTPUTS
        );
        defmt::info!(
            "boot: physics v{=u16}, {=usize} params ({=usize} B file), sample time {=f32} s, inputs {=[?]} in {=[?]}",
            models::PHYS_VERSION,
            models::PHYS_PARAMS,
            models::PHYS_FILE_BYTES,
            models::PHYS_SAMPLE_TIME,
            models::PHYS_INPUTS,
            models::PHYS_INPUT_UNITS
        );
        for (tag, weights, inputs, outputs, states) in [
            (
                "network",
                WeightsRef::Network(&NET),
                &models::NET_INPUTS[..],
                &models::NET_OUTPUTS[..],
                &models::NET_STATES[..],
            ),
            (
                "state-space",
                WeightsRef::StateSpace(&SS),
                &models::SS_INPUTS[..],
                &models::SS_OUTPUTS[..],
                &models::SS_STATES[..],
            ),
            (
                "physics",
                WeightsRef::Physics(&PHYS),
                &models::PHYS_INPUTS[..],
                &models::PHYS_OUTPUTS[..],
                &models::PHYS_STATES[..],
            ),
        ] {
            let mut ctl = Controller::<Exact>::with_kernels(
                Config::ZAK110,
                ModelRef {
                    weights,
                    inputs,
                    outputs,
                    states,
                },
            );
            if !ctl.has_model() {
                defmt::error!("{=str} model invalid for the controller", tag);
                exit(false);
            }
            for k in 0..selftest::TICKS {
                let (sticks, sensors) = selftest::inputs(k);
                let o = ctl.tick(&sticks, &sensors);
                if (k + 1) % HEALTH_EVERY == 0 {
                    let (e, p) = (&o.estimate.nu, &o.estimate.position);
                    defmt::info!(
                        "health {=str} tick {=usize}: tau {=[?]} N, u v w {=f32} {=f32} {=f32} m/s, position {=f32} {=f32} {=f32} m, flags {=u16:#06x}",
                        tag,
                        k + 1,
                        o.tau[..],
                        e[0],
                        e[1],
                        e[2],
                        p[0],
                        p[1],
                        p[2],
                        o.flags
                    );
                }
            }
        }
        defmt::info!("stack high-water {=usize} B", stack::used());
        defmt::info!("DONE");
        exit(true)
    }

    /// A health line every this many ticks (10 s at 10 Hz).
    #[cfg(feature = "defmt")]
    const HEALTH_EVERY: usize = 100;

    #[cfg(feature = "defmt")]
    #[panic_handler]
    fn panic(info: &PanicInfo) -> ! {
        defmt::error!("panic at line {}", info.location().map(|l| l.line()));
        exit(false)
    }
}
