/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * thesis_sec26: RIO (7)-(8): pddot = 2 varpi (L Psi(pdot) + h l z - pdot) - varpi^2 p, u = g l' Psi(pdot)
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from the state at the
 * start of the sample, before the state advances.
 * Design: design.json (sha256 008f8c8ad0a4c5448252189afd194e2b72d2e714a25a95eb9d6f1decae02e21e), controller "rio".
 * g = 42.86704917303638
 * h = 0.1
 * mu = 1.01
 * varpi = 3.0
 *
 * THESIS_SEC26_init: x = 0: the RIO at rest, first output u = 0.
 *   Call it when the force output is enabled (switch-on), not only at boot: a controller
 *   stepped while its output is not applied drifts from the state the loop needs
 *   (cpgdesign verify, scenario physical_load, reports both policies).
 * THESIS_SEC26_U_MAX: 2 |g|, the largest force the RIO can produce (|l' Psi| <= 2).
 *
 * thesis_sec26_step returns 0 or a sum of THESIS_SEC26_STATUS_* bits:
 *   NONFINITE_INPUT, NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some |u[i]| exceeded THESIS_SEC26_U_MAX and was clipped (the state advances);
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written).
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef THESIS_SEC26_H
#define THESIS_SEC26_H

#ifdef __cplusplus
extern "C" {
#endif

typedef float thesis_sec26_real;

#define THESIS_SEC26_DT 0.001f  /* sample time the step was generated for (s) */
#define THESIS_SEC26_NZ 1  /* measured positions in, forces out */
#define THESIS_SEC26_NX 4  /* controller states */
#define THESIS_SEC26_SUBSTEPS 1  /* RK4 steps per sample */
#define THESIS_SEC26_U_MAX 85.7341f  /* output saturation |u[i]| <= U_MAX */

#define THESIS_SEC26_STATUS_NONFINITE_INPUT 1
#define THESIS_SEC26_STATUS_NONFINITE_STATE 2
#define THESIS_SEC26_STATUS_NONFINITE_OUTPUT 4
#define THESIS_SEC26_STATUS_SATURATED 8
#define THESIS_SEC26_STATUS_BAD_ARGUMENT 16

/* All controller memory; the caller owns it. */
typedef struct {
    thesis_sec26_real x[THESIS_SEC26_NX];  /* p1, p2, p1dot, p2dot */
} thesis_sec26_state;

/* Set the design's initial state (see above). */
void thesis_sec26_init(thesis_sec26_state *s);

/* One sample: read z[THESIS_SEC26_NZ], write u[THESIS_SEC26_NZ], advance s; returns the status bits. */
int thesis_sec26_step(thesis_sec26_state *s, const thesis_sec26_real *z, thesis_sec26_real *u);

#ifdef __cplusplus
}
#endif

#endif /* THESIS_SEC26_H */
