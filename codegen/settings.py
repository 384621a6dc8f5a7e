"""Code generation settings: a small dataclass that checks itself.

The sample-time rule
--------------------
A generated controller is the continuous-time controller discretised with the classical
Runge-Kutta scheme (RK4), ``substeps`` steps per sample, the measured input ``z`` held
over the sample (:mod:`cpgdesign.codegen.discrete`).  What decides whether a sample time
is usable is the **sampled-data certificate** (:mod:`cpgdesign.codegen.sampled`): the
closed loop of the continuous plant and human with the generated step, zero-order hold,
must keep its largest Floquet multiplier below 1 and its damping compensation near
Theorem 1's; ``codegen`` exits 3 when it does not.  No ``dt`` is refused here.

What stays a rule of thumb is the default number of substeps, measured against ``rho``,
the largest modulus of an eigenvalue of the controller's Jacobian ``df/dx`` over the
states it operates in (the RIO at every sigmoid slope ``psi'`` in ``[0, 1]``, the AHO
along its entrainment orbit and at its initial state;
:func:`cpgdesign.codegen.discrete.fastest_rate`): each RK4 step of length
``dt / substeps`` sits well inside the RK4 stability region (which reaches
``|h lambda| ~ 2.8`` on the imaginary and negative real axes) and is accurate when
``dt / substeps * rho <= STEP_RHO_MAX`` (0.25, where the local error of RK4 on
``x' = lambda x``, ``|h lambda|^5 / 120``, is below ``1e-5``).  Without an explicit
``substeps`` the smallest number that satisfies it is taken (at most
:data:`MAX_SUBSTEPS`); an explicit one is used as given, and the certificate judges it.
:data:`DT_RHO_MAX` (0.5) is kept as a number for reports: below it the sample-and-hold is
a small perturbation of the continuous design; above it only the certificate can tell.

For the bundled designs at the default ``dt = 1 ms`` ``dt * rho`` is at most 0.04, so one
RK4 step per sample suffices.

The envelope options
--------------------
The generated step screens its input, bounds its state and limits its output
(:mod:`cpgdesign.codegen.discrete`, docs/c_api.md).  Every bound is derived from the
design orbit at codegen; these settings override one each (``None``: derived):

* ``z_max`` (``--z-max``): the plausible range ``|z_i| <= z_max_i``, one value or one per DOF;
* ``dz_max`` (``--dz-max``): the per-sample jump ``|z_i - z_good_i| <= dz_max_i + dz_noise_i``, one or
  per DOF;
* ``sensor_noise`` (``--sensor-noise``): the sensors' noise (standard deviation, units of ``z``), one or
  per DOF, ``>= 0``; the jump test allows ``dz_noise_i = 5 sensor_noise_i`` for it;
* ``x_max`` (``--x-max``): the state bounds ``|x_j| <= x_max_j``, one value or one per state;
* ``du_max`` (``--du-max``): the output slew ``|u_k - u_(k-1)| <= du_max`` per sample;
* ``reject_limit`` (``--reject-limit``): FAULT after more than this many rejected samples
  of one ``z_i`` in a row;
* ``stuck_limit`` (``--stuck-limit``): FAULT after more than this many repeats of one ``z_i`` in a
  row, counted from a sample with the force on (``0``: no stuck test);
* ``offset_max`` (``--offset-max``): FAULT when the running mean of ``z_i`` leaves
  ``|mean| <= offset_max_i`` (an offset or a drift of the sensor), one or per DOF, ``>= 0``
  (``0``: no offset test of that DOF);
* ``offset_time`` (``--offset-time``): the time constant in seconds of each of that mean's two
  first-order stages;
* ``fault_ramp`` (``--fault-ramp``): the seconds over which the force ramps to 0 after FAULT;
* ``soft_start`` (``--soft-start``): the design periods over which the controller's force is
  ramped up after ``<name>_init`` (``0``: no soft start).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from cpgdesign.design.errors import SpecError

__all__ = ["CodegenSettings", "REALS", "DT_RANGE", "DT_RHO_MAX", "STEP_RHO_MAX", "MAX_SUBSTEPS", "ENVELOPE_OPTIONS",
           "per_entry"]

#: Floating-point types a controller can be generated for.
REALS = ("double", "float")

#: ``dt * rho`` below which the sample-and-hold is a small perturbation (reported, not enforced).
DT_RHO_MAX = 0.5

#: Sample times a controller can be generated for (s): 1 MHz down to 0.1 Hz.
DT_RANGE = (1e-6, 10.0)

#: Largest ``(dt / substeps) * rho`` of one RK4 step.
STEP_RHO_MAX = 0.25

#: Largest number of RK4 steps per sample (the step is emitted as straight-line code).
MAX_SUBSTEPS = 16

#: The envelope settings and their command-line option names (module notes).
ENVELOPE_OPTIONS = {"z_max": "--z-max", "dz_max": "--dz-max", "x_max": "--x-max", "du_max": "--du-max",
                    "reject_limit": "--reject-limit", "fault_ramp": "--fault-ramp", "soft_start": "--soft-start",
                    "sensor_noise": "--sensor-noise", "stuck_limit": "--stuck-limit", "offset_max": "--offset-max",
                    "offset_time": "--offset-time"}


def _number(option: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(f"{option}: must be a number (got {value!r})")
    value = float(value)
    if not math.isfinite(value):
        raise SpecError(f"{option}: must be finite (got {value!r})")
    return value


def _positive(option: str, value) -> float:
    v = _number(option, value)
    if v <= 0:
        raise SpecError(f"{option}: must be > 0 (got {value!r})")
    return v


def _nonnegative(option: str, value) -> float:
    v = _number(option, value)
    if v < 0:
        raise SpecError(f"{option}: must be >= 0 (got {value!r})")
    return v


def _bounds(option: str, value, check=_positive):
    """One positive number (``check``), or a non-empty sequence of them (a tuple)."""
    if isinstance(value, (list, tuple)):
        if not value:
            raise SpecError(f"{option}: must not be empty")
        return tuple(check(option, v) for v in value)
    return check(option, value)


def per_entry(option: str, value, n: int, what: str):
    """A bound setting as ``n`` floats: one value for all, or exactly ``n`` (``what`` names them).

    Parameters
    ----------
    option : str
        The option, for the error message (e.g. ``--z-max``).
    value : float or tuple of float
        The checked setting.
    n : int
    what : str
        What the ``n`` entries are (e.g. ``"DOF"``).

    Returns
    -------
    list of float

    Raises
    ------
    SpecError
        A sequence of the wrong length.
    """
    if isinstance(value, tuple):
        if len(value) != n:
            raise SpecError(f"{option}: needs one value or {n} (one per {what}); got {len(value)}")
        return [float(v) for v in value]
    return [float(value)] * n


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
    z_max, dz_max : float, sequence of float or None
        Input range and per-sample jump limit (``--z-max``, ``--dz-max``): one value for
        every DOF or one per DOF; None derives them from the design orbit.
    x_max : float, sequence of float or None
        State bounds (``--x-max``): one value for every state or one per state.
    sensor_noise : float, sequence of float or None
        The sensors' noise, standard deviation in the units of ``z`` (``--sensor-noise``, ``>= 0``):
        one value for every DOF or one per DOF; None derives it from the design orbit.
    du_max : float or None
        Output slew limit per sample (``--du-max``).
    reject_limit : int or None
        FAULT after more than this many rejected samples of a ``z_i`` in a row
        (``--reject-limit``, ``>= 0``).
    stuck_limit : int or None
        FAULT (``SENSOR_STUCK``) after more than this many repeats of a ``z_i`` in a row,
        counted from a sample with the force on (``--stuck-limit``, ``>= 0``; 0: no stuck test).
    offset_max : float, sequence of float or None
        FAULT (``SENSOR_OFFSET``) when the running mean of a ``z_i`` leaves ``|mean| <= offset_max_i``
        (``--offset-max``, ``>= 0``; one value or one per DOF; 0: no offset test of that DOF).
    offset_time : float or None
        Time constant (s) of each of the running mean's two first-order stages (``--offset-time``, ``> 0``).
    fault_ramp : float or None
        Time in seconds over which the force ramps linearly to 0 after FAULT
        (``--fault-ramp``; at least one sample).
    soft_start : float or None
        Length of the soft start after ``<name>_init`` in design periods (``--soft-start``,
        ``>= 0``; ``0`` switches it off); None derives it from the design
        (:mod:`cpgdesign.codegen.discrete`).
    compensation_tol : float
        How much the sampled loop's damping-compensation error may exceed the continuous
        design's (``--compensation-tol``; :data:`cpgdesign.codegen.sampled.COMPENSATION_TOL`).

    Raises
    ------
    SpecError
        One line naming the option, e.g. ``--dt: must be > 0``.
    """

    real: str = "double"
    dt: float = 0.001
    substeps: int | None = None
    u_max: float | None = None
    z_max: float | tuple | None = None
    dz_max: float | tuple | None = None
    x_max: float | tuple | None = None
    sensor_noise: float | tuple | None = None
    du_max: float | None = None
    reject_limit: int | None = None
    stuck_limit: int | None = None
    offset_max: float | tuple | None = None
    offset_time: float | None = None
    fault_ramp: float | None = None
    soft_start: float | None = None
    compensation_tol: float = 0.05

    def __post_init__(self):
        if self.real not in REALS:
            raise SpecError(f"--real: must be one of {', '.join(REALS)} (got {self.real!r})")
        dt = _number("--dt", self.dt)
        if dt <= 0:
            raise SpecError(f"--dt: must be > 0 (got {self.dt!r})")
        if not DT_RANGE[0] <= dt <= DT_RANGE[1]:
            raise SpecError(f"--dt: must be in {DT_RANGE[0]:g}..{DT_RANGE[1]:g} s (got {self.dt!r})")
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
        for key in ("z_max", "dz_max", "x_max"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, _bounds(ENVELOPE_OPTIONS[key], getattr(self, key)))
        if self.sensor_noise is not None:
            object.__setattr__(self, "sensor_noise", _bounds("--sensor-noise", self.sensor_noise, _nonnegative))
        if self.offset_max is not None:
            object.__setattr__(self, "offset_max", _bounds("--offset-max", self.offset_max, _nonnegative))
        for key in ("du_max", "fault_ramp", "offset_time"):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, _positive(ENVELOPE_OPTIONS[key], getattr(self, key)))
        tol = _number("--compensation-tol", self.compensation_tol)
        if not 0 <= tol <= 10:
            raise SpecError(f"--compensation-tol: must be in 0..10 (got {self.compensation_tol!r})")
        object.__setattr__(self, "compensation_tol", tol)
        if self.soft_start is not None:
            soft = _number("--soft-start", self.soft_start)
            if not 0 <= soft <= 1000:
                raise SpecError(f"--soft-start: must be in 0..1000 design periods (got {self.soft_start!r})")
            object.__setattr__(self, "soft_start", soft)
        for key in ("reject_limit", "stuck_limit"):
            value, option = getattr(self, key), ENVELOPE_OPTIONS[key]
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, int):
                raise SpecError(f"{option}: must be an integer (got {value!r})")
            if not 0 <= value <= 2**30:
                raise SpecError(f"{option}: must be in 0..{2**30} (got {value})")

    @classmethod
    def from_manifest(cls, manifest) -> "CodegenSettings":
        """The settings that reproduce a generated controller exactly, from its ``manifest.json``.

        Parameters
        ----------
        manifest : ManifestDocument
            :class:`cpgdesign.design.documents.ManifestDocument` of a GENDIR.

        Returns
        -------
        CodegenSettings
            ``real``, ``dt``, ``substeps``, ``u_max`` and, when the manifest records its
            ``envelope``, every envelope bound as given values (so the toolkit's step,
            :func:`cpgdesign.codegen.discrete.discrete_controller`, screens and limits with
            the C's numbers even when the GENDIR was generated with overrides).
        """
        env = getattr(manifest, "envelope", None)
        extra = {}
        if env is not None:
            extra = {"z_max": tuple(env.z_max), "dz_max": tuple(env.dz_max), "x_max": tuple(env.x_max),
                     "du_max": env.du_max, "reject_limit": env.reject_limit, "fault_ramp": env.fault_ramp_s,
                     # a manifest without the sensor noise is of a C generated before it existed: none
                     "sensor_noise": tuple(getattr(env, "sensor_noise", None) or [0.0] * len(env.z_max)),
                     # likewise without the stuck test: off
                     "stuck_limit": int(getattr(env, "stuck_limit", None) or 0),
                     # likewise without the offset test: off (any positive time constant)
                     "offset_max": tuple(getattr(env, "offset_max", None) or [0.0] * len(env.z_max)),
                     "offset_time": float(getattr(env, "offset_time", None) or 1.0)}
        # a manifest without the soft start is of a C generated before it existed: none
        extra["soft_start"] = float(getattr(env, "soft_start_periods", None) or 0.0) if env is not None else 0.0
        return cls(real=manifest.real, dt=manifest.dt, substeps=manifest.substeps, u_max=manifest.u_max, **extra)

    def resolve_substeps(self, rho: float) -> int:
        """The RK4 steps per sample for the fastest rate ``rho`` (module notes).

        Parameters
        ----------
        rho : float
            Largest eigenvalue modulus of the controller's Jacobian (1/s).

        Returns
        -------
        int
            ``substeps`` when given, else the smallest number with
            ``(dt / substeps) rho <= STEP_RHO_MAX``, at most :data:`MAX_SUBSTEPS`.

        Raises
        ------
        SpecError
            ``rho`` not a finite number (a broken design).
        """
        rho = float(rho)
        if not math.isfinite(rho) or rho < 0:
            raise SpecError(f"design.json: the controller's fastest rate is not a finite number ({rho!r})")
        if self.substeps is not None:
            return self.substeps
        return min(MAX_SUBSTEPS, max(1, math.ceil(self.dt * rho / STEP_RHO_MAX - 1e-12)))
