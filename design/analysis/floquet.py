"""Floquet multipliers of linear periodic systems and of linearizations along orbits.

The monodromy matrix ``Phi(T)`` of ``eta' = A(t) eta`` is integrated together
with the orbit it linearizes about (``Phi' = A Phi``, ``Phi(0) = I``), with the
same fixed-step RK4 as :mod:`cpgdesign.design.analysis.orbit`.  ``A`` is always a CasADi
Jacobian of a model Function, never typed by hand: for the closed loop (14) it is
the Jacobian of :func:`cpgdesign.design.models.rio.closed_loop_function` with
respect to its state, evaluated on ``(z_d, p_d)``.

Diagnostics reported with every result:

- the Liouville identity ``det Phi(T) = exp(int_0^T trace A dt)`` (relative
  defect of the RK4 monodromy against the quadrature of ``trace A`` on the orbit
  grid, with its rounding floor: a strongly volume-contracting system has a
  ``det Phi`` below what double precision resolves, and then says so);
- for autonomous orbits, the distance of the trivial multiplier from 1;
- the averaged matrix ``Abar = (1/T) int_0^T A dt``, its eigenvalues and a flag
  when averaging (``Abar`` Hurwitz, or a verdict supplied by the caller, e.g.
  Routh on the averaged polynomial) and the Floquet multipliers disagree.

Error bounds (issue 9): a multiplier computed with a finite resolution is certified only
with a bound on its error.  :func:`resolution_bound` turns results at successive
resolutions (RK4 steps doubled, a CVODES tolerance divided by 10, a sampled loop's plant
substeps doubled) into a bound that holds while each further refinement divides the change
by at least ``q_min`` (checked on the last two changes), with a safety factor 2;
:func:`refined_bound` adds levels until the check passes (both in
:mod:`cpgdesign.design.analysis.resolution`, importable from here as well); :func:`closed_loop_floquet_bound`
is the rule applied to the closed loop (14) (orbit and monodromy at 2, 4 (up to 16) times the
steps with the same ``g``).  Measured on 300 held-out random designs
(``benchmarks/floquet_tolerance.py``): the true error is at most 0.51 of the bound (median
0.50), where the plain step-doubling estimate ``16/15 |change|`` (at the same ``g``) was
exceeded by up to 1.14x.

Notes
-----
Hand-written numerics: the RK4 step (see :mod:`cpgdesign.design.analysis.orbit`).  The
RK4 map applied to the variational equations is exactly the derivative of the
RK4 map of the orbit, so the monodromy here agrees with the one Newton used.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from cpgdesign.design.errors import NumericalError
from cpgdesign.design.models.rio import L_VECTOR, PLANT_PARAMS, HUMAN_PARAMS, closed_loop_function
from cpgdesign.design.analysis.orbit import (PeriodicOrbit, RIOOrbit, RIO_ORBIT_PARAMS, rk4_step_function,
                                             rk4_trajectory, rio_system)
from cpgdesign.design.analysis.resolution import (MAX_LEVELS, RK4_RATIO_RANGE, SAFETY, ResolutionBound, refined_bound,
                                                  resolution_bound)
from cpgdesign.design.analysis.shooting import newton_shooting

__all__ = [
    "FloquetResult",
    "floquet_from_monodromy",
    "variational_function",
    "linear_floquet",
    "floquet_multipliers",
    "closed_loop_floquet",
    "closed_loop_jacobian_function",
    "closed_loop_variational_function",
    "forced_variational_function",
    "closed_loop_average_function",
    "closed_loop_rhs_function",
    "grid_average_function",
    "CLOSED_LOOP_FLOQUET_PARAMS",
    "ResolutionBound",
    "resolution_bound",
    "refined_bound",
    "closed_loop_floquet_bound",
    "RK4_RATIO_RANGE",
    "SAFETY",
    "MAX_LEVELS",
]

#: Parameter vector of :func:`closed_loop_variational_function`.
CLOSED_LOOP_FLOQUET_PARAMS = (*RIO_ORBIT_PARAMS, *PLANT_PARAMS, *HUMAN_PARAMS, "g")


@dataclass
class FloquetResult:
    """Floquet multipliers of a linear ``T``-periodic system, with diagnostics.

    Attributes
    ----------
    multipliers : ndarray of complex
        Eigenvalues of the monodromy, largest modulus first.
    floquet_max : float
        Largest modulus of the multipliers (``tau`` of the thesis); for an
        autonomous orbit the trivial multiplier is left out (see ``trivial``).
    stable : bool
        ``floquet_max < 1``.
    monodromy : ndarray
        ``Phi(T)``.
    period : float
    liouville_defect : float
        ``|det Phi(T) / exp(int trace A) - 1|``.
    liouville_floor : float
        Rounding floor of that defect, ``n eps ||Phi||^n / exp(int trace A)``:
        when the system contracts volume strongly, ``det Phi`` is far below
        what double precision resolves from entries of size ``||Phi||`` and
        the identity cannot be checked (floor >= 1).  See :attr:`liouville_ok`.
    trivial : complex or None
        For an autonomous orbit, the multiplier closest to 1 (should be 1).
    trivial_defect : float or None
        ``|trivial - 1|``.
    averaged_matrix : ndarray
        ``(1/T) int_0^T A dt``.
    averaged_eigenvalues : ndarray of complex
    averaged_hurwitz : bool
        The averaging verdict: the one supplied by the caller, else whether
        ``averaged_matrix`` is Hurwitz.
    disagreement : bool
        ``averaged_hurwitz != stable``: averaging and Floquet tell different stories.
    steps : int
        RK4 steps per period.
    """

    multipliers: np.ndarray
    floquet_max: float
    stable: bool
    monodromy: np.ndarray
    period: float
    liouville_defect: float
    liouville_floor: float
    trivial: complex | None
    trivial_defect: float | None
    averaged_matrix: np.ndarray
    averaged_eigenvalues: np.ndarray
    averaged_hurwitz: bool
    disagreement: bool
    steps: int

    def liouville_ok(self, tol: float = 1e-6) -> bool | None:
        """Liouville identity holds to ``tol`` (None: below the rounding floor, not checkable)."""
        if self.liouville_floor >= tol:
            return None
        return self.liouville_defect <= tol + 10 * self.liouville_floor


def floquet_from_monodromy(monodromy, period: float, trace_integral: float, averaged_matrix, *,
                           autonomous: bool = False, averaged_hurwitz: bool | None = None,
                           steps: int = 0) -> FloquetResult:
    """Assemble a :class:`FloquetResult` from an integrated monodromy.

    Parameters
    ----------
    monodromy : array_like, shape (n, n)
        ``Phi(T)``.
    period : float
    trace_integral : float
        ``int_0^T trace A dt`` from the same integration.
    averaged_matrix : array_like, shape (n, n)
        ``(1/T) int_0^T A dt``.
    autonomous : bool
        Leave out the trivial multiplier (the one closest to 1) from ``floquet_max``.
    averaged_hurwitz : bool, optional
        The averaging verdict to compare with (default: ``averaged_matrix`` Hurwitz).
    steps : int
        Recorded in the result.
    """
    M = np.asarray(monodromy, dtype=float)
    mult = np.linalg.eigvals(M)
    mult = mult[np.argsort(-np.abs(mult), kind="stable")]
    trivial = trivial_defect = None
    rest = mult
    if autonomous:
        i = int(np.argmin(np.abs(mult - 1)))
        trivial = complex(mult[i])
        trivial_defect = float(abs(trivial - 1))
        rest = np.delete(mult, i)
    fmax = float(np.max(np.abs(rest))) if rest.size else 0.0
    n = M.shape[0]
    sign, logdet = np.linalg.slogdet(M)
    log_ratio = min(logdet - trace_integral, 700.0)  # log(det Phi / exp(int trace A)), clipped before exp
    if sign > 0:
        liouville = float(abs(np.expm1(log_ratio)))
    else:
        liouville = float(np.exp(log_ratio) + 1.0) if sign < 0 else 1.0
    smax = float(np.linalg.norm(M, 2)) if n else 1.0
    log_floor = np.log(max(n, 1) * np.finfo(float).eps) + n * np.log(max(smax, 1e-300)) - trace_integral
    floor = float(np.exp(min(log_floor, 700.0)))
    Abar = np.asarray(averaged_matrix, dtype=float)
    aeig = np.linalg.eigvals(Abar)
    if averaged_hurwitz is None:
        averaged_hurwitz = bool(np.all(aeig.real < 0))
    stable = fmax < 1
    return FloquetResult(multipliers=mult, floquet_max=fmax, stable=bool(stable), monodromy=M,
                         period=float(period), liouville_defect=liouville, liouville_floor=floor, trivial=trivial,
                         trivial_defect=trivial_defect, averaged_matrix=Abar, averaged_eigenvalues=aeig,
                         averaged_hurwitz=bool(averaged_hurwitz),
                         disagreement=bool(averaged_hurwitz) != bool(stable), steps=int(steps))


def variational_function(xdot: ca.Function, A: ca.Function, steps: int, name: str = "variational",
                         expand: bool = True, trajectory: bool = True) -> ca.Function:
    """One-period RK4 integration of an orbit and its variational equation: the toolkit's one RK4 monodromy.

    Integrates ``x' = xdot(t, x, p)`` and ``Phi' = A(t, x, p) Phi`` with
    ``Phi(0) = I`` over ``[0, T]`` with ``steps`` steps of
    :func:`~cpgdesign.design.analysis.orbit.rk4_step_function` at ``t_i = i T / steps``.
    Every RK4 monodromy of a continuous flow is built here: the Floquet multipliers below, the
    closed loop (14) (:func:`closed_loop_variational_function`), the forced RIO (10)
    (:func:`forced_variational_function`), the atlas's compiled batches, the n-DOF loop and the
    orbits of :mod:`cpgdesign.design.analysis.orbit` (``PeriodicOrbit.monodromy``; until issue 21
    the AD Jacobian of the RK4 period map there: the same matrix up to rounding, measured
    ``|dPhi| <= 7e-15`` and ``forced_floquet_max`` changed by 5e-16 (physical_load) and 1e-15
    (thesis_sec26); everything else here is bit for bit what it replaced).

    Parameters
    ----------
    xdot : casadi.Function
        ``(t, x, p) -> xdot`` (``x`` may have size 0 for a linear periodic system).
    A : casadi.Function
        ``(t, x, p) -> A``, square of size ``ne``.
    steps : int
        RK4 steps per period.
    name : str
    expand : bool
        Expand to one SX Function (fastest in CasADi's virtual machine); else
        keep an MX loop over the SX step (small generated C).
    trajectory : bool
        Keep the states of every step (``mapaccum``, the output ``X``); ``False`` repeats the
        same step with ``Function.fold`` and returns only the end (the same numbers: the atlas's
        batches, where the kept trajectory of 38 states a step made a batch memory-bound).

    Returns
    -------
    casadi.Function
        ``name(x0, T, p) -> (xT, Phi, X)`` with ``X`` (nx x steps) the states at
        ``t_i = i T / steps``, ``i = 0 .. steps - 1``; without ``trajectory``
        ``name(x0, T, p) -> (xT, Phi)``.
    """
    nx, npar = xdot.size1_in(1), xdot.numel_in(2)
    ne = A.size1_out(0)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", npar)
    x = ca.SX.sym("x", nx)
    Phi = ca.SX.sym("Phi", ne, ne)
    aug = ca.vertcat(x, ca.vec(Phi))
    rhs = ca.vertcat(xdot(t, x, p), ca.vec(ca.mtimes(A(t, x, p), Phi)))
    step = rk4_step_function(ca.Function(f"{name}_rhs", [t, aug, p], [rhs]), f"{name}_rk4")
    x0 = ca.MX.sym("x0", nx)
    T = ca.MX.sym("T")
    pm = ca.MX.sym("p", npar)
    start = ca.vertcat(x0, ca.vec(ca.DM.eye(ne)))
    if not trajectory:
        acc, dt = ca.SX.sym("acc", aug.numel()), ca.SX.sym("dt")
        one = ca.Function(f"{name}_step", [acc, t, dt, p], [step(t, acc, dt, p)])
        h = T / steps
        aT = one.fold(steps)(start, h * ca.DM(np.arange(steps)).T, h, pm)
        F = ca.Function(name, [x0, T, pm], [aT[:nx], ca.reshape(aT[nx:], ne, ne)], ["x0", "T", "p"], ["xT", "Phi"])
        return F.expand() if expand else F
    traj = rk4_trajectory(step, start, 0, T, pm, steps)
    aT = traj[:, -1]
    X = ca.horzcat(x0, traj[:nx, :-1])
    F = ca.Function(name, [x0, T, pm], [aT[:nx], ca.reshape(aT[nx:], ne, ne), X], ["x0", "T", "p"],
                    ["xT", "Phi", "X"])
    return F.expand() if expand else F


def grid_average_function(A: ca.Function, steps: int, name: str = "grid_average") -> ca.Function:
    """Averaged matrix ``Abar = (1/T) int_0^T A dt`` and ``int_0^T trace A dt`` on an orbit grid.

    Trapezoidal rule on the uniform periodic grid (spectrally accurate for
    smooth periodic ``A``), with ``A`` evaluated at the grid states.

    Returns
    -------
    casadi.Function
        ``name(X, T, p) -> (Abar, trace_int)`` with ``X`` as returned by
        :func:`variational_function`.
    """
    nx, npar, ne = A.size1_in(1), A.numel_in(2), A.size1_out(0)
    X = ca.MX.sym("X", nx, steps)
    T = ca.MX.sym("T")
    p = ca.MX.sym("p", npar)
    tgrid = T / steps * ca.DM(np.arange(steps)).T
    blocks = A.map(steps)(tgrid, X, p)
    Abar = ca.mtimes(blocks, ca.repmat(ca.DM.eye(ne), steps, 1)) / steps
    return ca.Function(name, [X, T, p], [Abar, T * ca.trace(Abar)], ["X", "T", "p"], ["Abar", "trace_int"])


def _floquet_run(cache: dict, key, xdot, A, x0, period, params, steps, **kwargs) -> FloquetResult:
    if key not in cache:
        cache[key] = (variational_function(xdot, A, steps, f"{xdot.name()}_variational"),
                      grid_average_function(A, steps, f"{xdot.name()}_average"))
    var, avg = cache[key]
    _, Phi, X = var(x0, period, params)
    Abar, tr = avg(X, period, params)
    return floquet_from_monodromy(np.asarray(Phi), period, float(tr), np.asarray(Abar), steps=steps, **kwargs)


def linear_floquet(A: ca.Function, period: float, params=(), *, steps: int = 256,
                   averaged_hurwitz: bool | None = None) -> FloquetResult:
    """Floquet multipliers of the linear ``T``-periodic system ``eta' = A(t, p) eta``.

    Parameters
    ----------
    A : casadi.Function
        ``(t, p) -> A`` (``p`` may have size 0), ``T``-periodic in ``t``.
    period : float
    params : array_like
    steps : int
        RK4 steps per period.
    averaged_hurwitz : bool, optional
        Averaging verdict to compare with (default: ``Abar`` Hurwitz).

    Returns
    -------
    FloquetResult
    """
    npar = A.numel_in(1)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 0)
    p = ca.SX.sym("p", npar)
    xdot = ca.Function("linear", [t, x, p], [ca.SX(0, 1)])
    Ax = ca.Function("A", [t, x, p], [A(t, p)])
    return _floquet_run({}, None, xdot, Ax, ca.DM(0, 1), period, np.asarray(params, float).ravel(), steps,
                        averaged_hurwitz=averaged_hurwitz)


def floquet_multipliers(orbit: PeriodicOrbit, *, averaged_hurwitz: bool | None = None) -> FloquetResult:
    """Floquet multipliers of the linearization of ``orbit.system`` along ``orbit``.

    ``A(t) = df/dx (t, x(t), p)`` by CasADi AD, integrated with the orbit from
    ``orbit.x0`` with ``orbit.steps`` RK4 steps.  For an autonomous orbit the
    trivial multiplier is reported separately (``trivial``, ``trivial_defect``).

    Parameters
    ----------
    orbit : PeriodicOrbit
        From :func:`~cpgdesign.design.analysis.orbit.periodic_orbit`,
        :func:`~cpgdesign.design.analysis.orbit.limit_cycle` or
        :func:`~cpgdesign.design.analysis.orbit.rio_orbit` (then these are the forced
        multipliers of ``x_d``).
    averaged_hurwitz : bool, optional
        Averaging verdict to compare with.

    Returns
    -------
    FloquetResult
    """
    system = orbit.system
    return _floquet_run(system._cache, ("floquet", orbit.steps), system.f, system.jacobian(), orbit.x0,
                        orbit.period, orbit.params, orbit.steps, autonomous=orbit.autonomous,
                        averaged_hurwitz=averaged_hurwitz)


@lru_cache(maxsize=None)
def closed_loop_jacobian_function() -> ca.Function:
    """``A(t, xs, q)`` of (15): Jacobian of the closed loop (13) on ``(z_d, p_d)``.

    ``A = d closed_loop / dx`` (CasADi AD of
    :func:`~cpgdesign.design.models.rio.closed_loop_function`) at
    ``x = (z_d, z_d', p l, pdot l)`` with ``z_d = a sin(omega t)`` and
    ``xs = (p, pdot)`` the state of the forced RIO (10); ``q`` is ordered as
    :data:`CLOSED_LOOP_FLOQUET_PARAMS`.  The input ``gamma`` does not enter the
    Jacobian (it is set to 0).
    """
    t = ca.SX.sym("t")
    xs = ca.SX.sym("xs", 2)
    q = ca.SX.sym("q", len(CLOSED_LOOP_FLOQUET_PARAMS))
    h, mu, varpi, a, omega, m, d, k, alpha, beta, g = (q[i] for i in range(len(CLOSED_LOOP_FLOQUET_PARAMS)))
    x = ca.SX.sym("x", 6)
    cl = closed_loop_function()
    J = ca.jacobian(cl(x, 0, m, d, k, alpha, beta, g, h, mu, varpi), x)
    l_vec = ca.DM(L_VECTOR)
    x_on = ca.vertcat(a * ca.sin(omega * t), a * omega * ca.cos(omega * t), xs[0] * l_vec, xs[1] * l_vec)
    A = ca.substitute(J, x, x_on)
    return ca.Function("closed_loop_A", [t, xs, q], [A], ["t", "xs", "q"], ["A"])


@lru_cache(maxsize=None)
def closed_loop_rhs_function() -> ca.Function:
    """The forced RIO (10) with the closed-loop parameter vector: ``(t, xs, q) -> xsdot``."""
    t = ca.SX.sym("t")
    xs = ca.SX.sym("xs", 2)
    q = ca.SX.sym("q", len(CLOSED_LOOP_FLOQUET_PARAMS))
    return ca.Function("closed_loop_orbit", [t, xs, q], [rio_system().f(t, xs, q[:len(RIO_ORBIT_PARAMS)])])


@lru_cache(maxsize=None)
def closed_loop_variational_function(steps: int, expand: bool = True, trajectory: bool = True) -> ca.Function:
    """One-period integration of ``x_d`` and the closed-loop monodromy of (14).

    Parameters
    ----------
    steps : int
        RK4 steps per period.
    expand, trajectory : bool
        See :func:`variational_function` (the atlas's batches: neither).

    Returns
    -------
    casadi.Function
        ``(xs0, T, q) -> (xsT, Phi, X)`` (without ``trajectory`` ``(xsT, Phi)``) with ``q``
        ordered as :data:`CLOSED_LOOP_FLOQUET_PARAMS` (see :func:`variational_function`).
    """
    return variational_function(closed_loop_rhs_function(), closed_loop_jacobian_function(), steps,
                                "closed_loop_variational", expand, trajectory)


@lru_cache(maxsize=None)
def forced_variational_function(steps: int, expand: bool = True) -> ca.Function:
    """``(xs0, T, rp) -> (xsT, Phi, X)`` of the forced RIO (10) with its 2 x 2 variational equation.

    The period map of the Newton shootings of ``x_d`` with ``rp = (h, mu, varpi, a, omega)``:
    the Floquet bound's (:func:`closed_loop_floquet_bound`, ``expand=False``: cheap to build) and
    the atlas's compiled orbit batch (:mod:`cpgdesign.design.rio.atlas`).
    """
    system = rio_system()
    return variational_function(system.f, system.jacobian(), steps, "rio_forced_variational", expand)


@lru_cache(maxsize=None)
def closed_loop_average_function(steps: int) -> ca.Function:
    """``(X, T, q) -> (Abar, trace_int)`` of (15) on the grid of ``x_d`` (see :func:`grid_average_function`).

    Since (15) is affine in ``psi'(x_d)``, ``Abar`` is (15) with ``psi'`` replaced by ``kappa``.
    """
    return grid_average_function(closed_loop_jacobian_function(), steps, "closed_loop_average")


def closed_loop_floquet(orbit: RIOOrbit, m: float, d: float, k: float, alpha: float, beta: float,
                        g: float | None = None, *, delta: float | None = None,
                        averaged_hurwitz: bool | None = None) -> FloquetResult:
    """Floquet multipliers of the closed-loop linearization (14)-(15) along ``(z_d, p_d)``.

    Parameters
    ----------
    orbit : RIOOrbit
        ``x_d`` from :func:`~cpgdesign.design.analysis.orbit.rio_orbit` (carries
        ``h, mu, varpi`` and ``z_d = a sin(omega t)``).
    m, d, k : float
        Plant (1).
    alpha, beta : float
        Human feedback gains (6).
    g : float, optional
        RIO gain; give either ``g`` or ``delta``.
    delta : float, optional
        Damping compensation: ``g`` from (11a) with the orbit's computed ``kappa``.
    averaged_hurwitz : bool, optional
        Averaging verdict to compare with, e.g. the Routh conditions on the
        averaged polynomial (default: the averaged matrix ``Abar`` is Hurwitz;
        ``Abar`` is (15) with ``psi'(x_d)`` replaced by ``kappa``).

    Returns
    -------
    FloquetResult
        ``floquet_max`` is ``tau`` of the thesis's design procedure.
    """
    if (g is None) == (delta is None):
        raise ValueError("closed_loop_floquet: give exactly one of g and delta")
    if g is None:
        g = orbit.gain(delta)
    q = np.array([orbit.h, orbit.mu, orbit.varpi, orbit.a, orbit.omega, m, d, k, alpha, beta, g], float)
    _, Phi, X = closed_loop_variational_function(orbit.steps)(orbit.x0, orbit.period, q)
    Abar, tr = closed_loop_average_function(orbit.steps)(X, orbit.period, q)
    return floquet_from_monodromy(np.asarray(Phi), orbit.period, float(tr), np.asarray(Abar),
                                  averaged_hurwitz=averaged_hurwitz, steps=orbit.steps)


# ----------------------------------------------------------------------------- error bounds


def _closed_loop_level(orbit: RIOOrbit, q: np.ndarray, steps: int, iterations: int = 20) -> float:
    """``floquet_max`` of (14) with ``steps`` RK4 steps: Newton on (10) from ``orbit.x0``, then the monodromy."""
    period_map = forced_variational_function(steps, False)
    rp = q[:len(RIO_ORBIT_PARAMS)]
    x0 = np.asarray(orbit.x0, float).ravel()
    sol = newton_shooting(lambda x: period_map(x, orbit.period, rp), x0, tol=1e-13, max_iter=iterations,
                          scale=max(1.0, float(np.max(np.abs(x0)))))
    if sol.status == "max_iter":
        raise NumericalError(f"floquet bound: Newton on (10) with {steps} RK4 steps did not converge")
    if not sol.converged:
        raise NumericalError(f"floquet bound: no periodic solution of (10) with {steps} RK4 steps")
    _, Phi, _ = closed_loop_variational_function(steps, False)(sol.x, orbit.period, q)
    return float(np.max(np.abs(np.linalg.eigvals(np.asarray(Phi)))))


def closed_loop_floquet_bound(orbit: RIOOrbit, fl: FloquetResult, m: float, d: float, k: float, alpha: float,
                              beta: float, g: float, *, floor: float = 1e-9, safety: float = SAFETY,
                              max_levels: int = MAX_LEVELS) -> ResolutionBound:
    """Bound on the RK4 error of ``fl.floquet_max`` (the closed loop (14) with gain ``g``).

    The orbit of (10) and the closed-loop monodromy are recomputed with ``2^k orbit.steps`` RK4
    steps (``k = 1, 2``, and up to ``max_levels - 1`` while the contraction ratio is below 8), each
    orbit by Newton on the RK4 period map from ``orbit.x0``, always with the same ``g`` (the gain
    the controller is generated with); :func:`resolution_bound` turns the results into the bound.

    Parameters
    ----------
    orbit : RIOOrbit
        ``x_d`` at ``orbit.steps`` steps.
    fl : FloquetResult
        :func:`closed_loop_floquet` on ``orbit`` with gain ``g``.
    m, d, k, alpha, beta, g : float
        Plant (1), human (6), RIO gain.
    floor : float
        Rounding level of the multipliers.
    safety : float
    max_levels : int

    Returns
    -------
    ResolutionBound
        ``levels`` are the RK4 steps per period.
    """
    q = np.array([orbit.h, orbit.mu, orbit.varpi, orbit.a, orbit.omega, m, d, k, alpha, beta, g], float)
    return refined_bound(lambda lev: _closed_loop_level(orbit, q, orbit.steps * 2**lev), fl.floquet_max,
                         floor=floor, safety=safety, max_levels=max_levels, ratio_range=RK4_RATIO_RANGE,
                         levels=lambda lev: orbit.steps * 2**lev)
