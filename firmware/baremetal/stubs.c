/* The only C-runtime hooks the image defines itself.  Each one halts: on this
 * target there is nobody to report to, and none of them may reach newlib's
 * versions (which print through stdio, i.e. malloc and system calls).
 *
 * Release builds (NDEBUG, -O2) reference neither, and --gc-sections drops
 * them; a Debug build (-Og, assertions on) needs both:
 *   __assert_func       Eigen's and the firmware's assert() without NDEBUG
 *   __cxa_pure_virtual  the vtables of the HAL's abstract interfaces, which an
 *                       unoptimised derived-class constructor still refers to
 * A debugger finds the reason in g_camtrack_halt_* .
 */
#include <stdint.h>

volatile const char* g_camtrack_halt_file;
volatile int g_camtrack_halt_line;
volatile const char* g_camtrack_halt_expr;

__attribute__((noreturn)) static void camtrack_halt(void) {
    for (;;) __asm volatile("" ::: "memory");
}

__attribute__((noreturn)) void __assert_func(const char* file, int line, const char* func, const char* expr) {
    (void)func;
    g_camtrack_halt_file = file;
    g_camtrack_halt_line = line;
    g_camtrack_halt_expr = expr;
    camtrack_halt();
}

__attribute__((noreturn)) void __cxa_pure_virtual(void) {
    g_camtrack_halt_expr = "pure virtual call";
    camtrack_halt();
}
