"""The toolkit's own discrete-time controller: what the generated C computes, in CasADi.

``step(x_k, z_k) -> (x_{k+1}, u_k)`` is built from the design's continuous-time
controller ``x' = f(x, z)``, ``u = h(x, z)`` (:mod:`cpgdesign.codegen.controllers`):

* ``x_{k+1}``: ``substeps`` classical Runge-Kutta (RK4) steps of length
  ``dt / substeps`` of ``x' = f(x, z_k)``, the input held over the sample;
* ``u_k = h(x_k, z_k)`` for the RIO: the output from the state at the start of the
  sample, before it advances (so a sample of ``z`` acts on ``u`` one sample later);
  ``u_k = h(x_{k+1}, z_k)`` for the AHO, the state at the sample's end, which removes the
  loop's effective delay of one sample (:func:`cpgdesign.design.models.controller.discrete_step`;
  the kind's :attr:`~cpgdesign.design.kinds.ControllerKind.discrete_output`).

The generated C is emitted from :attr:`DiscreteController.step_function` itself
(:mod:`cpgdesign.codegen.emit`), so this Function is the reference verification compares
the C against.  :meth:`DiscreteController.step_state` adds what the C adds around the
math, with the same semantics and the same floating-point operations (in double
precision): the input screening, the state bounds, the latched fault with its force
ramp, the saturation and slew limit, the non-finite guards and the status bits.

The envelope
------------
A person holds the robot, so one bad sample of ``z`` must not become a force.  The
generated step works inside an :class:`Envelope` derived at codegen from the design
orbit (:class:`cpgdesign.codegen.controllers.DesignOrbit`), each bound overridable in
:class:`~cpgdesign.codegen.settings.CodegenSettings`:

* ``z_max_i = Z_MARGIN a_i`` (:data:`Z_MARGIN` = 6): the plausible range of ``z_i``,
  ``a_i`` the orbit's amplitude of DOF ``i`` floored at :data:`FLOOR` (1/2) of the
  largest (a DOF the orbit does not move, e.g. the AHO's non-targeted ones, still moves
  in transients);
* ``dz_max_i = DZ_MARGIN v_i dt`` (:data:`DZ_MARGIN` = 6): the per-sample jump, ``v_i``
  the orbit's speed ``a_i omega`` (floored the same way).  After ``n`` rejected samples
  the next one may differ from the held value by ``(n + 1) dz_max_i + dz_noise_i``;
* ``dz_noise_i = NOISE_SIGMAS sigma_i`` (:data:`NOISE_SIGMAS` = 5): the sensor noise's share
  of the jump test, ``sigma_i`` the stated noise of sensor ``i`` (standard deviation, the
  units of ``z``; ``--sensor-noise``, by default :data:`SENSOR_NOISE_FRACTION` = 5 % of the
  orbit's amplitude ``a_i``, floored).  The test compares two noisy samples, whose difference
  has the standard deviation ``sqrt(2) sigma_i``: 5 sigma is 3.5 of those, so white noise of
  the stated level is rejected on 0.04 % of the samples (and noise of 1.4 x the stated level
  on under 1 %), while a glitch of 10 sigma or more is rejected in its sample;
* a sample that is not finite, out of range or too far from the last accepted value is
  rejected: the last accepted value is held for the step (``INPUT_REJECTED``).  More
  than ``reject_limit`` rejected samples of a ``z_i`` in a row raise FAULT;
  ``reject_limit = floor(REJECT_PHASE / (omega_max dt))`` (:data:`REJECT_PHASE` = 0.1
  rad: a value held that long lags the orbit by less than 10 % of its amplitude);
* the state bounds: for the RIO kinds the proven bound of the step's state from init for every
  accepted input (:mod:`cpgdesign.codegen.state_bound`: ``psi`` is bounded, so the state is,
  whatever the loop around the controller does: closed loop, before switch-on, a bench); for the
  AHO ``x_max_j = X_MARGIN x_j`` (:data:`X_MARGIN` = 6), ``x_j`` the orbit's peak of state ``j``
  floored at :data:`FLOOR` of the largest in its group; a new state outside them raises FAULT;
* every derived constant is emitted at the stated precision of
  :data:`~cpgdesign.codegen.controllers.STATED_DIGITS` significant digits;
* FAULT is latched until ``<name>_init``: the state is frozen and the force ramps
  linearly from its last value to 0 over ``fault_ramp`` seconds
  (:data:`FAULT_RAMP_PERIODS` = 1/4 of the design period: the time the force takes
  from its peak to zero on the orbit), ``round(fault_ramp / dt)`` samples;
* ``|u_i| <= u_max`` (the design's default, :mod:`cpgdesign.codegen.controllers`, or
  ``--u-max``) and ``|u_k - u_(k-1)| <= du_max = u_max' rho dt``, ``u_max'`` the design's
  default (the controller's own full range in ``1 / rho`` s, ``rho`` its fastest rate,
  :func:`fastest_rate`; a property of the design, so an actuator limit given with
  ``--u-max`` does not change it): both flag ``SATURATED``.  On the design orbits the
  force changes by about ``u_peak omega dt`` per sample, 2 x (``thesis_fig33`` after its
  plant switch) to 95 x (``physical_load``) below ``du_max``: the margin is for the
  transients, which are faster than the orbit (the RIO's at ``varpi``);
* switch-on: ``<name>_init`` sets the last output to 0 and marks ``z`` as not yet
  seen, so the first sample is checked against the range only (the controller may be
  switched on anywhere on the motion) and the force rises from 0 by at most ``du_max``
  per sample;
* soft start (``--soft-start T_s`` design periods; by default 10 for the RIO, none for the AHO): the force of the
  ``k``-th sample after init is the controller's output times
  ``1 - exp(-k soft_start_rate)`` for ``k < soft_start``, ``soft_start = round(T_s 2 pi /
  (omega dt))`` samples and ``soft_start_rate = SOFT_START_TIME_CONSTANTS / soft_start``
  (:data:`SOFT_START_TIME_CONSTANTS` = 10: a first-order rise with the time constant
  ``T_s / 10``, within ``e^-10`` of 1 when it ends), before the saturation and the slew
  limit; the counter ``<name>_state.soft`` advances at every sample that computes a force.

Why the soft start is first order, and on by default for the RIO: a person sheds the force the
machine takes over gradually (the ``switch_on`` verification scenario models it as a
first-order adaptation of the feedforward, time constant one design period), and the
machine's force must grow the same way.  On the physical-load design the peak tracking
deviation after the switch is 504 % of the amplitude without a soft start (saturated) and
4.1 % with the matched one, :data:`SOFT_START_PERIODS` = 10 (10 time constants of one
period), against 78 % / 191 % when the person adapts twice as fast / slow: the design
compensates 97 % of the damping, so the loop's net damping is small and every mismatch of
the two forces is amplified.  A linear ramp cannot follow a first-order adaptation closely
enough (ramps of 1 to 12 periods against the same person: 78 % at best, measured).  The
default (each kind's :attr:`~cpgdesign.design.kinds.ControllerKind.soft_start_periods`) is that matched
soft start for the RIO kinds and none for the AHO, whose force starts at 0 and grows as its damping
estimate adapts.  The
verification scenarios whose human relies on the machine's force from the start measure
after the ramp (:meth:`cpgdesign.verification.scenario_base.ScenarioDefinition.for_controller`),
and verify's continuous-time reference applies the C's soft start
(:mod:`cpgdesign.verification.references`).

Why the margins are 6 (and the RIO's ``u_max`` 4 x the orbit's force): the verification
scenarios leave the design orbit by that much and must not be rejected, faulted or
saturated.  Measured peaks against the orbit (every nominal scenario of the bundled
designs and of the paper Fig. 2 designs): ``z`` 3.5 x (``nominal`` on
``physical_load``, perturbed start) and 4.2 x (``paper_fig2``, ``delta = 11``, the free
response from ``z(0) = 1``); the per-sample jump 2.8 x and 4.0 x in the same runs; the
state 3.4 x and 4.65 x; the force 2.95 x and 3.6 x; the AHO's plant switch of ``fig33``
2 x in speed (covered by the schedule entry's own orbit) and a damping estimate 1.43 x
its value.  6 leaves at least 20 % above the largest; the force's 4 leaves 10 % above 3.6 x.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property
import textwrap

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cpgdesign.design.kinds import SOFT_START_PERIODS, kind_of
from cpgdesign.design.models.controller import discrete_output, discrete_step
from cpgdesign.design.rio.switch_on import engage_keeps_state
from cpgdesign.design.errors import SpecError

from .controllers import ContinuousController, continuous_controller, stated
from .state_bound import ROUNDING_FACTOR, rio_state_bound
from .settings import CodegenSettings, per_entry

__all__ = [
    "DiscreteController",
    "discrete_controller",
    "rk4_step_function",
    "fastest_rate",
    "derive_envelope",
    "Envelope",
    "ControllerState",
    "STATUS_BITS",
    "STATE_FIELDS",
    "state_layout",
    "Z_MARGIN",
    "DZ_MARGIN",
    "SENSOR_NOISE_FRACTION",
    "NOISE_SIGMAS",
    "X_MARGIN",
    "FLOOR",
    "REJECT_PHASE",
    "CONFIRM",
    "STUCK_PHASE",
    "STUCK_FORCE_FRACTION",
    "FAULT_RAMP_PERIODS",
    "SOFT_START_PERIODS",
    "SOFT_START_TIME_CONSTANTS",
    "soft_start_samples",
    "MARGINS_WHY",
]

#: Status bits of ``<name>_step`` (``<NAME>_STATUS_<key>``), in bit order.
STATUS_BITS = {
    "INPUT_REJECTED": 1,    # a z[i] non-finite, out of range or jumped: its last good value held
    "NONFINITE_STATE": 2,   # the update gave a NaN or inf state: u = 0, state kept
    "NONFINITE_OUTPUT": 4,  # u from the state is NaN or inf: u = 0, state kept
    "SATURATED": 8,         # some |u[i]| > u_max or |u[i] - u_last[i]| > du_max: limited (state advances)
    "BAD_ARGUMENT": 16,     # C only: a null pointer (nothing read or written)
    "FAULT": 32,            # latched until init: state out of bounds or too many rejected samples; force ramps to 0
    "SENSOR_STUCK": 64,     # with FAULT: a z[i] repeated for more than stuck_limit samples from a moment the force was on
    "SENSOR_OFFSET": 128,   # with FAULT: the running mean of a z[i] beyond offset_max (an offset or a drift)
}

#: The members of ``<name>_state``, in order: ``(name, type, length, comment)``; ``type`` is
#: ``"real"`` or ``"int"``, ``length`` ``"NX"``, ``"NZ"`` or None (a scalar).  The C struct
#: (``controller.h.j2``) and its ctypes mirror (:mod:`cpgdesign.verification.drivers`) are
#: both built from this table.
STATE_FIELDS = (
    ("x", "real", "NX", "controller state"),
    ("z_good", "real", "NZ", "last accepted z (held while samples are rejected)"),
    ("u_last", "real", "NZ", "last output (slew reference; the fault ramp starts from it)"),
    ("held", "int", "NZ", "rejected samples of z[i] in a row"),
    ("valid", "int", "NZ", "consistent samples of z[i] accepted since init, up to CONFIRM (0: the jump is not "
                           "checked; below CONFIRM a jump re-seeds the reference)"),
    ("fault", "int", None, "1: FAULT latched (cleared by init)"),
    ("ramp", "int", None, "samples left of the fault ramp"),
    ("soft", "int", None, "samples since init or engage, counted up to OFFSET_ARM (>= SOFT_START): the soft start's "
                          "and the offset test's clock"),
    ("z_prev", "real", "NZ", "last finite in-range z[i] (a stuck sensor repeats it)"),
    ("stuck", "int", "NZ", "samples in a row z[i] repeated z_prev[i], counted from a sample with the force on"),
    ("z_lp", "real", "NZ", "first low-pass stage of the accepted z[i] (the offset test; 0 until the soft start is "
                           "over)"),
    ("z_mean", "real", "NZ", "second stage: the running mean of z[i] the offset test bounds"),
)


def state_layout(nx: int, nz: int) -> list[tuple[str, str, int | None]]:
    """:data:`STATE_FIELDS` with the lengths resolved: ``(name, type, length or None for a scalar)``."""
    sizes = {"NX": nx, "NZ": nz, None: None}
    return [(key, kind, sizes[length]) for key, kind, length, _ in STATE_FIELDS]

#: Input range: ``z_max_i = Z_MARGIN a_i`` (module notes).
Z_MARGIN = 6.0
#: Default sensor noise (standard deviation) as a fraction of the orbit's amplitude (module notes).
SENSOR_NOISE_FRACTION = 0.05
#: The jump test's noise allowance in standard deviations of one sample: ``dz_noise = NOISE_SIGMAS sigma``.
NOISE_SIGMAS = 5.0
#: Per-sample jump: ``dz_max_i = DZ_MARGIN a_i omega dt``.
DZ_MARGIN = 6.0
#: State bounds: ``x_max_j = X_MARGIN x_j``.
X_MARGIN = 6.0
#: Floor of an orbit peak, as a fraction of the largest peak of its group.
FLOOR = 0.5
#: A held value may lag the fastest orbit by this phase (rad) before FAULT.
REJECT_PHASE = 0.1
#: Samples of z[i] that must agree after init before the first accepted one is trusted as the jump's reference.
CONFIRM = 3
#: A sensor that repeats its sample for this phase of the fastest orbit (rad) is stuck: FAULT.
STUCK_PHASE = 0.5
#: The force is "on" for the stuck test above this fraction of the orbit's largest force.
STUCK_FORCE_FRACTION = 0.25
#: Default offset bound as a fraction of the orbit's amplitude (module notes).
OFFSET_FRACTION = 0.5
#: Time constant of each of the offset test's two low-pass stages, in rad of the design frequency:
#: ``tau = OFFSET_TIME_CONSTANT / omega`` (the orbit's ripple in the mean is ``(omega tau)^-2`` = 1 % of it).
OFFSET_TIME_CONSTANT = 10.0
#: Fault ramp as a fraction of the design period.
FAULT_RAMP_PERIODS = 0.25
#: Time constants of the soft start's first-order rise in its length (module notes).
SOFT_START_TIME_CONSTANTS = 10.0
# SOFT_START_PERIODS (from cpgdesign.design.kinds): the soft start matched to the switch_on scenario's human, in
# design periods (module notes), SOFT_START_TIME_CONSTANTS x its adaptation time constant of 1 design period; the
# RIO kinds' default.  Each controller kind declares its default soft start and how long the offset test waits
# after init or engage (soft_start_periods, offset_arm_periods of its ControllerKind).

#: Why the margins are what they are (module notes), one line for the header's comment.
MARGINS_WHY = (f"margins {Z_MARGIN:g} (z, jump, state): the verification scenarios leave the orbit by up to "
               "4.2 x in z, 4.0 x in the jump and 4.65 x in the state (perturbed start of nominal, free "
               "response of paper_fig2) and must not be rejected or faulted; the AHO's plant schedule enters "
               "through the entries' own orbits")


@dataclass(frozen=True)
class Envelope:
    """The bounds the generated step works in (module notes), as compiled into the C.

    Attributes
    ----------
    z_max, dz_max : ndarray (nz,)
        Input range and per-sample jump limit.
    sensor_noise, dz_noise : ndarray (nz,)
        The stated sensor noise (standard deviation) and the jump test's allowance for it,
        ``NOISE_SIGMAS sensor_noise``.
    stuck_limit : int
        FAULT (with ``SENSOR_STUCK``) after more than this many repeats in a row of a ``z_i``
        counted from a sample with ``|u_last| >= stuck_force`` (0: no stuck test).
    stuck_force : float
        The force above which the stuck test starts counting.
    offset_max : ndarray (nz,)
        FAULT (with ``SENSOR_OFFSET``) when the running mean of ``z_i`` leaves ``|mean| <= offset_max_i``
        (0: no offset test of that DOF).
    offset_time : float
        Time constant (s) of each of the mean's two first-order stages;
        ``offset_rate = 1 - exp(-dt / offset_time)`` per sample.
    offset_arm : int
        Samples after init or engage before the offset test runs (``>= soft_start``).
    x_max : ndarray (nx,)
        State bounds.
    u_max, du_max : float
        Output saturation and slew limit per sample.
    reject_limit : int
        FAULT after more than this many rejected samples in a row.
    fault_ramp_s : float
        Fault ramp time (s); ``fault_ramp`` samples.
    fault_ramp : int
        Samples of the fault ramp (``>= 1``).
    soft_start_periods : float
        Length of the soft start in design periods (0: none).
    soft_start : int
        Samples of the soft start (``>= 0``; 0: none): the force of sample ``k`` after
        init is multiplied by ``1 - exp(-k soft_start_rate)`` while ``k < soft_start``.
    soft_start_rate : float
        :data:`SOFT_START_TIME_CONSTANTS` / ``soft_start`` (0 without a soft start).
    given : tuple of str
        The bounds given as settings (the others are derived).
    notes : dict
        Per bound, how it was derived (the header's comment).
    """

    z_max: np.ndarray
    dz_max: np.ndarray
    x_max: np.ndarray
    u_max: float
    du_max: float
    reject_limit: int
    fault_ramp_s: float
    fault_ramp: int
    soft_start_periods: float = 0.0
    soft_start: int = 0
    soft_start_rate: float = 0.0
    given: tuple = ()
    notes: dict = field(default_factory=dict)
    sensor_noise: np.ndarray | None = None
    dz_noise: np.ndarray | None = None
    stuck_limit: int = 0
    stuck_force: float = 0.0
    offset_max: np.ndarray | None = None
    offset_time: float = 0.0
    offset_rate: float = 0.0
    offset_arm: int = 0

    def __post_init__(self):
        zeros = np.zeros(np.size(self.z_max))
        for key in ("sensor_noise", "dz_noise", "offset_max"):  # none stated: no allowance (as before the noise existed)
            if getattr(self, key) is None:
                object.__setattr__(self, key, zeros.copy())


@dataclass
class ControllerState:
    """All of ``<name>_state`` (:data:`STATE_FIELDS`), as the toolkit's step keeps it.

    Attributes
    ----------
    x : ndarray (nx,)
    z_good, u_last : ndarray (nz,)
        ``u_last`` may be None: the last output is not known (:meth:`DiscreteController.step`
        from a bare controller state), and the slew limit is not applied.
    held, valid : ndarray (nz,) of int
    fault, ramp : int
    soft : int
        Samples of the soft start done since init.
    z_prev : ndarray (nz,)
        The last finite in-range sample of each ``z_i``.
    stuck : ndarray (nz,) of int
        Repeats of ``z_prev`` in a row (the stuck-sensor test).
    z_lp, z_mean : ndarray (nz,)
        The offset test's two low-pass stages of the accepted ``z_i``.
    """

    x: np.ndarray
    z_good: np.ndarray
    u_last: np.ndarray | None
    held: np.ndarray
    valid: np.ndarray
    fault: int = 0
    ramp: int = 0
    soft: int = 0
    z_prev: np.ndarray | None = None
    stuck: np.ndarray | None = None
    z_lp: np.ndarray | None = None
    z_mean: np.ndarray | None = None

    def __post_init__(self):
        n = np.size(self.z_good)
        for key in ("z_prev", "z_lp", "z_mean"):
            if getattr(self, key) is None:
                setattr(self, key, np.zeros(n))
        if self.stuck is None:
            self.stuck = np.zeros(n, dtype=int)

    def copy(self) -> "ControllerState":
        """A deep copy (every member of :data:`STATE_FIELDS`)."""
        values = {}
        for key, _, length, _ in STATE_FIELDS:
            v = getattr(self, key)
            values[key] = (None if v is None else v.copy()) if length is not None else int(v)
        return ControllerState(**values)

    def equals(self, other: "ControllerState") -> bool:
        """Every member equal (bit for bit in the reals; NaN never occurs in a state the step keeps)."""
        for key, _, length, _ in STATE_FIELDS:
            a, b = getattr(self, key), getattr(other, key)
            if length is None:
                same = a == b
            elif a is None or b is None:  # only u_last may be unknown
                same = a is None and b is None
            else:
                same = np.array_equal(a, b)
            if not same:
                return False
        return True


def fastest_rate(cont: ContinuousController) -> float:
    """Largest eigenvalue modulus of ``df/dx`` over the controller's probe states (1/s).

    The probes are where the controller operates (see
    :mod:`cpgdesign.codegen.controllers`): for the RIO every sigmoid slope in
    ``[0, 1]``, for the AHO its initial state and its entrainment orbit.
    """
    x = ca.SX.sym("x", cont.nx)
    z = ca.SX.sym("z", cont.nz)
    jac = ca.Function("jacobian_f", [x, z], [ca.jacobian(cont.f(x, z), x)])
    rho = 0.0
    for xp, zp in cont.probes:
        eig = np.linalg.eigvals(np.asarray(jac(xp, zp), dtype=float))
        rho = max(rho, float(np.max(np.abs(eig))))
    return stated(rho)


#: The discrete step the C is emitted from is the design layer's (one definition, shared with
#: ``load_design(...).nlsys(dt)``).
rk4_step_function = discrete_step


def _floored(peaks, groups=None) -> np.ndarray:
    """Orbit peaks, each floored at :data:`FLOOR` of the largest peak of its group."""
    peaks = np.abs(np.asarray(peaks, dtype=float))
    groups = np.zeros(peaks.size, dtype=int) if groups is None else np.asarray(groups, dtype=int)
    out = peaks.copy()
    for gr in set(groups.tolist()):
        sel = groups == gr
        out[sel] = np.maximum(peaks[sel], FLOOR * peaks[sel].max())
    return out


def _stated_array(values, key: str, given: list) -> np.ndarray:
    """A derived envelope entry at the stated precision (:func:`~.controllers.stated`); a given one unchanged."""
    a = np.asarray(values, dtype=float)
    return a if key in given else np.array([stated(v) for v in np.atleast_1d(a)], dtype=float).reshape(a.shape)


def derive_envelope(cont: ContinuousController, settings: CodegenSettings, u_max: float, rho: float,
                    label: str = "design.json", substeps: int = 1) -> Envelope:
    """The envelope of the generated step (module notes): derived from the design orbit, or as given.

    Parameters
    ----------
    cont : ContinuousController
        With its :attr:`~cpgdesign.codegen.controllers.ContinuousController.orbit`.
    settings : CodegenSettings
        ``dt`` and the envelope overrides (``None``: derived).
    u_max : float
        The output limit in force (``cont.u_max`` or ``--u-max``).
    rho : float
        The controller's fastest rate (:func:`fastest_rate`), 1/s.
    label : str
        File name for error messages.
    substeps : int
        RK4 steps per sample (the RIO's proven state bound is for this step).

    Returns
    -------
    Envelope

    Raises
    ------
    SpecError
        An override of the wrong length, or a design orbit without motion (no default).
    """
    from .settings import ENVELOPE_OPTIONS

    orb, dt, nz, nx = cont.orbit, settings.dt, cont.nz, cont.nx
    need = [k for k in ("z_max", "dz_max", "x_max", "reject_limit", "fault_ramp", "sensor_noise", "stuck_limit",
                        "offset_max", "offset_time")
            if getattr(settings, k) is None]
    if orb is None and need:
        raise SpecError(f"{label}: the controller has no design orbit to derive the envelope from; give "
                        + ", ".join(ENVELOPE_OPTIONS[k] for k in need))
    given, notes = [], {}

    def pick(key, derived, n=None, what=""):
        value = getattr(settings, key)
        if value is None:
            return derived()
        given.append(key)
        notes[key] = f"given with {ENVELOPE_OPTIONS[key]}"
        return per_entry(ENVELOPE_OPTIONS[key], value, n, what) if n is not None else value

    def z_max():
        a = _floored(orb.amplitude)
        notes["z_max"] = f"{Z_MARGIN:g} x the orbit's amplitude of each z[i] (floored at {FLOOR:g} x the largest)"
        return Z_MARGIN * a

    def dz_max():
        v = _floored(orb.speed)
        notes["dz_max"] = (f"{DZ_MARGIN:g} x the orbit's speed of each z[i] (amplitude x omega, floored at "
                           f"{FLOOR:g} x the largest) x dt")
        return DZ_MARGIN * v * dt

    def sensor_noise():
        notes["sensor_noise"] = (f"{SENSOR_NOISE_FRACTION:g} x the orbit's amplitude of each z[i] (floored at "
                                 f"{FLOOR:g} x the largest): white noise up to this level is rejected on under "
                                 "0.1 % of the samples (codegen --sensor-noise states a sensor's own)")
        return SENSOR_NOISE_FRACTION * _floored(orb.amplitude)

    def offset_max():
        notes["offset_max"] = (f"{OFFSET_FRACTION:g} x the orbit's amplitude of each z[i] (floored at {FLOOR:g} x the "
                               "largest): the running mean of a z[i] beyond it latches FAULT (an offset or a drift "
                               "of the sensor; codegen --offset-max states a rig's own, 0 switches the test off)")
        return OFFSET_FRACTION * _floored(orb.amplitude)

    def offset_time():
        notes["offset_time"] = (f"{OFFSET_TIME_CONSTANT:g} / omega, omega = {orb.omega!r} rad/s: the orbit's ripple "
                                f"in the mean is (omega tau)^-2 = {OFFSET_TIME_CONSTANT ** -2:g} of its amplitude")
        return OFFSET_TIME_CONSTANT / orb.omega

    def x_max():
        if cont.rio_units is not None:
            bound = rio_state_bound(cont.rio_units, zm, dt, substeps)
            if bound is not None:
                peak = np.max(orb.x_peak / bound) if orb is not None else None
                notes["x_max"] = (f"the RIO's state bound from init for every accepted input (|z[i]| <= z_max[i]; "
                                  f"|psi| <= 1), proved for this step (RK4, dt, substeps), x {ROUNDING_FACTOR:g} "
                                  "for rounding (codegen/state_bound.py): it covers every mode the C runs in "
                                  "(closed loop, before switch-on, a bench driven by any z)"
                                  + (f"; the closed-loop orbit reaches {peak:.3g} of it" if peak is not None else ""))
                return bound
        notes["x_max"] = (f"{X_MARGIN:g} x the orbit's peak of each state (floored at {FLOOR:g} x the largest "
                          "of its kind)")
        return X_MARGIN * _floored(orb.x_peak, orb.x_groups)

    def du_max():
        notes["du_max"] = (f"the design's default u_max ({cont.u_max!r}) x rho x dt: its full range in 1/rho, "
                           f"rho = {rho:.6g} 1/s the fastest rate")
        return cont.u_max * rho * dt

    def reject_limit():
        notes["reject_limit"] = (f"floor({REJECT_PHASE:g} rad / (omega_max dt)), omega_max = {orb.omega_max!r} "
                                 "rad/s: a held value lags by < 10 % of the amplitude")
        return max(1, int(math.floor(REJECT_PHASE / (orb.omega_max * dt) + 1e-9)))

    def stuck_limit():
        notes["stuck_limit"] = (f"ceil({STUCK_PHASE:g} rad / (omega_max dt)), omega_max = {orb.omega_max!r} rad/s: "
                                "a sensor that repeats its sample that long, from a moment the force was on, is "
                                "stuck (an encoder's dwell at a turning point is shorter, module notes)")
        return max(1, int(math.ceil(STUCK_PHASE / (orb.omega_max * dt) - 1e-9)))

    def fault_ramp():
        notes["fault_ramp"] = (f"{FAULT_RAMP_PERIODS:g} x the design period 2 pi / omega, omega = {orb.omega!r} "
                               "rad/s (peak force to zero on the orbit)")
        return FAULT_RAMP_PERIODS * 2 * math.pi / orb.omega

    def soft_start():
        periods = kind_of(cont.controller).soft_start_periods
        if periods > 0:
            notes["soft_start"] = (f"{periods:g} design periods, matched to a human who sheds the machine's share "
                                   "of the force with a time constant of one design period (cpgdesign verify "
                                   "--scenario switch_on); --soft-start 0 switches it off")
        else:
            notes["soft_start"] = ("none by default: the AHO's force starts at 0 and grows as its damping estimate "
                                   "adapts")
        return periods

    # derived constants at their stated precision (byte-reproducible across machines), given ones as given
    zm = _stated_array(pick("z_max", z_max, nz, "DOF"), "z_max", given)
    dzm = _stated_array(pick("dz_max", dz_max, nz, "DOF"), "dz_max", given)
    noise = _stated_array(pick("sensor_noise", sensor_noise, nz, "DOF"), "sensor_noise", given)
    if not np.all(np.isfinite(noise) & (noise >= 0)):
        raise SpecError(f"{label}: the design orbit gives no sensor_noise; give {ENVELOPE_OPTIONS['sensor_noise']}")
    dz_noise = np.array([stated(NOISE_SIGMAS * v) for v in noise])
    notes["dz_noise"] = f"{NOISE_SIGMAS:g} x sensor_noise (the difference of two noisy samples at 3.5 sigma)"
    xm = _stated_array(pick("x_max", x_max, nx, "state"), "x_max", given)
    dum = float(_stated_array([pick("du_max", du_max)], "du_max", given)[0])
    rl = int(pick("reject_limit", reject_limit))
    sl = int(pick("stuck_limit", stuck_limit))
    om = _stated_array(pick("offset_max", offset_max, nz, "DOF"), "offset_max", given)
    if not np.all(np.isfinite(om) & (om >= 0)):
        raise SpecError(f"{label}: the design orbit gives no offset_max; give {ENVELOPE_OPTIONS['offset_max']}")
    ot = float(_stated_array([pick("offset_time", offset_time)], "offset_time", given)[0])
    if not (math.isfinite(ot) and ot > 0 and ot / dt <= 2**30):
        raise SpecError(f"{ENVELOPE_OPTIONS['offset_time']}: {ot!r} s must be > 0 and at most 2**30 samples of "
                        f"{dt!r} s")
    orate = stated(-math.expm1(-dt / ot))
    notes["offset_rate"] = "1 - exp(-dt / offset_time) per sample, each of the two stages"
    if orb is not None:
        sf = stated(STUCK_FORCE_FRACTION * min(orb.u_peak, float(u_max)))
        notes["stuck_force"] = (f"{STUCK_FORCE_FRACTION:g} x the orbit's largest force ({orb.u_peak:.6g}, at most "
                                "u_max)")
    else:
        sf = stated(STUCK_FORCE_FRACTION * float(u_max))
        notes["stuck_force"] = f"{STUCK_FORCE_FRACTION:g} x u_max (no design orbit)"
    fr = float(pick("fault_ramp", fault_ramp))
    for key, v in (("z_max", zm), ("dz_max", dzm), ("x_max", xm), ("du_max", np.array([dum]))):
        if not (np.all(np.isfinite(v)) and np.all(v > 0)):
            raise SpecError(f"{label}: the design orbit gives no {key} (some bound is 0 or not finite); give "
                            f"{ENVELOPE_OPTIONS[key]}")
    ss = float(pick("soft_start", soft_start))
    if not fr / dt <= 2**30:  # an int of the C (and no 300-digit literal)
        raise SpecError(f"{ENVELOPE_OPTIONS['fault_ramp']}: {fr!r} s are {fr / dt:.6g} samples of {dt!r} s "
                        "(at most 2**30)")
    n_ramp = max(1, int(round(fr / dt)))
    n_soft = soft_start_samples(ss, orb.omega if orb is not None else None, dt, label)
    arm_periods = kind_of(cont.controller).offset_arm_periods if orb is not None else 0.0
    n_arm = max(n_soft, int(round(arm_periods * 2 * math.pi / (orb.omega * dt))) if arm_periods else 0)
    notes["offset_arm"] = (f"{n_arm} samples after init or engage: the soft start"
                           + (f", or {arm_periods:g} design periods if longer (the {cont.controller.upper()} adapts "
                              "that long from a displaced start)" if arm_periods else ""))
    if ss > 0:
        notes["soft_start"] += (f": the force rises as 1 - exp(-{SOFT_START_TIME_CONSTANTS:g} t / T_s) over "
                                f"T_s = {ss!r} design periods, {n_soft} samples")
    return Envelope(z_max=zm, dz_max=dzm, x_max=xm, u_max=float(u_max), du_max=dum, reject_limit=rl,
                    fault_ramp_s=fr, fault_ramp=n_ramp, soft_start_periods=ss, soft_start=n_soft,
                    soft_start_rate=SOFT_START_TIME_CONSTANTS / n_soft if n_soft else 0.0,
                    given=tuple(given), notes=notes, sensor_noise=noise, dz_noise=dz_noise, stuck_limit=sl,
                    stuck_force=sf, offset_max=om, offset_time=ot, offset_rate=orate, offset_arm=n_arm)


def soft_start_samples(periods: float, omega: float | None, dt: float, label: str = "design.json") -> int:
    """Samples of a soft start of ``periods`` design periods: ``round(periods 2 pi / (omega dt))`` (0 for 0).

    A soft start that is not zero lasts at least one sample.

    Parameters
    ----------
    periods : float
        Design periods (``>= 0``).
    omega : float or None
        The design's frequency (rad/s); None: no design orbit.
    dt : float
        Sample time (s).
    label : str
        File name for error messages.

    Returns
    -------
    int

    Raises
    ------
    SpecError
        A soft start given without a design frequency to count its periods with, or one
        of more than 2**30 samples.
    """
    if periods == 0:
        return 0
    if omega is None or not (math.isfinite(omega) and omega > 0):
        raise SpecError(f"{label}: --soft-start is in design periods, and the controller has no design "
                        "frequency (give --soft-start 0)")
    n = max(1, int(round(periods * 2 * math.pi / (omega * dt))))
    if n > 2**30:
        raise SpecError(f"--soft-start: {periods!r} design periods are {n} samples of {dt!r} s (at most 2**30)")
    return n


def soft_start_description(env: Envelope, real: str) -> dict:
    """What the generated C needs of the soft start: its macros' values and the header's lines about it.

    Parameters
    ----------
    env : Envelope
    real : {"double", "float"}

    Returns
    -------
    dict
        ``samples`` (``<NAME>_SOFT_START``), ``rate`` (the C literal of
        ``<NAME>_SOFT_START_RATE``, None without a soft start), ``exp`` (the C function,
        ``exp`` or ``expf``) and ``lines`` (the header's comment, wrapped).
    """
    from .emit import c_literal

    rate = c_literal(env.soft_start_rate, real, "soft start rate") if env.soft_start else None
    text = (f"soft_start = {env.soft_start} samples ({env.soft_start_periods!r} design periods): "
            + env.notes.get("soft_start", ""))
    lines = textwrap.wrap(text, width=92, subsequent_indent="  ", break_long_words=False, break_on_hyphens=False)
    return {"samples": int(env.soft_start), "rate": rate, "exp": "exp" if real == "double" else "expf",
            "lines": lines}


@dataclass(frozen=True)
class DiscreteController:
    """A design's controller discretised at a sample time (what the C computes).

    Attributes
    ----------
    name, controller : str
    step_function : casadi.Function
        ``<name>_step(x, z) -> (x_next, u)`` (:func:`rk4_step_function`); ``u`` before
        saturation.
    x0 : ndarray (nx,)
        State set by ``<name>_init``.
    state_names : tuple of str
    dt : float
    substeps : int
    real : str
        ``"double"`` or ``"float"`` (the C type; this object always computes in double).
    u_max : float
    rho : float
        Fastest rate of the controller (:func:`fastest_rate`), 1/s.
    continuous : ContinuousController
    envelope : Envelope
        The input, state and output bounds (module notes).
    """

    name: str
    controller: str
    step_function: ca.Function
    x0: np.ndarray
    state_names: tuple
    dt: float
    substeps: int
    real: str
    u_max: float
    rho: float
    continuous: ContinuousController
    envelope: Envelope

    @cached_property
    def _buffer(self):
        """``step_function`` bound to fixed numpy arrays (``casadi.Function.buffer``): one call costs
        about 0.1 us instead of about 20 us, with the same evaluation (the same arithmetic)."""
        buf, trigger = self.step_function.buffer()
        x, z = np.zeros(self.nx), np.zeros(self.nz)
        xn, u = np.zeros(self.nx), np.zeros(self.nz)
        for i, a in enumerate((x, z)):
            buf.set_arg(i, memoryview(a))
        for i, a in enumerate((xn, u)):
            buf.set_res(i, memoryview(a))
        return buf, trigger, x, z, xn, u

    def step_at(self, dt: float) -> ca.Function:
        """The step of this controller at the sample time ``dt``: :attr:`step_function` at :attr:`dt`, else
        rebuilt with the same substeps and output rule (:func:`~cpgdesign.design.models.controller.discrete_output`)."""
        if dt == self.dt:
            return self.step_function
        cont = self.continuous
        return rk4_step_function(cont.f, cont.h, dt, self.substeps, name="step", output=discrete_output(cont.controller))

    def evaluate_step(self, x, z) -> tuple[np.ndarray, np.ndarray]:
        """``step_function(x, z)`` as numpy arrays ``(x_next, u)`` (copies), through :attr:`_buffer`."""
        _, trigger, xb, zb, xn, u = self._buffer
        xb[:] = np.asarray(x, dtype=float).reshape(self.nx)
        zb[:] = np.asarray(z, dtype=float).reshape(self.nz)
        trigger()
        return xn.copy(), u.copy()

    @property
    def nx(self) -> int:
        """Number of states (``<NAME>_NX``)."""
        return self.step_function.size1_in(0)

    @property
    def nz(self) -> int:
        """Number of measured positions and of forces (``<NAME>_NZ``)."""
        return self.step_function.size1_in(1)

    def init_state(self, x0=None) -> ControllerState:
        """The state ``<name>_init`` sets (``x0`` replaces the controller state, the rest as after init).

        Parameters
        ----------
        x0 : array_like (nx,), optional
            Default :attr:`x0`.

        Returns
        -------
        ControllerState
        """
        x = self.x0 if x0 is None else x0
        return ControllerState(x=np.array(x, dtype=float).reshape(self.nx), z_good=np.zeros(self.nz),
                               u_last=np.zeros(self.nz), held=np.zeros(self.nz, dtype=int),
                               valid=np.zeros(self.nz, dtype=int), fault=0, ramp=0)

    @property
    def engage_keeps_state(self) -> bool:
        """``<NAME>_ENGAGE_KEEPS_STATE``: ``<name>_engage`` keeps the state (True) or is ``<name>_init``.

        The state is kept for a RIO whose forced multiplier (``x_d`` of (10) driven by ``z``
        alone, every mode) is below ``ENGAGE_FORCED_MAX`` (:mod:`cpgdesign.design.rio.switch_on`): stepped while its force is not
        applied, driven by the person's motion, it converges to the orbit's state, so at the
        switch the force is the orbit's at once (under the soft start) and nothing builds up
        slowly.  A forced-unstable RIO drifts from the orbit while its force is off (its state
        stays within ``x_max``: the proven bound) and an AHO adapts to the person instead of the
        plant: both are switched on from their initial state.
        """
        return kind_of(self.controller).engage_keeps_state and engage_keeps_state(self.continuous.forced_floquet_max)

    def engage_state(self, state: ControllerState) -> ControllerState:
        """The state after ``<name>_engage(state)`` (a copy; unchanged while FAULT is latched)."""
        if state.fault:
            return state.copy()
        if not self.engage_keeps_state:
            return self.init_state()
        out = state.copy()
        out.u_last = np.zeros(self.nz)
        out.soft = 0
        out.stuck = np.zeros(self.nz, dtype=int)
        out.z_lp, out.z_mean = np.zeros(self.nz), np.zeros(self.nz)
        return out

    def _ramp(self, s: ControllerState) -> np.ndarray:
        """One sample of the fault ramp: ``u = u_last ramp / fault_ramp`` (``ramp`` counted down first)."""
        n = self.envelope.fault_ramp
        if s.ramp > 0:
            s.ramp -= 1
        if s.ramp == 0 or s.u_last is None:
            return np.zeros(self.nz)
        return s.u_last * (float(s.ramp) / float(n))

    def _soft_gain(self, s: ControllerState) -> float | None:
        """The soft start's factor of this sample, ``1 - exp(-soft rate)`` (1 after it), and ``soft`` counted up
        (to ``offset_arm``).

        None without a soft start (``soft_start = 0``: the force is not multiplied).
        """
        n = self.envelope.soft_start
        gain = None
        if n > 0:
            gain = 1.0 - math.exp(-float(s.soft) * self.envelope.soft_start_rate) if s.soft < n else 1.0
        if s.soft < max(n, self.envelope.offset_arm):  # the clock of the soft start and of the offset test's arming
            s.soft += 1
        return gain

    def step_state(self, state: ControllerState, z) -> tuple[ControllerState, np.ndarray, int]:
        """One sample with the semantics and the floating-point operations of ``<name>_step`` (double).

        Parameters
        ----------
        state : ControllerState
            All of ``<name>_state`` at the start of the sample (not modified).
        z : array_like (nz,)
            Measured positions.

        Returns
        -------
        state : ControllerState
            The state after the sample.
        u : ndarray (nz,)
            Force.
        status : int
            Sum of :data:`STATUS_BITS`.
        """
        bits, env = STATUS_BITS, self.envelope
        s = state.copy()
        z = np.asarray(z, dtype=float).reshape(self.nz)
        if s.fault:
            return s, self._ramp(s), bits["FAULT"]
        status, fault, stuck = 0, False, False
        z_in = np.empty(self.nz)
        force_on = s.u_last is not None and bool(np.any(np.abs(s.u_last) >= env.stuck_force))
        for i in range(self.nz):  # the input screening, DOF by DOF, in the C's order
            zi = float(z[i])
            ok = math.isfinite(zi) and abs(zi) <= env.z_max[i]
            if ok and env.stuck_limit > 0:  # the stuck test, on every finite in-range sample
                if s.valid[i] and abs(zi - s.z_prev[i]) <= 0.0 and (force_on or s.stuck[i] > 0):
                    if s.stuck[i] < env.stuck_limit:
                        s.stuck[i] += 1
                    else:
                        stuck = True
                else:
                    s.stuck[i] = 0
            if ok:
                s.z_prev[i] = zi
            reseed = False
            if ok and s.valid[i]:
                ok = abs(zi - s.z_good[i]) <= env.dz_max[i] * float(s.held[i] + 1) + env.dz_noise[i]
                reseed = (not ok) and s.valid[i] < CONFIRM
            if ok:
                s.z_good[i], s.held[i] = zi, 0
                if s.valid[i] < CONFIRM:
                    s.valid[i] += 1
            else:  # rejected; during the acquisition (valid < CONFIRM) the sample re-seeds the reference
                status |= bits["INPUT_REJECTED"]
                if reseed:
                    s.z_good[i], s.valid[i] = zi, 1
                if s.held[i] < env.reject_limit:
                    s.held[i] += 1
                else:
                    fault = True
            z_in[i] = s.z_good[i]
        if stuck:
            return self._latch(s, status | bits["SENSOR_STUCK"])
        if fault:
            return self._latch(s, status)
        if s.soft >= env.offset_arm and self._offset(s, z_in):
            return self._latch(s, status | bits["SENSOR_OFFSET"])
        xn, u = self.evaluate_step(s.x, z_in)
        if not np.all(np.isfinite(xn)):
            status |= bits["NONFINITE_STATE"]
        if not np.all(np.isfinite(u)):
            status |= bits["NONFINITE_OUTPUT"]
        if status & (bits["NONFINITE_STATE"] | bits["NONFINITE_OUTPUT"]):
            zero = np.zeros(self.nz)
            if s.u_last is not None:
                s.u_last = zero.copy()
            return s, zero, status
        if not np.all(np.abs(xn) <= env.x_max):
            return self._latch(s, status)
        s.x = xn
        gain = self._soft_gain(s)
        out = np.empty(self.nz)
        for i in range(self.nz):  # the soft start, saturation, then the slew limit, in the C's order
            v = float(u[i])
            if gain is not None:
                v = v * gain
            if v > env.u_max:
                v, status = env.u_max, status | bits["SATURATED"]
            elif v < -env.u_max:
                v, status = -env.u_max, status | bits["SATURATED"]
            if s.u_last is not None:
                hi, lo = s.u_last[i] + env.du_max, s.u_last[i] - env.du_max
                if v > hi:
                    v, status = hi, status | bits["SATURATED"]
                elif v < lo:
                    v, status = lo, status | bits["SATURATED"]
            out[i] = v
        if s.u_last is not None:
            s.u_last = out.copy()
        return s, out, status

    def _offset(self, s: ControllerState, z_in: np.ndarray) -> bool:
        """The offset test of one sample (the soft start over): both low-pass stages advanced, True past a bound."""
        env, out = self.envelope, False
        c = env.offset_rate
        for i in range(self.nz):
            if env.offset_max[i] > 0.0:
                s.z_lp[i] = s.z_lp[i] + c * (z_in[i] - s.z_lp[i])
                s.z_mean[i] = s.z_mean[i] + c * (s.z_lp[i] - s.z_mean[i])
                if abs(s.z_mean[i]) > env.offset_max[i]:
                    out = True
        return out

    def _latch(self, s: ControllerState, status: int) -> tuple[ControllerState, np.ndarray, int]:
        """FAULT: latched, the state frozen, the first sample of the force ramp."""
        s.fault, s.ramp = 1, self.envelope.fault_ramp
        return s, self._ramp(s), status | STATUS_BITS["FAULT"]

    def step(self, x, z, soft: int | None = None) -> tuple[np.ndarray, np.ndarray, int]:
        """One sample from a bare controller state ``x`` (the envelope's history unknown).

        :meth:`step_state` from the state ``<name>_init`` sets with ``x`` in place of the
        design's initial state and the last output unknown: the input is screened against
        the range only (no previous sample), a rejected one is replaced by 0, and the slew
        limit is not applied.  Exact against the C only where the envelope did not act;
        use :meth:`step_state` with the C's whole state otherwise.

        Parameters
        ----------
        x : array_like (nx,)
            Controller state at the start of the sample.
        z : array_like (nz,)
            Measured positions.
        soft : int, optional
            Samples of the soft start done (``<name>_state.soft``); default: the soft start
            is over (the force not multiplied).

        Returns
        -------
        x_next : ndarray (nx,)
            Next state (``x`` itself on a non-finite state or output, or a FAULT).
        u : ndarray (nz,)
            Force, saturated at ``+-u_max``; zeros on a non-finite state or output.
        status : int
            Sum of :data:`STATUS_BITS`.
        """
        st = self.init_state(x)
        st.u_last = None
        st.soft = self.envelope.soft_start if soft is None else int(soft)
        nxt, u, status = self.step_state(st, z)
        return nxt.x, u, status

    def run(self, z, state: ControllerState | None = None) -> tuple[list, np.ndarray, np.ndarray]:
        """:meth:`step_state` over a sequence of inputs, from ``state`` (default: after init).

        Parameters
        ----------
        z : array_like (N, nz)
        state : ControllerState, optional

        Returns
        -------
        states : list of ControllerState
            ``N + 1`` states, ``states[0]`` the initial one.
        u : ndarray (N, nz)
        status : ndarray (N,) of int
        """
        z = np.asarray(z, dtype=float).reshape(-1, self.nz)
        states = [self.init_state() if state is None else state.copy()]
        us = np.empty((len(z), self.nz))
        st = np.zeros(len(z), dtype=int)
        for k, zk in enumerate(z):
            nxt, us[k], st[k] = self.step_state(states[-1], zk)
            states.append(nxt)
        return states, us, st

    def simulate(self, z, x0=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run the controller over a sequence of inputs from ``<name>_init`` (:meth:`run`).

        Parameters
        ----------
        z : array_like (N, nz)
        x0 : array_like (nx,), optional
            Controller state to start from (default :attr:`x0`); the rest of the state
            as after init.

        Returns
        -------
        x : ndarray (N + 1, nx)
            Controller states, ``x[0] = x0``.
        u : ndarray (N, nz)
        status : ndarray (N,) of int
        """
        states, us, st = self.run(z, self.init_state(x0))
        return np.array([s.x for s in states]), us, st


def discrete_controller(design, settings: CodegenSettings | None = None, label: str = "design.json") -> DiscreteController:
    """Discretise a design's controller at ``settings.dt``, with its envelope.

    Parameters
    ----------
    design : dict or ContinuousController
        A parsed ``design.json`` (checked by
        :func:`cpgdesign.codegen.controllers.continuous_controller`) or its controller.
    settings : CodegenSettings, optional
        Default ``CodegenSettings()`` (double, 1 ms, the envelope derived).
    label : str
        File name used in error messages.

    Returns
    -------
    DiscreteController

    Raises
    ------
    SpecError
        Bad design, ``dt`` too long for the controller (see
        :mod:`cpgdesign.codegen.settings`), or a bad envelope override.
    """
    settings = CodegenSettings() if settings is None else settings
    cont = design if isinstance(design, ContinuousController) else continuous_controller(design, label)
    rho = fastest_rate(cont)
    substeps = settings.resolve_substeps(rho)
    step = rk4_step_function(cont.f, cont.h, settings.dt, substeps, name=f"{cont.name}_step",
                             output=discrete_output(cont.controller))
    u_max = cont.u_max if settings.u_max is None else settings.u_max
    if settings.u_max is not None:  # the header documents the limit in force, not the default
        cont = dataclasses.replace(cont, description={
            **cont.description,
            "u_max": f"{float(u_max)!r}, given with --u-max (the controller's own bound would be "
                     f"{cont.u_max!r}: {cont.description.get('u_max', '')})"})
    envelope = derive_envelope(cont, settings, float(u_max), rho, label, substeps=substeps)
    cont = dataclasses.replace(cont, description={**cont.description,
                                                  "soft_start": soft_start_description(envelope, settings.real)})
    return DiscreteController(
        name=cont.name, controller=cont.controller, step_function=step, x0=np.array(cont.x0, dtype=float),
        state_names=cont.state_names, dt=settings.dt, substeps=substeps, real=settings.real, u_max=float(u_max),
        rho=rho, continuous=cont, envelope=envelope,
    )
