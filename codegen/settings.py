"""Code generation settings: a small dataclass that checks itself.

The sample-time rule
--------------------
A generated controller is the continuous-time controller discretised with the classical
Runge-Kutta scheme (RK4), ``substeps`` steps per sample, the measured input ``z`` held
over the sample (:mod:`cpgdesign.codegen.discrete`).  Two things limit the sample time
``dt``, both measured against ``rho``, the largest modulus of an eigenvalue of the
controller's Jacobian ``df/dx`` over the states it operates in (the RIO at every sigmoid
slope ``psi'`` in ``[0, 1]``, the AHO along its entrainment orbit and at its initial
state; :func:`cpgdesign.codegen.discrete.fastest_rate`):

* the sample-and-hold of ``z`` and the one-sample delay of ``u`` are only a small
  perturbation of the continuous design when ``dt * rho <= DT_RHO_MAX`` (0.5): a
  ``dt`` beyond that is refused (``--dt: ... too long``), not silently used;
* each RK4 step of length ``dt / substeps`` must sit well inside the RK4 stability region
  (which reaches ``|h lambda| ~ 2.8`` on the imaginary and negative real axes) and be
  accurate: ``dt / substeps * rho <= STEP_RHO_MAX`` (0.25, where the local error of
  RK4 on ``x' = lambda x``, ``|h lambda|^5 / 120``, is below ``1e-5``).  Without an
  explicit ``substeps`` the smallest number that satisfies it is taken; an explicit one
  that violates it is refused.

For the bundled designs at the default ``dt = 1 ms`` ``dt * rho`` is at most 0.04, so one
RK4 step per sample suffices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cpgdesign.design.errors import SpecError

__all__ = ["CodegenSettings", "REALS", "DT_RHO_MAX", "STEP_RHO_MAX", "MAX_SUBSTEPS"]

#: Floating-point types a controller can be generated for.
REALS = ("double", "float")

#: Largest ``dt * rho`` accepted (sample-and-hold / delay limit).
DT_RHO_MAX = 0.5

#: Largest ``(dt / substeps) * rho`` of one RK4 step.
STEP_RHO_MAX = 0.25

#: Largest number of RK4 steps per sample (the step is emitted as straight-line code).
MAX_SUBSTEPS = 16


def _number(option: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{option}: must be a number (got {value!r})")
    value = float(value)
    if not math.isfinite(value):
        raise SpecError(f"{option}: must be finite (got {value!r})")
    return value


@dataclass(frozen=True)
class CodegenSettings:
    """Settings of one code generation run.

    Parameters
    ----------
    real : {"double", "float"}
        Floating-point type of the generated C (``<name>_real``).  ``"float"`` gives a
        single-precision build with no double arithmetic (for the Cortex-M4F FPU).
    dt : float
        Sample time in seconds (``<NAME>_DT``).
    substeps : int or None
        RK4 steps per sample; None picks the smallest allowed by the rule of the module
        notes.
    u_max : float or None
        Output saturation ``|u_i| <= u_max`` (``<NAME>_U_MAX``); None takes the design's
        default (``ContinuousController.u_max`` of :mod:`cpgdesign.codegen.controllers`).

    Raises
    ------
    SpecError
        One line naming the option, e.g. ``--dt: must be > 0``.
    """

    real: str = "double"
    dt: float = 0.001
    substeps: int | None = None
    u_max: float | None = None

    def __post_init__(self):
        if self.real not in REALS:
            raise SpecError(f"--real: must be one of {', '.join(REALS)} (got {self.real!r})")
        dt = _number("--dt", self.dt)
        if dt <= 0:
            raise SpecError(f"--dt: must be > 0 (got {self.dt!r})")
        object.__setattr__(self, "dt", dt)
        if self.substeps is not None:
            if isinstance(self.substeps, bool) or not isinstance(self.substeps, int):
                raise SpecError(f"--substeps: must be an integer (got {self.substeps!r})")
            if not 1 <= self.substeps <= MAX_SUBSTEPS:
                raise SpecError(f"--substeps: must be in 1..{MAX_SUBSTEPS} (got {self.substeps})")
        if self.u_max is not None:
            u_max = _number("--u-max", self.u_max)
            if u_max <= 0:
                raise SpecError(f"--u-max: must be > 0 (got {self.u_max!r})")
            object.__setattr__(self, "u_max", u_max)

    def resolve_substeps(self, rho: float) -> int:
        """Check ``dt`` against the fastest rate ``rho`` and return the RK4 steps per sample.

        Parameters
        ----------
        rho : float
            Largest eigenvalue modulus of the controller's Jacobian (1/s).

        Returns
        -------
        int

        Raises
        ------
        SpecError
            ``--dt`` too long for ``rho``, or an explicit ``substeps`` too small.
        """
        rho = float(rho)
        if not math.isfinite(rho) or rho < 0:
            raise SpecError(f"design.json: the controller's fastest rate is not a finite number ({rho!r})")
        if self.dt * rho > DT_RHO_MAX:
            raise SpecError(
                f"--dt: {self.dt:g} s is too long for this controller: its fastest dynamics "
                f"(|lambda| = {rho:.4g} 1/s) need dt * |lambda| <= {DT_RHO_MAX}, i.e. dt <= {DT_RHO_MAX / rho:.3g} s"
            )
        need = max(1, math.ceil(self.dt * rho / STEP_RHO_MAX - 1e-12))
        if self.substeps is None:
            return need
        if self.substeps < need:
            raise SpecError(
                f"--substeps: {self.substeps} RK4 steps per sample of {self.dt:g} s are too few for "
                f"|lambda| = {rho:.4g} 1/s (need (dt/substeps) * |lambda| <= {STEP_RHO_MAX}: substeps >= {need})"
            )
        return self.substeps
