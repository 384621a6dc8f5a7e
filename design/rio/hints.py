"""What would pass: for each failed condition of a 1-DOF RIO design, the values that meet it.

* (16) ``d - alpha > 0`` and ``k - beta > 0``: the largest ``alpha`` (``d``) and ``beta`` (``k``) of the person;
* (17) ``0 < ratio_17(varpi) < r = (d - alpha) / delta``: at the spec's ``delta`` the ``varpi`` ranges where
  it holds (closed form on a fine log grid), and at the spec's ``varpi`` the largest ``delta``,
  ``(d - alpha) / ratio_17(varpi)`` (none when the ratio is <= 0: ``varpi`` between ``omega_d`` and ``omega_n``);
* Routh of (27) at the orbit's ``zeta``: the Hurwitz interval the orbit's ``zeta`` must lie in;
* Floquet: how much the multiplier misses ``1 - floquet_margin`` by.

Each hint also suggests leaving the value out of ``[rio]`` so the toolkit chooses it
(:mod:`cpgdesign.design.rio.choose`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["failure_hints", "varpi_ranges_17"]


def varpi_ranges_17(omega_d: float, omega_n: float, r: float, n: int = 20001) -> list:
    """The ``varpi`` intervals where (17) holds at ``r``: ``[[lo, hi], ...]`` (None: unbounded on that side)."""
    from cpgdesign.design.analysis.region import ratio_17

    v = omega_d * np.geomspace(1e-3, 1e3, n)
    ratio = ratio_17(v, omega_d, omega_n)
    ok = np.isfinite(ratio) & (ratio > 0) & (ratio < r)
    out, start = [], None
    for i, flag in enumerate(ok):
        if flag and start is None:
            start = i
        if (not flag or i == n - 1) and start is not None:
            end = i if flag else i - 1
            out.append([None if start == 0 else float(v[start]), None if end == n - 1 else float(v[end])])
            start = None
    return out


def _ranges_text(ranges: list) -> str:
    if not ranges:
        return "no varpi"
    def one(lo, hi):
        if lo is None:
            return "varpi < " + f"{hi:.4g}" if hi is not None else "every varpi"
        return f"varpi > {lo:.4g}" if hi is None else f"{lo:.4g} < varpi < {hi:.4g}"

    return " or ".join(one(lo, hi) for lo, hi in ranges)


def failure_hints(spec, ev, floquet_max: float, tol: float, margin: float, steps: int) -> dict:
    """Per failed condition of ``ev`` (and the Floquet result), a record of what would pass.

    Parameters
    ----------
    spec : Spec
    ev : Evaluation
        :func:`~cpgdesign.design.analysis.conditions.evaluate_conditions` of the spec.
    floquet_max, tol, margin : float
    steps : int
        RK4 steps per period (unused by the closed forms; kept for the speed bound's hint).

    Returns
    -------
    dict
        ``{condition: {"what_would_pass": text, ...values}}`` for the conditions that fail.
    """
    out = {}
    m, d, k = spec.plant.m, spec.plant.d, spec.plant.k
    alpha, beta = spec.human.alpha, spec.human.beta
    delta, varpi, omega = float(spec.rio.delta), float(spec.rio.varpi), float(spec.target.omega)
    if not ev.eq16:
        out["eq16"] = {"largest_alpha": float(d), "largest_beta": float(k),
                       "what_would_pass": f"(16) needs d - alpha > 0 and k - beta > 0: a person with alpha < {d:.4g} "
                                          f"and beta < {k:.4g} (given alpha = {alpha:g}, beta = {beta:g}); no RIO "
                                          "parameter can change it"}
    elif not ev.eq17:
        omega_n = float(ev.omega_n)
        ranges = varpi_ranges_17(omega, omega_n, ev.r)
        ratio = ev.ratio
        largest = (d - alpha) / ratio if ratio is not None and ratio > 0 else None
        text = (f"(17) at delta = {delta:g} holds for {_ranges_text(ranges)}; at varpi = {varpi:g} "
                + (f"it holds for delta < {largest:.4g}" if largest is not None else
                   f"no delta meets it (its ratio {ratio:.4g} is <= 0: varpi lies between omega_d = {omega:.4g} "
                   f"and omega_n = {omega_n:.4g})" if ratio is not None else "no delta meets it")
                + "; or leave delta and varpi out of [rio] and the toolkit chooses them")
        out["eq17"] = {"varpi_ranges": ranges, "largest_delta": largest, "what_would_pass": text}
    if ev.eq16 and ev.eq17 and not ev.routh_ok:
        out["routh"] = {"what_would_pass": "(27) not Hurwitz at zeta = 0 although (16) and (17) hold: report this"}
    if not floquet_max + tol < 1 - margin:
        miss = floquet_max + tol - (1 - margin)
        out["floquet"] = {"floquet_max": float(floquet_max), "limit": 1 - margin, "missing": float(miss),
                          "what_would_pass": f"floquet_max + tol = {floquet_max + tol:.4g} must be below 1 - "
                                             f"floquet_margin = {1 - margin:.4g} (missing {miss:.3g}): a smaller "
                                             "delta, another varpi, or leave them out of [rio] for the toolkit to "
                                             "choose"}
    return out
