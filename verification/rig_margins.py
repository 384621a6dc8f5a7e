"""The rig's margin report and its paper anchor (``verify.json`` ``rig``).

Whether the loop holds
----------------------
The loop of the ``rig`` scenario (:mod:`.scenarios_rig`) with the controller on from
``t = 0`` (:meth:`~.scenarios_rig.RigScenario.build` with ``assist_on``) is closed on the rig
(:class:`~.rig.RigModel`) with the generated C itself (:class:`GeneratedController`: a host build, the
loop in C, :mod:`.rig_loop`) when verify has one, else with the toolkit's discrete controller
(:meth:`cpgdesign.codegen.discrete.DiscreteController.step_state`, what the C computes, guards
included); either with the soft start skipped (:func:`steady_loop`):

* **delay and actuator bandwidth** (their effect is linear in the loop): the largest Floquet
  multiplier is estimated from the decay of a small perturbation.  After :data:`SETTLE`
  periods the run is copied, the copy's ``z`` moved by :data:`PERTURBATION` times the
  target's amplitude, and both are run :data:`MEASURE` more periods; ``D_j`` is the largest
  ``|z - z_copy|`` over period ``j``, and the estimate ``(D_MEASURE / D_1)^(1 / (MEASURE - 1))``
  (whole periods: the loop is periodic, and a pair of complex multipliers rotates the
  difference inside a period).  These runs have the encoder and the noise off (a
  perturbation below one count would not be seen through the quantizer); friction stays
  (smoothed, so the loop is differentiable).  The loop **holds** when the estimate is below 1
  and no step raised FAULT.  This is a route independent of an analytic sampled-data
  Floquet computation: the perturbation decays in the simulated loop itself;
* **encoder quantization** (not smooth: a perturbation's decay means nothing through a
  quantizer): the loop holds when a run of :data:`SETTLE` + :data:`MEASURE` periods is
  bounded (finite), raises no FAULT and tracks: ``tracking_error`` over the last
  :data:`MEASURE` periods at most the scenario's ``tracking_max`` (1e-3).  Rejected
  samples (``INPUT_REJECTED``: one count larger than the envelope's per-sample jump
  ``dz_max + dz_noise``) are allowed; they are reported as the counts below which they start,
  ``2 pi / ((dz_max + dz_noise) gear_ratio)``.

The margins
-----------
Each is the extreme setting with which the loop still holds, the other effects at their
settings: the longest computation delay (samples), the lowest actuator bandwidth (Hz) and the
coarsest encoder (fewest counts per motor revolution, at least one).  Each search starts at the
setting, grows by :data:`GROWTH` per run (delay times 4, bandwidth and counts divided by 4)
until the loop fails, then bisects geometrically to :data:`REL_TOL` (the delay to the sample
below 5 samples).  Every run starts on the orbit of the loop with the configured settings
(:data:`START_PERIODS`) and settles :data:`SETTLE` period with its own.  Each search is bracketed:
``holds`` (the extreme found, which holds) and ``fails`` (the next setting tried, which does
not); ``None`` when the search reached its end (:data:`DELAY_MAX`, :data:`BANDWIDTH_MIN`,
one count) still holding.  A search assumes one boundary: the first failure it brackets is the
margin, even where the loop holds again farther out (measured on the bundled physical_load design
with the C: the delay holds at 724 samples and fails at 861, where the offset test latches FAULT, and
1024 samples has an estimate of 0.69 again; every tried setting is listed in ``multipliers`` /
``runs``).

With the soft start skipped, the C's offset test is armed from the first sample of a run (its clock,
the soft start's, starts at the ramp's end), as it is on the device once the soft start is over; the
mirror's (``soft_start = 0``) arms ``offset_arm`` samples after init.  The multipliers of the two agree
(physical_load, delays 1 to 1024 samples: the same estimates to every printed digit); the delay margins
differ where the offset test decides (the mirror's 1218 samples: its test armed late).

The anchor
----------
The paper's physical-load experiment (Sec. III-C3, Fig. 11): the human's force amplitude
falls to about 3 N m, "roughly 62 % reduction ... compared with the hydrodynamic damping
load itself" (8 N m: ``1 - 3/8``).  Against the human's force without the controller
(model (23): ``d omega a = 15.9`` N m) the same 3 N m is an 81 % reduction.  The report gives
the rig's remaining force amplitude (N m, half the peak-to-peak ``v`` over the last 10
periods), its reduction against ``v_o`` and, for the same measures, the crude model
(``physical_load``: the rig scenario with every effect off, :meth:`~.rig.RigSettings.ideal`),
and each effect alone (``attribution``: the rig with only that effect on) to say which
effect makes the difference.
"""

from __future__ import annotations

import copy
import ctypes
import dataclasses
import math
import time
from dataclasses import dataclass

import numpy as np

from cpgdesign.codegen.discrete import STATUS_BITS

from .metrics import window_metrics
from .rig import RigSettings
from .scenario_base import ScenarioRun

__all__ = ["rig_report", "GeneratedController", "run_failures", "breaking_effects", "multiplier_estimate", "quantization_holds", "search_margins", "force_amplitudes",
           "PAPER", "SETTLE", "MEASURE", "PERTURBATION", "REL_TOL", "DELAY_MAX", "BANDWIDTH_MIN"]

#: Paper Sec. III-C3 (Fig. 11): the human's remaining force amplitude with the RIO (N m), the fluid
#: load's amplitude it is compared with (N m), the reduction quoted, and the damping torque
#: ``d omega_d a_d`` of model (23) (N m).
PAPER = {"remaining_force_amplitude": 3.0, "fluid_load_amplitude": 8.0, "reduction_vs_fluid_load": 0.62,
         "damping_torque": 15.9}

#: Periods from the controller's initial state before the perturbation (the design's largest
#: multiplier, 0.07 for the bundled physical-load design, leaves 7 % of the start after one).
SETTLE = 1
#: Periods the two runs are compared over (the estimate is ``D_2 / D_1``: measured on the bundled
#: physical-load design, ``D_3 / D_2`` agrees with it to 0.1 %).
MEASURE = 2
#: Initial ``z`` difference, relative to the target's amplitude (far above rounding after
#: ``MEASURE`` periods at a multiplier of 0.07: 1e-6 * 0.07^3 = 3e-10).
PERTURBATION = 1e-6
#: Relative resolution of the margins (a search grows by :data:`GROWTH` per run until the loop fails,
#: then bisects geometrically until the bracket is this narrow).
REL_TOL = 0.2
#: Factor per run of a margin search's first phase.
GROWTH = 4
#: Longest delay (samples) the search tries.
DELAY_MAX = 4096
#: Lowest actuator bandwidth (Hz) the search tries.
BANDWIDTH_MIN = 0.01

_FAULT = STATUS_BITS["FAULT"]


class _Stepper:
    """The toolkit's controller as a ``step(z) -> (u, status)`` with its whole state (copyable)."""

    def __init__(self, dc, state=None):
        self.dc = dc
        self.state = dc.init_state() if state is None else state
        self.status = 0

    def __call__(self, z):
        self.state, u, st = self.dc.step_state(self.state, z)
        self.status |= st
        return u, st

    def copy(self) -> "_Stepper":
        out = _Stepper(self.dc, self.state.copy())
        out.status = self.status
        return out

    def run(self, rig, sc, dt: float, k0: int, N: int, **kw):
        """``rig.run`` with this controller, one Python call a sample."""
        return rig.run(sc, dt, k0, N, step=self, **kw)


@dataclass(frozen=True)
class GeneratedController:
    """The generated C as the margin search closes the rig with it (:func:`rig_report` when the run has a host build).

    Attributes
    ----------
    host : HostController
        A host build of the C (its struct is never stepped: each stepper has its own copy).
    dc : DiscreteController
        The toolkit's controller of the same C (the envelope's numbers).
    soft : int
        ``soft`` set in the struct after ``<name>_init`` (:func:`steady_loop`: the soft start's clock at its
        end, so the force is not ramped; 0: as ``<name>_init`` leaves it).
    """

    host: object
    dc: object
    soft: int = 0

    @property
    def envelope(self):
        """The envelope of :attr:`dc`."""
        return self.dc.envelope


class _CStepper:
    """:class:`GeneratedController`'s C with a struct of its own (copyable); the rig's loop runs in C
    (:mod:`.rig_loop`)."""

    def __init__(self, gc: GeneratedController, state=None):
        self.gc, self.status = gc, 0
        self.host = copy.copy(gc.host)
        self.host._state = type(gc.host._state)()
        if state is None:
            self.host.init()
            if gc.soft:
                self.host._state.soft = gc.soft
        else:
            ctypes.memmove(ctypes.addressof(self.host._state), state, ctypes.sizeof(self.host._state))

    def copy(self) -> "_CStepper":
        out = _CStepper(self.gc, self.host.snapshot())
        out.status = self.status
        return out

    def run(self, rig, sc, dt: float, k0: int, N: int, **kw):
        """``rig.run`` with this controller's C (the statuses of the samples done or'ed into :attr:`status`)."""
        trace, xr, line = rig.run(sc, dt, k0, N, host=self.host, **kw)
        self.status |= int(np.bitwise_or.reduce(trace["status"])) if N else 0
        return trace, xr, line


def _stepper(dc):
    """A fresh controller of the search (:class:`_CStepper` of a :class:`GeneratedController`, else the toolkit's
    :class:`_Stepper`) at its initial state."""
    return _CStepper(dc) if isinstance(dc, GeneratedController) else _Stepper(dc)


def _period_samples(sc, dt: float) -> int:
    return int(round(2 * math.pi / sc.windows[0].omega / dt))


#: Periods of the start run: from the controller's initial state (the RIO at rest) the loop
#: takes about 6 periods to reach its orbit (the RIO's output builds up), so every margin run
#: starts from the state this run ends in.
START_PERIODS = 8

_STARTS: dict = {}


def _start(defn, doc, dc, settings: RigSettings):
    """The loop's state on its orbit (:data:`START_PERIODS` periods of the rig with ``settings``, encoder and
    noise off): ``(stepper, xr, delay line values, samples run)``; cached per settings."""
    rs = dataclasses.replace(settings, encoder_counts=0, noise_std=0.0, margins=True)
    key = (id(dc), id(doc), rs, defn.dt)
    if key not in _STARTS:
        sc = defn.build(doc, settings=rs, assist_on=True, reference=False)
        N = START_PERIODS * _period_samples(sc, defn.dt)
        ctl = _stepper(dc)
        _, xr, line = ctl.run(sc.rig, sc, defn.dt, 0, N, noise=np.zeros(N))
        _STARTS.clear()
        _STARTS[key] = (ctl, xr, list(line), N, rs)
    ctl, xr, line, N, rs = _STARTS[key]
    return ctl.copy(), xr.copy(), list(line), N, rs


def _adapted(rig, xr, line, start_rs: RigSettings):
    """A start state for another rig: the lag state added (at the applied force) or dropped, the delay line
    lengthened (with its oldest value) or shortened (the oldest dropped)."""
    n = rig.plant.n
    applied = xr[n] if xr.size > n else (line[0] if line else 0.0)
    xr = np.concatenate([xr[:n], [applied]]) if rig.lag else xr[:n].copy()
    d = rig.settings.delay_samples
    if d > len(line):
        line = [line[0] if line else applied] * (d - len(line)) + list(line)
    elif d < len(line):
        line = list(line)[len(line) - d:]
    from collections import deque
    return xr, deque(line)


def multiplier_estimate(defn, doc, dc, settings: RigSettings, start: RigSettings | None = None) -> dict:
    """The largest Floquet multiplier of the rig loop, from a perturbation's decay (module notes).

    Parameters
    ----------
    defn : RigScenario
    doc : RIODesignDocument
    dc : DiscreteController
    settings : RigSettings
        The encoder and the noise are switched off for the estimate.
    start : RigSettings, optional
        The run starts on the orbit of the loop with these settings (:func:`_start`; default
        ``settings``): the margin searches start every run from the configured rig's orbit.

    Returns
    -------
    dict
        ``multiplier`` (None when the run faulted or diverged), ``holds``, ``fault``,
        ``differences`` (the ``D_j``).
    """
    rs = dataclasses.replace(settings, encoder_counts=0, noise_std=0.0)
    sc = defn.build(doc, settings=rs, assist_on=True, reference=False)
    rig, dt = sc.rig, defn.dt
    L = _period_samples(sc, dt)
    a = float(np.abs(sc.reference(np.linspace(0, 2 * math.pi / sc.windows[0].omega, 64))[0]).max())
    zero = np.zeros(L)
    ctl, xr, line, k_start, start_rs = _start(defn, doc, dc, start or settings)
    xr, line = _adapted(rig, xr, line, start_rs)
    _, xr, line = ctl.run(rig, sc, dt, k_start, SETTLE * L, xr=xr, line=line, noise=np.zeros(SETTLE * L))
    other, xr_b, line_b = ctl.copy(), xr.copy(), type(line)(line)
    shift = np.zeros_like(xr_b)
    shift[:rig.plant.n] = PERTURBATION * a * rig.plant.c_z / float(rig.plant.c_z @ rig.plant.c_z)
    xr_b = xr_b + shift
    diffs = []
    for j in range(MEASURE):
        k0 = k_start + (SETTLE + j) * L
        ta, xr, line = ctl.run(rig, sc, dt, k0, L, xr=xr, line=line, noise=zero)
        tb, xr_b, line_b = other.run(rig, sc, dt, k0, L, xr=xr_b, line=line_b, noise=zero)
        za = ta["xr"][:, :rig.plant.n] @ rig.plant.c_z
        zb = tb["xr"][:, :rig.plant.n] @ rig.plant.c_z
        d = np.abs(za - zb)
        diffs.append(float(d.max()) if np.all(np.isfinite(d)) else math.inf)
    fault = bool((ctl.status | other.status) & _FAULT)
    finite = all(math.isfinite(v) for v in diffs) and diffs[0] > 0
    mult = (diffs[-1] / diffs[0]) ** (1.0 / (MEASURE - 1)) if finite else None
    return {"multiplier": mult, "holds": bool(mult is not None and mult < 1 and not fault), "fault": fault,
            "differences": diffs}


def quantization_holds(defn, doc, dc, settings: RigSettings, start: RigSettings | None = None) -> dict:
    """Whether the rig loop is bounded, fault-free and tracking with the encoder of ``settings`` (module notes)."""
    sc = defn.build(doc, settings=settings, assist_on=True, reference=False)
    rig, dt = sc.rig, defn.dt
    L = _period_samples(sc, dt)
    N = (SETTLE + MEASURE) * L
    ctl, xr, line, k_start, start_rs = _start(defn, doc, dc, start or settings)
    xr, line = _adapted(rig, xr, line, start_rs)
    trace, _, _ = ctl.run(rig, sc, dt, k_start, N, xr=xr, line=line)
    res = rig.result(sc, trace)
    fault = bool(ctl.status & _FAULT)
    finite = bool(np.all(np.isfinite(res.z)))
    window = dataclasses.replace(sc.windows[0], t0=(k_start + SETTLE * L) * dt, t1=(k_start + N - 1) * dt)
    err = window_metrics(res, sc, window)["tracking_error"] if finite else None
    lim = sc.checks["tracking_max"]
    return {"holds": bool(finite and not fault and err is not None and err <= lim), "fault": fault,
            "tracking_error": err, "rejected_steps": int(np.sum((res.status & STATUS_BITS["INPUT_REJECTED"]) != 0))}


def _bracket(holds, start, further, finer, done, at_end):
    """Grow from ``start`` with ``further`` while ``holds``, then bisect with ``finer`` until ``done``.

    Returns ``(last holding, first failing or None, evaluations)``.
    """
    tried = {}

    def ok(x):
        if x not in tried:
            tried[x] = holds(x)
        return tried[x]["holds"]

    if not ok(start):
        return None, start, tried
    lo, hi = start, None
    while hi is None:
        if at_end(lo):
            return lo, None, tried
        nxt = further(lo)
        if ok(nxt):
            lo = nxt
        else:
            hi = nxt
    while not done(lo, hi):
        mid = finer(lo, hi)
        if mid in (lo, hi):
            break
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo, hi, tried


def steady_loop(defn, dc):
    """``defn`` and ``dc`` without the soft start: the ramp only delays the loop the margins are about.

    Parameters
    ----------
    defn : ScenarioDefinition
    dc : DiscreteController or GeneratedController

    Returns
    -------
    (ScenarioDefinition, DiscreteController or GeneratedController)
        Copies with no soft start (the same objects when there is none); a :class:`GeneratedController`'s C
        starts with its soft start's clock at the ramp's end.
    """
    if not getattr(dc.envelope, "soft_start", 0):
        return defn, dc
    defn = copy.copy(defn)
    defn.soft_start_periods = 0.0
    if isinstance(dc, GeneratedController):  # the C's soft start skipped: its clock set to the ramp's end
        return defn, dataclasses.replace(dc, dc=steady_loop(defn, dc.dc)[1], soft=int(dc.envelope.soft_start))
    env = dataclasses.replace(dc.envelope, soft_start=0, soft_start_rate=0.0, soft_start_periods=0.0)
    return defn, dataclasses.replace(dc, envelope=env)


def search_margins(defn, doc, dc, settings: RigSettings) -> dict:
    """The three margins (module notes), each ``{"holds", "fails", "unit", "criterion", "evaluations"}``."""
    rs = settings
    out = {}
    tic = time.perf_counter()
    lo, hi, tried = _bracket(
        lambda n: multiplier_estimate(defn, doc, dc, dataclasses.replace(rs, delay_samples=int(n)), rs),
        max(1, rs.delay_samples), lambda n: min(GROWTH * n, DELAY_MAX), lambda a, b: int(round(math.sqrt(a * b))),
        lambda a, b: b - a <= max(1, REL_TOL * a), lambda n: n >= DELAY_MAX)
    out["delay"] = {"holds": lo, "fails": hi, "unit": "samples", "holds_s": None if lo is None else lo * defn.dt,
                    "criterion": "largest Floquet multiplier (perturbation decay) < 1, no FAULT",
                    "multipliers": {str(k): v["multiplier"] for k, v in sorted(tried.items())}}
    f0 = rs.actuator_bandwidth if math.isfinite(rs.actuator_bandwidth) else 1000.0
    lo, hi, tried = _bracket(
        lambda f: multiplier_estimate(defn, doc, dc, dataclasses.replace(rs, actuator_bandwidth=float(f)), rs),
        f0, lambda f: max(f / GROWTH, BANDWIDTH_MIN), lambda a, b: math.sqrt(a * b),
        lambda a, b: a / b <= 1 + REL_TOL, lambda f: f <= BANDWIDTH_MIN)
    out["actuator_bandwidth"] = {"holds": lo, "fails": hi, "unit": "Hz",
                                 "criterion": "largest Floquet multiplier (perturbation decay) < 1, no FAULT",
                                 "multipliers": {f"{k:.4g}": v["multiplier"] for k, v in sorted(tried.items())}}
    c0 = rs.encoder_counts if rs.encoder_counts > 0 else 2**20
    lo, hi, tried = _bracket(
        lambda c: quantization_holds(defn, doc, dc, dataclasses.replace(rs, encoder_counts=int(c)), rs),
        c0, lambda c: max(c // GROWTH, 1), lambda a, b: int(round(math.sqrt(a * b))),
        lambda a, b: a - b <= max(1, REL_TOL * b), lambda c: c <= 1)
    quantum = (lambda c: None if c is None else 2 * math.pi / (c * rs.gear_ratio))
    out["encoder_counts"] = {"holds": lo, "fails": hi, "unit": "counts per motor revolution",
                             "quantum_holds": quantum(lo), "quantum_fails": quantum(hi),
                             "criterion": "bounded, no FAULT, tracking_error <= tracking_max over the last "
                                          f"{MEASURE} periods",
                             "runs": {str(k): {kk: v[kk] for kk in ("holds", "tracking_error", "rejected_steps")}
                                      for k, v in sorted(tried.items())},
                             "rejections_below": 2 * math.pi / (float(dc.envelope.dz_max[0] + dc.envelope.dz_noise[0])
                                                                 * rs.gear_ratio)}
    out["seconds"] = time.perf_counter() - tic
    return out


def force_amplitudes(res, sc) -> dict:
    """The human's force amplitude with and without the controller over the headline window (N m)."""
    w = sc.windows[0]
    sel = res.window(w.t0, w.t1)
    v = res.v[sel, 0]
    v_o = np.asarray(sc.v_without.map(int(sel.sum()))(res.t[sel][None, :]), dtype=float).ravel()
    amp, amp_o = float(v.max() - v.min()) / 2, float(v_o.max() - v_o.min()) / 2
    wm = window_metrics(res, sc, w)
    return {"force_amplitude": amp, "force_amplitude_without": amp_o, "reduction": 1.0 - amp / amp_o,
            "effort_ratio": wm["effort_ratio"], "tracking_error": wm["tracking_error"]}


#: The effects of the attribution: name -> the crude model with only that effect of the rig ``s`` on.
_EFFECTS = {
    "actuator lag": lambda s: RigSettings.ideal(actuator_bandwidth=s.actuator_bandwidth),
    "computation delay": lambda s: RigSettings.ideal(delay_samples=s.delay_samples),
    "encoder and noise": lambda s: RigSettings.ideal(encoder_counts=s.encoder_counts, gear_ratio=s.gear_ratio,
                                                     noise_std=s.noise_std, noise_seed=s.noise_seed,
                                                     sensor_offset=s.sensor_offset, sensor_drift=s.sensor_drift,
                                                     sensor_fault_start=s.sensor_fault_start),
    "Coulomb friction": lambda s: RigSettings.ideal(friction=s.friction, friction_width=s.friction_width),
    "higher-order plant": lambda s: RigSettings.ideal(plant=s.plant, plant_source=s.plant_source),
}


def _anchor(rs: RigSettings, pred: dict, crude: dict, attribution: dict) -> dict:
    """Which effect moves the human's force amplitude most, and the friction that would reach the paper's 3 N m.

    The friction is extrapolated linearly from the attribution (the human supplies the friction force on top of
    the rest: measured on the bundled design, 1.0 / 1.5 / 1.8 / 2.0 N m of friction leave 2.33 / 2.83 / 3.13 /
    3.33 N m, a slope of 1.0).
    """
    changes = {name: v["force_amplitude"] - crude["force_amplitude"] for name, v in attribution.items()
               if not v.get("off")}
    largest = max(changes, key=lambda k: abs(changes[k])) if changes else None
    fr = attribution.get("Coulomb friction", {})
    slope = changes.get("Coulomb friction", 0.0) / rs.friction if rs.friction > 0 and not fr.get("off") else None
    needed = None
    if slope:
        needed = rs.friction + (PAPER["remaining_force_amplitude"] - pred["force_amplitude"]) / slope
    return {"effect_changes": changes, "largest_effect": largest, "friction_for_paper_amplitude": needed,
            "remaining_gap": PAPER["remaining_force_amplitude"] - pred["force_amplitude"]}


def run_failures(defn, res, sc) -> list[str]:
    """The checks a rig loop fails: each window's limits (:meth:`~.scenario_base.ScenarioDefinition.failures`) and
    its nonzero-status steps (FAULT first, :func:`~.report.status_phrase`)."""
    from .report import status_phrase

    out = defn.failures(sc, {w.name: window_metrics(res, sc, w) for w in sc.windows}, {})
    bad = np.asarray(res.status) != 0
    if bad.any():
        counts = {"nonzero_steps": int(bad.sum()),
                  **{k: int(np.sum((np.asarray(res.status) & v) != 0)) for k, v in STATUS_BITS.items()}}
        out.append(f"status: {status_phrase(counts)}")
    return out


def breaking_effects(defn, doc, dc, rs: RigSettings, loop_failed: list, mult: dict, crude_failed: list,
                     attribution: dict) -> list[str]:
    """The failure lines that name what breaks the rig loop (empty when it holds and passes its checks).

    The rig fails when its loop fails a check (``loop_failed``) or does not hold at its settings
    (``mult``).  The cause is looked for in the order a control engineer would: the crude model
    (every effect off, model (23)) failing alone means the design does not fit the physical-load
    plant, whatever the rig; else each effect alone (``attribution``, the runs the report makes
    anyway, and for the multiplier each effect's own estimate); else no single effect breaks it
    and the combination does.

    Parameters
    ----------
    defn : RigScenario
    doc : RIODesignDocument
    dc : DiscreteController
    rs : RigSettings
    loop_failed : list of str
        :func:`run_failures` of the rig run.
    mult : dict
        :func:`multiplier_estimate` at ``rs``.
    crude_failed : list of str
        :func:`run_failures` of the crude model's run.
    attribution : dict
        Per effect (:data:`_EFFECTS`): ``off``, or its run's ``failed`` (:func:`run_failures`).

    Returns
    -------
    list of str
    """
    out = []
    on = {name: only(rs) for name, only in _EFFECTS.items() if not attribution[name].get("off")}
    if not mult["holds"]:
        alone = {}
        for name, s1 in on.items():
            m1 = multiplier_estimate(defn, doc, dc, s1)
            attribution[name]["multiplier"] = m1["multiplier"]
            if not m1["holds"]:
                alone[name] = m1
        what = (f"rig: the loop does not hold at the [rig] settings (multiplier {_value(mult['multiplier'])}"
                + (", FAULT" if mult["fault"] else "") + ")")
        if alone:
            out.append(what + ": " + "; ".join(f"{name} alone breaks it (multiplier {_value(m1['multiplier'])}"
                                                + (", FAULT" if m1["fault"] else "") + ")"
                                                for name, m1 in alone.items()))
        else:
            out.append(what + ": no effect alone breaks it (each alone holds); their combination does")
    if loop_failed:
        if crude_failed:
            out.append(f"rig: the crude model (23) with every effect off fails already ({crude_failed[0]}): "
                       "the design does not fit the physical-load plant, whatever the rig")
        else:
            alone = {name: attribution[name]["failed"] for name in on if attribution[name].get("failed")}
            if alone:
                out.append("rig: " + "; ".join(f"{name} alone breaks it ({failed[0]})" for name, failed in alone.items()))
            else:
                out.append(f"rig: no effect alone breaks it ({', '.join(on) or 'none on'} each pass alone); "
                           f"their combination does ({loop_failed[0]})")
    return out


def _value(x) -> str:
    return "null" if x is None else f"{x:.4g}"


def rig_report(defn, run: ScenarioRun, dc) -> tuple[dict, list[str]]:
    """``verify.json`` ``rig`` and the failed checks (module notes).

    Parameters
    ----------
    defn : RigScenario
    run : ScenarioRun
        The rig run with the generated C; ``rerun`` closes the crude model and the attribution
        with the same C.
    dc : DiscreteController

    Returns
    -------
    report : dict
        ``{"rig": {...}}``: ``settings``, ``plant``, ``prediction`` (the rig), ``crude_model``
        (``physical_load``), ``paper``, ``attribution``, ``anchor`` (:func:`_anchor`),
        ``multiplier`` (the rig's, at its settings), ``margins`` (None with ``margins = false``).
    failed : list of str
    """
    rs, doc = defn.settings, run.design
    pred = force_amplitudes(run.loop, run.scenario)
    sc0 = run.scenario.rig.reference or run.scenario  # every effect off, model (1): physical_load
    res0 = run.rerun(sc0) if sc0 is not run.scenario else run.loop
    crude = force_amplitudes(res0, sc0)
    attribution = {}
    for name, only in _EFFECTS.items():
        s1 = only(rs)
        if s1 == RigSettings.ideal():
            attribution[name] = {"off": True}
            continue
        sc1 = defn.build(doc, settings=s1, reference=False)
        res1 = run.rerun(sc1)
        fa = force_amplitudes(res1, sc1)
        attribution[name] = {"force_amplitude": fa["force_amplitude"], "reduction": fa["reduction"],
                             "failed": run_failures(defn, res1, sc1)}
    anchor = _anchor(rs, pred, crude, attribution)
    loop_failed = run_failures(defn, run.loop, run.scenario)
    if run.host is not None:  # the search closes the rig with the C itself (its loop in C)
        dc = GeneratedController(run.host, dc)
    steady, steady_dc = steady_loop(defn, dc)  # the multiplier and the margins are the steady loop's, after any soft start
    mult = multiplier_estimate(steady, doc, steady_dc, rs)
    failed = breaking_effects(steady, doc, steady_dc, rs, loop_failed, mult, run_failures(defn, res0, sc0),
                              attribution)
    defn, dc = steady, steady_dc
    margins = search_margins(defn, doc, dc, rs) if rs.margins else None
    paper = {**PAPER, "reduction_vs_damping_torque": 1 - PAPER["remaining_force_amplitude"] / PAPER["damping_torque"]}
    report = {"settings": rs.to_dict(), "plant": run.scenario.rig.plant.source,
              "discretization_error": "taken on the crude model's loop (every rig effect off: physical_load)",
              "prediction": pred,
              "crude_model": crude, "paper": paper, "attribution": attribution, "anchor": anchor, "multiplier": mult,
              "margins": margins}
    return {"rig": report}, failed
