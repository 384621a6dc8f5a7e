"""Cost of the sampled-data certificate (codegen/sampled.py) against the plain per-sample route, in one run.

For each bundled design and sample time: the whole certificate as codegen computes it
(:func:`cpgdesign.codegen.sampled.sampled_certificate`: settling, Newton shooting, the
monodromy, the doubled plant substeps, every bracketing sample time), and the core of it
both ways -- one period of the sample map and its ``N`` Jacobians

- fast route: one ``mapaccum`` call for the orbit and one ``map`` call for the Jacobians
  (CasADi's virtual machine runs the loop);
- plain route: a Python loop calling the same CasADi Functions once per sample.

Both routes give the same monodromy (the largest difference is printed).  Run:
``python benchmarks/sampled_certificate.py [--designs physical_load,...] [--dt 0.001,0.0001]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cpgdesign.design.analysis import sample_map as M
from cpgdesign.codegen import sampled as S
from cpgdesign.codegen.discrete import discrete_controller
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.settings import CodegenSettings
from cpgdesign.design import load_design


def _plain(mp, x0):
    """The orbit and the monodromy by a Python loop over the samples."""
    x = np.asarray(x0, dtype=float)
    Phi = np.eye(x.size)
    for k in range(mp.N):
        w = mp.W[:, k]
        Phi = np.asarray(mp.J(x, w), dtype=float) @ Phi
        x = np.asarray(mp.F(x, w)[0], dtype=float).ravel()
    return x, Phi


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", default="physical_load,thesis_sec26,two_dof_rayleigh,thesis_fig33,thesis_fig34")
    ap.add_argument("--dt", default="0.001,0.0001")
    args = ap.parse_args()
    print(f"{'design':18s} {'dt':>8s} {'N':>6s} {'certificate s':>14s} {'fm':>10s} {'period fast s':>14s} "
          f"{'period plain s':>15s} {'ratio':>6s} {'|dPhi|':>9s}")
    for name in args.designs.split(","):
        doc = load_design(GENERATED / name / "design.json")
        world = S.sampled_world(doc)
        for dt in (float(v) for v in args.dt.split(",")):
            dc = discrete_controller(doc, CodegenSettings(dt=dt))
            tic = time.perf_counter()
            cert = S.sampled_certificate(doc, dc, world)
            t_cert = time.perf_counter() - tic
            p = cert.points[0]
            mp = M.sample_map(world, dc.step_at(p.dt), p.dt, p.samples, p.plant_substeps)
            x0 = p.states[:, 0]
            tic = time.perf_counter()
            X, _ = M.run_period(mp, x0)
            Phi = M.monodromy(mp, X)
            t_fast = time.perf_counter() - tic
            tic = time.perf_counter()
            _, Phi_plain = _plain(mp, x0)
            t_plain = time.perf_counter() - tic
            fm = "none" if cert.floquet_max is None else f"{cert.floquet_max:.6g}"
            print(f"{name:18s} {dt:8.0e} {p.samples:6d} {t_cert:14.2f} {fm:>10s} {t_fast:14.3f} {t_plain:15.3f} "
                  f"{t_plain / t_fast:6.1f} {np.abs(Phi - Phi_plain).max():9.1e}")


if __name__ == "__main__":
    main()
