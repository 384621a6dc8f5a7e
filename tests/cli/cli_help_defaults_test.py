"""`--help` states every default: each option of each command says what happens when it is not given.

Source: argparse's own record of each option (its ``default``), read off the parser that
``cpgdesign`` builds (:func:`cpgdesign.cli.main.build_parser`), and the help text argparse
prints for it (``%(default)s`` expanded, the late help of ``verify --scenario`` filled in).
"""

from __future__ import annotations

import argparse

import pytest

from cli_help_test import _leaves, _subparser
from cpgdesign.cli.main import build_parser

_SKIP = (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)


def _options():
    """``(command, option, default, help as printed)`` of every documented option of every command."""
    rows = []
    for path, parser in _leaves(build_parser()):
        parser.format_help()  # fills in the late help texts
        formatter = parser._get_formatter()
        for action in parser._actions:
            if isinstance(action, _SKIP) or not action.option_strings or action.help == argparse.SUPPRESS:
                continue
            text = " ".join(formatter._expand_help(action).split())
            rows.append((" ".join(path), action.option_strings[-1], action.default, text))
    return rows


OPTIONS = _options()


def test_every_command_has_options_to_check():
    commands = {c for c, *_ in OPTIONS}
    assert {"region", "rio design", "rio robust", "codegen", "verify", "example", "identify plant"} <= commands
    assert len(OPTIONS) >= 30


@pytest.mark.parametrize("command, option, default, text", OPTIONS, ids=[f"{c} {o}" for c, o, *_ in OPTIONS])
def test_every_option_help_states_its_default(command, option, default, text):
    assert "default" in text, f"cpgdesign {command} {option}: the help does not state the default: {text!r}"
    if default is not None and not isinstance(default, bool):
        # a concrete default is printed as the value argparse uses
        assert str(default) in text, f"cpgdesign {command} {option}: default {default!r} not in {text!r}"


def _help(*names) -> str:
    return " ".join(_subparser(*names).format_help().split())


def test_verify_target_help_names_host_as_the_default():
    row = next(r for r in OPTIONS if r[:2] == ("verify", "--target"))
    assert row[2] == "host" and "default: host" in row[3]


def test_rio_robust_help_says_which_designs_it_takes():
    text = _help("rio", "robust")
    assert "1-DOF RIO" in text and "rio design" in text and "not a modal n-DOF RIO or an AHO" in text


def test_example_help_says_it_takes_any_spec():
    text = _help("example")
    assert "any spec" in text and "modal n-DOF RIO" in text and "AHO" in text and "1-DOF RIO" in text
    assert "physical_load.toml" in text  # what it runs without a SPEC
