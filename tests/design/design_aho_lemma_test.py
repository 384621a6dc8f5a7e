"""Lemma 1 certificates and Floquet multipliers of AHO designs against the thesis's proofs.

Sources of the asserted numbers:
- Theorem 4 proof: A1, C1, C2, L_o = Re[L^ e^{jwt}] with L^ = a/(w g) [[2w, 0], [g + 2jw, 0]]
  and B = T [[-a^2 eta~/g, 0], [a^2 kappa~/(2w), -a kappa~]].  The proof's own C1, C2 fix
  the normalisation as eta~ = eta, kappa~ = 2 kappa (d(3.17c)/dy2 = -2 kappa a is printed
  -kappa~ a; the line "kappa = eps kappa~ / 4" is inconsistent with it).
- Theorem 5 proof: A1, A2, B1, C1 in the coordinates (r, e1, e2 | a y1, a w y2) with
  mu~ = 2 mu a^2, eta~ = eta a^2, kappa~ = 2 kappa a^2 w; L_o rows r = 0 and
  e1 = (-2 w c, s)/(d w).  B = int C1 L_o dt from these printed C1 and L_o is
  -(T/2) diag(2 eta~/d, kappa~/(w d)); the printed (1,1) entry -(T/2) eta~/d drops the
  factor 2 of int c (-2c/d) dt = -T/d (the n = 1 case of Theorem 6's formula agrees with 2).
- Theorem 6 proof: B = (T/2) U V^-1 W with P, Q1, Q2, R2, R3, V, W as printed, for the
  example of sec. 3.6.3.
- SciPy DOP853 finite-difference monodromy of (3.17) (independent of CasADi).
"""

import io
import json

import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose

import aho_reference as ref
from cpgdesign.design import parse_spec
from cpgdesign.design.models import aho
from cpgdesign.design.aho import design as D
from cpgdesign.design.aho import lemma as L
from cpgdesign.cli.commands.aho import run_design

# a design away from the thesis's numbers, to check the formulas generally
T4 = dict(mu=0.3, gamma=3.0, eta=0.8, kappa=0.6, amplitude=1.3, omega=2.0)


@pytest.mark.parametrize("g", [T4, dict(mu=1.0, gamma=10.0, eta=50.0, kappa=2.0, amplitude=1.0, omega=30.0)],
                         ids=["generic", "fig31"])
def test_lemma1_theorem4_closed_forms(g):
    a, w, gam, eta, kap = g["amplitude"], g["omega"], g["gamma"], g["eta"], g["kappa"]
    split = L.oscillator_split(g["mu"], gam, eta, kap, a, w)
    res = L.lemma1(split)
    T = 2 * np.pi / w
    Lhat = a / (w * gam) * np.array([[2 * w, 0], [gam + 2j * w, 0]])
    for t, Lt in zip(res.t, res.L):
        assert_allclose(Lt, np.real(Lhat * np.exp(1j * w * t)), atol=1e-9)
        m = split.matrices(t)
        assert_allclose(m["C1"], [[-eta * a * np.cos(w * t), 0], [0, 2 * kap * a * np.cos(w * t)]], atol=1e-12)
    eta_t, kap_t = eta, 2 * kap
    B = T * np.array([[-a**2 * eta_t / gam, 0], [a**2 * kap_t / (2 * w), -a * kap_t]])
    assert_allclose(res.B, B, rtol=1e-8, atol=1e-10)
    assert res.B_hurwitz and res.A1_stable
    A1 = np.array([[-gam, w], [-w, 0.0]])
    assert_allclose(np.sort_complex(res.A1_multipliers), np.sort_complex(np.linalg.eigvals(scipy.linalg.expm(A1 * T))),
                    atol=1e-9)


@pytest.mark.parametrize("m,d,k", [(1.0, 2.0, 4.0), (1.0, 5.0, 16.0), (1.0, 0.7, 6.25)])
def test_lemma1_theorem5_closed_forms(m, d, k):
    alpha, mu, gam, eta, kap = 1.4, 2.0, 1.0, 3.0, 1.0
    c = aho.entrainment_controller(1, alpha, mu, gam, eta, kap)
    split = L.entrainment_split(c, m, d, k)
    assert split.fast_names == ("r", "e1", "e2")
    assert split.reduction_defect < 1e-12 and split.orbit_residual < 1e-12
    res = L.lemma1(split)
    w = np.sqrt(k / m)
    T = 2 * np.pi / w
    mu_t, gam_t, eta_t, kap_t = 2 * mu * alpha**2, gam, eta * alpha**2, 2 * kap * alpha**2 * w
    for t in np.linspace(0, T, 9):
        s, co = np.sin(w * t), np.cos(w * t)
        mt = split.matrices(t)
        assert_allclose(mt["A1"], [[-mu_t, 0, 0], [mu_t * s, 0, 1], [mu_t * w * co, -w**2, -d]], atol=1e-12)
        assert_allclose(mt["A2"], [[0, 0], [-co, 0], [w * s + d * co, co]], atol=1e-12)
        assert_allclose(mt["C1"], [[0, eta_t * co, 0], [-kap_t, -kap_t * s, 0]], atol=1e-12)
        assert_allclose(mt["J"][:3, :3] - mt["A1"], [[0, gam_t * s, 0], [0, -gam_t, 0], [0, 0, 0]], atol=1e-12)
    for t, Lt in zip(res.t, res.L):
        s, co = np.sin(w * t), np.cos(w * t)
        assert_allclose(Lt[:2], np.array([[0, 0], [-2 * w * co, s]]) / (d * w), atol=1e-9)
    B = -(T / 2) * np.diag([2 * eta_t / d, kap_t / (w * d)])
    assert_allclose(res.B, B, rtol=1e-8, atol=1e-9)
    assert res.B_hurwitz and res.A1_stable


def _theorem6_B(nabla, lam, alpha, eta, kappa, zeta):
    n = nabla.shape[0]
    w = np.sqrt(lam[0, 0])
    d, delta = nabla[0, 0], nabla[1:, 0]
    eta_t, kap_t, zeta_t = eta * alpha**2, 2 * kappa * alpha**2 * w, zeta * alpha**2 * w
    P = np.zeros((n, n + 1))
    P[0, 0] = w
    Q1 = np.zeros((n, n + 1))
    Q1[0, 0] = -1
    Q2 = np.zeros((n, n + 1))
    Q2[0, :2] = d, 1
    Q2[1:, 0] = delta
    Q2[1:, 2:] = np.eye(n - 1)
    R2 = np.zeros((n + 1, n))
    R2[1, 0] = -kap_t
    R2[2:, 1:] = -zeta_t * np.eye(n - 1)
    R3 = np.zeros((n + 1, n))
    R3[0, 0] = eta_t
    V = np.block([[w * nabla, lam - w**2 * np.eye(n)], [w**2 * np.eye(n) - lam, w * nabla]])
    W = np.vstack([nabla @ Q1 + Q2, w * Q1 - P])
    U = np.hstack([R2, R3])
    return (np.pi / w) * U @ np.linalg.solve(V, W), (P, Q1, Q2)


def test_lemma1_theorem6_example_sec363():
    f = ref.FIG34
    tr = aho.modal_transform(np.eye(3), ref.NABLA, ref.LAMBDA, [1, 0, 0])
    c = aho.entrainment_controller(3, f["alpha"], f["mu"], f["gamma"], f["eta"], f["kappa"], f["zeta"], transform=tr)
    split = L.entrainment_split(c, np.eye(3), ref.NABLA, ref.LAMBDA)
    res = L.lemma1(split)
    B, (P, Q1, Q2) = _theorem6_B(ref.NABLA, ref.LAMBDA, f["alpha"], f["eta"], f["kappa"], f["zeta"])
    assert_allclose(res.B, B, rtol=1e-8, atol=1e-9)
    assert res.B_hurwitz and res.A1_stable
    for t in np.linspace(0, 2 * np.pi / 3, 5):
        A2 = split.matrices(t)["A2"]
        s, co = np.sin(3 * t), np.cos(3 * t)
        expected = np.vstack([np.zeros((1, 4)), Q1 * co, P * s + Q2 * co])
        assert_allclose(A2, expected, atol=1e-12)


def test_lemma1_theorem6_random_plant_hurwitz():
    rng = np.random.default_rng(6)
    a = rng.normal(size=(4, 4))
    M, D, K = np.eye(4) + 0.1 * a @ a.T, np.diag([1.0, 2, 3, 4]) + 0.2, np.diag([2.0, 5, 9, 14])
    lam, vecs = scipy.linalg.eigh(K, M)
    tr = aho.modal_transform(M, D, K, vecs[:, 1])
    c = aho.entrainment_controller(4, 0.8, 1.0, 0.5, 0.7, 0.4, 0.3, transform=tr)
    res = L.lemma1(L.entrainment_split(c, M, D, K))
    B, _ = _theorem6_B(tr.nabla, tr.Lam, 0.8, 0.7, 0.4, 0.3)
    assert_allclose(res.B, B, rtol=1e-7, atol=1e-9)
    assert res.B_hurwitz


@pytest.mark.parametrize("case", ["fig33", "fig34"])
def test_floquet_full_loop_equals_reduced_plus_trivial(case):
    if case == "fig33":
        c, pl = aho.entrainment_controller(1, 1.0, 2.0, 1.0, 3.0, 1.0), (1.0, 2.0, 4.0)
    else:
        tr = aho.modal_transform(np.eye(3), ref.NABLA, ref.LAMBDA, [1, 0, 0])
        c, pl = aho.entrainment_controller(3, 1.0, 2.0, 1.0, 1.0, 1.0, 1.0, transform=tr), (np.eye(3), ref.NABLA, ref.LAMBDA)
    full, resid = L.loop_floquet(c, *pl)
    red = L.split_floquet(L.entrainment_split(c, *pl))
    assert full.trivial_defect < 1e-8 and resid < 1e-8
    assert full.liouville_defect < 1e-6  # det Phi(T) is ~1e-10 or smaller: relative check
    others = np.delete(full.multipliers, np.argmin(np.abs(full.multipliers - 1)))
    assert_allclose(np.sort(np.abs(others)), np.sort(np.abs(red.multipliers)), atol=1e-8)
    assert full.stable  # orbitally stable at the thesis's (not small) gains


def test_floquet_oscillator_against_scipy_finite_differences():
    g = dict(mu=1.0, gamma=10.0, eta=50.0, kappa=2.0)
    fl, resid = L.oscillator_floquet(**g, amplitude=1.0, omega=30.0, phase=np.pi / 2)
    assert resid < 1e-8
    T = 2 * np.pi / 30
    x0 = np.array([1.0, 0.0, 30.0, 1.0])  # (3.18) at t = 0 for z = cos(30 t)
    h = 1e-5
    cols = []
    for i in range(4):
        e = np.eye(4)[i] * h
        rhs = lambda t, x: ref.oscillator_rhs(x, np.cos(30 * t), **g)
        xp, xm = ref.solve(rhs, x0 + e, [0, T])[-1], ref.solve(rhs, x0 - e, [0, T])[-1]
        cols.append((xp - xm) / (2 * h))
    mono = np.column_stack(cols)
    assert_allclose(fl.monodromy, mono, atol=1e-6)
    assert fl.floquet_max < 1


def test_gain_sweep_finds_loss_of_orbital_stability_fig33():
    c = aho.entrainment_controller(1, 1.0, 2.0, 1.0, 3.0, 1.0)
    sw = D.gain_sweep(c, 1.0, 2.0, 4.0, scales=np.geomspace(0.1, 30, 12))
    assert sw.stable[np.argmin(np.abs(sw.scales - 1))] or sw.lost_at > 1
    assert sw.lost_at is not None and 1 < sw.lost_at < 30
    # confirm by simulation: a perturbation of the orbit decays below lost_at and grows above it
    from cpgdesign.design.aho import simulate as S

    def drift(scale):
        cs = c.with_gains(gamma=scale, eta=3 * scale, kappa=scale)
        tgt = aho.entrainment_target(cs, 1, 2, 4)
        X0 = tgt.state(cs, 0.0)[0] + np.r_[0, 0, 0, 0, 1e-3, 1e-3]
        res = S.simulate_entrainment(cs, [(0.0, 1.0, 2.0, 4.0)], X0, 20 * np.pi)
        return np.abs(res.states[-1, 4:] - tgt.estimates).max()

    assert drift(0.8 * sw.lost_at) < 1e-3 < drift(1.25 * sw.lost_at)


FIG33_DESIGN = {
    "name": "fig33",
    "plant": {"m": 1.0, "d": 2.0, "k": 4.0},
    "aho": {"mode": "entrainment", "amplitude": 1.0, "mu": 2.0, "gamma": 1.0, "eta": 3.0, "kappa": 1.0},
}


def test_run_design_writes_verified_design(tmp_path):
    log = io.StringIO()
    assert run_design(parse_spec(FIG33_DESIGN), tmp_path, log=log) == 0
    lines = log.getvalue().splitlines()
    assert [ln.split(": ")[1] for ln in lines[:-1]] == ["orbit", "a1_stable", "b_hurwitz", "floquet",
                                                        "trivial_multiplier", "entrainment"]
    assert all(": ok: " in ln for ln in lines[:-1]) and lines[-1] == "fig33: verified"
    doc = json.loads((tmp_path / "design.json").read_text())
    assert doc["controller"] == "aho" and doc["verified"] is True
    assert set(doc["conditions"]) == {"orbit", "a1_stable", "b_hurwitz", "floquet", "trivial_multiplier",
                                      "entrainment"}
    B = np.array(doc["averaged_matrix"])
    assert_allclose(B, -(np.pi / 2) * np.diag([2 * 3.0 / 2.0, 2 * 2.0 / (2 * 2.0)]), rtol=1e-8, atol=1e-9)  # Thm 5
    assert doc["params"]["eta"] == 3.0 and doc["trivial_multiplier_defect"] < 1e-8
    assert (tmp_path / "floquet.png").exists() and (tmp_path / "gain_sweep.png").exists()


def test_run_design_large_gains_not_verified(tmp_path):
    spec = dict(FIG33_DESIGN, aho={**FIG33_DESIGN["aho"], "gamma": 10.0, "eta": 30.0, "kappa": 10.0})
    log = io.StringIO()
    assert run_design(parse_spec(spec), tmp_path, log=log) == 3
    doc = json.loads((tmp_path / "design.json").read_text())
    # B stays Hurwitz for any gains: Lemma 1 only certifies small ones; the exact multipliers do not
    assert doc["conditions"]["b_hurwitz"] and not doc["conditions"]["floquet"] and doc["floquet_max"] > 1
    out = log.getvalue()
    assert (f"fig33: floquet: FAILED: floquet_max = {doc['floquet_max']:.6g}, tol = {doc['floquet_tolerance']:.3g} "
            "(floquet_max + tol must be < 1)") in out
    assert "fig33: b_hurwitz: ok: max Re eig(B) = -" in out
    failed = [k for k, ok in doc["conditions"].items() if not ok]
    assert out.splitlines()[-1] == f"fig33: NOT verified: failed {', '.join(failed)}"


def test_cli_aho_design_names_the_failed_condition(run_cli, write_spec, tmp_path):
    spec = write_spec("""
        name = "loud"
        [plant]
        m = 1.0
        d = 2.0
        k = 4.0
        [aho]
        mode = "entrainment"
        amplitude = 1.0
        mu = 2.0
        gamma = 10.0
        eta = 30.0
        kappa = 10.0
    """)
    res = run_cli("aho", "design", spec, "--out", tmp_path / "d")
    assert res.status == 3
    assert "loud: floquet: FAILED: floquet_max = " in res.out and "loud: NOT verified: failed floquet" in res.out


def test_run_design_oscillator_mode(tmp_path):
    spec = parse_spec({"name": "fig31", "aho": {"mode": "oscillator", "mu": 1.0, "gamma": 10.0, "eta": 50.0,
                                                "kappa": 2.0}, "input": {"amplitude": 1.0, "omega": 30.0}})
    assert run_design(spec, tmp_path) == 0
    doc = json.loads((tmp_path / "design.json").read_text())
    assert doc["trivial_multiplier_defect"] is None and "trivial_multiplier" not in doc["conditions"]


def test_design_json_echoes_plant_and_schedule():
    """design.json records [plant] and [[plant_schedule]] as the spec gives them (thesis sec. 3.6.2 values)."""
    spec = parse_spec({**FIG33_DESIGN, "plant_schedule": [{"t": 30.0, "m": 1.0, "d": 5.0, "k": 16.0}]})
    doc = D.design_aho(spec, sweep=False).to_dict()
    assert doc["plant"] == {"M": [[1.0]], "D": [[2.0]], "K": [[4.0]]}
    assert doc["plant_schedule"] == [{"t": 30.0, "M": [[1.0]], "D": [[5.0]], "K": [[16.0]]}]
    # no schedule: an empty list
    assert D.design_aho(parse_spec(FIG33_DESIGN), sweep=False).to_dict()["plant_schedule"] == []


def test_design_json_echoes_n_dof_plant_and_mode_shape():
    from cpgdesign.codegen.regenerate import SPECS
    from cpgdesign.design import load_spec

    spec = load_spec(SPECS / "thesis_fig34.toml")
    doc = D.design_aho(spec, sweep=False).to_dict()
    # thesis sec. 3.6.3 as printed (design/spec/examples/thesis_fig34.toml)
    assert doc["plant"] == {"M": np.eye(3).tolist(), "D": [[2.0, 1.0, 1.0], [1.0, 9.0, 5.0], [1.0, 5.0, 3.0]],
                            "K": [[9.0, 0.0, 0.0], [0.0, 4.0, 6.0], [0.0, 6.0, 16.0]], "mode_shape": [1.0, 0.0, 0.0]}
    assert doc["plant_schedule"] == []
    json.dumps(doc)  # plain JSON types


def test_checked_in_aho_designs_echo_their_specs():
    from cpgdesign.codegen.regenerate import GENERATED, SPECS
    from cpgdesign.design import load_spec

    for example in ("thesis_fig33", "thesis_fig34"):
        spec = load_spec(SPECS / f"{example}.toml")
        doc = json.loads((GENERATED / example / "design.json").read_text())
        assert_allclose(doc["plant"]["D"], spec.plant.D, rtol=0, atol=0)
        assert_allclose(doc["plant"]["K"], spec.plant.K, rtol=0, atol=0)
        assert len(doc["plant_schedule"]) == len(spec.plant_schedule)
        for got, want in zip(doc["plant_schedule"], spec.plant_schedule):
            assert got["t"] == want.t
            for key in ("M", "D", "K"):
                assert_allclose(got[key], getattr(want, key), rtol=0, atol=0)
    assert json.loads((GENERATED / "thesis_fig33" / "design.json").read_text())["plant_schedule"] == [
        {"t": 30.0, "M": [[1.0]], "D": [[5.0]], "K": [[16.0]]}]  # thesis sec. 3.6.2


def test_oscillator_design_json_has_no_plant():
    spec = parse_spec({"name": "fig31", "aho": {"mode": "oscillator", "mu": 1.0, "gamma": 10.0, "eta": 50.0,
                                                "kappa": 2.0}, "input": {"amplitude": 1.0, "omega": 30.0}})
    doc = D.design_aho(spec, sweep=False).to_dict()
    assert "plant" not in doc and doc["plant_schedule"] == []
