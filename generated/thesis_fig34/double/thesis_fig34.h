/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * thesis_fig34: AHO natural entrainment (3.28), 3 DOF, z_modal = t_in z, u = t_out u_modal
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from
 * the state at the end of the sample (x_next: no loop delay, docs/c_api.md).
 * Design: design.json (sha256 78b5b2b95240d60d1c13eda4c403d3dd5fb903f1fd07a434c8cc0d0c13e9c68f), controller "aho".
 * amplitude = 1.0
 * mu = 2.0
 * gamma = 1.0
 * eta = 1.0
 * kappa = 1.0
 * zeta = 1.0
 *
 * THESIS_FIG34_init: x1 = 0, x2 = alpha, y1 = omega (modal.omega), y2 = y3 = 0: first output y2(dt) y1 x2, about 0 (u is computed from the state at the end of the sample).
 *   Call it at boot and to clear FAULT (the only call that does).
 * thesis_fig34_engage: call it when the force output is enabled (switch-on; cpgdesign verify's
 *   scenarios with a switch-on do).  It does nothing while FAULT is latched.
 *   THESIS_FIG34_ENGAGE_KEEPS_STATE 0: as thesis_fig34_init (FAULT excepted): the controller is
 *   started from its initial state when its force is applied.
 * THESIS_FIG34_U_MAX: 2 x the largest orbit force alpha omega max |t_out (d, delta)| over the design orbit, the plant and each plant_schedule entry (omega, d, delta from its M, D, K).
 *
 * Envelope (docs/c_api.md), derived at codegen from the design orbit unless given:
 *   design orbit: the natural oscillation of the targeted mode, amplitude alpha = 1.0, of the
 *     design (modal), the plant and each plant_schedule entry
 *   z_max = {6.0, 3.0, 3.0}: 6 x the orbit's amplitude of each z[i] (floored at 0.5 x the
 *     largest)
 *   dz_max = {0.018, 0.009, 0.009}: 6 x the orbit's speed of each z[i] (amplitude x omega,
 *     floored at 0.5 x the largest) x dt
 *   sensor_noise = {0.05, 0.025, 0.025}: 0.05 x the orbit's amplitude of each z[i] (floored at
 *     0.5 x the largest): white noise up to this level is rejected on under 0.1 % of the samples
 *     (codegen --sensor-noise states a sensor's own)
 *   dz_noise = {0.25, 0.125, 0.125}: 5 x sensor_noise (the difference of two noisy samples at
 *     3.5 sigma)
 *   x_max = {6.0, 6.0, 18.0, 12.0, 6.0, 6.0}: 6 x the orbit's peak of each state (floored at 0.5
 *     x the largest of its kind)
 *   du_max = 0.042431: the design's default u_max (12.0) x rho x dt: its full range in 1/rho,
 *     rho = 3.53592 1/s the fastest rate
 *   reject_limit = 33: floor(0.1 rad / (omega_max dt)), omega_max = 3.0 rad/s: a held value lags
 *     by < 10 % of the amplitude
 *   stuck_limit = 167: ceil(0.5 rad / (omega_max dt)), omega_max = 3.0 rad/s: a sensor that
 *     repeats its sample that long, from a moment the force was on, is stuck (an encoder's dwell
 *     at a turning point is shorter, module notes)
 *   stuck_force = 1.5: 0.25 x the orbit's largest force (6, at most u_max)
 *   offset_max = {0.5, 0.25, 0.25}: 0.5 x the orbit's amplitude of each z[i] (floored at 0.5 x
 *     the largest): the running mean of a z[i] beyond it latches FAULT (an offset or a drift of
 *     the sensor; codegen --offset-max states a rig's own, 0 switches the test off)
 *   offset_time = 3.33333 s: 10 / omega, omega = 3.0 rad/s: the orbit's ripple in the mean is
 *     (omega tau)^-2 = 0.01 of its amplitude
 *   offset_rate = 0.000299955: 1 - exp(-dt / offset_time) per sample, each of the two stages
 *   offset_arm = 41888 samples after init or engage: the soft start, or 20 design periods if
 *     longer (the AHO adapts that long from a displaced start)
 *   fault_ramp = 524 samples (0.5235987755982988 s): 0.25 x the design period 2 pi / omega,
 *     omega = 3.0 rad/s (peak force to zero on the orbit)
 *   margins 6 (z, jump, state): the verification scenarios leave the orbit by up to 4.2 x in z,
 *     4.0 x in the jump and 4.65 x in the state (perturbed start of nominal, free response of
 *     paper_fig2) and must not be rejected or faulted; the AHO's plant schedule enters through
 *     the entries' own orbits
 * Input screening, per DOF: a z[i] that is not finite, has |z[i]| > THESIS_FIG34_Z_MAX_<i> or differs
 *   from the last accepted value by more than THESIS_FIG34_DZ_MAX_<i> x (rejected samples in a row + 1)
 *   + THESIS_FIG34_DZ_NOISE_<i> (5 x the sensor's stated noise) is rejected: the last accepted value
 *   is used for the step (INPUT_REJECTED).  More than THESIS_FIG34_REJECT_LIMIT rejected samples of a
 *   z[i] in a row raise FAULT.
 * After init the first accepted sample is checked against the range only; until THESIS_FIG34_CONFIRM
 *   samples agree, a sample that jumps from it replaces it (INPUT_REJECTED: the earlier one was
 *   implausible), so a glitch on the first sample does not become the reference.
 * Stuck sensor: a finite in-range z[i] equal to the previous one, counted from a sample where some
 *   |last u| >= THESIS_FIG34_STUCK_FORCE, more than THESIS_FIG34_STUCK_LIMIT times in a row raises FAULT
 *   with SENSOR_STUCK.
 * Offset or drift: from THESIS_FIG34_OFFSET_ARM samples after init or engage on (s->soft counts them;
 *   at least the soft start), the accepted z[i] passes
 *   through two first-order low-pass stages of gain THESIS_FIG34_OFFSET_RATE per sample (time
 *   constant 3.33333 s each, from 0 at init and engage); a running mean with
 *   |mean| > THESIS_FIG34_OFFSET_MAX_<i> (> 0) raises FAULT with SENSOR_OFFSET.
 * State bounds: a new state with |x[j]| > THESIS_FIG34_X_MAX_<j> raises FAULT, and so does a state that is not
 *   finite or outside them at the start of a step (the step never stores one: a caller's or corrupted); each
 *   such x[j] is first set to 0.
 * FAULT is latched until thesis_fig34_init: the state is frozen, nothing is evaluated, and the force
 *   ramps linearly from its last value to 0 over THESIS_FIG34_FAULT_RAMP samples (not stepped).
 * Output: |u[i]| <= THESIS_FIG34_U_MAX and |u[i] - last u[i]| <= THESIS_FIG34_DU_MAX per sample (SATURATED).
 * Switch-on: thesis_fig34_init sets the last output to 0 and marks z as not yet seen: the first
 *   sample is checked against the range only (switch-on anywhere on the motion), and the force
 *   rises from 0 by at most THESIS_FIG34_DU_MAX per sample.
 * Soft start: none (THESIS_FIG34_SOFT_START 0): the force is the controller's output from the
 *   first sample after thesis_fig34_init on.
 *   soft_start = 0 samples (0.0 design periods): none by default: the AHO's force starts at 0
 *     and grows as its damping estimate adapts
 *
 * thesis_fig34_step returns 0 or a sum of THESIS_FIG34_STATUS_* bits:
 *   INPUT_REJECTED: some z[i] was rejected and its last accepted value held (the state advances);
 *   NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some u[i] was clipped to +-THESIS_FIG34_U_MAX or its change to +-THESIS_FIG34_DU_MAX;
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written);
 *   FAULT: latched (see above); u is the fault ramp;
 *   SENSOR_STUCK: with FAULT, a stuck sensor latched it;
 *   SENSOR_OFFSET: with FAULT, the running mean of a z[i] beyond OFFSET_MAX latched it.
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef THESIS_FIG34_H
#define THESIS_FIG34_H

#ifdef __cplusplus
extern "C" {
#endif

typedef double thesis_fig34_real;

#define THESIS_FIG34_DT 0.001  /* sample time the step was generated for (s) */
#define THESIS_FIG34_NZ 3  /* measured positions in, forces out */
#define THESIS_FIG34_NX 6  /* controller states */
#define THESIS_FIG34_SUBSTEPS 1  /* RK4 steps per sample */
#define THESIS_FIG34_U_MAX 12.0  /* output saturation |u[i]| <= U_MAX */
#define THESIS_FIG34_DU_MAX 0.042431  /* output slew |u[i] - last u[i]| <= DU_MAX per sample */
#define THESIS_FIG34_REJECT_LIMIT 33  /* FAULT after more rejected samples of a z[i] in a row */
#define THESIS_FIG34_CONFIRM 3  /* consistent samples after init before the jump's reference is trusted */
#define THESIS_FIG34_STUCK_LIMIT 167  /* FAULT after more repeats of a z[i] from a moment the force was on (0: off) */
#define THESIS_FIG34_STUCK_FORCE 1.5  /* the force above which the stuck test starts counting */
#define THESIS_FIG34_OFFSET_ARM 41888  /* samples after init or engage before the offset test runs (>= SOFT_START) */
#define THESIS_FIG34_OFFSET_RATE 0.000299955  /* gain per sample of the offset test's two low-pass stages */
#define THESIS_FIG34_FAULT_RAMP 524  /* samples of the force ramp to 0 after FAULT (0.5235987755982988 s) */
#define THESIS_FIG34_ENGAGE_KEEPS_STATE 0  /* thesis_fig34_engage keeps the state (1) or is init (0) */
#define THESIS_FIG34_SOFT_START 0  /* samples of the soft start after init (0: none) */
#define THESIS_FIG34_Z_MAX_0 6.0  /* range |z[0]| */
#define THESIS_FIG34_Z_MAX_1 3.0  /* range |z[1]| */
#define THESIS_FIG34_Z_MAX_2 3.0  /* range |z[2]| */
#define THESIS_FIG34_DZ_MAX_0 0.018  /* jump of z[0] per sample */
#define THESIS_FIG34_DZ_MAX_1 0.009  /* jump of z[1] per sample */
#define THESIS_FIG34_DZ_MAX_2 0.009  /* jump of z[2] per sample */
#define THESIS_FIG34_DZ_NOISE_0 0.25  /* the jump test's allowance for the noise of z[0] */
#define THESIS_FIG34_DZ_NOISE_1 0.125  /* the jump test's allowance for the noise of z[1] */
#define THESIS_FIG34_DZ_NOISE_2 0.125  /* the jump test's allowance for the noise of z[2] */
#define THESIS_FIG34_OFFSET_MAX_0 0.5  /* bound of the running mean of z[0] (0: no offset test) */
#define THESIS_FIG34_OFFSET_MAX_1 0.25  /* bound of the running mean of z[1] (0: no offset test) */
#define THESIS_FIG34_OFFSET_MAX_2 0.25  /* bound of the running mean of z[2] (0: no offset test) */
#define THESIS_FIG34_X_MAX_0 6.0  /* bound |x[0]| (x1) */
#define THESIS_FIG34_X_MAX_1 6.0  /* bound |x[1]| (x2) */
#define THESIS_FIG34_X_MAX_2 18.0  /* bound |x[2]| (y1) */
#define THESIS_FIG34_X_MAX_3 12.0  /* bound |x[3]| (y2) */
#define THESIS_FIG34_X_MAX_4 6.0  /* bound |x[4]| (y3_1) */
#define THESIS_FIG34_X_MAX_5 6.0  /* bound |x[5]| (y3_2) */

#define THESIS_FIG34_STATUS_INPUT_REJECTED 1
#define THESIS_FIG34_STATUS_NONFINITE_STATE 2
#define THESIS_FIG34_STATUS_NONFINITE_OUTPUT 4
#define THESIS_FIG34_STATUS_SATURATED 8
#define THESIS_FIG34_STATUS_BAD_ARGUMENT 16
#define THESIS_FIG34_STATUS_FAULT 32
#define THESIS_FIG34_STATUS_SENSOR_STUCK 64
#define THESIS_FIG34_STATUS_SENSOR_OFFSET 128
/* Kept for code written against earlier headers: a non-finite z is one kind of rejected sample. */
#define THESIS_FIG34_STATUS_NONFINITE_INPUT THESIS_FIG34_STATUS_INPUT_REJECTED

/* All controller memory; the caller owns it. */
typedef struct {
    thesis_fig34_real x[THESIS_FIG34_NX];  /* controller state: x1, x2, y1, y2, y3_1, y3_2 */
    thesis_fig34_real z_good[THESIS_FIG34_NZ];  /* last accepted z (held while samples are rejected) */
    thesis_fig34_real u_last[THESIS_FIG34_NZ];  /* last output (slew reference; the fault ramp starts from it) */
    int held[THESIS_FIG34_NZ];  /* rejected samples of z[i] in a row */
    int valid[THESIS_FIG34_NZ];  /* consistent samples of z[i] accepted since init, up to CONFIRM (0: the jump is not checked; below CONFIRM a jump re-seeds the reference) */
    int fault;  /* 1: FAULT latched (cleared by init) */
    int ramp;  /* samples left of the fault ramp */
    int soft;  /* samples since init or engage, counted up to OFFSET_ARM (>= SOFT_START): the soft start's and the offset test's clock */
    thesis_fig34_real z_prev[THESIS_FIG34_NZ];  /* last finite in-range z[i] (a stuck sensor repeats it) */
    int stuck[THESIS_FIG34_NZ];  /* samples in a row z[i] repeated z_prev[i], counted from a sample with the force on */
    thesis_fig34_real z_lp[THESIS_FIG34_NZ];  /* first low-pass stage of the accepted z[i] (the offset test; 0 until the soft start is over) */
    thesis_fig34_real z_mean[THESIS_FIG34_NZ];  /* second stage: the running mean of z[i] the offset test bounds */
} thesis_fig34_state;

/* The ACSL contracts (Frama-C's specification language) of the three functions: checked on every input by
   cpgdesign verify GENDIR --target frama-c (docs/c_api.md, section Proof); comments to a C compiler.  A bound
   is the exact value of the C constant (<NAME>_U_MAX, <NAME>_X_MAX_<j>) in hexadecimal: ACSL's numbers are real. */

/* Set the design's initial state and clear the envelope's memory and FAULT (see above). */
/*@ requires s == \null || \valid(s);
  @ assigns *s;
  @ behavior given:
  @   assumes s != \null;
  @   ensures s->fault == 0;
  @   ensures -0x1.8000000000000p+2 <= s->x[0] <= 0x1.8000000000000p+2;
  @   ensures -0x1.8000000000000p+2 <= s->x[1] <= 0x1.8000000000000p+2;
  @   ensures -0x1.2000000000000p+4 <= s->x[2] <= 0x1.2000000000000p+4;
  @   ensures -0x1.8000000000000p+3 <= s->x[3] <= 0x1.8000000000000p+3;
  @   ensures -0x1.8000000000000p+2 <= s->x[4] <= 0x1.8000000000000p+2;
  @   ensures -0x1.8000000000000p+2 <= s->x[5] <= 0x1.8000000000000p+2;
  @ behavior null:
  @   assumes s == \null;
  @   assigns \nothing;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
void thesis_fig34_init(thesis_fig34_state *s);

/* Switch-on: the force is enabled from the next step (see above; no effect while FAULT is latched). */
/*@ requires s == \null || \valid(s);
  @ assigns *s;
  @ behavior running:
  @   assumes s != \null && s->fault == 0;
  @ behavior latched:
  @   assumes s != \null && s->fault != 0;
  @   assigns \nothing;
  @ behavior null:
  @   assumes s == \null;
  @   assigns \nothing;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
void thesis_fig34_engage(thesis_fig34_state *s);

/* One sample: read z[THESIS_FIG34_NZ], write u[THESIS_FIG34_NZ], advance s; returns the status bits. */
/*@ requires s == \null || \valid(s);
  @ requires z == \null || \valid_read(z + (0 .. THESIS_FIG34_NZ - 1));
  @ requires u == \null || \valid(u + (0 .. THESIS_FIG34_NZ - 1));
  @ assigns *s, u[0 .. THESIS_FIG34_NZ - 1];
  @ behavior given:
  @   assumes s != \null && z != \null && u != \null;
  @   requires \separated(s, z + (0 .. THESIS_FIG34_NZ - 1), u + (0 .. THESIS_FIG34_NZ - 1));
  @   ensures \forall integer i; 0 <= i < THESIS_FIG34_NZ ==> \is_finite(u[i]) && -0x1.8000000000000p+3 <= u[i] <= 0x1.8000000000000p+3;
  @   ensures -0x1.8000000000000p+2 <= s->x[0] <= 0x1.8000000000000p+2;
  @   ensures -0x1.8000000000000p+2 <= s->x[1] <= 0x1.8000000000000p+2;
  @   ensures -0x1.2000000000000p+4 <= s->x[2] <= 0x1.2000000000000p+4;
  @   ensures -0x1.8000000000000p+3 <= s->x[3] <= 0x1.8000000000000p+3;
  @   ensures -0x1.8000000000000p+2 <= s->x[4] <= 0x1.8000000000000p+2;
  @   ensures -0x1.8000000000000p+2 <= s->x[5] <= 0x1.8000000000000p+2;
  @   ensures 0 <= \result && (\result & ~255) == 0;
  @ behavior null:
  @   assumes s == \null || z == \null || u == \null;
  @   assigns \nothing;
  @   ensures \result == THESIS_FIG34_STATUS_BAD_ARGUMENT;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
int thesis_fig34_step(thesis_fig34_state *s, const thesis_fig34_real *z, thesis_fig34_real *u);

#ifdef __cplusplus
}
#endif

#endif /* THESIS_FIG34_H */
