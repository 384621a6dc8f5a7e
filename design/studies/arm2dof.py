"""``cpgdesign study thesis_arm2dof``: two RIO units on the thesis's nonlinear two-link arm (sec. 6.5).

The thesis reports (sec. 6.5) that two RIO units, each designed for its own joint, make the
virtual two-link arm shake, that the shaking disappears when either unit is switched off, and
blames the nonlinear coupling of the joints.  This study puts the question to the toolkit on the
model of :mod:`cpgdesign.design.studies.arm2dof_model` with the spec ``thesis_arm2dof.toml``
(:mod:`cpgdesign.design.studies.arm2dof_design` has the pieces):

``per_joint``
    the thesis's route, both units on, each alone, none (the person alone), with the
    multipliers of the nonlinear orbit and the kind of the largest;
``coupled``
    the best point of a search over per-unit ``(delta_i, varpi_i)`` (one 1-DOF design per
    joint and grid point, the loop evaluated on the nonlinear orbit; best = largest effort
    reduction with ``floquet_max < 1 - margin``), and the modal RIO of Theorem 3 on the
    averaged linearization (``coupled.modal``);
``mu_sweep``
    the per-joint design and the person alone for every ``mu`` of Table 5.4;
``pattern_scan``
    the thesis's observation looked for directly: per-joint units over a grid of
    ``(varpi, delta_fraction)`` (:data:`PATTERN`; the paper's varpi = 10 included, where the 1-DOF
    condition (17) fails), each point with both units, each alone and the verdict
    ``thesis_pattern`` (both unstable while each alone is stable);
``long_run``
    per design, the growth of a perturbation of the orbit over many periods of a CVODES
    simulation against the Floquet verdict (``|lambda_max|^k``);
``cosim``
    added by :func:`cpgdesign.verification.studies.arm2dof.run_cosims` (the command runs it after the
    study): per design, the generated C in closed loop with the arm and the person.

A design is ``verified`` when its nonlinear orbit converged, ``floquet_max < 1 - margin``, the
multipliers recomputed at a 100 times tighter integration tolerance agree to 1e-6, the long
run decays with the rate the largest multiplier predicts (within 5 % per period, + 0.02) and, when
the co-simulation ran, the generated C's loop decays at the predicted rate
(:func:`cpgdesign.verification.studies.arm2dof.run_cosims` updates ``verified``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.errors import NumericalError
from cpgdesign.design.studies.arm2dof_design import (ArmSetup, UnitSet, _design_1dof, forced_unit_orbits, load_setup,
                                                 loop_orbit, modal_units, per_joint_units, simulate)

__all__ = ["Arm2DofStudy", "thesis_arm2dof", "long_run", "search_coupled", "QUICK"]

#: The reduced setting of ``--quick`` (tests): grids and run lengths.
QUICK = {"delta_fraction": [0.9], "varpi": [0.5], "mu_sweep": [], "periods": 4, "pattern": ([], []),
         "cosim_periods": 5, "kick_period": 2}

#: The thesis-pattern scan: per-joint units for these ``varpi`` and ``delta_fraction`` (each unit
#: designed for its own joint, verified by the 1-DOF theory or not), both on and each alone.
PATTERN = ([0.5, 1.0, 2.0, 5.0, 10.0], [0.3, 0.6, 0.9])

#: Co-simulation length (periods) and the period at whose start the joints are kicked.
COSIM_PERIODS, KICK_PERIOD = 12, 4


@dataclass
class Arm2DofStudy:
    """Everything ``arm2dof.json`` and the figures show."""

    setup: ArmSetup
    per_joint: UnitSet
    coupled: UnitSet | None
    modal: UnitSet | None
    results: dict
    search: list
    mu_sweep: list
    long_runs: dict
    record: dict = field(default_factory=dict)
    quick: bool = False
    cosims: dict = field(default_factory=dict)


def long_run(setup: ArmSetup, res, periods: int = 20, eps: float = 1e-4, samples_per_period: int = 50) -> dict:
    """Growth of a perturbation of the orbit over ``periods`` periods against ``|lambda_max|^k``.

    The perturbation is the leading eigenvector of the monodromy (real plus imaginary part, scaled
    to ``eps``); the stroboscopic deviation from the unperturbed CVODES run shrinks or grows like
    ``|lambda_max|^k`` (up to the phase of a complex pair), fitted on the log over the periods whose
    deviation lies between ``1e-4 eps`` (integration error) and ``1e3 eps`` (nonlinear).

    Returns
    -------
    dict
        ``rate_per_period`` (fitted), ``floquet_max``, ``agree`` (within 5 %), ``deviation``
        (per period) and the sampled run (``t``, ``x``) for the figures.
    """
    orb = res.orbit
    w, V = np.linalg.eig(orb.monodromy)
    act = np.abs(res.multipliers).max()
    k = int(np.argmin(np.abs(np.abs(w) - act)))
    v = np.real(V[:, k]) + np.imag(V[:, k])
    v = eps * v / np.linalg.norm(v)
    n = periods * samples_per_period
    _, x_ref = simulate(res.ode, orb.x[0], res.params, periods * setup.period, n)
    t, x = simulate(res.ode, orb.x[0] + v, res.params, periods * setup.period, n)
    # against the unperturbed run of the same integrator (its own error cancels); the fit uses the
    # periods after the first whose deviation is above 1e-4 eps (above the integration error)
    dev = np.linalg.norm(x[::samples_per_period] - x_ref[::samples_per_period], axis=1)
    ks = np.arange(1, periods + 1)
    ok = np.isfinite(dev[ks]) & (dev[ks] > 1e-4 * eps) & (dev[ks] < 1e3 * eps)
    if ok.sum() >= 2:
        rate = float(np.exp(np.polyfit(ks[ok], np.log(dev[ks][ok]), 1)[0]))
    else:
        rate = float("nan")
    agree = bool(np.isfinite(rate) and abs(rate - act) <= 0.05 * max(act, 1e-12) + 0.02)
    return {"periods": periods, "eps": eps, "rate_per_period": rate, "floquet_max": float(act), "agree": agree,
            "deviation": dev.tolist(), "t": t, "x": x}


def _verified(setup: ArmSetup, us: UnitSet, res, margin: float, lr: dict) -> tuple[bool, dict]:
    """The design's verdict (module notes) and its checks."""
    tight = loop_orbit(setup, us, res.on, steps=len(res.orbit.t) - 1, tol=1e-12, unit_orbits=res.unit_orbits)
    change = float(np.abs(np.sort(np.abs(tight.multipliers)) - np.sort(np.abs(res.multipliers))).max())
    checks = {"orbit_residual": res.residual, "floquet_max": res.floquet_max, "below_margin":
              bool(res.floquet_max < 1 - margin), "tolerance_change": change, "tolerance_ok": bool(change < 1e-6),
              "long_run_agrees": lr["agree"]}
    return bool(checks["below_margin"] and checks["tolerance_ok"] and lr["agree"] and res.residual < 1e-6), checks


def search_coupled(setup: ArmSetup, fractions, varpis, margin: float, steps: int = 400):
    """The search over per-unit ``(delta_i, varpi_i)`` on the nonlinear orbit (module notes).

    Returns
    -------
    (list of dict, UnitSet or None, LoopResult or None)
        Every grid point (``fraction``, ``varpi``, ``floquet_max``, ``effort_reduction``,
        ``kind``) and the best admissible one.
    """
    J, D = setup.centre_linearization()
    _, th, _ = setup.target_samples()
    a, _ = setup.first_harmonic(th - setup.theta_c)
    cache = {}

    def unit(i, fr, vp):
        key = (i, fr, vp)
        if key not in cache:
            cache[key] = _design_1dof(J[i, i], D[i, i], setup.K_alpha[i, i], setup.K_beta[i, i], a[i], setup.omega,
                                      fr * D[i, i], vp, 256, f"joint{i + 1}")
        return cache[key]

    rows, best, best_res = [], None, None
    for (f1, v1), (f2, v2) in itertools.product(itertools.product(fractions, varpis), repeat=2):
        us = UnitSet("per_joint_search", [unit(0, f1, v1), unit(1, f2, v2)], np.eye(2), np.eye(2))
        row = {"delta_fraction": [f1, f2], "varpi": [v1, v2], "delta": [us.units[0].delta, us.units[1].delta]}
        try:
            res = loop_orbit(setup, us, steps=steps)
        except NumericalError as e:
            row.update(floquet_max=None, effort_reduction=None, kind=None, error=str(e))
            rows.append(row)
            continue
        row.update(floquet_max=res.floquet_max, effort_reduction=res.reduction, kind=res.verdict["kind"])
        rows.append(row)
        if res.floquet_max < 1 - margin and (best_res is None or res.reduction > best_res.reduction):
            best, best_res = us, res
    if best is not None:
        best.kind = "coupled_search"
    return rows, best, best_res


def _unit_records(us: UnitSet) -> list:
    return [dict(u.design, g=u.g, h=u.h, mu=u.mu, varpi=u.varpi, delta=u.delta) for u in us.units]


def _design_record(setup, us, res, margin, periods, extra=None) -> tuple[dict, dict]:
    lr = long_run(setup, res, periods=periods)
    ok, checks = _verified(setup, us, res, margin, lr)
    rec = dict(res.record(), verified=ok, checks=checks, units=_unit_records(us),
               S=us.S.tolist(), T=us.T.tolist(),
               long_run={k: lr[k] for k in ("periods", "eps", "rate_per_period", "floquet_max", "agree", "deviation")})
    if extra:
        rec.update(extra)
    return rec, lr


def thesis_arm2dof(spec=None, *, mu: float | None = None, quick: bool = False, progress=None) -> Arm2DofStudy:
    """Run the study (module notes).

    Parameters
    ----------
    spec : path, optional
        Default: the shipped ``thesis_arm2dof.toml``.
    mu : float, optional
        Column of Table 5.4 (default: the spec's).
    quick : bool
        The reduced grids and runs of :data:`QUICK`.
    progress : callable, optional
        ``progress(str)`` for status lines.

    Returns
    -------
    Arm2DofStudy
    """
    say = progress or (lambda s: None)
    setup = load_setup(spec, mu)
    search_cfg = dict(setup.search)
    margin = float(search_cfg.get("margin", 0.02))
    fractions = QUICK["delta_fraction"] if quick else [float(v) for v in search_cfg["delta_fraction"]]
    varpis = QUICK["varpi"] if quick else [float(v) for v in search_cfg["varpi"]]
    periods = QUICK["periods"] if quick else 20
    J, D = setup.centre_linearization()
    pj, results, pj_rec, pj_lr = _per_joint(setup, margin, periods, say)
    modal, modal_rec, modal_lr = _modal(setup, margin, periods, results, say)
    rows, best, best_res = search_coupled(setup, fractions, varpis, margin)
    say(f"search: {len(rows)} points, best: " + ("none admissible" if best is None else
        f"floquet_max {best_res.floquet_max:.4g}, effort reduction {best_res.reduction:.3f}"))
    long_runs = {"per_joint": pj_lr, "modal": modal_lr}
    if best is not None:
        results["coupled"] = best_res
        co_rec, co_lr = _design_record(setup, best, best_res, margin, periods)
        long_runs["coupled"] = co_lr
    else:
        co_rec = {"floquet_max": None, "verified": False, "error": "no admissible point of the search"}
    co_rec = dict(co_rec, route="search over per-unit (delta_i, varpi_i) on the nonlinear orbit", margin=margin,
                  search=rows, modal=modal_rec)
    sweep = _mu_sweep(spec, QUICK["mu_sweep"] if quick else sorted(float(k) for k in setup.raw["human"]["table"]),
                      say)
    pattern = _pattern_scan(setup, *(QUICK["pattern"] if quick else PATTERN), say)
    record = {
        "setup": {"arm_params": dict(zip(("l1", "l2", "m1", "m2", "J1", "J2", "mu"), setup.par)),
                  "centre_m": setup.centre.tolist(), "radius_m": setup.radius, "period_s": setup.period,
                  "theta_c": setup.theta_c.tolist(), "K_alpha": setup.K_alpha.tolist(),
                  "K_beta": setup.K_beta.tolist(), "J_centre": J.tolist(), "D_centre": D.tolist(),
                  "D_minus_K_alpha_eig": np.linalg.eigvalsh(D - setup.K_alpha).tolist(),
                  "margin": margin, "quick": quick},
        "per_joint": pj_rec,
        "coupled": co_rec,
        "mu_sweep": sweep,
        "pattern_scan": pattern,
    }
    record["conclusion"] = _conclusion(record)
    st = Arm2DofStudy(setup=setup, per_joint=pj, coupled=best, modal=modal, results=results, search=rows,
                      mu_sweep=sweep, long_runs=long_runs, record=record, quick=quick)
    return st


#: The switch states of the two units a loop is run in: both on, each alone, none (the person alone).
_SWITCHES = (("both", (True, True)), ("joint1_alone", (True, False)), ("joint2_alone", (False, True)),
            ("none", (False, False)))


def _per_joint(setup: ArmSetup, margin: float, periods: int, say) -> tuple:
    """The thesis's per-joint units in every switch state, and their record and long run."""
    pj = per_joint_units(setup)
    uo = forced_unit_orbits(setup, pj, 400)
    results = {}
    for name, on in _SWITCHES:
        results[name] = loop_orbit(setup, pj, on, steps=400, unit_orbits=uo)
        say(f"per-joint, {name}: floquet_max {results[name].floquet_max:.4g} "
            f"({results[name].verdict['kind']}), effort reduction {results[name].reduction:.3f}")
    pj_rec, pj_lr = _design_record(setup, pj, results["both"], margin, periods, {
        "one_unit_alone": {k: results[k].record() for k in ("joint1_alone", "joint2_alone")},
        "human_alone": results["none"].record()})
    return pj, results, pj_rec, pj_lr


def _modal(setup: ArmSetup, margin: float, periods: int, results: dict, say) -> tuple:
    """Theorem 3's modal RIO on the averaged linearization, on the nonlinear loop (its result added to
    ``results``), with its record and long run (None when it has no orbit)."""
    modal = modal_units(setup)
    try:
        results["modal"] = loop_orbit(setup, modal, steps=400)
        modal_rec, modal_lr = _design_record(setup, modal, results["modal"], margin, periods,
                                             {"E": modal.E.tolist(), "M": modal.M.tolist()})
        say(f"modal (Theorem 3, averaged linearization): floquet_max {results['modal'].floquet_max:.4g}")
    except NumericalError as e:
        modal_rec, modal_lr = {"floquet_max": None, "verified": False, "error": str(e)}, None
    return modal, modal_rec, modal_lr


def _mu_sweep(spec, mus, say) -> list:
    """The per-joint units at each ``mu`` of Table 5.4, in every switch state."""
    sweep = []
    for m in mus:
        s2 = load_setup(spec, m)
        row = {"mu": m, "D_minus_K_alpha_eig": np.linalg.eigvalsh(s2.centre_linearization()[1] - s2.K_alpha).tolist()}
        try:
            u2 = per_joint_units(s2)
            o2 = forced_unit_orbits(s2, u2, 400)
            for name, on in _SWITCHES:
                r = loop_orbit(s2, u2, on, steps=400, unit_orbits=o2)
                row[name] = {"floquet_max": r.floquet_max, "kind": r.verdict["kind"],
                             "frequency_hz": r.verdict["frequency_hz"], "effort_reduction": r.reduction}
            row["units_verified_1dof"] = [u.design["verified_1dof"] for u in u2.units]
        except NumericalError as e:
            row["error"] = str(e)
        sweep.append(row)
        say(f"mu = {m:g}: " + ", ".join(f"{k} {row[k]['floquet_max']:.3g}" for k in ("both", "joint1_alone",
                                                                                       "joint2_alone", "none")
                                         if k in row))
    return sweep


def _pattern_scan(setup: ArmSetup, varpis, fractions, say) -> list:
    """The thesis's stability pattern at each ``(varpi, delta_fraction)`` (:func:`_pattern_point`)."""
    pattern = []
    for vp in varpis:
        for fr in fractions:
            pattern.append(_pattern_point(setup, vp, fr))
            say("pattern varpi = {varpi:g}, delta_fraction = {delta_fraction:g}: both {b}, alone {a1} / {a2}, "
                "units verified (1-DOF) {v}: thesis pattern {tp}".format(
                    b=_fmtf(pattern[-1]["both"]), a1=_fmtf(pattern[-1]["joint1_alone"]),
                    a2=_fmtf(pattern[-1]["joint2_alone"]), v=pattern[-1]["units_verified_1dof"],
                    tp=pattern[-1]["thesis_pattern"], **pattern[-1]))
    return pattern


def _fmtf(r) -> str:
    return "-" if r is None or r.get("floquet_max") is None else f"{r['floquet_max']:.3g} ({r['kind']})"


def _pattern_point(setup: ArmSetup, varpi: float, fraction: float) -> dict:
    """Per-joint units at ``(varpi, fraction)``: both on, each alone (module notes, ``pattern_scan``)."""
    J, D = setup.centre_linearization()
    row = {"varpi": varpi, "delta_fraction": fraction}
    try:
        us = per_joint_units(setup, delta=[fraction * D[0, 0], fraction * D[1, 1]], varpi=[varpi, varpi])
    except (NumericalError, ValueError) as e:
        return dict(row, error=str(e), units_verified_1dof=None, both=None, joint1_alone=None, joint2_alone=None,
                    thesis_pattern=False)
    row["units_verified_1dof"] = [u.design["verified_1dof"] for u in us.units]
    row["units_floquet_max_1dof"] = [u.design["floquet_max_1dof"] for u in us.units]
    try:
        uo = forced_unit_orbits(setup, us, 400)
    except NumericalError as e:
        return dict(row, error=str(e), both=None, joint1_alone=None, joint2_alone=None, thesis_pattern=False)
    for name, on in (("both", (True, True)), ("joint1_alone", (True, False)), ("joint2_alone", (False, True))):
        try:
            r = loop_orbit(setup, us, on, steps=400, unit_orbits=uo)
            row[name] = {"floquet_max": r.floquet_max, "kind": r.verdict["kind"],
                         "frequency_hz": r.verdict["frequency_hz"], "effort_reduction": r.reduction}
        except NumericalError as e:
            row[name] = {"floquet_max": None, "kind": None, "error": str(e)[:200]}
    fm = [row[k]["floquet_max"] for k in ("both", "joint1_alone", "joint2_alone")]
    # both unstable (orbit diverges or |lambda| >= 1) while each alone is stable
    both_bad = fm[0] is None or fm[0] >= 1
    row["thesis_pattern"] = bool(both_bad and all(f is not None and f < 1 for f in fm[1:]))
    if row["thesis_pattern"]:  # the verdicts again at a 100 times tighter tolerance
        for name, on in (("both", (True, True)), ("joint1_alone", (True, False)), ("joint2_alone", (False, True))):
            try:
                row[name]["floquet_max_tol_1e-12"] = loop_orbit(setup, us, on, steps=400, unit_orbits=uo,
                                                                tol=1e-12).floquet_max
            except NumericalError as e:
                row[name]["floquet_max_tol_1e-12"] = None
                row[name]["error_tol_1e-12"] = str(e)[:200]
    return row


def _conclusion(rec: dict) -> str:
    pj, co = rec["per_joint"], rec["coupled"]
    a1, a2 = pj["one_unit_alone"]["joint1_alone"], pj["one_unit_alone"]["joint2_alone"]
    v = pj["unstable_multiplier"]
    txt = (f"per-joint design (each unit verified for its own joint): floquet_max {pj['floquet_max']:.4g} with both "
           f"units ({'unstable' if pj['floquet_max'] >= 1 else 'stable'}; largest multiplier {v['kind']}, "
           f"{v['frequency_hz']:.4g} Hz), {a1['floquet_max']:.4g} with unit 1 alone, {a2['floquet_max']:.4g} with "
           f"unit 2 alone, {pj['human_alone']['floquet_max']:.4g} for the person alone; effort reduction "
           f"{pj['effort_reduction']:.3f} (both), {a1['effort_reduction']:.3f} / {a2['effort_reduction']:.3f} "
           f"(one). ")
    if co.get("floquet_max") is not None:
        txt += (f"Coupled search best: floquet_max {co['floquet_max']:.4g}, effort reduction "
                f"{co['effort_reduction']:.3f}, verified {co['verified']}. ")
    md = co.get("modal", {})
    if md.get("floquet_max") is not None:
        txt += f"Modal RIO (Theorem 3): floquet_max {md['floquet_max']:.4g}, verified {md['verified']}. "
    unstable_mu = [r["mu"] for r in rec["mu_sweep"] if "none" in r and r["none"]["floquet_max"] >= 1]
    if unstable_mu:
        txt += ("The person alone (no RIO) is already unstable at mu = " + ", ".join(f"{m:g}" for m in unstable_mu)
                + " (D - K_alpha indefinite at the centre).")
    pats = [r for r in rec.get("pattern_scan", []) if r.get("thesis_pattern")]
    if rec.get("pattern_scan"):
        txt += (f" Thesis pattern (both units unstable, each alone stable) at {len(pats)} of "
                f"{len(rec['pattern_scan'])} per-joint (varpi, delta_fraction) points"
                + (": " + "; ".join(f"varpi {r['varpi']:g}, delta_fraction {r['delta_fraction']:g} "
                                    f"(units verified 1-DOF {r['units_verified_1dof']}, both {_fmtf(r['both'])})"
                                    for r in pats) if pats else "") + ".")
    if not math.isfinite(pj["floquet_max"]):
        txt += " (per-joint orbit not finite)"
    return txt
