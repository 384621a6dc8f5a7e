/* Closed loop of a generated controller with an affine sampled plant (tests/codegen_float_soak_test.py).
 *
 * harness PLANT_FILE OUT_FILE STEPS SKIP: reads n, 2n, N, nx (int32) and Ad, Bd, w (N rows of 2n), x_p(0),
 * x_c(0) (double) from PLANT_FILE; steps the controller PREFIX (CTRL_HEADER) from init with x = x_c(0) and the
 * plant x_p(k+1) = Ad x_p + Bd u + w[k mod N], z = x_p[0..n) rounded to the real type; writes u (double) of the
 * samples from SKIP on to OUT_FILE and prints the OR of their status bits. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include CTRL_HEADER

#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define STATE CAT(PREFIX, _state)
#define REAL CAT(PREFIX, _real)

static double *read_doubles(FILE *f, size_t n)
{
    double *p = malloc(n * sizeof *p);
    if (p == NULL || fread(p, sizeof *p, n, f) != n) {
        exit(3);
    }
    return p;
}

int main(int argc, char **argv)
{
    FILE *f;
    FILE *out;
    int32_t dims[4];
    int n, np, N, nx, i, j, status = 0;
    long k, steps, skip;
    double *Ad, *Bd, *W, *xp, *xc0, *xn, *buf;
    REAL z[16], u[16];
    STATE s;
    if (argc != 5) {
        return 2;
    }
    f = fopen(argv[1], "rb");
    if (f == NULL || fread(dims, sizeof dims[0], 4, f) != 4) {
        return 3;
    }
    n = dims[0]; np = dims[1]; N = dims[2]; nx = dims[3];
    if (n > 16) {
        return 3;
    }
    Ad = read_doubles(f, (size_t)(np * np));
    Bd = read_doubles(f, (size_t)(np * n));
    W = read_doubles(f, (size_t)N * (size_t)np);
    xp = read_doubles(f, (size_t)np);
    xc0 = read_doubles(f, (size_t)nx);
    fclose(f);
    steps = atol(argv[3]);
    skip = atol(argv[4]);
    xn = malloc((size_t)np * sizeof *xn);
    buf = malloc((size_t)(steps - skip) * (size_t)n * sizeof *buf);
    if (xn == NULL || buf == NULL) {
        return 3;
    }
    CAT(PREFIX, _init)(&s);
    for (j = 0; j < nx; ++j) {
        s.x[j] = (REAL)xc0[j];
    }
    for (k = 0; k < steps; ++k) {
        const double *w = W + (size_t)(k % N) * (size_t)np;
        int st;
        for (i = 0; i < n; ++i) {
            z[i] = (REAL)xp[i];
        }
        st = CAT(PREFIX, _step)(&s, z, u);
        if (k >= skip) {
            status |= st;
            for (i = 0; i < n; ++i) {
                buf[(size_t)(k - skip) * (size_t)n + (size_t)i] = (double)u[i];
            }
        }
        for (i = 0; i < np; ++i) {
            double acc = w[i];
            for (j = 0; j < np; ++j) {
                acc += Ad[i * np + j] * xp[j];
            }
            for (j = 0; j < n; ++j) {
                acc += Bd[i * n + j] * (double)u[j];
            }
            xn[i] = acc;
        }
        for (i = 0; i < np; ++i) {
            xp[i] = xn[i];
        }
    }
    out = fopen(argv[2], "wb");
    if (out == NULL || fwrite(buf, sizeof *buf, (size_t)(steps - skip) * (size_t)n, out)
            != (size_t)(steps - skip) * (size_t)n) {
        return 3;
    }
    fclose(out);
    printf("%d\n", status);
    return 0;
}
