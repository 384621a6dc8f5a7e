"""The one time-segment type: from time ``t`` on, the plant is ``M z'' + D z' + K z = v + u``.

The spec's ``[[plant_schedule]]`` entries, the AHO's entrainment runs over a changing load and
the verification's scenario phases (which add the human gains and the controller switch) are
all :class:`PlantPhase` objects.  A phase unpacks as ``t, M, D, K``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PlantPhase", "as_phases"]


@dataclass(frozen=True)
class PlantPhase:
    """From time ``t`` (s) on the plant has the matrices ``M, D, K`` (n x n)."""

    t: float
    M: np.ndarray
    D: np.ndarray
    K: np.ndarray

    def __iter__(self):
        """``t, M, D, K`` (so a phase unpacks like the tuple it replaces)."""
        return iter((self.t, self.M, self.D, self.K))

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return int(np.shape(self.M)[0])


def as_phases(schedule) -> list[PlantPhase]:
    """Phases from ``PlantPhase`` objects or ``(t, M, D, K)`` tuples (matrices as 2-D float arrays)."""
    out = []
    for t, M, D, K in schedule:
        out.append(PlantPhase(float(t), *(np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))))
    return out
