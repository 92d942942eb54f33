/* Sections of the camtrack bare-metal image: INCLUDEd by a memory map
 * (cortex-m7.ld: the generic Cortex-M7; mps2-an500.ld: QEMU's Cortex-M7
 * board), which defines the regions FLASH and RAM.
 *
 * There is no heap: no heap section and no `end`/`__end__` symbol, so
 * newlib's _sbrk (and with it malloc) cannot be linked even by accident.
 */
ENTRY(Reset_Handler)

/* Main stack (MSP) size; the control step needs a few KiB. */
__stack_size__ = DEFINED(__stack_size__) ? __stack_size__ : 32K;
_estack = ORIGIN(RAM) + LENGTH(RAM);

SECTIONS
{
  .isr_vector : ALIGN(4)
  {
    KEEP(*(.isr_vector))
  } > FLASH

  .text : ALIGN(4)
  {
    *(.text .text.* .gnu.linkonce.t.*)
    *(.glue_7) *(.glue_7t) *(.vfp11_veneer) *(.v4_bx)
    *(.rodata .rodata.* .gnu.linkonce.r.*)
    . = ALIGN(4);
  } > FLASH

  /* Unwind tables: present only if something was built with them; the
   * image check (tests/baremetal/check_image.sh) rejects any unwinder. */
  .ARM.extab : ALIGN(4) { *(.ARM.extab* .gnu.linkonce.armextab.*) } > FLASH
  .ARM.exidx : ALIGN(4)
  {
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  } > FLASH

  /* Static constructors, run by Reset_Handler (startup.c) before main. */
  .preinit_array : ALIGN(4)
  {
    PROVIDE_HIDDEN(__preinit_array_start = .);
    KEEP(*(.preinit_array*))
    PROVIDE_HIDDEN(__preinit_array_end = .);
  } > FLASH
  .init_array : ALIGN(4)
  {
    PROVIDE_HIDDEN(__init_array_start = .);
    KEEP(*(SORT(.init_array.*)))
    KEEP(*(.init_array*))
    PROVIDE_HIDDEN(__init_array_end = .);
  } > FLASH
  /* Never run (main does not return), kept only so that nothing is silently lost. */
  .fini_array : ALIGN(4)
  {
    KEEP(*(SORT(.fini_array.*)))
    KEEP(*(.fini_array*))
  } > FLASH

  /* Initialised data: stored in FLASH, copied to RAM by Reset_Handler. */
  _sidata = LOADADDR(.data);
  .data : ALIGN(8)
  {
    _sdata = .;
    *(.data .data.* .gnu.linkonce.d.*)
    . = ALIGN(8);
    _edata = .;
  } > RAM AT > FLASH

  /* Zero-initialised data, cleared by Reset_Handler. */
  .bss (NOLOAD) : ALIGN(8)
  {
    _sbss = .;
    __bss_start__ = _sbss;
    *(.bss .bss.* .gnu.linkonce.b.*)
    *(COMMON)
    . = ALIGN(8);
    _ebss = .;
    __bss_end__ = _ebss;
  } > RAM

  /* The main stack grows down from the top of RAM (_estack); check that it
   * fits above .bss.  (Not a section, so `size` reports .data/.bss alone.) */
  ASSERT(_ebss + __stack_size__ <= _estack, "RAM overflow: .data + .bss + stack do not fit in RAM")

  .ARM.attributes 0 : { *(.ARM.attributes) }
}
