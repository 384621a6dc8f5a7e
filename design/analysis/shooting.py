"""Newton shooting on a period map: the one Newton iteration of the toolkit's periodic orbits.

A periodic orbit of a ``T``-periodic system is a fixed point ``x(T; x0) = x0`` of its period
map.  Newton on the periodicity residual ``r = x(T) - x0`` takes the step

    ``x0 <- x0 - (Phi - I)^{-1} r``,  ``Phi = dx(T)/dx0`` (the monodromy),

written once here (:func:`newton_step`) for NumPy arrays and CasADi expressions, and used by

- :func:`newton_shooting`: the iteration on a NumPy period map ``x0 -> (x(T), Phi, ...)``
  (any integrator: the RK4 variational map, CVODES with its forward sensitivities, the sampled
  loop's discrete map), with the stopping rules its callers need (absolute or state-scaled
  tolerance, an evaluation after the last step, exceptions of the integrator taken as failure);
- :func:`unrolled_newton`: a fixed number of the same steps on a symbolic CasADi period map,
  one expression graph that can be mapped over design points and generated to C (CasADi's
  ``rootfinder`` cannot be code-generated);
- multiple shooting with CasADi's Newton ``rootfinder``: :func:`cyclic_defect` (the
  continuity conditions of the segments), :func:`newton_rootfinder` and
  :func:`solve_shooting` (solve and check the residual);
- :func:`cvodes_flow`: the period map of an ODE by CVODES with its forward sensitivities (on
  :func:`cvodes_integrator`), the CVODES monodromy of the arm's shootings; and
  :func:`cvodes_variational`, the variational equation as CVODES states with the quadratures of
  ``trace A`` and ``A`` (the AHO's multipliers).  The RK4 monodromy is
  :func:`cpgdesign.design.analysis.floquet.variational_function`.

Notes
-----
Hand-written numerics: a plain Newton iteration, no damping or line search (none of the
toolkit's callers uses one; a failing Newton is retried by its caller, by continuation in a
parameter, multiple shooting or settling on the orbit first).  Nothing here raises for
non-convergence: the result says what happened (:class:`ShootingResult`) and the caller raises
with its own message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

__all__ = ["newton_step", "ShootingResult", "newton_shooting", "unrolled_newton", "cyclic_defect",
           "newton_rootfinder", "solve_shooting", "cvodes_integrator", "cvodes_flow", "cvodes_variational"]


def newton_step(x, xT, Phi):
    """One Newton step on the periodicity residual: ``x - (Phi - I)^{-1} (xT - x)``.

    Parameters
    ----------
    x : ndarray (n,) or casadi.MX / casadi.SX
        The current start ``x0``.
    xT : array_like or casadi expression
        The period map at ``x``, ``x(T; x)``.
    Phi : array_like or casadi expression (n, n)
        The monodromy ``dx(T)/dx0`` at ``x``.

    Returns
    -------
    ndarray or casadi expression
        The next start, of the type of ``x`` (:func:`numpy.linalg.solve` or :func:`casadi.solve`).

    Raises
    ------
    numpy.linalg.LinAlgError
        ``Phi - I`` singular (a multiplier at 1), NumPy only.
    """
    if isinstance(x, (ca.MX, ca.SX)):
        return x - ca.solve(Phi - ca.DM.eye(x.shape[0]), xT - x)
    x = np.asarray(x, dtype=float)
    return x - np.linalg.solve(np.asarray(Phi, dtype=float) - np.eye(x.size), np.asarray(xT, float).ravel() - x)


@dataclass
class ShootingResult:
    """What :func:`newton_shooting` found.

    Attributes
    ----------
    x : ndarray (n,)
        The last start: the orbit's ``x0`` when ``status == "converged"``; after
        ``"max_iter"`` without a final evaluation, the start after the last step (whose residual
        is not known); after a failure, the last start.
    residual : float
        ``max |x(T) - x0|`` of the last evaluation of the period map (``nan`` if it failed).
    monodromy : ndarray (n, n) or callable or None
        ``Phi`` of the last evaluation, as the period map returned it (None: no evaluation).
    extra : tuple
        The period map's further outputs at the last evaluation (e.g. the trajectory).
    iterations : int
        Iterations run (evaluations of the period map, the failed one included).
    status : str
        ``"converged"`` (the residual met the tolerance), ``"max_iter"``, ``"failed"`` (the
        period map raised one of ``failures``), ``"nonfinite"`` (a non-finite residual),
        ``"singular"`` (``Phi - I`` singular) or ``"diverged"`` (a non-finite step).
    """

    x: np.ndarray
    residual: float
    monodromy: object
    extra: tuple
    iterations: int
    status: str

    @property
    def converged(self) -> bool:
        """The residual met the tolerance."""
        return self.status == "converged"


def newton_shooting(period_map: Callable, x0, *, tol: float, max_iter: int, scale: float | None = None,
                    final_evaluation: bool = False, failures: tuple = ()) -> ShootingResult:
    """Newton shooting on a NumPy period map: ``x0 <- x0 - (Phi - I)^{-1} (x(T) - x0)``.

    Parameters
    ----------
    period_map : callable
        ``x0 -> (x(T), Phi, *extra)``: the state after one period and the monodromy (array-likes,
        e.g. CasADi DM), or ``Phi`` as a function of no arguments (evaluated only when a step is
        taken: a monodromy that costs more than the map).
    x0 : array_like (n,)
        Newton's start.
    tol : float
        Stop when ``max |x(T) - x0| <= tol * s``.
    max_iter : int
        Newton steps at most.
    scale : float, optional
        ``s`` of the test; default ``max(1, max |x0|)`` of the current start.
    final_evaluation : bool
        Evaluate the period map once more after the last step (``max_iter + 1`` evaluations at
        most, the last one only tested); without it the result after ``max_iter`` steps holds
        the stepped start and the residual before the step.
    failures : tuple of exception types
        Exceptions of the period map taken as ``status == "failed"`` (e.g. CVODES giving up).

    Returns
    -------
    ShootingResult
    """
    x = np.asarray(x0, dtype=float).ravel().copy()
    res, Phi, extra, status = math.inf, None, (), "max_iter"
    it = -1
    for it in range(max_iter + bool(final_evaluation)):
        try:
            out = period_map(x)
        except failures:
            res, status = math.nan, "failed"
            break
        Phi, extra = out[1], tuple(out[2:])
        r = np.asarray(out[0], dtype=float).ravel() - x
        res = float(np.max(np.abs(r)))
        if not math.isfinite(res):
            status = "nonfinite"
            break
        if res <= tol * (max(1.0, float(np.max(np.abs(x)))) if scale is None else scale):
            status = "converged"
            break
        if it == max_iter:  # the final evaluation: tested, no step after it
            break
        J = Phi() if callable(Phi) else Phi
        try:
            x = newton_step(x, out[0], J)
        except np.linalg.LinAlgError:
            status = "singular"
            break
        if not np.all(np.isfinite(x)):
            status = "diverged"
            break
    return ShootingResult(x=x, residual=res, monodromy=Phi, extra=extra, iterations=it + 1, status=status)


def unrolled_newton(period_map: Callable, x0, iterations: int):
    """``iterations`` Newton steps on a symbolic CasADi period map, unrolled into one expression.

    Parameters
    ----------
    period_map : callable
        ``x0 -> (x(T), Phi, ...)`` on CasADi expressions (e.g. a variational ``Function`` with
        its other inputs bound).
    x0 : casadi.MX or casadi.SX
        Newton's start.
    iterations : int
        Steps (no test: evaluate the residual of the result and check it).

    Returns
    -------
    casadi expression
        The start after the last step.
    """
    x = x0
    for _ in range(iterations):
        out = period_map(x)
        x = newton_step(x, out[0], out[1])
    return x


def cyclic_defect(ends, starts):
    """The continuity conditions of periodic multiple shooting: ``vec(ends - starts shifted by one)``.

    Parameters
    ----------
    ends, starts : casadi expression (n, segments)
        Segment ``k`` starts at ``starts[:, k]`` and ends at ``ends[:, k]``; periodicity closes
        the last segment on the first start.

    Returns
    -------
    casadi expression (n * segments,)
        ``ends[:, k] - starts[:, (k + 1) % segments]``, column by column.
    """
    nxt = ca.horzcat(starts[:, 1:], starts[:, :1]) if starts.shape[1] > 1 else starts
    return ca.vec(ends - nxt)


def newton_rootfinder(name: str, G: ca.Function, *, abstol: float, max_iter: int,
                      abstol_step: float | None = None) -> ca.Function:
    """CasADi's Newton ``rootfinder`` on the residual ``G(w, ...)`` of a shooting problem.

    Parameters
    ----------
    name : str
    G : casadi.Function
        The residual; its first input the unknowns.
    abstol : float
        Stop when ``max |G| < abstol``.
    max_iter : int
    abstol_step : float, optional
        Stop when the step is below this as well (CasADi's ``abstolStep``).

    Returns
    -------
    casadi.Function
        The solver ``(w0, ...) -> w``; it never raises on failure (:func:`solve_shooting` checks).
    """
    opts = {"abstol": abstol, "max_iter": max_iter, "error_on_fail": False}
    if abstol_step is not None:
        opts["abstolStep"] = abstol_step
    return ca.rootfinder(name, "newton", G, opts)


def solve_shooting(solver: ca.Function, G: ca.Function, w0, args, accept: float) -> tuple[np.ndarray, float, bool]:
    """Run a shooting solver and check its residual.

    Parameters
    ----------
    solver : casadi.Function
        From :func:`newton_rootfinder`.
    G : casadi.Function
        Its residual.
    w0 : array_like
        The unknowns' start.
    args : sequence
        The residual's other inputs.
    accept : float
        The solution holds when every unknown is finite and ``max |G(w)| < accept * max(1, max |w|)``.

    Returns
    -------
    w : ndarray
    residual : float
        ``max |G(w)|``.
    ok : bool
    """
    w = np.asarray(solver(w0, *args)).ravel()
    res = float(np.max(np.abs(np.asarray(G(w, *args)))))
    scale = max(1.0, float(np.max(np.abs(w))))
    return w, res, bool(np.all(np.isfinite(w)) and res < accept * scale)


def cvodes_integrator(ode: ca.Function, duration: float, tol: float = 1e-10, *, shift: bool = False,
                      name: str = "period_map") -> ca.Function:
    """CVODES over ``[0, duration]`` of ``ode(t, x, p)`` (``shift``: of ``ode(t + t0, x, p)``, ``t0`` the last parameter).

    The integrator of :func:`cvodes_flow` and of the arm's multiple shooting's segments
    (:mod:`cpgdesign.design.studies.arm2dof_shooting`), CVODES's absolute and relative tolerance ``tol``.
    """
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", ode.size1_in(1))
    p = ca.SX.sym("p", ode.size1_in(2))
    t0 = ca.SX.sym("t0")
    dae = ({"t": t, "x": x, "p": ca.vertcat(p, t0), "ode": ode(t + t0, x, p)} if shift else
           {"t": t, "x": x, "p": p, "ode": ode(t, x, p)})
    return ca.integrator(name, "cvodes", dae, 0.0, duration, {"abstol": tol, "reltol": tol, "max_num_steps": 50000})


def cvodes_flow(ode: ca.Function, period: float, tol: float = 1e-10, *, shift: bool = False) -> ca.Function:
    """The period map ``x(T; x0, p)`` of ``ode(t, x, p)`` by CVODES, ``flow(x0, p) -> (xf, dxf/dx0)``.

    The toolkit's CVODES monodromy of a flow: the forward sensitivities of :func:`cvodes_integrator`
    (the arm's single and multiple shooting).  The AHO's multipliers integrate the variational
    equation as states instead (:func:`cvodes_variational`), because they need ``int trace A`` and
    ``int A`` from the same pass and their periodic systems may have no state.

    Parameters
    ----------
    ode : casadi.Function
        ``(t, x, p) -> xdot``.
    period : float
        ``T``.
    tol : float
        CVODES's absolute and relative tolerance.
    shift : bool
        From ``t0`` instead of 0, ``t0`` the last entry of ``p`` (a segment of multiple shooting).

    Returns
    -------
    casadi.Function
        The state after one period from ``t = 0`` and its forward sensitivity (the monodromy).
    """
    F = cvodes_integrator(ode, period, tol, shift=shift)
    x0 = ca.MX.sym("x0", F.numel_in("x0"))
    pm = ca.MX.sym("p", F.numel_in("p"))
    xf = F(x0=x0, p=pm)["xf"]
    return ca.Function("flow", [x0, pm], [xf, ca.jacobian(xf, x0)])


def cvodes_variational(t: ca.SX, X: ca.SX, Xdot: ca.SX, A: ca.SX, X0, T: float, tol: float) -> tuple:
    """One CVODES pass over a period of ``X' = Xdot``, ``Phi' = A Phi`` (``Phi(0) = I``), ``int tr A``, ``int A``.

    The variational equation integrated as states, with the quadratures under error control:
    the AHO's Floquet multipliers (:mod:`cpgdesign.design.aho.lemma`).  ``X`` may have size 0
    (a linear periodic system ``A(t)``).

    Returns
    -------
    tuple
        ``X(T)``, ``Phi(T)``, ``int_0^T trace A dt``, ``Abar = (1/T) int_0^T A dt``.
    """
    ne = A.size1()
    Phi = ca.SX.sym("Phi", ne, ne)
    state = ca.vertcat(X, ca.vec(Phi))
    ode = ca.vertcat(Xdot, ca.vec(ca.mtimes(A, Phi)))
    quad = ca.vertcat(ca.trace(A), ca.vec(A))
    integ = ca.integrator("variational", "cvodes", {"x": state, "t": t, "ode": ode, "quad": quad}, 0.0, T,
                          {"abstol": tol, "reltol": tol, "max_num_steps": 200000, "quad_err_con": True})
    out = integ(x0=np.concatenate([np.asarray(X0, float).ravel(), np.eye(ne).ravel(order="F")]))
    xf, qf = np.asarray(out["xf"]).ravel(), np.asarray(out["qf"]).ravel()
    nX = X.numel()
    return xf[:nX], xf[nX:].reshape(ne, ne, order="F"), float(qf[0]), qf[1:].reshape(ne, ne, order="F") / T
