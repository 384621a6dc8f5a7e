"""The co-simulation's sampled loops in C (verification/loop.py; the rig's, verification/rig_loop.py) against the
same loops one ctypes call per sample.

Prints, for each bundled scenario run, the seconds of each loop and whether their results agree bit for bit
(plant states, forces, statuses and every recorded controller struct).

Usage::

    .venv/bin/python benchmarks/cosim_loop.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification import run
from cpgdesign.verification.drivers import HostController
from cpgdesign.verification.loop import host_loop
from cpgdesign.verification.settings import VerifySettings

CASES = (("physical_load/double", "nominal"), ("physical_load/float", "switch_on"),
         ("two_dof_rayleigh/double", "nominal"), ("thesis_sec26/double", "thesis_table_2_1"),
         ("physical_load/double", "rig"), ("physical_load/float", "rig"))


def _timed(s, in_c: bool, repeat: int):
    best, out = float("inf"), None
    for _ in range(repeat):
        host = HostController(s.manifest, s.settings.build_dir)
        t0 = time.perf_counter()
        out = host_loop(s.scenario, host, s.manifest.dt, in_c=in_c)
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each loop; the best is printed (default 3)")
    args = ap.parse_args(argv)
    print(f"{'gendir':26s} {'scenario':18s} {'samples':>8s} {'C loop s':>9s} {'per-sample s':>13s} {'x':>6s}  same")
    with tempfile.TemporaryDirectory() as tmp:
        for gendir, scenario in CASES:
            s = run._prepare(GENERATED / gendir, VerifySettings(scenario=scenario, build_dir=Path(tmp)), None)
            t_c, (res_c, trace_c) = _timed(s, True, args.repeat)
            t_py, (res_py, trace_py) = _timed(s, False, args.repeat)
            same = all(np.array_equal(getattr(res_c, k), getattr(res_py, k)) for k in ("z", "zdot", "u_c", "status"))
            same = same and trace_c._snapshots == trace_py._snapshots
            print(f"{gendir:26s} {scenario:18s} {res_c.t.size:8d} {t_c:9.3f} {t_py:13.3f} {t_py / t_c:6.1f}  {same}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
