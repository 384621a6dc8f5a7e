"""Straight-line C from an SX :class:`casadi.Function`, by walking its instruction list.

Why not CasADi's own ``Function.generate`` / ``CodeGenerator``
--------------------------------------------------------------
Checked with CasADi 3.6-3.8 (options ``casadi_real``, ``with_header``, ``with_mem``):
with ``casadi_real = float`` it still writes constants as double literals
(``2.5000000000000000e+00``) and calls the double functions (``tanh``), so a "float"
build does double arithmetic (software double on the Cortex-M4F, and
``-Wdouble-promotion`` errors); it defines helpers such as ``casadi_sq`` with external
linkage and no prototype (``-Wmissing-prototypes``), takes unused ``iw, w, mem``
arguments (``-Wextra``), uses ``long long`` sparsity tables and exports
checkout/release/name/sparsity functions the generated C API (docs/c_api.md) has no use for.  None of
that meets the rules of the generated C (C99, strict warnings as errors, a true float
build), so this module is a small emitter written by hand instead, in the manner of
:func:`cpgdesign.design.analysis.symbolic.to_sympy`: it walks the documented ``instruction_*``
API of the Function (``n_instructions``, ``instruction_id``, ``instruction_input``,
``instruction_output``, ``instruction_constant``) and writes one C statement per
instruction on a local work array, in CasADi's own order, so the C performs the same
floating-point operations as CasADi's SX virtual machine.

Numbers are emitted exactly: the shortest decimal that reads back as the same double
(``repr``), or as the same single-precision value with an ``f`` suffix; a non-finite
constant, or one that overflows ``float``, is refused.  A float build calls the
``f``-suffixed functions of ``math.h`` (``tanhf``, ``expf``, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from cpgdesign.design.errors import SpecError

__all__ = ["EmittedFunction", "emit_function", "c_literal", "UNSUPPORTED"]

# op -> C function of math.h (double name; float adds "f")
_MATH1 = {
    ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_SQRT: "sqrt", ca.OP_SIN: "sin", ca.OP_COS: "cos",
    ca.OP_TAN: "tan", ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_ATAN: "atan", ca.OP_SINH: "sinh",
    ca.OP_COSH: "cosh", ca.OP_TANH: "tanh", ca.OP_ASINH: "asinh", ca.OP_ACOSH: "acosh",
    ca.OP_ATANH: "atanh", ca.OP_FABS: "fabs", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil", ca.OP_ERF: "erf",
    ca.OP_EXPM1: "expm1", ca.OP_LOG1P: "log1p",
}
_MATH2 = {
    ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_FMIN: "fmin", ca.OP_FMAX: "fmax", ca.OP_ATAN2: "atan2",
    ca.OP_FMOD: "fmod", ca.OP_COPYSIGN: "copysign", ca.OP_HYPOT: "hypot",
}
_INFIX = {ca.OP_ADD: "+", ca.OP_SUB: "-", ca.OP_MUL: "*", ca.OP_DIV: "/"}
_COMPARE = {ca.OP_LT: "<", ca.OP_LE: "<=", ca.OP_EQ: "==", ca.OP_NE: "!="}

#: Operations an SX Function may contain that this emitter does not translate.
UNSUPPORTED = "anything but the elementary operations of math.h (calls, maps, linear solves, ...)"


def c_literal(value: float, real: str, what: str = "constant", nonfinite: bool = False) -> str:
    """An exact C floating literal of ``value`` for ``real`` (``"double"`` or ``"float"``).

    Parameters
    ----------
    value : float
    real : {"double", "float"}
    what : str
        Names the number in the error message.
    nonfinite : bool
        Emit NaN and infinities as constant expressions (``(0.0/0.0)``, ``(1.0/0.0)``,
        ``(-1.0/0.0)``) instead of refusing them: for test inputs of the verification
        harnesses, never for the controller's own constants.

    Returns
    -------
    str
        E.g. ``"0.1"`` (double) or ``"0.1f"`` (float: the nearest single, its shortest
        decimal); always with a ``.`` or an exponent, so it is a floating literal.

    Raises
    ------
    SpecError
        ``value`` is not finite, or overflows ``float``.
    """
    value = float(value)
    if not math.isfinite(value) and nonfinite:
        num = "0.0" if math.isnan(value) else ("1.0" if value > 0 else "-1.0")
        sfx = "f" if real == "float" else ""
        return f"({num}{sfx}/0.0{sfx})"
    if not math.isfinite(value):
        raise SpecError(f"{what}: {value!r} is not finite and cannot be emitted")
    if real == "double":
        text = repr(value)
        back = float(text)
    elif real == "float":
        with np.errstate(over="ignore"):
            single = np.float32(value)
        if not np.isfinite(single):
            raise SpecError(f"{what}: {value!r} overflows float (use --real double)")
        text = str(single)
        back = float(np.float32(text))
        if back != float(single):  # pragma: no cover - numpy's shortest repr round-trips
            text = f"{float(single):.9g}"
    else:
        raise ValueError(f"real must be 'double' or 'float' (got {real!r})")
    if not any(c in text for c in ".eE"):
        text += ".0"
    if real == "float":
        text += "f"
    assert real == "float" or back == value
    return text


@dataclass(frozen=True)
class EmittedFunction:
    """C statements computing a Function's outputs from its inputs.

    Attributes
    ----------
    lines : tuple of str
        One statement per line, using ``work`` as a local array.
    n_work : int
        Size of the work array.
    n_instructions : int
        Number of CasADi instructions (inputs, constants, operations, outputs).
    n_operations : int
        Arithmetic and math.h operations among them.
    """

    lines: tuple
    n_work: int
    n_instructions: int
    n_operations: int


def emit_function(fun: ca.Function, real: str, inputs: tuple, outputs: tuple, work: str = "w") -> EmittedFunction:
    """Translate an SX Function to straight-line C statements.

    Parameters
    ----------
    fun : casadi.Function
        SX Function with dense column-vector inputs and outputs.
    real : {"double", "float"}
        Literal and ``math.h`` flavour.
    inputs, outputs : tuple of str
        C names of the input and output arrays (one per Function input/output).
    work : str
        Name of the local work array.

    Returns
    -------
    EmittedFunction

    Raises
    ------
    NotImplementedError
        An operation outside :data:`UNSUPPORTED`'s complement.
    SpecError
        A constant that cannot be emitted (:func:`c_literal`).
    """
    if not fun.is_a("SXFunction"):
        raise TypeError("emit_function: needs an SX Function (build it from SX symbols)")
    if len(inputs) != fun.n_in() or len(outputs) != fun.n_out():
        raise ValueError("emit_function: one C name per input and output is needed")
    for i in range(fun.n_in()):
        if not fun.sparsity_in(i).is_dense():
            raise ValueError(f"emit_function: input {fun.name_in(i)} must be dense")
    zero = c_literal(0.0, real)
    w = lambda k: f"{work}[{k}]"  # noqa: E731
    lines = []
    written = [set() for _ in range(fun.n_out())]
    n_ops = 0
    for k in range(fun.n_instructions()):
        op = fun.instruction_id(k)
        ins = fun.instruction_input(k)
        outs = fun.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"{w(outs[0])} = {inputs[ins[0]]}[{ins[1]}];")
            continue
        if op == ca.OP_OUTPUT:
            o, nz = outs[0], outs[1]
            lines.append(f"{outputs[o]}[{nz}] = {w(ins[0])};")
            written[o].add(nz)
            continue
        if op == ca.OP_CONST:
            lines.append(f"{w(outs[0])} = {c_literal(fun.instruction_constant(k), real, f'{fun.name()} constant')};")
            continue
        n_ops += 1
        rhs = _rhs(op, w(ins[0]), w(ins[1]) if len(ins) > 1 else None, real, fun.name())
        lines.append(f"{w(outs[0])} = {rhs};")
    for o in range(fun.n_out()):
        for nz in range(fun.nnz_out(o)):
            if nz not in written[o]:
                lines.append(f"{outputs[o]}[{nz}] = {zero};")
        if not fun.sparsity_out(o).is_dense():
            raise ValueError(f"emit_function: output {fun.name_out(o)} must be dense")
    return EmittedFunction(lines=tuple(lines), n_work=max(1, int(fun.sz_w())), n_instructions=fun.n_instructions(),
                           n_operations=n_ops)


def _rhs(op: int, a: str, b: str | None, real: str, name: str) -> str:
    """C expression of one CasADi operation on the work entries ``a`` (and ``b``)."""
    sfx = "f" if real == "float" else ""
    one = c_literal(1.0, real)
    zero = c_literal(0.0, real)
    if op in _INFIX:
        return f"{a} {_INFIX[op]} {b}"
    if op in _MATH1:
        return f"{_MATH1[op]}{sfx}({a})"
    if op in _MATH2:
        return f"{_MATH2[op]}{sfx}({a}, {b})"
    if op in _COMPARE:
        return f"({a} {_COMPARE[op]} {b} ? {one} : {zero})"
    simple = {
        ca.OP_ASSIGN: a,
        ca.OP_NEG: f"-{a}",
        ca.OP_SQ: f"{a} * {a}",
        ca.OP_TWICE: f"{a} + {a}",
        ca.OP_INV: f"{one} / {a}",
        ca.OP_SIGN: f"({a} > {zero} ? {one} : ({a} < {zero} ? -{one} : {a}))",
        ca.OP_NOT: f"({a} == {zero} ? {one} : {zero})",
        ca.OP_AND: f"({a} != {zero} && {b} != {zero} ? {one} : {zero})",
        ca.OP_OR: f"({a} != {zero} || {b} != {zero} ? {one} : {zero})",
        ca.OP_IF_ELSE_ZERO: f"({a} != {zero} ? {b} : {zero})",
    }
    if op not in simple:
        raise NotImplementedError(f"emit_function: CasADi operation {op} of {name} has no C translation")
    return simple[op]
