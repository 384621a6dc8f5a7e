"""One RIO design point as a single CasADi Function: the ``rio grid`` route before the atlas.

Moved here from ``design/rio/sweep.py`` (issue 21): no toolkit code calls it any more, the
atlas's compiled batches (:mod:`cpgdesign.design.rio.atlas`) evaluate every design point; the
benchmarks ``atlas_speed.py`` and ``floquet_speed.py`` compare against it.  It composes the
toolkit's one RK4 monodromy builder (:mod:`cpgdesign.design.analysis.floquet`: the forced RIO (10)
and the closed loop (14)) with the unrolled Newton of :mod:`cpgdesign.design.analysis.shooting`.
"""

from __future__ import annotations

import shutil
import warnings
from functools import lru_cache

import casadi as ca

from cpgdesign.design.analysis.floquet import (closed_loop_average_function, closed_loop_variational_function,
                                               forced_variational_function)
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS, psi_prime_function, rio_gain
from cpgdesign.design.analysis.shooting import unrolled_newton
from cpgdesign.design.analysis.rio_batch import NEWTON_ITERATIONS
from cpgdesign.design.rio.sweep import SWEEP_PARAMS

__all__ = ["design_point_function", "batch_function"]


@lru_cache(maxsize=None)
def design_point_function(steps: int = DEFAULT_STEPS, iterations: int = NEWTON_ITERATIONS,
                          expand: bool = True) -> ca.Function:
    """One design point as a single CasADi Function (code-generable).

    Parameters
    ----------
    steps : int
        RK4 steps per period.
    iterations : int
        Newton iterations on the periodicity residual of (10), unrolled.
    expand : bool
        Expand the integrators to SX (fast in the CasADi virtual machine); use
        ``False`` before generating C (keeps the RK4 loops as loops).

    Returns
    -------
    casadi.Function
        ``rio_design_point(guess, q) -> (xs0, residual, kappa, g, Phi_forced,
        Phi, trace_int, Abar)`` with ``guess = (p(0), pdot(0))`` the Newton start,
        ``q`` ordered as ``SWEEP_PARAMS``, ``residual`` the periodicity
        defect after the last iteration (check it: nothing raises here),
        ``Phi_forced`` the 2 x 2 monodromy of ``x_d`` in (10) and ``Phi`` the
        6 x 6 closed-loop monodromy of (14) with its ``int trace A`` and ``Abar``.
    """
    pm = forced_variational_function(steps, expand)
    guess = ca.MX.sym("guess", 2)
    q = ca.MX.sym("q", len(SWEEP_PARAMS))
    h, mu, varpi, a, omega, m, d, k, alpha, beta, delta = ca.vertsplit(q)
    rp = q[:5]
    T = 2 * ca.pi / omega
    xs0 = unrolled_newton(lambda x: pm(x, T, rp), guess, iterations)
    xT, Phi_f, X = pm(xs0, T, rp)
    residual = ca.norm_inf(xT - xs0)
    kappa = ca.sum2(psi_prime_function().map(steps)(X[1, :])) / steps  # trapezoid, periodic grid
    g = rio_gain(delta, h, varpi, omega, kappa)
    qcl = ca.vertcat(q[:10], g)
    _, Phi, _ = closed_loop_variational_function(steps, expand)(xs0, T, qcl)
    Abar, tr = closed_loop_average_function(steps)(X, T, qcl)
    return ca.Function("rio_design_point", [guess, q], [xs0, residual, kappa, g, Phi_f, Phi, tr, Abar],
                       ["guess", "q"], ["xs0", "residual", "kappa", "g", "Phi_forced", "Phi", "trace_int", "Abar"])


@lru_cache(maxsize=None)
def batch_function(n: int, steps: int = DEFAULT_STEPS, compile: bool = False) -> ca.Function:
    """:func:`design_point_function` mapped over ``n`` points (one call for the batch).

    ``compile``: generate C for the batch and compile it with the atlas's compiler
    (:func:`cpgdesign.design.analysis.batch.compiled`); without a C compiler the CasADi virtual
    machine, with a warning.
    """
    F = design_point_function(steps, expand=not compile).map(n)
    if not compile:
        return F
    if shutil.which("gcc") is None and shutil.which("cc") is None:
        warnings.warn("no C compiler found; running the batch in the CasADi virtual machine", RuntimeWarning,
                      stacklevel=2)
        return F
    from cpgdesign.design.analysis.batch import compiled

    return compiled(F, f"rio_batch_{n}_{steps}")
