"""docs/commands.md's option tables are those of the command table (`cpgdesign.cli.table.COMMANDS`).

Sources: the table itself and argparse's record of each option, read off the parser that
``cpgdesign`` builds (:func:`cpgdesign.cli.main.build_parser`); the generator
(:mod:`cpgdesign.cli.docs_tables`) is run on the file as it is and on edited copies of it.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import pytest

from cli_help_test import _leaves
from cpgdesign.cli.docs_tables import DOCS_FILE, main, option_table, with_tables
from cpgdesign.cli.main import build_parser
from cpgdesign.cli.table import COMMANDS, command

ROOT = Path(__file__).resolve().parents[2]
TEXT = (ROOT / DOCS_FILE).read_text(encoding="utf-8")


def test_commands_md_option_tables_are_up_to_date():
    """Fails when an option's row in cli/table.py and docs/commands.md differ: run
    ``python -m cpgdesign.cli.docs_tables --update``."""
    assert with_tables(TEXT) == TEXT, "docs/commands.md is out of date: python -m cpgdesign.cli.docs_tables --update"
    assert main(["--root", str(ROOT)]) == 0


def test_every_documented_command_has_its_table_once():
    documented = [cmd.name for cmd in COMMANDS if cmd.documented()]
    assert {"region", "rio grid", "rio robust", "rio atlas", "codegen", "verify", "identify plant"} <= set(documented)
    for name in documented:
        assert TEXT.count(f"<!-- options: {name} -->") == 1, name


def test_every_option_of_the_parser_is_in_the_table():
    """The table is what argparse builds: every option of every command is one of its command's options,
    and every option but --out and the hidden ones has a docs row."""
    for path, parser in _leaves(build_parser()):
        cmd = command(" ".join(path))
        declared = {o.flag for o in cmd.options}
        rows = {o.flag for o in cmd.documented()}
        for action in parser._actions:
            if not action.option_strings or isinstance(action, argparse._HelpAction):
                continue
            flag = action.option_strings[-1]
            assert flag == "--out" or flag in declared, (cmd.name, flag)
            if flag != "--out" and action.help != argparse.SUPPRESS:
                assert flag in rows, f"{cmd.name} {flag}: no row in docs/commands.md (doc_default, doc_meaning)"


def test_a_row_is_the_option_its_metavar_and_the_table_texts():
    table = option_table(command("codegen"))
    assert "| `--real double\\|float` | `double` | the C real type." in table
    assert table.index("`--soft-start PERIODS`") < table.index("`--force`") < table.index("`--fmu`")
    assert "| `--workers N` | the machine's cores |" in option_table(command("rio atlas"))


def _copy(tmp_path: Path) -> Path:
    (tmp_path / "docs").mkdir()
    shutil.copy(ROOT / DOCS_FILE, tmp_path / DOCS_FILE)
    return tmp_path / DOCS_FILE


def test_a_hand_edited_row_is_found_and_rewritten(tmp_path, capsys):
    path = _copy(tmp_path)
    edited = TEXT.replace("| `--order N` | 4 | the largest ARX order, `>= 1` |", "| `--order N` | 5 | edited |")
    assert edited != TEXT
    path.write_text(edited, encoding="utf-8")
    assert main(["--root", str(tmp_path)]) == 1
    assert "out of date" in capsys.readouterr().err
    assert main(["--root", str(tmp_path), "--update"]) == 0
    assert path.read_text(encoding="utf-8") == TEXT


@pytest.mark.parametrize("old, new, said", [
    ("<!-- options: identify plant -->", "<!-- options: identify nothing -->", "no such command"),
    ("<!-- options: identify plant -->", "<!-- removed -->", "missing for ['identify plant']"),
])
def test_a_bad_or_missing_marker_is_refused(old, new, said):
    with pytest.raises(ValueError, match=said.replace("[", r"\[").replace("]", r"\]")):
        with_tables(TEXT.replace(old, new))
