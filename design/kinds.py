"""The controller kinds: the one place that declares each kind of design.json ``controller``.

A design names its controller by ``controller`` (the discriminator of design.json):

``"rio"``
    the 1-DOF RIO of Theorem 2 (a 1-DOF plant and ``[rio]``);
``"rio_modal"``
    one RIO per mode, Theorem 3 (an n-DOF plant and ``[rio]``);
``"aho"``
    the adaptive Andronov-Hopf oscillator of thesis ch. 3 (``[aho]`` and no ``[rio]``).

Each :class:`ControllerKind` of :data:`KINDS` declares, once, what every layer needs to know
of its kind: the design document class, how a spec of the kind is recognised
(:func:`kind_for_spec`), the design procedure, the controller the design layer builds
(:func:`cpgdesign.design.models.controller.controller_of`), the certificate codegen recomputes
(:func:`cpgdesign.design.certify.recertify`), the world of the sampled-data certificate
(:func:`cpgdesign.codegen.sampled.sampled_world`), the design figures and report, the policy
data of the generated C (its output rule, soft start, offset test and ``<name>_engage``) and
what the verification and the ``example`` command do for it.  The other modules ask the
registry (:func:`kind_of`) instead of comparing ``controller`` with a kind's name.

The callables are named by ``"module:attribute"`` (:class:`Lazy`) and imported on their
first call, so importing this module imports nothing but :mod:`cpgdesign.design.errors`:
every module of the toolkit may import it without an import cycle.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

from cpgdesign.design.errors import SpecError

__all__ = ["ControllerKind", "Lazy", "KINDS", "kind_of", "kind_for_spec", "SOFT_START_PERIODS"]

#: The soft start matched to the ``switch_on`` scenario's human, in design periods: 10 time constants of its
#: adaptation time constant of one design period (``codegen/envelope.py`` module notes); the RIO kinds' default.
SOFT_START_PERIODS = 10.0


@dataclass(frozen=True)
class Lazy:
    """A callable named by ``"module:attribute"``, imported on its first call.

    Attributes
    ----------
    ref : str
        ``"package.module:name"``.
    """

    ref: str

    def resolve(self):
        """The object :attr:`ref` names (its module imported if it is not yet)."""
        module, _, name = self.ref.partition(":")
        return getattr(importlib.import_module(module), name)

    def __call__(self, *args, **kwargs):
        return self.resolve()(*args, **kwargs)


@dataclass(frozen=True)
class ControllerKind:
    """What the toolkit knows of one controller kind (module notes).

    Attributes
    ----------
    name : str
        design.json ``controller``.
    label : str
        A human label (``"1-DOF RIO"``).
    document_ref : str
        ``"module:Class"`` of the design document class (:attr:`document`).
    recognises : callable
        ``spec -> bool``: the spec is designed for this kind (exactly one kind recognises a spec).
    design : callable
        ``(spec, options=None, progress=None) -> procedure``: the design procedure (``RIODesign``,
        ``RIOMultiDesign``, ``AHODesign``), whose ``document()`` is the design.json.
    build_controller : callable
        ``doc -> DesignController``: the controller the design describes.
    certify : callable
        ``(doc, label) -> Certificate``: the certificate recomputed from the document's parameters.
    sampled_world : callable
        ``doc -> SampledWorld | None``: the continuous world of the sampled-data certificate.
    write_figures : callable
        ``(procedure, spec, out, robust=None) -> None``: the design figures ``rio design`` /
        ``aho design`` write into the directory ``out``.
    force_output : callable
        ``spec -> bool``: the spec's controller has a force output (C can be generated for it).
    discrete_output : {"start", "end"}
        The state the sampled force is computed from
        (:func:`cpgdesign.design.models.controller.discrete_step` ``output``).
    soft_start_periods : float
        The generated C's default soft start, in design periods (0: none).
    offset_needs_force : bool
        The offset test latches only while the force is on (the stuck test's ``force_on``): the RIO reads ``z``
        through a filter with a zero at ``s = 0``, so an offset with no force moves nothing (a handle left off
        centre on a load without stiffness); the AHO takes ``z`` unfiltered (an offset shifts its oscillation).
    offset_arm_periods : float
        Design periods the C's offset test waits after init or engage, when longer than the soft start.
    engage_keeps_state : bool
        ``<name>_engage`` may keep the state (when the design is forced-stable:
        :func:`cpgdesign.design.rio.switch_on.engage_keeps_state`); False: it is ``<name>_init``.
    has_human : bool
        The design's loop has a human model (the verification's loop: plant and human, or plant only).
    reference_loop : str
        The continuous-time loop the verification compares the C with
        (``verification/references.py``): ``"closed_loop"`` the RIO's closed loop (13), ``"modal_closed_loop"``
        the n-DOF closed loop (2.21) + (2.26), ``"controller"`` the plant with :attr:`build_controller`'s ``f, h``.
    example_stages : tuple of str
        The stages ``cpgdesign example`` runs before ``codegen`` (``cli/example.py``), in order.
    scenario_from_spec_name : bool
        The example verifies the C with the scenario the spec's name ends in, when it fits.
    robust_design : callable or None
        ``(spec, options=None, progress=None) -> RobustDesign`` for a spec with ``[uncertainty]``;
        None: the kind's design ignores ``[uncertainty]``.
    format_report : callable or None
        ``procedure -> str``: the design's ``report.md``; None: the list of its conditions.
    """

    name: str
    label: str
    document_ref: str
    recognises: Callable
    design: Callable
    build_controller: Callable
    certify: Callable
    sampled_world: Callable
    write_figures: Callable
    force_output: Callable
    discrete_output: str
    soft_start_periods: float
    offset_arm_periods: float
    engage_keeps_state: bool
    offset_needs_force: bool
    has_human: bool
    reference_loop: str
    example_stages: tuple
    scenario_from_spec_name: bool
    robust_design: Callable | None = None
    format_report: Callable | None = None

    @property
    def document(self) -> type:
        """The design document class (``DesignDocument`` subclass whose ``CONTROLLER`` is :attr:`name`)."""
        return Lazy(self.document_ref).resolve()


# ----------------------------------------------------------------------------- recognising a spec
def _is_aho(spec) -> bool:
    """``[aho]`` and no ``[rio]``."""
    return spec.aho is not None and spec.rio is None


def _is_multi_dof(spec) -> bool:
    """An n-DOF plant, ``n > 1``."""
    return spec.plant is not None and spec.plant.n > 1


def _recognises_rio(spec) -> bool:
    """1 DOF, or no plant (the design then names the missing table)."""
    return not _is_aho(spec) and not _is_multi_dof(spec)


def _recognises_rio_modal(spec) -> bool:
    """An n-DOF plant and not an AHO spec."""
    return not _is_aho(spec) and _is_multi_dof(spec)


def _always(_spec) -> bool:
    """Every spec (a RIO always has a force output)."""
    return True


def _aho_force_output(spec) -> bool:
    """In oscillator mode the AHO adapts to ``[input]`` and has no force output."""
    return spec.aho.mode == "entrainment"


# ----------------------------------------------------------------------------- the design procedures
def _design_rio(spec, options=None, progress=None):
    """:func:`cpgdesign.design.rio.design.design_rio` (Theorem 2; ``[uncertainty]`` ignored)."""
    from cpgdesign.design.rio.design import design_rio

    return design_rio(spec, options, progress=progress)


def _robust_design_rio(spec, options=None, progress=None):
    """:func:`cpgdesign.design.rio.robust_design.robust_design` (a spec with ``[uncertainty]``)."""
    from cpgdesign.design.rio.robust_design import robust_design

    return robust_design(spec, options, progress=progress)


def _design_rio_modal(spec, options=None, progress=None):
    """:func:`cpgdesign.design.rio.modal.procedure.design_multi` (Theorem 3; ``progress`` unused)."""
    from cpgdesign.design.rio.modal.procedure import design_multi

    return design_multi(spec, None, options=options)


def _design_aho(spec, options=None, progress=None):
    """:func:`cpgdesign.design.aho.design.design_aho` (Lemma 1 and the gain sweep; ``options``, ``progress``
    unused)."""
    from cpgdesign.design.aho.design import design_aho

    return design_aho(spec)


_DOCUMENTS = "cpgdesign.design.documents.design"
_CONTROLLERS = "cpgdesign.design.models.controller"
_WORLDS = "cpgdesign.design.models.sampled_world"

#: Every controller kind by design.json ``controller``, in the order of the schema and of the scenario tables.
KINDS: dict[str, ControllerKind] = {k.name: k for k in (
    # The RIO kinds: the force from the state at the start of the sample; the soft start matched to the switch_on
    # human; the offset test armed with the soft start; <name>_engage keeps the state of a forced-stable design
    # (driven by z with its force off it converges to the orbit); a human model in the loop (paper (6), Theorem 3).
    ControllerKind(
        name="rio", label="1-DOF RIO", document_ref=f"{_DOCUMENTS}:RIODesignDocument",
        recognises=_recognises_rio, design=_design_rio,
        build_controller=Lazy(f"{_CONTROLLERS}:rio_of"), certify=Lazy("cpgdesign.design.certify.rio:certify"),
        sampled_world=Lazy(f"{_WORLDS}:rio_world"), write_figures=Lazy("cpgdesign.design.figures.rio:design_figures"),
        force_output=_always, discrete_output="start", soft_start_periods=SOFT_START_PERIODS,
        offset_arm_periods=0.0, engage_keeps_state=True, offset_needs_force=True, has_human=True,
        reference_loop="closed_loop",
        example_stages=("region", "conditions", "rio_design"), scenario_from_spec_name=False,
        robust_design=_robust_design_rio, format_report=Lazy("cpgdesign.design.rio.design:format_report")),
    ControllerKind(
        name="rio_modal", label="modal n-DOF RIO", document_ref=f"{_DOCUMENTS}:RIOModalDesignDocument",
        recognises=_recognises_rio_modal, design=_design_rio_modal,
        build_controller=Lazy(f"{_CONTROLLERS}:rio_modal_of"),
        certify=Lazy("cpgdesign.design.certify.rio_modal:certify"), sampled_world=Lazy(f"{_WORLDS}:rio_modal_world"),
        write_figures=Lazy("cpgdesign.design.figures.modal:design_figures"), force_output=_always,
        discrete_output="start", soft_start_periods=SOFT_START_PERIODS, offset_arm_periods=0.0,
        engage_keeps_state=True, offset_needs_force=True, has_human=True, reference_loop="modal_closed_loop",
        example_stages=("modal_design",),
        scenario_from_spec_name=False),
    # The AHO: its force from the state at the end of the sample (no loop delay: a delay in its damping force is
    # a stiffness that lowers the entrained frequency); no soft start (its force starts at 0 and grows as its
    # damping estimate adapts); the offset test waits 20 design periods (thesis Fig. 3.4: a non-targeted DOF
    # displaced at t = 0 decays over about 20 periods); switched on from its initial state (it adapts to the
    # person instead of the plant while its force is off); no human model (thesis ch. 3).
    ControllerKind(
        name="aho", label="AHO", document_ref=f"{_DOCUMENTS}:AHODesignDocument",
        recognises=_is_aho, design=_design_aho,
        build_controller=Lazy(f"{_CONTROLLERS}:aho_of"), certify=Lazy("cpgdesign.design.certify.aho:certify"),
        sampled_world=Lazy(f"{_WORLDS}:aho_world"), write_figures=Lazy("cpgdesign.design.figures.aho:design_figures"),
        force_output=_aho_force_output, discrete_output="end", soft_start_periods=0.0, offset_arm_periods=20.0,
        engage_keeps_state=False, offset_needs_force=False, has_human=False, reference_loop="controller",
        example_stages=("aho_simulate", "aho_design"), scenario_from_spec_name=True),
)}


def kind_of(doc_or_name) -> ControllerKind:
    """The kind of a design document (its ``controller``) or of a kind's name.

    Parameters
    ----------
    doc_or_name : DesignDocument, object with ``controller``, or str

    Returns
    -------
    ControllerKind

    Raises
    ------
    SpecError
        Not a kind of :data:`KINDS`.
    """
    name = doc_or_name if isinstance(doc_or_name, str) else getattr(doc_or_name, "controller", None)
    kind = KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise SpecError(f"design: controller: unknown kind {name!r}")
    return kind


def kind_for_spec(spec) -> ControllerKind:
    """The kind a spec is designed for: the AHO (``[aho]`` and no ``[rio]``), the modal RIO (an n-DOF
    plant) or the 1-DOF RIO (1 DOF, or no plant: the design then names the missing table)."""
    return next(k for k in KINDS.values() if k.recognises(spec))
