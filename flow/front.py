"""The front door: design -> C -> verification from Python, in python-control's idiom.

``design(spec)`` makes the choice the command line makes (``rio design``, the modal RIO, the
robust design with ``[uncertainty]``, ``aho design``) and returns a :class:`DesignResult`; its
:meth:`~DesignResult.codegen` runs codegen's checks (:mod:`cpgdesign.codegen.pipeline`) and
writes the C; the :class:`Generated` it returns is the controller that ships
(:func:`cpgdesign.codegen.load_generated`) with :meth:`~Generated.verify`::

    from cpgdesign.flow import design

    d = design("design/spec/examples/physical_load.toml")
    print(d.report())
    g = d.codegen("out/physical_load/c/double")
    v = g.verify("nominal")
    assert v.document.pass_

The layers stay one-way (design never imports codegen, codegen never verification): this
package sits above them, next to the command line, which calls the same functions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from cpgdesign.codegen.loaded import GeneratedController, load_generated as _load_generated
from cpgdesign.codegen.pipeline import plan_codegen
from cpgdesign.codegen.settings import CodegenSettings
from cpgdesign.design.errors import SpecError
from cpgdesign.design.kinds import kind_for_spec, kind_of
from cpgdesign.design.spec.parse import Spec, load_spec

__all__ = ["design", "DesignResult", "Generated", "load_generated", "controller_kind", "write_design_figures"]


def controller_kind(spec: Spec) -> str:
    """The controller a spec is designed for: ``"aho"`` (``[aho]`` and no ``[rio]``), ``"rio_modal"``
    (an n-DOF plant) or ``"rio"`` (1 DOF, or no plant: the design then names the missing table); the kind
    that recognises the spec (:func:`cpgdesign.design.kinds.kind_for_spec`)."""
    return kind_for_spec(spec).name


def write_design_figures(kind: str, procedure, spec: Spec, out_dir, robust=None) -> list[Path]:
    """The figures of a design, as ``rio design`` / ``aho design`` write them into ``out_dir``: those of the
    kind (:attr:`cpgdesign.design.kinds.ControllerKind.write_figures`); the paths written."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    before = set(out.iterdir())
    kind_of(kind).write_figures(procedure, spec, out, robust=robust)
    return sorted(set(out.iterdir()) - before)


@dataclass
class Generated:
    """Generated C (:meth:`DesignResult.codegen`, :func:`load_generated`): the controller that ships.

    Attributes
    ----------
    gendir : Path
    controller : GeneratedController
        The toolkit's step of the C (``nlsys()``, ``step``, ``run``).
    certified : bool
        Codegen's checks held (False: written with ``force``); None when loaded from a directory.
    messages : list of str
        Codegen's summaries and warnings.
    """

    gendir: Path
    controller: GeneratedController
    certified: bool | None = None
    messages: list = field(default_factory=list)

    def nlsys(self):
        """The generated controller as a discrete ``control.NonlinearIOSystem``, equal to the C."""
        return self.controller.nlsys()

    def verify(self, scenario: str | None = None, target: str = "host", out_dir=None, **options):
        """Build the C and close the scenario's loop with it (``cpgdesign verify``).

        Parameters
        ----------
        scenario : str, optional
            Default: the nominal scenario.
        target : {"host", "qemu-cortex-m4", "fmu"}
        out_dir : path, optional
            Where ``verify.json`` is written (default: none written); the build goes to
            ``out_dir/build``, else a directory of its own under ``gendir``.
        **options
            Further :class:`cpgdesign.verification.settings.VerifySettings` fields (``rig``, ...).

        Returns
        -------
        cpgdesign.verification.run.VerifyResult
            ``.document`` is ``verify.json`` (``.pass_``, ``.failed``).
        """
        from cpgdesign.verification.run import verify

        out = Path(out_dir) if out_dir is not None else None
        build = (out / "build") if out is not None else self.gendir / "build"
        vr = verify(self.gendir, target=target, scenario=scenario, build_dir=build, **options)
        if out is not None:
            out.mkdir(parents=True, exist_ok=True)
            vr.document.write(out / vr.document.FILE)
        return vr


def load_generated(gendir) -> Generated:
    """A directory written by ``cpgdesign codegen`` as :class:`Generated` (:func:`cpgdesign.codegen.load_generated`)."""
    return Generated(gendir=Path(gendir), controller=_load_generated(gendir))


@dataclass
class DesignResult:
    """A design (:func:`design`): the procedure's result, its document, report, figures and the way to C.

    Attributes
    ----------
    spec : Spec
        The spec as designed (with the chosen values where the spec left them out).
    kind : str
        The controller kind (:data:`cpgdesign.design.kinds.KINDS`: ``"rio"``, ``"rio_modal"``, ``"aho"``).
    procedure
        The design procedure's own result (``RIODesign``, ``MultiDesign`` or ``AHODesign``).
    robust
        The robust design with ``[uncertainty]`` (else None).
    """

    spec: Spec
    kind: str
    procedure: object
    robust: object = None

    @property
    def document(self):
        """The ``design.json`` document."""
        return self.procedure.document()

    @property
    def verified(self) -> bool:
        return bool(self.procedure.verified)

    @property
    def failed(self) -> list[str]:
        """The conditions that did not hold."""
        f = self.procedure.failed
        return list(f() if callable(f) else f)

    def report(self) -> str:
        """The design report (Markdown): ``rio design``'s report.md for a 1-DOF RIO (the kind's
        :attr:`~cpgdesign.design.kinds.ControllerKind.format_report`), else the conditions."""
        format_report = kind_of(self.kind).format_report
        if format_report is not None:
            return format_report(self.procedure)
        doc = self.document
        lines = [f"# {self.spec.name}: {self.kind} design", "",
                 f"**{'verified' if self.verified else 'NOT verified: failed ' + ', '.join(self.failed)}**", ""]
        values = getattr(self.procedure, "condition_values", None)
        values = values() if callable(values) else {}
        for cond, ok in (getattr(doc, "conditions", None) or {}).items():
            lines.append(f"- {cond}: {'ok' if ok else 'FAILED'}" + (f" ({values[cond]})" if cond in values else ""))
        return "\n".join(lines) + "\n"

    def plot(self, out_dir) -> list[Path]:
        """Write the design's figures into ``out_dir`` (those of ``rio design`` / ``aho design``); their paths."""
        return write_design_figures(self.kind, self.procedure, self.spec, out_dir, self.robust)

    def write(self, out_dir) -> Path:
        """``design.json``, ``report.md`` and the figures into ``out_dir``; the path of ``design.json``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        self.document.write(out / "design.json")
        (out / "report.md").write_text(self.report())
        self.plot(out)
        return out / "design.json"

    def codegen(self, out_dir, *, real: str = "double", dt: float | str = 0.001, force: bool = False,
                fmu: bool = False, u_max: float | None = None, substeps: int | None = None,
                compensation_tol: float = 0.05, progress: Callable | None = None, **envelope) -> Generated:
        """Codegen's checks and the C into ``out_dir`` (``cpgdesign codegen``; :mod:`cpgdesign.codegen.pipeline`).

        ``dt="auto"`` chooses the sample time; ``**envelope`` are the envelope's options
        (``z_max``, ``sensor_noise``, ``offset_max``, ...: :data:`cpgdesign.codegen.settings.ENVELOPE_OPTIONS`).

        Raises
        ------
        SpecError
            Bad settings, or codegen refused (its reason; ``force=True`` generates anyway).
        """
        auto = dt == "auto"
        settings = CodegenSettings(real=real, dt=0.001 if auto else dt, u_max=u_max, substeps=substeps,
                                   compensation_tol=compensation_tol, **envelope)
        plan = plan_codegen(self.document, settings, auto_dt=auto, force=force, progress=progress)
        if plan.refused is not None:
            raise SpecError(f"codegen refused: {plan.refused}")
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        plan.write(out, fmu=fmu)
        return Generated(gendir=out, controller=_load_generated(out), certified=plan.certified,
                         messages=list(plan.messages))


def design(spec, *, options=None, progress: Callable | None = None) -> DesignResult:
    """Design the controller a spec asks for, as ``cpgdesign rio design`` / ``aho design`` / ``example`` do.

    Parameters
    ----------
    spec : str, Path or Spec
        A spec TOML (docs/spec.md) or a parsed one.
    options : cpgdesign.design.rio.design.DesignOptions, optional
        The RIO procedure's options.
    progress : callable, optional
        Called with a line of text as a long choice goes on.

    Returns
    -------
    DesignResult

    Raises
    ------
    SpecError
        Bad input (the spec, a missing table).
    """
    if not isinstance(spec, Spec):
        spec = load_spec(spec)
    kind = kind_for_spec(spec)
    if spec.uncertainty is not None and kind.robust_design is not None:
        rd = kind.robust_design(spec, options, progress=progress)
        return DesignResult(spec=rd.design.spec, kind=kind.name, procedure=rd.design, robust=rd)
    procedure = kind.design(spec, options, progress=progress)
    # a procedure that chose values the spec left out (the 1-DOF RIO) carries the spec as designed
    return DesignResult(spec=getattr(procedure, "spec", spec), kind=kind.name, procedure=procedure)
