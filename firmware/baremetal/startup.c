/* Startup for the camtrack bare-metal image (generic Cortex-M7, see cortex-m7.ld).
 *
 * Reset_Handler: enable the FPU (CPACR CP10/CP11 full access) before any
 * floating-point instruction can run, point VTOR at this vector table, copy
 * .data from FLASH, zero .bss, run the static constructors (.preinit_array,
 * .init_array), call main.  No C library start-up code is used (-nostartfiles).
 *
 * This file must not touch the FPU or call the C library before the FPU is on:
 * it is built with -fno-tree-loop-distribute-patterns so that the copy loops
 * stay loops (no memcpy/memset calls).
 */
#include <stdint.h>

extern uint32_t _estack;
/* Region bounds from cortex-m7.ld, declared as arrays of unknown size. */
extern uint32_t _sidata[], _sdata[], _edata[], _sbss[], _ebss[];
extern void (*__preinit_array_start[])(void);
extern void (*__preinit_array_end[])(void);
extern void (*__init_array_start[])(void);
extern void (*__init_array_end[])(void);

extern int main(void);

void Reset_Handler(void);
void Default_Handler(void);

/* Core exceptions; each may be overridden by a strong definition elsewhere. */
void NMI_Handler(void) __attribute__((weak, alias("Default_Handler")));
void HardFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void MemManage_Handler(void) __attribute__((weak, alias("Default_Handler")));
void BusFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void UsageFault_Handler(void) __attribute__((weak, alias("Default_Handler")));
void SVC_Handler(void) __attribute__((weak, alias("Default_Handler")));
void DebugMon_Handler(void) __attribute__((weak, alias("Default_Handler")));
void PendSV_Handler(void) __attribute__((weak, alias("Default_Handler")));
void SysTick_Handler(void) __attribute__((weak, alias("Default_Handler")));

/* Generic part: this many external interrupts, all to Default_Handler. */
#define CAMTRACK_EXTERNAL_IRQS 32

typedef void (*vector_t)(void);

__attribute__((section(".isr_vector"), used)) const vector_t g_vector_table[16 + CAMTRACK_EXTERNAL_IRQS] = {
    (vector_t)(uintptr_t)&_estack, /* initial main stack pointer */
    Reset_Handler,
    NMI_Handler,
    HardFault_Handler,
    MemManage_Handler,
    BusFault_Handler,
    UsageFault_Handler,
    0,
    0,
    0,
    0, /* reserved */
    SVC_Handler,
    DebugMon_Handler,
    0, /* reserved */
    PendSV_Handler,
    SysTick_Handler,
    [16 ... 16 + CAMTRACK_EXTERNAL_IRQS - 1] = Default_Handler,
};

#define SCB_VTOR (*(volatile uint32_t*)0xE000ED08u)
#define SCB_CPACR (*(volatile uint32_t*)0xE000ED88u)

void Reset_Handler(void) {
    /* FPU: CP10 and CP11 full access (bits 20-23), then make it take effect. */
    SCB_CPACR |= (0xFu << 20);
    __asm volatile("dsb\n\tisb" ::: "memory");
    SCB_VTOR = (uint32_t)(uintptr_t)g_vector_table;

    /* Linker symbols delimit the regions; compare addresses, not pointers to
     * (formally) different objects. */
    const uintptr_t data_words = ((uintptr_t)_edata - (uintptr_t)_sdata) / sizeof(uint32_t);
    for (uintptr_t i = 0; i < data_words; ++i) _sdata[i] = _sidata[i];
    const uintptr_t bss_words = ((uintptr_t)_ebss - (uintptr_t)_sbss) / sizeof(uint32_t);
    for (uintptr_t i = 0; i < bss_words; ++i) _sbss[i] = 0u;

    typedef void (*ctor_t)(void);
    const uintptr_t npre = ((uintptr_t)__preinit_array_end - (uintptr_t)__preinit_array_start) / sizeof(ctor_t);
    for (uintptr_t i = 0; i < npre; ++i) __preinit_array_start[i]();
    const uintptr_t ninit = ((uintptr_t)__init_array_end - (uintptr_t)__init_array_start) / sizeof(ctor_t);
    for (uintptr_t i = 0; i < ninit; ++i) __init_array_start[i]();

    (void)main();
    for (;;) __asm volatile("wfi");
}

/* Any unexpected exception or interrupt: stop here (a debugger shows where). */
void Default_Handler(void) {
    for (;;) __asm volatile("" ::: "memory");
}
