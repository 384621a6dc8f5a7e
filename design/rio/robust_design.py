"""Robust 1-DOF RIO design: the largest effort reduction certified over a set of people and loads.

A spec's ``[uncertainty]`` table (:class:`~cpgdesign.design.spec.parse.Uncertainty`) names
the set: a box of any of ``alpha, beta, m, d, k, omega`` and/or listed subjects (a paper's
Table I).  :func:`robust_design` chooses ``delta``, ``varpi``, ``mu`` and ``h`` so that the
design holds for every member, and among those the one with the largest ``delta`` (the damping
the RIO takes over from the person: the effort reduction).

The search
    For each ``varpi`` candidate (``[uncertainty].varpi``, else the spec's), :data:`DELTA_POINTS`
    values of ``delta`` spaced evenly over ``[uncertainty].delta`` (else ``[rio].delta / 20`` to
    ``[rio].delta``).  At each ``(delta, varpi)`` the ordinary design procedure runs
    (:func:`~cpgdesign.design.rio.design.design_rio`: ``mu`` and ``h`` by its rules, or the
    spec's when given), so the chosen design is exactly what ``rio design`` gives for that
    ``delta`` and ``varpi``.  A candidate passes the search when the nominal design is verified,
    every member of the search set has ``floquet_max + tol < 1`` (``tol`` the design's Floquet
    tolerance; the set: the box's regular grid with ``n`` points per parameter, corners included,
    and the subjects; the orbit ``x_d`` is shared, the monodromies batched,
    :func:`~cpgdesign.design.rio.robust.floquet_batch`) and, with ``min_human_power``, the
    human's mean power along the orbit with the RIO is at least that fraction of the power
    without it for every member (:func:`~cpgdesign.design.rio.design.human_power`; it depends on
    ``d`` and ``omega`` only).  Between the largest passing ``delta`` of the scan and the next
    one, :data:`BISECT_STEPS` bisections.  Certification need not be monotone in ``delta``
    (the rules for ``mu`` and ``h`` move with it): the scan is what is searched, the figure
    shows it.
The certificate
    The best candidates (largest ``delta``, then the smallest worst ``floquet_max``), up to
    :data:`FINAL_TRIES`, are designed again in full and checked as ``rio robust`` checks a box
    (:func:`~cpgdesign.design.rio.robust.robust_check`: the refined grid and the averaged Routh
    conditions proved by interval arithmetic), each subject by its own multipliers.  The first
    that holds is the design; the condition ``robust`` of design.json says whether one did.
The trade-off
    ``delta`` against the worst ``floquet_max`` over the set, per ``varpi``
    (:func:`cpgdesign.design.figures.robust.robust_design_figure`).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from itertools import product

import numpy as np

from cpgdesign.design.errors import NumericalError, SpecError
from cpgdesign.design.spec.parse import UNCERTAIN_NAMES, Spec, Uncertainty

__all__ = ["DELTA_POINTS", "BISECT_STEPS", "FINAL_TRIES", "Candidate", "RobustDesign", "members", "robust_design"]

#: ``delta`` values of the scan per ``varpi`` candidate.
DELTA_POINTS = 8

#: Bisections between the largest passing ``delta`` of the scan and the next.
BISECT_STEPS = 6

#: Candidates given the full certificate before the search gives up.
FINAL_TRIES = 4


@dataclass
class Candidate:
    """One ``(delta, varpi)`` of the search (module notes).

    Attributes
    ----------
    delta, varpi : float
    stage : str
        ``"scan"`` or ``"bisect"``.
    mu, h, g, tol : float or None
        The design's (None: the design procedure refused the point, ``reason`` says why).
    nominal_verified : bool
        The ordinary design's conditions at the spec's ``[human]`` and plant.
    worst_floquet_max : float or None
        Largest ``floquet_max`` over the search set (None: not computed; ``inf`` is stored as None).
    worst_point : dict or None
    min_power_ratio : float or None
        Smallest ratio of the human's mean power with the RIO to without it over the set.
    power_ok : bool
    passed : bool
        Passed the search (nominal verified, the set stable, the power bound).
    reason : str
    """

    delta: float
    varpi: float
    stage: str
    mu: float | None = None
    h: float | None = None
    g: float | None = None
    tol: float | None = None
    nominal_verified: bool = False
    worst_floquet_max: float | None = None
    worst_point: dict | None = None
    min_power_ratio: float | None = None
    power_ok: bool = True
    passed: bool = False
    reason: str = ""

    def record(self) -> dict:
        """The candidate as design.json ``robust_design.candidates`` lists it."""
        return {k: v for k, v in dataclasses.asdict(self).items()}


@dataclass
class RobustDesign:
    """Result of :func:`robust_design`.

    Attributes
    ----------
    design : RIODesign
        The chosen design, in full (its ``conditions`` include ``robust``).
    uncertainty : Uncertainty
    candidates : list of Candidate
        Every point of the search, in the order evaluated.
    chosen : Candidate or None
        The candidate the design is (None: no candidate passed the search; the design is then
        the least unstable one and not certified).
    certificate : RobustResult or None
        The box check of the chosen design (None without a box).
    subjects : list of dict
        Each subject's ``name``, ``point``, ``floquet_max``, ``stable``.
    certified : bool
    power : dict
        ``min_ratio`` over the set, ``bound``, ``ok``.
    tried : int
        Candidates given the full certificate.
    method : str
    timings : dict
    """

    design: object
    uncertainty: Uncertainty
    candidates: list
    chosen: Candidate | None
    certificate: object | None
    subjects: list
    certified: bool
    power: dict
    tried: int
    method: str
    timings: dict = field(default_factory=dict)

    def record(self) -> dict:
        """design.json ``robust_design``."""
        unc = self.uncertainty
        cert = self.certificate
        return {
            "certified": self.certified,
            "method": self.method,
            "set": {"box": {k: [float(a), float(b)] for k, (a, b) in unc.box.items()},
                    "subjects": [dict(s) for s in unc.subjects], "n": unc.n,
                    "min_human_power": unc.min_human_power, "max_floquet": unc.max_floquet},
            "chosen": None if self.chosen is None else {
                "delta": self.chosen.delta, "varpi": self.chosen.varpi, "mu": self.design.mu, "h": self.design.h},
            "box_certificate": None if cert is None else {
                "certified": cert.certified, "worst": cert.worst, "intervals": cert.intervals,
                "routh": {k: cert.routh.get(k) for k in ("proved", "boxes", "undecided", "counterexample", "grid_ok")
                          if k in cert.routh},
                "evaluated_points": int(cert.points.shape[0])},
            "subjects": self.subjects,
            "power": self.power,
            "tried": self.tried,
            "candidates": [c.record() for c in self.candidates],
            "timings": self.timings,
        }


def members(spec: Spec, unc: Uncertainty) -> tuple[dict, int]:
    """The search set as columns of :data:`~cpgdesign.design.spec.parse.UNCERTAIN_NAMES`.

    Returns
    -------
    columns : dict of str to ndarray
        The box's regular grid (``n`` points per boxed parameter, end points included) followed
        by the subjects; names not boxed (or not given for a subject) at the spec's values.
    n_grid : int
        How many of the rows are the grid (the subjects follow).
    """
    base = {"alpha": spec.human.alpha, "beta": spec.human.beta, "m": spec.plant.m, "d": spec.plant.d,
            "k": spec.plant.k, "omega": spec.target.omega}
    names = tuple(unc.box)
    rows = []
    if names:
        axes = [np.linspace(unc.box[k][0], unc.box[k][1], unc.n) for k in names]
        for p in product(*axes):
            row = dict(base)
            row.update(zip(names, p))
            rows.append(row)
    n_grid = len(rows)
    for s in unc.subjects:
        row = dict(base)
        row.update(s["point"])
        rows.append(row)
    return {k: np.array([r[k] for r in rows], dtype=float) for k in UNCERTAIN_NAMES}, n_grid


def _power(orbits: dict, g: float, cols: dict) -> tuple[np.ndarray, np.ndarray]:
    """Mean human power with and without the RIO per member (per unique ``(omega, d)``; module notes)."""
    from cpgdesign.design.rio.design import human_power

    with_, without = np.full(cols["d"].size, np.nan), np.full(cols["d"].size, np.nan)
    pairs = np.stack([cols["omega"], cols["d"]], axis=1)
    for w, d in np.unique(pairs, axis=0):
        orb = orbits.get(float(w))
        if orb is None:
            continue
        hp = human_power(orb, g, 1.0, float(d), 0.0)
        sel = (pairs[:, 0] == w) & (pairs[:, 1] == d)
        with_[sel], without[sel] = hp["mean_with"], hp["mean_without"]
    return with_, without


def _limit(unc: Uncertainty) -> float:
    """``floquet_max + tol`` must stay below this over the set (``max_floquet``, else 1)."""
    return 1.0 if unc.max_floquet is None else float(unc.max_floquet)


def _spec_at(spec: Spec, delta: float, varpi: float) -> Spec:
    return dataclasses.replace(spec, rio=dataclasses.replace(spec.rio, delta=float(delta), varpi=float(varpi)))


def _evaluate(spec, unc, cols, delta, varpi, stage, options):
    """One candidate of the search (module notes)."""
    from cpgdesign.design.rio.design import design_rio
    from cpgdesign.design.rio.robust import floquet_batch

    cand = Candidate(delta=float(delta), varpi=float(varpi), stage=stage)
    try:
        des = design_rio(_spec_at(spec, delta, varpi), options, limits=False)
    except (SpecError, NumericalError) as exc:
        cand.reason = f"the design procedure refused it: {str(exc).split(': ', 1)[-1]}"
        return cand
    cand.mu, cand.h, cand.g, cand.tol = float(des.mu), float(des.h), float(des.g), float(des.floquet_tol)
    cand.nominal_verified = bool(des.verified)
    orbits = {float(des.spec.target.omega): des.orbit}
    fm = floquet_batch(des.document(), cols, orbits)
    i = int(np.argmax(np.where(np.isfinite(fm), fm, np.inf)))
    cand.worst_floquet_max = float(fm[i]) if np.isfinite(fm[i]) else None
    cand.worst_point = {k: float(cols[k][i]) for k in UNCERTAIN_NAMES}
    stable = bool(np.all(np.isfinite(fm) & (fm + cand.tol < _limit(unc))))
    with_, without = _power(orbits, des.g, cols)
    pos = without > 0
    cand.min_power_ratio = float(np.min(with_[pos] / without[pos])) if pos.any() else None
    if unc.min_human_power is not None:
        cand.power_ok = bool(np.all(np.isfinite(with_)) and np.all(with_ >= unc.min_human_power * without))
    cand.passed = cand.nominal_verified and stable and cand.power_ok
    why = []
    if not cand.nominal_verified:
        why.append("nominal design failed " + ", ".join(des.failed))
    if not stable:
        why.append(("not Floquet-stable" if unc.max_floquet is None else f"floquet_max above {unc.max_floquet:g}")
                   + " over the set (worst "
                   + ("not finite" if cand.worst_floquet_max is None else f"{cand.worst_floquet_max:.4g}") + ")")
    if not cand.power_ok:
        why.append(f"human power ratio {cand.min_power_ratio:.3g} below {unc.min_human_power:g}")
    cand.reason = "; ".join(why) or "passed"
    return cand


def _box_certificate(doc, unc: Uncertainty, say):
    from cpgdesign.design.rio.robust import robust_check

    if not unc.box:
        return None
    return robust_check(doc, unc.box, n=unc.n, progress=lambda text: say(f"certificate: {text}"))


def _subjects(doc, unc: Uncertainty, tol: float) -> list:
    from cpgdesign.design.rio.robust import design_point, floquet_batch

    if not unc.subjects:
        return []
    base = design_point(doc)
    pts = [{k: s["point"].get(k, base[k]) for k in UNCERTAIN_NAMES} for s in unc.subjects]
    fm = floquet_batch(doc, {k: [p[k] for p in pts] for k in UNCERTAIN_NAMES})
    return [{"name": s["name"], "point": p, "floquet_max": float(f) if np.isfinite(f) else None,
             "stable": bool(np.isfinite(f) and f + tol < 1)} for s, p, f in zip(unc.subjects, pts, fm)]


def robust_design(spec: Spec, options=None, progress=None):
    """The robust design of the module notes for a spec with ``[uncertainty]``.

    Parameters
    ----------
    spec : Spec
        A 1-DOF RIO spec with ``[uncertainty]``.
    options : DesignOptions, optional
    progress : callable, optional
        Called with a short text per candidate and stage.

    Returns
    -------
    RobustDesign
        ``design`` is the chosen :class:`~cpgdesign.design.rio.design.RIODesign` with the condition
        ``robust`` and design.json's ``robust_design`` attached.

    Raises
    ------
    SpecError
        No ``[uncertainty]`` table, or a table the ordinary design refuses.
    """
    if spec.uncertainty is None:
        raise SpecError(f"{spec.source}: missing table [uncertainty] (robust rio design)")
    spec.require("plant", "target", "human", "rio", hint="rio design")
    spec.require_single_dof("rio design")
    unc = spec.uncertainty
    say = progress or (lambda _text: None)
    tic = time.perf_counter()
    cols, n_grid = members(spec, unc)
    lo, hi = unc.delta if unc.delta is not None else (float(spec.rio.delta) / 20, float(spec.rio.delta))
    varpis = unc.varpi if unc.varpi is not None else (float(spec.rio.varpi),)
    cands = [c for varpi in varpis for c in _search(spec, unc, cols, (lo, hi), varpi, options, say)]
    search_time = time.perf_counter() - tic
    tic = time.perf_counter()
    chosen, cert, subjects, tried, full = _certify(spec, unc, cands, options, say)
    if chosen is None:
        full, cert, subjects = _least_unstable(spec, unc, cands, options, say)
    certified = chosen is not None
    power = _set_power(spec, unc, full, cols)
    method = (f"largest delta over {DELTA_POINTS} evenly spaced values in [{lo:g}, {hi:g}] per varpi in "
              f"{list(varpis)}, then {BISECT_STEPS} bisections; at each, the ordinary design (mu, h by its rules or "
              f"the spec's) verified at the spec's human, and floquet_max + tol < {_limit(unc):g} on the set: "
              + (f"the box's {n_grid}-point grid ({unc.n} per parameter, corners included)" if unc.box else "")
              + (" and " if unc.box and unc.subjects else "") + (f"{len(unc.subjects)} subjects" if unc.subjects else "")
              + (f"; the human power ratio >= {unc.min_human_power:g} everywhere" if unc.min_human_power is not None
                 else "")
              + ". The chosen design is certified as rio robust certifies a box (refined grid, the averaged Routh "
              "conditions by interval arithmetic) and each subject by its own multipliers.")
    full.conditions["robust"] = certified
    full.failed = [c for c in full.failed if c != "robust"] + ([] if certified else ["robust"])
    full.verified = not full.failed
    rd = RobustDesign(design=full, uncertainty=unc, candidates=cands, chosen=chosen, certificate=cert,
                      subjects=subjects, certified=certified, power=power, tried=tried, method=method,
                      timings={"search": search_time, "certificate": time.perf_counter() - tic})
    full.robust = rd.record()
    return rd


def _search(spec: Spec, unc: Uncertainty, cols: dict, span: tuple, varpi: float, options, say) -> list:
    """The candidates at one ``varpi``: :data:`DELTA_POINTS` values of ``delta`` over ``span``, then
    :data:`BISECT_STEPS` bisections above the largest that passed."""
    lo, hi = span
    deltas = np.linspace(lo, hi, DELTA_POINTS)
    scan = []
    for d in deltas:
        c = _evaluate(spec, unc, cols, d, varpi, "scan", options)
        scan.append(c)
        say(f"varpi = {varpi:g}, delta = {d:.4g}: {c.reason}")
    cands = list(scan)
    ok = [i for i, c in enumerate(scan) if c.passed]
    if ok and ok[-1] < len(scan) - 1:
        good, bad = deltas[ok[-1]], deltas[ok[-1] + 1]
        for _ in range(BISECT_STEPS):
            mid = 0.5 * (good + bad)
            c = _evaluate(spec, unc, cols, mid, varpi, "bisect", options)
            cands.append(c)
            say(f"varpi = {varpi:g}, delta = {mid:.4g} (bisection): {c.reason}")
            good, bad = (mid, bad) if c.passed else (good, mid)
    return cands


def _certify(spec: Spec, unc: Uncertainty, cands: list, options, say) -> tuple:
    """The full certificate of the passed candidates, largest ``delta`` first (at most :data:`FINAL_TRIES`): the
    first that holds is chosen; each that fails gets the reason.

    Returns ``(chosen or None, certificate, subjects, tried, design)``.
    """
    from cpgdesign.design.rio.design import design_rio

    ranked = sorted((c for c in cands if c.passed), key=lambda c: (-c.delta, c.worst_floquet_max))
    cert, subjects, tried, full = None, [], 0, None
    for c in ranked[:FINAL_TRIES]:
        tried += 1
        full = design_rio(_spec_at(spec, c.delta, c.varpi), options)
        doc = full.document()
        cert = _box_certificate(doc, unc, say)
        subjects = _subjects(doc, unc, full.floquet_tol)
        margin = cert is None or (cert.worst["floquet_max"] is not None
                                  and cert.worst["floquet_max"] + full.floquet_tol < _limit(unc))
        ok = (full.verified and (cert is None or cert.certified) and margin
              and all(s["stable"] and s["floquet_max"] + full.floquet_tol < _limit(unc) for s in subjects))
        say(f"certificate of delta = {c.delta:.4g}, varpi = {c.varpi:g}: {'holds' if ok else 'FAILS'}")
        if ok:
            return c, cert, subjects, tried, full
        c.passed = False
        why = [f"subject {s_['name']} not stable" for s_ in subjects if not s_["stable"]]
        if cert is not None and not cert.certified:
            why.insert(0, f"box: worst floquet_max {cert.worst['floquet_max']} at {cert.worst['point']}, Routh "
                          f"{'proved' if cert.routh.get('proved') else 'not proved'}")
        if cert is not None and cert.certified and not margin:
            why.append(f"box: worst floquet_max {cert.worst['floquet_max']} above max_floquet {_limit(unc):g}")
        if not full.verified:
            why.insert(0, "nominal: failed " + ", ".join(full.failed))
        c.reason = "the full certificate failed: " + "; ".join(why)
    return None, cert, subjects, tried, full


def _least_unstable(spec: Spec, unc: Uncertainty, cands: list, options, say) -> tuple:
    """Nothing holds: the least unstable candidate the procedure could design, with its certificate and subjects
    (reported as NOT certified)."""
    from cpgdesign.design.rio.design import design_rio

    computed = [c for c in cands if c.worst_floquet_max is not None]
    if not computed:
        raise NumericalError(f"{spec.source}: [uncertainty]: no candidate of the robust design could be designed "
                             f"(e.g. {cands[0].reason})")
    best = min(computed, key=lambda c: (c.worst_floquet_max, -c.delta))
    full = design_rio(_spec_at(spec, best.delta, best.varpi), options)
    doc = full.document()
    return full, _box_certificate(doc, unc, say), _subjects(doc, unc, full.floquet_tol)


def _set_power(spec: Spec, unc: Uncertainty, full, cols: dict) -> dict:
    """The chosen design's human power ratio over the set (design.json ``robust_design.power``)."""
    from cpgdesign.design.rio.robust import _orbit

    fdoc = full.document()
    orbits = {float(spec.target.omega): full.orbit}  # the design's own; a boxed omega's computed once each
    orbits.update({float(w): _orbit(fdoc, float(w)) for w in np.unique(cols["omega"]) if float(w) not in orbits})
    with_, without = _power(orbits, full.g, cols)
    pos = without > 0
    return {"min_ratio": float(np.min(with_[pos] / without[pos])) if pos.any() else None,
            "bound": unc.min_human_power,
            "over_compensation": bool(np.any(with_ < 0)),
            "what": "ratio of the human's mean power along z = z_d with the RIO to without it, smallest over the "
                    "set; over_compensation: some member gets net work from the robot"}
