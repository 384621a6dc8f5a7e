"""CasADi models of plant (1), human (6), RIO (7)-(8) and their closed loop (13).

Every model is a named :class:`casadi.Function` with named inputs and outputs,
so the same objects serve derivation (Jacobians, averaging), simulation,
verification with an external controller in the loop, and code generation.
Parameters are Function inputs (not baked-in constants): a consumer that needs
numbers calls the Function with them, a consumer that needs symbols calls it
with ``SX`` symbols.

State conventions
-----------------
- plant (1-DOF): ``xp = (z, zdot)``; input force ``f = v + u``.
- RIO (eq. 7 with ``q = pdot``, eq. 13): ``xc = (p1, p2, p1dot, p2dot)``;
  input ``z``; output ``u = g l' Psi(pdot)``.
- closed loop (13): ``x = (z, zdot, p1, p2, p1dot, p2dot)``; input
  ``gamma = v_d - alpha z_d' - beta z_d`` (the human's feedforward seen
  through its feedback gains).
- forced scalar RIO (10): ``xs = (p, pdot)`` with ``x_d = pdot``.

Parameter vectors are ordered as in :data:`PLANT_PARAMS`,
:data:`HUMAN_PARAMS` and :data:`RIO_PARAMS`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = [
    "PLANT_PARAMS",
    "HUMAN_PARAMS",
    "RIO_PARAMS",
    "psi",
    "plant_function",
    "human_function",
    "rio_core_function",
    "rio_function",
    "rio_scalar_function",
    "closed_loop_function",
    "closed_loop_split",
    "L_VECTOR",
]

PLANT_PARAMS = ("m", "d", "k")
HUMAN_PARAMS = ("alpha", "beta")
RIO_PARAMS = ("g", "h", "mu", "varpi")

#: The anti-phase direction ``l = (1, -1)`` of eq. (8).
L_VECTOR = np.array([1.0, -1.0])


def psi(x):
    """The RIO sigmoid ``psi = tanh`` (bounded, increasing, odd; paper Sec. II-B)."""
    return ca.tanh(x)


def _rio_matrices(mu):
    l_vec = ca.DM(L_VECTOR)
    L = -mu * ca.vertcat(ca.horzcat(0, 1), ca.horzcat(1, 0))
    return l_vec, L


def plant_function(n: int = 1) -> ca.Function:
    """Plant (1) / (2.21): ``xdot = F(xp, f; M, D, K)``.

    Parameters
    ----------
    n : int
        Degrees of freedom.  For ``n == 1`` the parameter inputs are the
        scalars ``m, d, k``; otherwise the n x n matrices ``M, D, K``.

    Returns
    -------
    casadi.Function
        ``plant(xp, f, m|M, d|D, k|K) -> xpdot`` with ``xp = (z, zdot)``.
    """
    xp = ca.SX.sym("xp", 2 * n)
    f = ca.SX.sym("f", n)
    M = ca.SX.sym("m" if n == 1 else "M", n, n)
    D = ca.SX.sym("d" if n == 1 else "D", n, n)
    K = ca.SX.sym("k" if n == 1 else "K", n, n)
    z, zdot = xp[:n], xp[n:]
    zddot = ca.solve(M, f - ca.mtimes(D, zdot) - ca.mtimes(K, z)) if n > 1 else (f - D * zdot - K * z) / M
    names = ["m", "d", "k"] if n == 1 else ["M", "D", "K"]
    return ca.Function("plant", [xp, f, M, D, K], [ca.vertcat(zdot, zddot)],
                       ["xp", "f"] + names, ["xpdot"])


def human_function() -> ca.Function:
    """Human motor control (6): ``v = v_d + alpha (z' - z_d') + beta (z - z_d)``.

    Returns
    -------
    casadi.Function
        ``human(z, zdot, zd, zddot_d, vd, alpha, beta) -> v`` where ``zddot_d``
        is the desired velocity ``z_d'`` (named ``zd_dot``).
    """
    z, zdot, zd, zd_dot, vd, alpha, beta = (ca.SX.sym(s) for s in ("z", "zdot", "zd", "zd_dot", "vd", "alpha", "beta"))
    v = vd + alpha * (zdot - zd_dot) + beta * (z - zd)
    return ca.Function("human", [z, zdot, zd, zd_dot, vd, alpha, beta], [v],
                       ["z", "zdot", "zd", "zd_dot", "vd", "alpha", "beta"], ["v"])


def rio_core_function() -> ca.Function:
    """RIO (7)-(8) with the sigmoid outputs ``w = Psi(pdot)`` as an input.

    The RIO is affine in ``(xc, w, z)``; :func:`rio_function` closes
    ``w = Psi(pdot)``.  Keeping ``w`` separate lets the averaging replace
    ``psi'(x_d)`` by ``kappa`` through the chain rule (see
    :mod:`cpgdesign.design.analysis.averaging`).

    Returns
    -------
    casadi.Function
        ``rio_core(xc, w, z, g, h, mu, varpi) -> (xcdot, u)``.
    """
    xc = ca.SX.sym("xc", 4)
    w = ca.SX.sym("w", 2)
    z = ca.SX.sym("z")
    g, h, mu, varpi = (ca.SX.sym(s) for s in RIO_PARAMS)
    l_vec, L = _rio_matrices(mu)
    p, pdot = xc[:2], xc[2:]
    pddot = 2 * varpi * (ca.mtimes(L, w) + h * l_vec * z - pdot) - varpi**2 * p
    u = g * ca.dot(l_vec, w)
    return ca.Function("rio_core", [xc, w, z, g, h, mu, varpi], [ca.vertcat(pdot, pddot), u],
                       ["xc", "w", "z", "g", "h", "mu", "varpi"], ["xcdot", "u"])


def rio_function() -> ca.Function:
    """RIO controller (7)-(8) in the state form of (13).

    ``q = b(s)(L Psi(q) + H z)`` with ``b(s) = 2 varpi s / (s + varpi)^2`` is
    realised with ``q = pdot``::

        pddot = 2 varpi (L Psi(pdot) + h l z - pdot) - varpi^2 p
        u     = g l' Psi(pdot)

    Returns
    -------
    casadi.Function
        ``rio(xc, z, g, h, mu, varpi) -> (xcdot, u)`` with
        ``xc = (p1, p2, p1dot, p2dot)``.
    """
    xc = ca.SX.sym("xc", 4)
    z = ca.SX.sym("z")
    par = [ca.SX.sym(s) for s in RIO_PARAMS]
    xcdot, u = rio_core_function()(xc, psi(xc[2:]), z, *par)
    return ca.Function("rio", [xc, z, *par], [xcdot, u],
                       ["xc", "z", *RIO_PARAMS], ["xcdot", "u"])


def rio_scalar_function() -> ca.Function:
    """Forced RIO on its anti-phase subspace, eq. (10): ``x = b(s)(mu psi(x) + h z)``.

    With ``q = x l`` (the steady state of (7) is anti-phase [19]) the RIO
    reduces to this scalar system; ``x_d = pdot`` on its periodic solution.

    Returns
    -------
    casadi.Function
        ``rio_scalar(xs, z, h, mu, varpi) -> xsdot`` with ``xs = (p, pdot)``.
    """
    xs = ca.SX.sym("xs", 2)
    z, h, mu, varpi = (ca.SX.sym(s) for s in ("z", "h", "mu", "varpi"))
    p, pdot = xs[0], xs[1]
    pddot = 2 * varpi * (mu * psi(pdot) + h * z - pdot) - varpi**2 * p
    return ca.Function("rio_scalar", [xs, z, h, mu, varpi], [ca.vertcat(pdot, pddot)],
                       ["xs", "z", "h", "mu", "varpi"], ["xsdot"])


def _closed_loop(x, w, gamma, plant_par, human_par, rio_par):
    xp, xc = x[:2], x[2:]
    xcdot, u = rio_core_function()(xc, w, xp[0], *rio_par)
    # The human with z_d = 0, z_d' = 0 and v_d = gamma gives the feedback part of (6);
    # its feedforward part is carried by gamma.
    v = human_function()(xp[0], xp[1], 0, 0, gamma, *human_par)
    xpdot = plant_function(1)(xp, v + u, *plant_par)
    return ca.vertcat(xpdot, xcdot)


def _closed_loop_symbols():
    x = ca.SX.sym("x", 6)
    gamma = ca.SX.sym("gamma")
    plant_par = [ca.SX.sym(s) for s in PLANT_PARAMS]
    human_par = [ca.SX.sym(s) for s in HUMAN_PARAMS]
    rio_par = [ca.SX.sym(s) for s in RIO_PARAMS]
    return x, gamma, plant_par, human_par, rio_par


def closed_loop_function() -> ca.Function:
    """Closed loop (13) of plant (1), human (6) and RIO (7), composed from the parts.

    ``m z'' + d z' + k z = v + u`` with ``v = v_d + alpha (z' - z_d') + beta (z - z_d)``
    gives ``z'' = u/m + gamma/m - d_alpha z' - k_beta z`` where
    ``gamma = v_d - alpha z_d' - beta z_d`` is the input of this Function.

    Returns
    -------
    casadi.Function
        ``closed_loop(x, gamma, m, d, k, alpha, beta, g, h, mu, varpi) -> xdot``
        with ``x = (z, zdot, p1, p2, p1dot, p2dot)``.
    """
    x, gamma, pp, hp, rp = _closed_loop_symbols()
    xdot = _closed_loop(x, psi(x[4:6]), gamma, pp, hp, rp)
    names = ["x", "gamma", *PLANT_PARAMS, *HUMAN_PARAMS, *RIO_PARAMS]
    return ca.Function("closed_loop", [x, gamma, *pp, *hp, *rp], [xdot], names, ["xdot"])


def closed_loop_split() -> ca.Function:
    """Closed loop (13) with the sigmoid outputs ``w = Psi(pdot)`` cut out as an input.

    ``xdot = F(x, w, ...)`` is affine in ``(x, w)``; with ``w = Psi(pdot)`` it is
    :func:`closed_loop_function`.  The Jacobian of (13) then factors as
    ``dF/dx + dF/dw diag(psi'(pdot)) S`` with ``S`` selecting ``pdot``, which
    is how :mod:`cpgdesign.design.analysis.averaging` replaces ``psi'(x_d)`` by ``kappa``.

    Returns
    -------
    casadi.Function
        ``closed_loop_split(x, w, gamma, m, d, k, alpha, beta, g, h, mu, varpi) -> xdot``.
    """
    x, gamma, pp, hp, rp = _closed_loop_symbols()
    w = ca.SX.sym("w", 2)
    xdot = _closed_loop(x, w, gamma, pp, hp, rp)
    names = ["x", "w", "gamma", *PLANT_PARAMS, *HUMAN_PARAMS, *RIO_PARAMS]
    return ca.Function("closed_loop_split", [x, w, gamma, *pp, *hp, *rp], [xdot], names, ["xdot"])
