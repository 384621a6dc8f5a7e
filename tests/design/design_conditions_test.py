"""`cpgdesign rio conditions`: the derived conditions in readable and LaTeX form, evaluated for the spec."""

from __future__ import annotations

import re

import sympy as sp

from cpgdesign.design.analysis.conditions import symbolic_conditions
from conftest import EXAMPLES


def test_conditions_factors_are_27():
    """SymPy finds the quadratic and quartic factors of (27) in the CasADi-derived polynomial."""
    sym = symbolic_conditions()
    S = sym.symbols
    zeta, varpi = S["zeta"], S["varpi"]
    d_alpha, k_beta, chi = S["d_alpha"], S["k_beta"], S["chi"]
    assert [f.degree() for f in sym.factors] == [2, 4]
    quad, quart = (f.all_coeffs() for f in sym.factors)
    c = [2 * (2 - zeta) * varpi, 2 * varpi * zeta + d_alpha, varpi**2 + 2 * varpi * zeta * d_alpha + k_beta,
         varpi**2 * d_alpha + 2 * k_beta * varpi * zeta - chi, k_beta * varpi**2]
    assert [sp.simplify(a - b) for a, b in zip(quad, [1, c[0], varpi**2])] == [0, 0, 0]
    assert [sp.simplify(a - b) for a, b in zip(quart, [1, *c[1:]])] == [0] * 5


def test_conditions_zeta0_are_28():
    """At zeta = 0 the Routh entries of the quartic give (28b): chi > -d_alpha k_beta and
    chi (varpi^2 d_alpha - d_alpha k_beta - chi) > 0 (given d_alpha > 0)."""
    sym = symbolic_conditions()
    S = sym.symbols
    d_alpha, k_beta, chi, varpi = S["d_alpha"], S["k_beta"], S["chi"], S["varpi"]
    col = sym.routh_zeta0[1]
    assert sp.simplify(col[1] - d_alpha) == 0
    assert sp.simplify(col[2] - (chi + d_alpha * k_beta) / d_alpha) == 0
    assert sp.simplify(col[3] * (chi + d_alpha * k_beta) - chi * (varpi**2 * d_alpha - d_alpha * k_beta - chi)) == 0
    assert sp.simplify(col[4] - k_beta * varpi**2) == 0


def test_conditions_cli_text(run_cli):
    res = run_cli("rio", "conditions", EXAMPLES / "physical_load.toml")
    assert res.status == 0, res.err
    text = res.out
    assert "p(lambda) =" in text and "Routh" in text
    # evaluated values for the physical load: d_alpha = 25.8/1.18, k_beta = 1/1.18, r = 25.8/25
    assert re.search(r"d_alpha = 21\.864", text)
    assert re.search(r"k_beta = 0\.84745", text)
    assert re.search(r"r = 1\.032", text)
    assert "(17)" in text and "holds" in text and "Hurwitz" in text


def test_conditions_cli_latex(run_cli):
    res = run_cli("rio", "conditions", EXAMPLES / "thesis_sec26.toml", "--latex")
    assert res.status == 0
    assert r"\varpi" in res.out and r"d_{\alpha}" in res.out and r"\frac" in res.out


def test_conditions_cli_failing_17_exit3(run_cli, write_spec):
    text = (EXAMPLES / "thesis_sec26.toml").read_text().replace("delta = 10.0", "delta = 25.0")
    res = run_cli("rio", "conditions", write_spec(text))
    assert res.status == 3
    assert "FAILS" in res.out and "NOT Hurwitz" in res.out


def test_the_factorisation_does_not_depend_on_sympys_random_state():
    """Wang's factorisation draws random evaluation points: unseeded, one run of ``rio conditions`` in about thirty
    took minutes (a CI hang).  Whatever state SymPy's generator is in, the derivation gives the same factors, and
    the caller's generator state is left as it was."""
    from sympy.core import random as sympy_random

    results, states = [], []
    for seed in (0, 1, 12345):
        sympy_random.rng.seed(seed)
        before = sympy_random.rng.getstate()
        results.append(symbolic_conditions.__wrapped__())
        states.append(sympy_random.rng.getstate() == before)
    assert states == [True] * 3
    assert all([f.as_expr() for f in r.factors] == [f.as_expr() for f in results[0].factors] for r in results)
    assert all(r.routh == results[0].routh for r in results)
