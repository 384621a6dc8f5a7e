"""Multi-DOF RIO (thesis sec. 2.5, eqs. 2.21-2.28, Theorem 3): one RIO per mode, multiplexed through E.

The n-DOF plant (2.21) ``M z'' + D z' + K z = v + u`` with Rayleigh damping
``D = rho K`` decouples in the modal coordinates of ``(M, K)``: with
``E' M E = I`` and ``E' K E = diag(omega_i^2)``, ``z = E z_m`` and
``u = M E u_m`` give the modal plants (2.25)
``z_i'' + rho omega_i^2 z_i' + omega_i^2 z_i = v_i + u_i``, each the 1-DOF
problem of Theorem 2 with ``m = 1, d = rho omega_i^2, k = omega_i^2`` and the
open-loop human ``alpha = beta = 0``.  One RIO per mode is designed for the
modal target ``z_m = E^{-1} z_d`` (2.28) and the controller (2.26) is

    z_m = E^{-1} z = E' M z,   RIO_i(z_m,i) -> u_m,i,   u = M E u_m.

This module computes the modal decomposition (:func:`modal_decomposition`),
the modal targets (:func:`modal_targets`), the per-mode designs
(:func:`design_mode`: the 1-DOF procedure of
:func:`~cpgdesign.design.rio.design.design_rio` on each mode), the multiplexed controller and the full n-DOF closed
loop as named CasADi Functions (:func:`rio_multi_function`,
:func:`closed_loop_multi_function`), the periodic solution of the full closed
loop and the Floquet multipliers of its linearization (CasADi Jacobian of the
composed Function, :func:`full_floquet`), a simulation
(:func:`simulate_multi`), the power balance after Theorem 3
(:func:`power_check`) and the design result with its ``design.json``
(:class:`RIOMultiDesign`, :func:`design_multi`, :func:`run_design_multi`).

Notes
-----
The power identity after Theorem 3 is printed in the thesis as
``z_d'^T v_o - z_d'^T v_Delta = z_d'^T Delta z_d``; from the definitions
``v_o - v_Delta = Delta z_d'`` it is ``z_d'^T Delta z_d'`` (velocity on both
sides), which is ``>= 0`` because ``Delta = M E nabla E' M`` is positive
semidefinite.  The printed form ``z_d'^T Delta z_d`` has zero mean over a
period and changes sign; :func:`power_check` reports both.

A mode that ``z_d`` does not excite (modal amplitude ~0) has the trivial
periodic solution ``x_d = 0``: its RIO sees only the closed-loop deviation,
``kappa = psi'(0) = 1`` and ``zeta = 1 - mu``, and its closed-loop multipliers
are those of the constant linearization at the origin (stable when the
averaged polynomial is Hurwitz at ``zeta = 1 - mu``, i.e. ``mu - 1 < epsilon``).
``h`` of such a mode only scales with ``g`` (``g h`` enters, not each).
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, TextIO

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.conditions import condition_16, condition_17
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.analysis.floquet import (FloquetResult, closed_loop_floquet, floquet_from_monodromy, grid_average_function,
                      variational_function)
from cpgdesign.design.models.rio import L_VECTOR, plant_function, rio_function, rio_scalar_function
from cpgdesign.design.documents.base import json_safe
from cpgdesign.design.documents.design import RIOModalDesignDocument
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS, RIOOrbit, ode_system, periodic_orbit, psi_function, rio_orbit
from cpgdesign.design.rio.design import DesignOptions, RIODesign, design_rio, floquet_tolerance, pick_mu
from cpgdesign.design.spec.parse import parse_spec
from cpgdesign.design.analysis.zeta import ZetaScan, hurwitz_at, zeta_scan

__all__ = [
    "MODE_PARAMS",
    "ModalPlant",
    "modal_decomposition",
    "ModalTarget",
    "modal_targets",
    "mode_parameters",
    "ModeDesign",
    "design_mode",
    "rio_multi_function",
    "closed_loop_multi_function",
    "MultiOrbit",
    "multi_orbit",
    "full_floquet",
    "match_multipliers",
    "Simulation",
    "simulate_multi",
    "PowerCheck",
    "power_check",
    "RIOMultiDesign",
    "design_multi",
    "run_design_multi",
]

#: Per-mode RIO parameters that may be scalars (every mode) or length-n arrays.
MODE_PARAMS = ("delta", "varpi", "mu", "h")

#: Relative Frobenius residual ``|D - rho K| / |D|`` up to which D counts as Rayleigh.
RAYLEIGH_RTOL = 1e-8

#: Modal target amplitudes below this fraction of the largest are reported as "not excited".
EXCITATION_RTOL = 1e-9


# --------------------------------------------------------------------------- modal decomposition


@dataclass(frozen=True)
class ModalPlant:
    """Modal decomposition of a Rayleigh-damped plant (thesis 2.25).

    Attributes
    ----------
    E : ndarray, shape (n, n)
        Mode shapes ``[e_1 .. e_n]`` with ``E' M E = I``, by increasing frequency.
    omega : ndarray, shape (n,)
        Undamped natural frequencies ``omega_i = sqrt(-lambda_i)``.
    rho : float
        Rayleigh coefficient, ``D = rho K``.
    rayleigh_residual : float
        ``|D - rho K|_F / |D|_F`` of the least-squares ``rho``.
    M, D, K : ndarray, shape (n, n)
        The plant (2.21).
    """

    E: np.ndarray
    omega: np.ndarray
    rho: float
    rayleigh_residual: float
    M: np.ndarray
    D: np.ndarray
    K: np.ndarray

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.E.shape[0]

    @property
    def t_in(self) -> np.ndarray:
        """``E^{-1} = E' M``: physical to modal positions (2.26a)."""
        return self.E.T @ self.M

    @property
    def t_out(self) -> np.ndarray:
        """``M E``: modal to physical forces (2.26a)."""
        return self.M @ self.E

    @property
    def modal_damping(self) -> np.ndarray:
        """``d_i = rho omega_i^2`` of (2.25)."""
        return self.rho * self.omega**2

    def delta_matrix(self, delta) -> np.ndarray:
        """``Delta = M E nabla E' M`` with ``nabla = diag(delta)``: the linear limit ``u = Delta z'``."""
        return self.t_out @ np.diag(np.broadcast_to(np.asarray(delta, float), (self.n,))) @ self.t_in


def modal_decomposition(M, D, K, *, rtol: float = RAYLEIGH_RTOL, where: str = "[plant]") -> ModalPlant:
    """Modal decomposition of ``(M, K)`` and the Rayleigh check ``D = rho K``.

    Solves ``(lambda M + K) e = 0`` through the Cholesky factor ``M = L L'``:
    ``L^{-1} K L^{-T} = V diag(omega^2) V'`` (``numpy.linalg.eigh``) and
    ``E = L^{-T} V``, so ``E' M E = I`` and ``E' K E = diag(omega^2)``.
    ``rho`` is the least-squares fit ``<D, K>_F / <K, K>_F``.

    Parameters
    ----------
    M, D, K : array_like, shape (n, n)
        Symmetric; ``M`` and ``K`` positive definite, ``D = rho K`` with ``rho > 0``.
    rtol : float
        Largest relative residual ``|D - rho K|_F / |D|_F`` accepted.
    where : str
        Table named in messages.

    Returns
    -------
    ModalPlant

    Raises
    ------
    SpecError
        ``K`` not positive definite, ``D`` not Rayleigh or ``rho <= 0`` (names the field).
    """
    M, D, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))
    n = M.shape[0]
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        raise SpecError(f"{where}.M: must be symmetric positive definite") from None
    Linv = np.linalg.inv(L)
    lam, V = np.linalg.eigh(Linv @ K @ Linv.T)
    scale = max(float(np.max(np.abs(lam))), 1e-300)
    if lam.min() <= 1e-12 * scale:
        raise SpecError(f"{where}.K: must be positive definite for the multi-DOF RIO (thesis 2.21; "
                        f"smallest eigenvalue of M^-1 K is {lam.min():.3g})")
    E = Linv.T @ V
    # Sign convention: the largest-magnitude entry of each mode shape is positive.
    E = E * np.sign(E[np.argmax(np.abs(E), axis=0), np.arange(n)])
    kk = float(np.sum(K * K))
    rho = float(np.sum(D * K)) / kk
    dn = float(np.linalg.norm(D))
    resid = float(np.linalg.norm(D - rho * K)) / dn if dn > 0 else 0.0
    if not resid <= rtol:
        raise SpecError(f"{where}.D: D is not Rayleigh (D = rho K): residual |D - rho K|/|D| = {resid:.3g} "
                        f"with least-squares rho = {rho:.6g} (tolerance {rtol:g})")
    if not rho > 0:
        raise SpecError(f"{where}.D: Rayleigh coefficient rho must be > 0 (D = rho K, got rho = {rho:.6g})")
    return ModalPlant(E=E, omega=np.sqrt(lam), rho=rho, rayleigh_residual=resid, M=M, D=D, K=K)


@dataclass(frozen=True)
class ModalTarget:
    """Modal targets (2.28) ``z_m,i = amplitude_i sin(omega t + phase_i)``.

    Attributes
    ----------
    amplitude : ndarray, shape (n,)
        ``|c_i|`` with the modal phasor ``c = E^{-1} xi`` (``xi_j = a_j e^{j b_j}``).
    phase : ndarray, shape (n,)
        ``arg c_i`` in radians.
    omega : float
        ``omega_d``.
    excited : ndarray of bool
        ``amplitude_i > EXCITATION_RTOL * max(amplitude)``.
    """

    amplitude: np.ndarray
    phase: np.ndarray
    omega: float
    excited: np.ndarray


def modal_targets(modal: ModalPlant, amplitude, phase, omega: float) -> ModalTarget:
    """Modal targets ``E^{-1} z_d`` of ``z_d,j = a_j sin(omega t + b_j)`` (thesis 2.22, 2.28).

    A sinusoid at ``omega`` is ``Im(xi e^{j omega t})``; ``E^{-1}`` is real, so
    the modal targets are the sinusoids of phasors ``c = E' M xi``.
    """
    xi = np.asarray(amplitude, float) * np.exp(1j * np.asarray(phase, float))
    c = modal.t_in @ np.broadcast_to(xi, (modal.n,))
    amp = np.abs(c)
    return ModalTarget(amplitude=amp, phase=np.angle(c), omega=float(omega),
                       excited=amp > EXCITATION_RTOL * float(np.max(amp)))


def mode_parameters(spec, per_mode: Mapping | None = None) -> dict:
    """Per-mode ``delta, varpi, mu, h`` as length-n arrays (``mu``, ``h`` entries may be NaN: pick).

    Each value comes from ``per_mode`` when given there, else from the spec's
    ``[rio]`` table; a scalar applies to every mode.  (Once ``[rio]`` accepts
    arrays, the spec's arrays pass through unchanged.)

    Parameters
    ----------
    spec : Spec
        Needs ``[plant]``, ``[target]`` and ``[rio]``.
    per_mode : mapping, optional
        ``{"delta": [...], "varpi": [...], "mu": [...], "h": [...]}``, any subset,
        scalars or length-n sequences.

    Raises
    ------
    SpecError
        Wrong length or a value out of range; the message names ``[rio].<key>[i]``.
    """
    spec.require("plant", "target", "rio", hint="multi-DOF rio design")
    n = spec.plant.n
    per_mode = dict(per_mode or {})
    unknown = set(per_mode) - set(MODE_PARAMS)
    if unknown:
        raise SpecError(f"per_mode: unknown key {sorted(unknown)[0]!r} (allowed: {', '.join(MODE_PARAMS)})")
    out = {}
    for key in MODE_PARAMS:
        val = per_mode.get(key, getattr(spec.rio, key))
        arr = np.full(n, np.nan) if val is None else np.asarray(val, dtype=float).ravel()
        if arr.size == 1:
            arr = np.full(n, arr[0])
        if arr.size != n:
            raise SpecError(f"{spec.source}: [rio].{key}: must be a number or have {n} entries (got {arr.size})")
        out[key] = arr
    # (rule, text); mu and h may be NaN ("pick it"), delta and varpi may not.
    rules = {"delta": (lambda x: x > 0, "must be > 0"), "varpi": (lambda x: x > 0, "must be > 0"),
             "mu": (lambda x: np.isnan(x) or x > 1, "must be > 1"),
             "h": (lambda x: np.isnan(x) or x != 0, "must be nonzero")}
    for key, (ok, text) in rules.items():
        for i, x in enumerate(out[key]):
            if np.isinf(x) or not ok(x):
                raise SpecError(f"{spec.source}: [rio].{key}[{i}]: {text} and finite (got {x:g})")
    for i, w in enumerate(out["varpi"]):
        if np.isclose(w, spec.target.omega, rtol=1e-9, atol=0.0):
            raise SpecError(f"{spec.source}: [rio].varpi[{i}]: must differ from [target].omega = "
                            f"{spec.target.omega:g} (g is singular at varpi = omega_d)")
    return out


# --------------------------------------------------------------------------- per-mode design


@dataclass
class ModeDesign:
    """RIO design of one mode (Theorem 3 = Theorem 2 on (2.25) with alpha = beta = 0).

    Attributes
    ----------
    index : int
    omega_n : float
        Natural frequency ``omega_i``.
    d, k : float
        Modal damping ``rho omega_i^2`` and stiffness ``omega_i^2`` (m = 1).
    a, phase : float
        Modal target amplitude and phase.
    excited : bool
        The target excites this mode (else ``x_d = 0``, see the module notes).
    delta, varpi, mu, h, g : float
        RIO parameters; ``g`` from Theorem 3 with the computed ``kappa``.
    mu_picked, h_picked : bool
        Chosen by the 1-DOF rules of :mod:`cpgdesign.design.rio.design` (not given).
    ratio, r : float
        ``(omega_d^2 - varpi^2)/(omega_i^2 - varpi^2)`` and ``rho omega_i^2 / delta`` of (2.27).
    epsilon : float
        Half-width of the zeta interval towards ``zeta < 0``.
    zeta_interval : tuple or None
    orbit : RIOOrbit
        ``x_d`` of (2.28) for ``a sin(omega_d t)`` (phase 0: multipliers do not depend on it).
    floquet : FloquetResult
        Closed-loop multipliers of the mode.
    floquet_tol : float
        Tolerance of the Floquet condition ``floquet_max < 1 - tol``.
    conditions : dict of bool
        ``eq16``, ``eq17`` (= 2.27), ``routh`` (averaged polynomial Hurwitz at the
        design's zeta), ``floquet``, as in the 1-DOF design.
    scan : ZetaScan
        Zeta scan of the mode's averaged polynomial (27).
    rio_design : RIODesign or None
        The 1-DOF design of the mode (excited modes), with its h sweep.
    """

    index: int
    omega_n: float
    d: float
    k: float
    a: float
    phase: float
    excited: bool
    delta: float
    varpi: float
    mu: float
    h: float
    g: float
    mu_picked: bool
    h_picked: bool
    ratio: float
    r: float
    epsilon: float
    zeta_interval: tuple | None
    orbit: RIOOrbit
    floquet: FloquetResult
    floquet_tol: float
    conditions: dict
    scan: ZetaScan
    rio_design: RIODesign | None = None

    @property
    def kappa(self) -> float:
        """Average slope of psi on ``x_d``."""
        return self.orbit.kappa

    @property
    def zeta(self) -> float:
        """``1 - mu kappa``."""
        return self.orbit.zeta

    @property
    def verified(self) -> bool:
        """All conditions hold."""
        return all(self.conditions.values())


def _given(x) -> bool:
    return x is not None and bool(np.isfinite(x))


def design_mode(index: int, omega_n: float, rho: float, a: float, phase: float, omega_d: float, *, delta: float,
                varpi: float, mu: float | None = None, h: float | None = None, excited: bool = True,
                options: DesignOptions | None = None) -> ModeDesign:
    """Design the RIO of one mode (2.25) as in Theorem 2 with an open-loop human.

    An excited mode is the 1-DOF problem ``m = 1, d = rho omega_n^2,
    k = omega_n^2, alpha = beta = 0`` with target ``a sin(omega_d t)`` and goes
    through :func:`~cpgdesign.design.rio.design.design_rio` (its rules pick
    ``mu`` and ``h`` when not given).  An unexcited mode (``a ~ 0``) has
    ``x_d = 0``: ``mu`` by :func:`~cpgdesign.design.rio.design.pick_mu`, ``h``
    given or 0.1 (only ``g h`` enters its loop), the same four conditions.

    Parameters
    ----------
    index : int
        Mode number (for messages).
    omega_n, rho : float
        The mode is ``z'' + rho omega_n^2 z' + omega_n^2 z = v + u``.
    a, phase : float
        Modal target ``a sin(omega_d t + phase)`` (``a >= 0``).
    omega_d : float
    delta, varpi : float
        Damping compensation and RIO frequency of this mode.
    mu, h : float, optional
        Given (None or NaN: picked).
    excited : bool
        False for a mode with ~0 modal amplitude.
    options : DesignOptions, optional
        Settings of the 1-DOF procedure.

    Returns
    -------
    ModeDesign
    """
    options = options or DesignOptions()
    mu_picked, h_picked = not _given(mu), not _given(h)
    d, k = rho * omega_n**2, omega_n**2
    den = omega_n**2 - varpi**2
    ratio = (omega_d**2 - varpi**2) / den if den != 0 else float("nan")
    r = d / delta
    rd = None
    if excited:
        rio = dict(delta=float(delta), varpi=float(varpi))
        rio.update({key: float(val) for key, val in (("mu", mu), ("h", h)) if _given(val)})
        spec1 = parse_spec(dict(name=f"mode{index}", plant=dict(m=1.0, d=float(d), k=float(k)),
                                target=dict(amplitude=float(a), omega=float(omega_d)),
                                human=dict(alpha=0.0, beta=0.0), rio=rio), source=f"mode {index}")
        try:
            rd = design_rio(spec1, options)
        except NumericalError as exc:
            raise NumericalError(f"mode {index}: {exc}") from None
        orbit, fl, tol, conditions, scan = rd.orbit, rd.floquet, rd.floquet_tol, dict(rd.conditions), rd.scan
        mu, h = rd.mu, rd.h
    else:
        values = dict(delta=delta, varpi=varpi, omega_d=omega_d, m=1.0, d=d, k=k, alpha=0.0, beta=0.0)
        scan = zeta_scan(values)
        mu = mu if _given(mu) else pick_mu(scan.epsilon, options)[0]
        h = h if _given(h) else 0.1
        orbit = rio_orbit(h, mu, varpi, 0.0, omega_d, steps=options.steps)
        routh = bool(hurwitz_at(values, orbit.zeta))
        fl = closed_loop_floquet(orbit, 1.0, d, k, 0.0, 0.0, delta=delta, averaged_hurwitz=routh)
        tol = floquet_tolerance(orbit, fl, 1.0, d, k, 0.0, 0.0, delta, floor=options.floquet_floor)
        conditions = dict(eq16=bool(condition_16(d, k)), eq17=bool(condition_17(omega_d, k, varpi, r)),
                          routh=routh, floquet=bool(fl.floquet_max < 1 - tol))
    return ModeDesign(index=index, omega_n=float(omega_n), d=d, k=k, a=float(a), phase=float(phase),
                      excited=bool(excited), delta=float(delta), varpi=float(varpi), mu=float(mu), h=float(h),
                      g=float(orbit.gain(delta)), mu_picked=mu_picked, h_picked=h_picked, ratio=float(ratio),
                      r=float(r), epsilon=float(scan.epsilon), zeta_interval=scan.interval, orbit=orbit,
                      floquet=fl, floquet_tol=float(tol), conditions=conditions, scan=scan, rio_design=rd)


# --------------------------------------------------------------------------- CasADi Functions


def rio_multi_function(n: int) -> ca.Function:
    """The multiplexed controller (2.26) as a named CasADi Function.

    ``z_m = E' M z`` (``= E^{-1} z`` for ``E' M E = I``), one
    :func:`~cpgdesign.design.models.rio.rio_function` per mode on ``z_m,i``, and
    ``u = M E u_m``.

    Parameters
    ----------
    n : int
        Degrees of freedom.

    Returns
    -------
    casadi.Function
        ``rio_multi(xc[4n], z[n], g[n], h[n], mu[n], varpi[n], E[n x n], M[n x n]) -> (xcdot[4n], u[n])``
        with ``xc = (xc_1, .., xc_n)``, ``xc_i = (p1, p2, p1dot, p2dot)`` of mode i.
    """
    xc = ca.SX.sym("xc", 4 * n)
    z = ca.SX.sym("z", n)
    g, h, mu, varpi = (ca.SX.sym(s, n) for s in ("g", "h", "mu", "varpi"))
    E = ca.SX.sym("E", n, n)
    M = ca.SX.sym("M", n, n)
    zm = ca.mtimes(ca.mtimes(E.T, M), z)
    rio = rio_function()
    xcdot, um = [], []
    for i in range(n):
        dxi, ui = rio(xc[4 * i:4 * i + 4], zm[i], g[i], h[i], mu[i], varpi[i])
        xcdot.append(dxi)
        um.append(ui)
    u = ca.mtimes(ca.mtimes(M, E), ca.vertcat(*um))
    return ca.Function("rio_multi", [xc, z, g, h, mu, varpi, E, M], [ca.vertcat(*xcdot), u],
                       ["xc", "z", "g", "h", "mu", "varpi", "E", "M"], ["xcdot", "u"])


def closed_loop_multi_function(n: int) -> ca.Function:
    """Full n-DOF closed loop: plant (2.21) with ``f = v + u`` and the controller (2.26).

    The human force ``v`` is an input (open-loop human: ``v(t) = v_o(t) - u_d(t)``,
    or an external model), so the same Function serves derivation, simulation
    and verification with another controller in the loop.

    Returns
    -------
    casadi.Function
        ``closed_loop_multi(x[6n], v[n], M, D, K, g, h, mu, varpi, E) -> xdot`` with
        ``x = (z[n], zdot[n], xc[4n])``.
    """
    x = ca.SX.sym("x", 6 * n)
    v = ca.SX.sym("v", n)
    M, D, K, E = (ca.SX.sym(s, n, n) for s in ("M", "D", "K", "E"))
    g, h, mu, varpi = (ca.SX.sym(s, n) for s in ("g", "h", "mu", "varpi"))
    xp, xc = x[:2 * n], x[2 * n:]
    xcdot, u = rio_multi_function(n)(xc, xp[:n], g, h, mu, varpi, E, M)
    xpdot = plant_function(n)(xp, v + u, M, D, K)
    return ca.Function("closed_loop_multi", [x, v, M, D, K, g, h, mu, varpi, E], [ca.vertcat(xpdot, xcdot)],
                       ["x", "v", "M", "D", "K", "g", "h", "mu", "varpi", "E"], ["xdot"])


# --------------------------------------------------------------------------- periodic solution and Floquet


@dataclass
class MultiOrbit:
    """The periodic solution ``(z_d, x_d)`` of the full closed loop.

    Attributes
    ----------
    orbit : PeriodicOrbit
        Stacked forced RIOs ``(p_i, pdot_i)`` of (2.28), each driven by its
        modal target with its phase (found by Newton shooting).
    t : ndarray
        Grid over one period.
    x : ndarray, shape (steps + 1, 6n)
        Full closed-loop state ``(z_d, z_d', xc_d)`` on the grid.
    u_modal : ndarray, shape (steps + 1, n)
        ``u_m,i = 2 g_i psi(x_d,i)``.
    u : ndarray, shape (steps + 1, n)
        Physical ``u_d = M E u_m``.
    """

    orbit: object
    t: np.ndarray
    x: np.ndarray
    u_modal: np.ndarray
    u: np.ndarray


def _params(modes):
    return {k: np.array([getattr(m, k) for m in modes]) for k in ("g", "h", "mu", "varpi", "delta")}


def _forced_stack(modes, target: ModalTarget) -> ca.Function:
    n = len(modes)
    t = ca.SX.sym("t")
    xs = ca.SX.sym("xs", 2 * n)
    p = ca.SX.sym("p", 0)
    f = rio_scalar_function()
    out = []
    for i, m in enumerate(modes):
        a = target.amplitude[i] if m.excited else 0.0
        zi = a * ca.sin(target.omega * t + target.phase[i])
        out.append(f(xs[2 * i:2 * i + 2], zi, m.h, m.mu, m.varpi))
    return ca.Function("rio_multi_forced", [t, xs, p], [ca.vertcat(*out)], ["t", "xs", "p"], ["xsdot"])


def _shifted_state(orbit: RIOOrbit, shift: float) -> np.ndarray:
    """State of the phase-0 orbit at time ``shift`` (trigonometric interpolation of the grid)."""
    X = orbit.x[:-1]
    C = np.fft.rfft(X, axis=0)
    k = np.arange(C.shape[0])
    w = 2 * np.pi / orbit.period
    phase = np.exp(1j * k * w * shift)
    N = X.shape[0]
    coef = np.ones(C.shape[0]) * 2.0
    coef[0] = 1.0
    if N % 2 == 0:
        coef[-1] = 1.0
    return np.real((coef[:, None] * C * phase[:, None]).sum(axis=0)) / N


def _on_orbit_state(n, xs, zd, zd_dot):
    """Full closed-loop state on the periodic solution: ``(z_d, z_d', xc_1 .. xc_n)``, ``xc_i = (p l, pdot l)``."""
    l1, l2 = (float(v) for v in L_VECTOR)
    xc = [ca.vertcat(l1 * xs[2 * i], l2 * xs[2 * i], l1 * xs[2 * i + 1], l2 * xs[2 * i + 1]) for i in range(n)]
    return ca.vertcat(zd, zd_dot, *xc)


def _target_exprs(t, amplitude, phase, omega):
    a = ca.DM(np.asarray(amplitude, float))
    b = ca.DM(np.asarray(phase, float))
    arg = omega * t + b
    return a * ca.sin(arg), a * omega * ca.cos(arg), -a * omega**2 * ca.sin(arg)


def multi_orbit(design: "RIOMultiDesign") -> MultiOrbit:
    """Periodic solution of the full closed loop along ``z_d`` (Newton shooting on the stacked RIOs).

    The initial guess of mode i is its phase-0 orbit shifted by ``phase_i / omega_d``.
    """
    modes, tgt = design.modes, design.target
    n = len(modes)
    f = _forced_stack(modes, tgt)
    guess = np.concatenate([_shifted_state(m.orbit, (m.phase if m.excited else 0.0) / tgt.omega) for m in modes])
    T = 2 * np.pi / tgt.omega
    orb = periodic_orbit(ode_system(f), guess, T, steps=design.steps)
    t = orb.t
    amp, ph = design.target_amplitude, design.target_phase
    zd = amp * np.sin(tgt.omega * t[:, None] + ph)
    zd_dot = amp * tgt.omega * np.cos(tgt.omega * t[:, None] + ph)
    x = np.zeros((t.size, 6 * n))
    x[:, :n], x[:, n:2 * n] = zd, zd_dot
    for i in range(n):
        p, pd = orb.x[:, 2 * i], orb.x[:, 2 * i + 1]
        x[:, 2 * n + 4 * i:2 * n + 4 * i + 4] = np.column_stack([L_VECTOR[0] * p, L_VECTOR[1] * p,
                                                                  L_VECTOR[0] * pd, L_VECTOR[1] * pd])
    par = _params(modes)
    psi_map = psi_function().map(t.size)
    um = np.column_stack([2 * par["g"][i] * np.asarray(psi_map(orb.x[:, 2 * i + 1])).ravel() for i in range(n)])
    u = um @ design.modal.t_out.T
    return MultiOrbit(orbit=orb, t=t, x=x, u_modal=um, u=u)


def _full_jacobian(design: "RIOMultiDesign") -> tuple:
    """``(t, xs, p) -> A`` of the full closed loop on the periodic solution, and the stacked rhs."""
    modes, mp = design.modes, design.modal
    n = len(modes)
    par = _params(modes)
    x = ca.SX.sym("x", 6 * n)
    cl = closed_loop_multi_function(n)
    rhs = cl(x, ca.DM.zeros(n), mp.M, mp.D, mp.K, par["g"], par["h"], par["mu"], par["varpi"], mp.E)
    J = ca.jacobian(rhs, x)
    t = ca.SX.sym("t")
    xs = ca.SX.sym("xs", 2 * n)
    p = ca.SX.sym("p", 0)
    zd, zd_dot, _ = _target_exprs(t, design.target_amplitude, design.target_phase, design.target.omega)
    A = ca.substitute(J, x, _on_orbit_state(n, xs, zd, zd_dot))
    Af = ca.Function("closed_loop_multi_A", [t, xs, p], [A], ["t", "xs", "p"], ["A"])
    return Af, _forced_stack(modes, design.target)


def full_floquet(design: "RIOMultiDesign", orbit: MultiOrbit | None = None) -> FloquetResult:
    """Floquet multipliers of the FULL n-DOF closed-loop linearization along ``(z_d, x_d)``.

    ``A(t)`` is the CasADi Jacobian of :func:`closed_loop_multi_function` (plant
    (2.21) composed with (2.26)) on the periodic solution; the monodromy is
    integrated with the stacked forced RIOs by the RK4 of
    :func:`~cpgdesign.design.analysis.floquet.variational_function`.
    """
    orbit = orbit or multi_orbit(design)
    A, f = _full_jacobian(design)
    steps = design.steps
    var = variational_function(f, A, steps, "closed_loop_multi_variational")
    avg = grid_average_function(A, steps, "closed_loop_multi_average")
    T = orbit.orbit.period
    _, Phi, X = var(orbit.orbit.x0, T, ca.DM(0, 1))
    Abar, tr = avg(X, T, ca.DM(0, 1))
    return floquet_from_monodromy(np.asarray(Phi), T, float(tr), np.asarray(Abar), steps=steps)


def match_multipliers(full, parts) -> float:
    """Largest distance between the multipliers ``full`` and the union ``parts`` (greedy nearest matching)."""
    rest = list(np.concatenate([np.asarray(p) for p in parts]))
    full = np.asarray(full)
    if len(rest) != full.size:
        return float("inf")
    worst = 0.0
    for z in full[np.argsort(-np.abs(full))]:
        j = int(np.argmin([abs(z - w) for w in rest]))
        worst = max(worst, abs(z - rest.pop(j)))
    return float(worst)


# --------------------------------------------------------------------------- simulation


@dataclass
class Simulation:
    """A simulated trajectory of the full closed loop.

    Attributes
    ----------
    t : ndarray
    x : ndarray, shape (len(t), 6n)
    z_d : ndarray, shape (len(t), n)
    error : ndarray
        ``max_j |z_j - z_d,j|`` at each time.
    period_error : ndarray
        Largest ``|z - z_d|`` over each period.
    contraction : float
        Per-period decay factor of ``period_error`` (least-squares fit of its log over the last
        3/4 of the periods); compare with the largest Floquet multiplier's modulus.
    """

    t: np.ndarray
    x: np.ndarray
    z_d: np.ndarray
    error: np.ndarray
    period_error: np.ndarray
    contraction: float


def _fourier_expr(t, samples: np.ndarray, omega: float, harmonics: int):
    """Trigonometric interpolant of periodic samples (uniform grid on [0, T)) as an SX expression of t."""
    N = samples.shape[0]
    C = np.fft.rfft(samples, axis=0) / N
    K = min(harmonics, C.shape[0] - 1)
    out = ca.DM(np.real(C[0])) * 1
    for k in range(1, K + 1):
        out = out + ca.DM(2 * np.real(C[k])) * ca.cos(k * omega * t) - ca.DM(2 * np.imag(C[k])) * ca.sin(k * omega * t)
    return out


def simulate_multi(design: "RIOMultiDesign", periods: int = 40, perturbation=None, samples_per_period: int = 64,
                   orbit: MultiOrbit | None = None, harmonics: int = 48, seed: int = 0) -> Simulation:
    """Simulate the full closed loop with the open-loop human ``v(t) = v_o(t) - u_d(t)`` (CVODES).

    ``u_d(t)`` is the controller's output on the periodic solution (trigonometric
    interpolation of the orbit grid), so ``z = z_d`` with the controller on
    ``x_d`` is a solution; the simulation starts from it plus ``perturbation``.

    Parameters
    ----------
    design : RIOMultiDesign
    periods : int
    perturbation : array_like, shape (6n,), optional
        Added to the on-orbit initial state (default: 5% of the target amplitude
        on z and random 0.05 on the RIO states, seeded).
    samples_per_period : int
    orbit : MultiOrbit, optional
    harmonics : int
        Harmonics of ``u_d`` kept.
    seed : int
    """
    orbit = orbit or multi_orbit(design)
    mp, n = design.modal, design.n
    par = _params(design.modes)
    w = design.target.omega
    T = 2 * np.pi / w
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 6 * n)
    zd, zd_dot, zd_ddot = _target_exprs(t, design.target_amplitude, design.target_phase, w)
    v_o = ca.mtimes(ca.DM(mp.M), zd_ddot) + ca.mtimes(ca.DM(mp.D), zd_dot) + ca.mtimes(ca.DM(mp.K), zd)
    u_d = _fourier_expr(t, orbit.u[:-1], w, harmonics)
    rhs = closed_loop_multi_function(n)(x, v_o - u_d, mp.M, mp.D, mp.K, par["g"], par["h"], par["mu"],
                                        par["varpi"], mp.E)
    tgrid = np.linspace(0.0, periods * T, periods * samples_per_period + 1)
    F = ca.integrator("closed_loop_multi_sim", "cvodes", {"t": t, "x": x, "ode": rhs}, 0.0, tgrid[1:],
                      {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 100000})
    if perturbation is None:
        rng = np.random.default_rng(seed)
        pert = np.concatenate([0.05 * np.max(design.target_amplitude) * rng.standard_normal(n), np.zeros(n),
                               0.05 * rng.standard_normal(4 * n)])
    else:
        pert = np.asarray(perturbation, float).ravel()
    x0 = orbit.x[0] + pert
    X = np.vstack([x0, np.asarray(F(x0=x0)["xf"]).T])
    Zd = design.target_amplitude * np.sin(w * tgrid[:, None] + design.target_phase)
    err = np.max(np.abs(X[:, :n] - Zd), axis=1)
    per = err[1:].reshape(periods, samples_per_period).max(axis=1)
    # Least-squares slope of log(period error) over the last 3/4 of the periods (averages out the beating
    # of complex multipliers of similar modulus).
    tail = per[periods // 4:]
    ok = tail > 0
    contraction = (float(np.exp(np.polyfit(np.flatnonzero(ok), np.log(tail[ok]), 1)[0])) if ok.sum() >= 2
                   else 0.0)
    return Simulation(t=tgrid, x=X, z_d=Zd, error=err, period_error=per, contraction=contraction)


# --------------------------------------------------------------------------- power


@dataclass(frozen=True)
class PowerCheck:
    """Human power with and without the RIO (thesis after Theorem 3), sampled over one period.

    Attributes
    ----------
    t : ndarray
        Grid over one period.
    p_open : ndarray
        ``z_d'^T v_o``: human power without assistance.
    p_linear : ndarray
        ``z_d'^T v_Delta``: with the linear limit ``u = Delta z'``.
    saved_linear : ndarray
        ``z_d'^T v_o - z_d'^T v_Delta`` (must be ``>= 0``).
    identity : ndarray
        ``z_d'^T Delta z_d'`` (equals ``saved_linear``).
    printed : ndarray
        ``z_d'^T Delta z_d`` as printed in the thesis (zero mean, changes sign).
    p_rio : ndarray
        ``z_d'^T u_d`` with the actual RIO output on the periodic solution.
    identity_defect : float
        ``max |saved_linear - identity|`` relative to ``max |identity|``.
    """

    t: np.ndarray
    p_open: np.ndarray
    p_linear: np.ndarray
    saved_linear: np.ndarray
    identity: np.ndarray
    printed: np.ndarray
    p_rio: np.ndarray
    identity_defect: float

    @property
    def inequality_holds(self) -> bool:
        """``z_d'^T v_o - z_d'^T v_Delta >= 0`` at every sample (to rounding)."""
        tol = 1e-12 * max(1.0, float(np.max(np.abs(self.identity))))
        return bool(np.min(self.saved_linear) >= -tol)

    @property
    def mean_rio(self) -> float:
        """Mean ``z_d'^T u_d`` over a period (> 0: the RIO supplies power)."""
        return float(np.mean(self.p_rio))

    @property
    def mean_linear(self) -> float:
        """Mean ``z_d'^T Delta z_d'`` over a period."""
        return float(np.mean(self.identity))

    @property
    def mean_open(self) -> float:
        """Mean human power without assistance, ``z_d'^T v_o``."""
        return float(np.mean(self.p_open))

    def summary(self) -> dict:
        """JSON-ready means and extremes."""
        return dict(mean_open=self.mean_open, mean_linear_saved=self.mean_linear, mean_rio=self.mean_rio,
                    mean_human_with_rio=float(np.mean(self.p_open - self.p_rio)),
                    min_saved_linear=float(np.min(self.saved_linear)), identity_defect=self.identity_defect,
                    printed_min=float(np.min(self.printed)), printed_max=float(np.max(self.printed)),
                    inequality_holds=self.inequality_holds)


def power_check(design: "RIOMultiDesign", orbit: MultiOrbit | None = None) -> PowerCheck:
    """Evaluate the power balance after Theorem 3 on the periodic solution's grid.

    ``v_o = M z_d'' + D z_d' + K z_d`` (2.23), ``v_Delta = M z_d'' + (D - Delta) z_d' + K z_d``
    with ``Delta = M E nabla E' M``; ``u_d`` the RIO output on ``x_d``.
    """
    orbit = orbit or multi_orbit(design)
    mp = design.modal
    w = design.target.omega
    t = orbit.t[:-1]
    arg = w * t[:, None] + design.target_phase
    a = design.target_amplitude
    zd, zdot, zddot = a * np.sin(arg), a * w * np.cos(arg), -a * w**2 * np.sin(arg)
    Delta = mp.delta_matrix(_params(design.modes)["delta"])
    v_o = zddot @ mp.M.T + zdot @ mp.D.T + zd @ mp.K.T
    v_D = zddot @ mp.M.T + zdot @ (mp.D - Delta).T + zd @ mp.K.T
    p_open = np.einsum("ij,ij->i", zdot, v_o)
    p_lin = np.einsum("ij,ij->i", zdot, v_D)
    ident = np.einsum("ij,jk,ik->i", zdot, Delta, zdot)
    printed = np.einsum("ij,jk,ik->i", zdot, Delta, zd)
    p_rio = np.einsum("ij,ij->i", zdot, orbit.u[:-1])
    saved = p_open - p_lin
    defect = float(np.max(np.abs(saved - ident)) / max(float(np.max(np.abs(ident))), 1e-300))
    return PowerCheck(t=t, p_open=p_open, p_linear=p_lin, saved_linear=saved, identity=ident, printed=printed,
                      p_rio=p_rio, identity_defect=defect)


# --------------------------------------------------------------------------- design result


@dataclass
class RIOMultiDesign:
    """A multi-DOF RIO design (Theorem 3) with its certificates.

    Attributes
    ----------
    name : str
    modal : ModalPlant
    target : ModalTarget
    target_amplitude, target_phase : ndarray
        Physical ``z_d,j = a_j sin(omega_d t + b_j)``.
    modes : list of ModeDesign
    steps : int
    full : FloquetResult or None
        Multipliers of the full n-DOF closed-loop linearization.
    multiplier_defect : float
        Largest distance between the full multipliers and the union of the per-mode ones.
    power : PowerCheck or None
    orbit : MultiOrbit or None
    """

    name: str
    modal: ModalPlant
    target: ModalTarget
    target_amplitude: np.ndarray
    target_phase: np.ndarray
    modes: list
    steps: int = DEFAULT_STEPS
    full: FloquetResult | None = None
    multiplier_defect: float = float("nan")
    power: PowerCheck | None = None
    orbit: MultiOrbit | None = field(default=None, repr=False)

    #: Tolerance of the full-vs-union multiplier check.
    MULTIPLIER_TOL = 1e-6

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.modal.n

    def mode_conditions(self) -> dict:
        """``{condition: [bool per mode]}``."""
        return {k: [m.conditions[k] for m in self.modes] for k in ("eq16", "eq17", "routh", "floquet")}

    @property
    def conditions(self) -> dict:
        """Overall conditions: the per-mode ones for all modes, the full-loop Floquet check and the power check."""
        c = {k: all(v) for k, v in self.mode_conditions().items()}
        c["full_floquet"] = bool(self.full is not None and self.full.stable)
        c["multipliers_match"] = bool(self.multiplier_defect <= self.MULTIPLIER_TOL)
        c["power"] = bool(self.power is not None and self.power.inequality_holds and self.power.mean_rio > 0)
        return c

    @property
    def verified(self) -> bool:
        """All conditions hold."""
        return all(self.conditions.values())

    def failed(self) -> list:
        """``["eq17 (mode 3)", ...]``: what did not hold."""
        out = []
        for k, v in self.mode_conditions().items():
            bad = [i + 1 for i, ok in enumerate(v) if not ok]
            if bad:
                out.append(f"{k} (mode {', '.join(map(str, bad))})")
        for k in ("full_floquet", "multipliers_match", "power"):
            if not self.conditions[k]:
                out.append(k)
        return out

    def to_dict(self) -> dict:
        """``design.json``: the 1-DOF keys of docs/documents.md as per-mode arrays, plus the multiplexing.

        ``params``, ``kappa``, ``zeta``, ``zeta_interval``, ``floquet_max`` and
        ``forced_floquet_max`` hold one entry per mode; ``conditions`` keeps
        booleans (all modes) and ``mode_conditions`` has the per-mode lists;
        ``E`` and ``M`` give ``z_m = E' M z`` and ``u = M E u_m`` (2.26a).
        """
        par = _params(self.modes)
        fl = lambda xs: [float(x) for x in xs]  # noqa: E731
        return {
            "name": self.name,
            "controller": "rio_modal",
            "schema_version": RIOModalDesignDocument.SCHEMA_VERSION,
            "n": self.n,
            "params": {k: fl(par[k]) for k in ("g", "h", "mu", "varpi", "delta")},
            "kappa": fl(m.kappa for m in self.modes),
            "zeta": fl(m.zeta for m in self.modes),
            "zeta_interval": [None if m.zeta_interval is None else fl(m.zeta_interval) for m in self.modes],
            "floquet_max": fl(m.floquet.floquet_max for m in self.modes),
            "averaging_floquet_disagreement": [bool(m.floquet.disagreement) for m in self.modes],
            "floquet_tolerance": fl(m.floquet_tol for m in self.modes),
            "forced_floquet_max": fl(m.orbit.forced_floquet_max for m in self.modes),
            "closed_loop_floquet_max": None if self.full is None else float(self.full.floquet_max),
            "multiplier_defect": float(self.multiplier_defect),
            "conditions": self.conditions,
            "mode_conditions": self.mode_conditions(),
            "verified": self.verified,
            "failed": self.failed(),
            "E": self.modal.E.tolist(),
            "M": self.modal.M.tolist(),
            "omega_n": fl(self.modal.omega),
            "rho": float(self.modal.rho),
            "omega_d": float(self.target.omega),
            "modal_target": {"amplitude": fl(self.target.amplitude), "phase": fl(self.target.phase),
                             "excited": [bool(e) for e in self.target.excited]},
            "condition_227": {"ratio": fl(m.ratio for m in self.modes), "r": fl(m.r for m in self.modes)},
            "picked": {"mu": [m.mu_picked for m in self.modes], "h": [m.h_picked for m in self.modes]},
            "power": None if self.power is None else self.power.summary(),
        }

    def document(self) -> RIOModalDesignDocument:
        """The design.json document object (checked against its schema)."""
        return RIOModalDesignDocument.parse(json_safe(self.to_dict()), "design.json")


def design_multi(spec, per_mode: Mapping | None = None, *, options: DesignOptions | None = None,
                 certify: bool = True) -> RIOMultiDesign:
    """Design the multi-DOF RIO of Theorem 3 for a spec with an n-DOF plant.

    Parameters
    ----------
    spec : Spec
        ``[plant]`` M, D, K (Rayleigh), ``[target]`` and ``[rio]``.  A ``[human]``
        table, if present, must have ``alpha = beta = 0``: Theorem 3 assumes the
        open-loop human (a physical feedback ``alpha I`` is not diagonal in modal
        coordinates unless ``M`` is a multiple of ``I``).
    per_mode : mapping, optional
        Per-mode ``delta, varpi, mu, h`` overriding ``[rio]`` (see :func:`mode_parameters`).
    options : DesignOptions, optional
        Settings of the per-mode 1-DOF procedure (``steps``: RK4 steps per period).
    certify : bool
        Also compute the full closed-loop multipliers and the power check.

    Returns
    -------
    RIOMultiDesign
    """
    options = options or DesignOptions()
    if spec.human is not None and (spec.human.alpha != 0 or spec.human.beta != 0):
        key = "alpha" if spec.human.alpha != 0 else "beta"
        raise SpecError(f"{spec.source}: [human].{key}: the multi-DOF RIO (Theorem 3) assumes the open-loop human "
                        f"alpha = beta = 0 (got alpha = {spec.human.alpha:g}, beta = {spec.human.beta:g})")
    par = mode_parameters(spec, per_mode)
    P = spec.plant
    mp = modal_decomposition(P.M, P.D, P.K)
    tgt = modal_targets(mp, spec.target.amplitude, spec.target.phase, spec.target.omega)
    modes = [design_mode(i + 1, mp.omega[i], mp.rho, tgt.amplitude[i], tgt.phase[i], tgt.omega,
                         delta=par["delta"][i], varpi=par["varpi"][i], mu=par["mu"][i], h=par["h"][i],
                         excited=bool(tgt.excited[i]), options=options) for i in range(mp.n)]
    des = RIOMultiDesign(name=spec.name, modal=mp, target=tgt,
                         target_amplitude=np.broadcast_to(spec.target.amplitude, (mp.n,)).astype(float),
                         target_phase=np.broadcast_to(spec.target.phase, (mp.n,)).astype(float), modes=modes,
                         steps=options.steps)
    if certify:
        des.orbit = multi_orbit(des)
        des.full = full_floquet(des, des.orbit)
        des.multiplier_defect = match_multipliers(des.full.multipliers, [m.floquet.multipliers for m in modes])
        des.power = power_check(des, des.orbit)
    return des


# --------------------------------------------------------------------------- command


def _plots(des: RIOMultiDesign, out: Path) -> list:
    """``floquet.png`` (tau(h) per mode), ``zeta_scan.png``, ``orbit.png`` (per mode), ``power.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from cpgdesign.design.figures.common import save_figure

    paths = []
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for m in des.modes:
        col = "k"
        if m.rio_design is not None:
            sw = m.rio_design.h_choice.sweep
            (line,) = ax.semilogx(sw.h, sw.floquet_max, label=f"mode {m.index} ($\\omega_n$={m.omega_n:.3g})")
            col = line.get_color()
        ax.plot([m.h], [m.floquet.floquet_max], marker="o", color=col, ls="none",
                label=f"mode {m.index}: h={m.h:.3g}, $\\tau$={m.floquet.floquet_max:.3f}"
                + ("" if m.excited else " (not excited)"))
    ax.axhline(1.0, color="0.3", ls="--", lw=0.9)
    ax.set_xlabel("h")
    ax.set_ylabel(r"$\tau(h)$ = max |closed-loop multiplier|")
    full = "" if des.full is None else f"; full {des.n}-DOF loop: {des.full.floquet_max:.3f}"
    ax.set_title(f"{des.name}: per-mode Floquet{full}", fontsize=10)
    ax.legend(fontsize=7)
    paths.append(save_figure(fig, out / "floquet.png", dpi=110))

    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for m in des.modes:
        near = np.abs(m.scan.zeta) <= 0.25  # the design's neighbourhood of zeta = 0
        (line,) = ax.plot(m.scan.zeta[near], m.scan.max_re[near], label=f"mode {m.index}")
        ax.axvline(m.zeta, color=line.get_color(), ls=":", lw=0.9)
    ax.axhline(0.0, color="0.3", ls="--", lw=0.9)
    ax.set_xlabel(r"$\zeta$ (dotted: each mode's design $\zeta = 1 - \mu\kappa$)")
    ax.set_ylabel("max Re of the roots of (27)")
    ax.set_title(f"{des.name}: averaged polynomial per mode", fontsize=10)
    ax.legend(fontsize=7)
    paths.append(save_figure(fig, out / "zeta_scan.png", dpi=110))

    fig, axes = plt.subplots(des.n, 1, figsize=(6.5, 2.2 * des.n), sharex=True, squeeze=False)
    for ax, m in zip(axes[:, 0], des.modes):
        o = m.orbit
        ax.plot(o.t, o.u_d(m.g), label=r"$u_d = 2 g \psi(x_d)$")
        ax.plot(o.t, m.delta * o.a * o.omega * np.cos(o.omega * o.t), "--", label=r"$\delta \dot z_d$")
        ax.set_ylabel(f"mode {m.index}")
        ax.legend(fontsize=7, loc="upper right")
    axes[-1, 0].set_xlabel("t (phase 0 of each modal target)")
    axes[0, 0].set_title(f"{des.name}: modal RIO output on x_d against damping compensation", fontsize=10)
    paths.append(save_figure(fig, out / "orbit.png", dpi=110))

    if des.power is not None:
        pw = des.power
        fig, ax = plt.subplots(figsize=(6.5, 4.2))
        ax.plot(pw.t, pw.p_open, label=r"$\dot z_d^T v_o$ (no assistance)")
        ax.plot(pw.t, pw.p_linear, label=r"$\dot z_d^T v_\Delta$ (linear limit)")
        ax.plot(pw.t, pw.p_open - pw.p_rio, label=r"$\dot z_d^T (v_o - u_d)$ (RIO)")
        ax.plot(pw.t, pw.identity, ":", label=r"$\dot z_d^T \Delta \dot z_d$")
        ax.set_xlabel("t")
        ax.set_ylabel("human power")
        ax.set_title(f"{des.name}: mean human power {pw.mean_open:.3g} -> {np.mean(pw.p_open - pw.p_rio):.3g} "
                     "with the RIO", fontsize=10)
        ax.legend(fontsize=7)
        paths.append(save_figure(fig, out / "power.png", dpi=110))
    return paths




def run_design_multi(spec, out_dir, per_mode: Mapping | None = None, log: TextIO | None = None,
                     options: DesignOptions | None = None) -> int:
    """``cpgdesign rio design SPEC`` for an n-DOF plant: design.json, floquet.png, zeta_scan.png, orbit.png, power.png.

    Returns
    -------
    int
        0 verified, 3 not (the log line names the failed conditions).
    """
    log = log or sys.stdout
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    des = design_multi(spec, per_mode, options=options)
    des.document().write(out / "design.json")
    _plots(des, out)
    for m in des.modes:
        print(f"{spec.name}: mode {m.index}: omega_n = {m.omega_n:.4g}, a = {m.a:.4g}, (2.27) ratio = {m.ratio:.4g} "
              f"< r = {m.r:.4g}: {m.conditions['eq17']}; mu = {m.mu:g}, h = {m.h:.4g}, kappa = {m.kappa:.6f}, "
              f"g = {m.g:.6g}, tau = {m.floquet.floquet_max:.4f}", file=log)
    if des.full is not None:
        print(f"{spec.name}: full {des.n}-DOF closed loop: max |multiplier| = {des.full.floquet_max:.4f}, "
              f"distance to the union of the modes' = {des.multiplier_defect:.2e}", file=log)
    if des.power is not None:
        p = des.power
        print(f"{spec.name}: mean human power {p.mean_open:.4g} without assistance, "
              f"{p.mean_open - p.mean_rio:.4g} with the RIO (linear limit {p.mean_open - p.mean_linear:.4g})",
              file=log)
    print(f"{spec.name}: {'verified' if des.verified else 'NOT verified: ' + ', '.join(des.failed())}", file=log)
    return 0 if des.verified else 3
