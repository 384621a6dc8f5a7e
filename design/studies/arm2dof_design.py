"""Two RIO units on the nonlinear two-link arm: setup, designs, nonlinear orbit and Floquet verdict.

The pieces of ``cpgdesign study thesis_arm2dof`` (:mod:`cpgdesign.design.studies.arm2dof`):

:func:`load_setup`
    ``design/studies/thesis_arm2dof.toml``: arm (sec. 4.3), target (sec. 5.3.2), human
    (Table 5.4) -> :class:`ArmSetup` (every value the thesis does not give is stated there).
:func:`per_joint_units`
    The thesis's route (sec. 6.5): one 1-DOF RIO per joint, each designed by the toolkit's
    Theorem 2 procedure (:func:`cpgdesign.design.rio.design.design_rio`) for that joint alone on
    the linearization at the orbit's centre (``m = J_ii(theta_c)``, ``d = D_ii(theta_c)``,
    ``k = 0``, ``alpha, beta`` the diagonal of Table 5.4).
:func:`modal_units`
    Theorem 3's route: the modal RIO (2.26) on the linearization averaged along the target
    (``M = <J>``, ``D = <D>``, human stiffness ``-K_beta``): ``E`` from ``E' M E = I``,
    ``E' (-K_beta) E`` diagonal; each mode designed by the 1-DOF procedure with the diagonal of
    the modal damping and human gains.
:func:`loop_orbit`
    The full nonlinear closed loop (arm, human, two units): the forced orbits of the units on the
    target give ``u_d`` (a Fourier series in the human's feedforward), then the loop's periodic
    orbit by Newton shooting on the CVODES period map (:func:`newton_shooting`, and
    :func:`multiple_shooting` when the loop is too unstable for it; both in
    :mod:`cpgdesign.design.studies.arm2dof_shooting`, on :mod:`cpgdesign.design.analysis.shooting`) and its
    Floquet multipliers (the eigenvalues of the monodromy), classified by :func:`classify`.

Effort is the mean square of the human's joint force ``Bc f`` on the orbit (``effort_on``) and
of the feedforward alone without units (``effort_off``); ``reduction = 1 - on / off``.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.orbit import ode_system, periodic_orbit
from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.studies.arm2dof_model import (arm_matrices, circle_target, closed_loop_arm_function,
                                             inverse_kinematics, tip_position)
from cpgdesign.design.models.feedforward import fourier_series
from cpgdesign.design.models.rio import L_VECTOR, rio_function
from cpgdesign.design.studies.arm2dof_shooting import (ShootingOrbit, _sorted, cvodes_flow, multiple_shooting, newton_grid,
                                                   newton_shooting, simulate)

__all__ = ["ArmSetup", "Unit", "UnitSet", "LoopResult", "load_setup", "per_joint_units", "modal_units",
           "units_from_values", "forced_unit_orbits", "loop_orbit", "classify", "newton_shooting", "cvodes_flow",
           "simulate", "ShootingOrbit", "STEPS", "multiple_shooting", "newton_grid"]

#: RK4 steps per 10-s period of the orbit and monodromy (dt = 10 ms; the check at 2x is in the tests).
STEPS = 1000

#: Where the study's spec ships (package data).
SPEC_RESOURCE = ("cpgdesign.design.studies", "thesis_arm2dof.toml")


@dataclass
class ArmSetup:
    """The arm, target and human of the study (from the spec).

    Attributes
    ----------
    par : list of float
        :data:`cpgdesign.design.studies.arm2dof_model.ARM_PARAMS` with the chosen ``mu``.
    mu : float
        Tip damping of (4.8) (a column of Table 5.4).
    K_alpha, K_beta : ndarray (2, 2)
    centre : ndarray (2,)
        Circle centre in the workspace (m).
    radius, period : float
    theta_c : ndarray (2,)
        Inverse kinematics of the centre.
    target : casadi.Function
        :func:`cpgdesign.design.studies.arm2dof_model.circle_target`.
    delta_fraction, varpi : float
        The per-joint design's ``delta_i = delta_fraction D_ii(theta_c)`` and ``varpi``.
    search : dict
        ``delta_fraction`` and ``varpi`` grids of the coupled search, ``margin``.
    """

    par: list
    mu: float
    K_alpha: np.ndarray
    K_beta: np.ndarray
    centre: np.ndarray
    radius: float
    period: float
    theta_c: np.ndarray
    target: ca.Function
    delta_fraction: float
    varpi: float
    search: dict
    raw: dict = field(default_factory=dict, repr=False)

    @property
    def omega(self) -> float:
        """Target frequency ``2 pi / period``."""
        return 2 * np.pi / self.period

    def centre_linearization(self) -> tuple[np.ndarray, np.ndarray]:
        """``J(theta_c), D(theta_c)`` (the Coriolis term vanishes at rest; no stiffness)."""
        J, _, _, D = arm_matrices(self.theta_c, self.par)
        return np.array(ca.DM(J)), np.array(ca.DM(D))

    def target_samples(self, n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``t, theta_d(t), theta_d'(t)`` on ``n`` uniform points of one period (end excluded)."""
        t = np.arange(n) * self.period / n
        tf = self.target.map(n)
        th, dth, _ = tf(t)
        return t, np.array(th).T, np.array(dth).T

    def averaged_linearization(self, n: int = 400) -> tuple[np.ndarray, np.ndarray]:
        """``<J(theta_d)>, <D(theta_d)>`` averaged over one period of the target."""
        _, th, _ = self.target_samples(n)
        Js, Ds = [], []
        for x in th:
            J, _, _, D = arm_matrices(x, self.par)
            Js.append(np.array(ca.DM(J)))
            Ds.append(np.array(ca.DM(D)))
        return np.mean(Js, axis=0), np.mean(Ds, axis=0)

    def first_harmonic(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Amplitude and phase of ``z(t) ~ a sin(omega t + phase)`` per column of samples ``z``."""
        c = np.fft.rfft(z, axis=0)[1] * 2 / z.shape[0]
        # a sin(wt + ph) = a sin(ph) cos(wt) + a cos(ph) sin(wt): rfft[1] = a sin(ph) - i a cos(ph)
        return np.abs(c), np.angle(c) + np.pi / 2

    def tip(self, theta) -> np.ndarray:
        """End-tip position of joint angles ``theta`` (rows)."""
        th = np.atleast_2d(theta)
        return np.array([np.array(tip_position(x, self.par)).ravel() for x in th])


def _matrix(raw, where):
    try:
        a = np.array(raw, dtype=float)
    except (TypeError, ValueError):
        raise SpecError(f"{where}: must be a 2 x 2 matrix of numbers") from None
    if a.shape != (2, 2):
        raise SpecError(f"{where}: must be a 2 x 2 matrix")
    return a


def load_setup(path=None, mu: float | None = None) -> ArmSetup:
    """Read the study's spec (default: the shipped ``thesis_arm2dof.toml``) into an :class:`ArmSetup`.

    Parameters
    ----------
    path : path, optional
    mu : float, optional
        Column of Table 5.4 (default: the spec's ``[human].mu``).

    Returns
    -------
    ArmSetup

    Raises
    ------
    SpecError
        Missing keys, a ``mu`` not in the table, a centre outside the workspace.
    """
    if path is None:
        text = resources.files(SPEC_RESOURCE[0]).joinpath(SPEC_RESOURCE[1]).read_text(encoding="utf-8")
        src = SPEC_RESOURCE[1]
    else:
        text, src = Path(path).read_text(encoding="utf-8"), str(path)
    try:
        raw = tomllib.loads(text)
        arm, tgt, hum, rio = raw["arm"], raw["target"], raw["human"], raw["rio"]
        rho = float(arm["density"]) * (float(arm["tube_width"]) ** 2 - (float(arm["tube_width"])
                                                                         - 2 * float(arm["tube_wall"])) ** 2)
        l1, l2 = (float(v) for v in arm["half_length"])
        m1, m2 = rho * 2 * l1, rho * 2 * l2
        J1, J2 = m1 * (2 * l1) ** 2 / 12, m2 * (2 * l2) ** 2 / 12
        mu = float(hum["mu"] if mu is None else mu)
        table = {float(k): v for k, v in hum["table"].items()}
        if mu not in table:
            raise SpecError(f"--mu: {mu:g} is not a column of Table 5.4 (known: {', '.join(f'{k:g}' for k in table)})")
        KA, KB = _matrix(table[mu]["K_alpha"], f"{src}: [human.table.{mu:g}].K_alpha"), \
            _matrix(table[mu]["K_beta"], f"{src}: [human.table.{mu:g}].K_beta")
        centre = np.array(tgt["centre"], dtype=float)
        radius, period = float(tgt["radius"]), float(tgt["period"])
        search = dict(rio["search"])
        delta_fraction, varpi = float(rio["delta_fraction"]), float(rio["varpi"])
    except KeyError as e:
        raise SpecError(f"{src}: missing key {e.args[0]!r}") from None
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{src}: not TOML: {e}") from None
    par = [l1, l2, m1, m2, J1, J2, mu]
    reach = 2 * (l1 + l2)
    dist = np.hypot(*centre)
    if not (abs(2 * l1 - 2 * l2) + radius < dist < reach - radius):
        raise SpecError(f"{src}: [target].centre: the circle leaves the workspace {abs(2 * l1 - 2 * l2):g} < |x| < "
                        f"{reach:g} m")
    theta_c = np.array(ca.DM(inverse_kinematics(centre[0], centre[1], par))).ravel()
    target = circle_target(par, centre, radius, period)
    return ArmSetup(par=par, mu=mu, K_alpha=KA, K_beta=KB, centre=centre, radius=radius, period=period,
                    theta_c=theta_c, target=target, delta_fraction=delta_fraction, varpi=varpi, search=search,
                    raw=raw)


@dataclass
class Unit:
    """One RIO unit: ``g, h, mu, varpi`` and what it was designed for."""

    g: float
    h: float
    mu: float
    varpi: float
    delta: float
    design: dict = field(default_factory=dict)

    @property
    def params(self) -> list:
        """``(g, h, mu, varpi)`` (:data:`cpgdesign.design.models.rio.RIO_PARAMS`)."""
        return [self.g, self.h, self.mu, self.varpi]


@dataclass
class UnitSet:
    """Two units and their maps: ``z_m = S (theta - theta_c)``, ``u = T u_m``."""

    kind: str
    units: list
    S: np.ndarray
    T: np.ndarray
    E: np.ndarray | None = None
    M: np.ndarray | None = None

    def params(self, on=(True, True)) -> np.ndarray:
        """Parameter vector of the loop; a unit switched off has ``g = 0``."""
        p = []
        for u, o in zip(self.units, on):
            q = u.params
            p += [q[0] if o else 0.0] + q[1:]
        return np.array(p)


def _design_1dof(m, d, alpha, beta, a, omega, delta, varpi, steps, name):
    from cpgdesign.design.rio.design import DesignOptions, design_rio
    from cpgdesign.design.spec.parse import parse_spec

    spec = parse_spec({"name": name, "plant": {"m": float(m), "d": float(d), "k": 0.0},
                       "target": {"amplitude": float(a), "omega": float(omega)},
                       "human": {"alpha": float(alpha), "beta": float(beta)},
                       "rio": {"delta": float(delta), "varpi": float(varpi)}}, source=f"<{name}>")
    try:
        des = design_rio(spec, DesignOptions(steps=steps), limits=False)
    except SpecError as e:  # the joint's loop too fast for the RK4 steps: resolve it
        if "too fast" not in str(e):
            raise
        des = design_rio(spec, DesignOptions(steps=4 * steps), limits=False)
    return Unit(g=des.g, h=des.h, mu=des.mu, varpi=varpi, delta=delta,
                design={"m": float(m), "d": float(d), "alpha": float(alpha), "beta": float(beta), "a": float(a),
                        "delta": float(delta), "varpi": float(varpi), "g": des.g, "h": des.h, "mu": des.mu,
                        "floquet_max_1dof": float(des.floquet.floquet_max), "verified_1dof": bool(des.verified),
                        "failed_1dof": list(des.failed)})


def per_joint_units(setup: ArmSetup, delta=None, varpi=None, steps: int = 256) -> UnitSet:
    """The thesis's route: one unit per joint, designed for that joint alone at the centre.

    Parameters
    ----------
    setup : ArmSetup
    delta, varpi : sequence of 2, optional
        Per-joint ``delta_i, varpi_i`` (default ``delta_fraction D_ii(theta_c)`` and ``varpi``).
    steps : int
        RK4 steps per period of the 1-DOF design procedure.
    """
    J, D = setup.centre_linearization()
    _, th, _ = setup.target_samples()
    a, _ = setup.first_harmonic(th - setup.theta_c)
    delta = [setup.delta_fraction * D[i, i] for i in range(2)] if delta is None else list(delta)
    varpi = [setup.varpi] * 2 if varpi is None else list(varpi)
    units = [_design_1dof(J[i, i], D[i, i], setup.K_alpha[i, i], setup.K_beta[i, i], a[i], setup.omega,
                          delta[i], varpi[i], steps, f"joint{i + 1}") for i in range(2)]
    return UnitSet(kind="per_joint", units=units, S=np.eye(2), T=np.eye(2))


def modal_units(setup: ArmSetup, delta_fraction=None, varpi=None, steps: int = 256) -> UnitSet:
    """Theorem 3's modal RIO on the linearization averaged along the target (see the module notes)."""
    from scipy.linalg import eigh

    M, D = setup.averaged_linearization()
    Kh = -setup.K_beta
    w2, E = eigh(Kh, M)  # E' M E = I, E' Kh E = diag(w2)
    Dm = E.T @ (D) @ E
    Am, Bm = E.T @ setup.K_alpha @ E, E.T @ setup.K_beta @ E
    _, th, _ = setup.target_samples()
    zm = (E.T @ M @ (th - setup.theta_c).T).T
    a, _ = setup.first_harmonic(zm)
    frac = setup.delta_fraction if delta_fraction is None else delta_fraction
    varpi = setup.varpi if varpi is None else varpi
    units = [_design_1dof(1.0, Dm[i, i], Am[i, i], Bm[i, i], a[i], setup.omega, frac * Dm[i, i], varpi, steps,
                          f"mode{i + 1}") for i in range(2)]
    for i, u in enumerate(units):
        u.design["omega_n"] = float(np.sqrt(max(w2[i], 0.0)))
        u.design["offdiagonal_damping"] = float(Dm[0, 1] - Am[0, 1])
    return UnitSet(kind="modal", units=units, S=E.T @ M, T=M @ E, E=E, M=M)


def units_from_values(kind, values, S=None, T=None) -> UnitSet:
    """A :class:`UnitSet` from stored ``(g, h, mu, varpi, delta)`` values (tests, co-simulation)."""
    units = [Unit(*[float(x) for x in v]) for v in values]
    return UnitSet(kind=kind, units=units, S=np.eye(2) if S is None else np.asarray(S),
                   T=np.eye(2) if T is None else np.asarray(T))


def _zm_function(setup: ArmSetup, S) -> ca.Function:
    t = ca.SX.sym("t")
    th, _, _ = setup.target(t)
    return ca.Function("zm_target", [t], [ca.DM(S) @ (th - ca.DM(setup.theta_c))])


def forced_unit_orbits(setup: ArmSetup, us: UnitSet, steps: int = STEPS) -> list:
    """Periodic orbit of each unit driven by its target input ``z_m,i(t)`` (Newton shooting).

    Returns
    -------
    list of PeriodicOrbit
        One per unit, from a linear-response guess (:func:`cpgdesign.design.analysis.orbit.rio_linear_guess`
        at the first harmonic) or, failing that, from the state after 20 forced periods.
    """
    from cpgdesign.design.analysis.orbit import rio_linear_guess

    zf = _zm_function(setup, us.S)
    rio = rio_function()
    out = []
    _, th, _ = setup.target_samples()
    zs = (us.S @ (th - setup.theta_c).T).T
    amp, ph = setup.first_harmonic(zs)
    for i, u in enumerate(us.units):
        t = ca.SX.sym("t")
        xc = ca.SX.sym("xc", 4)
        pp = ca.SX.sym("p", 4)
        dx, _ = rio(xc, zf(t)[i], pp[0], pp[1], pp[2], pp[3])
        sys_i = ode_system(ca.Function(f"unit{i + 1}_forced", [t, xc, pp], [dx]))
        p = np.array(u.params)
        # guess: the linear response to a sin(wt) shifted by the phase of z_m,i
        g0 = rio_linear_guess(u.h, u.mu, u.varpi, amp[i], setup.omega)
        try:
            orb = periodic_orbit(sys_i, _phase_shift_guess(g0, ph[i], setup.omega), setup.period, p, steps=steps)
        except NumericalError:
            x = np.zeros(4)
            from cpgdesign.design.analysis.orbit import rk4_step_function, rk4_trajectory
            step = rk4_step_function(sys_i.f)
            for _ in range(20):
                x = rk4_trajectory(step, x, 0.0, setup.period, p, steps)[1][-1]
            orb = periodic_orbit(sys_i, x, setup.period, p, steps=steps)
        out.append(orb)
    return out


def _phase_shift_guess(x_lin: np.ndarray, phase: float, omega: float) -> np.ndarray:
    """Rotate a linear-response initial state for ``sin(wt)`` to one for ``sin(wt + phase)``."""
    # x_lin = (p, x = p') at t = 0 of the scalar (10) response to sin(wt); the response to sin(wt + ph) at
    # t = 0 is that response at t = ph / w: rotate (p, p'/w) by ph; the RIO's state is (p l, p' l).
    ps, xs = (float(v) for v in np.asarray(x_lin, dtype=float))
    c, s = np.cos(phase), np.sin(phase)
    p, v = c * ps + s * xs / omega, (-s * ps + c * xs / omega) * omega
    return np.array([p, -p, v, -v]) * np.r_[L_VECTOR, L_VECTOR] * np.r_[L_VECTOR, L_VECTOR]


def _u_d(orbits: list, us: UnitSet, omega: float):
    """The units' output on the target, ``u_d(t) = T (g_i l' psi(p'_i))``, as a Fourier series."""
    series = []
    for orb, u in zip(orbits, us.units):
        x = orb.x[:-1]
        um = u.g * (np.tanh(x[:, 2:4]) @ L_VECTOR)
        series.append(fourier_series(um, omega, rel_tol=1e-7, max_harmonic=40))
    T = us.T

    def u_d(t):
        um = [f(t) for f in series]
        return [T[0, 0] * um[0] + T[0, 1] * um[1], T[1, 0] * um[0] + T[1, 1] * um[1]]

    return u_d


@dataclass
class LoopResult:
    """The nonlinear closed loop's orbit and its multipliers for one :class:`UnitSet` and switch state."""

    kind: str
    on: tuple
    orbit: object
    floquet: object
    multipliers: np.ndarray
    floquet_max: float
    all_multipliers: np.ndarray
    verdict: dict
    effort_on: float
    effort_off: float
    tracking_rms: float
    residual: float
    ode: ca.Function
    signals: ca.Function
    params: np.ndarray
    unit_orbits: list = field(default_factory=list, repr=False)

    @property
    def reduction(self) -> float:
        """``1 - effort_on / effort_off``."""
        return 1.0 - self.effort_on / self.effort_off

    def record(self) -> dict:
        """JSON-ready summary."""
        return {"on": list(self.on), "floquet_max": self.floquet_max,
                "multipliers": [[float(z.real), float(z.imag)] for z in self.multipliers],
                "off_unit_multipliers_excluded": not all(self.on),
                "unstable_multiplier": self.verdict, "effort_on": self.effort_on, "effort_off": self.effort_off,
                "effort_reduction": self.reduction, "tracking_rms_m": self.tracking_rms,
                "orbit_residual": self.residual}


def classify(multipliers, period: float) -> dict:
    """The largest multiplier's kind: real through +1, complex pair (torus), or through -1 (period doubling).

    Returns
    -------
    dict
        ``value`` ([re, im]), ``modulus``, ``kind`` ("real_positive", "real_negative" or
        "complex_pair"), ``frequency_hz``: the frequency the perturbation oscillates with
        relative to the orbit (``arg / (2 pi T)``; ``1 / (2T)`` for period doubling, 0 for real
        positive), ``growth_per_period`` (the modulus) and ``time_constant_s``
        (``T / ln|lambda|``: e-folding time, negative when decaying).
    """
    z = np.asarray(multipliers)
    lam = z[np.argmax(np.abs(z))]
    arg = abs(np.angle(lam))
    if abs(lam.imag) > 1e-9 * max(1.0, abs(lam)):
        kind = "complex_pair"
    else:
        kind = "real_positive" if lam.real > 0 else "real_negative"
    mod = float(abs(lam))
    return {"value": [float(lam.real), float(lam.imag)], "modulus": mod, "kind": kind,
            "frequency_hz": float(arg / (2 * np.pi * period)),
            "time_constant_s": float(period / np.log(mod)) if mod != 1 else float("inf")}


def _effort(signals, orbit, params):
    t = orbit.t[:-1]
    n = t.size
    u, v, thd = signals.map(n)(t, orbit.x[:-1].T, np.tile(params[:, None], (1, n)))
    v = np.array(v)
    return float(np.mean(np.sum(v * v, axis=0))), np.array(thd).T


def loop_orbit(setup: ArmSetup, us: UnitSet, on=(True, True), steps: int = STEPS, unit_orbits=None,
               tol: float = 1e-10) -> LoopResult:
    """The nonlinear closed loop's periodic orbit (Newton shooting) and its Floquet multipliers.

    Parameters
    ----------
    setup : ArmSetup
    us : UnitSet
    on : (bool, bool)
        Which units are switched on (an off unit has ``g = 0``; the human's feedforward then has
        no ``u_d`` of it: the human compensates only the units that push).
    steps : int
        Samples per period of the orbit (and RK4 steps of the units' forced orbits).
    unit_orbits : list, optional
        Precomputed :func:`forced_unit_orbits`.
    tol : float
        CVODES tolerance of the shooting.

    Returns
    -------
    LoopResult
        ``multipliers`` and ``floquet_max`` of the arm and the units that are on: an off unit
        (``g = 0``) does not act on the arm, the monodromy is block triangular and its own
        block (the RIO's internal dynamics, which nobody feels) is left out;
        ``all_multipliers`` has all 12.
    """
    unit_orbits = forced_unit_orbits(setup, us, steps) if unit_orbits is None else unit_orbits
    uon = UnitSet(us.kind, [u if o else Unit(0.0, u.h, u.mu, u.varpi, u.delta) for u, o in zip(us.units, on)],
                  us.S, us.T, us.E, us.M)
    u_d = _u_d(unit_orbits, uon, setup.omega)
    ode, signals = closed_loop_arm_function(setup.par, setup.K_alpha, setup.K_beta, setup.target, u_d, us.S, us.T,
                                            setup.theta_c)
    p = us.params(on)
    th0, dth0, _ = (np.array(a).ravel() for a in setup.target(0.0))
    x0 = np.concatenate([th0, dth0] + [o.x[0] for o in unit_orbits])
    try:
        orb = newton_shooting(ode, x0, setup.period, p, samples=steps, tol=tol)
    except NumericalError:  # strongly unstable: the one-period map is too sensitive for single shooting
        orb = multiple_shooting(ode, x0, setup.period, p, samples=steps, tol=tol,
                                guess=lambda t: _on_target(setup, unit_orbits, t))
    fl = orb
    eff_on, thd = _effort(signals, orb, p)
    eff_off = _effort_off(setup, orb.t[:-1])
    tip = setup.tip(orb.x[:-1, :2])
    tip_d = setup.tip(thd)
    rms = float(np.sqrt(np.mean(np.sum((tip - tip_d) ** 2, axis=1))))
    active = np.r_[0:4, *[np.arange(4 + 4 * i, 8 + 4 * i) for i in range(2) if on[i]]]
    mult = _sorted(np.linalg.eigvals(orb.monodromy[np.ix_(active, active)]))
    return LoopResult(kind=us.kind, on=tuple(on), orbit=orb, floquet=fl, multipliers=mult,
                      floquet_max=float(np.abs(mult).max()), all_multipliers=orb.multipliers, verdict=classify(fl.multipliers, setup.period),
                      effort_on=eff_on, effort_off=eff_off, tracking_rms=rms, residual=float(orb.residual),
                      ode=ode, signals=signals, params=p, unit_orbits=unit_orbits)


def _on_target(setup: ArmSetup, unit_orbits, t: float) -> np.ndarray:
    """The loop's state on the target at time ``t``: ``theta_d, theta_d'`` and the units' forced orbits."""
    th, dth, _ = (np.array(a).ravel() for a in setup.target(t))
    xc = [np.array([np.interp(t, o.t, o.x[:, j], period=o.period) for j in range(4)]) for o in unit_orbits]
    return np.concatenate([th, dth] + xc)


def _effort_off(setup: ArmSetup, t) -> float:
    """Mean square of the feedforward joint force along the target with no units."""
    tt = ca.SX.sym("t")
    th, dth, ddth = setup.target(tt)
    J, Dc, _, D = arm_matrices(th, setup.par)
    ff = ca.Function("ff", [tt], [J @ ddth + Dc @ (dth * dth) + D @ dth])
    v = np.array(ff.map(len(t))(t))
    return float(np.mean(np.sum(v * v, axis=0)))
