"""Adaptive AHO (3.17) against Hebbian frequency learning (3.34), thesis sec. 3.6.1 / Fig 3.2.

Both oscillators learn the frequency of ``z = cos(30 t)`` from the thesis's initial states:
AHO ``mu = 1, gamma = 10, eta = 50, kappa = 2``, ``x(0) = (0, 1)``, ``y(0) = (40, 2)``;
Hebbian ``x(0) = (0, 1)``, ``omega_est(0) = 40`` for ``epsilon`` in
``{0.4, 0.6, 0.8, 1, 100}``.

For each run the frequency estimate is averaged over one input period (the Hebbian
estimate ripples at the input frequency) and reported as

* ``convergence_time``: from when the averaged estimate stays within 5% of its *own*
  initial distance to its steady-state value (how fast learning settles, whatever it
  settles to);
* ``time_to_1pct``: from when it stays within 1% of the true frequency (None if never);
* ``steady_error``: steady-state value minus the true frequency (mean over the last 10%
  of the horizon) and ``ripple``: peak-to-peak of the raw estimate there.

The thesis's claim (sec. 3.6.1): for (3.34) the larger ``epsilon``, the faster the
convergence but the larger the steady-state error; the AHO has no such trade-off.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cpgdesign.design.models.aho import adaptive_oscillator, hebbian_oscillator
from cpgdesign.design.aho.simulate import SimResult, Signal, settling_time, simulate_hebbian, simulate_oscillator

__all__ = [
    "THESIS_EPSILONS",
    "CompareRow",
    "Comparison",
    "learning_figures",
    "compare",
    "format_table",
]

THESIS_EPSILONS = (0.4, 0.6, 0.8, 1.0, 100.0)
#: sec. 3.6.1: input, AHO gains and initial states, Hebbian initial state.
THESIS_SIGNAL = Signal(amplitude=1.0, omega=30.0, phase=np.pi / 2)  # cos(30 t)
THESIS_AHO = {"mu": 1.0, "gamma": 10.0, "eta": 50.0, "kappa": 2.0}
THESIS_AHO_X0 = (0.0, 1.0, 40.0, 2.0)
THESIS_HEBBIAN_X0 = (0.0, 1.0, 40.0)


@dataclass
class CompareRow:
    """Learning figures of one oscillator run (see module docstring)."""

    kind: str
    epsilon: float | None
    convergence_time: float | None
    time_to_1pct: float | None
    steady_value: float
    steady_error: float
    ripple: float
    result: SimResult

    @property
    def label(self) -> str:
        """Legend label."""
        return "AHO (3.17)" if self.kind == "aho" else f"Hebbian eps = {self.epsilon:g}"


@dataclass
class Comparison:
    """All rows of the comparison and the settings used."""

    omega: float
    rows: list
    horizon: float
    short_horizon: float


def _period_average(t, x, period):
    dt = t[1] - t[0]
    k = max(int(round(period / dt)), 1)
    kernel = np.ones(k) / k
    avg = np.convolve(x, kernel, mode="valid")
    return t[k - 1:], avg


def learning_figures(t, estimate, omega: float, kind: str, epsilon, result) -> CompareRow:
    """Reduce a frequency-estimate time course to the figures of a :class:`CompareRow`."""
    ta, wa = _period_average(np.asarray(t), np.asarray(estimate), 2 * np.pi / omega)
    tail = ta >= ta[-1] - 0.1 * (ta[-1] - ta[0])
    ss = float(wa[tail].mean())
    raw_tail = np.asarray(t) >= ta[-1] - 0.1 * (ta[-1] - ta[0])
    dist0 = abs(estimate[0] - ss)
    conv = settling_time(ta, wa, ss, band=0.05, scale=dist0) if dist0 > 0 else 0.0
    return CompareRow(
        kind=kind, epsilon=epsilon, convergence_time=conv,
        time_to_1pct=settling_time(ta, wa, omega, band=0.01),
        steady_value=ss, steady_error=ss - omega,
        ripple=float(np.ptp(np.asarray(estimate)[raw_tail])), result=result,
    )


def compare(epsilons=THESIS_EPSILONS, t_end: float = 3000.0, aho_t_end: float = 20.0, dt: float = 0.005,
            signal: Signal = THESIS_SIGNAL) -> Comparison:
    """Run the AHO and the Hebbian oscillator for each ``epsilon`` on ``signal``.

    Parameters
    ----------
    epsilons : sequence of float
    t_end : float
        Horizon of the Hebbian runs (``epsilon = 0.4`` needs about 2200 s to come within
        5% of 30 rad/s); runs with ``epsilon >= 10`` use ``aho_t_end``.
    aho_t_end : float
        Horizon of the AHO run (and of the large-``epsilon`` runs).
    dt : float
        Output step (the estimates are averaged over one input period on this grid).
    """
    w = signal.omega
    aho = adaptive_oscillator(**THESIS_AHO)
    res = simulate_oscillator(aho, signal, THESIS_AHO_X0, aho_t_end, dt=dt)
    rows = [learning_figures(res.t, res.column("y1"), w, "aho", None, res)]
    for eps in epsilons:
        horizon = aho_t_end if eps >= 10 else t_end
        r = simulate_hebbian(hebbian_oscillator(eps), signal, THESIS_HEBBIAN_X0, horizon, dt=dt)
        rows.append(learning_figures(r.t, r.column("omega_est"), w, "hebbian", float(eps), r))
    return Comparison(omega=w, rows=rows, horizon=t_end, short_horizon=aho_t_end)


def _fmt(v, spec=".4g"):
    return "never" if v is None else format(v, spec)


def format_table(comp: Comparison) -> str:
    """Plain-text table of the comparison."""
    head = f"{'oscillator':<22}{'conv. time [s]':>16}{'within 1% [s]':>16}{'ss error [rad/s]':>18}{'ripple':>10}"
    lines = [head, "-" * len(head)]
    for r in comp.rows:
        lines.append(f"{r.label:<22}{_fmt(r.convergence_time):>16}{_fmt(r.time_to_1pct):>16}"
                     f"{r.steady_error:>18.3e}{r.ripple:>10.3g}")
    return "\n".join(lines)


