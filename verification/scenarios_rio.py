"""The RIO scenarios: ``nominal``, ``thesis_table_2_1``, ``paper_fig2``, ``physical_load``, ``switch_on``; ``nominal``
and ``switch_on`` for n DOF.

Each class's docstring describes its scenario; the human feedforward is built by
:mod:`.signals`.
"""

from __future__ import annotations

import dataclasses
import math

import casadi as ca
import numpy as np

from cpgdesign.design.documents import RIODesignDocument, RIOModalDesignDocument
from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.feedforward import modal_feedforward, modal_plant

from .cosim import Phase, Scenario, Window
from .metrics import switch_on_metrics, switch_on_span_metrics, window_metrics
from .scenario_base import MEASURE_PERIODS, TRACKING_CHECKS, ScenarioDefinition, ScenarioRun
from .signals import adapting_feedforward, feedforward_functions, rio_feedforward, scalar_phase
from cpgdesign.design.models.worlds import (PHYSICAL_LOAD_EXPERIMENT, PHYSICAL_LOAD_REFERENCE, TABLE_2_1_NOMINAL,
                                            TABLE_2_1_PERTURBED, TABLE_2_1_REFERENCE_FLOQUET, carry, design_world,
                                            settling_stretch, time_scale)

__all__ = ["RIONominal", "ThesisTable21", "PaperFig2", "PhysicalLoad", "SwitchOn", "RIOModalNominal", "RIOModalSwitchOn",
           "modal_world",
           "paper_fig2_design", "physical_load_world", "multi_plant", "PHYSICAL_LOAD_PLANT", "SWITCH_ON", "SWITCH_ON_MAX", "SETTLE_TO",
           "ADAPTATION_PERIODS", "SWITCH_ON_DEVIATION_MAX"]

#: Paper (23): G_m = 1/(1.12 s + 22.5), D_m = -(0.056 s + 3.33): m, d, k of (1) (the experiment's plant of
#: :data:`~cpgdesign.design.models.worlds.PHYSICAL_LOAD_EXPERIMENT`, for the paper's own design).
PHYSICAL_LOAD_PLANT = (PHYSICAL_LOAD_EXPERIMENT.m, PHYSICAL_LOAD_EXPERIMENT.d, PHYSICAL_LOAD_EXPERIMENT.k)

#: Paper Fig. 11: the RIO is switched on at this time (s) in the physical-load experiment.
SWITCH_ON = 40.0

#: Largest switch-on force peak, relative to the steady force amplitude, the physical-load
#: scenario accepts (ours, not the paper's: an overshoot of 25 % at most while a person holds the handle).
SWITCH_ON_MAX = 1.25

#: Settling target of the nominal RIO run (perturbation left after settling).
SETTLE_TO = 1e-3

#: ``switch_on``: the time constant of the human's adaptation, in design periods (an assumption,
#: see :class:`SwitchOn`).
ADAPTATION_PERIODS = 1.0

#: ``switch_on``: largest peak tracking deviation after the switch, relative to the amplitude (issue 9's goal).
SWITCH_ON_DEVIATION_MAX = 0.10


def _settle_periods(doc) -> int:
    """Periods to settle: ``ceil(log(SETTLE_TO) / log(floquet_max))`` in 3..30 (10 without a certificate)."""
    fm = doc.floquet_certificate
    if fm is None or not 0 < fm < 1:
        return 10
    return int(min(30, max(3, math.ceil(math.log(SETTLE_TO) / math.log(fm)))))


def physical_load_world(doc) -> tuple:
    """``physical_load``'s world carried to the design's (:mod:`cpgdesign.design.models.worlds`) and its switch-on time.

    The plant of model (23) in its ratio to the rounded plant the paper designed for
    (``m`` x 1.176 / 1.18, ``d`` x 25.83 / 25.8, the design's ``k``), the design's human and
    target, the switch at :data:`SWITCH_ON` in periods of ``(pi/8) sin(pi t / 2)`` (10 of
    the design's periods).  The bundled physical_load design gets the paper's world exactly.
    """
    w = design_world(doc)
    return (carry(PHYSICAL_LOAD_EXPERIMENT, PHYSICAL_LOAD_REFERENCE, w, human="design"),
            SWITCH_ON * time_scale(PHYSICAL_LOAD_REFERENCE, w))


class _RIOScenario(ScenarioDefinition):
    """A 1-DOF RIO scenario: the human (6) tracking ``z_d`` unless a subclass says otherwise."""

    kinds = ("rio",)
    checks = TRACKING_CHECKS

    @staticmethod
    def params(doc: RIODesignDocument) -> dict:
        """The design's ``g, h, mu, varpi``; :class:`SpecError` for a design that is not a 1-DOF RIO."""
        if not isinstance(doc, RIODesignDocument):
            raise SpecError("--scenario: this scenario is for a 1-DOF RIO (an n-DOF RIO has the scenarios nominal and switch_on)")
        return {k: float(getattr(doc.params, k)) for k in ("g", "h", "mu", "varpi")}

    def design_world(self, doc: RIODesignDocument) -> tuple:
        """The design's own plant, human and target: ``(m, d, k), (alpha, beta), (a, omega, phase)``, the
        feedforward Functions (:func:`~.signals.feedforward_functions`) and the period."""
        par = self.params(doc)
        m, d, k = doc.plant.m, doc.plant.d, doc.plant.k
        alpha, beta = doc.human.alpha, doc.human.beta
        a, omega, phase = doc.target.amplitude, doc.target.omega, doc.target.phase
        ffs = feedforward_functions(rio_feedforward(par, m, d, k, alpha, beta, a, omega, phase))
        return (m, d, k), (alpha, beta), (a, omega, phase), ffs, 2 * math.pi / omega


class RIONominal(_RIOScenario):
    """``nominal`` (1-DOF RIO): the design's own plant, human (6) and target ``z_d = a sin(omega t + phase)``.

    The plant starts perturbed (``z(0) = z_d(0) + 0.2 a``), the controller at its initial
    state.  The run settles for ``ceil(log(1e-3) / log(floquet_max))`` periods (3..30: the
    design's largest closed-loop multiplier shrinks a perturbation to 1e-3) and is
    measured over the last 10.
    """

    name = "nominal"
    description = "design's plant, human and target; perturbed start"
    source = "design.json: plant, human, target"

    def build(self, doc: RIODesignDocument) -> Scenario:
        (m, d, k), (alpha, beta), (a, omega, phase), (ff, v_o, ff0), T = self.design_world(doc)
        t_end = self.soft_start_time(doc) + (_settle_periods(doc) + MEASURE_PERIODS) * T
        xp0 = np.array([a * math.sin(phase) + 0.2 * a, a * omega * math.cos(phase)])
        return self._scenario(n=1, t_end=t_end, phases=(scalar_phase(0.0, m, d, k, alpha, beta),), xp0=xp0,
                              feedforward=ff, v_without=v_o, feedforward_without=ff0,
                              windows=(Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end),))


class ThesisTable21(_RIOScenario):
    """``thesis_table_2_1``: thesis sec. 2.6, Table 2.1, carried to the design's world (:mod:`cpgdesign.design.models.worlds`).

    The thesis: ``m = 1, k = 1``; nominal ``d = 10, alpha = beta = 0, z_d = sin 2t`` for
    ``t < 30``; from ``t = 30`` on ``d = 15, alpha = 3, beta = 0.5``; ``z_d`` and the human
    feedforward ``gamma`` of (2.4) interpolated linearly with ``sigma = (t - 30) / 15`` to
    ``z_dp = 2 sin 1.2t``, reached at ``t = 45``; end at 80 s.  The plant starts at rest
    (the thesis gives no initial state).  Windows: the last 6 whole periods of ``z_dp``
    (headline) and the last 5 periods of ``z_dn`` before 30 s.

    For a design of another world the nominal phase is the design's own plant, human and
    target, and the perturbed one stands to it as Table 2.1's stands to the thesis's nominal
    (:data:`~cpgdesign.design.models.worlds.TABLE_2_1_NOMINAL`, :func:`~cpgdesign.design.models.worlds.carry`): ``d`` x 1.5, the net damping
    ``d - alpha`` x 1.2, the net stiffness ``k - beta`` x 0.5, the amplitude x 2, the frequency
    x 0.6, the times in periods of ``z_d`` (30 s = 30 / pi of them) and stretched by the design's
    settling against the thesis design's (:func:`~cpgdesign.design.models.worlds.settling_stretch`: a slower loop gets
    its phases long enough to settle, up to 10x).  On the thesis_sec26 design it is the thesis's
    run, bit for bit.
    """

    name = "thesis_table_2_1"
    description = ("thesis sec. 2.6 Table 2.1 in the design's world: nominal 0-30 s, transition 30-45 s, "
                   "perturbed 45-80 s (times of z_d = sin 2t)")
    source = "thesis sec. 2.6, Table 2.1 (carried to the design's world: design/models/worlds.py)"

    def build(self, doc: RIODesignDocument) -> Scenario:
        par = self.params(doc)
        w = design_world(doc)
        p = carry(TABLE_2_1_PERTURBED, TABLE_2_1_NOMINAL, w)
        s = time_scale(TABLE_2_1_NOMINAL, w) * settling_stretch(doc.floquet_certificate, TABLE_2_1_REFERENCE_FLOQUET)
        t_on, t_ramp, t_stop = 30.0 * s, 15.0 * s, 80.0 * s
        phase = float(doc.target.phase)
        nominal = rio_feedforward(par, w.m, w.d, w.k, w.alpha, w.beta, w.a, w.omega, phase)
        perturbed = rio_feedforward(par, p.m, p.d, p.k, p.alpha, p.beta, p.a, p.omega, phase)
        t = ca.SX.sym("t")
        shift = self.soft_start_time(doc)  # the thesis's timeline starts once the soft start's ramp is over
        sigma = ca.fmin(1.0, ca.fmax(0.0, (t - t_on - shift) / t_ramp))
        zn, zdn, gn, von, udn = nominal(t)
        zp, zdp, gp, vop, udp = perturbed(t)
        blend = lambda x, y: (1 - sigma) * x + sigma * y  # noqa: E731 - Table 2.1's interpolation
        names = ["z_d", "zd_dot", "gamma"]
        ff = ca.Function("feedforward", [t], [blend(zn, zp), blend(zdn, zdp), blend(gn, gp)], ["t"], names)
        v_o = ca.Function("v_without", [t], [blend(von, vop)], ["t"], ["v_o"])
        ff0 = ca.Function("feedforward_without", [t],
                          [blend(zn, zp), blend(zdn, zdp), blend(gn + udn, gp + udp)], ["t"], names)
        Tn, Tp = 2 * math.pi / w.omega, 2 * math.pi / p.omega
        t_end = t_stop + shift
        windows = (Window("perturbed", t_end - 6 * Tp, t_end), Window("nominal", t_on + shift - 5 * Tn, t_on + shift))
        phases = (scalar_phase(0.0, w.m, w.d, w.k, w.alpha, w.beta),
                  scalar_phase(t_on + shift, p.m, p.d, p.k, p.alpha, p.beta))
        return self._scenario(n=1, t_end=t_end, phases=phases, xp0=np.zeros(2), feedforward=ff, v_without=v_o,
                              feedforward_without=ff0, windows=windows)


class PaperFig2(_RIOScenario):
    """``paper_fig2``: paper Fig. 2, the free response (``v = 0``) of the plant with the RIO, in the design's world.

    The paper: ``(m, d, k) = (1, 10, 2)`` from ``z(0) = 1, z'(0) = 0`` (the figure's initial
    state is not in the text), the Fig. 2 controllers ``(h, mu, varpi) = (0.5, 1.01, 5)``,
    ``g = delta mu (varpi^2 - omega_d^2) / (4 h varpi)`` with ``delta`` 9 or 11, built by
    :func:`paper_fig2_design`, ``omega_d = 1``.  Carried to the design's world
    (:data:`~cpgdesign.design.models.worlds.PAPER_FIG2_REFERENCE`): the design's plant from ``z(0) = a``, 20 periods
    of ``z_d`` (the Fig. 2 designs' world is the paper's: its run, bit for bit).  Measured
    over the last 10 periods: "convergent" (paper) is checked as settled, the peak ``|z|``
    of the window's two halves equal to ``1e-3 z(0)``, and bounded, ``|z| <= 10 z(0)``.
    With ``delta < d`` the loop comes to rest; with ``delta > d`` the origin is unstable
    (net damping ``d - delta < 0`` for small motion) and the RIO's bounded ``tanh`` stops
    the growth on a steady oscillation, where the linear law ``u = delta z'`` diverges.
    """

    name = "paper_fig2"
    description = "paper Fig. 2 in the design's world: free response (v = 0) of the design's plant with the RIO"
    source = "paper Sec. II-B, Fig. 2 (carried to the design's world: design/models/worlds.py)"
    checks = {"settle_max": 1e-3, "bound": 10.0}

    def build(self, doc: RIODesignDocument) -> Scenario:
        self.params(doc)
        w = design_world(doc)  # Fig. 2 keeps its reference's plant: the design's own (design/models/worlds.py)
        T = 2 * math.pi / w.omega
        t_end = self.soft_start_time(doc) + 20 * T
        return self._scenario(n=1, t_end=t_end, phases=(scalar_phase(0.0, w.m, w.d, w.k),),
                              xp0=np.array([w.a, 0.0]), feedforward=None, v_without=None,
                              windows=(Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end, "settled"),))


class PhysicalLoad(_RIOScenario):
    """``physical_load``: paper Sec. III-C3 and Fig. 11, the experiment.

    The plant of model (23), ``G_m = 1/(1.12 s + 22.5)``, ``D_m = -(0.056 s + 3.33)``,
    ``E_m = 3.13`` cancelled by its inverse: ``m = 1.176, d = 25.83, k = 0`` (the design
    used the rounded ``1.18, 25.8``); ``z_d = (pi/8) sin(pi t / 2)``; the human (6) with
    the design's gains (``alpha = 0, beta = -1`` in the bundled design, the default spec of
    docs/spec.md).  As in Fig. 11 the RIO is switched on at ``t = 40 s``
    (:data:`SWITCH_ON`) while the human keeps tracking.  Carried to the design's world
    (:func:`physical_load_world`): the design's target and human, the plant in model (23)'s
    ratio to the rounded one, the switch after 10 periods of ``z_d``; the bundled
    physical_load design's world is the paper's, so its run is the experiment's, bit for bit:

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
      policy, ``running`` (no init at switch-on; :meth:`build` with ``running=True``), is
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
    loop's settling) and ``before switch-on``, the 10 periods up to 40 s.  Extra metrics
    (:meth:`extra_metrics`): ``switch_on`` (:func:`~.metrics.switch_on_metrics`), its
    ``switch_on_peak_force`` and ``switch_on_peak_ratio`` as top-level keys, and
    ``switch_on_running``, the same for the running policy with its ``tracking_error``
    (reported only).  Extra check: ``switch_on_peak_ratio <= SWITCH_ON_MAX``.
    """

    name = "physical_load"
    description = ("paper Sec. III-C3, Fig. 11 in the design's world: plant of model (23), the design's z_d, RIO on "
                   "after 10 periods (40 s)")
    source = ("paper Sec. III-C3 and Fig. 11 (RIO on at 40 s), model (23), z_d = (pi/8) sin(pi t/2); "
              "human gains of design.json")
    checks = {**TRACKING_CHECKS, "effort_windows": ("last 10 periods",), "switch_on_max": SWITCH_ON_MAX}

    def build(self, doc: RIODesignDocument, running: bool = False) -> Scenario:
        """The scenario; ``running``: the controller keeps its state at switch-on (not initialised)."""
        par = self.params(doc)
        w, t_on = physical_load_world(doc)
        ff, v_o, ff0 = feedforward_functions(rio_feedforward(par, w.m, w.d, w.k, w.alpha, w.beta, w.a, w.omega))
        T = 2 * math.pi / w.omega
        soft = 0.0 if running else self.soft_start_time(doc)  # the ramp restarts with the init at the switch
        t_end = t_on + soft + (_settle_periods(doc) + MEASURE_PERIODS) * T
        off = scalar_phase(0.0, w.m, w.d, w.k, w.alpha, w.beta)
        phases = (Phase(t=0.0, M=off.M, D=off.D, K=off.K, alpha=off.alpha, beta=off.beta, assist=0.0),
                  Phase(t=t_on, M=off.M, D=off.D, K=off.K, alpha=off.alpha, beta=off.beta, assist=1.0,
                        reset=running is False))
        windows = (Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end, omega=w.omega),
                   Window("before switch-on", t_on - MEASURE_PERIODS * T, t_on - 1e-6, omega=w.omega))
        return self._scenario(n=1, t_end=t_end, phases=phases, xp0=np.array([0.0, w.a * w.omega]), feedforward=ff,
                              v_without=v_o, feedforward_without=ff0, windows=windows, t_switch=t_on)

    def extra_metrics(self, run: ScenarioRun) -> dict:
        on = switch_on_metrics(run.loop, run.scenario)
        sc_run = self.build(run.design, running=True)
        res_run = run.rerun(sc_run)
        running = {**switch_on_metrics(res_run, sc_run),
                   "tracking_error": window_metrics(res_run, sc_run, sc_run.windows[0])["tracking_error"]}
        return {"switch_on": on, "switch_on_running": running,
                "switch_on_peak_force": on["switch_on_peak_force"], "switch_on_peak_ratio": on["switch_on_peak_ratio"]}

    def extra_failures(self, extra: dict, sc: Scenario) -> list[str]:
        lim, ratio = sc.checks.get("switch_on_max"), extra["switch_on_peak_ratio"]
        if lim is None or ratio <= lim:
            return []
        return [f"switch_on_peak_ratio {ratio:.3g} > {lim:g}"]


class _SwitchOnScenario(ScenarioDefinition):
    """What every ``switch_on`` shares: the run built from a design's world, its metrics and its check.

    A subclass gives the design's world (:meth:`world`); :meth:`build` makes the run of
    :class:`SwitchOn` from it, for one DOF or n.
    """

    name = "switch_on"
    checks = {**TRACKING_CHECKS, "effort_windows": ("last 10 periods",),
              "switch_on_deviation_max": SWITCH_ON_DEVIATION_MAX, "adaptation_periods": ADAPTATION_PERIODS}

    def world(self, doc) -> tuple:
        """``(n, plant phase before the switch, (feedforward, v_without, feedforward_without), omega, xp0)``.

        The phase has the design's plant and human gains (``assist`` is set by :meth:`build`);
        ``xp0`` is ``(z_d(0), z_d'(0))``: the plant starts on the target.
        """
        raise NotImplementedError

    def build(self, doc, tau_periods: float = ADAPTATION_PERIODS) -> Scenario:
        """The scenario; ``tau_periods``: the human's adaptation time constant in design periods (0: at once)."""
        n, off, (ff, v_o, ff0), omega, xp0 = self.world(doc)
        T = 2 * math.pi / omega
        t_on = MEASURE_PERIODS * T
        if tau_periods > 0:
            ff = adapting_feedforward(ff, ff0, t_on, tau_periods * T)
        ramp = max(math.ceil(10 * tau_periods) * T, self.soft_start_time(doc))
        t_end = t_on + ramp + (_settle_periods(doc) + MEASURE_PERIODS) * T
        phases = (dataclasses.replace(off, t=0.0, assist=0.0, reset=False),
                  dataclasses.replace(off, t=t_on, assist=1.0, reset=True))
        windows = (Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end, omega=omega),
                   Window("before switch-on", t_on - MEASURE_PERIODS * T, t_on - 1e-6, omega=omega))
        sc = self._scenario(n=n, t_end=t_end, phases=phases, xp0=xp0, feedforward=ff, v_without=v_o,
                            feedforward_without=ff0, windows=windows, t_switch=t_on)
        sc.checks["adaptation_periods"] = float(tau_periods)  # the tau used: in thresholds, read by extra_metrics
        return sc

    def extra_metrics(self, run: ScenarioRun) -> dict:
        sc = run.scenario
        T = 2 * math.pi / sc.windows[0].omega
        tau = sc.checks["adaptation_periods"]
        span = switch_on_span_metrics(run.loop, sc, sc.windows[0].t0)
        first = switch_on_metrics(run.loop, sc)
        on = {**span, "t": sc.t_switch, "adaptation_time_constant": tau * T,
              "adaptation_time_constant_periods": tau,
              "soft_start": {"periods": self.soft_start_periods, "samples": self.soft_start_samples},
              "first_period": first}
        return {"switch_on": on, "switch_on_peak_force": first["switch_on_peak_force"],
                "switch_on_peak_ratio": first["switch_on_peak_ratio"]}

    def extra_failures(self, extra: dict, sc: Scenario) -> list[str]:
        lim, dev = sc.checks.get("switch_on_deviation_max"), extra["switch_on"]["peak_tracking_deviation"]
        if lim is None or dev <= lim:
            return []
        return [f"switch_on peak_tracking_deviation {dev:.3g} > {lim:g} of the amplitude"]


class SwitchOn(_SwitchOnScenario, _RIOScenario):
    """``switch_on``: the RIO switched on while the human tracks, the human's feedforward adapting gradually.

    The world of ``physical_load`` built from the design itself (so it applies to every
    1-DOF RIO design): the design's plant, human (6) and target ``z_d``, the plant starting
    on ``z_d`` and the human tracking alone (``v_d = v_o``, eq. 3) for 10 design periods;
    then the RIO is switched on, from its initial state (``<name>_init``: a firmware
    calls it when it enables the force, as the header says; ``Phase.reset``, as
    ``physical_load``), and its force applied.  Unlike ``physical_load`` the human does
    not drop ``u_d`` from the feedforward at once: ``v_d`` moves from ``v_o`` to
    ``v_o - u_d`` by a first-order adaptation, ``v_d = v_o - (1 - exp(-(t - t_on) / tau)) u_d``
    (:func:`~.signals.adapting_feedforward`), with ``tau`` = :data:`ADAPTATION_PERIODS`
    design periods.  That ``tau`` is an assumption, not a measurement: the seeds give no
    adaptation time (paper Fig. 11 shows only that the subject kept tracking after the
    switch at 40 s); motor adaptation to a new force field is known to take several
    movements (the fast process of Smith, Ghazizadeh and Shadmehr, PLoS Biol. 4(6) e179,
    2006), and one period makes the human 63 % adapted after one cycle and 95 % after
    three.  :meth:`build` takes another ``tau`` (0: at once, the ``physical_load`` human).

    The machine's force must grow the way the human sheds it: a controller that gives its
    full force at once meets a human still pushing ``v_o``, and the loop's small net
    damping, ``d - delta`` (3 % of ``d`` on the physical-load design: ``delta = 25``,
    ``d = 25.8``), makes every mismatch of the two many times larger in ``z``.  The generated soft start (``--soft-start``,
    docs/c_api.md) rises as ``1 - exp(-10 t / T_s)``: ``--soft-start 10``
    (:data:`cpgdesign.codegen.discrete.SOFT_START_PERIODS`) is matched to this human.

    The run lasts 10 ``tau`` after the switch (the adaptation done to ``e^-10``), the
    nominal settling and 10 periods measured.  Windows: ``last 10 periods`` (headline) and
    ``before switch-on``.  Extra metrics: ``switch_on``, the transient from the switch to
    the headline window (:func:`~.metrics.switch_on_span_metrics`: the peak tracking
    deviation relative to the amplitude, the force step at the switch and the largest per
    sample against the orbit's), the first period (:func:`~.metrics.switch_on_metrics`),
    the adaptation time constant and the soft start of the controller verified
    (:meth:`~.scenario_base.ScenarioDefinition.for_controller`).  Extra check:
    ``peak_tracking_deviation <= SWITCH_ON_DEVIATION_MAX`` (10 %).
    """

    name, kinds = "switch_on", ("rio",)
    description = ("design's plant, human and target; RIO switched on after 10 periods, the human's "
                   "feedforward adapting first order (tau = 1 period)")
    source = ("paper Sec. III-C3, Fig. 11 (RIO switched on while the human tracks); design.json plant, human, "
              "target; human adaptation time constant: an assumption (verification/scenarios_rio.py SwitchOn)")
    checks = _SwitchOnScenario.checks

    def world(self, doc: RIODesignDocument) -> tuple:
        (m, d, k), (alpha, beta), (a, omega, phase), ffs, _ = self.design_world(doc)
        xp0 = np.array([a * math.sin(phase), a * omega * math.cos(phase)])
        return 1, scalar_phase(0.0, m, d, k, alpha, beta), ffs, omega, xp0


# ----------------------------------------------------------------------------- RIO, n DOF
def multi_plant(doc: RIOModalDesignDocument) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``M, D, K`` of an n-DOF RIO design (see :class:`RIOModalNominal`; shapes checked by the document)."""
    return modal_plant(doc.M, doc.E, doc.omega_n, doc.rho)


class RIOModalNominal(ScenarioDefinition):
    """``nominal`` (n-DOF RIO): thesis sec. 2.5, Theorem 3.

    The plant (2.21) ``M z'' + D z' + K z = v + u`` of the design, rebuilt from
    design.json (``E' M E = I``, ``E' K E = diag(omega_n^2)``, so
    ``K = M E diag(omega_n^2) E' M`` and ``D = rho K``); the target ``z_d = E z_m`` of the
    modal targets (2.28) (``modal_target``); the open-loop human of Theorem 3,
    ``v = v_o - u_d`` with ``v_o = M z_d'' + D z_d' + K z_d`` (2.23) and
    ``u_d = M E u_m``, ``u_m,i`` the steady output of mode ``i``'s RIO on its modal target
    (the 1-DOF orbit of :func:`~cpgdesign.design.analysis.orbit.rio_orbit`, as
    :func:`cpgdesign.design.rio.modal.procedure.multi_orbit` builds it).  Perturbed start
    ``z(0) = z_d(0) + 0.2 a`` (``a`` the physical amplitudes), settled for
    ``closed_loop_floquet_max`` as the 1-DOF ``nominal`` and measured over the last 10
    periods.  An n-DOF RIO also has ``switch_on`` (:class:`RIOModalSwitchOn`).
    """

    name, kinds = "nominal", ("rio_modal",)
    description = "n-DOF plant rebuilt from the design's modal data (Theorem 3), open-loop human; perturbed start"
    source = ("thesis sec. 2.5, Theorem 3: design.json M, E, omega_n, rho, modal_target; "
              "open-loop human v = v_o - u_d")
    checks = TRACKING_CHECKS

    def build(self, doc: RIOModalDesignDocument) -> Scenario:
        M, D, K, (ff, v_without, ff0), omega, a_phys = modal_world(doc)
        T = 2 * math.pi / omega
        t_end = self.soft_start_time(doc) + (_settle_periods(doc) + MEASURE_PERIODS) * T
        z0, zd0, _ = (np.asarray(f, dtype=float).ravel() for f in ff(0.0))
        xp0 = np.concatenate([z0 + 0.2 * a_phys, zd0])
        return self._scenario(n=doc.n, t_end=t_end, phases=(Phase(t=0.0, M=M, D=D, K=K),), xp0=xp0, feedforward=ff,
                              v_without=v_without, feedforward_without=ff0,
                              windows=(Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end),))


def modal_world(doc: RIOModalDesignDocument) -> tuple:
    """The world of an n-DOF RIO design (:class:`RIOModalNominal`): plant, the open-loop human's feedforward, target.

    Parameters
    ----------
    doc : RIOModalDesignDocument

    Returns
    -------
    M, D, K : ndarray (n, n)
        The plant (2.21) (:func:`multi_plant`).
    feedforwards : tuple of casadi.Function
        ``feedforward`` (``gamma = v_o - u_d``), ``v_without`` (``v_o``) and
        ``feedforward_without`` (``gamma = v_o``), as :func:`~.signals.feedforward_functions`.
    omega : float
        The modal targets' frequency ``omega_d``.
    amplitude : ndarray (n,)
        The physical amplitudes ``|E (a_m e^{j phi_m})|`` of ``z_d``.
    """
    M, D, K = multi_plant(doc)
    E = np.asarray(doc.E, dtype=float)
    t = ca.SX.sym("t")
    tgt = doc.modal_target
    excited = np.asarray(tgt.excited, dtype=bool)
    par = {k: np.asarray(getattr(doc.params, k), dtype=float) for k in ("g", "h", "mu", "varpi")}
    zd, zdd, zddd, um = modal_feedforward(par, E, doc.omega_n, float(doc.rho), tgt.amplitude, tgt.phase,
                                          excited, float(doc.omega_d), t)
    Ed, Md, Dd, Kd = (ca.DM(x) for x in (E, M, D, K))
    v_o = ca.mtimes(Md, zddd) + ca.mtimes(Dd, zdd) + ca.mtimes(Kd, zd)
    u_d = ca.mtimes(ca.mtimes(Md, Ed), um)
    names = ["z_d", "zd_dot", "gamma"]
    ff = ca.Function("feedforward", [t], [zd, zdd, v_o - u_d], ["t"], names)
    ff0 = ca.Function("feedforward_without", [t], [zd, zdd, v_o], ["t"], names)
    v_without = ca.Function("v_without", [t], [v_o], ["t"], ["v_o"])
    amp, ph = np.asarray(tgt.amplitude, dtype=float), np.asarray(tgt.phase, dtype=float)
    a_phys = np.abs(E @ (np.where(excited, amp, 0.0) * np.exp(1j * ph)))
    return M, D, K, (ff, v_without, ff0), float(doc.omega_d), a_phys


class RIOModalSwitchOn(_SwitchOnScenario):
    """``switch_on`` (n-DOF RIO): :class:`SwitchOn` for the modal RIO of Theorem 3.

    The person switches on an n-DOF device too.  The world of :class:`RIOModalNominal`
    (:func:`modal_world`: the plant (2.21) rebuilt from design.json, ``z_d = E z_m``, the
    open-loop human of Theorem 3, ``v = v_d``) and the run of :class:`SwitchOn`: the plant
    starts on ``z_d`` and the human tracks alone (``v_d = v_o``, the force that moves the
    plant along ``z_d``) for 10 design periods ``2 pi / omega_d``, the controller stepped on
    the measured ``z`` with its output not applied; then it is initialised
    (``<name>_init``) and its force applied, and the human's feedforward adapts first order
    to ``v_o - u_d`` (``u_d = M E u_m``, the modes' steady forces) with ``tau`` =
    :data:`ADAPTATION_PERIODS` design periods.  The same windows, metrics and check
    (``peak_tracking_deviation <= SWITCH_ON_DEVIATION_MAX`` of the amplitude, per DOF the
    worst: :func:`~.metrics.tracking_deviation`) and, as every run, no step with a nonzero
    status.
    """

    name, kinds = "switch_on", ("rio_modal",)
    description = ("n-DOF plant and open-loop human of nominal (Theorem 3); RIO switched on after 10 periods, the "
                   "human's feedforward adapting first order (tau = 1 period)")
    source = ("thesis sec. 2.5, Theorem 3 (design.json M, E, omega_n, rho, modal_target); the RIO switched on while "
              "the human tracks as paper Sec. III-C3, Fig. 11; human adaptation time constant: an assumption "
              "(verification/scenarios_rio.py SwitchOn)")

    def world(self, doc: RIOModalDesignDocument) -> tuple:
        if not isinstance(doc, RIOModalDesignDocument):
            raise SpecError("--scenario switch_on: this definition is for an n-DOF RIO")
        M, D, K, ffs, omega, _ = modal_world(doc)
        z0, zd0, _ = (np.asarray(f, dtype=float).ravel() for f in ffs[0](0.0))
        return doc.n, Phase(t=0.0, M=M, D=D, K=K), ffs, omega, np.concatenate([z0, zd0])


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
