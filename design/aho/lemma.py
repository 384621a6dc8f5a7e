"""Lemma 1 certificate and orbital Floquet multipliers of AHO designs (thesis sec. 3.2-3.5).

Lemma 1 concerns a linear ``T``-periodic system (3.2) with fast states ``x`` and slow
states ``y``; it asks for the periodic solution ``L_o`` of ``L' = A1 L + A2`` (3.7), the
averaged matrix ``B = int_0^T (C2 + C1 L_o) dt`` (3.8) and stability of ``x' = A1 x``.
Here everything is derived from the CasADi models of :mod:`cpgdesign.design.models.aho`:

* **Oscillator (Theorem 4).**  The linearization of (3.17) about (3.18) in the original
  coordinates, fast ``(x1, x2)``, slow ``(y1, y2)``; the small gains are
  ``eta, kappa, mu``.
* **Entrainment (Theorems 5, 6).**  The closed loop is written in the thesis's
  coordinates ``(theta, xi)``, ``xi = (r, e1, z2, e2, z2', alpha y1, alpha w y2,
  alpha w y3)`` (polar coordinates of ``x``, errors ``e1 = z1 - x1``,
  ``e2 = z1' - w x2``, modal ``z = E' M q``): :func:`entrainment_split` maps the vector
  field through the coordinate change and differentiates it with CasADi; the phase
  ``theta`` drops out (its column of the Jacobian is zero on the orbit), leaving the
  periodic system ``xi' = Sigma(t) xi`` whose stability is orbital stability.  The small
  gains are ``gamma, eta, kappa, zeta``.

In both cases ``A1, A2`` are the fast rows of the Jacobian with the small gains set to
zero (the ``eps -> 0`` limit) and ``C1, C2`` the slow rows at the actual gains (they are
linear in the gains), so ``B`` of (3.8) is reported for ``eps = 1``: the thesis's ``B``
with ``tilde`` gains equal to the normalised actual gains.

:func:`lemma1` solves (3.7) as a periodic boundary value problem: one CVODES pass
integrates ``Phi' = A1 Phi`` (``Phi(0) = I``), a particular solution ``L_p`` (``L_p(0) =
0``) and the quadratures ``int C1 Phi`` and ``int (C2 + C1 L_p)``; the periodicity
condition ``(I - Phi(T)) L_o(0) = L_p(T)`` is linear, and ``Phi(T)`` is also the monodromy
of ``A1``.  The exact Floquet multipliers of the nonlinear closed loop at the actual
gains come from the variational equation integrated with CVODES
(:func:`loop_floquet`, :func:`oscillator_floquet`, on
:func:`cpgdesign.design.analysis.shooting.cvodes_variational`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.models.aho import (
    ControllerModel,
    adaptive_oscillator,
    entrainment_loop,
    entrainment_target,
)
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.analysis.floquet import (FloquetResult, ResolutionBound, floquet_from_monodromy,
                                               resolution_bound)
from cpgdesign.design.analysis.shooting import cvodes_variational

__all__ = [
    "PeriodicSplit",
    "Lemma1Result",
    "oscillator_split",
    "entrainment_split",
    "lemma1",
    "split_floquet",
    "loop_floquet",
    "oscillator_floquet",
    "floquet_bound",
    "cvodes_bound",
    "a1_bound",
    "CVODES_RATIO_RANGE",
    "FLOQUET_FLOOR",
]

TOL = 1e-12


# ----------------------------------------------------------------------------- splits
@dataclass(frozen=True)
class PeriodicSplit:
    """The linear periodic system (3.2) of an AHO design, split into fast and slow states.

    Attributes
    ----------
    period : float
    t : casadi.SX
        The time symbol the matrices below are expressions of.
    A1, A2, C1, C2 : casadi.SX
        Blocks of (3.2): ``A1, A2`` with the small gains at zero, ``C1, C2`` (slow rows)
        at the actual gains.
    J : casadi.SX
        The whole linearization at the actual gains (``Sigma`` of Theorems 5/6, or the
        Jacobian of (3.17) along (3.18)).
    fast_names, slow_names : tuple of str
    small_gains : tuple of str
    autonomous : bool
        Entrainment (orbital stability) or driven oscillator (stability).
    reduction_defect : float
        Entrainment: largest ``|d xi' / d theta|`` on the orbit (0 up to rounding);
        oscillator: 0.
    orbit_residual : float
        Largest residual of the vector field on the claimed orbit ((3.18), (3.22),
        (3.31)), sampled over one period.
    """

    period: float
    t: ca.SX
    A1: ca.SX
    A2: ca.SX
    C1: ca.SX
    C2: ca.SX
    J: ca.SX
    fast_names: tuple
    slow_names: tuple
    small_gains: tuple
    autonomous: bool
    reduction_defect: float
    orbit_residual: float

    @property
    def nx(self) -> int:
        """Number of fast states."""
        return self.A1.size1()

    @property
    def ny(self) -> int:
        """Number of slow states."""
        return self.C2.size1()

    def matrices(self, t) -> dict:
        """Numerical ``A1, A2, C1, C2, J`` at time ``t``."""
        f = ca.Function("split", [self.t], [self.A1, self.A2, self.C1, self.C2, self.J])
        return dict(zip(("A1", "A2", "C1", "C2", "J"), (np.asarray(m) for m in f(t))))


def _max_over_period(expr: ca.SX, t: ca.SX, period: float, samples: int = 97) -> float:
    """The largest ``|expr|`` at ``samples`` times over one period (the times in one mapped call)."""
    f = ca.Function("sampled", [t], [ca.vec(ca.densify(expr))])
    vals = np.asarray(f.map(samples)(np.linspace(0, period, samples).reshape(1, -1)), dtype=float)
    per_time = np.abs(vals).max(axis=0, initial=0.0)  # each time's largest, then Python's max in time order
    return float(max(per_time.tolist()))


def oscillator_split(mu: float, gamma: float, eta: float, kappa: float, amplitude: float, omega: float,
                     phase: float = 0.0) -> PeriodicSplit:
    """Split of Theorem 4: (3.17) linearized about (3.18), driven by ``z = a sin(w t + phase)``.

    Fast ``(x1, x2)``, slow ``(y1, y2)``, small gains ``eta, kappa, mu``.
    """
    model = adaptive_oscillator(mu, gamma, eta, kappa)
    model0 = adaptive_oscillator(0.0, gamma, 0.0, 0.0, allow_zero_gains=True)
    t = ca.SX.sym("t")
    X = ca.SX.sym("X", 4)
    a, w = float(amplitude), float(omega)
    ph = w * t + phase
    z = a * ca.sin(ph)
    orbit = ca.vertcat(a * ca.sin(ph), a * ca.cos(ph), w, a)
    J = ca.substitute(ca.jacobian(model.f(X, z), X), X, orbit)
    J0 = ca.substitute(ca.jacobian(model0.f(X, z), X), X, orbit)
    resid = model.f(orbit, z) - ca.jacobian(orbit, t)
    return PeriodicSplit(
        period=2 * np.pi / w, t=t, A1=J0[:2, :2], A2=J0[:2, 2:], C1=J[2:, :2], C2=J[2:, 2:], J=J,
        fast_names=("x1", "x2"), slow_names=("y1", "y2"), small_gains=("eta", "kappa", "mu"),
        autonomous=False, reduction_defect=0.0,
        orbit_residual=_max_over_period(resid, t, 2 * np.pi / w),
    )


def _tail(v):
    """``v[1:]`` of a CasADi column (CasADi slices a 1 x 1 matrix to 1 x 0, not 0 x 1)."""
    return v[1:, 0] if v.size1() > 1 else ca.SX(0, 1)


def _thesis_coordinates(controller: ControllerModel, omega: float):
    """Maps ``X -> w`` and ``w -> X`` of the proofs of Theorems 5 and 6 (SX Functions)."""
    n = controller.n
    alpha = controller.gains["amplitude"]
    t_in = ca.DM(controller.t_in)
    t_in_inv = ca.DM(np.linalg.inv(controller.t_in))
    X = ca.SX.sym("X", 3 * n + 3)
    q, qd = X[:n], X[n : 2 * n]
    x1, x2, y1, y2, y3 = X[2 * n], X[2 * n + 1], X[2 * n + 2], X[2 * n + 3], X[2 * n + 4 :]
    z, zd = ca.mtimes(t_in, q), ca.mtimes(t_in, qd)
    w_of_X = ca.vertcat(
        ca.atan2(x1, x2), ca.sqrt(x1**2 + x2**2), z[0] - x1, _tail(z), zd[0] - omega * x2, _tail(zd),
        alpha * y1, alpha * omega * y2, alpha * omega * y3,
    )
    W = ca.SX.sym("w", 3 * n + 3)
    th, r, e1, z2 = W[0], W[1], W[2], W[3 : n + 2]
    e2, zd2 = W[n + 2], W[n + 3 : 2 * n + 2]
    Y1, Y2, Y3 = W[2 * n + 2], W[2 * n + 3], W[2 * n + 4 :]
    x1w, x2w = r * ca.sin(th), r * ca.cos(th)
    X_of_w = ca.vertcat(
        ca.mtimes(t_in_inv, ca.vertcat(e1 + x1w, z2)),
        ca.mtimes(t_in_inv, ca.vertcat(e2 + omega * x2w, zd2)),
        x1w, x2w, Y1 / alpha, Y2 / (alpha * omega), Y3 / (alpha * omega),
    )
    psi = ca.Function("to_thesis", [X], [w_of_X, ca.jacobian(w_of_X, X)])
    phi = ca.Function("from_thesis", [W], [X_of_w])
    names_fast = ("r", "e1") + tuple(f"z2_{i + 1}" for i in range(n - 1)) + ("e2",) + tuple(
        f"zdot2_{i + 1}" for i in range(n - 1))
    names_slow = ("alpha*y1", "alpha*omega*y2") + tuple(f"alpha*omega*y3_{i + 1}" for i in range(n - 1))
    return psi, phi, names_fast, names_slow


def _thesis_jacobian(controller: ControllerModel, M, D, K, omega: float, w_orbit: ca.SX):
    """Vector field in thesis coordinates, its Jacobian, both on ``w_orbit``."""
    loop = entrainment_loop(controller)
    psi, phi, nf, ns = _thesis_coordinates(controller, omega)
    W = ca.SX.sym("w", loop.nX)
    Xw = phi(W)
    _, dpsi = psi(Xw)
    Fw = ca.mtimes(dpsi, loop.f(Xw, M, D, K))
    Jw = ca.jacobian(Fw, W)
    return ca.substitute(Fw, W, w_orbit), ca.substitute(Jw, W, w_orbit), nf, ns


def entrainment_split(controller: ControllerModel, M, D, K) -> PeriodicSplit:
    """Split of Theorems 5 and 6: ``Sigma(t)`` of the closed loop in thesis coordinates.

    Parameters
    ----------
    controller : ControllerModel
        From :func:`cpgdesign.design.models.aho.entrainment_controller`.
    M, D, K : array_like
        The plant the design is for.

    Raises
    ------
    NumericalError
        If the controller's mode shape is not a mode of the plant (no natural oscillation).
    """
    target = entrainment_target(controller, M, D, K)
    if target is None:
        raise NumericalError(
            "entrainment orbit: the controller's mode shape is not a mode of this plant, so "
            "(3.31) is not a solution; give [plant].mode_shape as a generalised eigenvector of (K, M)"
        )
    n = controller.n
    g = controller.gains
    c0 = controller.with_gains(allow_zero_gains=True, gamma=0.0, eta=0.0, kappa=0.0,
                               zeta=0.0 if n > 1 else None)
    alpha, w = g["amplitude"], target.omega
    t = ca.SX.sym("t")
    w_orbit = ca.vertcat(w * t, alpha, ca.DM.zeros(2 * n), alpha * w, alpha * w * target.d,
                         alpha * w * ca.DM(target.delta))
    Fw, Jw, nf, ns = _thesis_jacobian(controller, M, D, K, w, w_orbit)
    _, Jw0, _, _ = _thesis_jacobian(c0, M, D, K, w, w_orbit)
    T = 2 * np.pi / w
    nfast = 2 * n + 1
    Sig, Sig0 = Jw[1:, 1:], Jw0[1:, 1:]
    velocity = ca.vertcat(w, ca.DM.zeros(3 * n + 2))
    return PeriodicSplit(
        period=T, t=t, A1=Sig0[:nfast, :nfast], A2=Sig0[:nfast, nfast:], C1=Sig[nfast:, :nfast],
        C2=Sig[nfast:, nfast:], J=Sig, fast_names=nf, slow_names=ns,
        small_gains=("gamma", "eta", "kappa") + (("zeta",) if n > 1 else ()),
        autonomous=True, reduction_defect=_max_over_period(Jw[:, 0], t, T),
        orbit_residual=_max_over_period(Fw - velocity, t, T),
    )


# ----------------------------------------------------------------------------- Lemma 1
@dataclass
class Lemma1Result:
    """The quantities of Lemma 1 for one design.

    Attributes
    ----------
    period : float
    L0 : ndarray (nx, ny)
        ``L_o(0)``, the periodic solution of (3.7) at ``t = 0``.
    t : ndarray
        Sample times on ``[0, T]``.
    L : ndarray (len(t), nx, ny)
        ``L_o`` at the sample times.
    B : ndarray (ny, ny)
        ``int_0^T (C2 + C1 L_o) dt`` (3.8).
    B_eigenvalues : ndarray of complex
    B_hurwitz : bool
    A1_multipliers : ndarray of complex
        Floquet multipliers of ``x' = A1(t) x`` (the eigenvalues of ``Phi(T)``).
    A1_stable : bool
        All inside the unit circle.
    periodicity_residual : float
        ``|L(T) - L(0)|`` of the computed solution.
    """

    period: float
    L0: np.ndarray
    t: np.ndarray
    L: np.ndarray
    B: np.ndarray
    B_eigenvalues: np.ndarray
    B_hurwitz: bool
    A1_multipliers: np.ndarray
    A1_stable: bool
    periodicity_residual: float


def lemma1(split: PeriodicSplit, samples: int = 65, tol: float = TOL) -> Lemma1Result:
    """Periodic ``L_o`` of (3.7), averaged matrix ``B`` of (3.8), stability of ``A1``.

    Parameters
    ----------
    split : PeriodicSplit
    samples : int
        Number of sample times of ``L_o`` over ``[0, T]`` (both ends).
    tol : float
        CVODES tolerances.

    Raises
    ------
    NumericalError
        If ``I - Phi(T)`` is singular (``A1`` has a multiplier at 1: no unique periodic
        ``L_o``).
    """
    nx, ny, T, t = split.nx, split.ny, split.period, split.t
    Phi = ca.SX.sym("Phi", nx, nx)
    Lp = ca.SX.sym("Lp", nx, ny)
    x = ca.vertcat(ca.vec(Phi), ca.vec(Lp))
    ode = ca.vertcat(ca.vec(ca.mtimes(split.A1, Phi)), ca.vec(ca.mtimes(split.A1, Lp) + split.A2))
    quad = ca.vertcat(ca.vec(ca.mtimes(split.C1, Phi)), ca.vec(split.C2 + ca.mtimes(split.C1, Lp)))
    grid = np.linspace(0.0, T, samples)
    integ = ca.integrator("lemma1", "cvodes", {"x": x, "t": t, "ode": ode, "quad": quad}, 0.0, grid[1:],
                          {"abstol": tol, "reltol": tol, "quad_err_con": True})
    x0 = np.concatenate([np.eye(nx).ravel(order="F"), np.zeros(nx * ny)])
    out = integ(x0=x0)
    xf, qf = np.asarray(out["xf"]), np.asarray(out["qf"])
    xs = np.column_stack([x0, xf])
    Phis = xs[: nx * nx].T.reshape(-1, nx, nx, order="F")
    Lps = xs[nx * nx :].T.reshape(-1, nx, ny, order="F")
    PhiT, LpT = Phis[-1], Lps[-1]
    lhs = np.eye(nx) - PhiT
    if np.linalg.cond(lhs) > 1e12:
        raise NumericalError(
            "Lemma 1: x' = A1(t) x has a Floquet multiplier at 1, so (3.7) has no unique periodic "
            "solution L_o; the fast/slow split does not apply to these gains (try mu > 0)"
        )
    L0 = np.linalg.solve(lhs, LpT)
    L = Phis @ L0 + Lps
    Q1 = qf[: ny * nx, -1].reshape(ny, nx, order="F")
    Q2 = qf[ny * nx :, -1].reshape(ny, ny, order="F")
    B = Q1 @ L0 + Q2
    beig = np.linalg.eigvals(B)
    a1m = np.linalg.eigvals(PhiT)
    return Lemma1Result(
        period=T, L0=L0, t=grid, L=L, B=B, B_eigenvalues=beig, B_hurwitz=bool(np.all(beig.real < 0)),
        A1_multipliers=a1m[np.argsort(-np.abs(a1m))], A1_stable=bool(np.all(np.abs(a1m) < 1)),
        periodicity_residual=float(np.abs(L[-1] - L[0]).max()),
    )


# ----------------------------------------------------------------------------- Floquet
def split_floquet(split: PeriodicSplit, tol: float = TOL) -> FloquetResult:
    """Floquet multipliers of the whole periodic system ``split.J`` (``Sigma(t)``)."""
    _, Phi, tr, Abar = cvodes_variational(split.t, ca.SX(0, 1), ca.SX(0, 1), split.J, np.zeros(0), split.period, tol)
    return floquet_from_monodromy(Phi, split.period, tr, Abar)


def loop_floquet(controller: ControllerModel, M, D, K, tol: float = TOL) -> tuple[FloquetResult, float]:
    """Exact Floquet multipliers of the closed loop (plant + controller) along (3.22)/(3.31).

    Returns
    -------
    FloquetResult
        With the trivial multiplier (``trivial``, ``trivial_defect``) set apart.
    float
        Periodicity residual ``|X(T) - X(0)|`` of the nonlinear solution from the orbit.
    """
    target = entrainment_target(controller, M, D, K)
    if target is None:
        raise NumericalError("closed-loop orbit: the controller's mode shape is not a mode of this plant")
    loop = entrainment_loop(controller)
    X = ca.SX.sym("X", loop.nX)
    t = ca.SX.sym("t")
    Xdot = loop.f(X, M, D, K)
    A = ca.jacobian(Xdot, X)
    X0 = target.state(controller, 0.0)[0]
    T = 2 * np.pi / target.omega
    XT, Phi, tr, Abar = cvodes_variational(t, X, Xdot, A, X0, T, tol)
    return floquet_from_monodromy(Phi, T, tr, Abar, autonomous=True), float(np.abs(XT - X0).max())


def oscillator_floquet(mu, gamma, eta, kappa, amplitude, omega, phase=0.0, tol: float = TOL) -> tuple:
    """Floquet multipliers of (3.17) along (3.18) (driven, so no trivial multiplier)."""
    model = adaptive_oscillator(mu, gamma, eta, kappa)
    X = ca.SX.sym("X", 4)
    t = ca.SX.sym("t")
    z = amplitude * ca.sin(omega * t + phase)
    Xdot = model.f(X, z)
    X0 = np.array([amplitude * np.sin(phase), amplitude * np.cos(phase), omega, amplitude])
    T = 2 * np.pi / omega
    XT, Phi, tr, Abar = cvodes_variational(t, X, Xdot, ca.jacobian(Xdot, X), X0, T, tol)
    return floquet_from_monodromy(Phi, T, tr, Abar), float(np.abs(XT - X0).max())


# ----------------------------------------------------------------------------- design
#: Tolerances of the ``conditions`` of a design.
ORBIT_TOL = 1e-8
TRIVIAL_TOL = 1e-6




# ----------------------------------------------------------------------------- error bound
#: Accepted contraction of successive changes of a CVODES result when its tolerance is divided by 10:
#: tolerance proportionality makes it about 10, but the error control of a variable-step method
#: makes it erratic, so only a halving per decade is required (``q_min = 2``: the tail is at most
#: the last change); above 100 the tail is taken from the change before.
CVODES_RATIO_RANGE = (2.0, 100.0)

#: Rounding level of a multiplier modulus (the smallest Floquet tolerance; the RIO's ``floquet_floor``).
FLOQUET_FLOOR = 1e-9


def cvodes_bound(run, first: float, tol: float = TOL, floor: float = FLOQUET_FLOOR) -> ResolutionBound:
    """Bound on the CVODES error of a result ``first``: the same computation at ``tol / 10`` and ``tol / 100``.

    The rule of :func:`~cpgdesign.design.analysis.floquet.resolution_bound` with
    :data:`CVODES_RATIO_RANGE` and no sign requirement (error control gives the error no fixed
    sign): twice the change seen plus its tail, at least ``floor``; when the changes are all
    below ``floor`` (the usual case at ``tol = 1e-12``) the bound is about the floor.  A failing
    tighter run (CVODES gives up, or the computation raises
    :class:`~cpgdesign.design.errors.NumericalError`) leaves the bound infinite.

    Parameters
    ----------
    run : callable
        ``run(tol) -> float``: the result computed with CVODES tolerance ``tol``.
    first : float
        ``run(tol)``, already computed.
    tol : float
        The CVODES tolerance of ``first``.
    floor : float
        Rounding floor, relative to ``max(1, |first|)``.

    Returns
    -------
    ResolutionBound
        ``levels`` are the tolerances.
    """
    values, levels = [float(first)], [tol]
    for factor in (10.0, 100.0):
        try:
            values.append(float(run(tol / factor)))
        except (RuntimeError, NumericalError):
            values.append(float("inf"))
        levels.append(tol / factor)
    return resolution_bound(values, floor=floor, ratio_range=CVODES_RATIO_RANGE, signed=False, levels=levels)


def floquet_bound(run, first: FloquetResult, tol: float = TOL, floor: float = FLOQUET_FLOOR) -> ResolutionBound:
    """Bound on the CVODES error of ``first.floquet_max`` (:func:`cvodes_bound`).

    Parameters
    ----------
    run : callable
        ``run(tol) -> FloquetResult``, for example ``lambda t: loop_floquet(c, M, D, K, tol=t)[0]``.
    first : FloquetResult
        ``run(tol)``, already computed.
    tol, floor : float

    Returns
    -------
    ResolutionBound
    """
    return cvodes_bound(lambda t: run(t).floquet_max, first.floquet_max, tol, floor)


def a1_bound(split: PeriodicSplit, first: Lemma1Result, tol: float = TOL,
             floor: float = FLOQUET_FLOOR) -> ResolutionBound:
    """Bound on the CVODES error of the largest ``|A1 multiplier|`` of :func:`lemma1` (:func:`cvodes_bound`)."""
    def a1max(result: Lemma1Result) -> float:
        return float(np.max(np.abs(result.A1_multipliers))) if np.size(result.A1_multipliers) else 0.0

    return cvodes_bound(lambda t: a1max(lemma1(split, tol=t)), a1max(first), tol, floor)
