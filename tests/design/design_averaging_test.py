"""The CasADi derivation of the averaged polynomial against the paper's closed forms (27), (28), (17).

Sources: paper eq. (15) (linearization), (27) (factorised polynomial with
c1..c5), (28) (Routh conditions at zeta = 0), (17) (stability condition),
thesis sec. 2.6 (zeta interval of about +-0.06 for m=1, d=10, k=1, omega_d=2,
delta=10, varpi=3).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
import sympy as sp
from numpy.testing import assert_allclose

from cpgdesign.design.models import rio as models
from cpgdesign.design.analysis.averaging import (
    AVERAGED_ARGS,
    averaged_model,
    linearization_function,
    max_real_root,
    slope_linearization_function,
)
from cpgdesign.design.analysis.routh import routh_hurwitz
from cpgdesign.design.analysis.symbolic import to_sympy
from cpgdesign.design.analysis.zeta import zeta_scan

RNG = np.random.default_rng(20261213)


def _paper_27(S):
    """(27) typed from the paper, as the independent reference."""
    lam, zeta, delta, varpi, omega_d, m, d, k, alpha, beta = (
        S[n] for n in ("lambda", "zeta", "delta", "varpi", "omega_d", "m", "d", "k", "alpha", "beta"))
    k_beta = (k - beta) / m
    d_alpha = (d - alpha) / m
    chi = (delta / m) * (varpi**2 - omega_d**2)
    c1 = 2 * (2 - zeta) * varpi
    c2 = 2 * varpi * zeta + d_alpha
    c3 = varpi**2 + 2 * varpi * zeta * d_alpha + k_beta
    c4 = varpi**2 * d_alpha + 2 * k_beta * varpi * zeta - chi
    c5 = k_beta * varpi**2
    return sp.expand((lam**2 + c1 * lam + varpi**2) * (lam**4 + c2 * lam**3 + c3 * lam**2 + c4 * lam + c5))


def test_averaged_polynomial_equals_27_symbolically():
    model = averaged_model()
    S = {n: sp.Symbol(n) for n in (*AVERAGED_ARGS, "lambda")}
    coeffs = to_sympy(ca.vertcat(*model.coeffs), model.args, S)
    derived = sp.expand(sum(c * S["lambda"] ** (6 - i) for i, c in enumerate(coeffs)))
    assert sp.simplify(derived - _paper_27(S)) == 0


def test_averaged_polynomial_independent_of_h_and_kappa():
    """After eliminating g with (11a) and mu kappa with 1 - zeta, h and kappa drop out."""
    A_slope = slope_linearization_function()
    for _ in range(20):
        zeta, delta, varpi, omega_d, m, d, k, alpha, beta = RNG.uniform(0.2, 3.0, 9)
        zeta -= 1.0
        polys = []
        for h, kappa in ((1.0, 1.0), *RNG.uniform(0.05, 2.0, (3, 2))):
            g = delta * (varpi**2 - omega_d**2) / (4 * h * varpi * kappa)
            mu = (1 - zeta) / kappa
            A = np.array(A_slope([kappa, kappa], m, d, k, alpha, beta, g, h, mu, varpi))
            polys.append(np.poly(A))
        for p in polys[1:]:
            assert_allclose(p, polys[0], rtol=1e-9, atol=1e-9)


def test_slope_linearization_is_jacobian_15():
    """A(slope = psi'(pdot)) equals the Jacobian of the nonlinear model at any state."""
    A_slope = slope_linearization_function()
    A_full = linearization_function()
    for _ in range(10):
        x = RNG.normal(size=6)
        par = RNG.uniform(0.1, 3.0, 9)
        slope = 1 - np.tanh(x[4:6]) ** 2
        assert_allclose(np.array(A_slope(slope, *par)), np.array(A_full(x, *par)), rtol=1e-12, atol=1e-12)


def test_linearization_matches_paper_15():
    """The CasADi Jacobian reproduces the structure of (15) typed from the paper."""
    A_full = linearization_function()
    x = RNG.normal(size=6)
    x[5] = -x[4]  # anti-phase state: pdot = x_d l
    m, d, k, alpha, beta, g, h, mu, varpi = 1.3, 7.0, 2.0, 0.5, -0.4, 11.0, 0.2, 1.05, 4.0
    sp_ = 1 - np.tanh(x[4]) ** 2
    l = np.array([1.0, -1.0])
    L = -mu * np.array([[0, 1], [1, 0]])
    A = np.zeros((6, 6))
    A[0, 1] = 1
    A[1, 0] = -(k - beta) / m
    A[1, 1] = -(d - alpha) / m
    A[1, 4:6] = g / m * sp_ * l
    A[2:4, 4:6] = np.eye(2)
    A[4:6, 0] = 2 * varpi * h * l
    A[4:6, 2:4] = -varpi**2 * np.eye(2)
    A[4:6, 4:6] = 2 * varpi * (sp_ * L - np.eye(2))
    assert_allclose(np.array(A_full(x, m, d, k, alpha, beta, g, h, mu, varpi)), A, rtol=1e-12, atol=1e-12)


def _eq17(omega_d, omega_n2, varpi, r):
    ratio = (omega_d**2 - varpi**2) / (omega_n2 - varpi**2)
    return (ratio > 0) & (ratio < r)


def test_routh_28_at_zeta0_equivalent_to_17():
    """Dense random sample: the derived Routh conditions at zeta = 0 hold iff (16) and (17) hold."""
    model = averaged_model()
    N = 20000
    m = RNG.uniform(0.2, 5.0, N)
    d = RNG.uniform(0.0, 30.0, N)
    k = RNG.uniform(0.0, 20.0, N)
    alpha = RNG.uniform(-5.0, 30.0, N)
    beta = RNG.uniform(-10.0, 10.0, N)
    omega_d = 10 ** RNG.uniform(-1, 1, N)
    varpi = 10 ** RNG.uniform(-1.5, 1.5, N)
    delta = 10 ** RNG.uniform(-1.5, 2, N)
    routh = routh_hurwitz(model.evaluate("routh", zeta=np.zeros(N), delta=delta, varpi=varpi, omega_d=omega_d,
                                         m=m, d=d, k=k, alpha=alpha, beta=beta))
    d_alpha = (d - alpha) / m
    k_beta = (k - beta) / m
    closed = (d_alpha > 0) & (k_beta > 0) & _eq17(omega_d, k_beta, varpi, (d - alpha) / delta)
    # Points within rounding of a boundary of (17) may go either way; there are none at this sample size
    # unless the margin is below 1e-9.
    ratio = (omega_d**2 - varpi**2) / (k_beta - varpi**2)
    margin = np.minimum(np.abs(ratio), np.abs(ratio - (d - alpha) / delta))
    keep = margin > 1e-9
    assert keep.sum() > 0.99 * N
    assert np.array_equal(routh[keep], closed[keep])
    assert 0.05 * N < closed.sum() < 0.95 * N, "the sample must exercise both verdicts"


def test_routh_agrees_with_roots_at_nonzero_zeta():
    """Away from zeta = 0 the Routh verdict equals the sign of max Re of the roots (numpy)."""
    model = averaged_model()
    N = 5000
    vals = dict(zeta=RNG.uniform(-0.5, 0.5, N), delta=RNG.uniform(0.1, 30, N), varpi=RNG.uniform(0.1, 10, N),
                omega_d=RNG.uniform(0.1, 5, N), m=RNG.uniform(0.5, 3, N), d=RNG.uniform(0, 30, N),
                k=RNG.uniform(0, 10, N), alpha=RNG.uniform(-2, 10, N), beta=RNG.uniform(-5, 5, N))
    routh = routh_hurwitz(model.evaluate("routh", **vals))
    re = max_real_root(model.evaluate("coeffs", **vals))
    keep = np.abs(re) > 1e-7
    assert np.array_equal(routh[keep], re[keep] < 0)


def test_zeta_interval_thesis_example():
    """Thesis sec. 2.6: (27) stays Hurwitz for |zeta| < epsilon := 0.06 (read off Fig. 2.4 top)."""
    vals = dict(delta=10.0, varpi=3.0, omega_d=2.0, m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0)
    scan = zeta_scan(vals)
    lo, hi = scan.interval
    assert scan.hurwitz_at_zero
    assert scan.epsilon == pytest.approx(0.06, abs=0.005)
    assert hi > 0.06  # the interval reaches past +epsilon: the binding side is zeta < 0
    # Independent check of the end: roots of (27) typed from the paper, just inside and just outside.
    S = {n: sp.Symbol(n) for n in (*AVERAGED_ARGS, "lambda")}
    p = _paper_27(S).subs({S[k]: v for k, v in vals.items()})
    for z, stable in ((lo + 1e-6, True), (lo - 1e-6, False)):
        coeffs = [float(c) for c in sp.Poly(p.subs(S["zeta"], z), S["lambda"]).all_coeffs()]
        assert (np.roots(coeffs).real.max() < 0) == stable


def test_zeta_scan_is_batched_1e4():
    """A scan of 10^4 zeta values is one batched evaluation and matches per-point numpy roots."""
    vals = dict(delta=10.0, varpi=3.0, omega_d=2.0, m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0)
    scan = zeta_scan(vals, n=10001)
    assert scan.zeta.size >= 10000
    model = averaged_model()
    for i in RNG.integers(0, scan.zeta.size, 25):
        c = model.evaluate("coeffs", zeta=scan.zeta[i], **vals)
        assert scan.max_re[i] == pytest.approx(np.roots(c).real.max(), abs=1e-9)


def test_zeta_scan_unstable_at_zero_has_no_interval():
    """delta = 25 in the thesis example violates (17) (ratio 5/8 > r = 0.4): no interval."""
    vals = dict(delta=25.0, varpi=3.0, omega_d=2.0, m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0)
    scan = zeta_scan(vals)
    assert scan.interval is None and not scan.hurwitz_at_zero and scan.epsilon == 0.0


def test_closed_loop_composed_from_parts():
    """(13) composed from plant, human and RIO equals the paper's state form typed out."""
    cl = models.closed_loop_function()
    x = RNG.normal(size=6)
    gamma = 0.7
    m, d, k, alpha, beta, g, h, mu, varpi = 1.3, 7.0, 2.0, 0.5, -0.4, 11.0, 0.2, 1.05, 4.0
    l = np.array([1.0, -1.0])
    L = -mu * np.array([[0, 1], [1, 0]])
    z, zdot, p, pdot = x[0], x[1], x[2:4], x[4:6]
    Psi = np.tanh(pdot)
    zdd = g * l @ Psi / m + gamma / m - (d - alpha) / m * zdot - (k - beta) / m * z
    pdd = 2 * varpi * (L @ Psi + h * l * z - pdot) - varpi**2 * p
    expected = np.concatenate([[zdot, zdd], pdot, pdd])
    assert_allclose(np.array(cl(x, gamma, m, d, k, alpha, beta, g, h, mu, varpi)).ravel(), expected, rtol=1e-13)
