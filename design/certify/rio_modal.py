"""Re-certification of a modal n-DOF RIO design (``controller = "rio_modal"``, Theorem 3): :func:`certify`.

The checks of the 1-DOF RIO (:func:`.rio.rio_point`) per mode on the modal plant
``m = 1, d = rho omega_i^2, k = omega_i^2`` with the open-loop human, the modal basis
``E' M E = I``, and the full ``6n``-state loop: its periodic solution, its multipliers, their
match with the modes' and the power balance (:mod:`cpgdesign.design.rio.modal.orbit`,
``modal_floquet``, ``modal_power``).
"""

from __future__ import annotations

import numpy as np

from cpgdesign.design.documents.precision import BOUND_RTOL
from cpgdesign.design.errors import NumericalError

from .base import Certificate, Recorder, claim, default_steps
from .rio import rio_point

__all__ = ["certify", "MODAL_BASIS_TOL"]

#: Largest ``|E' M E - I|`` accepted for a modal basis.
MODAL_BASIS_TOL = 1e-9


def certify(doc, label: str) -> Certificate:
    """The certificate of a modal n-DOF RIO design (module notes)."""
    from cpgdesign.design.rio.design import CONDITIONS

    rec = Recorder()
    n, p = doc.n, doc.params
    E, M = np.asarray(doc.E, float), np.asarray(doc.M, float)
    w = np.asarray(doc.omega_n, float)
    with rec.timed("modal_basis"):
        defect = float(np.max(np.abs(E.T @ M @ E - np.eye(n))))
    rec.condition("modal_basis", defect <= MODAL_BASIS_TOL, True,
                  f"|E' M E - I| = {defect:.3g} (tolerance {MODAL_BASIS_TOL:g})")
    mt = doc.modal_target
    points = []
    for i in range(n):
        sub = Recorder(prefix=f"mode {i + 1}: ")
        recorded = {"conditions": {c: doc.mode_conditions.get(c, [None] * n)[i] for c in CONDITIONS},
                    "kappa": doc.kappa[i], "zeta": doc.zeta[i], "zeta_interval": doc.zeta_interval[i],
                    "floquet_max": doc.floquet_max[i], "forced_floquet_max": doc.forced_floquet_max[i],
                    "floquet_tolerance": doc.floquet_tolerance[i],
                    "floquet_tolerance_method": (doc.floquet_tolerance_method[i]
                                                 if doc.floquet_tolerance_method is not None
                                                 and i < len(doc.floquet_tolerance_method) else None)}
        d_i, k_i = float(doc.rho) * w[i] ** 2, w[i] ** 2
        a_i = float(mt.amplitude[i]) if mt.excited[i] else 0.0
        pt = rio_point(sub, m=1.0, d=d_i, k=k_i, alpha=0.0, beta=0.0, a=a_i, omega=float(doc.omega_d),
                       delta=p.delta[i], varpi=p.varpi[i], mu=p.mu[i], h=p.h[i], g=p.g[i],
                       steps=default_steps(), recorded=recorded)
        points.append(pt)
        rec.checks.extend(sub.checks)
        rec.timings.update(sub.timings)
        rec.conditions.update({f"{c} (mode {i + 1})": v for c, v in sub.conditions.items()})
    if all(pt["orbit"] is not None for pt in points):
        _full_loop(rec, doc, points)
    else:
        for key in ("full_floquet", "multipliers_match", "power"):
            rec.condition(key, False, doc.conditions.get(key), "a mode has no orbit")
    claim(rec, doc, [c for c, v in rec.conditions.items() if not v])
    return Certificate("rio_modal", label, dict(rec.conditions), tuple(rec.checks), rec.timings)


def _full_loop(rec: Recorder, doc, points: list) -> None:
    """The full 6n-state loop of the document's E, M and gains: orbit, multipliers, their match, power."""
    from cpgdesign.design.models.modal import ModalPlant
    from cpgdesign.design.rio.modal.procedure import RIOMultiDesign
    from cpgdesign.design.rio.modal.floquet import full_floquet, match_multipliers
    from cpgdesign.design.rio.modal.modes import ModalTarget, ModeDesign
    from cpgdesign.design.rio.modal.orbit import multi_orbit
    from cpgdesign.design.rio.modal.power import power_check

    p, mt = doc.params, doc.modal_target
    E, M = np.asarray(doc.E, float), np.asarray(doc.M, float)
    w = np.asarray(doc.omega_n, float)
    t_out = M @ E
    K = t_out @ np.diag(w**2) @ t_out.T  # E' K E = diag(omega^2) with E^-1 = E' M
    rho = float(doc.rho)
    modal = ModalPlant(M=M, K=K, E=E, omega=w, D=rho * K, rho=rho, rayleigh_residual=0.0)
    target = ModalTarget(amplitude=np.asarray(mt.amplitude, float), phase=np.asarray(mt.phase, float),
                         omega=float(doc.omega_d), excited=np.asarray(mt.excited, bool))
    xi = E @ (target.amplitude * np.exp(1j * target.phase))  # physical phasors z_d = E z_m
    modes = []
    for i, pt in enumerate(points):
        d_i, k_i = rho * w[i] ** 2, w[i] ** 2
        modes.append(ModeDesign(
            index=i + 1, omega_n=float(w[i]), d=d_i, k=k_i, a=float(target.amplitude[i]),
            phase=float(target.phase[i]), excited=bool(target.excited[i]), delta=float(p.delta[i]),
            varpi=float(p.varpi[i]), mu=float(p.mu[i]), h=float(p.h[i]), g=float(p.g[i]), mu_picked=False,
            h_picked=False, ratio=float("nan"), r=float("nan"), epsilon=float(pt["scan"].epsilon),
            zeta_interval=pt["scan"].interval, orbit=pt["orbit"], floquet=pt["floquet"],
            floquet_tol=float(pt["tol"]), conditions={}, scan=pt["scan"]))
    des = RIOMultiDesign(name=doc.name, modal=modal, target=target, target_amplitude=np.abs(xi),
                         target_phase=np.angle(xi), modes=modes, steps=default_steps())
    with rec.timed("full_loop"):
        try:
            orbit = multi_orbit(des)
            full = full_floquet(des, orbit)
        except NumericalError as exc:
            why = str(exc).splitlines()[0]
            for key in ("full_floquet", "multipliers_match", "power"):
                rec.condition(key, False, doc.conditions.get(key), f"no periodic solution of the full loop: {why}")
            return
        defect = match_multipliers(full.multipliers, [pt["floquet"].multipliers for pt in points])
        power = power_check(des, orbit)
    full_tol = float(defect + max(float(pt["tol"]) for pt in points))
    rec.condition("full_floquet", full.floquet_max + full_tol < 1, doc.conditions.get("full_floquet"),
                  f"full-loop floquet_max = {full.floquet_max:.10g} plus its error bound tol = {full_tol:.3g} "
                  "(multiplier defect + the largest per-mode tolerance) against 1")
    rec.value("closed_loop_floquet_max", doc.closed_loop_floquet_max, full.floquet_max)
    if doc.closed_loop_floquet_tolerance is not None:
        rec.value("closed_loop_floquet_tolerance", doc.closed_loop_floquet_tolerance, full_tol, rtol=BOUND_RTOL)
    rec.condition("multipliers_match", defect <= RIOMultiDesign.MULTIPLIER_TOL, doc.conditions.get("multipliers_match"),
                  f"full-loop multipliers vs the modes' differ by {defect:.3g} "
                  f"(tolerance {RIOMultiDesign.MULTIPLIER_TOL:g})")
    rec.condition("power", power.inequality_holds and power.mean_rio > 0, doc.conditions.get("power"),
                  f"mean RIO power {power.mean_rio:.6g}")
