"""Averaged linearization of the RIO closed loop, its characteristic polynomial and Routh conditions.

Derivation (paper Sec. II-C, proof of Theorem 2), every step done by CasADi:

1. The closed loop (13) is ``xdot = F(x, w)`` with ``w = Psi(pdot)``
   (:func:`~cpgdesign.design.models.rio.closed_loop_split`); ``F`` is affine in
   ``(x, w)``.  Its linearization about ``(z_d, p_d)`` is, by the chain rule,
   ``A(t) = dF/dx + dF/dw diag(psi'(pdot_d)) dpdot/dx``, i.e. (15), with the
   slopes ``psi'(pdot_d)`` entering affinely.
2. On the anti-phase orbit both slopes equal ``psi'(x_d(t))``; averaging over a
   period replaces them by ``kappa = mean psi'(x_d)``: ``A_bar = A(kappa, kappa)``.
3. ``g`` is eliminated with (11a), ``g = delta (varpi^2 - omega_d^2) / (4 h varpi kappa)``,
   and ``mu kappa`` with ``1 - zeta``.
4. ``p(lambda) = det(lambda I - A_bar)`` and its coefficients come from
   ``casadi.det`` and ``casadi.poly_coeff``.  After step 3 the polynomial no
   longer depends on ``h`` or ``kappa``: ``kappa`` cancels entry by entry, and
   ``h`` only scales the controller states (the similarity
   ``diag(1, 1, h, h, h, h)`` removes it), so both are set to 1 exactly.  The
   tests check this independence numerically and check the result against the
   factorisation (27) with SymPy.
5. The Routh array of ``p`` (:mod:`cpgdesign.design.analysis.routh`) gives the
   stability conditions as CasADi expressions.

The resulting :class:`AveragedModel` holds the expressions and batched
numerical Functions of the nine scalars :data:`AVERAGED_ARGS`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from cpgdesign.design.models import rio as models
from cpgdesign.design.analysis.routh import routh_first_column

__all__ = [
    "AVERAGED_ARGS",
    "AveragedModel",
    "averaged_model",
    "linearization_function",
    "slope_linearization_function",
    "max_real_root",
    "fastest_rate",
]

#: Arguments of the averaged polynomial, in this order.
AVERAGED_ARGS = ("zeta", "delta", "varpi", "omega_d", "m", "d", "k", "alpha", "beta")


def slope_linearization_function() -> ca.Function:
    """Linearization (15) of (13) with the sigmoid slopes as inputs.

    Returns
    -------
    casadi.Function
        ``A_slope(slope[2], m, d, k, alpha, beta, g, h, mu, varpi) -> A[6x6]``:
        the Jacobian of (13) when ``psi'(pdot_i) = slope_i``.  It does not depend
        on the state (checked when built), only on the slopes.
    """
    split = models.closed_loop_split()
    x = ca.SX.sym("x", 6)
    w = ca.SX.sym("w", 2)
    gamma = ca.SX.sym("gamma")
    par = [ca.SX.sym(n) for n in (*models.PLANT_PARAMS, *models.HUMAN_PARAMS, *models.RIO_PARAMS)]
    slope = ca.SX.sym("slope", 2)
    F = split(x, w, gamma, *par)
    dFdx = ca.jacobian(F, x)
    dFdw = ca.jacobian(F, w)
    if ca.depends_on(ca.vertcat(ca.vec(dFdx), ca.vec(dFdw)), ca.vertcat(x, w, gamma)):
        raise AssertionError("closed loop (13) is expected to be affine in (x, w)")
    dpdot_dx = ca.jacobian(x[4:6], x)
    A = dFdx + ca.mtimes([dFdw, ca.diag(slope), dpdot_dx])
    names = ["slope", *models.PLANT_PARAMS, *models.HUMAN_PARAMS, *models.RIO_PARAMS]
    return ca.Function("A_slope", [slope, *par], [A], names, ["A"])


def linearization_function() -> ca.Function:
    """Jacobian of (13) with respect to the state, straight from the nonlinear model.

    Returns
    -------
    casadi.Function
        ``A_full(x, m, d, k, alpha, beta, g, h, mu, varpi) -> A[6x6]``; along the
        orbit ``x = (z_d, z_d', p_d, pdot_d)`` it is ``A(t)`` of (14)-(15).
    """
    cl = models.closed_loop_function()
    x = ca.SX.sym("x", 6)
    gamma = ca.SX.sym("gamma")
    par = [ca.SX.sym(n) for n in (*models.PLANT_PARAMS, *models.HUMAN_PARAMS, *models.RIO_PARAMS)]
    A = ca.jacobian(cl(x, gamma, *par), x)
    if ca.depends_on(A, gamma):
        raise AssertionError("the linearization of (13) must not depend on the human feedforward")
    names = ["x", *models.PLANT_PARAMS, *models.HUMAN_PARAMS, *models.RIO_PARAMS]
    return ca.Function("A_full", [x, *par], [A], names, ["A"])


@dataclass(frozen=True)
class AveragedModel:
    """The averaged matrix, its characteristic polynomial and Routh conditions.

    Attributes
    ----------
    symbols : dict of str to casadi.SX
        The scalar symbols :data:`AVERAGED_ARGS`, plus ``lam`` (the polynomial variable).
    A_bar : casadi.SX
        6 x 6 averaged matrix after eliminating ``g`` (11a) and ``mu kappa``.
    coeffs : list of casadi.SX
        Coefficients of ``det(lam I - A_bar)`` in descending powers (7 entries).
    routh : list of casadi.SX
        First column of the Routh array (7 entries; Hurwitz iff all > 0).
    coeff_function : casadi.Function
        ``averaged_poly(zeta, delta, varpi, omega_d, m, d, k, alpha, beta) -> coeffs[7]``.
    routh_function : casadi.Function
        ``averaged_routh(...) -> routh[7]``, same inputs.
    A_bar_function : casadi.Function
        ``averaged_A(...) -> A_bar[6x6]``, same inputs.
    """

    symbols: dict
    A_bar: ca.SX
    coeffs: list
    routh: list
    coeff_function: ca.Function
    routh_function: ca.Function
    A_bar_function: ca.Function

    @property
    def args(self) -> list:
        """The input symbols in :data:`AVERAGED_ARGS` order."""
        return [self.symbols[n] for n in AVERAGED_ARGS]

    def evaluate(self, which: str, **values) -> np.ndarray:
        """Evaluate coefficients or Routh entries, batched over array arguments.

        Parameters
        ----------
        which : {"coeffs", "routh"}
        **values : float or array_like
            One value (or a 1-D array, all of one length N) per name in
            :data:`AVERAGED_ARGS`.

        Returns
        -------
        ndarray, shape (7,) or (7, N)
        """
        fun = {"coeffs": self.coeff_function, "routh": self.routh_function}[which]
        missing = [n for n in AVERAGED_ARGS if n not in values]
        if missing:
            raise TypeError(f"missing values for {', '.join(missing)}")
        arrays = [np.atleast_1d(np.asarray(values[n], dtype=float)) for n in AVERAGED_ARGS]
        N = max(a.size for a in arrays)
        if any(a.size not in (1, N) for a in arrays):
            raise ValueError("array arguments must all have the same length")
        if N == 1:
            return np.array(fun(*[float(a[0]) for a in arrays])).ravel()
        rows = [np.broadcast_to(a, (N,)).reshape(1, N) for a in arrays]
        return np.array(_mapped(fun, N)(*rows))


#: The batch maps of :meth:`AveragedModel.evaluate` (:func:`~cpgdesign.design.analysis.batch.derived`): the scans
#: repeat their grid's sizes, and building a map cost more than evaluating it.
_MAPS: dict = {}


def _mapped(fun: ca.Function, N: int) -> ca.Function:
    """``fun.map(N, "serial")``, kept for the last 32 ``(fun, N)``."""
    from cpgdesign.design.analysis.batch import derived

    return derived(_MAPS, fun, N, lambda f, n: f.map(n, "serial"))


@lru_cache(maxsize=1)
def averaged_model() -> AveragedModel:
    """Derive the averaged polynomial (27) and its Routh conditions with CasADi.

    Returns
    -------
    AveragedModel
        Cached: the derivation runs once per process.
    """
    A_slope = slope_linearization_function()
    sym = {n: ca.SX.sym(n) for n in AVERAGED_ARGS}
    kappa = ca.SX.sym("kappa")
    h = ca.SX.sym("h")
    zeta, delta, varpi, omega_d = sym["zeta"], sym["delta"], sym["varpi"], sym["omega_d"]
    g = delta * (varpi**2 - omega_d**2) / (4 * h * varpi * kappa)  # (11a) solved for g
    mu = (1 - zeta) / kappa  # zeta := 1 - mu kappa
    A_bar = A_slope(ca.vertcat(kappa, kappa), sym["m"], sym["d"], sym["k"], sym["alpha"], sym["beta"],
                    g, h, mu, varpi)
    lam = ca.SX.sym("lam")
    charpoly = ca.det(lam * ca.SX.eye(6) - A_bar)
    coeffs = ca.poly_coeff(charpoly, lam)
    # Independent of h and kappa after the elimination (see module docstring): set both to 1.
    coeffs = ca.substitute(coeffs, ca.vertcat(h, kappa), ca.DM([1.0, 1.0]))
    A_bar_hk = ca.substitute(A_bar, ca.vertcat(h, kappa), ca.DM([1.0, 1.0]))
    coeff_list = [coeffs[i] for i in range(coeffs.numel())]
    routh = routh_first_column(coeff_list)
    args = [sym[n] for n in AVERAGED_ARGS]
    names = list(AVERAGED_ARGS)
    coeff_fun = ca.Function("averaged_poly", args, [ca.vertcat(*coeff_list)], names, ["coeffs"])
    routh_fun = ca.Function("averaged_routh", args, [ca.vertcat(*routh)], names, ["routh"])
    A_fun = ca.Function("averaged_A", args, [A_bar_hk], names, ["A_bar"])
    symbols = dict(sym, lam=lam, h=h, kappa=kappa)
    return AveragedModel(symbols=symbols, A_bar=A_bar_hk, coeffs=coeff_list, routh=routh,
                         coeff_function=coeff_fun, routh_function=routh_fun, A_bar_function=A_fun)


def max_real_root(coeffs: np.ndarray) -> np.ndarray:
    """Largest real part of the roots of one or many polynomials, in one batched call.

    Parameters
    ----------
    coeffs : ndarray, shape (n + 1,) or (n + 1, N)
        Coefficients in descending powers, leading coefficient nonzero.

    Returns
    -------
    float or ndarray, shape (N,)
        ``max Re(root)`` of each polynomial, from the eigenvalues of its
        companion matrix (``numpy.linalg.eigvals`` on the stacked matrices).
    """
    c = np.asarray(coeffs, dtype=float)
    single = c.ndim == 1
    c = c.reshape(c.shape[0], -1)
    n = c.shape[0] - 1
    N = c.shape[1]
    comp = np.zeros((N, n, n))
    comp[:, 0, :] = -(c[1:] / c[0]).T
    comp[:, np.arange(1, n), np.arange(n - 1)] = 1.0
    re = np.linalg.eigvals(comp).real.max(axis=1)
    return float(re[0]) if single else re


@lru_cache(maxsize=1)
def _slope_function_mapped():
    return slope_linearization_function()


def fastest_rate(m, d, k, alpha, beta, delta, varpi, mu, omega) -> np.ndarray:
    """Largest eigenvalue modulus of the linearization (15) of (13), over the sigmoid slopes.

    The rate an explicit integrator of the closed loop has to resolve.  The slopes
    ``psi'(pdot_i)`` lie in ``(0, 1]``; the largest modulus over the corners ``{0, 1}^2`` of
    the slope square is taken, with ``g`` of (11a) at ``kappa = 1`` and ``h = 1`` (only
    ``g h`` enters the loop, the similarity ``diag(1, 1, h, h, h, h)`` removes ``h``).

    Parameters
    ----------
    m, d, k, alpha, beta, delta, varpi, mu, omega : float or array_like
        Plant (1), human (6), RIO and target frequency; arrays (all of one length N or
        scalars) give one rate per point.

    Returns
    -------
    float or ndarray, shape (N,)
        The rate (1/time; divide by ``omega`` for the rate per radian of the target).
    """
    args = [np.atleast_1d(np.asarray(v, dtype=float)) for v in (m, d, k, alpha, beta, delta, varpi, mu, omega)]
    N = max(a.size for a in args)
    m, d, k, alpha, beta, delta, varpi, mu, omega = (np.broadcast_to(a, (N,)) for a in args)
    with np.errstate(all="ignore"):
        g = delta * (varpi**2 - omega**2) / (4 * varpi)
    fun = _slope_function_mapped().map(N, "serial")
    rate = np.zeros(N)
    for slopes in ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0)):
        s = np.tile(np.array(slopes).reshape(2, 1), (1, N))
        A = np.asarray(fun(s, m, d, k, alpha, beta, g, np.ones(N), mu, varpi)).reshape(6, N, 6).transpose(1, 0, 2)
        finite = np.all(np.isfinite(A), axis=(1, 2))
        r = np.full(N, np.inf)
        if finite.any():
            r[finite] = np.abs(np.linalg.eigvals(A[finite])).max(axis=1)
        rate = np.maximum(rate, r)
    return float(rate[0]) if N == 1 and all(a.size == 1 for a in args) else rate
