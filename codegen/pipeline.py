"""Codegen's policy, once: what ``cpgdesign codegen`` checks before it writes, for the CLI and for Python.

:func:`plan_codegen` takes a design (a ``design.json`` path or a document) and the settings and
decides, before anything is written:

1. a design that claims ``verified`` has its certificate recomputed (:func:`cpgdesign.design.certify.recertify`);
   a disagreement refuses (``force`` generates anyway, not certified);
2. ``auto_dt``: the longest sample time of :data:`~.sampled.RATES_HZ` whose sampled-data
   certificate holds (none holds: refused; ``force`` takes the fastest);
3. the sampled-data certificate of the step at ``dt`` (:func:`~.generate.sampled_for`); failing,
   refused (``force``: generated with ``sampled_certified`` false).

The :class:`CodegenPlan` then writes into a directory (:meth:`CodegenPlan.write`): the CLI
passes its staged directory (a failing run leaves ``--out`` as it was), Python callers any
directory. ``cpgdesign.codegen.generate`` alone skips 1-3; this is what the command, the
example and the Python front door (:mod:`cpgdesign.flow`) call.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from cpgdesign.design.certify import recertify

from .controllers import continuous_controller
from .discrete import discrete_controller
from .generate import design_source, generate, sampled_for
from .sampled import RATES_HZ, check_sample_time, choose_dt, sampled_world
from .settings import CodegenSettings

__all__ = ["CodegenPlan", "plan_codegen", "SAMPLED_FIGURE"]

#: The figure an automatic sample time writes: the certificate against the sample time.
SAMPLED_FIGURE = "sampled.png"


@dataclass
class CodegenPlan:
    """What codegen will write, decided (:func:`plan_codegen`).

    Attributes
    ----------
    design : DesignDocument
    label : str
        The design's file (``"design"`` for a document in memory), for messages.
    settings : CodegenSettings
        With the chosen ``dt``.
    force : bool
    refused : str or None
        Why nothing may be written (the first check that failed, with what ``force`` would do).
    certified : bool
        Every check held (False: generated with ``force`` past a failed one).
    messages : list of str
        The checks' summaries and warnings, as the command prints them after writing.
    tried : list
        The sampled-data certificates an automatic sample time tried (its figure).
    sampled : SampledCertificate or None
        The sampled-data certificate at ``dt`` (None: the design has no plant to close the loop with).
    """

    design: object
    label: str
    settings: CodegenSettings
    force: bool
    refused: str | None = None
    certified: bool = True
    messages: list = field(default_factory=list)
    tried: list = field(default_factory=list)
    sampled: object = None

    def write(self, out_dir, fmu: bool = False) -> list[Path]:
        """Write the C (and ``sampled.png`` after an automatic sample time, the FMU with ``fmu``) into ``out_dir``.

        Raises
        ------
        ValueError
            The plan was refused.
        """
        if self.refused is not None:
            raise ValueError(f"codegen refused: {self.refused}")
        out = Path(out_dir)
        written = generate(self.design, out, self.settings, force=self.force, sampled=self.sampled)
        if self.tried:
            from cpgdesign.design.figures.common import save_figure
            from cpgdesign.design.figures.sampled import sampled_figure

            save_figure(sampled_figure(self.tried, chosen_dt=self.settings.dt), out / SAMPLED_FIGURE)
            written.append(out / SAMPLED_FIGURE)
        if fmu:  # after generate: the FMU wraps the files it wrote (manifest.json gains its fmu record)
            from .fmu import write_fmu

            written += [p for p in write_fmu(out) if p not in written]
        return written


def plan_codegen(design, settings: CodegenSettings, *, auto_dt: bool = False, force: bool = False,
                 progress: Callable | None = None) -> CodegenPlan:
    """Run codegen's checks (module notes) for ``design`` with ``settings``; nothing is written.

    Parameters
    ----------
    design : str, Path, DesignDocument or dict
    settings : CodegenSettings
        Its ``dt`` is replaced by the chosen one with ``auto_dt``.
    auto_dt : bool
        Choose the sample time (:func:`~.sampled.choose_dt`).
    force : bool
    progress : callable, optional
        Called with each sampled-data certificate ``auto_dt`` tries.

    Returns
    -------
    CodegenPlan

    Raises
    ------
    SpecError
        Bad input (the design, its name, ``auto_dt`` on a design without a plant).
    """
    from cpgdesign.design.errors import SpecError

    doc, label, data = design_source(design)
    if not auto_dt:  # a sample time the certificate cannot take is refused before any work
        check_sample_time(sampled_world(doc), settings.dt)
    plan = CodegenPlan(design=doc, label=label, settings=settings, force=force,
                       certified=bool(doc.verified))
    if doc.verified:  # the claim is checked, not believed
        cert = recertify(doc, label)
        problem = cert.problem()
        if problem is not None and not force:
            plan.refused = f"{problem} (--force generates anyway)"
            return plan
        if problem is not None:
            plan.messages.append(f"cpgdesign: warning: {problem}; generated anyway (--force)")
            plan.certified = False
        else:
            plan.messages.append(cert.summary())
    cont = continuous_controller(doc, label)
    if auto_dt:
        chosen, plan.tried = choose_dt(doc, cont, settings, label, progress=progress)
        if chosen is None and not plan.tried:
            raise SpecError(f"{label}: --dt auto: this design has no plant to certify the sampled loop with; give --dt")
        if chosen is None:
            msg = (f"--dt auto: no rate of {max(RATES_HZ)} Hz .. {min(RATES_HZ)} Hz keeps the sampled-data "
                   f"certificate (fastest: {plan.tried[-1].problem()})")
            if not force:
                plan.refused = f"{msg} (--force generates at {max(RATES_HZ)} Hz)"
                return plan
            chosen = 1.0 / max(RATES_HZ)
        settings = plan.settings = dataclasses.replace(settings, dt=chosen)
    dc = discrete_controller(cont, settings, label)
    sampled = sampled_for(doc, data, dc)
    if sampled is not None:
        sampled = plan.sampled = dataclasses.replace(sampled, compensation_tol=settings.compensation_tol)
        if not sampled.certified:
            if not force:
                plan.refused = (f"sampled-data certificate: {sampled.problem()} (--force generates anyway, with "
                                "sampled_certified false)")
                return plan
            plan.messages.append(f"cpgdesign: warning: sampled-data certificate: {sampled.problem()}; generated "
                                 "anyway (--force)")
            plan.certified = False
        else:
            plan.messages.append(f"cpgdesign: {sampled.summary()}")
    return plan
