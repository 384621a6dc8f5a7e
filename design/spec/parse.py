"""Spec files: load and validate the TOML spec of docs/spec.md.

A spec is the single upstream object every later stage receives.  Loading
checks every field once (type, finiteness, sign, shape, symmetry, definiteness)
and raises :class:`~cpgdesign.design.errors.SpecError` with a one-line message
that names the file and the field.  Which tables a command needs is checked by
that command with :meth:`Spec.require`.

Examples
--------
>>> spec = load_spec("design/spec/examples/physical_load.toml")   # doctest: +SKIP
>>> spec.plant.m, spec.rio.delta                              # doctest: +SKIP
(1.18, 25.0)
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from cpgdesign.design.models.schedule import PlantPhase
from cpgdesign.design.errors import SpecError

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
    "load_spec",
    "parse_spec",
    "NAME_PATTERN",
    "C_KEYWORDS",
    "C_HEADER_NAMES",
    "name_problem",
    "MAX_MAGNITUDE",
    "MIN_MAGNITUDE",
    "MAX_DEPTH",
    "RANGES",
]

#: A spec name becomes a C identifier prefix: nothing else is accepted.
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]{0,31}")

# C99 keywords (and a few reserved words of common toolchains): ``name`` is
# used bare in generated comments and as a prefix, never alone as an
# identifier, but a keyword name would still be a trap for users' own code.
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while asm".split()
)

#: Standard C headers (C99 and the POSIX ones a target toolchain ships): the generated
#: files are ``<name>.h`` / ``<name>.c``, so a name like ``math`` would hide ``<math.h>``.
C_HEADER_NAMES = frozenset(
    "assert complex ctype errno fenv float inttypes iso646 limits locale math setjmp signal stdalign "
    "stdarg stdatomic stdbool stddef stdint stdio stdlib stdnoreturn string tgmath threads time uchar "
    "wchar wctype unistd fcntl errno pthread sched semaphore strings alloca malloc memory".split()
)


def name_problem(name) -> str | None:
    """Why ``name`` cannot be a design name (it becomes a C prefix and the file names), or None.

    The one rule every place a name enters C applies (the spec parser, codegen's check of
    design.json).
    """
    if not isinstance(name, str) or NAME_PATTERN.fullmatch(name) is None:
        return f"must match [a-z][a-z0-9_]{{0,31}} (it becomes a C prefix; got {_fmt(name)})"
    if name in C_KEYWORDS:
        return f"must not be a C keyword (got {name!r})"
    if name in C_HEADER_NAMES:
        return f"must not be the name of a standard C header (<{name}.h> would be hidden; got {name!r})"
    return None


_SYM_RTOL = 1e-9

#: Every spec number is finite and at most this in magnitude (a TOML integer too).  Time, mass and
#: length units rescaled together by 1e-12 .. 1e12 give the same region, conditions and RIO design
#: (probed), and the polynomial (27) of such numbers neither overflows nor underflows.
MAX_MAGNITUDE = 1e12
#: A number that must be positive (``> 0``) or nonzero (``[rio].h``) is at least this in magnitude.
MIN_MAGNITUDE = 1e-12
#: Deepest nesting of tables and arrays in a spec (a matrix in a table is 3 deep).
MAX_DEPTH = 16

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

#: Most subjects of an ``[uncertainty]`` table; most grid points of its box (``n`` to the number of boxed names).
MAX_SUBJECTS = 1000
MAX_BOX_POINTS = 250_000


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


# --------------------------------------------------------------------------- helpers


class _Ctx:
    """Where we are in the file, for messages, and the notes collected on the way."""

    def __init__(self, source: str):
        self.source = source
        self.notes: list[str] = []

    def fail(self, where: str, msg: str) -> SpecError:
        return SpecError(f"{self.source}: {where}: {msg}")

    def note(self, where: str, msg: str) -> None:
        self.notes.append(f"{self.source}: {where}: {msg}")


def _fmt(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**40:
        return f"an integer of {_digits(value)} digits"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # an integer beyond Python's digit limit, a deep array
        return f"a {type(value).__name__}"
    return text if len(text) <= 40 else text[:37] + "..."


def _digits(value: int) -> int:
    """Decimal digits of a (huge) integer without converting it to a string."""
    n = max(1, int(abs(value).bit_length() * math.log10(2)) + 1)
    return n - 1 if n > 1 and abs(value) < 10 ** (n - 1) else n


def _number(ctx: _Ctx, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.fail(where, f"must be a number (got {type(value).__name__} {_fmt(value)})")
    try:
        x = float(value)
    except OverflowError:
        raise ctx.fail(where, f"must be finite (got {_fmt(value)})") from None
    if not math.isfinite(x):
        raise ctx.fail(where, f"must be finite (got {_fmt(value)})")
    if abs(x) > MAX_MAGNITUDE:
        raise ctx.fail(where, f"must be at most {MAX_MAGNITUDE:g} in magnitude (got {x:g}; docs/spec.md, "
                              "Numeric ranges)")
    return x


def _check_sign(ctx: _Ctx, where: str, x: float, rule: str | None) -> float:
    ok = {
        None: True,
        ">0": x > 0,
        ">=0": x >= 0,
        "!=0": x != 0,
        ">1": x > 1,
    }[rule]
    if not ok:
        text = {">0": "must be > 0", ">=0": "must be >= 0", "!=0": "must be nonzero", ">1": "must be > 1"}[rule]
        raise ctx.fail(where, f"{text} (got {x:g})")
    if rule in (">0", "!=0") and abs(x) < MIN_MAGNITUDE:
        raise ctx.fail(where, f"must be at least {MIN_MAGNITUDE:g} in magnitude (got {x:g}; docs/spec.md, "
                              "Numeric ranges)")
    return x


def _vector(ctx: _Ctx, where: str, value: Any, n: int | None = None) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        items = [value]
    elif isinstance(value, list):
        items = value
    else:
        raise ctx.fail(where, f"must be a number or an array of numbers (got {type(value).__name__})")
    if len(items) == 0:
        raise ctx.fail(where, "must not be empty")
    out = np.array([_number(ctx, f"{where}[{i}]", v) for i, v in enumerate(items)], dtype=float)
    if n is not None and out.size != n:
        raise ctx.fail(where, f"must have {n} entries (got {out.size})")
    return out


def _matrix(ctx: _Ctx, where: str, value: Any) -> np.ndarray:
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise ctx.fail(where, "must be a nested array (list of rows)")
    n = len(value)
    rows = []
    for i, row in enumerate(value):
        if len(row) != n:
            raise ctx.fail(where, f"must be square: row {i} has {len(row)} entries, expected {n}")
        rows.append([_number(ctx, f"{where}[{i}][{j}]", v) for j, v in enumerate(row)])
    return np.array(rows, dtype=float)


def _symmetric(ctx: _Ctx, where: str, mat: np.ndarray) -> None:
    scale = max(1.0, float(np.max(np.abs(mat))))
    if np.max(np.abs(mat - mat.T)) > _SYM_RTOL * scale:
        raise ctx.fail(where, "must be symmetric")


def _definite(ctx: _Ctx, where: str, mat: np.ndarray, strict: bool) -> None:
    eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    tol = 1e-12 * max(1.0, float(np.max(np.abs(eig))))
    if strict and eig.min() <= tol:
        raise ctx.fail(where, f"must be positive definite (smallest eigenvalue {eig.min():.3g})")
    if not strict and eig.min() < -tol:
        raise ctx.fail(where, f"must be positive semidefinite (smallest eigenvalue {eig.min():.3g})")


def _table(ctx: _Ctx, data: Mapping[str, Any], key: str) -> Mapping[str, Any] | None:
    if key not in data:
        return None
    val = data[key]
    if not isinstance(val, dict):
        raise ctx.fail(f"[{key}]", f"must be a table (got {type(val).__name__})")
    return val


def _keys(ctx: _Ctx, where: str, table: Mapping[str, Any], allowed: set[str]) -> None:
    for k in table:
        if k not in allowed:
            raise ctx.fail(f"{where}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _get(ctx: _Ctx, where: str, table: Mapping[str, Any], key: str, rule: str | None = None,
         default: Any = ...) -> float | None:
    if key not in table:
        if default is ...:
            raise ctx.fail(f"{where}.{key}", "missing")
        return default
    return _check_sign(ctx, f"{where}.{key}", _number(ctx, f"{where}.{key}", table[key]), rule)


# --------------------------------------------------------------------------- tables


def _parse_mdk(ctx: _Ctx, where: str, table: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    scalar = {"m", "d", "k"} & set(table)
    matrix = {"M", "D", "K"} & set(table)
    if scalar and matrix:
        raise ctx.fail(where, "give either m, d, k (1 DOF) or M, D, K (n DOF), not both")
    if matrix or not scalar:
        for key in ("M", "D", "K"):
            if key not in table:
                if not matrix:
                    raise ctx.fail(f"{where}.m", "missing (give m, d, k or M, D, K)")
                raise ctx.fail(f"{where}.{key}", "missing (an n-DOF plant needs M, D and K)")
        M = _matrix(ctx, f"{where}.M", table["M"])
        D = _matrix(ctx, f"{where}.D", table["D"])
        K = _matrix(ctx, f"{where}.K", table["K"])
        n = M.shape[0]
        for key, mat in (("D", D), ("K", K)):
            if mat.shape != (n, n):
                raise ctx.fail(f"{where}.{key}", f"must be {n} x {n} like M (got {mat.shape[0]} x {mat.shape[1]})")
        for key, mat in (("M", M), ("D", D), ("K", K)):
            _symmetric(ctx, f"{where}.{key}", mat)
        _definite(ctx, f"{where}.M", M, strict=True)
        _definite(ctx, f"{where}.D", D, strict=False)
        _definite(ctx, f"{where}.K", K, strict=False)
        return M, D, K
    m = _get(ctx, where, table, "m", ">0")
    d = _get(ctx, where, table, "d", ">=0")
    k = _get(ctx, where, table, "k", ">=0")
    return np.array([[m]]), np.array([[d]]), np.array([[k]])


def _parse_plant(ctx: _Ctx, table: Mapping[str, Any]) -> Plant:
    _keys(ctx, "[plant]", table, {"m", "d", "k", "M", "D", "K", "mode_shape"})
    M, D, K = _parse_mdk(ctx, "[plant]", table)
    shape = None
    if "mode_shape" in table:
        shape = _vector(ctx, "[plant].mode_shape", table["mode_shape"], M.shape[0])
        if not np.any(shape != 0):
            raise ctx.fail("[plant].mode_shape", "must not be the zero vector")
    return Plant(M=M, D=D, K=K, mode_shape=shape)


def _parse_target(ctx: _Ctx, table: Mapping[str, Any], n: int | None) -> Target:
    _keys(ctx, "[target]", table, {"amplitude", "omega", "phase"})
    if "amplitude" not in table:
        raise ctx.fail("[target].amplitude", "missing")
    amp = _vector(ctx, "[target].amplitude", table["amplitude"])
    if n is not None and n > 1:
        if isinstance(table["amplitude"], list) and amp.size != n:
            raise ctx.fail("[target].amplitude", f"must have {n} entries for this {n}-DOF plant (got {amp.size}); "
                                                 "a number, not an array, applies to every coordinate")
        if amp.size == 1:
            ctx.note("[target].amplitude", f"the number {amp[0]:g} applies to each of the {n} coordinates")
            amp = np.full(n, amp[0])
    elif n is not None and amp.size != n:
        raise ctx.fail("[target].amplitude", f"must have 1 entry for this 1-DOF plant (got {amp.size})")
    if np.all(amp == 0):
        raise ctx.fail("[target].amplitude", "must not be zero")
    if np.any(amp < 0):
        raise ctx.fail("[target].amplitude", "must be >= 0 (put the sign into phase)")
    omega = _get(ctx, "[target]", table, "omega", ">0")
    phase = _vector(ctx, "[target].phase", table.get("phase", 0.0))
    if amp.size > 1 and phase.size != amp.size:
        if isinstance(table.get("phase"), list):
            raise ctx.fail("[target].phase", f"must have {amp.size} entries like amplitude (got {phase.size}); "
                                             "a number, not an array, applies to every entry")
        if "phase" in table:
            ctx.note("[target].phase", f"the number {phase[0]:g} applies to each of the {amp.size} coordinates")
        phase = np.full(amp.size, phase[0])
    if phase.size != amp.size:
        raise ctx.fail("[target].phase", f"must have {amp.size} entries like amplitude (got {phase.size})")
    return Target(amplitude=amp, omega=omega, phase=phase)


def _parse_human(ctx: _Ctx, table: Mapping[str, Any]) -> Human:
    _keys(ctx, "[human]", table, {"alpha", "beta"})
    return Human(alpha=_get(ctx, "[human]", table, "alpha"), beta=_get(ctx, "[human]", table, "beta"))


def _rio_value(ctx: _Ctx, table: Mapping[str, Any], key: str, rule: str, n: int | None,
               omega_d: float | None, optional: bool) -> float | np.ndarray | None:
    """A [rio] value: a number, or (n-DOF plant) an array of n per-mode numbers; each entry checked."""
    where = f"[rio].{key}"
    if key not in table:
        if optional:
            return None
        raise ctx.fail(where, "missing")
    raw = table[key]
    if isinstance(raw, list):
        if n is None:
            raise ctx.fail(where, "an array of per-mode values needs a [plant] table (M, D, K)")
        arr = _vector(ctx, where, raw, n)
        vals = [_check_sign(ctx, f"{where}[{i}]", float(x), rule) for i, x in enumerate(arr)]
        names = [f"{where}[{i}]" for i in range(n)]
    else:
        vals = [_check_sign(ctx, where, _number(ctx, where, raw), rule)]
        names = [where]
        if n is not None and n > 1:
            ctx.note(where, f"the number {vals[0]:g} applies to each of the {n} modes")
    if key == "varpi" and omega_d is not None:
        for name, v in zip(names, vals):
            if math.isclose(v, omega_d, rel_tol=1e-9, abs_tol=0.0):
                raise ctx.fail(name, f"must differ from [target].omega = {omega_d:g} "
                                     "(g in (11a) is singular at varpi = omega_d)")
    if not isinstance(raw, list) or n == 1:
        return vals[0]
    return np.array(vals)


def _parse_rio(ctx: _Ctx, table: Mapping[str, Any], omega_d: float | None, n: int | None = None) -> RIOParams:
    _keys(ctx, "[rio]", table, {"delta", "varpi", "mu", "h", "floquet_margin"})
    margin = None
    if "floquet_margin" in table:
        margin = _number(ctx, "[rio].floquet_margin", table["floquet_margin"])
        if not 0 <= margin < 1:
            raise ctx.fail("[rio].floquet_margin", f"must be in [0, 1) (got {_fmt(margin)})")
    return RIOParams(
        delta=_rio_value(ctx, table, "delta", ">0", n, omega_d, optional=True),
        varpi=_rio_value(ctx, table, "varpi", ">0", n, omega_d, optional=True),
        mu=_rio_value(ctx, table, "mu", ">1", n, omega_d, optional=True),
        h=_rio_value(ctx, table, "h", "!=0", n, omega_d, optional=True),
        floquet_margin=margin,
    )


_UNCERTAINTY_KEYS = set(UNCERTAIN_NAMES) | {"subjects", "delta", "varpi", "min_human_power", "max_floquet", "n"}


def _positive_name(name: str) -> bool:
    return name in ("m", "omega")


def _parse_uncertainty(ctx: _Ctx, table: Mapping[str, Any], plant: Plant | None, target: Target | None,
                       rio: RIOParams | None) -> Uncertainty:
    """``[uncertainty]``: a box and/or subjects, and the robust design's search (docs/spec.md)."""
    where = "[uncertainty]"
    _keys(ctx, where, table, _UNCERTAINTY_KEYS)
    if rio is None or plant is None or target is None or plant.n != 1:
        raise ctx.fail(where, "the robust design is for a 1-DOF RIO: it needs [rio], [target] and a 1-DOF [plant] "
                              "(m, d, k)")
    box = {}
    for name in UNCERTAIN_NAMES:
        if name not in table:
            continue
        key = f"{where}.{name}"
        raw = table[name]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ctx.fail(key, f"must be an interval [LO, HI] (got {_fmt(raw)})")
        lo, hi = (_number(ctx, f"{key}[{i}]", v) for i, v in enumerate(raw))
        if not lo < hi:
            raise ctx.fail(key, f"LO must be below HI (got [{lo:g}, {hi:g}]; a single value is a subject)")
        if _positive_name(name) and lo <= 0:
            raise ctx.fail(f"{key}[0]", f"must be > 0 (got {lo:g})")
        box[name] = (lo, hi)
    subjects = []
    if "subjects" in table:
        raw = table["subjects"]
        if not isinstance(raw, list) or not raw or not all(isinstance(r, dict) for r in raw):
            raise ctx.fail(f"{where}.subjects", "must be a non-empty array of tables such as "
                                               "{ name = \"S1\", alpha = 4.0, beta = -2.0 }")
        if len(raw) > MAX_SUBJECTS:
            raise ctx.fail(f"{where}.subjects", f"at most {MAX_SUBJECTS} subjects (got {len(raw)})")
        names = set()
        for i, row in enumerate(raw):
            key = f"{where}.subjects[{i}]"
            _keys(ctx, key, row, set(UNCERTAIN_NAMES) | {"name"})
            name = row.get("name", f"subject {i + 1}")
            if not isinstance(name, str) or not name.strip() or len(name) > 64:
                raise ctx.fail(f"{key}.name", f"must be a non-empty string of at most 64 characters (got {_fmt(name)})")
            if name in names:
                raise ctx.fail(f"{key}.name", f"{name!r} is given twice")
            names.add(name)
            point = {}
            for p in UNCERTAIN_NAMES:
                if p in row:
                    point[p] = _check_sign(ctx, f"{key}.{p}", _number(ctx, f"{key}.{p}", row[p]),
                                           ">0" if _positive_name(p) else None)
            if not point:
                raise ctx.fail(key, f"give at least one of {', '.join(UNCERTAIN_NAMES)}")
            subjects.append({"name": name, "point": point})
    if not box and not subjects:
        raise ctx.fail(where, f"give a box (any of {', '.join(UNCERTAIN_NAMES)} as [LO, HI]) or subjects")
    delta = None
    if "delta" in table:
        raw = table["delta"]
        if not isinstance(raw, list) or len(raw) != 2:
            raise ctx.fail(f"{where}.delta", f"must be the searched range [LO, HI] (got {_fmt(raw)})")
        lo, hi = (_check_sign(ctx, f"{where}.delta[{i}]", _number(ctx, f"{where}.delta[{i}]", v), ">0")
                  for i, v in enumerate(raw))
        if not lo < hi:
            raise ctx.fail(f"{where}.delta", f"LO must be below HI (got [{lo:g}, {hi:g}])")
        for i, v in enumerate((lo, hi)):
            _in_range(ctx, f"{where}.delta[{i}]", "delta/(m omega)", v / (plant.m * target.omega),
                      "omega = [target].omega, m = [plant] mass")
        delta = (lo, hi)
    varpi = None
    if "varpi" in table:
        vals = _vector(ctx, f"{where}.varpi", table["varpi"])
        if vals.size > 16:
            raise ctx.fail(f"{where}.varpi", f"at most 16 candidates (got {vals.size})")
        for i, v in enumerate(vals):
            _check_sign(ctx, f"{where}.varpi[{i}]", float(v), ">0")
            if math.isclose(float(v), target.omega, rel_tol=1e-9, abs_tol=0.0):
                raise ctx.fail(f"{where}.varpi[{i}]", f"must differ from [target].omega = {target.omega:g} "
                                                       "(g in (11a) is singular at varpi = omega_d)")
            _in_range(ctx, f"{where}.varpi[{i}]", "varpi/omega", float(v) / target.omega,
                      "omega = [target].omega")
        varpi = tuple(dict.fromkeys(float(v) for v in vals))
    power = None
    if "min_human_power" in table:
        power = _number(ctx, f"{where}.min_human_power", table["min_human_power"])
        if not power < 1:
            raise ctx.fail(f"{where}.min_human_power", f"must be < 1, a ratio of the human's mean power with the "
                                                        f"RIO to without it (got {power:g}; 0: no over-compensation)")
    max_floquet = None
    if "max_floquet" in table:
        max_floquet = _number(ctx, f"{where}.max_floquet", table["max_floquet"])
        if not 0 < max_floquet <= 1:
            raise ctx.fail(f"{where}.max_floquet", f"must be in (0, 1], the largest floquet_max allowed over the set "
                                                    f"(got {max_floquet:g})")
    n = table.get("n", 9)
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= 51:
        raise ctx.fail(f"{where}.n", f"must be an integer in 2..51 (got {_fmt(n)})")
    if box and n ** len(box) > MAX_BOX_POINTS:
        raise ctx.fail(f"{where}.n", f"{n}^{len(box)} grid points exceed {MAX_BOX_POINTS}; give a smaller n")
    return Uncertainty(box=box, subjects=tuple(subjects), delta=delta, varpi=varpi, min_human_power=power,
                       max_floquet=max_floquet, n=n)


_AHO_MODES = ("oscillator", "entrainment")


def _parse_aho(ctx: _Ctx, table: Mapping[str, Any]) -> AHOParams:
    _keys(ctx, "[aho]", table, {"mode", "amplitude", "mu", "gamma", "eta", "kappa", "zeta"})
    mode = table.get("mode", "entrainment")
    if not isinstance(mode, str) or mode not in _AHO_MODES:
        raise ctx.fail("[aho].mode", f"must be one of {', '.join(repr(m) for m in _AHO_MODES)} (got {_fmt(mode)})")
    return AHOParams(
        mode=mode,
        amplitude=_get(ctx, "[aho]", table, "amplitude", ">0", default=1.0),
        mu=_get(ctx, "[aho]", table, "mu", ">=0", default=None),
        gamma=_get(ctx, "[aho]", table, "gamma", ">0", default=None),
        eta=_get(ctx, "[aho]", table, "eta", ">0", default=None),
        kappa=_get(ctx, "[aho]", table, "kappa", ">0", default=None),
        zeta=_get(ctx, "[aho]", table, "zeta", ">0", default=None),
    )


def _parse_input(ctx: _Ctx, table: Mapping[str, Any]) -> InputSignal:
    _keys(ctx, "[input]", table, {"amplitude", "omega", "phase"})
    return InputSignal(
        amplitude=_get(ctx, "[input]", table, "amplitude", ">0"),
        omega=_get(ctx, "[input]", table, "omega", ">0"),
        phase=_get(ctx, "[input]", table, "phase", default=0.0),
    )


def _parse_simulation(ctx: _Ctx, table: Mapping[str, Any]) -> Simulation:
    _keys(ctx, "[simulation]", table, {"t_end", "z0", "zdot0", "x0", "y0"})
    t_end = _get(ctx, "[simulation]", table, "t_end", ">0")
    arrays = {}
    for key in ("z0", "zdot0", "x0", "y0"):
        arrays[key] = _vector(ctx, f"[simulation].{key}", table[key]) if key in table else None
    if arrays["x0"] is not None and arrays["x0"].size != 2:
        raise ctx.fail("[simulation].x0", f"must have 2 entries (x1, x2) (got {arrays['x0'].size})")
    return Simulation(t_end=t_end, **arrays)


def _parse_schedule(ctx: _Ctx, value: Any, n: int | None) -> tuple[ScheduleEntry, ...]:
    if not isinstance(value, list) or not all(isinstance(e, dict) for e in value):
        raise ctx.fail("[[plant_schedule]]", "must be an array of tables ([[plant_schedule]] entries)")
    out = []
    last = -math.inf
    for i, entry in enumerate(value):
        where = f"[[plant_schedule]][{i}]"
        _keys(ctx, where, entry, {"t", "m", "d", "k", "M", "D", "K"})
        t = _get(ctx, where, entry, "t", ">=0")
        if t <= last:
            raise ctx.fail(f"{where}.t", f"must increase from entry to entry (got {t:g} after {last:g})")
        last = t
        M, D, K = _parse_mdk(ctx, where, entry)
        if n is not None and M.shape[0] != n:
            raise ctx.fail(where, f"must have {n} DOF like [plant] (got {M.shape[0]})")
        out.append(ScheduleEntry(t=t, M=M, D=D, K=K))
    return tuple(out)


# --------------------------------------------------------------------------- numeric ranges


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


def _depth_path(data: Any, limit: int) -> list | None:
    """Path to the first value nested deeper than ``limit`` tables and arrays (iteratively), or None."""
    stack = [(data, [])]
    while stack:
        value, path = stack.pop()
        if isinstance(value, (dict, list)):
            if len(path) >= limit:
                return path
            items = value.items() if isinstance(value, dict) else enumerate(value)
            stack.extend((v, [*path, k]) for k, v in items)
    return None


def _key_path(data: Mapping[str, Any], path: list) -> str:
    """``[plant].M[0][1]`` (or ``name[0]`` for a top-level key that is not a table) for a value path."""
    if not path:
        return "(top level)"
    head = f"[{path[0]}]" if isinstance(data.get(path[0]), dict) else str(path[0])
    return head + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path[1:])


# --------------------------------------------------------------------------- entry points

_TOP_KEYS = {"name", "plant", "target", "human", "rio", "aho", "input", "simulation", "plant_schedule", "rig",
             "uncertainty"}

#: Top-level tables the design commands accept and leave to another command (``[rig]``: ``verify --rig``,
#: which checks it).
_PASS_THROUGH = {"rig"}


def parse_spec(data: Mapping[str, Any], source: str = "<spec>", path: Path | None = None) -> Spec:
    """Validate a parsed TOML document and build a :class:`Spec`.

    Parameters
    ----------
    data : mapping
        The document as returned by :func:`tomllib.loads`.
    source : str
        Name used in error messages (the file name).
    path : Path, optional
        File the document came from.

    Raises
    ------
    SpecError
        One line naming the file and the field.
    """
    ctx = _Ctx(source)
    deep = _depth_path(data, MAX_DEPTH)
    if deep is not None:
        raise ctx.fail(_key_path(data, deep[:3]), f"arrays or tables nested more than {MAX_DEPTH} deep")
    for key in data:
        if key not in _TOP_KEYS:
            raise ctx.fail(key, f"unknown top-level key (allowed: {', '.join(sorted(_TOP_KEYS))})")
        if key in _PASS_THROUGH and not isinstance(data[key], Mapping):
            raise ctx.fail(key, "must be a table (read by cpgdesign verify --rig)")
    if "name" not in data:
        raise ctx.fail("name", "missing (a C identifier, e.g. name = \"my_arm\")")
    name = data["name"]
    problem = name_problem(name)
    if problem is not None:
        raise ctx.fail("name", problem)

    plant_t = _table(ctx, data, "plant")
    plant = _parse_plant(ctx, plant_t) if plant_t is not None else None
    n = plant.n if plant is not None else None
    target_t = _table(ctx, data, "target")
    target = _parse_target(ctx, target_t, n) if target_t is not None else None
    human_t = _table(ctx, data, "human")
    human = _parse_human(ctx, human_t) if human_t is not None else None
    rio_t = _table(ctx, data, "rio")
    rio = _parse_rio(ctx, rio_t, target.omega if target is not None else None, n) if rio_t is not None else None
    aho_t = _table(ctx, data, "aho")
    aho = _parse_aho(ctx, aho_t) if aho_t is not None else None
    if rio is None and aho is None and plant is not None and target is not None and (human is not None
                                                                                        or plant.n > 1):
        rio = RIOParams()  # a RIO spec with every [rio] value left to the toolkit (design/rio/choose.py)
    input_t = _table(ctx, data, "input")
    inp = _parse_input(ctx, input_t) if input_t is not None else None
    sim_t = _table(ctx, data, "simulation")
    sim = _parse_simulation(ctx, sim_t) if sim_t is not None else None
    schedule = _parse_schedule(ctx, data["plant_schedule"], n) if "plant_schedule" in data else ()
    if schedule and plant is None:
        raise ctx.fail("[[plant_schedule]]", "needs a [plant] table to start from")
    if rio is not None and plant is not None and target is not None:
        _rio_ranges(ctx, plant, target, human, rio)
    if aho is not None:
        _aho_ranges(ctx, aho, plant, inp, sim, schedule)
    unc_t = _table(ctx, data, "uncertainty")
    unc = _parse_uncertainty(ctx, unc_t, plant, target, rio) if unc_t is not None else None
    return Spec(name=name, path=path, plant=plant, target=target, human=human, rio=rio, aho=aho,
                input=inp, simulation=sim, plant_schedule=schedule, uncertainty=unc, notes=tuple(ctx.notes),
                label=source)


def load_spec(path: str | Path) -> Spec:
    """Read and validate a TOML spec file.

    Parameters
    ----------
    path : str or Path
        The spec file.

    Returns
    -------
    Spec

    Raises
    ------
    SpecError
        If the file does not exist, is not TOML, or any field is invalid.
    """
    p = Path(path)
    if not p.exists():
        raise SpecError(f"{p}: no such file")
    if not p.is_file():
        raise SpecError(f"{p}: not a file")
    try:
        raw = p.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise SpecError(f"{p}: not a TOML file (not UTF-8 text)") from None
    except OSError as exc:
        raise SpecError(f"{p}: cannot read ({exc.strerror})") from None
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError(f"{p}: not a TOML file ({str(exc).splitlines()[0]})") from None
    except RecursionError:
        raise SpecError(f"{p}: {_toml_locate(raw, 'deep')}: arrays or tables nested more than {MAX_DEPTH} deep "
                        "(not a spec)") from None
    except ValueError as exc:  # an integer beyond Python's digit limit (sys.get_int_max_str_digits)
        raise SpecError(f"{p}: {_toml_locate(raw, 'digits')}: must be finite (an integer of thousands of "
                        f"digits; {str(exc).split(':')[0]})") from None
    return parse_spec(data, source=str(p), path=p)


_TOML_KEY = re.compile(r"\s*([A-Za-z0-9_.\-\"']+)\s*=")
_TOML_HEADER = re.compile(r"\s*\[\[?\s*([A-Za-z0-9_.\-\"']+)\s*\]\]?")


def _toml_locate(raw: str, what: str) -> str:
    """Where a TOML text has arrays nested deeper than :data:`MAX_DEPTH` (``what = "deep"``) or a huge
    integer (``"digits"``): ``line N, [table].key`` as far as a plain scan of the text can tell."""
    table, key, depth = "", "", 0
    for lineno, line in enumerate(raw.splitlines(), start=1):
        if depth == 0:
            head = _TOML_HEADER.match(line)
            if head and "=" not in line.split("]")[0]:
                table, key = head.group(1), ""
                continue
            k = _TOML_KEY.match(line)
            if k:
                key = k.group(1)
        quote = None
        for ch in line:
            if quote:
                quote = None if ch == quote else quote
            elif ch in "\"'":
                quote = ch
            elif ch == "#":
                break
            elif ch in "[{":
                depth += 1
            elif ch in "]}":
                depth = max(0, depth - 1)
            if what == "deep" and depth > MAX_DEPTH:
                return _toml_where(lineno, table, key)
        if what == "digits" and re.search(r"[0-9_]{1000}", line.split("#")[0]):
            return _toml_where(lineno, table, key)
    return "(somewhere)"


def _toml_where(lineno: int, table: str, key: str) -> str:
    table, key = table.strip("\"'"), key.strip("\"'")
    name = (f"[{table}]." if table else "") + key if key else (f"[{table}]" if table else "")
    return f"line {lineno}" + (f", {name}" if name else "")
