"""The validated spec's objects: :class:`Spec` and one frozen dataclass per table.

:func:`~cpgdesign.design.spec.parse.load_spec` builds them (every field checked once); every
later stage reads them.  All names here are importable from :mod:`cpgdesign.design.spec.parse`
as well.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.schedule import PlantPhase

__all__ = [
    "Uncertainty",
    "UNCERTAIN_NAMES",
    "Plant",
    "Target",
    "Human",
    "RIOParams",
    "AHOParams",
    "InputSignal",
    "Simulation",
    "ScheduleEntry",
    "Spec",
]


@dataclass(frozen=True)
class Plant:
    """Mechanical plant ``M z'' + D z' + K z = v + u`` (eq. 1, thesis 2.21).

    Attributes
    ----------
    M, D, K : ndarray, shape (n, n)
        Mass, damping and stiffness matrices (1 x 1 for the 1-DOF form).
    mode_shape : ndarray of shape (n,) or None
        Mode an AHO entrains to (thesis 3.26), if given.
    """

    M: np.ndarray
    D: np.ndarray
    K: np.ndarray
    mode_shape: np.ndarray | None = None

    @property
    def n(self) -> int:
        """Number of degrees of freedom."""
        return self.M.shape[0]

    def _scalar(self, mat: np.ndarray, what: str) -> float:
        if self.n != 1:
            raise SpecError(f"[plant]: {what} is defined for a 1-DOF plant only (this plant has {self.n} DOF)")
        return float(mat[0, 0])

    @property
    def m(self) -> float:
        """Mass of a 1-DOF plant."""
        return self._scalar(self.M, "m")

    @property
    def d(self) -> float:
        """Damping of a 1-DOF plant."""
        return self._scalar(self.D, "d")

    @property
    def k(self) -> float:
        """Stiffness of a 1-DOF plant."""
        return self._scalar(self.K, "k")


@dataclass(frozen=True)
class Target:
    """Human-intended oscillation ``z_d = amplitude sin(omega t + phase)`` (eq. 2, thesis 2.22)."""

    amplitude: np.ndarray
    omega: float
    phase: np.ndarray

    @property
    def a(self) -> float:
        """Amplitude of a 1-DOF target."""
        if self.amplitude.size != 1:
            raise SpecError("[target]: a scalar amplitude is defined for a 1-DOF target only")
        return float(self.amplitude[0])


@dataclass(frozen=True)
class Human:
    """Human motor control ``v = v_d + alpha (z' - z_d') + beta (z - z_d)`` (eq. 6)."""

    alpha: float
    beta: float


@dataclass(frozen=True)
class RIOParams:
    """Reciprocal-inhibition oscillator parameters (eqs. 7-8).

    Every value is ``None`` when the spec leaves it to the toolkit: ``mu`` and ``h`` to the
    design procedure's rules, ``delta`` and ``varpi`` to the choice of
    :mod:`cpgdesign.design.rio.choose`; ``floquet_margin`` (a scalar in ``[0, 1)``): the chosen
    or checked design's ``floquet_max + tol < 1 - floquet_margin`` (None: the default of
    :data:`cpgdesign.design.rio.choose.DEFAULT_FLOQUET_MARGIN`).
    For an n-DOF plant each may be an array of n per-mode values (thesis 2.26,
    Theorem 3); a scalar applies to every mode.  For a 1-DOF plant they are floats.
    """

    delta: float | np.ndarray | None = None
    varpi: float | np.ndarray | None = None
    mu: float | np.ndarray | None = None
    h: float | np.ndarray | None = None
    floquet_margin: float | None = None


@dataclass(frozen=True)
class AHOParams:
    """Adaptive Andronov-Hopf oscillator parameters (thesis 3.17, 3.21, 3.28)."""

    mode: str
    amplitude: float
    mu: float | None = None
    gamma: float | None = None
    eta: float | None = None
    kappa: float | None = None
    zeta: float | None = None


@dataclass(frozen=True)
class InputSignal:
    """External input of the oscillator mode: ``z = amplitude sin(omega t + phase)``."""

    amplitude: float
    omega: float
    phase: float = 0.0


@dataclass(frozen=True)
class Simulation:
    """Initial state and horizon of a simulation; arrays are ``None`` when absent."""

    t_end: float
    z0: np.ndarray | None = None
    zdot0: np.ndarray | None = None
    x0: np.ndarray | None = None
    y0: np.ndarray | None = None


#: The parameters an ``[uncertainty]`` box or subject may hold (``cpgdesign rio robust --box`` too).
UNCERTAIN_NAMES = ("alpha", "beta", "m", "d", "k", "omega")



@dataclass(frozen=True)
class Uncertainty:
    """The set of people and loads a robust RIO design must hold for (``[uncertainty]``).

    Attributes
    ----------
    box : dict of str to (float, float)
        Ranges of any of :data:`UNCERTAIN_NAMES` (in that order); the others at the spec's values.
    subjects : tuple of dict
        Listed people, ``{"name": str, "point": {name: value}}`` (missing names: the spec's values).
    delta : (float, float) or None
        The range of ``delta`` searched (None: ``[rio].delta / 20`` to ``[rio].delta``).
    varpi : tuple of float or None
        Candidate ``varpi`` (None: ``[rio].varpi`` only).
    min_human_power : float or None
        Smallest ratio of the human's mean power with the RIO to without it allowed over the set
        (0: no over-compensation; None: not bounded, reported).
    max_floquet : float or None
        Largest ``floquet_max`` allowed over the set, a stability margin (None: 1, less the
        design's Floquet tolerance).
    n : int
        Grid points per boxed parameter, end points included.
    """

    box: dict
    subjects: tuple = ()
    delta: tuple | None = None
    varpi: tuple | None = None
    min_human_power: float | None = None
    max_floquet: float | None = None
    n: int = 9


#: A ``[[plant_schedule]]`` entry: from time ``t`` on, the plant has matrices ``M, D, K``.
ScheduleEntry = PlantPhase


@dataclass(frozen=True)
class Spec:
    """A validated spec file.

    Tables that the file does not contain are ``None``; a command asks for the
    ones it needs with :meth:`require`.  ``notes`` are the one-line remarks of the parser
    (a number applied to every entry of an array key), each naming the file and the key;
    the command line prints them when the command succeeds.  ``label`` names a spec that has
    no file (``<spec>``, or the per-mode problem ``mode 2`` of an n-DOF RIO design).
    """

    name: str
    path: Path | None
    plant: Plant | None = None
    target: Target | None = None
    human: Human | None = None
    rio: RIOParams | None = None
    aho: AHOParams | None = None
    input: InputSignal | None = None
    simulation: Simulation | None = None
    plant_schedule: tuple[ScheduleEntry, ...] = field(default_factory=tuple)
    uncertainty: Uncertainty | None = None
    notes: tuple[str, ...] = ()
    label: str = "<spec>"

    @property
    def source(self) -> str:
        """File name used in messages (``label``, the ``source`` given to :func:`parse_spec`, without a file)."""
        return str(self.path) if self.path is not None else self.label

    def require(self, *tables: str, hint: str = "") -> None:
        """Raise :class:`SpecError` naming the first missing table.

        Parameters
        ----------
        *tables : str
            Table names, e.g. ``"plant", "target", "human", "rio"``.
        hint : str, optional
            Appended to the message (e.g. which command needs the table).
        """
        for t in tables:
            if getattr(self, t) is None:
                extra = f" ({hint})" if hint else ""
                raise SpecError(f"{self.source}: missing table [{t}]{extra}")

    def require_single_dof(self, what: str) -> None:
        """Raise :class:`SpecError` unless the plant is 1-DOF."""
        self.require("plant")
        if self.plant.n != 1:
            raise SpecError(
                f"{self.source}: [plant]: {what} needs a 1-DOF plant (m, d, k); this plant has {self.plant.n} DOF"
            )

