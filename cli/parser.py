"""The argument parser of the command line (:func:`build_parser`), built from the command table.

Every command's arguments, options, help text, ``--out`` default and handler (``func``) are those
:data:`cpgdesign.cli.table.COMMANDS` declares; usage errors are one line and exit 2 (:class:`_Parser`).
"""

from __future__ import annotations

import argparse
import re
import sys

from cpgdesign.design.errors import SpecError

__all__ = ["build_parser", "join_signed_values", "SIGNED_VALUE_OPTIONS"]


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


def _kwargs(spec, *names) -> dict:
    """The ``add_argument`` keywords ``names`` of an :class:`~cpgdesign.cli.table.Arg` or ``Option`` that are
    given (not None; ``required`` only when true), a deferred help text or list of choices called now."""
    from cpgdesign.cli.table import resolved

    out = {name: resolved(getattr(spec, name)) if name in ("help", "choices") else getattr(spec, name)
           for name in names}
    return {name: value for name, value in out.items() if value is not None and not (name == "required" and not value)}


def _add_command(sub, cmd) -> None:
    """The parser of one :class:`~cpgdesign.cli.table.Command` in the subparsers ``sub``."""
    sp = sub.add_parser(cmd.path[-1], help=cmd.help)
    for arg in cmd.args:
        sp.add_argument(arg.dest, **_kwargs(arg, "help", "metavar", "nargs", "choices"))
    groups = {}
    for opt in cmd.options:
        where = sp
        if opt.group is not None:
            if opt.group not in groups:
                groups[opt.group] = sp.add_argument_group(opt.group)
            where = groups[opt.group]
        action = where.add_argument(opt.flag, **_kwargs(opt, "help", "metavar", "type", "default", "choices", "dest",
                                                        "action", "required"))
        if opt.late_help is not None:
            action.late_help = opt.late_help
    if cmd.out is not None:
        sp.add_argument("--out", metavar="DIR", help=f"output directory (default: {cmd.out})")
    sp.set_defaults(func=cmd.run)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for documentation and tests), one subparser per command of the table."""
    from cpgdesign.cli.table import COMMANDS, GROUPS
    from cpgdesign.design.documents.base import cpgdesign_version

    p = _Parser(prog="cpgdesign", description="Design, certify and generate CPG (RIO) and AHO controllers.")
    p.add_argument("--version", action="version", version=f"cpgdesign {cpgdesign_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    groups = {}
    for cmd in COMMANDS:
        where = sub
        if len(cmd.path) == 2:
            group = cmd.path[0]
            if group not in groups:
                groups[group] = sub.add_parser(group, help=dict(GROUPS)[group]).add_subparsers(
                    dest=f"{group}_command", required=True, parser_class=_Parser)
            where = groups[group]
        _add_command(where, cmd)
    return p
