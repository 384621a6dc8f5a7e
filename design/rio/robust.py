"""Robust to the person: closed-loop stability of a fixed RIO design over a box of humans and loads.

A design is certified for one human ``(alpha, beta)`` and one plant ``(m, d, k)``.  For the
controller as designed (its ``g, h, mu, varpi`` fixed), :func:`robust_check` asks whether
the loop (14) stays stable over a box of ``alpha, beta, m, d, k, omega``
(:data:`ROBUST_NAMES`), two ways:

Floquet multipliers on a refined grid (they decide, as the design does)
    ``n`` points per boxed parameter, end points included (so every corner of the box is a
    grid point), then :data:`REFINE_LEVELS` rounds of refinement: the grid cells around the
    :data:`REFINE_CELLS` worst points are evaluated on a ``REFINE_POINTS``-per-axis sub-grid
    (where the loop is closest to losing stability); between neighbouring grid points of
    different verdict the boundary is located by bisection.  The orbit ``x_d`` of (10) does
    not depend on the human or the plant, so it is computed once (once per grid value of
    ``omega`` when ``omega`` is boxed), and the monodromies of all points go through the compiled
    batches of :func:`cpgdesign.design.analysis.rio_batch.floquet_max_batch`.
    Certified when every evaluated point has ``floquet_max + tol < 1``, ``tol`` the design's
    ``floquet_tolerance``.  A refined grid, not a proof: it can miss an instability between
    its points narrower than the grid spacing.
the averaged Routh conditions (28) by interval arithmetic (a proof)
    the first column of the Routh array of the averaged polynomial (27), derived by CasADi
    (:func:`cpgdesign.design.analysis.averaging.averaged_model`) and translated to SymPy, is
    evaluated in interval arithmetic (``mpmath.iv``) over the box with branch and bound:
    a sub-box where every entry's interval is positive is proved Hurwitz; one where an entry
    is negative throughout is a counterexample; others are split along their widest
    (relative) side, up to :data:`ROUTH_MAX_BOXES` sub-boxes.  ``zeta`` is the design
    orbit's (it does not depend on the human or the plant); with ``omega`` boxed, ``zeta``
    moves with the orbit and the conditions are checked on the grid only (``method`` says so).

The intervals
    For each boxed parameter with the others at the design's values, the interval around the
    design's value on which the loop stays Floquet-stable (``floquet_max < 1``): found by
    stepping outward (doubling the step) until the loop is unstable or a search limit is
    reached (:data:`SEARCH_SCALE` x the design's scale; a physical limit for ``m`` and
    ``omega``, which must stay positive), then bisection to :data:`INTERVAL_RTOL` relative.
    An end at the search limit is reported as such (``open_ends``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from itertools import product

import numpy as np

from cpgdesign.design.documents.design import RIODesignDocument
from cpgdesign.design.errors import SpecError
from cpgdesign.design.analysis.rio_batch import floquet_max_batch
from cpgdesign.design.rio.robust_routh import ROUTH_MAX_BOXES, _routh_grid_counterexample, routh_interval_proof
from cpgdesign.design.spec.parse import UNCERTAIN_NAMES

__all__ = ["ROBUST_NAMES", "RobustResult", "robust_check", "floquet_batch",
           "routh_interval_proof", "human_limits", "INTERVAL_RTOL", "MAX_POINTS", "ROUTH_MAX_BOXES"]

#: The parameters a box may hold (CONTRACT: alpha, beta, m, d, k, omega).
ROBUST_NAMES = UNCERTAIN_NAMES

#: Relative accuracy of the stability intervals.
INTERVAL_RTOL = 1e-4

#: The outward search of an interval stops at the design's value +- this x max(|value|, 1).
SEARCH_SCALE = 1000.0

#: Most grid points of one check (``n`` to the number of boxed parameters).
MAX_POINTS = 250_000

#: Refinement rounds, cells refined per round, and sub-grid points per axis of a refined cell.
REFINE_LEVELS = 2
REFINE_CELLS = 4
REFINE_POINTS = 5

#: Bisection steps locating the boundary between neighbouring grid points of different verdict.
BOUNDARY_STEPS = 12


def _orbit(doc, omega: float):
    """The orbit ``x_d`` of (10) at ``omega``, or None where (10) has no periodic solution found."""
    from cpgdesign.design.analysis.orbit import rio_orbit
    from cpgdesign.design.errors import NumericalError

    p = doc.params
    try:
        return rio_orbit(p.h, p.mu, p.varpi, doc.target.amplitude, omega, steps=doc.orbit.steps)
    except NumericalError:
        return None


def floquet_batch(doc, points: dict, orbits: dict | None = None) -> np.ndarray:
    """``floquet_max`` of (14) for the design's controller at many ``(alpha, beta, m, d, k, omega)``.

    The monodromies go through the atlas's compiled batch
    (:func:`cpgdesign.design.analysis.rio_batch.floquet_max_batch`), the one evaluator of ``rio grid``,
    ``rio robust`` and ``rio atlas``.

    Parameters
    ----------
    doc : RIODesignDocument
    points : dict of str to array_like
        Values per name of :data:`ROBUST_NAMES` (missing names: the design's), all of one length.
    orbits : dict, optional
        Cache ``omega -> RIOOrbit`` (filled as needed).

    Returns
    -------
    ndarray
        ``floquet_max`` per point (``inf`` where the monodromy is not finite or, for a boxed
        ``omega``, where (10) has no periodic solution).
    """
    base = design_point(doc)
    cols = {k: np.atleast_1d(np.asarray(points.get(k, base[k]), dtype=float)) for k in ROBUST_NAMES}
    N = max(v.size for v in cols.values())
    cols = {k: np.broadcast_to(v, (N,)) for k, v in cols.items()}
    orbits = {} if orbits is None else orbits
    out = np.full(N, np.inf)
    p = doc.params
    for w in np.unique(cols["omega"]):
        sel = np.nonzero(cols["omega"] == w)[0]
        if float(w) not in orbits:
            orbits[float(w)] = _orbit(doc, float(w))
        orb = orbits[float(w)]
        if orb is None:
            continue  # no orbit x_d: nothing is certified there (floquet_max inf)
        loop = dict(h=orb.h, mu=orb.mu, varpi=orb.varpi, a=orb.a, omega=orb.omega, g=p.g,
                    **{k: cols[k][sel] for k in ("m", "d", "k", "alpha", "beta")})
        out[sel] = floquet_max_batch(np.repeat(np.asarray(orb.x0, dtype=float)[:, None], sel.size, axis=1),
                                     np.full(sel.size, orb.period), loop, orb.steps)
    return out


def design_point(doc) -> dict:
    """The design's ``alpha, beta, m, d, k, omega``."""
    return {"alpha": float(doc.human.alpha), "beta": float(doc.human.beta), "m": float(doc.plant.m),
            "d": float(doc.plant.d), "k": float(doc.plant.k), "omega": float(doc.target.omega)}


# ----------------------------------------------------------------------------- the check
@dataclass(frozen=True)
class RobustResult:
    """The robust check of one design over one box (module notes).

    Attributes
    ----------
    certified : bool
    method : str
        What was checked and how; which part is a proof and which a refined grid.
    worst : dict
        ``point`` ({name: value}) and ``floquet_max`` of the worst evaluated point.
    intervals : dict of str to [float, float]
        Per boxed parameter (the others at the design's values): the Floquet-stable interval.
    open_ends : dict of str to list of str
        Interval ends that are the search limit, not a stability boundary.
    box : dict of str to (float, float)
    design : dict
        The design's values of :data:`ROBUST_NAMES`.
    tolerance : float
        The Floquet tolerance of the certificate (the design's).
    grid : dict of str to ndarray
        The regular grid's axes.
    floquet_grid : ndarray
        ``floquet_max`` on the regular grid (axes in ``box`` order).
    points : ndarray (P, len(box))
        Every evaluated point (grid, refinement, boundary), with ``floquet_points``.
    floquet_points : ndarray (P,)
    boundary : ndarray (B, len(box))
        Boundary points located between grid neighbours of different verdict.
    routh : dict
        The interval proof's result (:func:`routh_interval_proof`), or the grid check with
        ``omega`` boxed.
    timings : dict
    subjects : list of dict
        Listed subjects (``{"name", "point"}`` each, as given to :func:`robust_check`) with their ``floquet_max``, ``stable`` and
        ``inside`` (within the box); reported, not part of ``certified``.
    """

    certified: bool
    method: str
    worst: dict
    intervals: dict
    open_ends: dict
    box: dict
    design: dict
    tolerance: float
    grid: dict
    floquet_grid: np.ndarray
    points: np.ndarray
    floquet_points: np.ndarray
    boundary: np.ndarray
    routh: dict
    timings: dict = field(default_factory=dict)
    subjects: list = field(default_factory=list)

    @property
    def names(self) -> tuple:
        """The boxed parameters, in box order."""
        return tuple(self.box)


def _grid_points(axes: list) -> np.ndarray:
    return np.array(list(product(*axes)), dtype=float).reshape(-1, len(axes))


def _evaluate(doc, names, pts, orbits) -> np.ndarray:
    return floquet_batch(doc, {k: pts[:, i] for i, k in enumerate(names)}, orbits)


def _refine(doc, names, axes, pts, fm, orbits):
    """Sub-grids in the cells around the worst points (module notes)."""
    steps = [np.diff(a).min() if a.size > 1 else 0.0 for a in axes]
    new_pts, new_fm = [], []
    for _ in range(REFINE_LEVELS):
        order = np.argsort(-np.where(np.isfinite(fm), fm, 1e300))[:REFINE_CELLS]
        sub = []
        for i in order:
            c = pts[i]
            ax = [np.linspace(max(a[0], ci - s), min(a[-1], ci + s), REFINE_POINTS) for a, ci, s in zip(axes, c, steps)]
            sub.append(_grid_points(ax))
        sub = np.unique(np.vstack(sub), axis=0)
        f = _evaluate(doc, names, sub, orbits)
        new_pts.append(sub)
        new_fm.append(f)
        pts, fm = np.vstack([pts, sub]), np.concatenate([fm, f])
        steps = [s / (REFINE_POINTS - 1) * 2 for s in steps]
    return (np.vstack(new_pts) if new_pts else np.zeros((0, len(names))),
            np.concatenate(new_fm) if new_fm else np.zeros(0))


def _boundary(doc, names, axes, fm_grid, orbits, tol):
    """Boundary points by bisection between grid neighbours of different verdict."""
    stable = fm_grid + tol < 1
    shape = fm_grid.shape
    a_pts, b_pts = [], []
    for ax in range(len(shape)):
        sl0 = [slice(None)] * len(shape)
        sl1 = [slice(None)] * len(shape)
        sl0[ax], sl1[ax] = slice(0, -1), slice(1, None)
        diff = stable[tuple(sl0)] != stable[tuple(sl1)]
        for idx in np.argwhere(diff):
            i0 = tuple(idx)
            i1 = list(idx)
            i1[ax] += 1
            p0 = np.array([axes[j][i0[j]] for j in range(len(shape))])
            p1 = np.array([axes[j][i1[j]] for j in range(len(shape))])
            if not stable[i0]:
                p0, p1 = p1, p0  # p0 stable, p1 not
            a_pts.append(p0)
            b_pts.append(p1)
    if not a_pts:
        return np.zeros((0, len(shape))), np.zeros((0, len(shape))), np.zeros(0)
    A, B = np.array(a_pts), np.array(b_pts)
    evaluated, fms = [], []
    for _ in range(BOUNDARY_STEPS):
        mid = 0.5 * (A + B)
        f = _evaluate(doc, names, mid, orbits)
        evaluated.append(mid)
        fms.append(f)
        ok = f + tol < 1
        A = np.where(ok[:, None], mid, A)
        B = np.where(ok[:, None], B, mid)
    return 0.5 * (A + B), np.vstack(evaluated), np.concatenate(fms)


def _interval(doc, name: str, base: dict, orbits, tol_rel: float = INTERVAL_RTOL) -> tuple[list, list]:
    """The Floquet-stable interval of ``name`` around the design's value (module notes)."""
    v0 = base[name]
    scale = max(abs(v0), 1.0)
    limit_lo = v0 - SEARCH_SCALE * scale
    limit_hi = v0 + SEARCH_SCALE * scale
    if name in ("m", "omega"):
        limit_lo = max(limit_lo, v0 * 1e-3)
    ends, open_ends = [], []
    for sign, limit in ((-1, limit_lo), (1, limit_hi)):
        good, step = v0, 0.01 * scale
        bad = None
        while True:
            trial = v0 + sign * step
            if (sign < 0 and trial <= limit) or (sign > 0 and trial >= limit):
                trial = limit
            f = floquet_batch(doc, {name: [trial]}, orbits if name != "omega" else {})[0]
            if not f < 1:
                bad = trial
                break
            good = trial
            if trial == limit:
                break
            step *= 2
        if bad is None:
            ends.append(good)
            open_ends.append("low" if sign < 0 else "high")
            continue
        while abs(bad - good) > tol_rel * max(abs(good), abs(bad), 1e-12):
            mid = 0.5 * (good + bad)
            f = floquet_batch(doc, {name: [mid]}, orbits if name != "omega" else {})[0]
            if f < 1:
                good = mid
            else:
                bad = mid
        ends.append(good)
    return [float(ends[0]), float(ends[1])], open_ends


def human_limits(doc) -> dict | None:
    """The person's gains the designed loop tolerates: the Floquet-stable interval of ``alpha`` and of ``beta``.

    Each with the other and the plant at the design's values (:func:`_interval`, to
    :data:`INTERVAL_RTOL`): the answer to "how much rate feedback may a person use with this
    design" (``alpha``'s upper end: more negative damping from the person destabilises the loop).

    Parameters
    ----------
    doc : RIODesignDocument

    Returns
    -------
    dict or None
        ``alpha``, ``beta`` ([lo, hi]), ``alpha_max`` (the upper end of ``alpha``),
        ``open_ends`` and ``what``; None when the design point itself is not Floquet-stable.
    """
    base = design_point(doc)
    orbits: dict = {}
    if not floquet_batch(doc, {}, orbits)[0] < 1:
        return None
    out, open_ends = {}, {}
    for name in ("alpha", "beta"):
        out[name], ends = _interval(doc, name, base, orbits)
        if ends:
            open_ends[name] = ends
    return {**out, "alpha_max": out["alpha"][1], "open_ends": open_ends,
            "what": ("the interval of each human gain (the other and the plant at the design's values) on which the "
                     f"closed loop (14) stays Floquet-stable, by bisection to {INTERVAL_RTOL:g} relative; alpha_max: "
                     "the largest rate feedback a person may use with this design")}


def robust_check(doc, box: dict, n: int = 21, progress=None, subjects=None) -> RobustResult:
    """Stability of a designed RIO loop over a box of human and plant parameters (module notes).

    Parameters
    ----------
    doc : RIODesignDocument
        A 1-DOF RIO design (``controller = "rio"``).
    box : dict of str to (float, float)
        Parameter of :data:`ROBUST_NAMES` -> ``(lo, hi)``, ``lo < hi`` (the command line's ``--box``).
    n : int
        Grid points per boxed parameter (2..201; at most :data:`MAX_POINTS` in all).
    progress : callable, optional
        Called with a short text after each stage.
    subjects : list of dict, optional
        ``{"name": str, "point": {parameter: value}}`` per person (missing parameters: the design's; the
        command line's ``--subjects`` file): evaluated and reported (marked in ``robust.png``).

    Returns
    -------
    RobustResult

    Raises
    ------
    SpecError
        Not a 1-DOF RIO design, or a bad ``n``.
    """
    names = _check_request(doc, box, n)
    say = progress or (lambda _text: None)
    timings = {}
    tic = time.perf_counter()
    base = design_point(doc)
    tol = float(doc.floquet_tolerance)
    orbits: dict = {}
    axes = [np.linspace(box[k][0], box[k][1], n) for k in names]
    pts = _grid_points(axes)
    fm = _evaluate(doc, names, pts, orbits)
    timings["grid"] = time.perf_counter() - tic
    say(f"grid: {pts.shape[0]} points, worst floquet_max {np.max(fm):.6g}")
    tic = time.perf_counter()
    rpts, rfm = _refine(doc, names, axes, pts, fm, orbits)
    bpts, epts, efm = _boundary(doc, names, axes, fm.reshape([n] * len(names)), orbits, tol)
    timings["refine"] = time.perf_counter() - tic
    all_pts = np.vstack([pts, rpts, epts])
    all_fm = np.concatenate([fm, rfm, efm])
    finite = np.where(np.isfinite(all_fm), all_fm, np.inf)
    iw = int(np.argmax(finite))
    worst = {"point": {k: float(all_pts[iw, i]) for i, k in enumerate(names)},
             "floquet_max": float(all_fm[iw]) if np.isfinite(all_fm[iw]) else None}
    floquet_ok = bool(np.all(finite + tol < 1))
    say(f"refined: {rpts.shape[0]} + {epts.shape[0]} points, worst floquet_max {worst['floquet_max']}")
    tic = time.perf_counter()
    intervals, open_ends = _intervals(doc, names, base, orbits)
    timings["intervals"] = time.perf_counter() - tic
    say("intervals: " + ", ".join(f"{k} [{v[0]:.6g}, {v[1]:.6g}]" for k, v in intervals.items()))
    tic = time.perf_counter()
    routh, routh_ok, routh_text = _routh_check(doc, box, names, pts, base, orbits)
    timings["routh"] = time.perf_counter() - tic
    method = (f"Floquet multipliers of (14) for the designed controller (g, h, mu, varpi fixed) on a refined grid "
              f"(not a proof): {n} points per parameter, corners included ({pts.shape[0]} points), "
              f"{REFINE_LEVELS} refinement rounds around the {REFINE_CELLS} worst points "
              f"({rpts.shape[0]} points), {bpts.shape[0]} boundary crossings bisected; certified when every "
              f"point has floquet_max + tol < 1, tol = {tol:.3g} (the design's floquet_tolerance). "
              f"{routh_text}. Intervals: each parameter alone (the others at the design's values), by bisection "
              f"to {INTERVAL_RTOL:g} relative on floquet_max < 1.")
    listed = _subject_records(doc, subjects, box, names, base, tol, orbits) if subjects else []
    return RobustResult(subjects=listed, certified=floquet_ok and routh_ok, method=method, worst=worst, intervals=intervals,
                        open_ends=open_ends, box=dict(box), design=base, tolerance=tol,
                        grid={k: a for k, a in zip(names, axes)}, floquet_grid=fm.reshape([n] * len(names)),
                        points=all_pts, floquet_points=all_fm, boundary=bpts, routh=routh, timings=timings)


def _check_request(doc, box: dict, n) -> tuple:
    """The boxed names, after refusing a design that is not a 1-DOF RIO and a bad ``n``."""
    if getattr(doc, "controller", None) != RIODesignDocument.CONTROLLER:
        raise SpecError("design.json: controller: rio robust is for a 1-DOF RIO design (controller \"rio\")")
    if isinstance(n, bool) or not isinstance(n, int) or not 2 <= n <= 201:
        raise SpecError(f"--n: must be an integer in 2..201 (got {n!r})")
    names = tuple(box)
    if n ** len(names) > MAX_POINTS:
        raise SpecError(f"--n: {n}^{len(names)} grid points exceed {MAX_POINTS}; give a smaller --n")
    return names


def _intervals(doc, names: tuple, base: dict, orbits: dict) -> tuple[dict, dict]:
    """The Floquet-stable interval of each boxed parameter alone (:func:`_interval`), and the open ends."""
    intervals, open_ends = {}, {}
    for k in names:
        intervals[k], ends = _interval(doc, k, base, orbits)
        if ends:
            open_ends[k] = ends
    return intervals, open_ends


def _routh_check(doc, box: dict, names: tuple, pts: np.ndarray, base: dict, orbits: dict) -> tuple[dict, bool, str]:
    """The averaged Routh conditions (28) over the box: proved by interval arithmetic, or on the grid when
    ``omega`` is boxed; the record, the verdict and the sentence of ``method``."""
    zeta = float(doc.zeta)
    if "omega" in names:
        w = pts[:, names.index("omega")]
        orbs = [orbits.get(float(wi)) or _orbit(doc, float(wi)) for wi in w]  # the grid's orbits are cached
        has_orbit = np.array([o is not None for o in orbs])
        grid_ok = bool(has_orbit.all())
        if grid_ok:
            zetas = np.array([1 - o.mu * o.kappa for o in orbs])
            grid_ok = _routh_grid_counterexample(doc, names, pts, base, zetas) is None
        routh = {"proved": False, "grid_ok": grid_ok, "boxes": 0, "undecided": None, "counterexample": None}
        return routh, routh["grid_ok"], ("the averaged Routh conditions (28) on the regular grid only (omega is "
                                         "boxed: zeta moves with the orbit, no interval proof)")
    fixed = {"zeta": zeta, "delta": float(doc.params.delta), "varpi": float(doc.params.varpi),
             "omega_d": base["omega"], **{k: base[k] for k in ("m", "d", "k", "alpha", "beta")}}
    routh = _routh_grid_counterexample(doc, names, pts, base, zeta)
    if routh is None:
        routh = routh_interval_proof(fixed, box)
    routh_ok = routh["proved"]
    routh_text = (f"the averaged Routh conditions (28) proved over the whole box by interval arithmetic "
                  f"(mpmath.iv, branch and bound, {routh['boxes']} sub-boxes)" if routh_ok else
                  f"the averaged Routh conditions (28) by interval arithmetic: NOT proved ({routh['boxes']} "
                  f"sub-boxes, " + ("counterexample " + ", ".join(f"{k} = {v:.6g}" for k, v in
                                                                routh["counterexample"].items())
                                    if routh["counterexample"] else f"{routh['undecided']} undecided") + ")")
    return routh, routh_ok, routh_text


def _subject_records(doc, subjects: list, box: dict, names: tuple, base: dict, tol: float, orbits: dict) -> list:
    """The listed subjects with their ``floquet_max``, whether they are stable and whether they are in the box."""
    listed = []
    fms = floquet_batch(doc, {k: [s_["point"].get(k, base[k]) for s_ in subjects] for k in ROBUST_NAMES},
                        orbits)
    for s_, f in zip(subjects, fms):
        pt = {k: s_["point"].get(k, base[k]) for k in ROBUST_NAMES}
        listed.append({"name": s_["name"], "point": pt, "floquet_max": float(f) if np.isfinite(f) else None,
                       "stable": bool(np.isfinite(f) and f + tol < 1),
                       "inside": all(box[k][0] <= pt[k] <= box[k][1] for k in names)})
    return listed
