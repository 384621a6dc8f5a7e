"""The ``cmd_*`` handlers of the command line: the parsed arguments of one command to its adapter.

Each checks what argparse does not (ranges; ``--h`` grids and lists, boxes and the like parsed by
:mod:`cpgdesign.cli.values`, so the design layer gets values), loads the spec (its notes kept
for :func:`cpgdesign.cli.main.main` to print), picks the ``--out`` default and stages the command's
files (:func:`cpgdesign.cli.staging.staged_output`) around one ``run_*`` adapter of
``cpgdesign.cli.commands``; the command table (:data:`cpgdesign.cli.table.COMMANDS`) names each command's handler.
"""

from __future__ import annotations

import sys
from pathlib import Path

from cpgdesign.cli.status import ExitCode
from cpgdesign.cli.values import (GRID_N_MAX, REGION_N_MAX, parse_assignments, parse_axis, parse_box, parse_h_list,
                                  parse_h_range, parse_subjects)
from cpgdesign.design.errors import SpecError

__all__ = ["OUT_SPEC", "OUT_DESIGN", "OUT_CSV", "OUT_COMPARE", "OUT_VERIFY", "OUT_ROBUST", "OUT_ATLAS", "OUT_STUDY",
           "out_dir", "cmd_region", "cmd_rio_conditions", "cmd_rio_design", "cmd_rio_sweep", "cmd_rio_grid",
           "cmd_rio_robust", "cmd_rio_atlas", "cmd_aho_simulate", "cmd_aho_design", "cmd_aho_compare", "cmd_schema",
           "cmd_codegen", "cmd_verify", "cmd_identify_human", "cmd_identify_plant", "cmd_example", "cmd_study"]

#: The ``--out`` defaults, each written once: as the help states them (:mod:`cpgdesign.cli.table`) and as
#: :func:`out_dir` makes them (a ``<...>`` or ``GENDIR`` part is the name the handler knows; ``codegen``'s is
#: :func:`cpgdesign.cli.commands.codegen.default_out_dir`).
OUT_SPEC, OUT_DESIGN, OUT_CSV, OUT_COMPARE, OUT_VERIFY = (
    "out/<spec name>", "out/<design name>", "out/<csv stem>", "out/hebbian_comparison", "GENDIR/verify")
OUT_ROBUST, OUT_ATLAS, OUT_STUDY = "out/<name>/robust", "out/<name>/atlas", "out/<name>"


def out_dir(args, default: str, name="") -> Path:
    """Where a command writes: ``--out``, or ``default`` with its placeholder part filled in.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed arguments (``args.out``).
    default : str
        One of the ``OUT_*`` defaults, e.g. :data:`OUT_SPEC` (``out/<spec name>``).
    name : str or Path
        What stands for the default's ``<...>`` or ``GENDIR`` part (the spec's name, the CSV's stem, GENDIR).

    Returns
    -------
    Path
    """
    if args.out:
        return Path(args.out)
    return Path(*(str(name) if part.startswith("<") or part == "GENDIR" else part for part in default.split("/")))


#: Notes of the specs loaded by the running command (printed when it does not fail on bad input).
_NOTES: list = []


def _load(path):
    from cpgdesign.design.spec.parse import load_spec

    spec = load_spec(path)
    _NOTES.extend(spec.notes)
    return spec


def _check_n(n: int, low: int, high: int, what: str) -> None:
    """Refuse ``--n`` outside ``low..high`` (one line naming the option)."""
    if not low <= n <= high:
        raise SpecError(f"--n: must be >= {low} and <= {high} ({what}; got {n})")


def _write_staged(out: Path, fn) -> int:
    """Run ``fn(stage_dir)`` and move its files into ``out`` when it returns (see staged_output)."""
    from cpgdesign.cli.staging import staged_output

    with staged_output(out) as stage:
        status = fn(stage)
    print(f"wrote {out}/", file=sys.stderr)
    return status


def _staged(args, spec, fn) -> int:
    """:func:`_write_staged` into ``--out`` or ``out/<spec name>``."""
    return _write_staged(out_dir(args, OUT_SPEC, spec.name), fn)


def cmd_region(args) -> int:
    from cpgdesign.cli.commands.region import run_region

    _check_n(args.n, 50, REGION_N_MAX, "region.csv has >= 2500 grid points, docs/commands.md")
    spec = _load(args.spec)
    return _staged(args, spec, lambda d: run_region(spec, d, n=args.n))


def cmd_rio_conditions(args) -> int:
    from cpgdesign.cli.commands.region import run_conditions

    return run_conditions(_load(args.spec), latex=args.latex)


def cmd_rio_design(args) -> int:
    spec = _load(args.spec)
    if spec.plant is not None and spec.plant.n > 1:
        from cpgdesign.cli.commands.rio import run_design_multi

        return _staged(args, spec, lambda d: run_design_multi(spec, d))
    from cpgdesign.cli.commands.rio import run_design

    return _staged(args, spec, lambda d: run_design(spec, d))


def cmd_rio_sweep(args) -> int:
    h = parse_h_range(args.h)
    spec = _load(args.spec)
    from cpgdesign.cli.commands.rio import run_sweep

    return _staged(args, spec, lambda d: run_sweep(spec, h, d))


def cmd_rio_grid(args) -> int:
    h = parse_h_list(args.h) if args.h is not None else None
    _check_n(args.n, 5, GRID_N_MAX, "grid points per axis")
    spec = _load(args.spec)
    from cpgdesign.cli.commands.rio import run_grid

    return _staged(args, spec, lambda d: run_grid(spec, d, h=h, n=args.n))


def cmd_rio_robust(args) -> int:
    from cpgdesign.cli.commands.robust import run_robust
    from cpgdesign.design.documents import load_design

    doc = load_design(args.design)
    box = parse_box(args.box) if args.box is not None else None
    subjects = None
    if args.subjects is not None:
        path = Path(args.subjects)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise SpecError(f"{path}: cannot read ({e.__class__.__name__})") from None
        subjects = parse_subjects(text, str(path))
    if box is None:
        # The design's own [uncertainty] set (a robust rio design records it in design.json).
        held = (getattr(doc, "robust_design", None) or {}).get("set") or {}
        if not held.get("box"):
            raise SpecError(f"--box: give the box (NAME=LO:HI,...); {args.design} records no [uncertainty] box")
        box = {k: tuple(v) for k, v in held["box"].items()}
        if subjects is None and held.get("subjects"):
            subjects = [dict(s) for s in held["subjects"]]
    out = out_dir(args, OUT_ROBUST, doc.name)
    return _write_staged(out, lambda d: run_robust(args.design, box, d, n=args.n, subjects=subjects))


def cmd_rio_atlas(args) -> int:
    axes = {"varpi": parse_axis(args.varpi, "varpi", positive=True), "r": parse_axis(args.r, "r", positive=True),
            "h": parse_axis(args.h, "h", nonzero=True), "mu": parse_axis(args.mu, "mu", positive=True)}
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise SpecError(f"--workers: must be in 1..256 (got {args.workers})")
    if args.scheduler is not None and args.workers is not None:
        raise SpecError("--workers: the workers of --scheduler are the cluster's; give one of the two")
    spec = _load(args.spec)
    spec.require("plant", "target", "human", hint="rio atlas")
    spec.require_single_dof("rio atlas")
    from cpgdesign.cli.commands.atlas import run_atlas
    from cpgdesign.cli.staging import check_target

    out = out_dir(args, OUT_ATLAS, spec.name)
    check_target(out)  # the store is written in place, not staged
    text = Path(args.spec).read_text(encoding="utf-8")
    status = run_atlas(spec, text, axes, out, workers=args.workers, scheduler=args.scheduler)
    print(f"wrote {out}/", file=sys.stderr)
    return status


def cmd_aho_simulate(args) -> int:
    from cpgdesign.cli.commands.aho import run_simulate

    spec = _load(args.spec)
    return _staged(args, spec, lambda d: run_simulate(spec, d))


def cmd_aho_design(args) -> int:
    from cpgdesign.cli.commands.aho import run_design

    spec = _load(args.spec)
    return _staged(args, spec, lambda d: run_design(spec, d))


def cmd_aho_compare(args) -> int:
    from cpgdesign.cli.commands.aho import write_comparison
    from cpgdesign.cli.staging import check_target
    from cpgdesign.design.aho.hebbian import compare, format_table

    out = out_dir(args, OUT_COMPARE)
    check_target(out)  # a bad --out is refused before the minute of simulation
    print("running the AHO (3.17) and the Hebbian oscillator (3.34) on z = cos(30 t), thesis sec. 3.6.1 "
          "(about a minute) ...", file=sys.stderr)
    comp = compare()
    print(format_table(comp))

    def write(stage) -> int:
        write_comparison(comp, stage)
        return 0

    return _write_staged(out, write)


def cmd_schema(args) -> int:
    import json

    from cpgdesign.design.documents import schema

    print(json.dumps(schema(args.kind), indent=2))
    return ExitCode.OK


def cmd_codegen(args) -> int:
    from cpgdesign.cli.commands.codegen import run_codegen

    # run_codegen validates the design and the settings first and stages its own output.
    from cpgdesign.codegen.settings import ENVELOPE_OPTIONS

    envelope = {k: getattr(args, k) for k in ENVELOPE_OPTIONS if getattr(args, k) is not None}
    return run_codegen(args.design, args.out, real=args.real, dt=args.dt, force=args.force,
                       u_max=args.u_max, substeps=args.substeps, envelope=envelope,
                       compensation_tol=args.compensation_tol, fmu=args.fmu)


def cmd_verify(args) -> int:
    gendir = Path(args.gendir)
    if not (gendir / "manifest.json").is_file():
        raise SpecError(f"{gendir}: no manifest.json (not a directory written by cpgdesign codegen)")
    from cpgdesign.cli.commands.verify import run_verify

    return _write_staged(out_dir(args, OUT_VERIFY, gendir),
                         lambda d: run_verify(gendir, d, target=args.target, scenario=args.scenario,
                                              design=args.design, rig=args.rig))


def _staged_csv(args, fn) -> int:
    """:func:`_write_staged` into ``--out`` or ``out/<csv stem>``."""
    return _write_staged(out_dir(args, OUT_CSV, Path(args.csv).stem), fn)


def cmd_identify_human(args) -> int:
    from cpgdesign.cli.commands.identify import run_identify_human
    from cpgdesign.design.identify.human import HUMAN_PARAMS, PLANT_KEYS

    fix = parse_assignments(args.fix, HUMAN_PARAMS, "--fix") if args.fix is not None else {}
    plant = parse_assignments(args.plant, PLANT_KEYS, "--plant") if args.plant is not None else None
    return _staged_csv(args, lambda d: run_identify_human(args.csv, d, fix=fix, plant=plant))


def cmd_identify_plant(args) -> int:
    if args.order < 1:
        raise SpecError(f"--order: must be >= 1 (got {args.order})")
    from cpgdesign.cli.commands.identify import run_identify_plant

    return _staged_csv(args, lambda d: run_identify_plant(args.csv, d, order=args.order))


def cmd_example(args) -> int:
    from cpgdesign.cli.example import default_spec_path, run_example

    spec = _load(args.spec if args.spec else default_spec_path())
    return _staged(args, spec, lambda d: run_example(spec, d))



def cmd_study(args) -> int:
    from cpgdesign.cli.commands.study import run_study

    return _write_staged(out_dir(args, OUT_STUDY, args.name),
                         lambda d: run_study(args.name, d, quick=args.quick))
