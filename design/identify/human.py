"""Identification of the human motor control, eqs. (18)-(21) of Zhao & Iwasaki (2020), from recorded CSV data.

The human is modelled (paper Sec. III-B, thesis ch. 5) by the mixed feedforward/feedback law

    v = m_hat z_d'' + d_hat z_d' + k_hat z_d + alpha (z' - z_d') + beta (z - z_d)      (18)

and by its two halves, the feedforward law (20) (``alpha = beta = 0``) and the
feedback law (21) (``m_hat = d_hat = k_hat = 0``).  Each is fitted by the least
squares problem (19), ``min ||b - A x||`` with rows
``a(t) = [z_d'', z_d', z_d, z' - z_d', z - z_d]``, solved as a QP with proxsuite so
that ``--fix k_hat=0`` (the paper's Table I setting) and optional bounds are
constraints of the same problem.  With ``--plant m=..,d=..,k=..`` each identified
law drives plant (1) (``u = 0``) along the recorded ``z_d`` from the recorded initial
state and is scored by the paper's correlation ``r = sum z z_model / sqrt(sum z^2
sum z_model^2)`` (``r_m``, ``r_ff``, ``r_fb``).

CSV input (header row, comma separated, any column order, extra columns ignored)
--------------------------------------------------------------------------------
``t``
    time [s], strictly increasing; the sampling period need not be constant
    (the paper: "the sampling period was not fixed").
``z``, ``z_d``, ``v``
    measured position, intended (reference) position, human force.
``zdot``, ``zdot_d``, ``zddot_d`` (optional)
    velocities and the reference acceleration.  When absent they are computed:
    ``z_d`` derivatives from a least-squares sinusoid fit ``c + a sin(w t) + b cos(w t)``
    when that fit is exact to :data:`SINE_RTOL` (a computed reference such as (22)),
    otherwise, like ``zdot``, by local polynomial differentiation
    (:func:`local_poly_derivatives`, a Savitzky-Golay filter generalised to
    non-uniform samples, written with numpy).

Hand-written numerics (numpy): the CSV reader, the local polynomial
differentiation, the sinusoid fit (golden-section search on the frequency), the
standard errors from the LS covariance and the correlation.  The constrained
least squares is proxsuite's dense QP; the validation simulations are CasADi's
CVODES integrator.

Examples
--------
>>> ident = identify_human(load_human_data("human.csv"), fix={"k_hat": 0.0},
...                        plant={"m": 2.0, "d": 10.0, "k": 0.0})   # doctest: +SKIP
>>> ident.accepted   # doctest: +SKIP

The command ``cpgdesign identify human`` (:mod:`cpgdesign.cli.commands.identify`) writes
``identified.json`` and ``human.toml`` from it.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.documents.base import cpgdesign_version, json_safe

__all__ = [
    "HUMAN_PARAMS",
    "HUMAN_COLUMNS",
    "HUMAN_OPTIONAL_COLUMNS",
    "PLANT_KEYS",
    "SINE_RTOL",
    "IdentifyOptions",
    "LSQFit",
    "SineFit",
    "HumanData",
    "HumanIdentification",
    "parse_assignments",
    "read_csv",
    "local_poly_derivatives",
    "fit_sinusoid",
    "constrained_lstsq",
    "load_human_data",
    "simulate_plant",
    "correlation",
    "identify_human",
    "human_toml",

]

#: Parameters of the mixed model (18), in the order of the regressor a(t) of (19).
HUMAN_PARAMS = ("m_hat", "d_hat", "k_hat", "alpha", "beta")
#: Parameters of each model: mixed (18), feedforward (20), feedback (21).
MODEL_PARAMS = {"mixed": HUMAN_PARAMS, "feedforward": HUMAN_PARAMS[:3], "feedback": HUMAN_PARAMS[3:]}
#: Required columns of a human CSV.
HUMAN_COLUMNS = ("t", "z", "z_d", "v")
#: Optional columns (computed when absent).
HUMAN_OPTIONAL_COLUMNS = ("zdot", "zdot_d", "zddot_d")
#: Keys of ``--plant``.
PLANT_KEYS = ("m", "d", "k")
#: A sinusoid fit of z_d is used for its derivatives when its RMS residual is below this fraction of z_d's RMS.
SINE_RTOL = 1e-3
#: Fewest data rows accepted (the local polynomial window and the 5-parameter fit need more).
MIN_ROWS = 20


@dataclass(frozen=True)
class IdentifyOptions:
    """Settings of the human identification.

    Attributes
    ----------
    r2_min : float
        Smallest R^2 of the mixed model (18) that is accepted (exit 0).
    r_min : float
        Smallest correlation r_m of the mixed model accepted when ``--plant`` is given.
    cond_max : float
        Largest condition number of the column-scaled regressor matrix of the free
        parameters; above it the fit is reported as not identifiable.
    window : float or None
        Local polynomial window [s] (full width) for derivatives; default 1/20 of the
        dominant period of z_d (sinusoid fit) or 21 samples, whichever is wider.
    degree : int
        Local polynomial degree (3: exact for cubics, first and second derivatives).
    rtol : float
        CVODES relative tolerance of the validation simulations.
    """

    r2_min: float = 0.9
    r_min: float = 0.9
    cond_max: float = 1e8
    window: float | None = None
    degree: int = 3
    rtol: float = 1e-8

    def __post_init__(self):
        if not 0 < self.r2_min <= 1 or not -1 <= self.r_min <= 1:
            raise SpecError("identify options: r2_min must be in (0, 1] and r_min in [-1, 1]")
        if self.window is not None and not self.window > 0:
            raise SpecError(f"identify options: window must be > 0 (got {self.window})")
        if self.degree < 2:
            raise SpecError(f"identify options: degree must be >= 2 (got {self.degree})")


# --------------------------------------------------------------------------- option parsing


def parse_assignments(text: str, allowed: Sequence[str], option: str = "--fix") -> dict[str, float]:
    """Parse ``name=value[,name=value...]`` (e.g. ``--fix k_hat=0`` or ``--plant m=2,d=10,k=0``).

    Parameters
    ----------
    text : str
        The option's argument.
    allowed : sequence of str
        Names that may appear.
    option : str
        Option name used in error messages.

    Returns
    -------
    dict
        name -> float, in the order given.

    Raises
    ------
    SpecError
        One line naming the option: empty item, no ``=``, unknown or repeated name,
        value not a finite number.
    """
    out: dict[str, float] = {}
    if not text or not text.strip():
        raise SpecError(f"{option}: expected name=value[,name=value...] (got an empty string)")
    for item in text.split(","):
        item = item.strip()
        if "=" not in item:
            raise SpecError(f"{option}: expected name=value, got {item!r}")
        name, _, value = (s.strip() for s in item.partition("="))
        if name not in allowed:
            raise SpecError(f"{option}: unknown name {name!r} (allowed: {', '.join(allowed)})")
        if name in out:
            raise SpecError(f"{option}: {name} given twice")
        try:
            x = float(value)
        except ValueError:
            raise SpecError(f"{option}: {name}={value!r} is not a number") from None
        if not math.isfinite(x):
            raise SpecError(f"{option}: {name}={value} is not finite")
        out[name] = x
    return out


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


# --------------------------------------------------------------------------- CSV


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
        for the first data row; the header is line 1 of the file): unreadable file,
        missing column, duplicate column, short row, non-numeric or non-finite value,
        non-increasing time, too few rows.
    """
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise SpecError(f"{path}: cannot read ({exc.strerror})") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise SpecError(f"{path}: not a CSV text file ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise SpecError(f"{path}: empty file (expected a header row with columns {', '.join(required)})")
    header = [h.strip() for h in rows[0]]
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
    idx = {c: header.index(c) for c in wanted}
    data = rows[1:]
    if len(data) < min_rows:
        raise SpecError(f"{path}: {len(data)} data rows; at least {min_rows} are needed")
    out = {c: np.empty(len(data)) for c in wanted}
    for i, row in enumerate(data, start=1):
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
            out[c][i - 1] = x
    if "t" in out:
        dt = np.diff(out["t"])
        bad = np.flatnonzero(dt <= 0)
        if bad.size:
            i = int(bad[0]) + 2
            raise SpecError(f"{path}: row {i}, column 't': time does not increase "
                            f"(t = {out['t'][i - 1]!r} after {out['t'][i - 2]!r})")
    return out


# --------------------------------------------------------------------------- derivatives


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
    n = t.size
    w = 2 * half + 1
    if w > n:
        raise SpecError(f"local polynomial window of {w} samples is longer than the record ({n} samples)")
    if w < degree + 1:
        raise SpecError(f"local polynomial window of {w} samples is too short for degree {degree}")
    start = np.clip(np.arange(n) - half, 0, n - w)
    rows = start[:, None] + np.arange(w)[None, :]
    dt = t[rows] - t[:, None]
    scale = np.max(np.abs(dt), axis=1, keepdims=True)
    s = dt / scale
    V = s[:, :, None] ** np.arange(degree + 1)[None, None, :]
    coef = np.einsum("nkw,nw->nk", np.linalg.pinv(V), y[rows])
    sc = scale[:, 0]
    return coef[:, 1] / sc, 2.0 * coef[:, 2] / sc**2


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


# --------------------------------------------------------------------------- constrained least squares


@dataclass
class LSQFit:
    """A least-squares fit ``b ~ A x`` with some coordinates fixed or bounded.

    Attributes
    ----------
    names : tuple of str
    x : ndarray
        Estimate (fixed coordinates hold their values exactly).
    stderr : ndarray
        Standard errors from the LS covariance ``s^2 (A_f^T A_f)^-1`` of the free
        coordinates (``nan`` for fixed ones, ones at an active bound, and all of
        them when the fit is not identifiable).
    rms : float
        RMS of the residual ``b - A x``.
    r2 : float
        ``1 - RSS / sum (b - mean b)^2``.
    condition : float
        Condition number of the column-scaled matrix of the free coordinates.
    identifiable : bool
        ``condition`` below the limit and no zero column among the free coordinates.
    dof : int
        ``n - (number of free coordinates)``.
    status : str
        proxsuite's solver status.
    eq_residual : float
        proxsuite's primal residual (equalities and bounds) before the fixed
        coordinates are set to their values.
    """

    names: tuple
    x: np.ndarray
    stderr: np.ndarray
    rms: float
    r2: float
    condition: float
    identifiable: bool
    dof: int
    status: str
    eq_residual: float
    fixed: dict = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        """name -> estimate."""
        return {n: float(v) for n, v in zip(self.names, self.x)}

    def to_dict(self) -> dict:
        """JSON form of the fit statistics."""
        se = {n: (None if not math.isfinite(s) else float(s)) for n, s in zip(self.names, self.stderr)}
        return {"rms": self.rms, "r2": self.r2, "stderr": se, "condition": self.condition,
                "identifiable": self.identifiable, "dof": self.dof, "solver": f"proxsuite {self.status}",
                "constraint_residual": self.eq_residual, "fixed": dict(self.fixed)}


def constrained_lstsq(A: np.ndarray, b: np.ndarray, names: Sequence[str], fix: Mapping[str, float] | None = None,
                      lower: Mapping[str, float] | None = None, upper: Mapping[str, float] | None = None,
                      cond_max: float = 1e8) -> LSQFit:
    """Solve ``min ||b - A x||`` with ``x_j = fix_j`` and ``lower_j <= x_j <= upper_j`` as a proxsuite dense QP.

    The columns are scaled to unit norm first (``x = S y``), the QP is
    ``min 1/2 y^T (A S)^T (A S) y - b^T A S y`` with the fixes as equalities and the
    bounds as inequalities.  After the solve the fixed coordinates are set to their
    values and bounded ones clipped to their bounds (each constraint is on one
    coordinate, so this moves x by at most proxsuite's residual, which is
    reported).  Standard errors come from the LS
    covariance of the free coordinates (hand-written with numpy SVD); they ignore
    active bounds (reported as ``nan`` there).

    Parameters
    ----------
    A : ndarray, shape (n, p)
    b : ndarray, shape (n,)
    names : sequence of str, length p
    fix, lower, upper : mapping name -> float, optional
    cond_max : float
        Identifiability limit on the condition number.

    Returns
    -------
    LSQFit

    Raises
    ------
    SpecError
        A fixed or bounded name is not a parameter of this model, or the bounds are empty.
    NumericalError
        proxsuite did not solve the QP.
    """
    import proxsuite

    names = tuple(names)
    fix, lower, upper = dict(fix or {}), dict(lower or {}), dict(upper or {})
    for what, d in (("fix", fix), ("lower", lower), ("upper", upper)):
        for k in d:
            if k not in names:
                raise SpecError(f"{what}: {k} is not a parameter of this model ({', '.join(names)})")
    n, p = A.shape
    norms = np.linalg.norm(A, axis=0)
    S = np.where(norms > 0, 1.0 / np.where(norms > 0, norms, 1.0), 1.0)
    As = A * S
    H = As.T @ As
    g = -(As.T @ b)
    fidx = [names.index(k) for k in fix]
    Aeq = np.zeros((len(fidx), p))
    beq = np.zeros(len(fidx))
    for r, (j, k) in enumerate(zip(fidx, fix)):
        Aeq[r, j] = 1.0
        beq[r] = fix[k] / S[j]
    bnames = [k for k in names if (k in lower or k in upper) and k not in fix]
    C = np.zeros((len(bnames), p))
    lo = np.full(len(bnames), -np.inf)
    hi = np.full(len(bnames), np.inf)
    for r, k in enumerate(bnames):
        j = names.index(k)
        C[r, j] = 1.0
        if k in lower:
            lo[r] = lower[k] / S[j]
        if k in upper:
            hi[r] = upper[k] / S[j]
        if lo[r] > hi[r]:
            raise SpecError(f"bounds: lower > upper for {k}")
    # Zero columns with no fix would make H singular in that coordinate: proxsuite
    # still returns a (minimum-change) solution; identifiability reports it.
    # A (near) singular H (collinear regressors) can stall proxsuite: then retry
    # with a Tikhonov term 1e-10 I on the unit-norm columns (a minimum-norm-like
    # solution); identifiability below reports the collinearity either way.
    for reg in (0.0, 1e-10):
        qp = proxsuite.proxqp.dense.QP(p, len(fidx), len(bnames))
        qp.settings.eps_abs = 1e-12
        qp.settings.eps_rel = 0.0
        qp.settings.max_iter = 10000
        qp.init(H + reg * np.eye(p), g, Aeq if fidx else None, beq if fidx else None, C if bnames else None,
                lo if bnames else None, hi if bnames else None)
        qp.solve()
        if qp.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
            break
    status = str(qp.results.info.status).rsplit(".", 1)[-1]
    if qp.results.info.status != proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED:
        raise NumericalError(f"least squares QP not solved by proxsuite ({status}); check the data for "
                             f"constant or collinear columns, or fix more parameters")
    x = qp.results.x * S
    eq_res = float(qp.results.info.pri_res)
    for j, k in zip(fidx, fix):
        x[j] = fix[k]
    for k in bnames:                   # bounds hold exactly too (proxsuite meets them to eps_abs)
        j = names.index(k)
        x[j] = min(max(x[j], lower.get(k, -np.inf)), upper.get(k, np.inf))
    r = b - A @ x
    rss = float(r @ r)
    tss = float(np.sum((b - b.mean()) ** 2))
    active = set()
    for k in bnames:
        j = names.index(k)
        tol = 1e-9 * max(1.0, abs(x[j]))
        if (k in lower and x[j] - lower[k] <= tol) or (k in upper and upper[k] - x[j] <= tol):
            active.add(j)
    free = [j for j in range(p) if j not in fidx and j not in active]
    stderr = np.full(p, np.nan)
    cond = 1.0
    ident = True
    if free:
        Af = As[:, free]
        _, sv, Vt = np.linalg.svd(Af, full_matrices=False)
        cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
        ident = bool(cond < cond_max and np.all(norms[free] > 0))
        dof = n - len(free)
        if dof > 0 and ident:
            # cov = s^2 (Af^T Af)^-1 = s^2 V diag(1/sv^2) V^T in the scaled coordinates
            var_s = (rss / dof) * np.sum((Vt / sv[:, None]) ** 2, axis=0)
            stderr[free] = np.sqrt(var_s) * S[free]
    dof = n - len(free)
    return LSQFit(names=names, x=x, stderr=stderr, rms=math.sqrt(rss / n), r2=1 - rss / tss if tss > 0 else math.nan,
                  condition=cond, identifiable=ident, dof=dof, status=status, eq_residual=eq_res,
                  fixed={k: float(v) for k, v in fix.items()})


# --------------------------------------------------------------------------- data


@dataclass(frozen=True)
class HumanData:
    """A human record with all regressor signals of (19).

    Attributes
    ----------
    t, z, zdot, z_d, zdot_d, zddot_d, v : ndarray
    source : str
        File name.
    columns : dict
        Column name -> "csv" or how it was computed.
    sine : SineFit or None
        Sinusoid fit of z_d (used for its derivatives when ``rel_residual`` < :data:`SINE_RTOL`).
    """

    t: np.ndarray
    z: np.ndarray
    zdot: np.ndarray
    z_d: np.ndarray
    zdot_d: np.ndarray
    zddot_d: np.ndarray
    v: np.ndarray
    source: str
    columns: dict
    sine: SineFit | None

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.t.size

    def regressors(self) -> np.ndarray:
        """Rows ``a(t) = [z_d'', z_d', z_d, z' - z_d', z - z_d]`` of (19)."""
        return np.column_stack([self.zddot_d, self.zdot_d, self.z_d, self.zdot - self.zdot_d, self.z - self.z_d])

    def sampling(self) -> dict:
        """Sampling summary (first and last time, smallest, median and largest step)."""
        dt = np.diff(self.t)
        return {"t0": float(self.t[0]), "t_end": float(self.t[-1]), "dt_min": float(dt.min()),
                "dt_median": float(np.median(dt)), "dt_max": float(dt.max()),
                "uniform": bool(dt.max() - dt.min() <= 1e-9 * np.median(dt))}


def _half_window(t: np.ndarray, window: float | None, period: float | None, degree: int) -> int:
    dt = float(np.median(np.diff(t)))
    if window is None:
        window = period / 20 if period else 0.0
    half = max(int(round(0.5 * window / dt)), 10, degree)
    return min(half, (t.size - 1) // 2)


def load_human_data(path: str | Path, options: IdentifyOptions | None = None) -> HumanData:
    """Read a human CSV (columns of the module notes) and compute missing derivatives.

    Raises
    ------
    SpecError
        Bad file (see :func:`read_csv`).
    """
    options = options or IdentifyOptions()
    cols = read_csv(path, HUMAN_COLUMNS, HUMAN_OPTIONAL_COLUMNS)
    t = cols["t"]
    how = {c: "csv" for c in cols}
    sine = fit_sinusoid(t, cols["z_d"])
    exact = sine is not None and sine.rel_residual < SINE_RTOL
    half = _half_window(t, options.window, 2 * np.pi / sine.omega if sine else None, options.degree)
    poly = f"local degree-{options.degree} polynomial over {2 * half + 1} samples"
    need_d = [c for c in ("zdot_d", "zddot_d") if c not in cols]
    if need_d:
        if exact:
            d1, d2 = sine(t, 1), sine(t, 2)
            src = (f"sinusoid fit of z_d (omega = {sine.omega:.6g} rad/s, amplitude = {sine.amplitude:.6g}, "
                   f"relative residual {sine.rel_residual:.2g})")
        else:
            d1, d2 = local_poly_derivatives(t, cols["z_d"], half, options.degree)
            src = poly
        if "zdot_d" not in cols:
            cols["zdot_d"], how["zdot_d"] = d1, src
        if "zddot_d" not in cols:
            cols["zddot_d"], how["zddot_d"] = d2, src
    if "zdot" not in cols:
        cols["zdot"], _ = local_poly_derivatives(t, cols["z"], half, options.degree)
        how["zdot"] = poly
    return HumanData(t=t, z=cols["z"], zdot=cols["zdot"], z_d=cols["z_d"], zdot_d=cols["zdot_d"],
                     zddot_d=cols["zddot_d"], v=cols["v"], source=str(path), columns=how, sine=sine)


# --------------------------------------------------------------------------- validation by simulation


def simulate_plant(data: HumanData, plant: Mapping[str, float], theta: Sequence[float],
                   rtol: float = 1e-9) -> np.ndarray:
    """Position of plant (1), ``m z'' + d z' + k z = v`` (``u = 0``), driven by a human law along ``z_d``.

    ``v = theta . [z_d'', z_d', z_d, z' - z_d', z - z_d]`` with the recorded reference
    signals taken piecewise constant on each sampling interval at their interval
    means (second-order accurate in the step), from the recorded initial state
    ``(z(t0), z'(t0))``; CasADi CVODES, output at the recorded times.

    Returns
    -------
    ndarray, shape (n,)
        Model position at the recorded times (``nan`` from where the simulation failed).
    """
    import casadi as ca

    x = ca.SX.sym("x", 2)
    w = ca.SX.sym("w", 3)          # z_d'', z_d', z_d
    p = ca.SX.sym("p", 8)          # m, d, k, theta (5)
    z, zd = x[0], x[1]
    v = p[3] * w[0] + p[4] * w[1] + p[5] * w[2] + p[6] * (zd - w[1]) + p[7] * (z - w[2])
    ode = ca.vertcat(zd, (v - p[1] * zd - p[2] * z) / p[0])
    t = data.t
    sig = np.vstack([data.zddot_d, data.zdot_d, data.z_d])
    wmid = 0.5 * (sig[:, 1:] + sig[:, :-1])
    pv = [plant["m"], plant["d"], plant["k"], *map(float, theta)]
    # CVODES sometimes fails its error test on a fast-diverging loop at tight
    # tolerances: retry once 100 times looser before reporting a failure.
    for tol in (rtol, 100 * rtol):
        F = ca.integrator("identify_validation", "cvodes", {"x": x, "u": w, "p": p, "ode": ode}, float(t[0]),
                          t[1:].tolist(), {"abstol": tol, "reltol": tol, "max_num_steps": 100000,
                                           "disable_internal_warnings": True})
        try:
            res = F(x0=[data.z[0], data.zdot[0]], p=pv, u=wmid)
        except RuntimeError:
            continue
        return np.concatenate([[data.z[0]], np.array(res["xf"])[0]])
    return np.full(t.size, np.nan)


def correlation(z: np.ndarray, zm: np.ndarray) -> float | None:
    """The paper's correlation ``sum z zm / sqrt(sum z^2 sum zm^2)`` (None if zm is not finite)."""
    if not np.all(np.isfinite(zm)):
        return None
    sz, sm = np.max(np.abs(z)), np.max(np.abs(zm))
    if sz == 0 or sm == 0:
        return None
    a, b = z / sz, zm / sm                     # scale first: a diverged model reaches 1e150
    return float(a @ b) / math.sqrt(float(a @ a) * float(b @ b))


# --------------------------------------------------------------------------- identification


@dataclass
class HumanIdentification:
    """Result of :func:`identify_human`: the three models, their fits and the validation.

    Attributes
    ----------
    data : HumanData
    fits : dict
        ``"mixed"``, ``"feedforward"``, ``"feedback"`` -> :class:`LSQFit`.
    plant : dict or None
        ``--plant`` values (m, d, k).
    r : dict
        ``"r_m"``, ``"r_ff"``, ``"r_fb"`` -> correlation (None without a plant or when a simulation failed).
    eq16 : dict
        ``d_alpha = d - alpha``, ``k_beta = k - beta``, ``holds``, ``plant_source``.
    omega_n : float or None
        ``sqrt((k - beta) / m)`` of the closed loop the mixed model sets (None if ``k - beta <= 0``).
    accepted : bool
    failed : list of str
        Reasons when not accepted.
    """

    data: HumanData
    fits: dict
    plant: dict | None
    r: dict
    eq16: dict
    omega_n: float | None
    accepted: bool
    failed: list
    options: IdentifyOptions

    def model(self, name: str) -> dict:
        """The identified.json object for a model (docs/commands.md): keys ``m_hat, d_hat, k_hat, alpha, beta`` (None if not in the model)."""
        vals = self.fits[name].values()
        return {k: vals.get(k) for k in HUMAN_PARAMS}

    def to_dict(self) -> dict:
        """``identified.json``."""

        d = self.data
        doc = {"kind": "human", "source": d.source, "n_samples": d.n,
               "columns": {"used": list(HUMAN_COLUMNS) + [c for c in HUMAN_OPTIONAL_COLUMNS if d.columns[c] == "csv"],
                           "derived": {c: how for c, how in d.columns.items() if how != "csv"}},
               "sampling": d.sampling()}
        for name in MODEL_PARAMS:
            doc[name] = self.model(name)
        doc["fit"] = {name: f.to_dict() for name, f in self.fits.items()}
        doc["plant"] = self.plant
        doc["validation"] = {**self.r, "initial_state": [float(d.z[0]), float(d.zdot[0])],
                             "method": "each model drives plant (1) along the recorded z_d (CVODES); "
                                       "r = sum z z_model / sqrt(sum z^2 sum z_model^2)"}
        doc["eq16"] = self.eq16
        doc["omega_n"] = self.omega_n
        doc["omega_d"] = d.sine.omega if d.sine and d.sine.rel_residual < SINE_RTOL else None
        doc["accepted"] = self.accepted
        doc["failed"] = list(self.failed)
        doc["thresholds"] = {"r2_min": self.options.r2_min, "r_min": self.options.r_min,
                             "cond_max": self.options.cond_max}
        doc["tool"] = {"name": "cpgdesign", "version": cpgdesign_version()}
        return json_safe(doc)


def _eq16(mixed: dict, plant: dict | None) -> tuple[dict, float | None]:
    if plant is not None:
        m, d, k, src = plant["m"], plant["d"], plant["k"], "--plant"
    else:
        m, d, k, src = mixed["m_hat"], mixed["d_hat"], mixed["k_hat"], "human internal model (m_hat, d_hat, k_hat)"
    d_alpha, k_beta = d - mixed["alpha"], k - mixed["beta"]
    wn = math.sqrt(k_beta / m) if k_beta > 0 and m > 0 else None
    return ({"d_alpha": d_alpha, "k_beta": k_beta, "holds": bool(d_alpha > 0 and k_beta > 0),
             "plant_source": src, "m": m, "d": d, "k": k}, wn)


def identify_human(data: HumanData, fix: Mapping[str, float] | None = None, plant: Mapping[str, float] | None = None,
                   options: IdentifyOptions | None = None, lower: Mapping[str, float] | None = None,
                   upper: Mapping[str, float] | None = None) -> HumanIdentification:
    """Fit the mixed (18), feedforward (20) and feedback (21) models by (19); validate with a plant.

    Parameters
    ----------
    data : HumanData
    fix : mapping, optional
        Parameters held at given values (e.g. ``{"k_hat": 0.0}``, Table I); each
        applies to the models that have the parameter.
    plant : mapping, optional
        ``m, d, k`` of plant (1) for the correlations r_m, r_ff, r_fb and condition (16).
        Without it (16) is evaluated on the human's internal model (m_hat, d_hat, k_hat).
    options : IdentifyOptions, optional
    lower, upper : mapping, optional
        Bounds (e.g. ``lower={"m_hat": 0.0}``), constraints of the QP.

    Returns
    -------
    HumanIdentification
    """
    options = options or IdentifyOptions()
    fix = dict(fix or {})
    for k in fix:
        if k not in HUMAN_PARAMS:
            raise SpecError(f"--fix: unknown name {k!r} (allowed: {', '.join(HUMAN_PARAMS)})")
    plant = _check_plant(plant)
    A, b = data.regressors(), data.v
    fits = {}
    for name, params in MODEL_PARAMS.items():
        cols = [HUMAN_PARAMS.index(p) for p in params]
        sub = lambda d: {k: v for k, v in (d or {}).items() if k in params}  # noqa: E731
        fits[name] = constrained_lstsq(A[:, cols], b, params, fix=sub(fix), lower=sub(lower), upper=sub(upper),
                                       cond_max=options.cond_max)
    mixed = {k: float(v) for k, v in fits["mixed"].values().items()}
    eq16, wn = _eq16(mixed, plant)
    r = {"r_m": None, "r_ff": None, "r_fb": None}
    if plant is not None:
        for key, name in (("r_m", "mixed"), ("r_ff", "feedforward"), ("r_fb", "feedback")):
            vals = fits[name].values()
            theta = [vals.get(k, 0.0) for k in HUMAN_PARAMS]
            r[key] = correlation(data.z, simulate_plant(data, plant, theta, options.rtol))
    failed = []
    fm = fits["mixed"]
    if not fm.identifiable:
        failed.append(f"mixed model not identifiable: regressor condition number {fm.condition:.3g} >= "
                      f"{options.cond_max:g} (for a sinusoidal z_d, z_d'' and z_d are collinear: try --fix k_hat=0)")
    if not fm.r2 >= options.r2_min:
        failed.append(f"mixed model R^2 = {fm.r2:.4g} < {options.r2_min:g}")
    if not eq16["holds"]:
        failed.append(f"eq16 fails with {eq16['plant_source']}: d - alpha = {eq16['d_alpha']:.4g}, "
                      f"k - beta = {eq16['k_beta']:.4g} (both must be > 0)")
    if plant is not None and not (r["r_m"] is not None and r["r_m"] >= options.r_min):
        rm = "undefined (simulation failed)" if r["r_m"] is None else f"{r['r_m']:.4g}"
        failed.append(f"r_m = {rm} < {options.r_min:g}")
    return HumanIdentification(data=data, fits=fits, plant=plant, r=r, eq16=eq16, omega_n=wn,
                               accepted=not failed, failed=failed, options=options)


def human_toml(ident: HumanIdentification) -> str:
    """``human.toml``: a ``[human]`` table (alpha, beta of the mixed model) to paste into a spec for ``rio design``."""
    mixed = ident.model("mixed")
    d = ident.data
    lines = [f"# Human motor control (6) identified from {d.source} by cpgdesign identify human:",
             "# mixed model (18) fitted by least squares (19); v = v_d + alpha (z' - z_d') + beta (z - z_d).",
             f"# m_hat = {mixed['m_hat']:.6g}, d_hat = {mixed['d_hat']:.6g}, k_hat = {mixed['k_hat']:.6g}; "
             f"R^2 = {ident.fits['mixed'].r2:.4g}; eq16 {'holds' if ident.eq16['holds'] else 'FAILS'} "
             f"({ident.eq16['plant_source']})",
             "[human]", f"alpha = {mixed['alpha']!r}", f"beta = {mixed['beta']!r}"]
    if d.sine is not None and d.sine.rel_residual < SINE_RTOL:
        amp, ph = float(d.sine.amplitude), float(d.sine.phase)
        lines += ["", "# The recorded z_d as a [target] (eq. 2) if you need one:",
                  "# [target]", f"# amplitude = {amp!r}", f"# omega = {float(d.sine.omega)!r}"]
        if abs(ph) > 1e-6:
            lines.append(f"# phase = {ph!r}")
    return "\n".join(lines) + "\n"


