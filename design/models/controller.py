"""The controller a design describes, as CasADi Functions and as a python-control system.

A design document (:func:`cpgdesign.design.documents.load_design`) names its controller by
``controller`` and its parameters; :func:`controller_of` builds it from the design layer's
named models, evaluated at those numbers:

* ``"rio"`` (:func:`rio_of`): the RIO (7)-(8), :func:`cpgdesign.design.models.rio.rio_function`, state
  ``(p1, p2, p1dot, p2dot)``, at rest (``x = 0``) at switch-on;
* ``"rio_modal"`` (:func:`rio_modal_of`): one RIO per mode (2.26), :func:`cpgdesign.design.rio.modal.procedure.rio_multi_function`
  with the design's ``E`` and ``M``;
* ``"aho"`` (:func:`aho_of`) in entrainment mode: (3.21) / (3.28),
  :func:`cpgdesign.design.models.aho.entrainment_controller`, started on its amplitude circle at
  phase 0 with ``y1`` the design's natural frequency and no damping estimate.

Each kind names its builder in the registry (:mod:`cpgdesign.design.kinds`).

These are the controllers the generated C is emitted from (``cpgdesign.codegen.controllers``
builds its continuous controller with these functions, and its discrete step is
:func:`discrete_step`), so :func:`to_nlsys` with ``dt`` is the C's own step: RK4 with
``substeps`` steps per sample and ``z`` held, ``u`` from the state at the start of the sample.
The generated C adds its safety layer around that step (input screening, state bounds, output
saturation and slew, soft start, fault latch: docs/c_api.md); inside the envelope, after the soft
start, the two agree sample for sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.integrate import rk4_step
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import KINDS, kind_of

__all__ = ["DesignController", "rio_design_controller", "rio_modal_design_controller", "aho_design_controller",
           "rio_of", "rio_modal_of", "aho_of", "controller_of", "discrete_step", "discrete_output", "to_nlsys",
           "RIO_U_MAX_FACTOR", "rio_u_max"]


#: Default RIO output limit of the generated C as a multiple of the largest force on the design orbit, capped at the
#: RIO's own bound (``cpgdesign.codegen.controllers``' module notes); the RIO choice checks candidates against it.
RIO_U_MAX_FACTOR = 4.0


def rio_u_max(u_peak: float, bound: float) -> float:
    """The generated C's default RIO output limit: :data:`RIO_U_MAX_FACTOR` x the design orbit's peak force
    ``u_peak``, capped at the largest force the RIO can produce, ``bound``."""
    return min(RIO_U_MAX_FACTOR * float(u_peak), float(bound))

@dataclass(frozen=True)
class DesignController:
    """``x' = f(x, z)``, ``u = h(x, z)`` with the design's numbers.

    Attributes
    ----------
    controller : str
        ``"rio"``, ``"rio_modal"`` or ``"aho"``.
    f, h : casadi.Function
        ``f(x, z) -> xdot``, ``h(x, z) -> u`` (SX).
    x0 : ndarray (nx,)
        The state at switch-on (module notes).
    state_names : tuple of str
    """

    controller: str
    f: ca.Function
    h: ca.Function
    x0: np.ndarray
    state_names: tuple

    @property
    def nx(self) -> int:
        """Number of states."""
        return int(self.f.size1_in(0))

    @property
    def nz(self) -> int:
        """Number of measured positions (= forces)."""
        return int(self.f.size1_in(1))


def _functions(xc, z, xcdot, u) -> tuple:
    f = ca.Function("rio_f", [xc, z], [xcdot], ["x", "z"], ["xdot"])
    h = ca.Function("rio_h", [xc, z], [u], ["x", "z"], ["u"])
    return f, h


def rio_design_controller(g: float, h: float, mu: float, varpi: float) -> DesignController:
    """The 1-DOF RIO (7)-(8) with gains ``g, h, mu, varpi``."""
    from cpgdesign.design.models.rio import rio_function

    xc = ca.SX.sym("xc", 4)
    z = ca.SX.sym("z")
    xcdot, u = rio_function()(xc, z, g, h, mu, varpi)
    f, hf = _functions(xc, z, xcdot, u)
    return DesignController("rio", f, hf, np.zeros(4), ("p1", "p2", "p1dot", "p2dot"))


def rio_modal_design_controller(n: int, g, h, mu, varpi, E, M) -> DesignController:
    """One RIO per mode (2.26): ``z_m = E' M z``, ``u = M E u_m``; per-mode gains of length ``n``."""
    from cpgdesign.design.rio.modal.procedure import rio_multi_function

    xc = ca.SX.sym("xc", 4 * n)
    z = ca.SX.sym("z", n)
    xcdot, u = rio_multi_function(n)(xc, z, g, h, mu, varpi, E, M)
    f, hf = _functions(xc, z, xcdot, u)
    names = tuple(f"{s}_{i + 1}" for i in range(n) for s in ("p1", "p2", "p1dot", "p2dot"))
    return DesignController("rio_modal", f, hf, np.zeros(4 * n), names)


def aho_design_controller(n: int, amplitude: float, mu: float, gamma: float, eta: float, kappa: float,
                          zeta: float | None, omega: float, d: float, delta, t_in, t_out) -> DesignController:
    """The natural-entrainment AHO (3.21) / (3.28) with the design's modal transform ``t_in, t_out``.

    Started at ``x1 = 0, x2 = amplitude, y1 = omega, y2 = y3 = 0`` (first output zero force).
    """
    from cpgdesign.design.models.aho import ModalTransform, controller_state_names, entrainment_controller

    transform = None
    if n > 1:
        t_in = np.asarray(t_in, dtype=float)
        transform = ModalTransform(E=np.linalg.solve(t_in, np.eye(n)), e1=None, omega1=omega, nabla=None,
                                   Lam=None, d=d, delta=np.atleast_1d(delta), t_in=t_in,
                                   t_out=np.asarray(t_out, dtype=float))
    c = entrainment_controller(n, amplitude, mu, gamma, eta, kappa, zeta if n > 1 else None, transform=transform)
    x0 = np.zeros(n + 3)
    x0[1], x0[2] = amplitude, omega
    return DesignController("aho", c.f, c.h, x0, tuple(controller_state_names(n)))


def rio_of(doc) -> DesignController:
    """The controller of a 1-DOF RIO design document (``controller = "rio"``)."""
    p = doc.params
    return rio_design_controller(float(p.g), float(p.h), float(p.mu), float(p.varpi))


def rio_modal_of(doc) -> DesignController:
    """The controller of a modal n-DOF RIO design document (``controller = "rio_modal"``)."""
    p = doc.params
    arr = [np.asarray(getattr(p, k), dtype=float) for k in ("g", "h", "mu", "varpi")]
    return rio_modal_design_controller(int(doc.n), *arr, np.asarray(doc.E, dtype=float),
                                       np.asarray(doc.M, dtype=float))


def aho_of(doc) -> DesignController:
    """The controller of an AHO design document (``controller = "aho"``) in entrainment mode.

    Raises
    ------
    SpecError
        An AHO design in oscillator mode (it has no force output).
    """
    p = doc.params
    if doc.mode != "entrainment":
        raise SpecError(f"design {doc.name}: mode: the oscillator (3.17) has no force output; only the "
                        "entrainment controller is a controller")
    m = doc.modal
    return aho_design_controller(int(doc.n), float(p.amplitude), float(p.mu), float(p.gamma), float(p.eta),
                                 float(p.kappa), None if p.zeta is None else float(p.zeta), float(m.omega),
                                 float(m.d), m.delta, m.t_in, m.t_out)


def controller_of(doc) -> DesignController:
    """The controller of a design document (module notes): its kind's builder
    (:attr:`cpgdesign.design.kinds.ControllerKind.build_controller`: :func:`rio_of`, :func:`rio_modal_of`,
    :func:`aho_of`).

    Raises
    ------
    SpecError
        An AHO design in oscillator mode (it has no force output) or an unknown kind.
    """
    return kind_of(doc).build_controller(doc)


def discrete_output(controller: str) -> str:
    """The state a controller kind's sampled force is computed from
    (:attr:`cpgdesign.design.kinds.ControllerKind.discrete_output`; ``"start"`` for a kind not listed)."""
    kind = KINDS.get(controller)
    return "start" if kind is None else kind.discrete_output


def discrete_step(f: ca.Function, h: ca.Function, dt: float, substeps: int, name: str = "step",
                  output: str = "start") -> ca.Function:
    """``step(x, z) -> (x_next, u)``: RK4 with ``substeps`` steps, ``z`` held, ``u = h(x, z)``.

    ``output = "end"`` computes ``u = h(x_next, z)`` instead: the force of the state at the end of
    the sample.  With ``z`` held over the sample that state is the continuous controller's at
    about the sample's middle, the time the held force acts on average, so the loop has no
    effective delay; ``u = h(x, z)`` acts about one sample late (half from the held ``z``, half
    from the held ``u``).  The AHO uses ``"end"`` (:func:`discrete_output`): a delay ``tau`` in its force ``y2 y1 x2`` (the damping ``d z'``) is a stiffness
    ``-d tau omega^2``, which lowers the entrained frequency by ``d tau / (2 m)`` (0.8 % at
    ``d / m = 16`` and 1 kHz).

    The generated C is emitted from this Function (``cpgdesign.codegen.discrete``).

    Parameters
    ----------
    f, h : casadi.Function
        ``f(x, z) -> xdot``, ``h(x, z) -> u`` (SX).
    dt : float
        Sample time.
    substeps : int
        RK4 steps per sample.
    name : str
        Name of the returned Function.
    output : {"start", "end"}
        The state the force is computed from: ``x`` (default) or ``x_next``.

    Returns
    -------
    casadi.Function
        SX Function with inputs ``x``, ``z`` and outputs ``x_next``, ``u`` (dense).
    """
    if output not in ("start", "end"):
        raise ValueError(f"discrete_step: output must be 'start' or 'end', not {output!r}")
    x = ca.SX.sym("x", f.size1_in(0))
    z = ca.SX.sym("z", f.size1_in(1))
    step = dt / substeps
    xk = x
    for _ in range(substeps):  # the design layer's RK4 step, z held (zero-order hold)
        xk = rk4_step(lambda _t, xx: f(xx, z), 0.0, xk, step)
    u = h(x if output == "start" else xk, z)
    return ca.Function(name, [x, z], [ca.densify(xk), ca.densify(u)], ["x", "z"], ["x_next", "u"])


def to_nlsys(ctrl: DesignController, dt: float | None = None, substeps: int = 1, name: str | None = None):
    """The controller as a ``control.NonlinearIOSystem``: inputs ``z[0]..``, outputs ``u[0]..``, named states.

    Parameters
    ----------
    ctrl : DesignController
    dt : float, optional
        None: continuous (``x' = f(x, z)``, ``u = h(x, z)``); else the discrete step of
        :func:`discrete_step` with sample time ``dt`` (``x[k+1]``, ``u[k] = h(x[k], z[k])``, for
        the AHO ``h(x[k+1], z[k])``: :func:`discrete_output`).
    substeps : int
        RK4 steps per sample (``manifest.json`` ``substeps`` of the generated C).
    name : str, optional
        The system's name.

    Returns
    -------
    control.NonlinearIOSystem
        Its ``params`` are unused; ``x0`` of the design is ``sys.x0`` (an attribute set here).
    """
    import control

    nz = ctrl.nz
    if dt is None:
        f, h = ctrl.f, ctrl.h

        def upd(t, x, u, params):
            return np.asarray(f(x, u), dtype=float).ravel()

        def out(t, x, u, params):
            return np.asarray(h(x, u), dtype=float).ravel()
    else:
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and dt > 0):
            raise SpecError(f"nlsys: dt must be a positive number of seconds (got {dt!r})")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise SpecError(f"nlsys: substeps must be a positive integer (got {substeps!r})")
        step = discrete_step(ctrl.f, ctrl.h, float(dt), substeps, output=discrete_output(ctrl.controller))

        def upd(t, x, u, params):
            return np.asarray(step(x, u)[0], dtype=float).ravel()

        def out(t, x, u, params):
            return np.asarray(step(x, u)[1], dtype=float).ravel()
    sys_ = control.nlsys(upd, out, inputs=[f"z[{i}]" for i in range(nz)], outputs=[f"u[{i}]" for i in range(nz)],
                         states=list(ctrl.state_names), dt=0 if dt is None else float(dt),
                         name=name or ctrl.controller)
    sys_.x0 = np.array(ctrl.x0, dtype=float)
    return sys_
