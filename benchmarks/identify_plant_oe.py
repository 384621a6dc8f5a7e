"""``identify plant`` at 5 % output noise: the output-error (m, d, k) against the truth, over seeds and plants.

Records from tests/design/design_identify_test.py's generator (``_plant_csv``: scipy
``solve_ivp`` of plant (1) under the exponential chirp of the paper's Appendix C
band, non-uniform 0.5..1.5 ms steps, output noise a fraction of the output's
standard deviation).  For each record: the exit code, the largest relative error of
m, d, k among accepted fits (k = 0 judged against d at the band's bottom), the
IV4 start's error, the errors in standard errors, and the wall time.

Run: ``python benchmarks/identify_plant_oe.py [--seeds 1-6] [--noise 0.05]``.
"""

from __future__ import annotations

import argparse
import io
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from design_identify_test import _plant_csv  # noqa: E402

from cpgdesign.cli.commands.identify import run_identify_plant  # noqa: E402

PLANTS = [((2.0, 5.0, 16.0), "z"), ((2.0, 5.0, 16.0), "zdot"), ((1.18, 25.8, 0.0), "zdot"), ((1.18, 25.8, 0.0), "z")]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1-6", help="first-last")
    ap.add_argument("--noise", type=float, default=0.05)
    args = ap.parse_args(argv)
    a, b = (int(x) for x in args.seeds.split("-"))
    worst, worst_start, zmax, refused = 0.0, 0.0, 0.0, []
    with tempfile.TemporaryDirectory() as tmp:
        for mdk, output in PLANTS:
            for seed in range(a, b + 1):
                csv = _plant_csv(Path(tmp) / "p.csv", *mdk, output, args.noise, seed)
                t0 = time.perf_counter()
                status = int(run_identify_plant(csv, Path(tmp) / "o", log=io.StringIO()))
                wall = time.perf_counter() - t0
                doc = json.loads((Path(tmp) / "o" / "identified.json").read_text())
                truth = dict(zip("mdk", mdk))
                scale = {k: (v if v > 0 else truth["d"] * doc["fit"]["band"][0]) for k, v in truth.items()}
                err = max(abs(doc[k] - v) / scale[k] for k, v in truth.items()) if doc["m"] is not None else None
                st = doc["start"] or {}
                err0 = max(abs(st[k] - v) / scale[k] for k, v in truth.items()) if st else None
                se = (doc["output_error"] or {}).get("stderr") or {}
                z = max(abs(doc[k] - v) / se[k] for k, v in truth.items()) if se else None
                print(f"{mdk} {output} seed {seed}: exit {status}, max rel error {err if err is None else f'{err:.4f}'}"
                      f" (start {err0 if err0 is None else f'{err0:.3f}'}), max |error| / SE "
                      f"{z if z is None else f'{z:.2f}'}, {wall:.1f} s" + ("" if status == 0 else f": {doc['failed']}"))
                if status == 0:
                    worst, zmax = max(worst, err), max(zmax, z)
                    worst_start = max(worst_start, err0)
                else:
                    refused.append((mdk, output, seed))
    print(f"accepted: largest relative error {worst:.4f} (IV4 start {worst_start:.3f}), largest |error| / SE "
          f"{zmax:.2f}; refused: {refused}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
