/* STM32F405 (QEMU netduinoplus2; Pixhawk-class boards): 1 MiB flash at
 * 0x0800_0000, 128 KiB SRAM at 0x2000_0000 (the 64 KiB CCM at
 * 0x1000_0000 is not used). */
MEMORY
{
  FLASH : ORIGIN = 0x08000000, LENGTH = 1M
  RAM   : ORIGIN = 0x20000000, LENGTH = 128K
}
