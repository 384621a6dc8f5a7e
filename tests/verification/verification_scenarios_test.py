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

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from cpgdesign.codegen import CodegenSettings, discrete_controller, generate
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.verification.run import verify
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


def _only_the_certificate_records_fail(r: dict) -> bool:
    """The paper's Fig. 2 designs are generated with --force (no human, no certificate): verify fails them on
    the manifest's records alone (``design.verified``, ``sampled_certified``), every loop check passing."""
    return r["pass"] is False and bool(r["failed"]) and all(f.startswith("manifest: ") for f in r["failed"])


@pytest.mark.parametrize("delta", [9.0, 11.0])
def test_fig2_rio_free_response_converges(fig2, delta):
    r = fig2[delta].report
    assert _only_the_certificate_records_fail(r), r["failed"]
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


def test_fig33_is_refused_for_a_design_whose_envelope_has_no_schedule(tmp_path):
    """A design.json without plant_schedule (older files) keeps 2 x the design orbit's force, below alpha omega d
    after Fig. 3.3's switch: the C saturated there (measured before the scenario ran the design's own schedule), so
    fig33 refuses such a design by name (exit 2) instead of running it outside its envelope."""
    from cpgdesign.design.errors import SpecError

    doc = json.loads((GENERATED / "thesis_fig33" / "design.json").read_text())
    del doc["plant"], doc["plant_schedule"]
    (tmp_path / "design.json").write_text(json.dumps(doc))
    generate(tmp_path / "design.json", tmp_path / "float", CodegenSettings(real="float"))
    manifest = json.loads((tmp_path / "float" / "manifest.json").read_text())
    needed = doc["params"]["amplitude"] * 4.0 * 5.0
    assert manifest["u_max"] < needed
    with pytest.raises(SpecError, match=r"plant_schedule"):
        verify(tmp_path / "float", scenario="fig33", build_dir=tmp_path / "b", with_without=False)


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


# ----------------------------------------------------------------------------- Fig. 2, float on the target
needs_qemu = pytest.mark.requires_tools("arm-none-eabi-gcc", "qemu-system-arm")


def test_fig2_delta9_rio_alone_is_unstable_at_rest():
    """Why an open-loop replay cannot measure the C here: the RIO with mu > 1 is unstable alone at z = 0."""
    dc = discrete_controller(paper_fig2_design(9.0), CodegenSettings(real="float"))
    x, z = ca.SX.sym("x", dc.nx), ca.SX.sym("z", dc.nz)
    A = np.asarray(ca.Function("A", [x, z], [ca.jacobian(dc.continuous.f(x, z), x)])(np.zeros(dc.nx), 0.0))
    assert np.linalg.eigvals(A).real.max() > 0


@needs_qemu
def test_fig2_delta9_float_on_qemu_loop_passes_with_the_one_step_error(tmp_path):
    (tmp_path / "design.json").write_text(json.dumps(paper_fig2_design(9.0)))
    generate(tmp_path / "design.json", tmp_path / "float", CodegenSettings(real="float"), force=True)
    r = verify(tmp_path / "float", target="qemu-cortex-m4", scenario="paper_fig2", build_dir=tmp_path / "b",
               with_without=False).report
    assert _only_the_certificate_records_fail(r), r["failed"]
    n = discrete_controller(paper_fig2_design(9.0), CodegenSettings(real="float")).step_function.n_instructions()
    assert 2.0**-24 < r["max_rel_error"] <= n * 2.0**-24  # one float step from the target's own state
    # the open-loop replay amplifies that rounding (the RIO alone is unstable at rest, test above)
    assert r["replay_rel_error"] > 100 * r["max_rel_error"]


# ----------------------------------------------------------------------------- n-DOF RIO (Theorem 3)
@pytest.fixture(scope="module")
def two_dof(tmp_path_factory):
    """``two_dof[real, target]``: the verify result, computed once on first use (so the QEMU run
    happens only in the tests marked as needing QEMU)."""
    build = tmp_path_factory.mktemp("build")

    class _Runs(dict):
        def __missing__(self, key):
            real, target = key
            self[key] = verify(GENERATED / "two_dof_rayleigh" / real, target=target, build_dir=build,
                               with_without=False)
            return self[key]

    return _Runs()


def test_two_dof_scenario_plant_and_target_are_the_spec():
    """M, D, K and z_d rebuilt from design.json equal design/spec/examples/two_dof_rayleigh.toml."""
    import tomllib

    from cpgdesign.codegen.regenerate import SPECS

    spec = tomllib.loads((SPECS / "two_dof_rayleigh.toml").read_text())
    doc = json.loads((GENERATED / "two_dof_rayleigh" / "design.json").read_text())
    sc = build_scenario(None, doc)
    ph = sc.phases[0]
    for key in "MDK":
        np.testing.assert_allclose(getattr(ph, key), spec["plant"][key], rtol=0, atol=1e-12)
    a, b, w = (np.asarray(spec["target"][k], dtype=float) for k in ("amplitude", "phase", "omega"))
    t = np.array([0.0, 0.3, 1.7])
    zd, _, _ = sc.reference(t)
    np.testing.assert_allclose(zd, a * np.sin(w * t[:, None] + b), rtol=0, atol=1e-12)


@pytest.mark.parametrize("key", [("double", "host"), ("float", "host"),
                                 pytest.param(("float", "qemu-cortex-m4"), marks=needs_qemu)], ids="-".join)
def test_two_dof_nominal_passes(two_dof, key):
    r = two_dof[key].report
    assert r["pass"] is True, r["failed"]
    assert r["tracking_error"] <= 1e-3 and r["effort_ratio"] < 1.0


def test_two_dof_power_ratio_is_the_design_layers(two_dof):
    """Theorem 3: mean human power along z_d with the RIO over without, from design.json's power check.

    design.json ``power`` is computed by the design layer on the periodic solution (not on
    the C loop): ``mean_human_with_rio / mean_open``.
    """
    p = json.loads((GENERATED / "two_dof_rayleigh" / "design.json").read_text())["power"]
    r = two_dof["double", "host"].report
    assert 0 < r["power_ratio"] < 1
    assert r["power_ratio"] == pytest.approx(p["mean_human_with_rio"] / p["mean_open"], rel=1e-3)


@needs_qemu
def test_two_dof_qemu_float_matches_host(two_dof):
    rq, rh = two_dof["float", "qemu-cortex-m4"].report, two_dof["float", "host"].report
    assert rq["qemu"]["loop_consistency"] <= 1e-4
    assert rq["tracking_error"] == pytest.approx(rh["tracking_error"], rel=1e-3)
    assert rq["discretization_error"] == pytest.approx(rh["discretization_error"], rel=1e-3)


# ----------------------------------------------------------------------------- physical load, switch-on (Fig. 11)
@pytest.fixture(scope="module")
def physical_load(tmp_path_factory):
    return verify(GENERATED / "physical_load" / "double", scenario="physical_load",
                  build_dir=tmp_path_factory.mktemp("build"), with_without=False)


def test_physical_load_switches_on_at_40s(physical_load):
    res, sc = physical_load.loop, physical_load.scenario
    assert sc.t_switch == 40.0  # paper Fig. 11
    assert np.all(res.u[res.t < 40.0] == 0.0)  # the amplifier is off: no force applied
    assert np.any(res.u_c[res.t < 40.0] != 0.0)  # the controller was stepped all the same
    assert res.u[res.t >= 40.0][0] == 0.0  # initialised at switch-on: the RIO at rest outputs g l'Psi(0) = 0


def test_physical_load_effort_before_and_after_the_switch(physical_load):
    r = physical_load.report
    assert r["pass"] is True, r["failed"]
    before, after = r["windows"]["before switch-on"], r["windows"]["last 10 periods"]
    # before: the human alone on z = z_d applies v_o of eq. (3) exactly
    assert before["effort_ratio"] == pytest.approx(1.0, abs=1e-9)
    assert before["tracking_error"] <= 1e-12
    assert r["effort_ratio"] == after["effort_ratio"] < 1.0


def test_physical_load_switch_on_transient_is_reported(physical_load):
    """Init at switch-on: no force step; kept running, the forced RIO alone (unstable) has drifted."""
    r = physical_load.report
    doc = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    s, run = r["switch_on"], r["switch_on_running"]
    assert s["force_step"] == 0.0
    assert r["switch_on_peak_ratio"] == s["switch_on_peak_ratio"] <= 1.25
    # design.json: x_d is unstable as a solution of (10) alone, so the running controller's state drifts
    assert doc["forced_floquet_max"] > 1.0
    assert run["force_step_ratio"] > 1.0 and run["peak_tracking_deviation"] > s["peak_tracking_deviation"]
