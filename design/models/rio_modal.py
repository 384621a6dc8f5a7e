"""The multi-DOF RIO (thesis 2.26) and its n-DOF closed loop as named CasADi Functions.

One :func:`~cpgdesign.design.models.rio.rio_function` per mode, multiplexed through the
modal basis ``E`` of :func:`~cpgdesign.design.models.modal.modal_basis`:
``z_m = E' M z`` (``= E^{-1} z`` for ``E' M E = I``), ``RIO_i(z_m,i) -> u_m,i`` and
``u = M E u_m``.  ``E`` and ``M`` are Function inputs, so one Function serves every
plant of the same size (design, code generation and co-simulation).
"""

from __future__ import annotations

import casadi as ca

from cpgdesign.design.models.rio import plant_function, rio_function

__all__ = ["rio_multi_function", "closed_loop_multi_function"]


def _mode_symbols(n: int) -> tuple:
    """The per-mode RIO parameters ``g, h, mu, varpi`` as SX vectors of length ``n``."""
    return tuple(ca.SX.sym(s, n) for s in ("g", "h", "mu", "varpi"))


def rio_multi_function(n: int) -> ca.Function:
    """The multiplexed controller (2.26) as a named CasADi Function.

    ``z_m = E' M z`` (``= E^{-1} z`` for ``E' M E = I``), one
    :func:`~cpgdesign.design.models.rio.rio_function` per mode on ``z_m,i``, and
    ``u = M E u_m``.

    Parameters
    ----------
    n : int
        Degrees of freedom.

    Returns
    -------
    casadi.Function
        ``rio_multi(xc[4n], z[n], g[n], h[n], mu[n], varpi[n], E[n x n], M[n x n]) -> (xcdot[4n], u[n])``
        with ``xc = (xc_1, .., xc_n)``, ``xc_i = (p1, p2, p1dot, p2dot)`` of mode i.
    """
    xc = ca.SX.sym("xc", 4 * n)
    z = ca.SX.sym("z", n)
    g, h, mu, varpi = _mode_symbols(n)
    E = ca.SX.sym("E", n, n)
    M = ca.SX.sym("M", n, n)
    zm = ca.mtimes(ca.mtimes(E.T, M), z)
    rio = rio_function()
    xcdot, um = [], []
    for i in range(n):
        dxi, ui = rio(xc[4 * i:4 * i + 4], zm[i], g[i], h[i], mu[i], varpi[i])
        xcdot.append(dxi)
        um.append(ui)
    u = ca.mtimes(ca.mtimes(M, E), ca.vertcat(*um))
    return ca.Function("rio_multi", [xc, z, g, h, mu, varpi, E, M], [ca.vertcat(*xcdot), u],
                       ["xc", "z", "g", "h", "mu", "varpi", "E", "M"], ["xcdot", "u"])


def closed_loop_multi_function(n: int) -> ca.Function:
    """Full n-DOF closed loop: plant (2.21) with ``f = v + u`` and the controller (2.26).

    The human force ``v`` is an input (open-loop human: ``v(t) = v_o(t) - u_d(t)``,
    or an external model), so the same Function serves derivation, simulation
    and verification with another controller in the loop.

    Parameters
    ----------
    n : int
        Degrees of freedom of the plant (and modes of the controller).

    Returns
    -------
    casadi.Function
        ``closed_loop_multi(x[6n], v[n], M, D, K, g, h, mu, varpi, E) -> xdot`` with
        ``x = (z[n], zdot[n], xc[4n])``.
    """
    x = ca.SX.sym("x", 6 * n)
    v = ca.SX.sym("v", n)
    M, D, K, E = (ca.SX.sym(s, n, n) for s in ("M", "D", "K", "E"))
    g, h, mu, varpi = _mode_symbols(n)
    xp, xc = x[:2 * n], x[2 * n:]
    xcdot, u = rio_multi_function(n)(xc, xp[:n], g, h, mu, varpi, E, M)
    xpdot = plant_function(n)(xp, v + u, M, D, K)
    return ca.Function("closed_loop_multi", [x, v, M, D, K, g, h, mu, varpi, E], [ca.vertcat(xpdot, xcdot)],
                       ["x", "v", "M", "D", "K", "g", "h", "mu", "varpi", "E"], ["xdot"])
