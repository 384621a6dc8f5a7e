"""The seeds' experiments carried to a design's own world (the verification scenarios and the RIO choice use them).

Three 1-DOF RIO scenarios replay an experiment of the seeds: ``thesis_table_2_1`` (thesis
sec. 2.6, Table 2.1), ``paper_fig2`` (paper Sec. II-B, Fig. 2) and ``physical_load`` with
its ``rig`` (paper Sec. III-C3, Fig. 11).  Each experiment was run in the world of one
design, its *reference*: that design's plant ``(m, d, k)``, human ``(alpha, beta)`` of (6)
and target ``z_d = a sin(omega t)``.  A controller designed for another load, run in the
reference's world, tests nothing about its own load and leaves its envelope: a design for
a 0.05 rad target meets Table 2.1's 2 rad one, and its range test latches FAULT at once
(``verify`` exit 3 on a design that ``rio design`` and ``codegen`` certified).  So every
such scenario carries its experiment to the design's world (:func:`carry`): each quantity
of the experiment stands to the design's as it stood to the reference's.

The rules:

* ``m, d, k``, the amplitude ``a`` and the frequency ``omega``: the experiment's value
  times ``design / reference``, and the design's own value where the experiment keeps
  the reference's (also the rule for a quantity that is 0 in the reference: ``k`` of
  model (23));
* the human's gains through the loop's net damping ``d - alpha`` and net stiffness
  ``k - beta`` (what (6) leaves of the plant's own), by the same rule; ``alpha`` and
  ``beta`` follow from them and the carried ``d, k``; an experiment that keeps the
  design's human (``physical_load``: "the human gains of design.json") keeps them as they are;
* times (switch-on, transitions, the end): in the reference's periods,
  ``t omega_ref / omega`` (:func:`time_scale`), and, where the experiment's timeline
  is the reference design's settling (Table 2.1's phases), stretched by how much
  slower the design settles (:func:`settling_stretch`): a loop with the multiplier
  0.89 needs 61 periods to shrink a perturbation to 1e-3 where the thesis design
  (0.52) needs 11, and Table 2.1's 30 s leave 9.5 periods.

On the reference's own design every ratio is exactly 1: the seed's numbers, bit for bit
(``tests/verification/verification_worlds_test.py``).
"""

from __future__ import annotations

import dataclasses
import math

__all__ = ["World", "carry", "time_scale", "settling_stretch", "settle_periods", "design_world", "TABLE_2_1_NOMINAL", "TABLE_2_1_PERTURBED",
           "PAPER_FIG2_REFERENCE", "PHYSICAL_LOAD_REFERENCE", "PHYSICAL_LOAD_EXPERIMENT"]


@dataclasses.dataclass(frozen=True)
class World:
    """A 1-DOF world: plant ``m z'' + d z' + k z = u + v``, human (6) ``alpha, beta``, target ``a sin(omega t)``."""

    m: float
    d: float
    k: float
    alpha: float
    beta: float
    a: float
    omega: float


#: Thesis sec. 2.6, Table 2.1, nominal: ``m = 1, d = 10, k = 1``, ``alpha = beta = 0``, ``z_d = sin 2t`` (the
#: world of the bundled thesis_sec26 design, the experiment's reference).
TABLE_2_1_NOMINAL = World(m=1.0, d=10.0, k=1.0, alpha=0.0, beta=0.0, a=1.0, omega=2.0)
#: floquet_max of the thesis_sec26 design (Table 2.1's reference; design.json of the bundled spec, to 4 digits:
#: tests/verification/verification_worlds_test.py recomputes it): it settles in :func:`settle_periods` of it = 11.
TABLE_2_1_REFERENCE_FLOQUET = 0.5215
#: Largest stretch of a timeline (:func:`settling_stretch`): a loop slower than 10x the reference's settling
#: is run 10x the reference's timeline (and its windows say whether it settled).
STRETCH_MAX = 10.0
#: A perturbation has settled when a loop has shrunk it to this fraction (the nominal scenario's SETTLE_TO).
SETTLE_TO = 1e-3
#: Thesis sec. 2.6, Table 2.1, perturbed: ``d = 15, alpha = 3, beta = 0.5``, ``z_dp = 2 sin 1.2t``.
TABLE_2_1_PERTURBED = World(m=1.0, d=15.0, k=1.0, alpha=3.0, beta=0.5, a=2.0, omega=1.2)
#: Paper Sec. II-B, Fig. 2: ``(m, d, k) = (1, 10, 2)``, ``omega_d = 1``; the free response starts at ``z(0) = 1``
#: (taken as the amplitude ``a``); no human (``v = 0``).
PAPER_FIG2_REFERENCE = World(m=1.0, d=10.0, k=2.0, alpha=0.0, beta=0.0, a=1.0, omega=1.0)
#: Paper Sec. III-C3: the design's world, model (23) rounded (``m = 1.18, d = 25.8, k = 0``, the bundled
#: physical_load spec) and ``z_d = (pi/8) sin(pi t / 2)``; the human gains are the design's (not carried).
PHYSICAL_LOAD_REFERENCE = World(m=1.18, d=25.8, k=0.0, alpha=0.0, beta=0.0, a=math.pi / 8, omega=math.pi / 2)
#: Paper (23) as the experiment's plant: ``G_m = 1/(1.12 s + 22.5)``, ``D_m = -(0.056 s + 3.33)``: ``m, d, k`` of (1).
PHYSICAL_LOAD_EXPERIMENT = dataclasses.replace(PHYSICAL_LOAD_REFERENCE, m=1.12 + 0.056, d=22.5 + 3.33)


def _carried(experiment: float, reference: float, design: float, name: str) -> float:
    """``experiment * (design / reference)``; the design's value where the experiment keeps the reference's."""
    if experiment == reference:
        return float(design)
    if reference == 0:
        raise ValueError(f"{name}: the experiment changes a quantity its reference has at 0 (no ratio to carry)")
    return float(experiment) * (float(design) / float(reference))


def carry(experiment: World, reference: World, design: World, human: str = "carried") -> World:
    """The experiment's world ``experiment`` (run on ``reference``) carried to ``design`` (module notes).

    Parameters
    ----------
    experiment, reference, design : World
    human : {"carried", "design"}
        ``"carried"``: the net damping ``d - alpha`` and net stiffness ``k - beta`` carried like the
        plant; ``"design"``: the design's ``alpha, beta`` as they are.

    Returns
    -------
    World
        ``design`` itself when ``experiment`` is ``reference``; the experiment itself when
        ``design`` is ``reference``.
    """
    c = {q: _carried(getattr(experiment, q), getattr(reference, q), getattr(design, q), q)
         for q in ("m", "d", "k", "a", "omega")}
    if human == "design":
        return World(alpha=float(design.alpha), beta=float(design.beta), **c)
    if human != "carried":
        raise ValueError(f"human: {human!r} is not 'carried' or 'design'")
    gains = {}
    for gain, q in (("alpha", "d"), ("beta", "k")):
        if (getattr(experiment, gain), getattr(experiment, q)) == (getattr(reference, gain), getattr(reference, q)):
            gains[gain] = float(getattr(design, gain))  # the experiment keeps the reference's: the design's, exactly
            continue
        net = _carried(getattr(experiment, q) - getattr(experiment, gain), getattr(reference, q) - getattr(reference, gain),
                       getattr(design, q) - getattr(design, gain), f"{q} - {gain}")
        gains[gain] = c[q] - net
    return World(**gains, **c)


def time_scale(reference: World, design: World) -> float:
    """Seconds of the design's world per second of the reference's: ``omega_ref / omega`` (1 on the reference)."""
    return float(reference.omega) / float(design.omega)


def settle_periods(floquet_max: float) -> float:
    """Periods for the multiplier ``floquet_max`` to shrink a perturbation to :data:`SETTLE_TO` (not rounded)."""
    return math.log(SETTLE_TO) / math.log(floquet_max)


def settling_stretch(floquet_max: float | None, reference_floquet: float) -> float:
    """How much longer than the reference's a timeline of settling phases runs for a design (module notes).

    ``settle_periods(floquet_max) / settle_periods(reference_floquet)``, at least 1 (a faster
    loop keeps the experiment's timeline) and at most :data:`STRETCH_MAX`; 1 for a design with
    no certificate in (0, 1).
    """
    if floquet_max is None or not 0 < floquet_max < 1:
        return 1.0
    return min(STRETCH_MAX, max(1.0, settle_periods(floquet_max) / settle_periods(reference_floquet)))


def design_world(doc) -> World:
    """The world of a 1-DOF RIO design document: its plant, human and target."""
    return World(m=float(doc.plant.m), d=float(doc.plant.d), k=float(doc.plant.k), alpha=float(doc.human.alpha),
                 beta=float(doc.human.beta), a=float(doc.target.amplitude), omega=float(doc.target.omega))
