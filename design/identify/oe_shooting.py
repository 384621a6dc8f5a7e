"""The multiple-shooting output-error NLP of a fixed shape (:class:`ShootingProblem`), cached per model and
shape (:func:`shooting_problem`), and the segment layout of a record (:func:`segment_layout`).

The problem and its sensitivities are described in :mod:`cpgdesign.design.identify.output_error`, whose
fits use it; every public name here is importable from there as well.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["SEGMENT_STEPS", "SEGMENT_BUCKET", "segment_layout", "ShootingProblem", "shooting_problem"]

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


def _segment_starts(X: np.ndarray, L: int, K: int) -> np.ndarray:
    """The shooting nodes of a simulation: its state at the start of each of the ``K`` segments of ``L`` steps."""
    return X[:, ::L][:, :K]
