"""The sampled loop's sample map, its periodic orbit and its linearization (:mod:`cpgdesign.codegen.sampled`'s notes).

The map ``(x_p, x_c)_(k+1) = F(x_p, x_c; t_k)`` of one sample: the design's continuous plant and human
(:class:`~cpgdesign.design.models.sampled_world.SampledWorld`) integrated between samples with the toolkit's RK4
step, the force held, closed with the controller's step Function (:func:`sample_map`, :func:`point_map`); one
period of it (:func:`run_period`) and its monodromy (:func:`monodromy`); the periodic orbit by Newton shooting on
``F^N``, or the AHO's invariant circle (:func:`periodic_orbit`), and its multipliers (:func:`multipliers`); the
orbit of a certified sample time with its per-sample Jacobians (:func:`sampled_orbit`) and the plant part of the
map as numbers (:func:`plant_sample_map`), which the float rounding bound (:mod:`cpgdesign.codegen.rounding`)
uses.  :mod:`cpgdesign.codegen.sampled` builds the certificate on them and re-exports the public names.

The steady tracking error of the sampled loop (:func:`tracking_error`) is read off the orbit: the verification
scenarios' ``tracking_error`` (``sum (z_k - z_d(t_k))^2 / sum z_d(t_k)^2``) of a run that has settled on it.  The
design layer predicts it for a design at a sample time with its own discrete step (:func:`steady_tracking_error`,
what the RIO choice checks before it commits); codegen's certificate takes it with the generated step.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.analysis.shooting import newton_shooting
from cpgdesign.design.models.sampled_world import SampledWorld

__all__ = ["SampleMap", "sample_map", "run_period", "monodromy", "periodic_orbit", "multipliers", "point_map",
           "SampledOrbit", "sampled_orbit", "plant_sample_map", "plant_substeps", "tracking_error", "steady_tracking_error", "PLANT_STEP",
           "NEWTON_TOL", "NEWTON_MAX"]

#: Largest ``|lambda| h`` of one plant RK4 substep (``lambda`` the plant's fastest eigenvalue).
PLANT_STEP = 0.05

#: Newton shooting: stop when the periodicity residual is below this (relative to the state's size).
NEWTON_TOL = 1e-12

#: Newton iterations at most.
NEWTON_MAX = 12


# ----------------------------------------------------------------------------- the sample map
@dataclass(frozen=True)
class SampleMap:
    """The sample map of one (world, controller step, dt, plant substeps), with its Jacobian."""

    F: ca.Function       # (xs, w) -> (xs_next, u)
    J: ca.Function       # (xs, w) -> dxs_next/dxs
    W: np.ndarray        # (nw, N) the forcing at the stage times of each sample of one period
    N: int
    dt: float

    @functools.cached_property
    def period(self) -> ca.Function:
        """``F`` accumulated over the ``N`` samples of a period, built once per map (:func:`run_period`)."""
        return self.F.mapaccum("period", self.N)


def sample_map(world: SampledWorld, step: ca.Function, dt: float, N: int, substeps: int) -> SampleMap:
    """The sample map of ``world`` closed with ``step`` at ``dt``: ``substeps`` plant RK4 steps a sample, ``N`` a period."""
    n, nxs = world.n, 2 * world.n + step.size1_in(0)
    xs = ca.SX.sym("xs", nxs)
    stages = 2 * substeps + 1  # forcing at t_k + j h / 2, j = 0..2 substeps
    w = ca.SX.sym("w", 2 * n * stages)
    xp, xc = xs[: 2 * n], xs[2 * n:]
    xc_next, u = step(xc, xp[:n])
    A, B = ca.DM(world.A), ca.DM(world.B)
    h = dt / substeps

    def f(tt, x):
        r = ca.mtimes(A, x) + ca.mtimes(B, u)
        if world.forcing is not None:
            j = int(round(tt / (h / 2)))
            r = r + w[2 * n * j: 2 * n * (j + 1)]
        return r

    x = xp
    for j in range(substeps):
        x = rk4_step(f, j * h, x, h)
    nxt = ca.vertcat(x, xc_next)
    F = ca.Function("sample", [xs, w], [nxt, u])
    J = ca.Function("sample_jacobian", [xs, w], [ca.jacobian(nxt, xs)])
    if world.forcing is not None:
        ts = ca.SX.sym("t")
        fo = ca.Function("forcing", [ts], [ca.densify(world.forcing(ts))])
        times = (np.arange(N)[:, None] * dt + np.arange(stages)[None, :] * (h / 2)).ravel()
        vals = np.asarray(fo.map(times.size)(times.reshape(1, -1)), dtype=float)  # (2n, N stages)
        # column k of W: the forcing at the stages of sample k, stage after stage
        W = vals.reshape(2 * n, N, stages).transpose(2, 0, 1).reshape(stages * 2 * n, N)
    else:
        W = np.zeros((2 * n * stages, N))
    return SampleMap(F=F, J=J, W=W, N=N, dt=dt)


def run_period(mp: SampleMap, xs0: np.ndarray):
    """One period from ``xs0``: the states ``(nxs, N + 1)`` and forces ``(n, N)``."""
    X, U = mp.period(xs0, mp.W)
    X = np.column_stack([xs0, np.asarray(X, dtype=float)])
    return X, np.asarray(U, dtype=float)


def monodromy(mp: SampleMap, X: np.ndarray, chunk: int = 20000) -> np.ndarray:
    """``J_(N-1) ... J_0`` along the states ``X``, the Jacobians evaluated ``chunk`` samples at a time."""
    nxs = X.shape[0]
    Phi = np.eye(nxs)
    for k0 in range(0, mp.N, chunk):
        m = min(chunk, mp.N - k0)
        Js = np.asarray(mp.J.map(m)(X[:, k0:k0 + m], mp.W[:, k0:k0 + m]), dtype=float).reshape(nxs, m, nxs)
        for k in range(m):  # [J_k0, J_k0+1, ..] side by side
            Phi = Js[:, k, :] @ Phi
    return Phi


def periodic_orbit(world: SampledWorld, mp: SampleMap):
    """The periodic orbit (RIO) or the invariant circle's N-sample stretch (AHO): states, forces, residual."""
    scale = max(1.0, float(np.abs(world.xs0).max()))
    x = np.asarray(world.xs0, dtype=float)
    for _ in range(world.settle_periods):
        X, _ = run_period(mp, x)
        x = X[:, -1]
        if not np.all(np.isfinite(x)) or np.abs(x).max() > 1e6 * scale:
            return None, None, math.inf, "the sampled loop diverges from the continuous orbit"
    if world.autonomous:
        X, U = run_period(mp, x)
        return X, U, float(np.abs(X[:, -1] - x).max()), None

    def period_map(v):  # F^N, its monodromy evaluated only for a step
        X, U = run_period(mp, v)
        return X[:, -1], lambda: monodromy(mp, X), X, U

    sol = newton_shooting(period_map, x, tol=NEWTON_TOL, max_iter=NEWTON_MAX, scale=scale, final_evaluation=True)
    X, U = sol.extra
    res = sol.residual
    if sol.status == "singular":
        return X, U, res, "Newton shooting: singular (a multiplier at 1)"
    if sol.status in ("diverged", "nonfinite"):
        return None, None, math.inf, "Newton shooting diverged"
    if res <= 1e-8 * scale:
        return X, U, res, None
    return X, U, res, f"Newton shooting did not converge (residual {res:.3g})"


def multipliers(world: SampledWorld, mp: SampleMap, X) -> tuple[float, np.ndarray, float | None, np.ndarray]:
    """``(floquet_max, multipliers, trivial_defect, monodromy)`` along ``X``; the AHO's trivial multiplier set apart."""
    Phi = monodromy(mp, X)
    mult = np.linalg.eigvals(Phi)
    mult = mult[np.argsort(-np.abs(mult))]
    if world.autonomous:
        i = int(np.argmin(np.abs(mult - 1)))
        rest = np.delete(mult, i)
        return float(np.abs(rest).max()), mult, float(abs(mult[i] - 1)), Phi
    return float(np.abs(mult).max()), mult, None, Phi


def point_map(world: SampledWorld, dc, dt: float, N: int):
    """The controller step at ``dt``, the plant substeps and the sample map of one certified sample time."""
    step = dc.step_at(dt)
    S = plant_substeps(world, dt)
    return step, S, sample_map(world, step, dt, N, S)


def plant_substeps(world: SampledWorld, dt: float) -> int:
    """Plant RK4 substeps a sample: ``|lambda| h <= PLANT_STEP`` for the plant's fastest eigenvalue, at least 2."""
    rate = float(np.abs(np.linalg.eigvals(world.A)).max())
    return max(2, math.ceil(dt * rate / PLANT_STEP - 1e-12))


@dataclass(frozen=True)
class SampledOrbit:
    """The periodic orbit of one certified sample time and the sample map's linearization along it.

    Attributes
    ----------
    point : SampledPoint
        The certified sample time it belongs to.
    step : casadi.Function
        The controller step at ``point.dt`` (the generated step's Function at the design's ``dt``).
    F : casadi.Function
        The sample map ``(xs, w) -> (xs_next, u)``, ``xs = (x_p, x_c)``.
    W : ndarray (nw, N)
        The forcing input ``w`` of each sample of one period.
    X : ndarray (nxs, N + 1)
        The orbit's states at ``t_k = k dt``, ``k = 0..N`` (``X[:, N] = X[:, 0]`` up to the residual).
    U : ndarray (n, N)
        The forces on the orbit.
    J : ndarray (N, nxs, nxs)
        ``J[k] = d xs_(k+1) / d xs_k`` on the orbit (their product is the monodromy).
    C : ndarray (N, n, nxs)
        ``C[k] = d u_k / d xs_k`` on the orbit.
    """

    point: SampledPoint
    step: ca.Function
    F: ca.Function
    W: np.ndarray
    X: np.ndarray
    U: np.ndarray
    J: np.ndarray
    C: np.ndarray


def sampled_orbit(world: SampledWorld, dc, point: SampledPoint) -> SampledOrbit | None:
    """The orbit of a certified point with the per-sample Jacobians (recomputed as
    :func:`~cpgdesign.codegen.sampled.sampled_certificate` did).

    Parameters
    ----------
    world : SampledWorld
    dc : DiscreteController
    point : SampledPoint
        One of :attr:`SampledCertificate.points`.

    Returns
    -------
    SampledOrbit or None
        None for an autonomous world (the AHO: an invariant circle, no periodic orbit) or a
        point without an orbit.
    """
    if world.autonomous or point.problem is not None:
        return None
    step, _, mp = point_map(world, dc, point.dt, point.samples)
    X, U, _, problem = periodic_orbit(world, mp)
    if problem is not None:
        return None
    nxs, N = X.shape[0], mp.N
    J = np.asarray(mp.J.map(N)(X[:, :-1], mp.W), dtype=float).reshape(nxs, N, nxs).transpose(1, 0, 2)
    xs = ca.SX.sym("xs", nxs)
    w = ca.SX.sym("w", mp.W.shape[0])
    Cf = ca.Function("output_jacobian", [xs, w], [ca.jacobian(mp.F(xs, w)[1], xs)])
    n = U.shape[0]
    C = np.asarray(Cf.map(N)(X[:, :-1], mp.W), dtype=float).reshape(n, N, nxs).transpose(1, 0, 2)
    return SampledOrbit(point=point, step=step, F=mp.F, W=mp.W, X=X, U=U, J=J, C=C)


def plant_sample_map(world: SampledWorld, orbit: SampledOrbit):
    """The plant part of the sample map as numbers: ``x_p(k+1) = Ad x_p(k) + Bd u(k) + w[:, k mod N]``.

    The plant part of :func:`sample_map` is affine in ``(x_p, u)``; it is evaluated here with
    the same RK4 substeps and forcing stages, closed with a trivial controller whose state is
    the force (``u = x_c``).

    Parameters
    ----------
    world : SampledWorld
    orbit : SampledOrbit
        The certified sample time (``dt``, ``N``, plant substeps) and its forcing.

    Returns
    -------
    Ad : ndarray (2n, 2n)
    Bd : ndarray (2n, n)
    w : ndarray (2n, N)
        The forcing's contribution over each sample of one period.
    """
    n, p = world.n, orbit.point
    xc, zz = ca.SX.sym("u", n), ca.SX.sym("z", n)
    hold = ca.Function("hold", [xc, zz], [xc, xc])
    mp = sample_map(world, hold, p.dt, p.samples, p.plant_substeps)
    jac = np.asarray(mp.J(np.zeros(3 * n), mp.W[:, 0]), dtype=float)
    w = np.asarray(mp.F.map(p.samples)(np.zeros((3 * n, p.samples)), mp.W)[0], dtype=float)[: 2 * n]
    return jac[: 2 * n, : 2 * n], jac[: 2 * n, 2 * n:], w


def tracking_error(world: SampledWorld, X: np.ndarray, dt: float, N: int) -> float | None:
    """The steady tracking error of the sampled loop on its orbit ``X`` (module notes); None without a target.

    ``sum_k |z_k - z_d(t_k)|^2 / sum_k |z_d(t_k)|^2`` over the ``N`` samples of one period, ``t_k = k dt``
    (the world's orbit starts at ``t = 0``), every DOF together: the scenarios' ``tracking_error``.
    """
    if world.target is None:
        return None
    t = np.arange(N) * dt
    zd = np.asarray(world.target(t), dtype=float).reshape(world.n, N)
    z = np.asarray(X, dtype=float)[: world.n, :N]
    return float(np.sum((z - zd) ** 2) / np.sum(zd**2))


def steady_tracking_error(doc, dt: float, substeps: int = 1) -> float | None:
    """The design layer's prediction of the sampled loop's steady tracking error at ``dt`` (module notes).

    The design's world (its kind's :attr:`~cpgdesign.design.kinds.ControllerKind.sampled_world`) closed with the
    design's controller stepped as the generated C steps it (:func:`~cpgdesign.design.models.controller.discrete_step`,
    ``substeps`` RK4 steps a sample, the kind's output rule), without the envelope (on the orbit it does not act).
    None when the design has no target or the sampled loop has no periodic orbit.

    Parameters
    ----------
    doc : DesignDocument
    dt : float
        Sample time (s).
    substeps : int
        RK4 steps of the controller a sample.
    """
    from cpgdesign.design.kinds import kind_of
    from cpgdesign.design.models.controller import controller_of, discrete_output, discrete_step

    world = kind_of(doc).sampled_world(doc)
    if world is None or world.target is None:
        return None
    ctrl = controller_of(doc)
    step = discrete_step(ctrl.f, ctrl.h, dt, substeps, output=discrete_output(doc.controller))
    N = max(1, round(world.period / dt))
    dtp = world.period / N
    X, _, _, problem = periodic_orbit(world, sample_map(world, step, dtp, N, plant_substeps(world, dtp)))
    return None if problem is not None else tracking_error(world, X, dtp, N)
