/* QEMU mps2-an386 (Cortex-M4F): code in SSRAM1 at 0x0, data in SSRAM2/3 at
 * 0x2000_0000. Sized like an F4-class part: 1 MiB flash, 128 KiB RAM.
 *
 * A real board, e.g. an STM32F407: FLASH ORIGIN = 0x08000000, LENGTH = 1M;
 * RAM ORIGIN = 0x20000000, LENGTH = 128K (see crates/mcu/README.md). */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
