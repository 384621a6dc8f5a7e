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
from cpgdesign.design.spec.parse import Spec, load_spec

__all__ = ["design", "DesignResult", "Generated", "load_generated", "controller_kind", "write_design_figures"]


def controller_kind(spec: Spec) -> str:
    """The controller a spec is designed for: ``"aho"`` (``[aho]`` and no ``[rio]``), ``"rio_modal"``
    (an n-DOF plant) or ``"rio"`` (1 DOF, or no plant: the design then names the missing table)."""
    if spec.aho is not None and spec.rio is None:
        return "aho"
    if spec.plant is not None and spec.plant.n > 1:
        return "rio_modal"
    return "rio"


def write_design_figures(kind: str, procedure, spec: Spec, out_dir, robust=None) -> list[Path]:
    """The figures of a design, as ``rio design`` / ``aho design`` write them into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    before = set(out.iterdir())
    if kind == "aho":
        from cpgdesign.design.figures.aho import plot_gain_sweep, plot_multipliers

        plot_multipliers(procedure.floquet.multipliers, out / "floquet.png", f"{spec.name}: Floquet multipliers")
        if procedure.sweep is not None:
            plot_gain_sweep(procedure.sweep, out / "gain_sweep.png", f"{spec.name}: gain sweep")
    elif kind == "rio_modal":
        from cpgdesign.design.figures.modal import plot_design_multi

        plot_design_multi(procedure, out)
    else:
        from cpgdesign.design.figures.common import plot_zeta_scan, save_figure
        from cpgdesign.design.figures.rio import plot_h_sweep, plot_orbit

        des, spec = procedure, procedure.spec
        if des.choice is not None:
            from cpgdesign.design.figures.choice import choice_figure

            choice_figure(des.choice, out / "choice.png", spec.name)
        plot_zeta_scan(des.scan, out / "zeta_scan.png", spec.name, zeta_design=des.orbit.zeta)
        hc = des.h_choice
        plot_h_sweep(hc.sweep, out / "floquet.png", spec.name, interval=des.scan.interval, theorem1=hc.theorem1,
                     chosen=(des.h, des.floquet.floquet_max, des.orbit.zeta, des.damping[2]))
        plot_orbit(des.orbit, des.g, spec.rio.delta, out / "orbit.png", spec.name)
        if robust is not None:
            from cpgdesign.design.figures.robust import robust_design_figure

            save_figure(robust_design_figure(robust, title=f"{spec.name}: robust design, "
                                             + ("certified over the whole set" if robust.certified
                                                else "NOT certified")), out / "robust_design.png")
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
    kind : {"rio", "rio_modal", "aho"}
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
        """The design report (Markdown): ``rio design``'s report.md for a 1-DOF RIO, else the conditions."""
        if self.kind == "rio":
            from cpgdesign.design.rio.design import format_report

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
    kind = controller_kind(spec)
    if kind == "aho":
        from cpgdesign.design.aho.design import design_aho

        return DesignResult(spec=spec, kind=kind, procedure=design_aho(spec))
    if kind == "rio_modal":
        from cpgdesign.design.rio.modal import design_multi

        return DesignResult(spec=spec, kind=kind, procedure=design_multi(spec, None, options=options))
    if spec.uncertainty is not None:
        from cpgdesign.design.rio.robust_design import robust_design

        rd = robust_design(spec, options, progress=progress)
        return DesignResult(spec=rd.design.spec, kind=kind, procedure=rd.design, robust=rd)
    from cpgdesign.design.rio.design import design_rio

    des = design_rio(spec, options, progress=progress)
    return DesignResult(spec=des.spec, kind=kind, procedure=des)
