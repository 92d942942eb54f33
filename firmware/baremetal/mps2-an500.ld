/* Memory map of QEMU's mps2-an500 (Arm MPS2 FPGA image AN500, Cortex-M7 with
 * a double-precision FPU), for the smoke run tests/baremetal/run_qemu.sh:
 *   FLASH  ZBT SSRAM1 at 0x00000000 (4 MiB; used as code memory, 1 MiB here)
 *   RAM    ZBT SSRAM2/3 at 0x20000000 (4 MiB; 512 KiB here, as on the generic part)
 * Same sections as the real image (sections.ld); only the code address differs.
 */
MEMORY
{
  FLASH (rx)  : ORIGIN = 0x00000000, LENGTH = 1024K
  RAM   (rwx) : ORIGIN = 0x20000000, LENGTH = 512K
}

INCLUDE sections.ld
