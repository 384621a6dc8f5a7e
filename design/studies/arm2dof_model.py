"""The thesis's two-link arm (4.5)-(4.8) with the human of sec. 5.3.1 and two RIO units, in CasADi.

Model (thesis sec. 4.4.2, eq. 6.2)::

    J(theta) theta'' + Dc(theta) theta'^2 + D(theta) theta' = Bc(theta) f + u

with absolute link angles ``theta = (theta_1, theta_2)``, ``l_i`` the half length of link ``i``
(the centre of mass of link 1 at ``l_1``, of link 2 at ``2 l_1 + l_2``, the tip at
``2 l_1 + 2 l_2``), ``E = [[1, 0], [-1, 1]]``, ``L = diag(l)``, ``M = diag(m)``,
``Lambda = L E^{-2T} M E^{-2} L`` and

- ``J(theta) = J_0 + S Lambda S + C Lambda C`` (``J_0 = diag(J_1, J_2)`` about the centres of mass),
- ``Dc(theta) = S Lambda C - C Lambda S`` (multiplies ``theta'^2`` elementwise),
- ``Bc(theta) = 2 L [[-s1, c1], [-s2, c2]]`` (the transpose of the tip Jacobian, 4.6),
- ``D(theta) = mu Bc Bc'`` (4.8, the virtual viscous load at the tip).

The human (sec. 5.3.1) applies ``Bc f = J(theta_d) theta_d'' + Dc(theta_d) theta_d'^2 +
D(theta_d) theta_d' - u_d(t) + K_alpha (theta' - theta_d') + K_beta (theta - theta_d)``: the
perfect feedforward along the target (minus the RIOs' output ``u_d`` on the target, as the
toolkit's 1-DOF studies take it, :func:`cpgdesign.design.models.feedforward.rio_feedforward`),
plus the feedback of Table 5.4.  ``theta = theta_d`` is then a solution when ``u_d`` is exact.

The two RIO units (:func:`cpgdesign.design.models.rio.rio_function`) see ``z_m = S (theta -
theta_c)`` and apply ``u = T u_m``: ``S = T = I`` for one unit per joint (the thesis),
``S = E' M``, ``T = M E`` for the modal RIO (2.26).  ``theta_c`` (the orbit's centre) only
shifts the RIO's ``p`` (``b(s)`` has a zero at ``s = 0``), so a controller fed ``theta`` itself
has the same ``p'`` and ``u``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from cpgdesign.design.models.rio import RIO_PARAMS, rio_function

__all__ = ["ARM_PARAMS", "arm_matrices", "arm_function", "tip_position", "inverse_kinematics",
           "circle_target", "closed_loop_arm_function", "energy"]

#: Parameter vector of the arm: half lengths, masses, centroidal inertias, tip damping mu.
ARM_PARAMS = ("l1", "l2", "m1", "m2", "J1", "J2", "mu")


def _split(par):
    l1, l2, m1, m2, J1, J2, mu = (par[i] for i in range(7))
    return l1, l2, m1, m2, J1, J2, mu


def arm_matrices(theta, par):
    """``J(theta), Dc(theta), Bc(theta), D(theta)`` of (4.5)-(4.8) for numbers or CasADi symbols.

    Parameters
    ----------
    theta : (2,) array or casadi SX/MX
        Absolute link angles.
    par : sequence of 7
        :data:`ARM_PARAMS`.

    Returns
    -------
    tuple of casadi matrices
        ``(J, Dc, Bc, D)``, each 2 x 2.
    """
    l1, l2, m1, m2, J1, J2, mu = _split(par)
    s = ca.vertcat(ca.sin(theta[0]), ca.sin(theta[1]))
    c = ca.vertcat(ca.cos(theta[0]), ca.cos(theta[1]))
    S, C = ca.diag(s), ca.diag(c)
    L = ca.diag(ca.vertcat(l1, l2))
    E2 = ca.DM([[1.0, 0.0], [2.0, 1.0]])  # E^{-2}
    M = ca.diag(ca.vertcat(m1, m2))
    Lam = L @ E2.T @ M @ E2 @ L
    J = ca.diag(ca.vertcat(J1, J2)) + S @ Lam @ S + C @ Lam @ C
    Dc = S @ Lam @ C - C @ Lam @ S
    Bc = 2 * L @ ca.horzcat(-s, c)
    D = mu * Bc @ Bc.T
    return J, Dc, Bc, D


def arm_function() -> ca.Function:
    """The arm (4.5)/(6.2) as ``arm(x, tau, par) -> xdot``, ``x = (theta, theta')``, ``tau = Bc f + u``."""
    x = ca.SX.sym("x", 4)
    tau = ca.SX.sym("tau", 2)
    par = ca.SX.sym("par", 7)
    th, w = x[:2], x[2:]
    J, Dc, _, D = arm_matrices(th, ca.vertsplit(par))
    acc = ca.solve(J, tau - Dc @ (w * w) - D @ w)
    return ca.Function("arm2dof", [x, tau, par], [ca.vertcat(w, acc)], ["x", "tau", "par"], ["xdot"])


def energy(x, par):
    """Kinetic energy ``(1/2) theta'' J(theta) theta'`` (the arm is horizontal: no potential)."""
    J, _, _, _ = arm_matrices(x[:2], par)
    w = x[2:]
    return 0.5 * ca.dot(w, J @ w)


def tip_position(theta, par):
    """End-tip ``(x, y) = 2 l_1 (c1, s1) + 2 l_2 (c2, s2)`` (the kinematics of (4.6))."""
    l1, l2 = par[0], par[1]
    return ca.vertcat(2 * l1 * ca.cos(theta[0]) + 2 * l2 * ca.cos(theta[1]),
                      2 * l1 * ca.sin(theta[0]) + 2 * l2 * ca.sin(theta[1]))


def inverse_kinematics(x, y, par):
    """Joint angles of an end-tip position, sec. 5.3.1 (link lengths ``2 l_i``, ``atan2`` for ``arctan``)."""
    a1, a2 = 2 * par[0], 2 * par[1]
    r = ca.sqrt(x**2 + y**2)
    gamma = ca.acos((r**2 + a1**2 - a2**2) / (2 * a1 * r))
    th1 = ca.atan2(y, x) - gamma
    th2 = ca.atan2(y - a1 * ca.sin(th1), x - a1 * ca.cos(th1))
    return ca.vertcat(th1, th2)


def circle_target(par, centre, radius: float, period: float) -> ca.Function:
    """The target of sec. 5.3.2 in joint space: ``target(t) -> (theta_d, theta_d', theta_d'')``.

    The tip runs ``centre + radius (cos w t, sin w t)``, ``w = 2 pi / period``; the joint angles
    are its inverse kinematics, their derivatives by CasADi AD in ``t`` (equal to the thesis's
    Jacobian formulas of sec. 5.3.1).
    """
    t = ca.SX.sym("t")
    om = 2 * np.pi / period
    th = inverse_kinematics(centre[0] + radius * ca.cos(om * t), centre[1] + radius * ca.sin(om * t), par)
    dth = ca.jacobian(th, t)
    ddth = ca.jacobian(dth, t)
    return ca.Function("circle_target", [t], [th, dth, ddth], ["t"], ["theta_d", "theta_d_dot", "theta_d_ddot"])


def closed_loop_arm_function(par, K_alpha, K_beta, target: ca.Function, u_d, S, T, theta_c) -> ca.Function:
    """The full closed loop: arm (6.2), human (sec. 5.3.1), two RIO units; ``f(t, x, p) -> xdot``.

    Parameters
    ----------
    par : sequence of 7
        :data:`ARM_PARAMS` (numbers).
    K_alpha, K_beta : (2, 2) arrays
        Table 5.4.
    target : casadi.Function
        :func:`circle_target`.
    u_d : callable
        ``u_d(t) -> (2,)`` the RIOs' output on the target (CasADi-traceable; zeros for none).
    S, T : (2, 2) arrays
        RIO input map ``z_m = S (theta - theta_c)`` and output map ``u = T u_m``.
    theta_c : (2,) array
        The orbit's centre in joint space.

    Returns
    -------
    ode : casadi.Function
        ``arm_loop(t, x[12], p[8]) -> xdot``, ``x = (theta, theta', xc_1, xc_2)``,
        ``p = (g, h, mu, varpi)`` of unit 1 then unit 2 (:data:`cpgdesign.design.models.rio.RIO_PARAMS`).
    signals : casadi.Function
        ``arm_loop_signals(t, x, p) -> (u, v, theta_d)``: RIO force, human joint force ``Bc f``, target.
    """
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 12)
    p = ca.SX.sym("p", 2 * len(RIO_PARAMS))
    th, w = x[:2], x[2:4]
    thd, dthd, ddthd = target(t)
    Jd, Dcd, _, Dd = arm_matrices(thd, par)
    ff = Jd @ ddthd + Dcd @ (dthd * dthd) + Dd @ dthd - ca.vertcat(*[u_d(t)[i] for i in range(2)])
    v = ff + ca.DM(K_alpha) @ (w - dthd) + ca.DM(K_beta) @ (th - thd)
    zm = ca.DM(S) @ (th - ca.DM(theta_c))
    rio = rio_function()
    xcdot, um = [], []
    for i in range(2):
        dxi, ui = rio(x[4 + 4 * i:8 + 4 * i], zm[i], *[p[4 * i + j] for j in range(4)])
        xcdot.append(dxi)
        um.append(ui)
    u = ca.DM(T) @ ca.vertcat(*um)
    xpdot = arm_function()(x[:4], v + u, ca.vertcat(*par))
    xdot = ca.vertcat(xpdot, *xcdot)
    ode = ca.Function("arm_loop", [t, x, p], [xdot], ["t", "x", "p"], ["xdot"])
    signals = ca.Function("arm_loop_signals", [t, x, p], [u, v, thd], ["t", "x", "p"], ["u", "v", "theta_d"])
    return ode, signals
