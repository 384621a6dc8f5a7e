"""``cpgdesign``: the command line of docs/commands.md.

Exit status: 0 done and verified; 3 done but not verified; 2 bad input (one
line naming the field or file); 1 internal error.  Every command that writes
files stages them (:func:`cpgdesign.cli.staging.staged_output`), so a failing
command leaves ``--out`` as it was.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import sys
import tempfile
import traceback
from pathlib import Path

from cpgdesign.cli.status import ExitCode
from cpgdesign.design.errors import NoDesignError, NumericalError, SpecError

__all__ = ["main", "build_parser", "parse_h_range", "REGION_N_MAX", "GRID_N_MAX", "GRID_H_MAX", "SWEEP_N_MAX"]

#: Largest ``region --n``: N x N points in each of the ten zeta slices (301: about 15 s and 0.6 GB).
REGION_N_MAX = 301
#: Largest ``rio grid --n``: N x N Floquet design points per h slice (100: about 2 minutes on two cores).
GRID_N_MAX = 100
#: Most ``rio grid --h`` slices.
GRID_H_MAX = 10
#: Largest N of ``rio sweep --h START:STOP:N`` (one orbit each: 10000 take about 2 minutes on two cores).
SWEEP_N_MAX = 10000


class _Parser(argparse.ArgumentParser):
    """ArgumentParser whose usage errors are one line and exit 2.

    An argument may carry ``late_help``, a callable that returns its help text; it is
    called only when this parser's help is formatted (so ``cpgdesign --help`` does not
    import what only ``cpgdesign verify --help`` shows).
    """

    def error(self, message):  # noqa: D401 - argparse API
        raise SpecError(f"{self.prog}: {message}")

    def parse_known_args(self, args=None, namespace=None):
        args = sys.argv[1:] if args is None else list(args)
        return super().parse_known_args(join_signed_values(args), namespace)

    def format_help(self):
        for action in self._actions:
            late = getattr(action, "late_help", None)
            if late is not None:
                action.help = late()
        return super().format_help()


#: Help of the positional arguments.
SPEC_HELP = "spec file (TOML), see docs/spec.md"
DESIGN_HELP = "design.json written by cpgdesign rio design or aho design"
GENDIR_HELP = "a directory written by cpgdesign codegen (holds manifest.json)"
HUMAN_CSV_HELP = "recording (CSV) with columns t, z, z_d, v (optional zdot, zdot_d, zddot_d)"
PLANT_CSV_HELP = "recording (CSV) with columns t, u_total and zdot or z"

#: --out defaults as the help states them (see _staged, _staged_csv, cmd_aho_compare, cmd_verify and
#: cpgdesign.cli.commands.codegen.default_out_dir).
OUT_SPEC, OUT_DESIGN, OUT_CSV, OUT_COMPARE, OUT_VERIFY = (
    "out/<spec name>", "out/<design name>", "out/<csv stem>", "out/hebbian_comparison", "GENDIR/verify")


def _scenario_help() -> str:
    """``--scenario`` help: the names of :data:`cpgdesign.verification.scenarios.SCENARIOS` per controller."""
    from cpgdesign.verification.scenarios import SCENARIOS

    names = "; ".join(f"{kind.upper()}: {', '.join(table)}" for kind, table in SCENARIOS.items())
    return f"scenario (default nominal); {names}"


#: Options whose value may start with "-" (a range or list of h with a negative first entry).
SIGNED_VALUE_OPTIONS = ("--h",)
_SIGNED_VALUE = re.compile(r"-\.?[0-9][0-9.eE+\-:,]*")


def join_signed_values(args: list) -> list:
    """Join ``--h -0.1:0.1:3`` into ``--h=-0.1:0.1:3``.

    argparse takes an argument that starts with "-" and is not a plain negative number
    for an option, so ``--h -0.1:0.1:3`` would fail with "expected one argument".
    An option of :data:`SIGNED_VALUE_OPTIONS` followed by a number, range or list is
    joined with it; everything after ``--`` is left alone.

    Parameters
    ----------
    args : list of str
        Command-line arguments.

    Returns
    -------
    list of str
    """
    out, i = [], 0
    while i < len(args):
        if args[i] == "--":
            return out + args[i:]
        if args[i] in SIGNED_VALUE_OPTIONS and i + 1 < len(args) and _SIGNED_VALUE.fullmatch(args[i + 1]):
            out.append(f"{args[i]}={args[i + 1]}")
            i += 2
        else:
            out.append(args[i])
            i += 1
    return out


def parse_h_range(text: str) -> tuple[float, float, int]:
    """Parse ``--h START:STOP:N`` (N >= 2 points, both ends included, no point at h = 0)."""
    parts = text.split(":")
    if len(parts) != 3:
        raise SpecError(f"--h: expected START:STOP:N (got {text!r})")
    try:
        start, stop = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise SpecError(f"--h: expected numbers START:STOP and an integer N (got {text!r})") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise SpecError(f"--h: START and STOP must be finite (got {text!r})")
    if not 2 <= n <= SWEEP_N_MAX:
        raise SpecError(f"--h: N must be >= 2 and <= {SWEEP_N_MAX} (got {n})")
    if start == stop:
        raise SpecError(f"--h: START and STOP must differ (got {text!r})")
    import numpy as np

    if np.any(np.linspace(start, stop, n) == 0.0):
        raise SpecError(f"--h: the grid {text} contains h = 0, where g of (11a) is singular")
    return start, stop, n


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
    return _write_staged(Path(args.out) if args.out else Path("out") / spec.name, fn)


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


def parse_h_list(text: str) -> list[float]:
    """Parse ``--h H1,H2,...`` (nonzero finite numbers)."""
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise SpecError(f"--h: expected comma-separated numbers (got {text!r})") from None
    if not values or any(not math.isfinite(v) or v == 0 for v in values):
        raise SpecError(f"--h: expected nonzero finite numbers (got {text!r})")
    if len(values) > GRID_H_MAX:
        raise SpecError(f"--h: at most {GRID_H_MAX} values (got {len(values)})")
    return values


def cmd_rio_grid(args) -> int:
    h = parse_h_list(args.h) if args.h is not None else None
    _check_n(args.n, 5, GRID_N_MAX, "grid points per axis")
    spec = _load(args.spec)
    from cpgdesign.cli.commands.rio import run_grid

    return _staged(args, spec, lambda d: run_grid(spec, d, h=h, n=args.n))


def cmd_rio_robust(args) -> int:
    from cpgdesign.design.rio.robust import parse_box, parse_subjects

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
    out = Path(args.out) if args.out else Path("out") / doc.name / "robust"
    return _write_staged(out, lambda d: run_robust(args.design, box, d, n=args.n, subjects=subjects))


def cmd_rio_atlas(args) -> int:
    from cpgdesign.design.rio.atlas import parse_axis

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

    out = Path(args.out) if args.out else Path("out") / spec.name / "atlas"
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

    out = Path(args.out) if args.out else Path("out") / "hebbian_comparison"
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

    return _write_staged(Path(args.out) if args.out else gendir / "verify",
                         lambda d: run_verify(gendir, d, target=args.target, scenario=args.scenario,
                                              design=args.design, rig=args.rig))


def _staged_csv(args, fn) -> int:
    """:func:`_write_staged` into ``--out`` or ``out/<csv stem>``."""
    return _write_staged(Path(args.out) if args.out else Path("out") / Path(args.csv).stem, fn)


def cmd_identify_human(args) -> int:
    from cpgdesign.cli.commands.identify import run_identify_human
    from cpgdesign.design.identify.human import HUMAN_PARAMS, PLANT_KEYS, parse_assignments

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


def _out_opt(sp, default=OUT_SPEC) -> None:
    sp.add_argument("--out", metavar="DIR", help=f"output directory (default: {default})")


def _check_out(args) -> None:
    """Refuse a bad ``--out`` before the command does anything: empty, or one
    :func:`~cpgdesign.cli.staging.check_target` refuses (a name too long, inside the toolkit's packages, a file).

    The default directories are checked where they are written (:func:`~cpgdesign.cli.staging.staged_output`).
    """
    out = getattr(args, "out", None)
    if out is None:
        return
    if not out:
        raise SpecError("--out: is empty; give a directory, or leave --out out for the default")
    from cpgdesign.cli.staging import check_target

    check_target(Path(out))


def _spec_arg(sp) -> None:
    sp.add_argument("spec", metavar="SPEC", help=SPEC_HELP)


def _add_design_commands(sub) -> None:
    """``region`` and ``rio conditions|design|sweep|grid``."""
    sp = sub.add_parser("region", help="stability region of (17) and of (27) by zeta on the (varpi, r) plane")
    _spec_arg(sp)
    sp.add_argument("--n", type=int, default=101, help=f"grid points per axis, 50..{REGION_N_MAX} (default 101)")
    _out_opt(sp)
    sp.set_defaults(func=cmd_region)

    rio = sub.add_parser("rio", help="reciprocal-inhibition oscillator (RIO) design")
    rsub = rio.add_subparsers(dest="rio_command", required=True, parser_class=_Parser)
    sp = rsub.add_parser("conditions", help="print the averaged polynomial (27) and its Routh conditions")
    _spec_arg(sp)
    sp.add_argument("--latex", action="store_true", help="print the symbolic expressions as LaTeX (default: plain text)")
    sp.set_defaults(func=cmd_rio_conditions)
    sp = rsub.add_parser("design", help="Theorem 2 design procedure: design.json and plots")
    _spec_arg(sp)
    _out_opt(sp)
    sp.set_defaults(func=cmd_rio_design)
    sp = rsub.add_parser("sweep", help="h sweep: kappa, zeta, g and Floquet multipliers")
    _spec_arg(sp)
    sp.add_argument("--h", required=True, metavar="START:STOP:N", help=f"h grid, both ends included, 2 <= N <= {SWEEP_N_MAX} (h != 0; e.g. --h -0.2:-0.05:4); "
                                                                      "required, no default")
    _out_opt(sp)
    sp.set_defaults(func=cmd_rio_sweep)

    sp = rsub.add_parser("grid", help="closed-loop Floquet stability over (varpi, r, h) next to the (17) region")
    _spec_arg(sp)
    sp.add_argument("--h", metavar="H1,H2,...", help=f"at most {GRID_H_MAX} nonzero h values, e.g. --h -0.5,1 (default: the spec's h, or 0.1, times 0.25, 1, 4)")
    sp.add_argument("--n", type=int, default=25, help=f"grid points per axis, 5..{GRID_N_MAX} (default 25)")
    _out_opt(sp)
    sp.set_defaults(func=cmd_rio_grid)

    sp = rsub.add_parser("robust", help="closed-loop stability of a designed 1-DOF RIO over a box of human gains "
                                        "and loads (takes the design.json of rio design on a 1-DOF spec)")
    sp.add_argument("design", metavar="DESIGN.json",
                    help="design.json of a 1-DOF RIO, written by cpgdesign rio design (controller \"rio\"; not a "
                         "modal n-DOF RIO or an AHO)")
    sp.add_argument("--box", default=None, metavar="NAME=LO:HI[,NAME=LO:HI...]",
                    help="the box; NAME in alpha, beta, m, d, k, omega (e.g. --box alpha=0:1,beta=-1.5:-0.5; "
                         "default: the [uncertainty] box a robust rio design recorded in design.json)")
    sp.add_argument("--n", type=int, default=21, help="grid points per boxed parameter, 2..201 (default 21)")
    sp.add_argument("--subjects", metavar="FILE.csv", default=None,
                    help="people to mark and report: columns name and any of alpha, beta, m, d, k, omega "
                         "(default: the subjects a robust rio design recorded, else none)")
    _out_opt(sp, "out/<name>/robust")
    sp.set_defaults(func=cmd_rio_robust)

    sp = rsub.add_parser("atlas", help="the (varpi, r, h, mu) stability atlas on dask.distributed, into atlas.zarr")
    _spec_arg(sp)
    sp.add_argument("--varpi", required=True, metavar="LO:HI:N", help="varpi axis, log-spaced, LO > 0 (required, "
                                                                       "no default)")
    sp.add_argument("--r", required=True, metavar="LO:HI:N",
                    help="r axis (delta = |d - alpha| / r), log-spaced, LO > 0 (required, no default)")
    sp.add_argument("--h", required=True, metavar="LO:HI:N", help="h axis, linear, not containing 0 (required, "
                                                                   "no default)")
    sp.add_argument("--mu", required=True, metavar="LO:HI:N", help="mu axis, linear, LO > 0 (required, no default)")
    sp.add_argument("--workers", type=int, default=None,
                    help="worker processes of the local Dask cluster (default: the machine's cores)")
    sp.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="run on an existing Dask scheduler, e.g. tcp://host:8786, instead of a local cluster "
                         "(default: a local cluster of --workers processes)")
    _out_opt(sp, "out/<name>/atlas")
    sp.set_defaults(func=cmd_rio_atlas)


def _add_aho_commands(sub) -> None:
    """``aho simulate|design|compare``."""
    aho = sub.add_parser("aho", help="adaptive Andronov-Hopf oscillator (AHO)")
    asub = aho.add_subparsers(dest="aho_command", required=True, parser_class=_Parser)
    sp = asub.add_parser("simulate", help="simulate the oscillator or the entrainment loop")
    _spec_arg(sp)
    _out_opt(sp)
    sp.set_defaults(func=cmd_aho_simulate)
    sp = asub.add_parser("design", help="Lemma 1 certificate and orbital Floquet multipliers")
    _spec_arg(sp)
    _out_opt(sp)
    sp.set_defaults(func=cmd_aho_design)

    sp = asub.add_parser("compare", help="AHO vs Hebbian frequency learning (thesis sec. 3.6.1, Fig. 3.2)")
    _out_opt(sp, OUT_COMPARE)
    sp.set_defaults(func=cmd_aho_compare)


def _dt(text: str):
    """``--dt 0.001`` or ``--dt auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds or auto (got {text!r})") from None


def _float_list(text: str):
    """``--z-max 0.5`` or ``--z-max 0.5,0.7`` (one per DOF / state)."""
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or a comma-separated list (got {text!r})") from None
    return vals[0] if len(vals) == 1 else tuple(vals)


def _add_envelope_options(sp) -> None:
    """The envelope overrides of ``codegen`` (docs/c_api.md; default: derived from the design orbit)."""
    env = sp.add_argument_group("safety envelope (default: derived from the design orbit, see manifest.json envelope)")
    derived = "default: derived from the design, docs/commands.md#codegen; manifest.json envelope records it"
    env.add_argument("--z-max", dest="z_max", type=_float_list, metavar="Z[,Z...]",
                     help=f"plausible range |z_i| <= Z (one value, or one per DOF; {derived})")
    env.add_argument("--dz-max", dest="dz_max", type=_float_list, metavar="DZ[,DZ...]",
                     help=f"largest accepted per-sample jump of z_i (one value, or one per DOF; {derived})")
    env.add_argument("--sensor-noise", dest="sensor_noise", type=_float_list, metavar="SIGMA[,SIGMA...]",
                     help="the sensors' noise, standard deviation in the units of z (one value, or one per DOF; "
                          "the jump test allows 5 SIGMA for it; default: 5 %% of the design orbit's amplitude; "
                          "manifest.json envelope records it)")
    env.add_argument("--x-max", dest="x_max", type=_float_list, metavar="X[,X...]",
                     help=f"controller state bounds (one value, or one per state): outside latches FAULT ({derived})")
    env.add_argument("--du-max", dest="du_max", type=float, metavar="DU",
                     help="output slew limit per sample (default: u_max x rho x dt, rho the controller's fastest rate)")
    env.add_argument("--reject-limit", dest="reject_limit", type=int, metavar="N",
                     help="rejected samples in a row before FAULT latches (default: about 0.1 rad of the fastest "
                          "frequency)")
    env.add_argument("--stuck-limit", dest="stuck_limit", type=int, metavar="N",
                     help="repeats of a sample in a row, counted from a moment the force was on, before FAULT "
                          "(SENSOR_STUCK) latches; 0: no stuck test (default: 0.5 rad of the fastest frequency)")
    env.add_argument("--offset-max", dest="offset_max", type=_float_list, metavar="B[,B...]",
                     help="bound on the running mean of z_i: beyond it FAULT (SENSOR_OFFSET) latches, an offset or "
                          "a drift of the sensor (one value, or one per DOF; 0: no offset test; default: half the "
                          "design orbit's amplitude)")
    env.add_argument("--offset-time", dest="offset_time", type=float, metavar="SECONDS",
                     help="time constant of each of the running mean's two low-pass stages (default: 10 / omega)")
    env.add_argument("--fault-ramp", dest="fault_ramp", type=float, metavar="SECONDS",
                     help="time over which the force ramps to 0 after FAULT (default: a quarter of the design period)")
    env.add_argument("--soft-start", dest="soft_start", type=float, metavar="PERIODS",
                     help="design periods over which the force is ramped up after init, 0: off (default: 10 for a "
                          "RIO, 0 for an AHO)")


def _add_codegen_verify_commands(sub) -> None:
    """``codegen`` and ``verify``."""
    from cpgdesign.codegen.targets import TARGETS

    sp = sub.add_parser("codegen", help="C99 controller (one .h, one .c) from a verified design.json")
    sp.add_argument("design", metavar="DESIGN.json", help=DESIGN_HELP)
    sp.add_argument("--real", choices=("double", "float"), default="double", help="C real type (default double)")
    sp.add_argument("--dt", type=_dt, default=0.001, metavar="SECONDS|auto",
                    help="sample time (default 0.001); auto: the longest of 10 kHz .. 100 Hz the sampled-data "
                         "certificate holds at")
    sp.add_argument("--compensation-tol", dest="compensation_tol", type=float, default=0.05, metavar="TOL",
                    help="how far the sampled loop's damping compensation may be beyond the continuous design's "
                         "(default 0.05 of delta a omega)")
    sp.add_argument("--u-max", type=float, default=None, metavar="FORCE",
                    help="output saturation (default: a RIO 4 x the largest force on the design orbit, capped at the "
                         "largest force it can produce, 2 |g| for one DOF; an AHO 2 x its largest orbit force; "
                         "manifest.json u_max)")
    sp.add_argument("--substeps", type=int, default=None,
                    help="RK4 steps per sample, 1..16 (default: the smallest N with (dt / N) rho <= 0.25)")
    sp.add_argument("--force", action="store_true",
                    help="generate even if the design's verified is false or its recomputed certificate disagrees "
                         "(default: off, refuse)")
    sp.add_argument("--fmu", action="store_true",
                    help="also write <name>.fmu: an FMI 3.0 co-simulation FMU of the controller (docs/fmu.md; "
                         "default: off)")
    _add_envelope_options(sp)
    _out_opt(sp, OUT_DESIGN)
    sp.set_defaults(func=cmd_codegen)

    sp = sub.add_parser("verify", help="co-simulate generated C in closed loop with the design's plant and human")
    sp.add_argument("gendir", metavar="GENDIR", help=GENDIR_HELP)
    sp.add_argument("--target", choices=tuple(TARGETS), default="host",
                    help="host (ctypes + sanitizers), an emulated Cortex-M4F (QEMU mps2-an386) or fmu (GENDIR's "
                         "<name>.fmu of codegen --fmu, with FMPy); default: %(default)s")
    scenario = sp.add_argument("--scenario", metavar="NAME", default=None, help="scenario (default nominal)")
    scenario.late_help = _scenario_help  # verification.scenarios imports casadi: only for verify --help
    sp.add_argument("--design", metavar="DESIGN.json", default=None,
                    help="the design, if not GENDIR/design.json (default: GENDIR/design.json, the copy codegen writes)")
    sp.add_argument("--rig", metavar="RIG.toml", default=None,
                    help="a TOML file whose [rig] table overrides the rig scenario's defaults (a spec file will do; "
                         "default: the paper's rig, docs/commands.md#verify)")
    _out_opt(sp, OUT_VERIFY)
    sp.set_defaults(func=cmd_verify)


def _add_identify_commands(sub) -> None:
    """``identify human|plant``."""
    ident = sub.add_parser("identify", help="identify the human motor control or the plant from recorded CSV data")
    isub = ident.add_subparsers(dest="identify_command", required=True, parser_class=_Parser)
    sp = isub.add_parser("human", help="human models (18)-(21): CSV columns t, z, z_d, v [, zdot, zdot_d, zddot_d]")
    sp.add_argument("csv", metavar="CSV", help=HUMAN_CSV_HELP)
    sp.add_argument("--fix", metavar="NAME=VALUE[,...]",
                    help="hold parameters, e.g. k_hat=0 (names: m_hat, d_hat, k_hat, alpha, beta; default: none "
                         "held)")
    sp.add_argument("--plant", metavar="m=..,d=..,k=..",
                    help="plant (1), held in the output-error fit and used for r_m, r_ff, r_fb and condition (16) "
                         "(default: none, estimated with the law)")
    _out_opt(sp, OUT_CSV)
    sp.set_defaults(func=cmd_identify_human)
    sp = isub.add_parser("plant", help="ARX plant model -> m, d, k: CSV columns t, u_total, zdot or z")
    sp.add_argument("csv", metavar="CSV", help=PLANT_CSV_HELP)
    sp.add_argument("--order", type=int, default=4, help="ARX order N (default 4)")
    _out_opt(sp, OUT_CSV)
    sp.set_defaults(func=cmd_identify_plant)


def _add_other_commands(sub) -> None:
    """``example`` and ``schema``."""
    from cpgdesign.design.documents import SCHEMA_KINDS

    sp = sub.add_parser("example", help="the main job on any spec (1-DOF RIO, modal n-DOF RIO or AHO; default: the "
                                        "bundled physical load): every stage that applies + report.md")
    sp.add_argument("spec", metavar="SPEC", nargs="?",
                    help=f"{SPEC_HELP}: any spec, a 1-DOF RIO, a modal n-DOF RIO (M, D, K) or an AHO ([aho]) "
                         "(default: the bundled example, physical_load.toml)")
    _out_opt(sp)
    sp.set_defaults(func=cmd_example)

    sp = sub.add_parser("schema", help="print the JSON Schema of a document the toolkit writes")
    sp.add_argument("kind", choices=SCHEMA_KINDS,
                    help="design (design.json), manifest (manifest.json), verify (verify.json) or robust (robust.json)")
    sp.set_defaults(func=cmd_schema)


def cmd_study(args) -> int:
    from cpgdesign.cli.commands.study import run_study

    return _write_staged(Path(args.out) if args.out else Path("out") / args.name,
                         lambda d: run_study(args.name, d, quick=args.quick))


def _add_study_commands(sub) -> None:
    """``study NAME``: the studies that reproduce the source documents' figures (docs/commands.md#study)."""
    from cpgdesign.cli.commands.study import DEFAULT_OUT, STUDY_FILES

    sp = sub.add_parser("study", help="reproduce a figure of the source documents, e.g. paper_fig8 (paper Fig. 8)")
    sp.add_argument("name", metavar="NAME", choices=tuple(STUDY_FILES),
                    help="the study: " + ", ".join(STUDY_FILES))
    _out_opt(sp, DEFAULT_OUT)
    # thesis_arm2dof's reduced grids (tests only)
    sp.add_argument("--quick", action="store_true", help=argparse.SUPPRESS)
    sp.set_defaults(func=cmd_study)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests)."""
    from cpgdesign.design.documents.base import cpgdesign_version

    p = _Parser(prog="cpgdesign", description="Design, certify and generate CPG (RIO) and AHO controllers.")
    p.add_argument("--version", action="version", version=f"cpgdesign {cpgdesign_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (_add_design_commands, _add_aho_commands, _add_codegen_verify_commands, _add_identify_commands,
                _add_other_commands, _add_study_commands):
        add(sub)
    return p


class StdoutError(Exception):
    """stdout cannot be written (closed, full, a broken pipe): :func:`main` makes it exit 2 with one line."""


def _stdout_problem(exc: BaseException) -> str:
    """What went wrong writing to stdout, in a few words."""
    if isinstance(exc, AttributeError):  # sys.stdout is None: descriptor 1 was closed when Python started
        return "it is closed"
    if isinstance(exc, OSError) and exc.strerror:
        return exc.strerror
    return " ".join(str(exc).split()) or type(exc).__name__


class _CheckedStdout:
    """A text stream that passes writes on to ``stream`` (stdout); a failed write or flush raises
    :class:`StdoutError`."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except (OSError, ValueError, AttributeError) as exc:  # ValueError: a closed file
            raise StdoutError(_stdout_problem(exc)) from None

    def flush(self):
        try:
            self._stream.flush()
        except (OSError, ValueError, AttributeError) as exc:
            raise StdoutError(_stdout_problem(exc)) from None

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _checked_stdout():
    """While active, ``sys.stdout`` is a :class:`_CheckedStdout` of what it was."""
    stream = sys.stdout
    sys.stdout = _CheckedStdout(stream)
    try:
        yield
    finally:
        sys.stdout = stream


def _drop_stdout() -> None:
    """After a failed write to the process's stdout: point descriptor 1 at /dev/null, so that what its buffer
    still holds is dropped when the interpreter flushes it at exit (instead of failing again: exit 120)."""
    stream = sys.stdout
    if stream is None or stream is not sys.__stdout__:  # a stream of the caller's (main called in-process)
        return
    with contextlib.suppress(OSError, ValueError):
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, stream.fileno())
        os.close(null)


class _LibraryOutputFilter:
    """A text stream that passes writes on to ``stream``, except those CasADi makes.

    CasADi prints its warnings (and SUNDIALS' messages) through ``PySys_WriteStdout`` and
    ``PySys_WriteStderr``, that is into ``sys.stdout`` and ``sys.stderr``; the Python frame
    current at such a write is CasADi's own wrapper (``casadi/casadi.py``), while every
    ``print`` of the toolkit comes from a frame of its own.  The dropped text is kept in
    ``dropped``.
    """

    def __init__(self, stream, dropped: list):
        self._stream = stream
        self._dropped = dropped

    def write(self, text):
        frame = sys._getframe(1)
        if os.sep + "casadi" + os.sep in frame.f_code.co_filename:
            self._dropped.append(text)
            return len(text)
        return self._stream.write(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _native_output_captured():
    """Send what C/C++ libraries (CasADi, SUNDIALS) write to file descriptors 1 and 2 into a temporary file.

    Python's own ``sys.stdout`` and ``sys.stderr`` keep writing where they did: a stream on
    descriptor 1 or 2 is replaced for the duration by one on a duplicate of the original
    descriptor.  What CasADi writes through the Python streams is dropped as well
    (:class:`_LibraryOutputFilter`).  Yields the temporary file; with ``CPGDESIGN_DEBUG`` set
    everything captured is replayed on stderr afterwards.
    """
    streams = {1: "stdout", 2: "stderr"}
    try:
        saved = {fd: os.dup(fd) for fd in streams}
    except OSError:  # no descriptors 1 and 2 (embedded use): nothing to capture
        yield None
        return
    swapped = {}
    _flush_c_streams()
    with tempfile.TemporaryFile() as sink:
        for fd, name in streams.items():
            stream = getattr(sys, name)
            try:
                own = stream.fileno() == fd
            except (AttributeError, OSError, ValueError):
                own = False
            stream.flush()
            if own:
                swapped[name] = stream
                setattr(sys, name, open(saved[fd], "w", encoding=stream.encoding, errors=stream.errors,
                                        closefd=False, buffering=1))
            os.dup2(sink.fileno(), fd)
        dropped: list = []
        filtered = {name: getattr(sys, name) for name in streams.values()}
        for name, stream in filtered.items():
            setattr(sys, name, _LibraryOutputFilter(stream, dropped))
        raised, failed = True, None
        try:
            yield sink
            raised = False
        finally:
            for name, stream in filtered.items():
                setattr(sys, name, stream)
            _flush_c_streams()  # C stdio buffers what it writes to a file (SUNDIALS' messages on stdout)
            for fd, name in streams.items():
                try:
                    getattr(sys, name).flush()
                except (OSError, ValueError) as exc:  # stdout closed or full: the descriptors are restored first
                    if name != "stdout":
                        raise
                    failed = _stdout_problem(exc)
                if name in swapped:
                    with contextlib.suppress(OSError, ValueError):  # closes even when its last flush fails
                        getattr(sys, name).close()  # closefd=False: saved[fd] stays open
                    setattr(sys, name, swapped[name])
                os.dup2(saved[fd], fd)
                os.close(saved[fd])
            if os.environ.get("CPGDESIGN_DEBUG"):
                sink.seek(0)
                text = "".join(dropped) + sink.read().decode("utf-8", errors="replace")
                if text:
                    sys.stderr.write(f"cpgdesign: native output:\n{text}")
            if failed is not None and not raised:
                raise StdoutError(failed)


def _flush_c_streams() -> None:
    """``fflush(NULL)``: write out what the C libraries' stdio streams hold in their buffers."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library to ask (not on a POSIX system)
        pass


def _one_line(exc: BaseException, last: int | None = None) -> str:
    """The message of ``exc`` on one line: its lines joined, or only the ``last`` ones (CasADi's
    exceptions are several lines of C++ call sites, the last of which says what failed)."""
    lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
    lines = lines[-last:] if last else lines
    return " | ".join(lines) if lines else type(exc).__name__


def main(argv=None) -> int:
    """Run the command line; returns the exit status.

    Bad input (:class:`SpecError`) is exit 2 with one line on stderr; what the numerical
    libraries print is captured (:func:`_native_output_captured`), so a failure is one line.
    A stdout that cannot be written (closed, full, a broken pipe: :class:`StdoutError`) is exit 2
    with one line, "cannot write to stdout: ...", for every command.
    The spec's notes (:attr:`Spec.notes`) are printed when the command did not fail on bad input.
    """
    _NOTES.clear()
    try:
        with _checked_stdout():
            try:
                args = build_parser().parse_args(argv)
            except SystemExit:  # --help, --version: their text is checked as any other output
                sys.stdout.flush()
                raise
            _check_out(args)
            with _native_output_captured(), _checked_stdout():
                status = int(args.func(args))
            sys.stdout.flush()
        for note in _NOTES:
            print(f"cpgdesign: note: {note}", file=sys.stderr)
        return status
    except StdoutError as exc:
        _drop_stdout()
        print(f"cpgdesign: error: cannot write to stdout: {exc}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except SpecError as exc:
        print(f"cpgdesign: error: {_one_line(exc)}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    except NoDesignError as exc:
        print(f"cpgdesign: no design: {_one_line(exc)}", file=sys.stderr)
        return ExitCode.NOT_VERIFIED
    except NumericalError as exc:
        print(f"cpgdesign: numerical failure: {_one_line(exc)}", file=sys.stderr)
        return ExitCode.INTERNAL
    except KeyboardInterrupt:
        print("cpgdesign: interrupted", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except Exception as exc:  # pragma: no cover - last resort
        if os.environ.get("CPGDESIGN_DEBUG"):
            traceback.print_exc()
        print(f"cpgdesign: internal error: {type(exc).__name__}: {_one_line(exc, last=2)} (set CPGDESIGN_DEBUG=1 for a "
              "traceback)", file=sys.stderr)
        return ExitCode.INTERNAL


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
