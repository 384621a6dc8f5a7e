/* generated from cmake_example_startup.c.j2 by cpgdesign 0.1.0, do not edit */
/* thesis_sec26 (double): startup of the bare-metal example (thesis_sec26_example.c) for a Cortex-M4F: vector
 * table with the SysTick handler, .data copy, .bss zeroing, FPU enable, and the stop through ARM
 * semihosting (SYS_EXIT_EXTENDED) the toolkit's QEMU test reads. */
#include <stdint.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, __stack_top;
int main(void);
void thesis_sec26_example_reset(void);
void thesis_sec26_example_fault(void);
void thesis_sec26_example_systick(void);
void thesis_sec26_example_stop(int status);

void thesis_sec26_example_stop(int status)
{
    uint32_t block[2];
    register int r0 __asm__("r0") = 0x20; /* SYS_EXIT_EXTENDED */
    register void *r1 __asm__("r1") = block;
    block[0] = 0x20026u; /* ADP_Stopped_ApplicationExit */
    block[1] = (uint32_t)status;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    for (;;) {
    }
}

void thesis_sec26_example_fault(void)
{
    thesis_sec26_example_stop(101);
}

void thesis_sec26_example_reset(void)
{
    uint32_t *src = &_sidata;
    uint32_t *dst = &_sdata;
    while (dst < &_edata) {
        *dst++ = *src++;
    }
    for (dst = &_sbss; dst < &_ebss; ++dst) {
        *dst = 0u;
    }
    *(volatile uint32_t *)0xE000ED88u |= (0xFu << 20); /* CPACR: CP10, CP11 full access (FPU) */
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    thesis_sec26_example_stop(main());
}

struct thesis_sec26_example_vectors {
    uint32_t *stack_top;
    void (*handler[15])(void);
};

/* Reset, NMI, HardFault, MemManage, BusFault, UsageFault, 4 reserved, SVCall, DebugMon, reserved,
   PendSV, SysTick. */
__attribute__((section(".vectors"), used)) static const struct thesis_sec26_example_vectors vectors = {
    &__stack_top,
    { thesis_sec26_example_reset, thesis_sec26_example_fault, thesis_sec26_example_fault, thesis_sec26_example_fault,
      thesis_sec26_example_fault, thesis_sec26_example_fault, 0, 0, 0, 0, thesis_sec26_example_fault,
      thesis_sec26_example_fault, 0, thesis_sec26_example_fault, thesis_sec26_example_systick },
};
