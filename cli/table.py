"""The command line as a table: every command of ``cpgdesign`` declared once (:data:`COMMANDS`).

A :class:`Command` names its positional arguments (:class:`Arg`), its options (:class:`Option`: the
flag, metavar, type, default and choices argparse takes, the short help of ``--help``, and the default
and meaning of its row in docs/commands.md), its ``--out`` default (one of the ``OUT_*`` kinds of
:mod:`cpgdesign.cli.handlers`, or None for a command that writes no files) and its runner, the
``cmd_*`` handler.  :func:`cpgdesign.cli.parser.build_parser` builds argparse from it, and
:mod:`cpgdesign.cli.docs_tables` writes the option tables of docs/commands.md from it.

A help text or a list of choices that needs an import only the command needs is a callable, called
when the parser is built (``choices``, ``help``) or when its help is shown (``late_help``).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Callable

from cpgdesign.cli.handlers import (
    OUT_ATLAS, OUT_COMPARE, OUT_CSV, OUT_DESIGN, OUT_ROBUST, OUT_SPEC, OUT_STUDY, OUT_VERIFY, cmd_aho_compare,
    cmd_aho_design, cmd_aho_simulate, cmd_codegen, cmd_example, cmd_identify_human, cmd_identify_plant, cmd_region,
    cmd_rio_atlas, cmd_rio_conditions, cmd_rio_design, cmd_rio_grid, cmd_rio_robust, cmd_rio_sweep, cmd_schema,
    cmd_study, cmd_verify)
from cpgdesign.cli.values import GRID_H_MAX, GRID_N_MAX, REGION_N_MAX, SWEEP_N_MAX, parse_dt, parse_float_list

__all__ = ["Arg", "Option", "Command", "COMMANDS", "GROUPS", "command", "resolved", "SPEC_HELP", "DESIGN_HELP",
           "GENDIR_HELP", "HUMAN_CSV_HELP", "PLANT_CSV_HELP"]


@dataclass(frozen=True)
class Arg:
    """A positional argument: ``dest`` and what ``add_argument`` takes (``help`` and ``choices`` may be callables)."""

    dest: str
    help: str | Callable[[], str]
    metavar: str | None = None
    nargs: str | None = None
    choices: tuple | Callable[[], tuple] | None = None


@dataclass(frozen=True)
class Option:
    """An option of one command.

    Attributes
    ----------
    flag : str
        ``--name``.
    help : str or callable
        The short help of ``--help`` (argparse's ``%`` formatting applies).
    metavar, type, default, choices, dest, action, required
        As ``add_argument`` takes them (None: not given; ``choices`` may be a callable).
    group : str, optional
        Title of the argument group it is listed under in ``--help``.
    late_help : callable, optional
        Returns the help text; called only when the command's help is formatted.
    doc_default, doc_meaning : str, optional
        The default and meaning columns of the option's row in docs/commands.md (markdown; no row without
        ``doc_meaning``).
    doc_name : str, optional
        The row's option column, when not ``flag`` and its metavar (or its choices joined by ``|``).
    """

    flag: str
    help: str | Callable[[], str]
    metavar: str | None = None
    type: Callable | None = None
    default: object = None
    choices: tuple | Callable[[], tuple] | None = None
    dest: str | None = None
    action: str | None = None
    required: bool = False
    group: str | None = None
    late_help: Callable[[], str] | None = None
    doc_default: str | None = None
    doc_meaning: str | None = None
    doc_name: str | None = None

    def doc_option(self) -> str:
        """The option column of its docs row, e.g. ``--n N``, ``--real double|float`` or ``--latex``."""
        if self.doc_name is not None:
            return f"{self.flag} {self.doc_name}"
        if self.action is not None:
            return self.flag
        choices = resolved(self.choices)
        # argparse's own metavar when none is given: the dest in capitals
        shown = self.metavar or "|".join(choices or ()) or (self.dest or self.flag[2:].replace("-", "_")).upper()
        return f"{self.flag} {shown}"


@dataclass(frozen=True)
class Command:
    """A command: its words (``("rio", "design")``), help, arguments, options, ``--out`` default and runner."""

    path: tuple
    help: str
    run: Callable
    args: tuple = ()
    options: tuple = ()
    out: str | None = OUT_SPEC
    #: The order of the rows in docs/commands.md, when not the order of ``options``.
    doc_order: tuple | None = None

    @property
    def name(self) -> str:
        """The command as typed, e.g. ``rio design``."""
        return " ".join(self.path)

    def documented(self) -> list:
        """The options with a row in docs/commands.md, in its order."""
        rows = [o for o in self.options if o.doc_meaning is not None]
        if self.doc_order is None:
            return rows
        by_flag = {o.flag: o for o in rows}
        return [by_flag[f] for f in self.doc_order]


def resolved(value):
    """``value()`` for a callable (a deferred help text or list of choices), else ``value``.

    Parameters
    ----------
    value : object or callable

    Returns
    -------
    object
    """
    return value() if callable(value) else value


#: Help of the positional arguments.
SPEC_HELP = "spec file (TOML), see docs/spec.md"
DESIGN_HELP = "design.json written by cpgdesign rio design or aho design"
GENDIR_HELP = "a directory written by cpgdesign codegen (holds manifest.json)"
HUMAN_CSV_HELP = "recording (CSV) with columns t, z, z_d, v (optional zdot, zdot_d, zddot_d)"
PLANT_CSV_HELP = "recording (CSV) with columns t, u_total and zdot or z"

_SPEC = Arg("spec", SPEC_HELP, metavar="SPEC")

#: The command groups (the first word of a two-word command) and their help, in the order ``--help`` lists them.
#: Pairs, not a table keyed by kind: a group is a family of commands (``rio`` holds the 1-DOF and the modal RIO).
GROUPS = (("rio", "reciprocal-inhibition oscillator (RIO) design"), ("aho", "adaptive Andronov-Hopf oscillator (AHO)"),
          ("identify", "identify the human motor control or the plant from recorded CSV data"))


def _scenario_help() -> str:
    """``--scenario`` help: the names of :data:`cpgdesign.verification.scenarios.SCENARIOS` per controller."""
    from cpgdesign.verification.scenarios import SCENARIOS

    names = "; ".join(f"{kind.upper()}: {', '.join(table)}" for kind, table in SCENARIOS.items())
    return f"scenario (default nominal); {names}"


def _targets() -> tuple:
    from cpgdesign.codegen.targets import VERIFY_TARGETS

    return tuple(VERIFY_TARGETS)


def _schema_kinds() -> tuple:
    from cpgdesign.design.documents import SCHEMA_KINDS

    return SCHEMA_KINDS


def _studies() -> tuple:
    from cpgdesign.cli.commands.study import STUDY_FILES

    return tuple(STUDY_FILES)


_REQUIRED = "required"
_N_ATLAS = "N in 1..2000"

_DESIGN_COMMANDS = (
    Command(("region",), "stability region of (17) and of (27) by zeta on the (varpi, r) plane", cmd_region,
            args=(_SPEC,), options=(
                Option("--n", f"grid points per axis, 50..{REGION_N_MAX} (default 101)", type=int, default=101,
                       doc_default="101",
                       doc_meaning=f"grid points per axis, giving an N x N grid: 50..{REGION_N_MAX} (301 takes about "
                                   "15 s and 0.6 GB)."),)),
    Command(("rio", "conditions"), "print the averaged polynomial (27) and its Routh conditions", cmd_rio_conditions,
            args=(_SPEC,), out=None, options=(
                Option("--latex", "print the symbolic expressions as LaTeX (default: plain text)", action="store_true",
                       doc_default="off", doc_meaning="prints the symbolic expressions as LaTeX"),)),
    Command(("rio", "design"), "Theorem 2 design procedure: design.json and plots", cmd_rio_design, args=(_SPEC,)),
    Command(("rio", "sweep"), "h sweep: kappa, zeta, g and Floquet multipliers", cmd_rio_sweep, args=(_SPEC,), options=(
        Option("--h", f"h grid, both ends included, 2 <= N <= {SWEEP_N_MAX} (h != 0; e.g. --h -0.2:-0.05:4); "
                      "required, no default", metavar="START:STOP:N", required=True, doc_default=_REQUIRED,
               doc_meaning=f"N evenly spaced values (2 <= N <= {SWEEP_N_MAX}) including both ends. START and STOP "
                           "must be finite and must differ, and the grid must not contain `h = 0`."),)),
    Command(("rio", "grid"), "closed-loop Floquet stability over (varpi, r, h) next to the (17) region", cmd_rio_grid,
            args=(_SPEC,), options=(
                Option("--h", f"at most {GRID_H_MAX} nonzero h values, e.g. --h -0.5,1 (default: the spec's h, or "
                              "0.1, times 0.25, 1, 4)", metavar="H1,H2,...",
                       doc_default="the spec's `h` (0.1 if it has none) times 0.25, 1 and 4",
                       doc_meaning="`h` slices: nonzero finite numbers"),
                Option("--n", f"grid points per axis, 5..{GRID_N_MAX} (default 25)", type=int, default=25,
                       doc_default="25",
                       doc_meaning=f"grid points per axis: 5..{GRID_N_MAX}; at most {GRID_H_MAX} `--h` values."))),
    Command(("rio", "robust"), "closed-loop stability of a designed 1-DOF RIO over a box of human gains and loads "
                               "(takes the design.json of rio design on a 1-DOF spec)", cmd_rio_robust,
            args=(Arg("design", "design.json of a 1-DOF RIO, written by cpgdesign rio design (controller \"rio\"; not "
                                "a modal n-DOF RIO or an AHO)", metavar="DESIGN.json"),),
            out=OUT_ROBUST, options=(
                Option("--box", "the box; NAME in alpha, beta, m, d, k, omega (e.g. --box alpha=0:1,beta=-1.5:-0.5; "
                                "default: the [uncertainty] box a robust rio design recorded in design.json)",
                       metavar="NAME=LO:HI[,NAME=LO:HI...]", doc_name="NAME=LO:HI[,...]",
                       doc_default="the `[uncertainty]` box (and subjects) a robust `rio design` recorded in "
                                   "`design.json`; required for any other design",
                       doc_meaning="NAME in `alpha, beta, m, d, k, omega`; `LO < HI`, finite, within +-1e6; `m` and "
                                   "`omega` > 0"),
                Option("--n", "grid points per boxed parameter, 2..201 (default 21)", type=int, default=21,
                       doc_default="21", doc_meaning="grid points per boxed parameter, 2..201, at most 250000 in all"),
                Option("--subjects", "people to mark and report: columns name and any of alpha, beta, m, d, k, omega "
                                     "(default: the subjects a robust rio design recorded, else none)",
                       metavar="FILE.csv", doc_default="none",
                       doc_meaning="people to report and mark: a header with `name` (optional) and any of `alpha, "
                                   "beta, m, d, k, omega` (the others at the design's values), one row per person (at "
                                   "most 1000). Each gets its `floquet_max`, `stable` and `inside` (within the box) "
                                   "in `robust.json` `subjects`; they do not decide `certified`."))),
    Command(("rio", "atlas"), "the (varpi, r, h, mu) stability atlas on dask.distributed, into atlas.zarr",
            cmd_rio_atlas, args=(_SPEC,), out=OUT_ATLAS, options=(
                Option("--varpi", "varpi axis, log-spaced, LO > 0 (required, no default)", metavar="LO:HI:N",
                       required=True, doc_default=_REQUIRED,
                       doc_meaning=f"`0 < LO < HI` (LO = HI with N = 1), {_N_ATLAS}; no value may equal "
                                   "`[target].omega`"),
                Option("--r", "r axis (delta = |d - alpha| / r), log-spaced, LO > 0 (required, no default)",
                       metavar="LO:HI:N", required=True, doc_default=_REQUIRED,
                       doc_meaning=f"`0 < LO < HI`, {_N_ATLAS}"),
                Option("--h", "h axis, linear, not containing 0 (required, no default)", metavar="LO:HI:N",
                       required=True, doc_default=_REQUIRED, doc_meaning=f"not containing 0, {_N_ATLAS}"),
                Option("--mu", "mu axis, linear, LO > 0 (required, no default)", metavar="LO:HI:N", required=True,
                       doc_default=_REQUIRED, doc_meaning=f"`0 < LO < HI`, {_N_ATLAS}"),
                Option("--workers", "worker processes of the local Dask cluster (default: the machine's cores)",
                       type=int, doc_name="N", doc_default="the machine's cores",
                       doc_meaning="processes of the local Dask cluster, 1..256; not with `--scheduler`"),
                Option("--scheduler", "run on an existing Dask scheduler, e.g. tcp://host:8786, instead of a local "
                                      "cluster (default: a local cluster of --workers processes)",
                       metavar="ADDRESS", doc_default="none",
                       doc_meaning="an existing Dask scheduler, e.g. `tcp://host:8786`"))),
)

_AHO_COMMANDS = (
    Command(("aho", "simulate"), "simulate the oscillator or the entrainment loop", cmd_aho_simulate, args=(_SPEC,)),
    Command(("aho", "design"), "Lemma 1 certificate and orbital Floquet multipliers", cmd_aho_design, args=(_SPEC,)),
    Command(("aho", "compare"), "AHO vs Hebbian frequency learning (thesis sec. 3.6.1, Fig. 3.2)", cmd_aho_compare,
            out=OUT_COMPARE),
)

_ENVELOPE = "safety envelope (default: derived from the design orbit, see manifest.json envelope)"
_DERIVED = "default: derived from the design, docs/commands.md#codegen; manifest.json envelope records it"
_ORBIT_AMPLITUDE = "the design orbit's amplitude per DOF"
_SENSOR_FAULTS = "([c_api.md](c_api.md#sensor-faults))"


def _envelope(flag: str, help: str, metavar: str, type=parse_float_list, **doc) -> Option:
    """An envelope override of ``codegen`` (``dest`` its name, listed under :data:`_ENVELOPE`)."""
    return Option(flag, help, metavar=metavar, type=type, dest=flag[2:].replace("-", "_"), group=_ENVELOPE, **doc)


_CODEGEN_OPTIONS = (
    Option("--real", "C real type (default double)", choices=("double", "float"), default="double",
           doc_default="`double`", doc_meaning="the C real type. `float` gives a build with no double arithmetic."),
    Option("--dt", "sample time (default 0.001); auto: the longest of 10 kHz .. 100 Hz the sampled-data certificate "
                   "holds at", type=parse_dt, default=0.001, metavar="SECONDS|auto", doc_default="`0.001`",
           doc_meaning="sample time in 1e-06..10 s, at least 2 and at most 500000 samples per design period. The "
                       "sampled-data certificate (below) decides whether it is usable, not a rule of thumb. `auto` "
                       "tries 100, 200, 500 Hz, 1, 2, 5, 10 kHz in that order and takes the first (the longest `dt`) "
                       "whose certificate holds, printing each rate's result, and writes `sampled.png`."),
    Option("--compensation-tol", "how far the sampled loop's damping compensation may be beyond the continuous "
                                 "design's (default 0.05 of delta a omega)",
           dest="compensation_tol", type=float, default=0.05, metavar="TOL", doc_default="`0.05`",
           doc_meaning="how much larger the sampled loop's damping-compensation error (first harmonic of the held "
                       "force against Theorem 1's `delta z_d'`, relative to `delta a omega`) may be than the "
                       "continuous design's"),
    Option("--u-max", "output saturation (default: a RIO 4 x the largest force on the design orbit, capped at the "
                      "largest force it can produce, 2 |g| for one DOF; an AHO 2 x its largest orbit force; "
                      "manifest.json u_max)", type=float, metavar="FORCE", doc_default="the controller's own bound",
           doc_meaning="output saturation `abs(u[i]) <= FORCE`, `> 0`. The default (`codegen/controllers.py`, stated "
                       "in the header's comment and in `manifest.json` `u_max`): for a RIO 4 x the largest force on "
                       "the design orbit (`RIO_U_MAX_FACTOR`; for one DOF `2 abs(g) psi(max abs(x_d))`, for n DOF "
                       "`max_j abs((M E u_m)_j)` over the modal orbits), capped at the largest force the RIO can "
                       "produce, `2 abs(g)` for one DOF (`abs(tanh) <= 1`) and `2 max_j sum_i abs((M E)_ji) "
                       "abs(g_i)` for n DOF; the 4 leaves room for the closed loop's transients (up to 3.6 x the "
                       "orbit's force in the scenarios), so a nominal run does not saturate. For an AHO 2 x "
                       "(`U_MAX_FACTOR`) the largest orbit force over the design orbit, the plant and each "
                       "`plant_schedule` entry. Give `--u-max` for an actuator limit."),
    Option("--substeps", "RK4 steps per sample, 1..16 (default: the smallest N with (dt / N) rho <= 0.25)", type=int,
           doc_name="N", doc_default="the smallest N with `(dt / N) * rho <= 0.25` (at most 16)",
           doc_meaning="RK4 steps per sample, 1..16, `rho` the largest modulus of an eigenvalue of the controller's "
                       "Jacobian over the states it operates in. The certificate judges the value given."),
    Option("--force", "generate even if the design's verified is false or its recomputed certificate disagrees "
                      "(default: off, refuse)", action="store_true", doc_default="off",
           doc_meaning="generate even when `design.json` has `verified: false`, when the recomputed certificate "
                       "disagrees with it, or when the sampled-data certificate fails (exit 3 then; "
                       "`sampled_certified` false)"),
    Option("--fmu", "also write <name>.fmu: an FMI 3.0 co-simulation FMU of the controller (docs/fmu.md; default: "
                    "off)", action="store_true", doc_default="off",
           doc_meaning="also write `<name>.fmu`, an FMI 3.0 co-simulation FMU of the controller (below and "
                       "[fmu.md](fmu.md)); needs `gcc`, FMPy and an x86_64 Linux host (exit 2 without them, checked "
                       "before anything is computed)"),
    _envelope("--z-max", f"plausible range |z_i| <= Z (one value, or one per DOF; {_DERIVED})", "Z[,Z...]",
              doc_default=f"6 x {_ORBIT_AMPLITUDE}",
              doc_meaning="envelope: plausible range of `z_i`; a sample outside it is rejected (the last good value "
                          "held)"),
    _envelope("--dz-max", f"largest accepted per-sample jump of z_i (one value, or one per DOF; {_DERIVED})",
              "DZ[,DZ...]", doc_default="6 x amplitude x omega x dt per DOF",
              doc_meaning="envelope: largest accepted jump of `z_i` from the last accepted value per sample, on top "
                          "of the noise allowance"),
    _envelope("--sensor-noise", "the sensors' noise, standard deviation in the units of z (one value, or one per DOF; "
                                "the jump test allows 5 SIGMA for it; default: 5 %% of the design orbit's amplitude; "
                                "manifest.json envelope records it)", "SIGMA[,SIGMA...]",
              doc_default=f"5 % of {_ORBIT_AMPLITUDE}",
              doc_meaning="envelope: the sensors' noise, standard deviation in the units of `z`, `>= 0`; the jump "
                          "test allows `5 SIGMA` for it (`<NAME>_DZ_NOISE_<i>`, manifest `envelope.sensor_noise`, "
                          "[c_api.md](c_api.md#the-envelope))"),
    _envelope("--x-max", f"controller state bounds (one value, or one per state): outside latches FAULT ({_DERIVED})",
              "X[,X...]", doc_default="6 x the orbit peak per state",
              doc_meaning="envelope: controller state bounds; a state outside them latches `FAULT`"),
    _envelope("--du-max", "output slew limit per sample (default: u_max x rho x dt, rho the controller's fastest "
                          "rate)", "DU", type=float, doc_default="u_max x rho x dt",
              doc_meaning="envelope: output slew limit per sample"),
    _envelope("--reject-limit", "rejected samples in a row before FAULT latches (default: about 0.1 rad of the "
                                "fastest frequency)", "N", type=int,
              doc_default="about 0.1 rad of the fastest frequency",
              doc_meaning="envelope: rejected samples in a row before `FAULT` latches"),
    _envelope("--stuck-limit", "repeats of a sample in a row, counted from a moment the force was on, before FAULT "
                               "(SENSOR_STUCK) latches; 0: no stuck test (default: 0.5 rad of the fastest frequency)",
              "N", type=int, doc_default="`ceil(0.5 / (omega_max dt))`, 0.5 rad of the fastest frequency",
              doc_meaning="envelope: repeats of a sample in a row, counted from a moment the force was on, before "
                          f"`FAULT` with `SENSOR_STUCK` latches; `0` switches the test off {_SENSOR_FAULTS}"),
    _envelope("--offset-max", "bound on the running mean of z_i: beyond it FAULT (SENSOR_OFFSET) latches, an offset "
                              "or a drift of the sensor (one value, or one per DOF; 0: no offset test; default: half "
                              "the design orbit's amplitude)", "B[,B...]",
              doc_default=f"1/2 of {_ORBIT_AMPLITUDE}",
              doc_meaning="envelope: bound on the running mean of `z_i`; beyond it `FAULT` with `SENSOR_OFFSET` "
                          "latches (an offset or a drift of the sensor; `<NAME>_OFFSET_MAX_<i>`, manifest "
                          f"`envelope.offset_max`); `0` switches the test off for that DOF {_SENSOR_FAULTS}"),
    _envelope("--offset-time", "time constant of each of the running mean's two low-pass stages (default: 10 / "
                               "omega)", "SECONDS", type=float, doc_default="`10 / omega`",
              doc_meaning="envelope: time constant of each of the running mean's two low-pass stages "
                          "(`<NAME>_OFFSET_RATE = 1 - exp(-dt / SECONDS)`, manifest `envelope.offset_time`)"),
    _envelope("--fault-ramp", "time over which the force ramps to 0 after FAULT (default: a quarter of the design "
                              "period)", "SECONDS", type=float, doc_default="a quarter of the design period",
              doc_meaning="envelope: time over which the force ramps to 0 after `FAULT`"),
    _envelope("--soft-start", "design periods over which the force is ramped up after init, 0: off (default: 10 for "
                              "a RIO, 0 for an AHO)", "PERIODS", type=float,
              doc_default="`10` for a RIO (1-DOF or modal), `0` for an AHO (manifest `envelope.soft_start_periods`)",
              doc_meaning="design periods `T_s` over which the force is ramped up after `<name>_init` and after "
                          "`<name>_engage` (the switch-on), as `1 - exp(-10 t / T_s)` "
                          "([c_api.md](c_api.md#soft-start)); `10` is the one matched to the `switch_on` scenario's "
                          "human; `0` switches the soft start off"),
)

_VERIFY_OPTIONS = (
    Option("--target", "host (ctypes + sanitizers), an emulated Cortex-M4F (QEMU mps2-an386), fmu (GENDIR's "
                       "<name>.fmu of codegen --fmu, with FMPy) or frama-c (the proof: Frama-C EVA on every input); "
                       "default: %(default)s", choices=_targets,
           default="host", doc_default="`host`",
           doc_meaning="`host`: gcc with the strict flags; the library is driven through ctypes, and a second build "
                       "runs under AddressSanitizer and UBSan (`-fsanitize=address,undefined`). `qemu-cortex-m4`: "
                       "`arm-none-eabi-gcc` with the Cortex-M4F flags, run in QEMU (`mps2-an386`, semihosting). The "
                       "emulator runs the whole input sequence of the host closed loop, and the plant is then driven "
                       "by the target's forces. `fmu`: GENDIR's `<name>.fmu` (written by `codegen --fmu`) is validated "
                       "with FMPy and closes the scenario's loop itself, stepped by FMPy one `doStep` of `dt` per "
                       "sample (`verification/fmu.py`). `frama-c`: no loop; Frama-C's EVA analyses the C with every "
                       "input (any finite value, then NaN and both infinities too) for 100 steps and must find no "
                       "alarm and prove `-U_MAX <= u <= U_MAX` after every step; `verify.json` `proof` holds both "
                       "analyses ([c_api.md](c_api.md#proof))."),
    # verification.scenarios imports casadi: its names only for verify --help
    Option("--scenario", "scenario (default nominal)", metavar="NAME", late_help=_scenario_help,
           doc_default="`nominal`", doc_meaning="see the table below"),
    Option("--design", "the design, if not GENDIR/design.json (default: GENDIR/design.json, the copy codegen writes)",
           metavar="DESIGN.json",
           doc_default="`GENDIR/design.json`, the copy that `codegen` writes (the manifest's `design.file`); it must "
                       "have the manifest's `design.sha256`. Only a directory written before codegen made the copy "
                       "falls back to `GENDIR/../design.json`.",
           doc_meaning="the design the C was generated from. A file given here is used without the sha256 check."),
    Option("--rig", "a TOML file whose [rig] table overrides the rig scenario's defaults (a spec file will do; "
                    "default: the paper's rig, docs/commands.md#verify)", metavar="RIG.toml",
           doc_default="the rig scenario's stated defaults",
           doc_meaning="a TOML file (a spec file will do) whose `[rig]` table overrides the defaults of the `rig` "
                       "scenario"),
)

_OTHER_COMMANDS = (
    Command(("codegen",), "C99 controller (one .h, one .c) from a verified design.json", cmd_codegen,
            args=(Arg("design", DESIGN_HELP, metavar="DESIGN.json"),), options=_CODEGEN_OPTIONS, out=OUT_DESIGN,
            doc_order=tuple(o.flag for o in _CODEGEN_OPTIONS if o.flag not in ("--force", "--fmu"))
            + ("--force", "--fmu")),
    Command(("verify",), "co-simulate generated C in closed loop with the design's plant and human", cmd_verify,
            args=(Arg("gendir", GENDIR_HELP, metavar="GENDIR"),), options=_VERIFY_OPTIONS, out=OUT_VERIFY),
    Command(("identify", "human"), "human models (18)-(21): CSV columns t, z, z_d, v [, zdot, zdot_d, zddot_d]",
            cmd_identify_human, args=(Arg("csv", HUMAN_CSV_HELP, metavar="CSV"),), out=OUT_CSV, options=(
                Option("--fix", "hold parameters, e.g. k_hat=0 (names: m_hat, d_hat, k_hat, alpha, beta; default: "
                                "none held)", metavar="NAME=VALUE[,...]", doc_default="none",
                       doc_meaning="holds parameters fixed. Names: `m_hat, d_hat, k_hat, alpha, beta`. For example "
                                   "`k_hat=0`, the paper's Table I setting."),
                Option("--plant", "plant (1), held in the output-error fit and used for r_m, r_ff, r_fb and "
                                  "condition (16) (default: none, estimated with the law)", metavar="m=..,d=..,k=..",
                       doc_default="none",
                       doc_meaning="the plant (1), all three values, held in the output-error fit (without it they "
                                   "are estimated with the law). Each identified law drives the plant and is scored "
                                   "by the correlations `r_m, r_ff, r_fb`. Condition (16) is checked with this plant, "
                                   "or with the estimated one."))),
    Command(("identify", "plant"), "ARX plant model -> m, d, k: CSV columns t, u_total, zdot or z", cmd_identify_plant,
            args=(Arg("csv", PLANT_CSV_HELP, metavar="CSV"),), out=OUT_CSV, options=(
                Option("--order", "ARX order N (default 4)", type=int, default=4, doc_name="N", doc_default="4",
                       doc_meaning="the largest ARX order, `>= 1`"),)),
    Command(("example",), "the main job on any spec (1-DOF RIO, modal n-DOF RIO or AHO; default: the bundled "
                          "physical load): every stage that applies + report.md", cmd_example,
            args=(Arg("spec", f"{SPEC_HELP}: any spec, a 1-DOF RIO, a modal n-DOF RIO (M, D, K) or an AHO ([aho]) "
                              "(default: the bundled example, physical_load.toml)", metavar="SPEC", nargs="?"),)),
    Command(("schema",), "print the JSON Schema of a document the toolkit writes", cmd_schema, out=None,
            args=(Arg("kind", "design (design.json), manifest (manifest.json), verify (verify.json) or robust "
                              "(robust.json)", choices=_schema_kinds),)),
    Command(("study",), "reproduce a figure of the source documents, e.g. paper_fig8 (paper Fig. 8)", cmd_study,
            args=(Arg("name", lambda: "the study: " + ", ".join(_studies()), metavar="NAME", choices=_studies),),
            out=OUT_STUDY,
            # thesis_arm2dof's reduced grids (tests only)
            options=(Option("--quick", argparse.SUPPRESS, action="store_true"),)),
)

#: Every command, in the order of ``cpgdesign --help``.
COMMANDS = _DESIGN_COMMANDS + _AHO_COMMANDS + _OTHER_COMMANDS


def command(name: str) -> Command:
    """The command typed as ``name`` (e.g. ``"rio design"``).

    Parameters
    ----------
    name : str

    Returns
    -------
    Command

    Raises
    ------
    KeyError
        No such command.
    """
    for cmd in COMMANDS:
        if cmd.name == name:
            return cmd
    raise KeyError(name)
