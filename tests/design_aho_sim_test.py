"""Simulations of the AHO: thesis Figs 3.1, 3.3, 3.4 and accuracy against SciPy.

Sources: sec. 3.6.1-3.6.3 of the thesis (gains, plants, initial states, the values the
estimates converge to, "t = 280 to reach within 5% error" for y3 in Fig 3.4); SciPy's
DOP853 with rtol 1e-11 on the independent transcription in aho_reference.py.
"""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

import aho_reference as ref
from cpgdesign.design import parse_spec
from cpgdesign.design.models import aho
from cpgdesign.design.aho import simulate as S
from cpgdesign.cli.commands.aho import run_simulate
from cpgdesign.design.errors import SpecError

FIG33_X0 = np.ones(6)  # the thesis does not state Fig 3.3's initial state; all ones as in Fig 3.4


def _fig31(t_end):
    g = {k: ref.FIG31[k] for k in ("mu", "gamma", "eta", "kappa")}
    return S.simulate_oscillator(aho.adaptive_oscillator(**g), S.Signal(1.0, 30.0, np.pi / 2), ref.FIG31["x0"], t_end)


def _fig33(t_end):
    f = ref.FIG33
    c = aho.entrainment_controller(1, f["alpha"], f["mu"], f["gamma"], f["eta"], f["kappa"])
    return S.simulate_entrainment(c, f["plants"], FIG33_X0, t_end)


def test_fig31_estimates_converge_within_a_few_cycles():
    res = _fig31(10.0)
    summ = S.summarize(res)
    period = 2 * np.pi / 30
    assert_allclose([summ.final_estimates["y1"], summ.final_estimates["y2"]], [30.0, 1.0], rtol=1e-6)
    for name in ("y1", "y2"):  # "within several cycles" (sec. 3.6.1)
        assert summ.settling_time[name] < 6 * period
    assert_allclose(summ.amplitude["x1"], 1.0, rtol=1e-4)
    assert_allclose(summ.frequency["x1"], 30.0, rtol=1e-4)
    # x1 synchronizes with z = cos(30 t)
    tail = res.t > 8.0
    assert np.abs(res.column("x1")[tail] - np.cos(30 * res.t[tail])).max() < 1e-5
    assert summ.converged


def test_fig33_estimates_follow_plant_switch():
    res = _fig33(70.0)
    summ = S.summarize(res)
    first, second = summ.segments
    assert_allclose([first["true_values"]["y1"], first["true_values"]["y2"]], [2.0, 2.0])  # (omega_n, d) before 30
    assert_allclose([second["true_values"]["y1"], second["true_values"]["y2"]], [4.0, 5.0])  # and after
    assert_allclose(list(first["estimates_at_end"].values()), [2.0, 2.0], rtol=1e-4)
    assert_allclose(list(summ.final_estimates.values()), [4.0, 5.0], rtol=1e-4)
    assert all(v is not None for v in first["settling_time"].values())
    assert_allclose(summ.amplitude["z_modal"], 1.0, rtol=1e-3)  # amplitude alpha = 1
    assert_allclose(summ.frequency["z_modal"], 4.0, rtol=1e-3)
    assert summ.converged


def test_fig34_multi_dof_entrainment():
    f = ref.FIG34
    tr = aho.modal_transform(np.eye(3), ref.NABLA, ref.LAMBDA, [1.0, 0.0, 0.0])
    c = aho.entrainment_controller(3, f["alpha"], f["mu"], f["gamma"], f["eta"], f["kappa"], f["zeta"], transform=tr)
    res = S.simulate_entrainment(c, [(0.0, np.eye(3), ref.NABLA, ref.LAMBDA)], np.ones(12), 300.0)
    summ = S.summarize(res)
    st = summ.settling_time
    assert st["y1"] < 30 and st["y2"] < 30  # "quickly converge to omega1 = 3 and d = 2"
    y3_time = max(st["y3_1"], st["y3_2"])
    assert abs(y3_time - 280.0) < 20.0  # "t = 280 to reach within 5% error"
    assert_allclose([summ.final_estimates["y1"], summ.final_estimates["y2"]], [3.0, 2.0], rtol=2e-3)
    assert_allclose(summ.amplitude["z_modal"], 1.0, rtol=1e-3)
    zm = res.states[:, :3] @ tr.t_in.T
    early, late = np.abs(zm[(res.t > 10) & (res.t < 20), 1:]).max(), np.abs(zm[res.t > 290, 1:]).max()
    assert late < 0.05 and late < 0.1 * early  # "the other two modes z2 are successfully converging to zero"


def test_simulation_matches_scipy_fig33_with_switch():
    f = ref.FIG33
    res = _fig33(40.0)
    sel = slice(None, None, 50)
    t = res.t[sel]
    g = {k: f[k] for k in ("mu", "gamma", "eta", "kappa", "alpha")}
    before, after = t[t <= 30.0], t[t >= 30.0]
    x_a = ref.solve(lambda tt, x: ref.single_loop_rhs(x, 1.0, 2.0, 4.0, **g), FIG33_X0, before)
    x_b = ref.solve(lambda tt, x: ref.single_loop_rhs(x, 1.0, 5.0, 16.0, **g), x_a[-1], after)
    expected = np.vstack([x_a, x_b[1:]])
    assert_allclose(res.states[sel], expected, atol=1e-6)  # estimates must agree to 1e-4 (issue 4)


def test_simulation_matches_scipy_fig31():
    res = _fig31(3.0)
    g = {k: ref.FIG31[k] for k in ("mu", "gamma", "eta", "kappa")}
    t = res.t[::20]
    expected = ref.solve(lambda tt, x: ref.oscillator_rhs(x, np.cos(30 * tt), **g), ref.FIG31["x0"], t)
    assert_allclose(res.states[::20], expected, atol=1e-6)


def test_settling_time_and_last_cycles_on_known_signals():
    t = np.linspace(0, 10, 10001)
    v = 1.0 + np.exp(-t)  # |v - 1| <= 0.05 from t = ln 20
    assert_allclose(S.settling_time(t, v, 1.0), np.log(20), atol=2e-3)
    assert S.settling_time(t, 1 + 0 * t + 0.2, 1.0) is None
    cyc = S.last_cycles(t, 2.5 * np.sin(3.0 * t + 0.3) + 0.1)
    assert_allclose([cyc.amplitude, cyc.frequency], [2.5, 3.0], rtol=1e-5)


FIG33_SPEC = {
    "name": "fig33",
    "plant": {"m": 1.0, "d": 2.0, "k": 4.0},
    "aho": {"mode": "entrainment", "amplitude": 1.0, "mu": 2.0, "gamma": 1.0, "eta": 3.0, "kappa": 1.0},
    "simulation": {"t_end": 60.0, "z0": [1.0], "zdot0": [1.0], "x0": [1.0, 1.0], "y0": [1.0, 1.0]},
    "plant_schedule": [{"t": 30.0, "m": 1.0, "d": 5.0, "k": 16.0}],
}


def test_run_simulate_writes_contract_files(tmp_path):
    spec = parse_spec(FIG33_SPEC)
    assert run_simulate(spec, tmp_path) == 0
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,z1,x1,x2,y1,y2"
    summ = json.loads((tmp_path / "summary.json").read_text())
    assert summ["converged"] and set(summ["settling_time"]) == {"y1", "y2"}
    assert_allclose([summ["final_estimates"]["y1"], summ["final_estimates"]["y2"]], [4.0, 5.0], rtol=1e-3)
    assert (tmp_path / "simulation.png").stat().st_size > 0


def test_run_simulate_multi_dof_columns_and_not_converged(tmp_path):
    spec = parse_spec({
        "name": "fig34",
        "plant": {"M": np.eye(3).tolist(), "D": ref.NABLA.tolist(), "K": ref.LAMBDA.tolist(),
                  "mode_shape": [1.0, 0.0, 0.0]},
        "aho": {"mode": "entrainment", "amplitude": 1.0, "mu": 2.0, "gamma": 1.0, "eta": 1.0, "kappa": 1.0,
                "zeta": 1.0},
        "simulation": {"t_end": 20.0, "z0": [1.0] * 3, "zdot0": [1.0] * 3, "x0": [1.0, 1.0], "y0": [1.0] * 4},
    })
    assert run_simulate(spec, tmp_path) == 3  # y3 needs ~280 s (Fig 3.4): not converged at 20 s
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0]
    assert header == "t,z1,z2,z3,x1,x2,y1,y2,y3_1,y3_2"


def test_run_simulate_oscillator_mode_has_no_z(tmp_path):
    spec = parse_spec({
        "name": "fig31",
        "aho": {"mode": "oscillator", "mu": 1.0, "gamma": 10.0, "eta": 50.0, "kappa": 2.0},
        "input": {"amplitude": 1.0, "omega": 30.0, "phase": np.pi / 2},
        "simulation": {"t_end": 5.0, "x0": [0.0, 1.0], "y0": [40.0, 2.0]},
    })
    assert run_simulate(spec, tmp_path) == 0
    assert (tmp_path / "trajectory.csv").read_text().splitlines()[0] == "t,x1,x2,y1,y2"


def test_run_simulate_bad_initial_state(tmp_path):
    bad = dict(FIG33_SPEC, simulation={"t_end": 5.0, "y0": [1.0, 1.0, 1.0]})
    with pytest.raises(SpecError, match=r"\[simulation\]\.y0"):
        run_simulate(parse_spec(bad), tmp_path)
    bad = dict(FIG33_SPEC, plant={"m": 1.0, "d": 2.0, "k": 0.0})
    with pytest.raises(SpecError, match=r"\[plant\]\.k"):
        run_simulate(parse_spec(bad), tmp_path)
