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
for this project's loops at 5..15 ms); the optimization is IPOPT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from cpgdesign.design.analysis.integrate import rk4_stages

__all__ = ["ShootingProblem", "shooting_problem", "segment_layout", "gauss_newton_covariance", "profile_jacobian",
           "fisher_check", "autocorrelation", "ljung_box", "holdout_mask", "neighbour_noise", "HumanOEFit",
           "fit_human_oe", "PlantOEFit", "fit_plant_oe"]

#: Smallest noise level a residual channel is weighted by, relative to the signal's RMS: a noise-free
#: record is fitted to this precision (its residuals are then the integration error, not noise).
NOISE_FLOOR = 1e-6
#: Steps per shooting segment.
SEGMENT_STEPS = 64
#: The number of segments is rounded up to a multiple of this (fewer distinct compiled problems).
SEGMENT_BUCKET = 8


def segment_layout(n_steps: int, L: int = SEGMENT_STEPS, bucket: int = SEGMENT_BUCKET) -> tuple[int, int]:
    """``(K, L)``: segments and steps per segment holding ``n_steps`` steps (``K`` a multiple of ``bucket``)."""
    K = -(-n_steps // L)
    return bucket * -(-K // bucket), L


class ShootingProblem:
    """A multiple-shooting output-error NLP of a fixed shape, with its sensitivity functions.

    Parameters
    ----------
    step : casadi.Function
        ``(x[nx], theta[nt], c[nc], d[nd]) -> x_next[nx]``.
    resid : casadi.Function
        ``(x[nx], theta[nt], c[nc], d[nd]) -> r[nr]``, the weighted residuals at the step's start state.
    K, L : int
        Segments and steps per segment.
    """

    def __init__(self, step, resid, K: int, L: int):
        import casadi as ca

        self.K, self.L = K, L
        nx, nt, nc, nd = (step.size1_in(i) for i in range(4))
        self.nx, self.nt, self.nc, self.nd, self.nr = nx, nt, nc, nd, resid.size1_out(0)
        x, th, c = ca.MX.sym("x", nx), ca.MX.sym("th", nt), ca.MX.sym("c", nc)
        D = ca.MX.sym("D", nd, L)
        X = step.mapaccum("acc", L)(x, th, c, D)                # states after each step
        starts = ca.horzcat(x, X[:, :L - 1])
        R = ca.vec(resid.map(L)(starts, th, c, D))               # (nr L,), step by step
        xe = X[:, L - 1]
        # expanded to SX: a segment is evaluated (and differentiated) by CasADi's SX virtual machine
        self._one = ca.Function("seg1", [x, th, c, D], [ca.horzcat(starts, xe), R]).expand()
        seg = ca.Function("seg", [x, th, c, D], [xe, R]).expand()
        J = ca.Function("segjac", [x, th, c, D], [xe, R, ca.jacobian(xe, x), ca.jacobian(xe, th),
                                                   ca.jacobian(R, x), ca.jacobian(R, th)]).expand()
        self._seg, self._segjac = seg.map(K), J.map(K)
        S, TH = ca.MX.sym("S", nx, K), ca.MX.sym("TH", nt)
        P = ca.MX.sym("P", nc + nd * L * K)
        cc = P[:nc]
        DD = ca.reshape(P[nc:], nd, L * K)
        xend, r = self._seg(S, TH, cc, DD)
        f = 0.5 * ca.sumsqr(r)
        g = ca.vec(xend[:, :K - 1] - S[:, 1:]) if K > 1 else ca.MX(0, 1)
        nlp = {"x": ca.vertcat(TH, ca.vec(S)), "p": P, "f": f, "g": g}
        self.solver = ca.nlpsol("oe", "ipopt", nlp, {"print_time": False, "ipopt.print_level": 0,
                                                     "ipopt.sb": "yes", "ipopt.max_iter": 200,
                                                     "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-6})

    def pack(self, c: np.ndarray, D: np.ndarray) -> np.ndarray:
        """The NLP parameter vector from the constants ``c`` and the step data ``D`` (nd x K L, padded)."""
        return np.concatenate([np.asarray(c, float), np.asarray(D, float).reshape(-1, order="F")])

    def simulate(self, x0, theta, c, D) -> tuple[np.ndarray, np.ndarray]:
        """States at every step start (nx x K L) and residuals (nr x K L), segment after segment from ``x0``."""
        x = np.asarray(x0, float).reshape(-1)
        L = self.L
        one = self._one
        X = np.empty((self.nx, self.K * L))
        R = np.empty((self.nr, self.K * L))
        for k in range(self.K):
            Dk = D[:, k * L:(k + 1) * L]
            xs, r = one(x, theta, c, Dk)
            xs = np.array(xs)
            X[:, k * L:(k + 1) * L] = xs[:, :L]
            R[:, k * L:(k + 1) * L] = np.array(r).reshape(self.nr, L, order="F")
            x = xs[:, L]
        return X, R

    def solve(self, theta0, S0, lbt, ubt, c, D, x0_fixed=()) -> tuple[np.ndarray, np.ndarray, str, int]:
        """Run IPOPT from ``theta0`` and the segment starts ``S0`` (nx x K); bounds ``lbt, ubt`` on theta;
        the initial-state components ``x0_fixed`` held at their values in ``S0``.

        Returns ``(theta, S, status, iterations)``.
        """
        nt = self.nt
        x0 = np.concatenate([theta0, np.asarray(S0, float).reshape(-1, order="F")])
        lbx = np.concatenate([lbt, np.full(self.nx * self.K, -np.inf)])
        ubx = np.concatenate([ubt, np.full(self.nx * self.K, np.inf)])
        for i in x0_fixed:
            lbx[nt + i] = ubx[nt + i] = x0[nt + i]
        ng = self.nx * (self.K - 1)
        sol = self.solver(x0=x0, p=self.pack(c, D), lbx=lbx, ubx=ubx, lbg=np.zeros(ng), ubg=np.zeros(ng))
        st = self.solver.stats()
        xs = np.array(sol["x"]).reshape(-1)
        return (xs[:nt], xs[nt:].reshape(self.nx, self.K, order="F"), str(st.get("return_status")),
                int(st.get("iter_count", -1)))

    def sensitivities(self, theta, S, c, D) -> tuple[np.ndarray, np.ndarray]:
        """Residuals (nr K L,) and their Jacobian w.r.t. ``[theta, x0]`` (nr K L x (nt + nx)), segments chained.

        Exact for the single-shooting problem when ``S`` satisfies continuity (a
        solution, or the simulation from ``x0``).
        """
        nx, nt, L, nr = self.nx, self.nt, self.L, self.nr
        _, r, dxs, dxt, drs, drt = (np.array(a) for a in self._segjac(S, theta, c, D))
        r = r.reshape(nr * L, self.K, order="F")
        n = nr * L
        Jac = np.empty((n * self.K, nt + nx))
        dS = np.hstack([np.zeros((nx, nt)), np.eye(nx)])       # d S_k / d [theta, x0]
        for k in range(self.K):
            A = dxs[:, k * nx:(k + 1) * nx]
            B = dxt[:, k * nt:(k + 1) * nt]
            Rs = drs[:, k * nx:(k + 1) * nx]
            Rt = drt[:, k * nt:(k + 1) * nt]
            Jk = Rs @ dS
            Jk[:, :nt] += Rt
            Jac[k * n:(k + 1) * n] = Jk
            dS = A @ dS
            dS[:, :nt] += B
        return r.reshape(-1, order="F"), Jac


def shooting_problem(kind: str, build: Callable, K: int, L: int) -> ShootingProblem:
    """The cached :class:`ShootingProblem` of model ``kind`` (``build() -> (step, resid)``) for shape ``(K, L)``."""
    key = (kind, K, L)
    if key not in _CACHE:
        _CACHE[key] = ShootingProblem(*build(), K, L)
    return _CACHE[key]


_CACHE: dict = {}


def autocorrelation(r: np.ndarray, lags: int) -> np.ndarray:
    """Sample autocorrelations of ``r`` at lags 1..``lags`` (numpy)."""
    r = np.asarray(r, float) - np.mean(r)
    d = float(r @ r)
    if d <= 0:
        return np.zeros(lags)
    return np.array([float(r[:-j] @ r[j:]) / d for j in range(1, lags + 1)])


def ljung_box(r: np.ndarray, lags: int = 20) -> tuple[float, float]:
    """Ljung-Box statistic ``Q = n (n + 2) sum rho_j^2 / (n - j)`` and its chi^2(lags) p-value (scipy.stats)."""
    from scipy.stats import chi2

    n = r.size
    rho = autocorrelation(r, lags)
    Q = float(n * (n + 2) * np.sum(rho**2 / (n - np.arange(1, lags + 1))))
    return Q, float(chi2.sf(Q, lags))


def profile_jacobian(J: np.ndarray, cols: list[int], nuisance: list[int]) -> np.ndarray:
    """The columns ``cols`` of ``J`` with the nuisance columns (the initial state) projected out.

    ``P J_c`` with ``P = I - J_n J_n^+`` (numpy pseudo-inverse, relative cut 1e-10): the
    Fisher information of the parameters with the initial state estimated too, whose
    inverse is the parameters' block of the full inverse; a nuisance column that the
    record does not determine (the position offset of a spring-less plant seen in
    velocity) drops out instead of making the information singular.
    """
    Jc = J[:, cols]
    if not nuisance:
        return Jc
    Jn = J[:, nuisance]
    return Jc - Jn @ (np.linalg.pinv(Jn, rcond=1e-10) @ Jc)


def gauss_newton_covariance(J: np.ndarray, r: np.ndarray, cols: list[int], nuisance: list[int],
                            channels: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
    """Gauss-Newton covariance ``s^2 (J_p' J_p)^-1`` of the columns ``cols``, inflated for autocorrelation.

    Parameters
    ----------
    J : ndarray (N, p)
        Residual Jacobian (rows of zero weight are zero and do not count).
    r : ndarray (N,)
        Residuals at the estimate.
    cols : list of int
        Columns of the estimated parameters.
    nuisance : list of int
        Columns also estimated but not reported (the initial state), profiled out (:func:`profile_jacobian`).
    channels : ndarray of int (N,), optional
        Output channel of each row; the autocorrelation is taken per channel in
        time order and the largest AR(1) factor ``(1 + rho) / (1 - rho)`` is used.

    Returns
    -------
    (ndarray, float, float)
        Covariance (len(cols) square), the inflation factor (>= 1) and ``s^2``.
    """
    used = np.any(J != 0, axis=1) | (r != 0)
    N = int(np.count_nonzero(used))
    Jp = profile_jacobian(J, cols, nuisance)
    s2 = float(r @ r) / max(N - len(cols) - len(nuisance), 1)
    infl = 1.0
    chans = np.zeros(r.size, int) if channels is None else channels
    for ch in np.unique(chans[used]):
        rc = r[used & (chans == ch)]
        if rc.size > 10:
            rho = float(autocorrelation(rc, 1)[0])
            if rho > 0:
                infl = max(infl, (1 + rho) / (1 - rho))
    cov = s2 * infl * np.linalg.pinv(Jp.T @ Jp, rcond=1e-14)
    return cov, infl, s2


def fisher_check(J: np.ndarray, cols: list[int], nuisance: list[int], names: list[str], cond_max: float
                 ) -> tuple[float, list]:
    """Condition number of the column-scaled profiled Jacobian and, when ``>= cond_max``, the combinations
    of parameters it cannot separate (:func:`~cpgdesign.design.identify.lsq._collinearity`)."""
    from cpgdesign.design.identify.lsq import _collinearity

    Jp = profile_jacobian(J, cols, nuisance)
    norms = np.linalg.norm(Jp, axis=0)
    S = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1), 1.0)
    return _collinearity(Jp * S, norms, list(range(len(cols))), list(names), S, cond_max)


def holdout_mask(n: int, blocks: int = 8, every: int = 4, offset: int = 2) -> np.ndarray:
    """True on the held-out samples: block ``offset``, ``offset + every``, ... of ``blocks`` equal blocks."""
    edges = np.linspace(0, n, blocks + 1).astype(int)
    mask = np.zeros(n, bool)
    for b in range(offset, blocks, every):
        mask[edges[b]:edges[b + 1]] = True
    return mask


def r2(y: np.ndarray, yhat: np.ndarray) -> float:
    """``1 - sum (y - yhat)^2 / sum (y - mean y)^2`` (nan for a constant ``y``)."""
    tss = float(np.sum((y - np.mean(y)) ** 2))
    return 1 - float(np.sum((y - yhat) ** 2)) / tss if tss > 0 else math.nan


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


def neighbour_noise(t: np.ndarray, y: np.ndarray) -> float:
    """Noise level of a smooth signal from its deviation from the linear interpolation of its two neighbours.

    ``e_i = y_i - (a y_{i-1} + (1 - a) y_{i+1})`` with ``a`` the interpolation
    weight has variance ``sigma^2 (1 + a^2 + (1 - a)^2)`` for white noise; the
    signal's own curvature adds ``~h^2 y'' / 8``, negligible at the sampling
    steps of a record.  Hand-written (numpy).
    """
    if y.size < 3:
        return 0.0
    a = (t[2:] - t[1:-1]) / (t[2:] - t[:-2])
    e = y[1:-1] - (a * y[:-2] + (1 - a) * y[2:])
    return math.sqrt(float(np.mean(e**2 / (1 + a**2 + (1 - a) ** 2))))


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


def _segment_starts(X: np.ndarray, L: int, K: int) -> np.ndarray:
    return X[:, ::L][:, :K]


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
    theta = full0 / c
    measured_zdot = data.columns.get("zdot") == "csv"
    chans = {"z": data.z, "v": data.v, **({"zdot": data.zdot} if measured_zdot else {})}
    floor = {k: NOISE_FLOOR * max(float(np.sqrt(np.mean(y**2))), 1e-300) for k, y in chans.items()}
    sig = {k: max(neighbour_noise(data.t, y), floor[k]) for k, y in chans.items()}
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
    status, its = "", 0
    for _ in range(passes):
        D = _human_rows(data, None, sig, none, K, L)
        theta, S0, status, it = prob.solve(theta, S0, lbt, ubt, c, D)
        its += it
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            return HumanOEFit(None, True, cond, [], {}, {}, f"IPOPT did not converge: {status}")
        X, R = prob.simulate(S0[:, 0], theta, c, D)
        R = R[:, :n] * np.vstack([sig["z"], sig["v"], sig.get("zdot", 1.0)])   # unweighted residuals
        sig = {k: max(float(np.sqrt(np.mean(R[i] ** 2))), floor[k]) for i, k in enumerate(sig)}
    D = _human_rows(data, None, sig, none, K, L)
    r, J = prob.sensitivities(theta, S0, c, D)
    if diverged:
        cond, collinear = fisher_check(J, free, [8, 9], names, cond_max)
        if collinear:
            return HumanOEFit(None, False, cond, collinear, {}, {},
                              f"the record cannot separate the parameters (Fisher information condition number "
                              f"{cond:.3g} >= {cond_max:g} at the output-error solution)")
    nr = prob.nr
    chan = np.tile(np.arange(nr), K * L)
    cov, infl, s2 = gauss_newton_covariance(J, r, free, [8, 9], chan)
    stderr8 = np.full(8, np.nan)
    stderr8[free] = np.sqrt(np.diag(cov)) * c[free]
    est = theta * c
    Rm = r.reshape(nr, K * L, order="F")[:, :n]
    residual = {}
    for i, k in enumerate(sig):
        q, pval = ljung_box(Rm[i], 20)
        residual[k] = {"rms": float(sig[k]), "lag1_autocorrelation": float(autocorrelation(Rm[i], 1)[0]),
                       "ljung_box_p": pval, "at_noise_floor": bool(sig[k] <= floor[k])}
    f5 = [j for j in free if j < 5]
    result = OEResult(theta=est[:5], x0=S0[:, 0].copy(), stderr=stderr8[:5], cov=cov, free=f5,
                      status=status, iterations=its, inflation=infl, sigma=dict(sig))
    est_plant = None if plant is not None else {"m": float(est[5]), "d": float(est[6]), "k": float(est[7]),
                                                 "stderr": {k: float(stderr8[5 + i]) for i, k in enumerate("mdk")}}
    hold = {}
    if holdout:
        mask = holdout_mask(n)
        Dm = _human_rows(data, None, sig, mask, K, L)
        th_t, S_t, st_t, _ = prob.solve(theta, S0, lbt, ubt, c, Dm)
        Xt, _ = prob.simulate(S_t[:, 0], th_t, c, Dm)
        zs = Xt[0, :n]
        lw = (th_t * c)[:5]
        vs = (lw[0] * data.zddot_d + lw[1] * data.zdot_d + lw[2] * data.z_d + lw[3] * (Xt[1, :n] - data.zdot_d)
              + lw[4] * (zs - data.z_d))
        e, es = data.z - data.z_d, zs - data.z_d
        hold = {"r2_e": r2(e[mask], es[mask]), "r2_v": r2(data.v[mask], vs[mask]),
                "r2_z": r2(data.z[mask], zs[mask]), "fraction": float(np.mean(mask)),
                "solver": st_t,
                "method": "blocks 3 and 7 of 8 equal blocks of the record left out of a second output-error "
                          "fit and predicted by it (simulated through)"}
    return HumanOEFit(result, True, cond, [], hold, residual, f"IPOPT {status}, {its} iterations", est_plant)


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
    prob = shooting_problem("plant", _plant_functions, K, L)
    T = float(t[-1] - t[0])
    w = 2 * math.pi / T
    scale = np.array([max(start["m"], 1e-12), max(start["d"], start["m"] * w, 1e-12),
                      max(start["k"], start["m"] * w * w, start["d"] * w, 1e-12), max(float(np.std(u)), 1e-12)])
    c = np.r_[1.0 if output == "z" else 0.0, scale]
    th = np.r_[start["m"], start["d"], start["k"], 0.0] / scale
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
    if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
        empty.note = f"IPOPT did not converge: {status}"
        return empty
    r, J = prob.sensitivities(th, S, c, D)
    sig = max(sig * math.sqrt(float(r @ r) / n), floor)          # the output noise from the residual
    D = _plant_rows(t, u, y, zoh, ones / sig, K, L)
    r, J = prob.sensitivities(th, S, c, D)
    cov, infl, _ = gauss_newton_covariance(J, r, [0, 1, 2], nuis)
    se = np.sqrt(np.diag(cov)) * scale[:3]
    mdk = dict(zip(names, (th[:3] * scale[:3] + 0.0).tolist()))          # + 0.0: no -0.0 at a bound
    q, pval = ljung_box(r[:n], 20)
    residual = {"rms": sig, "lag1_autocorrelation": float(autocorrelation(r[:n], 1)[0]), "ljung_box_p": pval,
                "at_noise_floor": bool(sig <= floor)}
    hold = {}
    if holdout:
        mask = holdout_mask(n)
        Dm = _plant_rows(t, u, y, zoh, (~mask) / sig, K, L)
        th_t, S_t, st_t, _ = prob.solve(th, S, lb, ub, c, Dm, fixed)
        Xt, _ = prob.simulate(S_t[:, 0], th_t, c, Dm)
        ys = Xt[0 if output == "z" else 1, :n]
        hold = {"r2": r2(y[mask], ys[mask]), "fraction": float(np.mean(mask)), "solver": st_t,
                "method": "blocks 3 and 7 of 8 equal blocks left out of a second output-error fit and predicted "
                          "by it (simulated through)"}
    return PlantOEFit(mdk, dict(zip(names, se.tolist())), S[:, 0].tolist(), True, cond, [], hold, residual, sig,
                      infl, f"IPOPT {status}, {its} iterations", float(th[3] * scale[3]))
