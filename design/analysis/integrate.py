"""The one explicit integrator of the toolkit: a classical Runge-Kutta (RK4) step on CasADi expressions.

Hand-written numerics, on purpose: the step is built from the caller's CasADi expressions, so
everything made of it (periodic-orbit shooting, monodromy matrices, the generated controller's
sample step, the co-simulated plant) stays an SX/MX graph that CasADi can expand,
differentiate, map and generate C from.  CasADi's ``integrator`` plugins (CVODES, IDAS) are
used where an adaptive solver is wanted (identification and AHO simulation); they cannot be
emitted as straight-line C.

The same function builds every RK4 step (:func:`cpgdesign.design.analysis.orbit.rk4_step_function`,
:func:`cpgdesign.codegen.discrete.rk4_step_function`, the verification plant step), so the
generated C's arithmetic is exactly the toolkit's.
"""

from __future__ import annotations

from typing import Callable

__all__ = ["rk4_step"]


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
    The state after the step, ``x + dt/6 (k1 + 2 k2 + 2 k3 + k4)``.
    """
    k1 = f(t, x)
    k2 = f(t + dt / 2, x + dt / 2 * k1)
    k3 = f(t + dt / 2, x + dt / 2 * k2)
    k4 = f(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
