/* generated from controller.h.j2 by cpgdesign 0.1.0, do not edit */
/*
 * two_dof_rayleigh: 2-DOF RIO (2.26): z_m = E' M z, one RIO (7)-(8) per mode, u = M E u_m
 * Discrete-time controller for a sample time of 0.001 s: 1 classical Runge-Kutta
 * (RK4) step(s) per sample with z held over the sample; u is computed from
 * the state at the start of the sample, before the state advances.
 * Design: design.json (sha256 94f6c02d2eec240b1bbe6c615531db908b2a907535db4d47b271635f12033378), controller "rio_modal".
 * g = [3.6290865433878707, 1.196451801029525]
 * h = [0.12, 0.36]
 * mu = [1.01, 1.003]
 * varpi = [3.5, 3.5]
 *
 * TWO_DOF_RAYLEIGH_init: x = 0: every RIO at rest, first output u = 0.
 *   Call it at boot and to clear FAULT (the only call that does).
 * two_dof_rayleigh_engage: call it when the force output is enabled (switch-on; cpgdesign verify's
 *   scenarios with a switch-on do).  It does nothing while FAULT is latched.
 *   TWO_DOF_RAYLEIGH_ENGAGE_KEEPS_STATE 1: the state is kept, the soft start and the slew limit
 *   start again from 0 force: stepped with its force off, the RIO driven by z converges to the
 *   orbit (forced multiplier 0.9825 < 1 per period), so its force is the orbit's at once.  Keep
 *   calling two_dof_rayleigh_step while the force is off.
 * TWO_DOF_RAYLEIGH_U_MAX: 4 x the largest force on the design orbit, max_j |(M E u_m)_j| = 1.7313, capped at 2 max_j sum_i |(M E)_ji| |g_i| = 10.6973 (the largest force the RIO can produce).
 *
 * Envelope (docs/c_api.md), derived at codegen from the design orbit unless given:
 *   design orbit: x_d of (10) per mode on its modal target (modal_target), omega_d = 2.5
 *   z_max = {1.8, 1.2}: 6 x the orbit's amplitude of each z[i] (floored at 0.5 x the largest)
 *   dz_max = {0.0045, 0.003}: 6 x the orbit's speed of each z[i] (amplitude x omega, floored at
 *     0.5 x the largest) x dt
 *   sensor_noise = {0.015, 0.01}: 0.05 x the orbit's amplitude of each z[i] (floored at 0.5 x
 *     the largest): white noise up to this level is rejected on under 0.1 % of the samples
 *     (codegen --sensor-noise states a sensor's own)
 *   dz_noise = {0.075, 0.05}: 5 x sensor_noise (the difference of two noisy samples at 3.5
 *     sigma)
 *   x_max = {0.801692, 0.801692, 2.06707, 2.06707, 0.984035, 0.984035, 2.53722, 2.53722}: the
 *     RIO's state bound from init for every accepted input (|z[i]| <= z_max[i]; |psi| <= 1),
 *     proved for this step (RK4, dt, substeps), x 1.01 for rounding (codegen/state_bound.py): it
 *     covers every mode the C runs in (closed loop, before switch-on, a bench driven by any z);
 *     the closed-loop orbit reaches 0.0897 of it
 *   du_max = 0.0909804: the design's default u_max (6.92519) x rho x dt: its full range in
 *     1/rho, rho = 13.1376 1/s the fastest rate
 *   reject_limit = 40: floor(0.1 rad / (omega_max dt)), omega_max = 2.5 rad/s: a held value lags
 *     by < 10 % of the amplitude
 *   stuck_limit = 200: ceil(0.5 rad / (omega_max dt)), omega_max = 2.5 rad/s: a sensor that
 *     repeats its sample that long, from a moment the force was on, is stuck (an encoder's dwell
 *     at a turning point is shorter, module notes)
 *   stuck_force = 0.432824: 0.25 x the orbit's largest force (1.7313, at most u_max)
 *   offset_max = {0.15, 0.1}: 0.5 x the orbit's amplitude of each z[i] (floored at 0.5 x the
 *     largest): the running mean of a z[i] beyond it latches FAULT (an offset or a drift of the
 *     sensor; codegen --offset-max states a rig's own, 0 switches the test off)
 *   offset_time = 4.0 s: 10 / omega, omega = 2.5 rad/s: the orbit's ripple in the mean is (omega
 *     tau)^-2 = 0.01 of its amplitude
 *   offset_rate = 0.000249969: 1 - exp(-dt / offset_time) per sample, each of the two stages
 *   offset_arm = 25133 samples after init or engage: the soft start
 *   fault_ramp = 628 samples (0.6283185307179586 s): 0.25 x the design period 2 pi / omega,
 *     omega = 2.5 rad/s (peak force to zero on the orbit)
 *   forced (open-loop) multiplier of x_d in (10) alone: 0.9825 per period: driven by z_d alone
 *     the RIO converges to x_d, a deviation decays e-fold every 56.6 periods (142 s); the state
 *     stays within x_max either way
 *   margins 6 (z, jump, state): the verification scenarios leave the orbit by up to 4.2 x in z,
 *     4.0 x in the jump and 4.65 x in the state (perturbed start of nominal, free response of
 *     paper_fig2) and must not be rejected or faulted; the AHO's plant schedule enters through
 *     the entries' own orbits
 * Input screening, per DOF: a z[i] that is not finite, has |z[i]| > TWO_DOF_RAYLEIGH_Z_MAX_<i> or differs
 *   from the last accepted value by more than TWO_DOF_RAYLEIGH_DZ_MAX_<i> x (rejected samples in a row + 1)
 *   + TWO_DOF_RAYLEIGH_DZ_NOISE_<i> (5 x the sensor's stated noise) is rejected: the last accepted value
 *   is used for the step (INPUT_REJECTED).  More than TWO_DOF_RAYLEIGH_REJECT_LIMIT rejected samples of a
 *   z[i] in a row raise FAULT.
 * After init the first accepted sample is checked against the range only; until TWO_DOF_RAYLEIGH_CONFIRM
 *   samples agree, a sample that jumps from it replaces it (INPUT_REJECTED: the earlier one was
 *   implausible), so a glitch on the first sample does not become the reference.
 * Stuck sensor: a finite in-range z[i] equal to the previous one, counted from a sample where some
 *   |last u| >= TWO_DOF_RAYLEIGH_STUCK_FORCE, more than TWO_DOF_RAYLEIGH_STUCK_LIMIT times in a row raises FAULT
 *   with SENSOR_STUCK.
 * Offset or drift: from TWO_DOF_RAYLEIGH_OFFSET_ARM samples after init or engage on (s->soft counts them;
 *   at least the soft start), the accepted z[i] passes
 *   through two first-order low-pass stages of gain TWO_DOF_RAYLEIGH_OFFSET_RATE per sample (time
 *   constant 4 s each, from 0 at init and engage); a running mean with
 *   |mean| > TWO_DOF_RAYLEIGH_OFFSET_MAX_<i> (> 0) while some |last u| >= TWO_DOF_RAYLEIGH_STUCK_FORCE raises
 *   FAULT with SENSOR_OFFSET (an offset with no force moves nothing: a handle left off centre).
 * State bounds: a new state with |x[j]| > TWO_DOF_RAYLEIGH_X_MAX_<j> raises FAULT, and so does a state that is not
 *   finite or outside them at the start of a step (the step never stores one: a caller's or corrupted); each
 *   such x[j] is first set to 0.
 * FAULT is latched until two_dof_rayleigh_init: the state is frozen, nothing is evaluated, and the force
 *   ramps linearly from its last value to 0 over TWO_DOF_RAYLEIGH_FAULT_RAMP samples (not stepped).
 * Output: |u[i]| <= TWO_DOF_RAYLEIGH_U_MAX and |u[i] - last u[i]| <= TWO_DOF_RAYLEIGH_DU_MAX per sample (SATURATED).
 * Switch-on: two_dof_rayleigh_init sets the last output to 0 and marks z as not yet seen: the first
 *   sample is checked against the range only (switch-on anywhere on the motion), and the force
 *   rises from 0 by at most TWO_DOF_RAYLEIGH_DU_MAX per sample.
 * Soft start: the force of the k-th sample after two_dof_rayleigh_init or two_dof_rayleigh_engage (k = 0, 1, ...; counted in
 *   s->soft) is the controller's output times 1 - exp(-k TWO_DOF_RAYLEIGH_SOFT_START_RATE), before
 *   the saturation and the slew limit, for k < TWO_DOF_RAYLEIGH_SOFT_START; from then on it is not
 *   multiplied.  The first force after init is 0.  Samples in FAULT, with a non-finite state or
 *   output, or a null argument do not count.
 *   soft_start = 25133 samples (10.0 design periods): 10 design periods, matched to a human who
 *     sheds the machine's share of the force with a time constant of one design period
 *     (cpgdesign verify --scenario switch_on); --soft-start 0 switches it off: the force rises
 *     as 1 - exp(-10 t / T_s) over T_s = 10.0 design periods, 25133 samples
 *
 * two_dof_rayleigh_step returns 0 or a sum of TWO_DOF_RAYLEIGH_STATUS_* bits:
 *   INPUT_REJECTED: some z[i] was rejected and its last accepted value held (the state advances);
 *   NONFINITE_STATE, NONFINITE_OUTPUT: u is set to 0 and the state is kept;
 *   SATURATED: some u[i] was clipped to +-TWO_DOF_RAYLEIGH_U_MAX or its change to +-TWO_DOF_RAYLEIGH_DU_MAX;
 *   BAD_ARGUMENT: a null pointer was passed (nothing is read or written);
 *   FAULT: latched (see above); u is the fault ramp;
 *   SENSOR_STUCK: with FAULT, a stuck sensor latched it;
 *   SENSOR_OFFSET: with FAULT, the running mean of a z[i] beyond OFFSET_MAX latched it.
 * No heap, no mutable globals, no stdio; C99.  Do not compile with -ffast-math (the
 * non-finite checks rely on IEEE semantics).
 */
#ifndef TWO_DOF_RAYLEIGH_H
#define TWO_DOF_RAYLEIGH_H

#ifdef __cplusplus
extern "C" {
#endif

typedef double two_dof_rayleigh_real;

#define TWO_DOF_RAYLEIGH_DT 0.001  /* sample time the step was generated for (s) */
#define TWO_DOF_RAYLEIGH_NZ 2  /* measured positions in, forces out */
#define TWO_DOF_RAYLEIGH_NX 8  /* controller states */
#define TWO_DOF_RAYLEIGH_SUBSTEPS 1  /* RK4 steps per sample */
#define TWO_DOF_RAYLEIGH_U_MAX 6.92519  /* output saturation |u[i]| <= U_MAX */
#define TWO_DOF_RAYLEIGH_DU_MAX 0.0909804  /* output slew |u[i] - last u[i]| <= DU_MAX per sample */
#define TWO_DOF_RAYLEIGH_REJECT_LIMIT 40  /* FAULT after more rejected samples of a z[i] in a row */
#define TWO_DOF_RAYLEIGH_CONFIRM 3  /* consistent samples after init before the jump's reference is trusted */
#define TWO_DOF_RAYLEIGH_STUCK_LIMIT 200  /* FAULT after more repeats of a z[i] from a moment the force was on (0: off) */
#define TWO_DOF_RAYLEIGH_STUCK_FORCE 0.432824  /* the force above which the stuck test starts counting */
#define TWO_DOF_RAYLEIGH_OFFSET_ARM 25133  /* samples after init or engage before the offset test runs (>= SOFT_START) */
#define TWO_DOF_RAYLEIGH_OFFSET_RATE 0.000249969  /* gain per sample of the offset test's two low-pass stages */
#define TWO_DOF_RAYLEIGH_FAULT_RAMP 628  /* samples of the force ramp to 0 after FAULT (0.6283185307179586 s) */
#define TWO_DOF_RAYLEIGH_ENGAGE_KEEPS_STATE 1  /* two_dof_rayleigh_engage keeps the state (1) or is init (0) */
#define TWO_DOF_RAYLEIGH_SOFT_START 25133  /* samples of the soft start after init (0: none) */
#define TWO_DOF_RAYLEIGH_SOFT_START_RATE 0.0003978832610512076  /* soft start: 1 - exp(-k RATE) at sample k */
#define TWO_DOF_RAYLEIGH_Z_MAX_0 1.8  /* range |z[0]| */
#define TWO_DOF_RAYLEIGH_Z_MAX_1 1.2  /* range |z[1]| */
#define TWO_DOF_RAYLEIGH_DZ_MAX_0 0.0045  /* jump of z[0] per sample */
#define TWO_DOF_RAYLEIGH_DZ_MAX_1 0.003  /* jump of z[1] per sample */
#define TWO_DOF_RAYLEIGH_DZ_NOISE_0 0.075  /* the jump test's allowance for the noise of z[0] */
#define TWO_DOF_RAYLEIGH_DZ_NOISE_1 0.05  /* the jump test's allowance for the noise of z[1] */
#define TWO_DOF_RAYLEIGH_OFFSET_MAX_0 0.15  /* bound of the running mean of z[0] (0: no offset test) */
#define TWO_DOF_RAYLEIGH_OFFSET_MAX_1 0.1  /* bound of the running mean of z[1] (0: no offset test) */
#define TWO_DOF_RAYLEIGH_X_MAX_0 0.801692  /* bound |x[0]| (p1_1) */
#define TWO_DOF_RAYLEIGH_X_MAX_1 0.801692  /* bound |x[1]| (p2_1) */
#define TWO_DOF_RAYLEIGH_X_MAX_2 2.06707  /* bound |x[2]| (p1dot_1) */
#define TWO_DOF_RAYLEIGH_X_MAX_3 2.06707  /* bound |x[3]| (p2dot_1) */
#define TWO_DOF_RAYLEIGH_X_MAX_4 0.984035  /* bound |x[4]| (p1_2) */
#define TWO_DOF_RAYLEIGH_X_MAX_5 0.984035  /* bound |x[5]| (p2_2) */
#define TWO_DOF_RAYLEIGH_X_MAX_6 2.53722  /* bound |x[6]| (p1dot_2) */
#define TWO_DOF_RAYLEIGH_X_MAX_7 2.53722  /* bound |x[7]| (p2dot_2) */

#define TWO_DOF_RAYLEIGH_STATUS_INPUT_REJECTED 1
#define TWO_DOF_RAYLEIGH_STATUS_NONFINITE_STATE 2
#define TWO_DOF_RAYLEIGH_STATUS_NONFINITE_OUTPUT 4
#define TWO_DOF_RAYLEIGH_STATUS_SATURATED 8
#define TWO_DOF_RAYLEIGH_STATUS_BAD_ARGUMENT 16
#define TWO_DOF_RAYLEIGH_STATUS_FAULT 32
#define TWO_DOF_RAYLEIGH_STATUS_SENSOR_STUCK 64
#define TWO_DOF_RAYLEIGH_STATUS_SENSOR_OFFSET 128
/* Kept for code written against earlier headers: a non-finite z is one kind of rejected sample. */
#define TWO_DOF_RAYLEIGH_STATUS_NONFINITE_INPUT TWO_DOF_RAYLEIGH_STATUS_INPUT_REJECTED

/* All controller memory; the caller owns it. */
typedef struct {
    two_dof_rayleigh_real x[TWO_DOF_RAYLEIGH_NX];  /* controller state: p1_1, p2_1, p1dot_1, p2dot_1, p1_2, p2_2, p1dot_2, p2dot_2 */
    two_dof_rayleigh_real z_good[TWO_DOF_RAYLEIGH_NZ];  /* last accepted z (held while samples are rejected) */
    two_dof_rayleigh_real u_last[TWO_DOF_RAYLEIGH_NZ];  /* last output (slew reference; the fault ramp starts from it) */
    int held[TWO_DOF_RAYLEIGH_NZ];  /* rejected samples of z[i] in a row */
    int valid[TWO_DOF_RAYLEIGH_NZ];  /* consistent samples of z[i] accepted since init, up to CONFIRM (0: the jump is not checked; below CONFIRM a jump re-seeds the reference) */
    int fault;  /* 1: FAULT latched (cleared by init) */
    int ramp;  /* samples left of the fault ramp */
    int soft;  /* samples since init or engage, counted up to OFFSET_ARM (>= SOFT_START): the soft start's and the offset test's clock */
    two_dof_rayleigh_real z_prev[TWO_DOF_RAYLEIGH_NZ];  /* last finite in-range z[i] (a stuck sensor repeats it) */
    int stuck[TWO_DOF_RAYLEIGH_NZ];  /* samples in a row z[i] repeated z_prev[i], counted from a sample with the force on */
    two_dof_rayleigh_real z_lp[TWO_DOF_RAYLEIGH_NZ];  /* first low-pass stage of the accepted z[i] (the offset test; 0 until the soft start is over) */
    two_dof_rayleigh_real z_mean[TWO_DOF_RAYLEIGH_NZ];  /* second stage: the running mean of z[i] the offset test bounds */
} two_dof_rayleigh_state;

/* The ACSL contracts (Frama-C's specification language) of the three functions: checked on every input by
   cpgdesign verify GENDIR --target frama-c (docs/c_api.md, section Proof); comments to a C compiler.  A bound
   is the exact value of the C constant (<NAME>_U_MAX, <NAME>_X_MAX_<j>) in hexadecimal: ACSL's numbers are real. */

/* Set the design's initial state and clear the envelope's memory and FAULT (see above). */
/*@ requires s == \null || \valid(s);
  @ assigns *s;
  @ behavior given:
  @   assumes s != \null;
  @   ensures s->fault == 0;
  @   ensures -0x1.9a775fb2edfe7p-1 <= s->x[0] <= 0x1.9a775fb2edfe7p-1;
  @   ensures -0x1.9a775fb2edfe7p-1 <= s->x[1] <= 0x1.9a775fb2edfe7p-1;
  @   ensures -0x1.0895bff04577ep+1 <= s->x[2] <= 0x1.0895bff04577ep+1;
  @   ensures -0x1.0895bff04577ep+1 <= s->x[3] <= 0x1.0895bff04577ep+1;
  @   ensures -0x1.f7d36f7e3d1ccp-1 <= s->x[4] <= 0x1.f7d36f7e3d1ccp-1;
  @   ensures -0x1.f7d36f7e3d1ccp-1 <= s->x[5] <= 0x1.f7d36f7e3d1ccp-1;
  @   ensures -0x1.44c39ffd60e95p+1 <= s->x[6] <= 0x1.44c39ffd60e95p+1;
  @   ensures -0x1.44c39ffd60e95p+1 <= s->x[7] <= 0x1.44c39ffd60e95p+1;
  @ behavior null:
  @   assumes s == \null;
  @   assigns \nothing;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
void two_dof_rayleigh_init(two_dof_rayleigh_state *s);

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
void two_dof_rayleigh_engage(two_dof_rayleigh_state *s);

/* One sample: read z[TWO_DOF_RAYLEIGH_NZ], write u[TWO_DOF_RAYLEIGH_NZ], advance s; returns the status bits. */
/*@ requires s == \null || \valid(s);
  @ requires z == \null || \valid_read(z + (0 .. TWO_DOF_RAYLEIGH_NZ - 1));
  @ requires u == \null || \valid(u + (0 .. TWO_DOF_RAYLEIGH_NZ - 1));
  @ assigns *s, u[0 .. TWO_DOF_RAYLEIGH_NZ - 1];
  @ behavior given:
  @   assumes s != \null && z != \null && u != \null;
  @   requires \separated(s, z + (0 .. TWO_DOF_RAYLEIGH_NZ - 1), u + (0 .. TWO_DOF_RAYLEIGH_NZ - 1));
  @   ensures \forall integer i; 0 <= i < TWO_DOF_RAYLEIGH_NZ ==> \is_finite(u[i]) && -0x1.bb36501e2584fp+2 <= u[i] <= 0x1.bb36501e2584fp+2;
  @   ensures -0x1.9a775fb2edfe7p-1 <= s->x[0] <= 0x1.9a775fb2edfe7p-1;
  @   ensures -0x1.9a775fb2edfe7p-1 <= s->x[1] <= 0x1.9a775fb2edfe7p-1;
  @   ensures -0x1.0895bff04577ep+1 <= s->x[2] <= 0x1.0895bff04577ep+1;
  @   ensures -0x1.0895bff04577ep+1 <= s->x[3] <= 0x1.0895bff04577ep+1;
  @   ensures -0x1.f7d36f7e3d1ccp-1 <= s->x[4] <= 0x1.f7d36f7e3d1ccp-1;
  @   ensures -0x1.f7d36f7e3d1ccp-1 <= s->x[5] <= 0x1.f7d36f7e3d1ccp-1;
  @   ensures -0x1.44c39ffd60e95p+1 <= s->x[6] <= 0x1.44c39ffd60e95p+1;
  @   ensures -0x1.44c39ffd60e95p+1 <= s->x[7] <= 0x1.44c39ffd60e95p+1;
  @   ensures 0 <= \result && (\result & ~255) == 0;
  @ behavior null:
  @   assumes s == \null || z == \null || u == \null;
  @   assigns \nothing;
  @   ensures \result == TWO_DOF_RAYLEIGH_STATUS_BAD_ARGUMENT;
  @ complete behaviors;
  @ disjoint behaviors;
  @*/
int two_dof_rayleigh_step(two_dof_rayleigh_state *s, const two_dof_rayleigh_real *z, two_dof_rayleigh_real *u);

#ifdef __cplusplus
}
#endif

#endif /* TWO_DOF_RAYLEIGH_H */
