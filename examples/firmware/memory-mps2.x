/* Arm MPS2-AN386 (Cortex-M4F), as emulated by qemu-system-arm. */
MEMORY
{
  FLASH : ORIGIN = 0x00000000, LENGTH = 4M
  RAM   : ORIGIN = 0x20000000, LENGTH = 4M
}
