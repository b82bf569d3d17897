/* BBC micro:bit (nRF51822, Cortex-M0), as emulated by qemu-system-arm
   -machine microbit: 256 KiB of flash, 16 KiB of RAM. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 256K
  RAM   : ORIGIN = 0x20000000, LENGTH = 16K
}
