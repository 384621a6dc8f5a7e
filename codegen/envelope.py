"""The envelope of the generated step: the bounds the C works in, derived at codegen from the design orbit.

:func:`derive_envelope` gives the :class:`Envelope` of a controller at a sample time; the toolkit's
discrete controller (:mod:`cpgdesign.codegen.discrete`, which re-exports every name here) and the
generated C (:mod:`cpgdesign.codegen.generate`) work inside it.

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
  :func:`~cpgdesign.codegen.discrete.fastest_rate`; a property of the design, so an actuator limit given with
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

import math
import textwrap
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import SOFT_START_PERIODS, kind_of

from .controllers import ContinuousController, stated
from .settings import ENVELOPE_OPTIONS, CodegenSettings, per_entry
from .state_bound import ROUNDING_FACTOR, rio_state_bound

__all__ = [
    "Envelope",
    "derive_envelope",
    "soft_start_samples",
    "soft_start_description",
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
    "OFFSET_FRACTION",
    "OFFSET_TIME_CONSTANT",
    "FAULT_RAMP_PERIODS",
    "SOFT_START_PERIODS",
    "SOFT_START_TIME_CONSTANTS",
    "MARGINS_WHY",
]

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

class _Derivation:
    """One envelope's derivation: its inputs, the bounds given as settings and each bound's note (module notes)."""

    def __init__(self, cont: ContinuousController, settings: CodegenSettings, u_max: float, rho: float,
                 label: str, substeps: int):
        self.cont, self.settings, self.u_max, self.rho, self.label, self.substeps = (cont, settings, u_max, rho,
                                                                                      label, substeps)
        self.orb, self.dt = cont.orbit, settings.dt
        self.given, self.notes = [], {}

    def need_orbit(self) -> None:
        """Refuse a controller without a design orbit when some bound is to be derived from it."""
        need = [k for k in ("z_max", "dz_max", "x_max", "reject_limit", "fault_ramp", "sensor_noise", "stuck_limit",
                            "offset_max", "offset_time")
                if getattr(self.settings, k) is None]
        if self.orb is None and need:
            raise SpecError(f"{self.label}: the controller has no design orbit to derive the envelope from; give "
                            + ", ".join(ENVELOPE_OPTIONS[k] for k in need))

    def pick(self, key, derived, n=None, what=""):
        """The bound ``key`` as given in the settings (checked per entry), else ``derived()``."""
        value = getattr(self.settings, key)
        if value is None:
            return derived()
        self.given.append(key)
        self.notes[key] = f"given with {ENVELOPE_OPTIONS[key]}"
        return per_entry(ENVELOPE_OPTIONS[key], value, n, what) if n is not None else value

    def stated_pick(self, key, derived, n=None, what="") -> np.ndarray:
        """:meth:`pick` at the stated precision (byte-reproducible across machines), a given bound as given."""
        return _stated_array(self.pick(key, derived, n, what), key, self.given)

    def z_max(self):
        """The derived input range."""
        a = _floored(self.orb.amplitude)
        self.notes["z_max"] = f"{Z_MARGIN:g} x the orbit's amplitude of each z[i] (floored at {FLOOR:g} x the largest)"
        return Z_MARGIN * a

    def dz_max(self):
        """The derived per-sample jump."""
        v = _floored(self.orb.speed)
        self.notes["dz_max"] = (f"{DZ_MARGIN:g} x the orbit's speed of each z[i] (amplitude x omega, floored at "
                                f"{FLOOR:g} x the largest) x dt")
        return DZ_MARGIN * v * self.dt

    def sensor_noise(self):
        """The derived sensor noise."""
        self.notes["sensor_noise"] = (f"{SENSOR_NOISE_FRACTION:g} x the orbit's amplitude of each z[i] (floored at "
                                      f"{FLOOR:g} x the largest): white noise up to this level is rejected on under "
                                      "0.1 % of the samples (codegen --sensor-noise states a sensor's own)")
        return SENSOR_NOISE_FRACTION * _floored(self.orb.amplitude)

    def offset_max(self):
        """The derived offset bound."""
        self.notes["offset_max"] = (f"{OFFSET_FRACTION:g} x the orbit's amplitude of each z[i] (floored at {FLOOR:g} x "
                                    "the largest): the running mean of a z[i] beyond it latches FAULT (an offset or a "
                                    "drift of the sensor; codegen --offset-max states a rig's own, 0 switches the test "
                                    "off)")
        return OFFSET_FRACTION * _floored(self.orb.amplitude)

    def offset_time(self):
        """The derived time constant of the offset test's stages."""
        orb = self.orb
        self.notes["offset_time"] = (f"{OFFSET_TIME_CONSTANT:g} / omega, omega = {orb.omega!r} rad/s: the orbit's "
                                     f"ripple in the mean is (omega tau)^-2 = {OFFSET_TIME_CONSTANT ** -2:g} of its "
                                     "amplitude")
        return OFFSET_TIME_CONSTANT / orb.omega

    def x_max(self, zm):
        """The derived state bounds: the RIO's proven bound for the input range ``zm``, else the orbit's peaks."""
        cont, orb = self.cont, self.orb
        if cont.rio_units is not None:
            bound = rio_state_bound(cont.rio_units, zm, self.dt, self.substeps)
            if bound is not None:
                peak = np.max(orb.x_peak / bound) if orb is not None else None
                self.notes["x_max"] = (f"the RIO's state bound from init for every accepted input (|z[i]| <= "
                                       f"z_max[i]; |psi| <= 1), proved for this step (RK4, dt, substeps), x "
                                       f"{ROUNDING_FACTOR:g} for rounding (codegen/state_bound.py): it covers every "
                                       "mode the C runs in (closed loop, before switch-on, a bench driven by any z)"
                                       + (f"; the closed-loop orbit reaches {peak:.3g} of it" if peak is not None
                                          else ""))
                return bound
        self.notes["x_max"] = (f"{X_MARGIN:g} x the orbit's peak of each state (floored at {FLOOR:g} x the largest "
                               "of its kind)")
        return X_MARGIN * _floored(orb.x_peak, orb.x_groups)

    def du_max(self):
        """The derived slew limit."""
        self.notes["du_max"] = (f"the design's default u_max ({self.cont.u_max!r}) x rho x dt: its full range in "
                                f"1/rho, rho = {self.rho:.6g} 1/s the fastest rate")
        return self.cont.u_max * self.rho * self.dt

    def reject_limit(self):
        """The derived number of rejected samples before FAULT."""
        orb = self.orb
        self.notes["reject_limit"] = (f"floor({REJECT_PHASE:g} rad / (omega_max dt)), omega_max = {orb.omega_max!r} "
                                      "rad/s: a held value lags by < 10 % of the amplitude")
        return max(1, int(math.floor(REJECT_PHASE / (orb.omega_max * self.dt) + 1e-9)))

    def stuck_limit(self):
        """The derived number of repeats before a sensor is stuck."""
        orb = self.orb
        self.notes["stuck_limit"] = (f"ceil({STUCK_PHASE:g} rad / (omega_max dt)), omega_max = {orb.omega_max!r} "
                                     "rad/s: a sensor that repeats its sample that long, from a moment the force was "
                                     "on, is stuck (an encoder's dwell at a turning point is shorter, module notes)")
        return max(1, int(math.ceil(STUCK_PHASE / (orb.omega_max * self.dt) - 1e-9)))

    def fault_ramp(self):
        """The derived fault ramp (s)."""
        self.notes["fault_ramp"] = (f"{FAULT_RAMP_PERIODS:g} x the design period 2 pi / omega, omega = "
                                    f"{self.orb.omega!r} rad/s (peak force to zero on the orbit)")
        return FAULT_RAMP_PERIODS * 2 * math.pi / self.orb.omega

    def soft_start(self):
        """The kind's default soft start (design periods)."""
        periods = kind_of(self.cont.controller).soft_start_periods
        if periods > 0:
            self.notes["soft_start"] = (f"{periods:g} design periods, matched to a human who sheds the machine's "
                                        "share of the force with a time constant of one design period (cpgdesign "
                                        "verify --scenario switch_on); --soft-start 0 switches it off")
        else:
            self.notes["soft_start"] = ("none by default: the AHO's force starts at 0 and grows as its damping "
                                        "estimate adapts")
        return periods

    def input_bounds(self):
        """``z_max``, ``dz_max``, ``sensor_noise`` and ``dz_noise``."""
        nz = self.cont.nz
        zm = self.stated_pick("z_max", self.z_max, nz, "DOF")
        dzm = self.stated_pick("dz_max", self.dz_max, nz, "DOF")
        noise = self.stated_pick("sensor_noise", self.sensor_noise, nz, "DOF")
        if not np.all(np.isfinite(noise) & (noise >= 0)):
            raise SpecError(f"{self.label}: the design orbit gives no sensor_noise; give "
                            f"{ENVELOPE_OPTIONS['sensor_noise']}")
        dz_noise = np.array([stated(NOISE_SIGMAS * v) for v in noise])
        self.notes["dz_noise"] = f"{NOISE_SIGMAS:g} x sensor_noise (the difference of two noisy samples at 3.5 sigma)"
        return zm, dzm, noise, dz_noise

    def state_and_output_bounds(self, zm):
        """``x_max``, ``du_max``, ``reject_limit`` and ``stuck_limit``."""
        xm = self.stated_pick("x_max", lambda: self.x_max(zm), self.cont.nx, "state")
        dum = float(_stated_array([self.pick("du_max", self.du_max)], "du_max", self.given)[0])
        rl = int(self.pick("reject_limit", self.reject_limit))
        sl = int(self.pick("stuck_limit", self.stuck_limit))
        return xm, dum, rl, sl

    def offset_bounds(self):
        """``offset_max``, ``offset_time`` and ``offset_rate``."""
        dt = self.dt
        om = self.stated_pick("offset_max", self.offset_max, self.cont.nz, "DOF")
        if not np.all(np.isfinite(om) & (om >= 0)):
            raise SpecError(f"{self.label}: the design orbit gives no offset_max; give {ENVELOPE_OPTIONS['offset_max']}")
        ot = float(_stated_array([self.pick("offset_time", self.offset_time)], "offset_time", self.given)[0])
        if not (math.isfinite(ot) and ot > 0 and ot / dt <= 2**30):
            raise SpecError(f"{ENVELOPE_OPTIONS['offset_time']}: {ot!r} s must be > 0 and at most 2**30 samples of "
                            f"{dt!r} s")
        orate = stated(-math.expm1(-dt / ot))
        self.notes["offset_rate"] = "1 - exp(-dt / offset_time) per sample, each of the two stages"
        return om, ot, orate

    def stuck_force(self) -> float:
        """The force above which the stuck test counts."""
        orb, u_max = self.orb, self.u_max
        if orb is not None:
            sf = stated(STUCK_FORCE_FRACTION * min(orb.u_peak, float(u_max)))
            self.notes["stuck_force"] = (f"{STUCK_FORCE_FRACTION:g} x the orbit's largest force ({orb.u_peak:.6g}, "
                                         "at most u_max)")
        else:
            sf = stated(STUCK_FORCE_FRACTION * float(u_max))
            self.notes["stuck_force"] = f"{STUCK_FORCE_FRACTION:g} x u_max (no design orbit)"
        return sf

    def check_positive(self, bounds) -> None:
        """Refuse a bound of ``(key, values)`` that is 0 or not finite."""
        for key, v in bounds:
            if not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise SpecError(f"{self.label}: the design orbit gives no {key} (some bound is 0 or not finite); give "
                                f"{ENVELOPE_OPTIONS[key]}")

    def clocks(self, fr: float):
        """The soft start (periods), and the samples of the fault ramp ``fr`` s, the soft start and the offset arming."""
        cont, orb, dt, label = self.cont, self.orb, self.dt, self.label
        ss = float(self.pick("soft_start", self.soft_start))
        if not fr / dt <= 2**30:  # an int of the C (and no 300-digit literal)
            raise SpecError(f"{ENVELOPE_OPTIONS['fault_ramp']}: {fr!r} s are {fr / dt:.6g} samples of {dt!r} s "
                            "(at most 2**30)")
        n_ramp = max(1, int(round(fr / dt)))
        n_soft = soft_start_samples(ss, orb.omega if orb is not None else None, dt, label)
        arm_periods = kind_of(cont.controller).offset_arm_periods if orb is not None else 0.0
        n_arm = max(n_soft, int(round(arm_periods * 2 * math.pi / (orb.omega * dt))) if arm_periods else 0)
        self.notes["offset_arm"] = (f"{n_arm} samples after init or engage: the soft start"
                                    + (f", or {arm_periods:g} design periods if longer (the "
                                       f"{cont.controller.upper()} adapts that long from a displaced start)"
                                       if arm_periods else ""))
        if ss > 0:
            self.notes["soft_start"] += (f": the force rises as 1 - exp(-{SOFT_START_TIME_CONSTANTS:g} t / T_s) over "
                                         f"T_s = {ss!r} design periods, {n_soft} samples")
        return ss, n_ramp, n_soft, n_arm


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
        The controller's fastest rate (:func:`~cpgdesign.codegen.discrete.fastest_rate`), 1/s.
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
        An override of the wrong length, a design orbit without motion (no default), or state bounds that do not
        contain the initial state (the step latches FAULT on a state outside them before it evaluates it,
        ``controller.c.j2``).
    """
    d = _Derivation(cont, settings, u_max, rho, label, substeps)
    d.need_orbit()
    # derived constants at their stated precision (byte-reproducible across machines), given ones as given
    zm, dzm, noise, dz_noise = d.input_bounds()
    xm, dum, rl, sl = d.state_and_output_bounds(zm)
    om, ot, orate = d.offset_bounds()
    sf = d.stuck_force()
    fr = float(d.pick("fault_ramp", d.fault_ramp))
    d.check_positive((("z_max", zm), ("dz_max", dzm), ("x_max", xm), ("du_max", np.array([dum]))))
    if np.any(np.abs(np.asarray(cont.x0, dtype=float)) > xm):
        raise SpecError(f"{label}: {ENVELOPE_OPTIONS['x_max']} {list(map(float, xm))} does not contain the initial "
                        f"state {list(map(float, cont.x0))}")
    ss, n_ramp, n_soft, n_arm = d.clocks(fr)
    return Envelope(z_max=zm, dz_max=dzm, x_max=xm, u_max=float(u_max), du_max=dum, reject_limit=rl,
                    fault_ramp_s=fr, fault_ramp=n_ramp, soft_start_periods=ss, soft_start=n_soft,
                    soft_start_rate=SOFT_START_TIME_CONSTANTS / n_soft if n_soft else 0.0,
                    given=tuple(d.given), notes=d.notes, sensor_noise=noise, dz_noise=dz_noise, stuck_limit=sl,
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
