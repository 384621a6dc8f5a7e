"""Routh array of a polynomial with CasADi (symbolic or numeric) coefficients.

The Routh-Hurwitz criterion: a real polynomial
``a0 s^n + a1 s^(n-1) + ... + an`` with ``a0 > 0`` is Hurwitz (all roots in
the open left half plane) if and only if every entry of the first column of
its Routh array is positive.  The array is built here from CasADi
expressions, so the conditions come out as expressions in whatever symbols the
coefficients contain (e.g. the averaged polynomial (27) of
:mod:`cpgdesign.design.analysis.averaging`).

Note
----
The recursion is the textbook one (Ogata, *Modern Control Engineering*,
sec. 5-6), written here because CasADi has no Routh routine; it is a dozen
lines of cross-multiplications.  No special handling of zero pivots is done:
a zero or negative first-column entry means "not Hurwitz", and the division by
it that follows yields inf/nan, which every consumer treats as failing
(:func:`routh_hurwitz` evaluates the conditions in order with ``all``).
"""

from __future__ import annotations

import numpy as np

__all__ = ["routh_array", "routh_first_column", "routh_hurwitz"]


def routh_array(coeffs):
    """Routh array of ``coeffs[0] s^n + ... + coeffs[n]``.

    Parameters
    ----------
    coeffs : sequence of casadi.SX, casadi.MX or float
        Coefficients in descending powers, ``coeffs[0] != 0``.

    Returns
    -------
    list of list
        Rows ``s^n, s^(n-1), ..., s^0``; row ``i`` has ``ceil((n + 1 - i) / 2)``
        entries (rows are not padded).
    """
    c = list(coeffs)
    n = len(c) - 1
    if n < 1:
        raise ValueError("routh_array needs a polynomial of degree >= 1")
    width = n // 2 + 1
    zero = 0 * c[0]
    rows = [c[0::2], c[1::2]]
    rows = [r + [zero] * (width - len(r)) for r in rows]
    for _ in range(n - 1):
        a, b = rows[-2], rows[-1]
        new = [(b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0] for j in range(width - 1)] + [zero]
        rows.append(new)
    return [row[: (n + 2 - i) // 2] for i, row in enumerate(rows)]


def routh_first_column(coeffs):
    """First column of the Routh array: the Routh-Hurwitz conditions are ``entry > 0``.

    Parameters
    ----------
    coeffs : sequence
        Coefficients in descending powers.

    Returns
    -------
    list
        ``n + 1`` expressions (the first one is ``coeffs[0]``).
    """
    return [row[0] for row in routh_array(coeffs)]


def routh_hurwitz(first_column: np.ndarray) -> np.ndarray:
    """Evaluate the Routh conditions on numeric first columns.

    Parameters
    ----------
    first_column : array_like, shape (n + 1,) or (n + 1, N)
        Numeric first columns, one polynomial per column.

    Returns
    -------
    bool or ndarray of bool
        True where every entry is finite and positive.
    """
    arr = np.asarray(first_column, dtype=float)
    with np.errstate(invalid="ignore"):
        ok = np.all(np.isfinite(arr) & (arr > 0), axis=0)
    return ok
