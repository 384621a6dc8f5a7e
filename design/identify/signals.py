"""Recorded data for identification: the plant of ``--plant`` checked, CSV reading, derivatives (local polynomials) and sinusoid fits.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from cpgdesign.design.errors import SpecError

#: Keys of ``--plant``.
PLANT_KEYS = ("m", "d", "k")

#: Largest magnitude of a recorded value (the spec's numeric range, docs/spec.md).
VALUE_MAX = 1e12

#: Largest step between two samples of a recording, as a multiple of its median step.
TIME_GAP_MAX = 1000.0

#: The range of a recording's median sample step (s): that of the sample times codegen generates for
#: (:data:`cpgdesign.codegen.settings.DT_RANGE`, 1 MHz to 0.1 Hz).  Outside it the times are not seconds
#: (``t`` scaled by 1e-300 was exit 1 in the fits' linear algebra before this check).
STEP_RANGE = (1e-6, 10.0)

#: Fewest data rows accepted (the local polynomial window and the 5-parameter fit need more).
MIN_ROWS = 20

#: Span samples per group of blocks in :func:`sliding_poly_derivatives` (a few 15 MB arrays at degree 3).
DERIV_BLOCK_ELEMENTS = 1 << 18

__all__ = ["PLANT_KEYS", "MIN_ROWS", "read_csv", "local_poly_derivatives",
           "sliding_poly_derivatives", "DERIV_BLOCK_ELEMENTS", "SineFit", "fit_sinusoid"]


def _check_plant(plant: Mapping[str, float] | None) -> dict[str, float] | None:
    if plant is None:
        return None
    missing = [k for k in PLANT_KEYS if k not in plant]
    if missing:
        raise SpecError(f"--plant: missing {', '.join(missing)} (give m=..,d=..,k=..)")
    if not plant["m"] > 0:
        raise SpecError(f"--plant: m must be > 0 (got {plant['m']:g})")
    for key in ("d", "k"):
        if plant[key] < 0:
            raise SpecError(f"--plant: {key} must be >= 0 (got {plant[key]:g})")
    return {k: float(plant[k]) for k in PLANT_KEYS}


def read_csv(path: str | Path, required: Sequence[str], optional: Sequence[str] = (),
             one_of: Sequence[Sequence[str]] = (), min_rows: int = MIN_ROWS) -> dict[str, np.ndarray]:
    """Read the named numeric columns of a CSV file with a header row.

    Parameters
    ----------
    path : str or Path
    required : sequence of str
        Columns that must be present (``"t"`` is checked to increase strictly).
    optional : sequence of str
        Columns read when present.
    one_of : sequence of sequences of str
        Groups of which at least one column must be present.
    min_rows : int
        Fewest data rows.

    Returns
    -------
    dict
        column name -> float array, for the required and the present optional columns.

    Raises
    ------
    SpecError
        One line naming the file and the column and/or row (rows are counted from 1
        for the first data row; the header is line 1 of the file; a UTF-8 byte-order
        mark before the header is ignored): unreadable file,
        missing column, duplicate column, short row, a row with more fields than the header,
        non-numeric or non-finite value, non-increasing time, a median sample step outside
        :data:`STEP_RANGE`, too few rows.
    """
    path = Path(path)
    rows = _csv_rows(path, required)
    header, idx = _csv_columns(path, rows[0], required, optional, one_of)
    data = rows[1:]
    if len(data) < min_rows:
        raise SpecError(f"{path}: {len(data)} data rows; at least {min_rows} are needed")
    out = _csv_values(path, data, header, idx)
    if "t" in out:
        _check_times(path, out["t"])
    return out


def _csv_rows(path: Path, required: Sequence[str]) -> list[list[str]]:
    """The file's non-blank rows, the header first (a byte-order mark dropped)."""
    try:
        # utf-8-sig: a byte-order mark (spreadsheet exports) is not part of the first column's name.
        with open(path, newline="", encoding="utf-8-sig") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise SpecError(f"{path}: cannot read ({exc.strerror})") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise SpecError(f"{path}: not a CSV text file ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise SpecError(f"{path}: empty file (expected a header row with columns {', '.join(required)})")
    return rows


def _csv_columns(path: Path, first: list[str], required: Sequence[str], optional: Sequence[str],
                 one_of: Sequence[Sequence[str]]) -> tuple[list[str], dict[str, int]]:
    """The header, and the index of each column read (the required, the present optional and one-of columns)."""
    header = [h.strip() for h in first]
    for name in header:
        if name and header.count(name) > 1:
            raise SpecError(f"{path}: column {name!r} appears {header.count(name)} times in the header")
    for name in required:
        if name not in header:
            raise SpecError(f"{path}: missing column {name!r} (header has: {', '.join(header)})")
    for group in one_of:
        if not any(g in header for g in group):
            raise SpecError(f"{path}: missing column: need one of {', '.join(map(repr, group))} "
                            f"(header has: {', '.join(header)})")
    wanted = list(required) + [c for c in optional if c in header and c not in required]
    wanted += [c for g in one_of for c in g if c in header and c not in wanted]
    return header, {c: header.index(c) for c in wanted}


def _csv_values(path: Path, data: list[list[str]], header: list[str], idx: dict[str, int]) -> dict[str, np.ndarray]:
    """The columns ``idx`` of the data rows as float arrays, each cell a finite number within :data:`VALUE_MAX`.

    Every row as long as the header: the columns at once (``float`` of each cell, as below: it ignores the
    whitespace ``strip`` removes), the checks on whole arrays; anything else, or a check that fails, row by
    row, for the message that names the row and the column.
    """
    width = len(header)
    if all(len(row) == width for row in data):
        try:
            out = {c: np.fromiter((float(row[j]) for row in data), float, len(data)) for c, j in idx.items()}
        except ValueError:
            out = None
        if out is not None and all(bool(np.all(np.abs(v) <= VALUE_MAX)) for v in out.values()):
            return out  # finite too: NaN fails the comparison, an infinity exceeds VALUE_MAX
    out = {c: np.empty(len(data)) for c in idx}
    for i, row in enumerate(data, start=1):
        if len(row) > len(header):
            raise SpecError(f"{path}: row {i}: {len(row)} fields, more than the header's {len(header)} (a stray "
                            "separator?)")
        for c, j in idx.items():
            if j >= len(row):
                raise SpecError(f"{path}: row {i}: column {c!r} missing (row has {len(row)} fields, "
                                f"header {len(header)})")
            cell = row[j].strip()
            try:
                x = float(cell)
            except ValueError:
                raise SpecError(f"{path}: row {i}, column {c!r}: not a number ({cell!r})") from None
            if not math.isfinite(x):
                raise SpecError(f"{path}: row {i}, column {c!r}: {cell} (values must be finite)")
            if abs(x) > VALUE_MAX:
                raise SpecError(f"{path}: row {i}, column {c!r}: {cell} (values must be within +-{VALUE_MAX:g}, "
                                "the numeric range of docs/spec.md)")
            out[c][i - 1] = x
    return out


def _check_times(path: Path, t: np.ndarray) -> None:
    """Refuse a time column that does not increase, whose median step is outside :data:`STEP_RANGE` or that has
    a gap of more than :data:`TIME_GAP_MAX` median steps."""
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        i = int(bad[0]) + 2
        raise SpecError(f"{path}: row {i}, column 't': time does not increase "
                        f"(t = {float(t[i - 1])!r} after {float(t[i - 2])!r})")
    step = float(np.median(dt)) if dt.size else 0.0
    if dt.size and not STEP_RANGE[0] <= step <= STEP_RANGE[1]:
        raise SpecError(f"{path}: column 't': a median sample step of {step:.6g} s, outside "
                        f"{STEP_RANGE[0]:g}..{STEP_RANGE[1]:g} s (are the times in seconds?)")
    if dt.size and not float(dt.max()) <= TIME_GAP_MAX * step:
        i = int(np.argmax(dt)) + 2
        raise SpecError(f"{path}: row {i}, column 't': a gap of {float(dt.max()):.6g} s, more than "
                        f"{TIME_GAP_MAX:g} x the median sample step {step:.6g} s (not one recording?)")


def poly_windows(n: int, half: int, degree: int) -> tuple[int, int, np.ndarray]:
    """``(n, w, start)`` of the local polynomial windows: ``w = 2 half + 1`` samples from ``start[i]``
    for sample ``i`` (shifted, not shrunk, at the ends); the checks both derivative routes share.

    Raises
    ------
    SpecError
        The window is longer than the record or too short for the degree.
    """
    w = 2 * half + 1
    if w > n:
        raise SpecError(f"local polynomial window of {w} samples is longer than the record ({n} samples)")
    if w < degree + 1:
        raise SpecError(f"local polynomial window of {w} samples is too short for degree {degree}")
    return n, w, np.clip(np.arange(n) - half, 0, n - w)


def local_poly_derivatives(t: np.ndarray, y: np.ndarray, half: int, degree: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives by local polynomial least squares on non-uniform samples.

    At each sample ``i`` a polynomial of ``degree`` in ``(t - t_i)`` is fitted to the
    ``2 half + 1`` nearest samples in index (the window is shifted, not shrunk, at
    the ends) and differentiated at ``t_i``; on uniform samples this is the
    Savitzky-Golay differentiator.  Hand-written with numpy (batched
    pseudo-inverses of the scaled Vandermonde matrices).

    Parameters
    ----------
    t, y : ndarray, shape (n,)
    half : int
        Half-width of the window in samples (>= degree / 2).
    degree : int

    Returns
    -------
    dy, ddy : ndarray, shape (n,)
    """
    n, w, start = poly_windows(t.size, half, degree)
    rows = start[:, None] + np.arange(w)[None, :]
    dt = t[rows] - t[:, None]
    scale = np.max(np.abs(dt), axis=1, keepdims=True)
    s = dt / scale
    V = s[:, :, None] ** np.arange(degree + 1)[None, None, :]
    coef = np.einsum("nkw,nw->nk", np.linalg.pinv(V), y[rows])
    sc = scale[:, 0]
    return coef[:, 1] / sc, 2.0 * coef[:, 2] / sc**2


def sliding_poly_derivatives(t: np.ndarray, y: np.ndarray, half: int, degree: int = 3,
                             budget: int = DERIV_BLOCK_ELEMENTS) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivatives by local polynomial least squares, in O(n) time and memory.

    The estimator of :func:`local_poly_derivatives` (at sample ``i`` a polynomial
    of ``degree`` fitted to the ``2 half + 1`` nearest samples in index, the window
    shifted at the ends, and differentiated at ``t_i``; on uniform samples the
    Savitzky-Golay differentiator), computed without its ``n x (2 half + 1)``
    arrays.  The samples are taken in blocks of ``B = half`` consecutive
    outputs; within a block every window is a stretch of the block's span of
    ``B + 2 half`` samples, and the polynomial is written in
    ``x = (t - c) / h`` about the block's middle sample ``c`` (``h`` its window's
    half-width), so that ``|x| <~ 1.5`` over the span.  Prefix sums of
    ``x^k`` (``k <= 2 degree``) and ``x^k (y - y_c)`` over the span give every
    window's normal equations (a (degree + 1)-square Hankel system of moments)
    as differences of two prefix sums; they are solved batched
    (``numpy.linalg.solve``) and the polynomial's derivatives are evaluated at
    ``x_i``.  The same polynomial space and window as the direct fit, so the same
    estimate up to rounding (measured ~1e-12 relative to the direct
    pseudo-inverses).  Work ~ ``3 n (3 degree + 2)`` and memory ``budget``
    elements per group of blocks, whatever ``half``.

    Parameters
    ----------
    t, y : ndarray, shape (n,)
    half : int
        Half-width of the window in samples (>= degree / 2).
    degree : int
        Polynomial degree, >= 2.
    budget : int
        Span samples per group of blocks (memory ~ ``budget * (3 degree + 2) * 8`` bytes
        for each of a few arrays).

    Returns
    -------
    dy, ddy : ndarray, shape (n,)

    Raises
    ------
    SpecError
        The window is longer than the record or too short for the degree.
    """
    n, w, start = poly_windows(t.size, half, degree)
    scale = np.maximum(t[start + w - 1] - t, t - t[start])
    B = max(1, half)
    L = B - 1 + w                                    # the span of a block's windows
    nblk = -(-n // B)
    dy, ddy = np.empty(n), np.empty(n)
    per = max(1, budget // L)
    for g0 in range(0, nblk, per):
        first = np.arange(g0, min(g0 + per, nblk)) * B
        ii, d1, d2 = _block_derivatives(t, y, start, scale, first, B, w, degree)
        dy[ii] = d1
        ddy[ii] = d2
    return dy, ddy


def _block_derivatives(t: np.ndarray, y: np.ndarray, start: np.ndarray, scale: np.ndarray, first: np.ndarray,
                       B: int, w: int, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The outputs of the blocks of ``B`` samples from ``first`` and their two derivatives (one batched solve)."""
    n = t.size
    L = B - 1 + w
    hank = np.add.outer(np.arange(p + 1), np.arange(p + 1))
    k1 = np.arange(1, p + 1, dtype=float)
    lo = start[first]
    idx = np.minimum(lo[:, None] + np.arange(L), n - 1)
    mid = np.minimum(first + B // 2, n - 1)
    c, h = t[mid], scale[mid]
    x = (t[idx] - c[:, None]) / h[:, None]
    yc = y[idx] - y[mid][:, None]
    P, Q = _prefix_moments(x, yc, p)
    ii = np.minimum(first[:, None] + np.arange(B), n - 1)        # outputs (the last block repeats n - 1)
    j0 = (start[ii] - lo[:, None])[:, None, :]
    M = np.take_along_axis(P, j0 + w, 2) - np.take_along_axis(P, j0, 2)   # (nb, 2p+1, B)
    r = np.take_along_axis(Q, j0 + w, 2) - np.take_along_axis(Q, j0, 2)   # (nb, p+1, B)
    G = np.moveaxis(M, 1, 2)[..., hank]                            # (nb, B, p+1, p+1)
    coef = np.linalg.solve(G, np.moveaxis(r, 1, 2)[..., None])[..., 0]
    a = (t[ii] - c[:, None]) / h[:, None]
    ak = a[..., None] ** np.arange(p)                              # a^0 .. a^(p-1)
    d1 = np.sum(k1 * coef[..., 1:] * ak, axis=-1) / h[:, None]
    d2 = np.sum(k1[1:] * (k1[1:] - 1) * coef[..., 2:] * ak[..., :p - 1], axis=-1) / h[:, None] ** 2
    return ii, d1, d2


def _prefix_moments(x: np.ndarray, yc: np.ndarray, p: int) -> tuple[np.ndarray, np.ndarray]:
    """Prefix sums ``P[k]`` of ``x^k`` (``k <= 2p``) and ``Q[k]`` of ``x^k y`` (``k <= p``) along each span, each
    with a leading 0."""
    nb, L = x.shape
    P = np.zeros((nb, 2 * p + 1, L + 1))
    Q = np.zeros((nb, p + 1, L + 1))
    xk = np.ones_like(x)
    for k in range(2 * p + 1):
        np.cumsum(xk, axis=1, out=P[:, k, 1:])
        if k <= p:
            np.cumsum(xk * yc, axis=1, out=Q[:, k, 1:])
        xk *= x
    return P, Q


@dataclass(frozen=True)
class SineFit:
    """Least-squares sinusoid ``offset + amplitude sin(omega t + phase)``.

    Attributes
    ----------
    omega, amplitude, phase, offset : float
    rel_residual : float
        RMS residual / RMS of the data.
    """

    omega: float
    amplitude: float
    phase: float
    offset: float
    rel_residual: float

    def __call__(self, t: np.ndarray, order: int = 0) -> np.ndarray:
        """Value (``order`` 0) or derivative of order 1 or 2 at ``t``."""
        arg = self.omega * t + self.phase
        if order == 0:
            return self.offset + self.amplitude * np.sin(arg)
        if order == 1:
            return self.amplitude * self.omega * np.cos(arg)
        return -self.amplitude * self.omega**2 * np.sin(arg)


def _sine_ls(t, y, omega):
    X = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ c
    return float(r @ r), c


def fit_sinusoid(t: np.ndarray, y: np.ndarray) -> SineFit | None:
    """Fit ``offset + a sin(w t) + b cos(w t)`` by least squares, ``w`` by golden-section search.

    The starting frequency is the periodogram peak of ``y`` linearly interpolated
    onto a uniform grid; the search brackets it by one frequency bin either side.
    Hand-written with numpy.

    Returns
    -------
    SineFit or None
        None when the record holds less than one period or ``y`` is constant.
    """
    T = t[-1] - t[0]
    yc = y - y.mean()
    if not np.any(yc):
        return None
    n = max(t.size, 256)
    tu = np.linspace(t[0], t[-1], n)
    spec = np.abs(np.fft.rfft(np.interp(tu, t, yc))) ** 2
    kpk = int(np.argmax(spec[1:])) + 1
    if kpk < 1:
        return None
    d_omega = 2 * np.pi / T
    lo, hi = max((kpk - 1) * d_omega, 0.25 * d_omega), (kpk + 1) * d_omega
    g = (math.sqrt(5) - 1) / 2
    a, b = lo, hi
    c1, c2 = b - g * (b - a), a + g * (b - a)
    f1, f2 = _sine_ls(t, y, c1)[0], _sine_ls(t, y, c2)[0]
    for _ in range(80):
        if f1 < f2:
            b, c2, f2 = c2, c1, f1
            c1 = b - g * (b - a)
            f1 = _sine_ls(t, y, c1)[0]
        else:
            a, c1, f1 = c1, c2, f2
            c2 = a + g * (b - a)
            f2 = _sine_ls(t, y, c2)[0]
        if b - a < 1e-13 * b:
            break
    omega = 0.5 * (a + b)
    rss, (ca, cb, cc) = _sine_ls(t, y, omega)
    if omega * T < 2 * np.pi:
        return None
    rel = math.sqrt(rss / y.size) / max(math.sqrt(np.mean(y**2)), 1e-300)
    return SineFit(omega=omega, amplitude=math.hypot(ca, cb), phase=math.atan2(cb, ca), offset=cc, rel_residual=rel)
