"""Re-certification of a 1-DOF RIO design (``controller = "rio"``, Theorem 2): :func:`certify`.

(16) and (17) (:func:`~cpgdesign.design.analysis.conditions.evaluate_conditions`),
the Hurwitz interval of (27) (:func:`~cpgdesign.design.analysis.zeta.zeta_scan`), the
orbit ``x_d`` of (10) at the document's ``mu, h``
(:func:`~cpgdesign.design.analysis.orbit.rio_orbit`, same RK4 steps), Routh at its
``zeta``, the closed-loop multipliers of (14) **with the document's** ``g`` (the gain
the C is generated with; :func:`~cpgdesign.design.analysis.floquet.closed_loop_floquet`)
and the bound on their error (:func:`~cpgdesign.design.rio.design.floquet_bound`, with the
document's ``g``): the Floquet condition is ``floquet_max + tol < 1``, and ``floquet_tolerance``
(and, when recorded, ``floquet_tolerance_method``: its values per level and its regime) must
be the recomputed ones.
``params.g`` must be (11a) with the recomputed ``kappa``.  The checks of one such point
(:func:`rio_point`) are also those of each mode of a modal RIO (:mod:`.rio_modal`).
"""

from __future__ import annotations

from cpgdesign.design.errors import NumericalError

from .base import Certificate, Recorder, claim, default_steps, tolerance_checks

__all__ = ["certify", "rio_point"]


def rio_point(rec: Recorder, *, m, d, k, alpha, beta, a, omega, delta, varpi, mu, h, g, steps, recorded) -> dict:
    """(16), (17), the zeta interval, the orbit, Routh at its zeta, the multipliers with gain ``g``.

    ``recorded`` holds the document's values of this point (``conditions``, ``kappa``,
    ``zeta``, ``zeta_interval``, ``floquet_max``, ``forced_floquet_max``,
    ``floquet_tolerance``); returns the recomputed orbit and multipliers (``orbit``,
    ``floquet``, or None each when the orbit was not found).
    """
    from cpgdesign.design.analysis.conditions import condition_16, condition_17
    from cpgdesign.design.analysis.floquet import closed_loop_floquet
    from cpgdesign.design.analysis.orbit import rio_orbit
    from cpgdesign.design.analysis.zeta import hurwitz_at, zeta_scan
    from cpgdesign.design.rio.design import floquet_bound

    conds = recorded["conditions"]
    values = dict(delta=delta, varpi=varpi, omega_d=omega, m=m, d=d, k=k, alpha=alpha, beta=beta)
    with rec.timed("conditions"):
        d_alpha, k_beta = (d - alpha) / m, (k - beta) / m
        eq16 = condition_16(d_alpha, k_beta)
        eq17 = condition_17(omega, k_beta, varpi, (d - alpha) / delta)
        scan = zeta_scan(values)
    rec.condition("eq16", eq16, conds.get("eq16"), f"d_alpha = {d_alpha:.6g}, k_beta = {k_beta:.6g}")
    rec.condition("eq17", eq17, conds.get("eq17"), f"(17) with varpi = {varpi:.6g}, omega_d = {omega:.6g}")
    interval = None if scan.interval is None else [float(v) for v in scan.interval]
    if "zeta_interval" in recorded:
        rec.value("zeta_interval", recorded["zeta_interval"], interval)
    orbit = fl = None
    try:
        with rec.timed("orbit"):
            orbit = rio_orbit(h, mu, varpi, a, omega, steps=steps)
    except (NumericalError, ValueError) as exc:
        why = str(exc).splitlines()[0]
        rec.condition("orbit", False, True, f"no periodic x_d of (10) at mu = {mu:g}, h = {h:g}: {why}")
        rec.condition("routh", False, conds.get("routh"), "no orbit, no zeta")
        rec.condition("floquet", False, conds.get("floquet"), "no orbit")
        return {"orbit": None, "floquet": None}
    routh = bool(hurwitz_at(values, orbit.zeta))
    where = "none" if interval is None else f"({interval[0]:.4g}, {interval[1]:.4g})"
    rec.condition("routh", routh, conds.get("routh"),
                  f"(27) at zeta = 1 - mu kappa = {orbit.zeta:.6g} with mu = {mu:.6g}; Hurwitz interval {where}")
    rec.value("params.g", g, orbit.gain(delta), "(11a) with the recomputed kappa gives")
    rec.value("kappa", recorded["kappa"], orbit.kappa)
    rec.value("zeta", recorded["zeta"], orbit.zeta)
    if "forced_floquet_max" in recorded:
        rec.value("forced_floquet_max", recorded["forced_floquet_max"], orbit.forced_floquet_max)
    loop = (m, d, k, alpha, beta)
    with rec.timed("floquet"):
        fl = closed_loop_floquet(orbit, *loop, g=g, averaged_hurwitz=routh)
    with rec.timed("floquet_tolerance"):
        bound = floquet_bound(orbit, fl, *loop, g=g)
    tol = bound.bound
    rec.condition("floquet", fl.floquet_max + tol < 1, conds.get("floquet"),
                  f"floquet_max = {fl.floquet_max:.10g} plus its error bound tol = {tol:.3g} ({bound.regime}) "
                  f"against 1, with g = {g:.10g}")
    rec.value("floquet_max", recorded["floquet_max"], fl.floquet_max)
    tolerance_checks(rec, recorded, bound)
    return {"orbit": orbit, "floquet": fl, "tol": tol, "scan": scan, "routh": routh}


def certify(doc, label: str) -> Certificate:
    """The certificate of a 1-DOF RIO design (module notes)."""
    rec = Recorder()
    p, pl, tg, hu = doc.params, doc.plant, doc.target, doc.human
    steps = doc.orbit.steps if doc.orbit is not None else default_steps()
    recorded = {"conditions": dict(doc.conditions), "kappa": doc.kappa, "zeta": doc.zeta,
                "zeta_interval": doc.zeta_interval, "floquet_max": doc.floquet_max,
                "forced_floquet_max": doc.forced_floquet_max, "floquet_tolerance": doc.floquet_tolerance,
                "floquet_tolerance_method": doc.floquet_tolerance_method}
    rio_point(rec, m=pl.m, d=pl.d, k=pl.k, alpha=hu.alpha, beta=hu.beta, a=tg.amplitude, omega=tg.omega,
              delta=p.delta, varpi=p.varpi, mu=p.mu, h=p.h, g=p.g, steps=steps, recorded=recorded)
    from cpgdesign.design.rio.design import CONDITIONS

    failed = [c for c in CONDITIONS if not rec.conditions.get(c, False)]
    if "orbit" in rec.conditions and not rec.conditions["orbit"]:
        failed = ["orbit"] + failed
    claim(rec, doc, failed)
    if sorted(doc.failed) != sorted(c for c in CONDITIONS if not doc.conditions.get(c, False)):
        rec.claim("failed", False, list(doc.failed), failed,
                  f"failed: design.json lists {doc.failed or 'nothing'} while its conditions say "
                  f"{[c for c in CONDITIONS if not doc.conditions.get(c, False)] or 'all hold'}")
    return Certificate("rio", label, dict(rec.conditions), tuple(rec.checks), rec.timings)
