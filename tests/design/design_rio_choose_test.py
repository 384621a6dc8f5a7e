"""The toolkit chooses the RIO values a spec leaves out (design/rio/choose.py), and says what would pass.

Sources of the asserted numbers:

* the reference design of issue 19: ``delta = 0.9 (d - alpha)`` at ``varpi = 10 omega_d``, designed here by
  the ordinary procedure; the choice must reach at least 0.9 of its ``delta`` when it verifies and its
  switch-on transient passes;
* (16), (17) in closed form (paper Theorem 2), evaluated here independently of the design layer;
* the switch_on scenario on the generated C (``cpgdesign verify --scenario switch_on``) for the
  continuous switch-on model, and its zero status counts for a chosen design's C.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cpgdesign.design.errors import NoDesignError
from cpgdesign.design.analysis.sample_map import steady_tracking_error
from cpgdesign.design.models.sampled_world import TRACKING_MAX
from cpgdesign.design.rio.choose import (DELTA_CAP, SWITCH_ON_SAFETY, TARGET_DT, TRACKING_SAFETY, choose_rio,
                                         needs_choice)
from cpgdesign.design.rio.design import design_rio
from cpgdesign.design.rio.hints import varpi_ranges_17
from cpgdesign.design.rio.switch_on import DEVIATION_MAX, engage_keeps_state, switch_on_deviation
from cpgdesign.design.spec.parse import parse_spec

#: Issue 19's first-time user: m = 0.5, d = 8, k = 20, 0.3 sin 2t, alpha = 1, beta = -2.
FIRST_TIME = dict(name="first_time", plant=dict(m=0.5, d=8.0, k=20.0), target=dict(amplitude=0.3, omega=2.0),
                  human=dict(alpha=1.0, beta=-2.0))


def _spec(data, **rio):
    return parse_spec(dict(data, **({"rio": rio} if rio else {})), source="test")


def _reference(data, delta=None, varpis=(5.0, 10.0, 20.0, 30.0)):
    """Issue 19's simple reference search: ``delta = 0.9 (d - alpha)`` (or ``delta``) at the first ``varpi / omega_d``
    of ``varpis`` where the ordinary procedure verifies it; returns ``(design, switch-on model)`` or ``(None, None)``."""
    p, hu, tg = data["plant"], data["human"], data["target"]
    delta = 0.9 * (p["d"] - hu["alpha"]) if delta is None else delta
    for ratio in varpis:
        try:
            des = design_rio(_spec(data, delta=delta, varpi=ratio * tg["omega"]), limits=False)
        except Exception:  # too fast for the RK4 steps, no orbit: not a reference
            continue
        if des.verified:
            on = switch_on_deviation(p["m"], p["d"], p["k"], hu["alpha"], hu["beta"], tg["amplitude"], tg["omega"],
                                     des.g, des.h, des.mu, ratio * tg["omega"],
                                     keeps_state=engage_keeps_state(des.orbit.forced_floquet_max))
            return des, on
    return None, None


@pytest.fixture(scope="module")
def first_time():
    return choose_rio(_spec(FIRST_TIME))


def test_a_spec_without_rio_is_a_rio_spec_with_everything_chosen():
    spec = _spec(FIRST_TIME)
    assert spec.rio is not None and needs_choice(spec)
    assert not needs_choice(_spec(FIRST_TIME, delta=6.0, varpi=20.0))


def test_first_time_user_gets_a_verified_design_at_least_as_good_as_the_reference(first_time):
    des = first_time.design
    assert des.verified and des.damping[2] <= 0.1
    ref, on = _reference(FIRST_TIME, delta=6.0, varpis=(10.0,))  # the working guess: delta 6, varpi 20
    assert ref is not None and ref.verified
    assert first_time.delta >= 0.9 * ref.spec.rio.delta  # issue 19's bar
    assert first_time.delta <= DELTA_CAP * FIRST_TIME["plant"]["d"]
    # the record: each chosen value, how, the binding constraint; the search's candidates
    for key in ("delta", "varpi"):
        assert des.choices[key]["source"] == "chosen" and des.choices[key]["binding"]
    doc = des.to_dict()
    assert doc["choice"]["candidates"] and doc["switch_on"]["passes"] is True
    # (17) holds at the choice, computed here in closed form
    d_alpha, k_beta = 8.0 - 1.0, (20.0 + 2.0) / 0.5
    w2, v2 = 4.0, first_time.varpi**2
    ratio = (w2 - v2) / (k_beta - v2)
    assert 0 < ratio < d_alpha / first_time.delta


def test_the_choice_is_what_rio_design_gives_at_those_values(first_time):
    again = design_rio(_spec(FIRST_TIME, delta=first_time.delta, varpi=first_time.varpi,
                             floquet_margin=first_time.margin), limits=False)
    assert again.h == first_time.design.h and again.mu == first_time.design.mu
    np.testing.assert_allclose(again.floquet.floquet_max, first_time.design.floquet.floquet_max, rtol=1e-9)


def test_a_given_value_is_held_fixed():
    ch = choose_rio(_spec(FIRST_TIME, varpi=30.0))
    assert ch.varpi == 30.0 and ch.design.choices["delta"]["source"] == "chosen"
    assert "varpi" not in ch.design.choices or ch.design.choices["varpi"]["source"] != "chosen"


def test_no_choice_meets_16_names_it_and_the_largest_alpha(run_cli, write_spec, tmp_path):
    data = dict(FIRST_TIME, human=dict(alpha=9.0, beta=-2.0))
    with pytest.raises(NoDesignError, match=r"\(16\).*largest alpha: 8"):
        choose_rio(_spec(data))
    path = write_spec('name = "x"\n[plant]\nm = 0.5\nd = 8.0\nk = 20.0\n[target]\namplitude = 0.3\nomega = 2.0\n'
                      '[human]\nalpha = 9.0\nbeta = -2.0\n')
    res = run_cli("rio", "design", path, "--out", tmp_path / "o")
    assert res.status == 3 and "(16)" in res.err and not (tmp_path / "o").exists()


def test_a_failed_17_says_which_varpi_and_delta_would_pass():
    des = design_rio(_spec(FIRST_TIME, delta=6.0, varpi=10.0), limits=False)
    assert des.failed == ["eq17"]
    hint = des.hints["eq17"]
    # largest delta at varpi = 10: (d - alpha) / ratio_17, closed form
    ratio = (4.0 - 100.0) / (44.0 - 100.0)
    assert hint["largest_delta"] == pytest.approx(7.0 / ratio, rel=1e-12)
    # the varpi ranges at delta = 6: their inner ends solve ratio_17(varpi) = r = 7 / 6 (to the grid's step)
    lo = [r_[0] for r_ in hint["varpi_ranges"] if r_[0] is not None][0]
    r = 7.0 / 6.0
    exact = math.sqrt((r * 44.0 - 4.0) / (r - 1.0))  # (4 - v^2) = r (44 - v^2)
    assert lo == pytest.approx(exact, rel=1e-3)
    assert varpi_ranges_17(2.0, math.sqrt(44.0), r)[0][1] == pytest.approx(2.0, rel=1e-3)  # below omega_d


def test_the_switch_on_model_agrees_with_the_scenario_on_the_generated_c(tmp_path):
    """The continuous model against ``verify --scenario switch_on`` on the shipped C of two bundled designs."""
    from cpgdesign.codegen.regenerate import GENERATED
    from cpgdesign.verification import verify

    for example in ("physical_load", "thesis_sec26"):
        doc = json.loads((GENERATED / example / "design.json").read_text())
        p, pl, hu, tg = doc["params"], doc["plant"], doc["human"], doc["target"]
        keeps = engage_keeps_state(doc["forced_floquet_max"])
        assert keeps == (example == "thesis_sec26")  # forced multipliers 1.037 and 0.842 (design.json)
        model = switch_on_deviation(pl["m"], pl["d"], pl["k"], hu["alpha"], hu["beta"], tg["amplitude"],
                                    tg["omega"], p["g"], p["h"], p["mu"], p["varpi"], keeps_state=keeps)
        res = verify(GENERATED / example / "double", scenario="switch_on", build_dir=tmp_path / example)
        c = res.document.to_dict()["switch_on"]["peak_tracking_deviation"]
        assert model["peak_tracking_deviation"] == pytest.approx(c, rel=0.05, abs=2e-3)


def test_a_chosen_design_passes_switch_on_in_c_with_no_status_bit(first_time, tmp_path):
    from cpgdesign.codegen import generate
    from cpgdesign.verification import verify

    generate(first_time.design.document(), tmp_path / "c")
    for scenario in ("nominal", "switch_on"):
        res = verify(tmp_path / "c", scenario=scenario, build_dir=tmp_path / "b")
        doc = res.document.to_dict()
        assert doc["pass"] is True, doc["failed"]
        assert doc["status_counts"]["nonzero_steps"] == 0 and doc["status_counts"]["FAULT"] == 0


#: Loads hypothesis found for the choice (issue 19): light damping, no stiffness, a person who stiffens the hand
#: (beta < 0) at omega_d = 1; the first two used up the tries on low varpi before the ranking changed.
LIGHT_LOADS = [dict(m=1.0, d=1.0, k=0.0, a=0.5, w=1.0, af=0.0, beta=-2.0),
               dict(m=0.5, d=1.0, k=0.0, a=0.5, w=1.0, af=0.0, beta=-2.5)]


#: A heavily damped light load (hypothesis's draw in a sweep of random loads): the largest feasible delta (24.3,
#: net damping d - alpha - delta = 0.65) passed every continuous check, but its C at 1 ms tracked 1.0016e-3 in
#: verify --scenario nominal (the limit 1e-3): the force a sample late. The choice now ladders delta down.
HEAVY_DAMPING = dict(m=0.8427, d=25.58, k=0.0, a=0.2412, w=2.234, af=0.63 / 25.58, beta=-0.72)


def _random_load(m, d, k, a, w, af, beta):
    return dict(name="rand", plant=dict(m=m, d=d, k=k), target=dict(amplitude=a, omega=w),
                human=dict(alpha=af * d, beta=beta))


# derandomized: the same drawn loads on every machine (a choice runs 10-40 s; the draws a run may add are the
# benchmarks' and the held-out loads' job, not CI's)
@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=st.floats(0.2, 5.0), d=st.floats(1.0, 30.0), k=st.sampled_from([0.0, 2.0, 20.0]),
       a=st.floats(0.1, 0.8), w=st.floats(0.5, 4.0), af=st.floats(0.0, 0.3), beta=st.floats(-3.0, -0.1))
@example(**LIGHT_LOADS[0])
@example(**HEAVY_DAMPING)
def test_random_new_loads_get_a_design_that_survives_switch_on(m, d, k, a, w, af, beta):
    """(16) holds for every drawn load (beta < 0 <= k, alpha <= 0.3 d): the choice must give a verified design
    whose continuous switch-on transient (the C's engage policy) passes with the choice's safety factor."""
    ch = choose_rio(_spec(_random_load(m, d, k, a, w, af, beta)))
    des = ch.design
    assert des.verified and des.damping[2] <= 0.1
    assert ch.delta <= DELTA_CAP * d * (1 + 1e-12)
    on = switch_on_deviation(m, d, k, af * d, beta, a, w, des.g, des.h, des.mu, ch.varpi,
                             keeps_state=engage_keeps_state(des.orbit.forced_floquet_max))
    assert on["peak_tracking_deviation"] <= SWITCH_ON_SAFETY * DEVIATION_MAX
    # the sampled loop's steady tracking at 1 ms, recomputed here from the design document
    te = steady_tracking_error(des.document(), TARGET_DT)
    assert te == des.sampled_tracking["tracking_error"] and te <= TRACKING_SAFETY * TRACKING_MAX


def test_the_choice_reaches_0_9_of_the_reference_on_a_light_load():
    """Issue 19's criterion on the light load where the choice once stopped at delta 0.697 (varpi 2.2): the Theorem 1
    error at the edge of the feasible set (0.63 at delta 0.947, varpi 4.54) is now retried at a slightly smaller delta."""
    data = _random_load(**LIGHT_LOADS[0])
    ch = choose_rio(_spec(data))
    ref, ref_on = _reference(data)
    assert ref is not None and ref_on["passes"] and ref.damping[2] <= 0.1
    assert ch.delta >= 0.9 * ref.spec.rio.delta


#: A Rayleigh 2-DOF load not bundled (D = 0.5 K), no [rio]: mode 1's own switch-on (7.6 % of its amplitude) passes,
#: but DOF 2 sees E_21 of it against its small amplitude: the generated C measured 12.1 % before the modes were
#: fitted to the per-DOF bound.
TWO_DOF = dict(name="two_new", plant=dict(M=[[1.5, 0.3], [0.3, 0.8]], D=[[3.0, -0.6], [-0.6, 1.6]],
                                          K=[[6.0, -1.2], [-1.2, 3.2]]),
               target=dict(amplitude=[0.25, 0.15], phase=[0.0, 0.7], omega=1.8))


def test_a_modal_choice_passes_switch_on_per_dof_in_c(tmp_path):
    """Each mode chosen, the per-DOF bound of their switch-on transients within the choice's limit, and the
    generated C's switch_on scenario (every DOF against its own amplitude) passing with no status bit."""
    from cpgdesign.codegen import generate
    from cpgdesign.design.rio.modal.procedure import design_multi
    from cpgdesign.design.rio.modal.modes import dof_switch_on_deviation
    from cpgdesign.verification import verify

    des = design_multi(_spec(TWO_DOF))
    assert des.verified and all(m.choice is not None for m in des.modes)
    bound, _ = dof_switch_on_deviation(des.modes, des.modal.E, TWO_DOF["target"]["amplitude"], 1.8)
    assert bound.max() <= SWITCH_ON_SAFETY * DEVIATION_MAX
    generate(des.document(), tmp_path / "c")
    res = verify(tmp_path / "c", scenario="switch_on", build_dir=tmp_path / "b").document.to_dict()
    assert res["pass"] is True, res["failed"]
    assert res["status_counts"]["nonzero_steps"] == 0
    assert res["switch_on"]["peak_tracking_deviation"] <= bound.max() * 1.05  # the bound holds on the C (5 %: dt)


@pytest.mark.parametrize("keeps_state", [False, True])
def test_the_switch_on_run_is_the_loop_of_single_rk4_steps(keeps_state):
    """``switch_on_deviation`` runs a period of steps per call: the peak is that of the plain loop of single steps of
    the same step function, computed here, bit for bit (physical_load's plant, a gain past the limit so the peak is
    large, two periods)."""
    from cpgdesign.design.models.feedforward import fourier_series
    from cpgdesign.design.analysis.orbit import rio_orbit
    from cpgdesign.design.rio import switch_on as so

    m, d, k, alpha, beta, a, w, g, h, mu, varpi = 1.18, 25.8, 0.0, 0.0, -1.0, 0.3, 1.5708, 40.0, 2.0, 1.001, 10.0
    T = 2 * math.pi / w
    orb = rio_orbit(h, mu, varpi, a, w, steps=so.STEPS)
    u_d = fourier_series(np.asarray(orb.u_d(g), dtype=float)[:-1], w)
    dt = T / so.STEPS
    step = so._step_function(u_d, m, d, k, alpha, beta, g, h, mu, varpi, a, w, dt)
    x = np.array([0.0, a * w, 0.0, 0.0, 0.0, 0.0])
    if keeps_state:
        for j in range(so.BEFORE_PERIODS * so.STEPS):
            x = np.asarray(step(x, j * dt, 0.0), dtype=float).ravel()
        x[:2] = (0.0, a * w)
    peak = 0.0
    for j in range(2 * so.STEPS):
        x = np.asarray(step(x, j * dt, 1.0), dtype=float).ravel()
        peak = max(peak, abs(x[0] - a * math.sin(w * ((j + 1) * dt))) / a)
    res = so.switch_on_deviation(m, d, k, alpha, beta, a, w, g, h, mu, varpi, periods=2, keeps_state=keeps_state)
    assert res["peak_tracking_deviation"] == peak and res["periods"] == 2
