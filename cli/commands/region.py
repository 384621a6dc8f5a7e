"""``cpgdesign region SPEC`` and ``cpgdesign rio conditions SPEC``.

Each ``run_*`` function takes a validated :class:`~cpgdesign.design.spec.parse.Spec`
and a directory (the CLI passes a stage directory, see :mod:`cpgdesign.cli.staging`),
writes the files of docs/commands.md and returns an :class:`~cpgdesign.cli.status.ExitCode`
(OK verified, NOT_VERIFIED not).  A one-paragraph summary goes to ``log`` (stdout by default).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path
from typing import TextIO

from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.design.analysis.conditions import evaluate_conditions, format_conditions
from cpgdesign.design.analysis.region import stability_region

__all__ = ["run_region", "run_conditions", "write_region_csv"]


def write_region_csv(region, path: Path) -> Path:
    """``region.csv``: columns ``varpi,r,stable`` (stable 0/1), varpi fastest."""
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["varpi", "r", "stable"])
        for varpi, r, st in region.rows():
            w.writerow([repr(varpi), repr(r), st])
    return path


def _write_region_zeta_csv(region, path: Path) -> Path:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["varpi", "r", "zeta", "stable"])
        for varpi, r, zeta, st in region.rows_zeta():
            w.writerow([repr(varpi), repr(r), repr(zeta), st])
    return path


def run_region(spec, out_dir: Path, n: int = 101, log: TextIO | None = None) -> ExitCode:
    """``cpgdesign region SPEC``: region.csv, region.png, region_zeta.csv, region_zeta.png.

    Parameters
    ----------
    spec : Spec
    out_dir : Path
    n : int
        Grid points per axis (n x n grid, at least 50 x 50).
    log : file, optional

    Returns
    -------
    ExitCode
        OK when the spec's own (varpi, r) lies inside the region, NOT_VERIFIED otherwise.
    """
    from cpgdesign.design.figures.common import plot_region, plot_region_zeta

    log = log or sys.stdout
    out_dir = Path(out_dir)
    region = stability_region(spec, n_varpi=n, n_r=n)
    write_region_csv(region, out_dir / "region.csv")
    _write_region_zeta_csv(region, out_dir / "region_zeta.csv")
    plot_region(region, out_dir / "region.png", spec.name)
    plot_region_zeta(region, out_dir / "region_zeta.png", spec.name)
    w, r = region.point
    wn = "undefined" if region.omega_n is None else f"{region.omega_n:.4g}"
    print(f"{spec.name}: omega_n = {wn}, omega_d = {region.omega_d:.4g}; {region.stable.sum()} of "
          f"{region.stable.size} grid points satisfy (16)-(17)", file=log)
    print(f"{spec.name}: operating point varpi = {w:g}, r = {r:.4g} is "
          f"{'inside' if region.point_stable else 'OUTSIDE'} the stability region", file=log)
    return verdict(region.point_stable)


def run_conditions(spec, latex: bool = False, log: TextIO | None = None) -> ExitCode:
    """``cpgdesign rio conditions SPEC``: print the polynomial and Routh conditions.

    Returns
    -------
    ExitCode
        OK when (16), (17) and the Routh conditions at zeta = 0 hold, NOT_VERIFIED otherwise.
    """
    log = log or sys.stdout
    log.write(format_conditions(spec, latex=latex))
    ev = evaluate_conditions(spec)
    return verdict(ev.eq16 and ev.eq17 and ev.routh_ok)
