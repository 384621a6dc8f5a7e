"""The continuous-time world of the sampled-data certificate, per controller kind (:class:`SampledWorld`).

The sampled-data certificate (:mod:`cpgdesign.codegen.sampled`) closes the loop of the
generated step with the design's continuous plant and human; this module builds that world
from a design document, with the design layer's models only:

``rio`` (:func:`rio_world`)
    the plant (1) with the human (6) in the form (2.4), ``v = alpha z' + beta z + gamma(t)``
    and the feedforward that makes ``z_d`` a solution of the continuous loop
    (:func:`cpgdesign.design.models.feedforward.rio_feedforward`);
``rio_modal`` (:func:`rio_modal_world`)
    the plant rebuilt from the modal data and the open-loop human ``v = v_o - u_d`` of
    Theorem 3 (:func:`cpgdesign.design.models.feedforward.modal_feedforward`);
``aho`` (:func:`aho_world`)
    the plant of the design with no human (thesis ch. 3), started on the entrainment orbit.

Each kind names its builder in the registry
(:attr:`cpgdesign.design.kinds.ControllerKind.sampled_world`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Callable

import casadi as ca
import numpy as np

__all__ = ["SampledWorld", "rio_world", "rio_modal_world", "aho_world", "AHO_SETTLE_PERIODS", "TRACKING_MAX"]

#: The verification scenarios' limit on ``tracking_error`` with a human tracking ``z_d``
#: (``verification/scenario_base.py`` ``TRACKING_CHECKS``): the sampled-data certificate requires the sampled loop's
#: steady tracking error below it, so a certified C passes the scenarios' tracking checks on its orbit.
TRACKING_MAX = 1e-3

#: Periods the AHO runs on the sampled loop before its linearization is taken.
AHO_SETTLE_PERIODS = 4


@dataclass(frozen=True)
class SampledWorld:
    """The continuous-time world of the certificate (module notes).

    Attributes
    ----------
    kind : str
        The design's controller kind.
    n : int
        Degrees of freedom.
    A, B : ndarray
        Plant with the human's feedback, ``x_p' = A x_p + B u + forcing(t)``, ``x_p = (z, z')``.
    forcing : callable or None
        ``t -> (2n,)`` CasADi expression (the human's feedforward through ``M^-1``); None: none.
    period : float
        ``T``: of the forcing (RIO) or of the continuous orbit (AHO).
    xs0 : ndarray
        ``(x_p, x_c)`` at ``t = 0`` on (or near) the continuous orbit: the start of the search.
    autonomous : bool
    reference : ndarray of complex or None
        First harmonic of Theorem 1's force (``u ~ Re(ref e^(j omega t))``), per DOF.
    continuous_u1 : ndarray of complex or None
        First harmonic of the continuous design's ``u_d``, per DOF.
    continuous_floquet_max : float or None
        The design's certified value.
    settle_periods : int
        Periods of forward simulation before Newton (from the continuous multiplier).
    source : str
        One line: what the world is.
    target : callable or None
        ``t (N,) -> z_d (n, N)``: the intended motion on the world's clock (RIO kinds), for the
        steady tracking error (:func:`cpgdesign.design.analysis.sample_map.tracking_error`); None: none (AHO).
    """

    kind: str
    n: int
    A: np.ndarray
    B: np.ndarray
    forcing: Callable | None
    period: float
    xs0: np.ndarray
    autonomous: bool
    reference: np.ndarray | None
    continuous_u1: np.ndarray | None
    continuous_floquet_max: float | None
    settle_periods: int
    source: str
    target: Callable | None = None

    @property
    def omega(self) -> float:
        """``2 pi / T``."""
        return 2 * math.pi / self.period

    def compensation(self, u1) -> dict | None:
        """``error``, ``amplitude_ratio``, ``phase`` of a first harmonic against :attr:`reference`."""
        if self.reference is None or u1 is None:
            return None
        ref = np.asarray(self.reference, dtype=complex)
        u1 = np.asarray(u1, dtype=complex)
        nr = float(np.linalg.norm(ref))
        return {"error": float(np.linalg.norm(u1 - ref) / nr), "amplitude_ratio": float(np.linalg.norm(u1) / nr),
                "phase": float(np.angle(np.vdot(ref, u1)))}


def _settle(fm) -> int:
    """Periods to shrink the distance to the orbit by 1e-3 (3..40; 10 when unknown)."""
    if fm is None or not 0 < fm < 1:
        return 10
    return int(min(40, max(3, math.ceil(math.log(1e-3) / math.log(fm)))))


def _first_harmonic(samples, axis=-1) -> np.ndarray:
    """``U_1`` of a periodic signal sampled uniformly on one period (end point excluded)."""
    s = np.asarray(samples, dtype=float)
    return 2 * np.fft.rfft(s, axis=axis).take(1, axis=axis) / s.shape[axis]


def _plant_matrices(M, D, K, alpha=None, beta=None):
    M, D, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    Da = D if alpha is None else D - alpha * np.eye(n)
    Kb = K if beta is None else K - beta * np.eye(n)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kb, -Minv @ Da]])
    B = np.vstack([np.zeros((n, n)), Minv])
    return A, B, Minv


def rio_world(doc) -> SampledWorld:
    """The world of a 1-DOF RIO design (module notes)."""
    from cpgdesign.design.analysis.orbit import rio_orbit
    from cpgdesign.design.models.feedforward import rio_feedforward

    par = {k: float(getattr(doc.params, k)) for k in ("g", "h", "mu", "varpi")}
    m, d, k = doc.plant.m, doc.plant.d, doc.plant.k
    alpha, beta = doc.human.alpha, doc.human.beta
    a, omega = doc.target.amplitude, doc.target.omega
    delta = float(doc.params.delta)
    ff = rio_feedforward(par, m, d, k, alpha, beta, a, omega)  # phase 0: the multipliers do not depend on it
    A, B, _ = _plant_matrices([[m]], [[d]], [[k]], alpha, beta)
    orb = rio_orbit(par["h"], par["mu"], par["varpi"], a, omega)
    p, pdot = (float(v) for v in orb.x[0])
    u1 = _first_harmonic(orb.u_d(par["g"])[:-1])
    return SampledWorld(
        kind="rio", n=1, A=A, B=B, forcing=lambda t: ca.vertcat(0.0, ff(t)[2] / m), period=2 * math.pi / omega,
        xs0=np.array([0.0, a * omega, p, -p, pdot, -pdot]), autonomous=False,
        reference=np.array([delta * a * omega], dtype=complex), continuous_u1=np.atleast_1d(u1),
        continuous_floquet_max=doc.floquet_max, settle_periods=_settle(doc.floquet_max),
        source=("plant (1) and human (6)/(2.4) of design.json, feedforward making z_d = a sin(omega t) a solution "
                "of the continuous loop"),
        target=lambda t: a * np.sin(omega * np.asarray(t, dtype=float))[None, :])


def rio_modal_world(doc) -> SampledWorld:
    """The world of a modal n-DOF RIO design (module notes)."""
    from cpgdesign.design.models.feedforward import modal_feedforward, modal_plant

    M, D, K = modal_plant(doc.M, doc.E, doc.omega_n, doc.rho)
    n = doc.n
    E = np.asarray(doc.E, dtype=float)
    par = {k: np.asarray(getattr(doc.params, k), dtype=float) for k in ("g", "h", "mu", "varpi")}
    mt = doc.modal_target
    amp, ph = np.asarray(mt.amplitude, dtype=float), np.asarray(mt.phase, dtype=float)
    exc = np.asarray(mt.excited, dtype=bool)
    omega = float(doc.omega_d)
    A, B, Minv = _plant_matrices(M, D, K)

    ts = ca.SX.sym("t")
    sig = ca.Function("modal_signals", [ts], list(modal_feedforward(par, E, doc.omega_n, float(doc.rho), amp, ph,
                                                                     exc, omega, ts)))

    def signals(t):
        return sig(t)

    ME = ca.DM(M @ E)

    def forcing(t):
        zd, zdd, zddd, um = signals(t)
        v_o = ca.mtimes(ca.DM(M), zddd) + ca.mtimes(ca.DM(D), zdd) + ca.mtimes(ca.DM(K), zd)
        return ca.vertcat(ca.DM.zeros(n), ca.mtimes(ca.DM(Minv), v_o - ca.mtimes(ME, um)))

    T = 2 * math.pi / omega
    tg = np.arange(256) * T / 256
    um = np.array([np.asarray(signals(t)[3], dtype=float).ravel() for t in tg]).T  # (n, 256)
    z0, zd0 = (np.asarray(v, dtype=float).ravel() for v in signals(0.0)[:2])
    delta = np.asarray(doc.params.delta, dtype=float)
    ref = (M @ E) @ (np.where(exc, delta * amp * omega, 0.0) * np.exp(1j * ph))
    fm = doc.closed_loop_floquet_max
    return SampledWorld(
        kind="rio_modal", n=n, A=A, B=B, forcing=forcing, period=T,
        xs0=np.concatenate([z0, zd0, np.zeros(4 * n)]), autonomous=False, reference=ref,
        continuous_u1=(M @ E) @ _first_harmonic(um, axis=1).ravel(), continuous_floquet_max=fm,
        settle_periods=3,  # Newton from there (the loop is mildly nonlinear; measured: 3-4 iterations)
        source=("plant (2.21) rebuilt from the modal data (D = rho K), open-loop human v = v_o - u_d of Theorem 3 "
                "on z_d = E z_m"),
        target=lambda t: E @ (np.where(exc, amp, 0.0)[:, None]
                              * np.sin(omega * np.asarray(t, dtype=float)[None, :] + ph[:, None])))


def aho_world(doc) -> SampledWorld | None:
    """The world of an AHO design (module notes); None without ``plant`` or ``modal``, or when the plant lacks
    the targeted mode."""
    from cpgdesign.design.models.aho import entrainment_target

    if doc.plant is None or doc.modal is None:
        return None
    M, D, K = (np.atleast_2d(np.asarray(getattr(doc.plant, k), dtype=float)) for k in ("M", "D", "K"))
    t_in = np.atleast_2d(np.asarray(doc.modal.t_in, dtype=float))
    t_out = np.atleast_2d(np.asarray(doc.modal.t_out, dtype=float))
    tgt = entrainment_target(SimpleNamespace(t_in=t_in, t_out=t_out), M, D, K)
    if tgt is None:
        return None
    A, B, _ = _plant_matrices(M, D, K)
    alpha = float(doc.params.amplitude)
    xs0 = tgt.state(SimpleNamespace(gains={"amplitude": alpha}), 0.0)[0]
    return SampledWorld(
        kind="aho", n=doc.n, A=A, B=B, forcing=None, period=2 * math.pi / tgt.omega, xs0=np.asarray(xs0, float),
        autonomous=True, reference=None, continuous_u1=None, continuous_floquet_max=doc.floquet_max,
        settle_periods=AHO_SETTLE_PERIODS,
        source="plant of design.json with the entrainment controller, no human (thesis ch. 3)")
