"""The switch-on transient of a 1-DOF RIO design, in continuous time: what the choice checks before it commits.

The ``switch_on`` verification scenario (``cpgdesign verify --scenario switch_on``) closes the
generated C with the design's plant and a person who has been tracking ``z_d`` alone; at the
switch the controller starts from rest (``<name>_init``), its force rises by the soft start
``1 - exp(-10 t / T_s)`` (``T_s`` = :data:`SOFT_START_PERIODS` design periods), and the person's
feedforward moves from ``v_o`` to ``v_o - u_d`` with the time constant ``tau`` =
:data:`ADAPTATION_PERIODS` period (first order).  It passes when the peak tracking deviation
``max |z - z_d| / a`` after the switch stays below :data:`DEVIATION_MAX`.

The design layer cannot run the C, but it can run the same world with the continuous RIO
(7)-(8) (:func:`~cpgdesign.design.models.rio.rio_function`) and the one RK4
(:func:`~cpgdesign.design.analysis.integrate.rk4_step`), :data:`STEPS` steps per period: the
generated step at 1 kHz is that RIO to the discretization error verify reports (1e-3 of the
motion), so the deviation found here is the scenario's to that accuracy.  The constants are the
scenario's (``verification/scenarios_rio.py``, ``codegen/discrete.py``); a test runs both on
the same designs and compares.
"""

from __future__ import annotations

import math
import casadi as ca
import numpy as np

__all__ = ["switch_on_deviation", "DEVIATION_MAX", "ADAPTATION_PERIODS", "SOFT_START_PERIODS", "STEPS"]

#: The scenario's limit on the peak tracking deviation after the switch, relative to the amplitude.
DEVIATION_MAX = 0.10
#: The person's adaptation time constant (design periods) and the soft start (design periods, 10 time constants).
ADAPTATION_PERIODS = 1.0
SOFT_START_PERIODS = 10.0
SOFT_START_TIME_CONSTANTS = 10.0
#: RK4 steps per period of ``z_d``.
STEPS = 256


def _step_function(u_d, m, d, k, alpha, beta, g, h, mu, varpi, a, omega, dt) -> ca.Function:
    """One RK4 step ``(x, t) -> x+`` of the switch-on world (module notes); ``u_d`` a function of ``t``."""
    from cpgdesign.design.analysis.integrate import rk4_step
    from cpgdesign.design.models.rio import rio_function

    T = 2 * math.pi / omega
    tau, ts = ADAPTATION_PERIODS * T, SOFT_START_PERIODS * T
    rio = rio_function()

    def f(tt, xx):
        zd, zdd, zddd = a * ca.sin(omega * tt), a * omega * ca.cos(omega * tt), -a * omega**2 * ca.sin(omega * tt)
        v_d = m * zddd + d * zdd + k * zd - (1 - ca.exp(-tt / tau)) * u_d(tt)  # v_o - (1 - e^-t/tau) u_d
        xcdot, u = rio(xx[2:], xx[0], g, h, mu, varpi)
        soft = 1 - ca.exp(-SOFT_START_TIME_CONSTANTS * tt / ts)
        v = v_d + alpha * (xx[1] - zdd) + beta * (xx[0] - zd)
        return ca.vertcat(xx[1], (v + soft * u - d * xx[1] - k * xx[0]) / m, xcdot)

    x = ca.SX.sym("x", 6)
    t = ca.SX.sym("t")
    return ca.Function("switch_on_step", [x, t], [rk4_step(f, t, x, dt)])


def switch_on_deviation(m, d, k, alpha, beta, a, omega, g, h, mu, varpi, periods: int | None = None) -> dict:
    """Peak tracking deviation after the switch (module notes) of a 1-DOF RIO design.

    Parameters
    ----------
    m, d, k, alpha, beta : float
        Plant (1) and human (6).
    a, omega : float
        ``z_d = a sin(omega t)``; the plant starts on it at the switch.
    g, h, mu, varpi : float
        The design's RIO.
    periods : int, optional
        Length of the run after the switch (default: 10 adaptation time constants and the soft start, plus 5).

    Returns
    -------
    dict
        ``peak_tracking_deviation`` (relative to ``a``), ``passes`` (below :data:`DEVIATION_MAX`), ``periods``.
    """
    from cpgdesign.design.analysis.orbit import rio_orbit

    T = 2 * math.pi / omega
    n_per = int(periods or math.ceil(max(10 * ADAPTATION_PERIODS, SOFT_START_PERIODS)) + 5)
    from cpgdesign.design.models.feedforward import fourier_series

    orb = rio_orbit(h, mu, varpi, a, omega, steps=STEPS)
    u_d = fourier_series(np.asarray(orb.u_d(g), dtype=float)[:-1], omega)
    dt = T / STEPS
    step = _step_function(u_d, m, d, k, alpha, beta, g, h, mu, varpi, a, omega, dt)
    x = np.array([0.0, a * omega, 0.0, 0.0, 0.0, 0.0])
    peak = 0.0
    for j in range(n_per * STEPS):
        x = np.asarray(step(x, j * dt), dtype=float).ravel()
        tj = (j + 1) * dt
        dev = abs(x[0] - a * math.sin(omega * tj)) / a
        if not math.isfinite(dev):
            peak = math.inf
            break
        peak = max(peak, dev)
    return {"peak_tracking_deviation": float(peak), "passes": bool(peak <= DEVIATION_MAX), "periods": n_per}
