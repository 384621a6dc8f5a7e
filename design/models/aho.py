"""CasADi models of the adaptive Andronov-Hopf oscillator (AHO), thesis chapter 3.

Four models, each a small frozen dataclass holding *named* :class:`casadi.Function`
objects (inputs and outputs carry names, so that code generation can emit C from them):

* :func:`adaptive_oscillator` -- the adaptive oscillator (3.17) driven by an external
  signal ``z``; its output is ``q = x1``.
* :func:`entrainment_controller` -- the natural-entrainment controller, (3.21) for one
  degree of freedom and (3.28) for ``n`` degrees of freedom.  The controller measures the
  plant coordinates ``q`` and returns the actuator force ``w``; the modal transform of
  (3.26) (``z = E' M q``, ``w = M E u``) is folded into it.
* :func:`entrainment_loop` -- the plant (3.19) / (3.24), ``M q'' + D q' + K q = w``
  (:func:`cpgdesign.design.models.rio.plant_function`, with ``M, D, K`` as Function inputs
  so that a piecewise schedule can switch them), and the controller composed into one
  closed loop; the
  plant and controller Functions stay available separately so that an external
  controller (e.g. generated C) can be put in the loop instead.
* :func:`hebbian_oscillator` -- the Righetti-Ijspeert adaptive-frequency Hopf oscillator
  with dynamic Hebbian learning (3.34), the reference of thesis sec. 3.6.1.

:func:`modal_transform` computes ``E = [e1, E2]`` with ``e1' M E2 = 0``, ``E2' M E2 = I``
from ``(M, D, K)`` and an optional mode shape, on the modal basis
:func:`cpgdesign.design.models.modal.modal_basis` that the multi-DOF RIO uses too.

Function signatures (all column vectors):

=================  ================================  ==================
Function           inputs                            outputs
=================  ================================  ==================
``f`` controller   ``x`` (controller state), ``z``    ``xdot``
``h`` controller   ``x``, ``z``                       ``u`` (or ``q``)
plant              ``xp = (q, q')``, ``f``, M, D, K    ``xpdot``
loop ``f``         ``X = (xp, x)``, M, D, K           ``Xdot``
=================  ================================  ==================
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.modal import ModalBasis, m_orthonormal_frame, modal_basis
from cpgdesign.design.models.rio import plant_function

__all__ = [
    "OscillatorModel",
    "ControllerModel",
    "LoopModel",
    "HebbianModel",
    "ModalTransform",
    "adaptive_oscillator",
    "entrainment_controller",
    "entrainment_loop",
    "EntrainmentTarget",
    "entrainment_target",
    "hebbian_oscillator",
    "modal_transform",
    "oscillator_state_names",
    "controller_state_names",
]


# ----------------------------------------------------------------------------- helpers
def _positive(name: str, value: float, allow_zero: bool = False) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        need = "nonnegative" if allow_zero else "positive"
        raise SpecError(f"[aho].{name}: must be a {need} finite number, got {value!r}")
    return value


def oscillator_state_names() -> tuple[str, ...]:
    """Names of the states of (3.17): ``x1, x2, y1, y2``."""
    return ("x1", "x2", "y1", "y2")


def controller_state_names(n: int) -> tuple[str, ...]:
    """Names of the states of (3.21)/(3.28): ``x1, x2, y1, y2, y3_1 .. y3_{n-1}``."""
    return ("x1", "x2", "y1", "y2") + tuple(f"y3_{i + 1}" for i in range(n - 1))


def _ahoflow(x1, x2, y1, sigma, gamma, err):
    """Right-hand side (3.17a)/(3.21a)/(3.28a): rotation, amplitude term, error drive."""
    return ca.vertcat(sigma * x1 + y1 * x2 + gamma * err, -y1 * x1 + sigma * x2)


# ----------------------------------------------------------------------------- (3.17)
@dataclass(frozen=True)
class OscillatorModel:
    """Adaptive oscillator (3.17) driven by an external signal.

    Attributes
    ----------
    f : casadi.Function
        ``oscillator_f(x[4], z) -> xdot[4]`` with ``x = (x1, x2, y1, y2)``.
    h : casadi.Function
        ``oscillator_h(x[4], z) -> q`` with ``q = x1``.
    gains : dict
        ``mu, gamma, eta, kappa``.
    state_names : tuple of str
    """

    f: ca.Function
    h: ca.Function
    gains: dict
    state_names: tuple = field(default_factory=oscillator_state_names)

    @property
    def nx(self) -> int:
        """Number of states (4)."""
        return 4


def adaptive_oscillator(mu: float, gamma: float, eta: float, kappa: float,
                        allow_zero_gains: bool = False) -> OscillatorModel:
    """Adaptive Andronov-Hopf oscillator (3.17).

    ``x1' = sigma x1 + y1 x2 + gamma (z - x1)``, ``x2' = -y1 x1 + sigma x2``,
    ``y1' = eta x2 (z - x1)``, ``y2' = kappa (z^2 + x2^2 - y2^2)``,
    ``sigma = mu (y2^2 - x1^2 - x2^2)``.

    Parameters
    ----------
    mu : float
        Amplitude convergence rate (nonnegative; Theorem 4 allows 0).
    gamma, eta, kappa : float
        Synchronization, frequency-adaptation and amplitude-adaptation gains (positive).
    allow_zero_gains : bool
        Accept ``eta = kappa = 0`` (the ``eps = 0`` limit of the Lemma 1 analysis).

    Returns
    -------
    OscillatorModel
    """
    gains = {
        "mu": _positive("mu", mu, allow_zero=True),
        "gamma": _positive("gamma", gamma),
        "eta": _positive("eta", eta, allow_zero_gains),
        "kappa": _positive("kappa", kappa, allow_zero_gains),
    }
    x = ca.SX.sym("x", 4)
    z = ca.SX.sym("z")
    x1, x2, y1, y2 = x[0], x[1], x[2], x[3]
    sigma = gains["mu"] * (y2**2 - x1**2 - x2**2)
    err = z - x1
    xdot = ca.vertcat(
        _ahoflow(x1, x2, y1, sigma, gains["gamma"], err),
        gains["eta"] * x2 * err,
        gains["kappa"] * (z**2 + x2**2 - y2**2),
    )
    f = ca.Function("aho_oscillator_f", [x, z], [xdot], ["x", "z"], ["xdot"])
    h = ca.Function("aho_oscillator_h", [x, z], [x1], ["x", "z"], ["q"])
    return OscillatorModel(f=f, h=h, gains=gains)


# ----------------------------------------------------------------------------- (3.26)
@dataclass(frozen=True)
class ModalTransform:
    """Modal coordinates of (3.26) for the mode an AHO controller entrains to.

    Attributes
    ----------
    E : ndarray (n, n)
        ``[e1, E2]`` with ``E' M E = I`` (:func:`~cpgdesign.design.models.modal.m_orthonormal_frame`).
    e1 : ndarray (n,)
        The mode shape, normalised so that ``e1' M e1 = 1``.
    omega1 : float
        Natural frequency of the mode, ``sqrt(lambda1)``.
    nabla, Lam : ndarray (n, n)
        ``E' D E`` and ``E' K E = diag(omega1^2, Omega)``.
    d : float
        ``nabla[0, 0]``, the modal damping the controller estimates with ``y2``.
    delta : ndarray (n-1,)
        ``nabla[1:, 0]``, the coupling the controller estimates with ``y3``.
    t_in, t_out : ndarray (n, n)
        ``z = t_in q`` and ``w = t_out u``: ``E' M`` and ``M E``.
    basis : ModalBasis or None
        The shared modal basis of ``(M, K)`` the transform was built on (None when the
        transform is rebuilt from a ``design.json``, which records only ``t_in``, ``t_out``).
    mode : int or None
        Index into ``basis`` of the entrained mode (the nearest natural frequency).
    """

    E: np.ndarray
    e1: np.ndarray
    omega1: float
    nabla: np.ndarray
    Lam: np.ndarray
    d: float
    delta: np.ndarray
    t_in: np.ndarray
    t_out: np.ndarray
    basis: ModalBasis | None = field(default=None, repr=False)
    mode: int | None = None


def _check_plant_matrices(M, D, K):
    M, D, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))
    n = M.shape[0]
    for name, a in (("M", M), ("D", D), ("K", K)):
        if a.shape != (n, n):
            raise SpecError(f"[plant].{name}: must be {n}x{n}, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise SpecError(f"[plant].{name}: entries must be finite")
        if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(a).max())):
            raise SpecError(f"[plant].{name}: must be symmetric")
        if np.linalg.eigvalsh(a).min() <= 0:
            raise SpecError(f"[plant].{name}: must be positive definite (thesis sec. 3.5.1)")
    return M, D, K


def _entrained_shape(basis: ModalBasis, mode_shape) -> np.ndarray:
    """``e1`` with ``e1' M e1 = 1``: the lowest mode of ``basis``, or ``mode_shape`` (checked to be a mode)."""
    M, K = basis.M, basis.K
    if mode_shape is None:
        e1 = basis.E[:, 0]
    else:
        e1 = np.asarray(mode_shape, dtype=float).reshape(-1)
        if e1.shape != (basis.n,) or not np.all(np.isfinite(e1)) or not np.any(e1):
            raise SpecError(f"[plant].mode_shape: must be a nonzero vector of length {basis.n}")
    e1 = e1 / np.sqrt(e1 @ M @ e1)
    lam1 = float(e1 @ K @ e1)
    resid = np.linalg.norm(K @ e1 - lam1 * M @ e1) / max(np.linalg.norm(K @ e1), 1e-300)
    if resid > 1e-8:
        raise SpecError(
            f"[plant].mode_shape: not a mode shape of (K, M): |(lambda M - K) e1| / |K e1| = "
            f"{resid:.2e}; natural frequencies are {basis.omega.round(6).tolist()}"
        )
    return e1


def modal_transform(M, D, K, mode_shape=None) -> ModalTransform:
    """Modal transform (3.26) from ``(M, D, K)`` and the chosen mode shape.

    Parameters
    ----------
    M, D, K : array_like (n, n)
        Symmetric positive definite mass, damping and stiffness of (3.24).
    mode_shape : array_like (n,), optional
        A generalised eigenvector of ``(K, M)``; any scaling and sign.  Default: the mode
        of lowest natural frequency, ``basis.E[:, 0]``.

    Returns
    -------
    ModalTransform

    Notes
    -----
    The modes come from the shared :func:`~cpgdesign.design.models.modal.modal_basis`
    (the same decomposition as the multi-DOF RIO's).  On top of it the AHO keeps two
    conventions of its own, because (3.26) needs only the entrained mode and an
    ``M``-orthonormal frame around it, not all modes (and ``D`` need not be Rayleigh):

    * ``e1`` is ``mode_shape`` as given (sign and direction kept, scaled to
      ``e1' M e1 = 1``), so a spec states the coordinates it means; by default it is the
      basis's lowest mode ``E[:, 0]``, signed by the basis's convention (largest-magnitude
      entry positive);
    * ``E2`` is not the other mode shapes but
      :func:`~cpgdesign.design.models.modal.m_orthonormal_frame`, the ``M``-Gram-Schmidt
      of the coordinate axes: it gives ``E = I`` for ``M = I`` and ``e1`` the first axis,
      the modal system of thesis sec. 3.6.3 (Fig. 3.4), where ``K`` is not diagonal.

    So ``t_in = m_orthonormal_frame(M, e1)' M`` and ``t_out = M m_orthonormal_frame(M, e1)``.
    """
    M, D, K = _check_plant_matrices(M, D, K)
    basis = modal_basis(M, K)
    e1 = _entrained_shape(basis, mode_shape)
    lam1 = float(e1 @ K @ e1)
    E = m_orthonormal_frame(M, e1)
    nabla = E.T @ D @ E
    Lam = E.T @ K @ E
    return ModalTransform(
        E=E,
        e1=e1,
        omega1=float(np.sqrt(lam1)),
        nabla=nabla,
        Lam=Lam,
        d=float(nabla[0, 0]),
        delta=nabla[1:, 0].copy(),
        t_in=E.T @ M,
        t_out=M @ E,
        basis=basis,
        mode=basis.nearest_mode(np.sqrt(lam1)),
    )


# ----------------------------------------------------------------------------- (3.21), (3.28)
@dataclass(frozen=True)
class ControllerModel:
    """AHO natural-entrainment controller, (3.21) for ``n = 1`` and (3.28) for ``n > 1``.

    Attributes
    ----------
    f : casadi.Function
        ``aho_controller_f(x[n+3], z[n]) -> xdot`` where ``z`` is the measured plant
        position ``q`` (the modal map ``t_in`` is applied inside).
    h : casadi.Function
        ``aho_controller_h(x, z) -> u[n]``, the actuator force ``w = t_out u_modal``.
    f_modal, h_modal : casadi.Function
        The same in modal coordinates: input modal ``z`` of (3.26), output modal ``u``.
    n : int
        Degrees of freedom of the plant.
    gains : dict
        ``amplitude, mu, gamma, eta, kappa, zeta`` (zeta None when ``n = 1``).
    t_in, t_out : ndarray
        ``z_modal = t_in q``, ``w = t_out u_modal`` (identity for ``n = 1``, (3.21)).
    state_names : tuple of str
    """

    f: ca.Function
    h: ca.Function
    f_modal: ca.Function
    h_modal: ca.Function
    n: int
    gains: dict
    t_in: np.ndarray
    t_out: np.ndarray
    state_names: tuple
    transform: ModalTransform | None = None

    @property
    def nx(self) -> int:
        """Number of controller states, ``n + 3``."""
        return self.n + 3

    def with_gains(self, allow_zero_gains: bool = False, **gains) -> "ControllerModel":
        """The same controller (same ``n``, modal transform) with some gains replaced."""
        g = {**self.gains, **gains}
        return entrainment_controller(self.n, g["amplitude"], g["mu"], g["gamma"], g["eta"], g["kappa"],
                                      g["zeta"], transform=self.transform, allow_zero_gains=allow_zero_gains)


def entrainment_controller(
    n: int,
    amplitude: float,
    mu: float,
    gamma: float,
    eta: float,
    kappa: float,
    zeta: float | None = None,
    transform: ModalTransform | None = None,
    allow_zero_gains: bool = False,
) -> ControllerModel:
    """Natural-entrainment controller (3.21) (``n = 1``) or (3.28) (``n > 1``).

    Parameters
    ----------
    n : int
        Degrees of freedom.
    amplitude : float
        ``alpha``, the oscillation amplitude the controller assigns (modal for ``n > 1``).
    mu, gamma, eta, kappa, zeta : float
        Gains of (3.28); ``zeta`` is required when ``n > 1`` and ignored for ``n = 1``.
    transform : ModalTransform, optional
        Required for ``n > 1``: the controller works in modal coordinates.  For ``n = 1``
        the controller is (3.21) on the physical ``z`` and force ``u`` (no scaling).
    allow_zero_gains : bool
        Accept zero adaptation gains (used by the Lemma 1 analysis for the ``eps = 0``
        limit; not a valid controller).

    Returns
    -------
    ControllerModel
    """
    n = int(n)
    if n < 1:
        raise SpecError("[plant]: needs at least one degree of freedom")
    gains = _entrainment_gains(n, amplitude, mu, gamma, eta, kappa, zeta, allow_zero_gains)
    if n > 1:
        if transform is None:
            raise ValueError("entrainment_controller: n > 1 needs a ModalTransform")
        t_in, t_out = transform.t_in, transform.t_out
    else:
        t_in, t_out = np.eye(1), np.eye(1)
    f_modal, h_modal = _modal_controller(n, gains)
    x = f_modal.sx_in(0)
    q = ca.SX.sym("z", n)
    zq = ca.mtimes(ca.DM(t_in), q)
    f = ca.Function("aho_controller_f", [x, q], [f_modal(x, zq)], ["x", "z"], ["xdot"])
    h = ca.Function(
        "aho_controller_h", [x, q], [ca.mtimes(ca.DM(t_out), h_modal(x, zq))], ["x", "z"], ["u"]
    )
    return ControllerModel(
        f=f,
        h=h,
        f_modal=f_modal,
        h_modal=h_modal,
        n=n,
        gains=gains,
        t_in=np.asarray(t_in, dtype=float),
        t_out=np.asarray(t_out, dtype=float),
        state_names=controller_state_names(n),
        transform=transform if n > 1 else None,
    )


# ----------------------------------------------------------------------------- closed loop
@dataclass(frozen=True)
class LoopModel:
    """Plant and AHO controller in closed loop.

    Attributes
    ----------
    f : casadi.Function
        ``aho_loop_f(X, M, D, K) -> Xdot`` with ``X = (q, q', x)`` (``x`` the controller
        state).
    plant : casadi.Function
        :func:`cpgdesign.design.models.rio.plant_function`, ``plant(xp, f, M, D, K) -> xpdot``.
    controller : ControllerModel
    state_names : tuple of str
        ``z1..zn, zdot1..zdotn`` then the controller's state names.
    """

    f: ca.Function
    plant: ca.Function
    controller: ControllerModel
    state_names: tuple

    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.controller.n

    @property
    def nX(self) -> int:
        """Number of closed-loop states, ``3 n + 3``."""
        return 2 * self.n + self.controller.nx


def entrainment_loop(controller: ControllerModel) -> LoopModel:
    """Compose the plant of :mod:`cpgdesign.design.models.rio` and an entrainment controller.

    The plant measures ``z = q`` (its first ``n`` states) and receives the force ``w``.
    """
    n = controller.n
    pl = plant_function(n)
    X = ca.SX.sym("X", 2 * n + controller.nx)
    M, D, K = (ca.SX.sym(s, n, n) for s in "MDK")
    xp, xc = X[: 2 * n], X[2 * n :]
    z = xp[:n]
    w = controller.h(xc, z)
    Xdot = ca.vertcat(pl(xp, w, M, D, K), controller.f(xc, z))
    f = ca.Function("aho_loop_f", [X, M, D, K], [Xdot], ["X", "M", "D", "K"], ["Xdot"])
    names = tuple(f"z{i + 1}" for i in range(n)) + tuple(f"zdot{i + 1}" for i in range(n))
    return LoopModel(f=f, plant=pl, controller=controller, state_names=names + controller.state_names)


@dataclass(frozen=True)
class EntrainmentTarget:
    """The natural oscillation (3.22)/(3.31) a controller entrains a plant to.

    Attributes
    ----------
    omega : float
        Natural frequency of the mode (``omega_n`` of (3.20), ``omega_1`` of (3.25)).
    d : float
        Value ``y2`` converges to (``d`` of (3.19), ``nabla[0, 0]`` of (3.26)).
    delta : ndarray (n-1,)
        Value ``y3`` converges to (``delta`` of (3.26)).
    q_shape : ndarray (n,)
        Plant coordinates of the oscillation per unit amplitude: ``q = alpha q_shape sin``.
    """

    omega: float
    d: float
    delta: np.ndarray
    q_shape: np.ndarray

    @property
    def estimates(self) -> np.ndarray:
        """``(y1, y2, y3...)`` on the natural oscillation."""
        return np.concatenate([[self.omega, self.d], self.delta])

    def state(self, controller: ControllerModel, t) -> np.ndarray:
        """Closed-loop state ``(q, q', x, y)`` on the orbit at times ``t`` (shape (len(t), nX))."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        a, w = controller.gains["amplitude"], self.omega
        s, c = np.sin(w * t), np.cos(w * t)
        q = a * np.outer(s, self.q_shape)
        qd = a * w * np.outer(c, self.q_shape)
        y = np.tile(self.estimates, (t.size, 1))
        return np.column_stack([q, qd, a * s, a * c, y])


def entrainment_target(controller: ControllerModel, M, D, K, tol: float = 1e-8) -> EntrainmentTarget | None:
    """Natural oscillation of the plant ``(M, D, K)`` as seen through ``controller``.

    In the controller's coordinates ``z = t_in q`` the plant reads
    ``z'' + D_z z' + K_z z = G u`` with ``G = t_in M^-1 t_out``; the orbit exists when the
    first axis is a mode (``K_z[1:, 0] = 0``) and then ``(y2, y3) = G^-1 D_z[:, 0]``.

    Returns
    -------
    EntrainmentTarget or None
        None when the controller's mode shape is not a mode of this plant (e.g. after a
        scheduled change of ``M`` or ``K``), so no exact natural oscillation exists.
    """
    M, D, K = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (M, D, K))
    t_in = controller.t_in
    t_in_inv = np.linalg.inv(t_in)
    Minv = np.linalg.inv(M)
    Kz = t_in @ Minv @ K @ t_in_inv
    Dz = t_in @ Minv @ D @ t_in_inv
    G = t_in @ Minv @ controller.t_out
    if Kz[0, 0] <= 0 or np.linalg.norm(Kz[1:, 0]) > tol * max(1.0, abs(Kz[0, 0])):
        return None
    est = np.linalg.solve(G, Dz[:, 0])
    return EntrainmentTarget(
        omega=float(np.sqrt(Kz[0, 0])), d=float(est[0]), delta=est[1:].copy(), q_shape=t_in_inv[:, 0].copy()
    )


# ----------------------------------------------------------------------------- (3.34)
@dataclass(frozen=True)
class HebbianModel:
    """Adaptive-frequency Hopf oscillator with dynamic Hebbian learning (3.34).

    Attributes
    ----------
    f : casadi.Function
        ``hebbian_f(x[3], z) -> xdot`` with ``x = (x1, x2, omega_est)``.
    epsilon : float
    state_names : tuple of str
    """

    f: ca.Function
    epsilon: float
    state_names: tuple = ("x1", "x2", "omega_est")


def hebbian_oscillator(epsilon: float) -> HebbianModel:
    """Righetti-Ijspeert oscillator (3.34) as printed in the thesis.

    ``x1' = (1 - r^2) x1 + w x2``, ``x2' = -w x1 + (1 - r^2) x2 + eps z``,
    ``w' = -eps z x1 / sqrt(r)``, ``r = x1^2 + x2^2``.
    """
    eps = _positive("epsilon", epsilon)
    x = ca.SX.sym("x", 3)
    z = ca.SX.sym("z")
    x1, x2, w = x[0], x[1], x[2]
    r = x1**2 + x2**2
    xdot = ca.vertcat(
        (1 - r**2) * x1 + w * x2,
        -w * x1 + (1 - r**2) * x2 + eps * z,
        -eps * z * x1 / ca.sqrt(r),
    )
    f = ca.Function("hebbian_f", [x, z], [xdot], ["x", "z"], ["xdot"])
    return HebbianModel(f=f, epsilon=eps)


def _entrainment_gains(n: int, amplitude, mu, gamma, eta, kappa, zeta, allow_zero: bool) -> dict:
    """The checked gains of (3.21) / (3.28) (``zeta`` only for ``n > 1``)."""
    gains = {
        "amplitude": _positive("amplitude", amplitude),
        "mu": _positive("mu", mu),
        "gamma": _positive("gamma", gamma, allow_zero),
        "eta": _positive("eta", eta, allow_zero),
        "kappa": _positive("kappa", kappa, allow_zero),
        "zeta": None,
    }
    if n > 1:
        if zeta is None:
            raise SpecError("[aho].zeta: required for a plant with more than one degree of freedom")
        gains["zeta"] = _positive("zeta", zeta, allow_zero)
    return gains


def _modal_controller(n: int, gains: dict) -> tuple[ca.Function, ca.Function]:
    """(3.28) in modal coordinates: ``xdot = f_modal(x, z_modal)``, ``u_modal = h_modal(x, z_modal)``."""
    alpha = gains["amplitude"]
    x = ca.SX.sym("x", n + 3)
    zm = ca.SX.sym("z", n)
    x1, x2, y1, y2 = x[0], x[1], x[2], x[3]
    y3 = x[4:]
    sigma = gains["mu"] * (alpha**2 - x1**2 - x2**2)
    err = zm[0] - x1
    parts = [
        _ahoflow(x1, x2, y1, sigma, gains["gamma"], err),
        gains["eta"] * x2 * err,
        gains["kappa"] * (alpha**2 - zm[0] ** 2 - x2**2),
    ]
    if n > 1:
        parts.append(-gains["zeta"] * zm[1:] * x1)
    xdot = ca.vertcat(*parts)
    um = ca.vertcat(y2, y3) * y1 * x2
    f_modal = ca.Function("aho_controller_f_modal", [x, zm], [xdot], ["x", "z"], ["xdot"])
    h_modal = ca.Function("aho_controller_h_modal", [x, zm], [um], ["x", "z"], ["u"])
    return f_modal, h_modal
