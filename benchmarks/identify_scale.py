"""``identify human`` at scale: the blocked route vs the old dense route, time and peak memory, in one run.

The recording is the one of tests/design/design_identify_test.py made denser: plant (1)
with m = 2, d = 10, k = 0 driven by the paper's Table I mixed model (18) along
z_d of (22) for 50 s, at non-uniform steps of 0.5..1.5 x 50 s / n, with
measurement noise sigma_z = 1e-3 rad and sigma_v = 0.05 N m (scipy solve_ivp; the
generator of tests/design/design_identify_test.py).
The derivative window is 1/20 of z_d's period, so it grows with n (9001 samples
at n = 1e6).

- blocked route (today's code): :func:`~cpgdesign.design.identify.human.load_human_data`
  (derivatives by :func:`~cpgdesign.design.identify.human.sliding_poly_derivatives`)
  and :func:`~cpgdesign.design.identify.human.identify_human` (the three fits from
  the chunked normal equations), with ``--fix k_hat=0`` and, with ``--plant``, the
  three validation simulations;
- dense route (the code before): the same CSV reader and sinusoid fit, derivatives
  by :func:`~cpgdesign.design.identify.signals.local_poly_derivatives` (n x window
  arrays), the n x 5 regressor matrix, the QP on its Gram matrix and the standard
  errors from the SVD of the n-row matrix.  Run only up to ``--dense-max`` rows,
  under an address-space limit (``--dense-gb``), so that a size it cannot handle
  is reported as a MemoryError instead of taking the machine.

Each route and size runs in its own process; its peak RSS is that process's
``resource.getrusage(RUSAGE_SELF).ru_maxrss`` (interpreter and imports included).
Prints, per size, the wall time of each stage, the total wall and CPU time (CPU
time is the steadier figure on a shared machine), the peak RSS and the largest
relative difference between the two routes' parameters.

Run: ``python benchmarks/identify_scale.py [--sizes 1e4,1e5,1e6] [--dense-max 1e5] [--plant]``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from design_identify_test import PLANT, TRUE, write_human_csv  # noqa: E402  (the tests' synthetic human)

FIX = {"k_hat": 0.0}


def write_recording(path: Path, n: int, seed: int = 2020) -> Path:
    """The Table I recording with n samples over 50 s (module notes; as in tests/design/design_identify_scale_test.py)."""
    rng = np.random.default_rng(seed)
    h = 50.0 / n
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5 * h, 1.5 * h, n - 1)])
    return write_human_csv(path, t, rng)


# --------------------------------------------------------------------------- the two routes (child processes)


def _timed(stages: dict, key: str, fn):
    """``fn`` adding its wall time to ``stages[key]``."""
    def wrapper(*args, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kw)
        finally:
            stages[key] = stages.get(key, 0.0) + time.perf_counter() - t0
    return wrapper


def _blocked(csv: Path, plant: bool) -> tuple[dict, dict]:
    from cpgdesign.design.identify import human
    from cpgdesign.design.identify.human import identify_human, load_human_data

    stages = {}
    # the stages of load_human_data, timed where it calls them
    for key, name in (("read", "read_csv"), ("sine fit", "fit_sinusoid"), ("derivatives", "sliding_poly_derivatives")):
        setattr(human, name, _timed(stages, key, getattr(human, name)))
    t0 = time.perf_counter()
    data = load_human_data(csv)
    stages["load"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    ident = identify_human(data, fix=FIX, plant=PLANT if plant else None)
    stages["identify" + (" (with 3 simulations)" if plant else "")] = time.perf_counter() - t0
    return stages, {name: f.values() for name, f in ident.fits.items()}


def _dense_fit(A, b, names, fix):
    """The least squares as it was: the n-row scaled matrix, the QP on its Gram matrix, SVD for the errors."""
    from cpgdesign.design.identify.lsq import _constraints, _solve_qp

    norms = np.linalg.norm(A, axis=0)
    S = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    As = A * S
    fix = {k: v for k, v in fix.items() if k in names}
    y, _, _ = _solve_qp(As.T @ As, -(As.T @ b), *_constraints(names, S, fix, {}, {}, []))
    x = y * S
    for k, v in fix.items():
        x[names.index(k)] = v
    free = [j for j, k in enumerate(names) if k not in fix]
    np.linalg.svd(As[:, free], full_matrices=False)          # condition number and standard errors
    r = b - A @ x
    float(r @ r)
    return {k: float(v) for k, v in zip(names, x)}


def _dense(csv: Path, plant: bool) -> tuple[dict, dict]:
    from cpgdesign.design.identify.human import (HUMAN_PARAMS, MODEL_PARAMS, SINE_RTOL, HumanData, _half_window,
                                                 simulate_plant)
    from cpgdesign.design.identify.signals import fit_sinusoid, local_poly_derivatives, read_csv

    stages = {}
    t0 = time.perf_counter()
    c = read_csv(csv, ("t", "z", "z_d", "v"))
    stages["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    t, z, z_d = c["t"], c["z"], c["z_d"]
    sine = fit_sinusoid(t, z_d)
    stages["sine fit"] = time.perf_counter() - t0
    assert sine is not None and sine.rel_residual < SINE_RTOL
    t0 = time.perf_counter()
    half = _half_window(t, None, 2 * np.pi / sine.omega, 3)
    zdot, _ = local_poly_derivatives(t, z, half, 3)
    stages[f"derivatives (window {2 * half + 1})"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    d1, d2 = sine(t, 1), sine(t, 2)
    A = np.column_stack([d2, d1, z_d, zdot - d1, z - z_d])
    fits = {name: _dense_fit(A[:, [HUMAN_PARAMS.index(p) for p in params]], c["v"], params, FIX)
            for name, params in MODEL_PARAMS.items()}
    stages["fits"] = time.perf_counter() - t0
    if plant:
        t0 = time.perf_counter()
        data = HumanData(t=t, z=z, zdot=zdot, z_d=z_d, zdot_d=d1, zddot_d=d2, v=c["v"], source=str(csv),
                         columns={}, sine=sine)
        for vals in fits.values():
            simulate_plant(data, PLANT, [vals.get(k, 0.0) for k in HUMAN_PARAMS])
        stages["3 simulations"] = time.perf_counter() - t0
    return stages, fits


def _child(route: str, csv: Path, plant: bool, dense_gb: float) -> None:
    if route == "dense" and dense_gb > 0:
        lim = int(dense_gb * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (lim, lim))
    use = resource.getrusage(resource.RUSAGE_SELF)
    t0, cpu0 = time.perf_counter(), use.ru_utime + use.ru_stime
    try:
        stages, fits = (_blocked if route == "blocked" else _dense)(csv, plant)
        err = None
    except MemoryError as exc:
        stages, fits, err = {}, {}, f"MemoryError: {exc}"
    total = time.perf_counter() - t0
    use = resource.getrusage(resource.RUSAGE_SELF)
    cpu = use.ru_utime + use.ru_stime - cpu0
    print(json.dumps({"stages": stages, "fits": fits, "total": total, "cpu": cpu, "rss_mb": use.ru_maxrss / 1024,
                      "error": err}))                                        # ru_maxrss in kB on Linux


# --------------------------------------------------------------------------- driver


def _run(route: str, csv: Path, plant: bool, dense_gb: float) -> dict:
    cmd = [sys.executable, __file__, "--child", route, str(csv), "--dense-gb", str(dense_gb)]
    if plant:
        cmd.append("--plant")
    out = subprocess.run(cmd, capture_output=True, text=True)
    if out.returncode != 0:
        return {"error": f"exit {out.returncode}: {out.stderr.strip().splitlines()[-1:]}"}
    return json.loads(out.stdout.strip().splitlines()[-1])


def _max_rel_diff(a: dict, b: dict) -> float:
    worst = 0.0
    for name, vals in a.items():
        for k, v in vals.items():
            w = b[name][k]
            worst = max(worst, abs(v - w) / max(abs(w), 1e-300) if w != 0 else abs(v))
    return worst


def _default_dense_gb() -> float:
    try:
        with open("/proc/meminfo") as fh:
            avail = next(int(line.split()[1]) for line in fh if line.startswith("MemAvailable:"))
        return round(0.85 * avail / 2**20, 1)
    except (OSError, StopIteration, ValueError):
        return 8.0


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1e4,1e5,1e6", help="comma-separated numbers of rows")
    ap.add_argument("--dense-max", type=float, default=1e5, help="largest size for the dense route")
    ap.add_argument("--dense-gb", type=float, default=_default_dense_gb(),
                    help="address-space limit of the dense route [GiB] (default 85 %% of the available memory)")
    ap.add_argument("--plant", action="store_true", help="also run the three validation simulations")
    ap.add_argument("--child", nargs=2, metavar=("ROUTE", "CSV"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        _child(args.child[0], Path(args.child[1]), args.plant, args.dense_gb)
        return
    sizes = [int(float(s)) for s in args.sizes.split(",")]
    print(f"identify human (--fix k_hat=0{', --plant m=2,d=10,k=0' if args.plant else ''}); "
          f"{os.cpu_count()} cores; each route in its own process (total: after the imports); "
          f"dense route limited to {args.dense_gb:g} GiB of address space")
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            t0 = time.perf_counter()
            csv = write_recording(Path(tmp) / f"human_{n}.csv", n)
            print(f"\nn = {n:.0e} rows ({csv.stat().st_size / 2**20:.0f} MB CSV, written in "
                  f"{time.perf_counter() - t0:.1f} s)")
            res = {"blocked": _run("blocked", csv, args.plant, args.dense_gb)}
            if n <= args.dense_max:
                res["dense"] = _run("dense", csv, args.plant, args.dense_gb)
            for route, r in res.items():
                if r.get("error"):
                    print(f"  {route:8s} failed: {r['error']}")
                    continue
                st = ", ".join(f"{k} {v:.2f} s" for k, v in r["stages"].items())
                print(f"  {route:8s} {r['total']:7.2f} s (CPU {r['cpu']:6.2f} s)  peak RSS {r['rss_mb']:6.0f} MB   ({st})")
            if n > args.dense_max:
                w = 2 * max(round(0.5 * (9.0 / 20) / (50.0 / n)), 10) + 1       # the window rule, period 9 s
                print(f"  dense    not run (n > --dense-max {args.dense_max:.0e}; its n x {w} index array "
                      f"alone would be {n * w * 8 / 2**30:.0f} GiB)")
            elif not res["dense"].get("error") and not res["blocked"].get("error"):
                print(f"  largest relative difference of the parameters: "
                      f"{_max_rel_diff(res['blocked']['fits'], res['dense']['fits']):.2e}")
            fb = res["blocked"].get("fits", {}).get("mixed")
            if fb:
                print("  mixed model: " + ", ".join(f"{k} = {v:.5g}" for k, v in fb.items())
                      + "  (Table I: " + ", ".join(f"{k} = {v:g}" for k, v in TRUE.items()) + ")")


if __name__ == "__main__":
    main()
