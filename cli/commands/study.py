"""``cpgdesign study NAME [--out DIR]``: the studies that reproduce the source documents' figures.

``paper_fig8`` (:func:`cpgdesign.design.studies.fig8.paper_fig8`): the paper's Fig. 8 study in
the fixed-human model; writes ``fig8.csv`` (:data:`~cpgdesign.design.studies.fig8.COLUMNS`, one
row per load and human) and ``fig8.png`` (:func:`cpgdesign.design.figures.study.fig8_figure`).
``thesis_arm2dof`` (:func:`cpgdesign.design.studies.arm2dof.thesis_arm2dof`): two RIO units on the
thesis's nonlinear two-link arm (sec. 6.5); writes ``arm2dof.json`` (``per_joint``, ``coupled``, each
with ``floquet_max`` and ``verified``; :func:`write_arm2dof_json`), ``arm2dof_multipliers.png``,
``arm2dof_tip.png`` and ``arm2dof_cosim.png`` (:mod:`cpgdesign.design.figures.arm2dof`); the
co-simulation (:func:`cpgdesign.verification.studies.arm2dof.run_cosims`) generates and builds its C in a
temporary directory.
Exit 0 when written: a study is a measurement, not a certificate.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

from cpgdesign.cli.status import ExitCode
from cpgdesign.design.errors import SpecError

__all__ = ["run_study", "write_fig8_csv", "write_arm2dof_json", "STUDY_FILES"]

#: The studies (the choices of ``study NAME``) and the files each writes.
STUDY_FILES = {"paper_fig8": ("fig8.csv", "fig8.png"),
               "thesis_arm2dof": ("arm2dof.json", "arm2dof_multipliers.png", "arm2dof_tip.png",
                                  "arm2dof_cosim.png")}


def write_fig8_csv(study, path: Path) -> Path:
    """``fig8.csv``: the :data:`~cpgdesign.design.studies.fig8.COLUMNS` of every row (empty where unstable)."""
    from cpgdesign.design.studies.fig8 import COLUMNS

    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(COLUMNS)
        for row in study.rows:
            w.writerow(row.csv_values())
    return Path(path)


def write_arm2dof_json(study, path: Path) -> Path:
    """``arm2dof.json``: the study's record (:class:`cpgdesign.design.studies.arm2dof.Arm2DofStudy`)."""
    import json

    from cpgdesign.design.documents.base import json_safe

    with open(path, "w", encoding="utf-8") as f:
        json.dump(json_safe(study.record), f, indent=2)
        f.write("\n")
    return Path(path)


def _run_arm2dof(name: str, out: Path, quick: bool) -> ExitCode:
    from cpgdesign.design.figures.arm2dof import cosim_figure, multipliers_figure, tip_figure
    from cpgdesign.design.figures.common import save_figure
    from cpgdesign.design.studies.arm2dof import thesis_arm2dof

    import tempfile

    from cpgdesign.verification.studies.arm2dof import run_cosims

    def say(s):
        print(f"cpgdesign: study {name}: {s}", file=sys.stderr)

    study = thesis_arm2dof(quick=quick, progress=say)
    with tempfile.TemporaryDirectory(prefix="cpgdesign-arm2dof-") as work:
        run_cosims(study, work, say)
    out.mkdir(parents=True, exist_ok=True)
    json_name, mult_name, tip_name, cosim_name = STUDY_FILES[name]
    write_arm2dof_json(study, out / json_name)
    save_figure(multipliers_figure(study), out / mult_name)
    save_figure(tip_figure(study), out / tip_name)
    save_figure(cosim_figure(study.cosims), out / cosim_name)
    print(f"cpgdesign: study {name}: {study.record['conclusion']}", file=sys.stderr)
    return ExitCode.OK


def _fmt(v, spec: str = ".4g") -> str:
    return "-" if v is None else format(v, spec)


def run_study(name: str, out_dir, quick: bool = False) -> ExitCode:
    """The ``cpgdesign study`` command.

    Parameters
    ----------
    name : str
        A study of :data:`STUDY_FILES`.
    out_dir : path
        Directory to write into (the CLI passes its stage directory).
    quick : bool
        ``thesis_arm2dof`` only: the reduced grids of
        :data:`cpgdesign.design.studies.arm2dof.QUICK` (the hidden ``--quick`` of the tests).

    Returns
    -------
    ExitCode
        OK once the files are written.

    Raises
    ------
    SpecError
        An unknown study name.
    """
    if name not in STUDY_FILES:
        raise SpecError(f"study: unknown study {name!r} (known: {', '.join(STUDY_FILES)})")
    if name == "thesis_arm2dof":
        return _run_arm2dof(name, Path(out_dir), quick)
    from cpgdesign.design.figures.common import save_figure
    from cpgdesign.design.figures.study import fig8_figure
    from cpgdesign.design.studies.fig8 import paper_fig8

    study = paper_fig8()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_name, png_name = STUDY_FILES[name]
    write_fig8_csv(study, out / csv_name)
    save_figure(fig8_figure(study), out / png_name)
    print(f"cpgdesign: study {name}: g = {study.g:.6g} from (11a) (kappa = {study.kappa:.6g}), "
          f"{study.samples} samples per episode", file=sys.stderr)
    for r in study.rows:
        print(f"cpgdesign: study {name}: m = {r.m:g}, d = {r.d:g}, {r.human}: (16) {'yes' if r.eq16 else 'no'}, "
              f"(17) {'yes' if r.eq17 else 'no'}, floquet_max {r.floquet_max:.4g}, alpha_star {_fmt(r.alpha_star)}; "
              f"effort {_fmt(r.effort_on)} on / {_fmt(r.effort_off)} off, error {_fmt(r.error_on)} on / "
              f"{_fmt(r.error_off)} off", file=sys.stderr)
    return ExitCode.OK
