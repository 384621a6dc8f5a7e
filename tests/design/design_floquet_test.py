"""Closed-loop Floquet multipliers of (14)-(15) along (z_d, p_d), and the batched h sweep.

Sources: eq. (15) of the paper, typed here as the independent check of the
CasADi-derived Jacobian; SciPy ``solve_ivp`` monodromies (tests/scipy_reference.py);
the thesis, sec. 2.6 / Fig 2.4 (m=1, d=10, k=1, z_d = sin 2t, alpha = beta = 0,
delta = 10, varpi = 3, mu = 1.01: tau(h) < 1 over a wide range of h, the design
with h = 0.1 stable); condition (17) of Theorem 2 (violated for delta = 25 there:
r = 0.4 < (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2) = 0.625); the paper's
physical-load design (Sec. III-C3), for which (17) holds with the bundled example's human.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

import scipy_reference as ref
from cpgdesign.design.analysis.floquet import (closed_loop_floquet, closed_loop_jacobian_function, closed_loop_rhs_function,
                                      floquet_multipliers)
from cpgdesign.design.analysis.orbit import rio_orbit
from cpgdesign.design.rio.sweep import SWEEP_COLUMNS, rio_sweep, sweep_from_spec

THESIS = dict(mu=1.01, varpi=3.0, a=1.0, omega=2.0)
THESIS_LOOP = dict(m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0)
PHYSICAL = dict(mu=1.001, varpi=10.0, a=np.pi / 8, omega=np.pi / 2)
PHYSICAL_LOOP = dict(m=1.18, d=25.8, k=0.0, alpha=0.0, beta=-1.0)


def _eq15(dpsi, h, mu, varpi, m, d, k, alpha, beta, g):
    kb, da = (k - beta) / m, (d - alpha) / m
    return np.array([
        [0, 1, 0, 0, 0, 0],
        [-kb, -da, 0, 0, g / m * dpsi, -g / m * dpsi],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 1],
        [2 * varpi * h, 0, -varpi**2, 0, -2 * varpi, -2 * varpi * mu * dpsi],
        [-2 * varpi * h, 0, 0, -varpi**2, -2 * varpi * mu * dpsi, -2 * varpi],
    ])


def test_closed_loop_jacobian_is_eq15():
    rng = np.random.default_rng(3)
    for _ in range(5):
        h, mu, varpi, a, omega, m, d, k, alpha, beta, g = rng.uniform(0.2, 3.0, 11)
        t, p, x = rng.uniform(-2, 2, 3)
        A = np.asarray(closed_loop_jacobian_function()(t, [p, x], [h, mu, varpi, a, omega, m, d, k, alpha, beta, g]))
        assert_allclose(A, _eq15(1 - np.tanh(x) ** 2, h, mu, varpi, m, d, k, alpha, beta, g), rtol=1e-13, atol=1e-13)


def test_averaged_matrix_is_eq15_with_kappa():
    orbit = rio_orbit(0.1, **THESIS)
    fl = closed_loop_floquet(orbit, **THESIS_LOOP, delta=10.0)
    g = orbit.gain(10.0)
    assert_allclose(fl.averaged_matrix, _eq15(orbit.kappa, 0.1, 1.01, 3.0, **THESIS_LOOP, g=g), rtol=1e-12, atol=1e-12)


def test_closed_loop_multipliers_match_scipy():
    orbit = rio_orbit(0.1, **THESIS)
    g = orbit.gain(10.0)
    fl = closed_loop_floquet(orbit, **THESIS_LOOP, g=g)
    q = [0.1, 1.01, 3.0, 1.0, 2.0, 1.0, 10.0, 1.0, 0.0, 0.0, g]
    Phi = ref.monodromy(closed_loop_rhs_function(), closed_loop_jacobian_function(), orbit.x0, orbit.period, q)
    tau_ref = np.max(np.abs(np.linalg.eigvals(Phi)))
    assert abs(fl.floquet_max - tau_ref) < 1e-6


def test_thesis_design_is_stable_at_h01():
    orbit = rio_orbit(0.1, **THESIS)
    fl = closed_loop_floquet(orbit, **THESIS_LOOP, delta=10.0)
    assert fl.floquet_max < 1 and fl.stable
    assert fl.averaged_hurwitz and not fl.disagreement
    # the closed loop contracts volume like exp(-(d_alpha + 4 varpi) T) = e^{-22 pi}: det Phi is
    # below double-precision resolution, so the Liouville check reports "not checkable"
    assert fl.liouville_ok() is None


def test_forced_multipliers_two_routes_agree():
    orbit = rio_orbit(0.1, **THESIS)
    fl = floquet_multipliers(orbit)  # variational equations
    assert_allclose(np.abs(fl.multipliers), np.abs(orbit.forced_multipliers), rtol=1e-10)  # AD of the RK4 map
    assert fl.liouville_ok(1e-6)
    # the Liouville defect measures the RK4 error: fourth order, so doubling the steps divides it by ~16
    finer = floquet_multipliers(rio_orbit(0.1, **THESIS, steps=2 * orbit.steps))
    assert finer.liouville_defect < fl.liouville_defect / 8


def test_thesis_tau_below_one_over_wide_range_of_h():
    h = np.linspace(0.01, 1.0, 34)
    s = rio_sweep(h, **THESIS, **THESIS_LOOP, delta=10.0, progress=False)
    assert not s.failures
    assert np.all(s.floquet_max < 1)
    # unstable x_d below the threshold, stable above: yet the closed loop is stable throughout
    assert s.forced_floquet_max[0] > 1 and s.forced_floquet_max[-1] < 1
    # the batched route agrees with the one-point route
    for i in (0, 12, 33):
        orbit = rio_orbit(h[i], **THESIS)
        fl = closed_loop_floquet(orbit, **THESIS_LOOP, delta=10.0)
        assert s.floquet_max[i] == pytest.approx(fl.floquet_max, abs=1e-10)
        assert s.zeta[i] == pytest.approx(orbit.zeta, abs=1e-12)
        assert s.g[i] == pytest.approx(orbit.gain(10.0), rel=1e-12)
        assert s.forced_floquet_max[i] == pytest.approx(orbit.forced_floquet_max, abs=1e-10)


def test_sweep_chunks_and_compiled_route_agree():
    h = np.linspace(0.05, 0.6, 6)
    kw = dict(**PHYSICAL, **PHYSICAL_LOOP, delta=25.0, progress=False)
    whole = rio_sweep(h, **kw)
    parts = rio_sweep(h, chunk=4, **kw)
    compiled = rio_sweep(h, compile=True, **kw)
    forked = rio_sweep(h, chunk=3, processes=2, **kw)
    for c in SWEEP_COLUMNS:
        assert_allclose(getattr(parts, c), getattr(whole, c), rtol=1e-12)
        assert_allclose(getattr(forked, c), getattr(whole, c), rtol=1e-12)
        assert_allclose(getattr(compiled, c), getattr(whole, c), rtol=1e-9)


def test_sweep_retries_points_whose_batched_newton_failed(monkeypatch):
    import cpgdesign.design.rio.sweep as rs

    h = np.linspace(0.05, 0.6, 4)
    kw = dict(**THESIS, **THESIS_LOOP, delta=10.0, progress=False)
    good = rio_sweep(h, **kw)
    real = rs._run_batch

    def spoiled(*args):
        out = list(real(*args))
        out[1] = out[1].copy()
        out[1][2] = np.nan  # pretend the unrolled Newton diverged at the third point
        out[0] = out[0].copy()
        out[0][2] = 1e3
        return tuple(out)

    monkeypatch.setattr(rs, "_run_batch", spoiled)
    retried = rio_sweep(h, **kw)
    assert not retried.failures
    for c in SWEEP_COLUMNS:
        assert_allclose(getattr(retried, c), getattr(good, c), rtol=1e-9)


def test_violating_condition_17_is_unstable():
    orbit = rio_orbit(0.1, **THESIS)
    fl = closed_loop_floquet(orbit, **THESIS_LOOP, delta=25.0)
    assert not fl.averaged_hurwitz
    assert not fl.stable


def test_physical_load_design_is_stable():
    orbit = rio_orbit(0.1, **PHYSICAL)
    fl = closed_loop_floquet(orbit, **PHYSICAL_LOOP, delta=25.0)
    assert fl.stable and fl.averaged_hurwitz


def test_sweep_from_spec_uses_the_spec():
    from pathlib import Path

    from cpgdesign.design.spec.parse import load_spec

    spec = load_spec(Path(__file__).parents[2] / "design" / "spec" / "examples" / "thesis_sec26.toml")
    s = sweep_from_spec(spec, [0.1], progress=False)
    fl = closed_loop_floquet(rio_orbit(0.1, **THESIS), **THESIS_LOOP, delta=10.0)
    assert s.floquet_max[0] == pytest.approx(fl.floquet_max, abs=1e-10)


def test_exactly_one_of_g_and_delta():
    orbit = rio_orbit(0.1, **THESIS)
    with pytest.raises(ValueError, match="exactly one"):
        closed_loop_floquet(orbit, **THESIS_LOOP)
