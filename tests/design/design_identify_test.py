"""Identification: human motor control (18)-(21) and plant ARX, on data synthesized here.

Ground truth comes from independent simulations in this file (scipy ``solve_ivp``):

* human: plant (1) with m = 2, d = 10, k = 0 driven by the mixed law (18) with
  the paper's Table I mixed-model values for that plant (m_hat = 2.38, d_hat =
  10.10, k_hat = 0, alpha = 8.52, beta = -1.02) along z_d of (22),
  ``(pi/3) sin(2 pi t / 9)``, for 50 s from Table III's initial state
  z(0) = pi/4, z'(0) = 0, sampled at non-uniform steps of 5..15 ms, with
  measurement noise sigma_z = 1e-3 rad and sigma_v = 0.05 N m;
* plant: the paper's model (23) (m = 1.18, d = 25.8, k = 0, velocity output) and
  a stiff plant (m = 2, d = 5, k = 16, position output) under an exponential
  chirp over the band of the paper's Appendix C (2 pi / 50 to 50 rad/s); an
  output-error ARX system simulated with scipy ``lfilter``; balanced reductions
  checked against Hankel singular values from scipy's Lyapunov solver.
"""

from __future__ import annotations

import json
import math
import sys
import tomllib

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.linalg import lstsq as scipy_lstsq

from cpgdesign.design.errors import SpecError
from cpgdesign.cli.values import parse_assignments
from cpgdesign.design.identify.human import (HUMAN_PARAMS, PLANT_KEYS, constrained_lstsq, fit_sinusoid,
                                       identify_human, load_human_data, local_poly_derivatives, read_csv)
from cpgdesign.design.identify.plant import d2c_zoh
from cpgdesign.cli.commands.identify import run_identify_human, run_identify_plant

# Table I (paper), m = 2, d = 10: the mixed model the synthetic human follows.
PLANT = {"m": 2.0, "d": 10.0, "k": 0.0}
TRUE = {"m_hat": 2.38, "d_hat": 10.10, "k_hat": 0.0, "alpha": 8.52, "beta": -1.02}
A_D, W_D = math.pi / 3, 2 * math.pi / 9          # eq. (22)
SIGMA_Z, SIGMA_V = 1e-3, 0.05


def _zd(t, order=0):
    return [A_D * np.sin(W_D * t), A_D * W_D * np.cos(W_D * t), -A_D * W_D**2 * np.sin(W_D * t)][order]


def _human_v(t, z, zdot, p=TRUE):
    return (p["m_hat"] * _zd(t, 2) + p["d_hat"] * _zd(t, 1) + p["k_hat"] * _zd(t)
            + p["alpha"] * (zdot - _zd(t, 1)) + p["beta"] * (z - _zd(t)))


def _write_csv(path, header, cols):
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


def write_human_csv(path, t, rng, sigma_z=SIGMA_Z, sigma_v=SIGMA_V):
    """The synthetic human recording at times ``t`` (module notes): columns t, z, z_d, v.

    Plant (1) with :data:`PLANT` under the mixed law (18) with :data:`TRUE` along
    (22) from z(0) = pi/4, z'(0) = 0 (scipy ``solve_ivp``, DOP853), then noise of
    ``sigma_z`` on z and ``sigma_v`` on v drawn from ``rng`` (z first).
    """
    m, d, k = PLANT["m"], PLANT["d"], PLANT["k"]
    sol = solve_ivp(lambda tt, x: [x[1], (_human_v(tt, x[0], x[1]) - d * x[1] - k * x[0]) / m], (0.0, t[-1]),
                    [math.pi / 4, 0.0], t_eval=t, method="DOP853", rtol=1e-11, atol=1e-12)
    z, zdot = sol.y
    v = _human_v(t, z, zdot)
    return _write_csv(path, ["t", "z", "z_d", "v"],
                      [t, z + sigma_z * rng.standard_normal(t.size), _zd(t), v + sigma_v * rng.standard_normal(t.size)])


@pytest.fixture(scope="module")
def human_csv(tmp_path_factory):
    rng = np.random.default_rng(2020)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.015, 6000)])
    t = t[t <= 50.0]
    return write_human_csv(tmp_path_factory.mktemp("human") / "human.csv", t, rng)


@pytest.fixture(scope="module")
def human_run(human_csv, tmp_path_factory):
    out = tmp_path_factory.mktemp("human_out")
    status = run_identify_human(human_csv, out, fix={"k_hat": 0.0}, plant=PLANT)
    return status, json.loads((out / "identified.json").read_text()), (out / "human.toml").read_text()


# --------------------------------------------------------------------------- options


def test_parse_assignments_ok():
    assert parse_assignments("k_hat=0", HUMAN_PARAMS) == {"k_hat": 0.0}
    assert parse_assignments(" m=2, d=10 ,k=0", PLANT_KEYS, "--plant") == {"m": 2.0, "d": 10.0, "k": 0.0}


@pytest.mark.parametrize("text, match", [
    ("", "empty"), ("k_hat", "expected name=value"), ("gamma=1", "unknown name 'gamma'"),
    ("k_hat=0,k_hat=1", "given twice"), ("k_hat=abc", "not a number"), ("k_hat=nan", "not finite"),
])
def test_parse_assignments_errors(text, match):
    with pytest.raises(SpecError, match=match) as exc:
        parse_assignments(text, HUMAN_PARAMS, "--fix")
    assert str(exc.value).startswith("--fix:") and "\n" not in str(exc.value)


def test_plant_option_needs_all_keys(human_csv, tmp_path):
    with pytest.raises(SpecError, match="--plant: missing k"):
        run_identify_human(human_csv, tmp_path, plant={"m": 2.0, "d": 10.0})


# --------------------------------------------------------------------------- CSV errors


def _bad(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _rows(n, fmt=lambda i: f"{0.01 * i},0,0,0"):
    return "".join(fmt(i) + "\n" for i in range(n))


@pytest.mark.parametrize("body, match", [
    ("t,z,v\n" + _rows(30, lambda i: f"{i},0,0"), r"missing column 'z_d'"),
    ("t,z,z_d,v\n" + _rows(30).replace("0.05,0,0,0", "0.05,x1,0,0"), r"row 6, column 'z': not a number \('x1'\)"),
    ("t,z,z_d,v\n" + _rows(30).replace("0.07,0,0,0", "0.07,0,nan,0"), r"row 8, column 'z_d': nan"),
    ("t,z,z_d,v\n" + _rows(30).replace("0.09,0,0,0", "0.07,0,0,0"), r"row 10, column 't': time does not increase"),
    ("t,z,z_d,v\n" + _rows(5), r"5 data rows; at least 20"),
    ("t,z,z_d,v\n" + _rows(30).replace("0.03,0,0,0", "0.03,0,0"), r"row 4: column 'v' missing"),
    ("t,z,z,z_d,v\n" + _rows(30, lambda i: f"{i},0,0,0,0"), r"column 'z' appears 2 times"),
    # issue 20: a row with extra fields was accepted; t scaled by 1e-300 was exit 1 with several stderr lines
    ("t,z,z_d,v\n" + _rows(30).replace("0.03,0,0,0", "0.03,0,0,0,7"), r"row 4: 5 fields, more than the header's 4"),
    ("t,z,z_d,v\n" + _rows(30, lambda i: f"{i * 1e-302!r},0,0,0"), r"column 't': a median sample step of 1e-302 s"),
    ("t,z,z_d,v\n" + _rows(30, lambda i: f"{i * 3600.0},0,0,0"), r"column 't': a median sample step of 3600 s"),
])
def test_bad_human_csv_one_line(tmp_path, body, match):
    p = _bad(tmp_path, body)
    with pytest.raises(SpecError, match=match) as exc:
        load_human_data(p)
    msg = str(exc.value)
    assert msg.startswith(str(p)) and "\n" not in msg


def test_missing_file(tmp_path):
    with pytest.raises(SpecError, match="cannot read"):
        read_csv(tmp_path / "nope.csv", ("t",))


def test_bad_plant_csv_needs_an_output(tmp_path):
    p = _bad(tmp_path, "t,u_total,x\n" + _rows(200, lambda i: f"{i},0,0"))
    with pytest.raises(SpecError, match=r"bad.csv: missing column: need one of 'zdot', 'z'"):
        run_identify_plant(p, tmp_path / "out")


# --------------------------------------------------------------------------- numerics


def test_local_poly_derivatives_nonuniform_vs_analytic():
    """Cubic local fit on non-uniform samples of sin: error from the 4th-order Taylor term only."""
    rng = np.random.default_rng(0)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.005, 0.015, 2000)])
    dy, ddy = local_poly_derivatives(t, np.sin(t), half=15)
    # Window +-15 samples of at most 15 ms: |t - t_i| <= 0.23 s (0.46 s at the shifted ends);
    # the neglected Taylor term y''''' h^4 / 5! bounds the first-derivative error at ~1e-3.
    assert_allclose(dy, np.cos(t), atol=2e-3)
    assert_allclose(ddy, -np.sin(t), atol=2e-2)
    interior = slice(20, -20)
    assert_allclose(dy[interior], np.cos(t[interior]), atol=5e-5)


def test_sinusoid_fit_recovers_eq22():
    t = np.sort(np.random.default_rng(1).uniform(0, 50, 3000))
    fit = fit_sinusoid(t, _zd(t))
    assert_allclose([fit.omega, fit.amplitude], [W_D, A_D], rtol=1e-9)
    assert fit.rel_residual < 1e-9


def test_constrained_lstsq_fix_is_exact_and_equals_reduced_lstsq():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((400, 5)) * [1.0, 10.0, 0.1, 3.0, 1.0]
    b = A @ [1.0, -2.0, 3.0, 0.5, 4.0] + 0.1 * rng.standard_normal(400)
    fit = constrained_lstsq(A, b, HUMAN_PARAMS, fix={"k_hat": 0.25})
    assert fit.x[2] == 0.25
    free = [0, 1, 3, 4]
    ref, *_ = scipy_lstsq(A[:, free], b - 0.25 * A[:, 2])
    assert_allclose(fit.x[free], ref, rtol=1e-8)
    # standard errors: s^2 (A^T A)^-1 of the free columns, computed independently
    r = b - A @ fit.x
    cov = (r @ r) / (400 - 4) * np.linalg.inv(A[:, free].T @ A[:, free])
    assert_allclose(fit.stderr[free], np.sqrt(np.diag(cov)), rtol=1e-8)
    assert math.isnan(fit.stderr[2])


def test_constrained_lstsq_lower_bound_active():
    rng = np.random.default_rng(4)
    A = rng.standard_normal((200, 2))
    b = A @ [-1.0, 2.0] + 0.01 * rng.standard_normal(200)
    fit = constrained_lstsq(A, b, ("m", "d"), lower={"m": 0.0})
    assert fit.x[0] == pytest.approx(0.0, abs=1e-9)
    ref, *_ = scipy_lstsq(A[:, 1:], b)          # with m at its bound, d is the 1-column fit
    assert_allclose(fit.x[1], ref[0], rtol=1e-7)


# --------------------------------------------------------------------------- human identification


def test_identify_human_recovers_table1(human_run):
    status, doc, _ = human_run
    assert status == 0, doc["failed"]
    mixed, se = doc["mixed"], doc["fit"]["mixed"]["stderr"]
    assert mixed["k_hat"] == 0.0                      # --fix k_hat=0 exactly
    assert se["k_hat"] is None
    for name in ("m_hat", "d_hat", "alpha", "beta"):
        # 5 standard errors (v and z noise) plus 1 % for the bias of differentiating the noisy z
        tol = 5 * se[name] + 0.01 * abs(TRUE[name])
        assert abs(mixed[name] - TRUE[name]) < tol, (name, mixed[name], TRUE[name], tol)
    # The residual RMS estimates the noise: sigma_v plus alpha times the noise of the
    # differentiated z (cubic over ~47 samples: ~2.5e-3 rad/s), in quadrature.
    expected = math.hypot(SIGMA_V, TRUE["alpha"] * 2.5e-3)
    assert doc["fit"]["mixed"]["rms"] == pytest.approx(expected, rel=0.15)
    assert doc["fit"]["mixed"]["r2"] > 0.999


def test_identify_human_contract_keys(human_run):
    _, doc, _ = human_run
    for name in ("mixed", "feedforward", "feedback"):
        assert set(doc[name]) == set(HUMAN_PARAMS)
    assert doc["feedforward"]["alpha"] is None and doc["feedforward"]["beta"] is None
    assert all(doc["feedback"][k] is None for k in ("m_hat", "d_hat", "k_hat"))
    assert doc["feedforward"]["k_hat"] == 0.0
    assert doc["n_samples"] > 4000 and not doc["sampling"]["uniform"]
    assert doc["columns"]["used"] == ["t", "z", "z_d", "v"]
    assert "sinusoid" in doc["columns"]["derived"]["zdot_d"]


def test_identify_human_validation_and_eq16(human_run):
    _, doc, _ = human_run
    # the synthetic human IS model (18): simulating the identified one reproduces z
    assert doc["validation"]["r_m"] > 0.999
    # with k_hat = 0 and a sinusoidal z_d the feedforward fit absorbs the feedback: worse than the mixed model
    assert doc["validation"]["r_ff"] < doc["validation"]["r_m"]
    e = doc["eq16"]
    assert e["plant_source"] == "--plant"
    assert_allclose([e["d_alpha"], e["k_beta"]], [PLANT["d"] - doc["mixed"]["alpha"], PLANT["k"] - doc["mixed"]["beta"]])
    assert e["holds"]
    # omega_n = sqrt((k - beta) / m) with Table I's beta: sqrt(1.02 / 2) = 0.714 rad/s (paper: "1 ~ 1.5"
    # for other loads; slightly above omega_d = 2 pi / 9 = 0.698)
    assert doc["omega_n"] == pytest.approx(math.sqrt((PLANT["k"] - TRUE["beta"]) / PLANT["m"]), rel=0.02)
    assert doc["omega_d"] == pytest.approx(W_D, rel=1e-9)


def test_identify_human_mixed_model_correlation_independent(human_csv, human_run):
    """r_m recomputed here: solve_ivp of plant (1) under the identified (18), the paper's r formula."""
    _, doc, _ = human_run
    data = np.loadtxt(human_csv, delimiter=",", skiprows=1)
    t, z = data[:, 0], data[:, 1]
    p = doc["mixed"]
    m, d, k = PLANT["m"], PLANT["d"], PLANT["k"]
    zdot0 = doc["validation"]["initial_state"][1]
    sol = solve_ivp(lambda tt, x: [x[1], (_human_v(tt, x[0], x[1], p) - d * x[1] - k * x[0]) / m], (t[0], t[-1]),
                    [z[0], zdot0], t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12)
    zm = sol.y[0]
    r = float(z @ zm) / math.sqrt(float(z @ z) * float(zm @ zm))
    assert doc["validation"]["r_m"] == pytest.approx(r, abs=1e-5)


def test_identify_human_free_k_hat_is_collinear(human_csv, tmp_path, capsys):
    """For a sinusoidal z_d, z_d'' = -omega^2 z_d: (19) with k_hat free is rank deficient (why Table I fixes it)."""
    status = run_identify_human(human_csv, tmp_path)
    doc = json.loads((tmp_path / "identified.json").read_text())
    assert status == 3
    assert not doc["fit"]["mixed"]["identifiable"]
    assert doc["fit"]["mixed"]["condition"] > 1e8
    # the dependent combination is named: z_d'' + omega^2 z_d = 0, on the unscaled regressors
    (comb,) = doc["fit"]["mixed"]["collinear"]
    assert set(comb) == {"m_hat", "k_hat"} and comb["k_hat"] / comb["m_hat"] == pytest.approx(W_D**2, rel=1e-6)
    assert doc["fit"]["mixed"]["solver"].startswith("minimum-norm")
    out = capsys.readouterr().out
    assert "m_hat and k_hat are collinear" in out and "--fix k_hat=0" in out


def test_fix_other_parameter(human_csv):
    from cpgdesign.design.identify.human import IdentifyOptions

    # the least squares (19) alone (the output-error fit holds the same fixes: tests/design/design_identify_oe_test.py)
    ident = identify_human(load_human_data(human_csv), fix={"k_hat": 0.0, "alpha": 8.0},
                           options=IdentifyOptions(output_error=False))
    mixed = ident.model("mixed")
    assert mixed["alpha"] == 8.0 and mixed["k_hat"] == 0.0
    assert ident.model("feedback")["alpha"] == 8.0
    assert ident.eq16["plant_source"].startswith("human internal model")
    assert ident.estimator["name"] == "least squares (19)" and "switched off" in ident.estimator["why"]


def test_identified_human_feeds_rio_design(human_run, tmp_path):
    """human.toml pasted into a spec for the same load: rio design runs with the identified alpha, beta."""
    from cpgdesign.design.rio.design import design_rio
    from cpgdesign.design.spec.parse import load_spec

    _, doc, human_toml = human_run
    spec_text = (f'name = "identified"\n[plant]\nm = 2.0\nd = 10.0\nk = 0.0\n'
                 f"[target]\namplitude = {A_D!r}\nomega = {W_D!r}\n" + human_toml
                 + "\n[rio]\ndelta = 1.0\nvarpi = 10.0\n")
    path = tmp_path / "spec.toml"
    path.write_text(spec_text)
    spec = load_spec(path)
    assert spec.human.alpha == doc["mixed"]["alpha"] and spec.human.beta == doc["mixed"]["beta"]
    des = design_rio(spec)
    assert des.conditions["eq16"] == doc["eq16"]["holds"]
    assert tomllib.loads(human_toml)["human"] == {"alpha": doc["mixed"]["alpha"], "beta": doc["mixed"]["beta"]}


# --------------------------------------------------------------------------- plant identification


def _chirp(t, w0=2 * math.pi / 50, w1=50.0, T=50.0, amp=10.0):
    """Exponential chirp whose instantaneous frequency goes from w0 to w1 over T (paper Appendix C band)."""
    L = T / math.log(w1 / w0)
    return amp * np.sin(w0 * L * (np.exp(t / L) - 1))


def _plant_csv(path, m, d, k, output, noise, seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.0005, 0.0015, 60000)])
    t = t[t <= 50.0]
    sol = solve_ivp(lambda tt, x: [x[1], (_chirp(tt) - d * x[1] - k * x[0]) / m], (0.0, t[-1]), [0.0, 0.0],
                    t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12, max_step=0.002)
    y = sol.y[1] if output == "zdot" else sol.y[0]
    y = y + noise * np.std(y) * rng.standard_normal(t.size)
    return _write_csv(path, ["t", "u_total", output], [t, _chirp(t), y])


def test_d2c_zoh_inverts_control_sample_system():
    import control

    G = control.tf([1.0], [2.0, 5.0, 16.0])
    Gd = control.sample_system(G, 0.01, method="zoh")      # scipy's cont2discrete inside python-control
    Gc, how = d2c_zoh(Gd)
    assert how == "zoh"
    w = np.logspace(-1, 2, 30)
    assert_allclose(Gc(1j * w), G(1j * w), rtol=1e-8)


def _accepted_plant(tmp_path, mdk, output, noise, seed, order=4):
    """Synthesize a chirp record, run ``identify plant``; returns identified.json after checking exit 0."""
    csv = _plant_csv(tmp_path / "plant.csv", *mdk, output, noise, seed)
    status = run_identify_plant(csv, tmp_path / "out", order=order)
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert status == 0, doc["failed"]
    return doc


def test_identify_plant_paper_model_23(tmp_path):
    """Paper (23): m = 1.18, d = 25.8, k = 0, velocity output, 0.2 % output noise."""
    doc = _accepted_plant(tmp_path, (1.18, 25.8, 0.0), "zdot", 2e-3, 23)
    assert doc["m"] == pytest.approx(1.18, rel=0.02)
    assert doc["d"] == pytest.approx(25.8, rel=0.01)
    assert 0.0 <= doc["k"] < 0.01 * 25.8        # k = 0 within 1 % of d's scale; k >= 0 is a QP bound, held exactly
    tfs, fit = doc["transfer_functions"], doc["fit"]
    # velocity of (23) is 1 / (1.18 s + 25.8), first order: IV4 at orders 2..4 is over-parameterized
    assert fit["estimator"] == "iv4" and fit["order_requested"] == 4 and fit["order"] == 1
    assert len(tfs["arx"]["den"]) == 2 and len(tfs["full"]["den"]) == 2
    assert tfs["balanced_truncation"] is None and "nothing to reduce" in fit["balanced_truncation"]
    assert tfs["reduced"]["den"] == pytest.approx([doc["m"], doc["d"], doc["k"]])
    assert doc["fit"]["sim_r2"] > 0.99
    plant = tomllib.loads((tmp_path / "out" / "plant.toml").read_text())["plant"]
    assert plant == {"m": doc["m"], "d": doc["d"], "k": doc["k"]}


def test_identify_plant_stiff_position(tmp_path):
    """m = 2, d = 5, k = 16 (omega_n = 2.83 rad/s inside the chirp band), position output, 0.05 % noise."""
    doc = _accepted_plant(tmp_path, (2.0, 5.0, 16.0), "z", 5e-4, 16)
    # With least-squares ARX alone (thesis App. A) measured here: 0.4 % on m, 0.5 % on d, 0.1 % on k;
    # with the IV4 refinement (default) 0.25 %, 0.02 %, 0.06 %.  Asserted with the old 4x margin.
    assert doc["m"] == pytest.approx(2.0, rel=0.02)
    assert doc["d"] == pytest.approx(5.0, rel=0.02)
    assert doc["k"] == pytest.approx(16.0, rel=0.005)
    assert doc["output"] == "z" and doc["sampling"]["resampled"]
    assert doc["fit"]["order"] == 2                   # the plant's order, chosen by AIC among IV4 orders 1..4


def test_identify_plant_noise_free_exact(tmp_path):
    """Without noise, order 2: what is left is the trapezoidal (Tustin) and block-averaging error.

    Decimated to a Nyquist frequency of 10 x 46.6 rad/s (q = 6, tau = 6 ms); the
    trapezoidal rule's relative error at the top of the band is ~(w tau)^2 / 12 ~ 0.7 %.
    """
    csv = _plant_csv(tmp_path / "clean.csv", 2.0, 5.0, 16.0, "z", 0.0, 5)
    run_identify_plant(csv, tmp_path / "out", order=2)
    doc = json.loads((tmp_path / "out" / "identified.json").read_text())
    assert_allclose([doc["m"], doc["d"], doc["k"]], [2.0, 5.0, 16.0], rtol=1e-2)
    assert doc["transfer_functions"]["full"]["d2c"] == "tustin"


def test_identify_plant_zoh_hold_exact(tmp_path):
    """A ZOH-held input (staircase at the 2 ms sampling) and hold = "zoh": ARX order 2 + matrix log are exact.

    The data are the exact ZOH sampling of the plant, computed with python-control's
    ``sample_system`` (scipy) and ``forced_response`` of the discrete model.
    """
    import control

    from cpgdesign.design.identify.plant import PlantOptions, identify_plant, load_plant_data

    tau = 0.002
    t = np.arange(0.0, 50.0, tau)
    u = _chirp(t)
    Gd = control.sample_system(control.tf([1.0], [2.0, 5.0, 16.0]), tau, method="zoh")
    y = np.asarray(control.forced_response(Gd, t, u).outputs).reshape(-1)
    csv = _write_csv(tmp_path / "zoh.csv", ["t", "u_total", "z"], [t, u, y])
    ident = identify_plant(load_plant_data(csv, 2), 2, PlantOptions(hold="zoh", output_error=False))
    assert ident.d2c == "zoh"
    assert_allclose([ident.mdk["m"], ident.mdk["d"], ident.mdk["k"]], [2.0, 5.0, 16.0], rtol=1e-6)


def test_arx_state_space_matches_transfer_function():
    """Thesis Appendix A realization vs the ARX difference equation's transfer function (python-control)."""
    from cpgdesign.design.identify.plant import ARXModel

    arx = ARXModel(a=np.array([-1.5, 0.7, -0.1]), b=np.array([0.2, 0.3, -0.1, 0.05]), tau=0.01, r2=1.0, rms=0.0,
                   condition=1.0)
    zs = np.exp(1j * np.linspace(0.1, 3.0, 7))
    assert_allclose(arx.ss()(zs), arx.tf()(zs), rtol=1e-12)


def _hankel_singular_values(G):
    """Hankel singular values of a stable state space, largest first, from scipy's Lyapunov solver."""
    from scipy.linalg import solve_continuous_lyapunov

    Wc = solve_continuous_lyapunov(G.A, -G.B @ G.B.T)
    Wo = solve_continuous_lyapunov(G.A.T, -G.C.T @ G.C)
    return np.sort(np.sqrt(np.linalg.eigvals(Wc @ Wo).real))[::-1]


@pytest.mark.parametrize("method", ["matchdc", "truncate"])
def test_balanced_reduction_error_bounds(method):
    """Order-2 reduction of a stable 4th-order system: sigma_3 <= ||G - G_r||_inf <= 2 (sigma_3 + sigma_4).

    Both balanced truncation and the singular perturbation approximation ("matchdc")
    obey these bounds (Zhou, Doyle & Glover, Robust and Optimal Control, thm. 7.9 and
    sec. 7.2); "matchdc" also keeps the DC gain.  Hankel singular values computed here
    with scipy's Lyapunov solver (independent of SLICOT's).
    """
    import control
    from cpgdesign.design.identify.plant import balanced_reduction

    G = control.ss(control.tf([1.0, 30.0, 200.0], [1.0, 12.0, 47.0, 60.0, 30.0]))
    Gr, note = balanced_reduction(G, 2, method)
    hsv = _hankel_singular_values(G)
    w = np.logspace(-3, 3, 2000)
    err = np.max(np.abs(G(1j * w) - Gr(1j * w)))
    assert Gr.nstates == 2 and method in note
    assert hsv[2] * (1 - 1e-6) <= err <= 2 * hsv[2:].sum()
    if method == "matchdc":
        assert complex(Gr(0.0)) == pytest.approx(200.0 / 30.0, rel=1e-10)


@pytest.mark.parametrize("p0", [0.0, 1e-9])
def test_balanced_reduction_keeps_integrator(p0):
    """Model (23) in position, ``1 / ((s - p0) (1.18 s + 25.8))``, with two actuator poles at -1000.

    The pole at p0 (the k = 0 integrator, or a slightly unstable estimate of it) is kept
    exactly and only the stable part is reduced; the error is that of the stable part
    ``G_s = G - c / (s - p0)`` (partial fractions, numpy), bounded by its Hankel
    singular values (scipy Lyapunov): sigma_2 <= ||G_s - G_s,1||_inf <= 2 (sigma_2 + sigma_3).
    """
    import control
    from cpgdesign.design.identify.plant import balanced_reduction

    p = np.polymul([1.18, 25.8], np.polymul([1e-3, 1.0], [1e-3, 1.0]))        # G = 1 / ((s - p0) p(s))
    G = control.ss(control.tf([1.0], np.polymul([1.0, -p0], p)))
    Gr, note = balanced_reduction(G, 2)
    assert "1 pole(s) with Re s >= 0 kept exactly" in note and Gr.nstates == 2
    assert np.min(np.abs(Gr.poles() - p0)) < 1e-12
    c = 1.0 / np.polyval(p, p0)                                # residue at p0
    num_s, rem = np.polydiv(np.polysub([1.0], c * p), [1.0, -p0])
    assert np.max(np.abs(rem)) < 1e-9
    Gs = control.ss(control.tf(num_s, p))
    hsv = _hankel_singular_values(Gs)
    w = np.logspace(-2, 4, 2000)
    err = np.max(np.abs(G(1j * w) - Gr(1j * w)))
    assert hsv[1] * (1 - 1e-6) <= err <= 2 * hsv[1:].sum()


def test_balanced_reduction_not_reducible():
    import control

    from cpgdesign.design.identify.plant import balanced_reduction

    Gu = control.ss(control.tf([1.0], np.poly([1.0, 2.0, 3.0, -3.0])))       # 3 unstable poles > order 2
    assert balanced_reduction(Gu, 2) == (None, "3 poles with Re s >= 0 (kept exactly by balred) exceed order 2")
    red, note = balanced_reduction(control.tf([1.0], [1.0, 2.0, 1.0]), 2)
    assert red is None and "nothing to reduce" in note


def test_balanced_reduction_without_slycot(monkeypatch):
    """A missing slycot is a one-line NumericalError (and ImportError) naming the package to install."""
    import control

    from cpgdesign.design.errors import NumericalError
    from cpgdesign.design.identify.plant import balanced_reduction

    G = control.ss(control.tf([1.0], [1.0, 12.0, 47.0, 60.0, 30.0]))  # before: tf -> ss itself uses slycot
    monkeypatch.setitem(sys.modules, "slycot", None)             # makes ``import slycot`` raise ImportError
    with pytest.raises(NumericalError, match=r"needs slycot .*pip install 'slycot>=0.6'") as exc:
        balanced_reduction(G, 2)
    assert isinstance(exc.value, ImportError) and "\n" not in str(exc.value)


def test_iv4_unbiased_on_output_error_arx():
    """Output-error system ``y = B/A u + e`` (scipy lfilter), noise 50 % of the output's std.

    Least squares is biased (the equation error ``A e`` is coloured and correlated
    with the lagged outputs); IV4 is consistent.  Measured over seeds 0..3: LS a_1
    -0.59..-0.60 for -1.5; IV4 within 0.005 on a and 0.05 on b (asserted 0.02, 0.1).
    """
    from scipy.signal import lfilter

    from cpgdesign.design.identify.plant import fit_arx, fit_arx_iv4

    rng = np.random.default_rng(0)
    u = rng.standard_normal(20000)
    a, b = np.array([-1.5, 0.7]), np.array([0.0, 1.0, 0.5])
    y0 = lfilter(b, np.r_[1.0, a], u)
    y = y0 + 0.5 * np.std(y0) * rng.standard_normal(u.size)
    ls = fit_arx(u, y, 2, 1.0)
    iv, how = fit_arx_iv4(u, y, 2, 1.0)
    assert how == "iv4" and iv.estimator == "iv4"
    assert abs(ls.a[0] - a[0]) > 0.5
    assert_allclose(iv.a, a, atol=0.02)
    assert_allclose(iv.b, b, atol=0.1)


@pytest.fixture(scope="module")
def noisy_stiff_csv(tmp_path_factory):
    """Stiff plant, position output, 2 % output noise."""
    return _plant_csv(tmp_path_factory.mktemp("noisy") / "stiff2.csv", 2.0, 5.0, 16.0, "z", 2e-2, 16)


def test_iv4_removes_output_noise_bias_end_to_end(noisy_stiff_csv):
    """2 % position noise: least-squares ARX of order 4 halves m; IV4 recovers m, d, k.

    Measured with the ARX estimator: m = 0.78, d = 10.3, k = 11.9 (seed 16; 0.80..0.82 for
    seeds 1..3).  With IV4 over seeds 1, 2, 3, 16 the worst errors are 2.0 % (m),
    0.2 % (d), 0.7 % (k); asserted 5 %, 2 %, 2 %.
    """
    from cpgdesign.design.identify.plant import PlantOptions, identify_plant, load_plant_data

    rec = load_plant_data(noisy_stiff_csv, 4)
    ls = identify_plant(rec, 4, PlantOptions(estimator="arx", output_error=False))
    iv = identify_plant(rec, 4, PlantOptions(output_error=False))
    assert ls.estimator == "arx" and ls.arx.order == 4 and iv.estimator == "iv4"
    assert abs(ls.mdk["m"] / 2.0 - 1) > 0.3 and not ls.accepted
    assert iv.accepted, iv.failed
    assert iv.mdk["m"] == pytest.approx(2.0, rel=0.05)
    assert iv.mdk["d"] == pytest.approx(5.0, rel=0.02)
    assert iv.mdk["k"] == pytest.approx(16.0, rel=0.02)
    assert set(iv.iv_orders) == {1, 2, 3, 4} and iv.iv_orders[iv.arx.order]["aic"] == min(
        c["aic"] for c in iv.iv_orders.values() if "aic" in c)


def test_identify_plant_zoh_without_decimation_noisy(tmp_path):
    """The colleague's case: 0.05 % position noise, no decimation (hold = "zoh" at ~1 ms).

    Measured: least-squares ARX m = 0.90, d = 11.5, k = 12.4; IV4 m = 1.9995, d = 5.002,
    k = 15.999 (order 3: the smooth input is not held, one more pole models that).
    """
    from cpgdesign.design.identify.plant import PlantOptions, identify_plant, load_plant_data

    rec = load_plant_data(_plant_csv(tmp_path / "p.csv", 2.0, 5.0, 16.0, "z", 5e-4, 16), 4)
    ls = identify_plant(rec, 4, PlantOptions(hold="zoh", estimator="arx", output_error=False))
    iv = identify_plant(rec, 4, PlantOptions(hold="zoh", output_error=False))
    assert abs(ls.mdk["m"] / 2.0 - 1) > 0.3
    assert_allclose([iv.mdk["m"], iv.mdk["d"], iv.mdk["k"]], [2.0, 5.0, 16.0], rtol=0.01)
    assert iv.accepted and iv.decimation == 1


def test_identify_plant_arx_estimator_position_integrator(tmp_path):
    """Model (23) in position (integrator, k = 0) with the ARX estimator: the order-4 full model
    gets a pole near s = 0, which control.balred keeps while reducing the stable part."""
    from cpgdesign.design.identify.plant import PlantOptions, identify_plant, load_plant_data

    rec = load_plant_data(_plant_csv(tmp_path / "p.csv", 1.18, 25.8, 0.0, "z", 2e-3, 23), 4)
    ident = identify_plant(rec, 4, PlantOptions(estimator="arx", output_error=False))
    doc = ident.to_dict()
    bal = doc["transfer_functions"]["balanced_truncation"]
    assert ident.arx.order == 4 and bal["order"] == 2
    assert "kept exactly" in bal["method"] and "matchdc" in bal["method"]
    # the kept pole is the full model's pole nearest s = 0, to rounding
    full_poles = ident.full.poles()
    p_int = full_poles[np.argmin(np.abs(full_poles))]
    assert np.min(np.abs(ident.balanced.poles() - p_int)) < 1e-9 * max(1.0, np.max(np.abs(full_poles)))
