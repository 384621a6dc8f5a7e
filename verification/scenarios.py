"""The verification scenarios: the seeds' simulations and experiments as :class:`~.cosim.Scenario` objects.

RIO controllers (one DOF)
-------------------------
``nominal``
    The design's own plant, human (6) and target ``z_d = a sin(omega t + phase)``; the
    plant starts perturbed (``z(0) = z_d(0) + 0.2 a``), the controller at its initial
    state.  The run settles for ``ceil(log(1e-3) / log(floquet_max))`` periods (3..30:
    the design's largest closed-loop multiplier shrinks a perturbation to 1e-3) and is
    measured over the last 10.
``thesis_table_2_1``
    Thesis sec. 2.6, Table 2.1: ``m = 1, k = 1``; nominal ``d = 10, alpha = beta = 0,
    z_d = sin 2t`` for ``t < 30``; from ``t = 30`` on ``d = 15, alpha = 3, beta = 0.5``;
    ``z_d`` and the human feedforward ``gamma`` of (2.4) interpolated linearly with
    ``sigma = (t - 30) / 15`` to ``z_dp = 2 sin 1.2t``, reached at ``t = 45``; end at 80 s.
    The plant starts at rest (the thesis gives no initial state).  Windows: the last 6
    whole periods of ``z_dp`` (headline) and the last 5 periods of ``z_dn`` before 30 s.
``paper_fig2``
    Paper Fig. 2: free response, ``v = 0``, of the plant ``(m, d, k) = (1, 10, 2)`` with
    the RIO; ``z(0) = 1, z'(0) = 0`` (the figure's initial state is not in the text).
    Meant for the Fig. 2 controllers ``(h, mu, varpi) = (0.5, 1.01, 5)``,
    ``g = delta mu (varpi^2 - omega_d^2) / (4 h varpi)`` with ``delta`` 9 or 11, built by
    :func:`paper_fig2_design`.  Measured over the last 10 periods of ``omega_d = 1``:
    "convergent" (paper) is checked as settled, the peak ``|z|`` of the window's two
    halves equal to ``1e-3 z(0)``, and bounded, ``|z| <= 10 z(0)``.  With ``delta < d``
    the loop comes to rest; with ``delta > d`` the origin is unstable (net damping
    ``d - delta < 0`` for small motion) and the RIO's bounded ``tanh`` stops the growth on
    a steady oscillation, where the linear law ``u = delta z'`` diverges.
``physical_load``
    Paper Sec. III-C3 and Fig. 11, the experiment: the plant of model (23),
    ``G_m = 1/(1.12 s + 22.5)``, ``D_m = -(0.056 s + 3.33)``, ``E_m = 3.13`` cancelled by
    its inverse: ``m = 1.176, d = 25.83, k = 0`` (the design used the rounded ``1.18,
    25.8``); ``z_d = (pi/8) sin(pi t / 2)``; the human (6) with the design's gains
    (``alpha = 0, beta = -1`` in the bundled design, the default spec of docs/spec.md).  As in Fig. 11
    the RIO is switched on at ``t = 40 s`` (:data:`SWITCH_ON`) while the human keeps
    tracking:

    * the machine: the controller is stepped at every sample from ``t = 0`` on the
      measured ``z`` (the firmware runs; the amplifier is disabled: its output is not
      applied), and at switch-on it is set to its initial state (``<name>_init``, the
      RIO at rest, ``u = 0``) and its output is applied from that sample on
      (``Phase.reset``, ``Phase.assist``).  Why init at switch-on: a controller left
      running with its output ignored is the forced RIO (10) alone, whose solution
      ``x_d`` need not be stable (design.json ``forced_floquet_max``; 1.037 for the
      bundled physical-load design, ``mu = 1.001``): over 40 s its state drifts away from
      ``x_d`` and switching it on then applies a force the loop is not ready for.  The
      initial state is where the design's closed-loop analysis starts.  The other
      policy, ``running`` (no init at switch-on; :func:`physical_load_scenario`), is
      simulated too and its switch-on transient reported next to this one;
    * the human: (6) ``v = v_d + alpha (z' - z_d') + beta (z - z_d)`` throughout, with
      the feedforward ``v_d = v_o`` (eq. 3, the force that moves the plant alone along
      ``z_d``) before the switch and ``v_d = v_o - u_d`` (Sec. II-A, the human relying on
      the machine's steady force) from the switch on.  The change of ``v_d`` is taken
      instantaneous, at the switch: an idealised human who knows the machine's force;
      the handle's motion then shows only what the controller does differently from
      ``u_d`` (the force step ``u(40 s)`` is met by the same step of ``v_d``);
    * the plant starts on ``z_d`` (the human has been tracking for a while: before the
      switch ``z = z_d`` solves the loop exactly, and ``effort_ratio`` is 1 there).

    Windows: ``last 10 periods`` of the run (headline, after the switch and the closed
    loop's settling) and ``before switch-on``, the 10 periods up to 40 s.  The switch-on
    transient is reported by :func:`cpgdesign.verification.commands.switch_on_metrics`.

The human feedforward needs ``u_d``, the controller's steady output on ``z = z_d``: from
the design layer's periodic orbit (:func:`cpgdesign.design.analysis.orbit.rio_orbit`,
:meth:`~cpgdesign.design.analysis.orbit.RIOOrbit.u_d`) as a Fourier series in time.

n-DOF RIO controllers
---------------------
``nominal``
    Thesis sec. 2.5, Theorem 3: the plant (2.21) ``M z'' + D z' + K z = v + u`` of the
    design, rebuilt from design.json (``E' M E = I``, ``E' K E = diag(omega_n^2)``, so
    ``K = M E diag(omega_n^2) E' M`` and ``D = rho K``); the target ``z_d = E z_m`` of
    the modal targets (2.28) (``modal_target``); the open-loop human of Theorem 3,
    ``v = v_o - u_d`` with ``v_o = M z_d'' + D z_d' + K z_d`` (2.23) and ``u_d = M E
    u_m``, ``u_m,i`` the steady output of mode ``i``'s RIO on its modal target (the
    1-DOF orbit of :func:`~cpgdesign.design.analysis.orbit.rio_orbit`, as
    :func:`cpgdesign.design.rio.modal.multi_orbit` builds it).  Perturbed start
    ``z(0) = z_d(0) + 0.2 a`` (``a`` the physical amplitudes), settled for
    ``closed_loop_floquet_max`` as ``nominal`` and measured over the last 10 periods.

AHO controllers
---------------
``nominal``
    Entrainment from rest (``z = z' = 0``, the design layer's default initial state;
    controller at ``<name>_init``) of the design's plant: design.json's ``plant``
    (``M, D, K`` as the spec gave them; its ``plant_schedule`` is not applied here).
    Design files without ``plant``: for one DOF the modal plant
    ``z'' + d z' + omega^2 z = u`` of design.json's ``modal``; for ``n`` DOF the plant of
    ``fig34`` when its modal data is the design's.  50 natural periods (the design
    layer's default run; 300 s for ``n`` DOF, as Fig. 3.4), measured over the last 10.
``fig33``
    Thesis Fig. 3.3: ``(m, d, k) = (1, 2, 4)`` switching to ``(1, 5, 16)`` at 30 s,
    ``z(0) = z'(0) = 1``, 60 s; windows: the last 10 periods (``omega = 4``) and the 5
    before the switch (``omega = 2``).
``fig34``
    Thesis Fig. 3.4: ``M = I``, ``D``, ``K`` as printed in sec. 3.6.3, ``z(0) = z'(0) =
    (1, 1, 1)``, 300 s, the last 10 periods of ``omega_1 = 3``.

No human in any AHO scenario: ``effort_ratio`` is reported as null and
``tracking_error`` compares the first modal coordinate with the natural oscillation of
amplitude ``alpha`` at the plant's ``omega_n`` (phase fitted).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import casadi as ca
import numpy as np

from cpgdesign.design.documents import (AHODesignDocument, RIODesignDocument, RIOModalDesignDocument,
                                        parse_design)
from cpgdesign.design.models.aho import entrainment_target, modal_transform
from cpgdesign.design.errors import SpecError
from cpgdesign.design.analysis.orbit import rio_orbit

from .cosim import Phase, Scenario, Window

__all__ = [
    "SCENARIOS",
    "scenario_names",
    "build_scenario",
    "paper_fig2_design",
    "rio_feedforward",
    "fourier_series",
    "PHYSICAL_LOAD_PLANT",
    "FIG34_PLANT",
    "SWITCH_ON",
    "SWITCH_ON_MAX",
    "multi_plant",
    "physical_load_scenario",
]

#: Scenario names and one-line descriptions, per controller kind.
SCENARIOS = {
    "rio": {
        "nominal": "design's plant, human and target; perturbed start",
        "thesis_table_2_1": "thesis sec. 2.6 Table 2.1: nominal 0-30 s, transition 30-45 s, perturbed 45-80 s",
        "paper_fig2": "paper Fig. 2: free response (v = 0) of (m, d, k) = (1, 10, 2) with the RIO",
        "physical_load": "paper Sec. III-C3, Fig. 11: plant of model (23), z_d = (pi/8) sin(pi t/2), RIO on at 40 s",
    },
    "rio_modal": {
        "nominal": "n-DOF plant rebuilt from the design's modal data (Theorem 3), open-loop human; perturbed start",
    },
    "aho": {
        "nominal": "entrainment of the design's plant from rest",
        "fig33": "thesis Fig. 3.3: (1, 2, 4) -> (1, 5, 16) at 30 s",
        "fig34": "thesis Fig. 3.4: 3-DOF modal system of sec. 3.6.3",
    },
}

#: Paper (23): G_m = 1/(1.12 s + 22.5), D_m = -(0.056 s + 3.33): m, d, k of (1).
PHYSICAL_LOAD_PLANT = (1.12 + 0.056, 22.5 + 3.33, 0.0)

#: Thesis sec. 3.6.3 (Fig. 3.4): M, D, K and the targeted mode.
FIG34_PLANT = {
    "M": np.eye(3),
    "D": np.array([[2.0, 1.0, 1.0], [1.0, 9.0, 5.0], [1.0, 5.0, 3.0]]),
    "K": np.array([[9.0, 0.0, 0.0], [0.0, 4.0, 6.0], [0.0, 6.0, 16.0]]),
    "mode_shape": np.array([1.0, 0.0, 0.0]),
}

#: Paper Fig. 11: the RIO is switched on at this time (s) in the physical-load experiment.
SWITCH_ON = 40.0

#: Largest switch-on force peak, relative to the steady force amplitude, the physical-load
#: scenario accepts (ours, not the paper's: an overshoot of 25 % at most while a person holds the handle).
SWITCH_ON_MAX = 1.25

#: Settling target of the nominal RIO run (perturbation left after settling).
SETTLE_TO = 1e-3

#: Periods each headline metric is taken over (docs/documents.md: "the last 10 periods").
MEASURE_PERIODS = 10


def scenario_names(controller: str) -> list[str]:
    """Scenario names available for a controller kind ("rio" or "aho")."""
    return list(SCENARIOS.get(controller, {}))


# ----------------------------------------------------------------------------- signals
def fourier_series(samples, omega: float, rel_tol: float = 1e-13, max_harmonic: int = 96):
    """A periodic signal sampled on one period as a truncated Fourier series.

    Parameters
    ----------
    samples : array_like (S,)
        Values on the uniform grid ``k T / S``, ``k = 0..S-1`` (the end point excluded).
    omega : float
        Fundamental ``2 pi / T``.
    rel_tol : float
        Harmonics below ``rel_tol`` of the largest are dropped.
    max_harmonic : int

    Returns
    -------
    callable
        ``f(t)`` for numbers, arrays or CasADi symbols.
    """
    s = np.asarray(samples, dtype=float)
    c = np.fft.rfft(s) / s.size
    c[1:] *= 2
    if s.size % 2 == 0:
        c[-1] /= 2
    keep = np.nonzero(np.abs(c) > rel_tol * np.abs(c).max())[0]
    keep = keep[keep <= max_harmonic]

    def f(t):
        trig = (ca.cos, ca.sin) if isinstance(t, (ca.SX, ca.MX)) else (np.cos, np.sin)
        out = 0.0
        for j in keep:
            out = out + c[j].real * trig[0](j * omega * t) - c[j].imag * trig[1](j * omega * t)
        return out

    return f


def rio_feedforward(params: dict, m: float, d: float, k: float, alpha: float, beta: float, a: float,
                    omega: float, phase: float = 0.0, steps: int = 1024):
    """Human feedforward (2.4)/(2.6) for an RIO: ``gamma = v_o - u_d - alpha z_d' - beta z_d``.

    Parameters
    ----------
    params : dict
        The design's RIO parameters ``g, h, mu, varpi``.
    m, d, k : float
        Plant the human drives (``v_o = m z_d'' + d z_d' + k z_d``, eq. 3).
    alpha, beta : float
        Human feedback gains of (6).
    a, omega, phase : float
        ``z_d = a sin(omega t + phase)``.
    steps : int
        RK4 steps per period of the orbit.

    Returns
    -------
    callable
        ``t -> (z_d, z_d', gamma, v_o, u_d)`` (CasADi symbols or numbers).
    """
    orb = rio_orbit(params["h"], params["mu"], params["varpi"], a, omega, steps=steps)
    u_d = fourier_series(orb.u_d(params["g"])[:-1], omega)

    def ff(t):
        sin, cos = (ca.sin, ca.cos) if isinstance(t, (ca.SX, ca.MX)) else (np.sin, np.cos)
        th = omega * t + phase
        zd, zdd, zddd = a * sin(th), a * omega * cos(th), -a * omega**2 * sin(th)
        v_o = m * zddd + d * zdd + k * zd
        ud = u_d(t + phase / omega)
        return zd, zdd, v_o - ud - alpha * zdd - beta * zd, v_o, ud

    return ff


def _ff_functions(ff):
    """``feedforward``, ``v_without`` and ``feedforward_without`` Functions of a :func:`rio_feedforward`."""
    t = ca.SX.sym("t")
    zd, zdd, gamma, v_o, ud = ff(t)
    names = ["z_d", "zd_dot", "gamma"]
    return (ca.Function("feedforward", [t], [zd, zdd, gamma], ["t"], names),
            ca.Function("v_without", [t], [v_o], ["t"], ["v_o"]),
            ca.Function("feedforward_without", [t], [zd, zdd, gamma + ud], ["t"], names))


def _scalar_phase(t, m, d, k, alpha=0.0, beta=0.0) -> Phase:
    return Phase(t=float(t), M=np.array([[m]]), D=np.array([[d]]), K=np.array([[k]]), alpha=float(alpha),
                 beta=float(beta))


# ----------------------------------------------------------------------------- RIO
def _rio_params(doc: RIODesignDocument) -> dict:
    if not isinstance(doc, RIODesignDocument):
        raise SpecError("--scenario: this scenario is for a 1-DOF RIO (an n-DOF RIO has the scenario nominal)")
    return {k: float(getattr(doc.params, k)) for k in ("g", "h", "mu", "varpi")}


def _settle_periods(doc) -> int:
    fm = doc.floquet_certificate
    if fm is None or not 0 < fm < 1:
        return 10
    return int(min(30, max(3, math.ceil(math.log(SETTLE_TO) / math.log(fm)))))


def _rio_tracking(name, description, doc, plant, human, target, source) -> Scenario:
    par = _rio_params(doc)
    m, d, k = plant
    a, omega, phase = target
    ff, v_o, ff0 = _ff_functions(rio_feedforward(par, m, d, k, human[0], human[1], a, omega, phase))
    T = 2 * math.pi / omega
    t_end = (_settle_periods(doc) + MEASURE_PERIODS) * T
    xp0 = np.array([a * math.sin(phase) + 0.2 * a, a * omega * math.cos(phase)])
    return Scenario(name=name, description=description, n=1, t_end=t_end,
                    phases=(_scalar_phase(0.0, m, d, k, *human),), xp0=xp0, feedforward=ff, v_without=v_o,
                    feedforward_without=ff0,
                    windows=(Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end),), source=source,
                    checks={"tracking_max": 1e-3, "effort_max": 1.0})


def _rio_nominal(doc: RIODesignDocument) -> Scenario:
    p, hu, tg = doc.plant, doc.human, doc.target
    return _rio_tracking("nominal", SCENARIOS["rio"]["nominal"], doc, (p.m, p.d, p.k), (hu.alpha, hu.beta),
                         (tg.amplitude, tg.omega, tg.phase), "design.json: plant, human, target")


def physical_load_scenario(doc: dict, running: bool = False) -> Scenario:
    """The ``physical_load`` scenario (see the module notes).

    Parameters
    ----------
    doc : RIODesignDocument
        1-DOF RIO design (``params``, ``human``).
    running : bool
        False (the scenario): the controller is initialised at switch-on; True: it keeps
        the state it reached while stepped with its output ignored.
    """
    par = _rio_params(doc)
    human = {"alpha": doc.human.alpha, "beta": doc.human.beta}
    m, d, k = PHYSICAL_LOAD_PLANT
    a, omega = math.pi / 8, math.pi / 2
    ff, v_o, ff0 = _ff_functions(rio_feedforward(par, m, d, k, human["alpha"], human["beta"], a, omega))
    T = 2 * math.pi / omega
    t_end = SWITCH_ON + (_settle_periods(doc) + MEASURE_PERIODS) * T
    off = _scalar_phase(0.0, m, d, k, human["alpha"], human["beta"])
    phases = (Phase(t=0.0, M=off.M, D=off.D, K=off.K, alpha=off.alpha, beta=off.beta, assist=0.0),
              Phase(t=SWITCH_ON, M=off.M, D=off.D, K=off.K, alpha=off.alpha, beta=off.beta, assist=1.0,
                    reset=running is False))
    windows = (Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end, omega=omega),
               Window("before switch-on", SWITCH_ON - MEASURE_PERIODS * T, SWITCH_ON - 1e-6, omega=omega))
    return Scenario(name="physical_load", description=SCENARIOS["rio"]["physical_load"], n=1, t_end=t_end,
                    phases=phases, xp0=np.array([0.0, a * omega]), feedforward=ff, v_without=v_o,
                    feedforward_without=ff0, windows=windows, switch_on=SWITCH_ON,
                    source="paper Sec. III-C3 and Fig. 11 (RIO on at 40 s), model (23), z_d = (pi/8) sin(pi t/2); "
                           "human gains of design.json",
                    checks={"tracking_max": 1e-3, "effort_max": 1.0, "effort_windows": ("last 10 periods",),
                            "switch_on_max": SWITCH_ON_MAX})


def multi_plant(doc: RIOModalDesignDocument) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M, D, K`` of an n-DOF RIO design (see the module notes; shapes checked by the document)."""
    M, E = np.asarray(doc.M, dtype=float), np.asarray(doc.E, dtype=float)
    w, rho = np.asarray(doc.omega_n, dtype=float), float(doc.rho)
    ME = M @ E
    K = ME @ np.diag(w**2) @ ME.T
    K = (K + K.T) / 2
    return M, rho * K, K


def _rio_multi_nominal(doc: RIOModalDesignDocument) -> Scenario:
    n = doc.n
    M, D, K = multi_plant(doc)
    E = np.asarray(doc.E, dtype=float)
    tgt = doc.modal_target
    amp, ph = np.asarray(tgt.amplitude, dtype=float), np.asarray(tgt.phase, dtype=float)
    excited = np.asarray(tgt.excited, dtype=bool)
    omega = float(doc.omega_d)
    par = {k: np.asarray(getattr(doc.params, k), dtype=float) for k in ("g", "h", "mu", "varpi")}
    w = np.asarray(doc.omega_n, dtype=float)
    rho = float(doc.rho)
    t = ca.SX.sym("t")
    zm, zmd, zmdd, um = [], [], [], []
    for i in range(n):
        if excited[i]:
            ff_i = rio_feedforward({k: float(v[i]) for k, v in par.items()}, 1.0, rho * w[i] ** 2, w[i] ** 2,
                                   0.0, 0.0, float(amp[i]), omega, float(ph[i]))
            um.append(ff_i(t)[4])
        else:  # trivial periodic solution x_d = 0 (design/rio_multi.py notes): u_m,i = 0
            um.append(ca.SX(0.0))
        a_i = float(amp[i]) if excited[i] else 0.0
        th = omega * t + float(ph[i])
        zm.append(a_i * ca.sin(th))
        zmd.append(a_i * omega * ca.cos(th))
        zmdd.append(-a_i * omega**2 * ca.sin(th))
    Ed, Md, Dd, Kd = (ca.DM(x) for x in (E, M, D, K))
    zd, zdd, zddd = (ca.mtimes(Ed, ca.vertcat(*x)) for x in (zm, zmd, zmdd))
    v_o = ca.mtimes(Md, zddd) + ca.mtimes(Dd, zdd) + ca.mtimes(Kd, zd)
    u_d = ca.mtimes(ca.mtimes(Md, Ed), ca.vertcat(*um))
    names = ["z_d", "zd_dot", "gamma"]
    ff = ca.Function("feedforward", [t], [zd, zdd, v_o - u_d], ["t"], names)
    ff0 = ca.Function("feedforward_without", [t], [zd, zdd, v_o], ["t"], names)
    v_without = ca.Function("v_without", [t], [v_o], ["t"], ["v_o"])
    T = 2 * math.pi / omega
    t_end = (_settle_periods(doc) + MEASURE_PERIODS) * T
    z0, zd0, _ = (np.asarray(f, dtype=float).ravel() for f in ff(0.0))
    a_phys = np.abs(E @ (np.where(excited, amp, 0.0) * np.exp(1j * ph)))
    xp0 = np.concatenate([z0 + 0.2 * a_phys, zd0])
    return Scenario(name="nominal", description=SCENARIOS["rio_modal"]["nominal"], n=n, t_end=t_end,
                    phases=(Phase(t=0.0, M=M, D=D, K=K),), xp0=xp0, feedforward=ff, v_without=v_without,
                    feedforward_without=ff0,
                    windows=(Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end),),
                    source="thesis sec. 2.5, Theorem 3: design.json M, E, omega_n, rho, modal_target; "
                           "open-loop human v = v_o - u_d",
                    checks={"tracking_max": 1e-3, "effort_max": 1.0})


def _rio_table_2_1(doc: dict) -> Scenario:
    par = _rio_params(doc)
    m, k = 1.0, 1.0
    nominal = rio_feedforward(par, m, 10.0, k, 0.0, 0.0, 1.0, 2.0)
    perturbed = rio_feedforward(par, m, 15.0, k, 3.0, 0.5, 2.0, 1.2)
    t = ca.SX.sym("t")
    sigma = ca.fmin(1.0, ca.fmax(0.0, (t - 30.0) / 15.0))
    zn, zdn, gn, von, udn = nominal(t)
    zp, zdp, gp, vop, udp = perturbed(t)
    blend = lambda x, y: (1 - sigma) * x + sigma * y  # noqa: E731 - Table 2.1's interpolation
    ff = ca.Function("feedforward", [t], [blend(zn, zp), blend(zdn, zdp), blend(gn, gp)],
                     ["t"], ["z_d", "zd_dot", "gamma"])
    v_o = ca.Function("v_without", [t], [blend(von, vop)], ["t"], ["v_o"])
    ff0 = ca.Function("feedforward_without", [t], [blend(zn, zp), blend(zdn, zdp), blend(gn + udn, gp + udp)],
                      ["t"], ["z_d", "zd_dot", "gamma"])
    Tn, Tp = math.pi, 2 * math.pi / 1.2
    t_end = 80.0
    windows = (Window("perturbed", t_end - 6 * Tp, t_end), Window("nominal", 30.0 - 5 * Tn, 30.0))
    phases = (_scalar_phase(0.0, m, 10.0, k, 0.0, 0.0), _scalar_phase(30.0, m, 15.0, k, 3.0, 0.5))
    return Scenario(name="thesis_table_2_1", description=SCENARIOS["rio"]["thesis_table_2_1"], n=1, t_end=t_end,
                    phases=phases, xp0=np.zeros(2), feedforward=ff, v_without=v_o, feedforward_without=ff0,
                    windows=windows,
                    source="thesis sec. 2.6, Table 2.1", checks={"tracking_max": 1e-3, "effort_max": 1.0})


def _rio_fig2(doc: RIODesignDocument) -> Scenario:
    _rio_params(doc)
    T = 2 * math.pi  # omega_d = 1
    t_end = 20 * T
    return Scenario(name="paper_fig2", description=SCENARIOS["rio"]["paper_fig2"], n=1, t_end=t_end,
                    phases=(_scalar_phase(0.0, 1.0, 10.0, 2.0),), xp0=np.array([1.0, 0.0]), feedforward=None,
                    v_without=None, windows=(Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end, "settled"),),
                    source="paper Sec. II-B, Fig. 2", checks={"settle_max": 1e-3, "bound": 10.0})


def paper_fig2_design(delta: float, name: str | None = None) -> dict:
    """design.json document of a paper Fig. 2 RIO: ``(h, mu, varpi) = (0.5, 1.01, 5)``, ``omega_d = 1``.

    ``g = delta mu (varpi^2 - omega_d^2) / (4 h varpi)`` as printed under Fig. 2 (this is
    (11a) with ``kappa = 1 / mu``, i.e. ``zeta = 0``).  The document holds the gains, the
    Fig. 2 plant and ``verified: false`` with every certificate value null (the Theorem 2
    procedure was not run: generate with ``force``).

    Parameters
    ----------
    delta : float
        Damping compensation (the figure's cases: 9 and 11).
    name : str, optional
        Default ``paper_fig2_d<delta>``.
    """
    h, mu, varpi, omega_d = 0.5, 1.01, 5.0, 1.0
    g = delta * mu * (varpi**2 - omega_d**2) / (4 * h * varpi)
    from cpgdesign.design.documents.base import cpgdesign_version

    not_run = "not designed: the gains of paper Sec. II-B, Fig. 2 as printed"
    doc = {
        "name": name or f"paper_fig2_d{int(delta) if float(delta).is_integer() else str(delta).replace('.', '_')}",
        "controller": "rio", "schema_version": RIODesignDocument.SCHEMA_VERSION,
        "params": {"g": g, "h": h, "mu": mu, "varpi": varpi, "delta": float(delta)},
        "kappa": 1.0 / mu, "zeta": 0.0, "zeta_interval": None, "floquet_max": None, "forced_floquet_max": None,
        "conditions": {"eq16": False, "eq17": False, "routh": False, "floquet": False}, "verified": False,
        "failed": [not_run], "epsilon": None, "floquet_tolerance": 0.0, "multipliers": [], "forced_multipliers": [],
        "averaging_floquet_disagreement": False, "liouville": {"checkable": False}, "damping_compensation": {},
        "condition_values": {}, "choices": {"source": "paper Sec. II-B, Fig. 2"},
        "plant": {"m": 1.0, "d": 10.0, "k": 2.0},
        "target": {"amplitude": 1.0, "omega": omega_d, "phase": 0.0},
        "human": {"alpha": 0.0, "beta": 0.0},
        "orbit": None,
        "tool": {"name": "cpgdesign", "version": cpgdesign_version()},
    }
    return RIODesignDocument.parse(doc, "paper_fig2_design").to_dict()


# ----------------------------------------------------------------------------- AHO
def _aho_target(doc: dict, M, D, K):
    """Natural oscillation the AHO of ``doc`` entrains ``(M, D, K)`` to (design layer), or None."""
    ctl = SimpleNamespace(t_in=np.asarray(doc.modal.t_in, dtype=float), t_out=np.asarray(doc.modal.t_out, dtype=float))
    return entrainment_target(ctl, M, D, K)


def _aho_windows(doc, schedule, t_end, periods):
    """Windows: the last ``periods[i]`` natural periods of each plant phase (headline: the last phase)."""
    alpha = float(doc.params.amplitude)
    out = []
    for i in reversed(range(len(schedule))):
        t0, M, D, K = schedule[i]
        t1 = t_end if i + 1 == len(schedule) else schedule[i + 1][0]
        tgt = _aho_target(doc, M, D, K)
        if tgt is None:
            continue
        T = 2 * math.pi / tgt.omega
        name = "last 10 periods" if i + 1 == len(schedule) else f"before t = {t1:g}"
        out.append(Window(name, max(t0, t1 - periods[i] * T), t1, "natural", tgt.omega, alpha))
    return tuple(out)


def _aho_scenario(name, doc, schedule, xp0, t_end, periods, source) -> Scenario:
    n = doc.n_dof
    if schedule[0][1].shape != (n, n):
        raise SpecError(f"--scenario {name}: needs a {schedule[0][1].shape[0]}-DOF AHO (this design has n = {n})")
    phases = tuple(Phase(t=float(t), M=M, D=D, K=K) for t, M, D, K in schedule)
    windows = _aho_windows(doc, schedule, t_end, periods)
    return Scenario(name=name, description=SCENARIOS["aho"].get(name, ""), n=n, t_end=t_end, phases=phases,
                    xp0=np.asarray(xp0, dtype=float), feedforward=None, v_without=None, windows=windows,
                    z_modal=np.asarray(doc.modal.t_in, dtype=float)[0], source=source,
                    checks={"tracking_max": 1e-2})


def _fig34_matches(doc: AHODesignDocument) -> bool:
    tr = modal_transform(FIG34_PLANT["M"], FIG34_PLANT["D"], FIG34_PLANT["K"], FIG34_PLANT["mode_shape"])
    modal = doc.modal
    try:
        return (np.allclose(tr.t_in, modal.t_in) and np.allclose(tr.t_out, modal.t_out)
                and math.isclose(tr.omega1, modal.omega) and math.isclose(tr.d, modal.d)
                and np.allclose(tr.delta, modal.delta))
    except (TypeError, ValueError):
        return False


def _aho_nominal(doc: AHODesignDocument) -> Scenario:
    n = doc.n_dof
    modal = doc.modal
    if doc.plant is not None:
        M, D, K = (np.asarray(getattr(doc.plant, k), dtype=float) for k in ("M", "D", "K"))
        source = "design.json plant"
    elif n == 1:
        w, d = float(modal.omega), float(modal.d)
        M, D, K = np.eye(1), np.array([[d]]), np.array([[w * w]])
        source = "design.json modal: z'' + d z' + omega^2 z = u"
    elif _fig34_matches(doc):
        M, D, K = FIG34_PLANT["M"], FIG34_PLANT["D"], FIG34_PLANT["K"]
        source = "thesis sec. 3.6.3 plant (its modal data is the design's)"
    else:
        raise SpecError("--scenario nominal: the AHO design.json has no plant for n > 1 (only its mode); "
                        "use --scenario fig34 for the thesis plant")
    omega = float(modal.omega)
    t_end = 50 * 2 * math.pi / omega if n == 1 else 300.0  # n DOF: the thesis's 300 s of Fig. 3.4
    return _aho_scenario("nominal", doc, [(0.0, M, D, K)], np.zeros(2 * n), t_end, [MEASURE_PERIODS], source)


def _aho_fig33(doc: AHODesignDocument) -> Scenario:
    one = lambda v: np.array([[float(v)]])  # noqa: E731
    schedule = [(0.0, one(1), one(2), one(4)), (30.0, one(1), one(5), one(16))]
    return _aho_scenario("fig33", doc, schedule, np.ones(2), 60.0, [5, MEASURE_PERIODS],
                         "thesis sec. 3.6.2, Fig. 3.3")


def _aho_fig34(doc: AHODesignDocument) -> Scenario:
    schedule = [(0.0, FIG34_PLANT["M"], FIG34_PLANT["D"], FIG34_PLANT["K"])]
    return _aho_scenario("fig34", doc, schedule, np.ones(6), 300.0, [MEASURE_PERIODS],
                         "thesis sec. 3.6.3, Fig. 3.4")


_BUILDERS = {
    ("rio", "nominal"): _rio_nominal,
    ("rio", "thesis_table_2_1"): _rio_table_2_1,
    ("rio", "paper_fig2"): _rio_fig2,
    ("rio", "physical_load"): physical_load_scenario,
    ("rio_modal", "nominal"): _rio_multi_nominal,
    ("aho", "nominal"): _aho_nominal,
    ("aho", "fig33"): _aho_fig33,
    ("aho", "fig34"): _aho_fig34,
}


def build_scenario(name: str | None, doc) -> Scenario:
    """The scenario ``name`` (default ``"nominal"``) for the design ``doc``.

    Parameters
    ----------
    name : str or None
    doc : DesignDocument or dict
        The design (a dict is parsed through :func:`cpgdesign.design.documents.parse_design`).

    Raises
    ------
    SpecError
        Unknown scenario for this controller, or the design lacks what it needs.
    """
    if isinstance(doc, dict):
        doc = parse_design(doc)
    name = "nominal" if name is None else name
    kind = doc.controller
    builder = _BUILDERS.get((kind, name))
    if builder is None:
        known = ", ".join(scenario_names(kind)) or "none"
        raise SpecError(f"--scenario: unknown scenario {name!r} for a {kind} controller (known: {known})")
    return builder(doc)
