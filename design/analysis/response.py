"""The one time-response type: sampled times and named signals (python-control's ``TimeResponseData`` in spirit).

Every simulation of the toolkit returns a :class:`TimeResponse` subclass: the AHO runs
(:class:`cpgdesign.design.aho.simulate.SimResult`), the n-DOF RIO closed loop
(:class:`cpgdesign.design.rio.modal.orbit.Simulation`) and the co-simulated loop of the
verification (:class:`cpgdesign.verification.cosim.LoopResult`).  A subclass names its signals
(:meth:`TimeResponse.signal_names`); the base gives the common access: a signal by name, the
samples of a time window, and the samples as a table.  Plotting is at the edge (figures/).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["TimeResponse", "WINDOW_TOL"]

#: Slack of a time window's ends (s): samples at ``t0 - WINDOW_TOL`` .. ``t1 + WINDOW_TOL`` belong to it.
WINDOW_TOL = 1e-12


@dataclass
class TimeResponse:
    """Samples ``t`` (N,) of a simulation and its named signals (each (N,) or (N, k))."""

    t: np.ndarray

    def signal_names(self) -> tuple[str, ...]:
        """Names :meth:`series` accepts (subclasses list their arrays)."""
        return ()

    def series(self, name: str) -> np.ndarray:
        """The time course of one signal by name."""
        if name not in self.signal_names():
            raise KeyError(f"{type(self).__name__}: no signal {name!r} (has {', '.join(self.signal_names())})")
        return np.asarray(getattr(self, name))

    @property
    def samples(self) -> int:
        """Number of samples N."""
        return int(np.size(self.t))

    def window(self, t0: float, t1: float, closed: bool = True) -> np.ndarray:
        """Boolean mask of the samples with ``t0 <= t <= t1`` (``t < t1`` when not ``closed``), ends within
        :data:`WINDOW_TOL`."""
        t = np.asarray(self.t)
        upper = (t <= t1 + WINDOW_TOL) if closed else (t < t1 - WINDOW_TOL)
        return (t >= t0 - WINDOW_TOL) & upper

    def table(self, names=None) -> tuple[list[str], np.ndarray]:
        """``(columns, data)``: ``t`` and the named signals as columns (a k-column signal as ``name_1..name_k``)."""
        cols, data = ["t"], [np.asarray(self.t, dtype=float)[:, None]]
        for name in (self.signal_names() if names is None else names):
            v = np.asarray(self.series(name), dtype=float)
            v = v.reshape(v.shape[0], -1)
            cols += [name] if v.shape[1] == 1 else [f"{name}_{i + 1}" for i in range(v.shape[1])]
            data.append(v)
        return cols, np.hstack(data)
