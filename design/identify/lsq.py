"""Constrained linear least squares from its normal equations, with standard errors: the solver of (19)-(21).

A problem ``min ||b - A x||`` over n rows is reduced, in one pass over row blocks,
to :class:`NormalEquations`: the (p + 1) x (p + 1) triangular factor ``R`` of the
augmented matrix ``[A b]`` (a chunked QR, ``R' R = [A b]' [A b]``), which holds
``H = A' A``, ``g = -A' b`` and the residual of every ``x``,
``||b - A x||^2 = ||R [-x; 1]||^2``.  Nothing of size n is kept: the memory is
that of one block, whatever n.  Working from ``R`` rather than from ``A' A``
itself keeps the condition number of ``A`` (not its square) for the
identifiability test and the standard errors.

:func:`constrained_lstsq_normal` solves the problem with ``x_j = fix_j`` and
bounds as a proxsuite dense QP on ``H`` and ``g`` (p x p), after a collinearity
check on ``R``: a (near) rank-deficient problem without bounds is not given to
proxsuite (which stalls on it, ``PROXQP_MAX_ITER_REACHED``) but solved for its
minimum-norm solution, and any problem proxsuite does not solve is solved by
bounded-variable least squares on ``R``; a rank-deficient one is reported as not
identifiable, with the combinations of parameters that the data cannot separate
(:attr:`LSQFit.collinear`).  No :class:`~cpgdesign.design.errors.NumericalError`
comes from merely collinear data.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from cpgdesign.design.errors import SpecError

__all__ = ["LSQFit", "NormalEquations", "CHUNK_ROWS", "constrained_lstsq", "constrained_lstsq_normal"]

#: Rows per block of the chunked QR (a block of [A b] with p = 5 is 3 MB).
CHUNK_ROWS = 65536
#: Weight (of a unit-norm null vector of the scaled regressors) below which a
#: parameter is not named in a collinear combination.
NULL_WEIGHT_MIN = 0.05


@dataclass(frozen=True)
class NormalEquations:
    """The least-squares problem ``b ~ A x`` reduced to its triangular factor.

    Attributes
    ----------
    R : ndarray, shape (p + 1, p + 1)
        Upper triangular with ``R' R = [A b]' [A b]``.
    n : int
        Number of rows.
    tss : float
        ``sum (b - mean b)^2``.
    """

    R: np.ndarray
    n: int
    tss: float

    @classmethod
    def from_blocks(cls, blocks: Iterable[tuple[np.ndarray, np.ndarray]]) -> "NormalEquations":
        """Accumulate row blocks ``(A_k, b_k)`` (one QR of ``[R; A_k b_k]`` per block).

        The total sum of squares is merged block by block (Chan et al.'s pairwise
        update of the mean and the centred sum of squares).

        Parameters
        ----------
        blocks : iterable of (ndarray (m_k, p), ndarray (m_k,))

        Returns
        -------
        NormalEquations
        """
        R = None
        n, mean, m2 = 0, 0.0, 0.0
        for A, b in blocks:
            A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
            if b.size == 0:
                continue
            Ab = np.column_stack([A, b])
            R = np.linalg.qr(Ab if R is None else np.vstack([R, Ab]), mode="r")
            nb, mb = b.size, float(b.mean())
            d = mb - mean
            m2 += float(np.sum((b - mb) ** 2)) + d * d * n * nb / (n + nb)
            mean += d * nb / (n + nb)
            n += nb
        if R is None:
            raise SpecError("least squares: no data rows")
        q = R.shape[1]
        if R.shape[0] < q:                     # fewer rows than columns: pad to square
            R = np.vstack([R, np.zeros((q - R.shape[0], q))])
        return cls(R=R, n=n, tss=m2)

    @classmethod
    def from_arrays(cls, A: np.ndarray, b: np.ndarray, chunk: int = CHUNK_ROWS) -> "NormalEquations":
        """:meth:`from_blocks` on the rows of ``A`` and ``b`` taken ``chunk`` at a time."""
        A, b = np.asarray(A, dtype=float), np.asarray(b, dtype=float)
        return cls.from_blocks((A[i:i + chunk], b[i:i + chunk]) for i in range(0, b.size, chunk))

    @property
    def p(self) -> int:
        """Number of parameters."""
        return self.R.shape[1] - 1

    @property
    def norms(self) -> np.ndarray:
        """Column norms of ``A``."""
        return np.linalg.norm(self.R[:, :-1], axis=0)

    @property
    def gram(self) -> np.ndarray:
        """``H = A' A``."""
        Ra = self.R[:, :-1]
        return Ra.T @ Ra

    @property
    def atb(self) -> np.ndarray:
        """``A' b`` (so ``g = -A' b``)."""
        return self.R[:, :-1].T @ self.R[:, -1]

    def columns(self, cols: Sequence[int]) -> "NormalEquations":
        """The problem on the columns ``cols`` of ``A`` (a QR of the selected columns of ``R``)."""
        sel = list(cols) + [self.p]
        R = np.linalg.qr(self.R[:, sel], mode="r")
        q = len(sel)
        if R.shape[0] < q:
            R = np.vstack([R, np.zeros((q - R.shape[0], q))])
        return NormalEquations(R=R, n=self.n, tss=self.tss)

    def rss(self, x: np.ndarray) -> float:
        """``||b - A x||^2``, as ``||R [-x; 1]||^2`` (no cancellation: exact to rounding for any x)."""
        r = self.R @ np.r_[-np.asarray(x, dtype=float), 1.0]
        return float(r @ r)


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
        The solver: proxsuite's status, or how a problem proxsuite was not given
        (not identifiable) or did not solve was solved.
    eq_residual : float
        proxsuite's primal residual (equalities and bounds) before the fixed
        coordinates are set to their values (0 when proxsuite was not used).
    fixed : dict
        name -> fixed value.
    collinear : list of dict
        When not identifiable: each combination of free parameters that the data
        cannot separate, as name -> coefficient ``c_j`` of the relation
        ``sum_j c_j a_j ~ 0`` between their regressor columns ``a_j`` (the largest
        ``|c_j|`` is 1; a single name is a zero column).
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
    collinear: list = field(default_factory=list)

    def values(self) -> dict[str, float]:
        """name -> estimate."""
        return {n: float(v) for n, v in zip(self.names, self.x)}

    def to_dict(self) -> dict:
        """JSON form of the fit statistics."""
        se = {n: (None if not math.isfinite(s) else float(s)) for n, s in zip(self.names, self.stderr)}
        return {"rms": self.rms, "r2": self.r2, "stderr": se, "condition": self.condition,
                "identifiable": self.identifiable, "collinear": [dict(c) for c in self.collinear],
                "dof": self.dof,
                "solver": f"proxsuite {self.status}" if self.status.startswith("PROXQP") else self.status,
                "constraint_residual": self.eq_residual, "fixed": dict(self.fixed)}


def constrained_lstsq(A: np.ndarray, b: np.ndarray, names: Sequence[str], fix: Mapping[str, float] | None = None,
                      lower: Mapping[str, float] | None = None, upper: Mapping[str, float] | None = None,
                      cond_max: float = 1e8) -> LSQFit:
    """Solve ``min ||b - A x||`` with ``x_j = fix_j`` and ``lower_j <= x_j <= upper_j``.

    :func:`constrained_lstsq_normal` on :meth:`NormalEquations.from_arrays` ``(A, b)``.

    Parameters
    ----------
    A : ndarray, shape (n, p)
    b : ndarray, shape (n,)
    names, fix, lower, upper, cond_max
        As for :func:`constrained_lstsq_normal` (which also says what is returned and raised).

    Returns
    -------
    LSQFit
    """
    return constrained_lstsq_normal(NormalEquations.from_arrays(A, b), names, fix=fix, lower=lower, upper=upper,
                                    cond_max=cond_max)


def constrained_lstsq_normal(eq: NormalEquations, names: Sequence[str], fix: Mapping[str, float] | None = None,
                             lower: Mapping[str, float] | None = None, upper: Mapping[str, float] | None = None,
                             cond_max: float = 1e8) -> LSQFit:
    """Solve ``min ||b - A x||`` with fixes and bounds from the normal equations ``eq``.

    The columns are scaled to unit norm first (``x = S y``).  The free columns
    (those not fixed) are checked for collinearity on the scaled factor ``R S``:

    * identifiable (condition number below ``cond_max``, no zero column): the QP
      ``min 1/2 y' H_s y + g_s' y`` (``H_s = S A' A S``, ``g_s = -S A' b``), the
      fixes as equalities and the bounds as inequalities, is solved by proxsuite's
      dense QP (p x p); then, with the fixed and active-bound coordinates held,
      the other coordinates are re-solved exactly (least squares on ``R``), which
      removes proxsuite's tolerance.  If proxsuite does not solve it, the same
      problem is solved by bounded-variable least squares (scipy ``bvls``) on ``R``;
    * not identifiable: without bounds proxsuite is not called and ``x`` is the
      minimum-norm solution in the scaled coordinates (SVD of ``R S`` truncated
      at ``1 / cond_max``); with bounds it is proxsuite's (or bvls's) solution, one
      of many.  Either way the standard errors are ``nan`` and
      :attr:`LSQFit.collinear` names the combinations of parameters whose
      regressors are (nearly) dependent.

    Standard errors come from the LS covariance ``s^2 (A_f' A_f)^-1`` of the free
    coordinates not at a bound (SVD of the scaled factor, numpy).

    Parameters
    ----------
    eq : NormalEquations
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
    """
    names = tuple(names)
    fix, lower, upper = dict(fix or {}), dict(lower or {}), dict(upper or {})
    _check_names(names, eq, fix, lower, upper)
    p = len(names)
    norms = eq.norms
    S = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    Rs = eq.R[:, :p] * S
    fidx = [names.index(k) for k in fix]
    bnames = [k for k in names if (k in lower or k in upper) and k not in fix]
    cons = _constraints(names, S, fix, lower, upper, bnames)
    lo_x = np.array([lower.get(k, -np.inf) for k in names])
    hi_x = np.array([upper.get(k, np.inf) for k in names])
    free0 = [j for j in range(p) if j not in fidx]
    cond0, collinear = _collinearity(Rs, norms, free0, names, S, cond_max)
    x, status, eq_res = _solve_scaled(eq, names, S, fix, (lo_x, hi_x), bool(bnames), cons, collinear, cond_max)
    x = np.minimum(np.maximum(x, lo_x), hi_x)   # bounds hold exactly too (proxsuite meets them to eps_abs)
    rss = eq.rss(x)
    active = _active_bounds(names, x, lower, upper, bnames)
    free = [j for j in free0 if j not in active]
    if collinear:
        stderr, cond, ident = np.full(p, np.nan), cond0, False
    else:
        stderr, cond, ident = _standard_errors(Rs, S, norms, free, rss, eq.n, cond_max)
    return LSQFit(names=names, x=x, stderr=stderr, rms=math.sqrt(rss / eq.n),
                  r2=1 - rss / eq.tss if eq.tss > 0 else math.nan, condition=cond, identifiable=ident,
                  dof=eq.n - len(free), status=status, eq_residual=eq_res,
                  fixed={k: float(v) for k, v in fix.items()}, collinear=collinear)


def _check_names(names: tuple, eq: NormalEquations, fix: dict, lower: dict, upper: dict) -> None:
    """Refuse a fixed or bounded name that is not a parameter, and names that do not match the columns."""
    for what, d in (("fix", fix), ("lower", lower), ("upper", upper)):
        for k in d:
            if k not in names:
                raise SpecError(f"{what}: {k} is not a parameter of this model ({', '.join(names)})")
    p = len(names)
    if eq.p != p:
        raise SpecError(f"least squares: {p} names for {eq.p} columns")


def _solve_scaled(eq: NormalEquations, names: tuple, S: np.ndarray, fix: dict, box: tuple, bounded: bool,
                  cons: tuple, collinear: list, cond_max: float) -> tuple[np.ndarray, str, float]:
    """``x`` by the route of :func:`constrained_lstsq_normal` (minimum norm, proxsuite polished, or bvls), the
    fixes exact; with the solver's status and the QP's equality residual."""
    p = len(names)
    Rs, rb = eq.R[:, :p] * S, eq.R[:, p]
    fidx = [names.index(k) for k in fix]
    lo_x, hi_x = box
    free0 = [j for j in range(p) if j not in fidx]
    y_fix = np.zeros(p)
    for j, k in zip(fidx, fix):
        y_fix[j] = fix[k] / S[j]
    eq_res = 0.0
    if collinear and not bounded:
        y = _min_norm(Rs, rb, free0, y_fix, cond_max)
        status = f"minimum-norm (truncated SVD, rcond {1 / cond_max:.3g}): not identifiable"
    else:
        y, status, eq_res = _solve_qp(Rs.T @ Rs, -(Rs.T @ rb), *cons)
        if status != "PROXQP_SOLVED":
            y = _bvls(Rs, rb, free0, y_fix, lo_x / S, hi_x / S)
            status = f"bvls (scipy) on R: proxsuite {status}"
        elif not collinear:
            y = _polish(Rs, rb, y, y_fix, fidx, lo_x / S, hi_x / S)
    x = y * S
    for j, k in zip(fidx, fix):
        x[j] = fix[k]
    return x, status, eq_res


def _active_bounds(names: tuple, x: np.ndarray, lower: dict, upper: dict, bnames: list) -> set:
    """The coordinates at one of their bounds (to 1e-9 relative)."""
    active = set()
    for k in bnames:
        j = names.index(k)
        tol = 1e-9 * max(1.0, abs(x[j]))
        if (k in lower and x[j] - lower[k] <= tol) or (k in upper and upper[k] - x[j] <= tol):
            active.add(j)
    return active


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


def _collinearity(Rs, norms, free, names, S, cond_max) -> tuple[float, list]:
    """Condition number of the scaled free columns and, when it is ``>= cond_max``, the dependent combinations.

    Zero columns come first, one combination each; the right singular vectors of
    the other free columns for singular values ``<= s_max / cond_max`` give the
    rest, each as name -> coefficient on the unscaled regressor, the largest 1.
    """
    if not free:
        return 1.0, []
    zero = [j for j in free if not norms[j] > 0]
    rest = [j for j in free if norms[j] > 0]
    out = [{names[j]: 1.0} for j in zero]
    cond = math.inf if zero else 1.0
    if rest:
        _, sv, Vt = np.linalg.svd(Rs[:, rest], full_matrices=False)
        c = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
        cond = max(cond, c)
        if c >= cond_max:
            for v in _sparse_basis(Vt[sv <= sv[0] / cond_max]):
                coef = v * S[rest]                         # on the unscaled columns
                named = [(rest[i], coef[i]) for i in range(len(rest)) if abs(v[i]) >= NULL_WEIGHT_MIN]
                big = max(named, key=lambda jc: abs(jc[1]))[1]
                out.append({names[j]: float(cj / big) for j, cj in named})
    return cond, out


def _sparse_basis(N: np.ndarray) -> np.ndarray:
    """A basis of the row space of ``N`` in reduced row echelon form (Gauss-Jordan, full pivoting), rows of max 1.

    A null space of dimension > 1 has no preferred basis from the SVD; in this
    one each row is zero at the other rows' pivots, so that e.g. the null space
    of ``[z_d'', z_d, z - z_d]`` with ``z = c z_d`` for a sinusoid comes out as
    the two pairs (``z_d''``, ``z_d``) and (``z_d``, ``z - z_d``).
    """
    N = np.array(N, dtype=float)
    d = N.shape[0]
    free_rows, free_cols = list(range(d)), list(range(N.shape[1]))
    for _ in range(d):
        sub = np.abs(N[np.ix_(free_rows, free_cols)])
        r, c = np.unravel_index(np.argmax(sub), sub.shape)
        r, c = free_rows[r], free_cols[c]
        N[r] /= N[r, c]
        for q in range(d):
            if q != r:
                N[q] -= N[q, c] * N[r]
        free_rows.remove(r)
        free_cols.remove(c)
    return N / np.max(np.abs(N), axis=1, keepdims=True)


def _min_norm(Rs, rb, free, y_fix, cond_max) -> np.ndarray:
    """Minimum-norm least squares in the scaled free coordinates (fixed ones at ``y_fix``), SVD truncated at ``1 / cond_max``."""
    y = y_fix.copy()
    if free:
        rhs = rb - Rs @ y_fix
        y[free] = np.linalg.lstsq(Rs[:, free], rhs, rcond=1.0 / cond_max)[0]
    return y


def _polish(Rs, rb, y, y_fix, fidx, lo, hi) -> np.ndarray:
    """Re-solve the coordinates not fixed and not at a bound exactly (least squares on ``R``), others held.

    proxsuite's solution fixes the active set; the exact solution on it replaces
    proxsuite's (tolerance-limited) one unless it leaves the bounds, when
    proxsuite's is kept.
    """
    p = y.size
    held = set(fidx)
    for j in range(p):
        tol = 1e-9 * max(1.0, abs(y[j]))
        if j not in held and (y[j] - lo[j] <= tol or hi[j] - y[j] <= tol):
            held.add(j)
    free = [j for j in range(p) if j not in held]
    if not free:
        return y
    z = np.where(np.isin(np.arange(p), fidx), y_fix, np.clip(y, lo, hi))
    rest = [j for j in range(p) if j in held]
    rhs = rb - Rs[:, rest] @ z[rest]
    z[free] = np.linalg.lstsq(Rs[:, free], rhs, rcond=None)[0]
    if np.all(z[free] >= lo[free]) and np.all(z[free] <= hi[free]):
        return z
    return y


def _bvls(Rs, rb, free, y_fix, lo, hi) -> np.ndarray:
    """Bounded-variable least squares on ``R`` (scipy ``lsq_linear``, method ``bvls``): proxsuite's fallback."""
    from scipy.optimize import lsq_linear

    y = y_fix.copy()
    if free:
        res = lsq_linear(Rs[:, free], rb - Rs @ y_fix, bounds=(lo[free], hi[free]), method="bvls", tol=1e-14)
        y[free] = res.x
    return y


def _solve_qp(H, g, Aeq, beq, C, lo, hi) -> tuple[np.ndarray, str, float]:
    """``min 1/2 y' H y + g' y`` s.t. ``Aeq y = beq``, ``lo <= C y <= hi`` with proxsuite's dense QP.

    Returns proxsuite's solution, its status name and its primal residual; the
    caller handles a status other than ``PROXQP_SOLVED``.  A (near) singular H
    (collinear regressors) can stall proxsuite: then it is retried once with a
    Tikhonov term ``1e-10 I`` on the unit-norm columns.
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
    return np.array(qp.results.x), status, float(qp.results.info.pri_res)


def _standard_errors(Rs, S, norms, free, rss: float, n: int, cond_max: float) -> tuple[np.ndarray, float, bool]:
    """LS standard errors of the free coordinates (numpy SVD of the scaled factor), condition number, identifiability."""
    p = Rs.shape[1]
    stderr = np.full(p, np.nan)
    if not free:
        return stderr, 1.0, True
    _, sv, Vt = np.linalg.svd(Rs[:, free], full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    ident = bool(cond < cond_max and np.all(norms[free] > 0))
    dof = n - len(free)
    if dof > 0 and ident:
        # cov = s^2 (Af^T Af)^-1 = s^2 V diag(1/sv^2) V^T in the scaled coordinates
        var_s = (rss / dof) * np.sum((Vt / sv[:, None]) ** 2, axis=0)
        stderr[free] = np.sqrt(var_s) * S[free]
    return stderr, cond, ident
