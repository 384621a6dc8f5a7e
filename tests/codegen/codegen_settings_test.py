"""Codegen settings, design.json checks, exact literals, and the discrete step against an independent RK4."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from cpgdesign.codegen import CodegenSettings, continuous_controller, discrete_controller, generate
from cpgdesign.cli.commands.codegen import run_codegen
from cpgdesign.codegen.controllers import STATED_DIGITS, stated
from cpgdesign.codegen.discrete import fastest_rate
from cpgdesign.codegen.emit import c_literal
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.codegen.settings import DT_RHO_MAX, MAX_SUBSTEPS, STEP_RHO_MAX
from cpgdesign.design.errors import SpecError


def _doc(example: str) -> dict:
    return json.loads((GENERATED / example / "design.json").read_text())


def _write(tmp_path, doc, name="design.json"):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


# ----------------------------------------------------------------------------- settings
@pytest.mark.parametrize("kwargs,match", [
    ({"dt": 0.0}, r"^--dt: must be > 0"),
    ({"dt": -1e-3}, r"^--dt: must be > 0"),
    ({"dt": math.nan}, r"^--dt: must be finite"),
    ({"dt": "fast"}, r"^--dt: must be a number"),
    ({"real": "half"}, r"^--real: must be one of double, float"),
    ({"substeps": 0}, r"^--substeps: must be in 1\.\.16"),
    ({"substeps": 2.5}, r"^--substeps: must be an integer"),
    ({"u_max": -1.0}, r"^--u-max: must be > 0"),
    ({"u_max": math.inf}, r"^--u-max: must be finite"),
])
def test_settings_refuse_bad_options(kwargs, match):
    with pytest.raises(SpecError, match=match):
        CodegenSettings(**kwargs)


def _rio_rate(varpi: float, mu: float) -> float:
    """Fastest RIO pole, by hand: the in-phase mode at psi' = 1 has
    s^2 + 2 varpi (1 + mu) s + varpi^2 (from (7) with L (1, 1) = -mu (1, 1))."""
    b = 1.0 + mu
    return varpi * (b + math.sqrt(b * b - 1.0))


@pytest.mark.parametrize("example", ["physical_load", "thesis_sec26"])
def test_fastest_rate_of_the_rio_is_its_in_phase_pole(example):
    doc = _doc(example)
    p = doc["params"]
    rho = fastest_rate(continuous_controller(doc))
    # codegen states its derived constants at STATED_DIGITS digits (machine-independent bytes)
    assert rho == stated(_rio_rate(p["varpi"], p["mu"]))
    exact = _rio_rate(p["varpi"], p["mu"])
    half_unit = 0.5 * 10.0 ** (math.floor(math.log10(exact)) - STATED_DIGITS + 1)
    assert abs(rho - exact) <= half_unit


def test_dt_rule_picks_substeps_and_refuses_no_dt():
    """The substeps follow (dt / substeps) rho <= STEP_RHO_MAX; a long dt or few substeps are the certificate's call."""
    doc = _doc("physical_load")
    rho = _rio_rate(doc["params"]["varpi"], doc["params"]["mu"])  # 37.34 1/s
    assert discrete_controller(doc, CodegenSettings(dt=0.001)).substeps == 1
    dt = 0.9 * DT_RHO_MAX / rho
    assert discrete_controller(doc, CodegenSettings(dt=dt)).substeps == math.ceil(dt * rho / STEP_RHO_MAX)
    long = discrete_controller(doc, CodegenSettings(dt=0.02))  # dt * rho = 0.75 > DT_RHO_MAX: not refused here
    assert long.substeps == math.ceil(0.02 * rho / STEP_RHO_MAX) == 3
    assert discrete_controller(doc, CodegenSettings(dt=dt, substeps=1)).substeps == 1
    assert discrete_controller(doc, CodegenSettings(dt=10.0)).substeps == MAX_SUBSTEPS


# ----------------------------------------------------------------------------- discretisation
def _rio_rk4_by_hand(doc, x, z, dt, substeps):
    """RK4 of RIO (7)-(8) written from the paper: pddot = 2 varpi (L tanh(pdot) + h l z - pdot) - varpi^2 p."""
    p = doc["params"]
    g, h, mu, varpi = p["g"], p["h"], p["mu"], p["varpi"]
    L = -mu * np.array([[0.0, 1.0], [1.0, 0.0]])
    lv = np.array([1.0, -1.0])

    def f(x):
        pos, vel = x[:2], x[2:]
        return np.concatenate([vel, 2 * varpi * (L @ np.tanh(vel) + h * lv * z - vel) - varpi**2 * pos])

    u = g * lv @ np.tanh(x[2:])
    s = dt / substeps
    for _ in range(substeps):
        k1 = f(x)
        k2 = f(x + s / 2 * k1)
        k3 = f(x + s / 2 * k2)
        k4 = f(x + s * k3)
        x = x + s / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x, u


@pytest.mark.parametrize("substeps", [1, 3])
def test_discrete_rio_step_is_rk4_with_held_input(substeps):
    doc = _doc("thesis_sec26")
    dc = discrete_controller(doc, CodegenSettings(dt=0.01, substeps=substeps))
    rng = np.random.default_rng(7)
    for _ in range(20):
        x, z = rng.normal(scale=0.5, size=4), rng.normal()
        xn, u = (np.asarray(v).ravel() for v in dc.step_function(x, z))
        xr, ur = _rio_rk4_by_hand(doc, x, z, 0.01, substeps)
        np.testing.assert_allclose(xn, xr, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(u, ur, rtol=1e-13)


def test_discrete_aho_follows_the_design_orbit():
    """From the orbit state (3.22) with z on the orbit, 1000 samples of the discrete AHO stay on it
    (RK4 error at dt = 1 ms, omega = 2: ~ (dt omega)^4 per sample)."""
    doc = _doc("thesis_fig33")
    dc = discrete_controller(doc, CodegenSettings(dt=0.001))
    a, m = doc["params"]["amplitude"], doc["modal"]
    w = m["omega"]
    t = np.arange(1001) * dc.dt
    x = np.array([0.0, a, w, m["d"]])
    for k in range(1000):
        x, _, st = dc.step(x, [a * np.sin(w * t[k])])
        assert st == 0
    expected = [a * np.sin(w * t[-1]), a * np.cos(w * t[-1]), w, m["d"]]
    np.testing.assert_allclose(x, expected, atol=1e-3)


# ----------------------------------------------------------------------------- literals
def test_literals_are_exact():
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.normal(size=200) * 10.0 ** rng.integers(-30, 30, 200), [0.0, -0.0, 1.0, 2.0, 1e300]])
    for v in values:
        d = c_literal(v, "double")
        assert float(d) == v and re.search(r"[.eE]", d)
        f = c_literal(v, "float") if abs(v) < 3e38 else None
        if f is not None:
            assert f.endswith("f") and np.float32(f[:-1]) == np.float32(v) and re.search(r"[.eE]", f[:-1])
    assert c_literal(2.0, "float") == "2.0f" and c_literal(0.1, "double") == "0.1"


@pytest.mark.parametrize("v,real,match", [(math.nan, "double", "not finite"), (math.inf, "float", "not finite"),
                                          (1e300, "float", "overflows float")])
def test_literals_refuse_what_c_cannot_hold(v, real, match):
    with pytest.raises(SpecError, match=match):
        c_literal(v, real)


# ----------------------------------------------------------------------------- design.json checks
def _mutate(doc, path, value):
    doc = json.loads(json.dumps(doc))
    d = doc
    for k in path[:-1]:
        d = d[k]
    if value is KeyError:
        del d[path[-1]]
    else:
        d[path[-1]] = value
    return doc


@pytest.mark.parametrize("example,path,value,match", [
    ("physical_load", ["name"], "Bad-Name", r"name: must match"),
    ("physical_load", ["name"], "x" * 40, r"name: must match"),
    ("physical_load", ["controller"], "pid", r"controller: must be one of 'rio', 'rio_modal', 'aho'"),
    ("physical_load", ["params", "g"], KeyError, r"params\.g: missing"),
    ("physical_load", ["params", "g"], "big", r"params\.g: must be a number"),
    ("physical_load", ["params", "g"], math.nan, r"params\.g: must be finite"),
    ("physical_load", ["params", "varpi"], -3.0, r"params\.varpi: must be > 0"),
    ("physical_load", ["params", "g"], 1e308, r"params\.g: must be at most 1e\+12 in magnitude"),
    ("thesis_fig34", ["params", "eta"], -2e13, r"params\.eta: must be at most 1e\+12 in magnitude"),
    ("physical_load", ["verified"], KeyError, r"verified: missing"),
    ("physical_load", ["verified"], "yes", r"verified: must be true or false"),
    ("thesis_fig33", ["mode"], "oscillator", r"mode: codegen supports the entrainment controller only"),
    ("thesis_fig34", ["modal", "t_in"], [[1.0, 0.0], [0.0, 1.0]], r"modal\.t_in: must have shape \(3, 3\)"),
    ("thesis_fig34", ["params", "zeta"], None, r"params\.zeta: missing \(needed for n > 1\)"),
    ("thesis_fig34", ["n"], True, r"n: must be an integer"),
])
def test_bad_design_json_is_one_line_naming_file_and_key(tmp_path, example, path, value, match):
    p = _write(tmp_path, _mutate(_doc(example), path, value))
    with pytest.raises(SpecError, match=re.escape(str(p)) + ": " + match) as info:
        generate(p, tmp_path / "out")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


@pytest.mark.parametrize("content,match", [(None, "no such file"), ("{not json", "not JSON"), ("[1, 2]", "JSON object")])
def test_unreadable_design_file(tmp_path, content, match):
    p = tmp_path / "design.json"
    if content is not None:
        p.write_text(content)
    with pytest.raises(SpecError, match=match):
        run_codegen(p, tmp_path / "out")


def test_unverified_design_needs_force(tmp_path, capsys):
    p = _write(tmp_path, _mutate(_doc("thesis_fig33"), ["verified"], False))
    with pytest.raises(SpecError, match=r"design\.json: verified is false \(use --force to generate anyway\)$"):
        run_codegen(p, tmp_path / "out")
    assert not (tmp_path / "out").exists()
    assert run_codegen(p, tmp_path / "out", force=True) == 3
    manifest = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert manifest["design"]["verified"] is False


def test_run_codegen_writes_the_files_and_returns_0(tmp_path):
    p = GENERATED / "thesis_sec26" / "design.json"
    assert run_codegen(p, tmp_path / "gen", real="float", dt=0.002) == 0
    names = sorted(q.name for q in (tmp_path / "gen").iterdir())
    from cpgdesign.codegen.generate import cmake_file_names

    assert names == sorted(["Makefile", "design.json", "manifest.json", "misra_deviations.md", "thesis_sec26.c",
                            "thesis_sec26.h", *cmake_file_names("thesis_sec26")])
    m = json.loads((tmp_path / "gen" / "manifest.json").read_text())
    assert (m["real"], m["dt"], m["nx"], m["nz"]) == ("float", 0.002, 4, 1)
    h = (tmp_path / "gen" / "thesis_sec26.h").read_text()
    assert "typedef float thesis_sec26_real;" in h and "#define THESIS_SEC26_DT 0.002f" in h


def test_design_named_like_a_c_keyword_is_refused(tmp_path):
    """The spec refuses a C keyword as name (design/spec/parse.py); a hand-edited design.json too."""
    from cpgdesign.design.spec.parse import C_KEYWORDS

    assert "int" in C_KEYWORDS
    p = _write(tmp_path, _mutate(_doc("physical_load"), ["name"], "int"))
    with pytest.raises(SpecError, match=r"name: must not be a C keyword \(got 'int'\)"):
        generate(p, tmp_path / "out")


def test_u_max_option_is_what_the_header_documents(tmp_path):
    """With --u-max the header's U_MAX comment states the given limit, not the design's default bound."""
    p = GENERATED / "physical_load" / "design.json"
    written = generate(p, tmp_path / "out", CodegenSettings(u_max=50.0))
    header = next(w for w in written if w.suffix == ".h").read_text()
    line = next(ln for ln in header.splitlines() if "_U_MAX:" in ln)
    assert "50.0, given with --u-max" in line
    assert "#define PHYSICAL_LOAD_U_MAX 50.0" in header


@pytest.mark.parametrize("v,real,text", [(math.nan, "float", "(0.0f/0.0f)"), (math.inf, "double", "(1.0/0.0)"),
                                          (-math.inf, "float", "(-1.0f/0.0f)"), (0.1, "float", "0.1f")])
def test_literal_of_a_test_input_may_be_nonfinite(v, real, text):
    """The harnesses' test inputs use the one literal emitter too; only they may be non-finite."""
    assert c_literal(v, real, nonfinite=True) == text


@pytest.mark.parametrize("seconds", [3e6, 1e300])
def test_a_fault_ramp_beyond_an_int_of_samples_is_refused_by_name(tmp_path, seconds):
    """Issue 20: --fault-ramp 3000000 gave a 32-bit overflow in the header and 1e300 a 301-digit literal."""
    with pytest.raises(SpecError, match=r"^--fault-ramp: .* samples of 0\.001 s \(at most 2\*\*30\)$"):
        generate(GENERATED / "physical_load" / "design.json", tmp_path / "out", CodegenSettings(fault_ramp=seconds))
    assert not (tmp_path / "out").exists()
