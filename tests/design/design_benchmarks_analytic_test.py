"""Numerical trust: orbits and Floquet multipliers on systems with known answers (issue 3, item 7).

Sources of the asserted numbers:
- Hopf normal form with shear, ``z' = (mu + i omega) z - (1 - i b)|z|^2 z``: in polar
  form ``r' = mu r - r^3``, ``theta' = omega + b r^2``, so the cycle ``r = sqrt(mu)`` has
  period ``2 pi / (omega + b mu)`` and multipliers ``{1, exp(-2 mu T)}`` (radial
  linearization ``-2 mu``).
- Van der Pol ``x'' - (1 - x^2) x' + x = 0``: period 6.6632868593 and nontrivial
  multiplier 8.597e-4 (the issue's benchmark values).
- Markus-Yamabe periodic system (period pi): ``x(t) = e^{t/2} (-cos t, sin t)`` solves it,
  ``trace A = -1/2``; hence multipliers ``-exp(pi/2)`` and ``-exp(-pi)`` although the
  frozen-time matrices have eigenvalues ``(-1 +- i sqrt 7)/4`` for every ``t`` and the
  averaged matrix ``[[-1/4, 1], [-1, -1/4]]`` is Hurwitz.
"""

import casadi as ca
import numpy as np
import pytest
from numpy.testing import assert_allclose

from cpgdesign.design.errors import NumericalError
from cpgdesign.design.analysis.floquet import floquet_multipliers, linear_floquet
from cpgdesign.design.analysis.orbit import limit_cycle, ode_system, periodic_orbit

VDP_PERIOD = 6.6632868593
VDP_MULTIPLIER = 8.597e-4


def _hopf(mu, omega, b):
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 0)
    r2 = x[0] ** 2 + x[1] ** 2
    xdot = ca.vertcat(mu * x[0] - omega * x[1] - r2 * (x[0] + b * x[1]),
                      omega * x[0] + mu * x[1] - r2 * (x[1] - b * x[0]))
    return ode_system(ca.Function("hopf", [t, x, p], [xdot]))


def _vdp():
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    return ode_system(ca.Function("vdp", [t, x, p], [ca.vertcat(x[1], p[0] * (1 - x[0] ** 2) * x[1] - x[0])]))


def _markus_yamabe():
    t, p = ca.SX.sym("t"), ca.SX.sym("p", 0)
    c, s = ca.cos(t), ca.sin(t)
    A = ca.vertcat(ca.horzcat(-1 + 1.5 * c**2, 1 - 1.5 * c * s), ca.horzcat(-1 - 1.5 * s * c, -1 + 1.5 * s**2))
    return ca.Function("markus_yamabe", [t, p], [A])


@pytest.mark.parametrize("mu,omega,b", [(0.5, 1.0, 0.8), (0.2, 2.0, -1.5)])
def test_hopf_shear_period_and_multipliers(mu, omega, b):
    system = _hopf(mu, omega, b)
    assert system.autonomous
    T_exact = 2 * np.pi / (omega + b * mu)
    orbit = limit_cycle(system, [1.3 * np.sqrt(mu), 0.1], 1.1 * T_exact, steps=400)
    assert_allclose(orbit.period, T_exact, rtol=1e-8)
    assert_allclose(np.hypot(orbit.x[:, 0], orbit.x[:, 1]), np.sqrt(mu), rtol=1e-7)
    fl = floquet_multipliers(orbit)
    assert fl.trivial_defect < 1e-7
    assert_allclose(fl.floquet_max, np.exp(-2 * mu * T_exact), rtol=1e-6)
    assert fl.stable
    assert fl.liouville_ok(1e-6)
    # the monodromy Newton used (AD of the RK4 map) gives the same multipliers
    assert_allclose(np.sort(np.abs(np.linalg.eigvals(orbit.monodromy))),
                    np.sort(np.abs(fl.multipliers)), rtol=1e-9, atol=1e-12)


def test_van_der_pol_period_and_multiplier():
    orbit = limit_cycle(_vdp(), [2.0, 0.0], 6.5, [1.0], steps=512)
    assert_allclose(orbit.period, VDP_PERIOD, rtol=1e-7)
    fl = floquet_multipliers(orbit)
    assert fl.trivial_defect < 1e-6
    assert_allclose(fl.floquet_max, VDP_MULTIPLIER, rtol=1e-3)
    assert fl.liouville_ok(1e-6)


def test_van_der_pol_multiple_shooting_agrees():
    single = limit_cycle(_vdp(), [2.0, 0.0], 6.5, [1.0], steps=512)
    multi = limit_cycle(_vdp(), [2.0, 0.0], 6.5, [1.0], steps=512, segments=4)
    assert_allclose(multi.period, single.period, rtol=1e-10)
    assert_allclose(multi.x, single.x, atol=1e-8)


def test_markus_yamabe_multipliers_and_disagreement_flag():
    A = _markus_yamabe()
    # independent: the frozen-time matrices are stable at every t on a grid
    frozen = np.array([np.linalg.eigvals(np.asarray(A(t, []))) for t in np.linspace(0, np.pi, 50)])
    assert np.all(frozen.real < 0)
    fl = linear_floquet(A, np.pi, steps=256)
    assert_allclose(np.sort(fl.multipliers.real), [-np.exp(np.pi / 2), -np.exp(-np.pi)], rtol=1e-7)
    assert_allclose(fl.multipliers.imag, 0, atol=1e-9)
    assert_allclose(fl.averaged_matrix, [[-0.25, 1.0], [-1.0, -0.25]], atol=1e-12)
    assert fl.averaged_hurwitz and not fl.stable
    assert fl.disagreement
    assert fl.liouville_ok(1e-8)  # det Phi = exp(-pi/2)


def test_supplied_averaging_verdict_is_compared():
    fl = linear_floquet(_markus_yamabe(), np.pi, steps=128, averaged_hurwitz=False)
    assert not fl.disagreement


def test_forced_linear_oscillator_orbit():
    # x'' + 2 z w x' + w^2 x = cos(t): the periodic solution is Re(e^{jt} / (w^2 - 1 + 2 j z w)).
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    w, z = p[0], p[1]
    system = ode_system(ca.Function("osc", [t, x, p], [ca.vertcat(x[1], ca.cos(t) - 2 * z * w * x[1] - w**2 * x[0])]))
    assert not system.autonomous
    orbit = periodic_orbit(system, [0, 0], 2 * np.pi, [2.0, 0.1], steps=256, segments=2)
    G = 1 / (4.0 - 1 + 2j * 0.1 * 2.0)
    assert_allclose(orbit.x[:, 0], (G * np.exp(1j * orbit.t)).real, atol=1e-7)
    assert_allclose(orbit.x[:, 1], (1j * G * np.exp(1j * orbit.t)).real, atol=1e-7)


def test_no_periodic_orbit_raises_with_advice():
    t, x, p = ca.SX.sym("t"), ca.SX.sym("x", 1), ca.SX.sym("p", 0)
    drift = ode_system(ca.Function("drift", [t, x, p], [1 + 0 * x + 0.1 * ca.sin(t)]))
    with pytest.raises(NumericalError, match="did not converge.*try"):
        periodic_orbit(drift, [0.0], 2 * np.pi)
