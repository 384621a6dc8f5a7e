"""Floquet multipliers of the FULL n-DOF RIO closed loop (Theorem 3) and their match with the modes'.

The linearization of the full loop (plant (2.21) with the multiplexed controller (2.26))
along the periodic solution ``(z_d, x_d)`` is the CasADi Jacobian of
:func:`~cpgdesign.design.models.rio_modal.closed_loop_multi_function`; in modal
coordinates it is block diagonal, so its multipliers are the union of the per-mode ones
(:func:`match_multipliers` measures the distance).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.floquet import (FloquetResult, floquet_from_monodromy, grid_average_function,
                                               variational_function)
from cpgdesign.design.models.rio import L_VECTOR
from cpgdesign.design.models.rio_modal import closed_loop_multi_function
from cpgdesign.design.rio.modal.modes import mode_arrays
from cpgdesign.design.rio.modal.orbit import MultiOrbit, forced_stack, multi_orbit, target_expressions

if TYPE_CHECKING:
    from cpgdesign.design.rio.modal.procedure import RIOMultiDesign

__all__ = ["full_floquet", "match_multipliers"]


def _on_orbit_state(n, xs, zd, zd_dot):
    """Full closed-loop state on the periodic solution: ``(z_d, z_d', xc_1 .. xc_n)``, ``xc_i = (p l, pdot l)``."""
    l1, l2 = (float(v) for v in L_VECTOR)
    xc = [ca.vertcat(l1 * xs[2 * i], l2 * xs[2 * i], l1 * xs[2 * i + 1], l2 * xs[2 * i + 1]) for i in range(n)]
    return ca.vertcat(zd, zd_dot, *xc)


def _full_jacobian(design: "RIOMultiDesign") -> tuple:
    """``(t, xs, p) -> A`` of the full closed loop on the periodic solution, and the stacked rhs."""
    modes, mp = design.modes, design.modal
    n = len(modes)
    par = mode_arrays(modes)
    x = ca.SX.sym("x", 6 * n)
    cl = closed_loop_multi_function(n)
    rhs = cl(x, ca.DM.zeros(n), mp.M, mp.D, mp.K, par["g"], par["h"], par["mu"], par["varpi"], mp.E)
    J = ca.jacobian(rhs, x)
    t = ca.SX.sym("t")
    xs = ca.SX.sym("xs", 2 * n)
    p = ca.SX.sym("p", 0)
    zd, zd_dot, _ = target_expressions(t, design.target_amplitude, design.target_phase, design.target.omega)
    A = ca.substitute(J, x, _on_orbit_state(n, xs, zd, zd_dot))
    Af = ca.Function("closed_loop_multi_A", [t, xs, p], [A], ["t", "xs", "p"], ["A"])
    return Af, forced_stack(modes, design.target)


def full_floquet(design: "RIOMultiDesign", orbit: MultiOrbit | None = None) -> FloquetResult:
    """Floquet multipliers of the FULL n-DOF closed-loop linearization along ``(z_d, x_d)``.

    ``A(t)`` is the CasADi Jacobian of
    :func:`~cpgdesign.design.models.rio_modal.closed_loop_multi_function` (plant
    (2.21) composed with (2.26)) on the periodic solution; the monodromy is
    integrated with the stacked forced RIOs by the RK4 of
    :func:`~cpgdesign.design.analysis.floquet.variational_function`.

    Parameters
    ----------
    design : RIOMultiDesign
    orbit : MultiOrbit, optional
        The periodic solution (computed when not given).

    Returns
    -------
    FloquetResult
    """
    orbit = orbit or multi_orbit(design)
    A, f = _full_jacobian(design)
    steps = design.steps
    # not expanded: an MX loop over the SX step builds in 0.06 s what the expanded graph took 1.5 s to build
    # (two_dof_rayleigh), and evaluates to the same monodromy bit for bit
    var = variational_function(f, A, steps, "closed_loop_multi_variational", expand=False)
    avg = grid_average_function(A, steps, "closed_loop_multi_average")
    T = orbit.orbit.period
    _, Phi, X = var(orbit.orbit.x0, T, ca.DM(0, 1))
    Abar, tr = avg(X, T, ca.DM(0, 1))
    return floquet_from_monodromy(np.asarray(Phi), T, float(tr), np.asarray(Abar), steps=steps)


def match_multipliers(full, parts) -> float:
    """Largest distance between the multipliers ``full`` and the union ``parts`` (greedy nearest matching).

    Parameters
    ----------
    full : array_like of complex
    parts : sequence of array_like of complex

    Returns
    -------
    float
        ``inf`` when the counts differ.
    """
    rest = list(np.concatenate([np.asarray(p) for p in parts]))
    full = np.asarray(full)
    if len(rest) != full.size:
        return float("inf")
    worst = 0.0
    for z in full[np.argsort(-np.abs(full))]:
        j = int(np.argmin([abs(z - w) for w in rest]))
        worst = max(worst, abs(z - rest.pop(j)))
    return float(worst)
