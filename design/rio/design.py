"""The Theorem 2 design procedure for a 1-DOF RIO (paper, after Theorem 2; thesis sec. 2.6).

Steps, for the spec's ``delta`` and ``varpi``:

1. conditions (16) and (17) of Theorem 2, and the Routh conditions of the
   averaged polynomial (27) at ``zeta = 0`` (:func:`~cpgdesign.design.analysis.conditions.evaluate_conditions`);
2. the zeta scan of (27) gives the Hurwitz interval and ``epsilon``
   (:func:`~cpgdesign.design.analysis.zeta.zeta_scan`);
3. ``mu``: the spec's, else picked by :func:`pick_mu`;
4. an ``h`` sweep gives ``tau(h)``, ``zeta(h)`` and ``g(h)`` from (11a) with the
   computed ``kappa`` (:func:`~cpgdesign.design.rio.sweep.sweep_from_spec`), and
   the Theorem 1 error of each point; ``h``: the spec's, else picked by :func:`pick_h`;
5. the orbit ``x_d`` of (10) at the chosen ``(mu, h)``, ``g`` from (11a) with its
   ``kappa`` (not the ``kappa = 1/mu`` shortcut), the closed-loop Floquet
   multipliers of (14) and the forced multipliers of ``x_d`` in (10) alone.

The design is *verified* when (16), (17), Routh at the design's actual ``zeta``
and the Floquet condition all hold.  The Floquet condition is
``floquet_max + tol < 1`` with ``tol`` a bound on the error of the computed
``floquet_max`` (:func:`floquet_bound`: the orbit and the monodromy recomputed with
2, 4 (up to 16) times the RK4 steps at the design's ``g``, the contraction of the
changes checked against RK4's order, and a safety factor 2; see
:func:`~cpgdesign.design.analysis.floquet.resolution_bound`): a multiplier on the unit
circle, or closer to it than the computation can resolve, is *not* certified stable.
The forced multipliers of ``x_d`` are reported, not required: ``x_d`` of (10) alone is
unstable for the paper's physical-load design while the closed loop is stable.

Rules for the parameters the spec leaves open
---------------------------------------------
``mu`` (:func:`pick_mu`)
    ``mu - 1 = min(epsilon / 6, 0.01)``, rounded down to one significant digit.
    Since ``kappa <= 1`` (``psi = tanh``), ``zeta = 1 - mu kappa >= 1 - mu``: the
    rule keeps at least 5/6 of the interval as margin below any reachable zeta.
    The cap 0.01 is the thesis's own choice (``epsilon = 0.06 -> mu = 1.01``);
    Theorem 1 needs ``mu - 1`` small (its phase error at small ``h`` is about
    ``2 varpi (mu - 1) omega / |varpi^2 - omega^2|``).
``h`` (:func:`pick_h`)
    Candidates: a log grid on which the linear (Lemma 2) amplitude of ``x_d``,
    ``h a |b_mu(j omega)|``, runs from 1e-3 (deep in the linear range of
    ``tanh``) to 3 (deep saturation).  Admissible: closed-loop ``tau(h) < 1 - tol``
    and ``zeta(h)`` inside the Hurwitz interval of (27).  Chosen: the admissible
    ``h`` with the smallest Theorem 1 error ``|U_1 / (delta a omega) - 1|`` (first
    harmonic of ``u_d`` against ``delta z_d'``), rounded to two significant digits.
    This is what the thesis aims at when it picks ``h`` where ``zeta`` is nearly 0
    "to ensure proper damping compensation through (2.11b)", measured directly:
    ``zeta = 0`` removes the phase error of (12) but not the amplitude error of
    the saturating ``psi``.  Note that the averaged forced RIO has damping ratio
    ``zeta`` (``s^2 + 2 varpi zeta s + varpi^2``), so ``zeta(h) = 0`` is also where
    ``x_d`` of (10) alone changes stability (the thesis's threshold ``h ~ 0.05``):
    the chosen ``h`` tends to lie near it, which matters for (10) alone, not for the
    closed loop.  Fallbacks: no admissible point -> the stable point (``tau < 1 - tol``)
    with the smallest Theorem 1 error -> the point with the smallest ``tau``
    (then the design is not verified).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.analysis.conditions import evaluate_conditions
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.analysis.floquet import (FloquetResult, ResolutionBound, closed_loop_floquet,
                                               closed_loop_floquet_bound)
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS, RIOOrbit, rio_orbit
from cpgdesign.design.documents.base import cpgdesign_version, json_safe
from cpgdesign.design.documents.design import RIODesignDocument
from cpgdesign.design.rio.sweep import KAPPA_MIN, RIOSweep, check_rate, sweep_from_spec
from cpgdesign.design.spec.parse import Spec
from cpgdesign.design.analysis.zeta import ZetaScan, averaged_values, hurwitz_at, zeta_scan

__all__ = [
    "DesignOptions",
    "HChoice",
    "RIODesign",
    "CONDITIONS",
    "pick_mu",
    "h_candidates",
    "theorem1_error",
    "pick_h",
    "floquet_tolerance",
    "human_power",
    "floquet_bound",
    "FLOQUET_RULE",
    "design_rio",
    "format_report",
    "G_MAX_RATIO",
]

#: Largest ``|g|`` of (11a) accepted, relative to the force scale ``delta a omega_d`` of
#: ``delta z_d'`` (Theorem 1: ``u_d = 2 g psi(x_d) ~ delta z_d'``, so ``g / (delta a omega_d)`` is
#: about ``1 / (2 x)`` for a RIO input amplitude ``x`` in the linear range of ``psi``).  With the
#: spec ranges of ``|h| a`` and ``varpi / omega_d`` the ratio stays below ~3e10; beyond, ``h`` is so
#: small that the generated C would multiply a vanishing ``h z`` by a huge ``g``.
G_MAX_RATIO = 1e11

#: A forced-stable ``h`` (``x_d`` of (10) alone stable) is preferred by :func:`pick_h` when its Theorem 1 error is
#: at most this above the smallest admissible one.
FORCED_H_COST = 0.02

#: The verification conditions of design.json, in the order they are reported.
CONDITIONS = ("eq16", "eq17", "routh", "floquet")


@dataclass(frozen=True)
class DesignOptions:
    """Settings of the design procedure (the defaults are the documented rules).

    Attributes
    ----------
    mu_fraction, mu_cap : float
        ``mu - 1 = min(mu_fraction * epsilon, mu_cap)`` (then rounded down to one digit).
    amplitude_range : tuple of float
        Range of the linear ``x_d`` amplitude ``h a |b_mu(j omega)|`` the ``h`` candidates span.
    n_h : int
        Number of ``h`` candidates (log-spaced).
    h_digits : int
        Significant digits of a picked ``h``.
    steps : int
        RK4 steps per period of the orbit and the monodromy.
    floquet_floor : float
        Smallest tolerance of the Floquet condition (rounding level of the eigenvalues).
    """

    mu_fraction: float = 1.0 / 6.0
    mu_cap: float = 0.01
    amplitude_range: tuple = (1e-3, 3.0)
    n_h: int = 41
    h_digits: int = 2
    steps: int = DEFAULT_STEPS
    floquet_floor: float = 1e-9

    def __post_init__(self):
        if not (0 < self.mu_fraction < 1 and self.mu_cap > 0):
            raise ValueError("DesignOptions: need 0 < mu_fraction < 1 and mu_cap > 0")
        lo, hi = self.amplitude_range
        if not (0 < lo < hi) or self.n_h < 2 or self.steps < 8 or self.h_digits < 1:
            raise ValueError("DesignOptions: need 0 < amplitude_range[0] < amplitude_range[1], n_h >= 2, "
                             "steps >= 8, h_digits >= 1")


def _round_sig(x: float, digits: int) -> float:
    if x == 0 or not math.isfinite(x):
        return x
    return float(f"{x:.{digits - 1}e}")


def pick_mu(epsilon: float, options: DesignOptions = DesignOptions()) -> tuple[float, str]:
    """``mu`` inside ``(1, 1 + epsilon)`` by the module's rule.

    Parameters
    ----------
    epsilon : float
        Half-width of the Hurwitz interval of (27) on the ``zeta < 0`` side (0: none).
    options : DesignOptions

    Returns
    -------
    mu : float
    why : str
        The rule as applied (for design.json and report.md).
    """
    if not epsilon > 0:
        mu = 1.0 + options.mu_cap
        return mu, (f"(27) is not Hurwitz at zeta = 0, so no mu in (1, 1 + epsilon) exists; mu = 1 + {options.mu_cap:g} "
                    "(the cap of the rule) only to compute what can be computed")
    raw = min(options.mu_fraction * epsilon, options.mu_cap)
    exp = math.floor(math.log10(raw))
    step = 10.0**exp
    excess = math.floor(raw / step * (1 + 1e-12)) * step
    mu = float(f"{1.0 + excess:.12g}")
    return mu, (f"mu - 1 = min(epsilon/6, {options.mu_cap:g}) = {raw:.4g} rounded down to one digit = {excess:g}, "
                f"so mu = {mu:g} (epsilon = {epsilon:.4g}; zeta >= 1 - mu keeps >= 5/6 of the interval as margin)")


def _linear_gain(mu: float, varpi: float, omega: float) -> float:
    s = 1j * omega
    b = 2 * varpi * s / (s + varpi) ** 2
    return float(abs(b / (1 - mu * b)))


def h_candidates(mu: float, varpi: float, a: float, omega: float,
                 options: DesignOptions = DesignOptions(), sign: float = 1.0) -> np.ndarray:
    """Log grid of ``h`` on which Lemma 2's linear amplitude ``h a |b_mu(j omega)|`` spans ``amplitude_range``."""
    scale = a * _linear_gain(mu, varpi, omega)
    lo, hi = options.amplitude_range
    return math.copysign(1.0, sign) * np.geomspace(lo / scale, hi / scale, options.n_h)


def theorem1_error(orbit: RIOOrbit, delta: float) -> tuple[float, float, float]:
    """Theorem 1's approximation ``u_d ~ delta z_d'`` on an orbit, with ``g`` from (11a).

    Returns
    -------
    amplitude_ratio, phase, error : float
        ``|U_1| / (delta a omega)``, the phase of ``U_1`` against ``delta z_d'`` (rad),
        and ``|U_1 / (delta a omega) - 1|`` (both in one number).
    """
    ratio, phase = orbit.damping_compensation(delta)
    return ratio, phase, float(abs(ratio * np.exp(1j * phase) - 1))


@dataclass
class HChoice:
    """The ``h`` sweep of the design procedure and the choice made on it.

    Attributes
    ----------
    sweep : RIOSweep
        ``tau(h)``, ``zeta(h)``, ``g(h)``, forced multipliers at the candidates.
    theorem1 : ndarray
        Theorem 1 error at each candidate (NaN where no orbit was found).
    admissible : ndarray of bool
        ``tau < 1 - tol`` and ``zeta`` inside the Hurwitz interval.
    h : float
        The chosen (or the spec's) ``h``.
    source : str
        ``"spec"`` or ``"picked"``.
    why : str
    """

    sweep: RIOSweep
    theorem1: np.ndarray
    admissible: np.ndarray
    h: float
    source: str
    why: str


def floquet_bound(orbit: RIOOrbit, fl: FloquetResult, m, d, k, alpha, beta, delta=None, *, g=None,
                  floor: float = 1e-9) -> ResolutionBound:
    """The bound on the RK4 error of ``fl.floquet_max``.

    :func:`~cpgdesign.design.analysis.floquet.closed_loop_floquet_bound` with the design's ``g``.

    Parameters
    ----------
    orbit : RIOOrbit
    fl : FloquetResult
        The closed-loop multipliers on ``orbit`` with gain ``g``.
    m, d, k, alpha, beta : float
    delta : float, optional
        ``g`` from (11a) with ``orbit.kappa`` when ``g`` is not given.
    g : float, optional
        The RIO gain the multipliers were computed with (the one the C is generated with).
    floor : float
        Rounding level of the multipliers (the smallest tolerance).

    Returns
    -------
    ResolutionBound
        ``bound`` is ``inf`` when the refinements do not converge as the rule requires.
    """
    if g is None:
        if delta is None:
            raise ValueError("floquet_bound: give g or delta")
        g = orbit.gain(delta)
    return closed_loop_floquet_bound(orbit, fl, m, d, k, alpha, beta, float(g), floor=floor)


def floquet_tolerance(orbit: RIOOrbit, fl: FloquetResult, m, d, k, alpha, beta, delta=None, *, g=None,
                      floor: float = 1e-9) -> float:
    """Tolerance of the Floquet condition: a bound on the error of ``fl.floquet_max`` (:func:`floquet_bound`).

    The orbit and the monodromy are recomputed with 2 and 4 (up to 16) times the RK4 steps at the
    same ``g``; the bound is twice the change seen plus the geometric tail, valid while each
    doubling divides the change by at least 8 (checked on the last two changes; RK4's asymptotic
    ratio is 16), and at least ``floor`` (the rounding of the eigenvalues).  Infinite when the
    refinements do not converge that way (then the Floquet condition cannot hold).
    """
    return floquet_bound(orbit, fl, m, d, k, alpha, beta, delta, g=g, floor=floor).bound


#: How the Floquet tolerance is obtained, in one line (design.json ``choices.floquet_condition``).
FLOQUET_RULE = ("the RK4 error bound of floquet_max: the orbit and monodromy recomputed at 2x and 4x (up to 16x) "
                "the steps with the same g, bound = 2 (|change seen| + geometric tail), valid while each step "
                "doubling divides the change by >= 8 (checked on the last two changes), at least the floor")


def _inside(interval, zeta) -> np.ndarray:
    zeta = np.asarray(zeta, dtype=float)
    if interval is None:
        return np.zeros(zeta.shape, dtype=bool)
    return (interval[0] < zeta) & (zeta < interval[1])


def pick_h(sweep: RIOSweep, theorem1: np.ndarray, interval, tol: float, digits: int = 2,
           limit: float = 1.0) -> tuple[float, np.ndarray, str]:
    """Choose ``h`` on a sweep by the module's rule.

    Parameters
    ----------
    sweep : RIOSweep
    theorem1 : ndarray
        Theorem 1 error at each point.
    interval : tuple or None
        Hurwitz interval of (27).
    tol : float
        Tolerance of the Floquet condition.
    digits : int
        Significant digits of the result.
    limit : float
        ``tau(h) + tol`` must stay below it (``1 - floquet_margin``).

    Returns
    -------
    h : float
    admissible : ndarray of bool
    why : str
    """
    found = np.isfinite(sweep.floquet_max) & np.isfinite(theorem1)
    if not found.any():
        raise NumericalError("rio design: no periodic solution x_d of (10) was found at any h of the sweep; "
                             "give [rio].h in the spec or try another mu")
    stable = found & (sweep.floquet_max < limit - tol)
    admissible = stable & _inside(interval, sweep.zeta)
    err = np.where(found, theorem1, np.inf)
    forced = admissible & np.isfinite(sweep.forced_floquet_max) & (sweep.forced_floquet_max < 1)
    if forced.any() and admissible.any():  # preferred only where it costs little Theorem 1 accuracy
        forced &= err <= np.min(np.where(admissible, err, np.inf)) + FORCED_H_COST
    if forced.any():
        i = int(np.argmin(np.where(forced, err, np.inf)))
        rule = (f"smallest Theorem 1 error |U1/(delta a omega) - 1| among the h with tau(h) < {limit:g} - tol, "
                "zeta(h) inside the Hurwitz interval of (27) and x_d of (10) alone stable (forced multiplier < 1: "
                "the controller driven by z before switch-on or on a bench converges to the orbit)")
    elif admissible.any():
        i = int(np.argmin(np.where(admissible, err, np.inf)))
        rule = (f"smallest Theorem 1 error |U1/(delta a omega) - 1| among the h with tau(h) < {limit:g} - tol and "
                "zeta(h) inside the Hurwitz interval of (27) (none of them has x_d of (10) alone stable)")
    elif stable.any():
        i = int(np.argmin(np.where(stable, err, np.inf)))
        rule = ("no h had zeta(h) inside the Hurwitz interval and tau(h) < 1 - tol; smallest Theorem 1 error "
                "among the h with tau(h) < 1 - tol")
    else:
        i = int(np.argmin(np.where(found, sweep.floquet_max, np.inf)))
        rule = "no h of the sweep had tau(h) < 1 - tol; the h with the smallest tau(h) (the design cannot verify)"
    h = _round_sig(float(sweep.h[i]), digits)
    n = sweep.h.size
    why = (f"{rule}: sweep point h = {sweep.h[i]:.4g} (error {theorem1[i]:.3g}, tau {sweep.floquet_max[i]:.4g}, "
           f"zeta {sweep.zeta[i]:.3g}) of {n} log-spaced candidates {sweep.h[0]:.3g}..{sweep.h[-1]:.3g}, "
           f"rounded to {digits} significant digits: h = {h:g}")
    return h, admissible, why


def _h_sweep(spec: Spec, mu: float, options: DesignOptions, h_given: float | None) -> RIOSweep:
    sign = 1.0 if h_given is None else h_given
    h = h_candidates(mu, spec.rio.varpi, spec.target.a, spec.target.omega, options, sign)
    if h[0] < 0:
        h = h[::-1]
    spec_mu = dataclasses.replace(spec, rio=dataclasses.replace(spec.rio, mu=mu))
    return sweep_from_spec(spec_mu, h, steps=options.steps, progress=False)


def _theorem1_on_sweep(sweep: RIOSweep, spec: Spec, mu: float, steps: int) -> np.ndarray:
    out = np.full(sweep.h.size, np.nan)
    for i, h in enumerate(sweep.h):
        if not np.isfinite(sweep.floquet_max[i]):
            continue
        try:
            orb = rio_orbit(float(h), mu, spec.rio.varpi, spec.target.a, spec.target.omega, steps=steps,
                            x0=sweep.x0[i])
        except NumericalError:
            continue
        out[i] = theorem1_error(orb, spec.rio.delta)[2]
    return out


@dataclass
class RIODesign:
    """Result of :func:`design_rio`: everything design.json, the plots and report.md show.

    Attributes
    ----------
    spec : Spec
    conditions : dict of str to bool
        ``eq16, eq17, routh, floquet`` (see the module notes).
    verified : bool
    failed : list of str
        The conditions that do not hold, in :data:`CONDITIONS` order.
    g, h, mu : float
        The gain of (11a) with the computed ``kappa``, and the chosen ``h, mu``.
    choices : dict
        ``{"mu": {...}, "h": {...}}``: value, source ("spec" or "picked") and why.
    scan : ZetaScan
    evaluation : cpgdesign.design.analysis.conditions.Evaluation
        (16), (17) and (27) at ``zeta = 0``.
    orbit : RIOOrbit
    floquet : FloquetResult
    floquet_tol : float
        Tolerance of the Floquet condition: the bound of ``floquet_bound``.
    h_choice : HChoice
    damping : tuple of float
        Theorem 1: ``(amplitude_ratio, phase, error)`` of :func:`theorem1_error`.
    options : DesignOptions
    floquet_bound : ResolutionBound or None
        The error bound of ``floquet.floquet_max`` (:func:`floquet_bound`) that ``floquet_tol`` is.
    human_limits : dict or None
        The person's ``alpha`` and ``beta`` intervals the loop tolerates
        (:func:`cpgdesign.design.rio.robust.human_limits`; None: the design point is not stable).
    robust : dict or None
        design.json ``robust_design`` of a spec with ``[uncertainty]``
        (:func:`cpgdesign.design.rio.robust_design.robust_design`).
    """

    spec: Spec
    conditions: dict
    verified: bool
    failed: list
    g: float
    h: float
    mu: float
    choices: dict
    scan: ZetaScan
    evaluation: object
    orbit: RIOOrbit
    floquet: FloquetResult
    floquet_tol: float
    h_choice: HChoice
    damping: tuple
    options: DesignOptions = field(default_factory=DesignOptions)
    floquet_bound: ResolutionBound | None = None
    human_limits: dict | None = None
    robust: dict | None = None
    choice: dict | None = None
    hints: dict | None = None
    switch_on: dict | None = None

    @property
    def epsilon(self) -> float:
        """Half-width of the Hurwitz interval on the ``zeta < 0`` side."""
        return self.scan.epsilon

    def to_dict(self) -> dict:
        """The design.json document (contract keys of docs/documents.md first, then additions)."""
        s, ev, fl, orb = self.spec, self.evaluation, self.floquet, self.orbit
        ratio, phase, err = self.damping
        interval = None if self.scan.interval is None else [float(v) for v in self.scan.interval]
        doc = {
            "name": s.name,
            "controller": "rio",
            "schema_version": RIODesignDocument.SCHEMA_VERSION,
            "params": {"g": self.g, "h": self.h, "mu": self.mu, "varpi": s.rio.varpi, "delta": s.rio.delta},
            "kappa": orb.kappa,
            "zeta": orb.zeta,
            "zeta_interval": interval,
            "floquet_max": fl.floquet_max,
            "forced_floquet_max": orb.forced_floquet_max,
            "conditions": dict(self.conditions),
            "verified": self.verified,
            # --- additions (never renamed contract keys) ---
            "failed": list(self.failed),
            "epsilon": self.epsilon,
            "floquet_tolerance": self.floquet_tol,
            **({} if self.floquet_bound is None else
               {"floquet_tolerance_method": self.floquet_bound.record("RK4 step doubling (levels: steps per period): ")}),
            "multipliers": [[float(z.real), float(z.imag)] for z in fl.multipliers],
            "forced_multipliers": [[float(z.real), float(z.imag)] for z in orb.forced_multipliers],
            "averaging_floquet_disagreement": fl.disagreement,
            "liouville": {"defect": fl.liouville_defect if fl.liouville_ok() is not None else None,
                          "floor": fl.liouville_floor, "checkable": fl.liouville_ok() is not None},
            "damping_compensation": {"amplitude_ratio": ratio, "phase": phase, "error": err,
                                     "what": "first harmonic of u_d against delta z_d' (Theorem 1); "
                                             "phase in rad, error = |ratio exp(j phase) - 1|"},
            "human_power": human_power(orb, self.g, s.plant.m, s.plant.d, s.plant.k),
            **({} if self.human_limits is None else {"human_limits": self.human_limits}),
            **({} if self.robust is None else {"robust_design": self.robust}),
            "condition_values": {"d_alpha": ev.d_alpha, "k_beta": ev.k_beta, "omega_n": ev.omega_n,
                                 "r": ev.r, "ratio_17": ev.ratio, "routh_zeta0": ev.routh_ok,
                                 "routh_first_column_zeta0": [float(v) for v in np.ravel(ev.routh0)]},
            "choices": self.choices,
            **({} if self.choice is None else {"choice": self.choice}),
            **({} if self.switch_on is None else {"switch_on": self.switch_on}),
            **({} if not self.hints else {"hints": self.hints}),
            "plant": {"m": s.plant.m, "d": s.plant.d, "k": s.plant.k},
            "target": {"amplitude": s.target.a, "omega": s.target.omega, "phase": float(s.target.phase[0])},
            "human": {"alpha": s.human.alpha, "beta": s.human.beta},
            "orbit": {"x0": [float(v) for v in orb.x0], "period": orb.period, "steps": orb.steps,
                      "residual": orb.residual},
            "tool": {"name": "cpgdesign", "version": cpgdesign_version()},
        }
        return json_safe(doc)

    def document(self) -> RIODesignDocument:
        """The design.json document object (checked against its schema)."""
        return RIODesignDocument.parse(self.to_dict(), "design.json")


def human_power(orbit: RIOOrbit, g: float, m: float, d: float, k: float) -> dict:
    """The human's mean power on the design orbit ``z = z_d``, with and without the RIO.

    On ``z = z_d`` the human's force is ``v_d = v_o - u_d`` (Sec. II-A), ``v_o = m z_d'' + d z_d'
    + k z_d`` (3).  Over a period ``mean(v_o z_d') = d a^2 omega^2 / 2`` (the inertial and spring
    terms do no net work) and ``mean(v_d z_d') = mean(v_o z_d') - mean(u_d z_d')``, the second
    from the orbit's ``u_d`` on its grid (the periodic trapezoidal rule).  Negative: the robot
    does net work on the person's hand (over-compensation, ``delta > d`` in Theorem 1's terms).

    Parameters
    ----------
    orbit : RIOOrbit
    g : float
        The RIO gain.
    m, d, k : float
        The plant (1).

    Returns
    -------
    dict
        ``mean_without``, ``mean_with``, ``ratio`` (``mean_with / mean_without``, None when the
        plant has no damping), ``over_compensation`` (bool) and ``what``.
    """
    zd_dot = orbit.a * orbit.omega * np.cos(orbit.omega * orbit.t[:-1])
    u_d = orbit.u_d(g)[:-1]
    without = 0.5 * d * (orbit.a * orbit.omega) ** 2
    with_rio = without - float(np.mean(u_d * zd_dot))
    return {"mean_without": float(without), "mean_with": float(with_rio),
            "ratio": float(with_rio / without) if without != 0 else None,
            "over_compensation": bool(with_rio < 0),
            "what": "mean over one period of the human's force times z_d' on z = z_d: without the RIO v_o, with "
                    "it v_o - u_d (W); over_compensation: the robot does net work on the person's hand"}


def _check_gain(spec: Spec, orbit: RIOOrbit, source: str, steps: int) -> None:
    """Refuse (naming ``[rio].h``) an orbit whose ``kappa`` is unresolved or whose ``g`` is beyond :data:`G_MAX_RATIO`."""
    h = f"h = {orbit.h:g} ({'given' if source == 'spec' else 'picked'})"
    if not orbit.kappa >= KAPPA_MIN:
        raise SpecError(f"{spec.source}: [rio].h: {h} saturates psi so deeply that kappa = {orbit.kappa:.3g} < "
                        f"{KAPPA_MIN:g}, which {steps} RK4 steps per period do not resolve; use a smaller |h| "
                        "(docs/spec.md, Numeric ranges)")
    g = orbit.gain(spec.rio.delta)
    scale = spec.rio.delta * spec.target.a * spec.target.omega
    if not (math.isfinite(g) and abs(g) <= G_MAX_RATIO * scale):
        raise SpecError(f"{spec.source}: [rio].h: {h} gives g = {g:.3g} of (11a), beyond {G_MAX_RATIO:g} delta a "
                        f"omega_d = {G_MAX_RATIO * scale:.3g}; use a larger |h| (docs/spec.md, Numeric ranges)")


def design_rio(spec: Spec, options: DesignOptions | None = None, *, limits: bool = True,
               progress=None) -> RIODesign:
    """Run the Theorem 2 design procedure on a 1-DOF spec (see the module notes).

    Parameters
    ----------
    spec : Spec
        Needs ``[plant]`` (1 DOF), ``[target]``, ``[human]`` and ``[rio]``; ``mu``
        and ``h`` are picked when absent.
    options : DesignOptions, optional
    limits : bool
        Compute ``human_limits`` (the person's gains the loop tolerates; off inside the robust
        design's search, which checks the whole set instead).
    progress : callable, optional
        Called with a short text per stage of the choice (:mod:`cpgdesign.design.rio.choose`) when the
        spec leaves ``delta`` or ``varpi`` out.

    Returns
    -------
    RIODesign
        Also when conditions fail (then ``verified`` is False).

    Raises
    ------
    SpecError
        A table is missing, the plant is not 1-DOF, the closed loop is too fast for the RK4
        steps (:func:`~cpgdesign.design.rio.sweep.check_rate`), or ``h`` leaves ``kappa``
        unresolved or ``g`` beyond :data:`G_MAX_RATIO` ``delta a omega_d``.
    NumericalError
        The orbit ``x_d`` of (10) cannot be computed.
    """
    options = options or DesignOptions()
    spec.require("plant", "target", "human", "rio", hint="rio design")
    spec.require_single_dof("rio design")
    from cpgdesign.design.rio.choose import DEFAULT_FLOQUET_MARGIN, choose_rio, needs_choice

    if needs_choice(spec):
        return choose_rio(spec, options, progress=progress).design
    margin = DEFAULT_FLOQUET_MARGIN if spec.rio.floquet_margin is None else float(spec.rio.floquet_margin)
    check_rate(spec, spec.rio.mu, options.steps, "rio design")
    ev = evaluate_conditions(spec)
    values = averaged_values(spec)
    scan = zeta_scan(values)
    if spec.rio.mu is not None:
        mu = spec.rio.mu
        if scan.interval is None:
            where = "no (1, 1 + epsilon) exists: (27) is not Hurwitz at zeta = 0"
        else:
            inside = 1 < mu < 1 + scan.epsilon
            where = f"{'inside' if inside else 'OUTSIDE'} (1, 1 + epsilon) = (1, {1 + scan.epsilon:.4g})"
        mu_choice = {"value": mu, "source": "spec", "why": f"given in the spec ({where})"}
    else:
        mu, why = pick_mu(scan.epsilon, options)
        mu_choice = {"value": mu, "source": "picked", "why": why}
    sweep = _h_sweep(spec, mu, options, spec.rio.h)
    t1 = _theorem1_on_sweep(sweep, spec, mu, options.steps)
    # The sweep's Floquet tolerance: the accuracy floor (the chosen point gets its own estimate below).
    h_tol = options.floquet_floor
    if spec.rio.h is not None:
        h = spec.rio.h
        stable = np.isfinite(sweep.floquet_max) & (sweep.floquet_max < 1 - margin - h_tol)
        admissible = stable & _inside(scan.interval, sweep.zeta)
        h_choice = HChoice(sweep, t1, admissible, h, "spec", "given in the spec")
    else:
        h, admissible, why = pick_h(sweep, t1, scan.interval, h_tol, options.h_digits, limit=1 - margin)
        h_choice = HChoice(sweep, t1, admissible, h, "picked", why)
    a, omega, varpi, delta = spec.target.a, spec.target.omega, spec.rio.varpi, spec.rio.delta
    try:
        orbit = rio_orbit(h, mu, varpi, a, omega, steps=options.steps)
    except NumericalError as exc:
        raise NumericalError(f"rio design: {exc}") from None
    _check_gain(spec, orbit, h_choice.source, options.steps)
    routh = bool(hurwitz_at(values, orbit.zeta))
    loop = (spec.plant.m, spec.plant.d, spec.plant.k, spec.human.alpha, spec.human.beta)
    fl = closed_loop_floquet(orbit, *loop, delta=delta, averaged_hurwitz=routh)
    bound = floquet_bound(orbit, fl, *loop, g=orbit.gain(delta), floor=options.floquet_floor)
    tol = bound.bound
    conditions = {"eq16": bool(ev.eq16), "eq17": bool(ev.eq17), "routh": routh,
                  "floquet": bool(fl.floquet_max < 1 - margin - tol)}
    failed = [c for c in CONDITIONS if not conditions[c]]
    choices = {"mu": mu_choice, "h": {"value": h, "source": h_choice.source, "why": h_choice.why},
               "floquet_condition": f"floquet_max + tol < 1 - floquet_margin, floquet_margin = {margin:g} "
                                    f"({'the spec' if spec.rio.floquet_margin is not None else 'the default'}), "
                                    f"tol = {tol:.3g} ({bound.regime}; {FLOQUET_RULE} {options.floquet_floor:g})",
               "floquet_margin": margin,
               "routh_condition": "(27) Hurwitz at the design's zeta = 1 - mu kappa (Routh on the derived polynomial)"}
    des = RIODesign(spec=spec, conditions=conditions, verified=not failed, failed=failed, g=orbit.gain(delta),
                    h=h, mu=mu, choices=choices, scan=scan, evaluation=ev, orbit=orbit, floquet=fl,
                    floquet_tol=tol, h_choice=h_choice, damping=theorem1_error(orbit, delta), options=options,
                    floquet_bound=bound)
    if failed:
        from cpgdesign.design.rio.hints import failure_hints

        des.hints = failure_hints(spec, ev, fl.floquet_max, tol, margin, options.steps)
    if limits and conditions["floquet"]:
        from cpgdesign.design.rio.robust import human_limits

        des.human_limits = human_limits(des.document())
    return des


# --------------------------------------------------------------------------- files


def _fmt_bool(flag: bool) -> str:
    return "holds" if flag else "**FAILS**"


def format_report(des: RIODesign) -> str:
    """report.md: the conditions with their values, what failed, the choices and why, Theorem 1."""
    s, ev, fl, orb = des.spec, des.evaluation, des.floquet, des.orbit
    v = ev.values
    ratio, phase, err = des.damping
    lines = [f"# RIO design `{s.name}`", ""]
    lines.append(f"**{'VERIFIED' if des.verified else 'NOT VERIFIED'}**"
                 + ("" if des.verified else f": failed {', '.join(des.failed)}"))
    lines += ["", "## Problem", "",
              f"- plant (1): m = {v['m']:g}, d = {v['d']:g}, k = {v['k']:g}",
              f"- target (2): z_d = {s.target.a:g} sin({s.target.omega:g} t)",
              f"- human (6): alpha = {v['alpha']:g}, beta = {v['beta']:g}",
              f"- RIO (7): delta = {v['delta']:g}, varpi = {v['varpi']:g}, mu = {des.mu:g}, h = {des.h:g}, "
              f"g = {des.g:.6g} (11a with the computed kappa)", "",
              "## Conditions", "", "| condition | value | verdict |", "|---|---|---|"]
    wn = "undefined" if ev.omega_n is None else f"{ev.omega_n:.6g}"
    ratio17 = "undefined" if ev.ratio is None else f"{ev.ratio:.6g}"
    lines.append(f"| eq16: d_alpha > 0, k_beta > 0 | d_alpha = {ev.d_alpha:.6g}, k_beta = {ev.k_beta:.6g} "
                 f"| {_fmt_bool(des.conditions['eq16'])} |")
    lines.append(f"| eq17: 0 < (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2) < r | ratio = {ratio17}, r = {ev.r:.6g}, "
                 f"omega_n = {wn} | {_fmt_bool(des.conditions['eq17'])} |")
    interval = (f"Hurwitz interval {_interval_text(des.scan)}" if des.scan.interval is not None else
                "no Hurwitz interval around zeta = 0 (not Hurwitz there: (16)/(17)); checked at this zeta alone")
    lines.append(f"| routh: (27) Hurwitz at the design's zeta | zeta = {orb.zeta:.6g}, {interval} "
                 f"| {_fmt_bool(des.conditions['routh'])} |")
    margin = des.choices.get("floquet_margin", 0.0)
    lines.append(f"| floquet: floquet_max + tol < 1 - floquet_margin | floquet_max = {fl.floquet_max:.10g}, "
                 f"tol = {des.floquet_tol:.3g}, floquet_margin = {margin:g} | {_fmt_bool(des.conditions['floquet'])} |")
    averaged = bool(des.conditions["routh"])
    floquet_stable = bool(fl.floquet_max < 1)
    lines += ["", f"Routh at zeta = 0: {'Hurwitz' if ev.routh_ok else 'NOT Hurwitz'} "
              f"(Theorem 2: equivalent to (16) and (17)).",
              f"Averaging (Routh at the design's zeta: {'Hurwitz' if averaged else 'not Hurwitz'}) and Floquet "
              f"(largest multiplier {fl.floquet_max:.4g}: {'stable' if floquet_stable else 'unstable'}) "
              + ("agree." if averaged == floquet_stable else "DISAGREE (the averaging is an approximation: "
                 "Floquet is the certificate).")
              + ("" if des.verified or not floquet_stable else
                 " The loop is Floquet-stable at these values, but the design is NOT verified: "
                 + ", ".join(des.failed) + " fails, and Theorem 2's conditions are what certify the design "
                 "(see What would pass)."), ""]
    if des.hints:
        lines += ["## What would pass", ""] + [f"- {c}: {h['what_would_pass']}" for c, h in des.hints.items()] + [""]
    if des.choice is not None:
        lines += _choice_report(des.choice, des.choices)
    lines += ["## Choices", "",
              *(f"- {k} = {des.choices[k]['value']:.6g} ({des.choices[k]['source']}): {des.choices[k]['why']}"
                + (f"; binding: {des.choices[k]['binding']}" if "binding" in des.choices[k] else "")
                for k in ("delta", "varpi") if k in des.choices),
              f"- mu = {des.mu:g} ({des.choices['mu']['source']}): {des.choices['mu']['why']}",
              f"- h = {des.h:g} ({des.choices['h']['source']}): {des.choices['h']['why']}",
              f"- Floquet condition: {des.choices['floquet_condition']}", "",
              "## Orbit and multipliers", "",
              f"- kappa = {orb.kappa:.8g}, zeta = 1 - mu kappa = {orb.zeta:.6g}, "
              + (f"epsilon = {des.epsilon:.6g}" if des.scan.interval is not None else
                 "epsilon: none ((27) is not Hurwitz at zeta = 0, so there is no interval around it)"),
              "- closed-loop multipliers (14): " + ", ".join(f"{abs(z):.6g}" for z in fl.multipliers)
              + " (moduli)",
              "- forced multipliers of x_d in (10) alone: " + ", ".join(f"{abs(z):.6g}" for z in orb.forced_multipliers)
              + (" (x_d alone is unstable; reported, not a verification condition)"
                 if orb.forced_floquet_max >= 1 else " (x_d alone is stable)"),
              _drift_line(orb.forced_floquet_max, 2 * math.pi / s.target.omega), "",
              "## Theorem 1: u_d against delta z_d'", "",
              f"First harmonic of the steady output u_d = 2 g psi(x_d) against delta z_d': amplitude ratio "
              f"{ratio:.6g}, phase {phase:+.4g} rad ({math.degrees(phase):+.3g} deg), relative error {err:.3g}.", ""]
    hl = des.human_limits
    if hl is not None:
        lines += ["## The person's gains this design tolerates", "",
                  f"With the plant and the other gain at the design's values, the loop stays Floquet-stable for "
                  f"alpha in [{hl['alpha'][0]:.6g}, {hl['alpha'][1]:.6g}] and beta in [{hl['beta'][0]:.6g}, "
                  f"{hl['beta'][1]:.6g}]" + (f" (search limit at: {hl['open_ends']})" if hl["open_ends"] else "")
                  + f". The largest rate feedback a person may use: alpha = {hl['alpha_max']:.6g} (the design "
                  f"assumes {v['alpha']:g}). `cpgdesign rio robust` checks a whole box of people.", ""]
    hp = human_power(orb, des.g, s.plant.m, s.plant.d, s.plant.k)
    lines += ["## The human's power on the design orbit", "",
              f"Mean power of the human's force along z = z_d: {hp['mean_without']:.6g} W without the RIO, "
              f"{hp['mean_with']:.6g} W with it"
              + ("" if hp["ratio"] is None else f" ({100 * hp['ratio']:.3g} % of it)") + ".", ""]
    if hp["over_compensation"]:
        lines += ["**Over-compensation**: the mean human power with the RIO is negative, so the robot does net "
                  "work on the person's hand (delta exceeds the damping the person feels). Lower delta.", ""]
    if des.robust is not None:
        lines += _robust_report(des.robust)
    return "\n".join(lines)


def _drift_line(forced: float, period: float) -> str:
    """report.md: what the forced multiplier means for the controller run outside the closed loop."""
    if not (forced > 0 and math.isfinite(forced)) or abs(math.log(forced)) < 1e-12:
        return "- the controller driven by z alone (before switch-on, on a bench): marginal"
    n = 1.0 / abs(math.log(forced))
    if forced > 1:
        return (f"- driven by z_d alone (before switch-on, on a bench) the RIO leaves x_d: a deviation grows e-fold "
                f"every {n:.3g} periods ({n * period:.3g} s) until the sigmoid saturates; its state stays inside the "
                "generated C's proven bound, and the firmware initialises it at switch-on")
    return (f"- driven by z_d alone (before switch-on, on a bench) the RIO converges to x_d: a deviation decays "
            f"e-fold every {n:.3g} periods ({n * period:.3g} s)")


def _choice_report(ch: dict, choices: dict) -> list:
    """report.md: how the toolkit chose delta and varpi (design.json ``choice``)."""
    out = ["## How delta and varpi were chosen", "",
           f"Chosen: delta = {ch['delta']:.6g}, varpi = {ch['varpi']:.6g} "
           f"({'forced-stable' if ch['forced_stable'] else 'forced-unstable'}); binding constraint: {ch['binding']}; "
           f"floquet_margin {ch['floquet_margin']:g}. Search {ch['timings']['search']:.1f} s, design "
           f"{ch['timings']['design']:.1f} s ({ch['timings']['tried']} candidate(s) designed). Trade-off: "
           "[choice.png](choice.png).", "", f"Method: {ch['method']}.", "",
           "| varpi | bound on delta | largest feasible delta | its floquet_max | forced-stable delta | what stops a larger delta |",
           "|---|---|---|---|---|---|"]

    def num(v, f=".4g"):
        return "-" if v is None else format(v, f)

    for c in ch["candidates"]:
        out.append(f"| {c['varpi']:.4g} | {num(c.get('delta_bound'))} ({c.get('bound', '-')}) | {num(c.get('delta'))} | "
                   f"{num(c.get('floquet_max'), '.3g')} | {num(c.get('delta_forced_stable'))} | {c['reason']} |")
    return out + [""]


def _robust_report(rd: dict) -> list:
    """report.md's section on the robust design (design.json ``robust_design``)."""
    st = rd["set"]
    parts = [f"{k} in [{a:g}, {b:g}]" for k, (a, b) in st["box"].items()]
    if st["subjects"]:
        parts.append(f"{len(st['subjects'])} listed subjects")
    lines = ["## Robust design over the [uncertainty] set", "",
             f"**{'CERTIFIED over the whole set' if rd['certified'] else 'NOT certified over the set'}**: "
             + "; ".join(parts) + ".", ""]
    ch = rd["chosen"]
    if ch is not None:
        lines.append(f"Chosen: delta = {ch['delta']:.6g}, varpi = {ch['varpi']:g}, mu = {ch['mu']:g}, h = {ch['h']:g} "
                     "(the largest delta that held).")
    else:
        lines.append("No candidate held over the set; the design shown is the least unstable candidate.")
    bc = rd["box_certificate"]
    if bc is not None:
        w = bc["worst"]
        lines.append(f"Box certificate: {'holds' if bc['certified'] else 'FAILS'}; worst floquet_max "
                     f"{w['floquet_max']} at " + ", ".join(f"{k} = {v:.6g}" for k, v in w["point"].items())
                     + f" ({bc['evaluated_points']} points); averaged Routh conditions "
                     + ("proved by interval arithmetic" if bc["routh"].get("proved") else "not proved") + ".")
    for sub in rd["subjects"]:
        fm = sub["floquet_max"]
        lines.append(f"- subject {sub['name']}: floquet_max {'not finite' if fm is None else format(fm, '.6g')} "
                     f"({'stable' if sub['stable'] else 'NOT stable'})")
    p = rd["power"]
    if p["min_ratio"] is not None:
        lines.append(f"Human power with / without the RIO, smallest over the set: {p['min_ratio']:.4g}"
                     + ("" if p["bound"] is None else f" (bound {p['bound']:g})")
                     + ("; OVER-COMPENSATION for some member" if p["over_compensation"] else "") + ".")
    lines += ["", f"Method: {rd['method']}", "", "| varpi | delta | stage | mu | h | worst floquet_max | "
              "power ratio | passed | reason |", "|---|---|---|---|---|---|---|---|---|"]

    def fmt(v, spec=".4g"):
        return "" if v is None else format(v, spec)

    for c in sorted(rd["candidates"], key=lambda c: (c["varpi"], c["delta"])):
        lines.append(f"| {c['varpi']:g} | {c['delta']:.5g} | {c['stage']} | {fmt(c['mu'], 'g')} | {fmt(c['h'], 'g')} | "
                     f"{fmt(c['worst_floquet_max'])} | {fmt(c['min_power_ratio'])} | "
                     f"{'yes' if c['passed'] else 'no'} | {c['reason']} |")
    lines += ["", "The trade-off (delta against the worst floquet_max over the set): `robust_design.png`."
              + (" The box certificate of the chosen design: `robust.json`, `robust.png`." if bc is not None else ""),
              ""]
    return lines


def _interval_text(scan: ZetaScan) -> str:
    if scan.interval is None:
        return "none"
    return f"({scan.interval[0]:.4g}, {scan.interval[1]:.4g})"


