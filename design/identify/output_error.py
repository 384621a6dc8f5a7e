"""Output-error fits by multiple shooting (CasADi + IPOPT): the engine behind the human and plant estimates.

A model ``x_{i+1} = F(x_i, theta, c, d_i)`` (one explicit Runge-Kutta 4 step per
sampling interval, the step's length and inputs in ``d_i``) is simulated along a
record and its weighted residuals ``r(x_i, theta, c, d_i)`` (measured minus
simulated outputs, divided by the noise level, times a 0/1 mask) are minimized
over ``theta`` and the initial state.  The record's steps are cut into ``K``
shooting segments of ``L`` steps (the last segments padded with steps of length
0 and weight 0, so that records of similar length share one compiled problem):

    min  1/2 sum_k sum_j ||r(x_kj, theta, c, d_kj)||^2    over theta, S_0..S_{K-1}
    s.t. x_k0 = S_k,  x_k(L) = S_{k+1}                    (continuity)

solved with CasADi's ``nlpsol("ipopt")`` (exact Hessian by algorithmic
differentiation); the record enters as the NLP's parameter vector, so a problem
built for one ``(K, L)`` is reused for every record of that shape
(:func:`shooting_problem`, cached).

Uncertainty (:meth:`ShootingProblem.sensitivities`): the Jacobian ``J`` of the
residuals with respect to the free parameters and the initial state, with the
segments chained (the single-shooting sensitivity, exact at a solution where
continuity holds); the Gauss-Newton covariance ``s^2 (J' J)^-1``
(:func:`gauss_newton_covariance`), inflated for residual autocorrelation.  The
same ``J`` evaluated at the start, before any solver runs, gives the Fisher
information whose condition number tells whether the record can separate the
parameters at all.

Hand-written (numpy): the segment chaining of the sensitivities, the covariance
and its autocorrelation inflation (the AR(1) variance factor ``(1 + rho) / (1 - rho)``
of the lag-1 residual autocorrelation ``rho``), the Ljung-Box statistic.  The
integration is the toolkit's one RK4 step on CasADi expressions
(:func:`cpgdesign.design.analysis.integrate.rk4_stages`, the inputs at the step's start,
middle and end; one step per sample, accurate to ``(lambda h)^5 / 120`` per step, ~1e-8

The problem is :mod:`cpgdesign.design.identify.oe_shooting`, the statistics
:mod:`cpgdesign.design.identify.oe_statistics`; this module holds the two models' fits, and every
public name of the two is importable from here as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cpgdesign.design.analysis.integrate import rk4_stages
from cpgdesign.design.identify.oe_shooting import (SEGMENT_BUCKET, SEGMENT_STEPS, ShootingProblem, _segment_starts,
                                                   segment_layout, shooting_problem)
from cpgdesign.design.identify.oe_statistics import (_whiteness, autocorrelation, fisher_check,
                                                     gauss_newton_covariance, holdout_mask, ljung_box,
                                                     neighbour_noise, profile_jacobian, r2)

__all__ = ["ShootingProblem", "shooting_problem", "segment_layout", "gauss_newton_covariance", "profile_jacobian",
           "fisher_check", "autocorrelation", "ljung_box", "holdout_mask", "neighbour_noise", "HumanOEFit",
           "fit_human_oe", "PlantOEFit", "fit_plant_oe", "SEGMENT_STEPS", "SEGMENT_BUCKET", "r2", "OEResult",
           "NOISE_FLOOR"]

#: Smallest noise level a residual channel is weighted by, relative to the signal's RMS: a noise-free
#: record is fitted to this precision (its residuals are then the integration error, not noise).
NOISE_FLOOR = 1e-6

#: The IPOPT return statuses of a converged fit.
_CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass
class OEResult:
    """What a model's output-error fit hands back: the estimate, its covariance and the fit statistics.

    Attributes
    ----------
    theta : ndarray
        All parameters (fixed ones at their values).
    x0 : ndarray
        Estimated initial state.
    stderr : ndarray
        Standard errors of theta (nan for fixed ones).
    cov : ndarray
        Covariance of the free parameters (in ``free`` order).
    free : list of int
    status : str
        IPOPT's return status.
    iterations : int
    inflation : float
        The autocorrelation factor applied to the covariance.
    sigma : dict
        Estimated noise level of each output channel.
    """

    theta: np.ndarray
    x0: np.ndarray
    stderr: np.ndarray
    cov: np.ndarray
    free: list
    status: str
    iterations: int
    inflation: float
    sigma: dict


# --------------------------------------------------------------------------- the human model (18) on plant (1)

#: Data rows of a human step: h, w0 (z_d'', z_d', z_d), w1, z, v, z', weights of z, v, z'.
HUMAN_ND = 13


def _human_functions():
    """``(step, resid)`` of plant (1) under the mixed law (18): x = (z, z'),
    theta = ((18)'s 5, m, d, k) / scale, c = the 8 scales (the plant's three held when it is given)."""
    import casadi as ca

    x, th, c, d = ca.SX.sym("x", 2), ca.SX.sym("th", 8), ca.SX.sym("c", 8), ca.SX.sym("d", HUMAN_ND)
    p = th * c

    def law(x, w):
        return p[0] * w[0] + p[1] * w[1] + p[2] * w[2] + p[3] * (x[1] - w[1]) + p[4] * (x[0] - w[2])

    def ode(w, x):
        return ca.vertcat(x[1], (law(x, w) - p[6] * x[1] - p[7] * x[0]) / p[5])

    w0, w1 = d[1:4], d[4:7]
    wm = 0.5 * (w0 + w1)                        # the reference at mid-step: linear between the samples
    xn = rk4_stages(ode, (w0, wm, wm, w1), x, d[0])
    r = ca.vertcat(d[10] * (d[7] - x[0]), d[11] * (d[8] - law(x, d[1:4])), d[12] * (d[9] - x[1]))
    return (ca.Function("human_step", [x, th, c, d], [xn]), ca.Function("human_resid", [x, th, c, d], [r]))


@dataclass
class HumanOEFit:
    """The output-error estimate of the mixed model (18) (:func:`fit_human_oe`).

    Attributes
    ----------
    result : OEResult or None
        None when the solver was not run (``identifiable`` False) or did not converge.
    identifiable : bool
    condition : float
        Condition number of the column-scaled Fisher information's square root
        (the residual Jacobian at the start) over the free parameters and the initial state.
    collinear : list of dict
        The combinations the record cannot separate (as :attr:`LSQFit.collinear`).
    holdout : dict
        Held-out validation: ``r2_e`` (the fit of ``z - z_d``), ``r2_v`` (of ``v``),
        ``r2_z``, the fraction held out and how.
    residual : dict
        Per channel: RMS, lag-1 autocorrelation, Ljung-Box p-value.
    note : str
        What happened (solver status, or why it did not run).
    plant : dict or None
        Without a given plant: the plant (1) estimated with the law, ``m, d, k`` and ``stderr``.
    """

    result: OEResult | None
    identifiable: bool
    condition: float
    collinear: list
    holdout: dict
    residual: dict
    note: str
    plant: dict | None = None


def _human_rows(data, _unused, sig, mask, K, L):
    """The step data ``D`` (HUMAN_ND x K L) of a record: steps, reference, measurements, weights."""
    n = data.n
    D = np.zeros((HUMAN_ND, K * L))
    h = np.diff(data.t)
    W = np.vstack([data.zddot_d, data.zdot_d, data.z_d])
    D[0, :n - 1] = h
    D[1:4, :n] = W
    D[4:7, :n - 1] = W[:, 1:]
    D[4:7, n - 1] = W[:, -1]
    D[7, :n], D[8, :n], D[9, :n] = data.z, data.v, data.zdot
    keep = ~mask
    D[10, :n] = keep / sig["z"]
    D[11, :n] = keep / sig["v"]
    if "zdot" in sig:
        D[12, :n] = keep / sig["zdot"]
    return D


def _bounded(X: np.ndarray, y: np.ndarray) -> bool:
    """Whether a simulation stayed finite and within 1e3 times the record's range."""
    return bool(np.all(np.isfinite(X)) and np.max(np.abs(X[0])) <= 1e3 * max(float(np.max(np.abs(y))), 1e-300))



def fit_human_oe(data, plant: dict | None, theta0: np.ndarray, fixed: dict, cond_max: float = 1e8,
                 holdout: bool = True, passes: int = 1, plant0: dict | None = None) -> HumanOEFit:
    """Output-error estimate of (18) along a human record driving plant (1), started from ``theta0``.

    The residuals are the measured ``z`` and ``v`` (and ``z'`` when recorded, a
    ``zdot`` column) minus the simulated ones, each divided by its noise level:
    first from :func:`neighbour_noise`, then from the previous pass's residuals
    (``passes`` solves).  Without ``plant`` the plant's ``m, d, k`` are estimated
    with the law (from ``plant0``; ``m > 0``): ``z`` fixes the closed loop's
    ratios, ``v`` their scale.  Before the solver, the residual Jacobian at the
    start (the Fisher information's square root) is checked: a condition number
    ``>= cond_max`` over the free parameters, with the initial state profiled
    out, means the record cannot separate them (nothing is solved).  Held-out
    validation: blocks 3 and 7 of 8 equal blocks are left out of a second fit
    (weight 0; the multiple shooting simulates through them) and predicted by it.

    Parameters
    ----------
    data : HumanData
    plant : dict or None
        ``m, d, k`` (held), or None to estimate them.
    theta0 : ndarray (5,)
        Start (the least-squares (19) estimate), fixed parameters at their values.
    fixed : dict
        name -> value of the parameters held.
    cond_max : float
    holdout : bool
    passes : int
    plant0 : dict, optional
        Start of the plant without ``plant`` (default: the law's internal model m_hat, d_hat, k_hat).

    Returns
    -------
    HumanOEFit
    """
    from cpgdesign.design.identify.human import HUMAN_PARAMS

    n = data.n
    K, L = segment_layout(n)
    prob = shooting_problem("human", _human_functions, K, L)
    names8 = list(HUMAN_PARAMS) + ["m", "d", "k"]
    c, theta, lbt, ubt, free = _human_start(names8, theta0, fixed, plant, plant0)
    sig, floor = _human_noise(data)
    none = np.zeros(n, bool)
    x0 = np.array([data.z[0], data.zdot[0]])
    D = _human_rows(data, None, sig, none, K, L)
    names = [names8[j] for j in free]
    X, _ = prob.simulate(x0, theta, c, D)
    diverged = not _bounded(X, data.z)
    cond = math.nan
    if diverged:
        # the start's closed loop runs away: start the shooting nodes on the record instead (multiple
        # shooting needs no stable start) and check the Fisher information at the solution
        S0 = np.vstack([data.z, data.zdot])[:, np.minimum(np.arange(K) * L, n - 1)]
    else:
        S0 = _segment_starts(X, L, K)
        _, J = prob.sensitivities(theta, S0, c, D)
        cond, collinear = fisher_check(J, free, [8, 9], names, cond_max)
        if collinear:
            return HumanOEFit(None, False, cond, collinear, {}, {},
                              f"not run: the record cannot separate the parameters (Fisher information condition "
                              f"number {cond:.3g} >= {cond_max:g})")
    theta, S0, sig, status, its, ok = _human_passes(prob, data, theta, S0, lbt, ubt, c, sig, floor, passes)
    if not ok:
        return HumanOEFit(None, True, cond, [], {}, {}, f"IPOPT did not converge: {status}")
    D = _human_rows(data, None, sig, none, K, L)
    r, J = prob.sensitivities(theta, S0, c, D)
    if diverged:
        cond, collinear = fisher_check(J, free, [8, 9], names, cond_max)
        if collinear:
            return HumanOEFit(None, False, cond, collinear, {}, {},
                              f"the record cannot separate the parameters (Fisher information condition number "
                              f"{cond:.3g} >= {cond_max:g} at the output-error solution)")
    result, est_plant, residual = _human_estimate(prob, data, r, J, theta, S0, c, free, sig, floor, status, its,
                                                  plant is None)
    hold = _human_holdout(prob, data, theta, S0, lbt, ubt, c, sig) if holdout else {}
    return HumanOEFit(result, True, cond, [], hold, residual, f"IPOPT {status}, {its} iterations", est_plant)


def _human_start(names8: list, theta0: np.ndarray, fixed: dict, plant: dict | None,
                 plant0: dict | None) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list]:
    """The scales ``c``, the scaled start and bounds of the 8 parameters, and the free ones."""
    if plant is None:
        plant0 = plant0 or {"m": theta0[0], "d": theta0[1], "k": theta0[2]}
        p0 = np.array([plant0["m"], plant0["d"], plant0["k"]], float)
    else:
        p0 = np.array([plant["m"], plant["d"], plant["k"]], float)
    full0 = np.r_[np.asarray(theta0, float), p0]
    c = np.where(np.abs(full0) > 0, np.abs(full0), 1.0)            # the scales
    held = dict(fixed)
    if plant is not None:
        held.update({"m": p0[0], "d": p0[1], "k": p0[2]})
    free = [j for j, k in enumerate(names8) if k not in held]
    lbt = np.array([held[k] / c[j] if k in held else -np.inf for j, k in enumerate(names8)])
    ubt = np.array([held[k] / c[j] if k in held else np.inf for j, k in enumerate(names8)])
    if plant is None:
        lbt[5] = 1e-9 * p0[0] / c[5] if p0[0] > 0 else 1e-12
    return c, full0 / c, lbt, ubt, free


def _human_noise(data) -> tuple[dict, dict]:
    """The first noise level of each residual channel (:func:`neighbour_noise`) and its floor."""
    measured_zdot = data.columns.get("zdot") == "csv"
    chans = {"z": data.z, "v": data.v, **({"zdot": data.zdot} if measured_zdot else {})}
    floor = {k: NOISE_FLOOR * max(float(np.sqrt(np.mean(y**2))), 1e-300) for k, y in chans.items()}
    sig = {k: max(neighbour_noise(data.t, y), floor[k]) for k, y in chans.items()}
    return sig, floor


def _human_passes(prob: ShootingProblem, data, theta, S0, lbt, ubt, c, sig: dict, floor: dict, passes: int):
    """``passes`` IPOPT solves, each weighting the residuals by the noise levels of the one before.

    Returns ``(theta, S0, sig, status, iterations, converged)``.
    """
    n, K, L = data.n, prob.K, prob.L
    none = np.zeros(n, bool)
    status, its = "", 0
    for _ in range(passes):
        D = _human_rows(data, None, sig, none, K, L)
        theta, S0, status, it = prob.solve(theta, S0, lbt, ubt, c, D)
        its += it
        if status not in _CONVERGED:
            return theta, S0, sig, status, its, False
        X, R = prob.simulate(S0[:, 0], theta, c, D)
        R = R[:, :n] * np.vstack([sig["z"], sig["v"], sig.get("zdot", 1.0)])   # unweighted residuals
        sig = {k: max(float(np.sqrt(np.mean(R[i] ** 2))), floor[k]) for i, k in enumerate(sig)}
    return theta, S0, sig, status, its, True


def _human_estimate(prob: ShootingProblem, data, r, J, theta, S0, c, free, sig: dict, floor: dict, status: str,
                    its: int, with_plant: bool) -> tuple[OEResult, dict | None, dict]:
    """The estimate with its Gauss-Newton covariance, the plant estimated with the law (``with_plant``) and each
    residual channel's whiteness."""
    n, K, L, nr = data.n, prob.K, prob.L, prob.nr
    chan = np.tile(np.arange(nr), K * L)
    cov, infl, s2 = gauss_newton_covariance(J, r, free, [8, 9], chan)
    stderr8 = np.full(8, np.nan)
    stderr8[free] = np.sqrt(np.diag(cov)) * c[free]
    est = theta * c
    Rm = r.reshape(nr, K * L, order="F")[:, :n]
    residual = {k: _whiteness(Rm[i], sig[k], floor[k]) for i, k in enumerate(sig)}
    f5 = [j for j in free if j < 5]
    result = OEResult(theta=est[:5], x0=S0[:, 0].copy(), stderr=stderr8[:5], cov=cov, free=f5,
                      status=status, iterations=its, inflation=infl, sigma=dict(sig))
    est_plant = None if not with_plant else {"m": float(est[5]), "d": float(est[6]), "k": float(est[7]),
                                             "stderr": {k: float(stderr8[5 + i]) for i, k in enumerate("mdk")}}
    return result, est_plant, residual


def _human_holdout(prob: ShootingProblem, data, theta, S0, lbt, ubt, c, sig: dict) -> dict:
    """Blocks 3 and 7 of 8 left out of a second fit and predicted by it: ``R^2`` of ``z - z_d``, ``v`` and ``z``."""
    n = data.n
    mask = holdout_mask(n)
    Dm = _human_rows(data, None, sig, mask, prob.K, prob.L)
    th_t, S_t, st_t, _ = prob.solve(theta, S0, lbt, ubt, c, Dm)
    Xt, _ = prob.simulate(S_t[:, 0], th_t, c, Dm)
    zs = Xt[0, :n]
    lw = (th_t * c)[:5]
    vs = (lw[0] * data.zddot_d + lw[1] * data.zdot_d + lw[2] * data.z_d + lw[3] * (Xt[1, :n] - data.zdot_d)
          + lw[4] * (zs - data.z_d))
    e, es = data.z - data.z_d, zs - data.z_d
    return {"r2_e": r2(e[mask], es[mask]), "r2_v": r2(data.v[mask], vs[mask]),
            "r2_z": r2(data.z[mask], zs[mask]), "fraction": float(np.mean(mask)),
            "solver": st_t,
            "method": "blocks 3 and 7 of 8 equal blocks of the record left out of a second output-error "
                      "fit and predicted by it (simulated through)"}


# --------------------------------------------------------------------------- the plant (1)

#: Data rows of a plant step: h, u at the start, middle and end, y, weight.
PLANT_ND = 6


def _plant_functions():
    """``(step, resid)`` of plant (1) with a constant force bias, ``m z'' + d z' + k z = u + f0``:
    x = (z, z'), theta = (m, d, k, f0) / scale, c = (1 for a position output / 0 for velocity, the scales)."""
    import casadi as ca

    x, th, c, d = ca.SX.sym("x", 2), ca.SX.sym("th", 4), ca.SX.sym("c", 5), ca.SX.sym("d", PLANT_ND)

    def ode(u, x):
        m, dd, k, f0 = th[0] * c[1], th[1] * c[2], th[2] * c[3], th[3] * c[4]
        return ca.vertcat(x[1], (u + f0 - dd * x[1] - k * x[0]) / m)

    xn = rk4_stages(ode, (d[1], d[2], d[2], d[3]), x, d[0])     # u at the step's start, middle, end
    y = c[0] * x[0] + (1 - c[0]) * x[1]
    return (ca.Function("plant_step", [x, th, c, d], [xn]),
            ca.Function("plant_resid", [x, th, c, d], [d[5] * (d[4] - y)]))


@dataclass
class PlantOEFit:
    """The output-error estimate of plant (1)'s (m, d, k) (:func:`fit_plant_oe`).

    Attributes
    ----------
    mdk : dict or None
        ``m, d, k`` (None when the solver was not run or failed).
    stderr : dict
    x0 : list
        Estimated initial state (z, z') at the first (decimated) sample.
    identifiable : bool
    condition : float
        Condition number of the column-scaled Fisher information's square root at the start.
    collinear : list of dict
    holdout : dict
        ``r2`` of the output on the held-out blocks, the fraction held out.
    residual : dict
        RMS, lag-1 autocorrelation, Ljung-Box p-value of the output residual.
    sigma : float
        Output noise level (RMS residual).
    inflation : float
    note : str
    f0 : float
        Estimated constant force bias.
    """

    mdk: dict | None
    stderr: dict
    x0: list
    identifiable: bool
    condition: float
    collinear: list
    holdout: dict
    residual: dict
    sigma: float
    inflation: float
    note: str
    f0: float = 0.0


def _cubic_mid(u: np.ndarray) -> np.ndarray:
    """Values half-way between consecutive samples by the 4-point cubic ``(-u_{i-1} + 9 u_i + 9 u_{i+1} - u_{i+2}) / 16``
    (the two-point mean at the ends); error O(h^4) on uniform samples."""
    mid = 0.5 * (u[:-1] + u[1:])
    if u.size >= 4:
        mid[1:-1] = (-u[:-3] + 9 * u[1:-2] + 9 * u[2:-1] - u[3:]) / 16
    return mid


def _plant_rows(t, u, y, zoh, weight, K, L):
    n = t.size
    D = np.zeros((PLANT_ND, K * L))
    D[0, :n - 1] = np.diff(t)
    D[1, :n] = u
    if zoh:                                    # held between samples
        D[2, :n - 1] = u[:-1]
        D[3, :n - 1] = u[:-1]
    else:
        D[2, :n - 1] = _cubic_mid(u)
        D[3, :n - 1] = u[1:]
    D[4, :n] = y
    D[5, :n] = weight
    return D


def fit_plant_oe(t: np.ndarray, u: np.ndarray, y: np.ndarray, output: str, start: dict, x0: tuple, zoh: bool = False,
                 cond_max: float = 1e8, holdout: bool = True) -> PlantOEFit:
    """Output-error estimate of (m, d, k) of plant (1) from ``u`` to the output ``y``, started from ``start``.

    The physical model is simulated along the record (RK4 per sample, ``u`` by the
    4-point cubic at mid-steps, or held with ``zoh``) from a free initial state and
    fitted to ``y`` (multiple shooting, IPOPT), with the bounds ``m > 0``,
    ``d, k >= 0``.  A constant force ``f0`` (a sensor offset) is estimated with
    them; with a velocity output the position is counted from its first sample
    (``z(t0) = 0``; the spring's rest position is then ``-f0 / k``), so that a
    spring-less plant has no undetermined state.  Parameters are scaled by the start (``k`` by
    ``max(k, m w^2, d w)`` at ``w = 1 / record length``).  The Fisher information
    at the start is checked before the solver (:func:`fisher_check`); standard
    errors from the Gauss-Newton covariance (:func:`gauss_newton_covariance`);
    held-out blocks 3 and 7 of 8 are predicted by a second fit without them.

    Parameters
    ----------
    t, u, y : ndarray
        Sample times (increasing), input force and output.
    output : str
        ``"z"`` or ``"zdot"``.
    start : dict
        ``m, d, k`` to start from (the ARX / IV4 frequency-response fit).
    x0 : (float, float)
        Initial state to start from.
    zoh : bool
    cond_max : float
    holdout : bool

    Returns
    -------
    PlantOEFit
    """
    n = t.size
    K, L = segment_layout(n)
    n = t.size
    K, L = segment_layout(n)
    prob = shooting_problem("plant", _plant_functions, K, L)
    scale, c, th = _plant_start(t, u, output, start)
    x0 = (0.0 if output == "zdot" else float(x0[0]), float(x0[1]))
    fixed = (0,) if output == "zdot" else ()
    nuis = [3, 5] if output == "zdot" else [3, 4, 5]
    floor = NOISE_FLOOR * max(float(np.sqrt(np.mean(y**2))), 1e-300)
    sig = max(neighbour_noise(t, y), floor)
    ones = np.ones(n)
    D = _plant_rows(t, u, y, zoh, ones / sig, K, L)
    X, _ = prob.simulate(np.asarray(x0, float), th, c, D)
    _, J = prob.sensitivities(th, _segment_starts(X, L, K), c, D)
    names = ["m", "d", "k"]
    cond, collinear = fisher_check(J, [0, 1, 2], nuis, names, cond_max)
    empty = PlantOEFit(None, {}, [], not collinear, cond, collinear, {}, {}, sig, 1.0, "")
    if collinear:
        empty.note = (f"not run: the record cannot separate the parameters (Fisher information condition number "
                      f"{cond:.3g} >= {cond_max:g})")
        return empty
    lb, ub = np.array([1e-9, 0.0, 0.0, -np.inf]), np.full(4, np.inf)
    th, S, status, its = prob.solve(th, _segment_starts(X, L, K), lb, ub, c, D, fixed)
    if status not in _CONVERGED:
        empty.note = f"IPOPT did not converge: {status}"
        return empty
    r, J = prob.sensitivities(th, S, c, D)
    sig = max(sig * math.sqrt(float(r @ r) / n), floor)          # the output noise from the residual
    D = _plant_rows(t, u, y, zoh, ones / sig, K, L)
    r, J = prob.sensitivities(th, S, c, D)
    cov, infl, _ = gauss_newton_covariance(J, r, [0, 1, 2], nuis)
    se = np.sqrt(np.diag(cov)) * scale[:3]
    mdk = dict(zip(names, (th[:3] * scale[:3] + 0.0).tolist()))          # + 0.0: no -0.0 at a bound
    residual = _whiteness(r[:n], sig, floor)
    if holdout:
        hold = _plant_holdout(prob, t, u, y, output, zoh, sig, th, S, (lb, ub), c, fixed)
    else:
        hold = {}
    return PlantOEFit(mdk, dict(zip(names, se.tolist())), S[:, 0].tolist(), True, cond, [], hold, residual, sig,
                      infl, f"IPOPT {status}, {its} iterations", float(th[3] * scale[3]))


def _plant_start(t: np.ndarray, u: np.ndarray, output: str, start: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The parameters' scales (``k`` by ``max(k, m w^2, d w)`` at ``w = 1 / record length``), the constants ``c``
    and the scaled start."""
    T = float(t[-1] - t[0])
    w = 2 * math.pi / T
    scale = np.array([max(start["m"], 1e-12), max(start["d"], start["m"] * w, 1e-12),
                      max(start["k"], start["m"] * w * w, start["d"] * w, 1e-12), max(float(np.std(u)), 1e-12)])
    c = np.r_[1.0 if output == "z" else 0.0, scale]
    th = np.r_[start["m"], start["d"], start["k"], 0.0] / scale
    return scale, c, th


def _plant_holdout(prob: ShootingProblem, t, u, y, output: str, zoh: bool, sig: float, th, S, bounds, c,
                   fixed) -> dict:
    """Blocks 3 and 7 of 8 left out of a second fit and predicted by it: ``R^2`` of the output."""
    n = t.size
    mask = holdout_mask(n)
    Dm = _plant_rows(t, u, y, zoh, (~mask) / sig, prob.K, prob.L)
    th_t, S_t, st_t, _ = prob.solve(th, S, *bounds, c, Dm, fixed)
    Xt, _ = prob.simulate(S_t[:, 0], th_t, c, Dm)
    ys = Xt[0 if output == "z" else 1, :n]
    return {"r2": r2(y[mask], ys[mask]), "fraction": float(np.mean(mask)), "solver": st_t,
            "method": "blocks 3 and 7 of 8 equal blocks left out of a second output-error fit and predicted "
                      "by it (simulated through)"}
