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


# ----------------------------------------------------------------------------- what happened (summary outcome)
def _fig33_controller():
    f = ref.FIG33
    return aho.entrainment_controller(1, f["alpha"], f["mu"], f["gamma"], f["eta"], f["kappa"])


def _mirror_state(X):
    """The symmetry (x2, y1) -> (-x2, -y1) of (3.21) on a state (z, z', x1, x2, y1, y2)."""
    return np.asarray(X, float) * np.array([1, 1, 1, -1, -1, 1])


def test_run_on_the_mirror_orbit_is_entrained():
    c = _fig33_controller()
    natural = aho.entrainment_target(c, 1.0, 2.0, 4.0).state(c, 0.0)[0]  # (0, 2, 0, 1, 2, 2): z = sin 2t
    X0 = _mirror_state(natural)  # (0, 2, 0, -1, -2, 2): y1 = -omega_n, x2 = -z'/omega_n
    res = S.simulate_entrainment(c, [(0.0, 1.0, 2.0, 4.0)], X0, 60.0)
    summ = S.summarize(res)
    assert summ.converged and summ.outcome == S.MIRROR == "entrained (mirror orbit y1 = -omega)"
    assert_allclose([summ.final_estimates["y1"], summ.final_estimates["y2"]], [-2.0, 2.0], rtol=1e-6)
    assert summ.diagnosis["x2_relation"]["mirror"] < 1e-6 < 1.0 < summ.diagnosis["x2_relation"]["natural"]
    assert summ.diagnosis["failed"] == [] and summ.failure_lines() == []
    assert_allclose(res.column("z1"), np.sin(2 * res.t), atol=1e-6)  # the plant moves as on the natural orbit


def test_mirror_image_of_the_fig33_run_ends_on_the_mirror_orbit():
    c = _fig33_controller()
    plant = [(0.0, 1.0, 2.0, 4.0)]
    res = S.simulate_entrainment(c, plant, FIG33_X0, 40.0)
    mirrored = S.simulate_entrainment(c, plant, _mirror_state(FIG33_X0), 40.0)
    assert_allclose(mirrored.states, res.states * _mirror_state(np.ones(6)), atol=1e-7)  # the symmetry
    assert S.summarize(res).outcome == S.ENTRAINED and S.summarize(mirrored).outcome == S.MIRROR


def test_oscillator_mirror_orbit_is_entrained():
    g = {k: ref.FIG31[k] for k in ("mu", "gamma", "eta", "kappa")}
    res = S.simulate_oscillator(aho.adaptive_oscillator(**g), S.Signal(1.0, 30.0, np.pi / 2), (0.0, -1.0, -40.0, 2.0),
                                10.0)
    summ = S.summarize(res)
    assert summ.converged and summ.outcome == S.MIRROR
    assert_allclose(summ.final_estimates["y1"], -30.0, rtol=1e-6)


#: A collapsing run, found by probing the Fig 3.3 gains and initial state (all ones) on plants
#: (1, d, k), d in {0.5, 2, 5}, k in {4, 9, 16, 25, 36, 64, 100, 400}: with d = 2, k <= 16 entrains,
#: k >= 25 collapses.  (1, 2, 25), omega_n = 5, reaches the equilibrium z = 0, x = (0, 1), y1 = 0
#: (there u = y1 y2 x2 = 0 and sigma = 0) by t = 30.
COLLAPSE_PLANT = (1.0, 2.0, 25.0)


def test_collapsing_run_is_diagnosed_collapsed():
    res = S.simulate_entrainment(_fig33_controller(), [(0.0, *COLLAPSE_PLANT)], FIG33_X0, 60.0)
    summ = S.summarize(res)
    assert not summ.converged and summ.outcome == S.COLLAPSED
    d = summ.diagnosis
    assert abs(summ.final_estimates["y1"]) < 1e-6 and d["peak_amplitude"]["z_modal"] < 1e-6
    failed = {f["condition"]: f for f in d["failed"]}
    assert set(failed) == {"y1", "y2", "amplitude"}
    assert failed["y1"]["true_value"] == pytest.approx(5.0) and failed["amplitude"]["value"] is None
    assert "y1 -> 0" in d["reason"] and "the oscillation died out" in d["reason"]
    assert d["window"] == pytest.approx(5 * 2 * np.pi / 5.0)


def test_short_run_is_not_settled_with_its_drift():
    summ = S.summarize(_fig33(3.0))  # y1 is still on its way from 1 to omega_n = 2
    assert not summ.converged and summ.outcome == S.NOT_SETTLED
    d = summ.diagnosis
    assert d["window"] == pytest.approx(1.5)  # half the run: shorter than 5 periods
    assert d["drift"]["y1"] > 0.1 and "y1 changed by +" in d["reason"]
    lines = summ.failure_lines()
    assert lines[0].startswith("y1: ended at 1.8") and lines[-1].startswith("NOT converged: not settled: ")


def test_run_simulate_prints_the_failed_conditions(tmp_path):
    import io

    spec = parse_spec(dict(FIG33_SPEC, plant=dict(zip("mdk", COLLAPSE_PLANT)), plant_schedule=[],
                           simulation={"t_end": 60.0, "z0": [1.0], "zdot0": [1.0], "x0": [1.0, 1.0],
                                       "y0": [1.0, 1.0]}))
    log = io.StringIO()
    assert run_simulate(spec, tmp_path, log=log) == 3
    lines = [ln for ln in log.getvalue().splitlines() if not ln.startswith("fig33: basin: ")]
    assert [ln.split(":")[1].strip() for ln in lines] == ["y1", "y2", "amplitude", "NOT converged"]
    assert lines[0].startswith("fig33: y1: ended at ") and "true value 5" in lines[0]
    assert lines[-1].startswith("fig33: NOT converged: collapsed: y1 -> 0")
    summ = json.loads((tmp_path / "summary.json").read_text())
    assert summ["outcome"] == "collapsed" and summ["converged"] is False
    assert [f["condition"] for f in summ["diagnosis"]["failed"]] == ["y1", "y2", "amplitude"]
    assert all(f["message"] in log.getvalue() for f in summ["diagnosis"]["failed"])


FIG33_GAINS_TOML = """
    name = "{name}"
    [plant]
    m = 1.0
    d = 2.0
    k = {k}
    [aho]
    mode = "entrainment"
    amplitude = 1.0
    mu = 2.0
    gamma = 1.0
    eta = 3.0
    kappa = 1.0
    [simulation]
    t_end = {t_end}
    z0 = [{z0}]
    zdot0 = [{zdot0}]
    x0 = {x0}
    y0 = {y0}
"""


def test_cli_aho_simulate_mirror_orbit_exit_0_and_collapse_exit_3(run_cli, write_spec, tmp_path):
    mirror = write_spec(FIG33_GAINS_TOML.format(name="mirror", k=4.0, t_end=30.0, z0=0.0, zdot0=2.0,
                                                x0=[0.0, -1.0], y0=[-2.0, 2.0]), "mirror.toml")
    res = run_cli("aho", "simulate", mirror, "--out", tmp_path / "m")
    assert res.status == 0 and res.out.startswith("mirror: entrained (mirror orbit y1 = -omega)\nmirror: basin: ")
    summ = json.loads((tmp_path / "m" / "summary.json").read_text())
    assert summ["converged"] is True and summ["outcome"] == "entrained (mirror orbit y1 = -omega)"
    collapse = write_spec(FIG33_GAINS_TOML.format(name="collapse", k=COLLAPSE_PLANT[2], t_end=60.0, z0=1.0,
                                                  zdot0=1.0, x0=[1.0, 1.0], y0=[1.0, 1.0]), "collapse.toml")
    res = run_cli("aho", "simulate", collapse, "--out", tmp_path / "c")
    assert res.status == 3
    assert "collapse: y1: ended at" in res.out and "collapse: amplitude: " in res.out
    assert "collapse: NOT converged: collapsed: " in res.out
