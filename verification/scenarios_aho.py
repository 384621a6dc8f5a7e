"""The AHO scenarios: ``nominal``, ``fig33``, ``fig34``.

No human in any of them: ``effort_ratio`` is reported as null and ``tracking_error``
compares the first modal coordinate with the natural oscillation of amplitude ``alpha`` at
the plant's ``omega_n`` (phase fitted).  Each class's docstring describes its scenario.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from cpgdesign.design.models.schedule import as_phases
from cpgdesign.design.documents import AHODesignDocument
from cpgdesign.design.errors import SpecError
from cpgdesign.design.models.aho import entrainment_target, modal_transform

from cpgdesign.design.models.worlds import World
from .cosim import Phase, Scenario, Window
from .scenario_base import MEASURE_PERIODS, ScenarioDefinition

__all__ = ["AHONominal", "Fig33", "Fig34", "FIG34_PLANT", "FIG33_REFERENCE"]

#: Thesis sec. 3.6.2 (Fig. 3.3): the world of the bundled thesis_fig33 design (amplitude 1, natural frequency 2), the
#: reference of the scenario's initial state.
FIG33_REFERENCE = World(m=1.0, d=2.0, k=4.0, alpha=0.0, beta=0.0, a=1.0, omega=2.0)

#: Thesis sec. 3.6.3 (Fig. 3.4): M, D, K and the targeted mode.
FIG34_PLANT = {
    "M": np.eye(3),
    "D": np.array([[2.0, 1.0, 1.0], [1.0, 9.0, 5.0], [1.0, 5.0, 3.0]]),
    "K": np.array([[9.0, 0.0, 0.0], [0.0, 4.0, 6.0], [0.0, 6.0, 16.0]]),
    "mode_shape": np.array([1.0, 0.0, 0.0]),
}


def _aho_target(doc, M, D, K):
    """Natural oscillation the AHO of ``doc`` entrains ``(M, D, K)`` to (design layer), or None."""
    ctl = SimpleNamespace(t_in=np.asarray(doc.modal.t_in, dtype=float), t_out=np.asarray(doc.modal.t_out, dtype=float))
    return entrainment_target(ctl, M, D, K)


def _aho_windows(doc, schedule, t_end, periods):
    """Windows: the last ``periods[i]`` natural periods of each plant phase (headline: the last phase)."""
    alpha = float(doc.params.amplitude)
    out = []
    for i in reversed(range(len(schedule))):
        t0, M, D, K = schedule[i]
        t1 = t_end if i + 1 == len(schedule) else schedule[i + 1].t
        tgt = _aho_target(doc, M, D, K)
        if tgt is None:
            continue
        T = 2 * math.pi / tgt.omega
        name = "last 10 periods" if i + 1 == len(schedule) else f"before t = {t1:g}"
        out.append(Window(name, max(t0, t1 - periods[i] * T), t1, "natural", tgt.omega, alpha))
    return tuple(out)


class _AHOScenario(ScenarioDefinition):
    """An AHO scenario: a plant schedule from an initial state, no human, natural-oscillation windows."""

    kinds = ("aho",)
    checks = {"tracking_max": 1e-2}

    def _aho(self, doc: AHODesignDocument, schedule, xp0, t_end, periods, source: str | None = None) -> Scenario:
        """The scenario of ``schedule`` (plant phases or ``(t, M, D, K)``), windows of ``periods`` per phase."""
        n = doc.n_dof
        schedule = as_phases(schedule)
        if schedule[0].n != n:
            raise SpecError(f"--scenario {self.name}: needs a {schedule[0].n}-DOF AHO (this design has n = {n})")
        phases = tuple(Phase(t=p.t, M=p.M, D=p.D, K=p.K) for p in schedule)
        return self._scenario(n=n, t_end=t_end, phases=phases, xp0=np.asarray(xp0, dtype=float), feedforward=None,
                              v_without=None, windows=_aho_windows(doc, schedule, t_end, periods),
                              z_modal=np.asarray(doc.modal.t_in, dtype=float)[0], source=source or self.source)


def _fig34_matches(doc: AHODesignDocument) -> bool:
    tr = modal_transform(FIG34_PLANT["M"], FIG34_PLANT["D"], FIG34_PLANT["K"], FIG34_PLANT["mode_shape"])
    modal = doc.modal
    try:
        return (np.allclose(tr.t_in, modal.t_in) and np.allclose(tr.t_out, modal.t_out)
                and math.isclose(tr.omega1, modal.omega) and math.isclose(tr.d, modal.d)
                and np.allclose(tr.delta, modal.delta))
    except (TypeError, ValueError):
        return False


class AHONominal(_AHOScenario):
    """``nominal`` (AHO): entrainment from rest of the design's plant.

    From ``z = z' = 0`` (the design layer's default initial state; controller at
    ``<name>_init``), the plant of design.json's ``plant`` (``M, D, K`` as the spec gave
    them; its ``plant_schedule`` is not applied here).  Design files without ``plant``:
    for one DOF the modal plant ``z'' + d z' + omega^2 z = u`` of design.json's ``modal``;
    for ``n`` DOF the plant of ``fig34`` when its modal data is the design's.  50 natural
    periods (the design layer's default run; 300 s for ``n`` DOF, as Fig. 3.4), measured
    over the last 10.
    """

    name = "nominal"
    description = "entrainment of the design's plant from rest"
    source = "design.json plant (or its modal data)"

    def build(self, doc: AHODesignDocument) -> Scenario:
        n = doc.n_dof
        modal = doc.modal
        if doc.plant is not None:
            M, D, K = (np.asarray(getattr(doc.plant, k), dtype=float) for k in ("M", "D", "K"))
            source = "design.json plant"
        elif n == 1:
            w, d = float(modal.omega), float(modal.d)
            M, D, K = np.eye(1), np.array([[d]]), np.array([[w * w]])
            source = "design.json modal: z'' + d z' + omega^2 z = u"
        elif _fig34_matches(doc):
            M, D, K = FIG34_PLANT["M"], FIG34_PLANT["D"], FIG34_PLANT["K"]
            source = "thesis sec. 3.6.3 plant (its modal data is the design's)"
        else:
            raise SpecError(f"--scenario {self.name}: the AHO design.json has no plant for n > 1 (only its mode); "
                            f"use --scenario {Fig34.name} for the thesis plant")
        t_end = 50 * 2 * math.pi / float(modal.omega) if n == 1 else 300.0  # n DOF: the 300 s of Fig. 3.4
        return self._aho(doc, [(0.0, M, D, K)], np.zeros(2 * n), t_end, [MEASURE_PERIODS], source)


class Fig33(_AHOScenario):
    """``fig33``: thesis Fig. 3.3, the plant switching under the AHO: the design's own ``[[plant_schedule]]``.

    The thesis: ``(m, d, k) = (1, 2, 4)`` switching to ``(1, 5, 16)`` at 30 s, from
    ``z(0) = z'(0) = 1``, 60 s; windows: the last 10 periods (``omega = 4``) and the 5 before
    the switch (``omega = 2``).  That switch is the bundled thesis_fig33 spec's
    ``[[plant_schedule]]``, which its design's envelope covers (the output limit takes every
    entry's orbit).  So the scenario runs a design's own schedule: its plant, then each entry
    from its time on, the run as long again as the last phase before the last switch (60 s for
    the thesis), from ``z(0) = a``, ``z'(0) = a omega_n / 2`` (the thesis's start in the ratio
    of the design's amplitude and natural frequency to the thesis design's 1 and 2: the
    thesis's run, bit for bit, on thesis_fig33).  Windows: 5 natural periods before each
    switch, the last 10 periods of the run (headline).  A 1-DOF AHO with a plant and a
    schedule; a design without a schedule is refused (exit 2) naming the spec's table: Fig.
    3.3's switch run on a design that was not made for it leaves its envelope (a plant whose
    natural frequency doubles needs several times the force its orbit does).
    """

    name = "fig33"
    description = "thesis Fig. 3.3: the design's [[plant_schedule]] (thesis: (1, 2, 4) -> (1, 5, 16) at 30 s)"
    source = "thesis sec. 3.6.2, Fig. 3.3 (the design's plant schedule)"

    def build(self, doc: AHODesignDocument) -> Scenario:
        w = _aho_world(doc, self.name)
        if doc.plant is None or not doc.plant_schedule:
            raise SpecError(f"--scenario {self.name}: runs the design's plant schedule (thesis Fig. 3.3's switch); "
                            "this design has none: give the spec a [[plant_schedule]] table, so its envelope "
                            "covers the plants it switches to")
        entries = sorted(doc.plant_schedule, key=lambda e: float(e.t))
        schedule = [(0.0, doc.plant.M, doc.plant.D, doc.plant.K)] + [(float(e.t), e.M, e.D, e.K) for e in entries]
        times = [float(p[0]) for p in schedule]
        t_end = times[-1] + (times[-1] - times[-2])
        xp0 = np.array([1.0 * (w.a / FIG33_REFERENCE.a),
                        1.0 * ((w.a * w.omega) / (FIG33_REFERENCE.a * FIG33_REFERENCE.omega))])
        return self._aho(doc, schedule, xp0, t_end, [5] * len(entries) + [MEASURE_PERIODS])


def _aho_world(doc: AHODesignDocument, name: str) -> World:
    """The world of a 1-DOF AHO design: its plant (or the modal plant ``z'' + d z' + omega^2 z = u``), its amplitude,
    the plant's natural frequency ``sqrt(k / m)``; :class:`SpecError` for an n-DOF AHO."""
    if doc.n_dof != 1:
        raise SpecError(f"--scenario {name}: needs a 1-DOF AHO (this design has n = {doc.n_dof})")
    if doc.plant is not None:
        m, d, k = (float(np.asarray(getattr(doc.plant, q), dtype=float).ravel()[0]) for q in ("M", "D", "K"))
    else:
        m, d, k = 1.0, float(doc.modal.d), float(doc.modal.omega) ** 2
    return World(m=m, d=d, k=k, alpha=0.0, beta=0.0, a=float(doc.params.amplitude), omega=math.sqrt(k / m))


class Fig34(_AHOScenario):
    """``fig34``: thesis Fig. 3.4, the 3-DOF plant of sec. 3.6.3 (:data:`FIG34_PLANT`).

    ``M = I``, ``D``, ``K`` as printed, from ``z(0) = z'(0) = (1, 1, 1)``, 300 s, the last
    10 periods of ``omega_1 = 3``.  Needs a 3-DOF AHO.
    """

    name = "fig34"
    description = "thesis Fig. 3.4: 3-DOF modal system of sec. 3.6.3"
    source = "thesis sec. 3.6.3, Fig. 3.4"

    def build(self, doc: AHODesignDocument) -> Scenario:
        schedule = [(0.0, FIG34_PLANT["M"], FIG34_PLANT["D"], FIG34_PLANT["K"])]
        return self._aho(doc, schedule, np.ones(6), 300.0, [MEASURE_PERIODS])
