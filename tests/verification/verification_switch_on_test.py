"""The ``switch_on`` scenario on the physical-load design: the soft start against a human who adapts gradually.

Sources of the asserted numbers:

* the goal, a peak tracking deviation of at most 10 % of the amplitude after the switch, is
  issue 9's (:data:`~cpgdesign.verification.scenarios_rio.SWITCH_ON_DEVIATION_MAX`);
* the design's period ``2 pi / omega = 4 s`` (``target.omega = pi / 2``, paper Sec. III-C3's
  ``z_d = (pi/8) sin(pi t / 2)``) gives the adaptation time constant of one design period
  and the switch after 10 periods, at 40 s (paper Fig. 11's time);
* the soft start matched to that human is ``--soft-start 10``
  (:data:`cpgdesign.codegen.discrete.SOFT_START_PERIODS`, 10 time constants of its
  first-order rise), ``round(10 x 4 s / 1 ms)`` samples;
* before the switch the human alone on ``z = z_d`` applies ``v_o`` of eq. (3) exactly, so
  the deviation there is 0 to rounding (the plant starts on ``z_d``);
* the C in double is the toolkit's step bit for bit (``max_rel_error`` 0,
  ``tests/codegen/codegen_soft_start_test.py``).

``discretization_error`` compares the loop with the design's continuous-time loop, which
has no soft start: it is not asserted here (see docs/commands.md, ``switch_on``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.codegen.discrete import SOFT_START_PERIODS
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.documents import load_design
from cpgdesign.verification.build import read_manifest
from cpgdesign.verification.cosim import simulate_sampled
from cpgdesign.verification.drivers import HostController
from cpgdesign.verification.run import verify
from cpgdesign.verification.scenario_base import ScenarioRun
from cpgdesign.verification.scenarios import scenario_definition
from cpgdesign.verification.scenarios_rio import SWITCH_ON_DEVIATION_MAX

DESIGN = GENERATED / "physical_load" / "design.json"
PERIOD = 2 * math.pi / (math.pi / 2)  # s


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """verify --scenario switch_on on the physical-load design: the checked-in C (the default, the matched soft
    start) and one generated with --soft-start 0."""
    build = tmp_path_factory.mktemp("build")
    none = tmp_path_factory.mktemp("none") / "double"
    generate(DESIGN, none, CodegenSettings(soft_start=0.0))
    return {"soft": verify(GENERATED / "physical_load" / "double", scenario="switch_on", build_dir=build,
                           with_without=False),
            "none": verify(none, scenario="switch_on", build_dir=build, with_without=False),
            "none_dir": none}


def test_matched_soft_start_keeps_the_deviation_within_10_percent(runs):
    r = runs["soft"].report
    s = r["switch_on"]
    assert s["peak_tracking_deviation"] <= SWITCH_ON_DEVIATION_MAX
    assert r["failed"] == [] and r["pass"] is True, r["failed"]  # discretization_error too: the reference ramps
    # the applied force against the reference's, gated alike before the switch (was 1.0: the ungated reference)
    assert r["discretization_force_error"] < 0.05
    assert r["status_counts"]["nonzero_steps"] == 0 and r["max_rel_error"] == 0.0
    assert s["force_step"] == 0.0  # engage at the switch (the soft start again) and its first factor 1 - exp(0): no force step
    assert s["t"] == 10 * PERIOD == 40.0
    assert s["adaptation_time_constant"] == pytest.approx(PERIOD) and s["adaptation_time_constant_periods"] == 1.0
    assert s["soft_start"] == {"periods": SOFT_START_PERIODS, "samples": round(SOFT_START_PERIODS * PERIOD / 0.001)}
    assert r["thresholds"]["switch_on_deviation_max"] == SWITCH_ON_DEVIATION_MAX


def test_human_alone_before_the_switch_tracks_exactly(runs):
    res, sc = runs["soft"].loop, runs["soft"].scenario
    before = res.t < sc.t_switch
    zd, _, _ = sc.reference(res.t[before])
    assert np.all(res.u[before] == 0.0)
    assert np.abs(res.z[before] - zd).max() <= 1e-9 * (math.pi / 8)


def test_without_a_soft_start_the_gradual_human_fails_the_named_check(runs):
    r = runs["none"].report
    assert r["switch_on"]["soft_start"] == {"periods": 0.0, "samples": 0}
    assert r["switch_on"]["peak_tracking_deviation"] > SWITCH_ON_DEVIATION_MAX
    assert any(f.startswith("switch_on peak_tracking_deviation") for f in r["failed"]), r["failed"]


def test_without_soft_start_and_with_an_instant_human_the_check_fails_by_name(tmp_path):
    """The physical_load human (u_d dropped at once) and the C without a soft start."""
    doc = load_design(DESIGN)
    definition = scenario_definition("rio", "switch_on")
    sc = definition.build(doc, tau_periods=0.0)
    gen = tmp_path / "none"
    generate(DESIGN, gen, CodegenSettings(soft_start=0.0))
    c = HostController(read_manifest(gen), tmp_path)
    reinit, k = sc.reset_sample(0.001), [0]

    def step(z):
        if k[0] == reinit:
            c.init()
        k[0] += 1
        return c.step(z)

    res = simulate_sampled(sc, step, 0.001)
    extra = definition.extra_metrics(ScenarioRun(doc, sc, res, rerun=None))
    assert extra["switch_on"]["adaptation_time_constant_periods"] == 0.0
    assert extra["switch_on"]["peak_tracking_deviation"] > SWITCH_ON_DEVIATION_MAX
    failed = definition.extra_failures(extra, sc)
    assert len(failed) == 1 and failed[0].startswith("switch_on peak_tracking_deviation"), failed
