//! UART0 of QEMU's mps2-an386: an ARM CMSDK APB UART at 0x4000_4000
//! (QEMU's `-serial`, first one). Polled: a byte in, a byte out.
#![allow(unsafe_code)]

const BASE: usize = 0x4000_4000;
const DATA: usize = BASE;
const STATE: usize = BASE + 0x04;
const CTRL: usize = BASE + 0x08;
const BAUDDIV: usize = BASE + 0x10;
/// STATE: the transmit buffer is full.
const TX_FULL: u32 = 1 << 0;
/// STATE: a received byte waits.
const RX_FULL: u32 = 1 << 1;

fn read(a: usize) -> u32 {
    // SAFETY: `a` is one of the UART's word registers above, mapped on
    // this machine; reads have no side effect but on DATA (a byte taken).
    unsafe { core::ptr::read_volatile(a as *const u32) }
}

fn write(a: usize, v: u32) {
    // SAFETY: `a` is one of the UART's word registers above; only this
    // module writes them.
    unsafe { core::ptr::write_volatile(a as *mut u32, v) }
}

/// The UART, enabled for both directions.
#[derive(Debug)]
pub struct Uart(());

impl Uart {
    /// Enables transmit and receive (the divider is the smallest the
    /// device takes; QEMU does not time the line).
    pub fn new() -> Uart {
        write(BAUDDIV, 16);
        write(CTRL, 0b11);
        Uart(())
    }
}

impl Default for Uart {
    fn default() -> Self {
        Self::new()
    }
}

impl crate::serve::Port for Uart {
    fn read(&mut self) -> Option<u8> {
        (read(STATE) & RX_FULL != 0).then(|| read(DATA) as u8)
    }
    fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            while read(STATE) & TX_FULL != 0 {}
            write(DATA, b as u32);
        }
    }
}
