"""The seeds' scenarios with generated C in the loop: thesis Table 2.1, paper Fig. 2, thesis Fig. 3.3.

Sources of the asserted properties:

* thesis sec. 2.6, Fig. 2.5 text: "The desired oscillation z_d is successfully stabilized
  for both nominal and perturbed conditions ... The human effort is greatly reduced under
  the nominal condition ... After the perturbation in d, this is no longer the case, but
  some reduction of the human effort is still achieved with stability";
* paper Sec. II-B (Fig. 2): "With the linear control, the closed-loop system of (1) and
  u = delta z' ... is stable when delta < d but becomes unstable when delta > d.  With the
  RIO control, however, the free response of the closed-loop system of (1) and (7) is
  convergent for both cases" (delta = 9 and 11, d = 10);
* thesis sec. 3.6.2 (Fig. 3.3): the AHO re-entrains after the plant switches from
  (1, 2, 4) to (1, 5, 16); the force on the new natural oscillation is alpha omega d.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.commands import verify
from cpgdesign.verification.scenarios import build_scenario, paper_fig2_design


# ----------------------------------------------------------------------------- thesis Table 2.1
@pytest.fixture(scope="module")
def table_2_1(tmp_path_factory):
    return verify(GENERATED / "thesis_sec26" / "double", scenario="thesis_table_2_1",
                  build_dir=tmp_path_factory.mktemp("build"), with_without=False)


def test_table_2_1_schedule_is_the_thesis_table():
    doc = json.loads((GENERATED / "thesis_sec26" / "design.json").read_text())
    sc = build_scenario("thesis_table_2_1", doc)
    nominal, perturbed = sc.phases
    assert (nominal.t, nominal.D[0, 0], nominal.alpha, nominal.beta) == (0.0, 10.0, 0.0, 0.0)
    assert (perturbed.t, perturbed.D[0, 0], perturbed.alpha, perturbed.beta) == (30.0, 15.0, 3.0, 0.5)
    t = np.array([10.0, 37.5, 60.0])
    zd, _, _ = sc.reference(t)
    sigma = 0.5  # (37.5 - 30) / 15
    expected = [math.sin(20.0), (1 - sigma) * math.sin(75.0) + sigma * 2 * math.sin(45.0), 2 * math.sin(72.0)]
    np.testing.assert_allclose(zd[:, 0], expected, rtol=0, atol=1e-14)


def test_table_2_1_stabilizes_z_d_in_both_phases(table_2_1):
    r = table_2_1.report
    assert r["pass"] is True, r["failed"]
    for phase in ("nominal", "perturbed"):
        assert r["windows"][phase]["tracking_error"] <= 1e-3


def test_table_2_1_effort_greatly_reduced_nominal_some_reduction_perturbed(table_2_1):
    w = table_2_1.report["windows"]
    nominal, perturbed = w["nominal"]["effort_ratio"], w["perturbed"]["effort_ratio"]
    # nominal, delta = d = 10: the damping force is removed; what is left is (k - m w^2) z_d (eq. 4):
    # (1 - 4)^2 / ((1 - 4)^2 + (10 * 2)^2) = 9 / 409
    assert nominal == pytest.approx(9 / 409, rel=0.25)
    assert nominal < perturbed < 1.0


# ----------------------------------------------------------------------------- paper Fig. 2
@pytest.fixture(scope="module")
def fig2(tmp_path_factory):
    out = {}
    build = tmp_path_factory.mktemp("build")
    for delta in (9.0, 11.0):
        d = tmp_path_factory.mktemp(f"fig2_{int(delta)}")
        (d / "design.json").write_text(json.dumps(paper_fig2_design(delta)))
        generate(d / "design.json", d / "double", CodegenSettings(real="double"), force=True)
        out[delta] = verify(d / "double", scenario="paper_fig2", build_dir=build, with_without=False)
    return out


def test_fig2_gain_is_the_printed_formula():
    for delta in (9.0, 11.0):
        p = paper_fig2_design(delta)["params"]
        assert p["g"] == pytest.approx(delta * 1.01 * (25 - 1) / (4 * 0.5 * 5), rel=1e-15)


@pytest.mark.parametrize("delta", [9.0, 11.0])
def test_fig2_rio_free_response_converges(fig2, delta):
    r = fig2[delta].report
    assert r["pass"] is True, r["failed"]
    w = r["windows"]["last 10 periods"]
    assert w["settle_change"] <= 1e-3 and w["peak"] <= 10.0
    res = fig2[delta].loop
    late = res.t >= w["window"][0]
    early = res.t < 2 * math.pi
    if delta < 10.0:  # delta < d: net damping d - delta > 0 near rest: the loop comes to rest
        assert np.abs(res.z[late]).max() < 1e-2 * np.abs(res.z[early]).max()
    else:  # delta > d: rest is unstable, the bounded RIO force holds a steady oscillation
        assert np.abs(res.z[late]).max() > 0.1 * np.abs(res.z[early]).max()


def _linear_free_response(delta: float, t_end: float) -> np.ndarray:
    """m z'' + d z' + k z = u = delta z', (m, d, k) = (1, 10, 2), z(0) = 1 (scipy, independent)."""
    m, d, k = 1.0, 10.0, 2.0
    sol = solve_ivp(lambda t, x: [x[1], (-(d - delta) * x[1] - k * x[0]) / m], (0, t_end), [1.0, 0.0],
                    rtol=1e-10, atol=1e-12, dense_output=True)
    return sol.sol(np.linspace(t_end - 2 * math.pi, t_end, 200))[0]


def test_fig2_linear_compensator_diverges_for_delta_11_only(fig2):
    t_end = fig2[11.0].report["t_end"]
    # delta = 11 > d: roots of s^2 - s + 2 have real part +1/2: growth like e^{t/2}
    late11 = np.abs(_linear_free_response(11.0, t_end)).max()
    assert late11 > 1e20 and late11 == pytest.approx(math.exp(0.5 * t_end), rel=2.0)
    # delta = 9 < d: stable, like the RIO
    assert np.abs(_linear_free_response(9.0, t_end)).max() < 1e-3
    # the RIO with delta = 11 does not diverge (previous test) where the linear law does
    assert np.abs(fig2[11.0].loop.z).max() < 10.0


# ----------------------------------------------------------------------------- thesis Fig. 3.3
def test_fig33_default_u_max_covers_the_switch(tmp_path):
    """The default limit (2 x the largest orbit force over the plant and plant_schedule) leaves room after the switch."""
    doc = json.loads((GENERATED / "thesis_fig33" / "design.json").read_text())
    manifest = json.loads((GENERATED / "thesis_fig33" / "float" / "manifest.json").read_text())
    alpha = doc["params"]["amplitude"]
    needed = alpha * 4.0 * 5.0  # u = y1 y2 x2 on the orbit of (1, 5, 16): alpha * omega * d
    assert manifest["u_max"] == 2 * needed
    r = verify(GENERATED / "thesis_fig33" / "float", scenario="fig33", build_dir=tmp_path / "b",
               with_without=False).report
    assert r["pass"] is True, r["failed"]
    assert r["status_counts"]["SATURATED"] == 0
    for w in ("last 10 periods", "before t = 30"):
        assert r["windows"][w]["tracking_error"] <= 1e-2


def test_fig33_design_orbit_limit_saturates_after_the_switch(tmp_path):
    """A design.json without plant_schedule (older files) keeps 2 x the design orbit's force, below alpha omega d."""
    doc = json.loads((GENERATED / "thesis_fig33" / "design.json").read_text())
    del doc["plant"], doc["plant_schedule"]
    (tmp_path / "design.json").write_text(json.dumps(doc))
    generate(tmp_path / "design.json", tmp_path / "float", CodegenSettings(real="float"))
    manifest = json.loads((tmp_path / "float" / "manifest.json").read_text())
    needed = doc["params"]["amplitude"] * 4.0 * 5.0
    assert manifest["u_max"] < needed
    r = verify(tmp_path / "float", scenario="fig33", build_dir=tmp_path / "b", with_without=False).report
    assert r["pass"] is False
    assert r["status_counts"]["SATURATED"] > 0
    assert r["windows"]["before t = 30"]["tracking_error"] <= 1e-2  # fine before the switch


def test_fig33_entrains_both_plants_with_room_to_act(tmp_path):
    (tmp_path / "design.json").write_text((GENERATED / "thesis_fig33" / "design.json").read_text())
    generate(tmp_path / "design.json", tmp_path / "float", CodegenSettings(real="float", u_max=60.0))
    r = verify(tmp_path / "float", scenario="fig33", build_dir=tmp_path / "b", with_without=False).report
    assert r["pass"] is True, r["failed"]
    assert r["effort_ratio"] is None  # no human in an AHO scenario
    for w in ("last 10 periods", "before t = 30"):
        assert r["windows"][w]["tracking_error"] <= 1e-2
    # sampling shifts the autonomous oscillation's phase; the aligned error stays small
    assert r["discretization_error"] <= 0.05
