"""The AHO for a new load (issue 19, item 4): gains and initial estimates chosen from ``mode`` and ``amplitude``.

Sources of the asserted numbers: the rules of :mod:`cpgdesign.design.aho.choose` recomputed
here from ``(m, d, k)`` (closed forms of the module docstring), Theorem 5's averaged matrix
``B = -(T/2) diag(2 eta~/d, kappa~/(omega d))`` (its factor 2: tests/design/design_aho_lemma_test.py)
against the numerical Lemma 1 ``B``, the natural
frequency ``sqrt(k/m)`` and damping ``d`` of (3.20)/(3.22), and the 1 % band of the issue.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from cpgdesign.cli.commands.aho import run_design, run_simulate
from cpgdesign.design.aho.basin import CRITERION, entrainment_check
from cpgdesign.design.aho.choose import choose_aho, default_horizon, default_initial_state
from cpgdesign.design.aho.lemma import entrainment_split, lemma1
from cpgdesign.design.aho.simulate import controller_from_spec
from cpgdesign.design.spec.parse import parse_spec

#: The first-time user's plant of issue 19.
NEW_PLANT = {"m": 0.5, "d": 8.0, "k": 20.0}
#: Thesis Fig. 3.3 gains (sec. 3.6.2).
FIG33_GAINS = {"mu": 2.0, "gamma": 1.0, "eta": 3.0, "kappa": 1.0}


def _spec(plant, amplitude=1.0, **aho):
    return parse_spec({"name": "newload", "plant": plant,
                       "aho": {"mode": "entrainment", "amplitude": amplitude, **aho}})


def test_chosen_gains_follow_the_stated_rules():
    m, d, k = NEW_PLANT.values()
    alpha = 0.3
    ch = choose_aho(_spec(NEW_PLANT, alpha))
    w = math.sqrt(k / m)
    zeta = d / (2 * m * w)
    rho = zeta - math.sqrt(zeta**2 - 1)  # overdamped: the slow root of s^2 + 2 zeta s + 1
    lam = 0.3 * min(rho, 0.5)
    expected = {"mu": w / alpha**2, "gamma": w * min(rho, 0.25 / (4 * zeta)),
                "eta": 4 * zeta * lam * w**2 / alpha**2, "kappa": 2 * zeta * lam * m * w**2 / alpha**2}
    for key, value in expected.items():
        assert ch.choices[key]["source"] == "picked" and ch.choices[key]["why"]
        assert_allclose(ch.gains[key], value, rtol=1e-12, err_msg=key)
    assert ch.gains["zeta"] is None and "zeta" not in ch.choices
    assert_allclose(ch.choices["y1_0"]["value"], w, rtol=1e-12)
    assert ch.choices["y2_0"]["value"] == 0.0
    T = 2 * math.pi / w
    assert_allclose(ch.choices["t_end"]["value"], max(50 * T, 12 / (lam * w)), rtol=1e-12)


def test_both_slow_rates_are_the_target_rate_of_lemma1():
    """Rule 1 sets the eigenvalues of Theorem 5's B (with its factor 2) to -2 lambda T and -lambda T; the numerical
    Lemma 1 B agrees."""
    spec = _spec(NEW_PLANT)
    ch = choose_aho(spec)
    c = controller_from_spec(spec)
    p = spec.plant
    split = entrainment_split(c, p.M, p.D, p.K)
    eig = np.sort(np.real(np.linalg.eigvals(lemma1(split).B))) / split.period
    assert_allclose(eig, [-2 * ch.rates["slow_target"], -ch.rates["slow_target"]], rtol=1e-6)


def test_given_gains_are_held_and_the_others_picked():
    ch = choose_aho(_spec(NEW_PLANT, mu=2.0, eta=3.0))
    assert ch.gains["mu"] == 2.0 and ch.gains["eta"] == 3.0
    assert {k: v["source"] for k, v in ch.choices.items() if k in FIG33_GAINS} == \
        {"mu": "spec", "gamma": "picked", "eta": "spec", "kappa": "picked"}


def test_gains_scale_with_the_load():
    """Dimensionless gains (module docstring) depend on zeta_p only: the same for a load 1000 times heavier, 10 times
    faster and a tenth of the amplitude."""
    m, d, k = NEW_PLANT.values()
    s, f, a = 1000.0, 10.0, 0.1
    base, big = choose_aho(_spec(NEW_PLANT)).gains, choose_aho(_spec({"m": s * m, "d": s * f * d, "k": s * f * f * k},
                                                                     amplitude=a)).gains
    assert_allclose([big["mu"] * a**2 / f, big["gamma"] / f, big["eta"] * a**2 / f**2,
                     big["kappa"] * a**2 / (s * f**2)], [base[k] for k in FIG33_GAINS], rtol=1e-12)


@settings(max_examples=4, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(omega=st.floats(0.5, 20.0), zeta=st.floats(0.05, 3.0), m=st.floats(0.1, 10.0), amplitude=st.floats(0.05, 5.0))
def test_random_loads_entrain_within_one_percent(omega, zeta, m, amplitude):
    """m, d, k over decades (natural frequency 0.5-20 rad/s), only mode and amplitude given."""
    k, d = m * omega**2, 2 * zeta * m * omega
    spec = _spec({"m": m, "d": d, "k": k}, amplitude)
    ch = choose_aho(spec)
    check = entrainment_check(controller_from_spec(spec), spec.plant.M, spec.plant.D, spec.plant.K,
                              default_initial_state(ch.scales), default_horizon(ch))
    assert check.entrained, (check.outcome, check.reason)
    assert abs(check.final_estimates["y1"] - math.sqrt(k / m)) <= CRITERION * math.sqrt(k / m)
    assert abs(check.final_estimates["y2"] - d) <= CRITERION * d


def _c_nominal(tmp_path, plant, amplitude) -> dict:
    """``aho design`` -> ``codegen`` (double, 1 kHz) -> ``verify --scenario nominal`` on the host: verify.json."""
    from cpgdesign.codegen import generate
    from cpgdesign.design.aho.design import design_aho
    from cpgdesign.verification import verify

    des = design_aho(_spec(plant, amplitude))
    assert des.verified, des.failed
    generate(des.document(), tmp_path / "c")
    return verify(tmp_path / "c", scenario="nominal", build_dir=tmp_path / "b").document.to_dict()


@pytest.mark.parametrize("plant", [{"m": 1.0, "d": 16.0, "k": 40.0}, {"m": 1.0, "d": 120.0, "k": 400.0}],
                         ids=["d_over_m_16", "d_over_m_120"])
def test_heavily_damped_loads_entrain_in_c_at_the_natural_frequency(tmp_path, plant):
    """The sampled AHO's force from the state at the sample's end (no loop delay): on plants where one
    sample of delay would lower the entrained frequency by d dt / (2 m) (0.8 % and 6 % at 1 kHz), the C
    loop oscillates at sqrt(k/m) with the amplitude alpha (tracking_error, phase fitted, within verify's
    limit) and stays within verify's discretization limit of the continuous loop, with no status bit."""
    res = _c_nominal(tmp_path, plant, 0.3)
    assert res["pass"] is True, res["failed"]
    assert res["status_counts"]["nonzero_steps"] == 0
    # One sample of delay: frequency off by f = d dt / (2 m), a phase ramp of 2 pi 10 f over the 10-period
    # window, whose least-squares residual after the fitted phase is (2 pi 10 f)^2 / 12 of the amplitude^2.
    f = plant["d"] * res["dt"] / (2 * plant["m"])
    assert res["tracking_error"] < 1e-4 * (2 * math.pi * 10 * f) ** 2 / 12  # below 1 % of that frequency offset
    assert abs(res["discretization_phase_drift"]) < 0.1


@settings(max_examples=2, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(omega=st.floats(0.5, 20.0), zeta=st.floats(0.05, 3.0), m=st.floats(0.1, 10.0), amplitude=st.floats(0.05, 5.0))
def test_random_loads_pass_nominal_in_c(tmp_path_factory, omega, zeta, m, amplitude):
    """The shipped C of a random AHO load with only mode and amplitude passes verify's nominal scenario."""
    k, d = m * omega**2, 2 * zeta * m * omega
    res = _c_nominal(tmp_path_factory.mktemp("aho"), {"m": m, "d": d, "k": k}, amplitude)
    assert res["pass"] is True, res["failed"]
    assert res["status_counts"]["nonzero_steps"] == 0


def test_two_dof_load_with_mode_and_amplitude_only():
    spec = parse_spec({"name": "two", "plant": {"M": [[1.0, 0.0], [0.0, 2.0]], "D": [[1.0, 0.2], [0.2, 2.0]],
                                                "K": [[4.0, 1.0], [1.0, 18.0]]},
                       "aho": {"mode": "entrainment", "amplitude": 0.5}})
    ch = choose_aho(spec)
    assert ch.gains["zeta"] == 2 * ch.gains["kappa"] and ch.choices["zeta"]["source"] == "picked"
    p = spec.plant
    check = entrainment_check(controller_from_spec(spec), p.M, p.D, p.K, default_initial_state(ch.scales),
                              default_horizon(ch))
    w = math.sqrt(np.min(np.linalg.eigvals(np.linalg.solve(p.M, p.K)).real))  # the lowest mode, by default
    assert check.entrained and abs(check.final_estimates["y1"] - w) <= CRITERION * w


def test_simulate_with_mode_and_amplitude_only_writes_choices_and_basin(tmp_path):
    log = io.StringIO()
    assert run_simulate(_spec(NEW_PLANT), tmp_path, log=log) == 0
    summ = json.loads((tmp_path / "summary.json").read_text())
    w = math.sqrt(NEW_PLANT["k"] / NEW_PLANT["m"])
    assert summ["outcome"] == "entrained" and summ["true_values"] == pytest.approx({"y1": w, "y2": 8.0})
    assert summ["final_estimates"] == pytest.approx({"y1": w, "y2": 8.0}, rel=CRITERION)
    assert summ["entrainment"]["within_1_percent"] is True
    assert summ["choices"]["eta"]["source"] == "picked" and summ["certificate_scope"].startswith("local")
    basin = summ["basin"]
    assert set(basin) >= {"grid", "fraction", "criterion", "entrained"}
    assert_allclose(basin["grid"]["y1_0"], np.array([0.3, 0.5, 0.7, 1.0, 1.5, 2.0, 3.0]) * w)
    grid = np.array(basin["entrained"])
    assert basin["fraction"] == pytest.approx(grid.mean())
    assert grid[3, 0]  # y1(0) = omega, y2(0) = 0 is the default initial state, which entrained above
    assert "basin: " in log.getvalue() and "chosen: eta = " in log.getvalue()


def test_locally_certified_design_that_collapses_is_not_verified(tmp_path):
    """Floquet-stable (Lemma 1 is local) but the run from the default initial state collapses: exit 3."""
    spec = _spec({"m": 1.0, "d": 2.0, "k": 1.0}, mu=1.0, gamma=1.0, eta=0.8, kappa=0.4)
    log = io.StringIO()
    assert run_design(spec, tmp_path, log=log) == 3
    doc = json.loads((tmp_path / "design.json").read_text())
    assert doc["conditions"]["floquet"] is True and doc["conditions"]["entrainment"] is False
    assert doc["verified"] is False and doc["entrainment"]["outcome"] == "collapsed"
    assert doc["certificate_scope"].startswith("local")
    assert {doc["choices"][k]["source"] for k in FIG33_GAINS} == {"spec"}
    assert "entrainment: FAILED: " in log.getvalue() and "NOT verified: failed entrainment" in log.getvalue()


def test_collapsed_simulation_is_exit_3_with_none_where_no_value_exists(tmp_path):
    """The issue's spec (fig 3.3 gains) from the old default y(0) = (1, 0) collapses: exit 3, amplitude None."""
    spec = parse_spec({"name": "given", "plant": NEW_PLANT, "aho": {"mode": "entrainment", "amplitude": 1.0,
                                                                     **FIG33_GAINS},
                       "simulation": {"t_end": 60.0, "y0": [1.0, 0.0]}})
    assert run_simulate(spec, tmp_path, log=io.StringIO()) == 3
    summ = json.loads((tmp_path / "summary.json").read_text())
    assert summ["outcome"] == "collapsed" and summ["converged"] is False
    assert summ["amplitude"]["z_modal"] is None and summ["entrainment"]["within_1_percent"] is False
    assert summ["choices"]["y1_0"] == {"value": 1.0, "source": "spec", "why": "given in [simulation].y0"}


def test_failed_integration_is_exit_3_with_a_summary(tmp_path, monkeypatch):
    from cpgdesign.cli.commands import aho as cmd
    from cpgdesign.design.errors import NumericalError

    def boom(spec):
        raise NumericalError("simulation diverged (non-finite state)")

    monkeypatch.setattr(cmd, "simulate_spec", boom)
    assert run_simulate(_spec(NEW_PLANT), tmp_path, log=io.StringIO()) == 3
    summ = json.loads((tmp_path / "summary.json").read_text())
    assert summ["outcome"] == "integration failed" and summ["final_estimates"] is None
    assert summ["basin"]["fraction"] is not None
