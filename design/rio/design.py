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

The rules for the values the spec leaves open (``mu``, ``h``) and :class:`DesignOptions` are in
:mod:`cpgdesign.design.rio.rules`, the ``report.md`` text (:func:`format_report`) is in
:mod:`cpgdesign.design.rio.report`; their public names are importable from here as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.analysis.conditions import evaluate_conditions
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.analysis.floquet import (FloquetResult, ResolutionBound, closed_loop_floquet,
                                               closed_loop_floquet_bound)
from cpgdesign.design.analysis.orbit import RIOOrbit, rio_orbit
from cpgdesign.design.documents.base import cpgdesign_version, json_safe
from cpgdesign.design.documents.design import RIODesignDocument
from cpgdesign.design.rio.report import format_report
from cpgdesign.design.rio.rules import (FORCED_H_COST, DesignOptions, HChoice, _h_choice, _mu_choice, h_candidates,
                                        pick_h, pick_mu, theorem1_error)
from cpgdesign.design.rio.sweep import KAPPA_MIN, check_rate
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
    "FORCED_H_COST",
]

#: Largest ``|g|`` of (11a) accepted, relative to the force scale ``delta a omega_d`` of
#: ``delta z_d'`` (Theorem 1: ``u_d = 2 g psi(x_d) ~ delta z_d'``, so ``g / (delta a omega_d)`` is
#: about ``1 / (2 x)`` for a RIO input amplitude ``x`` in the linear range of ``psi``).  With the
#: spec ranges of ``|h| a`` and ``varpi / omega_d`` the ratio stays below ~3e10; beyond, ``h`` is so
#: small that the generated C would multiply a vanishing ``h z`` by a huge ``g``.
G_MAX_RATIO = 1e11

#: The verification conditions of design.json, in the order they are reported.
CONDITIONS = ("eq16", "eq17", "routh", "floquet")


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
    sampled_tracking: dict | None = None
    table_2_1: dict | None = None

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
            **({} if self.sampled_tracking is None else {"sampled_tracking": self.sampled_tracking}),
            **({} if self.table_2_1 is None else {"table_2_1": self.table_2_1}),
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
    mu, mu_choice = _mu_choice(spec, scan, options)
    h_choice = _h_choice(spec, scan, mu, margin, options)
    h, delta = h_choice.h, spec.rio.delta
    orbit = _design_orbit(spec, h, mu, options.steps)
    _check_gain(spec, orbit, h_choice.source, options.steps)
    routh, fl, bound = _certificate(spec, orbit, values, options.floquet_floor)
    tol = bound.bound
    conditions = {"eq16": bool(ev.eq16), "eq17": bool(ev.eq17), "routh": routh,
                  "floquet": bool(fl.floquet_max < 1 - margin - tol)}
    failed = [c for c in CONDITIONS if not conditions[c]]
    choices = _choices(spec, mu_choice, h_choice, margin, bound, options.floquet_floor)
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


def _design_orbit(spec: Spec, h: float, mu: float, steps: int) -> RIOOrbit:
    """The orbit ``x_d`` of (10) at the chosen ``(mu, h)`` (a failure named as the design's)."""
    try:
        return rio_orbit(h, mu, spec.rio.varpi, spec.target.a, spec.target.omega, steps=steps)
    except NumericalError as exc:
        raise NumericalError(f"rio design: {exc}") from None


def _certificate(spec: Spec, orbit: RIOOrbit, values, floor: float) -> tuple[bool, FloquetResult, ResolutionBound]:
    """Routh of (27) at the orbit's ``zeta``, the closed-loop multipliers of (14) and their error bound."""
    routh = bool(hurwitz_at(values, orbit.zeta))
    loop = (spec.plant.m, spec.plant.d, spec.plant.k, spec.human.alpha, spec.human.beta)
    fl = closed_loop_floquet(orbit, *loop, delta=spec.rio.delta, averaged_hurwitz=routh)
    bound = floquet_bound(orbit, fl, *loop, g=orbit.gain(spec.rio.delta), floor=floor)
    return routh, fl, bound


def _choices(spec: Spec, mu_choice: dict, h_choice: HChoice, margin: float, bound: ResolutionBound,
             floor: float) -> dict:
    """design.json ``choices``: ``mu``, ``h``, and the Floquet and Routh conditions as applied."""
    return {"mu": mu_choice, "h": {"value": h_choice.h, "source": h_choice.source, "why": h_choice.why},
            "floquet_condition": f"floquet_max + tol < 1 - floquet_margin, floquet_margin = {margin:g} "
                                 f"({'the spec' if spec.rio.floquet_margin is not None else 'the default'}), "
                                 f"tol = {bound.bound:.3g} ({bound.regime}; {FLOQUET_RULE} {floor:g})",
            "floquet_margin": margin,
            "routh_condition": "(27) Hurwitz at the design's zeta = 1 - mu kappa (Routh on the derived polynomial)"}
