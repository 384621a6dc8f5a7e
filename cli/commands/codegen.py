"""``cpgdesign codegen DESIGN.json [--real double|float] [--dt SECONDS|auto] [--force] [--fmu] [--out DIR]``.

:func:`run_codegen` is what the command line calls.  Files are written through
:func:`cpgdesign.cli.staging.staged_output`, so a failing run leaves ``--out`` as it was.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cpgdesign.cli.staging import staged_output
from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.codegen.controllers import check_name
from cpgdesign.codegen.generate import design_source
from cpgdesign.codegen.pipeline import SAMPLED_FIGURE
from cpgdesign.codegen.settings import CodegenSettings
from cpgdesign.design.errors import SpecError

__all__ = ["run_codegen", "default_out_dir", "SAMPLED_FIGURE"]


def default_out_dir(design) -> Path:
    """``out/<name>`` for the design's name (the other commands' default); a path or a design document."""
    doc, label, _ = design_source(design)
    return Path("out") / check_name(doc.name, label)


def run_codegen(design_path, out_dir=None, real: str = "double", dt=0.001, force: bool = False,
                u_max: float | None = None, substeps: int | None = None, envelope: dict | None = None,
                compensation_tol: float = 0.05, fmu: bool = False) -> ExitCode:
    """Generate C from a ``design.json``: the ``cpgdesign codegen`` command.

    Parameters
    ----------
    design_path : str or Path
        The ``design.json`` of ``rio design`` or ``aho design``.
    out_dir : str or Path, optional
        Output directory (default ``out/<name>``).
    real : {"double", "float"}
    dt : float or "auto"
        Sample time in seconds; ``"auto"``: the longest of
        :data:`cpgdesign.codegen.sampled.RATES_HZ` whose sampled-data certificate holds
        (:func:`cpgdesign.codegen.sampled.choose_dt`; ``sampled.png`` shows the rates tried).
    force : bool
        Generate even if the design's ``verified`` is false, its recomputed certificate
        disagrees with the document, or the sampled-data certificate fails.
    u_max : float, optional
        Output limit (default: the design's, see :mod:`cpgdesign.codegen.controllers`).
    substeps : int, optional
        RK4 steps per sample (default: picked by the rule of :mod:`cpgdesign.codegen.settings`).
    envelope : dict, optional
        Overrides of the safety envelope, keys of :data:`cpgdesign.codegen.settings.ENVELOPE_OPTIONS`
        (``z_max``, ``dz_max``, ``sensor_noise``, ``offset_max``, ``x_max``: one value or one per DOF / state;
        ``du_max``, ``offset_time``,
        ``reject_limit``, ``fault_ramp``, ``soft_start``); absent keys are derived from the design.
    compensation_tol : float
        How much the sampled loop's damping-compensation error may exceed the continuous design's.
    fmu : bool
        Also write ``<name>.fmu``, the FMI 3.0 co-simulation FMU of the controller
        (:func:`cpgdesign.codegen.fmu.write_fmu`; needs gcc and FMPy's FMI headers, checked first).

    Returns
    -------
    ExitCode
        0 generated from a verified design whose recomputed certificate agrees and whose
        sampled-data certificate holds at ``dt``; 3 refused (nothing written) because the
        recomputed certificate disagrees with the document or the sampled-data certificate
        fails, or generated with ``force`` from a design where one of them fails.

    Raises
    ------
    SpecError
        Bad input (file missing or not JSON, missing or bad key, unknown controller, bad
        name, unverified design without ``force``, bad option, ``fmu`` without gcc or FMPy):
        exit 2 at the command line.
    """
    from cpgdesign.codegen.pipeline import plan_codegen

    auto = isinstance(dt, str)
    if auto and dt != "auto":
        raise SpecError(f"--dt: must be a number of seconds or auto (got {dt!r})")
    settings = CodegenSettings(real=real, dt=0.001 if auto else dt, u_max=u_max, substeps=substeps,
                               compensation_tol=compensation_tol, **(envelope or {}))
    if fmu:  # the FMU's tools, before any work
        from cpgdesign.codegen.fmu import check_fmu_tools

        check_fmu_tools()
    doc, _, _ = design_source(design_path)
    out = Path(out_dir) if out_dir is not None else default_out_dir(doc)

    def show(cert):
        print(f"cpgdesign: --dt auto: {1 / cert.dt:g} Hz: {cert.summary()}", file=sys.stderr)

    plan = plan_codegen(design_path, settings, auto_dt=auto, force=force, progress=show)
    if plan.refused is not None:
        print(f"cpgdesign: codegen refused: {plan.refused}", file=sys.stderr)
        return ExitCode.NOT_VERIFIED
    with staged_output(out) as stage:
        written = plan.write(stage, fmu=fmu)
    for line in plan.messages:  # printed once the files are written: bad input later is then still one line
        print(line, file=sys.stderr)
    print(f"wrote {out}/ ({', '.join(p.name for p in written)})", file=sys.stderr)
    return verdict(plan.certified)
