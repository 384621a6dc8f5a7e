"""The Floquet tolerance is a bound on the error of floquet_max (issue 9, part 5).

Sources of the asserted numbers:
- ``x' = (a + b cos t) x`` (period 2 pi): the solution is ``x(t) = x(0) exp(a t + b sin t)``, so
  the multiplier is ``exp(2 pi a)`` for every ``b`` (closed form);
- Markus-Yamabe periodic system (period pi, tests/design/design_benchmarks_analytic_test.py): the
  multipliers are ``-exp(pi/2)`` and ``-exp(-pi)``;
- a sequence with an exact RK4-like error ``C (h / 2^k)^4`` (typed here): its limit is known;
- held-out random RIO designs (seed 7; the benchmark ``benchmarks/floquet_tolerance.py`` uses
  20269): the true floquet_max from an independent route, the orbit of (10) by Newton on the
  CVODES flow and the monodromy of (14) by CVODES at rtol 1e-13 (the benchmark's
  ``CvodesReference``);
- the full n-DOF loop (thesis Theorem 3): in modal coordinates its linearization is block diagonal,
  so its exact multipliers are the union of the modes' (its tolerance: the multiplier defect plus
  the largest per-mode bound);
- the looseness ratio: the rule is ``2 (|v_0 - v_K| + tail)``, and in the asymptotic regime the
  error is ``16/15 |v_0 - v_1|``, so error/bound is about ``(16/15) / (2 (1 + 1/16 + 1/(16 * 7)))
  = 0.498``; asserted: between 0.3 and 1.
"""

import importlib.util
import json
import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from conftest import EXAMPLES
from cpgdesign.design.certify import recertify
from cpgdesign.design.analysis.floquet import (RK4_RATIO_RANGE, closed_loop_floquet, closed_loop_floquet_bound,
                                               floquet_from_monodromy, linear_floquet, refined_bound,
                                               resolution_bound)
from cpgdesign.design.aho.lemma import CVODES_RATIO_RANGE, FLOQUET_FLOOR, floquet_bound
from cpgdesign.design.analysis.shooting import cvodes_variational
from cpgdesign.design.documents.design import parse_design
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.rio.design import design_rio
from cpgdesign.design.spec.parse import load_spec

ROOT = Path(__file__).resolve().parents[2]


def _benchmark():
    spec = importlib.util.spec_from_file_location("floquet_tolerance_benchmark",
                                                  ROOT / "benchmarks" / "floquet_tolerance.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _scalar_periodic(a, b):
    t, p = ca.SX.sym("t"), ca.SX.sym("p", 0)
    return ca.Function("A", [t, p], [ca.reshape(a + b * ca.cos(t), 1, 1)])


def _markus_yamabe():
    t, p = ca.SX.sym("t"), ca.SX.sym("p", 0)
    c, s = ca.cos(t), ca.sin(t)
    A = ca.vertcat(ca.horzcat(-1 + 1.5 * c**2, 1 - 1.5 * c * s), ca.horzcat(-1 - 1.5 * s * c, -1 + 1.5 * s**2))
    return ca.Function("A", [t, p], [A])


# ----------------------------------------------------------------------------- the rule itself
def test_exact_fourth_order_sequence_is_bounded_at_half_tightness():
    limit, C = 0.75, 3e-3
    values = [limit + C * 2.0 ** (-4 * k) for k in range(3)]
    b = resolution_bound(values, floor=1e-12)
    err = abs(values[0] - limit)
    assert b.regime == "asymptotic" and b.ratios == pytest.approx((16.0,))
    assert err <= b.bound
    # (16/15) / (2 (1 + 1/16 + 1/(16*7))): see the module notes
    assert err / b.bound == pytest.approx((16 / 15) / (2 * (1 + 1 / 16 + 1 / 112)), rel=1e-9)


def test_sign_change_or_slow_contraction_is_not_bounded():
    assert math.isinf(resolution_bound([1.0, 1.0 + 1e-3, 1.0 - 1e-4], floor=1e-9).bound)  # sign change
    assert math.isinf(resolution_bound([1.0, 1.0 - 1e-3, 1.0 - 1.5e-3], floor=1e-9).bound)  # ratio 2 < 8
    assert math.isinf(resolution_bound([1.0, 1.0 - 1e-3], floor=1e-9).bound)  # two levels: nothing to check
    assert resolution_bound([1.0, 1.0 - 1e-3], floor=1e-9).regime == "unresolved"


def test_changes_below_the_floor_give_the_floor():
    b = resolution_bound([0.5, 0.5 + 1e-12, 0.5 - 3e-13], floor=1e-9)
    assert b.regime == "resolved" and b.bound == 1e-9


def test_fast_decay_takes_the_tail_from_the_change_before():
    v = [1.0, 1.0 - 1e-4, 1.0 - 1e-4 - 1e-8]  # ratio 1e4 > 32
    b = resolution_bound(v, floor=0.0)
    assert b.regime == "fast"
    assert b.bound == pytest.approx(2 * (abs(v[0] - v[2]) + 1e-4 / RK4_RATIO_RANGE[1] / (RK4_RATIO_RANGE[0] - 1)))


def test_refined_bound_adds_levels_until_the_contraction_is_checked():
    # a pre-asymptotic first change (ratio 4), then RK4's 16: the third level is not enough, the fourth is
    diffs = [1e-3, 2.5e-4, 1.5625e-5, 9.765625e-7, 6.103515625e-8]
    values = np.concatenate([[0.0], -np.cumsum(diffs)]) + 0.9
    calls = []

    def evaluate(k):
        calls.append(k)
        return values[k]

    b = refined_bound(evaluate, values[0], floor=1e-12)
    assert calls == [1, 2, 3] and b.regime == "asymptotic" and len(b.values) == 4
    limit = 0.9 - sum(diffs) - diffs[-1] / 15
    assert abs(values[0] - limit) <= b.bound

    def failing(k):
        raise NumericalError("no orbit")

    assert math.isinf(refined_bound(failing, 0.9).bound)


# ----------------------------------------------------------------------------- analytic RK4 monodromies
@pytest.mark.parametrize("a, b", [(-0.3, 2.0), (0.05, 4.0), (-1.0, 0.5)])
def test_rk4_bound_covers_the_scalar_closed_form(a, b):
    A = _scalar_periodic(a, b)
    steps = 16  # coarse on purpose, so that the RK4 error is far above the floor
    values = [linear_floquet(A, 2 * np.pi, steps=steps * 2**k).floquet_max for k in range(3)]
    bnd = resolution_bound(values, floor=1e-12, levels=[steps * 2**k for k in range(3)])
    err = abs(values[0] - np.exp(2 * np.pi * a))
    assert bnd.certified and err <= bnd.bound
    assert 0.3 < err / bnd.bound < 1.0  # not loose: about 0.5 (module notes)


def test_rk4_bound_covers_markus_yamabe():
    A = _markus_yamabe()
    values = [linear_floquet(A, np.pi, steps=24 * 2**k).floquet_max for k in range(3)]
    bnd = resolution_bound(values, floor=1e-12)
    err = abs(values[0] - np.exp(np.pi / 2))
    assert bnd.certified and err <= bnd.bound and 0.3 < err / bnd.bound < 1.0


def test_cvodes_bound_covers_the_scalar_closed_form():
    a, b = -0.2, 3.0
    t = ca.SX.sym("t")
    Ax = ca.reshape(a + b * ca.cos(t), 1, 1)

    def run(tol):
        _, Phi, tr, Abar = cvodes_variational(t, ca.SX(0, 1), ca.SX(0, 1), Ax, np.zeros(0), 2 * np.pi, tol)
        return floquet_from_monodromy(Phi, 2 * np.pi, tr, Abar)

    exact = np.exp(2 * np.pi * a)
    for tol in (1e-6, 1e-12):  # 1e-6: above the floor, so the ratio check decides
        first = run(tol)
        bnd = floquet_bound(run, first, tol=tol)
        assert bnd.ratio_range == CVODES_RATIO_RANGE and bnd.levels == (tol, tol / 10, tol / 100)
        assert bnd.certified and abs(first.floquet_max - exact) <= bnd.bound
    assert bnd.regime == "resolved" and bnd.bound < 5 * FLOQUET_FLOOR  # at 1e-12: changes below the floor


# ----------------------------------------------------------------------------- held-out random RIO designs
def test_random_rio_designs_true_error_within_the_bound():
    bench = _benchmark()
    rng = np.random.default_rng(7)
    reference = bench.CvodesReference(1e-13)
    ratios, found, near_found = [], 0, 0
    while found < 10:
        near = found % 2 == 1
        got = bench.design_point(rng, near)
        if got is None:
            continue
        c, orbit = got
        g = orbit.gain(c["delta"])
        loop = (c["m"], c["d"], c["k"], c["alpha"], c["beta"])
        fl = closed_loop_floquet(orbit, *loop, g=g)
        bnd = closed_loop_floquet_bound(orbit, fl, *loop, g)
        true = reference.floquet_max(c, orbit, g)
        err = abs(fl.floquet_max - true)
        assert bnd.certified, (c, bnd)
        assert err <= bnd.bound, (c, err, bnd)
        if err > 1e-8:  # far above the reference's own error (the benchmark: median 4e-11)
            ratios.append(err / bnd.bound)
        found += 1
        near_found += near
    assert near_found == 5
    assert ratios and min(ratios) > 0.3  # the bound is not loose where the error is resolved


# ----------------------------------------------------------------------------- design.json and recertify
@pytest.fixture(scope="module")
def physical_doc():
    return design_rio(load_spec(EXAMPLES / "physical_load.toml")).to_dict()


def test_design_json_records_the_bound_and_the_condition_uses_it(physical_doc):
    doc = physical_doc
    method = doc["floquet_tolerance_method"]
    assert doc["floquet_tolerance"] >= method["floor"] == 1e-9
    assert method["levels"] == [256, 512, 1024] and method["values"][0] == doc["floquet_max"]
    assert method["regime"] in ("asymptotic", "fast", "resolved")
    assert doc["conditions"]["floquet"] == (doc["floquet_max"] + doc["floquet_tolerance"] < 1)


def test_recertify_catches_a_tampered_tolerance(physical_doc):
    assert recertify(parse_design(json.loads(json.dumps(physical_doc)))).ok
    tampered = dict(physical_doc, floquet_tolerance=physical_doc["floquet_tolerance"] / 10)
    cert = recertify(parse_design(json.loads(json.dumps(tampered))))
    assert not cert.ok and "floquet_tolerance" in cert.problem()
    method = dict(physical_doc["floquet_tolerance_method"], regime="asymptotic" if
                  physical_doc["floquet_tolerance_method"]["regime"] != "asymptotic" else "resolved")
    cert = recertify(parse_design(json.loads(json.dumps(dict(physical_doc, floquet_tolerance_method=method)))))
    assert not cert.ok and "floquet_tolerance_method.regime" in cert.problem()


def test_design_json_without_the_method_still_reads_and_recertifies(physical_doc):
    old = {k: v for k, v in physical_doc.items() if k != "floquet_tolerance_method"}
    doc = parse_design(json.loads(json.dumps(old)))
    assert doc.floquet_tolerance_method is None and recertify(doc).ok


def test_aho_design_records_its_bound_and_recertify_catches_tampering():
    from cpgdesign.design.aho.design import design_aho

    des = design_aho(load_spec(EXAMPLES / "thesis_fig33.toml"), sweep=False)
    doc = json.loads(json.dumps(des.document().to_dict()))
    assert doc["floquet_tolerance"] == FLOQUET_FLOOR  # CVODES at 1e-12: changes below the floor (fig33)
    assert doc["floquet_tolerance_method"]["levels"] == [1e-12, 1e-13, 1e-14]
    assert doc["conditions"]["floquet"] == (doc["floquet_max"] + doc["floquet_tolerance"] < 1)
    assert recertify(parse_design(doc)).ok
    cert = recertify(parse_design(dict(doc, floquet_tolerance=1e-15)))
    assert not cert.ok and "floquet_tolerance" in cert.problem()
    old = {k: v for k, v in doc.items() if k not in ("floquet_tolerance", "floquet_tolerance_method")}
    assert recertify(parse_design(old)).ok  # a file written before issue 9
    lm = doc["lemma1"]  # the Lemma 1 multipliers of A1 by the same rule
    a1 = max(np.hypot(*z) for z in lm["A1_multipliers"])
    assert lm["A1_tolerance"] >= FLOQUET_FLOOR and doc["conditions"]["a1_stable"] == (a1 + lm["A1_tolerance"] < 1)
    cert = recertify(parse_design(dict(doc, lemma1=dict(lm, A1_tolerance=1e-15))))
    assert not cert.ok and "lemma1.A1_tolerance" in cert.problem()


def test_modal_design_records_the_per_mode_rule():
    doc = json.loads((ROOT / "generated" / "two_dof_rayleigh" / "design.json").read_text())
    methods = doc["floquet_tolerance_method"]
    assert len(methods) == doc["n"] == len(doc["floquet_tolerance"])
    for tol, fmax, m in zip(doc["floquet_tolerance"], doc["floquet_max"], methods):
        assert m["levels"] == [256, 512, 1024] and m["values"][0] == fmax and tol >= m["floor"]
        assert m["ratio_range"] == list(RK4_RATIO_RANGE)
    # the full loop: its exact multipliers are the union of the modes', so defect + the largest mode bound
    full_tol = doc["closed_loop_floquet_tolerance"]
    assert full_tol == pytest.approx(doc["multiplier_defect"] + max(doc["floquet_tolerance"]), rel=1e-12)
    assert doc["conditions"]["full_floquet"] == (doc["closed_loop_floquet_max"] + full_tol < 1)
