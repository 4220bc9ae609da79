//! Marker functions around what `crates/mcu/tools/qemu-insn/count.sh`
//! counts: the plugin counts the instructions from the first instruction
//! of a `*_begin` to the first of its `*_end`. Each writes its own
//! constant, so that LTO cannot fold two of them onto one address.
#![allow(unsafe_code)]

static mut MARK: u32 = 0;

macro_rules! markers {
    ($($(#[$doc:meta])* $name:ident = $v:literal;)*) => {$(
        $(#[$doc])*
        #[inline(never)]
        #[no_mangle]
        pub extern "C" fn $name() {
            // SAFETY: a volatile write of a word to a static of this
            // module; the images run on one core without interrupt
            // handlers that touch it.
            unsafe { core::ptr::write_volatile(core::ptr::addr_of_mut!(MARK), $v) }
        }
    )*};
}

markers! {
    /// Before one network step.
    bench_net_begin = 0x1111_0001;
    /// After one network step.
    bench_net_end = 0x2222_0002;
    /// Before one self-test tick with the network.
    bench_tick_begin = 0x3333_0003;
    /// After one self-test tick with the network.
    bench_tick_end = 0x4444_0004;
    /// Before one state-space step.
    bench_ss_begin = 0x5555_0005;
    /// After one state-space step.
    bench_ss_end = 0x6666_0006;
    /// Before one self-test tick with the state-space model.
    bench_sstick_begin = 0x7777_0007;
    /// After one self-test tick with the state-space model.
    bench_sstick_end = 0x8888_0008;
    /// Before parsing one tick's burst of 10 frames.
    bench_burst_begin = 0x9999_0009;
    /// After parsing one tick's burst of 10 frames.
    bench_burst_end = 0xAAAA_000A;
    /// Before one link tick: its inputs, the estimate, its frames.
    bench_link_begin = 0xBBBB_000B;
    /// After one link tick.
    bench_link_end = 0xCCCC_000C;
    /// Before one physics step.
    bench_phys_begin = 0xDDDD_000D;
    /// After one physics step.
    bench_phys_end = 0xEEEE_000E;
    /// Before one self-test tick with the physics model.
    bench_phystick_begin = 0xFFFF_000F;
    /// After one self-test tick with the physics model.
    bench_phystick_end = 0x1010_0010;
    /// Before one residual step (the hybrid image).
    bench_res_begin = 0x1212_0012;
    /// After one residual step (the hybrid image).
    bench_res_end = 0x1313_0013;
    /// Before one self-test tick with the hybrid.
    bench_hybtick_begin = 0x1414_0014;
    /// After one self-test tick with the hybrid.
    bench_hybtick_end = 0x1515_0015;
}
