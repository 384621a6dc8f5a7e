/* generated from cmake_example.c.j2 by cpgdesign 0.1.0, do not edit */
/* thesis_fig34 (float): an example bare-metal main for a Cortex-M4F: the SysTick interrupt fires every
 * THESIS_FIG34_DT = 0.001 s and calls thesis_fig34_step once per tick.
 *
 * Replace read_position() with the encoder read and apply_force() with the actuator command of your
 * board.  As generated, read_position() returns a test signal inside the controller's envelope (the
 * design orbit's amplitude of each z[i] at the design frequency, 3.0 rad/s) and the
 * example stops after 250 ticks through ARM semihosting with status 0 when no sample
 * was rejected, no FAULT latched and every u finite (1 otherwise): that is how the toolkit's tests
 * run it on QEMU's mps2-an386.  On a board without a debugger, semihosting halts: remove the
 * stop() call.
 *
 * CPU_HZ: the SysTick clock (the core clock, CLKSOURCE = 1); 25000000 on QEMU's mps2-an386.
 */
#include <stdint.h>
#include <math.h>
#include "thesis_fig34.h"

#ifndef CPU_HZ
#define CPU_HZ 25000000u
#endif
#ifndef EXAMPLE_STEPS
#define EXAMPLE_STEPS 250u
#endif

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

void thesis_fig34_example_systick(void);
void thesis_fig34_example_stop(int status);

/* The controller's memory and the example's bookkeeping: the only mutable objects, written by the
   SysTick handler and read by main (volatile where main reads them). */
static thesis_fig34_state controller;
static volatile uint32_t ticks;
static volatile int worst;

static const float amplitude[THESIS_FIG34_NZ] = { 1.0f, 0.0f, 0.0f };

static void read_position(uint32_t k, thesis_fig34_real *z)
{
    const float wt = (float)(3.0f * (float)k * (float)THESIS_FIG34_DT);
    int i;
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        z[i] = amplitude[i] * sinf(wt);
    }
#ifdef EXAMPLE_GLITCH_AT
    /* A bad encoder sample, to see the envelope reject it (the example then stops with status 1). */
    if (k == (uint32_t)(EXAMPLE_GLITCH_AT)) {
        z[0] = (float)1e6;
    }
#endif
}

static void apply_force(const thesis_fig34_real *u)
{
    int i;
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        if (!(fabsf(u[i]) <= THESIS_FIG34_U_MAX)) {
            worst |= 0x100;  /* not finite or beyond the output limit: never expected */
        }
    }
}

void thesis_fig34_example_systick(void)
{
    thesis_fig34_real z[THESIS_FIG34_NZ];
    thesis_fig34_real u[THESIS_FIG34_NZ];
    int status;
    if (ticks >= EXAMPLE_STEPS) {
        return;
    }
    read_position(ticks, z);
    status = thesis_fig34_step(&controller, z, u);
    apply_force(u);
    worst |= status & (THESIS_FIG34_STATUS_INPUT_REJECTED | THESIS_FIG34_STATUS_FAULT | THESIS_FIG34_STATUS_NONFINITE_STATE |
                       THESIS_FIG34_STATUS_NONFINITE_OUTPUT | THESIS_FIG34_STATUS_BAD_ARGUMENT);
    ticks = ticks + 1u;
}

int main(void)
{
    thesis_fig34_init(&controller);
    SYST_RVR = (uint32_t)((float)CPU_HZ * (float)THESIS_FIG34_DT + (float)0.5) - 1u;
    SYST_CVR = 0u;
    SYST_CSR = 7u;  /* enable, interrupt, core clock */
    while (ticks < EXAMPLE_STEPS) {
        __asm__ volatile("wfi");
    }
    SYST_CSR = 0u;
    thesis_fig34_example_stop(worst == 0 ? 0 : 1);
    return 0;
}
