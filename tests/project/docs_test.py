"""The repository explains itself: README.md and docs/ agree with the code and point only inside it.

Every name these tests look for comes from the code: the argument parser
(:func:`cpgdesign.cli.main.build_parser`), the scenario registry
(:data:`cpgdesign.verification.scenarios.SCENARIOS`), the spec parser, and the status bits
of the generated C. Nothing is retyped here.

The spec keys come from the parser itself. ``parse.py`` has ``_TOP_KEYS`` for the top
level. For each table its parser (``design/spec/tables.py``) passes the allowed keys straight
to the "unknown key" check (``_keys``), so each table's list is read from that check's answer:
a table with one key the parser cannot know is parsed, and the message lists the allowed keys.

docs/architecture.md names every module file of ``design/``, ``cli/``, ``codegen/`` and
``verification/`` (each ``*.py`` found by a recursive glob, ``__init__.py`` excluded) by its
path relative to the repository root, as in ``design/analysis/integrate.py``: the rule is
that this exact path appears somewhere in the file, so a new, moved or renamed module fails
until the architecture doc says what it is, and a path the doc names must exist. The rules
that document states about the layers (imports, matplotlib, printing and exit codes, who
parses the JSON documents) are checked here too, statically, on the source.
"""

from __future__ import annotations

import argparse
import ast
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from cpgdesign.design.errors import SpecError

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
THIS = Path(__file__).resolve()

#: What no file of the repository may refer to: files that users of the repository never have.
FORBIDDEN = ("../shared", "CONTRACT.md", "GUIDE.md", "ROADMAP")


def _markdown_files() -> list[Path]:
    return [README, *sorted(DOCS.glob("*.md"))]


def _text(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def _prose(text: str) -> str:
    """Markdown without fenced code blocks and inline code spans (their brackets are not links)."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    return re.sub(r"`[^`\n]*`", "", text)


_LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")


def _links(path: Path) -> list[str]:
    return _LINK.findall(_prose(_text(path)))


def test_docs_exist():
    for name in ("README.md", "spec.md", "commands.md", "c_api.md", "architecture.md"):
        assert (DOCS / name).is_file(), name


@pytest.mark.parametrize("md", _markdown_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(md):
    bad = []
    for target in _links(md):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("#"):
            continue  # http(s), mailto, ...: not files; a bare #anchor points into md itself
        rel = target.split("#", 1)[0]
        dest = (md.parent / rel).resolve()
        if ROOT not in (dest, *dest.parents):
            bad.append(f"{target} (outside the repository)")
            continue
        if not dest.exists():
            bad.append(target)
    assert not bad, f"{md.relative_to(ROOT)}: links that do not resolve: {bad}"


def test_docs_readme_links_every_doc():
    linked = {(DOCS / t.split("#", 1)[0]).resolve() for t in _links(DOCS / "README.md")}
    for md in DOCS.glob("*.md"):
        if md.name != "README.md":
            assert md.resolve() in linked, f"docs/README.md does not link {md.name}"
    assert (DOCS / "README.md").resolve() in {(ROOT / t.split("#", 1)[0]).resolve() for t in _links(README)}


def _tracked_files() -> list[Path]:
    git = shutil.which("git")
    if git is None:
        pytest.skip("git not installed")
    proc = subprocess.run([git, "ls-files", "-z"], cwd=ROOT, capture_output=True, timeout=60)
    if proc.returncode != 0:
        pytest.skip("not a git checkout")
    names = [n for n in proc.stdout.decode("utf-8").split("\0") if n]
    files = {ROOT / n for n in names if not n.startswith("generated/")}
    files |= set(_markdown_files())  # also before docs/ is first committed
    return sorted(p for p in files if p.resolve() != THIS and p.is_file())


def test_no_file_refers_outside_the_repository():
    hits = []
    for path in _tracked_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # binary
        lower = text.lower()
        for word in FORBIDDEN:
            if word.lower() in lower:
                line = lower[: lower.index(word.lower())].count("\n") + 1
                hits.append(f"{path.relative_to(ROOT)}:{line}: {word}")
    assert not hits, hits


def test_readme_quick_start_commands():
    text = _text(README)
    for cmd in ("bash tools/setup.sh && .venv/bin/cpgdesign example --out out/physical_load",
                "bash tools/setup.sh && .venv/bin/python -m pytest -q"):
        assert f"\n{cmd}\n" in text, cmd


# ----------------------------------------------------------------------------- commands
def _walk(parser: argparse.ArgumentParser, path=()):
    """``(path, parser)`` of every command and subcommand of ``parser``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield path + (name,), sub
                yield from _walk(sub, path + (name,))


def _commands():
    from cpgdesign.cli.main import build_parser

    return list(_walk(build_parser()))


def test_walk_finds_the_commands():
    paths = {p for p, _ in _commands()}
    assert ("region",) in paths and ("rio", "design") in paths and ("identify", "plant") in paths


def test_every_subcommand_is_in_commands_md():
    text = _text(DOCS / "commands.md")
    missing = []
    for path, _ in _commands():
        *parents, leaf = path
        # "cpgdesign rio design", or one of alternatives as in "cpgdesign schema design|manifest|verify"
        pat = r"cpgdesign " + "".join(re.escape(p) + " " for p in parents) + r"(?:[\w-]+\|)*" + re.escape(leaf) + r"\b"
        if not re.search(pat, text):
            missing.append(" ".join(path))
    assert not missing, f"not in docs/commands.md: {missing}"


def test_every_option_is_in_commands_md():
    from cpgdesign.cli.main import build_parser

    text = _text(DOCS / "commands.md")
    missing = []
    for path, parser in [((), build_parser()), *_commands()]:
        for action in parser._actions:
            for opt in action.option_strings:
                if opt.startswith("--") and opt != "--help" and opt not in text:
                    missing.append(f"{' '.join(path)} {opt}".strip())
    assert not missing, f"not in docs/commands.md: {missing}"


def test_every_scenario_and_target_is_in_commands_md():
    from cpgdesign.verification.commands import TARGETS
    from cpgdesign.verification.scenarios import SCENARIOS

    text = _text(DOCS / "commands.md")
    missing = [f"{kind}: {name}" for kind, table in SCENARIOS.items() for name in [kind, *table]
               if f"`{name}`" not in text]
    missing += [t for t in TARGETS if t not in text]
    assert not missing, f"not in docs/commands.md: {missing}"


def test_csv_columns_are_in_commands_md():
    from cpgdesign.design.identify.human import HUMAN_COLUMNS, HUMAN_OPTIONAL_COLUMNS
    from cpgdesign.design.identify.plant import PLANT_INPUT, PLANT_OUTPUTS
    from cpgdesign.design.rio.sweep import SWEEP_COLUMNS

    text = _text(DOCS / "commands.md")
    for needle in (",".join(SWEEP_COLUMNS), ", ".join(HUMAN_COLUMNS), ", ".join(HUMAN_OPTIONAL_COLUMNS),
                   PLANT_INPUT, *PLANT_OUTPUTS):
        assert needle in text, needle


# ----------------------------------------------------------------------------- spec
def _allowed(data: dict) -> list[str]:
    """The keys the parser lists when ``data`` has one key it cannot know."""
    from cpgdesign.design.spec.parse import parse_spec

    with pytest.raises(SpecError) as err:
        parse_spec(data)
    m = re.search(r"unknown (?:top-level )?key \(allowed: ([^)]*)\)", str(err.value))
    assert m, str(err.value)
    return [k.strip() for k in m.group(1).split(",")]


def _spec_keys() -> dict[str, list[str]]:
    """Top-level key -> the keys of that table (``[]`` for ``name``), from the parser."""
    from cpgdesign.design.spec.parse import _PASS_THROUGH, _TOP_KEYS

    unknown = "not_a_key_of_any_table"
    assert sorted(_TOP_KEYS) == _allowed({"name": "x", unknown: 1})
    out = {}
    for key in _TOP_KEYS:
        if key in _PASS_THROUGH:  # checked by the command that reads it ([rig]: verify --rig, commands.md)
            continue
        if key == "name":
            out[key] = []
        elif key == "plant_schedule":
            out[key] = _allowed({"name": "x", "plant": {"m": 1.0, "d": 0.0, "k": 0.0}, key: [{unknown: 1}]})
        else:
            out[key] = _allowed({"name": "x", key: {unknown: 1}})
    return out


def _sections(text: str) -> dict[str, str]:
    parts = re.split(r"^## (.*)$", text, flags=re.M)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def test_every_spec_table_and_key_is_in_spec_md():
    sections = _sections(_text(DOCS / "spec.md"))
    top = sections.get("Top level", "")
    missing = []
    for table, keys in _spec_keys().items():
        if f"`{table}`" not in top:
            missing.append(f"top level: {table}")
        if table == "name":
            continue
        heading = f"[[{table}]]" if table == "plant_schedule" else f"[{table}]"
        body = sections.get(heading)
        if body is None:
            missing.append(f"section ## {heading}")
            continue
        missing += [f"{heading}.{k}" for k in keys if f"`{k}`" not in body]
    assert not missing, f"not in docs/spec.md: {missing}"


def test_bundled_examples_are_in_spec_md():
    text = _text(DOCS / "spec.md")
    examples = sorted((ROOT / "design" / "spec" / "examples").glob("*.toml"))
    assert examples
    assert not [p.name for p in examples if f"`{p.name}`" not in text]


# ----------------------------------------------------------------------------- C API
def test_status_bits_are_in_c_api_md():
    from cpgdesign.codegen.discrete import STATUS_BITS

    text = _text(DOCS / "c_api.md")
    for key, bit in STATUS_BITS.items():
        assert f"| {bit} | `<NAME>_STATUS_{key}` |" in text, key


@pytest.mark.parametrize("real", ["double", "float"])
def test_c_api_example_compiles(real, tmp_path):
    """The usage example of c_api.md against the checked-in physical_load header, strict flags, -Werror."""
    from cpgdesign.codegen.generate import HOST_FLAGS

    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not installed")
    blocks = re.findall(r"^```c\n(.*?)^```", _text(DOCS / "c_api.md"), flags=re.S | re.M)
    assert len(blocks) == 1
    src = tmp_path / "example.c"
    src.write_text(blocks[0])
    inc = ROOT / "generated" / "physical_load" / real
    proc = subprocess.run([gcc, *HOST_FLAGS.split(), "-Werror", "-I", str(inc), "-c", str(src), "-o",
                           str(tmp_path / "example.o")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


# ----------------------------------------------------------------------------- architecture
#: The packages whose every module docs/architecture.md names.
PACKAGES = ("design", "cli", "codegen", "verification", "flow")


def _modules(*packages: str) -> list[Path]:
    return sorted(p for pkg in packages for p in (ROOT / pkg).rglob("*.py")
                  if p.name != "__init__.py" and "__pycache__" not in p.parts)


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def test_every_module_is_in_architecture_md():
    text = _text(DOCS / "architecture.md")
    modules = _modules(*PACKAGES)
    assert len(modules) > 50
    missing = [_rel(p) for p in modules if _rel(p) not in text]
    assert not missing, f"not in docs/architecture.md (name each by its path from the repository root): {missing}"


def test_every_module_path_in_architecture_md_exists():
    text = _text(DOCS / "architecture.md")
    named = set(re.findall(r"(?<![\w/])((?:%s)/[\w/]*\.py)\b" % "|".join(PACKAGES), text))
    assert named
    assert not [n for n in sorted(named) if not (ROOT / n).is_file()], "named in docs/architecture.md, not found"


def _tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


def _imported(path: Path) -> set[str]:
    """Every module ``path`` imports, at the top or inside a function (relative imports resolved)."""
    package = ".".join(("cpgdesign", *path.relative_to(ROOT).parent.parts))
    names = set()
    for node in ast.walk(_tree(path)):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = package.rsplit(".", node.level - 1)[0] if node.level else ""
            mod = ".".join(m for m in (base, node.module) if m)
            names |= {mod} | {f"{mod}.{a.name}" for a in node.names}
    return names


def _imports_from(path: Path, *prefixes: str) -> list[str]:
    return sorted(n for n in _imported(path) if any(n == p or n.startswith(p + ".") for p in prefixes))


@pytest.mark.parametrize("package, forbidden", [
    ("design", ("cpgdesign.codegen", "cpgdesign.verification", "cpgdesign.cli", "codegen", "verification", "cli")),
    ("codegen", ("cpgdesign.verification", "cpgdesign.cli", "verification", "cli")),
    ("verification", ("cpgdesign.cli", "cli")),
    ("flow", ("cpgdesign.cli", "cli")),
])
def test_layers_import_only_earlier_stages(package, forbidden):
    bad = {_rel(p): hits for p in _modules(package) if (hits := _imports_from(p, *forbidden))}
    assert not bad, bad


def test_matplotlib_only_in_figures_and_plots():
    users = {_rel(p) for p in _modules(*PACKAGES) if _imports_from(p, "matplotlib")}
    assert users, "no module imports matplotlib"
    assert not [u for u in users if not (u.startswith("design/figures/") or u == "verification/plots.py")], users


#: Tools run with ``python -m`` by maintainers (not commands): their ``main`` prints and exits.
MAINTAINER_TOOLS = ("codegen/regenerate.py", "design/documents/reference.py")


def test_only_cli_prints_and_picks_exit_codes():
    bad = []
    for path in _modules("design", "codegen", "verification"):
        if _rel(path) in MAINTAINER_TOOLS:
            continue
        for node in ast.walk(_tree(path)):
            if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "print":
                bad.append(f"{_rel(path)}:{node.lineno}: print")
            elif isinstance(node, ast.Attribute) and node.attr == "exit" and getattr(node.value, "id", None) == "sys":
                bad.append(f"{_rel(path)}:{node.lineno}: sys.exit")
        if _imports_from(path, "cpgdesign.cli.status"):
            bad.append(f"{_rel(path)}: imports ExitCode")
    assert not bad, bad


#: Modules outside design/documents/ that parse JSON, and what: none of them is a hand-off document reader.
JSON_READERS = {"cli/example.py": "the AHO summary.json", "codegen/regenerate.py": "the golden-tree comparison"}


def test_documents_are_read_only_through_design_documents():
    bad = []
    for path in _modules(*PACKAGES):
        rel = _rel(path)
        if rel.startswith("design/documents/") or rel in JSON_READERS:
            continue
        for node in ast.walk(_tree(path)):
            if (isinstance(node, ast.Attribute) and node.attr in ("load", "loads")
                    and getattr(node.value, "id", None) == "json"):
                bad.append(f"{rel}:{node.lineno}: json.{node.attr}")
    assert not bad, f"read design.json / manifest.json / verify.json through cpgdesign.design.documents: {bad}"


@pytest.mark.parametrize("doc", ["glossary.md", "seeds.md"])
def test_every_test_and_path_the_seed_documents_name_exists(doc):
    """docs/glossary.md and docs/seeds.md name ``tests/<file>.py::<test>`` and module paths: each must exist."""
    import re

    text = (ROOT / "docs" / doc).read_text()
    tests = re.findall(r"(tests/[\w/]+\.py)::(\w+)", text)
    assert tests, doc
    missing = []
    for path, name in tests:
        p = ROOT / path
        defs = {n.name for n in ast.parse(p.read_text()).body if isinstance(n, ast.FunctionDef)} if p.is_file() else set()
        if name not in defs:
            missing.append(f"{path}::{name}")
    paths = set(re.findall(r"`((?:design|codegen|verification|cli|flow)/[\w/]+\.py)`", text))
    missing += [p for p in sorted(paths) if not (ROOT / p).is_file()]
    assert not missing, missing
