"""``study thesis_arm2dof``: the thesis's two-link arm (4.5)-(4.8) with two RIO units (sec. 6.5).

Sources of the asserted numbers:

* an independent Lagrangian derivation in sympy (this file): the centres of mass at ``l_1`` and
  ``2 l_1 + l_2`` along the links, the tip at ``2 l_1 + 2 l_2``, kinetic energy of two uniform
  links, Lagrange's equations with the tip force ``-mu v_tip`` mapped through the tip Jacobian;
  the CasADi model's accelerations must equal them, its energy must stay constant with ``mu = 0``
  and no input (CVODES run), and its power balance must be ``dE/dt = -mu |v_tip|^2``;
* central finite differences of the sympy dynamics for the linearization at rest;
* simulations of the closed loop by SciPy's ``solve_ivp`` (DOP853, not the study's CVODES shooting)
  for the Floquet verdicts: for the unstable loop of the person alone at mu = 10 the monodromy by
  finite differences of SciPy's flow (its spectral radius = ``floquet_max``) and the growth of a
  perturbation; for the stable per-joint design at mu = 30 the decay rate per period over 4 periods (along the leading eigenvector).

The CLI runs once per module with the hidden ``--quick`` (reduced grids, ~20 s).
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from scipy.integrate import solve_ivp

from cpgdesign.cli.main import main
from cpgdesign.design.studies.arm2dof_model import (arm_function, arm_matrices, energy, inverse_kinematics,
                                             tip_position)
from cpgdesign.design.studies.arm2dof_design import classify, forced_unit_orbits, load_setup, loop_orbit, per_joint_units

PAR = [0.3, 0.3, 1.458, 1.458, 0.04374, 0.04374, 30.0]


def _lagrangian():
    """Mass matrix, velocity terms and tip velocity of the two-link arm, from scratch in sympy."""
    t1, t2, w1, w2 = sp.symbols("t1 t2 w1 w2")
    l1, l2, m1, m2, J1, J2, mu = sp.symbols("l1 l2 m1 m2 J1 J2 mu", positive=True)
    q, w = sp.Matrix([t1, t2]), sp.Matrix([w1, w2])
    c1 = sp.Matrix([l1 * sp.cos(t1), l1 * sp.sin(t1)])
    c2 = sp.Matrix([2 * l1 * sp.cos(t1) + l2 * sp.cos(t2), 2 * l1 * sp.sin(t1) + l2 * sp.sin(t2)])
    tip = sp.Matrix([2 * l1 * sp.cos(t1) + 2 * l2 * sp.cos(t2), 2 * l1 * sp.sin(t1) + 2 * l2 * sp.sin(t2)])
    v1, v2 = c1.jacobian(q) * w, c2.jacobian(q) * w
    T = (m1 * v1.dot(v1) + m2 * v2.dot(v2) + J1 * w1**2 + J2 * w2**2) / 2
    M = sp.hessian(T, w)
    # Lagrange: d/dt dT/dw - dT/dq = Q; d/dt dT/dw = M qdd + (d(M w)/dq) w
    h = (M * w).jacobian(q) * w - sp.Matrix([sp.diff(T, t1), sp.diff(T, t2)])
    Jtip = tip.jacobian(q)
    vtip = Jtip * w
    Q = Jtip.T * (-mu * vtip)
    syms = (t1, t2, w1, w2, l1, l2, m1, m2, J1, J2, mu)
    return syms, sp.simplify(M), h, Q, T, vtip


@pytest.fixture(scope="module")
def lag():
    syms, M, h, Q, T, vtip = _lagrangian()
    f = sp.lambdify(syms, list(M.LUsolve(Q - h)), "numpy")
    return {"acc": lambda x, p: np.array(f(*x, *p), dtype=float).ravel(),
            "T": sp.lambdify(syms, T, "numpy"), "vtip": sp.lambdify(syms, list(vtip), "numpy")}


def _casadi_xdot(x, p, tau=(0.0, 0.0)):
    return np.array(arm_function()(x, tau, p)).ravel()


def test_accelerations_match_the_lagrangian(lag):
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = np.r_[rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)]
        p = list(rng.uniform(0.1, 0.5, 2)) + list(rng.uniform(0.5, 2.0, 2)) + list(rng.uniform(0.01, 0.1, 2)) + \
            [rng.uniform(0, 50)]
        np.testing.assert_allclose(_casadi_xdot(x, p)[2:], lag["acc"](x, p), rtol=1e-9, atol=1e-9)


def test_energy_is_conserved_without_damping_and_input(lag):
    p = PAR[:6] + [0.0]
    x0 = np.array([0.2, 1.3, 1.5, -2.0])
    xs = ca.SX.sym("x", 4)
    F = ca.integrator("F", "cvodes", {"x": xs, "ode": arm_function()(xs, [0, 0], p)}, 0.0,
                      list(np.linspace(0.5, 5.0, 10)), {"abstol": 1e-12, "reltol": 1e-12})
    X = np.array(F(x0=x0)["xf"]).T
    E0 = lag["T"](*x0, *p)
    E = np.array([lag["T"](*x, *p) for x in X])
    assert np.ptp(np.r_[X[:, 0]]) > 1.0  # the arm did move
    np.testing.assert_allclose(E, E0, rtol=1e-8)
    # and the model's own energy function agrees with the sympy one
    assert float(energy(x0, p)) == pytest.approx(E0, rel=1e-12)


def test_power_balance_is_the_tip_damping(lag):
    rng = np.random.default_rng(5)
    for _ in range(10):
        x = np.r_[rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2)]
        xd = _casadi_xdot(x, PAR)
        eps = 1e-6  # dE/dt along the flow by a central difference of the sympy energy
        dE = (lag["T"](*(x + eps * xd), *PAR) - lag["T"](*(x - eps * xd), *PAR)) / (2 * eps)
        v = np.array(lag["vtip"](*x, *PAR), dtype=float)
        assert dE == pytest.approx(-PAR[6] * v @ v, rel=1e-6, abs=1e-9)


def test_linearization_at_rest_matches_finite_differences(lag):
    th = np.array([0.0, np.pi / 2])
    x0 = np.r_[th, 0.0, 0.0]
    xs = ca.SX.sym("x", 4)
    A = np.array(ca.Function("A", [xs], [ca.jacobian(arm_function()(xs, [0, 0], PAR), xs)])(x0))
    eps = 1e-6
    fd = np.zeros((4, 4))
    for j in range(4):
        e = np.zeros(4)
        e[j] = eps
        fp = np.r_[(x0 + e)[2:], lag["acc"](x0 + e, PAR)]
        fm = np.r_[(x0 - e)[2:], lag["acc"](x0 - e, PAR)]
        fd[:, j] = (fp - fm) / (2 * eps)
    np.testing.assert_allclose(A, fd, atol=1e-6)
    J, _, _, D = (np.array(ca.DM(m)) for m in arm_matrices(th, PAR))
    np.testing.assert_allclose(A[2:, 2:], -np.linalg.solve(J, D), rtol=1e-9)


def test_inverse_kinematics_reaches_the_point():
    for x, y in [(0.6, 0.6), (0.5, 0.7), (0.7, 0.5), (0.0, 0.9)]:
        th = inverse_kinematics(x, y, PAR)
        np.testing.assert_allclose(np.array(tip_position(th, PAR)).ravel(), [x, y], atol=1e-12)


def test_target_derivatives_match_finite_differences():
    s = load_setup()
    for t in (0.3, 4.1, 7.7):
        th, dth, ddth = (np.array(a).ravel() for a in s.target(t))
        h = 1e-5
        thp, thm = (np.array(s.target(t + d)[0]).ravel() for d in (h, -h))
        np.testing.assert_allclose(dth, (thp - thm) / (2 * h), atol=1e-8)
        np.testing.assert_allclose(ddth, (thp - 2 * th + thm) / h**2, atol=1e-4)
        tip = s.tip(th)[0]
        assert np.hypot(*(tip - s.centre)) == pytest.approx(s.radius, abs=1e-12)


def test_bad_mu_names_the_option():
    from cpgdesign.design.errors import SpecError

    with pytest.raises(SpecError, match="--mu"):
        load_setup(mu=25)


def test_classify_kinds():
    assert classify([0.5 + 0j, -1.2 + 0j], 10.0)["kind"] == "real_negative"
    v = classify([1.5 + 0j, 0.2 + 0j], 10.0)
    assert v["kind"] == "real_positive" and v["frequency_hz"] == 0.0
    c = classify([0.9 * np.exp(0.5j), 0.9 * np.exp(-0.5j), 0.1], 10.0)
    assert c["kind"] == "complex_pair" and c["frequency_hz"] == pytest.approx(0.5 / (2 * np.pi * 10))
    assert classify([-1.2 + 0j], 10.0)["frequency_hz"] == pytest.approx(0.05)  # period doubling: 1 / (2T)


def _flow(res, x0, periods, rtol=1e-10, method="DOP853"):
    f, p, T = res.ode, res.params, res.orbit.period
    sol = solve_ivp(lambda t, x: np.array(f(t, x, p)).ravel(), (0, periods * T), x0, method=method, rtol=rtol,
                    atol=1e-12, t_eval=np.arange(periods + 1) * T)
    return sol.y.T


def test_floquet_verdict_of_an_unstable_loop_matches_a_long_simulation():
    """The person alone at mu = 10 (D - K_alpha indefinite): SciPy's monodromy and growth vs the study's."""
    s = load_setup(mu=10)
    pj = per_joint_units(s)
    res = loop_orbit(s, pj, (False, False), steps=100, unit_orbits=forced_unit_orbits(s, pj, 200))
    assert res.floquet_max > 1 and res.verdict["kind"] == "complex_pair"
    x0 = res.orbit.x[0]
    # the units are off (g = 0): the arm's 4 states form a closed block; its monodromy by finite
    # differences of SciPy's flow over one period
    h = 1e-6
    Phi = np.column_stack([(_flow(res, x0 + h * e, 1)[-1, :4] - _flow(res, x0 - h * e, 1)[-1, :4]) / (2 * h)
                           for e in np.eye(12)[:4]])
    assert np.abs(np.linalg.eigvals(Phi)).max() == pytest.approx(res.floquet_max, rel=1e-4)
    # the long run: a 1e-8 perturbation grows by orders of magnitude in 4 periods
    ref = _flow(res, x0, 4)
    d = 1e-8 * np.r_[1.0, -1.0, 0.5, 0.5, np.zeros(8)]
    dev = np.linalg.norm(_flow(res, x0 + d, 4) - ref, axis=1)
    assert dev[4] / dev[0] > 100


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("arm") / "arm2dof"
    assert main(["study", "thesis_arm2dof", "--quick", "--out", str(out)]) == 0
    return out


def test_cli_writes_the_contract_keys_and_figures(quick):
    rec = json.loads((quick / "arm2dof.json").read_text())
    for k in ("per_joint", "coupled"):
        assert isinstance(rec[k]["floquet_max"], float) and isinstance(rec[k]["verified"], bool)
    assert set(rec["per_joint"]["one_unit_alone"]) == {"joint1_alone", "joint2_alone"}
    # at mu = 30 the per-joint design is stable on the nonlinear orbit and passes every check
    # (orbit, tolerance, the CVODES long run, the co-simulated C)
    assert rec["per_joint"]["verified"] and rec["coupled"]["verified"]
    assert rec["per_joint"]["long_run"]["agree"]
    for name in ("arm2dof_multipliers.png", "arm2dof_tip.png", "arm2dof_cosim.png"):
        assert (quick / name).stat().st_size > 10000


def test_cosim_of_the_generated_c_decays_at_the_floquet_rate(quick):
    """The generated C in closed loop with the arm (RK4, 5-ms samples): a kick decays per period
    like the study's multiplier of the continuous loop (CVODES), and the person alone decays at
    its own much smaller rate."""
    rec = json.loads((quick / "arm2dof.json").read_text())
    c, c0 = rec["per_joint"]["cosim"], rec["per_joint"]["cosim_person_alone"]
    assert c["nonzero_status_samples"] == 0 and not c["ran_away"]
    assert c["rate_per_period"] == pytest.approx(rec["per_joint"]["floquet_max"], rel=0.3)
    assert c0["rate_per_period"] < 0.1 < c["rate_per_period"]
    # the units take over most of the damping compensation in the C as on the orbit
    assert c["effort_reduction"] == pytest.approx(rec["per_joint"]["effort_reduction"], abs=0.05)


def test_per_joint_floquet_verdict_matches_a_long_simulation():
    """The per-joint design at mu = 30 recomputed here and simulated by SciPy for 4 periods.

    The kick is the real part of the leading eigenvector of the study's monodromy (a complex pair
    turning 0.075 rad per period): its measured decay per period must be the multiplier's modulus.
    """
    s = load_setup()
    pj = per_joint_units(s)
    res = loop_orbit(s, pj, steps=100, unit_orbits=forced_unit_orbits(s, pj, 400))
    w, V = np.linalg.eig(res.orbit.monodromy)
    v = np.real(V[:, np.argmax(np.abs(w))])
    x0 = res.orbit.x[0]
    ref = _flow(res, x0, 4, rtol=1e-9)
    dev = np.linalg.norm(_flow(res, x0 + 1e-5 * v / np.linalg.norm(v), 4, rtol=1e-9) - ref, axis=1)
    rate = (dev[4] / dev[1]) ** (1 / 3)
    assert rate == pytest.approx(res.floquet_max, rel=0.05)
    assert res.floquet_max < 1


def test_orbit_tracks_the_target(quick):
    rec = json.loads((quick / "arm2dof.json").read_text())
    # the orbit tracks the target circle (perfect feedforward with the units' u_d)
    assert rec["per_joint"]["tracking_rms_m"] < 1e-6


def test_thesis_pattern_point_both_units_unstable_each_alone_stable():
    """The pattern scan's point (varpi = 10, delta_fraction = 0.6): SciPy runs of the loop.

    Unit 2 alone (the unit the 1-DOF procedure rejects): a 1e-4 kick off its orbit shrinks over
    two periods, as its multipliers (< 1) say.  Both units: started on the target (the units on their forced orbits), the arm is
    more than 0.1 rad off the target within one period (floquet_max ~ 1e12).
    """
    s = load_setup()
    J, D = s.centre_linearization()
    us = per_joint_units(s, delta=[0.6 * D[0, 0], 0.6 * D[1, 1]], varpi=[10.0, 10.0])
    uo = forced_unit_orbits(s, us, 400)
    for on in ((False, True),):
        res = loop_orbit(s, us, on, steps=50, unit_orbits=uo)
        assert res.floquet_max < 1
        x0 = res.orbit.x[0]
        d = 1e-4 * np.r_[1.0, -1.0, 0.0, 0.0, np.zeros(8)]
        runs = [_flow(res, x, 2, rtol=1e-8, method="LSODA")[:, :4] for x in (x0 + d, x0)]
        dev = np.linalg.norm(runs[0] - runs[1], axis=1)
        assert dev[2] < 0.5 * dev[0]
    from cpgdesign.design.studies.arm2dof_design import _on_target, _u_d
    from cpgdesign.design.studies.arm2dof_model import closed_loop_arm_function

    ode, _ = closed_loop_arm_function(s.par, s.K_alpha, s.K_beta, s.target, _u_d(uo, us, s.omega), us.S, us.T,
                                      s.theta_c)
    p = us.params()
    x0 = _on_target(s, uo, 0.0)
    sol = solve_ivp(lambda t, x: np.array(ode(t, x, p)).ravel(), (0, s.period), x0, method="LSODA", rtol=1e-8,
                    atol=1e-10, dense_output=True)
    ts = np.linspace(0, sol.t[-1], 200)
    thd = np.array(s.target.map(ts.size)(ts)[0]).T
    err = np.abs(sol.sol(ts)[:2].T - thd).max()
    assert err > 0.1
