/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * two_dof_rayleigh: 2-DOF RIO (2.26): z_m = E' M z, one RIO (7)-(8) per mode, u = M E u_m
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from the state at the
 * start of the sample, before the state advances.
 * Design: design.json (sha256 ddd02d71680fb1d5f0ba539667601b46c8e1bad3cc6ab5ec6a94e8596f486241), controller "rio_modal".
 * g = [3.6290865433878707, 1.196451801029525]
 * h = [0.12, 0.36]
 * mu = [1.01, 1.003]
 * varpi = [3.5, 3.5]
 *
 * TWO_DOF_RAYLEIGH_init: x = 0: every RIO at rest, first output u = 0.
 *   Call it when the force output is enabled (switch-on), not only at boot: a controller
 *   stepped while its output is not applied drifts from the state the loop needs
 *   (cpgdesign verify, scenario physical_load, reports both policies).
 * TWO_DOF_RAYLEIGH_U_MAX: 2 max_j sum_i |(M E)_ji| |g_i|, the largest force the RIOs can produce.
 *
 * two_dof_rayleigh_step returns 0 or a sum of TWO_DOF_RAYLEIGH_STATUS_* bits:
 *   NONFINITE_INPUT, NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some |u[i]| exceeded TWO_DOF_RAYLEIGH_U_MAX and was clipped (the state advances);
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written).
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef TWO_DOF_RAYLEIGH_H
#define TWO_DOF_RAYLEIGH_H

#ifdef __cplusplus
extern "C" {
#endif

typedef float two_dof_rayleigh_real;

#define TWO_DOF_RAYLEIGH_DT 0.001f  /* sample time the step was generated for (s) */
#define TWO_DOF_RAYLEIGH_NZ 2  /* measured positions in, forces out */
#define TWO_DOF_RAYLEIGH_NX 8  /* controller states */
#define TWO_DOF_RAYLEIGH_SUBSTEPS 1  /* RK4 steps per sample */
#define TWO_DOF_RAYLEIGH_U_MAX 10.697288f  /* output saturation |u[i]| <= U_MAX */

#define TWO_DOF_RAYLEIGH_STATUS_NONFINITE_INPUT 1
#define TWO_DOF_RAYLEIGH_STATUS_NONFINITE_STATE 2
#define TWO_DOF_RAYLEIGH_STATUS_NONFINITE_OUTPUT 4
#define TWO_DOF_RAYLEIGH_STATUS_SATURATED 8
#define TWO_DOF_RAYLEIGH_STATUS_BAD_ARGUMENT 16

/* All controller memory; the caller owns it. */
typedef struct {
    two_dof_rayleigh_real x[TWO_DOF_RAYLEIGH_NX];  /* p1_1, p2_1, p1dot_1, p2dot_1, p1_2, p2_2, p1dot_2, p2dot_2 */
} two_dof_rayleigh_state;

/* Set the design's initial state (see above). */
void two_dof_rayleigh_init(two_dof_rayleigh_state *s);

/* One sample: read z[TWO_DOF_RAYLEIGH_NZ], write u[TWO_DOF_RAYLEIGH_NZ], advance s; returns the status bits. */
int two_dof_rayleigh_step(two_dof_rayleigh_state *s, const two_dof_rayleigh_real *z, two_dof_rayleigh_real *u);

#ifdef __cplusplus
}
#endif

#endif /* TWO_DOF_RAYLEIGH_H */
