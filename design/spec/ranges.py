"""The numeric ranges of a spec (docs/spec.md, "Numeric ranges"): each value relative to the spec's
own scales, where the probed numerics still work.

:func:`_rio_ranges` checks ``[rio]``, ``[plant]`` and ``[human]`` against ``omega = [target].omega``
and the plant's mass, :func:`_aho_ranges` ``[aho]``, the entrained plants and ``[simulation]``
against the natural frequency and the amplitude.
"""

from __future__ import annotations

import math

import numpy as np

from cpgdesign.design.spec.objects import AHOParams, Human, InputSignal, Plant, RIOParams, Simulation, Target
from cpgdesign.design.spec.values import _Ctx

__all__ = ["RANGES"]

#: The ranges of docs/spec.md "Numeric ranges", relative to the spec's own scales: name -> (low, high),
#: ``None`` for no bound.  Each is a dimensionless group; the limits are where the probed numerics
#: (the Routh verdicts of (27) against 80-digit arithmetic, the RK4 orbits and Floquet multipliers of
#: the RIO design, CVODES in the AHO commands) still work, with a decade or more of margin.
RANGES = {
    # [rio] with [plant] and [target]: omega = [target].omega, m = the plant's mass.
    "varpi/omega": (1e-3, 1e3),
    "delta/(m omega)": (1e-3, 1e3),
    "d/(m omega)": (None, 1e3),
    "k/(m omega^2)": (None, 1e4),
    "mu": (None, 100.0),
    # [aho]: omega0 = [input].omega (oscillator) or the entrained natural frequency; A = the amplitude.
    "mu A^2/omega0": (1e-8, 1e4),
    "gamma/omega0": (None, 1e6),
    "eta A^2/omega0^2": (None, 1e3),
    "kappa A/omega0": (None, 1e6),
    "kappa A^2/omega0^2": (None, 1e2),
    "zeta A^2/omega0^2": (None, 1e3),
    "d/(m omega0)": (None, 1e4),
    "omega_max/omega0": (None, 1e3),
    "t_end omega0/(2 pi)": (None, 1e4),
    "|state|/scale": (None, 1e3),
}



def _in_range(ctx: _Ctx, where: str, group: str, value: float, scales: str, low: bool = True) -> None:
    """Refuse ``value`` of the dimensionless ``group`` outside :data:`RANGES` (``low``: check the lower bound)."""
    lo, hi = RANGES[group]
    lo = lo if low else None
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        bound = f"<= {hi:g}" if lo is None else f">= {lo:g}" if hi is None else f"in [{lo:g}, {hi:g}]"
        raise ctx.fail(where, f"{group} = {value:.3g} must be {bound} ({scales}; the numerics are not checked "
                              "beyond, docs/spec.md, Numeric ranges)")


def _rates(M: np.ndarray, A: np.ndarray) -> np.ndarray:
    """Moduli of the eigenvalues of ``M^-1 A`` (the plant's rates per unit mass), largest first."""
    ev = np.abs(np.linalg.eigvals(np.linalg.solve(M, A)))
    return np.sort(ev)[::-1]


def _rio_ranges(ctx: _Ctx, plant: Plant, target: Target, human: Human | None, rio: RIOParams) -> None:
    """Ranges of [rio], [plant] and [human] relative to omega = [target].omega and the plant's mass."""
    w = target.omega
    if plant.n == 1:
        m, d_rate, k_rate, d_key, k_key = plant.m, plant.d / plant.m, plant.k / plant.m, "d", "k"
        m_delta = m
    else:
        m = float(np.min(np.linalg.eigvalsh(plant.M)))
        d_rate, k_rate, d_key, k_key = _rates(plant.M, plant.D)[0], _rates(plant.M, plant.K)[0], "D", "K"
        m_delta = 1.0  # the modal plant of each mode has unit mass (thesis 2.25)
    scales = "omega = [target].omega, m = [plant] mass"
    _in_range(ctx, f"[plant].{d_key}", "d/(m omega)", d_rate / w, scales)
    _in_range(ctx, f"[plant].{k_key}", "k/(m omega^2)", k_rate / w**2, scales)
    if human is not None:
        _in_range(ctx, "[human].alpha", "d/(m omega)", abs(human.alpha) / (m * w), scales + ", for |alpha|")
        _in_range(ctx, "[human].beta", "k/(m omega^2)", abs(human.beta) / (m * w**2), scales + ", for |beta|")
    for key, group in (("delta", "delta/(m omega)"), ("varpi", "varpi/omega"), ("mu", "mu")):
        vals = getattr(rio, key)
        if vals is None:
            continue
        arr = np.atleast_1d(np.asarray(vals, dtype=float))
        for i, v in enumerate(arr):
            where = f"[rio].{key}" + (f"[{i}]" if arr.size > 1 or isinstance(vals, np.ndarray) else "")
            value = v / (m_delta * w) if key == "delta" else v / w if key == "varpi" else v
            _in_range(ctx, where, group, value, "the inhibition strength" if key == "mu" else scales)


def _natural_frequency(M: np.ndarray, K: np.ndarray, shape: np.ndarray | None) -> float | None:
    """The natural frequency an AHO entrains to (the mode shape's, else the lowest), or None if not > 0."""
    if shape is not None:
        lam = float(shape @ K @ shape) / float(shape @ M @ shape)
    else:
        lam = float(np.min(np.real(np.linalg.eigvals(np.linalg.solve(M, K)))))
    return math.sqrt(lam) if lam > 0 else None


def _aho_ranges(ctx: _Ctx, aho: AHOParams, plant: Plant | None, inp: InputSignal | None,
                sim: Simulation | None, schedule: tuple) -> None:
    """Ranges of [aho], the entrained plant(s) and [simulation] relative to omega0 and the amplitude A."""
    oscillator = aho.mode == "oscillator"
    if oscillator:
        if inp is None:
            return
        phases = [(None, inp.omega)]
        A, scales = inp.amplitude, "omega0 = [input].omega, A = [input].amplitude"
    else:
        if plant is None:
            return
        parts = [("[plant]", plant.M, plant.D, plant.K)] + [
            (f"[[plant_schedule]][{i}]", e.M, e.D, e.K) for i, e in enumerate(schedule)]
        phases = []
        for where, M, D, K in parts:
            w0 = _natural_frequency(M, K, plant.mode_shape)
            if w0 is None:
                continue  # no natural oscillation: aho simulate / aho design refuse this plant themselves
            n = M.shape[0]
            suffix = "" if n > 1 else " (m, d, k)"
            scales_p = f"omega0 = the natural frequency of {where}{suffix}"
            _in_range(ctx, f"{where}.{'D' if n > 1 else 'd'}", "d/(m omega0)", _rates(M, D)[0] / w0, scales_p)
            if n > 1:
                _in_range(ctx, f"{where}.K", "omega_max/omega0", math.sqrt(_rates(M, K)[0]) / w0, scales_p)
            phases.append((where, w0))
        if not phases:
            return
        A, scales = aho.amplitude, "omega0 = the entrained natural frequency, A = [aho].amplitude"
    for _, w0 in phases:  # a gain left out is chosen by design/aho/choose.py, in range by construction
        if aho.mu is not None:
            _in_range(ctx, "[aho].mu", "mu A^2/omega0", aho.mu * A**2 / w0, scales, low=not oscillator)
        if aho.gamma is not None:
            _in_range(ctx, "[aho].gamma", "gamma/omega0", aho.gamma / w0, scales)
        if aho.eta is not None:
            _in_range(ctx, "[aho].eta", "eta A^2/omega0^2", aho.eta * A**2 / w0**2, scales)
        if aho.kappa is None:
            pass
        elif oscillator:
            _in_range(ctx, "[aho].kappa", "kappa A/omega0", aho.kappa * A / w0, scales)
        else:
            _in_range(ctx, "[aho].kappa", "kappa A^2/omega0^2", aho.kappa * A**2 / w0**2, scales)
            if aho.zeta is not None and plant.n > 1:
                _in_range(ctx, "[aho].zeta", "zeta A^2/omega0^2", aho.zeta * A**2 / w0**2, scales)
    if sim is None:
        return
    w_hi = max(w0 for _, w0 in phases)
    w_lo = min(w0 for _, w0 in phases)
    _in_range(ctx, "[simulation].t_end", "t_end omega0/(2 pi)", sim.t_end * w_hi / (2 * math.pi), scales)
    state = {"z0": A, "zdot0": A * w_hi, "x0": A}
    for key, scale in state.items():
        arr = getattr(sim, key)
        if arr is not None:
            _in_range(ctx, f"[simulation].{key}", "|state|/scale", float(np.max(np.abs(arr))) / scale,
                      f"{scales}; the scale of {key} is " + {"z0": "A", "zdot0": "A omega0", "x0": "A"}[key])
    if sim.y0 is not None:
        y = np.abs(sim.y0)
        _in_range(ctx, "[simulation].y0", "|state|/scale", float(y[0]) / w_lo,
                  f"{scales}; y1 estimates a frequency, its scale is omega0")
        if y.size > 1:
            rest = float(np.max(y[1:])) / (A if oscillator else w_hi)
            _in_range(ctx, "[simulation].y0", "|state|/scale", rest,
                      f"{scales}; the scale of y2 is " + ("A" if oscillator else "omega0 (a damping estimate)"))

