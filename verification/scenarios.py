"""The verification scenarios: the registry of :class:`~.scenario_base.ScenarioDefinition` objects.

A definition knows its name, the controller kinds it applies to (design.json
``controller``: ``rio`` for a 1-DOF RIO, ``rio_modal`` for an n-DOF RIO, ``aho``), its
one-line description and its source.  It builds its :class:`~.cosim.Scenario` for a design
(the seeds' simulations and experiments: the plant phases, the human, the windows and the
pass limits), and may add metrics and pass checks of its own to the generic ones
(:meth:`~.scenario_base.ScenarioDefinition.extra_metrics`,
:meth:`~.scenario_base.ScenarioDefinition.extra_failures`).  The verification run
(:func:`cpgdesign.verification.run.verify`) calls these hooks only and names no scenario.

The definitions are in :mod:`.scenarios_rio` (:class:`~.scenarios_rio.RIONominal`,
:class:`~.scenarios_rio.ThesisTable21`, :class:`~.scenarios_rio.PaperFig2`,
:class:`~.scenarios_rio.PhysicalLoad`, :class:`~.scenarios_rio.SwitchOn`, :class:`~.scenarios_rio.RIOModalNominal`,
:class:`~.scenarios_rio.RIOModalSwitchOn`), :mod:`.scenarios_rig` (:class:`~.scenarios_rig.RigScenario`) and
:mod:`.scenarios_aho` (:class:`~.scenarios_aho.AHONominal`, :class:`~.scenarios_aho.Fig33`,
:class:`~.scenarios_aho.Fig34`); each class's docstring describes its scenario.
:data:`SCENARIOS` (name -> description, per controller kind) and :func:`scenario_names` are
read off :data:`REGISTRY`: they are the names of ``cpgdesign verify --help`` and of
docs/commands.md.
"""

from __future__ import annotations

from cpgdesign.design.documents import parse_design
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import KINDS as CONTROLLER_KINDS

from .cosim import Scenario
from .scenario_base import ScenarioDefinition, ScenarioRun
from .settings import DEFAULT_SCENARIO
from .scenarios_aho import FIG34_PLANT, AHONominal, Fig33, Fig34
from .scenarios_rig import RigScenario
from .scenarios_rio import (PHYSICAL_LOAD_PLANT, SWITCH_ON, SWITCH_ON_MAX, PaperFig2, PhysicalLoad, RIOModalNominal,
                            RIOModalSwitchOn, RIONominal, SwitchOn, ThesisTable21, multi_plant, paper_fig2_design)
from .signals import fourier_series, rio_feedforward

__all__ = [
    "ScenarioDefinition",
    "ScenarioRun",
    "REGISTRY",
    "KINDS",
    "SCENARIOS",
    "scenario_names",
    "scenario_definition",
    "build_scenario",
    "paper_fig2_design",
    "rio_feedforward",
    "fourier_series",
    "PHYSICAL_LOAD_PLANT",
    "FIG34_PLANT",
    "SWITCH_ON",
    "SWITCH_ON_MAX",
    "multi_plant",
    "physical_load_scenario",
]

#: Controller kinds (design.json ``controller``), in the order of :data:`SCENARIOS`: the registry's
#: (:data:`cpgdesign.design.kinds.KINDS`).
KINDS = tuple(CONTROLLER_KINDS)

#: Every scenario, in the order of ``--help`` and docs/commands.md.
REGISTRY = (RIONominal(), ThesisTable21(), PaperFig2(), PhysicalLoad(), SwitchOn(), RigScenario(), RIOModalNominal(),
            RIOModalSwitchOn(), AHONominal(), Fig33(), Fig34())

#: Scenario names and one-line descriptions, per controller kind (read off :data:`REGISTRY`).
SCENARIOS = {kind: {d.name: d.description for d in REGISTRY if kind in d.kinds} for kind in KINDS}


def scenario_names(controller: str) -> list[str]:
    """Scenario names available for a controller kind (:data:`KINDS`; none for another)."""
    return list(SCENARIOS.get(controller, {}))


def scenario_definition(controller: str, name: str | None = None) -> ScenarioDefinition:
    """The definition of scenario ``name`` (default :data:`~.settings.DEFAULT_SCENARIO`) for a controller kind.

    Parameters
    ----------
    controller : str
        design.json ``controller`` (:data:`KINDS`).
    name : str, optional

    Returns
    -------
    ScenarioDefinition

    Raises
    ------
    SpecError
        No such scenario for this kind; the message lists the known names.
    """
    name = DEFAULT_SCENARIO if name is None else name
    for d in REGISTRY:
        if d.name == name and controller in d.kinds:
            return d
    known = ", ".join(scenario_names(controller)) or "none"
    raise SpecError(f"--scenario: unknown scenario {name!r} for a {controller} controller (known: {known})")


def build_scenario(name: str | None, doc) -> Scenario:
    """The scenario ``name`` (default ``"nominal"``) for the design ``doc``.

    Parameters
    ----------
    name : str or None
    doc : DesignDocument or dict
        The design (a dict is parsed through :func:`cpgdesign.design.documents.parse_design`).

    Returns
    -------
    Scenario

    Raises
    ------
    SpecError
        Unknown scenario for this controller, or the design lacks what it needs.
    """
    if isinstance(doc, dict):
        doc = parse_design(doc)
    return scenario_definition(doc.controller, name).build(doc)


def physical_load_scenario(doc, running: bool = False, dc=None) -> Scenario:
    """The scenario of :class:`~.scenarios_rio.PhysicalLoad` (``running``: no init at switch-on; ``dc``: the
    controller whose soft start the run waits out, :meth:`~.scenario_base.ScenarioDefinition.for_controller`)."""
    definition = PhysicalLoad() if dc is None else PhysicalLoad().for_controller(dc)
    return definition.build(doc, running=running)
