"""The human model (18)-(21) of Zhao & Iwasaki (2020): its parameters and regressors, its simulation on plant (1)
along a record, the paper's correlation ``r``, and what makes a fit of it not identifiable, in words.

:mod:`cpgdesign.design.identify.human` fits it; every public name here is importable from there as well.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Mapping, Sequence

import numpy as np

from cpgdesign.design.identify.lsq import LSQFit

if TYPE_CHECKING:
    from cpgdesign.design.identify.human import HumanData

__all__ = ["HUMAN_PARAMS", "REGRESSORS", "MODEL_PARAMS", "ZERO_MEANING", "PAIR_MEANING", "simulate_plant",
           "correlation", "collinearity_text", "not_identifiable_reason"]

#: Parameters of the mixed model (18), in the order of the regressor a(t) of (19).
HUMAN_PARAMS = ("m_hat", "d_hat", "k_hat", "alpha", "beta")
#: The regressor of each parameter of :data:`HUMAN_PARAMS`, as printed in a collinearity diagnosis.
REGRESSORS = ("z_d''", "z_d'", "z_d", "z' - z_d'", "z - z_d")
#: Parameters of each model: mixed (18), feedforward (20), feedback (21).
MODEL_PARAMS = {"mixed": HUMAN_PARAMS, "feedforward": HUMAN_PARAMS[:3], "feedback": HUMAN_PARAMS[3:]}


def simulate_plant(data: HumanData, plant: Mapping[str, float], theta: Sequence[float],
                   rtol: float = 1e-9) -> np.ndarray:
    """Position of plant (1), ``m z'' + d z' + k z = v`` (``u = 0``), driven by a human law along ``z_d``.

    ``v = theta . [z_d'', z_d', z_d, z' - z_d', z - z_d]`` with the recorded reference
    signals taken piecewise constant on each sampling interval at their interval
    means (second-order accurate in the step), from the recorded initial state
    ``(z(t0), z'(t0))``; CasADi CVODES, output at the recorded times.

    Returns
    -------
    ndarray, shape (n,)
        Model position at the recorded times (``nan`` from where the simulation failed).
    """
    import casadi as ca

    x = ca.SX.sym("x", 2)
    w = ca.SX.sym("w", 3)          # z_d'', z_d', z_d
    p = ca.SX.sym("p", 8)          # m, d, k, theta (5)
    z, zd = x[0], x[1]
    v = p[3] * w[0] + p[4] * w[1] + p[5] * w[2] + p[6] * (zd - w[1]) + p[7] * (z - w[2])
    ode = ca.vertcat(zd, (v - p[1] * zd - p[2] * z) / p[0])
    t = data.t
    sig = np.vstack([data.zddot_d, data.zdot_d, data.z_d])
    wmid = 0.5 * (sig[:, 1:] + sig[:, :-1])
    pv = [plant["m"], plant["d"], plant["k"], *map(float, theta)]
    # CVODES sometimes fails its error test on a fast-diverging loop at tight
    # tolerances: retry once 100 times looser before reporting a failure.
    for tol in (rtol, 100 * rtol):
        F = ca.integrator("identify_validation", "cvodes", {"x": x, "u": w, "p": p, "ode": ode}, float(t[0]),
                          t[1:].tolist(), {"abstol": tol, "reltol": tol, "max_num_steps": 100000,
                                           "disable_internal_warnings": True})
        try:
            res = F(x0=[data.z[0], data.zdot[0]], p=pv, u=wmid)
        except RuntimeError:
            continue
        return np.concatenate([[data.z[0]], np.array(res["xf"])[0]])
    return np.full(t.size, np.nan)


def correlation(z: np.ndarray, zm: np.ndarray) -> float | None:
    """The paper's correlation ``sum z zm / sqrt(sum z^2 sum zm^2)`` (None if zm is not finite)."""
    if not np.all(np.isfinite(zm)):
        return None
    sz, sm = np.max(np.abs(z)), np.max(np.abs(zm))
    if sz == 0 or sm == 0:
        return None
    a, b = z / sz, zm / sm                     # scale first: a diverged model reaches 1e150
    return float(a @ b) / math.sqrt(float(a @ a) * float(b @ b))


#: What a zero regressor column means, by parameter.
ZERO_MEANING = {"m_hat": "z_d'' = 0", "d_hat": "z_d' = 0", "k_hat": "z_d = 0", "alpha": "z' = z_d'",
                "beta": "z = z_d"}
#: Why known pairs of parameters are collinear.
PAIR_MEANING = {frozenset(("m_hat", "k_hat")): "a sinusoidal z_d has z_d'' = -omega^2 z_d",
                frozenset(("k_hat", "beta")): "z and z_d move together",
                frozenset(("d_hat", "alpha")): "z' and z_d' move together",
                frozenset(("m_hat", "beta")): "z - z_d follows z_d''"}


def collinearity_text(fit: LSQFit) -> str:
    """One-line description of what makes a fit not identifiable, from :attr:`LSQFit.collinear`.

    Each combination is named with the regressors of (19): a zero column
    (``beta has a zero regressor: z = z_d``) or a relation between columns
    (``m_hat and k_hat are collinear: z_d'' + 0.4874 z_d ~ 0 (a sinusoidal z_d has
    z_d'' = -omega^2 z_d)``), followed by the parameters to fix, one per
    combination (``k_hat`` when it is in the combination, as in Table I, else the
    last one).

    Parameters
    ----------
    fit : LSQFit
        A fit of one of the models of :data:`MODEL_PARAMS`.

    Returns
    -------
    str
    """
    parts, fixes = [], []
    for comb in fit.collinear:
        names = [k for k in HUMAN_PARAMS if k in comb]
        if len(names) == 1:
            parts.append(f"{names[0]} has a zero regressor: {ZERO_MEANING[names[0]]}")
        else:
            c0 = comb[names[0]]
            label = {k: REGRESSORS[HUMAN_PARAMS.index(k)] for k in names}
            label = {k: f"({a})" if " " in a else a for k, a in label.items()}
            terms = [label[names[0]]]
            for k in names[1:]:
                c = comb[k] / c0
                terms.append(f"{'-' if c < 0 else '+'} {abs(c):.4g} {label[k]}")
            why = PAIR_MEANING.get(frozenset(names))
            parts.append(f"{' and '.join(names)} are collinear: {' '.join(terms)} ~ 0" + (f" ({why})" if why else ""))
        pick = "k_hat" if "k_hat" in names else names[-1]
        if pick not in fixes:
            fixes.append(pick)
    if not parts:
        return f"regressor condition number {fit.condition:.3g}"
    hint = ",".join(f"{k}=0" for k in fixes)
    return "; ".join(parts) + f"; fix {'one of them' if len(parts) == 1 else 'one parameter of each'}, e.g. --fix {hint}"


def not_identifiable_reason(model: str, fit: LSQFit, cond_max: float) -> str:
    """The ``failed`` line of a model that is not identifiable: the condition number and :func:`collinearity_text`."""
    return (f"{model} model not identifiable (regressor condition number {fit.condition:.3g} >= {cond_max:g}): "
            f"{collinearity_text(fit)}")
