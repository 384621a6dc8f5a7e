"""The checks of single spec values: numbers, signs, vectors, matrices, tables and keys.

Each check raises :class:`~cpgdesign.design.errors.SpecError` through :class:`_Ctx`, one line
naming the file and the field; the table parsers (:mod:`cpgdesign.design.spec.tables`) are made
of them.  The bounds are in docs/spec.md, "Numeric ranges".
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from cpgdesign.design.errors import SpecError

__all__ = ["MAX_MAGNITUDE", "MIN_MAGNITUDE"]

_SYM_RTOL = 1e-9

#: Every spec number is finite and at most this in magnitude (a TOML integer too).  Time, mass and
#: length units rescaled together by 1e-12 .. 1e12 give the same region, conditions and RIO design
#: (probed), and the polynomial (27) of such numbers neither overflows nor underflows.
MAX_MAGNITUDE = 1e12
#: A number that must be positive (``> 0``) or nonzero (``[rio].h``) is at least this in magnitude.
MIN_MAGNITUDE = 1e-12


class _Ctx:
    """Where we are in the file, for messages, and the notes collected on the way."""

    def __init__(self, source: str):
        self.source = source
        self.notes: list[str] = []

    def fail(self, where: str, msg: str) -> SpecError:
        return SpecError(f"{self.source}: {where}: {msg}")

    def note(self, where: str, msg: str) -> None:
        self.notes.append(f"{self.source}: {where}: {msg}")


def _fmt(value: Any) -> str:
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**40:
        return f"an integer of {_digits(value)} digits"
    try:
        text = repr(value)
    except (ValueError, RecursionError):  # an integer beyond Python's digit limit, a deep array
        return f"a {type(value).__name__}"
    return text if len(text) <= 40 else text[:37] + "..."


def _digits(value: int) -> int:
    """Decimal digits of a (huge) integer without converting it to a string."""
    n = max(1, int(abs(value).bit_length() * math.log10(2)) + 1)
    return n - 1 if n > 1 and abs(value) < 10 ** (n - 1) else n


def _number(ctx: _Ctx, where: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.fail(where, f"must be a number (got {type(value).__name__} {_fmt(value)})")
    try:
        x = float(value)
    except OverflowError:
        raise ctx.fail(where, f"must be finite (got {_fmt(value)})") from None
    if not math.isfinite(x):
        raise ctx.fail(where, f"must be finite (got {_fmt(value)})")
    if abs(x) > MAX_MAGNITUDE:
        raise ctx.fail(where, f"must be at most {MAX_MAGNITUDE:g} in magnitude (got {x:g}; docs/spec.md, "
                              "Numeric ranges)")
    return x


def _check_sign(ctx: _Ctx, where: str, x: float, rule: str | None) -> float:
    ok = {
        None: True,
        ">0": x > 0,
        ">=0": x >= 0,
        "!=0": x != 0,
        ">1": x > 1,
    }[rule]
    if not ok:
        text = {">0": "must be > 0", ">=0": "must be >= 0", "!=0": "must be nonzero", ">1": "must be > 1"}[rule]
        raise ctx.fail(where, f"{text} (got {x:g})")
    if rule in (">0", "!=0") and abs(x) < MIN_MAGNITUDE:
        raise ctx.fail(where, f"must be at least {MIN_MAGNITUDE:g} in magnitude (got {x:g}; docs/spec.md, "
                              "Numeric ranges)")
    return x


def _vector(ctx: _Ctx, where: str, value: Any, n: int | None = None) -> np.ndarray:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        items = [value]
    elif isinstance(value, list):
        items = value
    else:
        raise ctx.fail(where, f"must be a number or an array of numbers (got {type(value).__name__})")
    if len(items) == 0:
        raise ctx.fail(where, "must not be empty")
    out = np.array([_number(ctx, f"{where}[{i}]", v) for i, v in enumerate(items)], dtype=float)
    if n is not None and out.size != n:
        raise ctx.fail(where, f"must have {n} entries (got {out.size})")
    return out


def _matrix(ctx: _Ctx, where: str, value: Any) -> np.ndarray:
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise ctx.fail(where, "must be a nested array (list of rows)")
    n = len(value)
    rows = []
    for i, row in enumerate(value):
        if len(row) != n:
            raise ctx.fail(where, f"must be square: row {i} has {len(row)} entries, expected {n}")
        rows.append([_number(ctx, f"{where}[{i}][{j}]", v) for j, v in enumerate(row)])
    return np.array(rows, dtype=float)


def _symmetric(ctx: _Ctx, where: str, mat: np.ndarray) -> None:
    scale = max(1.0, float(np.max(np.abs(mat))))
    if np.max(np.abs(mat - mat.T)) > _SYM_RTOL * scale:
        raise ctx.fail(where, "must be symmetric")


def _definite(ctx: _Ctx, where: str, mat: np.ndarray, strict: bool) -> None:
    eig = np.linalg.eigvalsh(0.5 * (mat + mat.T))
    tol = 1e-12 * max(1.0, float(np.max(np.abs(eig))))
    if strict and eig.min() <= tol:
        raise ctx.fail(where, f"must be positive definite (smallest eigenvalue {eig.min():.3g})")
    if not strict and eig.min() < -tol:
        raise ctx.fail(where, f"must be positive semidefinite (smallest eigenvalue {eig.min():.3g})")


def _table(ctx: _Ctx, data: Mapping[str, Any], key: str) -> Mapping[str, Any] | None:
    if key not in data:
        return None
    val = data[key]
    if not isinstance(val, dict):
        raise ctx.fail(f"[{key}]", f"must be a table (got {type(val).__name__})")
    return val


def _keys(ctx: _Ctx, where: str, table: Mapping[str, Any], allowed: set[str]) -> None:
    for k in table:
        if k not in allowed:
            raise ctx.fail(f"{where}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})")


def _get(ctx: _Ctx, where: str, table: Mapping[str, Any], key: str, rule: str | None = None,
         default: Any = ...) -> float | None:
    if key not in table:
        if default is ...:
            raise ctx.fail(f"{where}.{key}", "missing")
        return default
    return _check_sign(ctx, f"{where}.{key}", _number(ctx, f"{where}.{key}", table[key]), rule)

