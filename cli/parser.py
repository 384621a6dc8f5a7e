"""The argument parser of the command line (:func:`build_parser`): one ``_add_*_commands`` per command group.

Each command's arguments, help text and ``--out`` default as docs/commands.md states them, and the
handler of :mod:`cpgdesign.cli.handlers` it runs (``func``); usage errors are one line and exit 2
(:class:`_Parser`).
"""

from __future__ import annotations

import argparse
import re
import sys

from cpgdesign.cli.handlers import (
    cmd_aho_compare, cmd_aho_design, cmd_aho_simulate, cmd_codegen,
    cmd_example, cmd_identify_human, cmd_identify_plant, cmd_region, cmd_rio_atlas, cmd_rio_conditions,
    cmd_rio_design, cmd_rio_grid, cmd_rio_robust, cmd_rio_sweep, cmd_schema, cmd_study, cmd_verify)
from cpgdesign.cli.values import GRID_H_MAX, GRID_N_MAX, REGION_N_MAX, SWEEP_N_MAX, parse_dt, parse_float_list
from cpgdesign.design.errors import SpecError

__all__ = ["build_parser", "join_signed_values", "SIGNED_VALUE_OPTIONS", "SPEC_HELP", "DESIGN_HELP", "GENDIR_HELP",
           "HUMAN_CSV_HELP", "PLANT_CSV_HELP", "OUT_SPEC", "OUT_DESIGN", "OUT_CSV", "OUT_COMPARE", "OUT_VERIFY"]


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

#: --out defaults as the help states them (see _staged, _staged_csv, cmd_aho_compare and cmd_verify of
#: cpgdesign.cli.handlers, and cpgdesign.cli.commands.codegen.default_out_dir).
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

def _out_opt(sp, default=OUT_SPEC) -> None:
    sp.add_argument("--out", metavar="DIR", help=f"output directory (default: {default})")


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


def _add_envelope_options(sp) -> None:
    """The envelope overrides of ``codegen`` (docs/c_api.md; default: derived from the design orbit)."""
    env = sp.add_argument_group("safety envelope (default: derived from the design orbit, see manifest.json envelope)")
    derived = "default: derived from the design, docs/commands.md#codegen; manifest.json envelope records it"
    env.add_argument("--z-max", dest="z_max", type=parse_float_list, metavar="Z[,Z...]",
                     help=f"plausible range |z_i| <= Z (one value, or one per DOF; {derived})")
    env.add_argument("--dz-max", dest="dz_max", type=parse_float_list, metavar="DZ[,DZ...]",
                     help=f"largest accepted per-sample jump of z_i (one value, or one per DOF; {derived})")
    env.add_argument("--sensor-noise", dest="sensor_noise", type=parse_float_list, metavar="SIGMA[,SIGMA...]",
                     help="the sensors' noise, standard deviation in the units of z (one value, or one per DOF; "
                          "the jump test allows 5 SIGMA for it; default: 5 %% of the design orbit's amplitude; "
                          "manifest.json envelope records it)")
    env.add_argument("--x-max", dest="x_max", type=parse_float_list, metavar="X[,X...]",
                     help=f"controller state bounds (one value, or one per state): outside latches FAULT ({derived})")
    env.add_argument("--du-max", dest="du_max", type=float, metavar="DU",
                     help="output slew limit per sample (default: u_max x rho x dt, rho the controller's fastest rate)")
    env.add_argument("--reject-limit", dest="reject_limit", type=int, metavar="N",
                     help="rejected samples in a row before FAULT latches (default: about 0.1 rad of the fastest "
                          "frequency)")
    env.add_argument("--stuck-limit", dest="stuck_limit", type=int, metavar="N",
                     help="repeats of a sample in a row, counted from a moment the force was on, before FAULT "
                          "(SENSOR_STUCK) latches; 0: no stuck test (default: 0.5 rad of the fastest frequency)")
    env.add_argument("--offset-max", dest="offset_max", type=parse_float_list, metavar="B[,B...]",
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
    sp.add_argument("--dt", type=parse_dt, default=0.001, metavar="SECONDS|auto",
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
