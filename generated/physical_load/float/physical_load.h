/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * physical_load: RIO (7)-(8): pddot = 2 varpi (L Psi(pdot) + h l z - pdot) - varpi^2 p, u = g l' Psi(pdot)
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from the state at the
 * start of the sample, before the state advances.
 * Design: design.json (sha256 94e9ae9061cad0f154d12d84457a7c3b136e5ddf2c87a1d11f752012fa5e2460), controller "rio".
 * g = 609.6275094367522
 * h = 0.1
 * mu = 1.001
 * varpi = 10.0
 *
 * PHYSICAL_LOAD_init: x = 0: the RIO at rest, first output u = 0.
 *   Call it when the force output is enabled (switch-on), not only at boot: a controller
 *   stepped while its output is not applied drifts from the state the loop needs
 *   (cpgdesign verify, scenario physical_load, reports both policies).
 * PHYSICAL_LOAD_U_MAX: 2 |g|, the largest force the RIO can produce (|l' Psi| <= 2).
 *
 * physical_load_step returns 0 or a sum of PHYSICAL_LOAD_STATUS_* bits:
 *   NONFINITE_INPUT, NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some |u[i]| exceeded PHYSICAL_LOAD_U_MAX and was clipped (the state advances);
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written).
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef PHYSICAL_LOAD_H
#define PHYSICAL_LOAD_H

#ifdef __cplusplus
extern "C" {
#endif

typedef float physical_load_real;

#define PHYSICAL_LOAD_DT 0.001f  /* sample time the step was generated for (s) */
#define PHYSICAL_LOAD_NZ 1  /* measured positions in, forces out */
#define PHYSICAL_LOAD_NX 4  /* controller states */
#define PHYSICAL_LOAD_SUBSTEPS 1  /* RK4 steps per sample */
#define PHYSICAL_LOAD_U_MAX 1219.255f  /* output saturation |u[i]| <= U_MAX */

#define PHYSICAL_LOAD_STATUS_NONFINITE_INPUT 1
#define PHYSICAL_LOAD_STATUS_NONFINITE_STATE 2
#define PHYSICAL_LOAD_STATUS_NONFINITE_OUTPUT 4
#define PHYSICAL_LOAD_STATUS_SATURATED 8
#define PHYSICAL_LOAD_STATUS_BAD_ARGUMENT 16

/* All controller memory; the caller owns it. */
typedef struct {
    physical_load_real x[PHYSICAL_LOAD_NX];  /* p1, p2, p1dot, p2dot */
} physical_load_state;

/* Set the design's initial state (see above). */
void physical_load_init(physical_load_state *s);

/* One sample: read z[PHYSICAL_LOAD_NZ], write u[PHYSICAL_LOAD_NZ], advance s; returns the status bits. */
int physical_load_step(physical_load_state *s, const physical_load_real *z, physical_load_real *u);

#ifdef __cplusplus
}
#endif

#endif /* PHYSICAL_LOAD_H */
