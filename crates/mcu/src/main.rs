//! The Cortex-M4F firmware image: boots, validates the two models baked in
//! with `include_bytes!` (the paper's network and the state-space model),
//! runs `onboard::Controller::tick()` with each over the self-test input
//! sequence (`onboard::selftest`, with a DVL dropout and injected bad
//! readings), prints every tick's outputs as exact `f32` bit patterns over
//! semihosting (`T` lines for the network, `S` lines for the state-space
//! model), reports the stack high-water mark, and exits through semihosting
//! (status 0 on success, 1 on a model error).
//!
//! Marker functions around one network step (`bench_net_begin` /
//! `bench_net_end`), one state-space step (`bench_ss_begin` /
//! `bench_ss_end`) and one full tick with each (`bench_tick_begin` /
//! `bench_tick_end`, `bench_sstick_begin` / `bench_sstick_end`) let
//! `shared/tools/qemu-insn` count the instructions in between.
//!
//! On the host this crate compiles to an empty program, so that
//! `cargo clippy --workspace` works; the image is built with
//! `cargo build -p mcu --release --target thumbv7em-none-eabihf`.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!(
        "mcu is a firmware image: cargo build -p mcu --release --target thumbv7em-none-eabihf"
    );
}

#[cfg(target_os = "none")]
mod image {
    // Stack painting reads and writes raw memory between the linker's
    // symbols: the only unsafe code in the project, confined here.
    #![allow(unsafe_code)]

    use core::fmt::Write as _;
    use core::panic::PanicInfo;
    use cortex_m_rt::entry;
    use cortex_m_semihosting::{debug, hio};
    use onboard::{selftest, Config, Controller};

    static MODEL: &[u8] = include_bytes!(env!("MCU_MODEL_PATH"));
    static SS_MODEL: &[u8] = include_bytes!(env!("MCU_SS_MODEL_PATH"));
    const PAINT: u32 = 0xC0DE_5A5A;

    static mut MARK: u32 = 0;

    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_net_begin() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x1111_0001) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_net_end() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x2222_0002) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_tick_begin() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x3333_0003) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_tick_end() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x4444_0004) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_ss_begin() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x5555_0005) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_ss_end() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x6666_0006) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_sstick_begin() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x7777_0007) }
    }
    #[inline(never)]
    #[no_mangle]
    pub extern "C" fn bench_sstick_end() {
        unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), 0x8888_0008) }
    }

    extern "C" {
        static mut __sheap: u32; // end of .bss/.data (cortex-m-rt)
        static _stack_start: u32; // top of RAM
    }

    /// Paints the free stack below the current stack pointer.
    #[inline(never)]
    fn paint_stack() {
        let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
        let sp = cortex_m::register::msp::read() as usize - 64;
        let mut p = (bottom + 3) & !3;
        while p < sp {
            unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
            p += 4;
        }
    }

    /// Bytes of stack ever used (from the top of RAM to the lowest
    /// overwritten word).
    fn stack_used() -> usize {
        let bottom = (core::ptr::addr_of_mut!(__sheap) as usize + 3) & !3;
        let top = core::ptr::addr_of!(_stack_start) as usize;
        let mut p = bottom;
        while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
            p += 4;
        }
        top - p
    }

    fn exit(ok: bool) -> ! {
        debug::exit(if ok {
            debug::EXIT_SUCCESS
        } else {
            debug::EXIT_FAILURE
        });
        #[allow(clippy::empty_loop)]
        loop {}
    }

    static mut STORAGE: core::mem::MaybeUninit<onboard::ModelStorage> =
        core::mem::MaybeUninit::uninit();

    /// The model storage, initialised field by field in place (building
    /// the 5 KB placeholder as one value would put a copy on the stack).
    fn storage() -> &'static mut onboard::ModelStorage {
        use core::sync::atomic::{AtomicBool, Ordering};
        static TAKEN: AtomicBool = AtomicBool::new(false);
        if TAKEN.swap(true, Ordering::SeqCst) {
            exit(false);
        }
        // SAFETY: called once (checked above); every field is written
        // before the reference is made.
        unsafe {
            let p = core::ptr::addr_of_mut!(STORAGE).cast::<onboard::ModelStorage>();
            core::ptr::addr_of_mut!((*p).network).write(onboard::Net::placeholder());
            core::ptr::addr_of_mut!((*p).state_space).write(onboard::SsNet::placeholder());
            &mut *p
        }
    }

    #[entry]
    fn main() -> ! {
        paint_stack();
        let Ok(mut out) = hio::hstdout() else {
            exit(false)
        };
        // The models live in a static and are loaded into it in place.
        let storage = storage();
        // Validate the models at boot.
        if let Err(e) = dynnet::load_into(MODEL, &mut storage.network) {
            let _ = writeln!(out, "MODEL INVALID: {e}");
            exit(false);
        }
        if let Err(e) = dynnet::load_state_space_into(SS_MODEL, &mut storage.state_space) {
            let _ = writeln!(out, "SS MODEL INVALID: {e}");
            exit(false);
        }
        {
            let mut ctl = Controller::new(Config::ZAK110, storage, MODEL);
            let Some(net) = ctl.network_mut() else {
                let _ = writeln!(
                    out,
                    "MODEL INVALID for the controller (needs 3 inputs, 6 outputs)"
                );
                exit(false);
            };
            let _ = writeln!(
                out,
                "BOOT model {} bytes, {} params",
                MODEL.len(),
                net.param_count()
            );
            // One network step between markers (then back to rest for the run).
            let mut y = [0.0f32; 6];
            let _ = net.reset_to_rest(&[0.0; 3], &mut y);
            let x = core::hint::black_box([230.0f32, -60.0, 40.0]);
            bench_net_begin();
            let r = net.step(&x, &mut y);
            bench_net_end();
            let _ = writeln!(
                out,
                "NET {:08x} {:08x} {}",
                y[0].to_bits(),
                y[5].to_bits(),
                r.is_ok()
            );
            let _ = net.reset_to_rest(&[0.0; 3], &mut y);
            run(&mut ctl, &mut out, "T", bench_tick_begin, bench_tick_end);
        }
        let mut ctl = Controller::new(Config::ZAK110, storage, SS_MODEL);
        let Some(ss) = ctl.state_space_mut() else {
            let _ = writeln!(
                out,
                "SS MODEL INVALID for the controller (needs tau_x,tau_z,tau_n -> u,v,w,p,q,r)"
            );
            exit(false);
        };
        let _ = writeln!(out, "BOOT ss model {} bytes", SS_MODEL.len());
        let mut y = [0.0f32; 6];
        let nx = ss.shape().nx;
        let _ = ss.set_state(&onboard::ss_rest_state(nx)[..nx]);
        let x = core::hint::black_box([230.0f32, -60.0, 40.0]);
        bench_ss_begin();
        let r = ss.step(&x, &mut y);
        bench_ss_end();
        let _ = writeln!(
            out,
            "SS {:08x} {:08x} {}",
            ss.state()[0].to_bits(),
            ss.state()[5].to_bits(),
            r.is_ok()
        );
        run(
            &mut ctl,
            &mut out,
            "S",
            bench_sstick_begin,
            bench_sstick_end,
        );
        let _ = writeln!(out, "STACK {}", stack_used());
        let _ = writeln!(out, "DONE");
        exit(true)
    }

    /// The self-test sequence through `ctl`, one `tag` line per tick; tick
    /// 10 between the markers.
    fn run(
        ctl: &mut Controller,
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
            let _ = write!(out, "{tag} {k}");
            for v in &r[..11] {
                let _ = write!(out, " {v:08x}");
            }
            let _ = writeln!(out, " {:04x}", r[11]);
        }
    }

    #[panic_handler]
    fn panic(info: &PanicInfo) -> ! {
        if let Ok(mut out) = hio::hstdout() {
            let _ = writeln!(out, "PANIC at {:?}", info.location().map(|l| l.line()));
        }
        exit(false)
    }
}
