/* generated from controller.c.j2 by cpgdesign 0.1.0, do not edit */
/* thesis_fig34: AHO natural entrainment (3.28), 3 DOF, z_modal = t_in z, u = t_out u_modal; real = float, dt = 0.001 s. */
#include "thesis_fig34.h"

#include <math.h>
#include <stdbool.h>
#include <stddef.h>

/* v limited to [-lim, lim] by comparisons (NaN passes).  Where the step uses it, v is within the limit but for
   inputs out of range: the limit makes the bound explicit for a static analysis (Frama-C's EVA is not relational
   and widens the state between steps, docs/c_api.md, Proof) and changes no value the step computes. */
static thesis_fig34_real thesis_fig34_limit(thesis_fig34_real v, thesis_fig34_real lim)
{
    thesis_fig34_real r = v;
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
static thesis_fig34_real thesis_fig34_finite(thesis_fig34_real v)
{
    thesis_fig34_real r = 0.0f;
    if (isfinite(v) != 0) {
        r = v;
    }
    return r;
}

/* (x_next, u) = step(x, z): the CasADi SX Function thesis_fig34_step, 172 instructions
   (150 operations), one statement each, in CasADi's order. */
static void thesis_fig34_eval(const thesis_fig34_real *x, const thesis_fig34_real *z,
    thesis_fig34_real *x_next, thesis_fig34_real *u)
{
    thesis_fig34_real w[23];
    w[0] = x[0];
    w[1] = 0.00016666666f;
    w[2] = 1.0f;
    w[3] = w[0] * w[0];
    w[3] = w[2] - w[3];
    w[4] = x[1];
    w[5] = w[4] * w[4];
    w[3] = w[3] - w[5];
    w[3] = w[3] + w[3];
    w[5] = w[3] * w[0];
    w[6] = x[2];
    w[7] = w[6] * w[4];
    w[5] = w[5] + w[7];
    w[7] = z[0];
    w[8] = w[7] - w[0];
    w[5] = w[5] + w[8];
    w[9] = 0.0005f;
    w[10] = w[9] * w[5];
    w[10] = w[0] + w[10];
    w[11] = w[10] * w[10];
    w[11] = w[2] - w[11];
    w[3] = w[3] * w[4];
    w[12] = w[6] * w[0];
    w[3] = w[3] - w[12];
    w[12] = w[9] * w[3];
    w[12] = w[4] + w[12];
    w[13] = w[12] * w[12];
    w[11] = w[11] - w[13];
    w[11] = w[11] + w[11];
    w[13] = w[11] * w[10];
    w[8] = w[4] * w[8];
    w[14] = w[9] * w[8];
    w[14] = w[6] + w[14];
    w[15] = w[14] * w[12];
    w[13] = w[13] + w[15];
    w[15] = w[7] - w[10];
    w[13] = w[13] + w[15];
    w[16] = w[13] + w[13];
    w[5] = w[5] + w[16];
    w[13] = w[9] * w[13];
    w[13] = w[0] + w[13];
    w[16] = w[13] * w[13];
    w[16] = w[2] - w[16];
    w[11] = w[11] * w[12];
    w[14] = w[14] * w[10];
    w[11] = w[11] - w[14];
    w[14] = w[9] * w[11];
    w[14] = w[4] + w[14];
    w[17] = w[14] * w[14];
    w[16] = w[16] - w[17];
    w[16] = w[16] + w[16];
    w[17] = w[16] * w[13];
    w[15] = w[12] * w[15];
    w[9] = w[9] * w[15];
    w[9] = w[6] + w[9];
    w[18] = w[9] * w[14];
    w[17] = w[17] + w[18];
    w[18] = w[7] - w[13];
    w[17] = w[17] + w[18];
    w[19] = w[17] + w[17];
    w[5] = w[5] + w[19];
    w[19] = 0.001f;
    w[17] = w[19] * w[17];
    w[17] = w[0] + w[17];
    w[20] = w[17] * w[17];
    w[20] = w[2] - w[20];
    w[16] = w[16] * w[14];
    w[9] = w[9] * w[13];
    w[16] = w[16] - w[9];
    w[9] = w[19] * w[16];
    w[9] = w[4] + w[9];
    w[21] = w[9] * w[9];
    w[20] = w[20] - w[21];
    w[20] = w[20] + w[20];
    w[21] = w[20] * w[17];
    w[18] = w[14] * w[18];
    w[19] = w[19] * w[18];
    w[19] = w[6] + w[19];
    w[22] = w[19] * w[9];
    w[21] = w[21] + w[22];
    w[22] = w[7] - w[17];
    w[21] = w[21] + w[22];
    w[5] = w[5] + w[21];
    w[5] = w[1] * w[5];
    w[5] = w[0] + w[5];
    x_next[0] = w[5];
    w[11] = w[11] + w[11];
    w[3] = w[3] + w[11];
    w[16] = w[16] + w[16];
    w[3] = w[3] + w[16];
    w[20] = w[20] * w[9];
    w[19] = w[19] * w[17];
    w[20] = w[20] - w[19];
    w[3] = w[3] + w[20];
    w[3] = w[1] * w[3];
    w[3] = w[4] + w[3];
    x_next[1] = w[3];
    w[15] = w[15] + w[15];
    w[8] = w[8] + w[15];
    w[18] = w[18] + w[18];
    w[8] = w[8] + w[18];
    w[22] = w[9] * w[22];
    w[8] = w[8] + w[22];
    w[8] = w[1] * w[8];
    w[6] = w[6] + w[8];
    x_next[2] = w[6];
    w[8] = x[3];
    w[22] = w[7] * w[7];
    w[22] = w[2] - w[22];
    w[4] = w[4] * w[4];
    w[22] = w[22] - w[4];
    w[4] = w[7] * w[7];
    w[4] = w[2] - w[4];
    w[12] = w[12] * w[12];
    w[4] = w[4] - w[12];
    w[4] = w[4] + w[4];
    w[22] = w[22] + w[4];
    w[4] = w[7] * w[7];
    w[4] = w[2] - w[4];
    w[14] = w[14] * w[14];
    w[4] = w[4] - w[14];
    w[4] = w[4] + w[4];
    w[22] = w[22] + w[4];
    w[7] = w[7] * w[7];
    w[2] = w[2] - w[7];
    w[9] = w[9] * w[9];
    w[2] = w[2] - w[9];
    w[22] = w[22] + w[2];
    w[22] = w[1] * w[22];
    w[8] = w[8] + w[22];
    x_next[3] = w[8];
    w[22] = x[4];
    w[2] = z[1];
    w[9] = w[2] * w[10];
    w[9] = -w[9];
    w[9] = w[9] + w[9];
    w[7] = w[2] * w[0];
    w[9] = w[9] - w[7];
    w[7] = w[2] * w[13];
    w[7] = -w[7];
    w[7] = w[7] + w[7];
    w[9] = w[9] + w[7];
    w[2] = w[2] * w[17];
    w[9] = w[9] - w[2];
    w[9] = w[1] * w[9];
    w[22] = w[22] + w[9];
    x_next[4] = w[22];
    w[9] = x[5];
    w[2] = z[2];
    w[10] = w[2] * w[10];
    w[10] = -w[10];
    w[10] = w[10] + w[10];
    w[0] = w[2] * w[0];
    w[10] = w[10] - w[0];
    w[13] = w[2] * w[13];
    w[13] = -w[13];
    w[13] = w[13] + w[13];
    w[10] = w[10] + w[13];
    w[2] = w[2] * w[17];
    w[10] = w[10] - w[2];
    w[1] = w[1] * w[10];
    w[9] = w[9] + w[1];
    x_next[5] = w[9];
    w[8] = w[8] * w[6];
    w[8] = w[8] * w[3];
    u[0] = w[8];
    w[22] = w[22] * w[6];
    w[22] = w[22] * w[3];
    u[1] = w[22];
    w[9] = w[9] * w[6];
    w[9] = w[9] * w[3];
    u[2] = w[9];
}

/* One sample of the fault ramp: u = last u x ramp / FAULT_RAMP, ramp counted down first (0: no force). */
static void thesis_fig34_ramp(thesis_fig34_state *s, thesis_fig34_real *u)
{
    int i;
    if (s->ramp > 0) {
        --s->ramp;
    }
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        if (s->ramp > 0) {
            u[i] = s->u_last[i] * ((thesis_fig34_real)s->ramp / (thesis_fig34_real)THESIS_FIG34_FAULT_RAMP);
        } else {
            u[i] = 0.0f;
        }
    }
}

/* FAULT: latched until init, the state frozen; the first sample of the force ramp. */
static int thesis_fig34_latch(thesis_fig34_state *s, thesis_fig34_real *u, int status)
{
    s->fault = 1;
    s->ramp = THESIS_FIG34_FAULT_RAMP;
    thesis_fig34_ramp(s, u);
    return status | THESIS_FIG34_STATUS_FAULT;
}

/* The design's initial state, the envelope's memory cleared, FAULT cleared (s not NULL). */
static void thesis_fig34_reset(thesis_fig34_state *s)
{
    /* Initial state: x1 = 0, x2 = alpha, y1 = omega (modal.omega), y2 = y3 = 0: first output y2(dt) y1 x2, about 0 (u is computed from the state at the end of the sample). */
    static const thesis_fig34_real x0[THESIS_FIG34_NX] = {
        0.0f,  /* x1 */
        1.0f,  /* x2 */
        3.0f,  /* y1 */
        0.0f,  /* y2 */
        0.0f,  /* y3_1 */
        0.0f  /* y3_2 */
    };
    int i;
    for (i = 0; i < THESIS_FIG34_NX; ++i) {
        s->x[i] = x0[i];
    }
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        s->z_good[i] = 0.0f;
        s->u_last[i] = 0.0f;  /* soft start: the force rises from 0 */
        s->held[i] = 0;
        s->valid[i] = 0;  /* no z seen yet: the first sample is checked against the range only */
        s->z_prev[i] = 0.0f;
        s->stuck[i] = 0;
        s->z_lp[i] = 0.0f;  /* the offset test's mean starts at the orbit's centre */
        s->z_mean[i] = 0.0f;
    }
    s->fault = 0;
    s->ramp = 0;
    s->soft = 0;  /* the soft start begins (see thesis_fig34.h) */
}

void thesis_fig34_init(thesis_fig34_state *s)
{
    if (s == NULL) {
        return;
    }
    thesis_fig34_reset(s);
}

void thesis_fig34_engage(thesis_fig34_state *s)
{
    /* THESIS_FIG34_ENGAGE_KEEPS_STATE 0 (see thesis_fig34.h): as thesis_fig34_init, FAULT excepted. */
    if ((s == NULL) || (s->fault != 0)) {
        return;
    }
    thesis_fig34_reset(s);
}

int thesis_fig34_step(thesis_fig34_state *s, const thesis_fig34_real *z, thesis_fig34_real *u)
{
    /* The envelope (see thesis_fig34.h): input range, per-sample jump, state bounds. */
    static const thesis_fig34_real z_max[THESIS_FIG34_NZ] = { THESIS_FIG34_Z_MAX_0, THESIS_FIG34_Z_MAX_1, THESIS_FIG34_Z_MAX_2 };
    static const thesis_fig34_real dz_max[THESIS_FIG34_NZ] = { THESIS_FIG34_DZ_MAX_0, THESIS_FIG34_DZ_MAX_1, THESIS_FIG34_DZ_MAX_2 };
    static const thesis_fig34_real dz_noise[THESIS_FIG34_NZ] = { THESIS_FIG34_DZ_NOISE_0, THESIS_FIG34_DZ_NOISE_1, THESIS_FIG34_DZ_NOISE_2 };
    static const thesis_fig34_real offset_max[THESIS_FIG34_NZ] = { THESIS_FIG34_OFFSET_MAX_0, THESIS_FIG34_OFFSET_MAX_1, THESIS_FIG34_OFFSET_MAX_2 };
    static const thesis_fig34_real x_max[THESIS_FIG34_NX] = {
        THESIS_FIG34_X_MAX_0,
        THESIS_FIG34_X_MAX_1,
        THESIS_FIG34_X_MAX_2,
        THESIS_FIG34_X_MAX_3,
        THESIS_FIG34_X_MAX_4,
        THESIS_FIG34_X_MAX_5
    };
    thesis_fig34_real z_in[THESIS_FIG34_NZ];
    thesis_fig34_real x_next[THESIS_FIG34_NX];
    thesis_fig34_real u_raw[THESIS_FIG34_NZ];
    int status = 0;
    bool fault = false;
    bool stuck = false;
    bool offset = false;
    bool force_on = false;
    int i;
    if ((s == NULL) || (z == NULL) || (u == NULL)) {
        return THESIS_FIG34_STATUS_BAD_ARGUMENT;
    }
    for (i = 0; i < THESIS_FIG34_NX; ++i) {
        /* a state the step never stores (not finite, out of its bounds: a caller's or corrupted) is set to 0 and
           latches FAULT below; the state is then within its bounds on every path (the contract) */
        if ((!(s->x[i] <= x_max[i])) || (s->x[i] < -x_max[i])) {
            s->x[i] = 0.0f;
            fault = true;
        }
    }
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {  /* the fault ramp's bound; never active: u_last is within U_MAX */
        s->u_last[i] = thesis_fig34_limit(s->u_last[i], THESIS_FIG34_U_MAX);
    }
    if (s->fault != 0) {
        thesis_fig34_ramp(s, u);
        return THESIS_FIG34_STATUS_FAULT;
    }
    if (fault) {
        return thesis_fig34_latch(s, u, status);
    }
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {  /* the stuck test's "force on": from the last output */
        if (fabsf(s->u_last[i]) >= THESIS_FIG34_STUCK_FORCE) {
            force_on = true;
        }
    }
    /* input screening: not finite, out of range or jumped -> the last accepted value is held */
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        /* zi: z[i] made finite and limited to its range, by comparisons a static analysis follows */
        thesis_fig34_real zi = thesis_fig34_limit(thesis_fig34_finite(z[i]), z_max[i]);
        bool ok = (fabsf(zi - z[i]) <= 0.0f);  /* z[i] finite and within its range: zi is z[i] */
        bool reseed = false;
        if (ok && (THESIS_FIG34_STUCK_LIMIT > 0)) {  /* stuck: the same sample again, counted from a force */
            if ((s->valid[i] != 0) && (fabsf(zi - s->z_prev[i]) <= 0.0f) && (force_on || (s->stuck[i] > 0))) {
                if (s->stuck[i] < THESIS_FIG34_STUCK_LIMIT) {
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
            ok = (fabsf(zi - s->z_good[i]) <= ((dz_max[i] * ((thesis_fig34_real)s->held[i] + 1.0f)) + dz_noise[i]));
            reseed = (!ok) && (s->valid[i] < THESIS_FIG34_CONFIRM);
        }
        if (ok) {
            s->z_good[i] = zi;
            s->held[i] = 0;
            if (s->valid[i] < THESIS_FIG34_CONFIRM) {
                ++s->valid[i];
            }
        } else {
            /* rejected; while the reference is not confirmed (valid < CONFIRM) the sample re-seeds it */
            status |= THESIS_FIG34_STATUS_INPUT_REJECTED;
            if (reseed) {
                s->z_good[i] = zi;
                s->valid[i] = 1;
            }
            if (s->held[i] < THESIS_FIG34_REJECT_LIMIT) {
                ++s->held[i];
            } else {
                fault = true;
            }
        }
        z_in[i] = s->z_good[i];
    }
    if (stuck) {
        status |= THESIS_FIG34_STATUS_SENSOR_STUCK;
    }
    if (stuck || fault) {  /* one latch for both (a smaller step) */
        return thesis_fig34_latch(s, u, status);
    }
    if (s->soft >= THESIS_FIG34_OFFSET_ARM) {  /* the offset test, OFFSET_ARM samples after init or engage */
        for (i = 0; i < THESIS_FIG34_NZ; ++i) {
            if (offset_max[i] > 0.0f) {  /* two first-order stages: the running mean of z[i] */
                /* each stage a mean of values within +-z_max[i]: never at the limit 2 z_max[i] */
                s->z_lp[i] = thesis_fig34_limit(s->z_lp[i] + (THESIS_FIG34_OFFSET_RATE * (z_in[i] - s->z_lp[i])),
                    z_max[i] + z_max[i]);
                s->z_mean[i] = thesis_fig34_limit(s->z_mean[i] + (THESIS_FIG34_OFFSET_RATE * (s->z_lp[i] - s->z_mean[i])),
                    z_max[i] + z_max[i]);
                if (fabsf(s->z_mean[i]) > offset_max[i]) {
                    offset = true;
                }
            }
        }
    }
    if (offset) {
        return thesis_fig34_latch(s, u, status | THESIS_FIG34_STATUS_SENSOR_OFFSET);
    }
    thesis_fig34_eval(s->x, z_in, x_next, u_raw);
    for (i = 0; i < THESIS_FIG34_NX; ++i) {  /* a new state out of its bounds: FAULT, unless some value is not finite */
        if (!(fabsf(x_next[i]) <= x_max[i])) {
            if (isfinite(x_next[i]) == 0) {
                status |= THESIS_FIG34_STATUS_NONFINITE_STATE;
            } else {
                fault = true;
            }
        }
    }
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        if (isfinite(u_raw[i]) == 0) {
            status |= THESIS_FIG34_STATUS_NONFINITE_OUTPUT;
        }
    }
    if ((status & (THESIS_FIG34_STATUS_NONFINITE_STATE | THESIS_FIG34_STATUS_NONFINITE_OUTPUT)) != 0) {
        /* no force, state kept */
        for (i = 0; i < THESIS_FIG34_NZ; ++i) {
            u[i] = 0.0f;
            s->u_last[i] = 0.0f;
        }
        return status;
    }
    if (fault) {
        return thesis_fig34_latch(s, u, status);
    }
    for (i = 0; i < THESIS_FIG34_NX; ++i) {  /* within its bounds (checked above): the limit states it for the analysis */
        s->x[i] = thesis_fig34_limit(x_next[i], x_max[i]);
    }
    if (s->soft < THESIS_FIG34_OFFSET_ARM) {  /* the clock of the soft start and of the offset test's arming */
        ++s->soft;
    }
    for (i = 0; i < THESIS_FIG34_NZ; ++i) {
        thesis_fig34_real v = u_raw[i];
        thesis_fig34_real hi;
        thesis_fig34_real lo;
        if (v > THESIS_FIG34_U_MAX) {
            v = THESIS_FIG34_U_MAX;
            status |= THESIS_FIG34_STATUS_SATURATED;
        } else if (v < -THESIS_FIG34_U_MAX) {
            v = -THESIS_FIG34_U_MAX;
            status |= THESIS_FIG34_STATUS_SATURATED;
        } else {
            /* within the output limit */
        }
        hi = s->u_last[i] + THESIS_FIG34_DU_MAX;
        lo = s->u_last[i] - THESIS_FIG34_DU_MAX;
        if (v > hi) {
            v = hi;
            status |= THESIS_FIG34_STATUS_SATURATED;
        } else if (v < lo) {
            v = lo;
            status |= THESIS_FIG34_STATUS_SATURATED;
        } else {
            /* within the slew limit */
        }
        u[i] = v;
        s->u_last[i] = v;
    }
    return status;
}
