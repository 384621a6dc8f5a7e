"""The size rules of issue 21 (item 6): no module of the packages of :data:`PACKAGES` (``design/``,
``codegen/``, ``cli/``, ``verification/``, ``flow/``) is longer than 620 lines, no function or method
longer than 80, its docstring included.

A module is measured by its newline count (``wc -l``), a function by ``end_lineno - lineno + 1`` of its
``def`` (nested functions too; decorators are not counted).  A module that would grow past a rule is
split by concept (a new module is named in docs/architecture.md), a long function into named steps.
There are no exceptions today: one would be listed in :data:`EXCEPTIONS` with its reason, and it fails
here once the module meets both rules again.  The verification layer has the same rules
(``tests/verification/verification_structure_test.py``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DESIGN = ROOT / "design"
#: The top-level folders whose every module is measured.
PACKAGES = ("design", "codegen", "cli", "verification", "flow")
CODEGEN = ROOT / "codegen"

#: Longest module (lines) and function (lines, docstring included).
MODULE_LINES_MAX = 620
FUNCTION_LINES_MAX = 80

#: Path from the repository root -> why that module may break a rule (none may).
EXCEPTIONS: dict[str, str] = {}

MODULES = sorted(p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py") if "__pycache__" not in p.parts)


def _rel(path: Path) -> str:
    return path.relative_to(ROOT).as_posix()


def _violations(path: Path) -> list[str]:
    """What breaks a rule in ``path``: the module's length and each long function's, as text."""
    text = path.read_text()
    out = []
    lines = text.count("\n")
    if lines > MODULE_LINES_MAX:
        out.append(f"module: {lines} lines > {MODULE_LINES_MAX}")
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1
            if length > FUNCTION_LINES_MAX:
                out.append(f"{node.name} (line {node.lineno}): {length} lines > {FUNCTION_LINES_MAX}")
    return out


def test_every_module_of_the_design_layer_is_measured():
    assert len(MODULES) > 50
    assert DESIGN / "spec" / "parse.py" in MODULES and DESIGN / "identify" / "human.py" in MODULES
    assert {ROOT / "cli" / "main.py", ROOT / "verification" / "run.py", ROOT / "flow" / "front.py"} <= set(MODULES)


def test_every_module_of_codegen_is_measured():
    assert CODEGEN / "discrete.py" in MODULES and CODEGEN / "envelope.py" in MODULES
    assert CODEGEN / "sampled.py" in MODULES and CODEGEN / "rounding.py" in MODULES


@pytest.mark.parametrize("path", [p for p in MODULES if _rel(p) not in EXCEPTIONS], ids=_rel)
def test_modules_and_functions_stay_small(path):
    bad = _violations(path)
    assert not bad, f"{_rel(path)}: {'; '.join(bad)} (split by concept; docs/architecture.md names each module)"


def test_every_exception_is_still_needed():
    missing = [rel for rel in EXCEPTIONS if not (ROOT / rel).is_file()]
    assert not missing, f"listed in EXCEPTIONS, not found: {missing}"
    stale = [rel for rel in EXCEPTIONS if not _violations(ROOT / rel)]
    assert not stale, f"meet both rules now, remove them from EXCEPTIONS: {stale}"
