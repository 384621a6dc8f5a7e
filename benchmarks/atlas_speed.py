"""Cost of the ``(varpi, r, h, mu)`` atlas per design point, beside the routes it replaces, in one run.

Printed, all on the bundled ``physical_load`` spec:

1. the atlas evaluator (:func:`cpgdesign.design.rio.atlas.evaluate_block`, one process): the
   marginal cost of a point along ``r`` (the orbit shared, the monodromies in compiled batches)
   and the cost with the orbits included;
2. the ``rio grid`` route before the atlas (``benchmarks/design_point.py`` ``batch_function``, one
   process: Newton and monodromy per point in the CasADi virtual machine);
3. the plain SciPy route: ``solve_ivp`` (DOP853, rtol 1e-11) shooting of the orbit and of the
   6 x 6 variational equation per point, on a few points;
4. the Dask atlas (``cpgdesign rio atlas`` with a LocalCluster) with 1 and with 2 workers on
   the same atlas: wall time and the speed-up;
5. with ``--million``: a 10^6-point atlas on 2 workers.

Run: ``python benchmarks/atlas_speed.py [--million]``.
"""

from __future__ import annotations

import argparse
import io
import re
import tempfile
import time
from pathlib import Path

import numpy as np

from cpgdesign.cli.commands.atlas import run_atlas
from cpgdesign.design.analysis.orbit import rio_linear_guess
from cpgdesign.design.rio.atlas import AtlasProblem, evaluate_block
from design_point import batch_function
from cpgdesign.design.spec.parse import load_spec

SPEC = Path(__file__).parents[1] / "design" / "spec" / "examples" / "physical_load.toml"


def scipy_point(p: AtlasProblem, varpi, r, h, mu) -> float:
    """floquet_max by SciPy alone: shooting on the forced RIO (10) with solve_ivp, then the 6 x 6 monodromy."""
    from scipy.integrate import solve_ivp
    from scipy.optimize import fsolve

    from cpgdesign.design.analysis.floquet import closed_loop_jacobian_function, closed_loop_rhs_function
    from cpgdesign.design.analysis.orbit import psi_prime_function, rio_gain

    f, A, dpsi = closed_loop_rhs_function(), closed_loop_jacobian_function(), psi_prime_function()
    T = 2 * np.pi / p.omega
    q0 = [h, mu, varpi, p.a, p.omega, p.m, p.d, p.k, p.alpha, p.beta, 0.0]

    def flow(x0):
        sol = solve_ivp(lambda t, x: np.asarray(f(t, x, q0)).ravel(), (0, T), x0, method="DOP853", rtol=1e-11,
                        atol=1e-13, dense_output=True)
        return sol

    x0 = fsolve(lambda x: flow(x).y[:, -1] - x, rio_linear_guess(h, mu, varpi, p.a, p.omega), xtol=1e-12)
    sol = flow(x0)
    ts = np.linspace(0, T, 2001)[:-1]
    kappa = float(np.mean([float(dpsi(sol.sol(t)[1])) for t in ts]))
    q = q0[:-1] + [rio_gain(p.scale / r, h, varpi, p.omega, kappa)]

    def rhs(t, y):
        x, Phi = y[:2], y[2:].reshape(6, 6)
        return np.concatenate([np.asarray(f(t, x, q)).ravel(), (np.asarray(A(t, x, q)) @ Phi).ravel()])

    y = solve_ivp(rhs, (0, T), np.concatenate([x0, np.eye(6).ravel()]), method="DOP853", rtol=1e-11,
                  atol=1e-13).y[:, -1]
    return float(np.abs(np.linalg.eigvals(y[2:].reshape(6, 6))).max())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--million", action="store_true", help="also run a 10^6-point atlas on 2 workers")
    args = ap.parse_args()
    spec = load_spec(SPEC)
    p = AtlasProblem.from_spec(spec)
    evaluate_block(p, [10.0], [1.0], [0.1], [1.001])  # compile the batches once

    # 1. the evaluator: marginal cost along r, and with the orbits
    varpi = np.geomspace(2.0, 40.0, 8)
    r_small, r_big = np.geomspace(1.0, 8.0, 8), np.geomspace(1.0, 8.0, 264)
    t0 = time.perf_counter()
    evaluate_block(p, varpi, r_small, [0.1], [1.001])
    t_small = time.perf_counter() - t0
    t0 = time.perf_counter()
    blk = evaluate_block(p, varpi, r_big, [0.1], [1.001])
    t_big = time.perf_counter() - t0
    n_run = int(np.sum(blk["status"] == 1))
    marginal = (t_big - t_small) / (varpi.size * (r_big.size - r_small.size))
    print(f"atlas evaluator, 1 process: marginal cost along r {1e3 * marginal:.4f} ms per point; "
          f"with the orbits {1e3 * t_big / blk['status'].size:.4f} ms per point "
          f"({blk['status'].size} points, {n_run} computed, {varpi.size} orbits, {t_big:.2f} s)")

    # the parts of a point's cost: the compiled monodromy batch alone, the eigenvalues, the rate guard
    from cpgdesign.design.analysis.averaging import fastest_rate
    from cpgdesign.design.analysis.rio_batch import monodromies_batch, orbits_batch

    x0, kap = orbits_batch([0.1], [1.001], [10.0], p.a, p.omega, p.steps)
    n_k = 2048
    loop = dict(h=0.1, mu=1.001, varpi=10.0, a=p.a, omega=p.omega, m=p.m, d=p.d, k=p.k, alpha=p.alpha, beta=p.beta,
                g=np.linspace(10.0, 100.0, n_k))
    t0 = time.perf_counter()
    M = monodromies_batch(np.repeat(x0, n_k, axis=1), np.full(n_k, 2 * np.pi / p.omega), loop, p.steps)
    t_kernel = (time.perf_counter() - t0) / n_k
    t0 = time.perf_counter()
    np.linalg.eigvals(M)
    t_eig = (time.perf_counter() - t0) / n_k
    t0 = time.perf_counter()
    fastest_rate(p.m, p.d, p.k, p.alpha, p.beta, np.linspace(1, 30, n_k), np.full(n_k, 10.0), np.full(n_k, 1.001),
                 p.omega)
    t_rate = (time.perf_counter() - t0) / n_k
    print(f"  of which: compiled monodromy batch {1e3 * t_kernel:.4f} ms, eigenvalues {1e3 * t_eig:.4f} ms, "
          f"rate guard {1e3 * t_rate:.4f} ms per point (the guard depends on varpi, r, mu, not on h: an atlas "
          "with n_h values of h pays it once per n_h points)")

    # 2. the rio grid route before the atlas: one design point (Newton + monodromy) per element of a
    #    mapped CasADi virtual-machine call (design_point.batch_function), no orbit shared
    n_sw = 64
    W, R = np.meshgrid(varpi, r_small, indexing="ij")
    q = np.array([np.full(n_sw, 0.1), np.full(n_sw, 1.001), W.ravel(), np.full(n_sw, p.a), np.full(n_sw, p.omega),
                  np.full(n_sw, p.m), np.full(n_sw, p.d), np.full(n_sw, p.k), np.full(n_sw, p.alpha),
                  np.full(n_sw, p.beta), p.scale / R.ravel()])
    guesses = np.array([rio_linear_guess(*q[:5, j]) for j in range(n_sw)]).T
    F = batch_function(n_sw, p.steps)
    F(guesses, q)
    t0 = time.perf_counter()
    F(guesses, q)
    t_sweep = (time.perf_counter() - t0) / n_sw
    print(f"rio grid route before the atlas (batch_function, CasADi VM, 1 process): {1e3 * t_sweep:.4f} ms per "
          f"point ({n_sw} points); atlas marginal is {t_sweep / marginal:.0f}x cheaper")

    # 3. the plain SciPy route
    pts = [(5.0, 2.0), (10.0, 1.5), (20.0, 4.0)]
    t0 = time.perf_counter()
    taus = [scipy_point(p, w, r, 0.1, 1.001) for w, r in pts]
    t_scipy = (time.perf_counter() - t0) / len(pts)
    ours = evaluate_block(p, [w for w, _ in pts], [r for _, r in pts], [0.1], [1.001])["floquet_max"]
    diff = max(abs(ours[i, i, 0, 0] - t) for i, t in enumerate(taus))
    print(f"plain SciPy route (solve_ivp shooting + monodromy): {t_scipy:.3f} s per point ({len(pts)} points); "
          f"atlas marginal is {t_scipy / marginal:.0f}x cheaper; largest |d tau| against it {diff:.2e}")

    # 4. Dask: 1 and 2 workers on the same atlas
    axes = {"varpi": (0.5, 60.0, 40), "r": (0.1, 10.0, 100), "h": (0.05, 0.2, 3), "mu": (1.001, 1.05, 4)}
    n_pts = int(np.prod([a[2] for a in axes.values()]))
    times, computes = {}, {}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as tmp:
            log = io.StringIO()
            t0 = time.perf_counter()
            run_atlas(spec, SPEC.read_text(), axes, Path(tmp) / "a", workers=workers, log=log)
            times[workers] = time.perf_counter() - t0
        computes[workers] = float(re.search(r"computed in ([0-9.]+) s", log.getvalue()).group(1))
        print(f"dask atlas, {workers} worker(s): {n_pts} points in {times[workers]:.1f} s wall (cluster start, "
              f"store and figures included), {computes[workers]:.2f} s from the cluster up to the last chunk "
              f"written ({1e3 * computes[workers] / n_pts * workers:.4f} ms per point per core)")
    print(f"speed-up 1 -> 2 workers: {computes[1] / computes[2]:.2f}x computing, {times[1] / times[2]:.2f}x wall")

    if args.million:
        axes = {"varpi": (0.5, 60.0, 100), "r": (0.1, 10.0, 100), "h": (0.05, 0.2, 10), "mu": (1.001, 1.05, 10)}
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            run_atlas(spec, SPEC.read_text(), axes, Path(tmp) / "a", workers=2, log=io.StringIO())
            t = time.perf_counter() - t0
        print(f"dask atlas, 2 workers: 10^6 points in {t:.1f} s wall ({t / 60:.2f} min)")


if __name__ == "__main__":
    main()
