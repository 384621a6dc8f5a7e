"""Per-mode pieces of the multi-DOF RIO (thesis 2.25, 2.27, 2.28, Theorem 3).

The modal targets ``z_m = E^{-1} z_d`` (2.28, :func:`modal_targets`), the per-mode RIO
parameters (:func:`mode_parameters`) and the per-mode designs (:func:`design_mode`: the
1-DOF procedure of :func:`~cpgdesign.design.rio.design.design_rio` on each modal plant
(2.25) ``z_i'' + rho omega_i^2 z_i' + omega_i^2 z_i = v_i + u_i`` with the open-loop
human).

A mode that ``z_d`` does not excite (modal amplitude ~0) has the trivial periodic solution
``x_d = 0``: its RIO sees only the closed-loop deviation, ``kappa = psi'(0) = 1`` and
``zeta = 1 - mu``, and its closed-loop multipliers are those of the constant linearization
at the origin (stable when the averaged polynomial is Hurwitz at ``zeta = 1 - mu``, i.e.
``mu - 1 < epsilon``).  ``h`` of such a mode only scales with ``g`` (``g h`` enters, not each).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from cpgdesign.design.analysis.conditions import condition_16, condition_17
from cpgdesign.design.analysis.floquet import FloquetResult, ResolutionBound, closed_loop_floquet
from cpgdesign.design.analysis.orbit import RIOOrbit, rio_orbit
from cpgdesign.design.analysis.zeta import ZetaScan, hurwitz_at, zeta_scan
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.models.modal import ModalBasis
from cpgdesign.design.rio.design import DesignOptions, RIODesign, design_rio, floquet_bound, pick_mu
from cpgdesign.design.spec.parse import parse_spec

__all__ = [
    "dof_switch_on_deviation",
    "fit_switch_on",
    "MODE_PARAMS",
    "EXCITATION_RTOL",
    "ModalTarget",
    "modal_targets",
    "mode_parameters",
    "ModeDesign",
    "design_mode",
    "mode_arrays",
]

#: Per-mode RIO parameters that may be scalars (every mode) or length-n arrays.
MODE_PARAMS = ("delta", "varpi", "mu", "h")

#: Modal target amplitudes below this fraction of the largest are reported as "not excited".
EXCITATION_RTOL = 1e-9


# --------------------------------------------------------------------------- modal targets and parameters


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


def modal_targets(modal: ModalBasis, amplitude, phase, omega: float) -> ModalTarget:
    """Modal targets ``E^{-1} z_d`` of ``z_d,j = a_j sin(omega t + b_j)`` (thesis 2.22, 2.28).

    A sinusoid at ``omega`` is ``Im(xi e^{j omega t})``; ``E^{-1}`` is real, so
    the modal targets are the sinusoids of phasors ``c = E' M xi``.

    Parameters
    ----------
    modal : ModalBasis
        The modal basis (a :class:`~cpgdesign.design.models.modal.ModalPlant` is one).
    amplitude, phase : float or array_like, shape (n,)
        ``a_j`` and ``b_j`` (radians); a scalar applies to every coordinate.
    omega : float
        ``omega_d``.

    Returns
    -------
    ModalTarget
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
    # (rule, text); NaN: left to the toolkit (mu, h by the design rules, delta and varpi by design/rio/choose.py).
    rules = {"delta": (lambda x: np.isnan(x) or x > 0, "must be > 0"),
             "varpi": (lambda x: np.isnan(x) or x > 0, "must be > 0"),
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
        Tolerance of the Floquet condition ``floquet_max + tol < 1``: the bound on the error of
        ``floquet_max`` by the 1-DOF rule (:func:`~cpgdesign.design.rio.design.floquet_bound`).
    conditions : dict of bool
        ``eq16``, ``eq17`` (= 2.27), ``routh`` (averaged polynomial Hurwitz at the
        design's zeta), ``floquet``, as in the 1-DOF design.
    scan : ZetaScan
        Zeta scan of the mode's averaged polynomial (27).
    rio_design : RIODesign or None
        The 1-DOF design of the mode (excited modes), with its h sweep.
    floquet_bound : ResolutionBound or None
        The bound ``floquet_tol`` is, with its levels (None: not recorded).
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
    floquet_bound: ResolutionBound | None = None
    choice: dict | None = None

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
    chosen, rd = None, None
    if excited and not (_given(delta) and _given(varpi)):  # the 1-DOF choice of the mode's problem
        rd = _design_excited(index, d, k, a, omega_d, delta, varpi, mu, h, options)
        chosen, delta, varpi = rd.choice, float(rd.spec.rio.delta), float(rd.spec.rio.varpi)
    elif not (_given(delta) and _given(varpi)):
        # an unexcited mode (x_d = 0) only has its linear loop: varpi well above both frequencies, delta half of
        # the mode's damping (and within (17) there), the conditions then checked as for a given pair
        varpi = varpi if _given(varpi) else 10.0 * max(omega_d, omega_n)
        ratio_v = (omega_d**2 - varpi**2) / (omega_n**2 - varpi**2)
        delta = delta if _given(delta) else 0.5 * min(d, d / ratio_v if ratio_v > 0 else d)
        chosen = {"unexcited": True, "delta": float(delta), "varpi": float(varpi),
                  "method": "unexcited mode (no orbit): varpi = 10 max(omega_d, omega_n), delta = d/2 within (17)"}
    den = omega_n**2 - varpi**2
    ratio = (omega_d**2 - varpi**2) / den if den != 0 else float("nan")
    r = d / delta
    if excited:
        rd = rd or _design_excited(index, d, k, a, omega_d, delta, varpi, mu, h, options)
        orbit, fl, tol, conditions, scan = rd.orbit, rd.floquet, rd.floquet_tol, dict(rd.conditions), rd.scan
        mu, h, bound = rd.mu, rd.h, rd.floquet_bound
    else:
        rd = None
        orbit, fl, bound, conditions, scan, mu, h = _design_unexcited(d, k, omega_d, delta, varpi, mu, h, options)
        tol = bound.bound
    md = ModeDesign(index=index, omega_n=float(omega_n), d=d, k=k, a=float(a), phase=float(phase),
                      excited=bool(excited), delta=float(delta), varpi=float(varpi), mu=float(mu), h=float(h),
                      g=float(orbit.gain(delta)), mu_picked=mu_picked, h_picked=h_picked, ratio=float(ratio),
                      r=float(r), epsilon=float(scan.epsilon), zeta_interval=scan.interval, orbit=orbit,
                      floquet=fl, floquet_tol=float(tol), conditions=conditions, scan=scan, rio_design=rd,
                      floquet_bound=bound)
    md.choice = chosen
    return md


def _design_excited(index, d, k, a, omega_d, delta, varpi, mu, h, options: DesignOptions) -> RIODesign:
    """The 1-DOF design (Theorem 2) of an excited mode: ``m = 1``, ``alpha = beta = 0``."""
    rio = {key: float(val) for key, val in (("delta", delta), ("varpi", varpi), ("mu", mu), ("h", h)) if _given(val)}
    spec1 = parse_spec(dict(name=f"mode{index}", plant=dict(m=1.0, d=float(d), k=float(k)),
                            target=dict(amplitude=float(a), omega=float(omega_d)),
                            human=dict(alpha=0.0, beta=0.0), rio=rio), source=f"mode {index}")
    try:
        return design_rio(spec1, options)
    except NumericalError as exc:
        raise NumericalError(f"mode {index}: {exc}") from None


def _design_unexcited(d, k, omega_d, delta, varpi, mu, h, options: DesignOptions) -> tuple:
    """An unexcited mode (``x_d = 0``): ``(orbit, floquet, bound, conditions, scan, mu, h)``.

    ``mu`` by :func:`~cpgdesign.design.rio.design.pick_mu` unless given, ``h`` given or 0.1.
    """
    values = dict(delta=delta, varpi=varpi, omega_d=omega_d, m=1.0, d=d, k=k, alpha=0.0, beta=0.0)
    scan = zeta_scan(values)
    mu = mu if _given(mu) else pick_mu(scan.epsilon, options)[0]
    h = h if _given(h) else 0.1
    orbit = rio_orbit(h, mu, varpi, 0.0, omega_d, steps=options.steps)
    routh = bool(hurwitz_at(values, orbit.zeta))
    fl = closed_loop_floquet(orbit, 1.0, d, k, 0.0, 0.0, delta=delta, averaged_hurwitz=routh)
    bound = floquet_bound(orbit, fl, 1.0, d, k, 0.0, 0.0, g=orbit.gain(delta), floor=options.floquet_floor)
    conditions = dict(eq16=bool(condition_16(d, k)), eq17=bool(condition_17(omega_d, k, varpi, d / delta)),
                      routh=routh, floquet=bool(fl.floquet_max + bound.bound < 1))
    return orbit, fl, bound, conditions, scan, mu, h


def mode_arrays(modes) -> dict:
    """``{"g", "h", "mu", "varpi", "delta"}``: one array over the modes each (the Functions' inputs)."""
    return {k: np.array([getattr(m, k) for m in modes]) for k in ("g", "h", "mu", "varpi", "delta")}


def dof_switch_on_deviation(modes, E, amplitudes, omega_d: float) -> tuple[np.ndarray, np.ndarray]:
    """Bound of the per-DOF switch-on deviation from the modes' own (:mod:`cpgdesign.design.rio.switch_on`).

    The plant is Rayleigh, so the modes' switch-on transients are independent and the DOFs' are
    ``z - z_d = E (q - q_d)``: ``|z_i - z_d,i| <= sum_j |E_ij| dev_j a_j``, relative to the DOF's
    amplitude ``A_i`` (a DOF whose target does not move: the largest ``A``, as the ``switch_on``
    scenario measures).  Each mode's transient is the 1-DOF model with the generated C's engage
    policy, one for the whole controller (the state kept only if every mode is forced-stable).

    Returns
    -------
    bound : ndarray (n,)
        Per DOF, relative to its amplitude.
    contributions : ndarray (n, n_modes)
        ``|E_ij| dev_j a_j / A_i``.
    """
    from cpgdesign.design.rio.switch_on import engage_keeps_state, switch_on_deviation

    keeps = engage_keeps_state([m.orbit.forced_floquet_max for m in modes if m.excited])
    dev = np.array([switch_on_deviation(1.0, m.d, m.k, 0.0, 0.0, m.a, omega_d, m.g, m.h, m.mu, m.varpi,
                                        keeps_state=keeps)["peak_tracking_deviation"] * m.a if m.excited else 0.0
                    for m in modes])
    A = np.abs(np.asarray(amplitudes, dtype=float))
    A = np.where(A > 0, A, A.max())
    contributions = np.abs(np.asarray(E, dtype=float)) * dev[None, :] / A[:, None]
    return contributions.sum(axis=1), contributions


def fit_switch_on(modes, E, amplitudes, omega_d: float, options: DesignOptions | None = None) -> list:
    """The modes with the chosen ``delta`` of the mode that drives the worst DOF's switch-on lowered until the
    bound of :func:`dof_switch_on_deviation` meets the choice's limit (given values are never changed).

    Each step redesigns that mode at :data:`~cpgdesign.design.rio.choose.LADDER_FACTOR` x its ``delta``, its
    ``varpi`` kept (``mu`` and ``h`` by the rules), at most
    :data:`~cpgdesign.design.rio.choose.LADDER_STEPS` times in all; the mode's ``choice`` records it.
    """
    from cpgdesign.design.rio.choose import LADDER_FACTOR, LADDER_STEPS, SWITCH_ON_SAFETY
    from cpgdesign.design.rio.switch_on import DEVIATION_MAX

    modes = list(modes)
    free = [j for j, m in enumerate(modes) if m.choice is not None and not m.choice.get("unexcited")]
    limit = SWITCH_ON_SAFETY * DEVIATION_MAX
    for _ in range(LADDER_STEPS if free else 0):  # every delta given: nothing to choose
        bound, contrib = dof_switch_on_deviation(modes, E, amplitudes, omega_d)
        if not np.any(bound > limit):
            break
        worst = int(np.argmax(bound))
        j = max(free, key=lambda j_: contrib[worst, j_])
        m = modes[j]
        delta = LADDER_FACTOR * m.delta
        new = design_mode(m.index, m.omega_n, m.d / m.omega_n**2, m.a, m.phase, omega_d, delta=delta, varpi=m.varpi,
                          excited=m.excited, options=options)
        new.choice = dict(m.choice, delta=float(delta), switch_on_dof=(
            f"delta x {LADDER_FACTOR:g} (from {m.delta:.4g}): the per-DOF switch-on bound of DOF {worst + 1} was "
            f"{bound[worst]:.3g} > {limit:.3g} of its amplitude, mode {m.index} its largest part"))
        modes[j] = new
    return modes
