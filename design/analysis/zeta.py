"""Zeta scan: Hurwitz margin of the averaged polynomial (27) as a function of zeta.

Design procedure after Theorem 2: grid zeta, compute ``max Re`` of the roots of
``det(lambda I - A_bar)`` and take the interval around ``zeta = 0`` on which it
is negative; its half-width towards ``zeta < 0`` (the side ``mu > 1`` lands
on, since ``zeta = 1 - mu kappa`` and ``kappa`` is close to 1) is the
``epsilon`` of the thesis, and ``mu`` is then chosen in ``(1, 1 + epsilon)``.

The whole grid is one batched evaluation: the CasADi coefficient Function is
mapped over all zeta values and the roots come from one stacked
``numpy.linalg.eigvals`` call.  The interval ends are refined by bisection on
the Routh conditions.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from cpgdesign.design.analysis.averaging import averaged_model, max_real_root
from cpgdesign.design.analysis.routh import routh_hurwitz
from cpgdesign.design.spec.parse import Spec

__all__ = ["ZetaScan", "zeta_scan", "averaged_values", "hurwitz_at", "max_re_at"]


def averaged_values(spec: Spec, *, delta: float | None = None, varpi: float | None = None) -> dict:
    """The spec's values of :data:`~cpgdesign.design.analysis.averaging.AVERAGED_ARGS` (without zeta).

    Parameters
    ----------
    spec : Spec
        Needs [plant] (1 DOF), [target], [human] and [rio] (for delta, varpi
        unless given).
    delta, varpi : float, optional
        Override the spec's RIO values.
    """
    spec.require("plant", "target", "human")
    spec.require_single_dof("the averaged polynomial (27)")
    if delta is None or varpi is None:
        spec.require("rio")
    return dict(
        delta=spec.rio.delta if delta is None else delta,
        varpi=spec.rio.varpi if varpi is None else varpi,
        omega_d=spec.target.omega,
        m=spec.plant.m,
        d=spec.plant.d,
        k=spec.plant.k,
        alpha=spec.human.alpha,
        beta=spec.human.beta,
    )


def hurwitz_at(values: dict, zeta) -> np.ndarray:
    """Routh verdict (Hurwitz or not) of the averaged polynomial, batched over ``zeta``.

    Parameters
    ----------
    values : dict
        Values of the other averaged-polynomial arguments (scalars or arrays).
    zeta : float or array_like
    """
    model = averaged_model()
    return routh_hurwitz(model.evaluate("routh", zeta=zeta, **values))


def max_re_at(values: dict, zeta) -> np.ndarray:
    """``max Re`` of the roots of the averaged polynomial (27), batched over ``zeta`` (and any array value).

    The continuous margin behind :func:`hurwitz_at`: negative exactly where (27) is
    Hurwitz, so its zero level set is the boundary of the stable region.

    Parameters
    ----------
    values : dict
        Values of the other averaged-polynomial arguments (scalars or arrays).
    zeta : float or array_like

    Returns
    -------
    float or ndarray
    """
    model = averaged_model()
    return max_real_root(model.evaluate("coeffs", zeta=zeta, **values))


@dataclass(frozen=True)
class ZetaScan:
    """Result of :func:`zeta_scan`.

    Attributes
    ----------
    zeta : ndarray
        Grid of zeta values (contains 0).
    values : dict
        The arguments of (27) the scan was made at (:func:`averaged_values`).
    interval : tuple of float or None
        ``(lo, hi)``: the largest interval around 0 on which (27) is Hurwitz,
        ends refined to ``tol``; ``None`` when (27) is not Hurwitz at zeta = 0.
    hurwitz_at_zero : bool
    truncated : tuple of bool
        Whether ``lo`` / ``hi`` is the end of the scanned range rather than a
        stability boundary.
    max_re : ndarray
        ``max Re`` of the roots of (27) at each zeta: computed on first use (only the figures draw
        it; the interval comes from the Routh conditions), 0.2 s of companion-matrix eigenvalues
        for the default 10001 points.
    """

    zeta: np.ndarray
    values: dict
    interval: tuple | None
    hurwitz_at_zero: bool
    truncated: tuple

    @cached_property
    def max_re(self) -> np.ndarray:
        """``max Re`` of the roots of (27) at each :attr:`zeta` (:func:`max_real_root`)."""
        return max_real_root(averaged_model().evaluate("coeffs", zeta=self.zeta, **self.values))

    @property
    def epsilon(self) -> float:
        """Half-width on the ``zeta < 0`` side (``mu`` may be chosen in ``(1, 1 + epsilon)``); 0 if unstable."""
        return 0.0 if self.interval is None else -self.interval[0]


def _refine(values: dict, inside: float, outside: float, tol: float) -> float:
    """Bisection between a Hurwitz zeta and a non-Hurwitz zeta (hand-written, 1-D)."""
    a, b = inside, outside
    while abs(b - a) > tol:
        mid = 0.5 * (a + b)
        if bool(hurwitz_at(values, mid)):
            a = mid
        else:
            b = mid
    return a


def zeta_scan(values: dict, zeta_range: tuple = (-0.25, 0.25), n: int = 10001, tol: float = 1e-10,
              max_range: float = 4.0) -> ZetaScan:
    """Scan ``max Re`` of the roots of (27) over zeta and find the Hurwitz interval.

    Parameters
    ----------
    values : dict
        ``delta, varpi, omega_d, m, d, k, alpha, beta`` (see :func:`averaged_values`).
    zeta_range : tuple of float
        Scanned range; it is widened (doubled, up to ``max_range``) while the
        Hurwitz interval reaches its ends.
    n : int
        Number of grid points (0 is added if missing).
    tol : float
        Tolerance of the interval ends.
    max_range : float
        Largest half-width scanned.

    Returns
    -------
    ZetaScan
    """
    lo_r, hi_r = zeta_range
    if not lo_r < 0 < hi_r:
        raise ValueError("zeta_range must contain 0")
    model = averaged_model()
    while True:
        zeta = np.union1d(np.linspace(lo_r, hi_r, n), [0.0])
        i0 = int(np.flatnonzero(zeta == 0.0)[0])
        if not bool(hurwitz_at(values, 0.0)):
            return ZetaScan(zeta, dict(values), None, False, (False, False))
        stable = routh_hurwitz(model.evaluate("routh", zeta=zeta, **values))
        lo = i0
        while lo > 0 and stable[lo - 1]:
            lo -= 1
        hi = i0
        while hi < zeta.size - 1 and stable[hi + 1]:
            hi += 1
        trunc = (lo == 0, hi == zeta.size - 1)
        widen = [t and abs(r) < max_range for t, r in zip(trunc, (lo_r, hi_r))]
        if not any(widen):
            break
        lo_r = max(2 * lo_r, -max_range) if widen[0] else lo_r
        hi_r = min(2 * hi_r, max_range) if widen[1] else hi_r
    z_lo = zeta[lo] if trunc[0] else _refine(values, zeta[lo], zeta[lo - 1], tol)
    z_hi = zeta[hi] if trunc[1] else _refine(values, zeta[hi], zeta[hi + 1], tol)
    return ZetaScan(zeta, dict(values), (float(z_lo), float(z_hi)), True, trunc)
