"""Routh array against numpy roots (independent computation) and the CasADi -> SymPy translation."""

from __future__ import annotations

import casadi as ca
import numpy as np
import sympy as sp
from numpy.testing import assert_allclose

from cpgdesign.design.analysis.routh import routh_array, routh_first_column, routh_hurwitz
from cpgdesign.design.analysis.symbolic import to_sympy

RNG = np.random.default_rng(7)


def test_routh_matches_roots_random_polynomials():
    for degree in range(1, 9):
        for _ in range(200):
            roots = RNG.normal(size=degree) + 1j * 0
            # real polynomials with a mix of real and complex-pair roots
            n_pairs = RNG.integers(0, degree // 2 + 1)
            roots = list(RNG.normal(size=degree - 2 * n_pairs) * 2)
            for _ in range(n_pairs):
                z = complex(RNG.normal() * 2, RNG.normal() * 3)
                roots += [z, z.conjugate()]
            c = np.real(np.poly(roots)) * RNG.uniform(0.5, 2)
            col = np.array([float(e) for e in routh_first_column([ca.DM(v) for v in c])])
            expected = max(r.real for r in roots) < 0
            if min(abs(r.real) for r in roots) > 1e-6:
                assert bool(routh_hurwitz(col)) == expected, (c, roots)


def test_routh_array_textbook_example():
    """Textbook case (Ogata, Modern Control Engineering, Routh criterion): s^4 + 2 s^3 + 3 s^2 + 4 s + 5."""
    rows = routh_array([1.0, 2.0, 3.0, 4.0, 5.0])
    assert_allclose([r[0] for r in rows], [1, 2, 1, -6, 5])
    assert not routh_hurwitz([r[0] for r in rows])
    assert np.sum(np.roots([1, 2, 3, 4, 5]).real > 0) == 2  # two sign changes in the first column


def test_routh_symbolic_quadratic_and_cubic():
    a, b, c = sp.symbols("a b c")
    assert [sp.simplify(e) for e in routh_first_column([1, a, b])] == [1, a, b]
    col = routh_first_column([1, a, b, c])
    assert sp.simplify(col[2] - (a * b - c) / a) == 0 and sp.simplify(col[3] - c) == 0


def test_to_sympy_roundtrip_numeric():
    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    e = ca.vertcat(ca.tanh(x) * y**3 - ca.exp(-x) / (1 + y**2), ca.sqrt(x**2 + 1) - ca.sin(y) * ca.cos(x), 2 * x - y)
    X, Y = sp.symbols("X Y")
    s = to_sympy(e, [x, y], [X, Y])
    f = ca.Function("f", [x, y], [e])
    for xv, yv in RNG.normal(size=(10, 2)):
        assert_allclose(np.array(s.subs({X: xv, Y: yv}), dtype=float).ravel(), np.array(f(xv, yv)).ravel(),
                        rtol=1e-12)


def test_to_sympy_structural_zeros_and_shape():
    x = ca.SX.sym("x")
    e = ca.SX(2, 3)
    e[1, 2] = x**2
    e[0, 0] = 3 * x
    X = sp.Symbol("X")
    s = to_sympy(e, [x], [X])
    assert s.shape == (2, 3)
    assert s == sp.Matrix([[3 * X, 0, 0], [0, 0, X**2]])
