"""The thesis's robustness experiment on a candidate design: Table 2.1 carried to its load, what the choice checks.

Thesis sec. 2.6, Table 2.1 changes the world of its design while the RIO runs: the plant's damping
x 1.5, the person's gains (the net damping ``d - alpha`` x 1.2, the net stiffness ``k - beta`` x 0.5),
the target's amplitude x 2 and its frequency x 0.6.  The ``thesis_table_2_1`` scenario runs that
change carried to any design's world (:mod:`cpgdesign.design.models.worlds`), so a design the choice
takes must survive it.  Most do by a wide margin; the one the checks below were written for did not:
a light load (``m = 0.2, d = 1, k = 0``, ``z_d = 0.05 sin 0.5 t``, ``beta = -3``) where the choice took
``varpi = 0.258``, below the target frequency, so that at the perturbed frequency 0.3 rad/s the RIO
(tuned by (11a) with ``g < 0``) pushes 4.4 x Theorem 1's force against the motion: its C saturated on
139477 samples and the person's effort ratio was 3.7.

What is checked, on the orbit ``x_d`` of (10) at the perturbed target (the RIO driven by
``z = 2a sin(0.6 omega t)``), with the person's feedforward the scenario gives them (``v_o - u_d``,
``z = z_d`` a solution of the continuous loop):

* the orbit exists;
* its force stays within :data:`PEAK_MAX` of the C's default limit (``RIO_U_MAX_FACTOR`` x the design
  orbit's peak force, capped at ``2 |g|``): the envelope must not cut it;
* the person's effort ratio ``sum (v_o - u_d)^2 / sum v_o^2`` on it (the scenario's ``effort_ratio``)
  stays below :data:`EFFORT_MAX`: the RIO still helps;
* the closed loop in the perturbed world is Floquet-stable (the batched evaluator of ``rio robust``),
  with the choice's margin.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["table_2_1_check", "PEAK_MAX", "EFFORT_MAX"]

#: Largest force on the perturbed orbit, as a fraction of the C's default output limit.
PEAK_MAX = 0.8
#: Largest effort ratio on the perturbed orbit (the scenario fails at 1).
EFFORT_MAX = 0.9


def table_2_1_check(doc, floquet_limit: float) -> dict:
    """Table 2.1 carried to the design's load (module notes).

    Parameters
    ----------
    doc : RIODesignDocument
        The candidate's design.json document.
    floquet_limit : float
        The closed loop's multiplier in the perturbed world must stay below it.

    Returns
    -------
    dict
        ``passes``, ``peak_ratio``, ``effort_ratio``, ``floquet_max`` (None where not computed) and ``why``
        (None when it passes).
    """
    from cpgdesign.design.analysis.orbit import rio_orbit
    from cpgdesign.design.errors import NumericalError
    from cpgdesign.design.models.controller import rio_u_max
    from cpgdesign.design.models.worlds import TABLE_2_1_NOMINAL, TABLE_2_1_PERTURBED, carry, design_world
    from cpgdesign.design.rio.robust import floquet_batch

    p = doc.params
    w = design_world(doc)
    q = carry(TABLE_2_1_PERTURBED, TABLE_2_1_NOMINAL, w)
    out = {"world": dataclasses.asdict(q), "peak_ratio": None, "effort_ratio": None, "floquet_max": None}
    try:
        design_orbit = rio_orbit(p.h, p.mu, p.varpi, w.a, w.omega)
        orb = rio_orbit(p.h, p.mu, p.varpi, q.a, q.omega)
    except NumericalError as exc:
        return {**out, "passes": False, "why": f"Table 2.1 carried to the load: no orbit of (10) ({exc})"}
    u_design = np.asarray(design_orbit.u_d(p.g), dtype=float).ravel()[:-1]
    u = np.asarray(orb.u_d(p.g), dtype=float).ravel()[:-1]
    u_max = rio_u_max(float(np.abs(u_design).max()), 2 * abs(float(p.g)))
    t = np.arange(u.size) * orb.period / u.size
    th = q.omega * t
    v_o = -q.m * q.a * q.omega**2 * np.sin(th) + q.d * q.a * q.omega * np.cos(th) + q.k * q.a * np.sin(th)
    out["peak_ratio"] = float(np.abs(u).max() / u_max)
    out["effort_ratio"] = float(np.mean((v_o - u) ** 2) / np.mean(v_o**2))
    pert = dataclasses.replace(doc, target=dataclasses.replace(doc.target, amplitude=q.a))
    fm = floquet_batch(pert, {"m": q.m, "d": q.d, "k": q.k, "alpha": q.alpha, "beta": q.beta, "omega": q.omega})
    out["floquet_max"] = float(fm[0])
    why = []
    if out["peak_ratio"] > PEAK_MAX:
        why.append(f"force {out['peak_ratio']:.3g} x the C's limit (> {PEAK_MAX:g})")
    if out["effort_ratio"] > EFFORT_MAX:
        why.append(f"effort ratio {out['effort_ratio']:.3g} (> {EFFORT_MAX:g})")
    if not out["floquet_max"] < floquet_limit:
        why.append(f"floquet_max {out['floquet_max']:.3g} (not < {floquet_limit:.3g})")
    return {**out, "passes": not why,
            "why": None if not why else "Table 2.1 carried to the load: " + ", ".join(why)}
