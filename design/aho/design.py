"""The AHO design: Lemma 1 certificate, orbital Floquet multipliers and the gain sweep of a spec's [aho] design, as the design.json document (thesis ch. 3, Theorems 4-6).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.aho.lemma import (ORBIT_TOL, TRIVIAL_TOL, Lemma1Result, PeriodicSplit, a1_bound,
                                        entrainment_split, floquet_bound, lemma1, loop_floquet, oscillator_floquet,
                                        oscillator_split)
from cpgdesign.design.aho.basin import CRITERION, EntrainmentCheck, entrainment_check
from cpgdesign.design.aho.choose import AHOChoice, choose_aho, default_horizon, default_initial_state
from cpgdesign.design.documents.base import json_safe
from cpgdesign.design.analysis.floquet import FloquetResult, ResolutionBound
from cpgdesign.design.documents.design import AHODesignDocument
from cpgdesign.design.models.aho import ControllerModel, entrainment_target

__all__ = ["GainSweep", "gain_sweep", "AHODesign", "design_aho", "spec_plant_echo", "CERTIFICATE_SCOPE"]

#: What the certificate covers (design.json ``certificate_scope``).
CERTIFICATE_SCOPE = (
    "local: Lemma 1 (A1 stable, B Hurwitz) and the orbital Floquet multipliers certify the natural oscillation "
    "against small perturbations only (Theorems 4-6 hold for small enough gains); how far the loop entrains from is "
    "measured, not proved: the condition entrainment (entrainment mode) is the run from the default initial state, "
    "and aho simulate reports a basin estimate over a grid of initial estimates")


@dataclass
class GainSweep:
    """Orbital stability as the small gains are scaled together.

    Attributes
    ----------
    scales : ndarray
        Factors applied to the gains named in ``gains``.
    gains : tuple of str
    floquet_max : ndarray
        Largest nontrivial multiplier modulus at each scale.
    stable : ndarray of bool
    lost_at : float or None
        Smallest scale found with ``floquet_max >= 1`` (None if stable throughout the grid).
    """

    scales: np.ndarray
    gains: tuple
    floquet_max: np.ndarray
    stable: np.ndarray
    lost_at: float | None


def gain_sweep(controller: ControllerModel, M, D, K, scales=None, gains=None, refine: int = 12) -> GainSweep:
    """Scale ``gamma, eta, kappa`` (and ``zeta``) together and track orbital stability.

    Parameters
    ----------
    controller : ControllerModel
    M, D, K : array_like
    scales : array_like, optional
        Default: 25 points from 0.01 to 100, log spaced.
    gains : sequence of str, optional
        Default ``("gamma", "eta", "kappa")`` plus ``"zeta"`` when ``n > 1``.
    refine : int
        Bisection steps (log scale) locating the first loss of stability between grid
        points; ``lost_at`` is then the smallest unstable scale found.
    """
    scales = np.geomspace(0.01, 100, 25) if scales is None else np.asarray(scales, float)
    gains = tuple(gains or (("gamma", "eta", "kappa") + (("zeta",) if controller.n > 1 else ())))
    fmax = [_sweep_point(controller, M, D, K, gains, s) for s in scales]
    fmax = np.asarray(fmax)
    stable = fmax < 1
    lost = np.flatnonzero(~stable)
    lost_at = None
    if lost.size:
        lost_at = float(scales[lost[0]])
        if lost[0] > 0 and stable[lost[0] - 1]:  # bisect (in log scale) for the crossing
            lo, hi = float(scales[lost[0] - 1]), lost_at
            for _ in range(refine):
                mid = np.sqrt(lo * hi)
                if _sweep_point(controller, M, D, K, gains, mid) < 1:
                    lo = mid
                else:
                    hi = mid
            lost_at = hi
    return GainSweep(scales=scales, gains=gains, floquet_max=fmax, stable=stable, lost_at=lost_at)


def _sweep_point(controller, M, D, K, gains, s) -> float:
    c = controller.with_gains(**{g: controller.gains[g] * s for g in gains})
    try:
        return loop_floquet(c, M, D, K)[0].floquet_max
    except RuntimeError:  # integrator failure at extreme gains: count as unstable
        return np.inf


def _cplx(values) -> list:
    return [[float(np.real(v)), float(np.imag(v))] for v in np.atleast_1d(values)]


@dataclass
class AHODesign:
    """An AHO design and its certificate (what ``design.json`` holds).

    Attributes
    ----------
    name, mode : str
    params : dict
        The gains (``amplitude, mu, gamma, eta, kappa, zeta``) or, in oscillator mode,
        ``mu, gamma, eta, kappa`` and the input signal.
    split : PeriodicSplit
    lemma : Lemma1Result
    floquet : FloquetResult
        Exact multipliers of the nonlinear system along its periodic solution.
    periodicity_residual : float
        ``|X(T) - X(0)|`` integrating the nonlinear system from the claimed orbit.
    sweep : GainSweep or None
    controller : ControllerModel or None
        Entrainment mode: the controller (for code generation).
    target : EntrainmentTarget or None
    conditions : dict of bool
    plant : dict or None
        The spec's ``[plant]`` as given, ``{"M": [[..]], "D": [[..]], "K": [[..]]}`` (n x n
        nested lists, 1 x 1 for one DOF) plus ``"mode_shape"`` when the spec gives one;
        None when the spec has no ``[plant]`` (oscillator mode).  Unlike the 1-DOF RIO's
        ``plant: {m, d, k}`` the AHO uses the matrix names, since it is n-DOF capable.
    plant_schedule : list of dict
        The spec's ``[[plant_schedule]]``, ``[{"t": .., "M": .., "D": .., "K": ..}, ...]``
        (same matrix form; empty without a schedule).
    floquet_bound : ResolutionBound or None
        The bound on the CVODES error of ``floquet.floquet_max``
        (:func:`~cpgdesign.design.aho.lemma.floquet_bound`); the ``floquet`` condition is
        ``floquet_max + bound < 1``.
    a1_bound : ResolutionBound or None
        The bound on the CVODES error of the largest ``|A1 multiplier|``
        (:func:`~cpgdesign.design.aho.lemma.a1_bound`); ``a1_stable`` is ``max + bound < 1``.
    choice : AHOChoice or None
        How each gain (and, in entrainment mode, the default initial estimates and horizon)
        was chosen (:func:`~cpgdesign.design.aho.choose.choose_aho`).
    entrainment : EntrainmentCheck or None
        Entrainment mode: the run from the default initial state; its verdict is the
        ``entrainment`` condition (the certificate of Lemma 1 and the multipliers is local).
    """

    name: str
    mode: str
    params: dict
    split: PeriodicSplit
    lemma: Lemma1Result
    floquet: FloquetResult
    periodicity_residual: float
    sweep: GainSweep | None
    controller: ControllerModel | None
    target: object | None
    conditions: dict
    plant: dict | None = None
    plant_schedule: list = field(default_factory=list)
    floquet_bound: ResolutionBound | None = None
    a1_bound: ResolutionBound | None = None
    choice: AHOChoice | None = None
    entrainment: EntrainmentCheck | None = None

    @property
    def floquet_tol(self) -> float:
        """Tolerance of the Floquet condition (0 without a bound)."""
        return 0.0 if self.floquet_bound is None else self.floquet_bound.bound

    @property
    def a1_tol(self) -> float:
        """Tolerance of the ``a1_stable`` condition (0 without a bound)."""
        return 0.0 if self.a1_bound is None else self.a1_bound.bound

    @property
    def verified(self) -> bool:
        """All conditions hold."""
        return all(self.conditions.values())

    @property
    def failed(self) -> list[str]:
        """Names of the conditions that do not hold, in the order of ``conditions``."""
        return [k for k, ok in self.conditions.items() if not ok]

    def condition_values(self) -> dict:
        """Each condition's deciding value and what it must satisfy, as one line of text.

        Returns
        -------
        dict of str
            ``{condition: "value ... (requirement)"}`` for the keys of ``conditions``:
            ``orbit`` (the orbit residual and the periodicity residual against their
            tolerances), ``a1_stable`` (largest ``|A1 multiplier|`` plus its error bound against 1),
            ``b_hurwitz`` (largest real part of an eigenvalue of ``B`` against 0),
            ``floquet`` (``floquet_max`` plus its error bound against 1) and ``trivial_multiplier``
            (its distance from 1 against the tolerance).
        """
        sp, lm, fl = self.split, self.lemma, self.floquet
        a1 = float(np.abs(lm.A1_multipliers).max()) if np.size(lm.A1_multipliers) else 0.0
        b = float(np.real(lm.B_eigenvalues).max()) if np.size(lm.B_eigenvalues) else float("-inf")
        values = {
            "orbit": f"orbit residual {sp.orbit_residual:.3g} (must be < {ORBIT_TOL:g}), periodicity residual "
                     f"{self.periodicity_residual:.3g} (must be < {1e3 * ORBIT_TOL:g})",
            "a1_stable": f"max |A1 multiplier| = {a1:.6g}, tol = {self.a1_tol:.3g} (max + tol must be < 1)",
            "b_hurwitz": f"max Re eig(B) = {b:.6g} (must be < 0)",
            "floquet": f"floquet_max = {fl.floquet_max:.6g}, tol = {self.floquet_tol:.3g} (floquet_max + tol "
                       "must be < 1)",
        }
        if self.entrainment is not None:
            en = self.entrainment
            err = "n/a" if en.errors is None else f"{en.errors['max']:.3g}"
            values["entrainment"] = (f"from the default initial state over {en.t_end:.4g} s: {en.outcome}, largest "
                                     f"relative error {err} (must be <= {CRITERION:g})"
                                     + ("" if en.entrained else f"; {en.reason}"))
        if fl.trivial_defect is not None:
            values["trivial_multiplier"] = (f"|trivial multiplier - 1| = {fl.trivial_defect:.3g} "
                                            f"(must be < {TRIVIAL_TOL:g})")
        return {k: values.get(k, "") for k in self.conditions}

    def to_dict(self) -> dict:
        """JSON-ready ``design.json`` content (complex numbers as ``[re, im]``)."""
        fl, lm, sp = self.floquet, self.lemma, self.split
        doc = {
            "name": self.name,
            "controller": "aho",
            "schema_version": AHODesignDocument.SCHEMA_VERSION,
            "mode": self.mode,
            "params": self.params,
            "averaged_matrix": lm.B.tolist(),
            "averaged_eigenvalues": _cplx(lm.B_eigenvalues),
            "floquet_multipliers": _cplx(fl.multipliers),
            "floquet_max": fl.floquet_max,
            **({} if self.floquet_bound is None else
               {"floquet_tolerance": self.floquet_bound.bound,
                "floquet_tolerance_method": self.floquet_bound.record("CVODES tolerance / 10 per level: ")}),
            "trivial_multiplier_defect": fl.trivial_defect,
            "lemma1": {
                "fast_states": list(sp.fast_names),
                "slow_states": list(sp.slow_names),
                "small_gains": list(sp.small_gains),
                "period": sp.period,
                "L0": lm.L0.tolist(),
                "A1_multipliers": _cplx(lm.A1_multipliers),
                "B_hurwitz": lm.B_hurwitz,
                "A1_stable": lm.A1_stable,
                **({} if self.a1_bound is None else
                   {"A1_tolerance": self.a1_bound.bound, "A1_tolerance_regime": self.a1_bound.regime}),
                "reduction_defect": sp.reduction_defect,
                "orbit_residual": sp.orbit_residual,
            },
            "periodicity_residual": self.periodicity_residual,
            "liouville_defect": fl.liouville_defect,
            "conditions": self.conditions,
            "verified": self.verified,
            "certificate_scope": CERTIFICATE_SCOPE,
        }
        if self.choice is not None:
            doc["choices"] = self.choice.choices
            if self.choice.scales is not None:
                doc["choice_scales"] = {**self.choice.scales.to_dict(), "rates": self.choice.rates}
        if self.entrainment is not None:
            doc["entrainment"] = self.entrainment.to_dict()
        if self.sweep is not None:
            doc["gain_sweep"] = {
                "gains": list(self.sweep.gains),
                "scales": self.sweep.scales.tolist(),
                "floquet_max": [float(v) if np.isfinite(v) else None for v in self.sweep.floquet_max],
                "lost_at": self.sweep.lost_at,
            }
        if self.controller is not None:
            c, tg = self.controller, self.target
            doc["n"] = c.n
            doc["modal"] = {
                "t_in": c.t_in.tolist(),
                "t_out": c.t_out.tolist(),
                "omega": tg.omega,
                "d": tg.d,
                "delta": tg.delta.tolist(),
                "mode_shape": tg.q_shape.tolist(),
            }
            doc["state_names"] = list(c.state_names)
        if self.plant is not None:
            doc["plant"] = self.plant
        doc["plant_schedule"] = self.plant_schedule
        return doc

    def document(self) -> AHODesignDocument:
        """The design.json document object (checked against its schema)."""
        return AHODesignDocument.parse(json_safe(self.to_dict()), "design.json")


def design_aho(spec, sweep: bool = True) -> AHODesign:
    """Lemma 1 certificate and Floquet multipliers for the spec's ``[aho]`` design.

    Parameters
    ----------
    spec : Spec
    sweep : bool
        Also run :func:`gain_sweep` (entrainment mode).
    """
    from cpgdesign.design.aho.simulate import controller_from_spec, oscillator_from_spec, _spec_plant_entrainment

    spec.require("aho")
    choice = choose_aho(spec)
    entrainment = None
    if spec.aho.mode == "oscillator":
        model, sig = oscillator_from_spec(spec)
        g = model.gains
        split = oscillator_split(g["mu"], g["gamma"], g["eta"], g["kappa"], sig.amplitude, sig.omega, sig.phase)
        fl, resid = oscillator_floquet(g["mu"], g["gamma"], g["eta"], g["kappa"], sig.amplitude, sig.omega, sig.phase)
        bound = floquet_bound(lambda tol: oscillator_floquet(g["mu"], g["gamma"], g["eta"], g["kappa"], sig.amplitude,
                                                             sig.omega, sig.phase, tol=tol)[0], fl)
        params = {**g, "input": {"amplitude": sig.amplitude, "omega": sig.omega, "phase": sig.phase}}
        controller = target = sw = None
    else:
        controller = controller_from_spec(spec, choice)
        M, D, K = _spec_plant_entrainment(spec)
        split = entrainment_split(controller, M, D, K)
        fl, resid = loop_floquet(controller, M, D, K)
        bound = floquet_bound(lambda tol: loop_floquet(controller, M, D, K, tol=tol)[0], fl)
        target = entrainment_target(controller, M, D, K)
        params = dict(controller.gains)
        sw = gain_sweep(controller, M, D, K) if sweep else None
        entrainment = entrainment_check(controller, M, D, K, default_initial_state(choice.scales),
                                        default_horizon(choice))
    lm = lemma1(split)
    a1 = a1_bound(split, lm)
    conditions = {
        "orbit": bool(split.orbit_residual < ORBIT_TOL and resid < 1e3 * ORBIT_TOL),
        "a1_stable": bool(lm.A1_stable and a1.value + a1.bound < 1),
        "b_hurwitz": lm.B_hurwitz,
        "floquet": bool(fl.floquet_max + bound.bound < 1),
    }
    if split.autonomous:
        conditions["trivial_multiplier"] = bool(fl.trivial_defect < TRIVIAL_TOL)
    if entrainment is not None:
        conditions["entrainment"] = entrainment.entrained
    plant, schedule = spec_plant_echo(spec)
    return AHODesign(name=spec.name, mode=spec.aho.mode, params=params, split=split, lemma=lm, floquet=fl,
                     periodicity_residual=resid, sweep=sw, controller=controller, target=target,
                     conditions=conditions, plant=plant, plant_schedule=schedule, floquet_bound=bound,
                     a1_bound=a1, choice=choice, entrainment=entrainment)



def _mat(a) -> list:
    return np.atleast_2d(np.asarray(a, dtype=float)).tolist()


def spec_plant_echo(spec) -> tuple[dict | None, list]:
    """The spec's ``[plant]`` and ``[[plant_schedule]]`` as ``design.json`` records them.

    Returns
    -------
    dict or None
        ``{"M", "D", "K"}`` (n x n nested lists) and ``"mode_shape"`` if the spec gives it;
        None without a ``[plant]``.
    list of dict
        ``{"t", "M", "D", "K"}`` per schedule entry, in the spec's order.
    """
    plant = None
    if spec.plant is not None:
        p = spec.plant
        plant = {"M": _mat(p.M), "D": _mat(p.D), "K": _mat(p.K)}
        if p.mode_shape is not None:
            plant["mode_shape"] = [float(v) for v in np.ravel(p.mode_shape)]
    schedule = [{"t": float(e.t), "M": _mat(e.M), "D": _mat(e.D), "K": _mat(e.K)} for e in spec.plant_schedule]
    return plant, schedule
