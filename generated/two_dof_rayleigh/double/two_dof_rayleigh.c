/* generated from controller.c.j2 by cpgdesign 0.1.0, do not edit */
/* two_dof_rayleigh: 2-DOF RIO (2.26): z_m = E' M z, one RIO (7)-(8) per mode, u = M E u_m; real = double, dt = 0.001 s. */
#include "two_dof_rayleigh.h"

#include <math.h>
#include <stdbool.h>
#include <stddef.h>
#ifdef __FRAMAC__
/* For Frama-C only (its libc, version 25, has no tanh contract; compilers never see this): the C99 libm's
   fact the proof of the step assumes, |tanh(a)| <= 1 and finite for every finite a (docs/c_api.md, Proof). */
/*@ requires finite_argument: \is_finite(a);
    assigns \result \from a;
    ensures bounded_result: \is_finite(\result) && -1. <= \result <= 1.; */
extern double tanh(double a);
#endif

/* v limited to [-lim, lim] by comparisons (NaN passes).  Where the step uses it, v is within the limit but for
   inputs out of range: the limit makes the bound explicit for a static analysis (Frama-C's EVA is not relational
   and widens the state between steps, docs/c_api.md, Proof) and changes no value the step computes. */
static two_dof_rayleigh_real two_dof_rayleigh_limit(two_dof_rayleigh_real v, two_dof_rayleigh_real lim)
{
    two_dof_rayleigh_real r = v;
    if (v > lim) {
        r = lim;
    } else if (v < -lim) {
        r = -lim;
    } else {
        /* within the limit */
    }
    return r;
}

/* v if finite, else 0 (a function: Frama-C's EVA follows its isfinite test on each call separately). */
static two_dof_rayleigh_real two_dof_rayleigh_finite(two_dof_rayleigh_real v)
{
    two_dof_rayleigh_real r = 0.0;
    if (isfinite(v) != 0) {
        r = v;
    }
    return r;
}

/* (x_next, u) = step(x, z): the CasADi SX Function two_dof_rayleigh_step, 309 instructions
   (272 operations), one statement each, in CasADi's order. */
static void two_dof_rayleigh_eval(const two_dof_rayleigh_real *x, const two_dof_rayleigh_real *z,
    two_dof_rayleigh_real *x_next, two_dof_rayleigh_real *u)
{
    two_dof_rayleigh_real w[29];
    w[0] = x[0];
    w[1] = 0.00016666666666666666;
    w[2] = x[2];
    w[3] = 0.0005;
    w[4] = 7.0;
    w[5] = 0.12;
    w[6] = 1.2661053230894845;
    w[7] = z[0];
    w[8] = w[6] * w[7];
    w[9] = 0.7332727446675081;
    w[10] = z[1];
    w[11] = w[9] * w[10];
    w[8] = w[8] + w[11];
    w[11] = w[5] * w[8];
    w[12] = 1.01;
    w[13] = x[3];
    w[14] = tanh(w[13]);
    w[14] = w[12] * w[14];
    w[11] = w[11] - w[14];
    w[11] = w[11] - w[2];
    w[11] = w[4] * w[11];
    w[14] = 12.25;
    w[15] = w[14] * w[0];
    w[11] = w[11] - w[15];
    w[15] = w[3] * w[11];
    w[15] = w[2] + w[15];
    w[16] = w[15] + w[15];
    w[16] = w[2] + w[16];
    w[17] = w[6] * w[7];
    w[18] = w[9] * w[10];
    w[17] = w[17] + w[18];
    w[18] = w[5] * w[17];
    w[19] = tanh(w[2]);
    w[19] = w[12] * w[19];
    w[8] = w[5] * w[8];
    w[19] = w[19] + w[8];
    w[19] = w[19] + w[13];
    w[19] = w[4] * w[19];
    w[8] = x[1];
    w[20] = w[14] * w[8];
    w[19] = w[19] + w[20];
    w[20] = w[3] * w[19];
    w[20] = w[13] - w[20];
    w[21] = tanh(w[20]);
    w[21] = w[12] * w[21];
    w[18] = w[18] - w[21];
    w[18] = w[18] - w[15];
    w[18] = w[4] * w[18];
    w[21] = w[3] * w[2];
    w[21] = w[0] + w[21];
    w[21] = w[14] * w[21];
    w[18] = w[18] - w[21];
    w[21] = w[3] * w[18];
    w[21] = w[2] + w[21];
    w[22] = w[21] + w[21];
    w[16] = w[16] + w[22];
    w[22] = 0.001;
    w[23] = w[6] * w[7];
    w[24] = w[9] * w[10];
    w[23] = w[23] + w[24];
    w[24] = w[5] * w[23];
    w[25] = tanh(w[15]);
    w[25] = w[12] * w[25];
    w[17] = w[5] * w[17];
    w[25] = w[25] + w[17];
    w[25] = w[25] + w[20];
    w[25] = w[4] * w[25];
    w[17] = w[3] * w[13];
    w[17] = w[8] + w[17];
    w[17] = w[14] * w[17];
    w[25] = w[25] + w[17];
    w[17] = w[3] * w[25];
    w[17] = w[13] - w[17];
    w[26] = tanh(w[17]);
    w[26] = w[12] * w[26];
    w[24] = w[24] - w[26];
    w[24] = w[24] - w[21];
    w[24] = w[4] * w[24];
    w[15] = w[3] * w[15];
    w[15] = w[0] + w[15];
    w[15] = w[14] * w[15];
    w[24] = w[24] - w[15];
    w[15] = w[22] * w[24];
    w[15] = w[2] + w[15];
    w[16] = w[16] + w[15];
    w[16] = w[1] * w[16];
    w[16] = w[0] + w[16];
    x_next[0] = w[16];
    w[16] = w[20] + w[20];
    w[16] = w[13] + w[16];
    w[26] = w[17] + w[17];
    w[16] = w[16] + w[26];
    w[26] = tanh(w[21]);
    w[26] = w[12] * w[26];
    w[23] = w[5] * w[23];
    w[26] = w[26] + w[23];
    w[26] = w[26] + w[17];
    w[26] = w[4] * w[26];
    w[20] = w[3] * w[20];
    w[20] = w[8] + w[20];
    w[20] = w[14] * w[20];
    w[26] = w[26] + w[20];
    w[20] = w[22] * w[26];
    w[20] = w[13] - w[20];
    w[16] = w[16] + w[20];
    w[16] = w[1] * w[16];
    w[16] = w[8] + w[16];
    x_next[1] = w[16];
    w[18] = w[18] + w[18];
    w[11] = w[11] + w[18];
    w[24] = w[24] + w[24];
    w[11] = w[11] + w[24];
    w[6] = w[6] * w[7];
    w[9] = w[9] * w[10];
    w[6] = w[6] + w[9];
    w[9] = w[5] * w[6];
    w[24] = tanh(w[20]);
    w[24] = w[12] * w[24];
    w[9] = w[9] - w[24];
    w[9] = w[9] - w[15];
    w[9] = w[4] * w[9];
    w[21] = w[22] * w[21];
    w[0] = w[0] + w[21];
    w[0] = w[14] * w[0];
    w[9] = w[9] - w[0];
    w[11] = w[11] + w[9];
    w[11] = w[1] * w[11];
    w[11] = w[2] + w[11];
    x_next[2] = w[11];
    w[25] = -w[25];
    w[25] = w[25] + w[25];
    w[25] = w[25] - w[19];
    w[26] = -w[26];
    w[26] = w[26] + w[26];
    w[25] = w[25] + w[26];
    w[15] = tanh(w[15]);
    w[12] = w[12] * w[15];
    w[5] = w[5] * w[6];
    w[12] = w[12] + w[5];
    w[12] = w[12] + w[20];
    w[12] = w[4] * w[12];
    w[17] = w[22] * w[17];
    w[8] = w[8] + w[17];
    w[8] = w[14] * w[8];
    w[12] = w[12] + w[8];
    w[25] = w[25] - w[12];
    w[25] = w[1] * w[25];
    w[25] = w[13] + w[25];
    x_next[3] = w[25];
    w[25] = x[4];
    w[12] = x[6];
    w[8] = 0.36;
    w[17] = -0.6300613548254428;
    w[20] = w[17] * w[7];
    w[5] = 0.6799346159211044;
    w[6] = w[5] * w[10];
    w[20] = w[20] + w[6];
    w[6] = w[8] * w[20];
    w[15] = 1.003;
    w[26] = x[7];
    w[19] = tanh(w[26]);
    w[19] = w[15] * w[19];
    w[6] = w[6] - w[19];
    w[6] = w[6] - w[12];
    w[6] = w[4] * w[6];
    w[19] = w[14] * w[25];
    w[6] = w[6] - w[19];
    w[19] = w[3] * w[6];
    w[19] = w[12] + w[19];
    w[11] = w[19] + w[19];
    w[11] = w[12] + w[11];
    w[9] = w[17] * w[7];
    w[0] = w[5] * w[10];
    w[9] = w[9] + w[0];
    w[0] = w[8] * w[9];
    w[21] = tanh(w[12]);
    w[21] = w[15] * w[21];
    w[20] = w[8] * w[20];
    w[21] = w[21] + w[20];
    w[21] = w[21] + w[26];
    w[21] = w[4] * w[21];
    w[20] = x[5];
    w[24] = w[14] * w[20];
    w[21] = w[21] + w[24];
    w[24] = w[3] * w[21];
    w[24] = w[26] - w[24];
    w[18] = tanh(w[24]);
    w[18] = w[15] * w[18];
    w[0] = w[0] - w[18];
    w[0] = w[0] - w[19];
    w[0] = w[4] * w[0];
    w[18] = w[3] * w[12];
    w[18] = w[25] + w[18];
    w[18] = w[14] * w[18];
    w[0] = w[0] - w[18];
    w[18] = w[3] * w[0];
    w[18] = w[12] + w[18];
    w[16] = w[18] + w[18];
    w[11] = w[11] + w[16];
    w[16] = w[17] * w[7];
    w[23] = w[5] * w[10];
    w[16] = w[16] + w[23];
    w[23] = w[8] * w[16];
    w[27] = tanh(w[19]);
    w[27] = w[15] * w[27];
    w[9] = w[8] * w[9];
    w[27] = w[27] + w[9];
    w[27] = w[27] + w[24];
    w[27] = w[4] * w[27];
    w[9] = w[3] * w[26];
    w[9] = w[20] + w[9];
    w[9] = w[14] * w[9];
    w[27] = w[27] + w[9];
    w[9] = w[3] * w[27];
    w[9] = w[26] - w[9];
    w[28] = tanh(w[9]);
    w[28] = w[15] * w[28];
    w[23] = w[23] - w[28];
    w[23] = w[23] - w[18];
    w[23] = w[4] * w[23];
    w[19] = w[3] * w[19];
    w[19] = w[25] + w[19];
    w[19] = w[14] * w[19];
    w[23] = w[23] - w[19];
    w[19] = w[22] * w[23];
    w[19] = w[12] + w[19];
    w[11] = w[11] + w[19];
    w[11] = w[1] * w[11];
    w[11] = w[25] + w[11];
    x_next[4] = w[11];
    w[11] = w[24] + w[24];
    w[11] = w[26] + w[11];
    w[28] = w[9] + w[9];
    w[11] = w[11] + w[28];
    w[28] = tanh(w[18]);
    w[28] = w[15] * w[28];
    w[16] = w[8] * w[16];
    w[28] = w[28] + w[16];
    w[28] = w[28] + w[9];
    w[28] = w[4] * w[28];
    w[3] = w[3] * w[24];
    w[3] = w[20] + w[3];
    w[3] = w[14] * w[3];
    w[28] = w[28] + w[3];
    w[3] = w[22] * w[28];
    w[3] = w[26] - w[3];
    w[11] = w[11] + w[3];
    w[11] = w[1] * w[11];
    w[11] = w[20] + w[11];
    x_next[5] = w[11];
    w[0] = w[0] + w[0];
    w[6] = w[6] + w[0];
    w[23] = w[23] + w[23];
    w[6] = w[6] + w[23];
    w[17] = w[17] * w[7];
    w[5] = w[5] * w[10];
    w[17] = w[17] + w[5];
    w[5] = w[8] * w[17];
    w[10] = tanh(w[3]);
    w[10] = w[15] * w[10];
    w[5] = w[5] - w[10];
    w[5] = w[5] - w[19];
    w[5] = w[4] * w[5];
    w[18] = w[22] * w[18];
    w[25] = w[25] + w[18];
    w[25] = w[14] * w[25];
    w[5] = w[5] - w[25];
    w[6] = w[6] + w[5];
    w[6] = w[1] * w[6];
    w[6] = w[12] + w[6];
    x_next[6] = w[6];
    w[27] = -w[27];
    w[27] = w[27] + w[27];
    w[27] = w[27] - w[21];
    w[28] = -w[28];
    w[28] = w[28] + w[28];
    w[27] = w[27] + w[28];
    w[19] = tanh(w[19]);
    w[15] = w[15] * w[19];
    w[8] = w[8] * w[17];
    w[15] = w[15] + w[8];
    w[15] = w[15] + w[3];
    w[4] = w[4] * w[15];
    w[22] = w[22] * w[9];
    w[20] = w[20] + w[22];
    w[14] = w[14] * w[20];
    w[4] = w[4] + w[14];
    w[27] = w[27] - w[4];
    w[1] = w[1] * w[27];
    w[1] = w[26] + w[1];
    x_next[7] = w[1];
    w[1] = 4.5948057905358;
    w[2] = tanh(w[2]);
    w[13] = tanh(w[13]);
    w[2] = w[2] - w[13];
    w[1] = w[1] * w[2];
    w[13] = -0.7538380427400037;
    w[12] = tanh(w[12]);
    w[26] = tanh(w[26]);
    w[12] = w[12] - w[26];
    w[13] = w[13] * w[12];
    w[1] = w[1] + w[13];
    u[0] = w[1];
    w[1] = 2.661110250305944;
    w[1] = w[1] * w[2];
    w[2] = 0.8135089958011238;
    w[2] = w[2] * w[12];
    w[1] = w[1] + w[2];
    u[1] = w[1];
}

/* One sample of the fault ramp: u = last u x ramp / FAULT_RAMP, ramp counted down first (0: no force). */
static void two_dof_rayleigh_ramp(two_dof_rayleigh_state *s, two_dof_rayleigh_real *u)
{
    int i;
    if (s->ramp > 0) {
        --s->ramp;
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        if (s->ramp > 0) {
            u[i] = s->u_last[i] * ((two_dof_rayleigh_real)s->ramp / (two_dof_rayleigh_real)TWO_DOF_RAYLEIGH_FAULT_RAMP);
        } else {
            u[i] = 0.0;
        }
    }
}

/* FAULT: latched until init, the state frozen; the first sample of the force ramp. */
static int two_dof_rayleigh_latch(two_dof_rayleigh_state *s, two_dof_rayleigh_real *u, int status)
{
    s->fault = 1;
    s->ramp = TWO_DOF_RAYLEIGH_FAULT_RAMP;
    two_dof_rayleigh_ramp(s, u);
    return status | TWO_DOF_RAYLEIGH_STATUS_FAULT;
}

/* The design's initial state, the envelope's memory cleared, FAULT cleared (s not NULL). */
static void two_dof_rayleigh_reset(two_dof_rayleigh_state *s)
{
    /* Initial state: x = 0: every RIO at rest, first output u = 0. */
    static const two_dof_rayleigh_real x0[TWO_DOF_RAYLEIGH_NX] = {
        0.0,  /* p1_1 */
        0.0,  /* p2_1 */
        0.0,  /* p1dot_1 */
        0.0,  /* p2dot_1 */
        0.0,  /* p1_2 */
        0.0,  /* p2_2 */
        0.0,  /* p1dot_2 */
        0.0  /* p2dot_2 */
    };
    int i;
    for (i = 0; i < TWO_DOF_RAYLEIGH_NX; ++i) {
        s->x[i] = x0[i];
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        s->z_good[i] = 0.0;
        s->u_last[i] = 0.0;  /* soft start: the force rises from 0 */
        s->held[i] = 0;
        s->valid[i] = 0;  /* no z seen yet: the first sample is checked against the range only */
        s->z_prev[i] = 0.0;
        s->stuck[i] = 0;
        s->z_lp[i] = 0.0;  /* the offset test's mean starts at the orbit's centre */
        s->z_mean[i] = 0.0;
    }
    s->fault = 0;
    s->ramp = 0;
    s->soft = 0;  /* the soft start begins (see two_dof_rayleigh.h) */
}

void two_dof_rayleigh_init(two_dof_rayleigh_state *s)
{
    if (s == NULL) {
        return;
    }
    two_dof_rayleigh_reset(s);
}

void two_dof_rayleigh_engage(two_dof_rayleigh_state *s)
{
    /* The state kept (TWO_DOF_RAYLEIGH_ENGAGE_KEEPS_STATE 1, see two_dof_rayleigh.h): the soft start and the slew limit from 0. */
    int i;
    if ((s == NULL) || (s->fault != 0)) {
        return;
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        s->u_last[i] = 0.0;
        s->stuck[i] = 0;
        s->z_lp[i] = 0.0;  /* the offset test starts again OFFSET_ARM samples later */
        s->z_mean[i] = 0.0;
    }
    s->soft = 0;
}

int two_dof_rayleigh_step(two_dof_rayleigh_state *s, const two_dof_rayleigh_real *z, two_dof_rayleigh_real *u)
{
    /* The envelope (see two_dof_rayleigh.h): input range, per-sample jump, state bounds. */
    static const two_dof_rayleigh_real z_max[TWO_DOF_RAYLEIGH_NZ] = { TWO_DOF_RAYLEIGH_Z_MAX_0, TWO_DOF_RAYLEIGH_Z_MAX_1 };
    static const two_dof_rayleigh_real dz_max[TWO_DOF_RAYLEIGH_NZ] = { TWO_DOF_RAYLEIGH_DZ_MAX_0, TWO_DOF_RAYLEIGH_DZ_MAX_1 };
    static const two_dof_rayleigh_real dz_noise[TWO_DOF_RAYLEIGH_NZ] = { TWO_DOF_RAYLEIGH_DZ_NOISE_0, TWO_DOF_RAYLEIGH_DZ_NOISE_1 };
    static const two_dof_rayleigh_real offset_max[TWO_DOF_RAYLEIGH_NZ] = { TWO_DOF_RAYLEIGH_OFFSET_MAX_0, TWO_DOF_RAYLEIGH_OFFSET_MAX_1 };
    static const two_dof_rayleigh_real x_max[TWO_DOF_RAYLEIGH_NX] = {
        TWO_DOF_RAYLEIGH_X_MAX_0,
        TWO_DOF_RAYLEIGH_X_MAX_1,
        TWO_DOF_RAYLEIGH_X_MAX_2,
        TWO_DOF_RAYLEIGH_X_MAX_3,
        TWO_DOF_RAYLEIGH_X_MAX_4,
        TWO_DOF_RAYLEIGH_X_MAX_5,
        TWO_DOF_RAYLEIGH_X_MAX_6,
        TWO_DOF_RAYLEIGH_X_MAX_7
    };
    two_dof_rayleigh_real z_in[TWO_DOF_RAYLEIGH_NZ];
    two_dof_rayleigh_real x_next[TWO_DOF_RAYLEIGH_NX];
    two_dof_rayleigh_real u_raw[TWO_DOF_RAYLEIGH_NZ];
    int status = 0;
    bool fault = false;
    bool stuck = false;
    bool offset = false;
    bool force_on = false;
    two_dof_rayleigh_real gain = 1.0;
    int i;
    if ((s == NULL) || (z == NULL) || (u == NULL)) {
        return TWO_DOF_RAYLEIGH_STATUS_BAD_ARGUMENT;
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NX; ++i) {
        /* a state the step never stores (not finite, out of its bounds: a caller's or corrupted) is set to 0 and
           latches FAULT below; the state is then within its bounds on every path (the contract) */
        if ((!(s->x[i] <= x_max[i])) || (s->x[i] < -x_max[i])) {
            s->x[i] = 0.0;
            fault = true;
        }
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {  /* the fault ramp's bound; never active: u_last is within U_MAX */
        s->u_last[i] = two_dof_rayleigh_limit(s->u_last[i], TWO_DOF_RAYLEIGH_U_MAX);
    }
    if (s->fault != 0) {
        two_dof_rayleigh_ramp(s, u);
        return TWO_DOF_RAYLEIGH_STATUS_FAULT;
    }
    if (fault) {
        return two_dof_rayleigh_latch(s, u, status);
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {  /* the stuck test's "force on": from the last output */
        if (fabs(s->u_last[i]) >= TWO_DOF_RAYLEIGH_STUCK_FORCE) {
            force_on = true;
        }
    }
    /* input screening: not finite, out of range or jumped -> the last accepted value is held */
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        /* zi: z[i] made finite and limited to its range, by comparisons a static analysis follows */
        two_dof_rayleigh_real zi = two_dof_rayleigh_limit(two_dof_rayleigh_finite(z[i]), z_max[i]);
        bool ok = (fabs(zi - z[i]) <= 0.0);  /* z[i] finite and within its range: zi is z[i] */
        bool reseed = false;
        if (ok && (TWO_DOF_RAYLEIGH_STUCK_LIMIT > 0)) {  /* stuck: the same sample again, counted from a force */
            if ((s->valid[i] != 0) && (fabs(zi - s->z_prev[i]) <= 0.0) && (force_on || (s->stuck[i] > 0))) {
                if (s->stuck[i] < TWO_DOF_RAYLEIGH_STUCK_LIMIT) {
                    ++s->stuck[i];
                } else {
                    stuck = true;
                }
            } else {
                s->stuck[i] = 0;
            }
        }
        if (ok) {
            s->z_prev[i] = zi;
        }
        if (ok && (s->valid[i] != 0)) {
            ok = (fabs(zi - s->z_good[i]) <= ((dz_max[i] * ((two_dof_rayleigh_real)s->held[i] + 1.0)) + dz_noise[i]));
            reseed = (!ok) && (s->valid[i] < TWO_DOF_RAYLEIGH_CONFIRM);
        }
        if (ok) {
            s->z_good[i] = zi;
            s->held[i] = 0;
            if (s->valid[i] < TWO_DOF_RAYLEIGH_CONFIRM) {
                ++s->valid[i];
            }
        } else {
            /* rejected; while the reference is not confirmed (valid < CONFIRM) the sample re-seeds it */
            status |= TWO_DOF_RAYLEIGH_STATUS_INPUT_REJECTED;
            if (reseed) {
                s->z_good[i] = zi;
                s->valid[i] = 1;
            }
            if (s->held[i] < TWO_DOF_RAYLEIGH_REJECT_LIMIT) {
                ++s->held[i];
            } else {
                fault = true;
            }
        }
        z_in[i] = s->z_good[i];
    }
    if (stuck) {
        status |= TWO_DOF_RAYLEIGH_STATUS_SENSOR_STUCK;
    }
    if (stuck || fault) {  /* one latch for both (a smaller step) */
        return two_dof_rayleigh_latch(s, u, status);
    }
    if (s->soft >= TWO_DOF_RAYLEIGH_OFFSET_ARM) {  /* the offset test, OFFSET_ARM samples after init or engage */
        for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
            if (offset_max[i] > 0.0) {  /* two first-order stages: the running mean of z[i] */
                /* each stage a mean of values within +-z_max[i]: never at the limit 2 z_max[i] */
                s->z_lp[i] = two_dof_rayleigh_limit(s->z_lp[i] + (TWO_DOF_RAYLEIGH_OFFSET_RATE * (z_in[i] - s->z_lp[i])),
                    z_max[i] + z_max[i]);
                s->z_mean[i] = two_dof_rayleigh_limit(s->z_mean[i] + (TWO_DOF_RAYLEIGH_OFFSET_RATE * (s->z_lp[i] - s->z_mean[i])),
                    z_max[i] + z_max[i]);
                if ((fabs(s->z_mean[i]) > offset_max[i]) && force_on) {  /* an offset with no force is harmless */
                    offset = true;
                }
            }
        }
    }
    if (offset) {
        return two_dof_rayleigh_latch(s, u, status | TWO_DOF_RAYLEIGH_STATUS_SENSOR_OFFSET);
    }
    two_dof_rayleigh_eval(s->x, z_in, x_next, u_raw);
    for (i = 0; i < TWO_DOF_RAYLEIGH_NX; ++i) {  /* a new state out of its bounds: FAULT, unless some value is not finite */
        if (!(fabs(x_next[i]) <= x_max[i])) {
            if (isfinite(x_next[i]) == 0) {
                status |= TWO_DOF_RAYLEIGH_STATUS_NONFINITE_STATE;
            } else {
                fault = true;
            }
        }
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        if (isfinite(u_raw[i]) == 0) {
            status |= TWO_DOF_RAYLEIGH_STATUS_NONFINITE_OUTPUT;
        }
    }
    if ((status & (TWO_DOF_RAYLEIGH_STATUS_NONFINITE_STATE | TWO_DOF_RAYLEIGH_STATUS_NONFINITE_OUTPUT)) != 0) {
        /* no force, state kept */
        for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
            u[i] = 0.0;
            s->u_last[i] = 0.0;
        }
        return status;
    }
    if (fault) {
        return two_dof_rayleigh_latch(s, u, status);
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NX; ++i) {  /* within its bounds (checked above): the limit states it for the analysis */
        s->x[i] = two_dof_rayleigh_limit(x_next[i], x_max[i]);
    }
    /* soft start: the force times 1 - exp(-soft x SOFT_START_RATE) for the first SOFT_START samples after init */
    if (s->soft < TWO_DOF_RAYLEIGH_SOFT_START) {
        gain = 1.0 - exp(-(two_dof_rayleigh_real)s->soft * TWO_DOF_RAYLEIGH_SOFT_START_RATE);
    }
    if (s->soft < TWO_DOF_RAYLEIGH_OFFSET_ARM) {  /* the clock of the soft start and of the offset test's arming */
        ++s->soft;
    }
    for (i = 0; i < TWO_DOF_RAYLEIGH_NZ; ++i) {
        two_dof_rayleigh_real v = u_raw[i] * gain;
        two_dof_rayleigh_real hi;
        two_dof_rayleigh_real lo;
        if (v > TWO_DOF_RAYLEIGH_U_MAX) {
            v = TWO_DOF_RAYLEIGH_U_MAX;
            status |= TWO_DOF_RAYLEIGH_STATUS_SATURATED;
        } else if (v < -TWO_DOF_RAYLEIGH_U_MAX) {
            v = -TWO_DOF_RAYLEIGH_U_MAX;
            status |= TWO_DOF_RAYLEIGH_STATUS_SATURATED;
        } else {
            /* within the output limit */
        }
        hi = s->u_last[i] + TWO_DOF_RAYLEIGH_DU_MAX;
        lo = s->u_last[i] - TWO_DOF_RAYLEIGH_DU_MAX;
        if (v > hi) {
            v = hi;
            status |= TWO_DOF_RAYLEIGH_STATUS_SATURATED;
        } else if (v < lo) {
            v = lo;
            status |= TWO_DOF_RAYLEIGH_STATUS_SATURATED;
        } else {
            /* within the slew limit */
        }
        u[i] = v;
        s->u_last[i] = v;
    }
    return status;
}
