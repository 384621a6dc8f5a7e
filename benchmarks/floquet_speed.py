"""Marginal cost of one RIO design point: the fast route vs the plain SciPy route, in one run.

A design point is the periodic solution x_d of (10) (Newton shooting), kappa, g from
(11a), and the closed-loop Floquet multipliers of (14)-(15); tau = floquet_max.

- fast route: :func:`cpgdesign.design.rio.sweep.rio_sweep` on a batch of h values (one
  mapped CasADi Function: fixed-step RK4, Newton with monodromy by AD, closed-loop
  variational equations), interpreted by CasADi's VM and compiled to C;
- plain SciPy route: ``solve_ivp`` shooting with the variational equations of (10)
  (Newton), then ``solve_ivp`` on the closed-loop variational equations, with A(t) from
  the same CasADi Jacobian evaluated in the right-hand side (rtol 1e-8);
- reference: the SciPy route at rtol 1e-12, atol 1e-14 (DOP853).

Prints the per-point times, the ratio, and the largest |tau - tau_ref| over the
reference points.  Run: ``python benchmarks/floquet_speed.py [--points N] [--scipy-points M]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from cpgdesign.design.analysis.floquet import closed_loop_jacobian_function
from cpgdesign.design.analysis.orbit import psi_prime_function, rio_gain, rio_linear_guess, rio_system
from cpgdesign.design.rio.sweep import rio_sweep
from design_point import batch_function

CASES = {
    # thesis sec. 2.6
    "thesis_sec26": dict(mu=1.01, varpi=3.0, a=1.0, omega=2.0, m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0,
                         delta=10.0, h=(0.02, 1.0)),
    # paper Sec. III-C3, with the bundled example's human (beta = -1)
    "physical_load": dict(mu=1.001, varpi=10.0, a=np.pi / 8, omega=np.pi / 2, m=1.18, d=25.8, k=0.0,
                          alpha=0.0, beta=-1.0, delta=25.0, h=(0.02, 1.0)),
}


def scipy_design_point(h, c, rtol, atol, method):
    """Design point by solve_ivp shooting + variational equations (the plain route)."""
    sysf = rio_system()
    f, J = sysf.f, sysf.jacobian()
    dpsi = psi_prime_function()
    rp = np.array([h, c["mu"], c["varpi"], c["a"], c["omega"]])
    T = 2 * np.pi / c["omega"]

    def rhs_orbit(t, y):
        xs, Phi = y[:2], y[2:6].reshape(2, 2)
        A = np.asarray(J(t, xs, rp))
        return np.concatenate([np.asarray(f(t, xs, rp)).ravel(), (A @ Phi).ravel(), [float(dpsi(xs[1]))]])

    x = rio_linear_guess(*rp)
    for _ in range(30):
        sol = solve_ivp(rhs_orbit, (0, T), np.concatenate([x, np.eye(2).ravel(), [0.0]]), method=method,
                        rtol=rtol, atol=atol)
        yT = sol.y[:, -1]
        r = yT[:2] - x
        if np.max(np.abs(r)) < 1e-11:
            break
        x = x - np.linalg.solve(yT[2:6].reshape(2, 2) - np.eye(2), r)
    kappa = yT[6] / T
    g = rio_gain(c["delta"], h, c["varpi"], c["omega"], kappa)
    q = np.array([*rp, c["m"], c["d"], c["k"], c["alpha"], c["beta"], g])
    Acl = closed_loop_jacobian_function()

    def rhs_cl(t, y):
        xs, Phi = y[:2], y[2:].reshape(6, 6)
        A = np.asarray(Acl(t, xs, q))
        return np.concatenate([np.asarray(f(t, xs, rp)).ravel(), (A @ Phi).ravel()])

    sol = solve_ivp(rhs_cl, (0, T), np.concatenate([x, np.eye(6).ravel()]), method=method, rtol=rtol, atol=atol)
    Phi = sol.y[2:, -1].reshape(6, 6)
    return float(np.max(np.abs(np.linalg.eigvals(Phi)))), kappa


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=64, help="batch size of the fast route")
    ap.add_argument("--scipy-points", type=int, default=3, help="points timed on the SciPy route")
    ap.add_argument("--steps", type=int, nargs="*", default=[128, 256], help="RK4 steps per period (fast route)")
    ap.add_argument("--case", choices=sorted(CASES), nargs="*", default=sorted(CASES))
    args = ap.parse_args(argv)

    for name in args.case:
        c = dict(CASES[name])
        hlo, hhi = c.pop("h")
        h = np.linspace(hlo, hhi, args.points)
        idx = np.linspace(0, args.points - 1, args.scipy_points).round().astype(int)
        print(f"== {name}: {args.points} design points, h in [{hlo}, {hhi}]")

        tic = time.perf_counter()
        ref = [scipy_design_point(h[i], c, 1e-12, 1e-14, "DOP853")[0] for i in idx]
        t_ref = (time.perf_counter() - tic) / len(idx)
        tic = time.perf_counter()
        plain = [scipy_design_point(h[i], c, 1e-8, 1e-10, "RK45")[0] for i in idx]
        t_scipy = (time.perf_counter() - tic) / len(idx)
        print(f"  scipy route (RK45 rtol 1e-8):      {t_scipy * 1e3:9.2f} ms/point, "
              f"max |tau - tau_ref| = {np.max(np.abs(np.subtract(plain, ref))):.2e}")
        print(f"  reference   (DOP853 rtol 1e-12):   {t_ref * 1e3:9.2f} ms/point")

        for steps in args.steps:
            for compile_ in (False, True):
                tic = time.perf_counter()
                batch_function(args.points, steps, compile_)
                rio_sweep(h, steps=steps, compile=compile_, progress=False, chunk=args.points, **c)
                t_setup = time.perf_counter() - tic
                reps = 3
                tic = time.perf_counter()
                for _ in range(reps):
                    s = rio_sweep(h, steps=steps, compile=compile_, progress=False, chunk=args.points, **c)
                t_fast = (time.perf_counter() - tic) / reps / args.points
                dtau = np.max(np.abs(s.floquet_max[idx] - ref))
                label = "compiled C" if compile_ else "CasADi VM "
                print(f"  fast route, {label}, {steps:4d} steps: {t_fast * 1e3:9.4f} ms/point "
                      f"(setup {t_setup:.1f} s), ratio {t_scipy / t_fast:8.0f}x, max |tau - tau_ref| = {dtau:.2e}"
                      f"{'' if not s.failures else f', {len(s.failures)} failures'}")
        print(f"  tau_ref at h = {np.round(h[idx], 4).tolist()}: {np.round(ref, 8).tolist()}")


if __name__ == "__main__":
    main()
