"""Simulation of the AHO models: adaptive oscillator (3.17), natural entrainment (3.21)/(3.28).

Integration uses CasADi's CVODES integrator (BDF, tolerances ``1e-12`` by default) on an
output grid; a plant schedule (the plant's ``M, D, K`` switch at given times, thesis
Fig 3.3) is integrated segment by segment, each segment restarting from the state where
the previous one ended.  :func:`summarize` turns a :class:`SimResult` into the figures of
``summary.json`` and :func:`cpgdesign.cli.commands.aho.run_simulate` is the ``cpgdesign aho simulate`` command.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cpgdesign.design.aho.choose import choose_aho
from cpgdesign.design.aho.choose import spec_plant_entrainment as _spec_plant_entrainment
from cpgdesign.design.analysis.response import TimeResponse
from cpgdesign.design.models.schedule import as_phases
from cpgdesign.design.models.aho import (
    ControllerModel,
    HebbianModel,
    OscillatorModel,
    adaptive_oscillator,
    entrainment_controller,
    entrainment_loop,
    entrainment_target,
    modal_transform,
)
from cpgdesign.design.errors import NumericalError, SpecError

__all__ = [
    "Signal",
    "Segment",
    "SimResult",
    "SimSummary",
    "integrate",
    "simulate_oscillator",
    "simulate_hebbian",
    "simulate_entrainment",
    "settling_time",
    "last_cycles",
    "summarize",
    "controller_from_spec",
    "oscillator_from_spec",
    "initial_state",
    "simulate_spec",
    "trajectory_columns",
]

#: Relative band of "converged" used throughout (issue 4: "within 5%").
BAND = 0.05
#: Default integrator tolerances (absolute and relative).
TOL = 1e-12


@dataclass(frozen=True)
class Signal:
    """External sinusoid ``z = amplitude sin(omega t + phase)`` ((3.13) with a phase)."""

    amplitude: float
    omega: float
    phase: float = 0.0

    def __call__(self, t):
        """Value at ``t`` (numbers, arrays or CasADi symbols)."""
        return self.amplitude * (ca.sin if isinstance(t, (ca.SX, ca.MX)) else np.sin)(self.omega * t + self.phase)


@dataclass(frozen=True)
class Segment:
    """A piece of a simulation with constant plant (or signal), and its true estimates."""

    t_start: float
    t_end: float
    truth: np.ndarray | None  # (y1, y2, y3...) the estimates should reach, None if no orbit


@dataclass
class SimResult(TimeResponse):
    """Trajectory of a simulation.

    Attributes
    ----------
    t : ndarray (N,)
    states : ndarray (N, nX)
    state_names : tuple of str
    mode : str
        ``"oscillator"``, ``"entrainment"`` or ``"hebbian"``.
    n : int
        Plant degrees of freedom (0 for oscillator and Hebbian runs).
    segments : list of Segment
    estimate_names : tuple of str
        Names of the estimate states (``y1, y2, y3_i`` or ``omega_est``).
    amplitude : float
        Amplitude the oscillation should have (input amplitude or ``alpha``).
    z_modal : ndarray (N,) or None
        First modal coordinate ``e1' M q`` of entrainment runs (equal to ``z`` for ``n = 1``).
    """

    t: np.ndarray
    states: np.ndarray
    state_names: tuple
    mode: str
    n: int
    segments: list
    estimate_names: tuple
    amplitude: float
    z_modal: np.ndarray | None = None
    signal: Signal | None = None
    extra: dict = field(default_factory=dict)

    def signal_names(self) -> tuple[str, ...]:
        """The state names (:meth:`column` by name)."""
        return tuple(self.state_names)

    def series(self, name: str) -> np.ndarray:
        """One state's time course by name."""
        return self.column(name)

    def column(self, name: str) -> np.ndarray:
        """One state's time course by name."""
        return self.states[:, self.state_names.index(name)]

    @property
    def estimates(self) -> dict:
        """``{name: time course}`` of the estimate states."""
        return {k: self.column(k) for k in self.estimate_names}


# ----------------------------------------------------------------------------- integration
def integrate(ode: ca.Function, x0, grid, p=(), t_dependent: bool = False, tol: float = TOL) -> np.ndarray:
    """Integrate ``x' = ode(x, *p)`` (or ``ode(x, t)``) with CVODES on ``grid``.

    Parameters
    ----------
    ode : casadi.Function
        Vector field; its first input is the state.
    x0 : array_like
        State at ``grid[0]``.
    grid : array_like
        Output times, increasing.
    p : sequence of array_like
        Further (constant) inputs of ``ode``.
    t_dependent : bool
        ``ode(x, t)`` depends on time (its second input is ``t``; ``p`` must be empty).
    tol : float
        Absolute and relative tolerance.

    Returns
    -------
    ndarray (len(grid), nx)
    """
    grid = np.asarray(grid, dtype=float)
    nx = ode.size1_in(0)
    x = ca.SX.sym("x", nx)
    dae = {"x": x}
    if t_dependent:
        t = ca.SX.sym("t")
        dae.update(t=t, ode=ode(x, t))
    else:
        dae["ode"] = ode(x, *p)
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000}
    integ = ca.integrator("aho_sim", "cvodes", dae, grid[0], grid[1:], opts)
    try:
        xf = integ(x0=ca.DM(np.asarray(x0, dtype=float)))["xf"].full().T
    except RuntimeError as exc:  # pragma: no cover - depends on CVODES failure modes
        raise NumericalError(
            f"CVODES failed on t in [{grid[0]:g}, {grid[-1]:g}] ({str(exc).splitlines()[-1]}); "
            "try smaller gains, a shorter t_end or other initial states"
        ) from None
    out = np.vstack([np.asarray(x0, dtype=float)[None, :], xf])
    if not np.all(np.isfinite(out)):
        raise NumericalError("simulation diverged (non-finite state); try smaller gains or other initial states")
    return out


def _grid(t_start: float, t_end: float, dt: float) -> np.ndarray:
    n = max(int(np.ceil((t_end - t_start) / dt - 1e-9)), 1)
    return np.linspace(t_start, t_end, n + 1)


def _default_dt(*omegas) -> float:
    w = max([abs(float(o)) for o in omegas if o is not None] + [1.0])
    return min(0.01, 2 * np.pi / w / 64)


# ----------------------------------------------------------------------------- simulations
def _simulate_driven(f: ca.Function, signal: Signal, x0, t_end, dt, tol):
    """Integrate ``x' = f(x, signal(t))``; the third state is the frequency estimate."""
    x0 = np.asarray(x0, dtype=float)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", f.size1_in(0))
    ode = ca.Function(f"{f.name()}_t", [x, t], [f(x, signal(t))], ["x", "t"], ["xdot"])
    grid = _grid(0.0, t_end, dt or _default_dt(signal.omega, x0[2]))
    return grid, integrate(ode, x0, grid, t_dependent=True, tol=tol)


def simulate_oscillator(model: OscillatorModel, signal: Signal, x0, t_end: float, dt: float | None = None,
                        tol: float = TOL) -> SimResult:
    """Adaptive oscillator (3.17) driven by ``z = signal(t)`` on ``[0, t_end]``.

    Parameters
    ----------
    model : OscillatorModel
    signal : Signal
    x0 : array_like (4,)
        ``(x1, x2, y1, y2)`` at ``t = 0``.
    t_end : float
    dt : float, optional
        Output step; default 1/64 of the fastest period involved (at most 0.01).
    """
    grid, states = _simulate_driven(model.f, signal, x0, t_end, dt, tol)
    truth = np.array([signal.omega, signal.amplitude])
    return SimResult(t=grid, states=states, state_names=model.state_names, mode="oscillator", n=0,
                     segments=[Segment(0.0, float(t_end), truth)], estimate_names=("y1", "y2"),
                     amplitude=signal.amplitude, signal=signal)


def simulate_hebbian(model: HebbianModel, signal: Signal, x0, t_end: float, dt: float | None = None,
                     tol: float = TOL) -> SimResult:
    """Hebbian-learning Hopf oscillator (3.34) driven by ``z = signal(t)``."""
    grid, states = _simulate_driven(model.f, signal, x0, t_end, dt, tol)
    return SimResult(t=grid, states=states, state_names=model.state_names, mode="hebbian", n=0,
                     segments=[Segment(0.0, float(t_end), np.array([signal.omega]))],
                     estimate_names=("omega_est",), amplitude=1.0, signal=signal)


def simulate_entrainment(controller: ControllerModel, schedule, X0, t_end: float, dt: float | None = None,
                         tol: float = TOL) -> SimResult:
    """Plant under the AHO entrainment controller, with a piecewise-constant plant.

    Parameters
    ----------
    controller : ControllerModel
    schedule : sequence of (t, M, D, K)
        From time ``t`` on the plant has these matrices; the first entry must have
        ``t = 0``.
    X0 : array_like (3n+3,)
        ``(q, q', x1, x2, y1, y2, y3)`` at ``t = 0``.
    t_end : float
    dt : float, optional
        Output step (default: 1/64 of the fastest natural period, at most 0.01).  The
        switching times are added to the grid.
    """
    loop = entrainment_loop(controller)
    X0 = np.asarray(X0, dtype=float)
    entries = as_phases(schedule)
    if not entries or entries[0].t != 0.0:
        raise ValueError("simulate_entrainment: the schedule must start at t = 0")
    entries = [e for e in entries if e.t < t_end]
    targets = [entrainment_target(controller, M, D, K) for _, M, D, K in entries]
    if dt is None:
        freqs = [np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real.max()) for _, M, _, K in entries]
        dt = _default_dt(X0[2 * controller.n + 2], *freqs)
    ts, xs, segments = [], [], []
    x = X0
    for i, (t0, M, D, K) in enumerate(entries):
        t1 = entries[i + 1].t if i + 1 < len(entries) else float(t_end)
        grid = _grid(t0, t1, dt)
        seg = integrate(loop.f, x, grid, p=(M, D, K), tol=tol)
        ts.append(grid if i == 0 else grid[1:])
        xs.append(seg if i == 0 else seg[1:])
        x = seg[-1]
        tgt = targets[i]
        segments.append(Segment(t0, t1, None if tgt is None else tgt.estimates))
    t = np.concatenate(ts)
    states = np.vstack(xs)
    n = controller.n
    z_modal = states[:, :n] @ controller.t_in[0]
    return SimResult(t=t, states=states, state_names=loop.state_names, mode="entrainment", n=n,
                     segments=segments, estimate_names=controller.state_names[2:],
                     amplitude=controller.gains["amplitude"], z_modal=z_modal,
                     extra={"targets": targets, "t_in": controller.t_in})


# ----------------------------------------------------------------------------- summary
def settling_time(t, values, truth, band: float = BAND, scale: float | None = None) -> float | None:
    """First time from which ``|values - truth| <= band * scale`` holds to the end.

    ``scale`` defaults to ``|truth|`` (or 1 when ``truth`` is 0).  Returns None when the
    last sample is outside the band.
    """
    scale = abs(truth) if scale is None else scale
    scale = scale if scale > 0 else 1.0
    inside = np.abs(np.asarray(values) - truth) <= band * scale
    if not inside[-1]:
        return None
    outside = np.flatnonzero(~inside)
    return float(t[0] if outside.size == 0 else t[min(outside[-1] + 1, len(t) - 1)])


@dataclass(frozen=True)
class Cycles:
    """Amplitude and frequency of a signal over its last cycles."""

    amplitude: float
    frequency: float
    cycles: int


def last_cycles(t, x, cycles: int = 5) -> Cycles | None:
    """Frequency (from upward zero crossings) and amplitude (least-squares sinusoid fit).

    Returns None when the signal has fewer than two upward zero crossings.
    """
    t, x = np.asarray(t), np.asarray(x)
    xm = x - 0.5 * (x.max() + x.min()) if x.size else x
    up = np.flatnonzero((xm[:-1] < 0) & (xm[1:] >= 0))
    if up.size < 2:
        return None
    # linear interpolation of the crossing instants
    tc = t[up] - xm[up] * (t[up + 1] - t[up]) / (xm[up + 1] - xm[up])
    k = min(cycles, tc.size - 1)
    tc = tc[-(k + 1):]
    freq = 2 * np.pi * k / (tc[-1] - tc[0])
    sel = (t >= tc[0]) & (t <= tc[-1])
    A = np.column_stack([np.sin(freq * t[sel]), np.cos(freq * t[sel]), np.ones(sel.sum())])
    coef = np.linalg.lstsq(A, x[sel], rcond=None)[0]
    return Cycles(amplitude=float(np.hypot(coef[0], coef[1])), frequency=float(freq), cycles=int(k))


#: ``outcome`` of a run on the orbit the thesis writes ((3.22)/(3.31): ``y1 = omega``, ``x2 = z'/omega``).
ENTRAINED = "entrained"
#: ``outcome`` of a run on its mirror image (``y1 = -omega``, ``x2 = -z'/omega``), see :func:`_mirror`.
MIRROR = "entrained (mirror orbit y1 = -omega)"
#: ``outcome``: ``y1 -> 0`` or the oscillation died out.
COLLAPSED = "collapsed"
#: ``outcome``: the estimates were still moving at the end (see :data:`DRIFT_BAND`).
NOT_SETTLED = "not settled"
#: ``outcome``: the estimates stopped moving, away from their true values.
SETTLED_ELSEWHERE = "settled elsewhere"
#: ``outcome``: the last segment's plant has no natural oscillation for this controller.
NO_ORBIT = "no natural oscillation"
#: An estimate "still moves" when it changes by more than this fraction of its scale over the last window.
DRIFT_BAND = 0.01


@dataclass
class SimSummary:
    """Figures of ``summary.json``.

    Attributes
    ----------
    final_estimates : dict
    true_values : dict or None
        What the estimates should reach in the last segment.
    settling_time : dict
        Per estimate, the time from which it stays within 5% of its true value (None if it
        does not by the end).  A true value of 0 (a ``delta`` entry) is measured against 5%
        of the largest true value of the same estimate group.
    amplitude, frequency : dict
        Of ``x1`` and (entrainment) the modal coordinate ``z_modal`` over the last cycles.
    segments : list of dict
    converged : bool
        The run ended entrained: on the natural orbit (all estimates settled, the
        oscillation amplitude within 5%) or on its mirror image.
    outcome : str
        :data:`ENTRAINED`, :data:`MIRROR`, :data:`COLLAPSED`, :data:`NOT_SETTLED`,
        :data:`SETTLED_ELSEWHERE` or :data:`NO_ORBIT`.
    diagnosis : dict
        The numbers behind ``outcome`` (see :func:`summarize`): ``window``, ``drift``,
        ``peak_amplitude``, ``x2_relation``, ``failed`` (one record per failed condition,
        each with a ``message``; empty when converged) and ``reason``.
    """

    mode: str
    final_estimates: dict
    true_values: dict | None
    settling_time: dict
    amplitude: dict
    frequency: dict
    segments: list
    converged: bool
    outcome: str = ENTRAINED
    diagnosis: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """JSON-ready dictionary."""
        return {
            "mode": self.mode,
            "converged": self.converged,
            "outcome": self.outcome,
            "final_estimates": self.final_estimates,
            "true_values": self.true_values,
            "settling_time": self.settling_time,
            "amplitude": self.amplitude,
            "frequency": self.frequency,
            "segments": self.segments,
            "diagnosis": self.diagnosis,
        }

    def failure_lines(self) -> list[str]:
        """One line per failed condition, then the outcome with its reason (empty when converged)."""
        if self.converged:
            return []
        d = self.diagnosis
        return [f"{f['condition']}: {f['message']}" for f in d.get("failed", [])] + \
            [f"NOT converged: {self.outcome}: {d.get('reason', '')}"]


def _scales(names, truth) -> dict:
    """Scale each estimate's errors are measured against: ``|truth|``, or for a true value of
    0 the largest ``|truth|`` of the group ``y2, y3...``; 1 without a truth."""
    if truth is None:
        return {k: 1.0 for k in names}
    group_scale = max(np.abs(truth[1:]).max(), 0.0) if truth.size > 1 else 0.0
    return {k: (abs(truth[i]) if truth[i] != 0 else group_scale) or 1.0 for i, k in enumerate(names)}


def _settle_all(res: SimResult, seg: Segment, truth=None) -> dict:
    truth = seg.truth if truth is None else truth
    if truth is None:
        return {k: None for k in res.estimate_names}
    sel = (res.t >= seg.t_start) & (res.t <= seg.t_end)
    scales = _scales(res.estimate_names, truth)
    return {name: settling_time(res.t[sel], res.column(name)[sel], truth[i], scale=scales[name])
            for i, name in enumerate(res.estimate_names)}


def _zdot(res: SimResult) -> np.ndarray | None:
    """Velocity of the signal ``x1`` tracks: ``z'`` of the input, or of the first modal coordinate."""
    if res.mode == "oscillator" and res.signal is not None:
        sg = res.signal
        return sg.amplitude * sg.omega * np.cos(sg.omega * res.t + sg.phase)
    if res.mode == "entrainment" and "t_in" in res.extra:
        return res.states[:, res.n:2 * res.n] @ np.asarray(res.extra["t_in"])[0]
    return None


def _x2_relation(res: SimResult, omega: float, sel) -> dict | None:
    """``max |x2 -+ z'/omega| / amplitude`` over ``sel``: 0 on the natural orbit (``natural``) or its mirror image.

    The natural orbit has ``x1 = a sin(omega t)``, ``x2 = a cos(omega t) = z'/omega``; the
    mirror orbit ``x2 = -z'/omega`` (:func:`_mirror`).
    """
    zdot = _zdot(res)
    if zdot is None or "x2" not in res.state_names or not omega > 0:
        return None
    x2, v = res.column("x2")[sel], zdot[sel] / omega
    a = res.amplitude if res.amplitude > 0 else 1.0
    return {"natural": float(np.abs(x2 - v).max() / a), "mirror": float(np.abs(x2 + v).max() / a)}


def _mirror(res: SimResult, seg: Segment, amplitude_ok: bool, relation: dict | None) -> bool:
    """Whether the run ended on the mirror image of the natural orbit.

    The symmetry: (3.17), (3.21) and (3.28) are unchanged by ``(x2, y1) -> (-x2, -y1)``.
    ``x1' = sigma x1 + y1 x2 + gamma (z - x1)`` keeps ``y1 x2``; ``x2' = -y1 x1 + sigma x2``
    turns into itself with both sides negated; so does ``y1' = eta x2 (z - x1)``;
    ``sigma``, ``y2' = kappa (alpha^2 - z^2 - x2^2)``, ``y3'`` and the force
    ``u = (y2, y3) y1 x2`` contain ``x2`` squared or in the product ``y1 x2``.  So the mirror
    image of every solution is a solution with the same plant motion ``z``, and the
    natural oscillation (3.22)/(3.31), which the thesis writes with ``y1 = omega > 0`` and
    ``x2 = z'/omega``, has the mirror orbit ``y1 = -omega``, ``x2 = -z'/omega``: the same
    entrainment of the plant (the same ``u``), as stable as the natural orbit (the map is a
    linear change of variables, so the Floquet multipliers are the same).  A run whose
    frequency estimate starts negative can end there.
    """
    if seg.truth is None or "y1" not in res.estimate_names or relation is None or not amplitude_ok:
        return False
    flipped = seg.truth.copy()
    flipped[res.estimate_names.index("y1")] *= -1
    settled = _settle_all(res, seg, flipped)
    return all(v is not None for v in settled.values()) and relation["mirror"] <= BAND


def _window(res: SimResult, seg: Segment, cycles: int) -> float:
    """Length of the last window: ``cycles`` periods of the true (else the final estimated)
    frequency, at most half of the last segment."""
    length = seg.t_end - seg.t_start
    omega = abs(seg.truth[0]) if seg.truth is not None else abs(float(res.column(res.estimate_names[0])[-1]))
    w = cycles * 2 * np.pi / omega if omega > 0 else 0.2 * length
    return float(min(w, 0.5 * length))


def _fmt(v) -> str:
    return "none" if v is None else f"{v:.4g}"


def _diagnose(res: SimResult, settle: dict, amp: dict, key: str, cycles: int) -> tuple[str, dict]:
    """Outcome of the run and the numbers behind it (:func:`summarize`)."""
    seg = res.segments[-1]
    names = res.estimate_names
    truth = seg.truth
    window = _window(res, seg, cycles)
    sel = (res.t >= seg.t_start) & (res.t >= res.t[-1] - window)
    scales = _scales(names, truth)
    est = {k: res.column(k)[sel] for k in names}
    drift = {k: float(v[-1] - v[0]) for k, v in est.items()}
    sig = res.z_modal if key == "z_modal" else res.column("x1") if "x1" in res.state_names else res.states[:, 0]
    peak = float(0.5 * (sig[sel].max() - sig[sel].min()))
    omega = abs(float(truth[0])) if truth is not None else None
    relation = _x2_relation(res, omega, sel) if omega else None
    alpha = res.amplitude
    amplitude_ok = amp.get(key) is not None and abs(amp[key] - alpha) <= BAND * alpha

    failed = []
    if truth is None:
        failed.append({"condition": "natural oscillation", "message": "the plant of the last segment "
                       f"(from t = {seg.t_start:g}) has no natural oscillation for this controller (its mode shape "
                       "is not a mode of the plant), so the estimates have no true values"})
    else:
        for i, k in enumerate(names):
            if settle[k] is None:
                v, tv = float(est[k][-1]), float(truth[i])
                failed.append({"condition": k, "value": v, "true_value": tv, "drift": drift[k],
                               "message": f"ended at {v:.6g}, true value {tv:.6g} (not within 5%: error "
                                          f"{abs(v - tv) / scales[k]:.3g} of {scales[k]:.4g}); change over the "
                                          f"last {window:.4g} s {drift[k]:+.3g}"})
    if not amplitude_ok:
        failed.append({"condition": "amplitude", "value": amp.get(key), "true_value": alpha, "peak": peak,
                       "message": f"{key} amplitude over the last cycles {_fmt(amp.get(key))} "
                                  f"({'no oscillation: fewer than two zero crossings, ' if amp.get(key) is None else ''}"
                                  f"peak {peak:.4g} over the last {window:.4g} s), should be {alpha:g} within 5%"})

    y1 = est.get("y1", est[names[0]])
    y1_max = float(np.abs(y1).max())
    moving = {k: d for k, d in drift.items() if abs(d) > DRIFT_BAND * scales[k]}
    if not failed:
        outcome, reason = ENTRAINED, "on the natural orbit"
    elif truth is not None and _mirror(res, seg, amplitude_ok, relation):
        outcome, failed = MIRROR, []
        reason = (f"y1 -> {float(y1[-1]):.6g} = -omega, x2 = -z'/omega within {relation['mirror']:.2g} of the "
                  f"amplitude: the mirror image of the natural orbit (the equations are symmetric in (x2, y1) -> "
                  f"(-x2, -y1)), the same plant oscillation")
    elif (omega and y1_max <= BAND * omega) or peak <= BAND * alpha:
        outcome = COLLAPSED
        parts = []
        if omega and y1_max <= BAND * omega:
            parts.append(f"y1 -> 0 (|y1| <= {y1_max:.3g} over the last {window:.4g} s, omega = {omega:.4g})")
        if peak <= BAND * alpha:
            parts.append(f"the oscillation died out ({key} peak amplitude {peak:.3g} over the last {window:.4g} s, "
                         f"alpha = {alpha:g})")
        reason = " and ".join(parts)
    elif truth is None:
        outcome, reason = NO_ORBIT, failed[0]["message"]
    elif moving:
        outcome = NOT_SETTLED
        reason = "still moving at the end: " + ", ".join(
            f"{k} changed by {d:+.3g} over the last {window:.4g} s" for k, d in moving.items()) + \
            f" (more than {100 * DRIFT_BAND:g}% of its scale); a longer t_end may settle"
    else:
        outcome = SETTLED_ELSEWHERE
        reason = (f"the estimates changed by less than {100 * DRIFT_BAND:g}% of their scale over the last "
                  f"{window:.4g} s, away from their true values")
    diagnosis = {"window": window, "drift": drift, "peak_amplitude": {key: peak}, "x2_relation": relation,
                 "failed": failed, "reason": reason}
    return outcome, diagnosis


def summarize(res: SimResult, cycles: int = 5) -> SimSummary:
    """Final estimates, 5% settling times, amplitude and frequency of the last cycles, and what happened.

    ``outcome`` (with ``diagnosis``, the numbers behind it) is, for the last segment:

    * :data:`ENTRAINED`: every estimate within 5% of its true value to the end and the
      oscillation (``z_modal``, or ``x1`` without a plant) at the requested amplitude
      within 5% (``converged``);
    * :data:`MIRROR`: the same on the mirror orbit ``y1 = -omega``, ``x2 = -z'/omega``,
      checked as ``max |x2 + z'/omega| <= 5%`` of the amplitude over the last window
      (``converged``; see :func:`_mirror` for the symmetry);
    * :data:`COLLAPSED`: ``|y1| <= 5%`` of ``omega`` throughout the last window, or the
      oscillation's peak amplitude there ``<= 5%`` of the requested one;
    * :data:`NO_ORBIT`: the last segment's plant has no natural oscillation;
    * :data:`NOT_SETTLED`: some estimate changed over the last window by more than
      :data:`DRIFT_BAND` of its scale (``drift``);
    * :data:`SETTLED_ELSEWHERE`: none of these.

    The last window is ``cycles`` periods of the true frequency, at most half the last segment.
    """
    segs = []
    for seg in res.segments:
        sel = (res.t >= seg.t_start) & (res.t <= seg.t_end)
        segs.append({
            "t_start": seg.t_start,
            "t_end": seg.t_end,
            "true_values": None if seg.truth is None else dict(zip(res.estimate_names, seg.truth.tolist())),
            "estimates_at_end": {k: float(res.column(k)[sel][-1]) for k in res.estimate_names},
            "settling_time": _settle_all(res, seg),
        })
    last = res.segments[-1]
    sel = res.t >= last.t_start
    amp, freq = {}, {}
    signals = {"x1": res.states[:, 0]} if res.mode != "entrainment" else {"x1": res.column("x1")}
    if res.z_modal is not None:
        signals["z_modal"] = res.z_modal
    for key, sig in signals.items():
        cyc = last_cycles(res.t[sel], sig[sel], cycles)
        amp[key] = None if cyc is None else cyc.amplitude
        freq[key] = None if cyc is None else cyc.frequency
    settle = segs[-1]["settling_time"]
    key = "z_modal" if res.z_modal is not None else "x1"
    outcome, diagnosis = _diagnose(res, settle, amp, key, cycles)
    return SimSummary(
        mode=res.mode,
        final_estimates={k: float(v[-1]) for k, v in res.estimates.items()},
        true_values=segs[-1]["true_values"],
        settling_time=settle,
        amplitude=amp,
        frequency=freq,
        segments=segs,
        converged=outcome in (ENTRAINED, MIRROR),
        outcome=outcome,
        diagnosis=diagnosis,
    )


# ----------------------------------------------------------------------------- spec
def controller_from_spec(spec) -> ControllerModel:
    """The entrainment controller of a spec (``[aho]`` with ``mode = "entrainment"``).

    For ``n > 1`` the modal transform is computed from ``[plant]`` and its ``mode_shape``
    (default: the lowest mode).
    """
    spec.require("aho")
    M, D, K = _spec_plant_entrainment(spec)
    n = spec.plant.n
    g = choose_aho(spec).gains
    try:
        transform = modal_transform(M, D, K, spec.plant.mode_shape) if n > 1 else None
        return entrainment_controller(n, g["amplitude"], g["mu"], g["gamma"], g["eta"], g["kappa"], g["zeta"],
                                      transform=transform)
    except SpecError as exc:
        raise SpecError(f"{spec.source}: {exc}") from None


def oscillator_from_spec(spec) -> tuple[OscillatorModel, Signal]:
    """The adaptive oscillator (3.17) of a spec and its input signal ``[input]``."""
    spec.require("aho", "input", hint="aho oscillator mode needs [input]")
    g = choose_aho(spec).gains
    try:
        model = adaptive_oscillator(g["mu"], g["gamma"], g["eta"], g["kappa"])
    except SpecError as exc:
        raise SpecError(f"{spec.source}: {exc}") from None
    return model, Signal(spec.input.amplitude, spec.input.omega, spec.input.phase)


def _vec(spec, key: str, value, size, default) -> np.ndarray:
    if value is None:
        return np.asarray(default, dtype=float)
    value = np.asarray(value, dtype=float).ravel()
    sizes = size if isinstance(size, tuple) else (size,)
    if value.size not in sizes:
        raise SpecError(f"{spec.source}: [simulation].{key}: must have {' or '.join(map(str, sizes))} entries "
                        f"(got {value.size})")
    return value


def initial_state(spec, n: int | None) -> np.ndarray:
    """Initial state from ``[simulation]`` with defaults.

    Defaults: ``z0 = zdot0 = 0``, ``x0 = (0, alpha)`` (``(0, 1)`` for the oscillator),
    ``y0 = (omega, 0, 0...)`` for entrainment (the design plant's natural frequency of the
    entrained mode and no damping compensation yet: the generated C's ``<name>_init``, see
    :func:`cpgdesign.design.aho.choose.default_initial_state`) and ``(1, 1)`` for the
    oscillator.  ``y0`` of an ``n``-DOF entrainment may omit ``y3`` (then 0).
    """
    sim = spec.simulation
    get = (lambda k: getattr(sim, k)) if sim is not None else (lambda k: None)
    if n is None:  # oscillator
        for key in ("z0", "zdot0"):
            if get(key) is not None:
                raise SpecError(f"{spec.source}: [simulation].{key}: not used in oscillator mode (no plant)")
        x0 = _vec(spec, "x0", get("x0"), 2, [0.0, 1.0])
        y0 = _vec(spec, "y0", get("y0"), 2, [1.0, 1.0])
        return np.concatenate([x0, y0])
    alpha = spec.aho.amplitude
    z0 = _vec(spec, "z0", get("z0"), n, np.zeros(n))
    zd0 = _vec(spec, "zdot0", get("zdot0"), n, np.zeros(n))
    x0 = _vec(spec, "x0", get("x0"), 2, [0.0, alpha])
    scales = choose_aho(spec).scales
    y0 = _vec(spec, "y0", get("y0"), (2, n + 1) if n > 1 else 2, np.r_[scales.omega, np.zeros(n)])
    y0 = np.concatenate([y0, np.zeros(n + 1 - y0.size)])
    return np.concatenate([z0, zd0, x0, y0])


def simulate_spec(spec) -> SimResult:
    """Run the simulation a spec asks for (``[aho].mode``, ``[simulation]``, ``[[plant_schedule]]``)."""
    spec.require("aho")
    sim = spec.simulation
    if spec.aho.mode == "oscillator":
        model, signal = oscillator_from_spec(spec)
        t_end = sim.t_end if sim is not None else 50 * 2 * np.pi / signal.omega
        return simulate_oscillator(model, signal, initial_state(spec, None), t_end)
    controller = controller_from_spec(spec)
    M, D, K = _spec_plant_entrainment(spec)
    schedule = [(0.0, M, D, K)] + [(e.t, e.M, e.D, e.K) for e in spec.plant_schedule if e.t > 0]
    if spec.plant_schedule and spec.plant_schedule[0].t == 0:
        e = spec.plant_schedule[0]
        schedule[0] = (0.0, e.M, e.D, e.K)
    t_end = choose_aho(spec).choices["t_end"]["value"]  # [simulation].t_end, else the horizon rule
    return simulate_entrainment(controller, schedule, initial_state(spec, controller.n), t_end)


def trajectory_columns(res: SimResult) -> list:
    """Column names of ``trajectory.csv`` (docs/commands.md): ``t, z1..zn, x1, x2, y1, y2, y3_i``."""
    names = ["t"] + [f"z{i + 1}" for i in range(res.n)]
    return names + ["x1", "x2", "y1", "y2"] + [f"y3_{i + 1}" for i in range(max(res.n - 1, 0))]


