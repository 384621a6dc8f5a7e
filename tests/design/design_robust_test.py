"""``rio robust``: stability of the designed loop over a box of humans and loads (design/rio/robust.py).

Sources of the asserted numbers: the closed-loop multipliers of (14) computed point by point
by the design layer (:func:`cpgdesign.design.analysis.floquet.closed_loop_floquet`, one
orbit and one monodromy per call, the route the design's own certificate takes) and a
bisection on them written in the test; the averaged Routh column evaluated in floating point
(:func:`cpgdesign.design.analysis.averaging.averaged_model`) at random points of a box; the
exit codes of docs/commands.md.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design import load_design
from cpgdesign.design.analysis.averaging import averaged_model
from cpgdesign.design.analysis.floquet import closed_loop_floquet
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.design.errors import SpecError
from cpgdesign.cli.values import parse_box
from cpgdesign.design.rio.robust import (INTERVAL_RTOL, ROBUST_NAMES, floquet_batch, robust_check,
                                         routh_interval_proof)

DESIGN = GENERATED / "physical_load" / "design.json"


@pytest.fixture(scope="module")
def doc():
    return load_design(DESIGN)


@pytest.fixture(scope="module")
def orbit(doc):
    p = doc.params
    return rio_orbit(p.h, p.mu, p.varpi, doc.target.amplitude, doc.target.omega, steps=doc.orbit.steps)


def _fm(doc, orbit, **values):
    v = {"m": doc.plant.m, "d": doc.plant.d, "k": doc.plant.k, "alpha": doc.human.alpha, "beta": doc.human.beta}
    v.update(values)
    return closed_loop_floquet(orbit, v["m"], v["d"], v["k"], v["alpha"], v["beta"], g=doc.params.g).floquet_max


def test_batched_multipliers_equal_the_point_by_point_route(doc, orbit):
    pts = {"alpha": np.array([0.0, 0.5, 1.0, 3.0]), "beta": np.array([-1.0, -1.5, -0.7, -1.2]),
           "d": np.array([25.8, 30.0, 20.0, 25.8])}
    batch = floquet_batch(doc, pts)
    single = [_fm(doc, orbit, alpha=a, beta=b, d=d) for a, b, d in zip(pts["alpha"], pts["beta"], pts["d"])]
    np.testing.assert_allclose(batch, single, rtol=1e-10)


def _bisect(f, good, bad, rtol):
    while abs(bad - good) > rtol * max(abs(good), abs(bad)):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if f(mid) < 1 else (good, mid)
    return good


def test_intervals_agree_with_a_direct_floquet_bisection(doc, orbit):
    res = robust_check(doc, parse_box("alpha=0:1,beta=-1.5:-0.5"), n=5)
    # independent: the upper end of alpha and the lower end of beta, bracketed by hand from the design's values
    a_hi = _bisect(lambda a: _fm(doc, orbit, alpha=a), 0.0, 10.0, INTERVAL_RTOL / 4)
    b_lo = _bisect(lambda b: _fm(doc, orbit, beta=b), -1.0, -100.0, INTERVAL_RTOL / 4)
    assert res.intervals["alpha"][1] == pytest.approx(a_hi, rel=2 * INTERVAL_RTOL)
    assert res.intervals["beta"][0] == pytest.approx(b_lo, rel=2 * INTERVAL_RTOL)
    assert _fm(doc, orbit, alpha=res.intervals["alpha"][1]) < 1 <= _fm(doc, orbit, alpha=a_hi * (1 + 1e-3))


def test_a_box_that_holds_is_certified_and_one_that_does_not_is_refused(run_cli, tmp_path, doc, orbit):
    ok = tmp_path / "ok"
    res = run_cli("rio", "robust", DESIGN, "--box", "alpha=0:1,beta=-1.5:-0.5", "--n", "11", "--out", ok)
    assert res.status == 0, res.err
    rob = json.loads((ok / "robust.json").read_text())
    assert rob["certified"] is True and rob["routh"]["proved"] is True
    wp = rob["worst"]["point"]
    assert rob["worst"]["floquet_max"] == pytest.approx(_fm(doc, orbit, **wp), rel=1e-8)  # 9 significant digits
    for corner in ({"alpha": 0.0, "beta": -1.5}, {"alpha": 1.0, "beta": -0.5}, {"alpha": 1.0, "beta": -1.5}):
        assert _fm(doc, orbit, **corner) <= rob["worst"]["floquet_max"] + 1e-12  # the corners are evaluated
    assert (ok / "robust.png").stat().st_size > 0 and (ok / "robust.csv").read_text().startswith("alpha,beta,")
    bad = tmp_path / "bad"
    res = run_cli("rio", "robust", DESIGN, "--box", "alpha=0:5,beta=-1.5:-0.5", "--n", "11", "--out", bad)
    assert res.status == 3
    rob = json.loads((bad / "robust.json").read_text())
    assert rob["certified"] is False and rob["worst"]["floquet_max"] > 1
    assert _fm(doc, orbit, **rob["worst"]["point"]) > 1  # independent: the worst point is unstable


def test_routh_interval_proof_is_sound_and_finds_counterexamples(doc):
    model = averaged_model()
    fixed = {"zeta": float(doc.zeta), "delta": float(doc.params.delta), "varpi": float(doc.params.varpi),
             "omega_d": float(doc.target.omega), "m": doc.plant.m, "d": doc.plant.d, "k": doc.plant.k,
             "alpha": doc.human.alpha, "beta": doc.human.beta}
    box = {"alpha": (0.0, 0.5), "beta": (-1.5, -0.5), "m": (1.1, 1.3)}
    proof = routh_interval_proof(fixed, box)
    assert proof["proved"] is True
    rng = np.random.default_rng(7)
    pts = {k: rng.uniform(lo, hi, 200) for k, (lo, hi) in box.items()}
    vals = {k: pts.get(k, fixed[k]) for k in ("m", "d", "k", "alpha", "beta")}
    r = model.evaluate("routh", zeta=fixed["zeta"], delta=fixed["delta"], varpi=fixed["varpi"],
                       omega_d=fixed["omega_d"], **vals)
    assert np.all(r > 0)  # every sampled point of the proved box is Hurwitz
    # beta across k = 0: (16) k - beta > 0 fails for beta >= 0, so no proof, and the counterexample fails numerically
    refused = routh_interval_proof(fixed, {"beta": (-1.0, 1.0)})
    assert refused["proved"] is False
    ce = refused["counterexample"]
    assert ce is not None
    r = model.evaluate("routh", zeta=fixed["zeta"], delta=fixed["delta"], varpi=fixed["varpi"],
                       omega_d=fixed["omega_d"], **{**{k: fixed[k] for k in ("m", "d", "k", "alpha", "beta")}, **ce})
    assert not np.all(r > 0)


def test_boxed_omega_recomputes_the_orbit(doc):
    w = doc.target.omega
    res = robust_check(doc, parse_box(f"omega={0.9 * w}:{1.1 * w}"), n=3)
    p = doc.params
    for wi, fm in zip(res.grid["omega"], res.floquet_grid):
        orb = rio_orbit(p.h, p.mu, p.varpi, doc.target.amplitude, float(wi), steps=doc.orbit.steps)
        ref = closed_loop_floquet(orb, doc.plant.m, doc.plant.d, doc.plant.k, doc.human.alpha, doc.human.beta,
                                  g=p.g).floquet_max
        assert fm == pytest.approx(ref, rel=1e-10)  # in memory: every digit
    assert "grid only" in res.method


@pytest.mark.parametrize("text, field", [("", "--box"), ("gamma=0:1", "--box"), ("alpha=1:0", "alpha"),
                                         ("alpha=0:nan", "alpha"), ("m=-1:2", "m"), ("alpha=0:1,alpha=0:2", "alpha"),
                                         ("alpha=0-1", "alpha")])
def test_bad_box_is_one_line_naming_it(text, field):
    with pytest.raises(SpecError, match=field) as e:
        parse_box(text)
    assert "\n" not in str(e.value) and str(e.value).startswith("--box")


@settings(max_examples=200, deadline=None)
@given(st.text(max_size=40))
def test_any_box_text_parses_or_is_one_line_naming_box(text):
    try:
        box = parse_box(text)
    except SpecError as e:
        assert str(e).startswith("--box") and "\n" not in str(e)
        return
    assert box and set(box) <= set(ROBUST_NAMES) and all(lo < hi for lo, hi in box.values())


def test_rio_robust_refuses_a_design_that_is_not_a_1dof_rio(run_cli, tmp_path):
    res = run_cli("rio", "robust", GENERATED / "thesis_fig33" / "design.json", "--box", "alpha=0:1",
                  "--out", tmp_path / "x")
    assert res.status == 2 and "rio robust is for a 1-DOF RIO" in res.err and not (tmp_path / "x").exists()


def test_listed_subjects_are_evaluated_and_marked(run_cli, tmp_path, doc, orbit):
    csv_path = tmp_path / "people.csv"
    csv_path.write_text("name,alpha,beta\nA,0.2,-1.2\nB,2.0,-1.0\nC,0.5,-3.0\n")
    out = tmp_path / "out"
    res = run_cli("rio", "robust", DESIGN, "--box", "alpha=0:1,beta=-1.5:-0.5", "--n", "5",
                  "--subjects", csv_path, "--out", out)
    assert res.status == 0, res.err  # the subjects are reported, they do not decide
    subs = {s["name"]: s for s in json.loads((out / "robust.json").read_text())["subjects"]}
    for name, a, b in (("A", 0.2, -1.2), ("B", 2.0, -1.0), ("C", 0.5, -3.0)):
        fm = _fm(doc, orbit, alpha=a, beta=b)
        assert subs[name]["floquet_max"] == pytest.approx(fm, rel=1e-8)  # robust.json: 9 significant digits
        assert subs[name]["stable"] is bool(fm + doc.floquet_tolerance < 1)
    assert subs["A"]["inside"] and not subs["B"]["inside"] and not subs["C"]["inside"]
    assert subs["B"]["stable"] is False  # alpha = 2 is beyond the alpha interval's upper end (about 1.21)


@pytest.mark.parametrize("text, field", [("", "empty"), ("name,gamma\nA,1\n", "header"), ("alpha\nx\n", "row 2, alpha"),
                                         ("alpha,beta\n1\n", "row 2"), ("m\n-1\n", "row 2, m")])
def test_bad_subjects_file_is_exit_2_naming_row_and_column(run_cli, tmp_path, text, field):
    p = tmp_path / "s.csv"
    p.write_text(text)
    res = run_cli("rio", "robust", DESIGN, "--box", "alpha=0:1", "--subjects", p, "--out", tmp_path / "o")
    assert res.status == 2 and field in res.err and len(res.err.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()
