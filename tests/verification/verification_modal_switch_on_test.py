"""The ``switch_on`` scenario of the modal (n-DOF) RIO: the person switches on an n-DOF device too.

Sources of the asserted numbers:

* the scenario is the 1-DOF ``switch_on`` (verification/scenarios_rio.py ``SwitchOn``) in the world of the
  n-DOF ``nominal`` (Theorem 3: the plant rebuilt from design.json, ``z_d = E z_m``, the open-loop human
  ``v = v_d``): the switch after 10 design periods ``2 pi / omega_d`` (``omega_d = 2.5`` rad/s in
  design/spec/examples/two_dof_rayleigh.toml), the adaptation time constant of
  :data:`~cpgdesign.verification.scenarios_rio.ADAPTATION_PERIODS` periods, the goal of a peak tracking
  deviation of at most :data:`~cpgdesign.verification.scenarios_rio.SWITCH_ON_DEVIATION_MAX` of the amplitude
  (issue 9) and, as every verify run, no step with a nonzero status (issue 19: zero FAULT steps);
* the adaptation is first order, ``v_d = v_o - (1 - exp(-(t - t_on) / tau)) u_d``
  (:func:`~cpgdesign.verification.signals.adapting_feedforward`): the human's feedforward is ``v_o`` at the
  switch and ``v_o - u_d`` to ``exp(-10)`` ten ``tau`` later;
* before the switch the human alone on ``z = z_d`` applies ``v_o = M z_d'' + D z_d' + K z_d`` (2.23) exactly,
  so the plant, started on ``z_d``, stays on it to rounding.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.documents import load_design
from cpgdesign.design.errors import SpecError
from cpgdesign.verification.metrics import window_metrics
from cpgdesign.verification.run import _host_loop, _prepare
from cpgdesign.verification.scenario_base import ScenarioRun
from cpgdesign.verification.scenarios import build_scenario, scenario_definition, scenario_names
from cpgdesign.verification.scenarios_rio import (ADAPTATION_PERIODS, SWITCH_ON_DEVIATION_MAX, RIOModalSwitchOn,
                                                  multi_plant)
from cpgdesign.verification.settings import VerifySettings

DESIGN = GENERATED / "two_dof_rayleigh" / "design.json"
PERIOD = 2 * math.pi / 2.5  # s, omega_d of design/spec/examples/two_dof_rayleigh.toml


def test_switch_on_is_registered_for_the_modal_rio():
    assert "switch_on" in scenario_names("rio_modal")
    assert isinstance(scenario_definition("rio_modal", "switch_on"), RIOModalSwitchOn)
    with pytest.raises(SpecError, match="n-DOF RIO"):
        RIOModalSwitchOn().build(load_design(GENERATED / "physical_load" / "design.json"))


def test_the_modal_scenario_is_the_switch_on_of_the_nominal_world():
    doc = load_design(DESIGN)
    sc = build_scenario("switch_on", doc)
    M, D, K = multi_plant(doc)
    t_on = 10 * PERIOD
    assert sc.n == 2 and sc.t_switch == pytest.approx(t_on)
    assert [(p.t, p.assist, p.reset) for p in sc.phases] == [(0.0, 0.0, False), (pytest.approx(t_on), 1.0, True)]
    for p in sc.phases:
        np.testing.assert_array_equal(p.M, M)
        np.testing.assert_array_equal(p.D, D)
        np.testing.assert_array_equal(p.K, K)
        assert (p.alpha, p.beta) == (0.0, 0.0)  # Theorem 3's open-loop human
    zd, zdd, _ = (np.asarray(f, dtype=float).ravel() for f in sc.feedforward(0.0))
    np.testing.assert_array_equal(sc.xp0, np.concatenate([zd, zdd]))  # starts on z_d
    # the human's feedforward: v_o at the switch, v_o - u_d (to exp(-10)) ten tau later
    g_with = lambda t: np.asarray(build_scenario("nominal", doc).feedforward(t)[2], dtype=float).ravel()  # noqa: E731
    g_without = lambda t: np.asarray(sc.feedforward_without(t)[2], dtype=float).ravel()  # noqa: E731
    g = lambda t: np.asarray(sc.feedforward(t)[2], dtype=float).ravel()  # noqa: E731
    np.testing.assert_allclose(g(t_on), g_without(t_on), rtol=0, atol=1e-12)
    t10 = t_on + 10 * ADAPTATION_PERIODS * PERIOD
    ud = g_without(t10) - g_with(t10)
    np.testing.assert_allclose(g(t10), g_with(t10), rtol=0, atol=1.01 * math.exp(-10) * np.abs(ud).max())
    assert sc.checks["switch_on_deviation_max"] == SWITCH_ON_DEVIATION_MAX
    assert [w.name for w in sc.windows] == ["last 10 periods", "before switch-on"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The switch_on closed loop of the checked-in two_dof_rayleigh C (double, host) as verify builds and runs it
    (its inputs checked, the scenario for this controller's soft start), with the scenario's metrics and checks;
    the sanitizer, one-step and continuous-reference parts of verify are other tests' (about 12 s less)."""
    settings = VerifySettings(scenario="switch_on", build_dir=tmp_path_factory.mktemp("build"), with_without=False)
    setup = _prepare(GENERATED / "two_dof_rayleigh" / "double", settings, None)
    cl = _host_loop(setup, setup.scenario)
    sc, res = setup.scenario, cl.loop
    windows = {w.name: window_metrics(res, sc, w) for w in sc.windows}
    extra = setup.definition.extra_metrics(ScenarioRun(setup.design, sc, res, rerun=None))
    return {"setup": setup, "loop": res, "scenario": sc, "extra": extra,
            "failed": setup.definition.failures(sc, windows, extra)}


def test_modal_switch_on_runs_without_a_nonzero_status(run):
    setup, res = run["setup"], run["loop"]
    assert setup.design.controller == "rio_modal" and run["scenario"].name == "switch_on"
    assert np.count_nonzero(res.status) == 0, np.unique(res.status, return_counts=True)
    s = run["extra"]["switch_on"]
    assert s["t"] == pytest.approx(10 * PERIOD) and s["adaptation_time_constant"] == pytest.approx(PERIOD)
    assert s["soft_start"]["periods"] == setup.dc.envelope.soft_start_periods
    assert s["force_step"] == 0.0  # engage at the switch (the soft start again), its first factor 1 - exp(0) = 0


def test_modal_human_alone_before_the_switch_tracks_exactly(run):
    res, sc = run["loop"], run["scenario"]
    before = res.t < sc.t_switch
    zd, _, _ = sc.reference(res.t[before])
    assert np.all(res.u[before] == 0.0)
    assert np.abs(res.z[before] - zd).max() <= 1e-9 * np.abs(zd).max()


def test_modal_deviation_check_is_the_one_named(run):
    """The deviation check fails exactly when the measured deviation exceeds the goal, and by its name."""
    dev = run["extra"]["switch_on"]["peak_tracking_deviation"]
    named = [f for f in run["failed"] if f.startswith("switch_on peak_tracking_deviation")]
    assert bool(named) == (dev > SWITCH_ON_DEVIATION_MAX), (dev, run["failed"])


def test_modal_switch_on_passes(run):
    """The bundled two_dof_rayleigh C passes switch_on: forced-stable in both modes, its two_dof_rayleigh_engage
    keeps the state the RIO reached driven by the person's motion (from rest at the switch it failed, 0.156)."""
    assert run["setup"].manifest.engage_keeps_state
    assert run["failed"] == []
