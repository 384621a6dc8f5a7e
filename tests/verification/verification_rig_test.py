"""The rig scenario (issue 9, part 4): what model (1) leaves out, the margin report, the paper anchor.

Sources of the asserted numbers:

* paper Sec. III-A: gear ratio 1:100 (Harmonic Drive FHA-17C-100); the encoder of the FHA-17C:
  2500 pulses per revolution, x 4 by quadrature (the [rig] defaults, docs/commands.md);
* analytic: the encoder step ``q = 2 pi / (counts gear)``, a reading within ``q / 2``; a
  first-order lag's response ``1 / (1 + j w / w_a)`` and a pure delay's ``exp(-j w tau)``;
  the RK4 substeps ``ceil(rate dt / 0.25)``; the transfer function ``1 / (m s^2 + d s + k)``
  is model (1); the triangle inequality for the force the human adds against friction;
* paper Sec. III-C3: model (23), ``z_d = (pi/8) sin(pi t / 2)``, the inertia torque
  ``m omega^2 a = 1.1 N m`` the RIO leaves to the human ("the human force under RIO
  assistance will be roughly equal to the force required for driving the inertia");
* an independent computation: ``physical_load`` (verification/scenarios_rio.py) is the rig
  with every effect off; the analytic sampled-data Floquet certificate of codegen
  (``manifest.json`` ``sampled_floquet_max``, codegen/sampled.py) against the perturbation-decay
  estimate; the margin brackets re-evaluated here, outside the search.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cpgdesign.cli.main import main
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.errors import SpecError
from cpgdesign.verification.rig import RIG_KEYS, SIGNED_KEYS, RigPlant, RigSettings, load_rig, rig_settings
from cpgdesign.verification.rig_margins import force_amplitudes, multiplier_estimate, quantization_holds, steady_loop
from cpgdesign.verification.run import _host_loop, _prepare, verify
from cpgdesign.verification.scenarios import physical_load_scenario
from cpgdesign.verification.scenarios_rio import PHYSICAL_LOAD_PLANT
from cpgdesign.verification.scenarios_rig import TARGET
from cpgdesign.verification.settings import VerifySettings

GENDIR = GENERATED / "physical_load" / "double"


def _cli(*args) -> tuple[int, str]:
    err = io.StringIO()
    with redirect_stdout(io.StringIO()), redirect_stderr(err):
        status = main([str(a) for a in args])
    return status, err.getvalue()


# ----------------------------------------------------------------------------- settings
def test_defaults_are_the_stated_ones():
    rs = RigSettings()
    for k, (default, _, source) in RIG_KEYS.items():
        assert source
        if hasattr(rs, k):
            assert getattr(rs, k) == default, k
    assert (rs.gear_ratio, rs.encoder_counts, rs.delay_samples) == (100.0, 2500 * 4, 1)
    assert rs.quantum == pytest.approx(2 * math.pi / (2500 * 4 * 100), rel=1e-15)
    ideal = RigSettings.ideal()
    assert (ideal.quantum, ideal.delay_samples, ideal.friction, ideal.noise_std) == (0.0, 0, 0.0, 0.0)
    assert math.isinf(ideal.actuator_bandwidth)


def test_a_spec_file_with_a_rig_table_overrides_the_defaults(tmp_path):
    spec = (GENERATED.parent / "design" / "spec" / "examples" / "physical_load.toml").read_text()
    p = tmp_path / "spec.toml"
    p.write_text(spec + "\n[rig]\ndelay_samples = 3\nactuator_bandwidth = inf\nfriction = 0.5\n")
    rs = load_rig(p)
    assert (rs.delay_samples, rs.friction, rs.encoder_counts) == (3, 0.5, RIG_KEYS["encoder_counts"][0])
    assert math.isinf(rs.actuator_bandwidth)


def test_identified_json_and_plant_num_den_give_the_same_plant(tmp_path):
    m, d, _ = PHYSICAL_LOAD_PLANT
    ident = {"kind": "plant", "output": "zdot", "m": m, "d": d, "k": 0.0,
             "transfer_functions": {"full": {"num": [1.0], "den": [m, d], "poles": []}}}
    (tmp_path / "identified.json").write_text(json.dumps(ident))
    a = rig_settings({"identified": "identified.json"}, "t", tmp_path)
    b = rig_settings({"plant_num": [1.0], "plant_den": [m, d, 0.0]}, "t")
    assert a.plant == b.plant  # a velocity model s / (m s^2 + d s) is integrated once: 1 / (m s^2 + d s)


def test_transfer_function_plant_is_model_1():
    m, d, k = 1.3, 20.0, 4.0
    tf, ss = RigPlant.transfer_function([1.0], [m, d, k]), RigPlant.model1(m, d, k)
    for s in (0.3j, 1.5707963j, 10j, 2.0 + 1j):
        assert tf.response(s) == pytest.approx(1 / (m * s**2 + d * s + k), rel=1e-12)
        assert ss.response(s) == pytest.approx(1 / (m * s**2 + d * s + k), rel=1e-12)
        z_dot = complex(tf.c_v @ np.linalg.solve(s * np.eye(2) - tf.A, tf.B))
        assert z_dot == pytest.approx(s * tf.response(s), rel=1e-12)


def test_encoder_noise_lag_and_delay_are_what_they_say():
    from cpgdesign.design.documents import load_design
    from cpgdesign.verification.scenarios_rig import RigScenario

    doc = load_design(GENERATED / "physical_load" / "design.json")
    rs = RigSettings(encoder_counts=7, noise_std=1e-3, noise_seed=5, actuator_bandwidth=2.0, delay_samples=3)
    rig = RigScenario(rs, 0.001).build(doc).rig
    q = 2 * math.pi / (7 * 100)
    z = np.linspace(-0.5, 0.5, 1001)
    zq = np.array([rig.measure(v, 0.0) for v in z])
    assert np.all(np.abs(zq - z) <= q / 2 + 1e-15)
    np.testing.assert_allclose(zq / q, np.round(zq / q), atol=1e-9)
    n1, n2 = rig.noise(20000), rig.noise(20000)
    assert np.array_equal(n1, n2)
    assert not np.array_equal(n1, RigScenario(RigSettings(noise_std=1e-3, noise_seed=6)).build(doc).rig.noise(20000))
    assert np.std(n1) == pytest.approx(1e-3, rel=0.05)  # standard error of a std over 20000 samples: 0.5 %
    w, wa, tau = math.pi / 2, 2 * math.pi * 2.0, 3 * 0.001
    h = rig.actuator_response(1j * w, 0.001)
    assert abs(h) == pytest.approx(1 / math.sqrt(1 + (w / wa) ** 2), rel=1e-12)
    assert np.angle(h) == pytest.approx(-math.atan(w / wa) - w * tau, rel=1e-12)
    fast = RigScenario(RigSettings(actuator_bandwidth=5000.0, friction=0.0)).build(doc).rig
    assert fast.substeps(0.001) == math.ceil(2 * math.pi * 5000 * 0.001 / 0.25)


# ----------------------------------------------------------------------------- bad [rig] tables: exit 2
BAD = [
    ("delay", "[rig].delay: unknown key"),
    ("delay_samples = -1", "[rig].delay_samples:"),
    ("delay_samples = 1.5", "[rig].delay_samples:"),
    ("encoder_counts = 'many'", "[rig].encoder_counts:"),
    ("actuator_bandwidth = 0", "[rig].actuator_bandwidth:"),
    ("actuator_bandwidth = nan", "[rig].actuator_bandwidth:"),
    ("friction = true", "[rig].friction:"),
    ("gear_ratio = -inf", "[rig].gear_ratio:"),
    ("margins = 1", "[rig].margins:"),
    ("plant_num = [1.0]", "[rig].plant_den: missing"),
    ("plant_num = [1.0, 2.0]\nplant_den = [1.0, 3.0]", "[rig].plant_den: the plant from force to z must have "
                                                       "relative degree >= 2"),
    ("plant_num = []\nplant_den = [1.0, 3.0, 0.0]", "[rig].plant_num:"),
    ("identified = 'missing.json'", "[rig].identified:"),
]


@pytest.mark.parametrize("line, message", BAD, ids=[b[0].split()[0] for b in BAD])
def test_bad_rig_table_exits_2_naming_the_key(tmp_path, line, message):
    p = tmp_path / "rig.toml"
    p.write_text("[rig]\n" + (line if "=" in line else f"{line} = 1") + "\n")
    status, err = _cli("verify", GENDIR, "--scenario", "rig", "--rig", p, "--out", tmp_path / "out")
    assert status == 2
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_no_rig_table_and_rig_with_another_scenario_exit_2(tmp_path):
    p = tmp_path / "rig.toml"
    p.write_text("[plant]\nm = 1.0\n")
    status, err = _cli("verify", GENDIR, "--scenario", "rig", "--rig", p, "--out", tmp_path / "out")
    assert status == 2 and "[rig]: no [rig] table" in err
    p.write_text("[rig]\n")
    status, err = _cli("verify", GENDIR, "--scenario", "physical_load", "--rig", p, "--out", tmp_path / "out")
    assert status == 2 and "--rig: only the rig scenario" in err


def _toml(v) -> str:
    """A TOML value (strings as JSON strings, which TOML's basic strings read the same)."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("-inf" if v == -math.inf else repr(v))
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return json.dumps(v) if isinstance(v, str) else str(v)


_NUMERIC = [k for k, (d, _, _) in RIG_KEYS.items()
            if isinstance(d, (int, float)) and not isinstance(d, bool) and k not in SIGNED_KEYS]
_BAD_VALUES = st.one_of(st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=5), st.booleans(), st.floats(max_value=-1e-300, allow_infinity=True),
                        st.just(float("nan")), st.lists(st.integers(), max_size=2), st.integers(max_value=-1))


#: What a signed key refuses: anything but a finite number (negative numbers are its values).
_BAD_SIGNED = st.one_of(st.text(st.characters(min_codepoint=32, max_codepoint=126), max_size=5), st.booleans(),
                        st.sampled_from([math.inf, -math.inf, math.nan]), st.lists(st.integers(), max_size=2))


@settings(max_examples=45, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(case=st.one_of(st.tuples(st.sampled_from(_NUMERIC), _BAD_VALUES),
                      st.tuples(st.sampled_from(SIGNED_KEYS), _BAD_SIGNED)))
def test_property_bad_rig_values_exit_2_naming_the_key(tmp_path, case):
    key, value = case
    said = f"[rig].{key}: must be a finite number" if key in SIGNED_KEYS else f"[rig].{key}:"
    p = tmp_path / "rig.toml"
    p.write_text(f"[rig]\n{key} = {_toml(value)}\n")
    status, err = _cli("verify", GENDIR, "--scenario", "rig", "--rig", p, "--out", tmp_path / "out")
    assert status == 2, err
    assert said in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "out").exists()
    with pytest.raises(SpecError, match=rf"\[rig\]\.{key}:"):
        rig_settings({key: value})


@pytest.mark.parametrize("key", SIGNED_KEYS)
@pytest.mark.parametrize("value", [math.nan, math.inf, "x", True, [1]])
def test_a_sensor_fault_key_takes_any_finite_number_and_nothing_else(key, value):
    assert getattr(rig_settings({key: -0.25}), key) == -0.25
    with pytest.raises(SpecError, match=rf"\[rig\]\.{key}: must be a finite number"):
        rig_settings({key: value})


def test_the_sensor_fault_is_an_offset_and_a_drift_from_its_start():
    from cpgdesign.design.documents import load_design
    from cpgdesign.verification.scenarios_rig import RigScenario

    doc = load_design(GENERATED / "physical_load" / "design.json")
    rs = RigSettings(sensor_offset=0.02, sensor_drift=-0.001, sensor_fault_start=3.0)
    rig = RigScenario(rs, 0.001).build(doc).rig
    t = np.array([0.0, 2.999, 3.0, 5.0, 13.0])
    np.testing.assert_allclose(rig.sensor_error(t), [0.0, 0.0, 0.02, 0.02 - 0.002, 0.02 - 0.01], rtol=0, atol=1e-15)
    assert np.all(RigScenario(RigSettings(), 0.001).build(doc).rig.sensor_error(t) == 0.0)


# ----------------------------------------------------------------------------- the loop
@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    return _prepare(GENDIR, VerifySettings(scenario="rig", build_dir=tmp_path_factory.mktemp("build")), None)


def test_every_effect_off_is_physical_load(setup):
    """The rig with every effect off reproduces physical_load (its own loop: cosim's affine plant steps)."""
    defn, doc = setup.definition, setup.design
    pl = physical_load_scenario(doc, dc=setup.dc)  # both wait out the GENDIR's soft start
    ideal = defn.build(doc, settings=RigSettings.ideal(), reference=False)
    a, b = _host_loop(setup, pl).loop, _host_loop(setup, ideal).loop
    np.testing.assert_allclose(b.z, a.z, rtol=0, atol=1e-9 * np.abs(a.z).max())
    fa, fb = force_amplitudes(a, pl), force_amplitudes(b, ideal)
    for k in ("effort_ratio", "tracking_error", "force_amplitude", "reduction"):
        assert fb[k] == pytest.approx(fa[k], rel=1e-7), k
    # the same plant as a transfer function 1 / (m s^2 + d s + k) (state space from the coefficients, the human's
    # feedforward from the frequency response): the same loop
    m, d, k = PHYSICAL_LOAD_PLANT
    tf = defn.build(doc, settings=RigSettings.ideal(plant=((1.0,), (m, d, k))), reference=False)
    ft = force_amplitudes(_host_loop(setup, tf).loop, tf)
    for key in ("effort_ratio", "tracking_error", "force_amplitude"):
        assert ft[key] == pytest.approx(fa[key], rel=1e-6), key


@pytest.mark.parametrize("changes", [
    dict(delay_samples=3, friction=2.0, noise_std=2e-4, sensor_offset=1e-3, sensor_drift=-2e-4, sensor_fault_start=3.0),
    dict(actuator_bandwidth=math.inf, delay_samples=0, encoder_counts=0, plant=((1.0,), (0.02, 1.18, 25.8, 0.0)),
         plant_source="a relative degree 3 plant")], ids=["effects", "third order"])
def test_the_rig_loop_in_c_is_the_python_loop_bit_for_bit(setup, tmp_path, changes):
    """verification/rig_loop.py (the rig's step code-generated by CasADi, the loop in C) against RigModel.run's
    Python loop: the same states, readings, outputs, torques, statuses and structs at every sample, through a delay
    line, noise, a sensor fault, friction and a lag, or a third-order plant without them; and recorded outputs
    drive the rig through the same states."""
    from cpgdesign.verification.drivers import HostController
    from cpgdesign.verification.rig_loop import rig_library

    sc = setup.definition.build(setup.design, settings=dataclasses.replace(RigSettings(), **changes), reference=False)
    dt, N = setup.manifest.dt, 30000
    assert rig_library(sc.rig.step_function(dt)) is not None
    runs = {}
    for in_c in (True, False):
        host = HostController(setup.manifest, tmp_path)
        host.init()
        runs[in_c] = sc.rig.run(sc, dt, 0, N, host=host, engage_at=N // 2, in_c=in_c)
    (c, xc, lc), (py, xp, lp) = runs[True], runs[False]
    for key in ("xr", "u_c", "status", "z_meas", "tau"):
        assert np.array_equal(c[key], py[key]), key
    assert c["snapshots"] == py["snapshots"] and c["records"] == py["records"] == N + 1
    assert np.array_equal(xc, xp) and list(lc) == list(lp)
    assert np.any(c["u_c"] != 0) and np.all(np.isfinite(c["xr"]))
    forced, _, _ = sc.rig.run(sc, dt, 0, N, u=py["u_c"])
    forced_py, _, _ = sc.rig.run(sc, dt, 0, N, u=py["u_c"], in_c=False)
    assert np.array_equal(forced["xr"], py["xr"]) and np.array_equal(forced_py["xr"], py["xr"])


def test_perturbation_decay_matches_the_sampled_certificate(setup):
    """With every effect off the estimate is the sampled-data multiplier of codegen (another route, another plant
    rounding: the design's m, d = 1.18, 25.8 against model (23)'s 1.176, 25.83)."""
    defn, dc = steady_loop(setup.definition, setup.dc)  # the certificate is the steady loop's
    est = multiplier_estimate(defn, setup.design, dc, RigSettings.ideal())
    assert est["holds"]
    assert est["multiplier"] == pytest.approx(setup.manifest.document.sampled_floquet_max, rel=0.1)


@pytest.fixture(scope="module")
def rig_run(tmp_path_factory):
    """``verify --scenario rig`` with the margin search's brackets at a factor of 2 (default 1.2: fewer runs)."""
    from cpgdesign.verification import rig_margins

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(rig_margins, "REL_TOL", 1.0)
        return verify(GENDIR, scenario="rig", build_dir=tmp_path_factory.mktemp("build"), with_without=False)


def test_rig_scenario_runs_and_reports_its_margins(rig_run):
    r = rig_run.report
    assert r["pass"] is True, r["failed"]
    rig = r["rig"]
    assert rig["settings"]["delay_samples"] == 1 and rig["multiplier"]["holds"]
    for name in ("delay", "actuator_bandwidth", "encoder_counts"):
        m = rig["margins"][name]
        assert m["holds"] is not None and m["fails"] is not None, name
    assert rig["margins"]["delay"]["holds"] >= 1
    assert rig["margins"]["actuator_bandwidth"]["holds"] <= 50.0
    assert rig["margins"]["encoder_counts"]["holds"] <= 10000
    q = rig["margins"]["encoder_counts"]
    assert q["quantum_holds"] == pytest.approx(2 * math.pi / (q["holds"] * 100.0), rel=1e-12)


def test_summary_names_the_margins(rig_run):
    from cpgdesign.cli.commands.verify import rig_lines

    text = "\n".join(rig_lines(rig_run.document))
    for word in ("longest delay", "lowest actuator bandwidth", "coarsest encoder", "paper Fig. 11", "crude model"):
        assert word in text


def test_the_anchor_crude_model_rig_and_each_effect(rig_run):
    rig = rig_run.report["rig"]
    crude, pred, att = rig["crude_model"], rig["prediction"], rig["attribution"]
    m, _, _ = PHYSICAL_LOAD_PLANT
    a, w = TARGET
    # the crude model leaves the human about the inertia torque m w^2 a (paper Sec. III-C3: 1.1 N m)
    assert crude["force_amplitude"] == pytest.approx(m * w**2 * a, rel=0.2)
    assert rig["paper"]["remaining_force_amplitude"] == 3.0 and rig["paper"]["reduction_vs_fluid_load"] == 0.62
    # the rig predicts less reduction than the crude model, still more than the experiment
    assert crude["reduction"] > pred["reduction"] > 0.62
    # friction: the human supplies F_c tanh(z'/w) on top of the crude model's force (the triangle inequality
    # bounds the sum's amplitude by the sum of the amplitudes; at least half of F_c is left)
    fc = RIG_KEYS["friction"][0]
    fr = att["Coulomb friction"]["force_amplitude"]
    assert crude["force_amplitude"] + 0.5 * fc <= fr <= (crude["force_amplitude"] + fc) * 1.02
    # lag and delay shift the RIO's force (amplitude about delta w a) by phase atan(w / w_a) and w dt: the human's
    # amplitude moves by at most that force times the phase (1.5 x for the harmonics)
    from cpgdesign.design.documents import load_design

    delta = float(load_design(GENERATED / "physical_load" / "design.json").params.delta)
    for name, phase in (("actuator lag", math.atan(w / (2 * math.pi * RIG_KEYS["actuator_bandwidth"][0]))),
                        ("computation delay", w * 0.001)):
        change = abs(att[name]["force_amplitude"] - crude["force_amplitude"])
        assert change <= 1.5 * delta * w * a * phase, name
    # so friction does it (>= 0.5 F_c against <= 0.12 N m for the lag): the named largest effect, and the friction
    # that would leave the paper's 3 N m is above the default (the rig leaves less than 3 N m)
    anchor = rig["anchor"]
    assert anchor["largest_effect"] == "Coulomb friction"
    assert anchor["friction_for_paper_amplitude"] > fc and anchor["remaining_gap"] > 0


def test_margins_are_consistent(rig_run, setup):
    """Just inside each margin the loop holds, just outside it does not: re-evaluated outside the search, and by
    another route (the search closed the rig with the generated C, rig_margins.GeneratedController; here the
    toolkit's mirror of it)."""
    m, doc = rig_run.report["rig"]["margins"], setup.design
    defn, dc = steady_loop(setup.definition, setup.dc)  # the margins are the steady loop's
    rs = defn.settings
    bw = m["actuator_bandwidth"]
    inside = multiplier_estimate(defn, doc, dc, RigSettings(actuator_bandwidth=bw["holds"]), rs)
    outside = multiplier_estimate(defn, doc, dc, RigSettings(actuator_bandwidth=bw["fails"]), rs)
    assert inside["holds"] and not outside["holds"]
    enc = m["encoder_counts"]
    assert quantization_holds(defn, doc, dc, RigSettings(encoder_counts=enc["holds"]), rs)["holds"]
    assert not quantization_holds(defn, doc, dc, RigSettings(encoder_counts=enc["fails"]), rs)["holds"]


def test_rig_verify_json_round_trips(rig_run, tmp_path):
    from cpgdesign.design.documents import VerifyDocument

    path = rig_run.document.write(tmp_path / "verify.json")
    back = VerifyDocument.read(path)
    assert back.rig["margins"]["delay"]["holds"] == rig_run.report["rig"]["margins"]["delay"]["holds"]
    assert Path(path).read_text().count("NaN") == 0


@pytest.mark.requires_tools("arm-none-eabi-gcc", "qemu-system-arm")
def test_rig_runs_on_qemu(tmp_path):
    """The emulated Cortex-M4F is fed the encoder's readings, and its forces drive the rig (margins off: their search
    runs the toolkit's controller, the same on every target)."""
    p = tmp_path / "rig.toml"
    p.write_text("[rig]\nmargins = false\n")
    r = verify(GENERATED / "physical_load" / "float", scenario="rig", target="qemu-cortex-m4", rig=p,
               build_dir=tmp_path / "build", with_without=False).report
    assert r["pass"] is True, r["failed"]
    assert r["qemu"]["loop_consistency"] <= 1e-4 and r["rig"]["margins"] is None
    assert r["rig"]["crude_model"]["reduction"] > r["rig"]["prediction"]["reduction"]
