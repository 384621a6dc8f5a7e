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
integration is CasADi symbolic RK4 (one step per sample, accurate to
``(lambda h)^5 / 120`` per step, ~1e-8 for this project's loops at 5..15 ms);
the optimization is IPOPT.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["ShootingProblem", "shooting_problem", "segment_layout", "gauss_newton_covariance",
           "autocorrelation", "ljung_box", "holdout_mask"]

#: Steps per shooting segment.
SEGMENT_STEPS = 64
#: The number of segments is rounded up to a multiple of this (fewer distinct compiled problems).
SEGMENT_BUCKET = 8


def segment_layout(n_steps: int, L: int = SEGMENT_STEPS, bucket: int = SEGMENT_BUCKET) -> tuple[int, int]:
    """``(K, L)``: segments and steps per segment holding ``n_steps`` steps (``K`` a multiple of ``bucket``)."""
    K = -(-n_steps // L)
    return bucket * -(-K // bucket), L


def rk4_step(ode: Callable, x, theta, c, h, w0, w1):
    """One classical Runge-Kutta 4 step of ``x' = ode(x, theta, c, w)`` with ``w`` linear between ``w0`` and ``w1``."""
    wm = 0.5 * (w0 + w1)
    k1 = ode(x, theta, c, w0)
    k2 = ode(x + 0.5 * h * k1, theta, c, wm)
    k3 = ode(x + 0.5 * h * k2, theta, c, wm)
    k4 = ode(x + h * k3, theta, c, w1)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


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

    def solve(self, theta0, S0, lbt, ubt, c, D) -> tuple[np.ndarray, np.ndarray, str, int]:
        """Run IPOPT from ``theta0`` and the segment starts ``S0`` (nx x K); bounds ``lbt, ubt`` on theta.

        Returns ``(theta, S, status, iterations)``.
        """
        nt = self.nt
        x0 = np.concatenate([theta0, np.asarray(S0, float).reshape(-1, order="F")])
        lbx = np.concatenate([lbt, np.full(self.nx * self.K, -np.inf)])
        ubx = np.concatenate([ubt, np.full(self.nx * self.K, np.inf)])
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


def gauss_newton_covariance(J: np.ndarray, r: np.ndarray, cols: list[int], channels: np.ndarray | None = None
                            ) -> tuple[np.ndarray, float, float]:
    """Gauss-Newton covariance ``s^2 (J_c' J_c)^-1`` of the columns ``cols``, inflated for autocorrelation.

    Parameters
    ----------
    J : ndarray (N, p)
        Residual Jacobian (rows of zero weight are zero and do not count).
    r : ndarray (N,)
        Residuals at the estimate.
    cols : list of int
        Columns of the estimated coordinates.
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
    Jc = J[:, cols]
    s2 = float(r @ r) / max(N - len(cols), 1)
    infl = 1.0
    chans = np.zeros(r.size, int) if channels is None else channels
    for ch in np.unique(chans[used]):
        rc = r[used & (chans == ch)]
        if rc.size > 10:
            rho = float(autocorrelation(rc, 1)[0])
            if rho > 0:
                infl = max(infl, (1 + rho) / (1 - rho))
    cov = s2 * infl * np.linalg.pinv(Jc.T @ Jc, rcond=1e-14)
    return cov, infl, s2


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
    """``(step, resid)`` of plant (1) under the mixed law (18): x = (z, z'), theta = (18)'s 5, c = (m, d, k)."""
    import casadi as ca

    x, th, c, d = ca.SX.sym("x", 2), ca.SX.sym("th", 5), ca.SX.sym("c", 3), ca.SX.sym("d", HUMAN_ND)

    def law(x, th, w):
        return (th[0] * w[0] + th[1] * w[1] + th[2] * w[2] + th[3] * (x[1] - w[1]) + th[4] * (x[0] - w[2]))

    def ode(x, th, c, w):
        return ca.vertcat(x[1], (law(x, th, w) - c[1] * x[1] - c[2] * x[0]) / c[0])

    xn = rk4_step(ode, x, th, c, d[0], d[1:4], d[4:7])
    r = ca.vertcat(d[10] * (d[7] - x[0]), d[11] * (d[8] - law(x, th, d[1:4])), d[12] * (d[9] - x[1]))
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
    """

    result: OEResult | None
    identifiable: bool
    condition: float
    collinear: list
    holdout: dict
    residual: dict
    note: str


def _human_rows(data, plant_c, sig, mask, K, L):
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


def fit_human_oe(data, plant: dict, theta0: np.ndarray, fixed: dict, cond_max: float = 1e8,
                 holdout: bool = True, passes: int = 1) -> HumanOEFit:
    """Output-error estimate of (18) along a human record driving plant (1), started from ``theta0``.

    The residuals are the measured ``z`` and ``v`` (and ``z'`` when recorded, a
    ``zdot`` column) minus the simulated ones, each divided by its noise level:
    first from :func:`neighbour_noise`, then from the previous pass's residuals
    (``passes`` solves).  Before the solver, the residual Jacobian at the start
    (the Fisher information's square root) is checked: a condition number
    ``>= cond_max`` over the free parameters and the initial state means the
    record cannot separate them (nothing is solved).  Held-out validation: blocks
    2 and 6 of 8 equal blocks are left out of a second fit (weight 0; the
    multiple shooting simulates through them) and predicted by it.

    Parameters
    ----------
    data : HumanData
    plant : dict
        ``m, d, k``.
    theta0 : ndarray (5,)
        Start (the least-squares (19) estimate), fixed parameters at their values.
    fixed : dict
        name -> value of the parameters held.
    cond_max : float
    holdout : bool
    passes : int

    Returns
    -------
    HumanOEFit
    """
    from cpgdesign.design.identify.lsq import _collinearity

    from cpgdesign.design.identify.human import HUMAN_PARAMS

    n = data.n
    K, L = segment_layout(n)
    prob = shooting_problem("human", _human_functions, K, L)
    c = np.array([plant["m"], plant["d"], plant["k"]])
    measured_zdot = data.columns.get("zdot") == "csv"
    sig = {"z": max(neighbour_noise(data.t, data.z), 1e-12 * max(np.ptp(data.z), 1e-300)),
           "v": max(neighbour_noise(data.t, data.v), 1e-12 * max(np.ptp(data.v), 1e-300))}
    if measured_zdot:
        sig["zdot"] = max(neighbour_noise(data.t, data.zdot), 1e-12 * max(np.ptp(data.zdot), 1e-300))
    none = np.zeros(n, bool)
    theta = np.array(theta0, float)
    free = [j for j, k in enumerate(HUMAN_PARAMS) if k not in fixed]
    lbt = np.array([fixed.get(k, -np.inf) for k in HUMAN_PARAMS])
    ubt = np.array([fixed.get(k, np.inf) for k in HUMAN_PARAMS])
    x0 = np.array([data.z[0], data.zdot[0]])
    D = _human_rows(data, c, sig, none, K, L)
    X, _ = prob.simulate(x0, theta, c, D)
    names = [HUMAN_PARAMS[j] for j in free] + ["z(t0)", "z'(t0)"]
    cols = free + [5, 6]
    _, J = prob.sensitivities(theta, _segment_starts(X, L, K), c, D)
    Jc = J[:, cols]
    norms = np.linalg.norm(Jc, axis=0)
    S = np.where(norms > 0, 1 / np.where(norms > 0, norms, 1), 1.0)
    cond, collinear = _collinearity(Jc * S, norms, list(range(len(cols))), names, S, cond_max)
    if collinear:
        return HumanOEFit(None, False, cond, collinear, {}, {},
                          f"not run: the record cannot separate the parameters (Fisher information condition "
                          f"number {cond:.3g} >= {cond_max:g})")
    S0 = _segment_starts(X, L, K)
    status, its = "", 0
    for _ in range(passes):
        D = _human_rows(data, c, sig, none, K, L)
        theta, S0, status, it = prob.solve(theta, S0, lbt, ubt, c, D)
        its += it
        if status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level"):
            return HumanOEFit(None, True, cond, [], {}, {}, f"IPOPT did not converge: {status}")
        X, R = prob.simulate(S0[:, 0], theta, c, D)
        R = R[:, :n] * np.vstack([sig["z"], sig["v"], sig.get("zdot", 1.0)])   # unweighted residuals
        sig = {k: max(float(np.sqrt(np.mean(R[i] ** 2))), sig[k] * 1e-6) for i, k in enumerate(sig)}
    D = _human_rows(data, c, sig, none, K, L)
    r, J = prob.sensitivities(theta, S0, c, D)
    nr = prob.nr
    chan = np.tile(np.arange(nr), K * L)
    cov, infl, s2 = gauss_newton_covariance(J, r, cols, chan)
    stderr = np.full(5, np.nan)
    stderr[free] = np.sqrt(np.diag(cov)[:len(free)])
    Rm = r.reshape(nr, K * L, order="F")[:, :n]
    residual = {}
    for i, k in enumerate(sig):
        q, pval = ljung_box(Rm[i], 20)
        residual[k] = {"rms": float(sig[k]), "lag1_autocorrelation": float(autocorrelation(Rm[i], 1)[0]),
                       "ljung_box_p": pval}
    result = OEResult(theta=theta, x0=S0[:, 0].copy(), stderr=stderr, cov=cov[:len(free), :len(free)], free=free,
                      status=status, iterations=its, inflation=infl, sigma=dict(sig))
    hold = {}
    if holdout:
        mask = holdout_mask(n)
        Dm = _human_rows(data, c, sig, mask, K, L)
        th_t, S_t, st_t, _ = prob.solve(theta, S0, lbt, ubt, c, Dm)
        Xt, _ = prob.simulate(S_t[:, 0], th_t, c, Dm)
        zs = Xt[0, :n]
        vs = np.array([float(th_t @ [a, b, cc, Xt[1, i] - b, zs[i] - cc]) for i, (a, b, cc) in
                       enumerate(zip(data.zddot_d, data.zdot_d, data.z_d))])
        e, es = data.z - data.z_d, zs - data.z_d
        hold = {"r2_e": r2(e[mask], es[mask]), "r2_v": r2(data.v[mask], vs[mask]),
                "r2_z": r2(data.z[mask], zs[mask]), "fraction": float(np.mean(mask)),
                "solver": st_t,
                "method": "blocks 3 and 7 of 8 equal blocks of the record left out of a second output-error "
                          "fit and predicted by it (simulated through)"}
    return HumanOEFit(result, True, cond, [], hold, residual, f"IPOPT {status}, {its} iterations")
