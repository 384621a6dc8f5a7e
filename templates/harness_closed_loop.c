/* The co-simulation's closed loop in C: a generated controller (called through its own <name>_step and
 * <name>_engage, passed as function pointers) and the scenario's affine sampled plant
 * xp(k+1) = A_k xp(k) + B_k (gate_k u(k)) + r_k (verification/cosim.py AffinePlant).
 *
 * Hand-written for cpgdesign's verification (not generated, not shipped to a target): the loop that
 * verification/cosim.py runs sample by sample in Python, without a Python call per sample.  The plant step
 * is the one every path of the co-simulation uses (the Python loop of an FMU run calls
 * cpgdesign_plant_step through ctypes), so each path gives the same plant states bit for bit.
 * Build: gcc -std=c99 -O2 -ffp-contract=off -shared -fPIC (verification/loop.py).
 */
#include <math.h>
#include <stddef.h>
#include <string.h>

#define CL_NZ_MAX 64

typedef void (*cl_engage_fn)(void *state);
typedef int (*cl_step_double_fn)(void *state, const double *z, double *u);
typedef int (*cl_step_float_fn)(void *state, const float *z, float *u);

/* out = A xp + B ug + r: row by row, each sum left to right (A: n2 x n2, B: n2 x n, row-major) */
void cpgdesign_plant_step(int n2, int n, const double *A, const double *B, const double *r, const double *xp,
                          const double *ug, double *out)
{
    int i, j;
    for (i = 0; i < n2; ++i) {
        double ax = 0.0, bu = 0.0;
        for (j = 0; j < n2; ++j) {
            ax += A[i * n2 + j] * xp[j];
        }
        for (j = 0; j < n; ++j) {
            bu += B[i * n + j] * ug[j];
        }
        out[i] = ax + bu + r[i];
    }
}

/* X[k + 1] = the plant step from X[k] with the force gate[k] u[k], k = 0 .. N - 2 (X[0] given) */
void cpgdesign_plant_forced(long N, int n, const double *A, const double *B, const double *r, const double *gate,
                            const double *u, double *X)
{
    const int n2 = 2 * n;
    double ug[CL_NZ_MAX];
    long k;
    int i;
    for (k = 0; k + 1 < N; ++k) {
        for (i = 0; i < n; ++i) {
            ug[i] = gate[k] * u[k * n + i];
        }
        cpgdesign_plant_step(n2, n, A + k * n2 * n2, B + k * n2 * n, r + k * n2, X + k * n2, ug, X + (k + 1) * n2);
    }
}

/* The closed loop over N samples from xp (overwritten with the last state).  Before step k: X[k] = xp, and
 * <name>_engage when k == engage_at; snapshots holds the struct after init and after each step.  Returns the
 * steps done: N, or k + 1 when the plant state left the finite numbers after step k (the rest untouched). */
#define CL_CLOSED_LOOP(FN, REAL, STEP_FN)                                                                         \
    long FN(STEP_FN step, cl_engage_fn engage, void *state, size_t state_size, long engage_at, int n, long N,   \
            const double *A, const double *B, const double *r, const double *gate, double *xp, double *X,      \
            double *U, int *status, unsigned char *snapshots)                                                   \
    {                                                                                                           \
        const int n2 = 2 * n;                                                                                   \
        REAL z[CL_NZ_MAX], u[CL_NZ_MAX];                                                                        \
        double ug[CL_NZ_MAX], next[2 * CL_NZ_MAX];                                                              \
        long k;                                                                                                 \
        int i;                                                                                                  \
        memcpy(snapshots, state, state_size);                                                                   \
        for (k = 0; k < N; ++k) {                                                                               \
            memcpy(X + k * n2, xp, (size_t)n2 * sizeof(double));                                               \
            if (k == engage_at) {                                                                               \
                engage(state);                                                                                  \
            }                                                                                                   \
            for (i = 0; i < n; ++i) {                                                                           \
                z[i] = (REAL)xp[i];                                                                             \
            }                                                                                                   \
            status[k] = step(state, z, u);                                                                      \
            for (i = 0; i < n; ++i) {                                                                           \
                U[k * n + i] = (double)u[i];                                                                    \
            }                                                                                                   \
            memcpy(snapshots + (size_t)(k + 1) * state_size, state, state_size);                               \
            if (k + 1 < N) {                                                                                    \
                for (i = 0; i < n; ++i) {                                                                       \
                    ug[i] = gate[k] * U[k * n + i];                                                             \
                }                                                                                               \
                cpgdesign_plant_step(n2, n, A + k * n2 * n2, B + k * n2 * n, r + k * n2, xp, ug, next);        \
                memcpy(xp, next, (size_t)n2 * sizeof(double));                                                 \
                for (i = 0; i < n2; ++i) {                                                                      \
                    if (!isfinite(xp[i])) {                                                                     \
                        return k + 1;                                                                           \
                    }                                                                                           \
                }                                                                                               \
            }                                                                                                   \
        }                                                                                                       \
        return N;                                                                                               \
    }

CL_CLOSED_LOOP(cpgdesign_closed_loop_double, double, cl_step_double_fn)
CL_CLOSED_LOOP(cpgdesign_closed_loop_float, float, cl_step_float_fn)

/* An input sequence fed to the controller, open loop: <name>_init first; before step k, <name>_engage when
 * k == engage_at and <name>_init when k == reinit; U and status per step, snapshots the struct after the first
 * init and after each step (verification/drivers.py HostController.run, without a Python call per step). */
#define CL_FEED(FN, REAL, STEP_FN)                                                                                \
    void FN(STEP_FN step, cl_engage_fn engage, cl_engage_fn init, void *state, size_t state_size, long reinit,   \
            long engage_at, int n, long N, const double *z, double *U, int *status, unsigned char *snapshots)    \
    {                                                                                                           \
        REAL zk[CL_NZ_MAX], u[CL_NZ_MAX];                                                                       \
        long k;                                                                                                 \
        int i;                                                                                                  \
        init(state);                                                                                            \
        memcpy(snapshots, state, state_size);                                                                   \
        for (k = 0; k < N; ++k) {                                                                               \
            if (k == engage_at) {                                                                               \
                engage(state);                                                                                  \
            }                                                                                                   \
            if (k == reinit) {                                                                                  \
                init(state);                                                                                    \
            }                                                                                                   \
            for (i = 0; i < n; ++i) {                                                                           \
                zk[i] = (REAL)z[k * n + i];                                                                     \
            }                                                                                                   \
            status[k] = step(state, zk, u);                                                                     \
            for (i = 0; i < n; ++i) {                                                                           \
                U[k * n + i] = (double)u[i];                                                                    \
            }                                                                                                   \
            memcpy(snapshots + (size_t)(k + 1) * state_size, state, state_size);                               \
        }                                                                                                       \
    }

CL_FEED(cpgdesign_feed_double, double, cl_step_double_fn)
CL_FEED(cpgdesign_feed_float, float, cl_step_float_fn)
