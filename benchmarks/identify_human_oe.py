"""``identify human`` on random synthetic records: the bias and the standard-error coverage of each estimator.

The records are those of tests/design/design_identify_oe_test.py (its generator, scipy
``solve_ivp``: plant (1) under the mixed law (18) with parameters drawn around the
paper's Table I, z_d a sinusoid of period 4..9 s, non-uniform 5..15 ms steps,
0.5 % white noise on z and v, every other record from z(0) = pi/4).  For each
record, with ``--fix k_hat=0 --plant (true plant)`` (``--no-plant``: without it, the
plant estimated with the law): the least squares (19) (the start) and the output-error estimate, their relative errors on alpha and beta and
the coverage of their 2-standard-error intervals over m_hat, d_hat, alpha, beta;
the exit code of ``identify human`` with and without ``--fix``; the wall time.

Run: ``python benchmarks/identify_human_oe.py [--records 20] [--seed 11] [--T 20] [--no-plant]``.
"""

from __future__ import annotations

import argparse
import io
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from design_identify_oe_test import FIX, human_record, random_truth  # noqa: E402

from cpgdesign.cli.commands.identify import run_identify_human  # noqa: E402
from cpgdesign.design.identify.human import identify_human, load_human_data  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=20)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--T", type=float, default=20.0, help="record length [s]")
    ap.add_argument("--no-plant", action="store_true", help="without --plant: the plant is estimated with the law")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    names = ("m_hat", "d_hat", "alpha", "beta")
    rel = {"ls": [], "oe": []}
    z = {"ls": [], "oe": []}
    exits, accepted, wall = [], 0, []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.records):
            plant, human = random_truth(rng)
            path = human_record(Path(tmp) / f"h{i}.csv", plant, human, rng, T=args.T,
                                z0=math.pi / 4 if i % 2 else 0.0)
            t0 = time.perf_counter()
            ident = identify_human(load_human_data(path), fix=FIX, plant=None if args.no_plant else plant)
            wall.append(time.perf_counter() - t0)
            accepted += ident.accepted
            ls, ls_se = ident.fits["mixed"].values(), dict(zip(ident.fits["mixed"].names, ident.fits["mixed"].stderr))
            oe, oe_se = ident.model("mixed"), ident.stderr()
            rel["ls"].append([ls[k] / human[k] - 1 for k in ("alpha", "beta")])
            rel["oe"].append([oe[k] / human[k] - 1 for k in ("alpha", "beta")])
            z["ls"] += [(ls[k] - human[k]) / ls_se[k] for k in names]
            z["oe"] += [(oe[k] - human[k]) / oe_se[k] for k in names]
            exits.append(int(run_identify_human(path, Path(tmp) / f"o{i}", fix={}, plant=plant, log=io.StringIO())))
    for est in ("ls", "oe"):
        r = np.abs(np.array(rel[est]))
        zz = np.abs(np.array(z[est]))
        print(f"{est}: largest |relative error| alpha {r[:, 0].max():.4f}, beta {r[:, 1].max():.4f}; "
              f"2-SE coverage {np.mean(zz <= 2):.3f}, RMS error / SE {np.sqrt(np.mean(zz ** 2)):.2f}")
    print(f"accepted with --fix k_hat=0: {accepted} of {args.records}; exit codes without --fix: "
          f"{sorted(set(exits))} ({exits.count(3)} x 3)")
    print(f"identify_human{'' if args.no_plant else ' with --plant'}: {np.mean(wall):.2f} s per record (first {wall[0]:.2f} s, compiling)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
