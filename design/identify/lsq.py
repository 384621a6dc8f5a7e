"""Constrained linear least squares as a QP (proxsuite), with standard errors: the solver of (19)-(21).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from cpgdesign.design.errors import NumericalError, SpecError

__all__ = ["LSQFit", "constrained_lstsq"]


@dataclass
class LSQFit:
    """A least-squares fit ``b ~ A x`` with some coordinates fixed or bounded.

    Attributes
    ----------
    names : tuple of str
    x : ndarray
        Estimate (fixed coordinates hold their values exactly).
    stderr : ndarray
        Standard errors from the LS covariance ``s^2 (A_f^T A_f)^-1`` of the free
        coordinates (``nan`` for fixed ones, ones at an active bound, and all of
        them when the fit is not identifiable).
    rms : float
        RMS of the residual ``b - A x``.
    r2 : float
        ``1 - RSS / sum (b - mean b)^2``.
    condition : float
        Condition number of the column-scaled matrix of the free coordinates.
    identifiable : bool
        ``condition`` below the limit and no zero column among the free coordinates.
    dof : int
        ``n - (number of free coordinates)``.
    status : str
        proxsuite's solver status.
    eq_residual : float
        proxsuite's primal residual (equalities and bounds) before the fixed
        coordinates are set to their values.
    """

    names: tuple
    x: np.ndarray
    stderr: np.ndarray
    rms: float
    r2: float
    condition: float
    identifiable: bool
    dof: int
    status: str
    eq_residual: float
    fixed: dict = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        """name -> estimate."""
        return {n: float(v) for n, v in zip(self.names, self.x)}

    def to_dict(self) -> dict:
        """JSON form of the fit statistics."""
        se = {n: (None if not math.isfinite(s) else float(s)) for n, s in zip(self.names, self.stderr)}
        return {"rms": self.rms, "r2": self.r2, "stderr": se, "condition": self.condition,
                "identifiable": self.identifiable, "dof": self.dof, "solver": f"proxsuite {self.status}",
                "constraint_residual": self.eq_residual, "fixed": dict(self.fixed)}


def constrained_lstsq(A: np.ndarray, b: np.ndarray, names: Sequence[str], fix: Mapping[str, float] | None = None,
                      lower: Mapping[str, float] | None = None, upper: Mapping[str, float] | None = None,
                      cond_max: float = 1e8) -> LSQFit:
    """Solve ``min ||b - A x||`` with ``x_j = fix_j`` and ``lower_j <= x_j <= upper_j`` as a proxsuite dense QP.

    The columns are scaled to unit norm first (``x = S y``), the QP is
    ``min 1/2 y^T (A S)^T (A S) y - b^T A S y`` with the fixes as equalities and the
    bounds as inequalities.  After the solve the fixed coordinates are set to their
    values and bounded ones clipped to their bounds (each constraint is on one
    coordinate, so this moves x by at most proxsuite's residual, which is
    reported).  Standard errors come from the LS
    covariance of the free coordinates (hand-written with numpy SVD); they ignore
    active bounds (reported as ``nan`` there).

    Parameters
    ----------
    A : ndarray, shape (n, p)
    b : ndarray, shape (n,)
    names : sequence of str, length p
    fix, lower, upper : mapping name -> float, optional
    cond_max : float
        Identifiability limit on the condition number.

    Returns
    -------
    LSQFit

    Raises
    ------
    SpecError
        A fixed or bounded name is not a parameter of this model, or the bounds are empty.
    NumericalError
        proxsuite did not solve the QP.
    """
    names = tuple(names)
    fix, lower, upper = dict(fix or {}), dict(lower or {}), dict(upper or {})
    for what, d in (("fix", fix), ("lower", lower), ("upper", upper)):
        for k in d:
            if k not in names:
                raise SpecError(f"{what}: {k} is not a parameter of this model ({', '.join(names)})")
    n, p = A.shape
    norms = np.linalg.norm(A, axis=0)
    S = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    As = A * S
    fidx = [names.index(k) for k in fix]
    bnames = [k for k in names if (k in lower or k in upper) and k not in fix]
    y, status, eq_res = _solve_qp(As.T @ As, -(As.T @ b), *_constraints(names, S, fix, lower, upper, bnames))
    x = y * S
    for j, k in zip(fidx, fix):
        x[j] = fix[k]
    for k in bnames:                   # bounds hold exactly too (proxsuite meets them to eps_abs)
        j = names.index(k)
        x[j] = min(max(x[j], lower.get(k, -np.inf)), upper.get(k, np.inf))
    r = b - A @ x
    rss = float(r @ r)
    tss = float(np.sum((b - b.mean()) ** 2))
    active = set()
    for k in bnames:
        j = names.index(k)
        tol = 1e-9 * max(1.0, abs(x[j]))
        if (k in lower and x[j] - lower[k] <= tol) or (k in upper and upper[k] - x[j] <= tol):
            active.add(j)
    free = [j for j in range(p) if j not in fidx and j not in active]
    stderr, cond, ident = _standard_errors(As, S, norms, free, rss, cond_max)
    dof = n - len(free)
    return LSQFit(names=names, x=x, stderr=stderr, rms=math.sqrt(rss / n), r2=1 - rss / tss if tss > 0 else math.nan,
                  condition=cond, identifiable=ident, dof=dof, status=status, eq_residual=eq_res,
                  fixed={k: float(v) for k, v in fix.items()})


def _constraints(names, S, fix, lower, upper, bnames) -> tuple:
    """Equalities (the fixes) and box rows (the bounds) of the QP, in the scaled coordinates ``y = x / S``."""
    p = len(names)
    fidx = [names.index(k) for k in fix]
    Aeq = np.zeros((len(fidx), p))
    beq = np.zeros(len(fidx))
    for r, (j, k) in enumerate(zip(fidx, fix)):
        Aeq[r, j] = 1.0
        beq[r] = fix[k] / S[j]
    C = np.zeros((len(bnames), p))
    lo = np.full(len(bnames), -np.inf)
    hi = np.full(len(bnames), np.inf)
    for r, k in enumerate(bnames):
        j = names.index(k)
        C[r, j] = 1.0
        if k in lower:
            lo[r] = lower[k] / S[j]
        if k in upper:
            hi[r] = upper[k] / S[j]
        if lo[r] > hi[r]:
            raise SpecError(f"bounds: lower > upper for {k}")
    return Aeq, beq, C, lo, hi


def _solve_qp(H, g, Aeq, beq, C, lo, hi) -> tuple[np.ndarray, str, float]:
    """``min 1/2 y' H y + g' y`` s.t. ``Aeq y = beq``, ``lo <= C y <= hi`` with proxsuite's dense QP.

    Zero columns with no fix would make H singular in that coordinate: proxsuite still
    returns a (minimum-change) solution; identifiability reports it.  A (near) singular H
    (collinear regressors) can stall proxsuite: then retry with a Tikhonov term 1e-10 I on
    the unit-norm columns (a minimum-norm-like solution).
    """
    import proxsuite

    p = H.shape[0]
    neq, nin = Aeq.shape[0], C.shape[0]
    for reg in (0.0, 1e-10):
        qp = proxsuite.proxqp.dense.QP(p, neq, nin)
        qp.settings.eps_abs = 1e-12
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = 10000
        qp.init(H + reg * np.eye(p), g, Aeq if neq else None, beq if neq else None, C if nin else None,
                lo if nin else None, hi if nin else None)
        qp.solve()
        if qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            break
    status = str(qp.results.info.status).rsplit(".", 1)[-1]
    if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        raise NumericalError(f"least squares QP not solved by proxsuite ({status}); check the data for "
                             f"constant or collinear columns, or fix more parameters")
    return np.array(qp.results.x), status, float(qp.results.info.pri_res)


def _standard_errors(As, S, norms, free, rss: float, cond_max: float) -> tuple[np.ndarray, float, bool]:
    """LS standard errors of the free coordinates (numpy SVD, hand-written), condition number, identifiability."""
    n, p = As.shape
    stderr = np.full(p, np.nan)
    if not free:
        return stderr, 1.0, True
    Af = As[:, free]
    _, sv, Vt = np.linalg.svd(Af, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    ident = bool(cond < cond_max and np.all(norms[free] > 0))
    dof = n - len(free)
    if dof > 0 and ident:
        # cov = s^2 (Af^T Af)^-1 = s^2 V diag(1/sv^2) V^T in the scaled coordinates
        var_s = (rss / dof) * np.sum((Vt / sv[:, None]) ** 2, axis=0)
        stderr[free] = np.sqrt(var_s) * S[free]
    return stderr, cond, ident
