"""The Theorem 2 design procedure (``cpgdesign rio design`` / ``rio sweep``).

Sources:
- thesis sec. 2.6 (m=1, d=10, k=1, z_d = sin 2t, alpha = beta = 0, delta = 10, varpi = 3,
  mu = 1.01, h = 0.1): epsilon = 0.06 ("Hurwitz for all |zeta| < 0.06"), zeta nearly 0 at
  h = 0.1, tau(h) < 1: the design verifies;
- paper Sec. III-C3 (physical load, model (23)): delta = 25, varpi = 10, mu = 1.001, h = 0.1,
  printed g = 562;
- eq. (11a) g = delta (varpi^2 - omega^2) / (4 h varpi kappa), (16) and (17) of Theorem 2,
  eq. (12) (Theorem 1's K(s)), typed here as independent checks;
- independent SciPy computations: the orbit of (10) written out by hand below and integrated
  with ``solve_ivp`` (kappa by quadrature), closed-loop monodromies by ``solve_ivp``
  (tests/scipy_reference.py).
"""

import json

import numpy as np
import pytest

from cpgdesign.design.rio.choose import DEFAULT_FLOQUET_MARGIN
from scipy.integrate import solve_ivp

import scipy_reference as ref
from conftest import EXAMPLES
from cpgdesign.design.analysis.floquet import closed_loop_jacobian_function, closed_loop_rhs_function
from cpgdesign.design.analysis.orbit import rio_orbit, rio_system
from cpgdesign.design.rio.design import CONDITIONS, design_rio, pick_mu
from cpgdesign.design.rio.sweep import SWEEP_COLUMNS
from cpgdesign.design.spec.parse import load_spec

THESIS = EXAMPLES / "thesis_sec26.toml"
PHYSICAL = EXAMPLES / "physical_load.toml"

#: design.json contract keys (docs/documents.md).
CONTRACT_KEYS = {"name", "controller", "params", "kappa", "zeta", "zeta_interval", "floquet_max",
                 "forced_floquet_max", "conditions", "verified"}


def _variant(write_spec, base, replace, name="variant.toml"):
    text = base.read_text()
    for old, new in replace.items():
        assert old in text
        text = text.replace(old, new)
    return write_spec(text, name)


def _kappa_scipy(x0, h, mu, varpi, a, omega):
    """kappa of (10) by SciPy: (10) with b(s) = 2 varpi s/(s + varpi)^2 typed out, kappa by quadrature."""

    def rhs(t, y):
        p, pd, _ = y
        pdd = 2 * varpi * (mu * np.tanh(pd) + h * a * np.sin(omega * t) - pd) - varpi**2 * p
        return [pd, pdd, 1 - np.tanh(pd) ** 2]

    T = 2 * np.pi / omega
    sol = solve_ivp(rhs, (0, T), [x0[0], x0[1], 0.0], method="DOP853", rtol=1e-12, atol=1e-14)
    periodic_defect = np.max(np.abs(sol.y[:2, -1] - x0))
    return sol.y[2, -1] / T, periodic_defect


def _g_11a(delta, h, varpi, omega, kappa):
    return delta * (varpi**2 - omega**2) / (4 * h * varpi * kappa)


def _tau_scipy(doc):
    """Closed-loop tau of (14) along the design's orbit by SciPy, from the design.json alone."""
    p, t, hm = doc["params"], doc["target"], doc["human"]
    q = [p["h"], p["mu"], p["varpi"], t["amplitude"], t["omega"], doc["plant"]["m"], doc["plant"]["d"],
         doc["plant"]["k"], hm["alpha"], hm["beta"], p["g"]]
    Phi = ref.monodromy(closed_loop_rhs_function(), closed_loop_jacobian_function(), doc["orbit"]["x0"],
                        2 * np.pi / t["omega"], q)
    return float(np.max(np.abs(np.linalg.eigvals(Phi))))


def test_thesis_example_verifies_via_cli(run_cli, tmp_path):
    out = tmp_path / "thesis"
    res = run_cli("rio", "design", THESIS, "--out", out)
    assert res.status == 0, res.out + res.err
    for f in ("design.json", "zeta_scan.png", "floquet.png", "orbit.png", "report.md"):
        assert (out / f).stat().st_size > 0
    doc = json.loads((out / "design.json").read_text())
    assert CONTRACT_KEYS <= set(doc)
    assert set(doc["params"]) == {"g", "h", "mu", "varpi", "delta"}
    assert set(doc["conditions"]) == set(CONDITIONS)
    assert doc["controller"] == "rio" and doc["verified"] is True
    assert all(doc["conditions"].values())
    # thesis: Hurwitz for |zeta| < epsilon = 0.06 (the derived interval is 0.0616)
    lo, hi = doc["zeta_interval"]
    assert -lo == pytest.approx(0.06, abs=0.005) and hi > 0
    assert (doc["params"]["mu"], doc["params"]["h"]) == (1.01, 0.1)
    # kappa, zeta and g against the independent orbit of (10) and (11a)
    kappa, defect = _kappa_scipy(doc["orbit"]["x0"], 0.1, 1.01, 3.0, 1.0, 2.0)
    assert defect < 1e-7
    assert doc["kappa"] == pytest.approx(kappa, abs=1e-7)
    assert doc["zeta"] == pytest.approx(1 - 1.01 * kappa, abs=1e-7)
    assert abs(doc["zeta"]) < 0.06  # thesis: "zeta is nearly zero when h = 0.1"
    assert doc["params"]["g"] == pytest.approx(_g_11a(10.0, 0.1, 3.0, 2.0, kappa), rel=1e-7)
    # closed-loop multipliers against SciPy; stable
    assert doc["floquet_max"] == pytest.approx(_tau_scipy(doc), abs=1e-6)
    assert doc["floquet_max"] < 1
    assert "verified" in res.out


def test_physical_load_gain_from_11a_vs_printed_562():
    des = design_rio(load_spec(PHYSICAL))
    doc = des.to_dict()
    kappa, defect = _kappa_scipy(doc["orbit"]["x0"], 0.1, 1.001, 10.0, np.pi / 8, np.pi / 2)
    assert defect < 1e-7
    g_ref = _g_11a(25.0, 0.1, 10.0, np.pi / 2, kappa)
    assert des.g == pytest.approx(g_ref, rel=1e-7)
    # (11a) with the computed kappa gives about 609.6: 8.5 % above the paper's printed g = 562
    assert (des.g - 562) / 562 == pytest.approx(0.0847, abs=0.001)
    assert des.verified and des.floquet.floquet_max == pytest.approx(_tau_scipy(doc), abs=1e-6)
    # x_d of (10) alone is unstable here, the closed loop is stable: forced multipliers by SciPy
    Phi = ref.monodromy(rio_system().f, rio_system().jacobian(), doc["orbit"]["x0"], 4.0, des.orbit.params)
    forced = float(np.max(np.abs(np.linalg.eigvals(Phi))))
    # (RK4 with 256 steps over varpi T = 40 resolves this 2 x 2 monodromy to ~3e-5: reported, not certified)
    assert doc["forced_floquet_max"] == pytest.approx(forced, abs=1e-4)
    assert forced > 1 > doc["floquet_max"]


def test_theorem1_report_follows_eq12_in_the_linear_range():
    # Theorem 1 via (12): u ~ K(s) z, K(j w)/(j w delta) = (varpi^2 - w^2)/(varpi^2 - w^2 + 2 j varpi zeta w);
    # the physical-load x_d (amplitude ~0.013) is deep in the linear range of tanh.
    doc = design_rio(load_spec(PHYSICAL)).to_dict()
    w, varpi, zeta = np.pi / 2, 10.0, doc["zeta"]
    k = (varpi**2 - w**2) / (varpi**2 - w**2 + 2j * varpi * zeta * w)
    dc = doc["damping_compensation"]
    assert dc["amplitude_ratio"] == pytest.approx(abs(k), abs=2e-4)
    assert dc["phase"] == pytest.approx(np.angle(k), abs=3e-5)


def test_resonant_boundary_r1_reports_what_floquet_finds(write_spec, run_cli, tmp_path):
    # k = 4 makes omega_n = omega_d = 2; with delta = d (r = 1) condition (17) reads 0 < 1 < 1: the boundary.
    spec = _variant(write_spec, THESIS, {"k = 1.0": "k = 4.0"})
    res = run_cli("rio", "design", spec, "--out", tmp_path / "res")
    doc = json.loads((tmp_path / "res" / "design.json").read_text())
    assert doc["condition_values"]["r"] == 1.0 and doc["condition_values"]["ratio_17"] == pytest.approx(1.0)
    assert doc["conditions"]["eq17"] is False and res.status == 3 and "eq17" in res.out
    tau = _tau_scipy(doc)
    assert doc["floquet_max"] == pytest.approx(tau, abs=1e-6)
    # the Floquet condition has the default margin (design/rio/choose.py DEFAULT_FLOQUET_MARGIN)
    assert doc["choices"]["floquet_margin"] == DEFAULT_FLOQUET_MARGIN
    assert doc["conditions"]["floquet"] == (tau < 1 - DEFAULT_FLOQUET_MARGIN - doc["floquet_tolerance"])


def test_physical_load_delta_equals_d_open_loop_human_is_marginal(write_spec, run_cli, tmp_path):
    """The paper's physical load (k = 0) with delta = d (r = 1) and an open-loop human (alpha = beta = 0).

    k_beta = 0 violates (16): the linearization (14) then has an exact periodic solution, the
    constant shift z_e = 1, p_e = (2 h / varpi) l (b(s) blocks the constant, eq. 8), so one
    multiplier is exactly 1.  Floquet must report tau = 1 to the computation's accuracy and the
    design must not be certified.
    """
    text = PHYSICAL.read_text().replace("delta = 25.0", "delta = 25.8").replace("beta = -1.0", "beta = 0.0")
    res = run_cli("rio", "design", write_spec(text), "--out", tmp_path / "r1")
    doc = json.loads((tmp_path / "r1" / "design.json").read_text())
    assert doc["condition_values"]["r"] == pytest.approx(1.0)
    assert res.status == 3 and doc["verified"] is False
    assert doc["conditions"]["eq16"] is False and doc["conditions"]["floquet"] is False
    assert doc["floquet_max"] == pytest.approx(1.0, abs=1e-8)
    # the same plant with the human's added stiffness (beta = -1, k_beta > 0) and r = 1 is certified
    res2 = run_cli("rio", "design", write_spec(PHYSICAL.read_text().replace("delta = 25.0", "delta = 25.8"),
                                               name="b.toml"), "--out", tmp_path / "r1b")
    doc2 = json.loads((tmp_path / "r1b" / "design.json").read_text())
    assert res2.status == 0 and doc2["floquet_max"] == pytest.approx(_tau_scipy(doc2), abs=1e-6)


def test_marginal_multiplier_is_not_rounded_to_stable(monkeypatch):
    import cpgdesign.design.rio.design as rd
    from cpgdesign.design.analysis.floquet import floquet_from_monodromy

    tau = 1 - 1e-12  # inside the unit circle by less than the computation resolves

    def marginal(orbit, *args, averaged_hurwitz=None, **kwargs):
        return floquet_from_monodromy(np.diag([tau, 0.5, 0.1]), orbit.period, 0.0, -np.eye(3),
                                      averaged_hurwitz=averaged_hurwitz)

    monkeypatch.setattr(rd, "closed_loop_floquet", marginal)
    des = design_rio(load_spec(THESIS))
    assert des.floquet.floquet_max == tau and des.floquet.stable  # the raw test says < 1 ...
    assert des.conditions["floquet"] is False and des.failed == ["floquet"]  # ... the certificate does not


def test_violating_17_is_not_verified(write_spec, run_cli, tmp_path):
    # thesis example with delta = 25: r = 0.4 < (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2) = 5/8
    spec = _variant(write_spec, THESIS, {"delta = 10.0": "delta = 25.0"})
    assert not 0 < (4 - 9) / (1 - 9) < 10 / 25
    res = run_cli("rio", "design", spec, "--out", tmp_path / "v17")
    assert res.status == 3
    doc = json.loads((tmp_path / "v17" / "design.json").read_text())
    assert doc["verified"] is False and doc["conditions"]["eq17"] is False and doc["conditions"]["eq16"] is True
    assert "eq17" in doc["failed"] and "failed eq17" in res.out
    assert doc["zeta_interval"] is None  # (27) is not Hurwitz at zeta = 0
    assert doc["floquet_max"] == pytest.approx(_tau_scipy(doc), rel=1e-6)


def test_violating_16_is_not_verified(write_spec, run_cli, tmp_path):
    # beta = 2 > k = 1: k_beta = (k - beta)/m < 0
    spec = _variant(write_spec, THESIS, {"beta = 0.0": "beta = 2.0"})
    res = run_cli("rio", "design", spec, "--out", tmp_path / "v16")
    assert res.status == 3
    doc = json.loads((tmp_path / "v16" / "design.json").read_text())
    assert doc["condition_values"]["k_beta"] == pytest.approx(1.0 - 2.0)
    assert doc["conditions"]["eq16"] is False and "eq16" in doc["failed"] and "eq16" in res.out
    assert not doc["verified"]


def test_mu_and_h_picked_when_omitted(write_spec, run_cli, tmp_path):
    spec = _variant(write_spec, THESIS, {"mu = 1.01\n": "", "h = 0.1\n": ""})
    res = run_cli("rio", "design", spec, "--out", tmp_path / "open")
    assert res.status == 0, res.out
    doc = json.loads((tmp_path / "open" / "design.json").read_text())
    eps = doc["epsilon"]
    # mu rule: mu - 1 = min(eps/6, 0.01) rounded down to one digit (= 0.01, the thesis's choice, here)
    assert doc["params"]["mu"] == pytest.approx(1 + np.floor(min(eps / 6, 0.01) * 100) / 100)
    assert doc["params"]["mu"] == pytest.approx(pick_mu(eps)[0]) == pytest.approx(1.01)
    assert doc["choices"]["mu"]["source"] == doc["choices"]["h"]["source"] == "picked"
    report = (tmp_path / "open" / "report.md").read_text()
    assert "smallest Theorem 1 error" in report and "epsilon/6" in report
    # h rule: the admissible sweep point with the smallest Theorem 1 error, 2 significant digits
    des = design_rio(load_spec(spec))
    hc = des.h_choice
    assert hc.admissible.any()
    i = np.nanargmin(np.where(hc.admissible, hc.theorem1, np.nan))
    assert des.h == float(f"{hc.sweep.h[i]:.1e}")
    assert np.all(hc.sweep.floquet_max[hc.admissible] < 1)
    assert des.verified and des.floquet.floquet_max == pytest.approx(_tau_scipy(des.to_dict()), abs=1e-6)
    # damping compensation at the picked h is at least as good as at the thesis's h = 0.1
    assert des.damping[2] <= design_rio(load_spec(THESIS)).damping[2]


def test_sweep_cli_writes_contract_columns(run_cli, tmp_path):
    res = run_cli("rio", "sweep", PHYSICAL, "--h", "0.05:0.5:4", "--out", tmp_path / "sw")
    assert res.status == 0
    lines = (tmp_path / "sw" / "sweep.csv").read_text().splitlines()
    assert lines[0] == ",".join(SWEEP_COLUMNS) == "h,kappa,zeta,g,floquet_max,forced_floquet_max"
    data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]])
    assert data.shape == (4, 6)
    assert data[0, 0] == 0.05 and data[-1, 0] == 0.5
    h, kappa, zeta, g = data[:, 0], data[:, 1], data[:, 2], data[:, 3]
    np.testing.assert_allclose(g, _g_11a(25.0, h, 10.0, np.pi / 2, kappa), rtol=1e-12)
    np.testing.assert_allclose(zeta, 1 - 1.001 * kappa, rtol=0, atol=1e-14)
    assert (tmp_path / "sw" / "sweep.png").stat().st_size > 0
    # first row against SciPy: kappa of the hand-written (10) and tau of (14) along that orbit
    orbit = rio_orbit(0.05, 1.001, 10.0, np.pi / 8, np.pi / 2)
    k_ref, defect = _kappa_scipy(orbit.x0, 0.05, 1.001, 10.0, np.pi / 8, np.pi / 2)
    assert defect < 1e-7 and kappa[0] == pytest.approx(k_ref, abs=1e-7)
    q = [0.05, 1.001, 10.0, np.pi / 8, np.pi / 2, 1.18, 25.8, 0.0, 0.0, -1.0, g[0]]
    Phi = ref.monodromy(closed_loop_rhs_function(), closed_loop_jacobian_function(), orbit.x0, 4.0, q)
    assert data[0, 4] == pytest.approx(np.max(np.abs(np.linalg.eigvals(Phi))), abs=1e-6)


def test_sweep_exit_3_when_no_point_is_stable(write_spec, run_cli, tmp_path):
    spec = _variant(write_spec, THESIS, {"delta = 10.0": "delta = 25.0"})
    res = run_cli("rio", "sweep", spec, "--h", "0.05:0.3:3", "--out", tmp_path / "sw")
    assert res.status == 3
    assert len((tmp_path / "sw" / "sweep.csv").read_text().splitlines()) == 4


def test_multi_dof_non_rayleigh_is_a_spec_error(write_spec, run_cli, tmp_path):
    """n-DOF plants go to the modal design (Theorem 3), which needs D = rho K: D = I, K = diag(1, 2) is not."""
    spec = write_spec("""
        name = "two"
        [plant]
        M = [[1.0, 0.0], [0.0, 1.0]]
        D = [[1.0, 0.0], [0.0, 1.0]]
        K = [[1.0, 0.0], [0.0, 2.0]]
        [target]
        amplitude = 1.0
        omega = 2.0
        [human]
        alpha = 0.0
        beta = 0.0
        [rio]
        delta = 1.0
        varpi = 3.0
    """)
    res = run_cli("rio", "design", spec, "--out", tmp_path / "two")
    assert res.status == 2 and "[plant].D" in res.err and "Rayleigh" in res.err
    assert len(res.err.strip().splitlines()) == 1 and not (tmp_path / "two").exists()


def test_orbit_failure_is_a_numerical_error_exit_1(monkeypatch, run_cli, tmp_path):
    import cpgdesign.design.rio.design as rd
    from cpgdesign.design.errors import NumericalError

    def no_orbit(*args, **kwargs):
        raise NumericalError("rio_orbit: no periodic solution of (10) found; try a smaller |h|")

    monkeypatch.setattr(rd, "rio_orbit", no_orbit)
    res = run_cli("rio", "design", THESIS, "--out", tmp_path / "fail")
    assert res.status == 1
    assert "numerical failure: rio design: rio_orbit" in res.err and "try" in res.err
    assert not (tmp_path / "fail").exists()  # staged output: nothing written half-way


def test_human_power_on_the_design_orbit_follows_theorem1_s_first_harmonic():
    """mean(v_o z_d') = d a^2 w^2 / 2 exactly; with the RIO only u_d's first harmonic does net work:
    mean(u_d z_d') = |U1| a w cos(phase) / 2 = delta ratio cos(phase) a^2 w^2 / 2 (damping_compensation)."""
    from cpgdesign.design.analysis.orbit import rio_orbit
    from cpgdesign.design.rio.design import human_power

    import json
    from cpgdesign.codegen.regenerate import GENERATED

    doc = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    p, pl, t = doc["params"], doc["plant"], doc["target"]
    orb = rio_orbit(p["h"], p["mu"], p["varpi"], t["amplitude"], t["omega"], steps=doc["orbit"]["steps"])
    hp = human_power(orb, p["g"], pl["m"], pl["d"], pl["k"])
    aw2 = (t["amplitude"] * t["omega"]) ** 2
    assert hp["mean_without"] == pytest.approx(pl["d"] * aw2 / 2, rel=1e-12)
    dc = doc["damping_compensation"]
    expected = (pl["d"] - p["delta"] * dc["amplitude_ratio"] * np.cos(dc["phase"])) * aw2 / 2
    assert hp["mean_with"] == pytest.approx(expected, rel=1e-6)
    assert hp["over_compensation"] is False  # delta = 25 < d = 25.8
    over = human_power(orb, p["g"] * 1.2, pl["m"], pl["d"], pl["k"])  # 1.2 x the gain: delta_eff = 30 > d
    assert over["over_compensation"] is True and over["mean_with"] < 0


def test_human_limits_bracket_the_floquet_boundary_of_alpha():
    """design.json human_limits.alpha_max: the loop (14) is stable there and unstable 0.1 % beyond (closed_loop_floquet
    point by point, the design layer's own route)."""
    import json

    from cpgdesign.codegen.regenerate import GENERATED
    from cpgdesign.design.analysis.floquet import closed_loop_floquet
    from cpgdesign.design.analysis.orbit import rio_orbit

    doc = json.loads((GENERATED / "physical_load" / "design.json").read_text())
    p, pl, t, hu = doc["params"], doc["plant"], doc["target"], doc["human"]
    orb = rio_orbit(p["h"], p["mu"], p["varpi"], t["amplitude"], t["omega"], steps=doc["orbit"]["steps"])
    a_max = doc["human_limits"]["alpha_max"]
    fm = lambda a: closed_loop_floquet(orb, pl["m"], pl["d"], pl["k"], a, hu["beta"], g=p["g"]).floquet_max  # noqa: E731
    assert fm(a_max) < 1 < fm(a_max * 1.001 + 1e-6)
    assert doc["human_limits"]["alpha"][0] < hu["alpha"] < a_max  # the design's own person is inside
