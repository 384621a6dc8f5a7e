"""The runs a verification compares the generated C with: the continuous-time design, and no controller.

:func:`continuous_reference` integrates the scenario's plant and human with the design's
controller in continuous time (CVODES at :data:`~.cosim.REFERENCE_TOL`): the closed loop
(13) for a 1-DOF RIO, (2.21)+(2.26) for an n-DOF RIO, the plant with the AHO's vector
field and output map otherwise.  :func:`without_controller` is the same scenario with
``u = 0`` (the human's feedforward without ``u_d``), drawn in ``verify.png``.
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np

from cpgdesign.design.kinds import kind_of

from .cosim import (Scenario, controller_loop_function, rio_multi_reference_loop, rio_reference_loop,
                    simulate_continuous)

__all__ = ["continuous_reference", "without_controller"]


def continuous_reference(sc: Scenario, doc, dc, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The continuous-time closed loop of the design ``doc`` in the scenario ``sc``, at the times ``t``.

    Parameters
    ----------
    sc : Scenario
    doc : DesignDocument
        Its kind picks the loop (:attr:`~cpgdesign.design.kinds.ControllerKind.reference_loop`): the RIO's
        closed loop (13), the n-DOF RIO's (2.21) + (2.26), or the plant with the controller of ``dc``.
    dc : DiscreteController
        Its initial state starts the controller; its ``continuous`` model is the AHO's.
    t : ndarray (N,)

    Returns
    -------
    X : ndarray (N, 2n + nx)
        Plant state ``(z, z')`` and the controller state.
    u : ndarray (N, n)
        The controller's force.
    """
    X0 = np.concatenate([sc.xp0, dc.x0])
    loop, out = _REFERENCE_LOOPS[kind_of(doc).reference_loop](sc, doc, dc)
    if dc.envelope.soft_start:
        loop, out = _with_soft_start(sc, dc, loop, out)
    return simulate_continuous(sc, loop, X0, t, out)


def _closed_loop(sc: Scenario, doc, dc) -> tuple[ca.Function, ca.Function]:
    """The 1-DOF RIO's closed loop (13) with the design's gains (:func:`~.cosim.rio_reference_loop`)."""
    return rio_reference_loop(sc, {k: float(getattr(doc.params, k)) for k in ("g", "h", "mu", "varpi")})


def _modal_closed_loop(sc: Scenario, doc, dc) -> tuple[ca.Function, ca.Function]:
    """The n-DOF RIO's closed loop (2.21) + (2.26) (:func:`~.cosim.rio_multi_reference_loop`)."""
    return rio_multi_reference_loop(sc, doc)


def _controller_loop(sc: Scenario, doc, dc) -> tuple[ca.Function, ca.Function]:
    """The scenario's plant with the vector field and output map of ``dc``'s continuous controller."""
    cont = dc.continuous
    loop = controller_loop_function(sc, cont.f, cont.h)
    X = ca.SX.sym("X", loop.size1_in(0))
    tt = ca.SX.sym("t")
    p = ca.SX.sym("p", loop.size1_in(2))
    out = ca.Function("u", [X, tt, p], [cont.h(X[2 * sc.n:], X[:sc.n])])
    return loop, out


#: The continuous-time loops, by the name a controller kind gives
#: (:attr:`~cpgdesign.design.kinds.ControllerKind.reference_loop`).
_REFERENCE_LOOPS = {"closed_loop": _closed_loop, "modal_closed_loop": _modal_closed_loop, "controller": _controller_loop}


def _with_soft_start(sc: Scenario, dc, loop: ca.Function, out: ca.Function) -> tuple[ca.Function, ca.Function]:
    """The continuous loop with the generated C's soft start: the force times ``1 - exp(-rate (t - t_init) / dt)``.

    ``t_init`` is 0 or the scenario's re-initialisation (``Scenario.reset_sample``); the
    factor is the C's ``1 - exp(-k <NAME>_SOFT_START_RATE)`` at ``t = t_init + k dt``, and
    1 from ``soft_start`` samples on (codegen/discrete.py).  The loop's plant rows get the
    force ``(1 - factor) assist u`` taken out again, as :func:`~.cosim.rio_reference_loop`
    takes out the force of a phase with ``assist = 0``.
    """
    env, n = dc.envelope, sc.n
    reset = sc.reset_sample(dc.dt)
    t_init = 0.0 if reset is None else reset * dc.dt
    X = ca.SX.sym("X", loop.size1_in(0))
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", loop.size1_in(2))
    k = (t - t_init) / dc.dt
    factor = ca.if_else(k < env.soft_start, 1 - ca.exp(-ca.fmax(k, 0) * env.soft_start_rate), 1.0)
    M = ca.reshape(p[:n * n], n, n)
    u = out(X, t, p)
    extra = ca.solve(M, (1 - factor) * p[3 * n * n + 2] * u)
    xdot = loop(X, t, p) - ca.vertcat(ca.DM.zeros(n), extra, ca.DM.zeros(X.numel() - 2 * n))
    return (ca.Function("reference_soft_start", [X, t, p], [xdot], ["X", "t", "p"], ["Xdot"]),
            ca.Function("reference_soft_start_u", [X, t, p], [factor * u], ["X", "t", "p"], ["u"]))


def without_controller(sc: Scenario, t: np.ndarray) -> np.ndarray:
    """``z`` (N, n) of the scenario with no controller (``u = 0``; the human's feedforward without ``u_d``)."""
    zero = ca.Function("zero_f", [ca.SX.sym("x", 1), ca.SX.sym("z", sc.n)], [ca.SX.zeros(1)])
    zero_h = ca.Function("zero_h", [ca.SX.sym("x", 1), ca.SX.sym("z", sc.n)], [ca.SX.zeros(sc.n)])
    if sc.has_human:
        sc = replace(sc, feedforward=sc.feedforward_without)
    loop = controller_loop_function(sc, zero, zero_h)
    X, _ = simulate_continuous(sc, loop, np.concatenate([sc.xp0, [0.0]]), t)
    return X[:, :sc.n]
