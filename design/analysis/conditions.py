"""Readable form of the averaged polynomial (27) and its Routh conditions (28), symbolic and evaluated.

The expressions are the CasADi derivation of :mod:`cpgdesign.design.analysis.averaging`
translated to SymPy (:mod:`cpgdesign.design.analysis.symbolic`), rewritten in the
paper's abbreviations ``d_alpha = (d - alpha)/m``, ``k_beta = (k - beta)/m``,
``chi = (delta/m)(varpi^2 - omega_d^2)`` and factored by SymPy.  Nothing here is
typed from the paper: the factorisation into the quadratic and quartic of (27)
is what SymPy finds in the derived polynomial.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import PurePath

import casadi as ca
import numpy as np
import sympy as sp

from cpgdesign.design.analysis.averaging import AVERAGED_ARGS, averaged_model
from cpgdesign.design.analysis.routh import routh_first_column, routh_hurwitz
from cpgdesign.design.spec.parse import Spec
from cpgdesign.design.analysis.symbolic import to_sympy
from cpgdesign.design.analysis.zeta import averaged_values, zeta_scan

__all__ = ["SymbolicConditions", "symbolic_conditions", "Evaluation", "evaluate_conditions",
           "format_conditions", "condition_16", "condition_17"]


@dataclass(frozen=True)
class SymbolicConditions:
    """SymPy form of the derived polynomial and its Routh conditions.

    Attributes
    ----------
    symbols : dict of str to sympy.Symbol
        ``lambda, zeta, varpi, omega_d, m, d_alpha, k_beta, chi`` (and the raw inputs).
    polynomial : sympy.Expr
        ``det(lambda I - A_bar)`` in the abbreviations, expanded.
    factors : list of sympy.Poly
        Its irreducible factors over the symbols, lowest degree first.
    routh : list of list of sympy.Expr
        First column of the Routh array of each factor (conditions: entry > 0).
    routh_zeta0 : list of list of sympy.Expr
        The same at zeta = 0 (condition (28)).
    """

    symbols: dict
    polynomial: sp.Expr
    factors: list
    routh: list
    routh_zeta0: list


#: The seed of SymPy's generator while it factors (:func:`_seeded_sympy`).
FACTOR_SEED = 2026


@contextlib.contextmanager
def _seeded_sympy(seed: int = FACTOR_SEED):
    """SymPy's random generator seeded with ``seed`` for the duration, its state restored afterwards.

    Multivariate factorisation (Wang's EEZ algorithm in ``sympy.polys.factortools``) draws its evaluation
    points from that generator: an unlucky draw made one run in about thirty of ``rio conditions`` take
    minutes instead of 0.1 s.  Seeded, the factorisation does the same work, with the same result, every run.
    """
    from sympy.core import random as sympy_random

    state = sympy_random.rng.getstate()
    sympy_random.rng.seed(seed)
    try:
        yield
    finally:
        sympy_random.rng.setstate(state)


@lru_cache(maxsize=1)
def symbolic_conditions() -> SymbolicConditions:
    """Translate, rewrite and factor the CasADi-derived polynomial (cached; SymPy seeded: :func:`_seeded_sympy`)."""
    with _seeded_sympy():
        return _symbolic_conditions()


def _symbolic_conditions() -> SymbolicConditions:
    model = averaged_model()
    raw = {n: sp.Symbol(n, real=True) for n in AVERAGED_ARGS}
    coeffs = to_sympy(ca.vertcat(*model.coeffs), model.args, raw)
    lam = sp.Symbol("lambda")
    d_alpha, k_beta, chi = sp.symbols("d_alpha k_beta chi", real=True)
    m, varpi, omega_d = raw["m"], raw["varpi"], raw["omega_d"]
    rewrite = {
        raw["d"]: m * d_alpha + raw["alpha"],
        raw["k"]: m * k_beta + raw["beta"],
        raw["delta"]: m * chi / (varpi**2 - omega_d**2),
    }
    n = len(coeffs) - 1
    poly = sp.expand(sum(c * lam ** (n - i) for i, c in enumerate(coeffs)).subs(rewrite))
    _, factor_list = sp.factor_list(poly, lam)
    factors = sorted((sp.Poly(f, lam) for f, mult in factor_list for _ in range(mult)), key=lambda p: p.degree())
    routh = [[sp.factor(sp.cancel(e)) for e in routh_first_column(f.all_coeffs())] for f in factors]
    zeta = raw["zeta"]
    routh0 = [[sp.factor(sp.cancel(e.subs(zeta, 0))) for e in col] for col in routh]
    symbols = dict(raw, **{"lambda": lam, "d_alpha": d_alpha, "k_beta": k_beta, "chi": chi})
    return SymbolicConditions(symbols=symbols, polynomial=poly, factors=factors, routh=routh, routh_zeta0=routh0)


def condition_16(d_alpha: float, k_beta: float) -> bool:
    """Condition (16): the human leaves positive damping and stiffness."""
    return d_alpha > 0 and k_beta > 0


def condition_17(omega_d: float, omega_n_sq: float, varpi: float, r: float) -> bool:
    """Condition (17): ``0 < (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2) < r``.

    Used as the *reporting* form of the theorem's condition; the design layer's
    verdicts come from the Routh conditions of the derived polynomial, and the
    tests check that both agree.
    """
    den = omega_n_sq - varpi**2
    if den == 0:
        return False
    ratio = (omega_d**2 - varpi**2) / den
    return 0 < ratio < r


@dataclass(frozen=True)
class Evaluation:
    """The conditions evaluated for one spec.

    Attributes
    ----------
    values : dict
        ``delta, varpi, omega_d, m, d, k, alpha, beta``.
    d_alpha, k_beta, chi, r : float
    omega_n : float or None
    ratio : float or None
        ``(omega_d^2 - varpi^2)/(omega_n^2 - varpi^2)`` of (17).
    eq16, eq17 : bool
    coeffs0 : ndarray
        Coefficients of (27) at zeta = 0.
    routh0 : ndarray
        First column of the degree-6 Routh array at zeta = 0.
    routh_ok : bool
        Routh verdict at zeta = 0 (equals ``eq16 and eq17`` by Theorem 2).
    zeta_interval : tuple or None
    mu_ok : bool or None
        ``1 < mu < 1 + epsilon`` for the spec's mu (None when the spec has no mu).
    """

    values: dict
    d_alpha: float
    k_beta: float
    chi: float
    r: float
    omega_n: float | None
    ratio: float | None
    eq16: bool
    eq17: bool
    coeffs0: np.ndarray
    routh0: np.ndarray
    routh_ok: bool
    zeta_interval: tuple | None
    mu: float | None
    mu_ok: bool | None


def evaluate_conditions(spec: Spec) -> Evaluation:
    """Evaluate (16), (17), (27) and its Routh conditions for a spec."""
    vals = averaged_values(spec)
    m = vals["m"]
    d_alpha = (vals["d"] - vals["alpha"]) / m
    k_beta = (vals["k"] - vals["beta"]) / m
    chi = vals["delta"] / m * (vals["varpi"] ** 2 - vals["omega_d"] ** 2)
    r = (vals["d"] - vals["alpha"]) / vals["delta"]
    omega_n = math.sqrt(k_beta) if k_beta > 0 else None
    den = k_beta - vals["varpi"] ** 2
    ratio = (vals["omega_d"] ** 2 - vals["varpi"] ** 2) / den if den != 0 else None
    model = averaged_model()
    coeffs0 = model.evaluate("coeffs", zeta=0.0, **vals)
    routh0 = model.evaluate("routh", zeta=0.0, **vals)
    scan = zeta_scan(vals, n=2001)
    mu = spec.rio.mu
    mu_ok = None if mu is None else bool(scan.interval is not None and 1 < mu < 1 + scan.epsilon)
    return Evaluation(values=vals, d_alpha=d_alpha, k_beta=k_beta, chi=chi, r=r, omega_n=omega_n, ratio=ratio,
                      eq16=condition_16(d_alpha, k_beta), eq17=condition_17(vals["omega_d"], k_beta, vals["varpi"], r),
                      coeffs0=coeffs0, routh0=routh0, routh_ok=bool(routh_hurwitz(routh0)),
                      zeta_interval=scan.interval, mu=mu, mu_ok=mu_ok)


def _poly_text(p: sp.Poly, latex: bool) -> str:
    with _seeded_sympy():
        expr = sum(sp.factor(c) * p.gen ** (p.degree() - i) for i, c in enumerate(p.all_coeffs()))
    return sp.latex(expr) if latex else sp.sstr(sp.collect(expr, p.gen))


def _yes(flag) -> str:
    return "holds" if flag else "FAILS"


def format_conditions(spec: Spec, latex: bool = False) -> str:
    """The text printed by ``cpgdesign rio conditions``.

    Parameters
    ----------
    spec : Spec
    latex : bool
        Print the symbolic part as LaTeX (one ``equation``-ready line per item).
    """
    sym = symbolic_conditions()
    ev = evaluate_conditions(spec)
    fmt = sp.latex if latex else sp.sstr
    out = []
    # the spec's file name only: the text is a report (conditions.txt), it does not leak the absolute path
    out.append(f"# Averaged characteristic polynomial (27) for {spec.name} ({PurePath(spec.source).name})")
    out.append("Derived with CasADi from the closed loop (13): Jacobian (15), psi'(x_d) -> kappa,")
    out.append("g eliminated with (11a), mu*kappa = 1 - zeta; factored by SymPy. Abbreviations:")
    out.append("  d_alpha = (d - alpha)/m,  k_beta = (k - beta)/m,  chi = (delta/m)(varpi^2 - omega_d^2)")
    out.append("")
    out.append("p(lambda) = " + " * ".join(f"({_poly_text(f, latex)})" for f in sym.factors))
    out.append("")
    out.append("## Routh conditions (every first-column entry > 0)")
    for i, (f, col) in enumerate(zip(sym.factors, sym.routh)):
        out.append(f"factor {i + 1} (degree {f.degree()}):")
        for j, e in enumerate(col[1:], start=1):
            out.append(f"  R{j}: {fmt(e)} > 0")
    out.append("")
    out.append("## At zeta = 0 (Theorem 2, conditions (28))")
    for i, col in enumerate(sym.routh_zeta0):
        for j, e in enumerate(col[1:], start=1):
            out.append(f"  factor {i + 1} R{j}: {fmt(e)} > 0")
    out.append("")
    v = ev.values
    out.append(f"## Evaluated for {spec.name}")
    out.append(f"  m = {v['m']:g}, d = {v['d']:g}, k = {v['k']:g}, alpha = {v['alpha']:g}, beta = {v['beta']:g}, "
               f"omega_d = {v['omega_d']:g}, delta = {v['delta']:g}, varpi = {v['varpi']:g}")
    wn = "undefined (k_beta <= 0)" if ev.omega_n is None else f"{ev.omega_n:.6g}"
    out.append(f"  d_alpha = {ev.d_alpha:.6g}, k_beta = {ev.k_beta:.6g}, omega_n = {wn}, chi = {ev.chi:.6g}, "
               f"r = {ev.r:.6g}")
    out.append(f"  (16) d_alpha > 0 and k_beta > 0: {_yes(ev.eq16)}")
    ratio = "undefined" if ev.ratio is None else f"{ev.ratio:.6g}"
    out.append(f"  (17) 0 < (omega_d^2 - varpi^2)/(omega_n^2 - varpi^2) = {ratio} < r = {ev.r:.6g}: {_yes(ev.eq17)}")
    out.append("  (27) coefficients at zeta = 0: " + ", ".join(f"{c:.6g}" for c in ev.coeffs0))
    out.append("  Routh first column (degree 6) at zeta = 0: " + ", ".join(f"{c:.6g}" for c in ev.routh0)
               + f" -> {'Hurwitz' if ev.routh_ok else 'NOT Hurwitz'}")
    if ev.zeta_interval is None:
        out.append("  zeta interval: none (not Hurwitz at zeta = 0)")
    else:
        lo, hi = ev.zeta_interval
        out.append(f"  zeta interval on which (27) is Hurwitz: ({lo:.6g}, {hi:.6g}); epsilon = {-lo:.6g}")
    if ev.mu is not None:
        out.append(f"  spec mu = {ev.mu:g}: 1 < mu < 1 + epsilon {_yes(ev.mu_ok)}")
    return "\n".join(out) + "\n"
