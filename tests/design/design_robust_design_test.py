"""Robust ``rio design`` over an ``[uncertainty]`` set (design/rio/robust_design.py).

Sources of the asserted numbers: the closed-loop multipliers of (14) point by point
(:func:`cpgdesign.design.analysis.floquet.closed_loop_floquet`, one orbit and one monodromy per
call, not the batched route the search uses) at the set's corners, at random points of the box
and at the subjects; the human's mean power from the first harmonic of ``u_d``
(``mean(u_d z_d') = |U_1| a omega cos(phase) / 2``, only the first harmonic has a mean product
with a sinusoid; :meth:`RIOOrbit.damping_compensation`) instead of the design's trapezoidal mean;
condition (16) (``d - alpha > 0``) for the set no design can hold; the exit codes of
docs/commands.md.
"""

from __future__ import annotations

import dataclasses
import json
import textwrap
from itertools import product
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgdesign.design.analysis.floquet import closed_loop_floquet
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.design.errors import SpecError
from cpgdesign.design.rio.design import design_rio
from cpgdesign.design.spec.parse import load_spec, parse_spec

#: The bundled physical-load spec with mu and h left to the design's rules.
BASE = "".join(line for line in (Path(__file__).parents[2] / "design" / "spec" / "examples" / "physical_load.toml")
               .read_text().splitlines(keepends=True) if not line.startswith(("mu =", "h =")))

ROBUST = BASE + """\
[uncertainty]
alpha = [0.0, 3.0]
beta = [-4.0, -0.5]
d = [20.0, 30.0]
subjects = [{ name = "tired", alpha = 3.5, beta = -2.0, d = 22.0 }, { name = "stiff", beta = -6.0 }]
delta = [8.0, 24.0]
min_human_power = 0.2
n = 5
"""


def _run(run_cli, *args):
    r = run_cli(*args)
    return r.status, r.out, r.err


@pytest.fixture(scope="module")
def robust_run(tmp_path_factory, run_cli):
    root = tmp_path_factory.mktemp("robust_design")
    spec = root / "spec.toml"
    spec.write_text(ROBUST)
    status, out, err = _run(run_cli, "rio", "design", spec, "--out", root / "design")
    return {"status": status, "out": out, "err": err, "dir": root / "design", "spec": load_spec(spec)}


def _fm(orbit, g, m, d, k, alpha, beta):
    return closed_loop_floquet(orbit, m, d, k, alpha, beta, g=g).floquet_max


def _power_ratio(orbit, delta, d):
    """1 - mean(u_d z_d') / mean(v_o z_d') from the first harmonic of u_d (module notes)."""
    ratio, phase = orbit.damping_compensation(delta)
    return 1.0 - ratio * delta * np.cos(phase) / d


def test_the_robust_design_is_certified_and_every_member_rechecks(robust_run):
    assert robust_run["status"] == 0, robust_run["err"]
    d = robust_run["dir"]
    doc = json.loads((d / "design.json").read_text())
    rd = doc["robust_design"]
    assert rd["certified"] is True and doc["conditions"]["robust"] is True and doc["verified"] is True
    assert (d / "robust_design.png").stat().st_size > 0 and (d / "robust.png").stat().st_size > 0
    assert json.loads((d / "robust.json").read_text())["certified"] is True
    assert "Robust design over the [uncertainty] set" in (d / "report.md").read_text()
    p = doc["params"]
    assert p["delta"] == pytest.approx(rd["chosen"]["delta"]) and 8.0 <= p["delta"] <= 24.0
    orbit = rio_orbit(p["h"], p["mu"], p["varpi"], doc["target"]["amplitude"], doc["target"]["omega"],
                      steps=doc["orbit"]["steps"])
    tol = doc["floquet_tolerance"]
    m, k = 1.18, 0.0
    corners = list(product((0.0, 1.5, 3.0), (-4.0, -2.25, -0.5), (20.0, 25.0, 30.0)))
    rng = np.random.default_rng(7)
    inside = [(rng.uniform(0, 3), rng.uniform(-4, -0.5), rng.uniform(20, 30)) for _ in range(12)]
    members = corners + inside + [(3.5, -2.0, 22.0), (0.0, -6.0, 25.8)]
    fms = [_fm(orbit, p["g"], m, dd, k, a, b) for a, b, dd in members]
    assert max(fms) + tol < 1, max(fms)
    # The subjects' multipliers as recorded, and the worst of the box grid is a corner or below the recheck's.
    for sub, (a, b, dd) in zip(rd["subjects"], members[-2:]):
        assert sub["stable"] and sub["floquet_max"] == pytest.approx(_fm(orbit, p["g"], m, dd, k, a, b), rel=1e-8)
    # The power bound over the set (d at its low end is the worst): the independent first-harmonic route.
    assert _power_ratio(orbit, p["delta"], 20.0) >= 0.2 - 1e-3
    assert rd["power"]["min_ratio"] == pytest.approx(_power_ratio(orbit, p["delta"], 20.0), abs=2e-3)


def test_the_next_larger_delta_of_the_search_fails_on_the_set(robust_run):
    """The chosen delta is the largest that held: the smallest failing candidate above it fails by its reason."""
    doc = json.loads((robust_run["dir"] / "design.json").read_text())
    rd = doc["robust_design"]
    chosen = rd["chosen"]["delta"]
    above = sorted((c for c in rd["candidates"] if c["delta"] > chosen and c["varpi"] == rd["chosen"]["varpi"]),
                   key=lambda c: c["delta"])
    assert above and not above[0]["passed"]
    assert above[0]["delta"] - chosen <= (24.0 - 8.0) / 7 / 2 ** 5  # the bisection's resolution
    c = above[0]
    spec = robust_run["spec"]
    des = design_rio(dataclasses.replace(spec, rio=dataclasses.replace(spec.rio, delta=c["delta"])), limits=False)
    if "human power" in c["reason"]:
        assert _power_ratio(des.orbit, c["delta"], 20.0) < 0.2 + 1e-3
    else:
        w = c["worst_point"]
        fm = _fm(des.orbit, des.g, w["m"], w["d"], w["k"], w["alpha"], w["beta"])
        assert fm + des.floquet_tol >= 1, fm


def test_rio_robust_without_box_rechecks_the_designs_own_set(robust_run, tmp_path, run_cli):
    status, _, err = _run(run_cli, "rio", "robust", robust_run["dir"] / "design.json", "--n", "5", "--out", tmp_path / "r")
    assert status == 0, err
    rob = json.loads((tmp_path / "r" / "robust.json").read_text())
    assert rob["box"] == {"alpha": [0.0, 3.0], "beta": [-4.0, -0.5], "d": [20.0, 30.0]}
    assert [s["name"] for s in rob["subjects"]] == ["tired", "stiff"]
    # a design without an [uncertainty] box needs --box (exit 2, one line naming it)
    plain = robust_run["dir"].parent / "plain.json"
    dj = json.loads((robust_run["dir"] / "design.json").read_text())
    dj.pop("robust_design")
    plain.write_text(json.dumps(dj))
    status, _, err = _run(run_cli, "rio", "robust", plain, "--out", tmp_path / "p")
    assert status == 2 and "--box" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "p").exists()


def test_a_set_no_design_can_hold_exits_3(tmp_path, run_cli):
    """alpha up to 30 > d = 25.8 breaks (16) at the box's corner for every delta: nothing is certified."""
    spec = tmp_path / "spec.toml"
    spec.write_text(BASE + "[uncertainty]\nalpha = [0.0, 30.0]\ndelta = [10.0, 24.0]\nn = 3\n")
    status, out, err = _run(run_cli, "rio", "design", spec, "--out", tmp_path / "d")
    assert status == 3, err
    doc = json.loads((tmp_path / "d" / "design.json").read_text())
    assert doc["conditions"]["robust"] is False and "robust" in doc["failed"]
    assert doc["robust_design"]["chosen"] is None
    assert not any(c["passed"] for c in doc["robust_design"]["candidates"])
    assert "robust: FAILED" in out


@pytest.mark.parametrize("table, field", [
    ("alpha = [1.0, 0.0]", "[uncertainty].alpha"),
    ("alpha = 1.0", "[uncertainty].alpha"),
    ("gamma = [0.0, 1.0]", "[uncertainty].gamma"),
    ("m = [0.0, 1.0]", "[uncertainty].m[0]"),
    ("subjects = []", "[uncertainty].subjects"),
    ("subjects = [{ name = \"a\" }]", "[uncertainty].subjects[0]"),
    ("subjects = [{ alpha = 1.0 }, { name = \"subject 1\", beta = 0.0 }]", "[uncertainty].subjects[1].name"),
    ("alpha = [0.0, 1.0]\ndelta = [5.0, 2.0]", "[uncertainty].delta"),
    ("alpha = [0.0, 1.0]\nvarpi = [1.5707963267948966]", "[uncertainty].varpi[0]"),
    ("alpha = [0.0, 1.0]\nmin_human_power = 1.0", "[uncertainty].min_human_power"),
    ("alpha = [0.0, 1.0]\nmax_floquet = 0.0", "[uncertainty].max_floquet"),
    ("alpha = [0.0, 1.0]\nn = 1", "[uncertainty].n"),
    ("n = 3", "[uncertainty]"),
])
def test_bad_uncertainty_is_exit_2_naming_the_field(tmp_path, table, field, run_cli):
    spec = tmp_path / "spec.toml"
    spec.write_text(BASE + "[uncertainty]\n" + table + "\n")
    status, _, err = _run(run_cli, "rio", "design", spec, "--out", tmp_path / "d")
    assert status == 2 and field in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "d").exists()


def test_uncertainty_needs_a_1dof_rio():
    import tomllib

    data = tomllib.loads(textwrap.dedent("""\
        name = "x"
        [plant]
        M = [[1.0, 0.0], [0.0, 1.0]]
        D = [[0.1, 0.0], [0.0, 0.3]]
        K = [[1.0, 0.0], [0.0, 3.0]]
        [target]
        amplitude = [0.1, 0.0]
        omega = 1.0
        [rio]
        delta = 0.1
        varpi = 10.0
        [uncertainty]
        alpha = [0.0, 1.0]
        """))
    with pytest.raises(SpecError, match=r"\[uncertainty\]: the robust design is for a 1-DOF RIO"):
        parse_spec(data)


_VALUE = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**30, 10**30), st.booleans(),
                   st.text(max_size=5), st.lists(st.floats(-1e3, 1e3), max_size=3))


@settings(max_examples=150, deadline=None)
@given(st.dictionaries(st.sampled_from(["alpha", "beta", "m", "d", "k", "omega", "delta", "varpi", "n",
                                        "min_human_power", "max_floquet", "subjects", "other"]), _VALUE, max_size=4))
def test_any_uncertainty_table_parses_or_is_one_line_naming_it(table):
    import tomllib

    data = tomllib.loads(BASE)
    data["uncertainty"] = table
    try:
        spec = parse_spec(data, source="s.toml")
    except SpecError as exc:
        text = str(exc)
        assert text.startswith("s.toml: [uncertainty]") and "\n" not in text, text
        return
    unc = spec.uncertainty
    assert unc.box or unc.subjects
    for lo, hi in unc.box.values():
        assert np.isfinite(lo) and np.isfinite(hi) and lo < hi
