"""The ``rig`` scenario: the physical-load experiment on a rig with what model (1) leaves out.

:class:`RigScenario` is :class:`~.scenarios_rio.PhysicalLoad` (paper Sec. III-C3, Fig. 11:
model (23), ``z_d = (pi/8) sin(pi t / 2)``, the design's human gains, the RIO switched on at
40 s from its initial state, measured over the last 10 periods; carried to the design's world as
``physical_load`` is, :func:`~.scenarios_rio.physical_load_world`) with the plant, the
actuator, the encoder and the computer of :mod:`.rig` (:class:`~.rig.RigSettings`, the
defaults or a ``[rig]`` table, ``verify --rig RIG.toml``).  The human is the idealised
human (6) of the rig (:mod:`.rig`, module notes): feedforward ``v_o - u_d`` with ``v_o``
the force that moves the rig along ``z_d`` and ``u_d`` the torque the rig applies on the
design orbit.  With every effect off (:meth:`~.rig.RigSettings.ideal`) it is
``physical_load``.

Its own metrics need the toolkit's discrete controller, so the run calls
:meth:`RigScenario.controller_metrics` with it: the prediction of the human's force
reduction next to the crude model's and the paper's, and the margin report
(:mod:`.rig_margins`), as ``verify.json`` ``rig``.
"""

from __future__ import annotations

import dataclasses
import math
from functools import lru_cache

import casadi as ca
import numpy as np

from cpgdesign.design.analysis.orbit import rio_orbit

from .cosim import Phase, Scenario, Window
from .metrics import switch_on_metrics
from .rig import RigModel, RigPlant, RigSettings, load_rig
from .scenario_base import MEASURE_PERIODS, TRACKING_CHECKS, ScenarioRun
from .scenarios_rio import _RIOScenario, _settle_periods, physical_load_world
from .signals import feedforward_functions, fourier_series, scalar_phase

__all__ = ["RigScenario", "DEFAULT_DT", "TARGET"]

#: The controller's sample time when the run does not give it (codegen's default, 1 ms).
DEFAULT_DT = 0.001

#: Paper Sec. III-C3: ``z_d = (pi/8) sin(pi t / 2)``: amplitude (rad) and frequency (rad/s) (the run takes the
#: design's own, :func:`~.scenarios_rio.physical_load_world`: these for the bundled physical_load design).
TARGET = (math.pi / 8, math.pi / 2)

#: RK4 steps per period of the design orbit whose force ``u_d`` the human relies on (as ``physical_load``).
ORBIT_STEPS = 1024


@lru_cache(maxsize=16)
def _orbit_force(g: float, h: float, mu: float, varpi: float, a: float, omega: float) -> np.ndarray:
    """The RIO's steady output ``u_d`` on ``z_d`` over one period (:data:`ORBIT_STEPS` samples)."""
    return rio_orbit(h, mu, varpi, a, omega, steps=ORBIT_STEPS).u_d(g)[:-1]


def _filtered(samples: np.ndarray, omega: float, response) -> np.ndarray:
    """A periodic signal's samples passed through ``response(s)`` harmonic by harmonic (steady state)."""
    c = np.fft.rfft(samples)
    jw = 1j * omega * np.arange(c.size)
    return np.fft.irfft(c * np.array([response(s) for s in jw]), samples.size)


class RigScenario(_RIOScenario):
    """``rig``: ``physical_load`` with the rig's effects (module notes).

    Parameters
    ----------
    settings : RigSettings, optional
        Default: the stated defaults.
    dt : float
        The controller's sample time (the computation delay is ``delay_samples dt``).
    """

    name = "rig"
    description = ("physical_load on the rig: actuator lag, computation delay, encoder, noise, Coulomb friction, "
                   "optional higher-order plant (paper Fig. 10, Appendix C); margin report")
    source = ("paper Sec. III-C3, Figs. 10-11, Appendix C (physical-load experiment: ~3 N m left, ~62 % reduction); "
              "[rig] defaults of docs/commands.md")
    checks = {**TRACKING_CHECKS, "effort_windows": ("last 10 periods",)}

    def __init__(self, settings: RigSettings | None = None, dt: float = DEFAULT_DT):
        self.settings = RigSettings() if settings is None else settings
        self.dt = float(dt)

    def configured(self, verify_settings, dt: float) -> "RigScenario":
        """This scenario for a run: ``verify_settings.rig`` (a TOML file's ``[rig]`` table) and the sample time."""
        rs = self.settings if verify_settings.rig is None else load_rig(verify_settings.rig)
        return RigScenario(rs, dt)

    def build(self, doc, settings: RigSettings | None = None, assist_on: bool = False,
              reference: bool = True) -> Scenario:
        """The scenario for the design ``doc``.

        Parameters
        ----------
        doc : RIODesignDocument
        settings : RigSettings, optional
            Instead of this definition's.
        assist_on : bool
            The controller on from ``t = 0`` (no switch-on; the margin runs).
        reference : bool
            Also build the crude model's scenario (every effect off, model (1): ``physical_load``) as
            ``rig.reference``, the loop ``discretization_error`` and the crude prediction are taken on.
        """
        par = self.params(doc)
        rs = self.settings if settings is None else settings
        alpha, beta = doc.human.alpha, doc.human.beta
        w, t_on = physical_load_world(doc)  # physical_load's world carried to the design's (the paper's for its design)
        m, d, k, a, omega = w.m, w.d, w.k, w.a, w.omega
        if rs.plant is None:
            plant = RigPlant.model1(m, d, k)
            xp0 = np.array([0.0, a * omega])  # as physical_load: on z_d (z, z')
        else:
            plant = RigPlant.transfer_function(*rs.plant, rs.plant_source)
            v_lin = a / plant.response(1j * omega)  # z_d = Im(a e^{j w t}): the linear force Im(V e^{j w t})
            xp0 = np.imag(np.linalg.solve(1j * omega * np.eye(plant.n) - plant.A, plant.B) * v_lin)
        rig = RigModel(rs, plant, xp0, period=2 * math.pi / omega)
        ud = _orbit_force(par["g"], par["h"], par["mu"], par["varpi"], a, omega)
        if rig.lag or rs.delay_samples:
            ud = _filtered(ud, omega, lambda s: rig.actuator_response(s, self.dt))
        u_d = fourier_series(ud, omega)
        inv = 1.0 / plant.response(1j * omega)

        def ff(t):
            sin, cos, tanh = (ca.sin, ca.cos, ca.tanh) if isinstance(t, (ca.SX, ca.MX)) else (np.sin, np.cos, np.tanh)
            th = omega * t
            zd, zdd, zddd = a * sin(th), a * omega * cos(th), -a * omega**2 * sin(th)
            if rs.plant is None:
                v_o = m * zddd + d * zdd + k * zd  # eq. (3), as physical_load
            else:
                v_o = a * (inv.imag * cos(th) + inv.real * sin(th))  # Im(a P(jw)^-1 e^{j w t})
            if rs.friction > 0:
                v_o = v_o + rs.friction * tanh(zdd / rs.friction_width)
            ud_t = u_d(t)
            return zd, zdd, v_o - ud_t - alpha * zdd - beta * zd, v_o, ud_t

        feed, v_o, feed0 = feedforward_functions(ff)
        T = 2 * math.pi / omega
        on = scalar_phase(0.0, m, d, k, alpha, beta)
        if assist_on:
            phases = (Phase(t=0.0, M=on.M, D=on.D, K=on.K, alpha=on.alpha, beta=on.beta, assist=1.0),)
            t_end, switch = self.soft_start_time(doc) + (_settle_periods(doc) + MEASURE_PERIODS) * T, None
        else:
            phases = (Phase(t=0.0, M=on.M, D=on.D, K=on.K, alpha=on.alpha, beta=on.beta, assist=0.0),
                      Phase(t=t_on, M=on.M, D=on.D, K=on.K, alpha=on.alpha, beta=on.beta, assist=1.0,
                            reset=True))
            t_end = t_on + self.soft_start_time(doc) + (_settle_periods(doc) + MEASURE_PERIODS) * T
            switch = t_on
        windows = (Window("last 10 periods", t_end - MEASURE_PERIODS * T, t_end, omega=omega),)
        if switch is not None:
            windows += (Window("before switch-on", t_on - MEASURE_PERIODS * T, t_on - 1e-6, omega=omega),)
        if reference and rs != RigSettings.ideal():
            rig.reference = self.build(doc, RigSettings.ideal(), assist_on=assist_on, reference=False)
        return self._scenario(n=1, t_end=t_end, phases=phases, xp0=np.array([0.0, a * omega]),
                              feedforward=feed, v_without=v_o, feedforward_without=feed0, windows=windows,
                              t_switch=switch, rig=rig)

    def extra_metrics(self, run: ScenarioRun) -> dict:
        on = switch_on_metrics(run.loop, run.scenario)
        return {"switch_on": on, "switch_on_peak_force": on["switch_on_peak_force"],
                "switch_on_peak_ratio": on["switch_on_peak_ratio"]}

    def controller_metrics(self, run: ScenarioRun, dc) -> tuple[dict, list[str]]:
        """``verify.json`` ``rig`` (:func:`~.rig_margins.rig_report`) and its failed checks.

        Parameters
        ----------
        run : ScenarioRun
            The rig run with the generated C (``rerun`` closes another scenario with it).
        dc : DiscreteController
            The toolkit's controller of the same C (the margin search runs it).
        """
        from .rig_margins import rig_report

        return rig_report(self, run, dc)

    def variant(self, **changes) -> "RigScenario":
        """This definition with some settings changed."""
        return RigScenario(dataclasses.replace(self.settings, **changes), self.dt)
