"""Co-simulation of the generated 2-DOF C with the thesis's nonlinear two-link arm and the person.

For a :class:`cpgdesign.design.studies.arm2dof_design.UnitSet` (per-joint or coupled):

1. :func:`design_document` writes a ``design.json`` of controller ``rio_modal`` for it (the
   per-joint units are the modal RIO with ``E = M = I``: ``z_m = z``, ``u = u_m``; the modal
   design has its own ``E, M``).  Its ``verified`` is false (the document's certificate is the
   1-DOF/modal theory, which does not cover the nonlinear arm; the arm's verdict is the study's),
   so codegen runs with ``force``.
2. :func:`generate` generates the C from it as ``cpgdesign codegen --force`` does
   (:func:`cpgdesign.codegen.generate.generate`; output limit ``2 max_j sum_i |T_ji| |g_i|``,
   ``z_max = 1`` rad, ``dz_max = 10`` rad/s) and loads it with
   :class:`cpgdesign.verification.drivers.HostController` (ctypes).
3. :func:`cosimulate` closes the loop: every sample ``dt`` the C reads ``z = theta - theta_c``
   (the joint angles about the orbit's centre; the RIO is blind to the offset, see
   :mod:`cpgdesign.design.studies.arm2dof_model`) and returns ``u``, held over the sample; the arm
   (6.2) and the person (sec. 5.3.1, feedforward with the design's ``u_d``) are integrated by
   the toolkit's RK4 (:func:`cpgdesign.design.analysis.integrate.rk4_step`) with
   :data:`SUBSTEPS` steps per sample.  The run starts on the study's orbit (``theta(0)``,
   ``theta'(0)``; the C from its own init state with its soft start), and at ``kick_time`` the
   joint angles are displaced by ``kick``: the deviation from the study's orbit, sampled once a
   period, must then shrink (or grow) by the study's ``floquet_max`` per period.  The deviation is
   measured against the same sampled loop run without the kick (so the sampled orbit's own small
   offset from the continuous one does not mask the decay).
4. :func:`run_cosims` does this for the designs of a
   :class:`cpgdesign.design.studies.arm2dof.Arm2DofStudy` (the person alone, per-joint,
   coupled, and the first thesis-pattern point of the scan) and writes ``cosim`` into its record:
   agreement is a kick decaying within a factor 1.35 of ``floquet_max`` per period for a stable
   loop, and for an unstable one growing, running away, or the C's safety envelope latching
   FAULT (the C then ramps its force to 0: what a shipped controller does about an unstable
   loop; ``fault_at_s`` says when).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from cpgdesign.codegen.discrete import STATUS_BITS
from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.studies.arm2dof_model import arm_function, arm_matrices

__all__ = ["ArmCosim", "design_document", "generate", "cosimulate", "run_cosims", "SUBSTEPS", "DT"]

#: Controller sample time (s) and plant RK4 steps per sample.
DT = 0.005
SUBSTEPS = 4

#: A run whose joint angles leave the start by more than this (rad, a full turn) has run away and stops.
RUNAWAY = 2 * np.pi


def design_document(setup, us, name: str) -> dict:
    """A ``rio_modal`` design.json for the two units ``us`` (module notes)."""
    E = np.eye(2) if us.E is None else np.asarray(us.E)
    M = np.eye(2) if us.M is None else np.asarray(us.M)
    _, th, _ = setup.target_samples()
    zm = (us.S @ (th - setup.theta_c).T).T
    amp, ph = setup.first_harmonic(zm)
    d = [u.design for u in us.units]
    return {
        "name": name, "controller": "rio_modal", "schema_version": 1, "n": 2,
        "params": {"g": [u.g for u in us.units], "h": [u.h for u in us.units], "mu": [u.mu for u in us.units],
                   "varpi": [u.varpi for u in us.units], "delta": [u.delta for u in us.units]},
        "kappa": [0.0, 0.0], "zeta": [0.0, 0.0], "zeta_interval": [None, None],
        "floquet_max": [x.get("floquet_max_1dof") for x in d], "averaging_floquet_disagreement": [False, False],
        "floquet_tolerance": [None, None], "forced_floquet_max": [None, None],
        "closed_loop_floquet_max": None, "multiplier_defect": None,
        "conditions": {"arm2dof_nonlinear_orbit": False}, "mode_conditions": {},
        "verified": False, "failed": ["certificate: the nonlinear arm is verified by study thesis_arm2dof"],
        "E": E.tolist(), "M": M.tolist(), "omega_n": [float(x.get("omega_n", 0.0)) for x in d], "rho": 0.0,
        "omega_d": setup.omega,
        "modal_target": {"amplitude": amp.tolist(), "phase": ph.tolist(), "excited": [True, True]},
        "condition_227": {}, "picked": {}, "power": None,
    }


def generate(setup, us, name: str, out_dir, *, dt: float = DT):
    """Write the design document, generate the C (forced: see the module notes), load it with ctypes.

    Returns
    -------
    (HostController, Path)
        The controller and the generated directory.
    """
    from cpgdesign.codegen.generate import generate as generate_c
    from cpgdesign.codegen.settings import CodegenSettings
    from cpgdesign.verification.build import read_manifest
    from cpgdesign.verification.drivers import HostController

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.design.json"
    path.write_text(json.dumps(design_document(setup, us, name), indent=2), encoding="utf-8")
    gendir = out / name
    bound = float(2.0 * np.max(np.abs(us.T) @ np.abs([u.g for u in us.units])))
    generate_c(path, gendir, CodegenSettings(dt=dt, u_max=max(bound, 1e-6), z_max=1.0, dz_max=10.0), force=True)
    return HostController(read_manifest(gendir), out / "build"), gendir


@dataclass
class ArmCosim:
    """One co-simulated run."""

    t: np.ndarray
    theta: np.ndarray
    tip_error: np.ndarray
    u: np.ndarray
    v: np.ndarray
    v_off: np.ndarray
    status: np.ndarray
    deviation: np.ndarray
    strobe: np.ndarray
    rate_per_period: float
    effort_on: float
    effort_off: float

    def record(self) -> dict:
        """JSON-ready summary."""
        ok = np.isfinite(self.tip_error)
        ran = bool(not ok.all())
        return {"rate_per_period": self.rate_per_period, "strobe_deviation": self.strobe.tolist(),
                "effort_on": self.effort_on, "effort_off": self.effort_off,
                "effort_reduction": 1 - self.effort_on / self.effort_off,
                "ran_away": ran, "ran_away_at_s": float(self.t[np.argmin(ok)]) if ran else None,
                "tip_error_max_m": float(np.nanmax(self.tip_error)),
                "tip_error_rms_m": float(np.sqrt(np.nanmean(self.tip_error[len(self.t) // 2:] ** 2)))
                if ok[len(self.t) // 2:].any() else None,
                "nonzero_status_samples": int(np.count_nonzero(self.status)),
                "status_bits_seen": [name for name, bit in STATUS_BITS.items() if np.any(self.status & bit)],
                "first_status_s": float(self.t[np.argmax(self.status != 0)]) if np.any(self.status) else None,
                "fault_at_s": float(self.t[np.argmax(self.status & STATUS_BITS["FAULT"] != 0)])
                if np.any(self.status & STATUS_BITS["FAULT"]) else None}


def _plant_step(setup, res, dt):
    """RK4 of arm + person over one sample with ``u`` held: ``step(x[4], t, u) -> x_next``."""
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 2)
    # the person's force, from the study's closed loop with the units' outputs replaced by u
    ode, signals = res.ode, res.signals
    full = ca.vertcat(x, ca.SX.zeros(8))
    _, v, _ = signals(t, full, ca.DM(np.zeros_like(res.params)))  # g = 0: u = 0 in the signals
    vf = ca.Function("v", [t, x], [v])
    f = ca.Function("f", [t, x, u], [arm_function()(x, vf(t, x) + u, ca.DM(setup.par))])
    del ode
    h = dt / SUBSTEPS
    xn = x
    for k in range(SUBSTEPS):
        xn = rk4_step(lambda tt, xx: f(tt, xx, u), t + k * h, xn, h)
    return ca.Function("plant_step", [x, t, u], [xn]), vf


def cosimulate(setup, res, ctrl, *, periods: int = 12, kick=(0.02, -0.02), kick_period: int = 4) -> ArmCosim:
    """Closed loop of the generated C (``ctrl``) with the arm and the person (module notes).

    Parameters
    ----------
    setup : ArmSetup
    res : LoopResult
        The study's loop of this design (its orbit is the reference, its feedforward the person's).
    ctrl : HostController or None
        None: the units switched off (the person alone, feedforward without ``u_d``).
    periods : int
    kick : (float, float)
        Joint-angle displacement (rad) at the start of period ``kick_period``.
    """
    dt = DT if ctrl is None else ctrl.manifest.dt
    step, vf = _plant_step(setup, res, dt)
    T = setup.period
    n_per = int(round(T / dt))
    N = periods * n_per
    ts = np.arange(N + 1) * dt

    def run(kicked: bool):
        x = res.orbit.x[0, :4].copy()
        if ctrl is not None:
            ctrl.init()
            ctrl.set_state(res.orbit.x[0, 4:])  # the units on their orbit (the soft start still ramps u)
        X = np.empty((N + 1, 4))
        U = np.zeros((N, 2))
        V = np.empty((N, 2))
        st = np.zeros(N, dtype=int)
        for k in range(N):
            if kicked and k == kick_period * n_per:
                x[:2] += np.asarray(kick)
            X[k] = x
            if ctrl is not None:
                U[k], st[k] = ctrl.step(x[:2] - setup.theta_c)
            V[k] = np.array(vf(ts[k], x)).ravel()
            x = np.array(step(x, ts[k], U[k])).ravel()
            if not np.all(np.isfinite(x)) or np.abs(x[:2] - res.orbit.x[0, :2]).max() > RUNAWAY:
                X[k + 1:], U[k + 1:], V[k + 1:] = np.nan, np.nan, np.nan  # ran away: the rest is not defined
                return X, U, V, st
        X[N] = x
        return X, U, V, st

    X0 = run(False)[0]
    X, U, V, st = run(True)
    # the perturbation: kicked run minus the same run without the kick (both the sampled loop)
    dev = np.linalg.norm(X[:, :2] - X0[:, :2], axis=1)
    strobe = dev[::n_per]
    ks = np.arange(kick_period + 1, periods + 1)
    good = np.isfinite(strobe[ks]) & (strobe[ks] > 1e-12)
    rate = float(np.exp(np.polyfit(ks[good], np.log(strobe[ks][good]), 1)[0])) if good.sum() >= 2 else float("nan")
    thd = np.array(setup.target.map(N + 1)(ts)[0]).T
    tip_err = np.linalg.norm(setup.tip(X[:, :2]) - setup.tip(thd), axis=1)
    # without units: the feedforward along the target alone
    tsym = ca.SX.sym("t")
    th, dth, ddth = setup.target(tsym)
    J, Dc, _, D = arm_matrices(th, setup.par)
    ffo = np.array(ca.Function("ff", [tsym], [J @ ddth + Dc @ (dth * dth) + D @ dth]).map(N)(ts[:-1])).T
    steady = slice(N // 2, N)
    on = np.sum(V[steady] ** 2, axis=1)
    return ArmCosim(t=ts, theta=X[:, :2], tip_error=tip_err, u=U, v=V, v_off=ffo, status=st, deviation=dev,
                    strobe=strobe, rate_per_period=rate,
                    effort_on=float(np.mean(on)) if np.all(np.isfinite(on)) else float("nan"),
                    effort_off=float(np.mean(np.sum(ffo[steady] ** 2, axis=1))))


def run_cosims(study, cosim_dir, say=None) -> dict:
    """Co-simulate the study's designs (module notes, item 4); updates ``study.record`` and ``study.cosims``.

    Parameters
    ----------
    study : Arm2DofStudy
    cosim_dir : path
        Where the design documents, the generated C and the builds go.
    say : callable, optional
        ``say(str)`` for status lines.

    Returns
    -------
    dict
        Label -> :class:`ArmCosim` (also ``study.cosims``).
    """
    from cpgdesign.design.errors import NumericalError
    from cpgdesign.design.studies.arm2dof_design import loop_orbit, per_joint_units
    from cpgdesign.design.studies.arm2dof import COSIM_PERIODS, KICK_PERIOD, QUICK

    say = say or (lambda s: None)
    setup, results, pj, best = study.setup, study.results, study.per_joint, study.coupled
    best_res = results.get("coupled")
    pj_rec, co_rec = study.record["per_joint"], study.record["coupled"]
    pattern = study.record.get("pattern_scan", [])
    quick = study.quick
    J, D = setup.centre_linearization()
    cosims = {}
    per = QUICK["cosim_periods"] if quick else COSIM_PERIODS
    kp = QUICK["kick_period"] if quick else KICK_PERIOD
    cosims["person alone"] = cosimulate(setup, results["none"], None, periods=per, kick_period=kp)
    ctrl, _ = generate(setup, pj, "arm_per_joint", cosim_dir)
    cosims["per-joint"] = cosimulate(setup, results["both"], ctrl, periods=per, kick_period=kp)
    say(f"co-simulation, per-joint C: kick decays {cosims['per-joint'].rate_per_period:.3g} per period "
        f"(Floquet {results['both'].floquet_max:.3g})")
    if best is not None and not _same_units(best, pj):
        ctrl, _ = generate(setup, best, "arm_coupled", cosim_dir)
        cosims["coupled"] = cosimulate(setup, best_res, ctrl, periods=per, kick_period=kp)
    elif best is not None:
        cosims["coupled"] = cosims["per-joint"]
    for key, rec_, res_ in (("per-joint", pj_rec, results["both"]), ("coupled", co_rec, best_res)):
        if key in cosims and res_ is not None:
            c = _cosim_record(cosims[key], res_.floquet_max)
            rec_["cosim"] = c
            rec_["verified"] = bool(rec_["verified"] and c["agrees"])
    pj_rec["cosim_person_alone"] = _cosim_record(cosims["person alone"], results["none"].floquet_max)
    pats = [r for r in pattern if r["thesis_pattern"]]
    if pats:  # the thesis's shaking, in the generated C
        r0 = pats[0]
        us_p = per_joint_units(setup, delta=[r0["delta_fraction"] * D[i, i] for i in range(2)],
                               varpi=[r0["varpi"]] * 2)
        try:
            res_p = loop_orbit(setup, us_p, steps=400)
            ctrl, _ = generate(setup, us_p, "arm_thesis_pattern", cosim_dir)
            cosims["thesis pattern, both units"] = cosimulate(setup, res_p, ctrl, periods=per, kick_period=kp)
            r0["cosim"] = _cosim_record(cosims["thesis pattern, both units"], res_p.floquet_max)
            say(f"co-simulation, thesis-pattern C (varpi {r0['varpi']:g}, delta_fraction "
                f"{r0['delta_fraction']:g}): tip up to {r0['cosim']['tip_error_max_m']:.3g} m off the target, "
                f"ran away {r0['cosim']['ran_away']}, FAULT at {r0['cosim']['fault_at_s']} s")
        except NumericalError as e:
            r0["cosim"] = {"error": str(e)}

    study.cosims = cosims
    lines = []
    for key in ("per-joint", "coupled"):
        rec_ = pj_rec if key == "per-joint" else co_rec
        if "cosim" in rec_:
            c = rec_["cosim"]
            lines.append(f"co-simulated C, {key}: kick decays {c['rate_per_period']:.3g} per period "
                         f"(Floquet {c['floquet_max']:.3g}), effort reduction {c['effort_reduction']:.3f}, "
                         f"agrees {c['agrees']}")
    study.record["conclusion"] += " " + "; ".join(lines) + "."
    return cosims


def _same_units(a, b) -> bool:
    return bool(np.array_equal(a.S, b.S) and np.array_equal(a.T, b.T) and all(
        x.params == y.params for x, y in zip(a.units, b.units)))


def _cosim_record(run, floquet_max: float) -> dict:
    rec = run.record()
    r = rec["rate_per_period"]
    rec["floquet_max"] = floquet_max
    if floquet_max >= 1:  # unstable: the kicked run must grow, run away, or make the C latch FAULT
        rec["agrees"] = bool(rec["ran_away"] or (np.isfinite(r) and r > 1) or rec["fault_at_s"] is not None)
    else:
        rec["agrees"] = bool(np.isfinite(r) and r > 0 and abs(math.log(r / floquet_max)) < 0.3 and r < 1)
    return rec
