/* Linker script for the camtrack bare-metal image on a generic Cortex-M7.
 *
 * Memory map (stated, not a particular part; close to an STM32H7/F7 layout):
 *   FLASH  1 MiB   at 0x08000000   vector table, code, read-only data, .data image
 *   RAM  512 KiB   at 0x20000000   .data, .bss, then the main stack (32 KiB) at the top
 * The sections are in sections.ld (found through -L on this directory).
 */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x08000000, LENGTH = 1024K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 512K
}

INCLUDE sections.ld
