"""Closed-loop Floquet stability on a (varpi, r, h) grid, next to the (varpi, r) region of (17).

For the spec's plant, human, target and ``mu``, every grid point
``(varpi, r, h)`` is the RIO design ``(varpi, delta = (d - alpha) / r, h)`` with
``g`` from (11a) and the computed ``kappa``; its verdict is the exact
closed-loop Floquet test ``tau < 1 - tol`` of (14).  It is compared with

- the region of Theorem 2 (Routh on (27) at ``zeta = 0``, i.e. (16) and (17)), and
- the averaging verdict at the point's own ``zeta = 1 - mu kappa`` (``Abar`` Hurwitz),

which is the picture of where the averaged theory and the exact periodic
analysis agree.  The points go through the atlas's evaluator
(:func:`~cpgdesign.design.rio.atlas.evaluate_block` at the one ``mu``): the orbit ``x_d`` of (10)
depends on ``(h, mu, varpi)`` only, not on ``r``, and is shared along it; the monodromies are
compiled batches.

Grid sizes: 25 x 25 x 3 (1875 design points) takes a few seconds on two cores.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS
from cpgdesign.design.analysis.region import Region, stability_region
from cpgdesign.design.rio.atlas import AtlasProblem, evaluate_block
from cpgdesign.design.spec.parse import Spec
from cpgdesign.design.analysis.zeta import averaged_values, zeta_scan

__all__ = ["FloquetRegion", "floquet_region", "DEFAULT_H_FACTORS",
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
        Points where no orbit was found, including the ``too_fast`` ones.
    too_fast : int
        Points not computed because their closed loop is faster than the RK4 steps resolve
        (:func:`~cpgdesign.design.rio.sweep.rate_limit`); they are grey like the points without an orbit.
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
    too_fast: int = 0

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
                   tol: float = 1e-9) -> FloquetRegion:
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
    # The atlas's evaluator at this mu: orbits shared along r, monodromies in compiled batches.
    problem = AtlasProblem(m=vals["m"], d=vals["d"], k=vals["k"], alpha=vals["alpha"], beta=vals["beta"],
                           a=spec.target.a, omega=omega, steps=steps)
    block = evaluate_block(problem, varpi, r, h, [mu])
    # (varpi, r, h, 1) -> (h, r, varpi)
    fmax = np.where(block["status"] == 1, block["floquet_max"], np.nan)[..., 0].transpose(2, 1, 0)
    done = (block["status"] == 1)[..., 0].transpose(2, 1, 0)
    zeta = np.where(done, block["zeta"][..., 0].transpose(2, 1, 0), np.nan)
    avg = done & block["averaged_stable"][..., 0].transpose(2, 1, 0)
    region_stable = block["region_stable"][:, :, 0, 0].T
    fast = block["status"] == 3
    failures = int(np.sum(block["status"] != 1))
    shape = fmax.shape
    return FloquetRegion(varpi=varpi, r=r, h=h, mu=mu, floquet_max=fmax,
                         floquet_stable=np.isfinite(fmax) & (fmax < 1 - tol), zeta=zeta.reshape(shape),
                         averaged_stable=avg.reshape(shape), region_stable=region_stable,
                         region=region, tol=tol, failures=failures, too_fast=int(fast.sum()))


