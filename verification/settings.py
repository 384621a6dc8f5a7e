"""What a verification run takes: :class:`VerifySettings` and the default limits.

The limits are the module constants (:data:`CONSISTENCY_MAX`, :data:`DISCRETIZATION_MAX`,
:data:`DOUBLE_ONE_STEP_MAX`); a :class:`VerifySettings` starts from them and checks every
value when it is made, so a bad option fails before anything is built.  The scenario's own
limits (``tracking_error``, ``effort_ratio``, ...) belong to the scenario
(:mod:`cpgdesign.verification.scenarios`).
"""

from __future__ import annotations

import dataclasses
import math
import types
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

from cpgdesign.codegen.targets import PROOF_TARGET, VERIFY_TARGETS
from cpgdesign.design.errors import SpecError

__all__ = ["VerifySettings", "DEFAULT_SCENARIO", "TARGETS", "PROOF_TARGET", "CONSISTENCY_MAX", "DISCRETIZATION_MAX",
           "DOUBLE_ONE_STEP_MAX", "one_step_threshold"]

#: The scenario of a run that names none (every controller kind has it).
DEFAULT_SCENARIO = "nominal"
#: Where the generated C can run: gcc on this machine (ctypes and sanitizers), or QEMU's Cortex-M4F, or the FMU
#: (the names of :data:`cpgdesign.codegen.targets.TARGETS`); and :data:`PROOF_TARGET`, the proof (Frama-C's EVA on
#: every input: :mod:`cpgdesign.verification.proof_verify`).
TARGETS = VERIFY_TARGETS
#: Tolerance of a whole closed-loop run reproduced by another build of the same C (QEMU's loop
#: consistency, the sanitizer harness against ctypes), per ``real``.
CONSISTENCY_MAX = types.MappingProxyType({"double": 1e-9, "float": 1e-4})
#: Floor of the double one-step limit (:func:`one_step_threshold`).
DOUBLE_ONE_STEP_MAX = 1e-12
#: Largest relative distance of the sampled closed loop from the continuous-time one.
DISCRETIZATION_MAX = 0.05


def one_step_threshold(real: str, n_instructions: int, double_floor: float = DOUBLE_ONE_STEP_MAX) -> float:
    """The ``max_rel_error`` limit of one step (see :mod:`cpgdesign.verification.metrics`).

    Parameters
    ----------
    real : {"double", "float"}
    n_instructions : int
        Instructions of the step Function (``casadi.Function.n_instructions``), an upper
        bound on the rounded operations between ``(x_k, z_k)`` and ``(x_{k+1}, u_k)``.
    double_floor : float
        Smallest double limit (room for a ``libm`` ulp seen through a few operations).

    Returns
    -------
    float
        float: ``n_instructions 2^-24``; double: ``max(double_floor, n_instructions 2^-53)``.
    """
    if real == "float":
        return n_instructions * 2.0**-24
    return max(double_floor, n_instructions * 2.0**-53)


def _positive(name: str, value) -> float:
    """``value`` as a positive finite float, else a :class:`SpecError` naming ``name``."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and value > 0
    if not ok:
        raise SpecError(f"{name}: must be a positive finite number (got {value!r})")
    return float(value)


@dataclass(frozen=True)
class VerifySettings:
    """Options of one ``cpgdesign verify`` run; every value is checked when the object is made.

    Attributes
    ----------
    target : {"host", "qemu-cortex-m4", "fmu", "frama-c"}
        Where the C runs (:data:`TARGETS`).
    scenario : str
        Scenario name (``None`` given: :data:`DEFAULT_SCENARIO`); whether the design's controller kind
        has it is checked when the scenario is built.
    build_dir : Path or None
        Build cache; None: a new temporary directory per run.
    with_without : bool
        Also simulate the scenario without the controller (drawn in ``verify.png``).
    discretization_max : float
        Limit of ``discretization_error``.
    consistency_max : mapping of str to float
        Limit, per ``real``, of a run reproduced by another build (QEMU loop consistency,
        sanitizer harness against ctypes).
    double_one_step_max : float
        Floor of the double ``max_rel_error`` limit (:func:`one_step_threshold`).
    rig : Path or None
        A TOML file whose ``[rig]`` table overrides the ``rig`` scenario's defaults (``--rig``).

    Raises
    ------
    SpecError
        A bad value; the message names the option.
    """

    target: str = "host"
    scenario: str | None = None
    build_dir: Path | None = None
    with_without: bool = True
    discretization_max: float = DISCRETIZATION_MAX
    consistency_max: Mapping[str, float] = field(default_factory=lambda: CONSISTENCY_MAX)
    double_one_step_max: float = DOUBLE_ONE_STEP_MAX
    rig: Path | None = None

    def __post_init__(self):
        if self.target not in TARGETS:
            raise SpecError(f"--target: must be one of {', '.join(TARGETS)} (got {self.target!r})")
        scenario = DEFAULT_SCENARIO if self.scenario is None else self.scenario
        if not isinstance(scenario, str) or not scenario:
            raise SpecError(f"--scenario: must be a scenario name (got {self.scenario!r})")
        object.__setattr__(self, "scenario", scenario)
        if self.build_dir is not None:
            object.__setattr__(self, "build_dir", Path(self.build_dir).absolute())  # harnesses run elsewhere
        if self.rig is not None:
            object.__setattr__(self, "rig", Path(self.rig))
        object.__setattr__(self, "with_without", bool(self.with_without))
        object.__setattr__(self, "discretization_max", _positive("discretization_max", self.discretization_max))
        object.__setattr__(self, "double_one_step_max", _positive("double_one_step_max", self.double_one_step_max))
        cons = dict(self.consistency_max) if isinstance(self.consistency_max, Mapping) else None
        if cons is None or set(cons) != set(CONSISTENCY_MAX):
            raise SpecError(f"consistency_max: must map double and float to a limit (got {self.consistency_max!r})")
        object.__setattr__(self, "consistency_max", types.MappingProxyType(
            {real: _positive(f"consistency_max.{real}", v) for real, v in cons.items()}))

    @classmethod
    def of(cls, settings: VerifySettings | None = None, **options) -> VerifySettings:
        """``settings`` with ``options`` replaced (a new object from ``options`` alone when None).

        Raises
        ------
        SpecError
            A bad value.
        TypeError
            An option that is not a field.
        """
        if settings is None:
            return cls(**options)
        return dataclasses.replace(settings, **options) if options else settings

    def one_step_limit(self, real: str, n_instructions: int) -> float:
        """:func:`one_step_threshold` with this run's double floor."""
        return one_step_threshold(real, n_instructions, self.double_one_step_max)
