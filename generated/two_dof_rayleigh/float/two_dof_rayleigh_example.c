/* generated from cmake_example.c.j2 by cpgdesign 0.1.0, do not edit */
/* two_dof_rayleigh (float): an example bare-metal main for a Cortex-M4F: the SysTick interrupt fires every
 * TWO_DOF_RAYLEIGH_DT = 0.001 s and calls two_dof_rayleigh_step once per tick.
 *
 * Replace read_position() with the encoder read and apply_force() with the actuator command of your
 * board.  As generated, read_position() returns a test signal inside the controller's envelope (the
 * design orbit's amplitude of each z[i] at the design frequency, 2.5 rad/s) and the
 * example stops after 250 ticks through ARM semihosting with status 0 when no sample
 * was rejected, no FAULT latched and every u finite (1 otherwise): that is how the toolkit's tests
 * run it on QEMU's mps2-an386.  On a board without a debugger, semihosting halts: remove the
 * stop() call.
 *
 * CPU_HZ: the SysTick clock (the core clock, CLKSOURCE = 1); 25000000 on QEMU's mps2-an386.
 */
#include <stdint.h>
#include <math.h>
#include "two_dof_rayleigh.h"

#ifndef CPU_HZ
#define CPU_HZ 25000000u
#endif
#ifndef EXAMPLE_STEPS
#define EXAMPLE_STEPS 250u
#endif

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)

void two_dof_rayleigh_example_systick(void);
void two_dof_rayleigh_example_stop(int status);

/* The controller's memory and the example's bookkeeping: the only mutable objects, written by the
   SysTick handler and read by main (volatile where main reads them). */
static two_dof_rayleigh_state controller;
static volatile uint32_t ticks;
static volatile int worst;

static const float amplitude[TWO_DOF_RAYLEIGH_NZ] = { 0.3f, 0.2f };

static void read_position(uint32_t k, two_dof_rayleigh_real *z)
{
    const float wt = (float)(2.5f * (float)k * (float)TWO_DOF_RAYLEIGH_DT);
    int i;
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        z[i] = amplitude[i] * sinf(wt);
    }
#ifdef EXAMPLE_GLITCH_AT
    /* A bad encoder sample, to see the envelope reject it (the example then stops with status 1). */
    if (k == (uint32_t)(EXAMPLE_GLITCH_AT)) {
        z[0] = (float)1e6;
    }
#endif
}

static void apply_force(const two_dof_rayleigh_real *u)
{
    int i;
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        if (!(fabsf(u[i]) <= TWO_DOF_RAYLEIGH_U_MAX)) {
            worst |= 0x100;  /* not finite or beyond the output limit: never expected */
        }
    }
}

void two_dof_rayleigh_example_systick(void)
{
    two_dof_rayleigh_real z[TWO_DOF_RAYLEIGH_NZ];
    two_dof_rayleigh_real u[TWO_DOF_RAYLEIGH_NZ];
    int status;
    if (ticks >= EXAMPLE_STEPS) {
        return;
    }
    read_position(ticks, z);
    status = two_dof_rayleigh_step(&controller, z, u);
    apply_force(u);
    worst |= status & (TWO_DOF_RAYLEIGH_STATUS_INPUT_REJECTED | TWO_DOF_RAYLEIGH_STATUS_FAULT | TWO_DOF_RAYLEIGH_STATUS_NONFINITE_STATE |
                       TWO_DOF_RAYLEIGH_STATUS_NONFINITE_OUTPUT | TWO_DOF_RAYLEIGH_STATUS_BAD_ARGUMENT);
    ticks = ticks + 1u;
}

int main(void)
{
    two_dof_rayleigh_init(&controller);
    SYST_RVR = (uint32_t)((float)CPU_HZ * (float)TWO_DOF_RAYLEIGH_DT + (float)0.5) - 1u;
    SYST_CVR = 0u;
    SYST_CSR = 7u;  /* enable, interrupt, core clock */
    while (ticks < EXAMPLE_STEPS) {
        __asm__ volatile("wfi");
    }
    SYST_CSR = 0u;
    two_dof_rayleigh_example_stop(worst == 0 ? 0 : 1);
    return 0;
}
