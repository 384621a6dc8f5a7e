"""The command-line parser: `cpgdesign ... --help` states what the commands do; `--h` takes negative values.

Sources: each command's own behaviour, observed by running it through `cpgdesign.cli.main.main` with
the staging of its output (`staged_output`) replaced by a spy that records the directory and stops the
command before any work; the spec's, design's and CSV's own names; the scenario registry
`cpgdesign.verification.scenarios.SCENARIOS`; for `--h`, the range check of `parse_h_range` /
`parse_h_list` (h = 0 is singular in g of (11a)).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
from pathlib import Path

import pytest

import cpgdesign.cli.commands.codegen
import cpgdesign.design.aho.hebbian
import cpgdesign.cli.staging
from conftest import EXAMPLES
from cpgdesign.cli.main import build_parser
from cpgdesign.design.spec.parse import load_spec
from cpgdesign.verification.scenarios import SCENARIOS

GENERATED = Path(__file__).resolve().parents[2] / "generated"
THESIS = EXAMPLES / "thesis_sec26.toml"
AHO = EXAMPLES / "thesis_fig31.toml"


def _subparsers(parser):
    """The ``{name: parser}`` of a parser's subcommands (empty for a leaf)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices
    return {}


def _subparser(*names):
    parser = build_parser()
    for name in names:
        parser = _subparsers(parser)[name]
    return parser


def _leaves(parser, path=()):
    subs = _subparsers(parser)
    if not subs:
        yield path, parser
    for name, sp in subs.items():
        yield from _leaves(sp, path + (name,))


def _help(*names) -> str:
    """The subcommand's help with the line wrapping undone."""
    return " ".join(_subparser(*names).format_help().split())


def _stated_out_default(*names) -> str:
    found = re.findall(r"--out DIR output directory \(default: ([^)]+)\)", _help(*names))
    assert len(found) == 1, _help(*names)
    return found[0]


class _Stop(Exception):
    pass


@pytest.fixture
def used_out(monkeypatch, run_cli):
    """Run a command with no --out and return the directory it would write."""
    seen = []

    @contextlib.contextmanager
    def spy(out_dir):
        seen.append(Path(out_dir))
        raise _Stop
        yield  # pragma: no cover

    monkeypatch.setattr(cpgdesign.cli.staging, "staged_output", spy)
    monkeypatch.setattr(cpgdesign.cli.commands.codegen, "staged_output", spy)
    # aho compare runs its minute of simulation before staging
    monkeypatch.setattr(cpgdesign.design.aho.hebbian, "compare", lambda: None)
    monkeypatch.setattr(cpgdesign.design.aho.hebbian, "format_table", lambda comp: "")

    def _run(*argv) -> Path:
        seen.clear()
        res = run_cli(*argv)
        assert len(seen) == 1, (argv, res.status, res.err)
        return seen[0]

    return _run


def _spec_cases():
    name, aho = load_spec(THESIS).name, load_spec(AHO).name
    return [
        (("region",), (THESIS,), name),
        (("rio", "design"), (THESIS,), name),
        (("rio", "sweep"), (THESIS, "--h", "0.05:0.2:3"), name),
        (("rio", "grid"), (THESIS,), name),
        (("aho", "simulate"), (AHO,), aho),
        (("aho", "design"), (AHO,), aho),
        (("example",), (THESIS,), name),
        (("example",), (), load_spec(EXAMPLES / "physical_load.toml").name),
    ]


@pytest.mark.parametrize("names, args, spec_name", _spec_cases())
def test_help_out_default_spec_commands(names, args, spec_name, used_out):
    stated = _stated_out_default(*names)
    assert stated == "out/<spec name>"
    assert used_out(*names, *args) == Path("out") / spec_name


def test_help_out_default_codegen(used_out):
    design = GENERATED / "thesis_sec26" / "design.json"
    stated = _stated_out_default("codegen")
    assert stated == "out/<design name>"
    design_name = json.loads(design.read_text())["name"]
    assert used_out("codegen", design) == Path(stated.replace("<design name>", design_name))


@pytest.mark.parametrize("kind", ["human", "plant"])
def test_help_out_default_identify(kind, used_out, tmp_path):
    csv = tmp_path / "recording_7.csv"
    csv.write_text("t\n")
    stated = _stated_out_default("identify", kind)
    assert stated == "out/<csv stem>"
    assert used_out("identify", kind, csv) == Path(stated.replace("<csv stem>", "recording_7"))


def test_help_out_default_aho_compare(used_out):
    stated = _stated_out_default("aho", "compare")
    assert used_out("aho", "compare") == Path(stated)


def test_help_out_default_verify(used_out):
    gendir = GENERATED / "thesis_sec26" / "double"
    stated = _stated_out_default("verify")
    assert stated == "GENDIR/verify"
    assert used_out("verify", gendir) == Path(stated.replace("GENDIR", str(gendir)))


def test_help_positionals_described():
    leaves = list(_leaves(build_parser()))
    assert {("region",), ("rio", "design"), ("aho", "design"), ("codegen",), ("verify",), ("schema",)} <= {
        tuple(path) for path, _ in leaves}
    for path, parser in leaves:
        positionals = [a for a in parser._actions if not a.option_strings]
        for action in positionals:
            assert action.help and action.help.strip(), (path, action.metavar)
        text = " ".join(parser.format_help().split())
        if any(a.metavar == "SPEC" for a in positionals):
            assert "spec file (TOML), see docs/spec.md" in text, path
    assert "columns t, z, z_d, v" in _help("identify", "human")
    assert "columns t, u_total and zdot or z" in _help("identify", "plant")


def test_help_verify_lists_scenarios():
    text = _help("verify")
    names = {name for table in SCENARIOS.values() for name in table}
    assert {"nominal", "physical_load", "fig33"} <= names
    for name in names:
        assert re.search(rf"\b{name}\b", text), name
    assert "default nominal" in text


def test_help_top_level_does_not_import_scenarios():
    """`cpgdesign --help` builds every parser; the scenario list is filled in only for `verify --help`."""
    import subprocess
    import sys

    code = ("import sys; from cpgdesign.cli.main import build_parser; build_parser().format_help(); "
            "print('cpgdesign.verification.scenarios' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


@pytest.mark.parametrize("argv, said", [
    (("rio", "sweep", THESIS, "--h", "-0.1:0.1:3"), "contains h = 0"),
    (("rio", "grid", THESIS, "--h", "-0.5,0"), "nonzero"),
])
def test_h_option_negative_reaches_range_check(argv, said, run_cli, tmp_path):
    """`--h -0.1:0.1:3` is the value of --h, not an option: the range check answers, exit 2, one line."""
    res = run_cli(*argv, "--out", tmp_path / "o")
    lines = res.err.strip().splitlines()
    assert res.status == 2 and len(lines) == 1, res.err
    assert "--h" in lines[0] and said in lines[0]
    assert "expected one argument" not in res.err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("names, value", [(("rio", "sweep"), "-0.2:-0.05:4"), (("rio", "grid"), "-0.5,1"),
                                          (("rio", "grid"), "-1e-1")])
def test_h_option_negative_parses(names, value):
    args = build_parser().parse_args([*names, str(THESIS), "--h", value])
    assert args.h == value
    assert build_parser().parse_args([*names, str(THESIS), f"--h={value}"]).h == value


def test_h_option_missing_value_still_refused(run_cli):
    res = run_cli("rio", "grid", THESIS, "--h", "--n", "5")
    assert res.status == 2 and "--h: expected one argument" in res.err
