//! The stack's high-water mark: the free stack is painted at boot, and
//! the lowest word no longer painted is the deepest the stack has been.
#![allow(unsafe_code)]

const PAINT: u32 = 0xC0DE_5A5A;

extern "C" {
    static mut __sheap: u32; // end of .bss/.data (cortex-m-rt)
    static _stack_start: u32; // top of RAM
}

/// Paints the free stack below the current stack pointer.
#[inline(never)]
pub fn paint() {
    let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
    let sp = cortex_m::register::msp::read() as usize - 64;
    let mut p = (bottom + 3) & !3;
    while p < sp {
        // SAFETY: `p` is word-aligned and between the end of the static
        // data and 64 bytes below the stack pointer: RAM that nothing
        // uses yet.
        unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
        p += 4;
    }
}

/// Bytes of stack ever used (from the top of RAM to the lowest
/// overwritten word).
pub fn used() -> usize {
    let bottom = (core::ptr::addr_of_mut!(__sheap) as usize + 3) & !3;
    let top = core::ptr::addr_of!(_stack_start) as usize;
    let mut p = bottom;
    // SAFETY: a word-aligned read of RAM between the static data and the
    // top of the stack, all of it mapped.
    while p < top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
        p += 4;
    }
    top - p
}
