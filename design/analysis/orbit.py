"""Periodic orbits: Newton on the periodic boundary value problem, in CasADi.

Two layers:

- generic: the periodic orbit of a ``T``-periodic forced ODE
  ``xdot = f(t, x, p)`` (:func:`periodic_orbit`) and the limit cycle of an
  autonomous ODE with unknown period (:func:`limit_cycle`), by single or
  multiple shooting and CasADi's ``rootfinder`` (Newton, built and checked by
  :mod:`cpgdesign.design.analysis.shooting`);
- RIO-specific: the periodic solution ``x_d`` of (10) for
  ``z_d = a sin(omega_d t)`` (:func:`rio_orbit`), with the average slope
  ``kappa`` of ``psi`` on it, ``zeta = 1 - mu kappa`` and its own (forced)
  Floquet multipliers.  Newton does not care whether the orbit is stable, so
  the unstable orbits below the thesis's threshold ``|h| ~ 0.05`` are found as
  well; a continuation in ``h`` from the linear solution of Lemma 2 is used
  when the direct Newton from that guess fails.

The orbit objects carry the system they belong to, so they go straight into
:func:`cpgdesign.design.analysis.floquet.floquet_multipliers` and (for the RIO)
:func:`cpgdesign.design.analysis.floquet.closed_loop_floquet`.

Notes
-----
The integrator is a fixed-step classical Runge-Kutta scheme (RK4) written here
as a CasADi ``Function`` and repeated with ``mapaccum``: a hand-written
numerical method, chosen because a fixed step makes the one-period map, its
monodromy (the variational equation on the same RK4 steps,
:func:`cpgdesign.design.analysis.floquet.variational_function`) and any
batch over design points cheap and exactly reproducible.  Its error is
``O((T/steps)^4)``; ``steps`` is an argument everywhere, and the tests compare
against SciPy's adaptive ``solve_ivp`` at tight tolerances.  Averages over the
orbit (``kappa``) use the trapezoidal rule on the uniform periodic grid, which
is spectrally accurate for smooth periodic integrands.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.analysis.shooting import cyclic_defect, newton_rootfinder, solve_shooting
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.models.rio import psi, rio_scalar_function

__all__ = [
    "OdeSystem",
    "ode_system",
    "PeriodicOrbit",
    "periodic_orbit",
    "limit_cycle",
    "RIOOrbit",
    "rio_orbit",
    "rio_system",
    "rio_linear_guess",
    "rio_gain",
    "psi_function",
    "psi_prime_function",
    "RIO_ORBIT_PARAMS",
    "DEFAULT_STEPS",
]

#: Parameter vector of the forced RIO (10) as an :class:`OdeSystem`.
RIO_ORBIT_PARAMS = ("h", "mu", "varpi", "a", "omega")

#: Default number of RK4 steps per period.
DEFAULT_STEPS = 256


# ---------------------------------------------------------------------------
# systems and the fixed-step integrator
# ---------------------------------------------------------------------------


@dataclass
class OdeSystem:
    """An ODE ``xdot = f(t, x, p)`` given as a CasADi Function.

    Create it with :func:`ode_system`.

    Attributes
    ----------
    f : casadi.Function
        ``f(t, x, p) -> xdot`` with scalar ``t``, ``x`` of shape (nx, 1) and
        ``p`` of shape (np, 1) (``np`` may be 0).
    nx, np : int
        State and parameter dimensions.
    autonomous : bool
        True when ``f`` does not depend on ``t`` (checked symbolically).
    """

    f: ca.Function
    nx: int
    np: int
    autonomous: bool
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def symbols(self):
        """Fresh SX symbols ``(t, x, p)`` and the expression ``f(t, x, p)``."""
        t = ca.SX.sym("t")
        x = ca.SX.sym("x", self.nx)
        p = ca.SX.sym("p", self.np)
        return t, x, p, self.f(t, x, p)

    def jacobian(self) -> ca.Function:
        """``A(t, x, p) = df/dx`` as a CasADi Function (algorithmic differentiation)."""
        if "jac" not in self._cache:
            t, x, p, fx = self.symbols()
            self._cache["jac"] = ca.Function(f"{self.f.name()}_jac", [t, x, p], [ca.jacobian(fx, x)],
                                             ["t", "x", "p"], ["A"])
        return self._cache["jac"]


def ode_system(f: ca.Function) -> OdeSystem:
    """Wrap a CasADi Function ``f(t, x, p) -> xdot`` as an :class:`OdeSystem`.

    Parameters
    ----------
    f : casadi.Function
        Three inputs ``(t, x, p)`` (``p`` may have zero size) and one output.

    Returns
    -------
    OdeSystem
    """
    if f.n_in() != 3 or f.n_out() < 1:
        raise ValueError("ode_system: f must be a casadi.Function f(t, x, p) -> xdot")
    nx = f.size1_in(1)
    npar = f.numel_in(2)
    if f.size1_out(0) != nx:
        raise ValueError("ode_system: f(t, x, p) must return a vector of the size of x")
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", nx)
    p = ca.SX.sym("p", npar)
    autonomous = not ca.depends_on(f(t, x, p), t)
    return OdeSystem(f=f, nx=nx, np=npar, autonomous=autonomous)


def rk4_step_function(xdot: ca.Function, name: str = "rk4_step") -> ca.Function:
    """One classical RK4 step ``(t, x, dt, p) -> x_next`` for ``xdot(t, x, p)``.

    The step is :func:`cpgdesign.design.analysis.integrate.rk4_step` as an SX Function, so
    that everything built on it can be expanded and differentiated.
    """
    nx, npar = xdot.size1_in(1), xdot.numel_in(2)
    t, dt = ca.SX.sym("t"), ca.SX.sym("dt")
    x, p = ca.SX.sym("x", nx), ca.SX.sym("p", npar)
    xnext = rk4_step(lambda tt, xx: xdot(tt, xx, p), t, x, dt)
    return ca.Function(name, [t, x, dt, p], [xnext], ["t", "x", "dt", "p"], ["xnext"])


def rk4_trajectory(step: ca.Function, x0, t0, duration, p, steps: int):
    """Symbolic RK4 trajectory: states after each of ``steps`` steps (nx x steps).

    ``x0, t0, duration, p`` may be MX/SX expressions; the steps are repeated with
    ``mapaccum`` so the graph stays small.
    """
    acc = step.mapaccum(f"{step.name()}_acc{steps}", steps, [1], [0])
    dt = duration / steps
    tgrid = t0 + dt * ca.DM(np.arange(steps)).T
    return acc(tgrid, x0, dt, p)


# ---------------------------------------------------------------------------
# generic periodic orbits
# ---------------------------------------------------------------------------


@dataclass
class PeriodicOrbit:
    """A periodic solution found by Newton on the periodic boundary value problem.

    Attributes
    ----------
    system : OdeSystem
        The system the orbit belongs to (the Floquet functions use it).
    params : ndarray
        Parameter vector ``p`` of the system.
    t : ndarray, shape (steps + 1,)
        Uniform time grid from 0 to ``period``.
    x : ndarray, shape (steps + 1, nx)
        States on the grid (``x[-1]`` equals ``x[0]`` up to ``residual``).
    period : float
        Period ``T`` (given for forced systems, solved for autonomous ones).
    residual : float
        ``max |x(T) - x(0)|`` of the converged orbit, with ``x(T)`` re-integrated.
    monodromy : ndarray, shape (nx, nx)
        Jacobian of the one-period map at ``x[0]`` (CasADi AD of the RK4 map).
    autonomous : bool
        True for a limit cycle of an autonomous system (period solved for).
    steps : int
        RK4 steps per period.
    """

    system: OdeSystem
    params: np.ndarray
    t: np.ndarray
    x: np.ndarray
    period: float
    residual: float
    monodromy: np.ndarray
    autonomous: bool
    steps: int

    @property
    def x0(self) -> np.ndarray:
        """Initial state ``x(0)`` of the orbit."""
        return self.x[0]


def _orbit_functions(system: OdeSystem, steps: int, segments: int, autonomous: bool):
    """Cached residual and Newton solver of the periodic BVP (multiple shooting)."""
    key = ("orbit", steps, segments, autonomous)
    if key in system._cache:
        return system._cache[key]
    if steps % segments:
        raise ValueError(f"steps ({steps}) must be a multiple of segments ({segments})")
    nx, npar = system.nx, system.np
    step = rk4_step_function(system.f, f"{system.f.name()}_rk4")
    per_seg = steps // segments
    X = ca.MX.sym("X", nx, segments)
    p = ca.MX.sym("p", npar)
    if autonomous:
        T = ca.MX.sym("T")
        xref = ca.MX.sym("xref", nx)
        unknowns = ca.vertcat(ca.vec(X), T)
        extra_in, extra_names = [xref], ["xref"]
    else:
        T = ca.MX.sym("T")
        unknowns = ca.vec(X)
        extra_in, extra_names = [T], ["T"]
    t0 = ca.MX.sym("t0")
    xseg = ca.MX.sym("xseg", nx)
    seg_traj = rk4_trajectory(step, xseg, t0, T / segments, p, per_seg)
    seg = ca.Function("seg", [xseg, t0, T, p], [seg_traj[:, -1], seg_traj])
    ends, trajs = [], []
    for i in range(segments):
        e, tr = seg(X[:, i], i * T / segments, T, p)
        ends.append(e)
        trajs.append(tr)
    ends = ca.horzcat(*ends)
    res = cyclic_defect(ends, X)
    if autonomous:
        # Poincare phase condition: x(0) lies on the hyperplane through xref normal to f(xref).
        fref = system.f(0, xref, p)
        res = ca.vertcat(res, ca.dot(fref, X[:, 0] - xref))
    traj = ca.horzcat(X[:, :1], *trajs)
    inputs = [unknowns, p, *extra_in]
    names = ["w", "p", *extra_names]
    G = ca.Function("bvp_residual", inputs, [res], names, ["res"]).expand()
    solver = newton_rootfinder("bvp_newton", G, abstol=1e-12, abstol_step=1e-14, max_iter=60)
    Tfun = ca.Function("bvp_traj", inputs, [traj, ends[:, -1]], names, ["traj", "xT"]).expand()
    # Monodromy: the one RK4 monodromy builder (floquet imports this module, hence here).
    from cpgdesign.design.analysis.floquet import variational_function

    Mfun = variational_function(system.f, system.jacobian(), steps, f"{system.f.name()}_monodromy", trajectory=False)
    out = (G, solver, Tfun, Mfun)
    system._cache[key] = out
    return out


def _solve_bvp(system, steps, segments, autonomous, w0, p, extra, what, hint):
    G, solver, Tfun, Mfun = _orbit_functions(system, steps, segments, autonomous)
    w, res, ok = solve_shooting(solver, G, w0, (p, extra), 1e-8)
    if not ok:
        raise NumericalError(f"{what}: Newton on the periodic boundary value problem did not converge "
                             f"(residual {res:.3g}); {hint}")
    return w


def periodic_orbit(system: OdeSystem, x0, period: float, params=(), *, steps: int = DEFAULT_STEPS,
                   segments: int = 1) -> PeriodicOrbit:
    """Periodic orbit of a ``T``-periodic forced ODE by Newton shooting.

    Solves ``x(T; x0) = x0`` for the ``T``-periodic system ``xdot = f(t, x, p)``
    with CasADi's Newton ``rootfinder`` on a single- or multiple-shooting
    residual.  Stable and unstable orbits alike.

    Parameters
    ----------
    system : OdeSystem
        ``f(t, x, p)``, ``T``-periodic in ``t``.
    x0 : array_like, shape (nx,) or (segments, nx)
        Initial guess of ``x(0)`` (or of each segment's start).
    period : float
        Period ``T`` of the forcing.
    params : array_like
        Parameter vector ``p``.
    steps : int
        RK4 steps per period.
    segments : int
        Shooting segments (1: single shooting); ``steps`` must be a multiple.

    Returns
    -------
    PeriodicOrbit

    Raises
    ------
    NumericalError
        Newton did not converge.
    """
    p = np.asarray(params, dtype=float).ravel()
    w0 = _segment_guess(system, x0, segments, period, p, steps)
    w = _solve_bvp(system, steps, segments, False, w0, p, period, "periodic_orbit",
                   "try a better initial guess x0, more shooting segments, or continuation in a parameter")
    return _make_orbit(system, w, p, period, steps, segments, autonomous=False)


def limit_cycle(system: OdeSystem, x0, period_guess: float, params=(), *, steps: int = DEFAULT_STEPS,
                segments: int = 1) -> PeriodicOrbit:
    """Limit cycle of an autonomous ODE with unknown period.

    Unknowns ``(x(0), T)``; equations ``x(T; x(0)) = x(0)`` and the Poincare phase
    condition ``f(x_ref)' (x(0) - x_ref) = 0`` with ``x_ref = x0``.

    Parameters
    ----------
    system : OdeSystem
        Autonomous ``f(t, x, p)`` (no dependence on ``t``).
    x0 : array_like, shape (nx,)
        A point near the cycle (also the phase-condition reference).
    period_guess : float
        Initial guess of the period.
    params, steps, segments
        As in :func:`periodic_orbit`.

    Returns
    -------
    PeriodicOrbit
        With ``autonomous=True`` and the solved ``period``.
    """
    if not system.autonomous:
        raise ValueError("limit_cycle: the system depends on t; use periodic_orbit")
    p = np.asarray(params, dtype=float).ravel()
    xref = np.asarray(x0, dtype=float).ravel()
    w0 = np.concatenate([_segment_guess(system, xref, segments, period_guess, p, steps), [period_guess]])
    w = _solve_bvp(system, steps, segments, True, w0, p, xref, "limit_cycle",
                   "try a point closer to the cycle, a better period guess, or more shooting segments")
    if not w[-1] > 0:
        raise NumericalError(f"limit_cycle: Newton converged to a non-positive period {w[-1]:.3g}; "
                             "try a better period guess")
    return _make_orbit(system, w[:-1], p, float(w[-1]), steps, segments, autonomous=True, xref=xref)


def _segment_guess(system, x0, segments, period, p, steps):
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim == 2:
        if x0.shape != (segments, system.nx):
            raise ValueError(f"x0 must have shape ({segments}, {system.nx})")
        return x0.ravel()
    x0 = x0.ravel()
    if x0.size != system.nx:
        raise ValueError(f"x0 must have {system.nx} entries")
    if segments == 1:
        return x0
    # Start the other segments on the trajectory from x0 (a natural multiple-shooting guess).
    step = rk4_step_function(system.f)
    traj = np.asarray(rk4_trajectory(step, ca.DM(x0), 0, period, ca.DM(p), steps))
    per = steps // segments
    starts = [x0] + [traj[:, i * per - 1] for i in range(1, segments)]
    return np.concatenate(starts)


def _make_orbit(system, w, p, period, steps, segments, autonomous, xref=None):
    G, solver, Tfun, Mfun = _orbit_functions(system, steps, segments, autonomous)
    wfull = np.concatenate([w, [period]]) if autonomous else w
    extra = xref if autonomous else period
    traj, _ = Tfun(wfull, p, extra)
    traj = np.asarray(traj)
    # Residual of the converged orbit by one uninterrupted integration from x(0).
    x0 = traj[:, 0]
    step = rk4_step_function(system.f)
    xT = np.asarray(rk4_trajectory(step, ca.DM(x0), 0, period, ca.DM(p), steps))[:, -1]
    residual = float(np.max(np.abs(xT - x0)))
    M = np.asarray(Mfun(x0, period, p)[1])
    t = np.linspace(0.0, period, steps + 1)
    return PeriodicOrbit(system=system, params=p, t=t, x=traj.T.copy(), period=float(period),
                         residual=residual, monodromy=M, autonomous=autonomous, steps=steps)


# ---------------------------------------------------------------------------
# the forced RIO (10)
# ---------------------------------------------------------------------------


@lru_cache(maxsize=None)
def psi_function() -> ca.Function:
    """:func:`cpgdesign.design.models.rio.psi` as a CasADi Function."""
    x = ca.SX.sym("x")
    return ca.Function("psi", [x], [psi(x)], ["x"], ["psi"])


@lru_cache(maxsize=None)
def psi_prime_function() -> ca.Function:
    """``psi'(x)`` derived from :func:`cpgdesign.design.models.rio.psi` by CasADi AD."""
    x = ca.SX.sym("x")
    return ca.Function("psi_prime", [x], [ca.jacobian(psi(x), x)], ["x"], ["dpsi"])


_RIO_SYSTEM: OdeSystem | None = None


def rio_system() -> OdeSystem:
    """The forced RIO (10) ``xs = (p, pdot)`` with ``z = a sin(omega t)`` as an :class:`OdeSystem`.

    Parameters (in this order, :data:`RIO_ORBIT_PARAMS`): ``h, mu, varpi, a, omega``.
    Built once per process from :func:`cpgdesign.design.models.rio.rio_scalar_function`.
    """
    global _RIO_SYSTEM
    if _RIO_SYSTEM is None:
        t = ca.SX.sym("t")
        xs = ca.SX.sym("xs", 2)
        p = ca.SX.sym("p", len(RIO_ORBIT_PARAMS))
        h, mu, varpi, a, omega = (p[i] for i in range(5))
        xdot = rio_scalar_function()(xs, a * ca.sin(omega * t), h, mu, varpi)
        f = ca.Function("rio_forced", [t, xs, p], [xdot], ["t", "xs", "p"], ["xsdot"])
        _RIO_SYSTEM = ode_system(f)
    return _RIO_SYSTEM


def rio_linear_guess(h: float, mu: float, varpi: float, a: float, omega: float) -> np.ndarray:
    """Initial state ``(p(0), x(0))`` of the linear solution of Lemma 2.

    Linearising ``psi`` at 0 gives ``x = b_mu(s) h z`` with
    ``b_mu = b / (1 - mu b)`` and ``b(s) = 2 varpi s / (s + varpi)^2`` (eq. 8);
    for ``z = a sin(omega t)`` the steady response is
    ``x = h a Im(b_mu(j omega) e^{j omega t})`` and ``p = x / s``.
    """
    s = 1j * omega
    b = 2 * varpi * s / (s + varpi) ** 2
    bmu = b / (1 - mu * b)
    return h * a * np.array([(bmu / s).imag, bmu.imag])


def rio_gain(delta: float, h: float, varpi: float, omega: float, kappa: float) -> float:
    """RIO gain ``g`` from (11a): ``g = delta (varpi^2 - omega^2) / (4 h varpi kappa)``."""
    return delta * (varpi**2 - omega**2) / (4 * h * varpi * kappa)


@dataclass
class RIOOrbit(PeriodicOrbit):
    """Periodic solution ``x_d`` of (10) for ``z_d = a sin(omega_d t)``.

    A :class:`PeriodicOrbit` of :func:`rio_system` with state ``(p, pdot)``
    (``x_d = pdot``) plus the quantities of the design procedure.

    Attributes
    ----------
    h, mu, varpi, a, omega : float
        RIO parameters and the target oscillation.
    kappa : float
        Average slope ``(1/T) int psi'(x_d) dt``.
    zeta : float
        ``1 - mu kappa``.
    forced_multipliers : ndarray, shape (2,)
        Floquet multipliers of ``x_d`` as a solution of (10) alone (eigenvalues
        of ``monodromy``), largest modulus first.
    forced_floquet_max : float
        Largest modulus of ``forced_multipliers`` (< 1: the orbit is stable).
    """

    h: float = 0.0
    mu: float = 0.0
    varpi: float = 0.0
    a: float = 0.0
    omega: float = 0.0
    kappa: float = float("nan")
    zeta: float = float("nan")
    forced_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(2))
    forced_floquet_max: float = float("nan")

    @property
    def x_d(self) -> np.ndarray:
        """``x_d(t)`` on the grid ``t``."""
        return self.x[:, 1]

    @property
    def p_d(self) -> np.ndarray:
        """``p(t)`` on the grid (the RIO state with ``pdot = x_d``)."""
        return self.x[:, 0]

    @property
    def z_d(self) -> np.ndarray:
        """Target ``z_d = a sin(omega t)`` on the grid."""
        return self.a * np.sin(self.omega * self.t)

    def gain(self, delta: float) -> float:
        """``g`` of (11a) for damping compensation ``delta`` with this orbit's ``kappa``."""
        return rio_gain(delta, self.h, self.varpi, self.omega, self.kappa)

    def u_d(self, g: float) -> np.ndarray:
        """Steady control output ``u_d = g l' Psi(x_d l) = 2 g psi(x_d)`` on the grid."""
        return 2 * g * np.asarray(psi_function().map(self.x_d.size)(self.x_d)).ravel()

    def damping_compensation(self, delta: float) -> tuple[float, float]:
        """How far the steady output ``u_d`` is from ``delta z_d'`` (Theorem 1's approximation).

        With ``g`` from (11a), compares the first harmonic of ``u_d`` with that of
        ``delta z_d' = delta a omega cos(omega t)``.

        Returns
        -------
        amplitude_ratio : float
            ``|U_1| / (delta a omega)`` (1 for exact compensation).
        phase : float
            Phase of ``U_1`` relative to ``delta z_d'`` in radians (0 for exact).
        """
        u = self.u_d(self.gain(delta))[:-1]
        U1 = 2 * np.fft.rfft(u)[1] / u.size  # u ~ Re(U1 e^{j omega t})
        ref = delta * self.a * self.omega  # delta z_d' = Re(ref e^{j omega t})
        return float(abs(U1) / abs(ref)), float(np.angle(U1 / ref))


def _rio_newton(p, guess, steps):
    system = rio_system()
    T = 2 * np.pi / p[4]
    return _solve_bvp(system, steps, 1, False, guess, p, T, "rio_orbit", "")


def rio_orbit(h: float, mu: float, varpi: float, a: float, omega: float, *, steps: int = DEFAULT_STEPS,
              x0=None, continuation_steps: int = 8) -> RIOOrbit:
    """Periodic solution ``x_d`` of (10) for ``z_d = a sin(omega t)``.

    Newton shooting on the forced RIO, started from ``x0`` or from the linear
    solution of Lemma 2 (:func:`rio_linear_guess`).  If that fails, natural
    continuation in ``h`` from ``h / continuation_steps`` (where the linear
    guess is accurate) to ``h``, halving the step on failure, so the branch of
    Lemma 2 (the periodic solution near the origin) is followed.

    Parameters
    ----------
    h, mu, varpi : float
        RIO parameters (``h != 0``, ``mu != 1`` so that ``b_mu`` has no poles on
        the imaginary axis, ``varpi > 0``).
    a, omega : float
        Target ``z_d = a sin(omega t)``, ``omega > 0``; ``T = 2 pi / omega``.
    steps : int
        RK4 steps per period.
    x0 : array_like, shape (2,), optional
        Initial guess ``(p(0), pdot(0))`` (e.g. a neighbouring grid point's).
    continuation_steps : int
        Initial number of continuation steps in ``h`` on fallback.

    Returns
    -------
    RIOOrbit

    Raises
    ------
    NumericalError
        Neither the direct Newton nor the continuation converged.
    """
    if not omega > 0:
        raise ValueError("rio_orbit: omega must be positive")
    if not varpi > 0:
        raise ValueError("rio_orbit: varpi must be positive")
    if h == 0:
        raise ValueError("rio_orbit: h must be nonzero (with h = 0 the orbit is x_d = 0)")
    p = np.array([h, mu, varpi, a, omega], dtype=float)
    guess = rio_linear_guess(h, mu, varpi, a, omega) if x0 is None else np.asarray(x0, float).ravel()
    try:
        w = _rio_newton(p, guess, steps)
    except NumericalError:
        w = _rio_continuation(p, steps, continuation_steps)
    return _rio_orbit_from(w, p, steps)


def _rio_continuation(p, steps, n0):
    h_target = p[0]
    frac, dfrac = 0.0, 1.0 / max(1, n0)
    w = None
    q = p.copy()
    while frac < 1.0:
        nxt = min(1.0, frac + dfrac)
        q[0] = h_target * nxt
        guess = rio_linear_guess(*q) if w is None else w
        try:
            w = _rio_newton(q, guess, steps)
            frac = nxt
            dfrac = min(2 * dfrac, 0.25)
        except NumericalError:
            dfrac /= 2
            if dfrac < 1e-4:
                raise NumericalError(
                    f"rio_orbit: no periodic solution of (10) found for h = {h_target:g} "
                    f"(continuation in h stalled at h = {h_target * frac:g}); try a smaller |h|, "
                    "mu further from 1, more RK4 steps, or an initial guess x0") from None
    return w


def _rio_orbit_from(w, p, steps) -> RIOOrbit:
    system = rio_system()
    base = _make_orbit(system, w, p, 2 * np.pi / p[4], steps, 1, autonomous=False)
    dpsi = np.asarray(psi_prime_function().map(steps)(base.x[:-1, 1])).ravel()
    kappa = float(np.mean(dpsi))  # trapezoid on the uniform periodic grid
    mult = np.linalg.eigvals(base.monodromy)
    mult = mult[np.argsort(-np.abs(mult))]
    h, mu, varpi, a, omega = (float(v) for v in p)
    return RIOOrbit(system=system, params=p, t=base.t, x=base.x, period=base.period, residual=base.residual,
                    monodromy=base.monodromy, autonomous=False, steps=steps, h=h, mu=mu, varpi=varpi, a=a,
                    omega=omega, kappa=kappa, zeta=1 - mu * kappa, forced_multipliers=mult,
                    forced_floquet_max=float(np.max(np.abs(mult))))
