"""The error bound of a result computed at successive resolutions (issue 9): :func:`resolution_bound` and
:func:`refined_bound`, which adds levels until the bound holds.

A multiplier computed with a finite resolution is certified only with a bound on its error.  The
results at successive resolutions (RK4 steps doubled, a CVODES tolerance divided by 10, a sampled
loop's plant substeps doubled) give a bound that holds while each further refinement divides the
change by at least ``q_min`` (checked on the last two changes), with a safety factor 2.  Used for the
Floquet tolerances of the RIO (:func:`cpgdesign.design.analysis.floquet.closed_loop_floquet_bound`),
the modes, the AHO and the sampled-data certificate; every public name here is importable from
:mod:`cpgdesign.design.analysis.floquet` as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cpgdesign.design.errors import NumericalError

__all__ = ["RK4_RATIO_RANGE", "SAFETY", "MAX_LEVELS", "ResolutionBound", "resolution_bound", "refined_bound"]

#: Accepted contraction of successive differences of an RK4 result under step doubling:
#: ``q_min = 2^(p-1) = 8`` and ``q_max = 2^(p+1) = 32`` for the order ``p = 4`` (the asymptotic
#: ratio is ``2^p = 16``).
RK4_RATIO_RANGE = (8.0, 32.0)

#: Safety factor of :func:`resolution_bound` (see there: with 2 the bound fails only if the
#: results beyond the finest level move further than all the refinements seen so far did).
SAFETY = 2.0

#: Most levels (resolutions) :func:`refined_bound` computes before it refuses to bound.
MAX_LEVELS = 5


@dataclass(frozen=True)
class ResolutionBound:
    """A bound on the numerical error of a result computed at several resolutions.

    Attributes
    ----------
    value : float
        The result being bounded: the one at the coarsest resolution (``values[0]``).
    bound : float
        ``|value - limit| <= bound`` by the rule of :func:`resolution_bound`; ``inf`` when the
        results do not converge as the rule requires (nothing is certified then).
    regime : str
        ``"asymptotic"`` (the last contraction ratio is in ``ratio_range``), ``"fast"`` (above
        it: the tail is taken from the difference before the last), ``"resolved"`` (every change
        is below ``floor``: the result is resolved to its rounding level) or ``"unresolved"``.
    values : tuple of float
        The results, coarsest first, each level refining the previous one by the same factor.
    ratios : tuple of float
        ``d_k / d_(k+1)`` of the successive differences ``d_k = values[k-1] - values[k]``.
    levels : tuple
        The resolution of each value (steps per period, a tolerance, ...), as the caller names it.
    floor, safety : float
    ratio_range : tuple of float
    signed : bool
        The ratio had to be positive (a fixed-step method's error keeps its sign in the regime).
    """

    value: float
    bound: float
    regime: str
    values: tuple
    ratios: tuple
    levels: tuple = ()
    floor: float = 0.0
    safety: float = SAFETY
    ratio_range: tuple = RK4_RATIO_RANGE
    signed: bool = True

    @property
    def certified(self) -> bool:
        """The bound is finite (the rule's hypothesis was checked)."""
        return math.isfinite(self.bound)

    def record(self, what: str = "") -> dict:
        """The design.json record of the bound (``floquet_tolerance_method``)."""
        lo, hi = self.ratio_range
        return {"rule": (f"{what}bound = max(floor max(1, |v_0|), safety (|v_0 - v_K| + tail)), tail = max(|d_K|, "
                         f"|d_(K-1)|/{hi:g}) / ({lo:g} - 1), valid while each further refinement divides the "
                         f"change by >= {lo:g}; checked: the last ratio d_(K-1)/d_K >= {lo:g}"
                         f"{'' if self.signed else ' in magnitude'} (or every change below the floor)"),
                "regime": self.regime, "levels": list(self.levels), "values": list(self.values),
                "ratios": [float(r) if math.isfinite(r) and self.regime != "resolved" else None for r in self.ratios],
                "safety": self.safety, "floor": self.floor, "ratio_range": list(self.ratio_range),
                "signed": self.signed}


def resolution_bound(values, *, floor: float = 0.0, safety: float = SAFETY,
                     ratio_range: tuple = RK4_RATIO_RANGE, signed: bool = True, levels=()) -> ResolutionBound:
    """Bound the error of ``values[0]`` from the results at two or more successive resolutions.

    ``values[k]`` is the result at the ``k``-th resolution, each refining the previous by the same
    factor (RK4 steps doubled; a CVODES tolerance divided by 10).  With the differences
    ``d_k = values[k-1] - values[k]`` (``k = 1..K``) the error of ``values[0]`` is
    ``(values[0] - values[K]) + (values[K] - limit)``.  If every further refinement divides the
    change by at least ``q_min = ratio_range[0]``, the tail ``|values[K] - limit|`` is at most
    ``|d_K| / (q_min - 1)`` (a geometric series).  The hypothesis is checked where it can be: the
    last observed ratio ``q = d_(K-1) / d_K`` must be at least ``q_min`` (an order-``p`` method in
    its asymptotic regime has ``q -> 2^p``: 16 for RK4 under step doubling).  A ratio above
    ``q_max = ratio_range[1]`` means the last change is smaller than the regime explains (a
    cancellation, or a pre-asymptotic fast decay), so the tail is taken as at least
    ``|d_(K-1)| / q_max / (q_min - 1)``.  Then::

        bound = max(floor, safety * (|values[0] - values[K]| + tail))

    with ``floor`` relative to the result's scale (``floor * max(1, |values[0]|)``: rounding is
    relative).  The safety factor (:data:`SAFETY` = 2) makes the bound fail only if the results beyond the
    finest level move by more than everything seen between the coarsest and the finest, a
    violation of the convergence the ratio check just observed.  When every ``|d_k|`` is at most
    ``floor`` (the rounding level of the result), the changes are noise and the ratio is not
    checked (regime ``"resolved"``).  Otherwise, with ``q < q_min`` (or, when ``signed``, a sign
    change), the bound is ``inf``: the caller refines further (:func:`refined_bound`) or certifies nothing.

    Parameters
    ----------
    values : sequence of float
        At least two results, coarsest first (with two, no ratio can be checked: the bound is
        finite only when the one change is below ``floor``).
    floor : float
        Rounding level of the result (the smallest bound given), relative to ``max(1, |values[0]|)``.
    safety : float
        Factor on the estimate (at least 1).
    ratio_range : tuple of float
        ``(q_min, q_max)``: :data:`RK4_RATIO_RANGE` for RK4 step doubling.
    signed : bool
        Require ``q > 0`` (a fixed-step method in its asymptotic regime); False for a method with
        error control (CVODES), whose error has no fixed sign: ``|q|`` is checked.
    levels : sequence, optional
        The resolutions, recorded in the result.

    Returns
    -------
    ResolutionBound
    """
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        raise ValueError("resolution_bound: need the results at two resolutions at least")
    if safety < 1:
        raise ValueError("resolution_bound: safety must be at least 1")
    q_min, q_max = (float(r) for r in ratio_range)
    if not 1 < q_min <= q_max:
        raise ValueError("resolution_bound: need 1 < ratio_range[0] <= ratio_range[1]")
    with np.errstate(divide="ignore", invalid="ignore"):
        d = v[:-1] - v[1:]
        ratios = tuple(float(r) for r in d[:-1] / d[1:])
    common = dict(value=float(v[0]), values=tuple(float(x) for x in v), ratios=ratios, levels=tuple(levels),
                  floor=float(floor), safety=float(safety), ratio_range=(q_min, q_max), signed=bool(signed))
    if not np.all(np.isfinite(v)):
        return ResolutionBound(bound=math.inf, regime="unresolved", **common)
    spread = abs(float(v[0] - v[-1]))
    floor = float(floor) * max(1.0, abs(float(v[0])))
    if np.all(np.abs(d) <= floor):
        tail = float(np.abs(d[-1])) / (q_min - 1)
        return ResolutionBound(bound=max(floor, safety * (spread + tail)), regime="resolved", **common)
    q = ratios[-1] if ratios else math.nan
    if d[-1] == 0 and d.size > 1 and d[-2] != 0:
        q = math.inf
    if not signed:
        q = abs(q)
    if not q >= q_min:  # NaN (two levels), a sign change or a slow contraction
        return ResolutionBound(bound=math.inf, regime="unresolved", **common)
    tail = max(abs(float(d[-1])), abs(float(d[-2])) / q_max) / (q_min - 1)
    regime = "asymptotic" if q <= q_max else "fast"
    return ResolutionBound(bound=max(floor, safety * (spread + tail)), regime=regime, **common)


def refined_bound(evaluate: Callable[[int], float], first: float, *, min_levels: int = 3,
                  max_levels: int = MAX_LEVELS, **kwargs) -> ResolutionBound:
    """:func:`resolution_bound` with levels added until the bound is finite (or ``max_levels``).

    Parameters
    ----------
    evaluate : callable
        ``evaluate(k)`` is the result at level ``k >= 1`` (for example ``2^k`` times the steps);
        an exception of type :class:`~cpgdesign.design.errors.NumericalError` counts as
        ``inf`` (not bounded).
    first : float
        The result at level 0 (the one bounded).
    min_levels, max_levels : int
        Levels (including level 0) computed at least and at most.
    **kwargs
        Passed to :func:`resolution_bound` (``floor``, ``safety``, ``ratio_range``, ``levels``:
        a callable ``level(k)`` naming level ``k`` here).

    Returns
    -------
    ResolutionBound
        Of the first level count from ``min_levels`` on whose bound is finite, else of
        ``max_levels``.
    """
    name = kwargs.pop("levels", None)
    values = [float(first)]
    while True:
        k = len(values)
        try:
            values.append(float(evaluate(k)))
        except NumericalError:
            values.append(math.inf)
        labels = [name(i) for i in range(len(values))] if callable(name) else ()
        if len(values) < min_levels:
            continue
        b = resolution_bound(values, levels=labels, **kwargs)
        if b.certified or len(values) >= max_levels or not math.isfinite(values[-1]):
            return b
