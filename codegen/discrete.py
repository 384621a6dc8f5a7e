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
orbit: the input range and jump test, the state bounds, the latched fault and its force ramp,
the saturation and slew limit, switch-on and the soft start.  Its derivation, its constants
and why they are what they are (the module notes of the envelope) are in
:mod:`cpgdesign.codegen.envelope`; every name of it is re-exported here.
"""

from __future__ import annotations

import dataclasses
import math
from functools import cached_property

from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.kinds import kind_of
from cpgdesign.design.models.controller import discrete_output, discrete_step
from cpgdesign.design.rio.switch_on import engage_keeps_state

from .controllers import ContinuousController, continuous_controller, stated
from . import envelope as _envelope
from .envelope import *  # noqa: F401,F403 - the envelope's names (re-exported: codegen/envelope.py's __all__)
from .settings import CodegenSettings

__all__ = [
    "DiscreteController",
    "discrete_controller",
    "rk4_step_function",
    "fastest_rate",
    "ControllerState",
    "STATUS_BITS",
    "STATE_FIELDS",
    "state_layout",
    *_envelope.__all__,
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
        def c(v):
            return None if v is None else v.copy()

        return ControllerState(x=c(self.x), z_good=c(self.z_good), u_last=c(self.u_last), held=c(self.held),
                               valid=c(self.valid), fault=int(self.fault), ramp=int(self.ramp), soft=int(self.soft),
                               z_prev=c(self.z_prev), stuck=c(self.stuck), z_lp=c(self.z_lp), z_mean=c(self.z_mean))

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

    @cached_property
    def nx(self) -> int:
        """Number of states (``<NAME>_NX``)."""
        return self.step_function.size1_in(0)

    @cached_property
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

    @cached_property
    def offset_needs_force(self) -> bool:
        """The offset test latches only while the force is on (the kind's
        :attr:`~cpgdesign.design.kinds.ControllerKind.offset_needs_force`)."""
        return kind_of(self.controller).offset_needs_force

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
        bad = ~(np.abs(np.asarray(s.x, dtype=float)) <= env.x_max)  # a state the step never stores: set to 0, FAULT
        corrupt = bool(bad.any())
        s.x = np.where(bad, 0.0, s.x)
        if s.fault:
            return s, self._ramp(s), bits["FAULT"]
        if corrupt:
            return self._latch(s, 0)
        force_on = s.u_last is not None and bool((np.abs(s.u_last) >= env.stuck_force).any())  # from the last output
        status, fault, stuck, z_in = self._screen(s, z, force_on)
        if stuck:
            return self._latch(s, status | bits["SENSOR_STUCK"])
        if fault:
            return self._latch(s, status)
        gate = force_on or not self.offset_needs_force
        if s.soft >= env.offset_arm and self._offset(s, z_in) and gate:
            return self._latch(s, status | bits["SENSOR_OFFSET"])
        xn, u = self.evaluate_step(s.x, z_in)
        if not all(map(math.isfinite, xn)):
            status |= bits["NONFINITE_STATE"]
        if not all(map(math.isfinite, u)):
            status |= bits["NONFINITE_OUTPUT"]
        if status & (bits["NONFINITE_STATE"] | bits["NONFINITE_OUTPUT"]):
            zero = np.zeros(self.nz)
            if s.u_last is not None:
                s.u_last = zero.copy()
            return s, zero, status
        if not (np.abs(xn) <= env.x_max).all():
            return self._latch(s, status)
        s.x = xn
        out, status = self._limit(s, u, status)
        if s.u_last is not None:
            s.u_last = out.copy()
        return s, out, status

    def _screen(self, s: ControllerState, z: np.ndarray, force_on: bool) -> tuple[int, bool, bool, np.ndarray]:
        """The input screening, DOF by DOF in the C's order: ``(status, fault, stuck, z_in)``, ``s`` advanced
        (``force_on``: some ``|u_last|`` at least ``stuck_force``, the stuck test's and the offset test's gate)."""
        bits, env = STATUS_BITS, self.envelope
        status, fault, stuck = 0, False, False
        z_in = np.empty(self.nz)
        for i in range(self.nz):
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
        return status, fault, stuck, z_in

    def _limit(self, s: ControllerState, u: np.ndarray, status: int) -> tuple[np.ndarray, int]:
        """The soft start, saturation, then the slew limit of the force ``u``, in the C's order: ``(out, status)``."""
        bits, env = STATUS_BITS, self.envelope
        gain = self._soft_gain(s)
        out = np.empty(self.nz)
        for i in range(self.nz):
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
        return out, status

    def _offset(self, s: ControllerState, z_in: np.ndarray) -> bool:
        """The offset test of one sample (the soft start over): both low-pass stages advanced, True past a bound
        (the step latches it only while the force is on: the stuck test's ``force_on``)."""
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
