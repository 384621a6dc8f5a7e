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

This module holds the design result and its ``design.json`` (:class:`RIOMultiDesign`,
:func:`design_multi`) and the command (:func:`cpgdesign.cli.commands.rio.run_design_multi`).  The pieces live in

* :mod:`cpgdesign.design.models.modal`: the modal basis shared with the AHO and the
  Rayleigh check (:func:`modal_decomposition`, :class:`ModalPlant`);
* :mod:`cpgdesign.design.models.rio_modal`: the multiplexed controller and the full
  closed loop as named CasADi Functions (:func:`rio_multi_function`,
  :func:`closed_loop_multi_function`);
* :mod:`cpgdesign.design.rio.modal.modes`: the modal targets and the per-mode designs
  (:func:`modal_targets`, :func:`mode_parameters`, :func:`design_mode`);
* :mod:`cpgdesign.design.rio.modal.orbit`: the periodic solution of the full loop and its
  simulation (:func:`multi_orbit`, :func:`simulate_multi`);
* :mod:`cpgdesign.design.rio.modal.floquet`: the multipliers of the full loop's
  linearization (:func:`full_floquet`, :func:`match_multipliers`);
* :mod:`cpgdesign.design.rio.modal.power`: the power balance after Theorem 3
  (:func:`power_check`);
* :mod:`cpgdesign.design.figures.modal`: the plots.

All their public names are importable from here as well.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from cpgdesign.design.analysis.floquet import FloquetResult
from cpgdesign.design.analysis.orbit import DEFAULT_STEPS
from cpgdesign.design.documents.base import json_safe
from cpgdesign.design.documents.design import RIOModalDesignDocument
from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.modal import RAYLEIGH_RTOL, ModalPlant, modal_decomposition
from cpgdesign.design.models.rio_modal import closed_loop_multi_function, rio_multi_function
from cpgdesign.design.rio.design import DesignOptions
from cpgdesign.design.rio.modal.floquet import full_floquet, match_multipliers
from cpgdesign.design.rio.modal.modes import (EXCITATION_RTOL, MODE_PARAMS, ModalTarget, ModeDesign, design_mode,
                                              fit_switch_on,
                                              modal_targets, mode_arrays, mode_parameters)
from cpgdesign.design.rio.modal.orbit import MultiOrbit, Simulation, multi_orbit, simulate_multi
from cpgdesign.design.rio.modal.power import PowerCheck, power_check

__all__ = [
    "MODE_PARAMS",
    "RAYLEIGH_RTOL",
    "EXCITATION_RTOL",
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
]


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
    def full_tolerance(self) -> float:
        """Bound on the error of the full loop's ``floquet_max``: ``multiplier_defect + max`` of the modes' tolerances.

        In modal coordinates the full linearization is block diagonal and RK4 commutes with the
        change of coordinates, so the exact full-loop multipliers are the union of the exact
        per-mode ones: the full ``floquet_max`` is within ``multiplier_defect`` of the largest
        per-mode one, which is within that mode's tolerance (the 1-DOF rule) of its limit.
        """
        tols = [m.floquet_tol for m in self.modes]
        return float(self.multiplier_defect + max(tols)) if tols else float("inf")

    @property
    def conditions(self) -> dict:
        """Overall conditions: the per-mode ones for all modes, the full-loop Floquet check and the power check."""
        c = {k: all(v) for k, v in self.mode_conditions().items()}
        c["full_floquet"] = bool(self.full is not None and self.full.floquet_max + self.full_tolerance < 1)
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
        par = mode_arrays(self.modes)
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
            **({} if any(m.floquet_bound is None for m in self.modes) else
               {"floquet_tolerance_method": [m.floquet_bound.record("RK4 step doubling (levels: steps per period): ")
                                             for m in self.modes]}),
            "forced_floquet_max": fl(m.orbit.forced_floquet_max for m in self.modes),
            "closed_loop_floquet_max": None if self.full is None else float(self.full.floquet_max),
            "closed_loop_floquet_tolerance": None if self.full is None else self.full_tolerance,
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
            **({} if all(m.choice is None for m in self.modes) else {"choices": [m.choice for m in self.modes]}),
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
    modes = fit_switch_on(modes, mp.E, np.broadcast_to(spec.target.amplitude, (mp.n,)), tgt.omega, options)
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


