"""The command table (`cpgdesign.cli.table`) is the command line: each command's handler, its `--out`
default as the help states it and as the handler makes it, and the names `cpgdesign.cli.main` re-exports.

Sources: the handlers' own expressions of their default directories before the table (``Path("out") /
spec.name``, ``... / "robust"``, ``gendir / "verify"``, written out here), the parser ``cpgdesign``
builds, and each module's ``__all__``.
"""

from __future__ import annotations

from argparse import Namespace
from pathlib import Path

import pytest

import cpgdesign.cli.main
from cpgdesign.cli import handlers, parser, table, values
from cpgdesign.cli.handlers import (OUT_ATLAS, OUT_COMPARE, OUT_CSV, OUT_ROBUST, OUT_SPEC, OUT_STUDY, OUT_VERIFY,
                                    out_dir)
from cpgdesign.cli.table import COMMANDS, command


@pytest.mark.parametrize("default, name, expected", [
    (OUT_SPEC, "physical_load", Path("out") / "physical_load"),
    (OUT_CSV, "recording_7", Path("out") / "recording_7"),
    (OUT_ROBUST, "physical_load", Path("out") / "physical_load" / "robust"),
    (OUT_ATLAS, "physical_load", Path("out") / "physical_load" / "atlas"),
    (OUT_STUDY, "paper_fig8", Path("out") / "paper_fig8"),
    (OUT_COMPARE, "", Path("out") / "hebbian_comparison"),
    (OUT_VERIFY, Path("gen") / "physical_load", Path("gen") / "physical_load" / "verify"),
    (OUT_VERIFY, Path("/abs/gen"), Path("/abs/gen") / "verify"),
])
def test_out_dir_makes_the_directory_the_help_states(default, name, expected):
    assert out_dir(Namespace(out=None), default, name) == expected
    assert out_dir(Namespace(out=""), default, name) == expected  # an empty --out is refused before (main)
    assert out_dir(Namespace(out="elsewhere"), default, name) == Path("elsewhere")


def test_every_command_states_its_out_default_in_its_help():
    for cmd in COMMANDS:
        p = parser.build_parser()
        for word in cmd.path:
            p = next(a for a in p._actions if a.__class__.__name__ == "_SubParsersAction").choices[word]
        outs = [a for a in p._actions if "--out" in a.option_strings]
        if cmd.out is None:
            assert not outs, cmd.name
        else:
            assert [a.help for a in outs] == [f"output directory (default: {cmd.out})"], cmd.name


def test_every_handler_runs_one_command():
    runners = [cmd.run.__name__ for cmd in COMMANDS]
    handlers_ = [n for n in handlers.__all__ if n.startswith("cmd_")]
    assert sorted(runners) == sorted(handlers_)
    assert command("rio design").run is handlers.cmd_rio_design
    with pytest.raises(KeyError):
        command("rio nothing")


def test_main_reexports_the_modules_names():
    names = [*handlers.__all__, *parser.__all__, *values.__all__,
             *(n for n in table.__all__ if n.endswith("_HELP"))]
    for name in names:
        assert name in cpgdesign.cli.main.__all__, name
        source = next(m for m in (handlers, parser, values, table) if name in m.__all__)
        assert getattr(cpgdesign.cli.main, name) is getattr(source, name), name
    assert {"main", "entry", "StdoutError", "build_parser", "parse_h_range", "OUT_SPEC", "SPEC_HELP",
            "cmd_study"} <= set(cpgdesign.cli.main.__all__)
