"""Closed-loop Floquet stability on a (varpi, r, h) grid, next to the (varpi, r) region of (17).

For the spec's plant, human, target and ``mu``, every grid point
``(varpi, r, h)`` is the RIO design ``(varpi, delta = (d - alpha) / r, h)`` with
``g`` from (11a) and the computed ``kappa``; its verdict is the exact
closed-loop Floquet test ``tau < 1 - tol`` of (14).  It is compared with

- the region of Theorem 2 (Routh on (27) at ``zeta = 0``, i.e. (16) and (17)), and
- the averaging verdict at the point's own ``zeta = 1 - mu kappa`` (``Abar`` Hurwitz),

which is the picture of where the averaged theory and the exact periodic
analysis agree.  The points are one batched
:func:`~cpgdesign.design.rio.sweep.rio_sweep` call split over the machine's
cores (progress bar on a terminal).  The orbit ``x_d`` of (10) depends on
``(h, mu, varpi)`` only, not on ``r``.

Grid sizes: 25 x 25 x 3 (1875 design points) takes a few seconds on two cores.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS
from cpgdesign.design.analysis.region import Region, stability_region
from cpgdesign.design.rio.sweep import rio_sweep
from cpgdesign.design.spec.parse import Spec
from cpgdesign.design.analysis.zeta import averaged_values, hurwitz_at, zeta_scan

__all__ = ["FloquetRegion", "floquet_region", "plot_floquet_region", "write_grid_csv", "run_grid", "DEFAULT_H_FACTORS",
           "AGREEMENT_CLASSES"]

#: ``h`` values of the grid when none are given: the spec's ``h`` times these (or 0.1 times them).
DEFAULT_H_FACTORS = (0.25, 1.0, 4.0)

#: Codes of :attr:`FloquetRegion.agreement`: (17)-region verdict / Floquet verdict.
AGREEMENT_CLASSES = {0: "both unstable", 1: "both stable", 2: "(17) stable, Floquet unstable",
                     3: "(17) unstable, Floquet stable", -1: "no orbit found"}


@dataclass
class FloquetRegion:
    """Result of :func:`floquet_region`.

    Attributes
    ----------
    varpi, r, h : ndarray
        Grid axes (``varpi`` and ``r`` log-spaced over the span of the (17) region plot).
    mu : float
    floquet_max : ndarray, shape (n_h, n_r, n_varpi)
        Closed-loop ``tau`` (NaN where no orbit was found).
    floquet_stable : ndarray of bool, same shape
        ``floquet_max < 1 - tol``.
    zeta : ndarray, same shape
        ``1 - mu kappa`` at each point.
    averaged_stable : ndarray of bool, same shape
        Averaging verdict at the point's own zeta (``Abar`` Hurwitz).
    region_stable : ndarray of bool, shape (n_r, n_varpi)
        Theorem 2's region: Routh on (27) at zeta = 0 ((16) and (17)).
    region : Region
        The (17) region on the finer grid of :func:`~cpgdesign.design.analysis.region.stability_region` (for the boundary).
    tol : float
        Tolerance of the Floquet verdict.
    failures : int
        Points where no orbit was found.
    """

    varpi: np.ndarray
    r: np.ndarray
    h: np.ndarray
    mu: float
    floquet_max: np.ndarray
    floquet_stable: np.ndarray
    zeta: np.ndarray
    averaged_stable: np.ndarray
    region_stable: np.ndarray
    region: Region
    tol: float
    failures: int

    @property
    def agreement(self) -> np.ndarray:
        """Class of each point (see :data:`AGREEMENT_CLASSES`), shape (n_h, n_r, n_varpi)."""
        reg = np.broadcast_to(self.region_stable, self.floquet_stable.shape)
        code = np.where(reg, np.where(self.floquet_stable, 1, 2), np.where(self.floquet_stable, 3, 0))
        return np.where(np.isfinite(self.floquet_max), code, -1)

    def agreement_fraction(self, averaged_at_zeta: bool = False) -> np.ndarray:
        """Fraction of the found points per ``h`` on which the averaged verdict equals Floquet's.

        Parameters
        ----------
        averaged_at_zeta : bool
            Compare with averaging at the point's own zeta instead of Theorem 2's region (zeta = 0).
        """
        avg = self.averaged_stable if averaged_at_zeta else np.broadcast_to(self.region_stable,
                                                                            self.floquet_stable.shape)
        found = np.isfinite(self.floquet_max)
        same = (avg == self.floquet_stable) & found
        return same.sum(axis=(1, 2)) / np.maximum(found.sum(axis=(1, 2)), 1)


def _grid_mu(spec: Spec) -> float:
    if spec.rio.mu is not None:
        return spec.rio.mu
    from cpgdesign.design.rio.design import pick_mu

    return pick_mu(zeta_scan(averaged_values(spec)).epsilon)[0]


def floquet_region(spec: Spec, h=None, *, n_varpi: int = 25, n_r: int = 25, steps: int = DEFAULT_STEPS,
                   processes: int = 0, progress: bool | None = None, tol: float = 1e-9) -> FloquetRegion:
    """Closed-loop Floquet stability on a (varpi, r, h) grid for the spec's plant, human and target.

    Parameters
    ----------
    spec : Spec
        Needs [plant] (1 DOF), [target], [human], [rio]; ``mu`` is the spec's or
        picked as in :func:`~cpgdesign.design.rio.design.pick_mu`.
    h : sequence of float, optional
        ``h`` slices (default: the spec's ``h`` (or 0.1) times :data:`DEFAULT_H_FACTORS`).
    n_varpi, n_r : int
        Grid points per axis (at least 3).
    steps : int
        RK4 steps per period.
    processes : int
        Worker processes (0: all cores).
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    tol : float
        Floquet verdict ``tau < 1 - tol``.

    Returns
    -------
    FloquetRegion
    """
    spec.require("plant", "target", "human", "rio", hint="rio grid")
    spec.require_single_dof("rio grid")
    if n_varpi < 3 or n_r < 3:
        raise SpecError(f"rio grid: need at least 3 x 3 points (got {n_varpi} x {n_r})")
    if h is None:
        base = spec.rio.h if spec.rio.h is not None else 0.1
        h = [base * f for f in DEFAULT_H_FACTORS]
    h = np.atleast_1d(np.asarray(h, dtype=float))
    if h.size == 0 or np.any(h == 0) or not np.all(np.isfinite(h)):
        raise SpecError("--h: the grid values must be finite and nonzero")
    mu = _grid_mu(spec)
    region = stability_region(spec, n_varpi=50, n_r=50, zetas=(0.0,))
    varpi = np.geomspace(region.varpi[0], region.varpi[-1], n_varpi)
    r = np.geomspace(region.r[0], region.r[-1], n_r)
    omega = spec.target.omega
    # g of (11a) is singular at varpi = omega_d: nudge grid points that land on it.
    close = np.isclose(varpi, omega, rtol=1e-9, atol=0.0)
    varpi[close] *= 1 + 1e-6
    vals = averaged_values(spec)
    d_alpha = vals["d"] - vals["alpha"]
    scale = abs(d_alpha) if d_alpha != 0 else 1.0
    H, R, W = np.meshgrid(h, r, varpi, indexing="ij")
    sweep = rio_sweep(H.ravel(), mu=mu, varpi=W.ravel(), a=spec.target.a, omega=omega, m=vals["m"], d=vals["d"],
                      k=vals["k"], alpha=vals["alpha"], beta=vals["beta"], delta=scale / R.ravel(), steps=steps,
                      processes=processes, progress=progress)
    shape = H.shape
    fmax = sweep.floquet_max.reshape(shape)
    base = {key: val for key, val in vals.items() if key not in ("delta", "varpi")}
    Wr, Rr = np.meshgrid(varpi, r)
    region_stable = hurwitz_at(dict(base, delta=scale / Rr.ravel(), varpi=Wr.ravel()), 0.0).reshape(Rr.shape)
    return FloquetRegion(varpi=varpi, r=r, h=h, mu=mu, floquet_max=fmax,
                         floquet_stable=np.isfinite(fmax) & (fmax < 1 - tol), zeta=sweep.zeta.reshape(shape),
                         averaged_stable=sweep.averaged_hurwitz.reshape(shape), region_stable=region_stable,
                         region=region, tol=tol, failures=len(sweep.failures))


_COLORS = {-1: "#bdbdbd", 0: "#f7f7f7", 1: "#9ecae1", 2: "#de2d26", 3: "#31a354"}


def plot_floquet_region(grid: FloquetRegion, path: Path, title: str = "") -> Path:
    """``floquet_region.png``: the (17) region, then one panel per ``h`` coloured by agreement.

    Each ``h`` panel colours a point by (17)-region verdict and Floquet verdict
    (:data:`AGREEMENT_CLASSES`) and overlays the closed-form (17) boundary; the spec's
    ``(varpi, r)`` is marked everywhere.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    from cpgdesign.design.figures.common import draw_boundary_17, region_axes

    n = grid.h.size + 1
    ncol = min(n, 4)
    nrow = -(-n // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(3.6 * ncol, 3.4 * nrow + 0.6), dpi=110, squeeze=False)
    axes = axes.ravel()
    reg = grid.region
    Wf, Rf = np.meshgrid(reg.varpi, reg.r)
    codes = sorted(_COLORS)
    cmap = ListedColormap([_COLORS[c] for c in codes])
    norm = BoundaryNorm(np.arange(codes[0] - 0.5, codes[-1] + 1.0), cmap.N)
    agreement = grid.agreement

    def frame(ax):
        draw_boundary_17(ax, reg, color="#08519c", lw=1.3)
        region_axes(ax, reg)
        w, r = reg.point
        ax.plot([w], [r], marker="*", ms=11, mec="k", mfc="gold", ls="none", zorder=5)
        ax.set_xlabel(r"$\varpi$", fontsize=9)
        ax.set_ylabel(r"$r = (d-\alpha)/\delta$", fontsize=9)

    ax = axes[0]
    ax.contourf(Wf, Rf, reg.stable.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    frame(ax)
    ax.set_title("Theorem 2: (16)-(17) region", fontsize=9)
    frac = grid.agreement_fraction()
    for i, hv in enumerate(grid.h):
        ax = axes[i + 1]
        ax.pcolormesh(grid.varpi, grid.r, agreement[i], cmap=cmap, norm=norm, shading="nearest")
        frame(ax)
        ax.set_title(f"Floquet, h = {hv:g}: agree {100 * frac[i]:.0f}%", fontsize=9)
    for ax in axes[n:]:
        ax.set_visible(False)
    handles = [Patch(color=_COLORS[c], label=AGREEMENT_CLASSES[c]) for c in (1, 0, 2, 3, -1)]
    fig.legend(handles=handles, loc="lower center", ncol=5, fontsize=8, frameon=False)
    fig.suptitle(f"{title}: closed-loop Floquet stability vs the averaged region (17), mu = {grid.mu:g}".strip(": "),
                 fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.96))
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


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


def run_grid(spec: Spec, out_dir, h=None, n: int = 25, log: TextIO | None = None) -> int:
    """Suggested ``cpgdesign rio grid SPEC [--h H1,H2,...] [--n N]``: floquet_region.csv and .png.

    Returns
    -------
    int
        0: the grid is a picture, not a certificate (a failed orbit is a grey point, not an error).
    """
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
    return 0
