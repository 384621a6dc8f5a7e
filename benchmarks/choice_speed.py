"""How long the toolkit takes to choose delta and varpi for a new 1-DOF load (issue 19 target: < 30 s on 2 cores).

For issue 19's first-time user (m = 0.5, d = 8, k = 20, 0.3 sin 2t, alpha = 1, beta = -2) and a few random loads:

* the choice (:func:`cpgdesign.design.rio.choose.choose_rio`): the batched search, then the ordinary design of
  the best candidates with the switch-on check; its chosen delta against the simple reference design of the
  issue (delta = 0.9 (d - alpha) at the first varpi / omega_d in 5, 10, 20, 30 that verifies);
* the plain alternative, in the same run: the ordinary design procedure (``design_rio``, what ``rio design``
  runs for given values) at each point of the same (delta, varpi) scan, timed on a sample of points and
  scaled to the scan's size.

Run: ``.venv/bin/python benchmarks/choice_speed.py [N_RANDOM]``.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from cpgdesign.design.rio.choose import FRACTIONS, VARPI_RATIOS, choose_rio
from cpgdesign.design.rio.design import design_rio
from cpgdesign.design.spec.parse import parse_spec

FIRST_TIME = dict(name="first_time", plant=dict(m=0.5, d=8.0, k=20.0), target=dict(amplitude=0.3, omega=2.0),
                  human=dict(alpha=1.0, beta=-2.0))


def _spec(data, **rio):
    return parse_spec(dict(data, **({"rio": rio} if rio else {})), source="benchmark")


def reference(data):
    p, hu, tg = data["plant"], data["human"], data["target"]
    delta = 0.9 * (p["d"] - hu["alpha"])
    for r in (5.0, 10.0, 20.0, 30.0):
        try:
            des = design_rio(_spec(data, delta=delta, varpi=r * tg["omega"]), limits=False)
        except Exception:
            continue
        if des.verified:
            return delta, r * tg["omega"]
    return None, None


def random_load(rng, i):
    m = float(np.exp(rng.uniform(np.log(0.2), np.log(5))))
    d = float(np.exp(rng.uniform(np.log(1), np.log(30))))
    k = float(rng.choice([0.0, float(np.exp(rng.uniform(np.log(0.5), np.log(50))))]))
    return dict(name=f"random{i}", plant=dict(m=m, d=d, k=k),
                target=dict(amplitude=float(rng.uniform(0.1, 0.8)), omega=float(np.exp(rng.uniform(np.log(0.5),
                                                                                                    np.log(5))))),
                human=dict(alpha=float(rng.uniform(0, 0.3) * d), beta=float(-rng.uniform(0, 3))))


def main(n_random: int = 3) -> None:
    rng = np.random.default_rng(2026)
    loads = [FIRST_TIME] + [random_load(rng, i) for i in range(n_random)]
    print(f"{'load':>11} {'choice s':>9} {'search s':>9} {'delta':>8} {'varpi':>8} {'ref delta':>9} {'ratio':>6} "
          f"{'plain s (est.)':>15}")
    for data in loads:
        tic = time.perf_counter()
        ch = choose_rio(_spec(data))
        t_choice = time.perf_counter() - tic
        ref_delta, ref_varpi = reference(data)
        # the plain alternative: design_rio at every point of the same scan, timed on 3 points
        w = data["target"]["omega"]
        sample = [(f * ch.delta, r * w) for f, r in ((0.5, 10.0), (0.9, 20.0), (0.7, 5.0))]
        tic = time.perf_counter()
        for dl, vp in sample:
            try:
                design_rio(_spec(data, delta=dl, varpi=vp), limits=False)
            except Exception:
                pass
        per_point = (time.perf_counter() - tic) / len(sample)
        n_points = len(VARPI_RATIOS) * (len(FRACTIONS) + 1)
        ratio = "-" if ref_delta is None else f"{ch.delta / ref_delta:.3g}"
        print(f"{data['name']:>11} {t_choice:9.1f} {ch.timings['search']:9.1f} {ch.delta:8.4g} {ch.varpi:8.4g} "
              f"{'-' if ref_delta is None else format(ref_delta, '.4g'):>9} {ratio:>6} "
              f"{per_point * n_points:15.0f}", flush=True)


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3)
