/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * thesis_fig34: AHO natural entrainment (3.28), 3 DOF, z_modal = t_in z, u = t_out u_modal
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from the state at the
 * start of the sample, before the state advances.
 * Design: design.json (sha256 aa6a03c7f15db12ffc935a2a0de385ce300491e63d65c22f5270b8f7969f389d), controller "aho".
 * amplitude = 1.0
 * mu = 2.0
 * gamma = 1.0
 * eta = 1.0
 * kappa = 1.0
 * zeta = 1.0
 *
 * THESIS_FIG34_init: x1 = 0, x2 = alpha, y1 = omega (modal.omega), y2 = y3 = 0: first output u = 0.
 *   Call it when the force output is enabled (switch-on), not only at boot: a controller
 *   stepped while its output is not applied drifts from the state the loop needs
 *   (cpgdesign verify, scenario physical_load, reports both policies).
 * THESIS_FIG34_U_MAX: 2 x the largest orbit force alpha omega max |t_out (d, delta)| over the design orbit, the plant and each plant_schedule entry (omega, d, delta from its M, D, K).
 *
 * thesis_fig34_step returns 0 or a sum of THESIS_FIG34_STATUS_* bits:
 *   NONFINITE_INPUT, NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some |u[i]| exceeded THESIS_FIG34_U_MAX and was clipped (the state advances);
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written).
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef THESIS_FIG34_H
#define THESIS_FIG34_H

#ifdef __cplusplus
extern "C" {
#endif

typedef float thesis_fig34_real;

#define THESIS_FIG34_DT 0.001f  /* sample time the step was generated for (s) */
#define THESIS_FIG34_NZ 3  /* measured positions in, forces out */
#define THESIS_FIG34_NX 6  /* controller states */
#define THESIS_FIG34_SUBSTEPS 1  /* RK4 steps per sample */
#define THESIS_FIG34_U_MAX 12.0f  /* output saturation |u[i]| <= U_MAX */

#define THESIS_FIG34_STATUS_NONFINITE_INPUT 1
#define THESIS_FIG34_STATUS_NONFINITE_STATE 2
#define THESIS_FIG34_STATUS_NONFINITE_OUTPUT 4
#define THESIS_FIG34_STATUS_SATURATED 8
#define THESIS_FIG34_STATUS_BAD_ARGUMENT 16

/* All controller memory; the caller owns it. */
typedef struct {
    thesis_fig34_real x[THESIS_FIG34_NX];  /* x1, x2, y1, y2, y3_1, y3_2 */
} thesis_fig34_state;

/* Set the design's initial state (see above). */
void thesis_fig34_init(thesis_fig34_state *s);

/* One sample: read z[THESIS_FIG34_NZ], write u[THESIS_FIG34_NZ], advance s; returns the status bits. */
int thesis_fig34_step(thesis_fig34_state *s, const thesis_fig34_real *z, thesis_fig34_real *u);

#ifdef __cplusplus
}
#endif

#endif /* THESIS_FIG34_H */
