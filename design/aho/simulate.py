"""Simulation of the AHO models: adaptive oscillator (3.17), natural entrainment (3.21)/(3.28).

Integration uses CasADi's CVODES integrator (BDF, tolerances ``1e-12`` by default) on an
output grid; a plant schedule (the plant's ``M, D, K`` switch at given times, thesis
Fig 3.3) is integrated segment by segment, each segment restarting from the state where
the previous one ended.  :func:`summarize` (:mod:`cpgdesign.design.aho.summary`, its names importable
from here as well) turns a :class:`SimResult` into the figures of ``summary.json`` and
:func:`cpgdesign.cli.commands.aho.run_simulate` is the ``cpgdesign aho simulate`` command.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cpgdesign.design.aho.choose import choose_aho
from cpgdesign.design.aho.choose import spec_plant_entrainment as _spec_plant_entrainment
from cpgdesign.design.aho import summary as _summary
from cpgdesign.design.aho.summary import *  # noqa: F401,F403 - the summary's names (its __all__), re-exported
from cpgdesign.design.analysis.response import TimeResponse
from cpgdesign.design.models.schedule import as_phases
from cpgdesign.design.models.aho import (
    ControllerModel,
    HebbianModel,
    OscillatorModel,
    adaptive_oscillator,
    entrainment_controller,
    entrainment_loop,
    entrainment_target,
    modal_transform,
)
from cpgdesign.design.errors import NumericalError, SpecError

__all__ = [
    "Signal",
    "Segment",
    "SimResult",
    "integrate",
    "simulate_oscillator",
    "simulate_hebbian",
    "simulate_entrainment",
    "controller_from_spec",
    "oscillator_from_spec",
    "initial_state",
    "simulate_spec",
    "trajectory_columns",
    *_summary.__all__,
]

#: Default integrator tolerances (absolute and relative).
TOL = 1e-12


@dataclass(frozen=True)
class Signal:
    """External sinusoid ``z = amplitude sin(omega t + phase)`` ((3.13) with a phase)."""

    amplitude: float
    omega: float
    phase: float = 0.0

    def __call__(self, t):
        """Value at ``t`` (numbers, arrays or CasADi symbols)."""
        return self.amplitude * (ca.sin if isinstance(t, (ca.SX, ca.MX)) else np.sin)(self.omega * t + self.phase)


@dataclass(frozen=True)
class Segment:
    """A piece of a simulation with constant plant (or signal), and its true estimates."""

    t_start: float
    t_end: float
    truth: np.ndarray | None  # (y1, y2, y3...) the estimates should reach, None if no orbit


@dataclass
class SimResult(TimeResponse):
    """Trajectory of a simulation.

    Attributes
    ----------
    t : ndarray (N,)
    states : ndarray (N, nX)
    state_names : tuple of str
    mode : str
        ``"oscillator"``, ``"entrainment"`` or ``"hebbian"``.
    n : int
        Plant degrees of freedom (0 for oscillator and Hebbian runs).
    segments : list of Segment
    estimate_names : tuple of str
        Names of the estimate states (``y1, y2, y3_i`` or ``omega_est``).
    amplitude : float
        Amplitude the oscillation should have (input amplitude or ``alpha``).
    z_modal : ndarray (N,) or None
        First modal coordinate ``e1' M q`` of entrainment runs (equal to ``z`` for ``n = 1``).
    """

    t: np.ndarray
    states: np.ndarray
    state_names: tuple
    mode: str
    n: int
    segments: list
    estimate_names: tuple
    amplitude: float
    z_modal: np.ndarray | None = None
    signal: Signal | None = None
    extra: dict = field(default_factory=dict)

    def signal_names(self) -> tuple[str, ...]:
        """The state names (:meth:`column` by name)."""
        return tuple(self.state_names)

    def series(self, name: str) -> np.ndarray:
        """One state's time course by name."""
        return self.column(name)

    def column(self, name: str) -> np.ndarray:
        """One state's time course by name."""
        return self.states[:, self.state_names.index(name)]

    @property
    def estimates(self) -> dict:
        """``{name: time course}`` of the estimate states."""
        return {k: self.column(k) for k in self.estimate_names}


# ----------------------------------------------------------------------------- integration
def integrate(ode: ca.Function, x0, grid, p=(), t_dependent: bool = False, tol: float = TOL) -> np.ndarray:
    """Integrate ``x' = ode(x, *p)`` (or ``ode(x, t)``) with CVODES on ``grid``.

    Parameters
    ----------
    ode : casadi.Function
        Vector field; its first input is the state.
    x0 : array_like
        State at ``grid[0]``.
    grid : array_like
        Output times, increasing.
    p : sequence of array_like
        Further (constant) inputs of ``ode``.
    t_dependent : bool
        ``ode(x, t)`` depends on time (its second input is ``t``; ``p`` must be empty).
    tol : float
        Absolute and relative tolerance.

    Returns
    -------
    ndarray (len(grid), nx)
    """
    grid = np.asarray(grid, dtype=float)
    nx = ode.size1_in(0)
    x = ca.SX.sym("x", nx)
    dae = {"x": x}
    if t_dependent:
        t = ca.SX.sym("t")
        dae.update(t=t, ode=ode(x, t))
    else:
        dae["ode"] = ode(x, *p)
    opts = {"abstol": tol, "reltol": tol, "max_num_steps": 200000}
    integ = ca.integrator("aho_sim", "cvodes", dae, grid[0], grid[1:], opts)
    try:
        xf = _evaluate(integ, np.asarray(x0, dtype=float), grid.size - 1)
    except RuntimeError as exc:  # pragma: no cover - depends on CVODES failure modes
        raise NumericalError(
            f"CVODES failed on t in [{grid[0]:g}, {grid[-1]:g}] ({str(exc).splitlines()[-1]}); "
            "try smaller gains, a shorter t_end or other initial states"
        ) from None
    out = np.vstack([np.asarray(x0, dtype=float)[None, :], xf])
    if not np.all(np.isfinite(out)):
        raise NumericalError("simulation diverged (non-finite state); try smaller gains or other initial states")
    return out


def _evaluate(integ: ca.Function, x0: np.ndarray, samples: int) -> np.ndarray:
    """``integ(x0=x0)["xf"]`` as a ``(samples, nx)`` array, written by CasADi straight into NumPy's memory.

    The same evaluation as calling ``integ`` (the other inputs zero, a CVODES failure the same
    ``RuntimeError``), without the ``DM`` and its conversion element by element (0.1 s of a
    136 000-sample run).
    """
    x0 = np.ascontiguousarray(x0, dtype=float)
    xf = np.zeros((samples, x0.size))  # C order: CasADi's column-major nx x samples
    buf, run = integ.buffer()
    buf.set_arg(0, memoryview(x0))
    buf.set_res(0, memoryview(xf))
    run()
    return xf


def _grid(t_start: float, t_end: float, dt: float) -> np.ndarray:
    n = max(int(np.ceil((t_end - t_start) / dt - 1e-9)), 1)
    return np.linspace(t_start, t_end, n + 1)


def _default_dt(*omegas) -> float:
    w = max([abs(float(o)) for o in omegas if o is not None] + [1.0])
    return min(0.01, 2 * np.pi / w / 64)


# ----------------------------------------------------------------------------- simulations
def _simulate_driven(f: ca.Function, signal: Signal, x0, t_end, dt, tol):
    """Integrate ``x' = f(x, signal(t))``; the third state is the frequency estimate."""
    x0 = np.asarray(x0, dtype=float)
    t = ca.SX.sym("t")
    x = ca.SX.sym("x", f.size1_in(0))
    ode = ca.Function(f"{f.name()}_t", [x, t], [f(x, signal(t))], ["x", "t"], ["xdot"])
    grid = _grid(0.0, t_end, dt or _default_dt(signal.omega, x0[2]))
    return grid, integrate(ode, x0, grid, t_dependent=True, tol=tol)


def simulate_oscillator(model: OscillatorModel, signal: Signal, x0, t_end: float, dt: float | None = None,
                        tol: float = TOL) -> SimResult:
    """Adaptive oscillator (3.17) driven by ``z = signal(t)`` on ``[0, t_end]``.

    Parameters
    ----------
    model : OscillatorModel
    signal : Signal
    x0 : array_like (4,)
        ``(x1, x2, y1, y2)`` at ``t = 0``.
    t_end : float
    dt : float, optional
        Output step; default 1/64 of the fastest period involved (at most 0.01).
    """
    grid, states = _simulate_driven(model.f, signal, x0, t_end, dt, tol)
    truth = np.array([signal.omega, signal.amplitude])
    return SimResult(t=grid, states=states, state_names=model.state_names, mode="oscillator", n=0,
                     segments=[Segment(0.0, float(t_end), truth)], estimate_names=("y1", "y2"),
                     amplitude=signal.amplitude, signal=signal)


def simulate_hebbian(model: HebbianModel, signal: Signal, x0, t_end: float, dt: float | None = None,
                     tol: float = TOL) -> SimResult:
    """Hebbian-learning Hopf oscillator (3.34) driven by ``z = signal(t)``."""
    grid, states = _simulate_driven(model.f, signal, x0, t_end, dt, tol)
    return SimResult(t=grid, states=states, state_names=model.state_names, mode="hebbian", n=0,
                     segments=[Segment(0.0, float(t_end), np.array([signal.omega]))],
                     estimate_names=("omega_est",), amplitude=1.0, signal=signal)


def simulate_entrainment(controller: ControllerModel, schedule, X0, t_end: float, dt: float | None = None,
                         tol: float = TOL) -> SimResult:
    """Plant under the AHO entrainment controller, with a piecewise-constant plant.

    Parameters
    ----------
    controller : ControllerModel
    schedule : sequence of (t, M, D, K)
        From time ``t`` on the plant has these matrices; the first entry must have
        ``t = 0``.
    X0 : array_like (3n+3,)
        ``(q, q', x1, x2, y1, y2, y3)`` at ``t = 0``.
    t_end : float
    dt : float, optional
        Output step (default: 1/64 of the fastest natural period, at most 0.01).  The
        switching times are added to the grid.
    """
    loop = entrainment_loop(controller)
    X0 = np.asarray(X0, dtype=float)
    entries = as_phases(schedule)
    if not entries or entries[0].t != 0.0:
        raise ValueError("simulate_entrainment: the schedule must start at t = 0")
    entries = [e for e in entries if e.t < t_end]
    targets = [entrainment_target(controller, M, D, K) for _, M, D, K in entries]
    if dt is None:
        freqs = [np.sqrt(np.linalg.eigvals(np.linalg.solve(M, K)).real.max()) for _, M, _, K in entries]
        dt = _default_dt(X0[2 * controller.n + 2], *freqs)
    ts, xs, segments = [], [], []
    x = X0
    for i, (t0, M, D, K) in enumerate(entries):
        t1 = entries[i + 1].t if i + 1 < len(entries) else float(t_end)
        grid = _grid(t0, t1, dt)
        seg = integrate(loop.f, x, grid, p=(M, D, K), tol=tol)
        ts.append(grid if i == 0 else grid[1:])
        xs.append(seg if i == 0 else seg[1:])
        x = seg[-1]
        tgt = targets[i]
        segments.append(Segment(t0, t1, None if tgt is None else tgt.estimates))
    t = np.concatenate(ts)
    states = np.vstack(xs)
    n = controller.n
    z_modal = states[:, :n] @ controller.t_in[0]
    return SimResult(t=t, states=states, state_names=loop.state_names, mode="entrainment", n=n,
                     segments=segments, estimate_names=controller.state_names[2:],
                     amplitude=controller.gains["amplitude"], z_modal=z_modal,
                     extra={"targets": targets, "t_in": controller.t_in})


# ----------------------------------------------------------------------------- spec
def controller_from_spec(spec, choice=None) -> ControllerModel:
    """The entrainment controller of a spec (``[aho]`` with ``mode = "entrainment"``).

    For ``n > 1`` the modal transform is computed from ``[plant]`` and its ``mode_shape``
    (default: the lowest mode).  ``choice``: the spec's :func:`~cpgdesign.design.aho.choose.choose_aho`,
    when the caller has it already (the same gains, not chosen twice).
    """
    spec.require("aho")
    M, D, K = _spec_plant_entrainment(spec)
    n = spec.plant.n
    g = (choose_aho(spec) if choice is None else choice).gains
    try:
        transform = modal_transform(M, D, K, spec.plant.mode_shape) if n > 1 else None
        return entrainment_controller(n, g["amplitude"], g["mu"], g["gamma"], g["eta"], g["kappa"], g["zeta"],
                                      transform=transform)
    except SpecError as exc:
        raise SpecError(f"{spec.source}: {exc}") from None


def oscillator_from_spec(spec) -> tuple[OscillatorModel, Signal]:
    """The adaptive oscillator (3.17) of a spec and its input signal ``[input]``."""
    spec.require("aho", "input", hint="aho oscillator mode needs [input]")
    g = choose_aho(spec).gains
    try:
        model = adaptive_oscillator(g["mu"], g["gamma"], g["eta"], g["kappa"])
    except SpecError as exc:
        raise SpecError(f"{spec.source}: {exc}") from None
    return model, Signal(spec.input.amplitude, spec.input.omega, spec.input.phase)


def _vec(spec, key: str, value, size, default) -> np.ndarray:
    if value is None:
        return np.asarray(default, dtype=float)
    value = np.asarray(value, dtype=float).ravel()
    sizes = size if isinstance(size, tuple) else (size,)
    if value.size not in sizes:
        raise SpecError(f"{spec.source}: [simulation].{key}: must have {' or '.join(map(str, sizes))} entries "
                        f"(got {value.size})")
    return value


def initial_state(spec, n: int | None) -> np.ndarray:
    """Initial state from ``[simulation]`` with defaults.

    Defaults: ``z0 = zdot0 = 0``, ``x0 = (0, alpha)`` (``(0, 1)`` for the oscillator),
    ``y0 = (omega, 0, 0...)`` for entrainment (the design plant's natural frequency of the
    entrained mode and no damping compensation yet: the generated C's ``<name>_init``, see
    :func:`cpgdesign.design.aho.choose.default_initial_state`) and ``(1, 1)`` for the
    oscillator.  ``y0`` of an ``n``-DOF entrainment may omit ``y3`` (then 0).
    """
    sim = spec.simulation
    get = (lambda k: getattr(sim, k)) if sim is not None else (lambda k: None)
    if n is None:  # oscillator
        for key in ("z0", "zdot0"):
            if get(key) is not None:
                raise SpecError(f"{spec.source}: [simulation].{key}: not used in oscillator mode (no plant)")
        x0 = _vec(spec, "x0", get("x0"), 2, [0.0, 1.0])
        y0 = _vec(spec, "y0", get("y0"), 2, [1.0, 1.0])
        return np.concatenate([x0, y0])
    alpha = spec.aho.amplitude
    z0 = _vec(spec, "z0", get("z0"), n, np.zeros(n))
    zd0 = _vec(spec, "zdot0", get("zdot0"), n, np.zeros(n))
    x0 = _vec(spec, "x0", get("x0"), 2, [0.0, alpha])
    scales = choose_aho(spec).scales
    y0 = _vec(spec, "y0", get("y0"), (2, n + 1) if n > 1 else 2, np.r_[scales.omega, np.zeros(n)])
    y0 = np.concatenate([y0, np.zeros(n + 1 - y0.size)])
    return np.concatenate([z0, zd0, x0, y0])


def simulate_spec(spec) -> SimResult:
    """Run the simulation a spec asks for (``[aho].mode``, ``[simulation]``, ``[[plant_schedule]]``)."""
    spec.require("aho")
    sim = spec.simulation
    if spec.aho.mode == "oscillator":
        model, signal = oscillator_from_spec(spec)
        t_end = sim.t_end if sim is not None else 50 * 2 * np.pi / signal.omega
        return simulate_oscillator(model, signal, initial_state(spec, None), t_end)
    controller = controller_from_spec(spec)
    M, D, K = _spec_plant_entrainment(spec)
    schedule = [(0.0, M, D, K)] + [(e.t, e.M, e.D, e.K) for e in spec.plant_schedule if e.t > 0]
    if spec.plant_schedule and spec.plant_schedule[0].t == 0:
        e = spec.plant_schedule[0]
        schedule[0] = (0.0, e.M, e.D, e.K)
    t_end = choose_aho(spec).choices["t_end"]["value"]  # [simulation].t_end, else the horizon rule
    return simulate_entrainment(controller, schedule, initial_state(spec, controller.n), t_end)


def trajectory_columns(res: SimResult) -> list:
    """Column names of ``trajectory.csv`` (docs/commands.md): ``t, z1..zn, x1, x2, y1, y2, y3_i``."""
    names = ["t"] + [f"z{i + 1}" for i in range(res.n)]
    return names + ["x1", "x2", "y1", "y2"] + [f"y3_{i + 1}" for i in range(max(res.n - 1, 0))]


