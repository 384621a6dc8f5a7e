"""Random new loads through the whole job: the choice, codegen, and every scenario the toolkit ships for a 1-DOF RIO.

"Verified" means every shipped scenario passes for the design, on any load a user could bring.  This
sweep draws 1-DOF loads (plant, target, human; no ``[rio]``), lets ``choose_rio`` design each, generates
the double C at the default 1 ms, and runs ``verify`` on the host for every scenario of the registry
(``nominal``, ``thesis_table_2_1``, ``paper_fig2``, ``physical_load``, ``switch_on``, ``rig``: the seeds'
experiments carried to the design's world, design/models/worlds.py).  It prints one line per load: the
drawn values, the chosen ``delta / (d - alpha)``, the sampled loop's predicted tracking error, and per
scenario ``ok`` or the first failed check, with the seconds each stage took.  The last line counts the
loads with every scenario passed, next to the count with only ``nominal`` and ``switch_on`` passed
(what issue 19 asked of a chosen design).

A load the choice refuses (exit 3: no RIO meets the conditions, named) is counted apart: the theory's
limits, not a verification failure.

Run: ``.venv/bin/python benchmarks/carried_scenarios.py [--loads N] [--seed S]`` (about a minute a load on
2 cores; the tests run the load that first failed, tests/verification/verification_worlds_test.py).
"""

from __future__ import annotations

import argparse
import random
import tempfile
import time
from pathlib import Path

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.design.errors import NoDesignError
from cpgdesign.design.rio.choose import choose_rio
from cpgdesign.design.spec.parse import parse_spec
from cpgdesign.verification.run import verify
from cpgdesign.verification.scenarios import scenario_names

#: The drawn ranges: the tests' random loads (tests/design/design_rio_choose_test.py) with a wider amplitude.
RANGES = dict(m=(0.2, 5.0), d=(1.0, 30.0), a=(0.05, 0.8), w=(0.5, 4.0), af=(0.0, 0.3), beta=(-3.0, -0.1))
STIFFNESS = (0.0, 2.0, 20.0)


def draw(rng: random.Random) -> dict:
    """One load: ``m, d, k, a, w`` (rad/s), ``alpha = af d``, ``beta``."""
    v = {k: rng.uniform(*r) for k, r in RANGES.items()}
    v["k"] = rng.choice(STIFFNESS)
    return v


def run_load(v: dict, root: Path) -> dict:
    """The job on one load: the chosen design, then every scenario's verdict and time."""
    data = dict(name="sweep", plant=dict(m=v["m"], d=v["d"], k=v["k"]), target=dict(amplitude=v["a"], omega=v["w"]),
                human=dict(alpha=v["af"] * v["d"], beta=v["beta"]))
    t0 = time.perf_counter()
    try:
        ch = choose_rio(parse_spec(data, source="sweep"))
    except NoDesignError as exc:
        return {"refused": str(exc).splitlines()[0][:120]}
    des = ch.design
    out = {"choose_s": time.perf_counter() - t0, "delta_ratio": ch.delta / (v["d"] - v["af"] * v["d"]),
           "tracking": (des.sampled_tracking or {}).get("tracking_error"), "scenarios": {}}
    try:
        generate(des.document(), root / "double", CodegenSettings(real="double"))
    except Exception as exc:  # noqa: BLE001 - a refusal is the sweep's finding
        out["codegen"] = str(exc)[:160]
        return out
    for name in scenario_names("rio"):
        t1 = time.perf_counter()
        r = verify(root / "double", scenario=name, build_dir=root / "build", with_without=False).document.to_dict()
        out["scenarios"][name] = ("ok" if r["pass"] else (r["failed"] or ["fail"])[0][:100],
                                  time.perf_counter() - t1)
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loads", type=int, default=6)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    rng = random.Random(args.seed)
    every = basic = refused = 0
    for i in range(args.loads):
        v = draw(rng)
        with tempfile.TemporaryDirectory() as tmp:
            res = run_load(v, Path(tmp))
        head = ", ".join(f"{k} {v[k]:.3g}" for k in ("m", "d", "k", "a", "w", "af", "beta"))
        if "refused" in res:
            refused += 1
            print(f"load {i}: {head}: refused: {res['refused']}", flush=True)
            continue
        sc = res["scenarios"]
        every += bool(sc) and all(s[0] == "ok" for s in sc.values())
        basic += bool(sc) and all(sc.get(n, ("x",))[0] == "ok" for n in ("nominal", "switch_on"))
        verdicts = "; ".join(f"{n} {s[0]} ({s[1]:.0f} s)" for n, s in sc.items()) or res.get("codegen", "")
        print(f"load {i}: {head}: delta/(d-alpha) {res['delta_ratio']:.3f}, tracking {res['tracking']:.2g}, "
              f"choice {res['choose_s']:.0f} s: {verdicts}", flush=True)
    designed = args.loads - refused
    print(f"every scenario passed: {every} of {designed} designed loads; nominal and switch_on passed: {basic} of "
          f"{designed}; refused by the choice: {refused}")


if __name__ == "__main__":
    main()
