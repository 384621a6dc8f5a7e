/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * physical_load: RIO (7)-(8): pddot = 2 varpi (L Psi(pdot) + h l z - pdot) - varpi^2 p, u = g l' Psi(pdot)
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from
 * the state at the start of the sample, before the state advances.
 * Design: design.json (sha256 60a90005869b94c70781e883c4fda064f5346b13a03382ad95cabd6981cbd93d), controller "rio".
 * g = 609.6275094367522
 * h = 0.1
 * mu = 1.001
 * varpi = 10.0
 *
 * PHYSICAL_LOAD_init: x = 0: the RIO at rest, first output u = 0.
 *   Call it at boot and to clear FAULT (the only call that does).
 * physical_load_engage: call it when the force output is enabled (switch-on; cpgdesign verify's
 *   scenarios with a switch-on do).  It does nothing while FAULT is latched.
 *   PHYSICAL_LOAD_ENGAGE_KEEPS_STATE 0: as physical_load_init (FAULT excepted): the RIO driven
 *   by z alone drifts from the orbit (forced multiplier 1.037 >= 1 per period).
 * PHYSICAL_LOAD_U_MAX: 4 x the largest force on the design orbit, 2 |g| psi(max |x_d|) = 15.4217, capped at 2 |g| = 1219.26 (the largest force the RIO can produce).
 *
 * Envelope (docs/c_api.md), derived at codegen from the design orbit unless given:
 *   design orbit: x_d of (10) on the target z_d = a sin(omega t), a = 0.39269908169872414, omega
 *     = 1.5707963267948966
 *   z_max = {2.35619}: 6 x the orbit's amplitude of each z[i] (floored at 0.5 x the largest)
 *   dz_max = {0.0037011}: 6 x the orbit's speed of each z[i] (amplitude x omega, floored at 0.5
 *     x the largest) x dt
 *   sensor_noise = {0.019635}: 0.05 x the orbit's amplitude of each z[i] (floored at 0.5 x the
 *     largest): white noise up to this level is rejected on under 0.1 % of the samples (codegen
 *     --sensor-noise states a sensor's own)
 *   dz_noise = {0.098175}: 5 x sensor_noise (the difference of two noisy samples at 3.5 sigma)
 *   x_max = {0.249797, 0.249797, 1.84441, 1.84441}: the RIO's state bound from init for every
 *     accepted input (|z[i]| <= z_max[i]; |psi| <= 1), proved for this step (RK4, dt, substeps),
 *     x 1.01 for rounding (codegen/state_bound.py): it covers every mode the C runs in (closed
 *     loop, before switch-on, a bench driven by any z); the closed-loop orbit reaches 0.0322 of
 *     it
 *   du_max = 2.30351: the design's default u_max (61.6867) x rho x dt: its full range in 1/rho,
 *     rho = 37.3421 1/s the fastest rate
 *   reject_limit = 63: floor(0.1 rad / (omega_max dt)), omega_max = 1.5707963267948966 rad/s: a
 *     held value lags by < 10 % of the amplitude
 *   stuck_limit = 319: ceil(0.5 rad / (omega_max dt)), omega_max = 1.5707963267948966 rad/s: a
 *     sensor that repeats its sample that long, from a moment the force was on, is stuck (an
 *     encoder's dwell at a turning point is shorter, module notes)
 *   stuck_force = 3.85542: 0.25 x the orbit's largest force (15.4217, at most u_max)
 *   offset_max = {0.19635}: 0.5 x the orbit's amplitude of each z[i] (floored at 0.5 x the
 *     largest): the running mean of a z[i] beyond it latches FAULT (an offset or a drift of the
 *     sensor; codegen --offset-max states a rig's own, 0 switches the test off)
 *   offset_time = 6.3662 s: 10 / omega, omega = 1.5707963267948966 rad/s: the orbit's ripple in
 *     the mean is (omega tau)^-2 = 0.01 of its amplitude
 *   offset_rate = 0.000157067: 1 - exp(-dt / offset_time) per sample, each of the two stages
 *   offset_arm = 40000 samples after init or engage: the soft start
 *   fault_ramp = 1000 samples (1.0 s): 0.25 x the design period 2 pi / omega, omega =
 *     1.5707963267948966 rad/s (peak force to zero on the orbit)
 *   forced (open-loop) multiplier of x_d in (10) alone: 1.037 per period: driven by z_d alone
 *     the RIO leaves x_d (unstable), its drift grows e-fold every 27.2 periods (109 s); the
 *     state stays within x_max either way
 *   margins 6 (z, jump, state): the verification scenarios leave the orbit by up to 4.2 x in z,
 *     4.0 x in the jump and 4.65 x in the state (perturbed start of nominal, free response of
 *     paper_fig2) and must not be rejected or faulted; the AHO's plant schedule enters through
 *     the entries' own orbits
 * Input screening, per DOF: a z[i] that is not finite, has |z[i]| > PHYSICAL_LOAD_Z_MAX_<i> or differs
 *   from the last accepted value by more than PHYSICAL_LOAD_DZ_MAX_<i> x (rejected samples in a row + 1)
 *   + PHYSICAL_LOAD_DZ_NOISE_<i> (5 x the sensor's stated noise) is rejected: the last accepted value
 *   is used for the step (INPUT_REJECTED).  More than PHYSICAL_LOAD_REJECT_LIMIT rejected samples of a
 *   z[i] in a row raise FAULT.
 * After init the first accepted sample is checked against the range only; until PHYSICAL_LOAD_CONFIRM
 *   samples agree, a sample that jumps from it replaces it (INPUT_REJECTED: the earlier one was
 *   implausible), so a glitch on the first sample does not become the reference.
 * Stuck sensor: a finite in-range z[i] equal to the previous one, counted from a sample where some
 *   |last u| >= PHYSICAL_LOAD_STUCK_FORCE, more than PHYSICAL_LOAD_STUCK_LIMIT times in a row raises FAULT
 *   with SENSOR_STUCK.
 * Offset or drift: from PHYSICAL_LOAD_OFFSET_ARM samples after init or engage on (s->soft counts them;
 *   at least the soft start), the accepted z[i] passes
 *   through two first-order low-pass stages of gain PHYSICAL_LOAD_OFFSET_RATE per sample (time
 *   constant 6.3662 s each, from 0 at init and engage); a running mean with
 *   |mean| > PHYSICAL_LOAD_OFFSET_MAX_<i> (> 0) while some |last u| >= PHYSICAL_LOAD_STUCK_FORCE raises
 *   FAULT with SENSOR_OFFSET (an offset with no force moves nothing: a handle left off centre).
 * State bounds: a new state with |x[j]| > PHYSICAL_LOAD_X_MAX_<j> raises FAULT, and so does a state that is not
 *   finite or outside them at the start of a step (the step never stores one: a caller's or corrupted); each
 *   such x[j] is first set to 0.
 * FAULT is latched until physical_load_init: the state is frozen, nothing is evaluated, and the force
 *   ramps linearly from its last value to 0 over PHYSICAL_LOAD_FAULT_RAMP samples (not stepped).
 * Output: |u[i]| <= PHYSICAL_LOAD_U_MAX and |u[i] - last u[i]| <= PHYSICAL_LOAD_DU_MAX per sample (SATURATED).
 * Switch-on: physical_load_init sets the last output to 0 and marks z as not yet seen: the first
 *   sample is checked against the range only (switch-on anywhere on the motion), and the force
 *   rises from 0 by at most PHYSICAL_LOAD_DU_MAX per sample.
 * Soft start: the force of the k-th sample after physical_load_init or physical_load_engage (k = 0, 1, ...; counted in
 *   s->soft) is the controller's output times 1 - exp(-k PHYSICAL_LOAD_SOFT_START_RATE), before
 *   the saturation and the slew limit, for k < PHYSICAL_LOAD_SOFT_START; from then on it is not
 *   multiplied.  The first force after init is 0.  Samples in FAULT, with a non-finite state or
 *   output, or a null argument do not count.
 *   soft_start = 40000 samples (10.0 design periods): 10 design periods, matched to a human who
 *     sheds the machine's share of the force with a time constant of one design period
 *     (cpgdesign verify --scenario switch_on); --soft-start 0 switches it off: the force rises
 *     as 1 - exp(-10 t / T_s) over T_s = 10.0 design periods, 40000 samples
 *
 * physical_load_step returns 0 or a sum of PHYSICAL_LOAD_STATUS_* bits:
 *   INPUT_REJECTED: some z[i] was rejected and its last accepted value held (the state advances);
 *   NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some u[i] was clipped to +-PHYSICAL_LOAD_U_MAX or its change to +-PHYSICAL_LOAD_DU_MAX;
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written);
 *   FAULT: latched (see above); u is the fault ramp;
 *   SENSOR_STUCK: with FAULT, a stuck sensor latched it;
 *   SENSOR_OFFSET: with FAULT, the running mean of a z[i] beyond OFFSET_MAX latched it.
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef PHYSICAL_LOAD_H
#define PHYSICAL_LOAD_H

#ifdef __cplusplus
extern "C" {
#endif

typedef double physical_load_real;

#define PHYSICAL_LOAD_DT 0.001  /* sample time the step was generated for (s) */
#define PHYSICAL_LOAD_NZ 1  /* measured positions in, forces out */
#define PHYSICAL_LOAD_NX 4  /* controller states */
#define PHYSICAL_LOAD_SUBSTEPS 1  /* RK4 steps per sample */
#define PHYSICAL_LOAD_U_MAX 61.6867  /* output saturation |u[i]| <= U_MAX */
#define PHYSICAL_LOAD_DU_MAX 2.30351  /* output slew |u[i] - last u[i]| <= DU_MAX per sample */
#define PHYSICAL_LOAD_REJECT_LIMIT 63  /* FAULT after more rejected samples of a z[i] in a row */
#define PHYSICAL_LOAD_CONFIRM 3  /* consistent samples after init before the jump's reference is trusted */
#define PHYSICAL_LOAD_STUCK_LIMIT 319  /* FAULT after more repeats of a z[i] from a moment the force was on (0: off) */
#define PHYSICAL_LOAD_STUCK_FORCE 3.85542  /* the force above which the stuck test starts counting */
#define PHYSICAL_LOAD_OFFSET_ARM 40000  /* samples after init or engage before the offset test runs (>= SOFT_START) */
#define PHYSICAL_LOAD_OFFSET_RATE 0.000157067  /* gain per sample of the offset test's two low-pass stages */
#define PHYSICAL_LOAD_FAULT_RAMP 1000  /* samples of the force ramp to 0 after FAULT (1.0 s) */
#define PHYSICAL_LOAD_ENGAGE_KEEPS_STATE 0  /* physical_load_engage keeps the state (1) or is init (0) */
#define PHYSICAL_LOAD_SOFT_START 40000  /* samples of the soft start after init (0: none) */
#define PHYSICAL_LOAD_SOFT_START_RATE 0.00025  /* soft start: 1 - exp(-k RATE) at sample k */
#define PHYSICAL_LOAD_Z_MAX_0 2.35619  /* range |z[0]| */
#define PHYSICAL_LOAD_DZ_MAX_0 0.0037011  /* jump of z[0] per sample */
#define PHYSICAL_LOAD_DZ_NOISE_0 0.098175  /* the jump test's allowance for the noise of z[0] */
#define PHYSICAL_LOAD_OFFSET_MAX_0 0.19635  /* bound of the running mean of z[0] (0: no offset test) */
#define PHYSICAL_LOAD_X_MAX_0 0.249797  /* bound |x[0]| (p1) */
#define PHYSICAL_LOAD_X_MAX_1 0.249797  /* bound |x[1]| (p2) */
#define PHYSICAL_LOAD_X_MAX_2 1.84441  /* bound |x[2]| (p1dot) */
#define PHYSICAL_LOAD_X_MAX_3 1.84441  /* bound |x[3]| (p2dot) */

#define PHYSICAL_LOAD_STATUS_INPUT_REJECTED 1
#define PHYSICAL_LOAD_STATUS_NONFINITE_STATE 2
#define PHYSICAL_LOAD_STATUS_NONFINITE_OUTPUT 4
#define PHYSICAL_LOAD_STATUS_SATURATED 8
#define PHYSICAL_LOAD_STATUS_BAD_ARGUMENT 16
#define PHYSICAL_LOAD_STATUS_FAULT 32
#define PHYSICAL_LOAD_STATUS_SENSOR_STUCK 64
#define PHYSICAL_LOAD_STATUS_SENSOR_OFFSET 128
/* Kept for code written against earlier headers: a non-finite z is one kind of rejected sample. */
#define PHYSICAL_LOAD_STATUS_NONFINITE_INPUT PHYSICAL_LOAD_STATUS_INPUT_REJECTED

/* All controller memory; the caller owns it. */
typedef struct {
    physical_load_real x[PHYSICAL_LOAD_NX];  /* controller state: p1, p2, p1dot, p2dot */
    physical_load_real z_good[PHYSICAL_LOAD_NZ];  /* last accepted z (held while samples are rejected) */
    physical_load_real u_last[PHYSICAL_LOAD_NZ];  /* last output (slew reference; the fault ramp starts from it) */
    int held[PHYSICAL_LOAD_NZ];  /* rejected samples of z[i] in a row */
    int valid[PHYSICAL_LOAD_NZ];  /* consistent samples of z[i] accepted since init, up to CONFIRM (0: the jump is not checked; below CONFIRM a jump re-seeds the reference) */
    int fault;  /* 1: FAULT latched (cleared by init) */
    int ramp;  /* samples left of the fault ramp */
    int soft;  /* samples since init or engage, counted up to OFFSET_ARM (>= SOFT_START): the soft start's and the offset test's clock */
    physical_load_real z_prev[PHYSICAL_LOAD_NZ];  /* last finite in-range z[i] (a stuck sensor repeats it) */
    int stuck[PHYSICAL_LOAD_NZ];  /* samples in a row z[i] repeated z_prev[i], counted from a sample with the force on */
    physical_load_real z_lp[PHYSICAL_LOAD_NZ];  /* first low-pass stage of the accepted z[i] (the offset test; 0 until the soft start is over) */
    physical_load_real z_mean[PHYSICAL_LOAD_NZ];  /* second stage: the running mean of z[i] the offset test bounds */
} physical_load_state;

/* The ACSL contracts (Frama-C's specification language) of the three functions: checked on every input by
   cpgdesign verify GENDIR --target frama-c (docs/c_api.md, section Proof); comments to a C compiler.  A bound
   is the exact value of the C constant (<NAME>_U_MAX, <NAME>_X_MAX_<j>) in hexadecimal: ACSL's numbers are real. */

/* Set the design's initial state and clear the envelope's memory and FAULT (see above). */
/*@ requires s == \null || \valid(s);
  @ assigns *s;
  @ behavior given:
  @   assumes s != \null;
  @   ensures s->fault == 0;
  @   ensures -0x1.ff9591cd1c7dep-3 <= s->x[0] <= 0x1.ff9591cd1c7dep-3;
  @   ensures -0x1.ff9591cd1c7dep-3 <= s->x[1] <= 0x1.ff9591cd1c7dep-3;
  @   ensures -0x1.d82b40f66a551p+0 <= s->x[2] <= 0x1.d82b40f66a551p+0;
  @   ensures -0x1.d82b40f66a551p+0 <= s->x[3] <= 0x1.d82b40f66a551p+0;
  @ behavior null:
  @   assumes s == \null;
  @   assigns \nothing;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
void physical_load_init(physical_load_state *s);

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
void physical_load_engage(physical_load_state *s);

/* One sample: read z[PHYSICAL_LOAD_NZ], write u[PHYSICAL_LOAD_NZ], advance s; returns the status bits. */
/*@ requires s == \null || \valid(s);
  @ requires z == \null || \valid_read(z + (0 .. PHYSICAL_LOAD_NZ - 1));
  @ requires u == \null || \valid(u + (0 .. PHYSICAL_LOAD_NZ - 1));
  @ assigns *s, u[0 .. PHYSICAL_LOAD_NZ - 1];
  @ behavior given:
  @   assumes s != \null && z != \null && u != \null;
  @   requires \separated(s, z + (0 .. PHYSICAL_LOAD_NZ - 1), u + (0 .. PHYSICAL_LOAD_NZ - 1));
  @   ensures \forall integer i; 0 <= i < PHYSICAL_LOAD_NZ ==> \is_finite(u[i]) && -0x1.ed7e5c91d14e4p+5 <= u[i] <= 0x1.ed7e5c91d14e4p+5;
  @   ensures -0x1.ff9591cd1c7dep-3 <= s->x[0] <= 0x1.ff9591cd1c7dep-3;
  @   ensures -0x1.ff9591cd1c7dep-3 <= s->x[1] <= 0x1.ff9591cd1c7dep-3;
  @   ensures -0x1.d82b40f66a551p+0 <= s->x[2] <= 0x1.d82b40f66a551p+0;
  @   ensures -0x1.d82b40f66a551p+0 <= s->x[3] <= 0x1.d82b40f66a551p+0;
  @   ensures 0 <= \result && (\result & ~255) == 0;
  @ behavior null:
  @   assumes s == \null || z == \null || u == \null;
  @   assigns \nothing;
  @   ensures \result == PHYSICAL_LOAD_STATUS_BAD_ARGUMENT;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
int physical_load_step(physical_load_state *s, const physical_load_real *z, physical_load_real *u);

#ifdef __cplusplus
}
#endif

#endif /* PHYSICAL_LOAD_H */
