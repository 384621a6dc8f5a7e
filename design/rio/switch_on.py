"""The switch-on transient of a 1-DOF RIO design, in continuous time: what the choice checks before it commits.

The ``switch_on`` verification scenario (``cpgdesign verify --scenario switch_on``) closes the
generated C with the design's plant and a person who has been tracking ``z_d`` alone; at the
switch the controller is switched on (``<name>_engage``: from rest, or with the state it reached
driven by the person's motion while its force was off, for a forced-stable RIO), its force rises by the soft start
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

__all__ = ["switch_on_deviation", "engage_keeps_state", "ENGAGE_FORCED_MAX", "BEFORE_PERIODS", "DEVIATION_MAX", "ADAPTATION_PERIODS", "SOFT_START_PERIODS", "STEPS"]

#: The scenario's limit on the peak tracking deviation after the switch, relative to the amplitude.
DEVIATION_MAX = 0.10
#: The person's adaptation time constant (design periods) and the soft start (design periods, 10 time constants).
ADAPTATION_PERIODS = 1.0
SOFT_START_PERIODS = 10.0
SOFT_START_TIME_CONSTANTS = 10.0
#: The generated C's ``<name>_engage`` keeps a RIO's state when its forced multiplier (``x_d`` of (10) driven
#: by ``z`` alone, every mode) is below this (codegen's ``<NAME>_ENGAGE_KEEPS_STATE``).
ENGAGE_FORCED_MAX = 1.0
#: Design periods the scenario runs with the force off before the switch (the person tracking alone).
BEFORE_PERIODS = 10
#: RK4 steps per period of ``z_d``.
STEPS = 256


def _step_function(u_d, m, d, k, alpha, beta, g, h, mu, varpi, a, omega, dt) -> ca.Function:
    """One RK4 step ``(x, t) -> x+`` of the switch-on world (module notes); ``u_d`` a function of ``t``."""
    from cpgdesign.design.analysis.integrate import rk4_step
    from cpgdesign.design.models.rio import rio_function

    T = 2 * math.pi / omega
    tau, ts = ADAPTATION_PERIODS * T, SOFT_START_PERIODS * T
    rio = rio_function()

    on = ca.SX.sym("on")  # 1 after the switch (t from the switch), 0 before (the force off, v_d = v_o)

    def f(tt, xx):
        zd, zdd, zddd = a * ca.sin(omega * tt), a * omega * ca.cos(omega * tt), -a * omega**2 * ca.sin(omega * tt)
        v_d = m * zddd + d * zdd + k * zd - on * (1 - ca.exp(-tt / tau)) * u_d(tt)  # v_o - (1 - e^-t/tau) u_d
        xcdot, u = rio(xx[2:], xx[0], g, h, mu, varpi)
        soft = on * (1 - ca.exp(-SOFT_START_TIME_CONSTANTS * tt / ts))
        v = v_d + alpha * (xx[1] - zdd) + beta * (xx[0] - zd)
        return ca.vertcat(xx[1], (v + soft * u - d * xx[1] - k * xx[0]) / m, xcdot)

    x = ca.SX.sym("x", 6)
    t = ca.SX.sym("t")
    return ca.Function("switch_on_step", [x, t, on], [rk4_step(f, t, x, dt)])


def engage_keeps_state(forced_floquet_max) -> bool:
    """The C's ``<name>_engage`` keeps the RIO's state: its forced multiplier (a list: every mode's) is finite and
    below :data:`ENGAGE_FORCED_MAX`."""
    if forced_floquet_max is None:
        return False
    values = np.atleast_1d(np.asarray(forced_floquet_max, dtype=float))
    return bool(values.size and np.all(np.isfinite(values)) and np.all(values < ENGAGE_FORCED_MAX))


def switch_on_deviation(m, d, k, alpha, beta, a, omega, g, h, mu, varpi, periods: int | None = None,
                        keeps_state: bool = False) -> dict:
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
    keeps_state : bool
        The C's ``<name>_engage`` keeps the state (``<NAME>_ENGAGE_KEEPS_STATE``, a forced-stable RIO):
        the RIO runs from rest, its force off, for the scenario's :data:`BEFORE_PERIODS` before the
        switch and keeps its state; False: it starts from rest at the switch.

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
    period = step.mapaccum(STEPS)  # a period of steps in one call (the states after each step)
    if keeps_state:  # the force off: the plant stays on z_d (v_d = v_o), the RIO driven by it
        x = _run(period, x, BEFORE_PERIODS, dt, 0.0)[:, -1]
        x[:2] = (0.0, a * omega)  # whole periods: the plant on z_d(0), the RIO where z_d drove it
    z = _run(period, x, n_per, dt, 1.0)[0]
    t = np.arange(1, n_per * STEPS + 1) * dt
    with np.errstate(invalid="ignore", over="ignore"):
        dev = np.abs(z - a * np.sin(omega * t)) / a
    peak = float(dev.max()) if np.all(np.isfinite(dev)) else math.inf
    return {"peak_tracking_deviation": peak, "passes": bool(peak <= DEVIATION_MAX), "periods": n_per}


def _run(period: ca.Function, x: np.ndarray, periods: int, dt: float, on: float) -> np.ndarray:
    """``periods`` periods of :func:`_step_function`'s steps from ``x`` at time 0: the states after every step,
    ``(6, periods * STEPS)`` (step ``j`` at time ``j * dt``, as a loop of single steps would give)."""
    out = np.empty((x.size, periods * STEPS))
    for p in range(periods):
        j = p * STEPS + np.arange(STEPS)
        out[:, p * STEPS:(p + 1) * STEPS] = np.asarray(period(x, (j * dt)[None, :], on), dtype=float)
        x = out[:, (p + 1) * STEPS - 1]
    return out
