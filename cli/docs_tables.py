"""The option tables of ``docs/commands.md`` from the command table (never edited by hand).

Each table stands between ``<!-- options: COMMAND -->`` and ``<!-- /options -->``; its rows are the
options of :data:`cpgdesign.cli.table.COMMANDS` that carry a docs row (``doc_default``,
``doc_meaning``).  ``python -m cpgdesign.cli.docs_tables --update`` rewrites the tables; without
``--update`` it checks them and exits 1 when the file is out of date (the test
``tests/cli/cli_docs_tables_test.py`` fails then).
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from cpgdesign.cli.table import COMMANDS
from cpgdesign.design.documents.reference import update_or_check

__all__ = ["DOCS_FILE", "option_table", "with_tables"]

#: The file whose option tables are generated, relative to the repository root.
DOCS_FILE = Path("docs") / "commands.md"

_BLOCK = re.compile(r"^<!-- options: (?P<name>[a-z ]+) -->\n.*?^<!-- /options -->$", re.M | re.S)


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def option_table(cmd) -> str:
    """The markdown option table of one command, its markers included.

    Parameters
    ----------
    cmd : cpgdesign.cli.table.Command

    Returns
    -------
    str
        ``<!-- options: NAME -->``, the header, a row per documented option, ``<!-- /options -->`` (the
        markers on lines of their own, a blank line between them and the table).
    """
    rows = [f"| `{_cell(o.doc_option())}` | {_cell(o.doc_default)} | {_cell(o.doc_meaning)} |"
            for o in cmd.documented()]
    return "\n".join([f"<!-- options: {cmd.name} -->", "", "| option | default | meaning |", "|---|---|---|", *rows, "",
                      "<!-- /options -->"])


def with_tables(text: str) -> str:
    """``text`` (docs/commands.md) with every option table rewritten from the command table.

    Parameters
    ----------
    text : str

    Returns
    -------
    str

    Raises
    ------
    ValueError
        A marker names no command, or a command with documented options has no table (or two).
    """
    commands = {cmd.name: cmd for cmd in COMMANDS}
    seen = []

    def table(match: re.Match) -> str:
        name = match["name"]
        if name not in commands:
            raise ValueError(f"{DOCS_FILE}: <!-- options: {name} -->: no such command")
        seen.append(name)
        return option_table(commands[name])

    out = _BLOCK.sub(table, text)
    wanted = [cmd.name for cmd in COMMANDS if cmd.documented()]
    missing = [name for name in wanted if name not in seen]
    twice = sorted({name for name in seen if seen.count(name) > 1})
    if missing or twice:
        raise ValueError(f"{DOCS_FILE}: option tables missing for {missing or 'none'}, given twice for "
                         f"{twice or 'none'} (each between <!-- options: COMMAND --> and <!-- /options -->)")
    return out


def main(argv=None) -> int:
    """``python -m cpgdesign.cli.docs_tables [--update] [--root DIR]``."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--update", action="store_true", help="rewrite the option tables of docs/commands.md")
    ap.add_argument("--root", default=".", help="repository root (default .)")
    args = ap.parse_args(argv)
    path = Path(args.root) / DOCS_FILE
    return update_or_check(path, with_tables(path.read_text(encoding="utf-8")), args.update)


if __name__ == "__main__":
    sys.exit(main())
