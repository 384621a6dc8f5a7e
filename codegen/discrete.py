"""The toolkit's own discrete-time controller: what the generated C computes, in CasADi.

``step(x_k, z_k) -> (x_{k+1}, u_k)`` is built from the design's continuous-time
controller ``x' = f(x, z)``, ``u = h(x, z)`` (:mod:`cpgdesign.codegen.controllers`):

* ``u_k = h(x_k, z_k)``: the controller outputs from the state at the start of the
  sample, before it advances (so a sample of ``z`` acts on ``u`` one sample later);
* ``x_{k+1}``: ``substeps`` classical Runge-Kutta (RK4) steps of length
  ``dt / substeps`` of ``x' = f(x, z_k)``, the input held over the sample.

The generated C is emitted from :attr:`DiscreteController.step_function` itself
(:mod:`cpgdesign.codegen.emit`), so this Function is the reference verification compares
the C against.  :meth:`DiscreteController.step` adds what the C adds around the math,
with the same semantics (non-finite guards, saturation, status bits), in double
precision.
"""

from __future__ import annotations

import dataclasses

from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.integrate import rk4_step

from .controllers import ContinuousController, continuous_controller
from .settings import CodegenSettings

__all__ = [
    "DiscreteController",
    "discrete_controller",
    "rk4_step_function",
    "fastest_rate",
    "STATUS_BITS",
]

#: Status bits of ``<name>_step`` (``<NAME>_STATUS_<key>``), in bit order.
STATUS_BITS = {
    "NONFINITE_INPUT": 1,   # a z[i] is NaN or inf: u = 0, state kept
    "NONFINITE_STATE": 2,   # the update gave a NaN or inf state: u = 0, state kept
    "NONFINITE_OUTPUT": 4,  # u from the state is NaN or inf: u = 0, state kept
    "SATURATED": 8,         # some |u[i]| > u_max: clipped to +-u_max (state advances)
    "BAD_ARGUMENT": 16,     # C only: a null pointer (nothing read or written)
}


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
    return rho


def rk4_step_function(f: ca.Function, h: ca.Function, dt: float, substeps: int, name: str = "step") -> ca.Function:
    """``step(x, z) -> (x_next, u)``: RK4 with ``substeps`` steps, ``z`` held, ``u = h(x, z)``.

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

    Returns
    -------
    casadi.Function
        SX Function with inputs ``x``, ``z`` and outputs ``x_next``, ``u`` (dense).
    """
    x = ca.SX.sym("x", f.size1_in(0))
    z = ca.SX.sym("z", f.size1_in(1))
    step = dt / substeps
    xk = x
    for _ in range(substeps):  # the design layer's RK4 step, z held (zero-order hold)
        xk = rk4_step(lambda _t, xx: f(xx, z), 0.0, xk, step)
    u = h(x, z)
    return ca.Function(name, [x, z], [ca.densify(xk), ca.densify(u)], ["x", "z"], ["x_next", "u"])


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

    @property
    def nx(self) -> int:
        """Number of states (``<NAME>_NX``)."""
        return self.step_function.size1_in(0)

    @property
    def nz(self) -> int:
        """Number of measured positions and of forces (``<NAME>_NZ``)."""
        return self.step_function.size1_in(1)

    def step(self, x, z) -> tuple[np.ndarray, np.ndarray, int]:
        """One sample with the semantics of ``<name>_step`` (double precision).

        Parameters
        ----------
        x : array_like (nx,)
            State at the start of the sample.
        z : array_like (nz,)
            Measured positions.

        Returns
        -------
        x_next : ndarray (nx,)
            Next state (``x`` itself on a non-finite input, state or output).
        u : ndarray (nz,)
            Force, saturated at ``+-u_max``; zeros on a fault.
        status : int
            Sum of :data:`STATUS_BITS`.
        """
        x = np.asarray(x, dtype=float).reshape(self.nx)
        z = np.asarray(z, dtype=float).reshape(self.nz)
        zero = np.zeros(self.nz)
        if not np.all(np.isfinite(z)):
            return x.copy(), zero, STATUS_BITS["NONFINITE_INPUT"]
        xn, u = (np.asarray(v, dtype=float).ravel() for v in self.step_function(x, z))
        status = 0
        if not np.all(np.isfinite(xn)):
            status |= STATUS_BITS["NONFINITE_STATE"]
        if not np.all(np.isfinite(u)):
            status |= STATUS_BITS["NONFINITE_OUTPUT"]
        if status:
            return x.copy(), zero, status
        if np.any(np.abs(u) > self.u_max):
            status |= STATUS_BITS["SATURATED"]
        return xn, np.clip(u, -self.u_max, self.u_max), status

    def simulate(self, z, x0=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Run :meth:`step` over a sequence of inputs.

        Parameters
        ----------
        z : array_like (N, nz)
        x0 : array_like (nx,), optional
            Default :attr:`x0`.

        Returns
        -------
        x : ndarray (N + 1, nx)
            States, ``x[0] = x0``.
        u : ndarray (N, nz)
        status : ndarray (N,) of int
        """
        z = np.asarray(z, dtype=float).reshape(-1, self.nz)
        xs = np.empty((len(z) + 1, self.nx))
        us = np.empty((len(z), self.nz))
        st = np.zeros(len(z), dtype=int)
        xs[0] = self.x0 if x0 is None else np.asarray(x0, dtype=float)
        for k, zk in enumerate(z):
            xs[k + 1], us[k], st[k] = self.step(xs[k], zk)
        return xs, us, st


def discrete_controller(design, settings: CodegenSettings | None = None, label: str = "design.json") -> DiscreteController:
    """Discretise a design's controller at ``settings.dt``.

    Parameters
    ----------
    design : dict or ContinuousController
        A parsed ``design.json`` (checked by
        :func:`cpgdesign.codegen.controllers.continuous_controller`) or its controller.
    settings : CodegenSettings, optional
        Default ``CodegenSettings()`` (double, 1 ms).
    label : str
        File name used in error messages.

    Returns
    -------
    DiscreteController

    Raises
    ------
    SpecError
        Bad design, or ``dt`` too long for the controller (see
        :mod:`cpgdesign.codegen.settings`).
    """
    settings = CodegenSettings() if settings is None else settings
    cont = design if isinstance(design, ContinuousController) else continuous_controller(design, label)
    rho = fastest_rate(cont)
    substeps = settings.resolve_substeps(rho)
    step = rk4_step_function(cont.f, cont.h, settings.dt, substeps, name=f"{cont.name}_step")
    u_max = cont.u_max if settings.u_max is None else settings.u_max
    if settings.u_max is not None:  # the header documents the limit in force, not the default
        cont = dataclasses.replace(cont, description={
            **cont.description,
            "u_max": f"{float(u_max)!r}, given with --u-max (the controller's own bound would be "
                     f"{cont.u_max!r}: {cont.description.get('u_max', '')})"})
    return DiscreteController(
        name=cont.name, controller=cont.controller, step_function=step, x0=np.array(cont.x0, dtype=float),
        state_names=cont.state_names, dt=settings.dt, substeps=substeps, real=settings.real, u_max=float(u_max),
        rho=rho, continuous=cont,
    )
