"""The averaged Routh conditions (28) of a designed RIO loop over a box of humans and loads, the half of
``rio robust`` that is a proof.

The first column of the Routh array of the averaged polynomial (27), derived by CasADi and translated
to SymPy, is evaluated in interval arithmetic (``mpmath.iv``) over the box with branch and bound
(:func:`routh_interval_proof`); the same column on a grid of points, batched, gives a counterexample
first (:func:`_routh_grid_counterexample`).  :func:`cpgdesign.design.rio.robust.robust_check` uses both;
its notes say when each applies.  The public names here are importable from
:mod:`cpgdesign.design.rio.robust` as well.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["ROUTH_MAX_BOXES", "routh_interval_proof"]

#: Most sub-boxes of the interval Routh proof.
ROUTH_MAX_BOXES = 4000


@lru_cache(maxsize=1)
def _routh_lambdas():
    """The factored Routh entries of (27) as mpmath functions of ``(zeta, varpi, d_alpha, k_beta, chi)``."""
    import mpmath
    import sympy as sp

    from cpgdesign.design.analysis.conditions import symbolic_conditions

    sc = symbolic_conditions()
    names = ("zeta", "varpi", "d_alpha", "k_beta", "chi")
    args = [sc.symbols[n] for n in names]
    return names, [sp.lambdify(args, e, modules=[mpmath]) for col in sc.routh for e in col]


def _abbreviations(v: dict, iv):
    """``d_alpha = (d - alpha)/m``, ``k_beta = (k - beta)/m``, ``chi = delta (varpi^2 - omega_d^2)/m`` (intervals)."""
    m = v["m"]
    return {"zeta": v["zeta"], "varpi": v["varpi"], "d_alpha": (v["d"] - v["alpha"]) / m,
            "k_beta": (v["k"] - v["beta"]) / m, "chi": v["delta"] * (v["varpi"] ** 2 - v["omega_d"] ** 2) / m}


def routh_interval_proof(fixed: dict, box: dict, max_boxes: int = ROUTH_MAX_BOXES) -> dict:
    """Branch and bound over ``box`` of the averaged Routh first column (module notes).

    The polynomial (27) is Hurwitz iff each of its factors is
    (:func:`cpgdesign.design.analysis.conditions.symbolic_conditions`: a quadratic in
    ``zeta, varpi`` and a quartic in ``d_alpha, k_beta, chi`` as well), so the entries of the
    factors' Routh columns are evaluated, on interval enclosures of the abbreviations over
    each sub-box: sound (every attainable value is inside), and tighter than the raw entries.
    A sub-box is split along the side whose two halves have the largest worst lower bound
    (``m`` enters all three abbreviations, so splitting it is often what tightens them).

    Parameters
    ----------
    fixed : dict of str to float
        ``zeta, delta, varpi, omega_d`` and the unboxed ones of ``m, d, k, alpha, beta``.
    box : dict of str to (float, float)
        Boxed arguments among ``m, d, k, alpha, beta``.
    max_boxes : int

    Returns
    -------
    dict
        ``proved`` (bool: every sub-box Hurwitz), ``counterexample`` (the centre of a sub-box
        where an entry is <= 0 throughout, or None), ``boxes`` (sub-boxes examined),
        ``undecided`` (sub-boxes left when the budget ran out).
    """
    from mpmath import iv

    names, fns = _routh_lambdas()
    iv.dps = 30
    base = {k: iv.mpf(float(v)) for k, v in fixed.items()}

    def bounds(b):
        vals = dict(base)
        vals.update({k: iv.mpf([lo, hi]) for k, (lo, hi) in b.items()})
        try:
            ab = _abbreviations(vals, iv)
            res = [iv.mpf(f(*[ab[n] for n in names])) for f in fns]
            return [float(r.a) for r in res], [float(r.b) for r in res]
        except (ZeroDivisionError, ValueError, TypeError):
            return [-math.inf], [math.inf]

    def halves(b, k):
        lo, hi = b[k]
        mid = 0.5 * (lo + hi)
        return {**b, k: (lo, mid)}, {**b, k: (mid, hi)}

    queue = [dict(box)]
    examined = 0
    while queue:
        b = queue.pop()
        examined += 1
        los, his = bounds(b)
        if all(lo > 0 for lo in los):
            continue
        if any(hi <= 0 for hi in his):
            point = {k: 0.5 * (v[0] + v[1]) for k, v in b.items()}
            return {"proved": False, "counterexample": point, "boxes": examined, "undecided": len(queue)}
        if examined + len(queue) >= max_boxes:
            return {"proved": False, "counterexample": None, "boxes": examined, "undecided": len(queue) + 1}
        # split where it helps most: the side whose halves have the largest worst lower bound
        best, best_score = None, -math.inf
        for k in b:
            score = min(min(bounds(h)[0]) for h in halves(b, k))
            if score > best_score:
                best, best_score = k, score
        queue += list(halves(b, best))
    return {"proved": True, "counterexample": None, "boxes": examined, "undecided": 0}



def _routh_grid_counterexample(doc, names, pts, base, zeta):
    """The averaged Routh column at the grid points (batched): a failing point is a counterexample.

    ``zeta`` is one value, or one per point (``omega`` boxed: each point's orbit's); ``omega_d`` is the
    points' when boxed, else the design's.
    """
    from cpgdesign.design.analysis.averaging import averaged_model

    vals = {k: (pts[:, names.index(k)] if k in names else base[k]) for k in ("m", "d", "k", "alpha", "beta", "omega")}
    omega = vals.pop("omega")
    r = averaged_model().evaluate("routh", zeta=zeta, delta=doc.params.delta, varpi=doc.params.varpi,
                                  omega_d=omega, **vals)
    bad = np.nonzero(~np.all(r.reshape(7, -1) > 0, axis=0))[0]
    if bad.size == 0:
        return None
    return {"proved": False, "counterexample": {k: float(pts[bad[0], i]) for i, k in enumerate(names)}, "boxes": 0,
            "undecided": None}
