"""Translate CasADi SX expressions into SymPy, for cross-checks and LaTeX.

CasADi derives; SymPy reads.  :func:`to_sympy` walks the instruction list of an
SX Function (the documented ``instruction_*`` API of ``casadi.Function``) and
rebuilds each operation in SymPy, so an expression derived by CasADi can be
simplified, compared exactly with a closed form from the seeds, or printed as
LaTeX.  Only the elementary operations that the models in this package use are
supported; anything else raises ``NotImplementedError`` naming the operation.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import casadi as ca
import sympy as sp

__all__ = ["to_sympy", "sympy_symbols"]

_UNARY = {
    ca.OP_NEG: lambda a: -a,
    ca.OP_EXP: sp.exp,
    ca.OP_LOG: sp.log,
    ca.OP_SQRT: sp.sqrt,
    ca.OP_SQ: lambda a: a**2,
    ca.OP_TWICE: lambda a: 2 * a,
    ca.OP_INV: lambda a: 1 / a,
    ca.OP_SIN: sp.sin,
    ca.OP_COS: sp.cos,
    ca.OP_TAN: sp.tan,
    ca.OP_TANH: sp.tanh,
    ca.OP_FABS: sp.Abs,
    ca.OP_ASSIGN: lambda a: a,
}
_BINARY = {
    ca.OP_ADD: lambda a, b: a + b,
    ca.OP_SUB: lambda a, b: a - b,
    ca.OP_MUL: lambda a, b: a * b,
    ca.OP_DIV: lambda a, b: a / b,
    ca.OP_POW: lambda a, b: a**b,
    ca.OP_CONSTPOW: lambda a, b: a**b,
}


def sympy_symbols(names: Sequence[str], **assumptions) -> dict[str, sp.Symbol]:
    """SymPy symbols for the given names, with LaTeX-friendly Greek names kept.

    Parameters
    ----------
    names : sequence of str
    **assumptions
        Passed to :class:`sympy.Symbol` (e.g. ``real=True``).
    """
    return {n: sp.Symbol(n, **assumptions) for n in names}


def to_sympy(expr: ca.SX, inputs: Sequence[ca.SX], symbols: Sequence[sp.Expr] | Mapping[str, sp.Expr]):
    """Rebuild a CasADi SX expression in SymPy.

    Parameters
    ----------
    expr : casadi.SX
        Expression (any shape) in the scalar symbols ``inputs``.
    inputs : sequence of casadi.SX
        Scalar SX symbols the expression depends on.
    symbols : sequence or mapping of sympy expressions
        What each input becomes: a sequence aligned with ``inputs`` or a
        mapping from the CasADi symbol names.

    Returns
    -------
    sympy.Matrix
        Same shape as ``expr``.
    """
    if isinstance(symbols, Mapping):
        symbols = [symbols[s.name()] for s in inputs]
    if len(symbols) != len(inputs):
        raise ValueError("one SymPy expression per CasADi input is needed")
    expr = ca.SX(expr)
    fun = ca.Function("to_sympy", list(inputs), [ca.vec(expr)])
    work: dict[int, sp.Expr] = {}
    out = [sp.Integer(0)] * expr.numel()
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        ins = fun.instruction_input(k)
        outs = fun.instruction_output(k)
        if op == ca.OP_INPUT:
            work[outs[0]] = sp.sympify(symbols[ins[0]])
        elif op == ca.OP_OUTPUT:
            out[outs[1]] = work[ins[0]]
        elif op == ca.OP_CONST:
            work[outs[0]] = sp.nsimplify(fun.instruction_constant(k), rational=True)
        elif op in _UNARY:
            work[outs[0]] = _UNARY[op](work[ins[0]])
        elif op in _BINARY:
            work[outs[0]] = _BINARY[op](work[ins[0]], work[ins[1]])
        else:
            raise NotImplementedError(f"CasADi operation {op} has no SymPy translation here")
    # Output nonzeros of a structurally zero entry never appear: they stay 0.
    sparsity = ca.vec(expr).sparsity()
    dense = [sp.Integer(0)] * expr.numel()
    for nz, row in enumerate(sparsity.row()):
        dense[row] = out[nz]
    return sp.Matrix(expr.size2(), expr.size1(), dense).T
