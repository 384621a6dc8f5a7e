"""The seeds' experiments carried to a design's world (design/models/worlds.py).

Sources: the references are the seeds' worlds (thesis sec. 2.6 Table 2.1; paper Sec. II-B Fig. 2; paper
Sec. III-C3 and model (23)), read here from the bundled specs and documents rather than retyped; the carried
worlds are checked against the ratios the module's rules state, computed independently in each test; the
random loads' runs against the scenarios' own pass checks (the "verified" promise: every scenario the toolkit
ships passes for a design the toolkit certified, on a load nobody bundled).
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib

import pytest
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from cpgdesign.codegen import CodegenSettings, generate
from cpgdesign.codegen.regenerate import GENERATED
from cpgdesign.design.documents import parse_design
from cpgdesign.design.rio.choose import choose_rio
from cpgdesign.design.spec.parse import parse_spec
from cpgdesign.verification.run import verify
from cpgdesign.verification.scenarios import build_scenario, paper_fig2_design, scenario_names
from cpgdesign.verification.scenarios_rio import PHYSICAL_LOAD_PLANT, SWITCH_ON, physical_load_world
from cpgdesign.design.models.worlds import (PAPER_FIG2_REFERENCE, PHYSICAL_LOAD_EXPERIMENT, PHYSICAL_LOAD_REFERENCE,
                                           TABLE_2_1_NOMINAL, TABLE_2_1_PERTURBED, TABLE_2_1_REFERENCE_FLOQUET, World,
                                           carry, design_world, settle_periods, settling_stretch, time_scale)

EXAMPLES = GENERATED.parent / "design" / "spec" / "examples"


def _bundled(name: str):
    return parse_design(json.loads((GENERATED / name / "design.json").read_text()))


def _spec_world(name: str) -> World:
    s = tomllib.loads((EXAMPLES / f"{name}.toml").read_text())
    p, h, t = s["plant"], s["human"], s["target"]
    return World(m=p["m"], d=p["d"], k=p["k"], alpha=h["alpha"], beta=h["beta"], a=t["amplitude"], omega=t["omega"])


def test_the_references_are_the_bundled_designs_worlds():
    """Table 2.1's nominal is thesis_sec26's world, model (23) rounded is physical_load's, Fig. 2's is its designs'."""
    assert _spec_world("thesis_sec26") == TABLE_2_1_NOMINAL
    pl = _spec_world("physical_load")
    assert (pl.m, pl.d, pl.k, pl.a, pl.omega) == tuple(getattr(PHYSICAL_LOAD_REFERENCE, q)
                                                     for q in ("m", "d", "k", "a", "omega"))
    assert design_world(parse_design(paper_fig2_design(9.0))) == PAPER_FIG2_REFERENCE
    assert PHYSICAL_LOAD_PLANT == (PHYSICAL_LOAD_EXPERIMENT.m, PHYSICAL_LOAD_EXPERIMENT.d, 0.0)


def test_on_its_reference_each_experiment_is_the_seeds_bit_for_bit():
    thesis = _bundled("thesis_sec26")
    assert carry(TABLE_2_1_PERTURBED, TABLE_2_1_NOMINAL, design_world(thesis)) == TABLE_2_1_PERTURBED
    assert time_scale(TABLE_2_1_NOMINAL, design_world(thesis)) == 1.0
    assert settling_stretch(thesis.floquet_certificate, TABLE_2_1_REFERENCE_FLOQUET) == 1.0
    pl = _bundled("physical_load")
    w, t_on = physical_load_world(pl)
    assert (w.m, w.d, w.k, w.a, w.omega, t_on) == (*PHYSICAL_LOAD_PLANT, math.pi / 8, math.pi / 2, SWITCH_ON)
    assert (w.alpha, w.beta) == (pl.human.alpha, pl.human.beta)
    sc = build_scenario("paper_fig2", paper_fig2_design(11.0))
    ph = sc.phases[0]
    assert (ph.M[0, 0], ph.D[0, 0], ph.K[0, 0], *sc.xp0) == (1.0, 10.0, 2.0, 1.0, 0.0)


def test_the_table_2_1_reference_multiplier_is_the_bundled_designs():
    fm = _bundled("thesis_sec26").floquet_certificate
    assert round(fm, 4) == TABLE_2_1_REFERENCE_FLOQUET
    assert math.ceil(settle_periods(TABLE_2_1_REFERENCE_FLOQUET)) == 11  # log(1e-3) / log(0.5215) = 10.6


_POS = st.floats(0.05, 50.0)


@settings(max_examples=200, deadline=None)
@given(m=_POS, d=_POS, k=st.one_of(st.just(0.0), _POS), af=st.floats(-0.5, 0.9), beta=st.floats(-20.0, 20.0),
       a=st.floats(0.01, 2.0), w=st.floats(0.1, 20.0))
def test_a_carried_world_keeps_the_experiments_ratios(m, d, k, af, beta, a, w):
    """The rules of the module notes, computed here from Table 2.1's printed numbers (not from the module)."""
    des = World(m=m, d=d, k=k, alpha=af * d, beta=beta, a=a, omega=w)
    p = carry(TABLE_2_1_PERTURBED, TABLE_2_1_NOMINAL, des)
    assert p.m == m and p.k == k
    assert p.d == pytest.approx(d * 15 / 10, rel=1e-12)
    assert p.a == pytest.approx(2 * a, rel=1e-12) and p.omega == pytest.approx(w * 1.2 / 2, rel=1e-12)
    assert p.d - p.alpha == pytest.approx((d - af * d) * (15 - 3) / (10 - 0), rel=1e-9, abs=1e-9 * d)
    assert p.k - p.beta == pytest.approx((k - beta) * (1 - 0.5) / (1 - 0), rel=1e-9, abs=1e-9 * (abs(k) + abs(beta)))
    kept = carry(PHYSICAL_LOAD_EXPERIMENT, PHYSICAL_LOAD_REFERENCE, des, human="design")
    assert (kept.alpha, kept.beta, kept.k, kept.a, kept.omega) == (des.alpha, des.beta, k, a, w)
    assert kept.m == pytest.approx(m * 1.176 / 1.18, rel=1e-12) and kept.d == pytest.approx(d * 25.83 / 25.8, rel=1e-12)
    assert carry(PAPER_FIG2_REFERENCE, PAPER_FIG2_REFERENCE, des) == des


def test_the_stretch_gives_a_slow_loop_its_settling_and_no_more_than_ten_times():
    assert settling_stretch(0.3, 0.5215) == 1.0 and settling_stretch(None, 0.5215) == 1.0
    assert settling_stretch(0.8934, 0.5215) == pytest.approx(math.log(0.5215) / math.log(0.8934), rel=1e-12)
    assert settling_stretch(0.999, 0.5215) == 10.0
    with pytest.raises(ValueError, match="human"):
        carry(TABLE_2_1_PERTURBED, TABLE_2_1_NOMINAL, TABLE_2_1_NOMINAL, human="nobody")
    with pytest.raises(ValueError, match="k: .* at 0"):
        carry(dataclasses.replace(PHYSICAL_LOAD_EXPERIMENT, k=1.0), PHYSICAL_LOAD_REFERENCE, TABLE_2_1_NOMINAL)


# ----------------------------------------------------------------------------- random loads, every scenario
def _random_spec(m, d, k, a, w, af, beta) -> dict:
    return parse_spec(dict(name="carried", plant=dict(m=m, d=d, k=k), target=dict(amplitude=a, omega=w),
                           human=dict(alpha=af * d, beta=beta)), source="test")


#: The load on which the shipped thesis_table_2_1 latched FAULT before the experiments were carried (the
#: design certified: g 11.16, h 0.72, mu 1.01, varpi 4.84, delta 8.17; the thesis's 2 rad target moved the running
#: mean of z past OFFSET_MAX = a / 2); and a small target (0.05 rad) that every seed-world scenario faulted on.
FOUND = [dict(m=2.3, d=9.1, k=7.5, a=0.27, w=2.2, af=1.1 / 9.1, beta=-1.8),
         dict(m=2.3, d=9.1, k=7.5, a=0.05, w=2.2, af=1.1 / 9.1, beta=-1.8)]


# the loads found so far, not drawn: a load runs its choice and every 1-DOF RIO scenario on the host, 1-2 minutes
# on one core (the stretched thesis_table_2_1 and the Python mirror's replay of it); the random draws of the same
# job are benchmarks/carried_scenarios.py's, and the choice's own properties on drawn loads are
# tests/design/design_rio_choose_test.py's
@settings(max_examples=1, deadline=None, phases=[Phase.explicit],
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(m=st.floats(0.2, 5.0), d=st.floats(1.0, 30.0), k=st.sampled_from([0.0, 2.0, 20.0]),
       a=st.floats(0.05, 0.8), w=st.floats(1.5, 4.0), af=st.floats(0.0, 0.3), beta=st.floats(-3.0, -0.1))
@example(**FOUND[0])
def test_a_design_for_a_random_load_passes_every_scenario_the_toolkit_ships(tmp_path_factory, m, d, k, a, w, af,
                                                                            beta):
    ch = choose_rio(_random_spec(m, d, k, a, w, af, beta))
    assert ch.design.verified
    root = tmp_path_factory.mktemp("carried")
    generate(ch.design.document(), root / "double", CodegenSettings(real="double"))
    # the rig's margin report (20-60 s) decides nothing (rig_margins.rig_report: the failed checks come before it);
    # tests/verification/verification_rig_test.py runs it
    no_margins = root / "rig.toml"
    no_margins.write_text("[rig]\nmargins = false\n")
    failed = {}
    for name in scenario_names("rio"):
        r = verify(root / "double", scenario=name, build_dir=root / "build", with_without=False,
                   rig=no_margins if name == "rig" else None).document.to_dict()
        if not r["pass"]:
            failed[name] = r["failed"]
    assert not failed, failed


# ----------------------------------------------------------------------------- the choice's Table 2.1 check
def test_the_choices_table_2_1_check_predicts_the_scenario_on_the_c(tmp_path):
    """design/rio/experiments.py on the orbit of (10) against thesis_table_2_1 on the shipped C of thesis_sec26 (the
    perturbed window's effort ratio, an independent closed-loop run), and its refusal of the light load's first
    candidate (varpi 0.258 below omega = 0.5: the C saturated on 139477 samples, effort ratio 3.7)."""
    from cpgdesign.design.rio.experiments import EFFORT_MAX, PEAK_MAX, table_2_1_check

    thesis = _bundled("thesis_sec26")
    chk = table_2_1_check(thesis, 0.9)
    assert chk["passes"] and chk["why"] is None
    r = verify(GENERATED / "thesis_sec26" / "double", scenario="thesis_table_2_1", build_dir=tmp_path,
               with_without=False).document.to_dict()
    assert chk["effort_ratio"] == pytest.approx(r["windows"]["perturbed"]["effort_ratio"], rel=0.05)
    assert chk["floquet_max"] == pytest.approx(0.6602, abs=1e-3)  # the perturbed loop's multiplier (rio robust's batch)
    light = parse_design({**json.loads((GENERATED / "thesis_sec26" / "design.json").read_text()),
                          "name": "light", "plant": {"m": 0.2, "d": 1.0, "k": 0.0},
                          "target": {"amplitude": 0.05, "omega": 0.5, "phase": 0.0},
                          "human": {"alpha": 0.0, "beta": -3.0},
                          "params": {"g": -0.08123463265482345, "h": 2.1, "mu": 1.01, "varpi": 0.2580977961775004,
                                     "delta": 0.95}})
    bad = table_2_1_check(light, 0.9)
    assert not bad["passes"] and bad["peak_ratio"] > PEAK_MAX and bad["effort_ratio"] > EFFORT_MAX
    assert "Table 2.1" in bad["why"]


# ----------------------------------------------------------------------------- the AHO's Fig. 3.3
def test_fig33_runs_the_designs_plant_schedule_and_refuses_a_design_without_one():
    """thesis_fig33's own schedule is Fig. 3.3's (sec. 3.6.2: (1, 2, 4) -> (1, 5, 16) at 30 s, z(0) = z'(0) = 1,
    60 s); a design with no [[plant_schedule]] gets exit 2 naming the table, not a run outside its envelope."""
    from cpgdesign.design.errors import SpecError

    doc = json.loads((GENERATED / "thesis_fig33" / "design.json").read_text())
    sc = build_scenario("fig33", doc)
    assert [(p.t, p.M[0, 0], p.D[0, 0], p.K[0, 0]) for p in sc.phases] == [(0.0, 1.0, 2.0, 4.0), (30.0, 1.0, 5.0, 16.0)]
    assert tuple(sc.xp0) == (1.0, 1.0) and sc.t_end == 60.0
    with pytest.raises(SpecError, match=r"fig33: .*\[\[plant_schedule\]\]"):
        build_scenario("fig33", {k: v for k, v in doc.items() if k != "plant_schedule"})
