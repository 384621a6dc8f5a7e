"""``cpgdesign rio robust DESIGN.json --box NAME=LO:HI[,...] [--n N] [--out DIR]``.

:func:`run_robust` checks the designed loop over the box
(:func:`cpgdesign.design.rio.robust.robust_check`) and writes ``robust.json``
(:class:`~cpgdesign.design.documents.RobustDocument`), ``robust.csv`` (every evaluated point)
and ``robust.png`` (:func:`cpgdesign.design.figures.robust.robust_figure`).  Exit 0 when the
box is certified, 3 when it is not.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

import numpy as np

from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.design.errors import SpecError

__all__ = ["run_robust", "write_robust", "write_robust_csv", "ROBUST_CSV", "ROBUST_FIGURE"]

#: The files ``rio robust`` writes besides robust.json.
ROBUST_CSV = "robust.csv"
ROBUST_FIGURE = "robust.png"


def write_robust_csv(res, path: Path) -> Path:
    """Every evaluated point: the boxed parameters, ``floquet_max`` (empty when not finite) and ``stable``."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow([*res.names, "floquet_max", "stable"])
        for row, fm in zip(res.points, res.floquet_points):
            ok = bool(np.isfinite(fm) and fm + res.tolerance < 1)
            w.writerow([*(repr(float(v)) for v in row), repr(float(fm)) if np.isfinite(fm) else "", int(ok)])
    return path


def write_robust(res, name: str, out_dir) -> Path:
    """robust.json, robust.csv and robust.png of a :class:`~cpgdesign.design.rio.robust.RobustResult` into ``out_dir``."""
    from cpgdesign.design.documents import RobustDocument
    from cpgdesign.design.figures.common import save_figure
    from cpgdesign.design.figures.robust import robust_figure

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    RobustDocument(
        name=name, certified=res.certified, method=res.method,
        worst={"point": res.worst["point"], "floquet_max": res.worst["floquet_max"]},
        intervals={k: [float(a), float(b)] for k, (a, b) in res.intervals.items()}, open_ends=res.open_ends,
        box={k: [float(a), float(b)] for k, (a, b) in res.box.items()}, design_point=res.design,
        floquet_tolerance=res.tolerance, grid_points=int(res.floquet_grid.size),
        evaluated_points=int(res.points.shape[0]), boundary_points=int(res.boundary.shape[0]),
        routh=res.routh, timings={k: float(v) for k, v in res.timings.items()},
        subjects=res.subjects or None,
    ).write(out / RobustDocument.FILE)
    write_robust_csv(res, out / ROBUST_CSV)
    save_figure(robust_figure(res, title=f"{name}: " + ("certified" if res.certified else "NOT certified")),
                out / ROBUST_FIGURE)
    return out / RobustDocument.FILE


def run_robust(design_path, box: dict, out_dir, n: int = 21, subjects=None) -> ExitCode:
    """The ``cpgdesign rio robust`` command.

    Parameters
    ----------
    design_path : path
        A 1-DOF RIO ``design.json``.
    box : dict
        From :func:`cpgdesign.cli.values.parse_box`.
    out_dir : path
        Directory to write into (the CLI passes its stage directory).
    n : int
        Grid points per boxed parameter.
    subjects : list of dict, optional
        From :func:`cpgdesign.cli.values.parse_subjects` (``--subjects FILE.csv``).

    Returns
    -------
    ExitCode
        0 certified, 3 not.

    Raises
    ------
    SpecError
        Bad design file, not a 1-DOF RIO, bad ``--n``.
    """
    from cpgdesign.design.documents import RIODesignDocument, load_design
    from cpgdesign.design.rio.robust import robust_check

    doc = load_design(design_path)
    if doc.controller != RIODesignDocument.CONTROLLER:
        raise SpecError(f"{design_path}: controller: rio robust is for a 1-DOF RIO design (got {doc.controller!r})")
    res = robust_check(doc, box, n=n, subjects=subjects,
                       progress=lambda text: print(f"cpgdesign: rio robust: {text}", file=sys.stderr))
    write_robust(res, doc.name, out_dir)
    worst = res.worst["floquet_max"]
    print(f"cpgdesign: rio robust: {'certified' if res.certified else 'NOT certified'} over "
          + ", ".join(f"{k} in [{a:g}, {b:g}]" for k, (a, b) in res.box.items())
          + f"; worst floquet_max {worst if worst is None else format(worst, '.6g')} at "
          + ", ".join(f"{k} = {v:.6g}" for k, v in res.worst["point"].items()), file=sys.stderr)
    for sub in res.subjects:
        fm = sub["floquet_max"]
        print(f"cpgdesign: rio robust: subject {sub['name']}: floquet_max "
              f"{'not finite' if fm is None else format(fm, '.6g')} ({'stable' if sub['stable'] else 'NOT stable'}"
              f"{'' if sub['inside'] else ', outside the box'})", file=sys.stderr)
    return verdict(res.certified)
