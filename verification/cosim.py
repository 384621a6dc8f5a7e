"""Closed loops: the generated controller (or a recorded force sequence) with the plant and human models.

A :class:`Scenario` is the continuous-time world the controller sits in:

* the plant (1) / (2.21) ``M z'' + D z' + K z = v + u``
  (:func:`cpgdesign.design.models.rio.plant_function`), piecewise constant in time
  (:class:`Phase`: from ``t`` on, ``M, D, K``, the human gains and whether the
  controller's force is applied, ``assist``);
* the human (6) in the form (2.4) ``v = alpha z' + beta z + gamma(t)`` with the
  feedforward ``gamma = v_o - u_d - alpha z_d' - beta z_d`` (so that ``z = z_d`` solves
  the loop, paper Sec. II-A) given as a CasADi Function of time
  (``Scenario.feedforward(t) -> (z_d, z_d', gamma)``); no human means ``v = 0``.
  In a phase with ``assist = 0`` (controller switched off) the human's feedforward is
  ``Scenario.feedforward_without`` (``u_d = 0``: the human drives the plant alone) and the
  controller's force is not applied; the controller is still stepped on the measured
  ``z`` (a machine whose amplifier is disabled: the firmware runs, its state tracks
  ``z``);
* the initial plant state.

:func:`simulate_sampled` closes the loop with a sampled controller: at ``t_k = k dt`` the
controller reads ``z(t_k)`` and returns ``u_k``, which is held over ``[t_k, t_k+1)`` (zero
order hold); between samples the plant and human are integrated by classical RK4 with
:data:`PLANT_SUBSTEPS` steps per sample, the feedforward evaluated at the RK4 stages.
With ``dt = 1 ms`` and the plants here (``|lambda| dt <= 0.03``) the solver's error,
``O((|lambda| dt / PLANT_SUBSTEPS)^4)`` per unit time, is below ``1e-9``: far below the
controller's own discretisation effect, so ``discretization_error`` measures the controller.
:func:`simulate_forced` drives the same plant with a recorded force sequence (what a batch
target such as QEMU returned).  :func:`simulate_continuous` integrates a continuous-time
closed loop (the design's controller in continuous time) with CVODES
(:func:`cpgdesign.design.aho.simulate.integrate`) at tight tolerances, phase by phase.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.batch import batched, mapped
from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.analysis.response import TimeResponse
from cpgdesign.design.models.schedule import PlantPhase
from cpgdesign.design.aho.simulate import integrate
from cpgdesign.design.models.rio import plant_function

from .loop import plant_forced, plant_step, python_loop

__all__ = [
    "Phase",
    "Window",
    "Scenario",
    "LoopResult",
    "PLANT_SUBSTEPS",
    "plant_step_function",
    "AffinePlant",
    "affine_plant",
    "simulate_sampled",
    "simulate_forced",
    "simulate_continuous",
    "controller_loop_function",
    "sample_grid",
    "rio_reference_loop",
    "rio_multi_reference_loop",
    "n_params",
]

#: RK4 steps of the plant per controller sample.
PLANT_SUBSTEPS = 4

#: Tolerance (absolute and relative) of the continuous-time reference.
REFERENCE_TOL = 1e-11


@dataclass(frozen=True)
class Phase(PlantPhase):
    """From time ``t`` on: the plant ``M, D, K``, the human gains ``alpha, beta``, the controller on or off.

    ``assist`` is 1 when the controller's force is applied (and the human's feedforward
    is the one with ``u_d``), 0 when the controller is switched off (see the module notes).
    ``reset``: the controller is switched on at ``t`` (``<name>_engage``: its initial state,
    or its state kept when :attr:`Scenario.engage_keeps_state`; the soft start begins).  The plant part ``t, M, D, K`` is the design layer's
    :class:`~cpgdesign.design.models.schedule.PlantPhase`.
    """

    alpha: float = 0.0
    beta: float = 0.0
    assist: float = 1.0
    reset: bool = False

    def vector(self) -> np.ndarray:
        """Parameters as one vector ``(M, D, K column-major, alpha, beta, assist)`` (the step Function's ``p``)."""
        return np.concatenate([np.ravel(self.M, "F"), np.ravel(self.D, "F"), np.ravel(self.K, "F"),
                               [self.alpha, self.beta, self.assist]])


@dataclass(frozen=True)
class Window:
    """A stretch of the run a metric is taken over.

    Attributes
    ----------
    name : str
    t0, t1 : float
    target : str
        ``"z_d"`` (the human's intended motion), ``"settled"`` (free response: ``z_d = 0``,
        and the loop must settle to rest or to a steady oscillation), or ``"natural"``
        (AHO: the natural oscillation ``amplitude sin(omega t + phi)`` of
        the first modal coordinate, ``phi`` fitted).
    omega, amplitude : float
        Of the natural oscillation (``"natural"`` only).
    """

    name: str
    t0: float
    t1: float
    target: str = "z_d"
    omega: float = float("nan")
    amplitude: float = float("nan")


@dataclass(frozen=True)
class Scenario:
    """The world a controller is verified in (see the module notes).

    Attributes
    ----------
    name, description : str
    n : int
        Degrees of freedom.
    t_end : float
    phases : tuple of Phase
        The first at ``t = 0``.
    xp0 : ndarray (2n,)
        Initial plant state ``(z, z')``.
    feedforward : casadi.Function or None
        ``ff(t) -> (z_d, z_d', gamma)``, each ``(n,)``; None: no human (``v = 0``).
    v_without : casadi.Function or None
        ``v_o(t)``: the human force without the controller on ``z = z_d``, eq. (3).
    feedforward_without : casadi.Function or None
        Like ``feedforward`` for the loop without the controller (``u_d = 0`` in ``gamma``).
    windows : tuple of Window
        The first is the headline window of ``tracking_error`` / ``effort_ratio``.
    z_modal : ndarray (n,)
        Row giving the coordinate that ``"natural"`` windows compare (``e1' M`` for the AHO).
    checks : dict
        Scenario-specific pass limits (:func:`cpgdesign.verification.metrics.window_failures`, and
        the checks a scenario definition adds, :mod:`cpgdesign.verification.scenarios`).
    source : str
        Where the scenario's numbers come from.
    t_switch : float or None
        Time the controller's force is switched on (a phase with ``assist = 1`` after one
        with ``assist = 0``); None: on throughout.
    engage_keeps_state : bool
        At a phase's ``reset`` the controller is switched on by ``<name>_engage``: True, it keeps
        its state (a forced-stable RIO); False, it restarts from its initial state.
    rig : object or None
        What model (1) leaves out (:class:`cpgdesign.verification.rig.RigModel`: actuator
        lag, computation delay, encoder, noise, friction, a higher-order plant); None: the
        plant and human of the phases alone.  With a rig, :func:`simulate_sampled` and
        :func:`simulate_forced` hand the run to it (``rig.simulate_sampled``,
        ``rig.simulate_forced``).
    """

    def reset_sample(self, dt: float) -> int | None:
        """The sample before whose step the controller is re-initialised (a phase's ``reset``), or None."""
        for ph in self.phases:
            if ph.reset and ph.t > 0:
                return int(np.ceil(ph.t / dt - 1e-9))
        return None

    name: str
    description: str
    n: int
    t_end: float
    phases: tuple
    xp0: np.ndarray
    feedforward: ca.Function | None
    v_without: ca.Function | None
    windows: tuple
    z_modal: np.ndarray | None = None
    feedforward_without: ca.Function | None = None
    checks: dict = field(default_factory=dict)
    source: str = ""
    t_switch: float | None = None
    rig: object | None = None
    engage_keeps_state: bool = False
    #: The last few :meth:`reference` evaluations, by their times (a run asks for the same grid several times).
    _references: dict = field(default_factory=dict, compare=False, repr=False, init=False)

    @property
    def autonomous(self) -> bool:
        """True for an AHO scenario: the loop oscillates on its own (phase neutral)."""
        return any(w.target in ("natural", "settled") for w in self.windows)

    def natural_omega(self, t: float) -> float:
        """Frequency of the window covering ``t`` (else of the nearest later window; NaN if unknown)."""
        nat = [w for w in self.windows if w.target in ("natural", "settled")]
        for w in sorted(nat, key=lambda w: w.t0):
            if t <= w.t1:
                return w.omega
        return nat[-1].omega

    @property
    def has_human(self) -> bool:
        """True when a human applies a force."""
        return self.feedforward is not None

    def phase_at(self, t: float) -> Phase:
        """The phase in force at time ``t``."""
        return self.phases[int(self.phase_indices(t))]

    def phase_indices(self, t) -> np.ndarray:
        """Index in :attr:`phases` of the phase in force at each of the times ``t``: the last one in the list
        that has started (``ph.t <= t``), the first before any has."""
        t = np.asarray(t, dtype=float)
        idx = np.zeros(t.shape, dtype=int)
        for i, ph in enumerate(self.phases):
            idx[ph.t <= t] = i
        return idx

    def in_force(self, t, value) -> np.ndarray:
        """``value(phase)`` of the phase in force at each of the times ``t``, as floats (``(len(t), ...)``)."""
        return np.array([value(ph) for ph in self.phases], dtype=float)[self.phase_indices(t)]

    def reference(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``z_d``, ``z_d'`` and ``gamma`` at the times ``t`` (zeros without a human), each ``(N, n)``."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.feedforward is None:
            zero = np.zeros((t.size, self.n))
            return zero, zero.copy(), zero.copy()
        key = (t.size, hashlib.blake2b(t.tobytes(), digest_size=16).digest())
        if key not in self._references:
            out = mapped(batched(self.feedforward, t.size, "cpgdesign_feedforward"), t.size, t[None, :])
            if len(self._references) >= 4:
                self._references.pop(next(iter(self._references)))
            self._references[key] = tuple(o.reshape(t.size, self.n) for o in out)
        return tuple(a.copy() for a in self._references[key])

    def human_force(self, t, z, zdot) -> np.ndarray:
        """``v = alpha z' + beta z + gamma(t)`` at the times ``t`` (zeros without a human)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        if self.feedforward is None:
            return np.zeros((t.size, self.n))
        _, _, gamma = self.reference(t)
        ab = self.in_force(t, lambda p: (p.alpha, p.beta))
        on = self.in_force(t, lambda p: p.assist)[:, None]
        if self.feedforward_without is not None and np.any(on != 1.0):
            g0 = mapped(batched(self.feedforward_without, t.size, "cpgdesign_feedforward"), t.size, t[None, :])[2]
            gamma = on * gamma + (1.0 - on) * g0.reshape(t.size, self.n)
        return ab[:, :1] * zdot + ab[:, 1:] * z + gamma


@dataclass
class LoopResult(TimeResponse):
    """Samples of a closed-loop run at ``t_k = k dt``.

    Attributes
    ----------
    t : ndarray (N,)
    z, zdot : ndarray (N, n)
        Plant state at ``t_k``.
    u : ndarray (N, n)
        Force applied to the plant over ``[t_k, t_k+1)`` (``assist`` times ``u_c``).
    u_c : ndarray (N, n)
        The controller's output at ``t_k`` (None: equal to ``u``).
    v : ndarray (N, n)
        Human force at ``t_k``.
    status : ndarray (N,) of int
        Controller status of each step (zeros for continuous runs).
    z_meas : ndarray (N, n)
        What the controller read at ``t_k`` (None: equal to ``z``; a rig's encoder and
        noise make it differ).
    """

    t: np.ndarray
    z: np.ndarray
    zdot: np.ndarray
    u: np.ndarray
    v: np.ndarray
    status: np.ndarray
    u_c: np.ndarray | None = None
    z_meas: np.ndarray | None = None

    def __post_init__(self):
        if self.u_c is None:
            self.u_c = self.u
        if self.z_meas is None:
            self.z_meas = self.z

    def signal_names(self) -> tuple[str, ...]:
        """``z, zdot, u, v, status, u_c, z_meas``."""
        return ("z", "zdot", "u", "v", "status", "u_c", "z_meas")


def sample_grid(t_end: float, dt: float) -> np.ndarray:
    """``t_k = k dt`` for ``k = 0 .. floor(t_end / dt)`` (the samples of a run)."""
    n = int(np.floor(t_end / dt + 1e-9)) + 1
    return np.arange(n) * dt


def _human_expr(sc: Scenario, t, z, zdot, alpha, beta, assist):
    if sc.feedforward is None:
        return ca.SX.zeros(sc.n)
    _, _, gamma = sc.feedforward(t)
    if sc.feedforward_without is not None:
        gamma = assist * gamma + (1 - assist) * sc.feedforward_without(t)[2]
    return alpha * zdot + beta * z + gamma


def n_params(n: int) -> int:
    """Length of :meth:`Phase.vector` for ``n`` DOF."""
    return 3 * n * n + 3


def _plant_rhs(sc: Scenario):
    """``(xp, u, t, p) -> xpdot`` of the plant and the human, ``p`` = :meth:`Phase.vector`."""
    n = sc.n
    xp = ca.SX.sym("xp", 2 * n)
    u = ca.SX.sym("u", n)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", n_params(n))
    M, D, K = (ca.reshape(p[i * n * n:(i + 1) * n * n], n, n) for i in range(3))
    alpha, beta, assist = p[3 * n * n], p[3 * n * n + 1], p[3 * n * n + 2]
    v = _human_expr(sc, t, xp[:n], xp[n:], alpha, beta, assist)
    plant = plant_function(n)
    xpdot = plant(xp, v + u, M, D, K)
    return ca.Function("plant_human", [xp, u, t, p], [xpdot], ["xp", "u", "t", "p"], ["xpdot"])


def plant_step_function(sc: Scenario, dt: float, substeps: int = PLANT_SUBSTEPS) -> ca.Function:
    """``step(xp, u, t0, p) -> xp(t0 + dt)``: RK4 of plant and human with ``u`` held.

    Parameters
    ----------
    sc : Scenario
    dt : float
        Sample time.
    substeps : int
        RK4 steps per sample.
    """
    rhs = _plant_rhs(sc)
    n = sc.n
    xp = ca.SX.sym("xp", 2 * n)
    u = ca.SX.sym("u", n)
    t0 = ca.SX.sym("t0")
    p = ca.SX.sym("p", n_params(n))
    h = dt / substeps
    x = xp
    for i in range(substeps):
        t = t0 + i * h
        x = rk4_step(lambda tt, xx: rhs(xx, u, tt, p), t, x, h)  # the toolkit's one RK4 step
    return ca.Function("plant_step", [xp, u, t0, p], [x], ["xp", "u", "t0", "p"], ["xp_next"])


def _phase_vectors(sc: Scenario, t: np.ndarray, dt: float) -> np.ndarray:
    """Phase parameters in force over each sample interval (taken at its midpoint)."""
    return sc.in_force(t + dt / 2, Phase.vector)


@dataclass(frozen=True)
class AffinePlant:
    """One sample of plant and human as the affine map ``xp+ = A_k xp + B_k u + r_k``.

    The plant (1) and the human (6) are linear, so the RK4 step of
    :func:`plant_step_function` is exactly affine in ``(xp, u)``: ``A_k``, ``B_k`` are its
    Jacobians (constant within a phase), ``r_k`` its value from ``xp = 0, u = 0`` (the
    feedforward's contribution).  Built and checked by :func:`affine_plant`.
    """

    A: np.ndarray  # (N, 2n, 2n)
    B: np.ndarray  # (N, 2n, n)
    r: np.ndarray  # (N, 2n)

    def step(self, k: int, xp: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``xp`` at sample ``k + 1`` (:func:`cpgdesign.verification.loop.plant_step`: the C loop's arithmetic)."""
        return plant_step(self.A[k], self.B[k], self.r[k], xp, u)


def affine_plant(sc: Scenario, t: np.ndarray, dt: float, substeps: int = PLANT_SUBSTEPS) -> AffinePlant:
    """The plant steps over the samples ``t`` as an :class:`AffinePlant` (checked against the RK4 step).

    Raises
    ------
    RuntimeError
        The step is not affine (a nonlinear plant or human model): the affine form would be wrong.
    """
    n = sc.n
    step = plant_step_function(sc, dt, substeps)
    xp, u, t0, p = (ca.SX.sym(s, step.size1_in(i)) for i, s in enumerate(("xp", "u", "t0", "p")))
    out = step(xp, u, t0, p)
    jac = ca.Function("plant_step_jac", [t0, p], [ca.jacobian(out, xp), ca.jacobian(out, u)])
    pv = _phase_vectors(sc, t, dt)
    N = t.size
    batch = batched(step, N, "cpgdesign_plant_step")
    r = mapped(batch, N, np.zeros((2 * n, N)), np.zeros((n, N)), t[None, :], pv.T)[0]
    # one Jacobian per distinct phase vector, at the first sample it holds (its phase's A_k, B_k)
    _, first, which = np.unique(pv, axis=0, return_index=True, return_inverse=True)
    As, Bs = np.empty((first.size, 2 * n, 2 * n)), np.empty((first.size, 2 * n, n))
    for j, k in enumerate(first):
        As[j], Bs[j] = (np.asarray(v, dtype=float) for v in jac(t[k], pv[k]))
        # affine check at this phase: a random state and force, relative to the RK4 step itself
        rng = np.random.default_rng(k)
        x_probe, u_probe = rng.standard_normal(2 * n), rng.standard_normal(n)
        exact = np.asarray(step(x_probe, u_probe, t[k], pv[k]), dtype=float).ravel()
        approx = As[j] @ x_probe + Bs[j] @ u_probe + r[k]
        if np.abs(exact - approx).max() > 1e-12 * max(1.0, np.abs(exact).max()):
            raise RuntimeError("plant step is not affine in (xp, u): the plant or human model is nonlinear")
    which = np.ravel(which)
    return AffinePlant(A=As[which], B=Bs[which], r=r)


def simulate_sampled(sc: Scenario, step, dt: float, loop=None) -> LoopResult:
    """Close the loop with a sampled controller ``step(z) -> (u, status)`` (see the module notes).

    Parameters
    ----------
    sc : Scenario
    step : callable
        One controller sample, e.g. :meth:`cpgdesign.verification.drivers.HostController.step`
        (the controller must be at its initial state).
    dt : float
        Sample time.
    loop : callable, optional
        The whole loop at once instead of ``step``: ``loop(plant, gate, xp0) -> (X, U, status)``
        (:func:`cpgdesign.verification.loop.closed_loop`, the same loop in C; not with a rig).

    Returns
    -------
    LoopResult
    """
    if sc.rig is not None:
        return sc.rig.simulate_sampled(sc, step, dt)
    n = sc.n
    t = sample_grid(sc.t_end, dt)
    N = t.size
    plant = affine_plant(sc, t, dt)
    gate = _assist(sc, t, dt)
    xp = np.asarray(sc.xp0, dtype=float).copy()
    X, U, st = loop(plant, gate, xp) if loop is not None else python_loop(plant, gate, xp, step)
    z, zdot = X[:, :n], X[:, n:]
    return LoopResult(t=t, z=z, zdot=zdot, u=gate[:, None] * U, v=sc.human_force(t, z, zdot), status=st, u_c=U)


def _assist(sc: Scenario, t: np.ndarray, dt: float) -> np.ndarray:
    """``assist`` of the phase in force over each sample interval (at its midpoint, as :func:`affine_plant`)."""
    return sc.in_force(t + dt / 2, lambda ph: ph.assist)


def simulate_forced(sc: Scenario, u, dt: float) -> LoopResult:
    """The plant and human driven by a recorded controller output ``u`` (``(N, n)``, held per sample).

    The same affine steps as :func:`simulate_sampled`, in the same order (and the same
    ``assist`` gate), so the outputs of a sampled run reproduce its plant states bit for bit
    (a scenario with a rig: ``sc.rig.simulate_forced``, the same rig steps).
    """
    if sc.rig is not None:
        return sc.rig.simulate_forced(sc, u, dt)
    n = sc.n
    u = np.asarray(u, dtype=float).reshape(-1, n)
    N = len(u)
    t = np.arange(N) * dt
    plant = affine_plant(sc, t, dt)
    gate = _assist(sc, t, dt)
    X = plant_forced(plant.A, plant.B, plant.r, gate, u, np.asarray(sc.xp0, dtype=float))
    z, zdot = X[:, :n], X[:, n:]
    return LoopResult(t=t, z=z, zdot=zdot, u=gate[:, None] * u, v=sc.human_force(t, z, zdot),
                      status=np.zeros(N, dtype=int), u_c=u)


def controller_loop_function(sc: Scenario, f: ca.Function, h: ca.Function) -> ca.Function:
    """Continuous closed loop ``(X, t, p) -> Xdot`` with ``X = (z, z', x_c)``.

    ``f(x_c, z) -> x_c'`` and ``h(x_c, z) -> u`` are the controller in continuous time
    (e.g. :attr:`cpgdesign.codegen.ContinuousController.f`); the plant and human are
    those of :func:`plant_step_function`; the force applied is ``assist h``.
    """
    rhs = _plant_rhs(sc)
    n = sc.n
    nxc = f.size1_in(0)
    X = ca.SX.sym("X", 2 * n + nxc)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", n_params(n))
    xp, xc = X[:2 * n], X[2 * n:]
    u = p[3 * n * n + 2] * h(xc, xp[:n])
    Xdot = ca.vertcat(rhs(xp, u, t, p), f(xc, xp[:n]))
    return ca.Function("closed_loop_c", [X, t, p], [Xdot], ["X", "t", "p"], ["Xdot"])


def simulate_continuous(sc: Scenario, loop: ca.Function, X0, t: np.ndarray, output=None,
                        tol: float = REFERENCE_TOL) -> tuple[np.ndarray, np.ndarray]:
    """Integrate a continuous closed loop ``loop(X, t, p)`` with CVODES, phase by phase.

    Parameters
    ----------
    sc : Scenario
    loop : casadi.Function
        ``(X, t, p) -> Xdot`` with ``p`` = :meth:`Phase.vector` (e.g.
        :func:`controller_loop_function`).
    X0 : array_like
        State at ``t[0] = 0``.
    t : ndarray (N,)
        Output times.
    output : casadi.Function, optional
        ``output(X, t, p) -> u`` evaluated on the solution (the controller force).
    tol : float

    Returns
    -------
    X : ndarray (N, nX)
    u : ndarray (N, n) or None
    """
    X0 = np.asarray(X0, dtype=float)
    out = np.empty((t.size, X0.size))
    x, tc = X0, float(t[0])
    for i, ph in enumerate(sc.phases):
        if ph.reset and not sc.engage_keeps_state:  # switched on (<name>_engage) from its initial state
            x = np.concatenate([x[:2 * sc.n], X0[2 * sc.n:]])
        last = i + 1 == len(sc.phases) or sc.phases[i + 1].t > t[-1]
        t_hi = float(t[-1]) if last else float(sc.phases[i + 1].t)
        idx = np.nonzero((t >= tc) & ((t <= t_hi) if last else (t < t_hi)))[0]
        grid = np.unique(np.concatenate([[tc], t[idx], [t_hi]]))
        xs_t = ca.SX.sym("xs", X0.size)
        ts = ca.SX.sym("ts")
        ode = ca.Function("phase_ode", [xs_t, ts], [loop(xs_t, ts, ph.vector())])
        xs = integrate(ode, x, grid, t_dependent=True, tol=tol) if grid.size > 1 else x[None, :]
        out[idx] = xs[np.searchsorted(grid, t[idx])]
        x, tc = xs[-1], t_hi
        if last:
            break
    u = None
    if output is not None:
        pv = sc.in_force(t, Phase.vector)
        u = np.asarray(output.map(t.size)(out.T, t[None, :], pv.T), dtype=float).T.reshape(t.size, -1)
    return out, u


def rio_reference_loop(sc: Scenario, params: dict) -> tuple[ca.Function, ca.Function]:
    """The 1-DOF RIO closed loop (13) of the design layer (:func:`cpgdesign.design.models.rio.closed_loop_function`).

    Parameters
    ----------
    sc : Scenario
        One DOF; its feedforward gives ``gamma(t)`` (0 without a human).
    params : dict
        RIO ``g, h, mu, varpi``.

    Returns
    -------
    loop : casadi.Function
        ``(X, t, p) -> Xdot``, ``X = (z, z', p1, p2, p1', p2')``, ``p`` = :meth:`Phase.vector`.
    output : casadi.Function
        ``(X, t, p) -> u`` (:func:`cpgdesign.design.models.rio.rio_function`): the controller's
        output (applied only where ``assist = 1``).

    Notes
    -----
    Where ``assist = 0`` the RIO's force is taken out of (13) again, ``z'' -= u / m``, and
    the human's feedforward is ``feedforward_without`` (see the module notes).
    """
    from cpgdesign.design.models.rio import closed_loop_function, rio_function

    X = ca.SX.sym("X", 6)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", n_params(1))
    assist = p[5]
    gamma = 0.0
    if sc.feedforward is not None:
        gamma = sc.feedforward(t)[2]
        if sc.feedforward_without is not None:
            gamma = assist * gamma + (1 - assist) * sc.feedforward_without(t)[2]
    rp = [params[k] for k in ("g", "h", "mu", "varpi")]
    Xdot = closed_loop_function()(X, gamma, p[0], p[1], p[2], p[3], p[4], *rp)
    u = rio_function()(X[2:], X[0], *rp)[1]
    Xdot = Xdot - ca.vertcat(0, (1 - assist) * u / p[0], 0, 0, 0, 0)
    return (ca.Function("rio_reference", [X, t, p], [Xdot], ["X", "t", "p"], ["Xdot"]),
            ca.Function("rio_reference_u", [X, t, p], [u], ["X", "t", "p"], ["u"]))


def rio_multi_reference_loop(sc: Scenario, doc: dict) -> tuple[ca.Function, ca.Function]:
    """The n-DOF RIO closed loop of the design layer (:func:`cpgdesign.design.rio.modal.procedure.closed_loop_multi_function`).

    Parameters
    ----------
    sc : Scenario
        ``n`` DOF; the human force ``v = alpha z' + beta z + gamma(t)`` is the design
        Function's input ``v``.
    doc : RIOModalDesignDocument
        n-DOF RIO design (``params`` per mode, ``E``, ``M``).

    Returns
    -------
    loop : casadi.Function
        ``(X, t, p) -> Xdot``, ``X = (z, z', xc_1 .. xc_n)``, ``xc_i = (p1, p2, p1', p2')``
        of mode ``i`` (the generated C's state order), ``p`` = :meth:`Phase.vector`.
    output : casadi.Function
        ``(X, t, p) -> u`` (:func:`cpgdesign.design.rio.modal.procedure.rio_multi_function`).
    """
    from cpgdesign.design.rio.modal.procedure import closed_loop_multi_function, rio_multi_function

    n = sc.n
    X = ca.SX.sym("X", 6 * n)
    t = ca.SX.sym("t")
    p = ca.SX.sym("p", n_params(n))
    M, D, K = (ca.reshape(p[i * n * n:(i + 1) * n * n], n, n) for i in range(3))
    alpha, beta, assist = p[3 * n * n], p[3 * n * n + 1], p[3 * n * n + 2]
    v = _human_expr(sc, t, X[:n], X[n:2 * n], alpha, beta, assist)
    par = [ca.DM(np.asarray(getattr(doc.params, k), dtype=float)) for k in ("g", "h", "mu", "varpi")]
    E, Md = ca.DM(np.asarray(doc.E, dtype=float)), ca.DM(np.asarray(doc.M, dtype=float))
    Xdot = closed_loop_multi_function(n)(X, v, M, D, K, *par, E)
    u = rio_multi_function(n)(X[2 * n:], X[:n], *par, E, Md)[1]
    Xdot = Xdot - ca.vertcat(ca.DM.zeros(n), ca.solve(M, (1 - assist) * u), ca.DM.zeros(4 * n))
    return (ca.Function("rio_multi_reference", [X, t, p], [Xdot], ["X", "t", "p"], ["Xdot"]),
            ca.Function("rio_multi_reference_u", [X, t, p], [u], ["X", "t", "p"], ["u"]))
