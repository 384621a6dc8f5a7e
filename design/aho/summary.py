"""The ``summary.json`` figures of an AHO simulation (:func:`summarize`): final estimates, 5% settling times,
amplitude and frequency of the last cycles, and the outcome of the run with the numbers behind it.

Every public name here is importable from :mod:`cpgdesign.design.aho.simulate` as well.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from cpgdesign.design.aho.simulate import Segment, SimResult

__all__ = [
    "BAND",
    "settling_time",
    "Cycles",
    "last_cycles",
    "ENTRAINED",
    "MIRROR",
    "COLLAPSED",
    "NOT_SETTLED",
    "SETTLED_ELSEWHERE",
    "NO_ORBIT",
    "DRIFT_BAND",
    "SimSummary",
    "summarize",
]

#: Relative band of "converged" used throughout (issue 4: "within 5%").
BAND = 0.05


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
