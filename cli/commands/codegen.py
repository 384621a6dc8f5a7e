"""``cpgdesign codegen DESIGN.json [--real double|float] [--dt SECONDS] [--force] [--out DIR]``.

:func:`run_codegen` is what the command line calls.  Files are written through
:func:`cpgdesign.cli.staging.staged_output`, so a failing run leaves ``--out`` as it was.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cpgdesign.cli.staging import staged_output
from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.codegen.certify import recertify
from cpgdesign.codegen.controllers import check_name
from cpgdesign.codegen.generate import design_source, generate
from cpgdesign.codegen.settings import CodegenSettings

__all__ = ["run_codegen", "default_out_dir"]


def default_out_dir(design) -> Path:
    """``out/<name>`` for the design's name (the other commands' default); a path or a design document."""
    doc, label, _ = design_source(design)
    return Path("out") / check_name(doc.name, label)


def run_codegen(design_path, out_dir=None, real: str = "double", dt: float = 0.001, force: bool = False,
                u_max: float | None = None, substeps: int | None = None, envelope: dict | None = None) -> ExitCode:
    """Generate C from a ``design.json``: the ``cpgdesign codegen`` command.

    Parameters
    ----------
    design_path : str or Path
        The ``design.json`` of ``rio design`` or ``aho design``.
    out_dir : str or Path, optional
        Output directory (default ``out/<name>``).
    real : {"double", "float"}
    dt : float
        Sample time in seconds.
    force : bool
        Generate even if the design's ``verified`` is false, or its recomputed certificate
        disagrees with the document.
    u_max : float, optional
        Output limit (default: the design's, see :mod:`cpgdesign.codegen.controllers`).
    substeps : int, optional
        RK4 steps per sample (default: picked by the rule of :mod:`cpgdesign.codegen.settings`).
    envelope : dict, optional
        Overrides of the safety envelope, keys of :data:`cpgdesign.codegen.settings.ENVELOPE_OPTIONS`
        (``z_max``, ``dz_max``, ``x_max``: one value or one per DOF / state; ``du_max``,
        ``reject_limit``, ``fault_ramp``); absent keys are derived from the design.

    Returns
    -------
    ExitCode
        0 generated from a verified design whose recomputed certificate agrees; 3 refused
        (nothing written) because the recomputed certificate disagrees with the document,
        or generated with ``force`` from a design that is not verified or disagrees.

    Raises
    ------
    SpecError
        Bad input (file missing or not JSON, missing or bad key, unknown controller, bad
        name, unverified design without ``force``, bad option): exit 2 at the command line.
    """
    settings = CodegenSettings(real=real, dt=dt, u_max=u_max, substeps=substeps, **(envelope or {}))
    doc, label, _ = design_source(design_path)
    out = Path(out_dir) if out_dir is not None else default_out_dir(doc)
    certified = bool(doc.verified)
    said = None  # printed once the files are written: bad input later is then still one line
    if doc.verified:  # the claim is checked, not believed
        cert = recertify(doc, label)
        problem = cert.problem()
        if problem is not None and not force:
            print(f"cpgdesign: codegen refused: {problem} (--force generates anyway)", file=sys.stderr)
            return ExitCode.NOT_VERIFIED
        if problem is not None:
            said = f"cpgdesign: warning: {problem}; generated anyway (--force)"
            certified = False
        else:
            said = cert.summary()
    with staged_output(out) as stage:
        written = generate(doc, stage, settings, force=force)  # the document read above, not a second read
    if said is not None:
        print(said, file=sys.stderr)
    print(f"wrote {out}/ ({', '.join(p.name for p in written)})", file=sys.stderr)
    return verdict(certified)
