"""The sampled-data certificate: the closed loop with the discrete controller that is shipped.

The design's certificate (Floquet multipliers of (14), Lemma 1 for the AHO) is for the
continuous-time loop.  The C that ships is the discrete controller of
:mod:`cpgdesign.codegen.discrete`: at ``t_k = k dt`` it reads ``z(t_k)``, returns
``u_k = h(x_k, z_k)`` (the AHO ``h(x_{k+1}, z_k)``) and advances its state by ``substeps`` RK4
steps with ``z`` held;
``u_k`` is held over ``[t_k, t_k+1)`` (zero-order hold).  This module certifies that loop:

the world
    the design's continuous plant and human (:class:`SampledWorld`, built by the design layer for the
    design's kind: :mod:`cpgdesign.design.models.sampled_world`): for the 1-DOF RIO
    the plant (1) with the human (6) in the form (2.4), ``v = alpha z' + beta z + gamma(t)``
    and the feedforward that makes ``z_d`` a solution of the continuous loop
    (:func:`cpgdesign.design.models.feedforward.rio_feedforward`); for the n-DOF RIO the
    plant rebuilt from the modal data and the open-loop human ``v = v_o - u_d`` of
    Theorem 3; for the AHO the plant of the design with no human (thesis ch. 3).  Between
    samples the plant is integrated with the toolkit's RK4 step, ``plant_substeps``
    steps with ``|lambda| h <=`` :data:`PLANT_STEP` (``lambda`` the plant's fastest
    eigenvalue), the held force and the feedforward at the stage times;
the sample map
    ``(x_p, x_c)_(k+1) = F(x_p, x_c; t_k)``: the controller part is
    :attr:`~cpgdesign.codegen.discrete.DiscreteController.step_function` itself (the
    Function the C is emitted from), without the envelope: the certificate checks that
    the sampled orbit stays inside the envelope (:attr:`SampledPoint.envelope_use` < 1),
    where the C's step is that Function;
the orbit and the multipliers
    RIO: the forcing has period ``T = 2 pi / omega``.  When ``T / dt`` is an integer
    ``N``, the sampled loop has a ``T``-periodic orbit of ``N`` samples, found by Newton
    shooting on ``F^N`` (after a few periods of forward simulation from the continuous
    orbit), and its multipliers are the eigenvalues of the monodromy
    ``Phi = J_(N-1) ... J_0``, ``J_k`` the CasADi Jacobian of ``F`` on the orbit.  When
    ``T / dt`` is not an integer the loop is quasi-periodic; what is certified are the two
    commensurate sample times that bracket ``dt``, ``T / ceil(T / dt) <= dt <= T / floor(T / dt)``
    (they differ from ``dt`` by less than ``dt^2 / T``), and :attr:`SampledCertificate.floquet_max`
    is the larger of their two values (:attr:`SampledCertificate.spread` their difference: how
    much the multiplier moves across the bracket).  AHO: the loop is autonomous and its
    sampled version has an invariant circle, not a periodic orbit (the oscillator's phase per
    sample is not commensurate with ``2 pi``); after :data:`AHO_SETTLE_PERIODS` periods on it,
    the multipliers are those of the ``N = round(T / dt)``-sample linearization along the
    circle, with the trivial one (closest to 1) set apart and its distance from 1 reported
    (``trivial_defect``: it measures how far that ``N``-sample product is from a monodromy).
the tolerance
    the controller's step is the shipped arithmetic itself, so what the certificate can get
    wrong is the plant's integration between samples: ``floquet_max`` is recomputed with 2, 4
    (up to 16) x the plant substeps and bounded by the design layer's rule for RK4 results
    (:func:`cpgdesign.design.analysis.floquet.refined_bound`: twice the change seen plus its
    geometric tail, the contraction of the changes checked against RK4's order, at least
    :data:`TOLERANCE_FLOOR`; ``inf``, nothing certified, when it does not converge so);
    ``floquet_max + tolerance < 1`` is required.  For the AHO the ``N``-sample product is not
    exactly a monodromy (the sampled period is not ``N dt``), and its eigenvalues move with the
    point of the circle it starts from by about the trivial multiplier's distance from 1
    (measured on ``thesis_fig33`` / ``thesis_fig34`` at 1 ms: ``floquet_max`` moved by 1.1e-4 /
    4.8e-4 between 4, 40 and 200 settling periods; ``trivial_defect`` 1.5e-3 / 4.8e-4), so its
    tolerance is at least ``trivial_defect``;
the damping compensation
    the first harmonic ``U_1`` of the held force on the sampled orbit (exact for the
    zero-order-hold signal: ``U_1 = (2/T) sum_k u_k int_(t_k)^(t_k+dt) e^(-j omega t) dt``)
    against Theorem 1's ``delta z_d'`` (RIO; per DOF ``M E diag(delta) z_m'`` for n DOF):
    ``error = |U_1 - ref| / |ref|``, amplitude ``|U_1| / |ref|``, phase ``arg(U_1 / ref)``;
    the continuous design's own error (the same formula on its orbit) is reported beside
    it and the sampled error may exceed it by at most ``compensation_tol``
    (:data:`COMPENSATION_TOL` = 0.05, i.e. 5 % of ``delta a omega``: at the slowest usual
    rate, 100 Hz, and the bundled designs' ``omega <= 2.5`` rad/s the zero-order hold and the
    sample delay add about ``1.5 omega dt <= 0.04`` rad of phase).  The AHO has no
    compensation target (its force entrains the plant's own mode): ``None``.

The sample time
---------------
``codegen --dt auto`` (:func:`choose_dt`) tries the usual control rates
:data:`RATES_HZ` from the slowest up and takes the first (the longest ``dt``) whose
certificate and compensation hold.  A ``dt`` the sampled loop holds is accepted whatever
``dt * rho`` is (:mod:`cpgdesign.codegen.settings` picks only the RK4 substeps from
``rho``).

Cost (2 shared cores, ``benchmarks/sampled_certificate.py``, at 1 ms): the whole certificate
0.24 s (``thesis_fig33``) to 2.3 s (``two_dof_rayleigh``, two bracketing sample times); one
period of the orbit with its ``N`` Jacobians 0.06-0.13 s by ``mapaccum`` and ``map`` in
CasADi's virtual machine against 0.39-0.83 s by a Python loop over the samples (3-10 x;
the same monodromy to the bit).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import KINDS
from cpgdesign.design.models.sampled_world import AHO_SETTLE_PERIODS, TRACKING_MAX, SampledWorld

from cpgdesign.design.analysis.sample_map import (NEWTON_MAX, NEWTON_TOL, PLANT_STEP, SampledOrbit, multipliers, periodic_orbit,
                         plant_sample_map, point_map, sample_map, sampled_orbit, tracking_error)

__all__ = ["SampledWorld", "SampledPoint", "SampledCertificate", "SampledOrbit", "sampled_world",
           "sampled_certificate", "check_sample_time", "sampled_orbit", "plant_sample_map",
           "choose_dt", "RATES_HZ", "COMPENSATION_TOL", "PLANT_STEP", "TOLERANCE_FLOOR",
           "AHO_SETTLE_PERIODS", "MAX_SAMPLES", "NEWTON_TOL", "NEWTON_MAX"]

#: The usual control rates ``--dt auto`` chooses from (Hz), fastest first.
RATES_HZ = (10000, 5000, 2000, 1000, 500, 200, 100)

#: How much the sampled loop's damping compensation error may exceed the continuous design's.
COMPENSATION_TOL = 0.05

#: Smallest tolerance (rounding of the eigenvalues of an ``N``-fold product).
TOLERANCE_FLOOR = 1e-9

#: Most samples per period the certificate takes (``--dt`` shorter than ``T / MAX_SAMPLES`` is refused).
MAX_SAMPLES = 500_000


def sampled_world(doc) -> SampledWorld | None:
    """The world of the certificate for a design document (module notes); None when it has none.

    Parameters
    ----------
    doc : DesignDocument
        ``rio``, ``rio_modal`` or ``aho`` (an AHO document without ``plant`` or whose plant
        lacks the targeted mode has no world: None).

    Returns
    -------
    SampledWorld or None
    """
    kind = KINDS.get(doc.controller)
    if kind is None:
        raise SpecError(f"design.json: controller: no sampled-data certificate for {doc.controller!r}")
    return kind.sampled_world(doc)


@dataclass(frozen=True)
class SampledPoint:
    """The sampled loop at one sample time (module notes).

    Attributes
    ----------
    dt : float
        The sample time certified (``T / N`` for the RIO).
    samples : int
        ``N``, samples per period.
    plant_substeps : int
    floquet_max : float or None
        Largest ``|multiplier|`` (the trivial one left out for the AHO); None: no orbit found.
    fine_floquet_max : float or None
        The same with twice the plant substeps (the bound's second level).
    multipliers : ndarray of complex
    trivial_defect : float or None
        AHO: ``|trivial - 1|``.
    residual : float
        Periodicity residual of the orbit (``|F^N(x) - x|``; the AHO: after settling).
    compensation : dict or None
        ``error``, ``amplitude_ratio``, ``phase`` (:meth:`SampledWorld.compensation`).
    tracking_error : float or None
        The steady tracking error on the orbit (:func:`~cpgdesign.design.analysis.sample_map.tracking_error`;
        None: the world has no target).
    envelope_use : dict of str to float
        Largest ratio of the orbit to each envelope bound (``z_max``, ``dz_max``, ``x_max``,
        ``u_max``, ``du_max``); every one must be < 1.
    problem : str or None
        Why there is no orbit (Newton failed, non-finite state).
    states : ndarray (nxs, N + 1) or None
        ``(x_p, x_c)`` at the samples of the orbit (the AHO: of the stretch linearised along).
    forces : ndarray (n, N) or None
        The force of each sample.
    monodromy : ndarray (nxs, nxs) or None
    bound : float
        Bound on the error of ``floquet_max`` from the plant's integration
        (:func:`cpgdesign.design.analysis.floquet.refined_bound` over 1, 2, 4 (up to 16) x the
        plant substeps; ``inf``: not bounded).
    bound_regime : str
        The bound's regime (``asymptotic``, ``fast``, ``resolved``, ``unresolved``).
    """

    dt: float
    samples: int
    plant_substeps: int
    floquet_max: float | None
    fine_floquet_max: float | None
    multipliers: np.ndarray
    trivial_defect: float | None
    residual: float
    compensation: dict | None
    envelope_use: dict
    problem: str | None = None
    states: np.ndarray | None = field(default=None, repr=False)
    forces: np.ndarray | None = field(default=None, repr=False)
    monodromy: np.ndarray | None = field(default=None, repr=False)
    bound: float = math.inf
    bound_regime: str = "unresolved"
    tracking_error: float | None = None

    @property
    def tolerance(self) -> float:
        """:attr:`bound` (the plant substeps' resolution bound); the AHO: at least ``trivial_defect`` (module notes)."""
        if self.floquet_max is None or not math.isfinite(self.bound):
            return math.inf
        return self.bound if self.trivial_defect is None else max(self.bound, self.trivial_defect)


def _envelope_use(env, world: SampledWorld, X: np.ndarray, U: np.ndarray) -> dict:
    n = world.n
    z, xc = X[:n, :-1], X[2 * n:, :-1]
    dz = np.abs(np.diff(np.column_stack([z, z[:, :1]]), axis=1)) if not world.autonomous else np.abs(np.diff(z, axis=1))
    du = np.abs(np.diff(np.column_stack([U, U[:, :1]]), axis=1))
    return {"z_max": float((np.abs(z).max(axis=1) / env.z_max).max()),
            "dz_max": float((dz.max(axis=1) / env.dz_max).max()),
            "x_max": float((np.abs(xc).max(axis=1) / env.x_max).max()),
            "u_max": float(np.abs(U).max() / env.u_max),
            "du_max": float(du.max() / env.du_max)}


def _zoh_first_harmonic(U: np.ndarray, dt: float, omega: float) -> np.ndarray:
    """``U_1 = (2/T) sum_k u_k int_(t_k)^(t_k+dt) e^(-j omega t) dt`` of the held force (per DOF)."""
    N = U.shape[1]
    tk = np.arange(N) * dt
    w = np.exp(-1j * omega * tk) * (1 - np.exp(-1j * omega * dt)) / (1j * omega)
    return 2 / (N * dt) * (U @ w)


def _point(world: SampledWorld, dc, dt: float, N: int) -> SampledPoint:
    step, S, mp = point_map(world, dc, dt, N)
    X, U, res, problem = periodic_orbit(world, mp)
    if problem is not None:
        return SampledPoint(dt=dt, samples=N, plant_substeps=S, floquet_max=None, fine_floquet_max=None,
                            multipliers=np.zeros(0, complex), trivial_defect=None, residual=res, compensation=None,
                            envelope_use={}, problem=problem)
    fm, mult, triv, Phi = multipliers(world, mp, X)
    from cpgdesign.design.analysis.floquet import refined_bound
    from cpgdesign.design.errors import NumericalError

    # every level from the same state, over the same stretch: the change is the plant's integration only
    start = dataclasses.replace(world, xs0=X[:, 0], settle_periods=0)

    def at_level(k: int) -> float:  # floquet_max with 2^k times the plant substeps, from this orbit
        fine = sample_map(world, step, dt, N, S * 2**k)
        Xf, _, _, pf = periodic_orbit(start, fine)
        if pf is not None:
            raise NumericalError(pf)
        return multipliers(world, fine, Xf)[0]

    bound = refined_bound(at_level, fm, floor=TOLERANCE_FLOOR, levels=lambda k: S * 2**k)
    comp = world.compensation(_zoh_first_harmonic(U, dt, world.omega)) if world.reference is not None else None
    return SampledPoint(dt=dt, samples=N, plant_substeps=S, floquet_max=fm, fine_floquet_max=bound.values[1],
                        multipliers=mult, trivial_defect=triv, residual=res, compensation=comp,
                        envelope_use=_envelope_use(dc.envelope, world, X, U), states=X, forces=U, monodromy=Phi,
                        bound=bound.bound, bound_regime=bound.regime, tracking_error=tracking_error(world, X, dt, N))


@dataclass(frozen=True)
class SampledCertificate:
    """The sampled-data certificate of a discrete controller at its ``dt`` (module notes).

    Attributes
    ----------
    dt : float
        The requested sample time.
    substeps : int
        The controller's RK4 steps per sample.
    points : tuple of SampledPoint
        The sample times certified (one, or the two that bracket ``dt``).
    world : SampledWorld
    compensation_tol : float
    tracking_max : float
        The largest steady tracking error certified (:data:`TRACKING_MAX`, the scenarios' limit).
    """

    dt: float
    substeps: int
    points: tuple
    world: SampledWorld
    compensation_tol: float = COMPENSATION_TOL
    tracking_max: float = TRACKING_MAX

    @property
    def floquet_max(self) -> float | None:
        """The largest ``floquet_max`` of the points (None if a point has no orbit)."""
        vals = [p.floquet_max for p in self.points]
        return None if any(v is None for v in vals) else float(max(vals))

    @property
    def tolerance(self) -> float:
        """The largest tolerance of the points."""
        return float(max(p.tolerance for p in self.points))

    @property
    def spread(self) -> float:
        """``|floquet_max(dt_hi) - floquet_max(dt_lo)|`` across the bracket (0 for one point)."""
        vals = [p.floquet_max for p in self.points if p.floquet_max is not None]
        return float(max(vals) - min(vals)) if vals else math.inf

    @property
    def compensation(self) -> dict | None:
        """The worst point's compensation (largest error), with ``continuous_error`` and ``tolerance``."""
        comps = [p.compensation for p in self.points if p.compensation is not None]
        if not comps:
            return None
        worst = max(comps, key=lambda c: c["error"])
        cont = self.world.compensation(self.world.continuous_u1)
        return {**worst, "continuous_error": None if cont is None else cont["error"],
                "tolerance": self.compensation_tol}

    @property
    def compensation_ok(self) -> bool:
        """No compensation target, or the sampled error within the continuous one + the tolerance."""
        c = self.compensation
        if c is None:
            return all(p.problem is None for p in self.points)
        return c["error"] <= (c["continuous_error"] or 0.0) + c["tolerance"]

    @property
    def tracking_error(self) -> float | None:
        """The largest steady tracking error of the points (None: no target, or a point without an orbit)."""
        vals = [p.tracking_error for p in self.points]
        return None if not vals or any(v is None for v in vals) else float(max(vals))

    @property
    def tracking_ok(self) -> bool:
        """No target, or the sampled loop's steady tracking error at most :attr:`tracking_max`."""
        if self.world.target is None:
            return True
        te = self.tracking_error
        return te is not None and te <= self.tracking_max

    @property
    def stable(self) -> bool:
        """Every point has an orbit with ``floquet_max + tolerance < 1`` inside the envelope."""
        fm = self.floquet_max
        if fm is None:
            return False
        return fm + self.tolerance < 1 and all(max(p.envelope_use.values()) < 1 for p in self.points)

    @property
    def certified(self) -> bool:
        """:attr:`stable`, :attr:`compensation_ok` and :attr:`tracking_ok`."""
        return self.stable and self.compensation_ok and self.tracking_ok

    def problem(self) -> str | None:
        """One line: why the certificate fails, or None."""
        for p in self.points:
            if p.problem is not None:
                return f"at dt = {p.dt:.6g} s: {p.problem}"
        fm, tol = self.floquet_max, self.tolerance
        if not fm + tol < 1:
            return (f"the sampled loop's largest Floquet multiplier is {fm:.6g} (tolerance {tol:.2g}): not < 1 "
                    f"at dt = {self.dt:g} s")
        for p in self.points:
            k, v = max(p.envelope_use.items(), key=lambda kv: kv[1])
            if v >= 1:
                return f"the sampled orbit reaches the envelope ({k}: {v:.3g} x the bound) at dt = {p.dt:.6g} s"
        if not self.compensation_ok:
            c = self.compensation
            return (f"the damping compensation at dt = {self.dt:g} s is {c['error']:.3g} from Theorem 1's "
                    f"delta z_d' (continuous design {c['continuous_error']:.3g}; allowed + {c['tolerance']:g})")
        if not self.tracking_ok:
            return (f"the sampled loop's steady tracking error at dt = {self.dt:g} s is {self.tracking_error:.4g} > "
                    f"{self.tracking_max:g} (the scenarios' limit; a shorter --dt, --dt auto, or a design with more "
                    "net damping d - alpha - delta)")
        return None

    def summary(self) -> str:
        """One line for the command line."""
        fm = self.floquet_max
        cont = self.world.continuous_floquet_max
        head = (f"sampled-data certificate at dt = {self.dt:g} s: floquet_max {fm:.6g}" if fm is not None
                else f"sampled-data certificate at dt = {self.dt:g} s: no orbit")
        if cont is not None:
            head += f" (continuous {cont:.6g})"
        c = self.compensation
        if c is not None:
            head += f", compensation error {c['error']:.3g} (continuous {c['continuous_error']:.3g})"
        if self.tracking_error is not None:
            head += f", tracking error {self.tracking_error:.3g}"
        return head + ("; certified" if self.certified else f"; NOT certified: {self.problem()}")

    def record(self) -> dict:
        """The manifest's ``sampled`` entry (JSON types)."""
        c = self.compensation
        triv = [p.trivial_defect for p in self.points if p.trivial_defect is not None]
        return {
            "method": ("T/dt samples of the continuous plant and human with the generated step (zero-order hold), "
                       "Newton shooting and the monodromy's eigenvalues" if not self.world.autonomous else
                       "N = round(T/dt)-sample linearization along the sampled loop's invariant circle, trivial "
                       "multiplier set apart"),
            "world": self.world.source,
            "dt_certified": [float(p.dt) for p in self.points],
            "samples_per_period": [int(p.samples) for p in self.points],
            "floquet_max_per_dt": [None if p.floquet_max is None else float(p.floquet_max) for p in self.points],
            "tolerance": None if not math.isfinite(self.tolerance) else float(self.tolerance),
            "tolerance_regime": [p.bound_regime for p in self.points],
            "spread": None if not math.isfinite(self.spread) else float(self.spread),
            "plant_substeps": int(max(p.plant_substeps for p in self.points)),
            "continuous_floquet_max": self.world.continuous_floquet_max,
            "trivial_defect": float(max(triv)) if triv else None,
            "envelope_use": {k: float(max(p.envelope_use.get(k, 0.0) for p in self.points))
                             for k in ("z_max", "dz_max", "x_max", "u_max", "du_max")},
            "compensation": c,
            "tracking_error": self.tracking_error,
            "tracking_max": self.tracking_max if self.world.target is not None else None,
            "problem": self.problem(),
        }


def check_sample_time(world: SampledWorld | None, dt: float) -> float:
    """``T / dt``, the samples per design period, checked: at least 2 (Nyquist), at most :data:`MAX_SAMPLES`.

    Cheap, so codegen refuses a sample time at once, before the step is built (``world`` None: no check, 0).

    Raises
    ------
    SpecError
        Naming ``--dt``.
    """
    if world is None:
        return 0.0
    T = world.period
    r = T / dt
    if r < 2:
        raise SpecError(f"--dt: {dt:g} s is longer than half the design period {T:.4g} s: no sampled loop "
                        "resolves the oscillation (Nyquist)")
    if r > MAX_SAMPLES:
        raise SpecError(f"--dt: {dt:g} s gives {r:.3g} samples per design period {T:.4g} s; the sampled-data "
                        f"certificate takes at most {MAX_SAMPLES} (dt >= {T / MAX_SAMPLES:.3g} s)")
    return r


def sampled_certificate(doc, dc, world: SampledWorld | None = None) -> SampledCertificate | None:
    """The sampled-data certificate of ``dc`` (a :class:`~cpgdesign.codegen.discrete.DiscreteController`).

    Parameters
    ----------
    doc : DesignDocument
        The design ``dc`` was generated from.
    dc : DiscreteController
    world : SampledWorld, optional
        Default :func:`sampled_world` of ``doc``.

    Returns
    -------
    SampledCertificate or None
        None when the design has no world (an AHO without its plant).
    """
    world = sampled_world(doc) if world is None else world
    if world is None:
        return None
    T, dt = world.period, dc.dt
    r = check_sample_time(world, dt)
    if world.autonomous or abs(r - round(r)) <= 1e-9 * r:
        Ns = [max(1, int(round(r)))]
    else:
        Ns = [math.ceil(r), max(1, math.floor(r))]
    points = []
    for N in Ns:
        dtp = dt if world.autonomous or len(Ns) == 1 else T / N
        points.append(_point(world, dc, dtp, N))
    return SampledCertificate(dt=dt, substeps=dc.substeps, points=tuple(points), world=world)


def choose_dt(doc, cont, settings, label: str = "design.json", progress=None):
    """``--dt auto``: the longest sample time of :data:`RATES_HZ` whose sampled certificate holds.

    Parameters
    ----------
    doc : DesignDocument
    cont : ContinuousController
    settings : CodegenSettings
        Everything but ``dt`` as the run will use it.
    label : str
    progress : callable, optional
        Called with each :class:`SampledCertificate` as it is computed.

    Returns
    -------
    dt : float or None
        The chosen sample time; None when no rate holds.
    tried : list of SampledCertificate
        Slowest rate first.
    """
    from .discrete import discrete_controller

    world = sampled_world(doc)
    tried = []
    for rate in sorted(RATES_HZ):
        if world is not None and not 2 <= world.period * rate <= MAX_SAMPLES:
            continue  # the rate cannot resolve (or is far beyond) this design's period
        st = dataclasses.replace(settings, dt=1.0 / rate)
        dc = discrete_controller(cont, st, label)
        cert = sampled_certificate(doc, dc, world)
        if cert is None:
            return None, tried
        tried.append(cert)
        if progress is not None:
            progress(cert)
        if cert.certified:
            return 1.0 / rate, tried
    return None, tried
