"""Independent SciPy computations the design tests compare against (not collected by pytest).

Adaptive ``solve_ivp`` (DOP853, tight tolerances) on the models' own CasADi
Functions: orbits and monodromies by a different integrator than the toolkit's
fixed-step RK4, so an agreement is a real check of the RK4/Newton/AD route.
"""

import numpy as np
from scipy.integrate import solve_ivp

RTOL, ATOL = 1e-11, 1e-13


def flow(f, x0, period, params, t_eval=None):
    """Integrate ``xdot = f(t, x, p)`` (a casadi Function) over one period."""
    rhs = lambda t, x: np.asarray(f(t, x, params)).ravel()
    return solve_ivp(rhs, (0.0, period), np.asarray(x0, float), method="DOP853", rtol=RTOL, atol=ATOL,
                     t_eval=t_eval, dense_output=t_eval is None)


def monodromy(f, A, x0, period, params, params_A=None):
    """``Phi(T)`` of ``Phi' = A(t, x(t), pA) Phi`` along ``x' = f(t, x, p)`` from ``x0``."""
    params_A = params if params_A is None else params_A
    x0 = np.asarray(x0, float)
    nx = x0.size
    ne = A.size1_out(0)

    def rhs(t, y):
        x, Phi = y[:nx], y[nx:].reshape(ne, ne)
        dx = np.asarray(f(t, x, params)).ravel() if nx else np.zeros(0)
        return np.concatenate([dx, (np.asarray(A(t, x, params_A)) @ Phi).ravel()])

    sol = solve_ivp(rhs, (0.0, period), np.concatenate([x0, np.eye(ne).ravel()]), method="DOP853",
                    rtol=RTOL, atol=ATOL)
    return sol.y[nx:, -1].reshape(ne, ne)
