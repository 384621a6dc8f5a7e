"""A proven bound of the RIO's state under the generated step, for every input the envelope accepts.

Why
    The envelope's state bound ``X_MAX`` used to be 6 x the peak of the closed-loop orbit.  The C
    also runs outside the closed loop: before the force is enabled, on a bench driven by ``z_d``,
    in a consumer fed a test signal.  There the RIO is the forced RIO (10) alone, whose solution
    ``x_d`` need not be stable (design.json ``forced_floquet_max``): its state leaves 6 x the orbit
    and the step latched FAULT although nothing was wrong.  The RIO's state is bounded for every
    bounded input, because its only nonlinearity ``psi = tanh`` is bounded: this module computes
    that bound for the step the C runs, so ``X_MAX`` covers every mode the C can run in.

The bound
    One RIO unit (7)-(8) is, per component ``i`` of ``p = (p1, p2)``, the critically damped
    filter ``p_i'' + 2 varpi p_i' + varpi^2 p_i = w_i`` with
    ``w = 2 varpi (L psi(p') + h l z)``, ``L = -mu [[0, 1], [1, 0]]``, ``l = (1, -1)``:
    ``|w_i| <= W = 2 varpi (mu + |h| z_in)`` whenever ``|z| <= z_in`` (``|psi| <= 1``).
    The generated step advances ``(p_i, p_i')`` by ``substeps`` classical RK4 steps of length
    ``s = dt / substeps`` with ``z`` held.  RK4 on ``x' = A x + b w`` with the stage inputs
    ``w_1..w_4`` (each bounded by ``W``, whatever the state makes of ``psi``) is exactly
    ``x_(k+1) = P x_k + sum_j q_j w_j`` with ``P`` and ``q_j`` from the stage formulas
    (:func:`rk4_input_maps`).  From ``x_0 = 0`` (``<name>_init``):
    ``|x_k| <= sum_(n < k) |P^n| sum_j |q_j| W`` elementwise, summed until ``||P^N||`` is below
    :data:`TAIL_TOL` with the geometric tail bounded by submultiplicativity.  The states sampled
    by the C are a subset of the substep states, so the bound holds at every sample, in exact
    arithmetic, for any sequence of accepted inputs (the screen holds ``|z| <= Z_MAX``).
    :data:`ROUNDING_FACTOR` covers the rounding of a double or float step (the rounding bound
    of a float build, :mod:`cpgdesign.codegen.rounding`, is many orders of magnitude smaller).
Modal RIO
    Unit ``i`` is driven by the modal coordinate ``z_m,i = (E' M z)_i``:
    ``z_in,i = sum_j |(E' M)_ij| Z_MAX_j``.
Written by hand
    Twenty lines of numpy: a sum of 2 x 2 matrix powers has no library routine worth the
    dependency (python-control's norms are for continuous or LTI systems without the stage
    inputs, which the bound needs).
"""

from __future__ import annotations

import numpy as np

from cpgdesign.design.analysis.integrate import rk4_stages

__all__ = ["rk4_input_maps", "unit_state_bound", "rio_state_bound", "ROUNDING_FACTOR", "TAIL_TOL"]

#: Factor on the exact-arithmetic bound for the rounding of the step (double or float).
ROUNDING_FACTOR = 1.01

#: The power sum stops when ``||P^N||_inf`` is below this; the tail is then bounded geometrically.
TAIL_TOL = 1e-9

#: Most substeps summed (a slower unit than this resolves is refused: no bound).
MAX_TERMS = 5_000_000


def rk4_input_maps(A: np.ndarray, b: np.ndarray, s: float) -> tuple[np.ndarray, list]:
    """``P`` and ``q_1..q_4`` of one classical RK4 step of ``x' = A x + b w`` with stage inputs ``w_j``.

    Parameters
    ----------
    A : ndarray (n, n)
    b : ndarray (n,)
    s : float
        Step length.

    Returns
    -------
    P : ndarray (n, n)
    q : list of 4 ndarray (n,)
        ``x+ = P x + sum_j q_j w_j`` exactly (the toolkit's one RK4 step,
        :func:`cpgdesign.design.analysis.integrate.rk4_stages`, with ``w_j`` the input of stage ``j``).
    """
    n = A.shape[0]
    cols = np.eye(n + 4)  # the step is linear in (x, w_1..w_4): evaluate it on unit vectors

    def step(v):
        return rk4_stages(lambda wj, x: A @ x + b * wj, v[n:], v[:n], s)

    M = np.column_stack([step(c) for c in cols])
    return M[:, :n], [M[:, n + j] for j in range(4)]


def unit_state_bound(varpi: float, mu: float, h: float, z_in: float, dt: float, substeps: int) -> np.ndarray | None:
    """Bound of ``(|p_i|, |p_i'|)`` of one RIO unit from rest under the generated step (module notes).

    Parameters
    ----------
    varpi, mu, h : float
        The unit's parameters.
    z_in : float
        Bound of the unit's input ``|z|`` (or modal coordinate).
    dt : float
        Sample time (s).
    substeps : int
        RK4 steps per sample.

    Returns
    -------
    ndarray (2,) or None
        ``(p bound, p' bound)``; None when the RK4 step is not contracting (``||P^N||`` never
        falls below :data:`TAIL_TOL` within :data:`MAX_TERMS` substeps).
    """
    s = dt / substeps
    A = np.array([[0.0, 1.0], [-varpi**2, -2.0 * varpi]])
    P, q = rk4_input_maps(A, np.array([0.0, 1.0]), s)
    W = 2.0 * varpi * (abs(mu) + abs(h) * z_in)
    g = sum(np.abs(qj) for qj in q) * W
    if float(np.max(np.abs(np.linalg.eigvals(P)))) >= 1.0:  # the RK4 step itself grows: no bound (no overflow)
        return None
    acc, Pn = np.zeros(2), np.eye(2)
    for n in range(MAX_TERMS):
        acc += np.abs(Pn) @ g
        Pn = Pn @ P
        if np.abs(Pn).sum(axis=1).max() < TAIL_TOL:
            # sum_(m >= 1) ||P^(mN)|| <= q/(1 - q) with q = ||P^N||, each block's partial sum below acc's norm
            qn = float(np.abs(Pn).sum(axis=1).max())
            return acc + qn / (1.0 - qn) * float(np.max(acc))
        if not np.all(np.isfinite(Pn)):
            return None
    return None


def rio_state_bound(units, z_max, dt: float, substeps: int) -> np.ndarray | None:
    """Bound of every RIO state ``(p1, p2, p1', p2')`` per unit, in the C's state order.

    Parameters
    ----------
    units : sequence of (varpi, mu, h, row)
        One entry per RIO unit; ``row`` (nz,) maps ``z`` to the unit's input (1-DOF: ``[1]``;
        modal: row ``i`` of ``E' M``).
    z_max : ndarray (nz,)
        The envelope's input range.
    dt : float
    substeps : int

    Returns
    -------
    ndarray (4 n_units,) or None
        Times :data:`ROUNDING_FACTOR`; None when some unit has no bound.
    """
    out = []
    zm = np.abs(np.asarray(z_max, dtype=float))
    for varpi, mu, h, row in units:
        z_in = float(np.abs(np.asarray(row, dtype=float)) @ zm)
        b = unit_state_bound(float(varpi), float(mu), float(h), z_in, dt, substeps)
        if b is None:
            return None
        out += [b[0], b[0], b[1], b[1]]
    return ROUNDING_FACTOR * np.array(out)
