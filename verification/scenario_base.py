"""The interface of a verification scenario: :class:`ScenarioDefinition` and :class:`ScenarioRun`.

The definitions themselves are in :mod:`.scenarios_rio` and :mod:`.scenarios_aho`, and
listed in :data:`cpgdesign.verification.scenarios.REGISTRY`.
"""

from __future__ import annotations

import copy
import math

from dataclasses import dataclass
from typing import Callable, ClassVar

from cpgdesign.design.models.sampled_world import TRACKING_MAX

from .cosim import LoopResult, Scenario
from .metrics import window_failures

__all__ = ["ScenarioDefinition", "ScenarioRun", "MEASURE_PERIODS", "TRACKING_CHECKS"]

#: Periods each headline metric is taken over (docs/documents.md: "the last 10 periods").
MEASURE_PERIODS = 10

#: Pass limits of a scenario with a human tracking ``z_d``.
TRACKING_CHECKS = {"tracking_max": TRACKING_MAX, "effort_max": 1.0}


@dataclass(frozen=True)
class ScenarioRun:
    """What :meth:`ScenarioDefinition.extra_metrics` sees of a finished, finite run.

    Attributes
    ----------
    design : DesignDocument
    scenario : Scenario
        The scenario as built for ``design``.
    loop : LoopResult
        Its closed loop with the generated C (the target's run).
    rerun : callable
        ``rerun(scenario) -> LoopResult``: another scenario closed with a fresh host build
        of the same C (same ``real``).
    host : HostController or None
        A host build of the same C (its struct is the caller's to copy, not to step), when one exists.
    """

    design: object
    scenario: Scenario
    loop: LoopResult
    rerun: Callable[[Scenario], LoopResult]
    host: object = None


class ScenarioDefinition:
    """A verification scenario: its names, how to build it, and its own metrics and checks.

    Subclasses set the class attributes and implement :meth:`build`; the generic pass
    checks of every window (:func:`~.metrics.window_failures`, driven by :attr:`checks`)
    apply to all of them.

    Attributes
    ----------
    name : str
        ``--scenario`` name (unique per controller kind).
    kinds : tuple of str
        Controller kinds (:data:`KINDS`) it applies to.
    description : str
        One line (``--help``, ``verify.json`` ``scenario_description``).
    source : str
        Where its numbers come from (``verify.json`` ``scenario_source``; a design may
        make it more precise).
    checks : dict
        Pass limits (:attr:`~.cosim.Scenario.checks`), reported in ``thresholds``.
    """

    name: ClassVar[str] = ""
    kinds: ClassVar[tuple] = ()
    description: ClassVar[str] = ""
    source: ClassVar[str] = ""
    checks: ClassVar[dict] = {}
    #: The generated controller's soft start in design periods and in samples (:meth:`for_controller`; 0: none).
    soft_start_periods: float = 0.0
    soft_start_samples: int = 0
    #: ``<name>_engage`` keeps the controller's state at a switch-on (:meth:`for_controller`; False: it is init).
    engage_keeps_state: bool = False

    def for_controller(self, dc) -> "ScenarioDefinition":
        """This definition for the generated controller ``dc`` (its soft start), a copy.

        A scenario whose human relies on the machine's force from the moment the controller
        is initialised measures after the soft start's ramp (:meth:`soft_start_time`).

        Parameters
        ----------
        dc : DiscreteController
            The controller being verified (:attr:`~cpgdesign.codegen.discrete.Envelope.soft_start_periods`).

        Returns
        -------
        ScenarioDefinition
        """
        out = copy.copy(self)
        out.soft_start_periods = float(getattr(dc.envelope, "soft_start_periods", 0.0) or 0.0)
        out.soft_start_samples = int(getattr(dc.envelope, "soft_start", 0) or 0)
        out.engage_keeps_state = bool(getattr(dc, "engage_keeps_state", False))
        return out

    def soft_start_time(self, doc) -> float:
        """Seconds of the soft start's ramp: whole design periods ``2 pi / omega`` of ``doc``'s target (0: none)."""
        if self.soft_start_periods <= 0:
            return 0.0
        omega = getattr(getattr(doc, "target", None), "omega", None) or getattr(doc, "omega_d", None)
        return math.ceil(self.soft_start_periods - 1e-9) * 2 * math.pi / float(omega)

    def build(self, doc) -> Scenario:
        """The scenario for the design ``doc`` (a design document of one of :attr:`kinds`).

        Raises
        ------
        SpecError
            The design lacks what the scenario needs.
        """
        raise NotImplementedError

    def extra_metrics(self, run: ScenarioRun) -> dict:
        """``verify.json`` keys of this scenario's own metrics (none by default).

        Parameters
        ----------
        run : ScenarioRun

        Returns
        -------
        dict
            Keys of :class:`~cpgdesign.design.documents.VerifyDocument`.
        """
        return {}

    def extra_failures(self, extra: dict, sc: Scenario) -> list[str]:
        """The checks on :meth:`extra_metrics` that fail (none by default)."""
        return []

    def failures(self, sc: Scenario, windows: dict, extra: dict) -> list[str]:
        """Every failed check of the scenario: each window's limits, then :meth:`extra_failures`.

        Parameters
        ----------
        sc : Scenario
        windows : dict
            :func:`~.metrics.window_metrics` by window name.
        extra : dict
            :meth:`extra_metrics` (empty when the run was not finite).

        Returns
        -------
        list of str
        """
        out = [msg for w in sc.windows for msg in window_failures(sc, w, windows[w.name])]
        return out + (self.extra_failures(extra, sc) if extra else [])

    def _scenario(self, **fields) -> Scenario:
        """A :class:`~.cosim.Scenario` with this definition's name, description, source and checks."""
        fields.setdefault("source", self.source)
        fields.setdefault("engage_keeps_state", self.engage_keeps_state)
        return Scenario(name=self.name, description=self.description, checks=dict(self.checks), **fields)
