//! UART0 of QEMU's mps2-an386: an ARM CMSDK APB UART at 0x4000_4000
//! (QEMU's `-serial`, first one). Polled: a byte in, a byte out.
#![allow(unsafe_code)]

const BASE: usize = 0x4000_4000;
const DATA: usize = BASE;
const STATE: usize = BASE + 0x04;
const CTRL: usize = BASE + 0x08;
const INTCLEAR: usize = BASE + 0x0C;
const BAUDDIV: usize = BASE + 0x10;
/// CTRL: transmit and receive enabled, the receive interrupt on.
const ENABLE: u32 = 0b1011;
/// INTSTATUS / INTCLEAR: the receive interrupt.
const RX_INT: u32 = 1 << 1;
/// UART0's receive interrupt on the NVIC (mps2-an386).
const RX_IRQ: u16 = 0;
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
    /// Enables transmit, receive and the receive interrupt (which only
    /// wakes the core from `wfi`: interrupts stay masked, no handler
    /// runs). The divider is the smallest the device takes; QEMU does
    /// not time the line.
    pub fn new() -> Uart {
        write(BAUDDIV, 16);
        write(CTRL, ENABLE);
        cortex_m::interrupt::disable();
        // SAFETY: unmasking an interrupt in the NVIC with PRIMASK set (the
        // line above): no handler runs, nothing the code relies on
        // changes.
        unsafe { cortex_m::peripheral::NVIC::unmask(Irq(RX_IRQ)) };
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
        if read(STATE) & RX_FULL == 0 {
            return None;
        }
        let b = read(DATA) as u8;
        write(INTCLEAR, RX_INT);
        Some(b)
    }
    fn wait(&mut self) {
        cortex_m::peripheral::NVIC::unpend(Irq(RX_IRQ));
        if read(STATE) & RX_FULL == 0 {
            cortex_m::asm::wfi();
        }
    }
    fn write_all(&mut self, bytes: &[u8]) {
        for &b in bytes {
            while read(STATE) & TX_FULL != 0 {}
            write(DATA, b as u32);
        }
    }
}

/// An interrupt number, for the NVIC.
#[derive(Clone, Copy, Debug)]
struct Irq(u16);

// SAFETY: the number is that of an interrupt this machine has.
unsafe impl cortex_m::interrupt::InterruptNumber for Irq {
    fn number(self) -> u16 {
        self.0
    }
}
