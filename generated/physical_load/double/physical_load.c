/* generated from controller.c.j2 by cpgdesign 0.1.0, do not edit */
/* physical_load: RIO (7)-(8): pddot = 2 varpi (L Psi(pdot) + h l z - pdot) - varpi^2 p, u = g l' Psi(pdot); real = double, dt = 0.001 s. */
#include "physical_load.h"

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
static physical_load_real physical_load_limit(physical_load_real v, physical_load_real lim)
{
    physical_load_real r = v;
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
static physical_load_real physical_load_finite(physical_load_real v)
{
    physical_load_real r = 0.0;
    if (isfinite(v) != 0) {
        r = v;
    }
    return r;
}

/* (x_next, u) = step(x, z): the CasADi SX Function physical_load_step, 140 instructions
   (122 operations), one statement each, in CasADi's order. */
static void physical_load_eval(const physical_load_real *x, const physical_load_real *z,
    physical_load_real *x_next, physical_load_real *u)
{
    physical_load_real w[24];
    w[0] = x[0];
    w[1] = 0.00016666666666666666;
    w[2] = x[2];
    w[3] = 0.0005;
    w[4] = 20.0;
    w[5] = 0.1;
    w[6] = z[0];
    w[7] = w[5] * w[6];
    w[8] = 1.001;
    w[9] = x[3];
    w[10] = tanh(w[9]);
    w[10] = w[8] * w[10];
    w[7] = w[7] - w[10];
    w[7] = w[7] - w[2];
    w[7] = w[4] * w[7];
    w[10] = 100.0;
    w[11] = w[10] * w[0];
    w[7] = w[7] - w[11];
    w[11] = w[3] * w[7];
    w[11] = w[2] + w[11];
    w[12] = w[11] + w[11];
    w[12] = w[2] + w[12];
    w[13] = w[5] * w[6];
    w[14] = tanh(w[2]);
    w[14] = w[8] * w[14];
    w[15] = w[5] * w[6];
    w[14] = w[14] + w[15];
    w[14] = w[14] + w[9];
    w[14] = w[4] * w[14];
    w[15] = x[1];
    w[16] = w[10] * w[15];
    w[14] = w[14] + w[16];
    w[16] = w[3] * w[14];
    w[16] = w[9] - w[16];
    w[17] = tanh(w[16]);
    w[17] = w[8] * w[17];
    w[13] = w[13] - w[17];
    w[13] = w[13] - w[11];
    w[13] = w[4] * w[13];
    w[17] = w[3] * w[2];
    w[17] = w[0] + w[17];
    w[17] = w[10] * w[17];
    w[13] = w[13] - w[17];
    w[17] = w[3] * w[13];
    w[17] = w[2] + w[17];
    w[18] = w[17] + w[17];
    w[12] = w[12] + w[18];
    w[18] = 0.001;
    w[19] = w[5] * w[6];
    w[20] = tanh(w[11]);
    w[20] = w[8] * w[20];
    w[21] = w[5] * w[6];
    w[20] = w[20] + w[21];
    w[20] = w[20] + w[16];
    w[20] = w[4] * w[20];
    w[21] = w[3] * w[9];
    w[21] = w[15] + w[21];
    w[21] = w[10] * w[21];
    w[20] = w[20] + w[21];
    w[21] = w[3] * w[20];
    w[21] = w[9] - w[21];
    w[22] = tanh(w[21]);
    w[22] = w[8] * w[22];
    w[19] = w[19] - w[22];
    w[19] = w[19] - w[17];
    w[19] = w[4] * w[19];
    w[11] = w[3] * w[11];
    w[11] = w[0] + w[11];
    w[11] = w[10] * w[11];
    w[19] = w[19] - w[11];
    w[11] = w[18] * w[19];
    w[11] = w[2] + w[11];
    w[12] = w[12] + w[11];
    w[12] = w[1] * w[12];
    w[12] = w[0] + w[12];
    x_next[0] = w[12];
    w[12] = w[16] + w[16];
    w[12] = w[9] + w[12];
    w[22] = w[21] + w[21];
    w[12] = w[12] + w[22];
    w[22] = tanh(w[17]);
    w[22] = w[8] * w[22];
    w[23] = w[5] * w[6];
    w[22] = w[22] + w[23];
    w[22] = w[22] + w[21];
    w[22] = w[4] * w[22];
    w[3] = w[3] * w[16];
    w[3] = w[15] + w[3];
    w[3] = w[10] * w[3];
    w[22] = w[22] + w[3];
    w[3] = w[18] * w[22];
    w[3] = w[9] - w[3];
    w[12] = w[12] + w[3];
    w[12] = w[1] * w[12];
    w[12] = w[15] + w[12];
    x_next[1] = w[12];
    w[13] = w[13] + w[13];
    w[7] = w[7] + w[13];
    w[19] = w[19] + w[19];
    w[7] = w[7] + w[19];
    w[19] = w[5] * w[6];
    w[13] = tanh(w[3]);
    w[13] = w[8] * w[13];
    w[19] = w[19] - w[13];
    w[19] = w[19] - w[11];
    w[19] = w[4] * w[19];
    w[17] = w[18] * w[17];
    w[0] = w[0] + w[17];
    w[0] = w[10] * w[0];
    w[19] = w[19] - w[0];
    w[7] = w[7] + w[19];
    w[7] = w[1] * w[7];
    w[7] = w[2] + w[7];
    x_next[2] = w[7];
    w[20] = -w[20];
    w[20] = w[20] + w[20];
    w[20] = w[20] - w[14];
    w[22] = -w[22];
    w[22] = w[22] + w[22];
    w[20] = w[20] + w[22];
    w[11] = tanh(w[11]);
    w[8] = w[8] * w[11];
    w[5] = w[5] * w[6];
    w[8] = w[8] + w[5];
    w[8] = w[8] + w[3];
    w[4] = w[4] * w[8];
    w[18] = w[18] * w[21];
    w[15] = w[15] + w[18];
    w[10] = w[10] * w[15];
    w[4] = w[4] + w[10];
    w[20] = w[20] - w[4];
    w[1] = w[1] * w[20];
    w[1] = w[9] + w[1];
    x_next[3] = w[1];
    w[1] = 609.6275094367522;
    w[2] = tanh(w[2]);
    w[9] = tanh(w[9]);
    w[2] = w[2] - w[9];
    w[1] = w[1] * w[2];
    u[0] = w[1];
}

/* One sample of the fault ramp: u = last u x ramp / FAULT_RAMP, ramp counted down first (0: no force). */
static void physical_load_ramp(physical_load_state *s, physical_load_real *u)
{
    int i;
    if (s->ramp > 0) {
        --s->ramp;
    }
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
        if (s->ramp > 0) {
            u[i] = s->u_last[i] * ((physical_load_real)s->ramp / (physical_load_real)PHYSICAL_LOAD_FAULT_RAMP);
        } else {
            u[i] = 0.0;
        }
    }
}

/* FAULT: latched until init, the state frozen; the first sample of the force ramp. */
static int physical_load_latch(physical_load_state *s, physical_load_real *u, int status)
{
    s->fault = 1;
    s->ramp = PHYSICAL_LOAD_FAULT_RAMP;
    physical_load_ramp(s, u);
    return status | PHYSICAL_LOAD_STATUS_FAULT;
}

/* The design's initial state, the envelope's memory cleared, FAULT cleared (s not NULL). */
static void physical_load_reset(physical_load_state *s)
{
    /* Initial state: x = 0: the RIO at rest, first output u = 0. */
    static const physical_load_real x0[PHYSICAL_LOAD_NX] = {
        0.0,  /* p1 */
        0.0,  /* p2 */
        0.0,  /* p1dot */
        0.0  /* p2dot */
    };
    int i;
    for (i = 0; i < PHYSICAL_LOAD_NX; ++i) {
        s->x[i] = x0[i];
    }
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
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
    s->soft = 0;  /* the soft start begins (see physical_load.h) */
}

void physical_load_init(physical_load_state *s)
{
    if (s == NULL) {
        return;
    }
    physical_load_reset(s);
}

void physical_load_engage(physical_load_state *s)
{
    /* PHYSICAL_LOAD_ENGAGE_KEEPS_STATE 0 (see physical_load.h): as physical_load_init, FAULT excepted. */
    if ((s == NULL) || (s->fault != 0)) {
        return;
    }
    physical_load_reset(s);
}

int physical_load_step(physical_load_state *s, const physical_load_real *z, physical_load_real *u)
{
    /* The envelope (see physical_load.h): input range, per-sample jump, state bounds. */
    static const physical_load_real z_max[PHYSICAL_LOAD_NZ] = { PHYSICAL_LOAD_Z_MAX_0 };
    static const physical_load_real dz_max[PHYSICAL_LOAD_NZ] = { PHYSICAL_LOAD_DZ_MAX_0 };
    static const physical_load_real dz_noise[PHYSICAL_LOAD_NZ] = { PHYSICAL_LOAD_DZ_NOISE_0 };
    static const physical_load_real offset_max[PHYSICAL_LOAD_NZ] = { PHYSICAL_LOAD_OFFSET_MAX_0 };
    static const physical_load_real x_max[PHYSICAL_LOAD_NX] = {
        PHYSICAL_LOAD_X_MAX_0,
        PHYSICAL_LOAD_X_MAX_1,
        PHYSICAL_LOAD_X_MAX_2,
        PHYSICAL_LOAD_X_MAX_3
    };
    physical_load_real z_in[PHYSICAL_LOAD_NZ];
    physical_load_real x_next[PHYSICAL_LOAD_NX];
    physical_load_real u_raw[PHYSICAL_LOAD_NZ];
    int status = 0;
    bool fault = false;
    bool stuck = false;
    bool offset = false;
    bool force_on = false;
    physical_load_real gain = 1.0;
    int i;
    if ((s == NULL) || (z == NULL) || (u == NULL)) {
        return PHYSICAL_LOAD_STATUS_BAD_ARGUMENT;
    }
    for (i = 0; i < PHYSICAL_LOAD_NX; ++i) {
        /* a state the step never stores (not finite, out of its bounds: a caller's or corrupted) is set to 0 and
           latches FAULT below; the state is then within its bounds on every path (the contract) */
        if ((!(s->x[i] <= x_max[i])) || (s->x[i] < -x_max[i])) {
            s->x[i] = 0.0;
            fault = true;
        }
    }
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {  /* the fault ramp's bound; never active: u_last is within U_MAX */
        s->u_last[i] = physical_load_limit(s->u_last[i], PHYSICAL_LOAD_U_MAX);
    }
    if (s->fault != 0) {
        physical_load_ramp(s, u);
        return PHYSICAL_LOAD_STATUS_FAULT;
    }
    if (fault) {
        return physical_load_latch(s, u, status);
    }
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {  /* the stuck test's "force on": from the last output */
        if (fabs(s->u_last[i]) >= PHYSICAL_LOAD_STUCK_FORCE) {
            force_on = true;
        }
    }
    /* input screening: not finite, out of range or jumped -> the last accepted value is held */
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
        /* zi: z[i] made finite and limited to its range, by comparisons a static analysis follows */
        physical_load_real zi = physical_load_limit(physical_load_finite(z[i]), z_max[i]);
        bool ok = (fabs(zi - z[i]) <= 0.0);  /* z[i] finite and within its range: zi is z[i] */
        bool reseed = false;
        if (ok && (PHYSICAL_LOAD_STUCK_LIMIT > 0)) {  /* stuck: the same sample again, counted from a force */
            if ((s->valid[i] != 0) && (fabs(zi - s->z_prev[i]) <= 0.0) && (force_on || (s->stuck[i] > 0))) {
                if (s->stuck[i] < PHYSICAL_LOAD_STUCK_LIMIT) {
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
            ok = (fabs(zi - s->z_good[i]) <= ((dz_max[i] * ((physical_load_real)s->held[i] + 1.0)) + dz_noise[i]));
            reseed = (!ok) && (s->valid[i] < PHYSICAL_LOAD_CONFIRM);
        }
        if (ok) {
            s->z_good[i] = zi;
            s->held[i] = 0;
            if (s->valid[i] < PHYSICAL_LOAD_CONFIRM) {
                ++s->valid[i];
            }
        } else {
            /* rejected; while the reference is not confirmed (valid < CONFIRM) the sample re-seeds it */
            status |= PHYSICAL_LOAD_STATUS_INPUT_REJECTED;
            if (reseed) {
                s->z_good[i] = zi;
                s->valid[i] = 1;
            }
            if (s->held[i] < PHYSICAL_LOAD_REJECT_LIMIT) {
                ++s->held[i];
            } else {
                fault = true;
            }
        }
        z_in[i] = s->z_good[i];
    }
    if (stuck) {
        status |= PHYSICAL_LOAD_STATUS_SENSOR_STUCK;
    }
    if (stuck || fault) {  /* one latch for both (a smaller step) */
        return physical_load_latch(s, u, status);
    }
    if (s->soft >= PHYSICAL_LOAD_OFFSET_ARM) {  /* the offset test, OFFSET_ARM samples after init or engage */
        for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
            if (offset_max[i] > 0.0) {  /* two first-order stages: the running mean of z[i] */
                /* each stage a mean of values within +-z_max[i]: never at the limit 2 z_max[i] */
                s->z_lp[i] = physical_load_limit(s->z_lp[i] + (PHYSICAL_LOAD_OFFSET_RATE * (z_in[i] - s->z_lp[i])),
                    z_max[i] + z_max[i]);
                s->z_mean[i] = physical_load_limit(s->z_mean[i] + (PHYSICAL_LOAD_OFFSET_RATE * (s->z_lp[i] - s->z_mean[i])),
                    z_max[i] + z_max[i]);
                if ((fabs(s->z_mean[i]) > offset_max[i]) && force_on) {  /* an offset with no force is harmless */
                    offset = true;
                }
            }
        }
    }
    if (offset) {
        return physical_load_latch(s, u, status | PHYSICAL_LOAD_STATUS_SENSOR_OFFSET);
    }
    physical_load_eval(s->x, z_in, x_next, u_raw);
    for (i = 0; i < PHYSICAL_LOAD_NX; ++i) {  /* a new state out of its bounds: FAULT, unless some value is not finite */
        if (!(fabs(x_next[i]) <= x_max[i])) {
            if (isfinite(x_next[i]) == 0) {
                status |= PHYSICAL_LOAD_STATUS_NONFINITE_STATE;
            } else {
                fault = true;
            }
        }
    }
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
        if (isfinite(u_raw[i]) == 0) {
            status |= PHYSICAL_LOAD_STATUS_NONFINITE_OUTPUT;
        }
    }
    if ((status & (PHYSICAL_LOAD_STATUS_NONFINITE_STATE | PHYSICAL_LOAD_STATUS_NONFINITE_OUTPUT)) != 0) {
        /* no force, state kept */
        for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
            u[i] = 0.0;
            s->u_last[i] = 0.0;
        }
        return status;
    }
    if (fault) {
        return physical_load_latch(s, u, status);
    }
    for (i = 0; i < PHYSICAL_LOAD_NX; ++i) {  /* within its bounds (checked above): the limit states it for the analysis */
        s->x[i] = physical_load_limit(x_next[i], x_max[i]);
    }
    /* soft start: the force times 1 - exp(-soft x SOFT_START_RATE) for the first SOFT_START samples after init */
    if (s->soft < PHYSICAL_LOAD_SOFT_START) {
        gain = 1.0 - exp(-(physical_load_real)s->soft * PHYSICAL_LOAD_SOFT_START_RATE);
    }
    if (s->soft < PHYSICAL_LOAD_OFFSET_ARM) {  /* the clock of the soft start and of the offset test's arming */
        ++s->soft;
    }
    for (i = 0; i < PHYSICAL_LOAD_NZ; ++i) {
        physical_load_real v = u_raw[i] * gain;
        physical_load_real hi;
        physical_load_real lo;
        if (v > PHYSICAL_LOAD_U_MAX) {
            v = PHYSICAL_LOAD_U_MAX;
            status |= PHYSICAL_LOAD_STATUS_SATURATED;
        } else if (v < -PHYSICAL_LOAD_U_MAX) {
            v = -PHYSICAL_LOAD_U_MAX;
            status |= PHYSICAL_LOAD_STATUS_SATURATED;
        } else {
            /* within the output limit */
        }
        hi = s->u_last[i] + PHYSICAL_LOAD_DU_MAX;
        lo = s->u_last[i] - PHYSICAL_LOAD_DU_MAX;
        if (v > hi) {
            v = hi;
            status |= PHYSICAL_LOAD_STATUS_SATURATED;
        } else if (v < lo) {
            v = lo;
            status |= PHYSICAL_LOAD_STATUS_SATURATED;
        } else {
            /* within the slew limit */
        }
        u[i] = v;
        s->u_last[i] = v;
    }
    return status;
}
