"""``cpgdesign rio design|sweep|grid``: write the files, print the summary, pick the exit status."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Mapping, TextIO

import numpy as np

from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.design.analysis.zeta import averaged_values, zeta_scan
from cpgdesign.design.errors import SpecError
from cpgdesign.design.rio.design import (CONDITIONS, DesignOptions, RIODesign, design_rio,
                                         format_report, pick_mu)
from cpgdesign.design.rio.grid import FloquetRegion, floquet_region
from cpgdesign.design.rio.modal.procedure import design_multi
from cpgdesign.design.rio.sweep import SWEEP_COLUMNS, RIOSweep, sweep_from_spec
from cpgdesign.design.spec.parse import Spec

__all__ = ["run_design", "run_design_multi", "run_sweep", "run_grid", "write_sweep_csv", "write_grid_csv"]


def write_grid_csv(grid: FloquetRegion, path: Path) -> Path:
    """``floquet_region.csv``: ``varpi,r,h,zeta,floquet_max,floquet_stable,averaged_stable,region_stable``."""
    # float(...) first: the repr of a numpy 2 scalar is "np.float64(0.1)", not a number.
    with open(path, "w") as fh:
        fh.write("varpi,r,h,zeta,floquet_max,floquet_stable,averaged_stable,region_stable\n")
        for i, hv in enumerate(grid.h):
            for j, rv in enumerate(grid.r):
                for k, wv in enumerate(grid.varpi):
                    reals = (wv, rv, hv, grid.zeta[i, j, k], grid.floquet_max[i, j, k])
                    flags = (grid.floquet_stable[i, j, k], grid.averaged_stable[i, j, k], grid.region_stable[j, k])
                    fh.write(",".join([repr(float(v)) for v in reals] + [str(int(f)) for f in flags]) + "\n")
    return Path(path)


def run_grid(spec: Spec, out_dir, h=None, n: int = 25, log: TextIO | None = None) -> ExitCode:
    """``cpgdesign rio grid SPEC [--h H1,H2,...] [--n N]``: floquet_region.csv and .png.

    Returns
    -------
    ExitCode
        OK: the grid is a picture, not a certificate (a failed orbit is a grey point, not an error).
    """
    from cpgdesign.design.figures.rio import plot_floquet_region

    log = log or sys.stdout
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    grid = floquet_region(spec, h, n_varpi=n, n_r=n)
    write_grid_csv(grid, out / "floquet_region.csv")
    plot_floquet_region(grid, out / "floquet_region.png", spec.name)
    region_frac, zeta_frac = grid.agreement_fraction(), grid.agreement_fraction(True)
    for i, hv in enumerate(grid.h):
        print(f"{spec.name}: h = {hv:g}: {int(grid.floquet_stable[i].sum())} of {grid.floquet_stable[i].size} "
              f"points Floquet stable; agreement with (17): {100 * region_frac[i]:.1f}%, "
              f"with averaging at the point's zeta: {100 * zeta_frac[i]:.1f}%", file=log)
    if grid.failures:
        missing, fast = grid.failures - grid.too_fast, grid.too_fast
        parts = ([f"no orbit found at {missing} points"] if missing else []) + (
            [f"{fast} points skipped: closed loop too fast for the RK4 steps"] if fast else [])
        print(f"{spec.name}: grey: " + "; ".join(parts), file=log)
    return ExitCode.OK


def write_sweep_csv(sweep: RIOSweep, path: Path) -> Path:
    """``sweep.csv``: the columns of docs/commands.md (:data:`~cpgdesign.design.rio.sweep.SWEEP_COLUMNS`), ``nan`` where no orbit."""
    cols = sweep.columns()
    with open(path, "w") as fh:
        fh.write(",".join(SWEEP_COLUMNS) + "\n")
        for i in range(sweep.h.size):
            fh.write(",".join(repr(float(cols[c][i])) for c in SWEEP_COLUMNS) + "\n")
    return Path(path)


def _summary(des: RIODesign, log: TextIO) -> None:
    s = des.spec
    if des.choice is not None:
        ch = des.choice
        print(f"{s.name}: chosen delta = {ch['delta']:.6g}, varpi = {ch['varpi']:.6g} (binding: {ch['binding']}; "
              f"floquet_margin {ch['floquet_margin']:g}; {'forced-stable' if ch['forced_stable'] else 'forced-unstable'}"
              f"; search {ch['timings']['search']:.1f} s)", file=log)
    print(f"{s.name}: mu = {des.mu:g} ({des.choices['mu']['source']}), h = {des.h:g} "
          f"({des.choices['h']['source']}), g = {des.g:.6g}, kappa = {des.orbit.kappa:.6g}, "
          f"zeta = {des.orbit.zeta:.4g}, epsilon = {des.epsilon:.4g}", file=log)
    print(f"{s.name}: floquet_max = {des.floquet.floquet_max:.6g} (tol {des.floquet_tol:.2g}), "
          f"forced_floquet_max = {des.orbit.forced_floquet_max:.6g}", file=log)
    for c in CONDITIONS + (("robust",) if "robust" in des.conditions else ()):
        print(f"{s.name}: {c}: {'ok' if des.conditions[c] else 'FAILED'}", file=log)
    if des.robust is not None:
        rd = des.robust
        ch = rd["chosen"]
        print(f"{s.name}: robust design: " + ("certified over the whole [uncertainty] set" if rd["certified"]
                                              else "NOT certified over the [uncertainty] set")
              + ("" if ch is None else f"; chosen delta = {ch['delta']:.6g}, varpi = {ch['varpi']:g}"), file=log)
    if des.verified:
        print(f"{s.name}: verified", file=log)
    else:
        print(f"{s.name}: NOT verified: failed {', '.join(des.failed)}", file=log)
        for c, hint in (des.hints or {}).items():
            print(f"{s.name}: {c}: what would pass: {hint['what_would_pass']}", file=sys.stderr)


def run_design(spec: Spec, out_dir, log: TextIO | None = None, options: DesignOptions | None = None) -> ExitCode:
    """``cpgdesign rio design SPEC``: design.json, report.md, zeta_scan.png, floquet.png, orbit.png.

    With ``[uncertainty]`` the robust design (:func:`cpgdesign.design.rio.robust_design.robust_design`)
    chooses ``delta`` and ``varpi`` and adds robust_design.png and, for a box, robust.json,
    robust.csv and robust.png of the chosen design's certificate.

    Returns
    -------
    ExitCode
        OK verified, NOT_VERIFIED not (the failing conditions are printed to ``log``, stdout by default).
    """
    from cpgdesign.flow import write_design_figures

    log = log or sys.stdout
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rd = None
    if spec.uncertainty is not None:
        from cpgdesign.design.rio.robust_design import robust_design

        rd = robust_design(spec, options, progress=lambda text: print(f"cpgdesign: rio design: {text}",
                                                                      file=sys.stderr))
        des = rd.design
        spec = des.spec
    else:
        des = design_rio(spec, options, progress=lambda text: print(f"cpgdesign: rio design: choice: {text}",
                                                                    file=sys.stderr))
        spec = des.spec
    des.document().write(out / "design.json")
    (out / "report.md").write_text(format_report(des))
    write_design_figures("rio", des, spec, out, robust=rd)
    if rd is not None and rd.certificate is not None:
        from cpgdesign.cli.commands.robust import write_robust

        write_robust(rd.certificate, spec.name, out)
    _summary(des, log)
    return verdict(des.verified)


def run_sweep(spec: Spec, h_range: tuple, out_dir, log: TextIO | None = None,
              options: DesignOptions | None = None) -> ExitCode:
    """``cpgdesign rio sweep SPEC --h START:STOP:N``: sweep.csv and sweep.png.

    ``mu`` is the spec's, else picked as in :func:`design_rio` (:func:`pick_mu`).

    Returns
    -------
    ExitCode
        OK when some point of the sweep has ``floquet_max < 1``, NOT_VERIFIED when none has.
    """
    from cpgdesign.design.figures.rio import plot_h_sweep

    options = options or DesignOptions()
    log = log or sys.stdout
    start, stop, n = h_range
    h = np.linspace(float(start), float(stop), int(n))
    if np.any(h == 0):
        raise SpecError("--h: the grid contains h = 0, where g of (11a) is singular")
    spec.require("plant", "target", "human", "rio", hint="rio sweep")
    spec.require_single_dof("rio sweep")
    scan = zeta_scan(averaged_values(spec))
    if spec.rio.mu is None:
        mu, why = pick_mu(scan.epsilon, options)
        print(f"{spec.name}: [rio].mu not given; {why}", file=log)
        spec = dataclasses.replace(spec, rio=dataclasses.replace(spec.rio, mu=mu))
    sweep = sweep_from_spec(spec, h, steps=options.steps, processes=0)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_sweep_csv(sweep, out / "sweep.csv")
    plot_h_sweep(sweep, out / "sweep.png", spec.name, interval=scan.interval)
    stable = np.isfinite(sweep.floquet_max) & (sweep.floquet_max < 1)
    print(f"{spec.name}: {int(stable.sum())} of {h.size} points with floquet_max < 1"
          + (f"; no orbit at {len(sweep.failures)} points" if sweep.failures else ""), file=log)
    if stable.any():
        i = int(np.nanargmin(sweep.floquet_max))
        print(f"{spec.name}: smallest floquet_max = {sweep.floquet_max[i]:.6g} at h = {sweep.h[i]:g}", file=log)
    return verdict(stable.any())


def run_design_multi(spec, out_dir, per_mode: Mapping | None = None, log: TextIO | None = None,
                     options: DesignOptions | None = None) -> ExitCode:
    """``cpgdesign rio design SPEC`` for an n-DOF plant: design.json, floquet.png, zeta_scan.png, orbit.png, power.png.

    Returns
    -------
    ExitCode
        OK verified, NOT_VERIFIED not (the log line names the failed conditions).
    """
    log = log or sys.stdout
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    des = design_multi(spec, per_mode, options=options)
    des.document().write(out / "design.json")
    from cpgdesign.flow import write_design_figures

    write_design_figures("rio_modal", des, spec, out)
    for m in des.modes:
        print(f"{spec.name}: mode {m.index}: omega_n = {m.omega_n:.4g}, a = {m.a:.4g}, (2.27) ratio = {m.ratio:.4g} "
              f"< r = {m.r:.4g}: {m.conditions['eq17']}; mu = {m.mu:g}, h = {m.h:.4g}, kappa = {m.kappa:.6f}, "
              f"g = {m.g:.6g}, tau = {m.floquet.floquet_max:.4f}", file=log)
    if des.full is not None:
        print(f"{spec.name}: full {des.n}-DOF closed loop: max |multiplier| = {des.full.floquet_max:.4f}, "
              f"distance to the union of the modes' = {des.multiplier_defect:.2e}", file=log)
    if des.power is not None:
        p = des.power
        print(f"{spec.name}: mean human power {p.mean_open:.4g} without assistance, "
              f"{p.mean_open - p.mean_rio:.4g} with the RIO (linear limit {p.mean_open - p.mean_linear:.4g})"
              + ("; OVER-COMPENSATION: the robot does net work on the person's hand (lower delta)"
                 if p.over_compensation else ""), file=log)
    print(f"{spec.name}: {'verified' if des.verified else 'NOT verified: ' + ', '.join(des.failed())}", file=log)
    return verdict(des.verified)
