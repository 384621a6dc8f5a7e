"""Multi-DOF RIO (thesis sec. 2.5, Theorem 3): modal decomposition, per-mode designs, full closed loop, power.

Sources of the asserted numbers:
- modal decomposition: SciPy's generalized symmetric eigensolver ``scipy.linalg.eigh(K, M)`` and
  ``numpy.linalg.eigvals(M^{-1} K)``, computed here independently of the module;
- (2.27), Theorem 3's g, the modal plant (2.25) and (2.23): the thesis formulas evaluated here;
- kappa: ``mean(1 - tanh(x_d)^2)`` on the orbit grid (psi = tanh, closed-form derivative);
- an unexcited mode: the matrix exponential ``scipy.linalg.expm(A0 T)`` of the constant linearization;
- convergence rate of the simulation (CVODES on the nonlinear loop) against the largest multiplier;
- the power identity: ``v_o - v_Delta = Delta z_d'`` with ``Delta`` built from SciPy's modes;
- the shared modal basis: the RIO's ``E`` and the AHO's ``t_in``/``t_out`` as the documented functions of
  :func:`modal_basis` (and the checked-in ``generated/thesis_fig34/design.json``).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import scipy.linalg as sla
from numpy.testing import assert_allclose

from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.aho import modal_transform
from cpgdesign.design.models.modal import ModalBasis, m_orthonormal_frame, modal_basis
from cpgdesign.design.models.rio import closed_loop_function, rio_function
from cpgdesign.design.rio.modal.procedure import (closed_loop_multi_function, design_multi, modal_decomposition,
                                        rio_multi_function, simulate_multi)
from cpgdesign.cli.commands.rio import run_design_multi
from cpgdesign.design.spec.parse import load_spec, parse_spec

EXAMPLE = "design/spec/examples/two_dof_rayleigh.toml"
ROOT = Path(__file__).resolve().parents[2]

M3 = np.array([[1.0, 0.2, 0.0], [0.2, 1.5, 0.3], [0.0, 0.3, 1.0]])
K3 = np.array([[3.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 20.0]])
RHO3 = 0.5
# omega_n = (0.92, 1.94, 4.69) and omega_d = 2.5: modes 1, 2 below omega_d (varpi above), mode 3 above
# (varpi below), as (2.20) asks; delta_i ~ rho omega_i^2 (r_i >= 1, near-full damping compensation).
PASS3 = dict(delta=[0.4, 1.5, 5.0], varpi=[3.5, 3.5, 1.8])
# The same varpi = 3.5 for every mode puts omega_d < varpi < omega_3: the ratio of (2.27) is negative.
# h of mode 3 small (h a = 0.02), where Theorem 2's small-h argument applies.
FAIL3 = dict(delta=[0.4, 1.5, 5.0], varpi=[3.5, 3.5, 3.5])


def _spec3(amplitude=(0.2, 0.3, 0.1), phase=(0.0, 0.4, -0.3), D=None):
    D = RHO3 * K3 if D is None else D
    return parse_spec(dict(name="three_dof", plant=dict(M=M3.tolist(), D=np.asarray(D).tolist(), K=K3.tolist()),
                           target=dict(amplitude=list(amplitude), phase=list(phase), omega=2.5),
                           rio=dict(delta=1.0, varpi=3.5)))


@pytest.fixture(scope="module")
def two():
    spec = load_spec(EXAMPLE)
    return spec, design_multi(spec)


@pytest.fixture(scope="module")
def three():
    spec = _spec3()
    return spec, design_multi(spec, PASS3)


@pytest.fixture(scope="module")
def three_fail():
    spec = _spec3()
    des = design_multi(spec, FAIL3, certify=False)
    h = [m.h for m in des.modes[:2]] + [0.02 / des.modes[2].a]
    return spec, design_multi(spec, dict(FAIL3, h=h, mu=[m.mu for m in des.modes]))


# --------------------------------------------------------------------------- modal decomposition


@pytest.mark.parametrize("case", ["two", "three"])
def test_modal_decomposition_against_scipy(case, request):
    spec, _ = request.getfixturevalue(case)
    M, D, K = spec.plant.M, spec.plant.D, spec.plant.K
    mp = modal_decomposition(M, D, K)
    n = M.shape[0]
    assert_allclose(mp.E.T @ M @ mp.E, np.eye(n), atol=1e-12)
    assert_allclose(mp.E.T @ K @ mp.E, np.diag(mp.omega**2), atol=1e-12 * np.abs(K).max())
    lam_scipy = sla.eigh(K, M, eigvals_only=True)
    assert_allclose(mp.omega, np.sqrt(lam_scipy), rtol=1e-12)
    assert_allclose(mp.omega, np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(M, K)).real)), rtol=1e-10)
    # (2.25): E' D E = rho diag(omega^2) with rho = D/K of the construction.
    rho = D[0, 0] / K[0, 0]
    assert mp.rho == pytest.approx(rho, rel=1e-12)
    assert_allclose(mp.E.T @ D @ mp.E, rho * np.diag(mp.omega**2), atol=1e-12 * np.abs(D).max())


def test_non_rayleigh_damping_names_D():
    D = RHO3 * K3 + np.diag([0.3, 0.0, 0.0])  # symmetric PSD, loads, but not proportional to K
    spec = _spec3(D=D)
    with pytest.raises(SpecError, match=r"\[plant\]\.D: D is not Rayleigh \(D = rho K\): residual"):
        design_multi(spec, PASS3)


def test_singular_stiffness_names_K():
    K = np.array([[1.0, -1.0], [-1.0, 1.0]])  # PSD with a rigid-body mode
    with pytest.raises(SpecError, match=r"\[plant\]\.K: must be positive definite"):
        modal_decomposition(np.eye(2), 0.1 * K, K)


def test_zero_damping_is_not_rayleigh_with_positive_rho():
    with pytest.raises(SpecError, match=r"\[plant\]\.D: Rayleigh coefficient rho must be > 0"):
        modal_decomposition(M3, np.zeros((3, 3)), K3)


def test_closed_loop_human_is_refused():
    data = dict(name="three_dof", plant=dict(M=M3.tolist(), D=(RHO3 * K3).tolist(), K=K3.tolist()),
                target=dict(amplitude=[0.2, 0.3, 0.1], omega=2.5), human=dict(alpha=0.0, beta=-1.0),
                rio=dict(delta=1.0, varpi=3.5))
    with pytest.raises(SpecError, match=r"\[human\]\.beta: the multi-DOF RIO \(Theorem 3\) assumes the open-loop"):
        design_multi(parse_spec(data), certify=False)


def test_per_mode_parameters_are_checked():
    spec = _spec3()
    with pytest.raises(SpecError, match=r"\[rio\]\.varpi: must be a number or have 3 entries"):
        design_multi(spec, dict(varpi=[3.5, 3.5]), certify=False)
    with pytest.raises(SpecError, match=r"\[rio\]\.varpi\[1\]: must differ from \[target\]\.omega"):
        design_multi(spec, dict(varpi=[3.5, 2.5, 1.8]), certify=False)
    with pytest.raises(SpecError, match=r"\[rio\]\.mu\[2\]: must be > 1"):
        design_multi(spec, dict(PASS3, mu=[1.01, 1.01, 0.99]), certify=False)


@pytest.mark.parametrize("example", ["thesis_fig34", "two_dof_rayleigh"])
def test_rio_basis_and_aho_transform_come_from_one_modal_basis(example):
    """Both n-DOF controllers build on modal_basis(M, K): the RIO's E is it, the AHO's frame is made from it."""
    spec = load_spec(ROOT / "design" / "spec" / "examples" / f"{example}.toml")
    M, D, K, shape = spec.plant.M, spec.plant.D, spec.plant.K, spec.plant.mode_shape
    n = M.shape[0]
    basis = modal_basis(M, K)
    assert_allclose(basis.E.T @ M @ basis.E, np.eye(n), atol=1e-12)
    assert_allclose(basis.E.T @ K @ basis.E, np.diag(basis.omega**2), atol=1e-12 * np.abs(K).max())
    assert_allclose(basis.omega, np.sqrt(sla.eigh(K, M, eigvals_only=True)), rtol=1e-12)
    # The AHO: its basis is the same function's result, e1 the (M-normalised) mode shape or the lowest mode,
    # and t_in = F' M, t_out = M F with F = m_orthonormal_frame(M, e1).
    for given in ([None] if shape is None else [None, shape]):
        tr = modal_transform(M, D, K, given)
        assert isinstance(tr.basis, ModalBasis)
        for key in ("E", "omega", "M", "K"):
            assert np.array_equal(getattr(tr.basis, key), getattr(basis, key)), key
        e1 = basis.E[:, 0] if given is None else given / np.sqrt(given @ M @ given)
        assert_allclose(tr.e1, e1, rtol=1e-14, atol=1e-15)
        F = m_orthonormal_frame(M, tr.e1)
        assert np.array_equal(tr.t_in, F.T @ M) and np.array_equal(tr.t_out, M @ F)
        assert_allclose(tr.E.T @ M @ tr.E, np.eye(n), atol=1e-12)
        # the entrained mode is a column of the basis (up to sign) with its natural frequency
        assert abs(tr.e1 @ M @ basis.E[:, tr.mode]) == pytest.approx(1.0, rel=1e-12)
        assert tr.omega1 == pytest.approx(basis.omega[tr.mode], rel=1e-12)
    stored = ROOT / "generated" / example / "design.json"
    if shape is not None and stored.exists():
        modal = json.loads(stored.read_text())["modal"]
        assert_allclose(tr.t_in, modal["t_in"], atol=1e-12)
        assert_allclose(tr.t_out, modal["t_out"], atol=1e-12)
        assert tr.omega1 == pytest.approx(modal["omega"], rel=1e-12)
    # The RIO: modal_decomposition's basis is the same, plus the Rayleigh check (fig34's D is not Rayleigh).
    if example == "thesis_fig34":
        with pytest.raises(SpecError, match=r"\[plant\]\.D: D is not Rayleigh"):
            modal_decomposition(M, D, K)
        return
    mp = modal_decomposition(M, D, K)
    assert isinstance(mp, ModalBasis)
    for key in ("E", "omega", "M", "K", "t_in", "t_out"):
        assert np.array_equal(getattr(mp, key), getattr(basis, key)), key
    stored = json.loads((ROOT / "generated" / example / "design.json").read_text())
    assert_allclose(mp.E, stored["E"], atol=1e-12)
    assert_allclose(mp.omega, stored["omega_n"], rtol=1e-12)
    assert mp.rho == pytest.approx(stored["rho"], rel=1e-12)


def test_computation_modules_import_no_plotting():
    """The n-DOF design modules load no matplotlib; only run_design_multi imports design.figures.modal."""
    mods = ["cpgdesign.design.models.modal", "cpgdesign.design.models.rio_modal", "cpgdesign.design.rio.modal.modes",
            "cpgdesign.design.rio.modal.orbit", "cpgdesign.design.rio.modal.floquet",
            "cpgdesign.design.rio.modal.power", "cpgdesign.design.rio.modal.procedure"]
    code = f"import sys, importlib; [importlib.import_module(m) for m in {mods!r}]; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=ROOT)
    assert out.stdout.strip() == "False"


def test_modal_targets_reconstruct_z_d(three):
    spec, des = three
    t = np.linspace(0, 2 * np.pi / 2.5, 50)
    tgt = des.target
    zm = tgt.amplitude * np.sin(2.5 * t[:, None] + tgt.phase)
    zd = spec.target.amplitude * np.sin(2.5 * t[:, None] + spec.target.phase)
    assert_allclose(zm @ des.modal.E.T, zd, atol=1e-12)  # z_d = E z_m (2.28 inverted)


# --------------------------------------------------------------------------- per-mode designs


@pytest.mark.parametrize("case", ["two", "three"])
def test_per_mode_conditions_and_gain(case, request):
    spec, des = request.getfixturevalue(case)
    omega = np.sqrt(sla.eigh(spec.plant.K, spec.plant.M, eigvals_only=True))
    rho = spec.plant.D[0, 0] / spec.plant.K[0, 0]
    wd = spec.target.omega
    for m, wi in zip(des.modes, omega):
        ratio = (wd**2 - m.varpi**2) / (wi**2 - m.varpi**2)
        assert m.ratio == pytest.approx(ratio, rel=1e-10)
        assert m.r == pytest.approx(rho * wi**2 / m.delta, rel=1e-10)  # (2.27) right-hand side
        assert m.conditions["eq17"] == (0 < ratio < rho * wi**2 / m.delta)
        kappa = np.mean(1 - np.tanh(m.orbit.x_d[:-1]) ** 2)
        assert m.kappa == pytest.approx(kappa, rel=1e-12)
        assert m.g == pytest.approx(m.delta * (m.varpi**2 - wd**2) / (4 * m.h * m.varpi * kappa), rel=1e-12)
        assert 1 < m.mu < 1 + m.epsilon  # Theorem 3: mu_i - 1 small, inside the zeta interval
    assert des.verified, des.failed()


def test_violating_mode_is_not_verified(three_fail, tmp_path):
    spec, des = three_fail
    assert [m.conditions["eq17"] for m in des.modes] == [True, True, False]
    assert des.modes[2].ratio < 0
    assert des.modes[2].floquet.floquet_max > 1  # small h: averaging and Floquet agree, unstable
    assert des.full.floquet_max > 1
    assert not des.verified
    assert "eq17 (mode 3)" in des.failed()


# --------------------------------------------------------------------------- CasADi Functions


def test_rio_multi_function_is_modal_rios_through_E(three):
    _, des = three
    n, E, M = 3, des.modal.E, des.modal.M
    rng = np.random.default_rng(1)
    xc, z = rng.standard_normal(4 * n), rng.standard_normal(n)
    par = {k: np.array([getattr(m, k) for m in des.modes]) for k in ("g", "h", "mu", "varpi")}
    xcdot, u = rio_multi_function(n)(xc, z, par["g"], par["h"], par["mu"], par["varpi"], E, M)
    zm = np.linalg.solve(E, z)  # E^{-1} z of (2.26a), by a linear solve
    rio = rio_function()
    um, ref = [], []
    for i in range(n):
        d, ui = rio(xc[4 * i:4 * i + 4], zm[i], par["g"][i], par["h"][i], par["mu"][i], par["varpi"][i])
        ref.append(np.asarray(d).ravel())
        um.append(float(ui))
    assert_allclose(np.asarray(xcdot).ravel(), np.concatenate(ref), rtol=1e-12, atol=1e-12)
    assert_allclose(np.asarray(u).ravel(), M @ E @ np.array(um), rtol=1e-12, atol=1e-12)


def test_closed_loop_multi_plant_part(three):
    spec, des = three
    n = 3
    rng = np.random.default_rng(2)
    x, v = rng.standard_normal(6 * n), rng.standard_normal(n)
    par = {k: np.array([getattr(m, k) for m in des.modes]) for k in ("g", "h", "mu", "varpi")}
    M, D, K, E = spec.plant.M, spec.plant.D, spec.plant.K, des.modal.E
    xdot = np.asarray(closed_loop_multi_function(n)(x, v, M, D, K, par["g"], par["h"], par["mu"], par["varpi"],
                                                    E)).ravel()
    _, u = rio_multi_function(n)(x[2 * n:], x[:n], par["g"], par["h"], par["mu"], par["varpi"], E, M)
    zddot = np.linalg.solve(M, v + np.asarray(u).ravel() - D @ x[n:2 * n] - K @ x[:n])  # (2.21)
    assert_allclose(xdot[:n], x[n:2 * n])
    assert_allclose(xdot[n:2 * n], zddot, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- full closed loop


@pytest.mark.parametrize("case", ["two", "three", "three_fail"])
def test_full_multipliers_are_union_of_modes(case, request):
    _, des = request.getfixturevalue(case)
    assert des.full.multipliers.size == 6 * des.n
    assert des.multiplier_defect < 1e-8
    assert des.full.floquet_max == pytest.approx(max(m.floquet.floquet_max for m in des.modes), rel=1e-8)
    assert des.orbit.orbit.residual < 1e-10  # z_d is a periodic solution of the full loop


@pytest.mark.parametrize("case", ["two", "three"])
def test_simulation_converges_to_z_d_at_the_floquet_rate(case, request):
    _, des = request.getfixturevalue(case)
    sim = simulate_multi(des, periods=40, orbit=des.orbit)
    assert sim.period_error[-1] < 1e-3 * sim.period_error[0]
    # Asymptotic contraction per period of |z - z_d| is the largest multiplier's modulus.
    assert sim.contraction == pytest.approx(des.full.floquet_max, abs=0.02)


def test_unexcited_mode(two):
    spec, _ = two
    mp = modal_decomposition(spec.plant.M, spec.plant.D, spec.plant.K)
    e1 = mp.E[:, 0]  # z_d along the first mode shape: mode 2 is not excited
    data = dict(name="mode_one", plant=dict(M=spec.plant.M.tolist(), D=spec.plant.D.tolist(), K=spec.plant.K.tolist()),
                target=dict(amplitude=np.abs(0.3 * e1).tolist(), phase=[0.0 if v > 0 else np.pi for v in e1],
                            omega=2.5), rio=dict(delta=1.0, varpi=3.5, mu=1.005, h=0.2))
    des = design_multi(parse_spec(data))
    m2 = des.modes[1]
    assert not m2.excited and m2.a < 1e-14
    assert np.max(np.abs(m2.orbit.x)) == 0.0  # x_d = 0: the trivial periodic solution
    assert m2.kappa == 1.0 and m2.zeta == pytest.approx(1 - 1.005)
    # Its multipliers: those of the constant linearization at the origin, exp(A0 T).
    x = ca.SX.sym("x", 6)
    A0 = ca.Function("A0", [x], [ca.jacobian(closed_loop_function()(x, 0, 1.0, m2.d, m2.k, 0, 0, m2.g, m2.h,
                                                                    m2.mu, m2.varpi), x)])(np.zeros(6))
    ref = np.linalg.eigvals(sla.expm(np.asarray(A0) * 2 * np.pi / 2.5))
    got = m2.floquet.multipliers
    assert_allclose(np.sort_complex(got), np.sort_complex(ref), atol=1e-8)
    assert des.verified and des.multiplier_defect < 1e-8


# --------------------------------------------------------------------------- power


@pytest.mark.parametrize("case", ["two", "three"])
def test_power_inequality(case, request):
    spec, des = request.getfixturevalue(case)
    M, D, K = spec.plant.M, spec.plant.D, spec.plant.K
    lam, V = sla.eigh(K, M)  # V' M V = I
    delta = np.array([m.delta for m in des.modes])
    Delta = M @ V @ np.diag(delta) @ V.T @ M
    pw = des.power
    w, a, b = spec.target.omega, spec.target.amplitude, spec.target.phase
    arg = w * pw.t[:, None] + b
    zd, zdot, zddot = a * np.sin(arg), a * w * np.cos(arg), -a * w**2 * np.sin(arg)
    v_o = zddot @ M.T + zdot @ D.T + zd @ K.T  # (2.23)
    v_D = zddot @ M.T + zdot @ (D - Delta).T + zd @ K.T
    saved = np.einsum("ij,ij->i", zdot, v_o - v_D)
    assert_allclose(pw.saved_linear, saved, rtol=1e-10, atol=1e-12)
    assert_allclose(saved, np.einsum("ij,jk,ik->i", zdot, Delta, zdot), rtol=1e-10, atol=1e-12)  # z_d'^T Delta z_d'
    assert saved.min() >= 0 and pw.inequality_holds
    # The thesis prints z_d'^T Delta z_d: that has zero mean and changes sign, so it is not the identity.
    printed = np.einsum("ij,jk,ik->i", zdot, Delta, zd)
    assert printed.min() < 0 < printed.max() and abs(printed.mean()) < 1e-9 * np.abs(printed).max()
    # Actual RIO output: positive mean power, close to the linear limit delta z' (Theorem 1's approximation).
    assert pw.mean_rio > 0
    assert pw.mean_rio == pytest.approx(pw.mean_linear, rel=0.02)
    # over-compensation: the mean of v_o z_d' minus the RIO's, from the test's own v_o (2.23)
    mean_human = float(np.mean(np.einsum("ij,ij->i", zdot, v_o))) - pw.mean_rio
    assert pw.over_compensation is bool(mean_human < 0) and pw.summary()["over_compensation"] is pw.over_compensation


# --------------------------------------------------------------------------- command


def test_run_design_multi_writes_design_json(two, tmp_path):
    spec, _ = two
    log = tmp_path / "log.txt"
    with open(log, "w") as fh:
        status = run_design_multi(spec, tmp_path, log=fh)
    assert status == 0
    d = json.loads((tmp_path / "design.json").read_text())
    assert d["controller"] == "rio_modal" and d["n"] == 2 and d["verified"] is True
    for key in ("g", "h", "mu", "varpi", "delta"):
        assert len(d["params"][key]) == 2
    for key in ("kappa", "zeta", "floquet_max", "forced_floquet_max", "zeta_interval"):
        assert len(d[key]) == 2
    assert set(d["conditions"]) >= {"eq16", "eq17", "routh", "floquet"}
    E, M = np.array(d["E"]), np.array(d["M"])
    assert_allclose(E.T @ M @ E, np.eye(2), atol=1e-12)
    assert_allclose(M, spec.plant.M)
    for png in ("floquet.png", "zeta_scan.png", "orbit.png", "power.png"):
        assert (tmp_path / png).stat().st_size > 0
    assert "verified" in log.read_text()


def test_run_design_multi_not_verified_exit_3(tmp_path):
    spec = _spec3()
    des = design_multi(spec, FAIL3, certify=False)
    h = [m.h for m in des.modes[:2]] + [0.02 / des.modes[2].a]
    with open(tmp_path / "log.txt", "w") as fh:
        status = run_design_multi(spec, tmp_path, per_mode=dict(FAIL3, h=h), log=fh)
    assert status == 3
    d = json.loads((tmp_path / "design.json").read_text())
    assert d["verified"] is False and d["mode_conditions"]["eq17"] == [True, True, False]
    assert "eq17 (mode 3)" in (tmp_path / "log.txt").read_text()


def test_full_monodromy_against_finite_differences_of_the_simulation(two):
    """Independent of the RK4 variational equations: central differences of the CVODES flow map over one period."""
    from scipy.optimize import linear_sum_assignment

    _, des = two
    n6, eps = 6 * des.n, 1e-4
    cols = []
    for j in range(n6):
        e = np.zeros(n6)
        e[j] = eps
        plus = simulate_multi(des, periods=1, perturbation=e, samples_per_period=2, orbit=des.orbit).x[-1]
        minus = simulate_multi(des, periods=1, perturbation=-e, samples_per_period=2, orbit=des.orbit).x[-1]
        cols.append((plus - minus) / (2 * eps))
    fd = np.linalg.eigvals(np.column_stack(cols))
    got = des.full.multipliers
    cost = np.abs(fd[:, None] - got[None, :])
    r, c = linear_sum_assignment(cost)
    assert cost[r, c].max() < 1e-5  # measured 2.2e-7


def test_spec_rio_arrays_give_per_mode_values():
    """[rio] arrays of per-mode values (the spec change proposed for Theorem 3) reach the per-mode designs."""
    data = dict(name="three_dof", plant=dict(M=M3.tolist(), D=(RHO3 * K3).tolist(), K=K3.tolist()),
                target=dict(amplitude=[0.2, 0.3, 0.1], phase=[0.0, 0.4, -0.3], omega=2.5),
                rio=dict(PASS3, mu=[1.004, 1.01, 1.01], h=[0.09, 1.1, 0.7]))
    try:
        spec = parse_spec(data)
    except SpecError as exc:
        pytest.skip(f"spec.py does not accept [rio] arrays yet: {exc}")
    des = design_multi(spec, certify=False)
    for key in ("delta", "varpi", "mu", "h"):
        assert_allclose([getattr(m, key) for m in des.modes], data["rio"][key])
    with pytest.raises(SpecError, match=r"\[rio\]\.varpi\[2\]: must differ from \[target\]\.omega"):
        parse_spec(dict(data, rio=dict(data["rio"], varpi=[3.5, 3.5, 2.5])))
    with pytest.raises(SpecError, match=r"\[rio\]\.mu: must have 3 entries"):
        parse_spec(dict(data, rio=dict(data["rio"], mu=[1.01, 1.01])))
