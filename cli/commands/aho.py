"""``cpgdesign aho simulate|design|compare``: write the files, print the summary, pick the exit status."""

from __future__ import annotations

import csv
import pathlib
import sys
from typing import TextIO

import numpy as np

from cpgdesign.cli.status import ExitCode, verdict
from cpgdesign.design.aho.hebbian import Comparison
from cpgdesign.design.aho.design import design_aho
from cpgdesign.design.aho.report import choice_lines, failed_summary, run_record
from cpgdesign.design.aho.simulate import SimResult, simulate_spec, summarize, trajectory_columns
from cpgdesign.design.aho.choose import choose_aho
from cpgdesign.design.errors import NumericalError
from cpgdesign.design.documents.base import write_json

__all__ = ["run_simulate", "run_design", "write_trajectory", "write_comparison"]


def write_trajectory(res: SimResult, path: pathlib.Path) -> pathlib.Path:
    """Write ``trajectory.csv`` with the columns of docs/commands.md (velocities are not written)."""
    cols = trajectory_columns(res)
    data = np.column_stack([res.t] + [res.column(c) for c in cols[1:]])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        w.writerows([[f"{v:.12g}" for v in row] for row in data])
    return path


def run_simulate(spec, out_dir: pathlib.Path, log: TextIO | None = None) -> ExitCode:
    """``cpgdesign aho simulate SPEC``: trajectory.csv, summary.json and plots in ``out_dir``.

    Prints the outcome (``summary.json`` ``outcome``) to ``log`` (stdout by default) and,
    when the run did not converge, first one line per failed condition with its numbers.

    Returns
    -------
    ExitCode
        OK when the run ended entrained: every estimate settled within 5% of its true value
        (or, on the mirror orbit, of ``-omega`` for ``y1``) and the oscillation has the
        requested amplitude (within 5%) at the end; NOT_VERIFIED otherwise.
    """
    from cpgdesign.design.figures.aho import plot_simulation  # matplotlib only when plotting

    log = log or sys.stdout
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    choice = choose_aho(spec)
    try:
        res = simulate_spec(spec)
    except NumericalError as exc:  # the run itself failed: a result (exit 3), with a summary saying so
        doc = {"name": spec.name, "controller": "aho", **failed_summary(spec, choice, str(exc))}
        write_json(out_dir / "summary.json", doc)
        print(f"{spec.name}: NOT converged: {doc['outcome']}: {exc}", file=log)
        return verdict(False)
    summ = summarize(res)
    write_trajectory(res, out_dir / "trajectory.csv")
    doc = {"name": spec.name, "controller": "aho", **summ.to_dict(), **run_record(spec, choice, res, summ)}
    write_json(out_dir / "summary.json", doc)
    plot_simulation(res, out_dir / "simulation.png", title=spec.name)
    if summ.converged:
        print(f"{spec.name}: {summ.outcome}", file=log)
    for line in summ.failure_lines():
        print(f"{spec.name}: {line}", file=log)
    for line in choice_lines(choice):
        print(f"{spec.name}: {line}", file=log)
    if doc.get("basin") is not None:
        print(f"{spec.name}: {doc['basin']['line']}", file=log)
    return verdict(summ.converged)


def run_design(spec, out_dir: pathlib.Path, log: TextIO | None = None) -> ExitCode:
    """``cpgdesign aho design SPEC``: ``design.json``, ``floquet.png``, ``gain_sweep.png``.

    Prints each condition with its value, ok or FAILED, and the verdict naming the failed
    conditions, to ``log`` (stdout by default).

    Returns
    -------
    ExitCode
        OK when verified (orbit exists, ``A1`` stable, ``B`` Hurwitz, multipliers inside the
        unit circle apart from the trivial one), NOT_VERIFIED otherwise.
    """
    from cpgdesign.flow import write_design_figures

    log = log or sys.stdout
    out_dir = pathlib.Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    des = design_aho(spec)
    des.document().write(out_dir / "design.json")
    write_design_figures("aho", des, spec, out_dir)
    for cond, value in des.condition_values().items():
        print(f"{spec.name}: {cond}: {'ok' if des.conditions[cond] else 'FAILED'}: {value}", file=log)
    print(f"{spec.name}: {'verified' if des.verified else 'NOT verified: failed ' + ', '.join(des.failed)}",
          file=log)
    return verdict(des.verified)


def write_comparison(comp: Comparison, out_dir) -> list:
    """Write ``hebbian_comparison.csv`` and ``hebbian_comparison.png`` (Fig 3.2 layout)."""
    from cpgdesign.design.figures.aho import plot_hebbian

    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "hebbian_comparison.csv"
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["oscillator", "epsilon", "convergence_time", "time_to_1pct", "steady_value", "steady_error",
                    "ripple"])
        for r in comp.rows:
            w.writerow([r.kind, "" if r.epsilon is None else r.epsilon,
                        "" if r.convergence_time is None else r.convergence_time,
                        "" if r.time_to_1pct is None else r.time_to_1pct, r.steady_value, r.steady_error, r.ripple])
    return [path, plot_hebbian(comp, out / "hebbian_comparison.png")]
