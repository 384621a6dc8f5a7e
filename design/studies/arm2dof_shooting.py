"""Periodic orbits of a ``T``-periodic ODE ``xdot = f(t, x, p)`` on CVODES (the nonlinear arm loop of
``study thesis_arm2dof``): Newton shooting on the period map with its sensitivities (:func:`newton_shooting`),
multiple shooting for strongly unstable loops (:func:`multiple_shooting`), each with the monodromy, and the
CVODES simulation (:func:`simulate`).

Both shootings run on :mod:`cpgdesign.design.analysis.shooting`; every public name here is importable from
:mod:`cpgdesign.design.studies.arm2dof_design` as well.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.shooting import (cvodes_flow, cvodes_integrator, cyclic_defect, newton_rootfinder,
                                                solve_shooting)
from cpgdesign.design.analysis.shooting import newton_shooting as _newton_shooting
from cpgdesign.design.errors import NumericalError

__all__ = ["ShootingOrbit", "newton_shooting", "multiple_shooting", "newton_grid", "simulate", "cvodes_flow"]


@dataclass
class ShootingOrbit:
    """A periodic orbit of ``xdot = f(t, x, p)`` from :func:`newton_shooting`."""

    t: np.ndarray
    x: np.ndarray
    period: float
    monodromy: np.ndarray
    multipliers: np.ndarray
    residual: float
    iterations: int
    params: np.ndarray


def _sorted(z):
    z = np.asarray(z)
    return z[np.argsort(-np.abs(z), kind="stable")]


def newton_shooting(ode: ca.Function, x0, period: float, params, *, samples: int = 400, tol: float = 1e-10,
                    max_iter: int = 12, flow: ca.Function | None = None) -> ShootingOrbit:
    """Periodic orbit of a ``T``-periodic ODE by Newton shooting on the CVODES period map.

    :func:`cpgdesign.design.analysis.shooting.newton_shooting` on the period map of CasADi's
    CVODES integrator with its forward sensitivities ``Phi = dx(T)/dx0`` (the monodromy,
    :func:`cpgdesign.design.analysis.shooting.cvodes_flow`), stopping at
    ``|x(T) - x0| <= 1e-10 max(1, |x0|)``; the toolkit's
    :func:`cpgdesign.design.analysis.orbit.periodic_orbit` does the same with RK4 and CasADi's
    rootfinder but expands a 12-state, trig-heavy RK4 map in ~15 s.
    The orbit is resampled on ``samples`` uniform points (CVODES again).

    Raises
    ------
    NumericalError
        No convergence (``|x(T) - x0| > 1e-7 max(1, |x0|)``) in ``max_iter`` steps.
    """
    flow = cvodes_flow(ode, period, tol) if flow is None else flow
    p = np.asarray(params, dtype=float)
    # CVODES giving up (a RuntimeError: the trajectory ran away) is a failed Newton
    sol = _newton_shooting(lambda v: [np.array(a) for a in flow(v, p)], x0, tol=1e-10, max_iter=max_iter,
                          failures=(RuntimeError,))
    x, res, Phi = sol.x, sol.residual, sol.monodromy
    if sol.status in ("singular", "diverged") or not res < 1e-7 * max(1.0, float(np.abs(x).max())):
        raise NumericalError(f"newton_shooting: no periodic orbit (residual {res:.3g} after {sol.iterations} "
                             "iterations)")
    tt = np.linspace(0.0, period, samples + 1)
    tsym = ca.SX.sym("t")
    xs = ca.SX.sym("x", x.size)
    ps = ca.SX.sym("p", p.size)
    G = ca.integrator("orbit_grid", "cvodes", {"t": tsym, "x": xs, "p": ps, "ode": ode(tsym, xs, ps)}, 0.0,
                      tt[1:], {"abstol": tol, "reltol": tol, "max_num_steps": 50000})
    traj = np.array(G(x0=x, p=p)["xf"]).T
    X = np.vstack([x, traj])
    return ShootingOrbit(t=tt, x=X, period=period, monodromy=Phi, multipliers=_sorted(np.linalg.eigvals(Phi)),
                         residual=res, iterations=sol.iterations, params=p)


def multiple_shooting(ode: ca.Function, x0, period: float, params, *, segments: int = 20, samples: int = 400,
                      tol: float = 1e-10, guess=None) -> ShootingOrbit:
    """Periodic orbit by multiple shooting (CasADi ``rootfinder``, Newton) for strongly unstable loops.

    ``segments`` CVODES segments of ``T / segments`` (the time shift a parameter), unknowns the
    segment starts, started from ``guess(t)`` at the segment times (default: ``x0`` everywhere).
    The monodromy is the product of the segment Jacobians at the solution (the forward sensitivities of
    :func:`cpgdesign.design.analysis.shooting.cvodes_flow` on each segment).
    """
    nx = ode.size1_in(1)
    h = period / segments
    seg = cvodes_integrator(ode, h, tol, shift=True, name="segment")
    W = ca.MX.sym("W", nx, segments)
    P = ca.MX.sym("P", ode.size1_in(2))
    ends = ca.horzcat(*[seg(x0=W[:, k], p=ca.vertcat(P, k * h))["xf"] for k in range(segments)])
    G = ca.Function("ms_residual", [W, P], [cyclic_defect(ends, W)])
    Wv = ca.MX.sym("Wv", nx * segments)
    g = ca.Function("g", [Wv, P], [G(ca.reshape(Wv, nx, segments), P)])
    rf = newton_rootfinder("ms", g, abstol=1e-9, max_iter=30)
    pv = np.asarray(params, dtype=float)
    w0 = np.column_stack([np.asarray(x0, dtype=float) if guess is None else np.asarray(guess(k * h), dtype=float)
                          for k in range(segments)])
    w, res, ok = solve_shooting(rf, g, w0.ravel(order="F"), (pv,), 1e-6)
    Wm = w.reshape(nx, segments, order="F")
    if not ok:
        raise NumericalError(f"multiple_shooting: no periodic orbit (residual {res:.3g})")
    Jseg = cvodes_flow(ode, h, tol, shift=True)
    Phi = np.eye(nx)
    for k in range(segments):
        Phi = np.array(Jseg(Wm[:, k], np.append(pv, k * h))[1]) @ Phi
    orb = newton_grid(ode, Wm[:, 0], period, pv, samples, tol)
    return ShootingOrbit(t=orb[0], x=orb[1], period=period, monodromy=Phi,
                         multipliers=_sorted(np.linalg.eigvals(Phi)), residual=res, iterations=-1, params=pv)


def newton_grid(ode, x0, period, params, samples, tol):
    """``t, x`` of ``ode`` from ``x0`` on ``samples + 1`` points of one period (CVODES)."""
    return simulate(ode, x0, params, period, samples, tol)


def simulate(ode: ca.Function, x0, params, duration: float, samples: int, tol: float = 1e-10):
    """``t, x(t)`` of ``ode`` from ``x0`` at ``samples + 1`` uniform times over ``duration`` (CVODES)."""
    tt = np.linspace(0.0, duration, samples + 1)
    tsym = ca.SX.sym("t")
    xs = ca.SX.sym("x", ode.size1_in(1))
    ps = ca.SX.sym("p", ode.size1_in(2))
    G = ca.integrator("sim", "cvodes", {"t": tsym, "x": xs, "p": ps, "ode": ode(tsym, xs, ps)}, 0.0, tt[1:],
                      {"abstol": tol, "reltol": tol, "max_num_steps": 1000000})
    traj = np.array(G(x0=np.asarray(x0, float), p=np.asarray(params, float))["xf"]).T
    return tt, np.vstack([np.asarray(x0, float), traj])
