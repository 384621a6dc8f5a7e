"""The one explicit integrator of the toolkit: a classical Runge-Kutta (RK4) step on CasADi expressions.

Hand-written numerics, on purpose: the step is built from the caller's CasADi expressions, so
everything made of it (periodic-orbit shooting, monodromy matrices, the generated controller's
sample step, the co-simulated plant, the output-error fits of identification) stays an SX/MX
graph that CasADi can expand, differentiate, map and generate C from.  CasADi's ``integrator``
plugins (CVODES, IDAS) are used where an adaptive solver is wanted (identification's validation
runs and AHO simulation); they cannot be emitted as straight-line C.

The same function builds every RK4 step (:func:`cpgdesign.design.analysis.orbit.rk4_step_function`,
:func:`cpgdesign.codegen.discrete.rk4_step_function`, the verification plant step), so the
generated C's arithmetic is exactly the toolkit's.  :func:`rk4_step` is ``x' = f(t, x)``;
:func:`rk4_stages` is the same step with the argument of each stage given (for a sampled input:
its values at the step's start, middle and end, as the output-error fits of
:mod:`cpgdesign.design.identify.output_error` have it; or four independent stage inputs, as the
state bound of :mod:`cpgdesign.codegen.state_bound` has it).
"""

from __future__ import annotations

from typing import Callable, Sequence

__all__ = ["rk4_step", "rk4_stages"]


def rk4_stages(f: Callable, s: Sequence, x, dt):
    """One classical RK4 step of ``x' = f(s, x)`` from ``x`` over ``dt``, ``s`` given at each of the four stages.

    Parameters
    ----------
    f : callable
        ``f(s_j, x) -> xdot`` on CasADi expressions (or numbers / numpy arrays).
    s : sequence of 4
        The first argument of ``f`` at the stages ``k1..k4``: the time (or the input) at the step's
        start, middle, middle and end.  ``s[1]`` and ``s[2]`` may differ (independent stage inputs).
    x, dt
        State and step (expressions or numbers; a numeric ``dt`` stays numeric in the graph).

    Returns
    -------
    The state after the step, ``x + dt/6 (k1 + 2 k2 + 2 k3 + k4)`` with ``k1 = f(s_0, x)``,
    ``k2 = f(s_1, x + dt/2 k1)``, ``k3 = f(s_2, x + dt/2 k2)``, ``k4 = f(s_3, x + dt k3)``.
    """
    k1 = f(s[0], x)
    k2 = f(s[1], x + dt / 2 * k1)
    k3 = f(s[2], x + dt / 2 * k2)
    k4 = f(s[3], x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def rk4_step(f: Callable, t, x, dt):
    """One classical RK4 step of ``x' = f(t, x)`` from ``(t, x)`` over ``dt``.

    Parameters
    ----------
    f : callable
        ``f(t, x) -> xdot`` on CasADi expressions (or numbers / numpy arrays).
    t, x, dt
        Time, state and step (expressions or numbers; a numeric ``dt`` stays numeric in the graph).

    Returns
    -------
    The state after the step, ``x + dt/6 (k1 + 2 k2 + 2 k3 + k4)`` (:func:`rk4_stages` at the
    times ``t, t + dt/2, t + dt/2, t + dt``).
    """
    return rk4_stages(f, (t, t + dt / 2, t + dt / 2, t + dt), x, dt)
