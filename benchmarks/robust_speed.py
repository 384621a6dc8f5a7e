"""Cost of ``rio robust`` on an N x N box of human gains: batched monodromies against point-by-point calls.

The orbit ``x_d`` is shared by every point (it does not depend on the human); the
monodromies of (14) at all points are

- fast route: one mapped CasADi call (:func:`cpgdesign.design.rio.robust.floquet_batch`);
- plain route: one :func:`cpgdesign.design.analysis.floquet.closed_loop_floquet` call per
  point (the design's own route: monodromy, averaged matrix and diagnostics per call), timed
  on a subset and scaled.

Also times the whole check (:func:`cpgdesign.design.rio.robust.robust_check`: grid, refinement,
intervals, interval Routh proof).  Run: ``python benchmarks/robust_speed.py [--n 50] [--plain 100]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design import load_design
from cpgdesign.design.analysis.floquet import closed_loop_floquet
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.design.rio.robust import floquet_batch, robust_check


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--plain", type=int, default=100, help="points timed on the plain route")
    args = ap.parse_args()
    doc = load_design(GENERATED / "physical_load" / "design.json")
    a, b = np.meshgrid(np.linspace(0, 1, args.n), np.linspace(-1.5, -0.5, args.n))
    tic = time.perf_counter()
    fast = floquet_batch(doc, {"alpha": a.ravel(), "beta": b.ravel()})
    t_fast = time.perf_counter() - tic
    p = doc.params
    orb = rio_orbit(p.h, p.mu, p.varpi, doc.target.amplitude, doc.target.omega, steps=doc.orbit.steps)
    idx = np.linspace(0, a.size - 1, min(args.plain, a.size)).astype(int)
    tic = time.perf_counter()
    plain = [closed_loop_floquet(orb, doc.plant.m, doc.plant.d, doc.plant.k, a.ravel()[i], b.ravel()[i],
                                 g=p.g).floquet_max for i in idx]
    t_plain = (time.perf_counter() - tic) * a.size / idx.size
    tic = time.perf_counter()
    res = robust_check(doc, {"alpha": (0.0, 1.0), "beta": (-1.5, -0.5)}, n=args.n)
    t_all = time.perf_counter() - tic
    print(f"{args.n} x {args.n} box of (alpha, beta) around physical_load")
    print(f"  batched monodromies : {t_fast:8.2f} s")
    print(f"  point by point      : {t_plain:8.2f} s (scaled from {idx.size} points; {t_plain / t_fast:.1f} x)")
    print(f"  largest difference  : {np.abs(fast[idx] - np.array(plain)).max():.2e}")
    print(f"  whole robust_check  : {t_all:8.2f} s ({res.timings}), certified {res.certified}, "
          f"worst {res.worst['floquet_max']:.6g}")


if __name__ == "__main__":
    main()
