"""Spec loading and validation: every bad input is exit 2, one line naming the field, no traceback."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_allclose

from cpgdesign.design import SpecError, load_spec
from conftest import EXAMPLES

GOOD = """
name = "arm_1"
[plant]
m = 1.18
d = 25.8
k = 0.0
[target]
amplitude = 0.3927
omega = 1.5708
[human]
alpha = 0.0
beta = -1.0
[rio]
delta = 25.0
varpi = 10.0
mu = 1.001
h = 0.1
"""


def test_spec_contract_example_loads(write_spec):
    spec = load_spec(write_spec(GOOD))
    assert spec.name == "arm_1"
    assert (spec.plant.m, spec.plant.d, spec.plant.k) == (1.18, 25.8, 0.0)
    assert spec.target.a == 0.3927 and spec.target.omega == 1.5708
    assert (spec.human.alpha, spec.human.beta) == (0.0, -1.0)
    assert (spec.rio.delta, spec.rio.varpi, spec.rio.mu, spec.rio.h) == (25.0, 10.0, 1.001, 0.1)


def test_spec_bundled_examples_load():
    for path in sorted(EXAMPLES.glob("*.toml")):
        assert load_spec(path).name == path.stem


def test_spec_mu_h_optional(write_spec):
    spec = load_spec(write_spec(GOOD.replace("mu = 1.001\n", "").replace("h = 0.1\n", "")))
    assert spec.rio.mu is None and spec.rio.h is None


def test_spec_ndof_parses(write_spec):
    text = """
    name = "two_dof"
    [plant]
    M = [[2.0, 0.5], [0.5, 1.0]]
    D = [[0.4, -0.1], [-0.1, 0.2]]
    K = [[4.0, -1.0], [-1.0, 2.0]]
    mode_shape = [1.0, 0.5]
    [target]
    amplitude = [0.2, 0.1]
    phase = [0.0, 0.5]
    omega = 1.0
    """
    spec = load_spec(write_spec(text))
    assert spec.plant.n == 2
    assert_allclose(spec.plant.K, [[4.0, -1.0], [-1.0, 2.0]])
    assert_allclose(spec.target.phase, [0.0, 0.5])
    with pytest.raises(SpecError, match=r"\[plant\]: m is defined for a 1-DOF plant only"):
        spec.plant.m


NDOF = """
name = "two_dof"
[plant]
M = {M}
D = [[0.4, 0.0], [0.0, 0.2]]
K = {K}
"""

BAD_INPUTS = [
    # (description, spec text or None for the file cases, expected field in the message)
    ("missing table", GOOD.split("[human]")[0] + GOOD.split("beta = -1.0\n")[1], r"missing table \[human\]"),
    ("wrong type", GOOD.replace("m = 1.18", 'm = "heavy"'), r"\[plant\]\.m: must be a number"),
    ("table of wrong type", 'name = "x"\nplant = 3\n', r"\[plant\]: must be a table"),
    ("nan", GOOD.replace("d = 25.8", "d = nan"), r"\[plant\]\.d: must be finite"),
    ("inf", GOOD.replace("omega = 1.5708", "omega = inf"), r"\[target\]\.omega: must be finite"),
    ("non-positive m", GOOD.replace("m = 1.18", "m = 0.0"), r"\[plant\]\.m: must be > 0"),
    ("negative m", GOOD.replace("m = 1.18", "m = -2"), r"\[plant\]\.m: must be > 0"),
    ("mu <= 1", GOOD.replace("mu = 1.001", "mu = 1.0"), r"\[rio\]\.mu: must be > 1"),
    ("h == 0", GOOD.replace("h = 0.1", "h = 0.0"), r"\[rio\]\.h: must be nonzero"),
    ("varpi == omega", GOOD.replace("varpi = 10.0", "varpi = 1.5708"), r"\[rio\]\.varpi: must differ from \[target\]\.omega"),
    ("name not a C identifier", GOOD.replace('"arm_1"', '"arm-1; system(x)"'), r"name: must match"),
    ("name upper case", GOOD.replace('"arm_1"', '"Arm"'), r"name: must match"),
    ("name too long", GOOD.replace('"arm_1"', '"a' + "b" * 32 + '"'), r"name: must match"),
    ("name keyword", GOOD.replace('"arm_1"', '"double"'), r"name: must not be a C keyword"),
    ("missing name", GOOD.replace('name = "arm_1"', ""), r"name: missing"),
    ("unknown key", GOOD.replace("delta = 25.0", "delta = 25.0\ndetla = 2.0"), r"\[rio\]\.detla: unknown key"),
    ("missing field", GOOD.replace("m = 1.18\n", ""), r"\[plant\]\.m: missing"),
    ("boolean is not a number", GOOD.replace("alpha = 0.0", "alpha = true"), r"\[human\]\.alpha: must be a number"),
    ("zero amplitude", GOOD.replace("amplitude = 0.3927", "amplitude = 0.0"), r"\[target\]\.amplitude: must not be zero"),
    ("non-symmetric K", NDOF.format(M="[[1.0, 0.0], [0.0, 1.0]]", K="[[2.0, 1.0], [0.0, 2.0]]"), r"\[plant\]\.K: must be symmetric"),
    ("M not positive definite", NDOF.format(M="[[1.0, 2.0], [2.0, 1.0]]", K="[[2.0, 0.0], [0.0, 2.0]]"), r"\[plant\]\.M: must be positive definite"),
    ("K not square", NDOF.format(M="[[1.0, 0.0], [0.0, 1.0]]", K="[[2.0, 0.0]]"), r"\[plant\]\.K: must be square"),
    ("both 1-DOF and n-DOF", GOOD.replace("k = 0.0", "k = 0.0\nK = [[1.0]]"), r"\[plant\]: give either m, d, k"),
    # docs/spec.md, Numeric ranges
    ("magnitude above 1e12", GOOD.replace("d = 25.8", "d = 1e308"), r"\[plant\]\.d: must be at most 1e\+12 in magnitude"),
    ("integer of 400 digits", GOOD.replace("d = 25.8", "d = " + "9" * 400), r"\[plant\]\.d: must be finite \(got an integer of 400"),
    ("positive below 1e-12", GOOD.replace("m = 1.18", "m = 1e-300"), r"\[plant\]\.m: must be at least 1e-12 in magnitude"),
    ("varpi / omega", GOOD.replace("varpi = 10.0", "varpi = 1e4"), r"\[rio\]\.varpi: varpi/omega = 6\.37e\+03 must be in \[0\.001, 1000\]"),
    ("d / (m omega)", GOOD.replace("m = 1.18", "m = 0.0118"), r"\[plant\]\.d: d/\(m omega\) = 1\.39e\+03 must be <= 1000"),
    ("|h| below 1e-12", GOOD.replace("h = 0.1", "h = 1e-13"), r"\[rio\]\.h: must be at least 1e-12 in magnitude"),
    ("mu", GOOD.replace("mu = 1.001", "mu = 1000.0"), r"\[rio\]\.mu: mu = 1e\+03 must be <= 100"),
    ("nested too deep", GOOD.replace("d = 25.8", "d = " + "[" * 20 + "]" * 20), r"\[plant\]\.d\[0\]: arrays or tables nested more than 16"),
    ("one-entry array on 2 DOF", NDOF.format(M="[[1.0, 0.0], [0.0, 1.0]]", K="[[2.0, 0.0], [0.0, 2.0]]")
     + "[target]\namplitude = [0.3]\nomega = 1.0\n", r"\[target\]\.amplitude: must have 2 entries for this 2-DOF plant"),
]


@pytest.mark.parametrize("what,text,pattern", BAD_INPUTS, ids=[b[0] for b in BAD_INPUTS])
def test_spec_bad_input_exit2_one_line(what, text, pattern, write_spec, run_cli, tmp_path):
    path = write_spec(text)
    out_dir = tmp_path / "out"
    res = run_cli("region", path, "--out", out_dir)
    assert res.status == 2, (what, res.err)
    lines = res.err.strip().splitlines()
    assert len(lines) == 1, res.err
    assert str(path) in lines[0]
    assert pytest.importorskip("re").search(pattern, lines[0]), lines[0]
    assert "Traceback" not in res.err and res.out == ""
    assert not out_dir.exists(), "nothing may be written for bad input"


def test_spec_missing_file_exit2(run_cli, tmp_path):
    res = run_cli("rio", "conditions", tmp_path / "nope.toml")
    assert res.status == 2
    assert res.err.strip().endswith("nope.toml: no such file") and len(res.err.strip().splitlines()) == 1


def test_spec_not_toml_exit2(write_spec, run_cli):
    path = write_spec("this is [not toml\n")
    res = run_cli("rio", "conditions", path)
    assert res.status == 2
    line = res.err.strip()
    assert "not a TOML file" in line and str(path) in line and "\n" not in line


def test_spec_binary_file_exit2(tmp_path, run_cli):
    path = tmp_path / "spec.toml"
    path.write_bytes(b"\xff\xfe\x00\x01")
    res = run_cli("region", path)
    assert res.status == 2 and "not a TOML file" in res.err


def test_spec_directory_exit2(tmp_path, run_cli):
    res = run_cli("region", tmp_path)
    assert res.status == 2 and "not a file" in res.err


def test_spec_console_script_no_traceback(write_spec):
    """The installed entry point itself (not only main()) prints one line and exits 2."""
    path = write_spec(GOOD.replace("mu = 1.001", "mu = 0.5"))
    proc = subprocess.run([sys.executable, "-m", "cpgdesign.cli.main", "rio", "conditions", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "[rio].mu: must be > 1" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_spec_usage_error_one_line(run_cli):
    res = run_cli("region")
    assert res.status == 2 and len(res.err.strip().splitlines()) == 1


def test_spec_h_range_errors(run_cli, write_spec):
    path = write_spec(GOOD)
    for bad, msg in (("0.1:1", "START:STOP:N"), ("-1:1:3", "h = 0"), ("0.1:1:1", "N must be >= 2"),
                     ("a:b:3", "numbers"), ("0.1:1:10001", "<= 10000")):
        res = run_cli("rio", "sweep", path, f"--h={bad}")
        assert res.status == 2 and msg in res.err and len(res.err.strip().splitlines()) == 1, res.err


def test_spec_schedule_parses(write_spec):
    text = """
    name = "fig33"
    [plant]
    m = 1.0
    d = 2.0
    k = 4.0
    [[plant_schedule]]
    t = 30.0
    m = 1.0
    d = 5.0
    k = 16.0
    """
    spec = load_spec(write_spec(text))
    assert len(spec.plant_schedule) == 1
    entry = spec.plant_schedule[0]
    assert entry.t == 30.0 and np.array_equal(entry.K, [[16.0]])


def test_spec_schedule_must_increase(write_spec):
    text = """
    name = "fig33"
    [plant]
    m = 1.0
    d = 2.0
    k = 4.0
    [[plant_schedule]]
    t = 30.0
    m = 1.0
    d = 5.0
    k = 16.0
    [[plant_schedule]]
    t = 10.0
    m = 1.0
    d = 5.0
    k = 16.0
    """
    with pytest.raises(SpecError, match=r"\[\[plant_schedule\]\]\[1\]\.t: must increase"):
        load_spec(write_spec(text))


def test_plant_phase_is_the_one_segment_type():
    """[[plant_schedule]] entries, the AHO runs' schedule and the verification phases are PlantPhases
    (design/models/schedule.py); a phase unpacks as t, M, D, K like the tuples it replaced."""
    import numpy as np

    from cpgdesign.design.models.schedule import PlantPhase, as_phases
    from cpgdesign.design.spec.parse import ScheduleEntry
    from cpgdesign.verification.cosim import Phase

    assert ScheduleEntry is PlantPhase and issubclass(Phase, PlantPhase)
    spec = load_spec(EXAMPLES / "thesis_fig33.toml")
    (e,) = spec.plant_schedule
    t, M, D, K = e
    assert isinstance(e, PlantPhase) and t == 30.0 and (M, D, K) == (e.M, e.D, e.K)
    (p,) = as_phases([(1, [[1.0]], [[2.0]], [[3.0]])])
    assert p.t == 1.0 and p.n == 1 and p.K.shape == (1, 1) and float(p.K[0, 0]) == 3.0
    assert Phase(t=0.0, M=np.eye(2), D=np.eye(2), K=np.eye(2)).n == 2


@pytest.mark.parametrize("name", ["math", "errno", "stdio", "int", "static"])
def test_name_of_a_c_header_or_keyword_is_refused_everywhere(write_spec, tmp_path, name):
    """A name becomes <name>.h: math would hide <math.h>, int is a keyword; the spec and a
    hand-edited design.json are refused with the same rule."""
    import json

    from cpgdesign.codegen import generate

    p = write_spec(f'name = "{name}"\n[plant]\nm = 1.0\nd = 1.0\nk = 1.0\n')
    with pytest.raises(SpecError, match=r"name: must not be"):
        load_spec(p)
    doc = json.loads((EXAMPLES.parent.parent.parent / "generated" / "physical_load" / "design.json").read_text())
    doc["name"] = name
    d = tmp_path / "design.json"
    d.write_text(json.dumps(doc))
    with pytest.raises(SpecError, match=r"name: must not be"):
        generate(d, tmp_path / "out")


def test_spec_number_for_every_dof_is_noted(write_spec):
    """A number where an array per coordinate or mode is allowed applies to every entry, with a note."""
    text = NDOF.format(M="[[1.0, 0.0], [0.0, 1.0]]", K="[[2.0, 0.0], [0.0, 2.0]]") + """
[target]
amplitude = 0.3
omega = 1.0
[rio]
delta = 1.0
varpi = 3.0
"""
    path = write_spec(text)
    spec = load_spec(path)
    assert list(spec.target.amplitude) == [0.3, 0.3] and spec.rio.delta == 1.0
    assert [n.split(": ")[1] for n in spec.notes] == ["[target].amplitude", "[rio].delta", "[rio].varpi"]
    assert all(n.startswith(f"{path}: ") for n in spec.notes)


def test_a_rig_table_is_left_to_verify_and_must_be_a_table(tmp_path):
    """docs/spec.md: [rig] is read only by verify --rig; the design commands accept it, but not as a value."""
    text = (EXAMPLES / "physical_load.toml").read_text()
    ok = tmp_path / "with_rig.toml"
    ok.write_text(text + "\n[rig]\nfriction = 1.5\n")
    assert load_spec(ok).name == load_spec(EXAMPLES / "physical_load.toml").name
    bad = tmp_path / "bad_rig.toml"
    bad.write_text("rig = 3\n" + text)
    with pytest.raises(SpecError, match=r"rig: must be a table"):
        load_spec(bad)
