"""Stability region on the (varpi, r) plane (paper Fig. 3, thesis Fig. 2.3) and its zeta slices.

``r := (d - alpha) / delta`` (17), so a point ``(varpi, r)`` is the RIO design
``(varpi, delta = (d - alpha) / r)`` for the spec's plant and human.  The
verdict at each point is the Routh criterion on the CasADi-derived averaged
polynomial (27): at ``zeta = 0`` this is condition (17) together with (16)
(Theorem 2; the tests check the equivalence against the closed form), and at
other zeta it shows how the region shrinks as ``mu kappa`` moves away from 1.

The grid is log-spaced on both axes and spans both asymptotes of each axis
(``varpi = omega_n, omega_d``; ``r = 1, (omega_d / omega_n)^2``) by a decade on
either side; an ``omega_n`` further than :data:`AXIS_SPAN` from ``omega_d`` is drawn at
that distance.  Every grid is evaluated in one batched call.

The boundary of the zeta = 0 region is drawn from its closed form,
:func:`boundary_17`: the curve ``r = (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2)``
on which (17) holds with equality (the other two sides, ``varpi = omega_d`` where
the ratio is 0 and ``varpi = omega_n`` where it is infinite, are asymptotes).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.spec.parse import Spec
from cpgdesign.design.analysis.zeta import averaged_values, hurwitz_at, max_re_at

__all__ = ["Region", "stability_region", "DEFAULT_ZETAS", "AXIS_SPAN", "operating_point", "ratio_17", "boundary_17"]

#: The varpi axis spans omega_n only within this factor of omega_d (and the r axis its square).
AXIS_SPAN = 1e3

#: zeta slices drawn by default (zeta = 1 - mu kappa; mu > 1 puts designs at zeta < 0).
DEFAULT_ZETAS = (-0.2, -0.1, -0.05, -0.02, 0.0, 0.02, 0.05, 0.1, 0.2)


@dataclass(frozen=True)
class Region:
    """A (varpi, r) stability grid.

    Attributes
    ----------
    varpi, r : ndarray, shape (n_varpi,), (n_r,)
        Log-spaced axes.
    stable : ndarray of bool, shape (n_r, n_varpi)
        Routh verdict of (27) at zeta = 0 (row index is r).
    zetas : ndarray, shape (n_z,)
        zeta slices.
    stable_zeta : ndarray of bool, shape (n_z, n_r, n_varpi)
    omega_n : float or None
        ``sqrt(k_beta)``; None when ``k_beta <= 0`` (16 fails).
    omega_d : float
    point : tuple of float
        The spec's own ``(varpi, r)``.
    point_stable : bool
        Routh verdict at the spec's own point, zeta = 0.
    human_ok : bool
        Condition (16).
    max_re_zeta : ndarray, shape (n_z, n_r, n_varpi), or None
        ``max Re`` of the roots of (27) at each point of each slice (:func:`max_re_at`): the
        continuous margin whose zero level is the Hurwitz boundary (``region_zeta.png``
        contours it instead of the 0/1 verdict); None when not computed.
    """

    varpi: np.ndarray
    r: np.ndarray
    stable: np.ndarray
    zetas: np.ndarray
    stable_zeta: np.ndarray
    omega_n: float | None
    omega_d: float
    point: tuple
    point_stable: bool
    human_ok: bool
    max_re_zeta: np.ndarray | None = None

    def rows(self):
        """Yield ``(varpi, r, stable)`` for every grid point (varpi fastest)."""
        for i, r in enumerate(self.r):
            for j, w in enumerate(self.varpi):
                yield float(w), float(r), int(self.stable[i, j])

    def rows_zeta(self):
        """Yield ``(varpi, r, zeta, stable)`` for every point of the zeta slices."""
        for k, z in enumerate(self.zetas):
            for i, r in enumerate(self.r):
                for j, w in enumerate(self.varpi):
                    yield float(w), float(r), float(z), int(self.stable_zeta[k, i, j])


def operating_point(spec: Spec) -> tuple:
    """The spec's ``(varpi, r)`` with ``r = (d - alpha) / delta``."""
    spec.require("plant", "target", "human", "rio")
    return spec.rio.varpi, (spec.plant.d - spec.human.alpha) / spec.rio.delta


def _axis(marks: list, n: int, decades: float = 1.0) -> np.ndarray:
    lo = math.log10(min(marks)) - decades
    hi = math.log10(max(marks)) + decades
    return np.logspace(lo, hi, n)


def stability_region(spec: Spec, n_varpi: int = 61, n_r: int = 61, zetas=DEFAULT_ZETAS) -> Region:
    """Grid the (varpi, r) plane for the spec's plant, human and target.

    Parameters
    ----------
    spec : Spec
        Needs [plant] (1 DOF), [target], [human], [rio].
    n_varpi, n_r : int
        Grid size (region.csv has at least 2500 points in all, docs/commands.md).
    zetas : sequence of float
        zeta slices of the averaged polynomial.

    Returns
    -------
    Region
    """
    if n_varpi * n_r < 2500:
        raise SpecError(f"region grid: {n_varpi} x {n_r} is below the 2500 points region.csv promises (docs/commands.md)")
    vals = averaged_values(spec)
    m, d, k = vals["m"], vals["d"], vals["k"]
    alpha, beta = vals["alpha"], vals["beta"]
    omega_d = vals["omega_d"]
    d_alpha = d - alpha
    k_beta = (k - beta) / m
    human_ok = d_alpha > 0 and k_beta > 0
    omega_n = math.sqrt(k_beta) if k_beta > 0 else None
    # The axes span omega_n, but not beyond AXIS_SPAN omega_d: a barely positive k - beta (an
    # identified beta of -1e-15) would otherwise stretch them over hundreds of decades.
    w_n = None if omega_n is None else min(max(omega_n, omega_d / AXIS_SPAN), omega_d * AXIS_SPAN)
    w_marks = [omega_d] + ([w_n] if w_n else [])
    r_marks = [1.0] + ([(omega_d / w_n) ** 2] if w_n else [])
    varpi = _axis(w_marks, n_varpi)
    r = _axis(r_marks, n_r)
    W, R = np.meshgrid(varpi, r)
    # delta = (d - alpha) / r; when d <= alpha no positive delta gives this r: use |d - alpha|
    # so the grid is still evaluated (every point fails (16) anyway).
    scale = d_alpha if d_alpha != 0 else 1.0
    delta = np.abs(scale) / R.ravel()
    zetas = np.asarray(zetas, dtype=float)
    if not np.any(zetas == 0.0):
        zetas = np.union1d(zetas, [0.0])
    nz = zetas.size
    base = {key: val for key, val in vals.items() if key not in ("delta", "varpi")}
    grid_values = dict(base, delta=np.tile(delta, nz), varpi=np.tile(W.ravel(), nz))
    flat = hurwitz_at(grid_values, np.repeat(zetas, W.size))
    stable_zeta = flat.reshape(nz, n_r, n_varpi)
    max_re = None
    if nz > 1:  # the zeta slices' margin (region_zeta.png): the zeta = 0 boundary has a closed form
        max_re = np.asarray(max_re_at(grid_values, np.repeat(zetas, W.size)), dtype=float).reshape(nz, n_r, n_varpi)
    stable = stable_zeta[int(np.flatnonzero(zetas == 0.0)[0])]
    point = operating_point(spec)
    point_stable = bool(hurwitz_at(vals, 0.0))
    return Region(varpi=varpi, r=r, stable=stable, zetas=zetas, stable_zeta=stable_zeta,
                  omega_n=omega_n, omega_d=omega_d, point=point, point_stable=point_stable,
                  human_ok=human_ok, max_re_zeta=max_re)


def ratio_17(varpi, omega_d: float, omega_n: float) -> np.ndarray:
    """The ratio of (17), ``(omega_d^2 - varpi^2) / (omega_n^2 - varpi^2)``, elementwise.

    (17) holds at ``(varpi, r)`` when ``0 < ratio_17(varpi) < r``.

    Parameters
    ----------
    varpi : array_like
        RIO intrinsic frequencies.
    omega_d, omega_n : float
        Target frequency and ``sqrt(k_beta)``.

    Returns
    -------
    ndarray
        The ratio (``inf`` or ``nan`` at ``varpi = omega_n``).
    """
    w2 = np.asarray(varpi, dtype=float) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        return (omega_d**2 - w2) / (omega_n**2 - w2)


def boundary_17(region: Region, n: int = 2001) -> list:
    """The curve on which (17) holds with equality, ``r = ratio_17(varpi)``, over the region's axes.

    The ratio is positive for ``varpi`` below ``min(omega_n, omega_d)`` and above
    ``max(omega_n, omega_d)``, and monotone on each of these two branches; the
    stable set lies above both (``r > ratio``).  Each branch is sampled on the
    union of a log grid of ``varpi`` (through :func:`ratio_17`) and a log grid of
    ``r`` mapped back by the inverse ``varpi^2 = (omega_d^2 - r omega_n^2)/(1 - r)``,
    so that both its flat and its steep parts are resolved and it ends on the
    edges of the plot.  For ``omega_n = omega_d`` the ratio is 1 everywhere.

    Parameters
    ----------
    region : Region
        Gives the axis ranges, ``omega_n``, ``omega_d`` and (16).
    n : int
        Points of each of the two log grids.

    Returns
    -------
    list of tuple of ndarray
        ``(varpi, r)`` per branch inside the plot, ``varpi`` increasing; empty when
        (16) fails (no stable point).
    """
    if not region.human_ok or region.omega_n is None:
        return []
    wd, wn = region.omega_d, region.omega_n
    w_lo, w_hi = float(region.varpi[0]), float(region.varpi[-1])
    r_lo, r_hi = float(region.r[0]), float(region.r[-1])
    w_grid = np.geomspace(w_lo, w_hi, n)
    if math.isclose(wn, wd, rel_tol=1e-12):
        return [(w_grid, np.ones_like(w_grid))] if r_lo <= 1.0 <= r_hi else []
    r_grid = np.geomspace(r_lo, r_hi, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        w_of_r = np.sqrt((wd**2 - r_grid * wn**2) / (1.0 - r_grid))
    candidates = np.concatenate([w_grid, w_of_r[np.isfinite(w_of_r)]])
    candidates = candidates[(candidates >= w_lo) & (candidates <= w_hi)]
    tol = 1e-9
    branches = []
    for a, b in ((0.0, min(wn, wd)), (max(wn, wd), math.inf)):
        w = np.unique(candidates[(candidates > a) & (candidates < b)])
        r = ratio_17(w, wd, wn)
        keep = (r >= r_lo * (1 - tol)) & (r <= r_hi * (1 + tol))
        if np.count_nonzero(keep) >= 2:
            branches.append((w[keep], r[keep]))
    return branches
