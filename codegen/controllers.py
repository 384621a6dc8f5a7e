"""From a ``design.json`` document to the continuous-time controller it describes.

``design.json`` can be edited by hand, so nothing in it is trusted: every key codegen
reads is checked here (type, finiteness, sign, shape) and a bad one is a
:class:`~cpgdesign.design.errors.SpecError` naming the file and the key.  The controller
itself is never retyped: its vector field and output map are the design layer's named
CasADi Functions evaluated at the design's numeric parameters,

* ``controller = "rio"``, 1 DOF: :func:`cpgdesign.design.models.rio.rio_function`
  (RIO (7)-(8)), state ``(p1, p2, p1dot, p2dot)``;
* ``controller = "rio"`` with ``n`` and per-mode parameter arrays (the n-DOF RIO of
  :mod:`cpgdesign.design.rio.modal.procedure`): :func:`cpgdesign.design.rio.modal.procedure.rio_multi_function`
  with ``E`` and ``M`` of the design (2.26);
* ``controller = "aho"``, ``mode = "entrainment"``:
  :func:`cpgdesign.design.models.aho.entrainment_controller`, (3.21) for one DOF and (3.28) with
  the modal transform ``t_in``, ``t_out`` of the design for ``n`` DOF.

The AHO oscillator mode (3.17) outputs a position estimate, not a force, and is refused.

Initial states (what ``<name>_init`` sets)
------------------------------------------
Both controllers start so that their first output is zero force, because the robot
is held by a person when the controller starts:

* RIO: ``xc = 0``, the RIO at rest.  The output ``u = g l' Psi(pdot)`` is 0, the
  human's motion ``z`` enters through ``h l z`` and excites the anti-phase mode the
  design entrains.
* AHO: ``x1 = 0, x2 = alpha`` (the oscillator on its amplitude circle at phase 0),
  ``y1 = omega`` (the design's natural frequency, ``modal.omega``), ``y2 = y3 = 0`` (no
  damping estimate yet).  The output ``u = t_out (y2, y3) y1 x2`` is 0 and grows as
  ``y2`` adapts.  (The all-zero state is not usable: with ``x2 = y1 = 0`` the oscillator
  never starts.)

Default output limit
--------------------
* RIO: :data:`RIO_U_MAX_FACTOR` (4) x the largest force on the design orbit
  (:class:`DesignOrbit`), capped at the largest force the RIO can produce,
  ``|u_j| <= 2 sum_i |(M E)_ji| |g_i|`` (``2 |g|`` for one DOF; ``|l' Psi| <= 2`` since
  ``|tanh| <= 1``).  At that cap the saturation could only flag a fault; below it
  ``SATURATED`` means the force left the design's range.  Why 4 and not the AHO's 2: the
  RIO's closed-loop transients go well above the orbit's force (measured with the
  verification scenarios: the perturbed start of ``nominal`` on ``physical_load`` 2.95 x,
  the free response of ``paper_fig2`` 3.6 x, the running policy of ``physical_load``
  before switch-on 2.4 x), and a nominal scenario must not saturate.  Give ``u_max`` for
  an actuator limit.
* AHO: twice the largest force on the entrainment orbits the controller meets (the
  AHO's force has no structural bound).  On the natural oscillation of the targeted mode
  of a plant ``(M, D, K)``, ``z_modal = alpha sin(omega t)``, the controller's estimates
  are ``(y1, y2, y3) = (omega, d, delta)`` and its force peaks at
  ``alpha omega max_j |t_out (d, delta)|_j`` (for one DOF ``m z'' + d z' + k z = u``:
  ``u = d z'``, peak ``alpha omega_n d``).  The default is ``2 x`` the largest of these
  peaks over the design orbit (``modal``), the echoed ``plant`` and every
  ``plant_schedule`` entry, each entry's ``(omega, d, delta)`` computed from its
  ``(M, D, K)`` through the design's ``t_in``, ``t_out`` by
  :func:`cpgdesign.design.models.aho.entrainment_target` (the computation the design layer
  does for the plant).  A schedule entry whose ``(M, K)`` no longer has the targeted mode
  (no exact natural oscillation) does not enter and is named in the header comment.
  A design.json without ``plant``/``plant_schedule`` (older files) gives the design-orbit
  value alone, as before.

The design orbit (what the envelope is derived from)
----------------------------------------------------
:class:`DesignOrbit` summarises the motion the controller is designed for, from the
design document alone, for the input and state envelope of
:mod:`cpgdesign.codegen.discrete` (the margins are applied there):

* RIO, 1 DOF: the periodic solution ``x_d`` of (10) on the target
  ``z_d = a sin(omega t)`` (:func:`cpgdesign.design.analysis.orbit.rio_orbit`, the orbit
  the design's Floquet certificate is taken on): ``|z| <= a``, ``|z'| <= a omega``, the
  state ``(p, -p, pdot, -pdot)`` and the force ``2 g psi(pdot)`` along it;
* RIO, n DOF: one such orbit per mode on its modal target (``modal_target``), the
  physical amplitudes ``|E (a_m e^{j phase})|``, the force ``M E u_m`` with the modes'
  phases; a mode the target does not excite (its orbit is ``x_d = 0``) is bounded by the
  orbit of its RIO on the largest modal amplitude;
* AHO: the natural oscillation of the targeted mode, ``z_modal = alpha sin(omega t)``,
  for the design (``modal``), the echoed ``plant`` and each ``plant_schedule`` entry
  (the plants the controller meets; entries without the mode do not count): ``z``
  along ``alpha t_in^-1 e_1``, the oscillator ``|x1|, |x2| <= alpha``, the estimates
  ``y1 = omega``, ``(y2, y3) = (d, delta)`` of each plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from cpgdesign.design.models.controller import RIO_U_MAX_FACTOR, rio_u_max
from cpgdesign.design.errors import SpecError
from cpgdesign.design.spec.parse import name_problem

__all__ = ["stated", "STATED_DIGITS", "ContinuousController", "DesignOrbit", "continuous_controller", "check_name", "U_MAX_FACTOR",
           "RIO_U_MAX_FACTOR"]

#: Significant digits of the constants codegen computes (orbit peaks, rates, bounds): emitted at this
#: stated precision, so last-bit differences of BLAS or the CPU between machines cannot change the
#: generated bytes (the golden test compares them exactly).  Every such constant has a margin of
#: several times itself: 6 digits change none of them meaningfully.
STATED_DIGITS = 6


def stated(value: float, digits: int = STATED_DIGITS) -> float:
    """``value`` rounded to :data:`STATED_DIGITS` significant digits (correctly rounded, ``%.6g``)."""
    value = float(value)
    return float(f"{value:.{digits}g}") if math.isfinite(value) else value


#: Default AHO output limit as a multiple of the largest force on the design orbit.
U_MAX_FACTOR = 2.0

# RIO_U_MAX_FACTOR (from cpgdesign.design.models.controller): the default RIO output limit as a multiple of the
# largest force on the design orbit (capped at the RIO's own bound; module notes); the RIO choice checks its
# candidates against the same limit.


@dataclass(frozen=True)
class DesignOrbit:
    """The motion a controller is designed for (module notes), from which the envelope is derived.

    Attributes
    ----------
    amplitude : ndarray (nz,)
        Largest ``|z_i|`` on the design orbit(s).
    speed : ndarray (nz,)
        Largest ``|z_i'|`` on the design orbit(s).
    omega : float
        The design's frequency (rad/s): the target's (RIO) or the targeted mode's (AHO).
    omega_max : float
        The fastest frequency among the orbits (rad/s; the AHO's plant schedule can be faster).
    x_peak : ndarray (nx,)
        Largest ``|x_j|`` of each controller state on the orbit(s).
    x_groups : tuple of int
        Per state, the group of states in the same units (RIO: positions ``p``, rates
        ``pdot``; AHO: oscillator, frequency, damping estimates): the envelope's floor
        is taken within a group.
    u_peak : float
        Largest ``|u_j|`` on the orbit(s).
    source : str
        One line naming the orbit(s), for the header comment.
    """

    amplitude: np.ndarray
    speed: np.ndarray
    omega: float
    omega_max: float
    x_peak: np.ndarray
    x_groups: tuple
    u_peak: float
    source: str


@dataclass(frozen=True)
class ContinuousController:
    """A design's continuous-time controller ``x' = f(x, z)``, ``u = h(x, z)``.

    Attributes
    ----------
    name : str
        The design's name (checked C prefix).
    controller : str
        ``"rio"`` or ``"aho"``.
    f, h : casadi.Function
        ``<controller>_f(x, z) -> xdot`` and ``<controller>_h(x, z) -> u`` (SX, numeric
        parameters of the design).
    x0 : ndarray (nx,)
        Initial state (module notes).
    state_names : tuple of str
    probes : tuple of (ndarray, ndarray)
        ``(x, z)`` pairs the controller operates at, where
        :func:`cpgdesign.codegen.discrete.fastest_rate` evaluates the Jacobian.
    u_max : float
        Default output limit (module notes).
    description : dict
        Parameters and notes written into the generated files' comments.
    orbit : DesignOrbit or None
        The design orbit the envelope is derived from (module notes).
    rio_units : tuple of (varpi, mu, h, row) or None
        RIO kinds: per unit its parameters and the row mapping ``z`` to its input (1-DOF ``[1]``,
        modal: row ``i`` of ``E' M``); the proven state bound of the envelope is computed from it
        (:mod:`cpgdesign.codegen.state_bound`).  None for the AHO.
    forced_floquet_max : float or None
        RIO: the largest forced multiplier of ``x_d`` in (10) alone (design.json; per mode the largest).
    """

    name: str
    controller: str
    f: ca.Function
    h: ca.Function
    x0: np.ndarray
    state_names: tuple
    probes: tuple
    u_max: float
    description: dict = field(default_factory=dict)
    orbit: DesignOrbit | None = None
    rio_units: tuple | None = None
    forced_floquet_max: float | None = None

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.f.size1_in(0)

    @property
    def nz(self) -> int:
        """Number of measured positions (= number of forces)."""
        return self.f.size1_in(1)


# ----------------------------------------------------------------------------- checks
def _fail(label: str, key: str, msg: str) -> SpecError:
    return SpecError(f"{label}: {key}: {msg}")


def _finite(label: str, key: str, v, positive: bool = False):
    """The document's schema checked types and shapes; codegen re-checks what it relies on."""
    a = np.asarray(v, dtype=float)
    if not np.all(np.isfinite(a)):
        raise _fail(label, key, "must be finite" if a.ndim == 0 else "entries must be finite")
    if positive and np.any(a <= 0):
        raise _fail(label, key, f"must be > 0 (got {float(a) if a.ndim == 0 else a.tolist()!r})"
                    if a.ndim == 0 else "entries must be > 0")
    return float(a) if a.ndim == 0 else a


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 40 else text[:37] + "..."


def check_name(name, label: str = "design.json") -> str:
    """Check a design name against :data:`cpgdesign.design.spec.parse.NAME_PATTERN`.

    The name becomes the prefix of every C identifier, so it is checked again here
    (``design.json`` can be edited by hand).

    Raises
    ------
    SpecError
    """
    problem = name_problem(name)
    if problem is not None:
        raise SpecError(f"{label}: name: {problem}")
    return name


# ----------------------------------------------------------------------------- RIO
def _rio(doc, label: str, name: str) -> ContinuousController:
    from cpgdesign.design.models.controller import rio_design_controller

    par = doc.params
    g, h, mu = (_finite(label, f"params.{k}", getattr(par, k)) for k in ("g", "h", "mu"))
    varpi = _finite(label, "params.varpi", par.varpi, positive=True)
    ctrl = rio_design_controller(g, h, mu, varpi)
    f, hf = ctrl.f, ctrl.h
    probes = _rio_probes(1)
    if doc.target is None:
        raise _fail(label, "target", "missing (the envelope is derived from the target's orbit)")
    a = _finite(label, "target.amplitude", doc.target.amplitude, positive=True)
    omega = _finite(label, "target.omega", doc.target.omega, positive=True)
    _, p_d, x_d = _rio_mode_orbit(h, mu, varpi, a, omega)
    u_peak = 2.0 * abs(g) * float(np.max(np.abs(_psi(x_d))))
    bound = 2.0 * abs(g)
    u_max, u_text = _rio_u_max(u_peak, bound, "2 |g| psi(max |x_d|)", "2 |g|")
    pk, xk = float(np.max(np.abs(p_d))), float(np.max(np.abs(x_d)))
    orbit = DesignOrbit(amplitude=np.array([a]), speed=np.array([a * omega]), omega=omega, omega_max=omega,
                        x_peak=np.array([pk, pk, xk, xk]), x_groups=(0, 0, 1, 1), u_peak=u_peak,
                        source=f"x_d of (10) on the target z_d = a sin(omega t), a = {a!r}, omega = {omega!r}")
    return ContinuousController(
        name=name, controller="rio", f=f, h=hf, x0=ctrl.x0, state_names=ctrl.state_names,
        probes=probes, u_max=u_max,
        description={
            "model": "RIO (7)-(8): pddot = 2 varpi (L Psi(pdot) + h l z - pdot) - varpi^2 p, u = g l' Psi(pdot)",
            "params": {"g": g, "h": h, "mu": mu, "varpi": varpi},
            "init": "x = 0: the RIO at rest, first output u = 0",
            "u_max": u_text,
        },
        orbit=orbit, rio_units=((varpi, mu, h, np.array([1.0])),),
        forced_floquet_max=_forced(doc),
    )


def _forced(doc) -> float | None:
    """The design's largest forced multiplier of ``x_d`` (None when the document has none)."""
    v = getattr(doc, "forced_floquet_max", None)
    if v is None:
        return None
    vals = [float(x) for x in np.atleast_1d(np.asarray(v, dtype=object)) if x is not None and np.isfinite(float(x))]
    return max(vals) if vals else None


def _psi(x: np.ndarray) -> np.ndarray:
    """The RIO sigmoid of the design layer (:func:`cpgdesign.design.analysis.orbit.psi_function`) on samples."""
    from cpgdesign.design.analysis.orbit import psi_function

    x = np.asarray(x, dtype=float).ravel()
    return np.asarray(psi_function().map(x.size)(x[None, :]), dtype=float).ravel()


def _rio_mode_orbit(h: float, mu: float, varpi: float, a: float, omega: float):
    """``(t, p, pdot)`` of the periodic solution ``x_d`` of (10) on ``z = a sin(omega t)`` (one period, open)."""
    from cpgdesign.design.analysis.orbit import rio_orbit

    orb = rio_orbit(float(h), float(mu), float(varpi), float(a), float(omega))
    t, x = np.asarray(orb.t, dtype=float), np.asarray(orb.x, dtype=float)
    if t.size > 1 and np.isclose(t[-1] - t[0], 2 * np.pi / omega):  # the closing sample repeats the first
        t, x = t[:-1], x[:-1]
    return t - t[0], x[:, 0], x[:, 1]


def _rio_u_max(u_peak: float, bound: float, peak_text: str, bound_text: str) -> tuple[float, str]:
    """The RIO's default limit (module notes) and the header's sentence about it."""
    capped = RIO_U_MAX_FACTOR * u_peak >= bound
    u_max = stated(rio_u_max(u_peak, bound))
    text = (f"{RIO_U_MAX_FACTOR:g} x the largest force on the design orbit, {peak_text} = {u_peak:.6g}, "
            f"capped at {bound_text} = {bound:.6g} (the largest force the RIO can produce)")
    text += ": the cap applies" if capped else ""
    return u_max, text


def _rio_probes(n: int) -> tuple:
    """States where the RIO Jacobian is probed: ``psi'`` from 1 (``pdot = 0``) to ~0."""
    probes = []
    for s in (0.0, 0.5, 1.0, 2.0, 5.0):
        for sign in (1.0, -1.0):
            pd = np.tile([s, sign * s], n)
            x = np.zeros(4 * n)
            for i in range(n):
                x[4 * i + 2 : 4 * i + 4] = pd[2 * i : 2 * i + 2]
            probes.append((x, np.zeros(n)))
    return tuple(probes)


def _rio_multi(doc, label: str, name: str) -> ContinuousController:
    from cpgdesign.design.models.controller import rio_modal_design_controller

    n = doc.n
    par = doc.params
    g, h, mu = (_finite(label, f"params.{k}", getattr(par, k)) for k in ("g", "h", "mu"))
    varpi = _finite(label, "params.varpi", par.varpi, positive=True)
    E = _finite(label, "E", doc.E)
    M = _finite(label, "M", doc.M)
    ctrl = rio_modal_design_controller(n, g, h, mu, varpi, E, M)
    f, hf, names = ctrl.f, ctrl.h, ctrl.state_names
    bound = float(np.max(2.0 * np.abs(M @ E) @ np.abs(g)))
    orbit = _rio_multi_orbit(doc, label, n, g, h, mu, varpi, E, M)
    u_max, u_text = _rio_u_max(orbit.u_peak, bound, "max_j |(M E u_m)_j|", "2 max_j sum_i |(M E)_ji| |g_i|")
    return ContinuousController(
        name=name, controller="rio_modal", f=f, h=hf, x0=ctrl.x0, state_names=names,
        probes=_rio_probes(n), u_max=u_max,
        description={
            "model": f"{n}-DOF RIO (2.26): z_m = E' M z, one RIO (7)-(8) per mode, u = M E u_m",
            "params": {"g": g.tolist(), "h": h.tolist(), "mu": mu.tolist(), "varpi": varpi.tolist()},
            "init": "x = 0: every RIO at rest, first output u = 0",
            "u_max": u_text,
        },
        orbit=orbit, rio_units=tuple((varpi[i], mu[i], h[i], (E.T @ M)[i]) for i in range(n)),
        forced_floquet_max=_forced(doc),
    )


def _rio_multi_orbit(doc, label: str, n: int, g, h, mu, varpi, E, M) -> DesignOrbit:
    """The n-DOF RIO's design orbit: one orbit of (10) per mode on its modal target (module notes)."""
    tgt = doc.modal_target
    omega = _finite(label, "omega_d", doc.omega_d, positive=True)
    amp = np.abs(np.atleast_1d(_finite(label, "modal_target.amplitude", tgt.amplitude)))
    ph = np.atleast_1d(_finite(label, "modal_target.phase", tgt.phase))
    excited = np.asarray(tgt.excited, dtype=bool) & (amp > 0)
    if not excited.any():
        raise _fail(label, "modal_target.excited", "no mode is excited: the design has no orbit to derive "
                                                   "the envelope from")
    period = 2 * np.pi / omega
    grid = np.linspace(0.0, period, 1024, endpoint=False)
    x_peak = np.zeros(4 * n)
    u_m = np.zeros((grid.size, n))
    for i in range(n):
        a_i = float(amp[i]) if excited[i] else float(amp[excited].max())  # unexcited: bounded as if excited
        t, p_d, x_d = _rio_mode_orbit(h[i], mu[i], varpi[i], a_i, omega)
        pk, xk = float(np.max(np.abs(p_d))), float(np.max(np.abs(x_d)))
        x_peak[4 * i:4 * i + 4] = (pk, pk, xk, xk)
        if excited[i]:  # mode i's target is a_i sin(omega t + ph_i): its orbit shifted by ph_i / omega
            u_m[:, i] = 2.0 * g[i] * _psi(np.interp(grid + ph[i] / omega, t, x_d, period=period))
    u = u_m @ (M @ E).T
    a_phys = np.abs(E @ np.where(excited, amp * np.exp(1j * ph), 0.0))
    return DesignOrbit(amplitude=a_phys, speed=a_phys * omega, omega=omega, omega_max=omega, x_peak=x_peak,
                       x_groups=tuple(j % 4 // 2 for j in range(4 * n)), u_peak=float(np.abs(u).max()),
                       source=f"x_d of (10) per mode on its modal target (modal_target), omega_d = {omega!r}")


# ----------------------------------------------------------------------------- AHO
def _aho(doc, label: str, name: str) -> ContinuousController:
    from cpgdesign.design.models.controller import aho_design_controller

    if doc.mode != "entrainment":
        raise _fail(label, "mode", f"codegen supports the entrainment controller only (got {_short(doc.mode)}; "
                                   "the oscillator (3.17) has no force output)")
    n = doc.n
    par = doc.params
    g = {}
    for k in ("amplitude", "mu", "gamma", "eta", "kappa"):
        if getattr(par, k) is None:
            raise _fail(label, f"params.{k}", "missing")
        g[k] = _finite(label, f"params.{k}", getattr(par, k), positive=True)
    if n > 1 and par.zeta is None:
        raise _fail(label, "params.zeta", "missing (needed for n > 1)")
    g["zeta"] = _finite(label, "params.zeta", par.zeta, positive=True) if n > 1 else None
    modal = doc.modal
    t_in = _finite(label, "modal.t_in", modal.t_in)
    t_out = _finite(label, "modal.t_out", modal.t_out)
    if abs(np.linalg.det(t_in)) < 1e-12 * max(1.0, np.abs(t_in).max()) ** n:
        raise _fail(label, "modal.t_in", "must be invertible")
    omega = _finite(label, "modal.omega", modal.omega, positive=True)
    dm = _finite(label, "modal.d", modal.d)
    delta = np.atleast_1d(_finite(label, "modal.delta", modal.delta)) if n > 1 else np.zeros(0)
    # Only t_in and t_out enter the controller (entrainment_controller reads nothing else
    # of the transform); the other fields are what design.json records of the mode.
    c = aho_design_controller(n, g["amplitude"], g["mu"], g["gamma"], g["eta"], g["kappa"], g["zeta"], omega, dm,
                              delta, t_in, t_out)
    alpha = g["amplitude"]
    x0 = c.x0
    est = np.concatenate([[dm], delta])
    peak = float(np.max(np.abs(t_out @ est))) * alpha * omega
    if not peak > 0:
        raise _fail(label, "modal.d", "the design orbit has no force (d and delta all zero): no default u_max")
    u_max_text = f"{U_MAX_FACTOR:g} x the largest force on the design orbit, alpha omega max |t_out (d, delta)|"
    plants = _aho_plants(doc, label)
    orbits = [(omega, est)]  # (omega, (d, delta)) of each natural oscillation the controller meets
    if plants:
        peaks, skipped = [peak], []
        for key, M, D, K in plants:
            o = _aho_orbit(label, key, t_in, t_out, M, D, K)
            if o is None:
                skipped.append(key)
            else:
                orbits.append(o)
                peaks.append(float(np.max(np.abs(t_out @ o[1]))) * alpha * o[0])
        peak = max(peaks)
        u_max_text = (f"{U_MAX_FACTOR:g} x the largest orbit force alpha omega max |t_out (d, delta)| over the "
                      "design orbit, the plant and each plant_schedule entry (omega, d, delta from its M, D, K)")
        if skipped:
            u_max_text += "; without that mode (not counted): " + ", ".join(skipped)
    t_in_inv = np.linalg.inv(t_in)
    w_all = np.array([o[0] for o in orbits])
    e_all = np.abs(np.array([o[1] for o in orbits]))
    shape = alpha * np.abs(t_in_inv[:, 0])  # z = t_in^-1 (alpha sin(omega t), 0, ..)
    orbit = DesignOrbit(
        amplitude=shape, speed=shape * float(w_all.max()), omega=omega, omega_max=float(w_all.max()),
        x_peak=np.concatenate([[alpha, alpha, w_all.max()], e_all.max(axis=0)]),
        x_groups=(0, 0, 1) + (2,) * n, u_peak=peak,
        source=("the natural oscillation of the targeted mode, amplitude alpha = "
                f"{alpha!r}, of the design (modal)" + (", the plant and each plant_schedule entry" if plants else "")))
    probes = [(x0, np.zeros(n))]
    for th in np.linspace(0.0, 2 * np.pi, 16, endpoint=False):
        x = np.concatenate([[alpha * np.sin(th), alpha * np.cos(th), omega], est])
        zm = np.zeros(n)
        zm[0] = alpha * np.sin(th)
        probes.append((x, t_in_inv @ zm))
    return ContinuousController(
        name=name, controller="aho", f=c.f, h=c.h, x0=x0, state_names=c.state_names,
        probes=tuple(probes), u_max=stated(U_MAX_FACTOR * peak),
        description={
            "model": ("AHO natural entrainment (3.21)" if n == 1 else
                      f"AHO natural entrainment (3.28), {n} DOF, z_modal = t_in z, u = t_out u_modal"),
            "params": {k: v for k, v in g.items() if v is not None},
            "init": ("x1 = 0, x2 = alpha, y1 = omega (modal.omega), y2 = y3 = 0: first output y2(dt) y1 x2, "
                     "about 0 (u is computed from the state at the end of the sample)"),
            "u_max": u_max_text,
        },
        orbit=orbit,
    )


def _aho_plants(doc, label: str) -> list:
    """``(key, M, D, K)`` of the echoed ``plant`` and each ``plant_schedule`` entry (finite; shapes
    checked by the document).  Empty when design.json has neither key (older files)."""
    out = []
    if doc.plant is not None:
        out.append(("plant", *(_finite(label, f"plant.{k}", getattr(doc.plant, k)) for k in ("M", "D", "K"))))
    for i, e in enumerate(doc.plant_schedule or []):
        key = f"plant_schedule[{i}]"
        _finite(label, key + ".t", e.t)
        out.append((key, *(_finite(label, f"{key}.{k}", getattr(e, k)) for k in ("M", "D", "K"))))
    return out


def _aho_orbit(label: str, key: str, t_in, t_out, M, D, K) -> tuple | None:
    """``(omega, (d, delta))`` of the targeted mode's natural oscillation of ``(M, D, K)`` (the force
    there peaks at ``alpha omega max |t_out (d, delta)|``), or None when that mode is not a mode
    of this plant."""
    from types import SimpleNamespace

    from cpgdesign.design.models.aho import entrainment_target

    if abs(np.linalg.det(M)) < 1e-12 * max(1.0, np.abs(M).max()) ** M.shape[0]:
        raise _fail(label, key + ".M", "must be invertible")
    tgt = entrainment_target(SimpleNamespace(t_in=t_in, t_out=t_out), M, D, K)
    if tgt is None:
        return None
    return float(tgt.omega), np.asarray(tgt.estimates[1:], dtype=float)


# ----------------------------------------------------------------------------- entry
def continuous_controller(doc, label: str | None = None) -> ContinuousController:
    """The continuous-time controller of a design.json document.

    Parameters
    ----------
    doc : DesignDocument or dict
        The design (:func:`cpgdesign.design.documents.load_design`); a dict is parsed
        through :func:`cpgdesign.design.documents.parse_design` first.
    label : str, optional
        File name used in error messages (default: the file the document was read from).

    Returns
    -------
    ContinuousController

    Raises
    ------
    SpecError
        A missing or bad key, an unknown controller, a bad name.
    """
    from cpgdesign.design.documents import (AHODesignDocument, RIODesignDocument, RIOModalDesignDocument,
                                            parse_design)

    if isinstance(doc, dict):
        doc = parse_design(doc, label or "design.json")
    label = label or (str(doc.source_path) if doc.source_path is not None else "design.json")
    name = check_name(doc.name, label)
    if isinstance(doc, RIODesignDocument):
        return _rio(doc, label, name)
    if isinstance(doc, RIOModalDesignDocument):
        return _rio_multi(doc, label, name)
    if isinstance(doc, AHODesignDocument):
        return _aho(doc, label, name)
    raise SpecError(f"{label}: controller: unknown kind {type(doc).__name__}")
