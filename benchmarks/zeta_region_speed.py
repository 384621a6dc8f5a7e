"""Batched evaluation of the averaged polynomial (27) vs the plain per-point route, in one run.

- batched: the CasADi coefficient / Routh Functions of :mod:`cpgdesign.design.analysis.averaging`
  mapped over all points in one call, roots from one stacked ``numpy.linalg.eigvals``
  (what :func:`cpgdesign.design.analysis.zeta.zeta_scan` and
  :func:`cpgdesign.design.analysis.region.stability_region` do);
- plain: a Python loop that evaluates the coefficient Function point by point and calls
  ``numpy.roots`` on each polynomial.

Cases: a 10^4-point zeta scan of the thesis sec. 2.6 example, and the (varpi, r, zeta)
region grid of the physical-load spec (101 x 101 x 10 points).  Prints times per point,
the ratio, and checks that both routes give the same verdicts.

Run: ``python benchmarks/zeta_region_speed.py``.
"""

from __future__ import annotations

import time

import numpy as np

from cpgdesign.design.analysis.averaging import AVERAGED_ARGS, averaged_model, max_real_root

THESIS = dict(delta=10.0, varpi=3.0, omega_d=2.0, m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0)
PHYSICAL = dict(omega_d=np.pi / 2, m=1.18, d=25.8, k=0.0, alpha=0.0, beta=-1.0)


def batched(values: dict) -> np.ndarray:
    return max_real_root(averaged_model().evaluate("coeffs", **values))


def plain(values: dict) -> np.ndarray:
    fun = averaged_model().coeff_function
    n = max(np.size(v) for v in values.values())
    cols = [np.broadcast_to(np.asarray(values[a], float), (n,)) for a in AVERAGED_ARGS]
    out = np.empty(n)
    for i in range(n):
        c = np.array(fun(*[float(col[i]) for col in cols])).ravel()
        out[i] = np.roots(c).real.max()
    return out


def timed(f, *args):
    t0 = time.perf_counter()
    r = f(*args)
    return r, time.perf_counter() - t0


def main() -> None:
    averaged_model()  # derivation once, outside the timings
    zeta = np.linspace(-0.25, 0.25, 10001)
    w, r = np.meshgrid(np.logspace(-1.1, 1.2, 101), np.logspace(-1, 1.5, 101))
    zetas = np.array([-0.2, -0.1, -0.05, -0.02, 0.0, 0.02, 0.05, 0.1, 0.2, 0.3])
    region = dict(PHYSICAL, varpi=np.tile(w.ravel(), zetas.size),
                  delta=np.tile(25.8 / r.ravel(), zetas.size), zeta=np.repeat(zetas, w.size))
    cases = {"zeta scan, thesis sec. 2.6 (10^4 points)": dict(THESIS, zeta=zeta),
             "(varpi, r, zeta) grid, physical load (102010 points)": region}
    print(f"{'case':<55}{'batched [us/pt]':>17}{'plain [us/pt]':>15}{'ratio':>9}{'same verdicts':>15}")
    for name, vals in cases.items():
        n = max(np.size(v) for v in vals.values())
        fast, tf = timed(batched, vals)
        # the plain route on a subsample is enough to measure its per-point cost
        idx = np.linspace(0, n - 1, min(n, 5000)).astype(int)
        sub = {k: (np.asarray(v)[idx] if np.size(v) > 1 else v) for k, v in vals.items()}
        slow, ts = timed(plain, sub)
        same = np.array_equal(fast[idx] < 0, slow < 0)
        print(f"{name:<55}{1e6 * tf / n:>17.2f}{1e6 * ts / idx.size:>15.2f}{(ts / idx.size) / (tf / n):>9.0f}"
              f"{str(same):>15}")


if __name__ == "__main__":
    main()
