"""The toolkit chooses the RIO parameters a spec leaves out: ``delta``, ``varpi`` (then ``mu`` and ``h``).

What is optimised
    The largest compensated damping ``delta`` (the effort reduction: the person's damping force
    drops from ``d z'`` to ``(d - delta) z'``; ``||v_o||^2 - ||v_delta||^2 = delta (2 d - delta)
    (a omega)^2`` grows with ``delta`` up to ``d``), subject to

    * (16): ``d - alpha > 0`` and ``k - beta > 0`` (no choice can meet it otherwise: refused);
    * ``delta <= d`` (:data:`DELTA_CAP`): no over-compensation, the robot never does net work on
      the person's hand along the target;
    * (17): ``0 < (omega_d^2 - varpi^2) / (omega_n^2 - varpi^2) < (d - alpha) / delta``, closed
      form per ``varpi``: ``delta < (d - alpha) / ratio_17(varpi)``;
    * the Routh conditions of (27) at the orbit's ``zeta = 1 - mu kappa`` (``averaged_stable``);
    * the closed-loop Floquet multiplier ``floquet_max < 1 - floquet_margin``
      (``[rio].floquet_margin``, default :data:`DEFAULT_FLOQUET_MARGIN`: a deviation from the orbit
      shrinks at least 10 % per period);
    * the RK4 speed bound of the design layer (the closed loop's fastest rate against the steps per
      period, :func:`~cpgdesign.design.rio.sweep.rate_limit`) and of the 1 kHz step the C runs
      (fastest rate x :data:`TARGET_DT` <= :data:`RATE_DT_MAX`);
    * the sampled loop at :data:`TARGET_DT` (the design's controller stepped as the C steps it, the
      plant and the person between samples) keeps the steady tracking error below
      :data:`TRACKING_SAFETY` of the scenarios' limit: the RIO's force acts about one sample late,
      which a small net damping ``d - alpha - delta`` turns into percents of ``z_d`` (checked on the
      candidate that passes the switch-on check; a miss ladders ``delta`` down);
    * Table 2.1's change of the world (thesis sec. 2.6: the plant's damping x 1.5, the person's net
      damping x 1.2 and net stiffness x 0.5, the target's amplitude x 2 and frequency x 0.6) carried to
      the load (:mod:`~cpgdesign.design.rio.experiments`): the RIO's force on the perturbed orbit within
      the C's limit, the person's effort still reduced, the perturbed loop Floquet-stable (the
      ``thesis_table_2_1`` scenario runs that change on the C);
    * a controller that stays inside its envelope in every mode the C runs in: the RIO's state is
      bounded for every input (codegen's proven state bound), and a forced-stable design (``x_d`` of
      (10) alone stable, ``zeta > 0``, so the controller driven by ``z`` before switch-on or on a
      bench converges to the orbit instead of drifting to a saturated one) is preferred where it
      costs at most :data:`FORCED_COST` of ``delta``.

How: a structured search on the batched evaluator, not ``nlpsol``
    The constraints are not smooth in ``(delta, varpi, h)``: the Floquet condition changes with the
    orbit's existence and the sigmoid's saturation, ``averaged_stable`` is a sign test, the rules for
    ``h`` and ``mu`` are discrete; a gradient method would need a smooth surrogate of each and could
    stop at a local optimum with no certificate.  The whole feasible set is cheap to see instead:
    for each ``varpi`` of a log grid over the target frequency (:data:`VARPI_RATIOS`, or the spec's),
    ``delta`` at :data:`FRACTIONS` of its (17)/cap bound and every ``h`` candidate of the design
    procedure (:func:`~cpgdesign.design.rio.design.h_candidates`) go through the atlas's compiled
    batch (:func:`~cpgdesign.design.rio.atlas.evaluate_block`: one Newton batch of the orbits per
    ``varpi``, the monodromies of all points in compiled batches).  The largest feasible ``delta`` is
    refined by :data:`BISECT_STEPS` bisections towards the next candidate, and the chosen
    ``(delta, varpi)`` is then designed by the ordinary procedure
    (:func:`~cpgdesign.design.rio.design.design_rio`: ``mu`` and ``h`` by its rules with the margin),
    so the result is exactly what ``rio design`` gives for those values; if that design misses a
    condition the next candidate is tried (:data:`FINAL_TRIES`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from cpgdesign.design.errors import NoDesignError, NumericalError, SpecError
from cpgdesign.design.rio.switch_on import DEVIATION_MAX, engage_keeps_state, switch_on_deviation

__all__ = ["DEFAULT_FLOQUET_MARGIN", "VARPI_RATIOS", "FRACTIONS", "FORCED_COST", "RIOChoice", "NoDesignError",
           "choose_rio", "needs_choice", "TARGET_DT", "RATE_DT_MAX", "TRACKING_SAFETY"]

#: Default ``[rio].floquet_margin``: the chosen design's ``floquet_max + tol < 1 - margin``.
DEFAULT_FLOQUET_MARGIN = 0.1

#: ``varpi / omega_d`` candidates (log-spaced; those within 3 % of ``omega_d`` or ``omega_n`` are left out:
#: ``g`` of (11a) is singular at ``varpi = omega_d`` and (17)'s ratio at ``omega_n``).
VARPI_RATIOS = tuple(float(v) for v in np.geomspace(0.25, 40.0, 15))

#: ``delta`` candidates per ``varpi`` as fractions of its bound ``min(d, (d - alpha) / ratio_17)``.
FRACTIONS = (0.2, 0.35, 0.5, 0.6, 0.7, 0.78, 0.85, 0.9, 0.94, 0.97, 0.99)

#: Bisections between the largest feasible fraction and the next.
BISECT_STEPS = 4

#: A forced-stable design is preferred when its ``delta`` is at least ``1 - FORCED_COST`` of the best.
FORCED_COST = 0.05

#: The sample time the C runs at by default (codegen's ``--dt``), and the largest fastest-rate x dt accepted.
TARGET_DT = 1e-3
RATE_DT_MAX = 0.5

#: Smallest Hurwitz half-interval ``epsilon`` of (27) on the ``zeta < 0`` side a candidate needs: the rule for
#: ``mu`` then picks the search's ``mu = 1.01`` (``mu - 1 = min(epsilon / 6, 0.01)``), and the loop keeps a
#: margin in ``zeta``; near the (17) boundary the interval closes.
EPSILON_MIN = 0.06

#: Largest Theorem 1 error ``|U_1 / (delta a omega) - 1|`` of the chosen design (the RIO must compensate the
#: ``delta`` it is credited with; the next candidate is tried otherwise).
THEOREM1_MAX = 0.1

#: The chosen design's switch-on deviation (:mod:`cpgdesign.design.rio.switch_on`) must stay below this
#: fraction of the scenario's limit (room for the generated step's discretization).
SWITCH_ON_SAFETY = 0.9

#: The chosen design's sampled loop at :data:`TARGET_DT` must keep its steady tracking error below this fraction of
#: the scenarios' limit (:data:`~cpgdesign.design.models.sampled_world.TRACKING_MAX`; codegen's certificate
#: requires the limit itself with the generated step): the RIO's force acts about one sample late, and where the
#: net damping ``d - alpha - delta`` is small that lag moves ``z`` off ``z_d`` by percents (a load with
#: ``d = 25.6, alpha = 0.63``, ``delta = 24.3``: 1.0e-3 at 1 kHz).
TRACKING_SAFETY = 0.5

#: A candidate whose switch-on transient is too large is retried at ``LADDER_FACTOR`` x its ``delta``, at most
#: ``LADDER_STEPS`` times per ``varpi``.
LADDER_FACTOR = 0.8
LADDER_STEPS = 6
#: A candidate whose Theorem 1 error is too large is retried at ``THEOREM1_LADDER_FACTOR`` x its ``delta``: the
#: error grows near the edge of the feasible set, where the ``h`` rule moves (a light load: 0.0058 at delta 0.9,
#: 0.63 at 0.947, varpi 4.54).
THEOREM1_LADDER_FACTOR = 0.95

#: Candidates given the ordinary design before the choice gives up, one per ``varpi`` and the ``delta`` ladders of
#: those that failed the Theorem 1 or the switch-on check, each in the ranking's order.
FINAL_TRIES = 16

#: ``delta <= DELTA_CAP d``: the person keeps at least 5 % of the damping force (the human power ratio along the
#: target, ``(d - delta) / d``, stays positive with room for Theorem 1's error).
DELTA_CAP = 0.95


def needs_choice(spec) -> bool:
    """True when a RIO spec leaves ``delta`` or ``varpi`` to the toolkit."""
    rio = spec.rio
    return rio is not None and (rio.delta is None or rio.varpi is None)


@dataclass
class RIOChoice:
    """Result of :func:`choose_rio`.

    Attributes
    ----------
    design : RIODesign
        The ordinary design at the chosen values (its ``choices`` hold the records below).
    delta, varpi : float
    margin : float
    candidates : list of dict
        Per ``varpi``: the (17) bound, the largest feasible ``delta`` (all ``h``; forced-stable ``h``), its
        ``floquet_max`` and what stopped a larger ``delta``.
    curves : list of dict
        Per ``varpi``: ``delta`` and the best ``floquet_max`` over ``h`` at each (the trade-off figure).
    binding : str
        The constraint that stops a larger ``delta`` at the chosen ``varpi``.
    method : str
    timings : dict
    """

    design: object
    delta: float
    varpi: float
    margin: float
    candidates: list
    curves: list
    binding: str
    method: str
    forced_stable: bool
    timings: dict = field(default_factory=dict)

    def record(self) -> dict:
        """design.json ``choice`` (the search; the chosen values are in ``choices``)."""
        return {"delta": self.delta, "varpi": self.varpi, "floquet_margin": self.margin, "binding": self.binding,
                "forced_stable": self.forced_stable, "method": self.method, "candidates": self.candidates,
                "curves": self.curves, "timings": self.timings}


def _refuse(spec, m, d, k, alpha, beta) -> None:
    """(16) with the person's gains: no delta or varpi can meet it."""
    if not d - alpha > 0:
        raise NoDesignError(f"{spec.source}: (16) fails for every choice: d - alpha = {d - alpha:.4g} <= 0; the "
                            f"person's rate feedback alpha must be below d = {d:.4g} (largest alpha: {d:.4g})")
    if not k - beta > 0:
        raise NoDesignError(f"{spec.source}: (16) fails for every choice: k - beta = {k - beta:.4g} <= 0; the "
                            f"person's position feedback beta must be below k = {k:.4g} (largest beta: {k:.4g})")


def _varpis(spec, omega, omega_n):
    if spec.rio.varpi is not None:
        return [float(spec.rio.varpi)]
    out = []
    for r in VARPI_RATIOS:
        v = r * omega
        if abs(v / omega - 1) < 0.03 or abs(v / omega_n - 1) < 0.03:
            continue
        out.append(float(v))
    return out


def _ratio17(varpi, omega, omega_n) -> float:
    from cpgdesign.design.analysis.region import ratio_17

    return float(ratio_17(np.array([varpi]), omega, omega_n)[0])


def _why_not(fm, avg, status, zeta, limit) -> str:
    """What made a (varpi, delta) infeasible over all h (the most common reason)."""
    if np.all(status == 3):
        return "speed bound (closed loop too fast for the RK4 steps)"
    if np.all(status >= 2):
        return "no orbit x_d"
    ok_f = np.isfinite(fm) & (fm < limit)
    if not np.any(ok_f):
        return f"floquet margin (best floquet_max {np.nanmin(fm):.3g} >= {limit:.3g})"
    if not np.any(ok_f & avg):
        return "Routh of (27) at the orbit's zeta"
    return "feasible"


def _evaluate(problem, varpi, deltas, h, mu, limit, rate_ok, cache=None):
    """Per delta: best floquet_max over h, feasible (any h), forced-stable feasible, reason.

    ``cache`` (a dict) keeps the evaluator's arrays per ``(varpi, delta)`` between the passes of the search.
    """
    from cpgdesign.design.analysis.zeta import hurwitz_at
    from cpgdesign.design.rio.atlas import evaluate_block

    cache = {} if cache is None else cache
    todo = [dl for dl in deltas if (varpi, dl) not in cache]
    if todo:
        blk = evaluate_block(problem, [varpi], problem.scale / np.asarray(todo, dtype=float), h, [mu])
        for j, dl in enumerate(todo):
            cache[varpi, dl] = tuple(blk[k][0, j, :, 0] for k in ("floquet_max", "averaged_stable", "status", "zeta"))
    fm, avg, st, zeta = (np.array([cache[varpi, dl][i] for dl in deltas]) for i in range(4))
    out = []
    for j, dl in enumerate(deltas):
        wide = bool(np.all(hurwitz_at(problem.values(dl, varpi), -EPSILON_MIN * np.linspace(0.0, 1.0, 13))))
        ok = (st[j] == 1) & np.isfinite(fm[j]) & (fm[j] < limit) & avg[j] & rate_ok(dl) & wide
        forced = ok & (zeta[j] > 0)
        best = float(np.nanmin(fm[j])) if np.any(np.isfinite(fm[j])) else None
        fbest = float(np.min(fm[j][forced])) if forced.any() else None
        reason = ("feasible" if ok.any() else f"speed bound of the {TARGET_DT * 1e3:g} ms step" if not rate_ok(dl)
                  else f"Hurwitz interval of (27) narrower than epsilon = {EPSILON_MIN:g}" if not wide
                  else _why_not(fm[j], avg[j], st[j], zeta[j], limit))
        out.append({"delta": float(dl), "floquet_max": best, "feasible": bool(ok.any()), "forced": bool(forced.any()),
                    "forced_floquet_best": fbest, "reason": reason})
    return out


def choose_rio(spec, options=None, progress=None) -> RIOChoice:
    """Choose the ``[rio]`` values a 1-DOF spec leaves out (module notes) and design the result.

    Parameters
    ----------
    spec : Spec
        A 1-DOF RIO spec; any of ``delta, varpi, mu, h`` given is held fixed.
    options : DesignOptions, optional
    progress : callable, optional
        Called with a short text per stage.

    Returns
    -------
    RIOChoice

    Raises
    ------
    NoDesignError
        (16) fails with the person's gains, or no candidate meets the conditions (the message names
        the condition and what would pass).
    """
    from cpgdesign.design.rio.design import DesignOptions

    options = options or DesignOptions()
    tic = time.perf_counter()
    ctx = _Search.of(spec, options, progress)
    # one margin: the switch-on transient is checked on its own (the continuous model of the switch_on scenario,
    # with the C's engage policy) for each ranked candidate below, with a delta ladder where it fails
    candidates, curves, found = _search(ctx, 1.0 - ctx.margin)
    search_time = time.perf_counter() - tic
    if not found:
        reasons = sorted({c["reason"] for c in candidates})
        raise NoDesignError(f"{spec.source}: no (delta, varpi) meets the conditions with floquet_margin "
                            f"{ctx.margin:g}: " + "; ".join(reasons[:3])
                            + " (a smaller [rio].floquet_margin or a slower target may pass)")
    ranked, seen = [], set()
    for f in sorted(found, key=_rank):
        if (f[0], f[1]) not in seen:
            seen.add((f[0], f[1]))
            ranked.append(f)
    tic = time.perf_counter()
    chosen, des, rejected, tried = _design_ranked(ctx, ranked)
    delta, varpi, _, forced_ok, stop = chosen
    binding = ("delta <= 0.95 d (no over-compensation)" if stop.startswith("delta <= 0.95 d") else stop)
    if stop.startswith("switch-on"):
        binding = stop
    ch = RIOChoice(design=des, delta=float(delta), varpi=float(varpi), margin=float(ctx.margin),
                   candidates=candidates, curves=curves, binding=binding, method=_method(ctx, len(curves)),
                   forced_stable=bool(forced_ok),
                   timings={"search": search_time, "design": time.perf_counter() - tic, "tried": tried})
    _record_choices(spec, ch, rejected)
    return ch


@dataclass
class _Search:
    """The problem the choice searches: the spec's plant, human and target (``problem``, the atlas's), the
    search's ``mu`` and margin, the evaluator's cache, and where progress goes."""

    spec: object
    options: object
    say: object
    problem: object
    omega_n: float
    margin: float
    mu: float
    cache: dict = field(default_factory=dict)

    @classmethod
    def of(cls, spec, options, progress) -> "_Search":
        """The search of ``spec`` (refused when (16) fails with the person's gains)."""
        from cpgdesign.design.rio.atlas import AtlasProblem

        m, d, k = (float(getattr(spec.plant, x)) for x in ("m", "d", "k"))
        alpha, beta = float(spec.human.alpha), float(spec.human.beta)
        _refuse(spec, m, d, k, alpha, beta)
        omega_n = math.sqrt((k - beta) / m)
        margin = spec.rio.floquet_margin if spec.rio.floquet_margin is not None else DEFAULT_FLOQUET_MARGIN
        mu = float(spec.rio.mu) if spec.rio.mu is not None else 1.0 + options.mu_cap
        problem = AtlasProblem.from_spec(spec, steps=options.steps)
        return cls(spec, options, progress or (lambda _t: None), problem, omega_n, margin, mu)

    def rate_ok(self, varpi: float):
        """Whether a ``delta`` at ``varpi`` meets the speed bound of the C's step (fastest rate x :data:`TARGET_DT`)."""
        from cpgdesign.design.analysis.averaging import fastest_rate

        p = self.problem

        def ok(delta):
            return float(fastest_rate(p.m, p.d, p.k, p.alpha, p.beta, delta, varpi, self.mu, p.omega)) * TARGET_DT \
                <= RATE_DT_MAX
        return ok


def _search(ctx: _Search, limit: float) -> tuple[list, list, list]:
    """Every ``varpi`` candidate searched: the candidates' records, the trade-off curves and the feasible
    ``(delta, varpi, floquet_max, forced, stop)`` found."""
    candidates, curves, found = [], [], []
    for varpi in _varpis(ctx.spec, ctx.problem.omega, ctx.omega_n):
        record, curve, entries = _search_varpi(ctx, varpi, limit)
        candidates.append(record)
        if curve is not None:
            curves.append(curve)
            found += entries
    return candidates, curves, found


def _search_varpi(ctx: _Search, varpi: float, limit: float) -> tuple[dict, dict | None, list]:
    """One ``varpi``: the ``delta`` candidates on the batched evaluator, refined, and the largest feasible
    (all ``h``; forced-stable ``h``) with what stops a larger one."""
    from cpgdesign.design.rio.design import h_candidates

    spec, p = ctx.spec, ctx.problem
    ratio = _ratio17(varpi, p.omega, ctx.omega_n)
    if spec.rio.delta is not None:
        deltas, bound, bound_why = [float(spec.rio.delta)], float(spec.rio.delta), "given"
    elif not ratio > 0:
        return ({"varpi": varpi, "ratio_17": ratio, "delta_bound": None, "delta": None,
                 "reason": "(17): its ratio is <= 0 at this varpi (between omega_d and omega_n)"}, None, [])
    else:
        d17 = (p.d - p.alpha) / ratio
        bound = min(DELTA_CAP * p.d, d17 * (1 - 1e-6))
        bound_why = "(17)" if d17 * (1 - 1e-6) < DELTA_CAP * p.d else "delta <= 0.95 d (no over-compensation)"
        deltas = [f * bound for f in FRACTIONS] + [bound]
    h = ([float(spec.rio.h)] if spec.rio.h is not None
         else h_candidates(ctx.mu, varpi, p.a, p.omega, ctx.options))
    rows = _refined_rows(ctx, varpi, deltas, h, limit)
    feas = [r_ for r_ in rows if r_["feasible"]]
    forced = [r_ for r_ in rows if r_["forced"]]
    best = feas[-1] if feas else None
    nxt = next((r_ for r_ in rows if best is not None and r_["delta"] > best["delta"]), None)
    if best is None:
        stop = rows[0]["reason"] if rows else "no candidate"
    elif nxt is None:
        stop = bound_why
    else:
        stop = nxt["reason"]
    record = {"varpi": varpi, "ratio_17": ratio, "delta_bound": bound, "bound": bound_why,
              "delta": None if best is None else best["delta"],
              "floquet_max": None if best is None else best["floquet_max"],
              "delta_forced_stable": forced[-1]["delta"] if forced else None,
              "reason": stop}
    curve = {"varpi": varpi, "delta": [r_["delta"] for r_ in rows], "floquet_max": [r_["floquet_max"] for r_ in rows],
             "feasible": [r_["feasible"] for r_ in rows]}
    found = []
    if best is not None:
        found.append((best["delta"], varpi, best["floquet_max"], False, stop))
    if forced:
        found.append((forced[-1]["delta"], varpi, forced[-1]["forced_floquet_best"], True, stop))
    ctx.say(f"varpi = {varpi:.4g}: largest delta " + ("none" if best is None else f"{best['delta']:.4g}")
            + f" ({stop})")
    return record, curve, found


def _refined_rows(ctx: _Search, varpi: float, deltas: list, h, limit: float) -> list:
    """:func:`_evaluate` at ``deltas``, then :data:`BISECT_STEPS` bisections between the largest feasible and the
    next candidate; sorted by ``delta``."""
    rate_ok = ctx.rate_ok(varpi)
    rows = _evaluate(ctx.problem, varpi, deltas, h, ctx.mu, limit, rate_ok, ctx.cache)
    ok = [i for i, r_ in enumerate(rows) if r_["feasible"]]
    if ok and ok[-1] < len(rows) - 1 and ctx.spec.rio.delta is None:
        good, bad = rows[ok[-1]]["delta"], rows[ok[-1] + 1]["delta"]
        for _ in range(BISECT_STEPS):
            mid = 0.5 * (good + bad)
            row = _evaluate(ctx.problem, varpi, [mid], h, ctx.mu, limit, rate_ok, ctx.cache)[0]
            rows.append(row)
            good, bad = (mid, bad) if row["feasible"] else (good, mid)
    rows.sort(key=lambda r_: r_["delta"])
    return rows


def _rank(f):
    """The ranking of a found candidate: a forced-stable one ranks as if its delta were 1 / (1 - FORCED_COST)
    larger (module notes)."""
    return (-f[0] / ((1 - FORCED_COST) if f[3] else 1.0), f[2] or 1.0)


def _design_ranked(ctx: _Search, ranked: list) -> tuple:
    """The ordinary design of the ranked candidates in turn (at most :data:`FINAL_TRIES`), with the ``delta``
    ladders of those that miss Theorem 1 or the switch-on check; the first taken, else the first designed.

    Returns ``(chosen, design, rejected, tried)``.
    """
    from cpgdesign.design.rio.design import design_rio

    spec, say = ctx.spec, ctx.say
    tried, des, chosen, rejected, first = 0, None, None, [], None
    queue, ladders, failed_varpi = [(c, False) for c in ranked], {}, set()  # (candidate, a ladder step)
    while queue and tried < FINAL_TRIES:
        cand, laddered = queue.pop(0)
        if cand[1] in failed_varpi and not laddered:
            continue  # a larger delta at this varpi failed: its ladder (queued below) covers the smaller ones
        tried += 1
        spec_c = dataclasses.replace(spec, rio=dataclasses.replace(spec.rio, delta=float(cand[0]),
                                                                   varpi=float(cand[1]), floquet_margin=ctx.margin))
        say(f"design at delta = {cand[0]:.4g}, varpi = {cand[1]:.4g}")
        try:
            des_c = design_rio(spec_c, ctx.options)
        except (SpecError, NumericalError) as exc:
            say(f"  refused: {exc}")
            rejected.append({"delta": float(cand[0]), "varpi": float(cand[1]), "why": f"refused: {exc}"})
            continue
        first = first or (cand, des_c)
        on = _switch_on(ctx, cand, des_c)
        on_ok = on is not None and on["peak_tracking_deviation"] <= SWITCH_ON_SAFETY * DEVIATION_MAX
        doc_c = des_c.document() if on_ok else None  # the candidate's design.json, for the two sampled checks
        te = _sampled_tracking(des_c, doc_c) if on_ok else None
        te_ok = on_ok and te["tracking_error"] is not None and te["tracking_error"] <= te["limit"]
        t21 = _table_2_1(ctx, des_c, doc_c) if te_ok else None
        if te_ok and t21["passes"]:
            chosen, des = cand, des_c
            break
        why = (f"failed {', '.join(des_c.failed)}" if not des_c.verified else
               f"Theorem 1 error {des_c.damping[2]:.3g} > {THEOREM1_MAX:g} (at the h its rule picks)" if on is None
               else f"switch-on peak tracking deviation {on['peak_tracking_deviation']:.3g} > "
                    f"{SWITCH_ON_SAFETY * DEVIATION_MAX:.3g} of the amplitude" if not on_ok
               else f"sampled loop's steady tracking error {te['tracking_error']:.3g} at dt = {TARGET_DT:g} s > "
                    f"{te['limit']:.3g}" if te["tracking_error"] is not None and not te_ok
               else f"the sampled loop at dt = {TARGET_DT:g} s has no periodic orbit" if not te_ok
               else t21["why"])
        rejected.append({"delta": float(cand[0]), "varpi": float(cand[1]), "why": why})
        failed_varpi.add(cand[1])
        say(f"  not taken: {why}")
        # Table 2.1's miss is the varpi's (the RIO's response at 0.6 omega scales with delta): no ladder, the next varpi
        if des_c.verified and spec.rio.delta is None and ladders.get(cand[1], 0) < LADDER_STEPS and t21 is None:
            ladders[cand[1]] = ladders.get(cand[1], 0) + 1
            step = _ladder_step(cand, des_c, on)
            at = next((i for i, (c, _) in enumerate(queue) if _rank(c) > _rank(step)), len(queue))
            queue.insert(at, (step, True))
    if chosen is None:
        if first is None:
            raise NoDesignError(f"{spec.source}: none of the {tried} best candidates could be designed")
        chosen, des = first
    return chosen, des, rejected, tried


def _switch_on(ctx: _Search, cand: tuple, des_c) -> dict | None:
    """The switch-on transient of a verified design within Theorem 1's accuracy (attached to it), else None."""
    if not (des_c.verified and des_c.damping[2] <= THEOREM1_MAX):
        return None
    p = ctx.problem
    on = switch_on_deviation(p.m, p.d, p.k, p.alpha, p.beta, p.a, p.omega, des_c.g, des_c.h, des_c.mu, float(cand[1]),
                             keeps_state=engage_keeps_state(des_c.orbit.forced_floquet_max))
    des_c.switch_on = on
    return on


def _table_2_1(ctx: _Search, des_c, doc_c) -> dict:
    """The thesis's robustness experiment carried to the load (:mod:`~cpgdesign.design.rio.experiments`), attached."""
    from cpgdesign.design.rio.experiments import table_2_1_check

    des_c.table_2_1 = table_2_1_check(doc_c, 1.0 - ctx.margin)
    return des_c.table_2_1


def _sampled_tracking(des_c, doc_c) -> dict:
    """The steady tracking error of the design's sampled loop at :data:`TARGET_DT` (attached to it)."""
    from cpgdesign.design.analysis.sample_map import steady_tracking_error
    from cpgdesign.design.models.sampled_world import TRACKING_MAX

    te = steady_tracking_error(doc_c, TARGET_DT)
    des_c.sampled_tracking = {"dt": TARGET_DT, "tracking_error": te, "limit": TRACKING_SAFETY * TRACKING_MAX,
                              "what": "sum (z_k - z_d)^2 / sum z_d^2 on the sampled loop's orbit (the scenarios' "
                                      "tracking_error), the design's controller stepped as the C steps it"}
    return des_c.sampled_tracking


def _ladder_step(cand: tuple, des_c, on: dict | None) -> tuple:
    """A smaller ``delta`` at the same ``varpi`` after a miss.

    The switch-on transient is the person meeting the controller's force through the loop's net damping
    ``d - alpha - delta``, and the Theorem 1 error grows at the edge of the feasible set.
    """
    if on is None:
        return (THEOREM1_LADDER_FACTOR * cand[0], cand[1], cand[2], cand[3],
                f"Theorem 1 accuracy (at delta = {cand[0]:.4g}: error {des_c.damping[2]:.3g})")
    te = des_c.sampled_tracking
    if te is not None and on["peak_tracking_deviation"] <= SWITCH_ON_SAFETY * DEVIATION_MAX:
        return (LADDER_FACTOR * cand[0], cand[1], cand[2], cand[3],
                f"sampled tracking (at delta = {cand[0]:.4g}: "
                f"{'no orbit' if te['tracking_error'] is None else format(te['tracking_error'], '.3g')})")
    return (LADDER_FACTOR * cand[0], cand[1], cand[2], cand[3],
            f"switch-on transient (at delta = {cand[0]:.4g}: {on['peak_tracking_deviation']:.3g})")


def _method(ctx: _Search, n_varpi: int) -> str:
    """design.json ``choice.method``: the search, in one paragraph."""
    return (f"structured search on the batched evaluator: varpi in {n_varpi} values "
            f"({'given' if ctx.spec.rio.varpi is not None else 'omega_d x ' + ', '.join(f'{r:.3g}' for r in VARPI_RATIOS)}), "
            f"delta at {len(FRACTIONS) + 1} fractions of min(d, (17) bound) then {BISECT_STEPS} bisections, every h "
            f"candidate of the design procedure, mu = {ctx.mu:g}; feasible: floquet_max < 1 - {ctx.margin:g}, (27) "
            f"Hurwitz at the orbit's zeta, the RK4 speed bounds (steps per period; fastest rate x {TARGET_DT:g} s <= "
            f"{RATE_DT_MAX:g}); a forced-stable design (zeta > 0) preferred within {FORCED_COST:.0%} of the largest "
            f"delta; the chosen (delta, varpi) designed by the ordinary procedure (mu, h by its rules), taken when it "
            f"verifies, its Theorem 1 error is <= {THEOREM1_MAX:g} and its switch-on transient (continuous model "
            f"of the switch_on scenario) stays below {SWITCH_ON_SAFETY * DEVIATION_MAX:g} of the amplitude, else "
            f"delta x {THEOREM1_LADDER_FACTOR:g} (Theorem 1) or x {LADDER_FACTOR:g} (switch-on) at that varpi (up to "
            f"{LADDER_STEPS} times), ranked among the other candidates by its delta")


def _record_choices(spec, ch: RIOChoice, rejected: list) -> None:
    """The design's ``choices.delta`` and ``choices.varpi`` (those the spec left out) and its ``choice`` record."""
    des = ch.design
    if spec.rio.delta is None:
        des.choices["delta"] = {"value": ch.delta, "source": "chosen",
                                "why": f"largest delta meeting the conditions at varpi = {ch.varpi:.4g} "
                                       f"({'forced-stable h preferred' if ch.forced_stable else 'no forced-stable h within 5 %'})",
                                "binding": ch.binding}
    if spec.rio.varpi is None:
        des.choices["varpi"] = {"value": ch.varpi, "source": "chosen",
                                "why": f"of the {len(ch.curves)} varpi candidates, the first in the ranking (largest "
                                       f"delta, forced-stable ones counted {1 / (1 - FORCED_COST):.3g} x) whose "
                                       "ordinary design holds every condition and Theorem 1"
                                       + ("" if not rejected else "; before it: " + "; ".join(
                                           f"delta {r['delta']:.4g} at varpi {r['varpi']:.4g}: {r['why']}"
                                           for r in rejected)),
                                "binding": ch.binding}
    des.choice = dict(ch.record(), rejected=rejected)
