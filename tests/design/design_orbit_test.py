"""Periodic solution x_d of the forced RIO (10): Newton shooting, kappa, zeta, forced multipliers.

Sources: SciPy ``solve_ivp`` (DOP853, rtol 1e-11) as the independent integrator
(tests/scipy_reference.py); Lemma 2 of the paper (small-h limit, linear solution
through ``b_mu``); the thesis, sec. 2.6 (threshold of orbit stability near
``h = 0.05``; m=1, d=10, k=1, z_d = sin 2t, varpi = 3, mu = 1.01); the paper's
physical-load design (Sec. III-C3: delta = 25, varpi = 10, mu = 1.001, h = 0.1,
printed g = 562) and (11a).
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import quad
from scipy.optimize import brentq

import scipy_reference as ref
from cpgdesign.design.analysis.orbit import (_rio_continuation, rio_gain, rio_linear_guess, rio_orbit, rio_system)

THESIS = dict(mu=1.01, varpi=3.0, a=1.0, omega=2.0)
PHYSICAL = dict(mu=1.001, varpi=10.0, a=np.pi / 8, omega=np.pi / 2)


@pytest.mark.parametrize("h", [0.03, 0.1, 0.5])
def test_rio_orbit_matches_scipy(h):
    orbit = rio_orbit(h, **THESIS)
    sol = ref.flow(rio_system().f, orbit.x0, orbit.period, orbit.params, t_eval=orbit.t)
    assert_allclose(sol.y.T, orbit.x, atol=1e-7)
    assert_allclose(sol.y[:, -1], orbit.x0, atol=1e-7)  # periodic for the independent integrator too
    # kappa by adaptive quadrature of psi'(x_d) = 1 - tanh^2 on SciPy's dense solution
    sol_d = ref.flow(rio_system().f, orbit.x0, orbit.period, orbit.params)
    kappa = quad(lambda t: 1 - np.tanh(sol_d.sol(t)[1]) ** 2, 0, orbit.period, limit=200, epsabs=1e-12)[0]
    assert_allclose(orbit.kappa, kappa / orbit.period, rtol=1e-8)
    assert orbit.zeta == pytest.approx(1 - THESIS["mu"] * orbit.kappa, abs=1e-15)


def test_forced_multipliers_match_scipy_monodromy():
    orbit = rio_orbit(0.03, **THESIS)
    system = rio_system()
    Phi = ref.monodromy(system.f, system.jacobian(), orbit.x0, orbit.period, orbit.params)
    assert_allclose(np.sort(np.abs(np.linalg.eigvals(Phi))), np.sort(np.abs(orbit.forced_multipliers)), rtol=1e-6)
    # Liouville for (10): trace A = 2 varpi (mu psi'(x_d) - 1), so det Phi = exp(-2 varpi zeta T)
    assert_allclose(np.linalg.det(orbit.monodromy), np.exp(-2 * THESIS["varpi"] * orbit.zeta * orbit.period),
                    rtol=1e-7)


def test_small_h_follows_lemma2_linear_solution():
    # Lemma 2: ||x_h|| <= gamma |h| and the linearization x = b_mu(s) h z; the cubic term of tanh
    # makes the relative error of the linear solution O(h^2).
    errs = []
    for h in (1e-2, 1e-3):
        orbit = rio_orbit(h, **THESIS)
        guess = rio_linear_guess(h, **THESIS)
        errs.append(np.max(np.abs(orbit.x0 - guess)) / np.max(np.abs(guess)))
    assert errs[1] < 1e-4
    assert errs[0] / errs[1] == pytest.approx(100, rel=0.1)


def test_small_h_slope_deviation_vanishes_faster_than_h():
    # Lemma 2: (psi'(x_h) - kappa(x_h)) / h -> 0 as h -> 0 (here like h, since x_h = O(h)).
    dev = []
    for h in (1e-2, 1e-3):
        orbit = rio_orbit(h, **THESIS)
        dev.append(np.max(np.abs(1 - np.tanh(orbit.x_d) ** 2 - orbit.kappa)) / h)
    assert dev[1] < dev[0] / 5


def test_unstable_orbit_is_found_below_threshold():
    orbit = rio_orbit(0.02, **THESIS)
    assert orbit.forced_floquet_max > 1  # unstable, yet Newton converged
    assert orbit.residual < 1e-10
    # independent: a small perturbation grows under SciPy's integrator over 20 periods,
    # roughly by |multiplier|^20 (a complex pair of equal moduli)
    x = orbit.x0 + np.array([0.0, 1e-6])
    for _ in range(20):
        x = ref.flow(rio_system().f, x, orbit.period, orbit.params).y[:, -1]
    growth = np.max(np.abs(x - orbit.x0)) / 1e-6
    assert growth > 2
    assert growth == pytest.approx(orbit.forced_floquet_max**20, rel=0.3)


def test_thesis_orbit_stability_threshold_near_005():
    """Thesis sec. 2.6: x_d is stable for |h| above a threshold near 0.05, unstable below."""
    fmax = lambda h: rio_orbit(h, **THESIS).forced_floquet_max - 1
    assert fmax(0.03) > 0 and fmax(0.1) < 0
    h_bar = brentq(fmax, 0.03, 0.1, xtol=1e-5)
    assert 0.04 < h_bar < 0.07
    # sign of h is absorbed into the phase of z (Lemma 2 proof): same threshold for -h
    assert rio_orbit(-h_bar * 0.9, **THESIS).forced_floquet_max > 1
    assert rio_orbit(-h_bar * 1.1, **THESIS).forced_floquet_max < 1


def test_thesis_zeta_nearly_zero_at_h01():
    # Fig 2.4 bottom: zeta(0.1) nearly 0, i.e. well inside the thesis's |zeta| < epsilon = 0.06
    orbit = rio_orbit(0.1, **THESIS)
    assert abs(orbit.zeta) < 0.06
    assert abs(orbit.zeta) < abs(rio_orbit(0.3, **THESIS).zeta)


def test_continuation_reaches_the_direct_solution():
    orbit = rio_orbit(0.8, **THESIS)
    w = _rio_continuation(orbit.params, orbit.steps, 4)
    assert_allclose(w, orbit.x0, atol=1e-10)


def test_physical_load_gain_from_11a_vs_printed_562():
    """Paper Sec. III-C3 prints g = 562; (11a) with the computed kappa gives about 610.

    Independent value: the kappa = 1/mu shortcut of the paper's Fig. 2 formula,
    g = delta mu (varpi^2 - omega^2) / (4 h varpi).  The computed kappa is within 1e-3
    of 1/mu here, so (11a) cannot give 562: the printed value is about 8 % below
    what (11a) yields (the paper does not say how it was obtained).
    """
    orbit = rio_orbit(0.1, **PHYSICAL)
    g = orbit.gain(25.0)
    assert g == pytest.approx(rio_gain(25.0, 0.1, 10.0, np.pi / 2, orbit.kappa))
    shortcut = 25.0 * 1.001 * (10.0**2 - (np.pi / 2) ** 2) / (4 * 0.1 * 10.0)
    assert g == pytest.approx(shortcut, rel=1e-3)
    assert 0.07 < (g - 562) / 562 < 0.10


def test_virtual_load_gain_from_11a_vs_printed_225():
    """Paper Sec. III-C2 prints g = 225 (delta = 10, h = 0.1, mu = 1.001, varpi = 10, z_d of (22)).

    (11a) with the computed kappa gives about 249, 10-11 % more.  Observation, not used
    anywhere: both printed gains equal delta (varpi - 1) / (4 h) (562.5 and 225), i.e.
    (11a) with omega_d^2 replaced by varpi.
    """
    orbit = rio_orbit(0.1, mu=1.001, varpi=10.0, a=np.pi / 3, omega=2 * np.pi / 9)
    g = orbit.gain(10.0)
    shortcut = 10.0 * 1.001 * (10.0**2 - (2 * np.pi / 9) ** 2) / (4 * 0.1 * 10.0)
    assert g == pytest.approx(shortcut, rel=1e-3)
    assert 0.09 < (g - 225) / 225 < 0.12


def test_damping_compensation_follows_eq12_for_small_h():
    # Theorem 1: u ~ K(s) z with K of (12); with g from (11a),
    # K(j w) / (j w delta) = (varpi^2 - w^2) / (varpi^2 - w^2 + 2 j varpi zeta w).
    # For small h the average slope is exact to O(h^2), so the first harmonic of u_d follows.
    orbit = rio_orbit(0.01, **THESIS)
    v2 = THESIS["varpi"] ** 2 - THESIS["omega"] ** 2
    K = v2 / (v2 + 2j * THESIS["varpi"] * orbit.zeta * THESIS["omega"])
    ratio, phase = orbit.damping_compensation(10.0)
    assert ratio == pytest.approx(abs(K), abs=1e-3)
    assert phase == pytest.approx(np.angle(K), abs=1e-3)
    assert_allclose(orbit.u_d(2.0), 4.0 * np.tanh(orbit.x_d))


def test_bad_arguments():
    with pytest.raises(ValueError, match="h must be nonzero"):
        rio_orbit(0.0, **THESIS)
    with pytest.raises(ValueError, match="omega"):
        rio_orbit(0.1, mu=1.01, varpi=3.0, a=1.0, omega=0.0)


def test_rk4_step_is_fourth_order_on_the_exponential():
    """The one RK4 step (design/analysis/integrate.py) on x' = x: one step of exp(dt) has error
    dt^5/120 + O(dt^6) (Taylor series of exp beyond the fourth-order term)."""
    import math

    from cpgdesign.design.analysis.integrate import rk4_step

    for dt in (0.1, 0.05):
        x1 = rk4_step(lambda t, x: x, 0.0, 1.0, dt)
        assert abs((math.exp(dt) - x1) / (dt**5 / 120) - 1) < 0.1


def test_codegen_and_orbit_share_the_rk4_step():
    """The generated controller's sample step and the orbit shooting use the same RK4 expression:
    on x' = -2 x + z both give the same number (bit for bit) for one step."""
    import casadi as ca

    from cpgdesign.codegen.discrete import rk4_step_function as sample_step
    from cpgdesign.design.analysis.orbit import rk4_step_function as orbit_step

    x, z, t, p = ca.SX.sym("x"), ca.SX.sym("z"), ca.SX.sym("t"), ca.SX.sym("p")
    f = ca.Function("f", [x, z], [-2 * x + z])
    h = ca.Function("h", [x, z], [x])
    a = float(sample_step(f, h, 0.01, 1)(0.3, 0.7)[0])
    g = ca.Function("g", [t, x, p], [-2 * x + p])
    b = float(orbit_step(g)(0.0, 0.3, 0.01, 0.7))
    assert a == b


def test_time_response_is_the_one_result_type():
    """AHO runs, the n-DOF RIO loop and the co-simulated loop share TimeResponse: window masks
    (ends within WINDOW_TOL) and tables; checked on a hand-made response."""
    import numpy as np

    from cpgdesign.design.analysis.response import WINDOW_TOL, TimeResponse
    from cpgdesign.design.aho.simulate import SimResult
    from cpgdesign.design.rio.modal.orbit import Simulation
    from cpgdesign.verification.cosim import LoopResult

    for cls in (SimResult, Simulation, LoopResult):
        assert issubclass(cls, TimeResponse)
    t = np.arange(5) * 0.1
    res = LoopResult(t=t, z=t[:, None], zdot=np.ones((5, 1)), u=2 * t[:, None], v=np.zeros((5, 1)),
                     status=np.zeros(5, dtype=int))
    assert res.window(0.1, 0.3).tolist() == [False, True, True, True, False]
    assert res.window(0.1, 0.3, closed=False).tolist() == [False, True, True, False, False]
    assert res.window(0.1 + WINDOW_TOL / 2, 0.3).sum() == 3
    cols, data = res.table(["z", "u"])
    assert cols == ["t", "z", "u"] and np.array_equal(data[:, 2], 2 * t)
    assert res.series("u_c") is res.u_c
