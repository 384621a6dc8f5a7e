"""``cpgdesign rio design|sweep|grid``: write the files, print the summary, pick the exit status."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TextIO

from cpgdesign.cli.status import ExitCode
from cpgdesign.design.rio.grid import FloquetRegion, floquet_region
from cpgdesign.design.spec.parse import Spec

__all__ = ["run_grid", "write_grid_csv"]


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
        print(f"{spec.name}: no orbit at {grid.failures} points (grey)", file=log)
    return ExitCode.OK
