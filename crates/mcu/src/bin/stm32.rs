//! The STM32F405 image (QEMU's netduinoplus2 machine; Pixhawk-class
//! flight controllers use the same family): the state-space model
//! (default: the BlueROV2 Heavy's, `firmware-sim/models/bluerov2_heavy_ss.rvnt`)
//! behind the MAVLink link on USART1 (PA9 TX, PA10 RX, 115,200 Bd),
//! through `stm32f4xx-hal`, on the 16 MHz internal oscillator (no PLL:
//! QEMU does not model the clock tree, and the link needs few cycles).
//!
//! Under QEMU (`--features stm32f405`) it validates the model, writes a
//! boot line over semihosting, and serves the link forever (with the
//! semihosting word `ticks=N`, for N ticks, then prints the stack
//! high-water mark and exits); with the word `bench` it runs the link's
//! benchmark instead, prints the stack high-water mark and exits. For a board (`--features hw`) it
//! logs with defmt over RTT (what `probe-rs run` prints) and never calls
//! semihosting, which would stop a core with no debugger attached.
#![cfg_attr(target_os = "none", no_std, no_main)]

#[cfg(not(target_os = "none"))]
fn main() {
    eprintln!("mcu-stm32 is a firmware image: cargo build -p mcu --profile mcu --target thumbv7em-none-eabihf --features stm32f405 --bin mcu-stm32");
}

#[cfg(target_os = "none")]
mod image {
    use core::panic::PanicInfo;
    use cortex_m_rt::entry;
    use mcu::models::{self, Exact, SS};
    use mcu::serve::Port;
    use onboard::link::{Link, LinkConfig};
    use onboard::{Config, Controller};
    use stm32f4xx_hal::{pac, prelude::*, rcc, serial::Serial};

    #[cfg(feature = "hw")]
    use defmt_rtt as _;

    /// USART1 as the link's port.
    struct Usart(Serial<pac::USART1, u8>);

    impl Port for Usart {
        fn read(&mut self) -> Option<u8> {
            self.0.read().ok()
        }
        fn wait(&mut self) {
            cortex_m::peripheral::NVIC::unpend(pac::Interrupt::USART1);
            if !self.0.is_rx_not_empty() {
                cortex_m::asm::wfi();
            }
        }
        fn write_all(&mut self, bytes: &[u8]) {
            for &b in bytes {
                while self.0.write(b).is_err() {}
            }
        }
    }

    #[cfg(not(feature = "hw"))]
    fn say(line: &str) {
        if let Ok(mut out) = cortex_m_semihosting::hio::hstdout() {
            let _ = out.write_all(line.as_bytes());
        }
    }

    #[cfg(not(feature = "hw"))]
    fn exit(ok: bool) -> ! {
        use cortex_m_semihosting::debug;
        debug::exit(if ok {
            debug::EXIT_SUCCESS
        } else {
            debug::EXIT_FAILURE
        });
        #[allow(clippy::empty_loop)]
        loop {}
    }

    #[cfg(feature = "hw")]
    fn exit(_ok: bool) -> ! {
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[entry]
    fn main() -> ! {
        mcu::stack::paint();
        if SS.validate().is_err() {
            #[cfg(not(feature = "hw"))]
            say("SS MODEL INVALID\n");
            #[cfg(feature = "hw")]
            defmt::error!("state-space model invalid");
            exit(false);
        }
        let mut ctl = Controller::<Exact>::with_kernels(Config::ZAK110, models::state_space());
        if !ctl.has_model() {
            #[cfg(not(feature = "hw"))]
            say("SS MODEL INVALID for the controller\n");
            #[cfg(feature = "hw")]
            defmt::error!("state-space model invalid for the controller");
            exit(false);
        }
        let mut link = Link::new(LinkConfig::DEFAULT, mcu::thrust::heavy());
        #[cfg(not(feature = "hw"))]
        if mcu::semi::has_arg("bench") {
            let mut fresh = Link::new(LinkConfig::DEFAULT, mcu::thrust::heavy());
            mcu::serve::bench(&mut ctl, &mut link, &mut fresh);
            let mut line = heapless::String::<32>::new();
            let _ = core::fmt::write(
                &mut line,
                format_args!("STACK {}\nDONE\n", mcu::stack::used()),
            );
            say(&line);
            exit(true);
        }
        let Some(dp) = pac::Peripherals::take() else {
            exit(false)
        };
        let mut rcc = dp.RCC.freeze(rcc::Config::hsi());
        let gpioa = dp.GPIOA.split(&mut rcc);
        let Ok(mut serial) = dp
            .USART1
            .serial((gpioa.pa9, gpioa.pa10), 115_200.bps(), &mut rcc)
        else {
            exit(false)
        };
        // The receive interrupt only wakes the core from `wfi`: interrupts
        // stay masked and no handler runs.
        cortex_m::interrupt::disable();
        serial.listen(stm32f4xx_hal::serial::Event::RxNotEmpty);
        // SAFETY: unmasking USART1's interrupt in the NVIC with PRIMASK
        // set: no handler runs, nothing the code relies on changes.
        unsafe { cortex_m::peripheral::NVIC::unmask(pac::Interrupt::USART1) };
        #[cfg(not(feature = "hw"))]
        say("LINK on USART1\n");
        #[cfg(feature = "hw")]
        defmt::info!(
            "link on USART1: state-space model v{=u16}, {=usize} params",
            models::SS_VERSION,
            models::SS_PARAMS
        );
        #[cfg(not(feature = "hw"))]
        let ticks = mcu::semi::number("ticks");
        #[cfg(feature = "hw")]
        let ticks = None;
        mcu::serve::serve(&mut Usart(serial), &mut ctl, &mut link, ticks);
        #[cfg(not(feature = "hw"))]
        {
            let mut line = heapless::String::<32>::new();
            let _ = core::fmt::write(
                &mut line,
                format_args!("STACK {}\nDONE\n", mcu::stack::used()),
            );
            say(&line);
        }
        exit(true)
    }

    #[panic_handler]
    fn panic(_info: &PanicInfo) -> ! {
        #[cfg(not(feature = "hw"))]
        say("PANIC\n");
        #[cfg(feature = "hw")]
        defmt::error!("panic");
        exit(false)
    }
}
